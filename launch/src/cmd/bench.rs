//! `lodestar bench [--rate HZ] [--duration S] [--beams N] [--pin same|split|none] [--json]`:
//! latency of the real process graph, side by side with the conventional transport and the
//! floor (issue 6).
//!
//! # Method
//! - **The graph** (generated, `bench.toml` in a scratch directory): `scan` in `mode = "bench"`
//!   (a synthetic sweep of `--beams` beams published at `--rate`, paced by `clock_nanosleep`
//!   to absolute deadlines in the source only) → `landmarks` → `orientation` → `controller` →
//!   `motor-bridge`, plus the `supervisor` (it plans once the landmark is seen, so the
//!   controller commands). The processes are the real services, started by `lodestar launch`
//!   (`--timeout` = the bench duration) in a domain of their own, pinned per `--pin` through
//!   the graph's `cpus`.
//! - **Stamps.** Every sample carries its per-hop stamps; the motor bridge keeps those of each
//!   command that derives from a scan plus its receipt stamp (preallocated, `record_path`) and
//!   writes them at the end; the source writes the stamps it sent. End to end = receipt − scan
//!   published; per hop = publish stamp *k* → *k + 1* (the last: → receipt at the bridge).
//!   The first 20 commands (and everything before the plan) are warm-up.
//! - **Drops** = scans sent between the first and the last measured command's scan that no
//!   command came back for (latest-value QoS drops the oldest when a consumer lags).
//! - **CPU** per process = user + system time (`/proc/PID/stat`) just before the stop.
//! - **Side by side**: `lodestar_bench::run_chain` with `uds-bincode` (same 4 hops, beams,
//!   placement, rate), and the futex floor at the same rate and placement; ratios per
//!   percentile.

use anyhow::{Context, bail};
use clap::Args;
use hdrhistogram::Histogram;
use lodestar_bench::report::{Machine, Summary, new_histogram};
use lodestar_bench::{ChainConfig, FloorConfig, HopStats, Mechanism, Pin, Rate, Transport};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::Duration;

/// Arguments of `lodestar bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Scan rate: Hz, or `saturation`.
    #[arg(long, default_value = "1000")]
    pub rate: String,
    /// Seconds of measured traffic per run.
    #[arg(long, default_value_t = 5.0)]
    pub duration: f64,
    /// Beams per scan (1..=2048).
    #[arg(long, default_value_t = 1024)]
    pub beams: usize,
    /// CPU placement: `same` (every process on CPU 0, the default: fastest measured here),
    /// `split` (consecutive processes on different CPUs), `none` (the scheduler decides).
    #[arg(long, default_value = "same")]
    pub pin: String,
    /// Print the result as one JSON object (issue 6 §4) on the last line of stdout.
    #[arg(long)]
    pub json: bool,
    /// Subscribers of the scan: 1 (the detector) or 3 (plus a recorder and a viewer).
    #[arg(long, default_value_t = 1)]
    pub subscribers: usize,
    /// Skip the UDS + bincode chain and the floor (the graph only).
    #[arg(long)]
    pub graph_only: bool,
    /// Where the process binaries are (default: beside `lodestar`).
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
    /// Write `bench.svg` (the end-to-end latency distributions) here, and keep the run's graph,
    /// recordings and launcher log in it (otherwise a temporary directory, removed).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Warm-up commands left out of the statistics.
const WARMUP: usize = 20;

/// The graph's stages, in hop order.
const STAGES: [&str; 5] = [
    "scan",
    "landmarks",
    "orientation",
    "controller",
    "motor-bridge",
];

/// Runs `lodestar bench`.
pub fn run(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let rate: Rate = match a.rate.parse() {
        Ok(r) => r,
        Err(e) => return Ok(super::args::usage_error(format!("--rate: {e}"))),
    };
    let pin: Pin = match a.pin.parse() {
        Ok(p) => p,
        Err(e) => return Ok(super::args::usage_error(format!("--pin: {e}"))),
    };
    if !(a.duration.is_finite() && a.duration > 0.0) {
        return Ok(super::args::usage_error("--duration must be > 0"));
    }
    if a.subscribers != 1 && a.subscribers != 3 {
        return Ok(super::args::usage_error("--subscribers must be 1 or 3"));
    }
    if !(1..=2048).contains(&a.beams) {
        return Ok(super::args::usage_error("--beams must be in 1..=2048"));
    }
    let exe = std::env::current_exe().context("own executable")?;
    let bin_dir = a
        .bin_dir
        .clone()
        .or_else(|| exe.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."));
    let (dir, scratch) = match &a.out {
        Some(d) => (d.clone(), false),
        None => (
            std::env::temp_dir().join(format!("lodestar-bench-{}", std::process::id())),
            true,
        ),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("create {}", dir.display()))?;
    let graph = run_graph(
        &exe,
        &bin_dir,
        &dir,
        Shape {
            rate,
            beams: a.beams,
            subscribers: a.subscribers,
            pin,
        },
        a.duration,
    );
    let mut runs = Vec::new();
    let mut floor = Summary::default();
    let graph = match graph {
        Ok(g) => g,
        Err(e) => {
            if scratch {
                eprintln!("lodestar bench: scratch kept in {}", dir.display());
            }
            return Err(e);
        }
    };
    let mut uds = None;
    if !a.graph_only {
        let helper = bin_dir.join("lodestar-bench");
        let cfg = ChainConfig {
            transport: Transport::UdsBincode,
            hops: 4,
            beams: a.beams,
            subscribers: a.subscribers,
            rate,
            duration: Duration::from_secs_f64(a.duration),
            pin,
            helper: Some(helper.clone()),
            ..ChainConfig::default()
        };
        let u = lodestar_bench::run_chain(&cfg).context("uds-bincode chain")?;
        let f = lodestar_bench::run_floor(&FloorConfig {
            mechanism: Mechanism::Futex,
            pin,
            rate,
            // As many round trips as the run has samples (a paced floor takes 1/rate each).
            round_trips: match rate {
                Rate::Hz(h) => ((h * a.duration) as u64).clamp(200, 20_000),
                Rate::Saturation => 20_000,
            },
            warmup: 20,
            helper: Some(helper),
        })
        .context("floor")?;
        floor = f.one_way_ns;
        uds = Some(u);
    }
    print_table(&graph, uds.as_ref(), floor, a.graph_only);
    if !scratch {
        let shape = Shape {
            rate,
            beams: a.beams,
            subscribers: a.subscribers,
            pin,
        };
        let svg = plot(&graph, uds.as_ref(), shape)?;
        let path = lodestar_experiments::plot::write_svg(&dir, "bench.svg", &svg)?;
        eprintln!("lodestar bench: wrote {}", path.display());
    }
    runs.push(graph.json.clone());
    if let Some(u) = &uds {
        runs.push(serde_json::to_value(u)?);
    }
    if scratch {
        let _ = std::fs::remove_dir_all(&dir);
    }
    if a.json {
        let doc = json!({"runs": runs, "floor_one_way_ns": floor, "machine": Machine::now()});
        println!("{doc}");
    }
    Ok(ExitCode::SUCCESS)
}

/// The measured graph run.
struct GraphRun {
    e2e_hist: Histogram<u64>,
    e2e: Summary,
    hops: Vec<HopStats>,
    samples: u64,
    dropped: u64,
    achieved_hz: f64,
    cpu: Value,
    json: Value,
}

/// What one run measures.
#[derive(Debug, Clone, Copy)]
struct Shape {
    rate: Rate,
    beams: usize,
    subscribers: usize,
    pin: Pin,
}

/// The extra scan subscribers of fan-out 3.
const EXTRA: [&str; 2] = ["recorder", "viewer"];

fn graph_toml(shape: Shape, dir: &Path, capacity: usize) -> String {
    let Shape {
        rate,
        beams,
        subscribers,
        pin,
    } = shape;
    let cpus = |i: usize| match pin.cpu_of(i, 2) {
        Some(c) => format!("cpus = [{c}]\n"),
        None => String::new(),
    };
    let hz = rate.hz().unwrap_or(0.0);
    // The mission the UDS chain's stages are configured with too (one source of truth).
    let m = lodestar_bench::work::bench_mission();
    let scan_rec = dir.join("scan.json");
    let motor_rec = dir.join("motor.json");
    let mut extra = String::new();
    for (k, id) in EXTRA.iter().enumerate().take(subscribers.saturating_sub(1)) {
        extra += &format!(
            r#"
[[process]]
id = "{id}"
binary = "lodestar-scan"
subscribes = ["lodestar/scan/points"]
{c}[process.params]
mode = "recorder"
record_path = "{p}"
record_capacity = {capacity}
"#,
            c = cpus(5 + k),
            p = dir.join(format!("{id}.json")).display()
        );
    }
    let base = format!(
        r#"# Generated by `lodestar bench`: scan (bench source) → landmarks → orientation → controller → motor-bridge.
[graph]
name = "bench"
description = "latency of the real data path, paced synthetic scans"

[mission]
goal = [{g0:?}, {g1:?}, {g2:?}]
landmark = [{l0:?}, {l1:?}]
seed = {seed}
sim_rate_hz = {sim_hz:?}
control_divisor = {divisor}

[[process]]
id = "scan"
binary = "lodestar-scan"
publishes = ["lodestar/scan/points"]
{c0}[process.params]
mode = "bench"
rate_hz = {hz}
beams = {beams}
record_path = "{scan_rec}"
record_capacity = {capacity}
landmark_diameter_m = {diameter:?}

[[process]]
id = "landmarks"
binary = "lodestar-landmarks"
subscribes = ["lodestar/scan/points", "lodestar/control/wheel_cmd"]
publishes = ["lodestar/landmarks/detections"]
{c1}[process.params]
landmark_diameter_m = {diameter:?}

[[process]]
id = "orientation"
binary = "lodestar-orientation"
subscribes = ["lodestar/landmarks/detections"]
publishes = ["lodestar/orientation/estimate"]
{c2}[process.params]
source = "geometric"

[[process]]
id = "supervisor"
binary = "lodestar-supervisor"
subscribes = ["lodestar/landmarks/detections", "lodestar/control/wheel_cmd", "lodestar/operator/command"]
publishes = ["lodestar/plan/trajectory", "lodestar/mission/status"]
nice = 10
{c3}
[[process]]
id = "controller"
binary = "lodestar-controller"
subscribes = ["lodestar/landmarks/detections", "lodestar/orientation/estimate", "lodestar/plan/trajectory", "lodestar/mission/status"]
publishes = ["lodestar/control/wheel_cmd"]
{c3}[process.params]
watchdog_periods = 3

[[process]]
id = "motor-bridge"
binary = "lodestar-motor-bridge"
subscribes = ["lodestar/control/wheel_cmd", "lodestar/operator/command"]
publishes = ["lodestar/motor/wheel_cmd"]
stop_first = true
{c4}[process.params]
watchdog_periods = 3
record_path = "{motor_rec}"
record_capacity = {capacity}
"#,
        g0 = m.goal[0],
        g1 = m.goal[1],
        g2 = m.goal[2],
        l0 = m.landmark[0],
        l1 = m.landmark[1],
        seed = m.seed,
        sim_hz = m.sim_rate_hz,
        divisor = m.control_divisor,
        diameter = lodestar_bench::work::LANDMARK_DIAMETER_M,
        c0 = cpus(0),
        c1 = cpus(1),
        c2 = cpus(2),
        c3 = cpus(3),
        c4 = cpus(4),
        scan_rec = scan_rec.display(),
        motor_rec = motor_rec.display(),
    );
    base + &extra
}

fn run_graph(
    exe: &Path,
    bin_dir: &Path,
    dir: &Path,
    shape: Shape,
    duration_s: f64,
) -> anyhow::Result<GraphRun> {
    let Shape {
        rate,
        beams,
        subscribers,
        pin,
    } = shape;
    let hz = rate.hz().unwrap_or(0.0);
    // Saturation: the source never sleeps; keep the recordings bounded.
    let capacity = if hz > 0.0 {
        (hz * (duration_s + 15.0)) as usize + 1000
    } else {
        2_000_000
    };
    let graph_path = dir.join("bench.toml");
    std::fs::write(&graph_path, graph_toml(shape, dir, capacity))?;
    let stats = dir.join("cpu.json");
    let log = dir.join("launch.log");
    // Start-up (six processes become ready one after the other) comes on top of the duration.
    let status = Command::new(exe)
        .arg("launch")
        .arg(&graph_path)
        .arg("--timeout")
        .arg(format!("{}", duration_s + 3.0))
        .arg("--stats-out")
        .arg(&stats)
        .arg("--bin-dir")
        .arg(bin_dir)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log)?)
        .status()
        .context("start `lodestar launch`")?;
    let read = |p: &Path| -> anyhow::Result<Value> {
        let text = std::fs::read_to_string(p).with_context(|| {
            format!(
                "no {} (launcher {status}; log: {})",
                p.display(),
                log.display()
            )
        })?;
        Ok(serde_json::from_str(&text)?)
    };
    let scan = read(&dir.join("scan.json"))?;
    let motor = read(&dir.join("motor.json"))?;
    let cpu = read(&stats).unwrap_or(Value::Null);
    let records: Vec<Vec<u64>> = serde_json::from_value(motor["records"].clone())?;
    let sent: Vec<u64> = serde_json::from_value(scan["source_stamps_ns"].clone())?;
    if records.len() <= WARMUP + 1 {
        bail!(
            "only {} commands reached the motor bridge (log: {})",
            records.len(),
            log.display()
        );
    }
    let measured = &records[WARMUP..];
    let hops = measured[0].len() - 1;
    let mut e2e = new_histogram();
    let mut per: Vec<Histogram<u64>> = (0..hops).map(|_| new_histogram()).collect();
    for r in measured {
        let (receipt, stamps) = (r[0], &r[1..]);
        let _ = e2e.record(receipt.saturating_sub(stamps[0]));
        for k in 0..hops {
            let next = if k + 1 < hops { stamps[k + 1] } else { receipt };
            let _ = per[k].record(next.saturating_sub(stamps[k]));
        }
    }
    let (first, last) = (measured[0][1], measured[measured.len() - 1][1]);
    let expected = sent.iter().filter(|&&s| s >= first && s <= last).count() as u64;
    let samples = measured.len() as u64;
    let dropped = expected.saturating_sub(samples);
    let span_s = (last - first) as f64 * 1e-9;
    let achieved_hz = if span_s > 0.0 {
        (samples - 1) as f64 / span_s
    } else {
        0.0
    };
    let names: Vec<&str> = STAGES.iter().copied().take(hops + 1).collect();
    let hop_stats: Vec<HopStats> = per
        .into_iter()
        .enumerate()
        .map(|(k, h)| HopStats::new(names[k], names.get(k + 1).copied().unwrap_or("?"), h))
        .collect();
    // Fan-out: the extra subscribers' scan published → received, and their drops over the same
    // window.
    let mut fanout = Vec::new();
    let mut dropped = dropped;
    for id in EXTRA.iter().take(subscribers.saturating_sub(1)) {
        let rec = read(&dir.join(format!("{id}.json")))?;
        let pairs: Vec<[u64; 2]> = serde_json::from_value(rec["records"].clone())?;
        let mut h = new_histogram();
        let mut got = 0u64;
        for [sent_ns, recv_ns] in pairs {
            if sent_ns >= first && sent_ns <= last {
                let _ = h.record(recv_ns.saturating_sub(sent_ns));
                got += 1;
            }
        }
        dropped += expected.saturating_sub(got);
        fanout.push(HopStats::new("scan", id, h));
    }
    let e2e_s = Summary::of(&e2e);
    let json = json!({
        "transport": "iceoryx2", "variant": "lodestar-graph", "rate_hz": hz, "beams": beams,
        "subscribers": subscribers, "pin": pin.label(), "hops": hops, "samples": samples,
        "dropped": dropped, "sent": scan["sent"], "achieved_rate_hz": achieved_hz,
        "e2e_ns": e2e_s, "per_hop_ns": hop_stats, "fanout_ns": fanout, "cpu": cpu["cpu"],
        "loadavg": lodestar_bench::report::loadavg(),
    });
    Ok(GraphRun {
        e2e_hist: e2e,
        e2e: e2e_s,
        hops: hop_stats,
        samples,
        dropped,
        achieved_hz,
        cpu,
        json,
    })
}

/// Quantile curves (x = "nines", −log10(1 − q); y = µs, log10) of the end-to-end latencies.
fn plot(
    g: &GraphRun,
    uds: Option<&lodestar_bench::ChainResult>,
    shape: Shape,
) -> anyhow::Result<String> {
    let Shape {
        rate,
        beams,
        subscribers,
        pin,
    } = shape;
    use lodestar_experiments::plot::{LineChart, Series, line_chart};
    let curve = |label: &str, h: &Histogram<u64>| Series {
        label: label.to_string(),
        color: None,
        points: (0..=40)
            .map(|i| {
                let nines = f64::from(i) * 0.1;
                let q = 1.0 - 10f64.powf(-nines);
                let v = h.value_at_quantile(q.min(1.0)).max(1) as f64 / 1e3;
                (nines, v.log10())
            })
            .collect(),
        step: false,
    };
    let mut series = vec![curve("lodestar graph (iceoryx2)", &g.e2e_hist)];
    if let Some(u) = uds {
        series.push(curve("uds-bincode chain", &u.e2e_histogram));
    }
    let chart = LineChart {
        title: format!(
            "end-to-end latency, {rate}, {beams} beams, {subscribers} subscriber(s), pin {}",
            pin.label()
        ),
        x_label: "percentile (nines: 1 = p90, 2 = p99, 3 = p99.9)".into(),
        y_label: "log10 latency (µs)".into(),
        series,
        guides: Vec::new(),
    };
    Ok(line_chart(&chart)?)
}

fn us(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1e3)
}

fn ratio(a: u64, b: u64) -> String {
    if b == 0 {
        "-".into()
    } else {
        format!("{:.2}", a as f64 / b as f64)
    }
}

fn print_table(
    g: &GraphRun,
    uds: Option<&lodestar_bench::ChainResult>,
    floor: Summary,
    graph_only: bool,
) {
    let hops = g.hops.len() as u64;
    println!(
        "lodestar graph: {} samples, {} dropped, {:.1} Hz achieved",
        g.samples, g.dropped, g.achieved_hz
    );
    if let Some(f) = g.json["fanout_ns"].as_array() {
        for h in f {
            println!(
                "  fan-out scan → {:<10} p50 {:>8} µs  p99 {:>8} µs",
                h["to"].as_str().unwrap_or("?"),
                us(h["p50"].as_u64().unwrap_or(0)),
                us(h["p99"].as_u64().unwrap_or(0))
            );
        }
    }
    for h in &g.hops {
        println!(
            "  hop {:>12} → {:<12} p50 {:>8} µs  p99 {:>8} µs",
            h.from,
            h.to,
            us(h.p50),
            us(h.p99)
        );
    }
    if let Some(c) = g.cpu["cpu"].as_array() {
        let parts: Vec<String> = c
            .iter()
            .map(|p| {
                format!(
                    "{} {:.3}",
                    p["name"].as_str().unwrap_or("?"),
                    p["cores"].as_f64().unwrap_or(0.0)
                )
            })
            .collect();
        println!("  CPU (cores): {}", parts.join(", "));
    }
    let pick = |s: &Summary| [s.p50, s.p90, s.p99, s.p999, s.max];
    let gv = pick(&g.e2e);
    println!("e2e µs            p50      p90      p99    p99.9      max");
    let row = |name: &str, v: [u64; 5]| {
        println!(
            "{name:<14}{}",
            v.iter()
                .map(|&x| format!("{:>9}", us(x)))
                .collect::<String>()
        )
    };
    row("lodestar", gv);
    if graph_only {
        return;
    }
    if let Some(u) = uds {
        let uv = pick(&u.e2e_ns);
        row("uds-bincode", uv);
        println!(
            "{:<14}{}",
            "lodestar/uds",
            gv.iter()
                .zip(uv)
                .map(|(&a, b)| format!("{:>9}", ratio(a, b)))
                .collect::<String>()
        );
    }
    let fv = pick(&floor).map(|x| x * hops);
    row("hops×floor", fv);
    println!(
        "{:<14}{}",
        "lodestar/floor",
        gv.iter()
            .zip(fv)
            .map(|(&a, b)| format!("{:>9}", ratio(a, b)))
            .collect::<String>()
    );
}
