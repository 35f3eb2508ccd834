//! [`run_chain`]: starts a chain's processes, runs it, reaps them, cleans up, and turns the
//! sinks' records into histograms.

use crate::config::{ChainConfig, ConfigError, Transport};
use crate::procs::{ProcError, Procs};
use crate::report::{
    Breakdown, ChainResult, HopStats, ProcessCpu, Summary, loadavg, new_histogram,
};
use crate::stage::{Record, StageSpec, stage_name};
use crate::sys::available_cpus;
use core::sync::atomic::{AtomicU64, Ordering};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Where every bench run's folder lives (`<RUN_BASE>/<prefix>/`): the graph's run root, so the
/// launcher's stale-run cleanup also removes crashed bench runs.
pub const RUN_BASE: &str = "/tmp/lodestar";

/// A chain run failed.
#[derive(Debug, thiserror::Error)]
pub enum ChainError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The run folder or a record file.
    #[error("chain run: {0}")]
    Io(#[from] std::io::Error),
    /// A process failed.
    #[error(transparent)]
    Proc(#[from] ProcError),
    /// A stage failed (it exited non-zero or did not report).
    #[error("stage {name} failed: {status}")]
    Stage {
        /// The stage.
        name: String,
        /// How it ended.
        status: String,
    },
}

/// Finds the helper binary: `explicit`, else `lodestar-bench` next to the current executable
/// (or its parent, for test binaries in `deps/`), else `$CARGO_BIN_EXE_lodestar-bench`.
pub fn resolve_helper(explicit: Option<&Path>) -> std::io::Result<PathBuf> {
    if let Some(p) = explicit {
        return if p.is_file() {
            Ok(p.to_path_buf())
        } else {
            Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("helper {} not found", p.display()),
            ))
        };
    }
    let mut candidates = Vec::new();
    if let Ok(exe) = std::env::current_exe() {
        if exe.file_name().is_some_and(|n| n == "lodestar-bench") {
            candidates.push(exe.clone());
        }
        if let Some(dir) = exe.parent() {
            candidates.push(dir.join("lodestar-bench"));
            if let Some(up) = dir.parent() {
                candidates.push(up.join("lodestar-bench"));
            }
        }
    }
    if let Some(p) = option_env!("CARGO_BIN_EXE_lodestar-bench") {
        candidates.push(PathBuf::from(p));
    }
    candidates.into_iter().find(|p| p.is_file()).ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::NotFound,
            "helper binary lodestar-bench not found next to the executable: \
                 build it (cargo build -p lodestar-bench) or set ChainConfig::helper",
        )
    })
}

/// A fresh run prefix, `lodestar_<pid>_bench<n>_` (the launcher's stale-run format).
fn run_prefix() -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("lodestar_{}_bench{n}_", std::process::id())
}

/// Removes everything of a run: `/dev/shm/<prefix>*` (including the `global_mgmt` leftover)
/// and the run folder. Returns the number of `/dev/shm` files removed.
pub fn clean_run(prefix: &str, dir: &Path) -> usize {
    let mut n = 0;
    if let Ok(rd) = std::fs::read_dir("/dev/shm") {
        for e in rd.filter_map(|e| e.ok()) {
            if e.file_name().to_string_lossy().starts_with(prefix)
                && std::fs::remove_file(e.path()).is_ok()
            {
                n += 1;
            }
        }
    }
    let _ = std::fs::remove_dir_all(dir);
    n
}

/// The `/dev/shm` files a prefix still has (tests check that none are left).
pub fn shm_leftovers(prefix: &str) -> Vec<PathBuf> {
    std::fs::read_dir("/dev/shm")
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
                .map(|e| e.path())
                .collect()
        })
        .unwrap_or_default()
}

/// Removes the run on every exit path.
struct RunDir {
    prefix: String,
    dir: PathBuf,
}

impl Drop for RunDir {
    fn drop(&mut self) {
        clean_run(&self.prefix, &self.dir);
    }
}

/// Runs one chain benchmark and returns its latency distributions.
///
/// Starts `hops + subscribers` helper processes (`lodestar-bench node`), plus the supervisor
/// ([`ChainConfig::has_supervisor`]), consumers first, each announcing `ready`; then tells the
/// source to go. The source publishes `samples` scans at the configured rate (warm-up first)
/// and a stop marker; every stage forwards it and exits (the supervisor once it came from both
/// of its producers). Every
/// child is reaped (SIGTERM then SIGKILL after the grace time), the run's `/dev/shm` files and
/// folder are removed, and the sinks' records become hdrhistograms.
pub fn run_chain(cfg: &ChainConfig) -> Result<ChainResult, ChainError> {
    let total = cfg.validate()?;
    let helper = resolve_helper(cfg.helper.as_deref())?;
    let prefix = run_prefix();
    let dir = Path::new(RUN_BASE).join(&prefix);
    let _run = RunDir {
        prefix: prefix.clone(),
        dir: dir.clone(),
    };
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir)?;
    let cpus = available_cpus();

    // Processes in start order: the extra sinks, the supervisor, then the main chain from the
    // sink back to the source, so that every consumer listens before its producer connects.
    let mut specs: Vec<StageSpec> = Vec::new();
    let base = StageSpec {
        transport: cfg.transport,
        hops: cfg.hops,
        index: 0,
        branch: 0,
        subscribers: cfg.subscribers,
        beams: cfg.beams,
        rate_hz: cfg.rate.hz(),
        samples: total,
        cpu: None,
        // Only the main chain runs under the run's policy (below).
        rt_priority: None,
        slice_us: None,
        prefix: prefix.clone(),
        dir: dir.clone(),
        buffer: cfg.buffer,
        with_supervisor: cfg.has_supervisor(),
    };
    for b in 1..cfg.subscribers {
        specs.push(StageSpec {
            index: 1,
            branch: b,
            // Extra sinks sit after the main chain's processes in the placement.
            cpu: cfg.pin.cpu_of(cfg.hops + b, cpus),
            ..base.clone()
        });
    }
    if base.with_supervisor {
        specs.push(StageSpec {
            index: cfg.hops + 1,
            // The graph pins the supervisor with the controller.
            cpu: cfg.pin.cpu_of(3, cpus),
            ..base.clone()
        });
    }
    for i in (0..=cfg.hops).rev() {
        specs.push(StageSpec {
            index: i,
            cpu: cfg.pin.cpu_of(i, cpus),
            rt_priority: cfg.sched.rt_priority_of(i),
            slice_us: cfg.sched.slice_us_of(i, cfg.hops),
            ..base.clone()
        });
    }

    let mut procs = Procs::new();
    let ready_timeout = Duration::from_secs(20);
    let mut source_idx = None;
    for spec in &specs {
        let json = serde_json::to_string(&crate::NodeSpec::Stage(spec.clone()))
            .map_err(std::io::Error::other)?;
        let idx = procs.spawn(&spec.name(), &helper, &json)?;
        procs.wait_ready(idx, ready_timeout)?;
        if spec.is_source() {
            source_idx = Some(idx);
        }
    }
    let Some(source_idx) = source_idx else {
        return Err(ConfigError {
            what: "chain".into(),
            why: "no source".into(),
        }
        .into());
    };
    let started = Instant::now();
    procs.go(source_idx)?;
    let timeout = cfg.expected_duration() + cfg.grace;
    // Sinks end on the stop marker; then the producers, which linger with their ports open
    // until released (see `stage::await_release`), are let go.
    let sinks: Vec<usize> = specs
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_sink())
        .map(|(i, _)| i)
        .collect();
    let sinks_done = procs.wait_exited(&sinks, timeout).is_ok();
    for i in 0..specs.len() {
        procs.release(i);
    }
    let clean = procs.wait_all(Duration::from_secs(5), Duration::from_secs(3)) && sinks_done;
    let wall = started.elapsed();
    let load = loadavg();

    // Every stage must have exited 0 with a report.
    let bad = procs
        .children()
        .iter()
        .position(|c| !(matches!(c.exit, Some(Ok(r)) if r.code == Some(0)) && c.report.is_some()));
    if !clean || bad.is_some() {
        let all: Vec<String> = procs
            .children()
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let got = c.report.as_ref().map_or("no report".to_string(), |r| {
                    format!("sent {} received {}", r.sent, r.received)
                });
                format!("{}: {}, {got}", c.name, procs.status_of(i))
            })
            .collect();
        let i = bad.unwrap_or(0);
        return Err(ChainError::Stage {
            name: procs.children()[i].name.clone(),
            status: format!(
                "{}; all: [{}]",
                if clean {
                    "failed"
                } else {
                    "run timed out, killed"
                },
                all.join("; ")
            ),
        });
    }

    let sent = procs.children()[source_idx]
        .report
        .as_ref()
        .map_or(0, |r| r.sent);
    let mut result = ChainResult {
        transport: cfg.transport.family(),
        variant: cfg.transport,
        rate_hz: cfg.rate.hz().unwrap_or(0.0),
        beams: cfg.beams,
        subscribers: cfg.subscribers,
        pin: cfg.pin,
        sched: cfg.sched,
        hops: cfg.hops,
        samples: 0,
        dropped: 0,
        sent,
        achieved_rate_hz: 0.0,
        e2e_ns: Summary::default(),
        per_hop_ns: Vec::new(),
        wakeup_ns: None,
        work_ns: None,
        fanout_ns: Vec::new(),
        cpu: Vec::new(),
        in_order: true,
        stamps_monotonic: true,
        lost_wakeups: 0,
        wall_s: wall.as_secs_f64(),
        loadavg: load,
        prefix: prefix.clone(),
        e2e_histogram: new_histogram(),
        e2e_split: None,
    };
    for (spec, c) in specs.iter().zip(procs.children()) {
        if let Some(Ok(r)) = c.exit {
            let cpu_ns = r.user_ns + r.system_ns;
            result.cpu.push(ProcessCpu {
                name: c.name.clone(),
                cpu: spec.cpu,
                cpu_ns,
                cores: cpu_ns as f64 / wall.as_secs_f64().max(1e-9) / 1e9,
            });
        }
        let Some(report) = &c.report else { continue };
        result.in_order &= report.in_order;
        result.stamps_monotonic &= report.stamps_monotonic;
        result.lost_wakeups += report.lost_wakeups;
        if !spec.is_recorder() {
            continue;
        }
        result.dropped += sent.saturating_sub(report.received);
        let records = Record::parse_file(&std::fs::read(spec.record_path())?);
        let measured = records.iter().skip(cfg.warmup as usize);
        if spec.branch > 0 {
            let mut h = new_histogram();
            for r in measured {
                if let Some(&h0) = r.hops().first() {
                    let _ = h.record(r.recv_ns.saturating_sub(h0).max(1));
                }
            }
            result
                .fanout_ns
                .push(HopStats::new(&stage_name(cfg.hops, 0, 0), &spec.name(), h));
            continue;
        }
        // The final sink: end to end and per hop, each split into wake-up and work.
        let mut breakdown = Breakdown::new(cfg.hops);
        let (mut first, mut last) = (u64::MAX, 0u64);
        for r in measured {
            if breakdown.add(r.hops(), r.recv_ns, r.link_works()) {
                first = first.min(r.recv_ns);
                last = last.max(r.recv_ns);
            }
        }
        let n = breakdown.samples();
        result.e2e_histogram = breakdown.e2e().clone();
        result.set_split(breakdown.e2e_split().cloned());
        result.samples = n;
        if n > 1 && last > first {
            result.achieved_rate_hz = (n - 1) as f64 / ((last - first) as f64 / 1e9);
        }
        result.e2e_ns = Summary::of(&result.e2e_histogram);
        result.per_hop_ns =
            breakdown.hop_stats(|k| (stage_name(cfg.hops, k, 0), stage_name(cfg.hops, k + 1, 0)));
    }
    drop(procs);
    Ok(result)
}

/// The transports [`run_chain`] can compare, for callers that want all of them.
pub fn all_transports() -> &'static [Transport] {
    &Transport::ALL
}
