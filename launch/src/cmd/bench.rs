//! `lodestar bench [--rate HZ] [--duration S] [--rounds N] [--beams N] [--pin same|split|none]
//! [--subscribers 1|3] [--graph-only] [--json] [--out DIR]`: latency of the real process graph,
//! side by side with the conventional transport and the floor (issue 6).
//!
//! # Method
//! - **The graph** (generated, `bench.toml` in a scratch directory): `scan` in `mode = "bench"`
//!   (a synthetic sweep of `--beams` beams published at `--rate`, paced by a periodic timer
//!   ticking at absolute times, in the source only) → `landmarks` → `orientation` →
//!   `controller` → `motor-bridge`, plus the `supervisor` (it plans once the landmark is seen,
//!   so the controller commands). The processes are the real services, started by `lodestar launch`
//!   (`--timeout` = the round's measured time + 3 s for the start-up) in a domain of their own,
//!   pinned per `--pin` through the graph's `cpus`.
//! - **Stamps.** Every sample carries its per-hop stamps; the motor bridge keeps those of each
//!   command that derives from a scan plus its receipt stamp (preallocated, `record_path`) and
//!   writes them at the end; the source writes the stamps it sent. End to end = receipt − scan
//!   published; per hop = publish stamp *k* → *k + 1* (the last: → receipt at the bridge).
//!   The first 20 commands of every launch (and everything before the plan) are warm-up; the
//!   commands whose scan was published within the round's measured time after the warm-up
//!   are measured (the rest of the launch, up to the stop, is not).
//! - **Wake-up and work.** Each derived hop also carries its publisher's work
//!   (`lodestar_msgs::Hop::work_ns`: from its wait loop's wake-up to the publish), and the
//!   bridge keeps its own (wake-up → receipt) per command (`work_ns` in its recording). A hop
//!   then splits, sample by sample, into its **wake-up** (publish → the consumer's wake-up: the
//!   transport and the scheduler; 0 when the consumer was already awake) and its consumer's
//!   **work** (receiving, computing, publishing); end to end, the wake-ups add up and the work is
//!   the rest. The UDS chain's stages stamp theirs the same way (the wake-up is the return of the
//!   blocking read of a frame's length; reading the body and decoding are work), so both
//!   pipelines and the floor (nothing but wake-ups) compare part by part.
//! - **Drops** = scans sent between the first and the last measured command's scan that no
//!   command came back for (latest-value QoS drops the oldest when a consumer lags).
//! - **CPU** per process = user + system time (`/proc/PID/stat`) just before the stop.
//! - **Side by side**: `lodestar_bench::run_chain` with `uds-bincode` (same 4 hops, beams,
//!   placement, rate; its own 20 warm-up samples per run), and the futex floor at the same rate
//!   and placement (20 warm-up round trips per run); ratios per percentile.
//! - **Rounds** (`--rounds N`, default 3): the machine's speed drifts (2× within a minute on a
//!   shared VM), so the three measurements are interleaved — graph, UDS, floor, graph, UDS,
//!   floor, … — N times, each round measuring `--duration / N` s (the graph is launched anew
//!   every round, the chain and the floor spawn their processes anew). One line per round
//!   goes to stderr (its p50s, lodestar/UDS p50 and the load). The table, `bench.svg` and the
//!   JSON come from the merged rounds: the hdrhistograms of every round added (end to end, per
//!   hop, fan-out, floor), samples, drops and sent scans summed, CPU time summed per process
//!   and divided by the summed wall time, the achieved rate over the summed measured spans.
//!   `--json` keeps issue 6's shape (`runs` = [merged graph, merged UDS], `floor_one_way_ns`
//!   merged), each run with `"rounds": N`, plus `"round_ratios_p50"`: lodestar p50 / UDS p50
//!   per round (`null` where the UDS p50 is 0; empty with `--graph-only`).
//! - **`--out DIR`**: `bench.svg` (merged data) in DIR; every round's graph, recordings, CPU
//!   figures and launcher log in `DIR/round-K/` (K = 1..=N).

use anyhow::{Context, bail};
use clap::Args;
use hdrhistogram::Histogram;
use lodestar_bench::report::{Machine, Summary, new_histogram};
use lodestar_bench::{
    Breakdown, ChainConfig, ChainResult, FloorConfig, FloorResult, HopStats, Mechanism, Pin, Rate,
    Sched, Split, Transport,
};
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
    /// Seconds of measured traffic per transport, in total over the rounds.
    #[arg(long, default_value_t = 5.0)]
    pub duration: f64,
    /// Interleaved rounds (graph, UDS, floor, graph, …; at least 1), each measuring
    /// `duration / rounds` s; the results merge every round's histograms.
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Beams per scan (1..=2048).
    #[arg(long, default_value_t = 1024)]
    pub beams: usize,
    /// CPU placement: `same` (every process on CPU 0, the default: fastest measured here),
    /// `split` (consecutive processes on different CPUs), `none` (the scheduler decides).
    #[arg(long, default_value = "same")]
    pub pin: String,
    /// Scheduling of the data path of the graph, the chain and the floor alike: `slices` (the
    /// default, as the shipped graphs: the normal policy with EEVDF time slices shortening
    /// along the chain, 700 µs at the source to 100 µs at the motor bridge; Linux 6.12+, no
    /// privilege), `other` (the normal policy, the kernel's default slice) or `fifo`
    /// (`SCHED_FIFO`, priorities rising along the chain from 10; needs `CAP_SYS_NICE` or an
    /// `RLIMIT_RTPRIO` of at least 14).
    #[arg(long, default_value = "slices")]
    pub sched: String,
    /// Print the result as one JSON object (issue 6 §4, plus `rounds` per run and
    /// `round_ratios_p50`) on the last line of stdout.
    #[arg(long)]
    pub json: bool,
    /// Subscribers of the scan: 1 (the detector) or 3 (plus a recorder and a viewer).
    #[arg(long, default_value_t = 1)]
    pub subscribers: usize,
    /// Skip the UDS + bincode chain and the floor (graph rounds only).
    #[arg(long)]
    pub graph_only: bool,
    /// Where the process binaries are (default: beside `lodestar`).
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
    /// Write `bench.svg` (the merged end-to-end latency distributions) here, and keep every
    /// round's graph, recordings and launcher log in `DIR/round-K/` (otherwise a temporary
    /// directory, removed).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Warm-up commands left out of the statistics (per launch of the graph).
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
    let sched: Sched = match a.sched.parse() {
        Ok(s) => s,
        Err(e) => return Ok(super::args::usage_error(format!("--sched: {e}"))),
    };
    if let Some(top) = sched.rt_priority_of(STAGES.len() - 1)
        && let Err(e) = lodestar_node::sys::probe_fifo(top)
    {
        bail!(
            "--sched fifo: cannot use SCHED_FIFO priorities up to {top} here: {e} (needs \
             CAP_SYS_NICE or an RLIMIT_RTPRIO of at least {top})"
        );
    }
    // Without custom slices (an older kernel, or a sandbox that refuses sched_setattr) the
    // run is the normal policy, and says so in its output.
    let sched = if sched == Sched::Slices && !lodestar_node::sys::probe_slice() {
        eprintln!(
            "lodestar bench: warning: per-process time slices (EEVDF custom slices, Linux \
             6.12+) cannot be set here: running --sched other"
        );
        Sched::Other
    } else {
        sched
    };
    if !(a.duration.is_finite() && a.duration > 0.0) {
        return Ok(super::args::usage_error("--duration must be > 0"));
    }
    if a.rounds == 0 {
        return Ok(super::args::usage_error("--rounds must be at least 1"));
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
    let shape = Shape {
        rate,
        beams: a.beams,
        subscribers: a.subscribers,
        pin,
        sched,
    };
    let plan = Plan {
        exe,
        bin_dir,
        dir: dir.clone(),
        shape,
        rounds: a.rounds,
        duration_s: a.duration,
        graph_only: a.graph_only,
    };
    let merged = match run_rounds(&plan) {
        Ok(m) => m,
        Err(e) => {
            if scratch {
                eprintln!("lodestar bench: scratch kept in {}", dir.display());
            }
            return Err(e);
        }
    };
    let Merged {
        graph,
        uds,
        floor,
        round_ratios,
    } = merged;
    print_table(&graph, uds.as_ref(), floor, a.graph_only, shape);
    if let Some(line) = round_spread(&round_ratios).map(|s| s.describe()) {
        println!("{line}");
    }
    if !scratch {
        let svg = plot(&graph, uds.as_ref(), shape)?;
        let path = lodestar_experiments::plot::write_svg(&dir, "bench.svg", &svg)?;
        eprintln!("lodestar bench: wrote {}", path.display());
    }
    let mut runs = vec![graph.json(shape)];
    if let Some(u) = &uds {
        let mut v = serde_json::to_value(u)?;
        v["rounds"] = json!(graph.rounds);
        runs.push(v);
    }
    if scratch {
        let _ = std::fs::remove_dir_all(&dir);
    }
    if a.json {
        let doc = json!({
            "runs": runs, "floor_one_way_ns": floor, "machine": Machine::now(),
            "round_ratios_p50": round_ratios,
        });
        println!("{doc}");
    }
    Ok(ExitCode::SUCCESS)
}

/// What `run_rounds` runs.
struct Plan {
    exe: PathBuf,
    bin_dir: PathBuf,
    /// The rounds' folders go in here (`round-K`).
    dir: PathBuf,
    shape: Shape,
    rounds: usize,
    /// Measured seconds per transport, over all rounds.
    duration_s: f64,
    graph_only: bool,
}

/// The merged result of every round.
struct Merged {
    graph: GraphRun,
    uds: Option<ChainResult>,
    floor: Summary,
    /// lodestar p50 / UDS p50 per round (`None` where the UDS p50 is 0).
    round_ratios: Vec<Option<f64>>,
}

/// Runs the rounds (graph, UDS chain, floor; interleaved) and merges them.
fn run_rounds(p: &Plan) -> anyhow::Result<Merged> {
    let n = p.rounds;
    let round_s = p.duration_s / n as f64;
    let rate = p.shape.rate;
    let helper = p.bin_dir.join("lodestar-bench");
    let chain_cfg = ChainConfig {
        transport: Transport::UdsBincode,
        hops: 4,
        beams: p.shape.beams,
        subscribers: p.shape.subscribers,
        rate,
        duration: Duration::from_secs_f64(round_s),
        // The chain's default number at saturation, in total over the rounds.
        saturation_samples: ChainConfig::default().saturation_samples.div_ceil(n as u64),
        pin: p.shape.pin,
        sched: p.shape.sched,
        helper: Some(helper.clone()),
        ..ChainConfig::default()
    };
    let floor_cfg = FloorConfig {
        mechanism: Mechanism::Futex,
        pin: p.shape.pin,
        sched: p.shape.sched,
        rate,
        // As many round trips as the run has samples (a paced floor takes 1/rate each),
        // shared out over the rounds.
        round_trips: match rate {
            Rate::Hz(h) => ((h * p.duration_s) as u64).clamp(200, 20_000),
            Rate::Saturation => 20_000,
        }
        .div_ceil(n as u64),
        warmup: 20,
        helper: Some(helper),
    };
    let (mut graphs, mut chains, mut floors) = (Vec::new(), Vec::new(), Vec::new());
    let mut round_ratios = Vec::new();
    for k in 1..=n {
        let dir = p.dir.join(format!("round-{k}"));
        std::fs::create_dir_all(&dir).with_context(|| format!("create {}", dir.display()))?;
        let g = run_graph(&p.exe, &p.bin_dir, &dir, p.shape, round_s)
            .with_context(|| format!("round {k}/{n}: graph"))?;
        let g_p50 = Summary::of(&g.e2e).p50;
        if p.graph_only {
            eprintln!(
                "round {k}/{n}: lodestar p50 {} µs, load {:.2}",
                us(g_p50),
                lodestar_bench::report::loadavg()[0]
            );
            graphs.push(g);
            continue;
        }
        let u = lodestar_bench::run_chain(&chain_cfg)
            .with_context(|| format!("round {k}/{n}: uds-bincode chain"))?;
        let f = lodestar_bench::run_floor(&floor_cfg)
            .with_context(|| format!("round {k}/{n}: floor"))?;
        let r = (u.e2e_ns.p50 > 0).then(|| g_p50 as f64 / u.e2e_ns.p50 as f64);
        eprintln!(
            "round {k}/{n}: lodestar p50 {} µs, uds p50 {} µs, lodestar/uds {}, floor p50 {} µs, \
             load {:.2}",
            us(g_p50),
            us(u.e2e_ns.p50),
            ratio(g_p50, u.e2e_ns.p50),
            us(f.one_way_ns.p50),
            lodestar_bench::report::loadavg()[0]
        );
        round_ratios.push(r);
        graphs.push(g);
        chains.push(u);
        floors.push(f);
    }
    let graph = merge_graph(&graphs)?;
    let (uds, floor) = if p.graph_only {
        (None, Summary::default())
    } else {
        (Some(merge_chain(chains)?), merge_floor(&floors)?)
    };
    Ok(Merged {
        graph,
        uds,
        floor,
        round_ratios,
    })
}

/// CPU time of one launch of the graph (the launcher's `--stats-out`), or of merged launches.
#[derive(Debug, Clone, Default, PartialEq)]
struct CpuStats {
    /// Go → just before the stop, seconds (summed over merged launches).
    wall_s: f64,
    /// User + system time per process, ns, in the launcher's order.
    procs: Vec<(String, u64)>,
}

impl CpuStats {
    /// From the launcher's `{"wall_s": s, "cpu": [{"name", "cpu_ns", "cores"}, …]}`.
    fn parse(v: &Value) -> Option<Self> {
        let procs = v["cpu"]
            .as_array()?
            .iter()
            .map(|p| {
                (
                    p["name"].as_str().unwrap_or("?").to_string(),
                    p["cpu_ns"].as_u64().unwrap_or(0),
                )
            })
            .collect();
        Some(Self {
            wall_s: v["wall_s"].as_f64().unwrap_or(0.0),
            procs,
        })
    }

    /// Adds `other`'s wall time and, per process name, its CPU time.
    fn add(&mut self, other: &CpuStats) {
        self.wall_s += other.wall_s;
        for (name, ns) in &other.procs {
            match self.procs.iter_mut().find(|(n, _)| n == name) {
                Some((_, t)) => *t += ns,
                None => self.procs.push((name.clone(), *ns)),
            }
        }
    }

    /// Cores used by each process: CPU time over the wall time.
    fn cores(&self) -> Vec<(&str, f64)> {
        self.procs
            .iter()
            .map(|(name, ns)| {
                let cores = if self.wall_s > 0.0 {
                    *ns as f64 * 1e-9 / self.wall_s
                } else {
                    0.0
                };
                (name.as_str(), cores)
            })
            .collect()
    }

    /// The launcher's per-process entries (`name`, `cpu_ns`, `cores`).
    fn json(&self) -> Value {
        self.procs
            .iter()
            .zip(self.cores())
            .map(|((name, ns), (_, cores))| json!({"name": name, "cpu_ns": ns, "cores": cores}))
            .collect()
    }
}

/// One launch of the graph, measured (histograms kept, for merging).
struct GraphRound {
    e2e: Histogram<u64>,
    /// End to end, split into the wake-ups and the stages' work (`None`: not stamped).
    split: Option<Split>,
    hops: Vec<HopStats>,
    /// Scan published → received at each extra subscriber.
    fanout: Vec<HopStats>,
    samples: u64,
    /// Over the main chain and every extra subscriber.
    dropped: u64,
    /// Scans the source sent (the whole launch).
    sent: u64,
    /// First → last measured command's scan stamp, ns.
    span_ns: u64,
    cpu: Option<CpuStats>,
    /// When the launch ended.
    loadavg: [f64; 3],
}

/// The measured graph, merged over its rounds.
struct GraphRun {
    e2e_hist: Histogram<u64>,
    e2e: Summary,
    /// End to end, split into the wake-ups and the stages' work (`None`: not stamped).
    split: Option<Split>,
    hops: Vec<HopStats>,
    fanout: Vec<HopStats>,
    samples: u64,
    dropped: u64,
    sent: u64,
    achieved_hz: f64,
    cpu: Option<CpuStats>,
    rounds: usize,
    /// When the last launch ended.
    loadavg: [f64; 3],
}

impl GraphRun {
    /// One entry of `runs` (issue 6 §4's keys plus extras).
    fn json(&self, shape: Shape) -> Value {
        let Shape {
            rate,
            beams,
            subscribers,
            pin,
            sched,
        } = shape;
        let mut v = json!({
            "transport": "iceoryx2", "variant": "lodestar-graph", "rate_hz": rate.hz().unwrap_or(0.0),
            "beams": beams, "subscribers": subscribers, "pin": pin.label(), "sched": sched.label(),
            "hops": self.hops.len(),
            "samples": self.samples, "dropped": self.dropped, "sent": self.sent,
            "achieved_rate_hz": self.achieved_hz, "e2e_ns": self.e2e, "per_hop_ns": self.hops,
            "fanout_ns": self.fanout, "cpu": self.cpu.as_ref().map(CpuStats::json),
            "loadavg": self.loadavg, "rounds": self.rounds,
        });
        // As the UDS run's: present only when measured.
        if let (Some(s), Some(obj)) = (&self.split, v.as_object_mut()) {
            let (wakeup, work) = s.summaries();
            obj.insert("wakeup_ns".into(), json!(wakeup));
            obj.insert("work_ns".into(), json!(work));
        }
        v
    }
}

/// Samples per second over measured spans: `intervals` sample gaps in `span_ns` ns.
fn rate_over(intervals: u64, span_ns: u64) -> f64 {
    if span_ns > 0 {
        intervals as f64 / (span_ns as f64 * 1e-9)
    } else {
        0.0
    }
}

/// Hop statistics merged over rounds: the histograms of hop *k* of every round added, the
/// percentiles recomputed. The rounds must have the same hops.
fn merge_hops<'a>(
    mut rounds: impl Iterator<Item = &'a [HopStats]>,
) -> anyhow::Result<Vec<HopStats>> {
    let Some(first) = rounds.next() else {
        return Ok(Vec::new());
    };
    let mut acc: Vec<(&str, &str, Histogram<u64>, Option<Split>)> = first
        .iter()
        .map(|h| {
            let (from, to) = (h.from.as_str(), h.to.as_str());
            (from, to, h.histogram.clone(), h.split.clone())
        })
        .collect();
    for r in rounds {
        if r.len() != acc.len() {
            bail!("rounds differ: {} hops against {}", r.len(), acc.len());
        }
        for ((from, to, h, split), s) in acc.iter_mut().zip(r) {
            if (s.from.as_str(), s.to.as_str()) != (*from, *to) {
                bail!(
                    "rounds differ: hop {} → {} against {from} → {to}",
                    s.from,
                    s.to
                );
            }
            h.add(&s.histogram)?;
            merge_split(split, s.split.as_ref())?;
        }
    }
    Ok(acc
        .into_iter()
        .map(|(from, to, h, split)| HopStats::new(from, to, h).with_split(split))
        .collect())
}

/// Adds a round's split to the merged one; a round without one leaves the merge without.
fn merge_split(acc: &mut Option<Split>, round: Option<&Split>) -> anyhow::Result<()> {
    match (acc.as_mut(), round) {
        (Some(a), Some(r)) => a.add(r)?,
        _ => *acc = None,
    }
    Ok(())
}

/// The graph's rounds merged (histograms added, counts and CPU time summed).
fn merge_graph(rounds: &[GraphRound]) -> anyhow::Result<GraphRun> {
    let Some(last) = rounds.last() else {
        bail!("no graph rounds");
    };
    let mut e2e = new_histogram();
    let mut split = rounds[0].split.clone();
    for r in &rounds[1..] {
        merge_split(&mut split, r.split.as_ref())?;
    }
    let mut cpu: Option<CpuStats> = None;
    let (mut samples, mut dropped, mut sent, mut intervals, mut span_ns) = (0, 0, 0, 0, 0);
    for r in rounds {
        e2e.add(&r.e2e)?;
        samples += r.samples;
        dropped += r.dropped;
        sent += r.sent;
        intervals += r.samples.saturating_sub(1);
        span_ns += r.span_ns;
        if let Some(c) = &r.cpu {
            cpu.get_or_insert_with(CpuStats::default).add(c);
        }
    }
    Ok(GraphRun {
        e2e: Summary::of(&e2e),
        e2e_hist: e2e,
        split,
        hops: merge_hops(rounds.iter().map(|r| r.hops.as_slice()))?,
        fanout: merge_hops(rounds.iter().map(|r| r.fanout.as_slice()))?,
        samples,
        dropped,
        sent,
        achieved_hz: rate_over(intervals, span_ns),
        cpu,
        rounds: rounds.len(),
        loadavg: last.loadavg,
    })
}

/// The UDS chain's rounds merged into one [`ChainResult`] of the same shape: histograms added
/// (end to end, per hop, fan-out), counts, CPU and wall time summed (cores = CPU time over the
/// summed wall time), the achieved rate over the summed measured spans, the flags and-ed; the
/// load and the prefix are the last round's.
fn merge_chain(rounds: Vec<ChainResult>) -> anyhow::Result<ChainResult> {
    let per_hop = merge_hops(rounds.iter().map(|r| r.per_hop_ns.as_slice()))?;
    let fanout = merge_hops(rounds.iter().map(|r| r.fanout_ns.as_slice()))?;
    // Each round's achieved rate is (samples − 1) / its span: recover the spans.
    let (mut intervals, mut span_s) = (0u64, 0f64);
    for r in &rounds {
        let gaps = r.samples.saturating_sub(1);
        if r.achieved_rate_hz > 0.0 {
            intervals += gaps;
            span_s += gaps as f64 / r.achieved_rate_hz;
        }
    }
    let mut it = rounds.into_iter();
    let Some(mut m) = it.next() else {
        bail!("no UDS rounds");
    };
    for r in it {
        m.samples += r.samples;
        m.dropped += r.dropped;
        m.sent += r.sent;
        m.e2e_histogram.add(&r.e2e_histogram)?;
        merge_split(&mut m.e2e_split, r.e2e_split.as_ref())?;
        for p in r.cpu {
            match m.cpu.iter_mut().find(|q| q.name == p.name) {
                Some(q) => q.cpu_ns += p.cpu_ns,
                None => m.cpu.push(p),
            }
        }
        m.in_order &= r.in_order;
        m.stamps_monotonic &= r.stamps_monotonic;
        m.lost_wakeups += r.lost_wakeups;
        m.wall_s += r.wall_s;
        m.loadavg = r.loadavg;
        m.prefix = r.prefix;
    }
    for p in &mut m.cpu {
        p.cores = p.cpu_ns as f64 / m.wall_s.max(1e-9) / 1e9;
    }
    m.e2e_ns = Summary::of(&m.e2e_histogram);
    let split = m.e2e_split.take();
    m.set_split(split);
    m.per_hop_ns = per_hop;
    m.fanout_ns = fanout;
    m.achieved_rate_hz = if span_s > 0.0 {
        intervals as f64 / span_s
    } else {
        0.0
    };
    Ok(m)
}

/// The floor's one-way latency over every round (histograms added).
fn merge_floor(rounds: &[FloorResult]) -> anyhow::Result<Summary> {
    let mut h = new_histogram();
    for r in rounds {
        h.add(&r.histogram)?;
    }
    Ok(Summary::of(&h))
}

/// What one run measures.
#[derive(Debug, Clone, Copy)]
struct Shape {
    rate: Rate,
    beams: usize,
    subscribers: usize,
    pin: Pin,
    sched: Sched,
}

/// The extra scan subscribers of fan-out 3.
const EXTRA: [&str; 2] = ["recorder", "viewer"];

fn graph_toml(shape: Shape, dir: &Path, capacity: usize) -> String {
    let Shape {
        rate,
        beams,
        subscribers,
        pin,
        sched,
    } = shape;
    // A process's placement line (`i`: its place, as in the chain's placement).
    let pinned = |i: usize| match pin.cpu_of(i, 2) {
        Some(c) => format!("cpus = [{c}]\n"),
        None => String::new(),
    };
    // The data path's (`i` ≤ 4): placement and policy, the real-time priority rising along the
    // chain as the UDS chain's (the supervisor and the extra subscribers stay normal).
    let cpus = |i: usize| match (
        sched.rt_priority_of(i),
        sched.slice_us_of(i, STAGES.len() - 1),
    ) {
        (Some(n), _) => format!("{}rt_priority = {n}\n", pinned(i)),
        (None, Some(us)) => format!("{}slice_us = {us}\n", pinned(i)),
        (None, None) => pinned(i),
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
            c = pinned(5 + k),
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
id = "controller"
binary = "lodestar-controller"
subscribes = ["lodestar/orientation/estimate", "lodestar/plan/trajectory", "lodestar/mission/status"]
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

# Started last and at nice 10: an outbox rings its inboxes most urgent first (real-time
# priority, then slice, then nice; registration order among equals), so the command wakes the
# motor bridge before the supervisor.
[[process]]
id = "supervisor"
binary = "lodestar-supervisor"
subscribes = ["lodestar/landmarks/detections", "lodestar/control/wheel_cmd", "lodestar/operator/command"]
publishes = ["lodestar/plan/trajectory", "lodestar/mission/status"]
nice = 10
{s3}"#,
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
        s3 = pinned(3),
        scan_rec = scan_rec.display(),
        motor_rec = motor_rec.display(),
    );
    base + &extra
}

/// Launches the graph once (in `dir`) and measures `duration_s` seconds of its traffic.
fn run_graph(
    exe: &Path,
    bin_dir: &Path,
    dir: &Path,
    shape: Shape,
    duration_s: f64,
) -> anyhow::Result<GraphRound> {
    let hz = shape.rate.hz().unwrap_or(0.0);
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
    let cpu = read(&stats).ok().as_ref().and_then(CpuStats::parse);
    let records: Vec<Vec<u64>> = serde_json::from_value(motor["records"].clone())?;
    // Each link's consumer work per record (absent from an older motor bridge: no split).
    let works: Vec<Vec<u64>> = match motor.get("work_ns") {
        Some(w) => serde_json::from_value(w.clone())?,
        None => Vec::new(),
    };
    let sent: Vec<u64> = serde_json::from_value(scan["source_stamps_ns"].clone())?;
    if records.len() <= WARMUP + 1 {
        bail!(
            "only {} commands reached the motor bridge (log: {})",
            records.len(),
            log.display()
        );
    }
    let mut extra = Vec::new();
    for id in EXTRA.iter().take(shape.subscribers.saturating_sub(1)) {
        let rec = read(&dir.join(format!("{id}.json")))?;
        let pairs: Vec<[u64; 2]> = serde_json::from_value(rec["records"].clone())?;
        extra.push((*id, pairs));
    }
    let window_ns = (duration_s * 1e9) as u64;
    let mut round = measure(&records, &works, &sent, &extra, window_ns)?;
    round.sent = scan["sent"].as_u64().unwrap_or(sent.len() as u64);
    round.cpu = cpu;
    round.loadavg = lodestar_bench::report::loadavg();
    Ok(round)
}

/// Measures one launch from its recordings: `records` = the motor bridge's `[receipt, publish
/// stamps…]` per command, `works` = per command each link's consumer work (index-aligned with
/// `records`; empty or another length: no split), `sent` = the source's publish stamps, `extra`
/// = each extra subscriber's `[published, received]` pairs. The first [`WARMUP`] commands are
/// left out, then the commands whose scan was published within `window_ns` of the first
/// measured one are measured. `sent`, `cpu` and `loadavg` of the result are left for the
/// caller.
fn measure(
    records: &[Vec<u64>],
    works: &[Vec<u64>],
    sent: &[u64],
    extra: &[(&str, Vec<[u64; 2]>)],
    window_ns: u64,
) -> anyhow::Result<GraphRound> {
    let after = records.get(WARMUP..).unwrap_or_default();
    let Some(start) = after.first().and_then(|r| r.get(1)).copied() else {
        bail!("no measured command after the {WARMUP} of the warm-up");
    };
    let end = start.saturating_add(window_ns);
    let n = after
        .iter()
        .take_while(|r| r.get(1).is_some_and(|&s| s <= end))
        .count();
    let measured = &after[..n];
    let hops = measured[0].len() - 1;
    let works = (works.len() == records.len()).then(|| &works[WARMUP..WARMUP + n]);
    let mut breakdown = Breakdown::new(hops);
    for (i, r) in measured.iter().enumerate() {
        let w = works.map_or(&[][..], |w| w[i].as_slice());
        breakdown.add(&r[1..], r[0], w);
    }
    let (first, last) = (start, measured[measured.len() - 1][1]);
    let expected = sent.iter().filter(|&&s| s >= first && s <= last).count() as u64;
    let samples = measured.len() as u64;
    let mut dropped = expected.saturating_sub(samples);
    let names: Vec<&str> = STAGES.iter().copied().take(hops + 1).collect();
    let name = |k: usize| names.get(k).copied().unwrap_or("?").to_string();
    let hop_stats = breakdown.hop_stats(|k| (name(k), name(k + 1)));
    // Fan-out: the extra subscribers' scan published → received, and their drops over the same
    // window.
    let mut fanout = Vec::new();
    for (id, pairs) in extra {
        let mut h = new_histogram();
        let mut got = 0u64;
        for &[sent_ns, recv_ns] in pairs {
            if sent_ns >= first && sent_ns <= last {
                let _ = h.record(recv_ns.saturating_sub(sent_ns));
                got += 1;
            }
        }
        dropped += expected.saturating_sub(got);
        fanout.push(HopStats::new("scan", id, h));
    }
    Ok(GraphRound {
        e2e: breakdown.e2e().clone(),
        split: breakdown.e2e_split().cloned(),
        hops: hop_stats,
        fanout,
        samples,
        dropped,
        sent: 0,
        span_ns: last.saturating_sub(first),
        cpu: None,
        loadavg: [0.0; 3],
    })
}

/// Quantile curves (x = "nines", −log10(1 − q); y = µs, log10) of the end-to-end latencies.
fn plot(g: &GraphRun, uds: Option<&ChainResult>, shape: Shape) -> anyhow::Result<String> {
    let Shape {
        rate,
        beams,
        subscribers,
        pin,
        sched,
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
            "end-to-end latency, {rate}, {beams} beams, {subscribers} subscriber(s), pin {}, sched {}",
            pin.label(),
            sched.label()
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
    uds: Option<&ChainResult>,
    floor: Summary,
    graph_only: bool,
    shape: Shape,
) {
    let hops = g.hops.len() as u64;
    println!("machine: {}", Machine::now());
    println!(
        "lodestar graph: {} samples, {} dropped, {:.1} Hz achieved ({} round{}, pin {}, sched {})",
        g.samples,
        g.dropped,
        g.achieved_hz,
        g.rounds,
        if g.rounds == 1 { "" } else { "s" },
        shape.pin.label(),
        shape.sched.label()
    );
    for h in &g.fanout {
        println!(
            "  fan-out scan → {:<10} p50 {:>8} µs  p99 {:>8} µs",
            h.to,
            us(h.p50),
            us(h.p99)
        );
    }
    for h in &g.hops {
        // The split's p50s (each the median of its own part: they need not add up to the p50).
        let split = match (&h.wakeup_ns, &h.work_ns) {
            (Some(w), Some(k)) => format!(
                "  (wake-up p50 {} µs, work p50 {} µs)",
                us(w.p50),
                us(k.p50)
            ),
            _ => String::new(),
        };
        println!(
            "  hop {:>12} → {:<12} p50 {:>8} µs  p99 {:>8} µs{split}",
            h.from,
            h.to,
            us(h.p50),
            us(h.p99)
        );
    }
    if let Some(c) = &g.cpu {
        let parts: Vec<String> = c
            .cores()
            .into_iter()
            .map(|(name, cores)| format!("{name} {cores:.3}"))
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
    // The end-to-end split: the sum of the wake-ups, and the rest (the stages' work).
    let split_rows = |split: Option<(Summary, Summary)>| {
        if let Some((wake, work)) = split {
            row("  wake-ups", pick(&wake));
            row("  work", pick(&work));
        }
    };
    let g_split = g.split.as_ref().map(Split::summaries);
    row("lodestar", gv);
    split_rows(g_split);
    if graph_only {
        return;
    }
    let ratio_row = |name: &str, a: [u64; 5], b: [u64; 5]| {
        println!(
            "{name:<14}{}",
            a.iter()
                .zip(b)
                .map(|(&a, b)| format!("{:>9}", ratio(a, b)))
                .collect::<String>()
        )
    };
    if let Some(u) = uds {
        let uv = pick(&u.e2e_ns);
        row("uds-bincode", uv);
        split_rows(u.wakeup_ns.zip(u.work_ns));
        ratio_row("lodestar/uds", gv, uv);
        if let (Some((gw, _)), Some(uw)) = (g_split, u.wakeup_ns) {
            ratio_row("  wake-ups", pick(&gw), pick(&uw));
        }
    }
    let fv = pick(&floor).map(|x| x * hops);
    row("hops×floor", fv);
    ratio_row("lodestar/floor", gv, fv);
    if let Some((gw, _)) = g_split {
        ratio_row("  wake-ups", pick(&gw), fv);
    }
}

/// How far the rounds' lodestar/UDS p50 ratios lie apart.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Spread {
    rounds: usize,
    min: f64,
    median: f64,
    max: f64,
}

/// Rounds whose extremes differ by this factor or more disagree: the machine's speed changed
/// between them (this shared VM's does, up to 2× within a minute).
const DISAGREEING_ROUNDS: f64 = 1.5;

/// The spread of the rounds' ratios (`None` where a round had no UDS p50), or `None` for fewer
/// than two rounds with a ratio.
fn round_spread(ratios: &[Option<f64>]) -> Option<Spread> {
    let mut v: Vec<f64> = ratios
        .iter()
        .flatten()
        .copied()
        .filter(|r| r.is_finite())
        .collect();
    if v.len() < 2 {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    Some(Spread {
        rounds: n,
        min: v[0],
        median,
        max: v[n - 1],
    })
}

impl Spread {
    /// Whether the rounds disagree ([`DISAGREEING_ROUNDS`]).
    fn disagrees(&self) -> bool {
        self.min <= 0.0 || self.max / self.min >= DISAGREEING_ROUNDS
    }

    /// The table's line for it, with a warning when the rounds disagree.
    fn describe(&self) -> String {
        let mut line = format!(
            "lodestar/uds p50 per round: {:.2}–{:.2}, median {:.2} ({} rounds)",
            self.min, self.max, self.median, self.rounds
        );
        if self.disagrees() {
            line.push_str(
                "; the rounds disagree (the machine's speed changed during the run): judge by \
                 the median of several runs, or more --rounds",
            );
        }
        line
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn the_rounds_spread_and_when_they_disagree() {
        assert_eq!(round_spread(&[]), None);
        assert_eq!(round_spread(&[Some(1.1)]), None, "one round has no spread");
        assert_eq!(
            round_spread(&[Some(1.1), None]),
            None,
            "nor one with a ratio"
        );
        let s = round_spread(&[Some(1.74), Some(0.84), Some(1.23)]).unwrap();
        assert_eq!(
            s,
            Spread {
                rounds: 3,
                min: 0.84,
                median: 1.23,
                max: 1.74
            }
        );
        assert!(s.disagrees());
        assert_eq!(
            s.describe(),
            "lodestar/uds p50 per round: 0.84–1.74, median 1.23 (3 rounds); the rounds disagree \
             (the machine's speed changed during the run): judge by the median of several \
             runs, or more --rounds"
        );
        // An even count takes the middle two; rounds within 1.5× agree.
        let s = round_spread(&[Some(0.9), None, Some(1.0), Some(1.2), Some(1.1)]).unwrap();
        assert_eq!((s.rounds, s.min, s.max), (4, 0.9, 1.2));
        assert!((s.median - 1.05).abs() < 1e-12);
        assert!(!s.disagrees());
        assert_eq!(
            s.describe(),
            "lodestar/uds p50 per round: 0.90–1.20, median 1.05 (4 rounds)"
        );
        // A non-finite ratio is no ratio.
        assert_eq!(round_spread(&[Some(f64::NAN), Some(1.0)]), None);
    }

    /// Motor-bridge records (`[receipt, 4 publish stamps]`) of `n` commands, the scan of
    /// command *i* published at `t0 + i ms`, hop *k* taking `hop(i, k)` ns; and the source's
    /// stamps: every scan of the commands plus, after each `gap_every`-th, one that no command
    /// came back for (dropped).
    fn launch(
        t0: u64,
        n: usize,
        hop: impl Fn(usize, usize) -> u64,
        gap_every: usize,
    ) -> (Vec<Vec<u64>>, Vec<u64>) {
        let mut records = Vec::new();
        let mut sent = Vec::new();
        for i in 0..n {
            let s0 = t0 + i as u64 * MS;
            let mut stamps = vec![s0];
            for k in 0..4 {
                stamps.push(stamps[k] + hop(i, k));
            }
            let receipt = stamps.pop().unwrap_or(0);
            records.push(std::iter::once(receipt).chain(stamps).collect());
            sent.push(s0);
            if (i + 1) % gap_every == 0 {
                sent.push(s0 + MS / 2);
            }
        }
        (records, sent)
    }

    fn histogram_of(values: impl IntoIterator<Item = u64>) -> Histogram<u64> {
        let mut h = new_histogram();
        for v in values {
            h.record(v).unwrap();
        }
        h
    }

    #[test]
    fn a_round_leaves_out_the_warm_up_and_measures_its_window_only() {
        let (records, sent) = launch(
            1_000 * MS,
            WARMUP + 100,
            |i, k| 1_000 * (k as u64 + 1) + i as u64,
            10,
        );
        // 49 ms after the first measured scan: commands WARMUP..=WARMUP + 49.
        let r = measure(&records, &[], &sent, &[], 49 * MS).unwrap();
        assert_eq!(r.samples, 50);
        assert_eq!(r.span_ns, 49 * MS);
        assert_eq!(r.hops.len(), 4);
        assert_eq!(
            (r.hops[0].from.as_str(), r.hops[3].to.as_str()),
            ("scan", "motor-bridge")
        );
        // Scans 20..=69: the unanswered ones after 29, 39, 49, 59 lie inside, 19's and 69's
        // outside.
        assert_eq!(r.dropped, 4);
        let e2e = (WARMUP..WARMUP + 50).map(|i| 10_000 + 4 * i as u64);
        assert!(r.e2e == histogram_of(e2e), "{:?}", Summary::of(&r.e2e));
        assert!(
            r.hops[2].histogram == histogram_of((WARMUP..WARMUP + 50).map(|i| 3_000 + i as u64))
        );
        // Too few commands after the warm-up.
        assert!(measure(&records[..WARMUP], &[], &sent, &[], MS).is_err());
    }

    /// With each link's consumer work recorded, every hop splits into its wake-up (the hop
    /// minus the work) and the work, per sample; end to end, the wake-ups add up and the work
    /// is the rest. A consumer that was already awake (work longer than the hop) had no
    /// wake-up. Without the works, or merged with a round without them, there is no split.
    #[test]
    fn a_round_splits_each_hop_into_wake_up_and_work() {
        let hop = |i: usize, k: usize| 1_000 * (k as u64 + 1) + i as u64;
        let (records, sent) = launch(1_000 * MS, WARMUP + 50, hop, 1_000);
        // Link k's consumer worked 300·(k + 1) ns, except on link 2 of command WARMUP, where
        // it woke before the sample was published (its work outlasts the hop).
        let works: Vec<Vec<u64>> = (0..records.len())
            .map(|i| {
                (0..4)
                    .map(|k| {
                        if i == WARMUP && k == 2 {
                            9_999_999
                        } else {
                            300 * (k as u64 + 1)
                        }
                    })
                    .collect()
            })
            .collect();
        let r = measure(&records, &works, &sent, &[], 49 * MS).unwrap();
        assert_eq!(r.samples, 50);
        let ids = WARMUP..WARMUP + 50;
        for k in 0..4 {
            let split = r.hops[k].split.as_ref().expect("every work was stamped");
            let work = |i: usize| {
                if i == WARMUP && k == 2 {
                    hop(i, k)
                } else {
                    300 * (k as u64 + 1)
                }
            };
            let wake = |i: usize| (hop(i, k) - work(i)).max(1);
            assert!(
                split.work == histogram_of(ids.clone().map(work)),
                "link {k} work"
            );
            assert!(
                split.wakeup == histogram_of(ids.clone().map(wake)),
                "link {k} wake-up"
            );
            assert_eq!(r.hops[k].wakeup_ns.map(|s| s.count), Some(50));
        }
        let total = r.split.as_ref().unwrap();
        let wake_sum = |i: usize| -> u64 {
            (0..4)
                .map(|k| {
                    if i == WARMUP && k == 2 {
                        0
                    } else {
                        hop(i, k) - 300 * (k as u64 + 1)
                    }
                })
                .sum()
        };
        let e2e = |i: usize| (0..4).map(|k| hop(i, k)).sum::<u64>();
        assert!(total.wakeup == histogram_of(ids.clone().map(wake_sum)));
        assert!(total.work == histogram_of(ids.clone().map(|i| e2e(i) - wake_sum(i))));
        // Works of another length (an older motor bridge): no split, the rest unchanged.
        let plain = measure(&records, &works[1..], &sent, &[], 49 * MS).unwrap();
        assert!(plain.split.is_none() && plain.hops.iter().all(|h| h.split.is_none()));
        assert!(plain.e2e == r.e2e);
        // A work of 0 (a stage that did not stamp it) leaves the run without a split.
        let mut unstamped = works.clone();
        unstamped[WARMUP + 3][1] = 0;
        let u = measure(&records, &unstamped, &sent, &[], 49 * MS).unwrap();
        assert!(u.split.is_none());
        // Two split rounds merge their splits; a split one with an unsplit one has none.
        let again = measure(&records, &works, &sent, &[], 49 * MS).unwrap();
        let both = merge_graph(&[
            measure(&records, &works, &sent, &[], 49 * MS).unwrap(),
            again,
        ])
        .unwrap();
        assert_eq!(both.split.as_ref().map(|s| s.wakeup.len()), Some(100));
        assert_eq!(both.hops[0].wakeup_ns.map(|s| s.count), Some(100));
        let m = merge_graph(&[r, u]).unwrap();
        assert!(m.split.is_none() && m.hops.iter().all(|h| h.wakeup_ns.is_none()));
        let json = m.json(Shape {
            rate: Rate::Hz(1000.0),
            beams: 1024,
            subscribers: 1,
            pin: Pin::Same,
            sched: Sched::Other,
        });
        assert!(
            json.get("wakeup_ns").is_none() && json["per_hop_ns"][0].get("wakeup_ns").is_none()
        );
        let shape = Shape {
            rate: Rate::Hz(1000.0),
            beams: 1024,
            subscribers: 1,
            pin: Pin::Same,
            sched: Sched::Other,
        };
        let j = both.json(shape);
        assert_eq!(j["wakeup_ns"]["count"], 100, "{j}");
        assert_eq!(j["per_hop_ns"][3]["work_ns"]["p50"], 1_200, "{j}");
    }

    #[test]
    fn merged_graph_rounds_add_up() {
        let (rec_a, sent_a) = launch(1_000 * MS, WARMUP + 200, |i, k| 1_000 + (i * k) as u64, 50);
        let (rec_b, sent_b) = launch(9_000 * MS, WARMUP + 100, |i, k| 30_000 + (i + k) as u64, 7);
        let fan = |recs: &[Vec<u64>], every: usize| -> Vec<[u64; 2]> {
            // The recorder saw every `every`-th scan of the commands, 5 µs after it was sent.
            recs.iter()
                .step_by(every)
                .map(|r| [r[1], r[1] + 5_000])
                .collect()
        };
        let extra_a = [("recorder", fan(&rec_a, 1))];
        let extra_b = [("recorder", fan(&rec_b, 2))];
        let mut a = measure(&rec_a, &[], &sent_a, &extra_a, 10_000 * MS).unwrap();
        let mut b = measure(&rec_b, &[], &sent_b, &extra_b, 10_000 * MS).unwrap();
        a.sent = 300;
        b.sent = 150;
        a.cpu = Some(CpuStats {
            wall_s: 2.0,
            procs: vec![("scan".into(), 400 * MS), ("landmarks".into(), 100 * MS)],
        });
        b.cpu = Some(CpuStats {
            wall_s: 3.0,
            procs: vec![("landmarks".into(), 400 * MS), ("scan".into(), 600 * MS)],
        });
        b.loadavg = [1.5, 1.0, 0.5];
        assert_eq!((a.samples, b.samples), (200, 100));
        assert!(a.dropped > 0 && b.dropped > 0);
        let m = merge_graph(&[a, b]).unwrap();
        let (a, b) = (
            measure(&rec_a, &[], &sent_a, &extra_a, 10_000 * MS).unwrap(),
            measure(&rec_b, &[], &sent_b, &extra_b, 10_000 * MS).unwrap(),
        );
        assert_eq!(m.rounds, 2);
        assert_eq!(m.samples, 300);
        assert_eq!(m.dropped, a.dropped + b.dropped);
        assert_eq!(m.sent, 450);
        let mut e2e = a.e2e.clone();
        e2e.add(&b.e2e).unwrap();
        assert!(m.e2e_hist == e2e);
        assert_eq!(m.e2e, Summary::of(&e2e));
        assert_eq!(m.e2e.count, 300);
        // The median lies in round a (200 samples near 1–7 µs), the max in round b (~120 µs).
        assert!(m.e2e.p50 < 20_000 && m.e2e.max > 120_000, "{:?}", m.e2e);
        for (k, h) in m.hops.iter().enumerate() {
            let mut want = a.hops[k].histogram.clone();
            want.add(&b.hops[k].histogram).unwrap();
            assert!(h.histogram == want, "hop {k}");
            assert_eq!(h.p99, want.value_at_quantile(0.99));
            assert_eq!((h.from.as_str(), h.to.as_str()), (STAGES[k], STAGES[k + 1]));
        }
        assert_eq!(m.fanout.len(), 1);
        assert_eq!(m.fanout[0].histogram.len(), 200 + 50);
        // 199 + 99 gaps of 1 ms over 199 + 99 ms.
        assert!(
            (m.achieved_hz - 298.0 / 0.298).abs() < 1e-6,
            "{}",
            m.achieved_hz
        );
        let cpu = m.cpu.as_ref().unwrap();
        assert_eq!(cpu.wall_s, 5.0);
        assert_eq!(
            cpu.procs,
            vec![
                ("scan".to_string(), 1_000 * MS),
                ("landmarks".to_string(), 500 * MS)
            ]
        );
        assert_eq!(cpu.cores(), vec![("scan", 0.2), ("landmarks", 0.1)]);
        let shape = Shape {
            rate: Rate::Hz(1000.0),
            beams: 1024,
            subscribers: 3,
            pin: Pin::Same,
            sched: Sched::Other,
        };
        let j = m.json(shape);
        assert_eq!(j["rounds"], 2);
        assert_eq!(j["samples"], 300);
        assert_eq!(j["e2e_ns"]["count"], 300);
        assert_eq!(j["cpu"][0]["cpu_ns"], 1_000 * MS);
        assert_eq!(j["loadavg"][0], 1.5);
        assert_eq!(j["per_hop_ns"].as_array().map(Vec::len), Some(4));
        // One round merges to itself.
        let one = merge_graph(std::slice::from_ref(&a)).unwrap();
        assert!(one.e2e_hist == a.e2e && one.samples == a.samples && one.cpu.is_none());
    }

    #[test]
    fn rounds_with_other_hops_do_not_merge() {
        let h = |from: &str, to: &str| HopStats::new(from, to, histogram_of([1_000]));
        let a = [h("scan", "landmarks"), h("landmarks", "orientation")];
        let b = [h("scan", "landmarks")];
        let c = [h("scan", "landmarks"), h("landmarks", "controller")];
        assert!(merge_hops([&a[..], &b[..]].into_iter()).is_err());
        assert!(merge_hops([&a[..], &c[..]].into_iter()).is_err());
        let m = merge_hops([&a[..], &a[..]].into_iter()).unwrap();
        assert_eq!(m[1].histogram.len(), 2);
        assert!(merge_hops(std::iter::empty()).unwrap().is_empty());
    }

    fn chain_round(values: &[u64], wall_s: f64, cpu_ns: u64, rate_hz: f64) -> ChainResult {
        let h = histogram_of(values.iter().copied());
        ChainResult {
            transport: "uds-bincode",
            variant: Transport::UdsBincode,
            rate_hz: 1000.0,
            beams: 1024,
            subscribers: 1,
            pin: Pin::Same,
            sched: Sched::Other,
            hops: 1,
            samples: values.len() as u64,
            dropped: 1,
            sent: values.len() as u64 + 21,
            achieved_rate_hz: rate_hz,
            e2e_ns: Summary::of(&h),
            per_hop_ns: vec![HopStats::new("s0", "s1", h.clone())],
            wakeup_ns: None,
            work_ns: None,
            fanout_ns: Vec::new(),
            cpu: vec![lodestar_bench::report::ProcessCpu {
                name: "s0".into(),
                cpu: Some(0),
                cpu_ns,
                cores: cpu_ns as f64 / wall_s / 1e9,
            }],
            in_order: true,
            stamps_monotonic: true,
            lost_wakeups: 0,
            wall_s,
            loadavg: [0.5; 3],
            prefix: format!("p{wall_s}"),
            e2e_histogram: h,
            e2e_split: None,
        }
    }

    #[test]
    fn merged_chain_rounds_add_up_and_keep_the_json_shape() {
        let a = chain_round(&[10_000, 20_000, 30_000], 1.0, 100 * MS, 1000.0);
        let mut b = chain_round(&[50_000; 5], 3.0, 500 * MS, 500.0);
        b.in_order = false;
        let keys = |v: &Value| {
            let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
            k.sort();
            k
        };
        let shape = keys(&serde_json::to_value(&a).unwrap());
        let m = merge_chain(vec![a, b]).unwrap();
        assert_eq!((m.samples, m.dropped, m.sent), (8, 2, 8 + 42));
        assert_eq!(m.e2e_ns.count, 8);
        assert_eq!(m.e2e_ns.p50, m.e2e_histogram.value_at_quantile(0.5));
        assert!(m.e2e_ns.p50 > 40_000);
        assert_eq!(m.per_hop_ns[0].histogram.len(), 8);
        assert_eq!(m.cpu.len(), 1);
        assert_eq!(m.cpu[0].cpu_ns, 600 * MS);
        assert!((m.cpu[0].cores - 0.15).abs() < 1e-12);
        assert_eq!(m.wall_s, 4.0);
        assert!(!m.in_order && m.stamps_monotonic);
        assert_eq!(m.prefix, "p3");
        // 2 + 4 gaps over 2 ms + 8 ms.
        assert!((m.achieved_rate_hz - 600.0).abs() < 1e-9);
        assert_eq!(keys(&serde_json::to_value(&m).unwrap()), shape);
    }

    #[test]
    fn merged_floor_rounds_add_their_histograms() {
        let round = |v: &[u64]| FloorResult {
            mechanism: Mechanism::Futex,
            pin: Pin::Same,
            rate_hz: 1000.0,
            one_way_ns: Summary::default(),
            loadavg: [0.0; 3],
            histogram: histogram_of(v.iter().copied()),
        };
        let s = merge_floor(&[round(&[1_000, 2_000]), round(&[3_000, 4_000, 5_000])]).unwrap();
        assert_eq!(
            s,
            Summary::of(&histogram_of([1_000, 2_000, 3_000, 4_000, 5_000]))
        );
        assert_eq!(merge_floor(&[]).unwrap(), Summary::default());
    }

    fn args() -> BenchArgs {
        BenchArgs {
            rate: "1000".into(),
            duration: 1.0,
            rounds: 3,
            beams: 1024,
            pin: "same".into(),
            sched: "other".into(),
            json: false,
            subscribers: 1,
            graph_only: false,
            bin_dir: None,
            out: None,
        }
    }

    #[test]
    fn zero_rounds_is_a_usage_error() {
        let code = run(BenchArgs {
            rounds: 0,
            ..args()
        })
        .unwrap();
        assert_eq!(code, ExitCode::from(super::super::args::EXIT_USAGE));
    }

    #[test]
    fn an_unknown_policy_is_a_usage_error() {
        let code = run(BenchArgs {
            sched: "rr".into(),
            ..args()
        })
        .unwrap();
        assert_eq!(code, ExitCode::from(super::super::args::EXIT_USAGE));
    }

    /// Under `fifo` the graph's data path gets the chain's priorities (rising from the source,
    /// as `Sched::rt_priority_of` gives the UDS chain's stages), under `slices` the chain's
    /// slices (shortening from the source), and the supervisor and the extra subscribers
    /// neither; under `other` nobody has one.
    #[test]
    fn the_generated_graph_carries_the_policy_of_the_data_path_only() {
        let values = |sched: Sched, key: &str| -> Vec<(String, Option<i64>)> {
            let shape = Shape {
                rate: Rate::Hz(1000.0),
                beams: 1024,
                subscribers: 3,
                pin: Pin::Same,
                sched,
            };
            let text = graph_toml(shape, Path::new("/tmp/x"), 10);
            let t: toml::Table = toml::from_str(&text).expect("generated graph is TOML");
            t["process"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| {
                    (
                        p["id"].as_str().unwrap().to_string(),
                        p.get(key).and_then(|v| v.as_integer()),
                    )
                })
                .collect()
        };
        // Per policy: the key it sets, and its value per data-path stage (in `STAGES` order).
        let cases = [
            (Sched::Fifo, "rt_priority", [10, 11, 12, 13, 14]),
            (Sched::Slices, "slice_us", [700, 550, 400, 250, 100]),
        ];
        for (sched, key, per_stage) in cases {
            let got = values(sched, key);
            assert_eq!(got.len(), 8, "{got:?}");
            for (id, v) in &got {
                let expect = STAGES.iter().position(|s| s == id).map(|k| per_stage[k]);
                assert_eq!(*v, expect, "{sched:?}, {key} of {id}");
            }
            for (k, stage) in STAGES.iter().enumerate() {
                let chain = match sched {
                    Sched::Fifo => sched.rt_priority_of(k).map(i64::from),
                    _ => sched.slice_us_of(k, STAGES.len() - 1).map(i64::from),
                };
                assert_eq!(
                    chain,
                    Some(per_stage[k]),
                    "{stage}: the chain's stage {k} gets the same"
                );
            }
        }
        // Nobody has the other policies' keys.
        for sched in [Sched::Other, Sched::Fifo, Sched::Slices] {
            for key in ["rt_priority", "slice_us"] {
                if !cases.iter().any(|&(s, k, _)| (s, k) == (sched, key)) {
                    assert!(
                        values(sched, key).iter().all(|(_, v)| v.is_none()),
                        "{sched:?}: no {key}"
                    );
                }
            }
        }
    }
}
