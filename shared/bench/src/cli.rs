//! The `lodestar-bench` command line: `floor`, `chain`, `table`, and the internal `node`.

use crate::config::{ChainConfig, Pin, Rate, Transport};
use crate::floor::{FloorConfig, FloorResult, Mechanism, run_floor};
use crate::report::{BenchReport, ChainResult, Machine, Summary};
use crate::run_chain;
use clap::{Parser, Subcommand};
use std::process::ExitCode;
use std::time::Duration;

/// Latency benchmarks of lodestar's transports (issue 6).
#[derive(Debug, Parser)]
#[command(name = "lodestar-bench", version)]
pub struct Cli {
    /// What to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The floor: a two-process blocking ping-pong (one-way latency).
    Floor {
        /// eventfd or futex.
        #[arg(long, default_value = "futex")]
        mech: Mechanism,
        /// same, split or none.
        #[arg(long, default_value = "same")]
        pin: Pin,
        /// Round trips measured.
        #[arg(long, default_value_t = 20_000)]
        round_trips: u64,
        /// Round trips per second (Hz), or saturation (back to back).
        #[arg(long, default_value = "saturation")]
        rate: Rate,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// One chain run.
    Chain {
        /// uds-bincode, iox2, iox2-ipc-maxN, iox2-futex.
        #[arg(long, default_value = "iox2-ipc-max1")]
        transport: Transport,
        /// Links (4 = scan → landmarks → orientation → control → motor).
        #[arg(long, default_value_t = 4)]
        hops: usize,
        /// Beams per scan.
        #[arg(long, default_value_t = 1024)]
        beams: usize,
        /// Subscribers of the scan.
        #[arg(long, default_value_t = 1)]
        subscribers: usize,
        /// Hz, or saturation.
        #[arg(long, default_value = "100")]
        rate: Rate,
        /// Seconds of publishing.
        #[arg(long, default_value_t = 5.0)]
        duration: f64,
        /// same, split or none.
        #[arg(long, default_value = "same")]
        pin: Pin,
        /// Samples per saturation run.
        #[arg(long, default_value_t = 20_000)]
        saturation_samples: u64,
        /// iceoryx2 subscriber buffer.
        #[arg(long, default_value_t = 2)]
        buffer: usize,
        /// Print JSON (the last line).
        #[arg(long)]
        json: bool,
    },
    /// Side-by-side comparison: the floor, then every transport for each combination.
    Table {
        /// Transports, comma separated.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "uds-bincode,iox2-ipc-max255,iox2-ipc-max1,iox2-ipc-max0,iox2-futex-max1"
        )]
        transports: Vec<Transport>,
        /// Beams, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "256,1024,2048")]
        beams: Vec<usize>,
        /// Subscriber counts, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "1,3")]
        subscribers: Vec<usize>,
        /// Rates, comma separated (Hz or saturation).
        #[arg(long, value_delimiter = ',', default_value = "1000")]
        rates: Vec<Rate>,
        /// Placements, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "same")]
        pins: Vec<Pin>,
        /// Links.
        #[arg(long, default_value_t = 4)]
        hops: usize,
        /// Seconds of publishing per run.
        #[arg(long, default_value_t = 3.0)]
        duration: f64,
        /// Samples per saturation run.
        #[arg(long, default_value_t = 20_000)]
        saturation_samples: u64,
        /// Write the JSON report here too.
        #[arg(long)]
        json_out: Option<std::path::PathBuf>,
    },
    /// Internal: run one helper process of a benchmark.
    #[command(hide = true)]
    Node {
        /// The JSON `NodeSpec`.
        spec: String,
    },
}

/// The binary's `main`: exit 0 on success, 1 on a runtime failure, 2 on bad arguments.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lodestar-bench: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn secs(s: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(s).map_err(|e| anyhow::anyhow!("duration {s}: {e}"))
}

fn us(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1e3)
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Node { spec } => crate::run_node(&spec).map_err(anyhow::Error::msg),
        Command::Floor {
            mech,
            pin,
            round_trips,
            rate,
            json,
        } => {
            let r = run_floor(&FloorConfig {
                mechanism: mech,
                pin,
                round_trips,
                rate,
                ..FloorConfig::default()
            })?;
            if json {
                println!("{}", serde_json::to_string(&r)?);
            } else {
                print_floor(&r);
            }
            Ok(())
        }
        Command::Chain {
            transport,
            hops,
            beams,
            subscribers,
            rate,
            duration,
            pin,
            saturation_samples,
            buffer,
            json,
        } => {
            let cfg = ChainConfig {
                transport,
                hops,
                beams,
                subscribers,
                rate,
                duration: secs(duration)?,
                pin,
                saturation_samples,
                buffer,
                ..ChainConfig::default()
            };
            let r = run_chain(&cfg)?;
            print_header();
            print_row(&r, None, None);
            if json {
                println!("{}", serde_json::to_string(&r)?);
            }
            Ok(())
        }
        Command::Table {
            transports,
            beams,
            subscribers,
            rates,
            pins,
            hops,
            duration,
            saturation_samples,
            json_out,
        } => {
            let mut runs = Vec::new();
            let mut floor_summary = Summary::default();
            println!("machine: {} (load average per row)", Machine::now());
            for &pin in &pins {
                for &rate in &rates {
                    // The floor at the same placement and rate (paced: same idle state).
                    let round_trips = match rate {
                        Rate::Hz(h) => ((h * duration) as u64).clamp(200, 20_000),
                        Rate::Saturation => 20_000,
                    };
                    let mut floors = Vec::new();
                    for mech in Mechanism::ALL {
                        let f = run_floor(&FloorConfig {
                            mechanism: mech,
                            pin,
                            rate,
                            round_trips,
                            warmup: 20,
                            ..FloorConfig::default()
                        })?;
                        print_floor(&f);
                        floors.push(f);
                    }
                    let floor_p50 = floors.iter().map(|f| f.one_way_ns.p50).min().unwrap_or(0);
                    if let Some(f) = floors.iter().min_by_key(|f| f.one_way_ns.p50) {
                        floor_summary = f.one_way_ns;
                    }
                    print_header();
                    for &b in &beams {
                        for &s in &subscribers {
                            let mut uds: Option<ChainResult> = None;
                            for &t in &transports {
                                let cfg = ChainConfig {
                                    transport: t,
                                    hops,
                                    beams: b,
                                    subscribers: s,
                                    rate,
                                    duration: secs(duration)?,
                                    saturation_samples,
                                    pin,
                                    ..ChainConfig::default()
                                };
                                match run_chain(&cfg) {
                                    Ok(r) => {
                                        print_row(&r, uds.as_ref(), Some(floor_p50));
                                        if t == Transport::UdsBincode {
                                            uds = Some(r.clone());
                                        }
                                        runs.push(r);
                                    }
                                    Err(e) => {
                                        println!("| {t} | {rate} | {b} | {s} | FAILED: {e} |")
                                    }
                                }
                            }
                        }
                    }
                }
            }
            let report = BenchReport {
                runs,
                floor_one_way_ns: floor_summary,
                machine: Machine::now(),
            };
            let json = serde_json::to_string(&report)?;
            if let Some(p) = json_out {
                std::fs::write(&p, &json)?;
            }
            println!("{json}");
            Ok(())
        }
    }
}

fn print_floor(f: &FloorResult) {
    let s = &f.one_way_ns;
    let rate = if f.rate_hz == 0.0 {
        "back-to-back".to_string()
    } else {
        format!("{} Hz", f.rate_hz)
    };
    println!(
        "floor {:?} pin={} {rate} one-way µs: p50 {} p90 {} p99 {} p99.9 {} max {} (n={}, load {:.2})",
        f.mechanism,
        f.pin,
        us(s.p50),
        us(s.p90),
        us(s.p99),
        us(s.p999),
        us(s.max),
        s.count,
        f.loadavg[0]
    );
}

fn print_header() {
    println!(
        "| pin | rate | beams | subs | transport | e2e p50 µs | p90 | p99 | p99.9 | max | hop p50 µs | drop | cpu cores | /uds p50 | /uds p99 | /(hops·floor) p50 | load1 |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
}

fn print_row(r: &ChainResult, uds: Option<&ChainResult>, floor_p50: Option<u64>) {
    let e = &r.e2e_ns;
    let hops: Vec<String> = r.per_hop_ns.iter().map(|h| us(h.p50)).collect();
    let cpu: f64 = r.cpu.iter().map(|c| c.cores).sum();
    let ratio = |a: u64, b: u64| {
        if b == 0 {
            "-".to_string()
        } else {
            format!("{:.2}", a as f64 / b as f64)
        }
    };
    let (rp50, rp99) = uds.map_or(("-".into(), "-".into()), |u| {
        (ratio(e.p50, u.e2e_ns.p50), ratio(e.p99, u.e2e_ns.p99))
    });
    let rf = floor_p50.map_or("-".into(), |f| ratio(e.p50, f * r.hops as u64));
    let rate = if r.rate_hz == 0.0 {
        "sat".to_string()
    } else {
        format!("{}", r.rate_hz)
    };
    println!(
        "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.3} | {} | {} | {} | {:.2} |",
        r.pin,
        rate,
        r.beams,
        r.subscribers,
        r.variant,
        us(e.p50),
        us(e.p90),
        us(e.p99),
        us(e.p999),
        us(e.max),
        hops.join("/"),
        r.dropped,
        cpu,
        rp50,
        rp99,
        rf,
        r.loadavg[0]
    );
}
