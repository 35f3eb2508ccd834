//! The floor: a raw two-process blocking ping-pong, the cheapest wake-up a hop can have.
//!
//! Two helper processes (`ping`, `pong`) share one memfd page (stamps) and wake each other
//! through either a pair of eventfds (`read`/`write`) or two futex words on the shared page
//! (`FUTEX_WAIT`/`FUTEX_WAKE`, not process-private). Ping stamps and wakes pong; pong stamps its
//! wake-up, stores the one-way time, stamps and wakes ping; ping measures the way back. Both
//! directions go into one one-way histogram.

use crate::config::{Pin, Rate, Sched};
use crate::procs::{ProcError, Procs};
use crate::report::Summary;
use crate::sys::{EventFd, SharedPage, available_cpus, futex_wait, futex_wake, pin_to_cpu};
use core::sync::atomic::{AtomicU32, Ordering};
use hdrhistogram::Histogram;
use lodestar_msgs::monotonic_now_ns;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Duration;

/// The wake-up mechanism of the floor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mechanism {
    /// eventfd `write` / blocking `read`.
    Eventfd,
    /// `FUTEX_WAKE` / `FUTEX_WAIT` on a shared-memory word.
    Futex,
}

impl Mechanism {
    /// Both mechanisms.
    pub const ALL: [Mechanism; 2] = [Mechanism::Eventfd, Mechanism::Futex];
}

impl std::str::FromStr for Mechanism {
    type Err = crate::config::ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "eventfd" => Ok(Mechanism::Eventfd),
            "futex" => Ok(Mechanism::Futex),
            _ => Err(crate::config::ConfigError {
                what: "mechanism".into(),
                why: format!("{s:?} is not eventfd|futex"),
            }),
        }
    }
}

/// A floor measurement to run.
#[derive(Debug, Clone, PartialEq)]
pub struct FloorConfig {
    /// The mechanism.
    pub mechanism: Mechanism,
    /// CPU placement of the two processes.
    pub pin: Pin,
    /// Scheduling policy: under [`Sched::Fifo`] ping and pong take the priorities of a chain's
    /// first two processes (pong preempts ping when woken, as a consumer its producer); under
    /// [`Sched::Slices`] the slices of a one-hop chain.
    pub sched: Sched,
    /// Round trips measured (each gives two one-way samples).
    pub round_trips: u64,
    /// Round trips before measuring.
    pub warmup: u64,
    /// Round-trip rate: [`Rate::Saturation`] = back to back (the hot floor); a rate paces
    /// ping with `clock_nanosleep` to absolute deadlines, so each wake-up starts from the idle
    /// state a chain at that rate sees (the floor to compare that chain with).
    pub rate: Rate,
    /// The helper binary (see [`ChainConfig::helper`](crate::ChainConfig::helper)).
    pub helper: Option<PathBuf>,
}

impl Default for FloorConfig {
    fn default() -> Self {
        Self {
            mechanism: Mechanism::Futex,
            pin: Pin::Same,
            sched: Sched::Other,
            round_trips: 20_000,
            warmup: 200,
            rate: Rate::Saturation,
            helper: None,
        }
    }
}

/// The floor's one-way latency.
#[derive(Debug, Clone, Serialize)]
pub struct FloorResult {
    /// The mechanism.
    pub mechanism: Mechanism,
    /// The placement.
    pub pin: Pin,
    /// Round-trip rate, Hz; 0 = back to back.
    pub rate_hz: f64,
    /// One-way latency, nanoseconds.
    pub one_way_ns: Summary,
    /// 1-, 5- and 15-minute load averages when the run ended.
    pub loadavg: [f64; 3],
    /// The full histogram (for plots).
    #[serde(skip)]
    pub histogram: Histogram<u64>,
}

/// Which side of the ping-pong a helper plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Starts each round trip and records.
    Ping,
    /// Answers.
    Pong,
}

/// A floor helper's instructions (`lodestar-bench node '<json>'`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FloorSpec {
    /// The mechanism.
    pub mechanism: Mechanism,
    /// The side.
    pub side: Side,
    /// Inherited memfd of the shared page.
    pub page_fd: i32,
    /// Inherited eventfds: ping → pong, pong → ping (eventfd mechanism only).
    pub eventfds: Option<(i32, i32)>,
    /// Round trips, warm-up included.
    pub total: u64,
    /// Round trips left out of the record.
    pub warmup: u64,
    /// CPU to pin to.
    pub cpu: Option<usize>,
    /// `SCHED_FIFO` at this priority (`None`: the normal policy).
    #[serde(default)]
    pub rt_priority: Option<i32>,
    /// EEVDF time slice, µs (`None`: the kernel's default).
    #[serde(default)]
    pub slice_us: Option<u32>,
    /// Round trips per second (ping only), `None` = back to back.
    #[serde(default)]
    pub rate_hz: Option<f64>,
    /// Where ping writes its one-way samples (little-endian u64 ns).
    pub out: PathBuf,
}

// Shared page slots.
const AB_WORD: usize = 0;
const AB_STAMP: usize = 1;
const BA_WORD: usize = 2;
const BA_STAMP: usize = 3;
const PONG_MEASURE: usize = 4;

/// One direction's wake-up.
enum Wake<'a> {
    Event(EventFd),
    Futex { word: &'a AtomicU32, seen: u32 },
}

impl Wake<'_> {
    fn signal(&self) -> std::io::Result<()> {
        match self {
            Wake::Event(e) => e.signal(),
            Wake::Futex { word, .. } => {
                word.fetch_add(1, Ordering::SeqCst);
                futex_wake(word, 1)
            }
        }
    }

    fn wait(&mut self) -> std::io::Result<()> {
        match self {
            Wake::Event(e) => e.wait().map(|_| ()),
            Wake::Futex { word, seen } => loop {
                let v = word.load(Ordering::SeqCst);
                if v != *seen {
                    *seen = v;
                    return Ok(());
                }
                futex_wait(word, v)?;
            },
        }
    }
}

/// Runs one floor helper (called by the helper binary).
pub fn run_side(spec: &FloorSpec) -> std::io::Result<()> {
    if let Some(cpu) = spec.cpu {
        pin_to_cpu(cpu)?;
    }
    crate::sys::set_own_policy(spec.rt_priority, spec.slice_us)?;
    let page = SharedPage::from_inherited(spec.page_fd)?;
    let (mut ab, mut ba) = match (spec.mechanism, spec.eventfds) {
        (Mechanism::Eventfd, Some((a, b))) => (
            Wake::Event(EventFd::from_inherited(a)?),
            Wake::Event(EventFd::from_inherited(b)?),
        ),
        (Mechanism::Eventfd, None) => {
            return Err(std::io::Error::other("eventfd floor without eventfds"));
        }
        (Mechanism::Futex, _) => (
            Wake::Futex {
                word: page.u32_slot(AB_WORD),
                seen: 0,
            },
            Wake::Futex {
                word: page.u32_slot(BA_WORD),
                seen: 0,
            },
        ),
    };
    match spec.side {
        Side::Pong => {
            for _ in 0..spec.total {
                ab.wait()?;
                let t = monotonic_now_ns();
                let d = t.saturating_sub(page.u64_slot(AB_STAMP).load(Ordering::SeqCst));
                page.u64_slot(PONG_MEASURE).store(d, Ordering::SeqCst);
                page.u64_slot(BA_STAMP)
                    .store(monotonic_now_ns(), Ordering::SeqCst);
                ba.signal()?;
            }
            Ok(())
        }
        Side::Ping => {
            let n = usize::try_from(spec.total.saturating_sub(spec.warmup) * 2).unwrap_or(0);
            let mut samples: Vec<u64> = Vec::with_capacity(n);
            // Absolute deadlines slept to after each round trip (the timer is armed outside
            // the measured trip): `start + i / rate`.
            let start = monotonic_now_ns();
            let period = spec.rate_hz.map(|h| 1e9 / h);
            for i in 0..spec.total {
                if let Some(p) = period {
                    crate::sys::sleep_until_ns(start + (p * i as f64) as u64);
                }
                page.u64_slot(AB_STAMP)
                    .store(monotonic_now_ns(), Ordering::SeqCst);
                ab.signal()?;
                ba.wait()?;
                let t = monotonic_now_ns();
                let back = t.saturating_sub(page.u64_slot(BA_STAMP).load(Ordering::SeqCst));
                let there = page.u64_slot(PONG_MEASURE).load(Ordering::SeqCst);
                if i >= spec.warmup && samples.len() + 2 <= samples.capacity() {
                    samples.push(there);
                    samples.push(back);
                }
            }
            let bytes: Vec<u8> = samples.iter().flat_map(|v| v.to_le_bytes()).collect();
            std::fs::write(&spec.out, bytes)
        }
    }
}

/// A floor run failed.
#[derive(Debug, thiserror::Error)]
pub enum FloorError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// An OS resource could not be made.
    #[error("floor setup: {0}")]
    Io(#[from] std::io::Error),
    /// The helpers failed.
    #[error(transparent)]
    Proc(#[from] ProcError),
}

/// Measures the floor: spawns ping and pong, returns the one-way distribution.
pub fn run_floor(cfg: &FloorConfig) -> Result<FloorResult, FloorError> {
    if cfg.round_trips == 0 || cfg.round_trips > 10_000_000 {
        return Err(crate::config::ConfigError {
            what: "round_trips".into(),
            why: "must be in 1..=10 000 000".into(),
        }
        .into());
    }
    let helper = crate::chain::resolve_helper(cfg.helper.as_deref())?;
    let page = SharedPage::new_inheritable()?;
    let efds = match cfg.mechanism {
        Mechanism::Eventfd => Some((EventFd::new_inheritable()?, EventFd::new_inheritable()?)),
        Mechanism::Futex => None,
    };
    let out = std::env::temp_dir().join(format!(
        "lodestar-bench-floor-{}-{}.bin",
        std::process::id(),
        monotonic_now_ns()
    ));
    let cpus = available_cpus();
    let total = cfg.round_trips + cfg.warmup;
    let mut procs = Procs::new();
    for (i, side) in [Side::Pong, Side::Ping].into_iter().enumerate() {
        let spec = FloorSpec {
            mechanism: cfg.mechanism,
            side,
            page_fd: page.raw(),
            eventfds: efds.as_ref().map(|(a, b)| (a.raw(), b.raw())),
            total,
            warmup: cfg.warmup,
            cpu: cfg.pin.cpu_of(i, cpus),
            // Ping is the producer (a chain's source), pong its consumer.
            rt_priority: cfg.sched.rt_priority_of(usize::from(side == Side::Pong)),
            slice_us: cfg.sched.slice_us_of(usize::from(side == Side::Pong), 1),
            rate_hz: cfg.rate.hz(),
            out: out.clone(),
        };
        let json =
            serde_json::to_string(&crate::NodeSpec::Floor(spec)).map_err(std::io::Error::other)?;
        procs.spawn(&format!("{side:?}").to_lowercase(), &helper, &json)?;
    }
    // A cross-vCPU round trip is ~70 µs here: allow 1 ms per round trip (plus the pacing)
    // and slack.
    let paced_s = cfg.rate.hz().map_or(0.0, |h| total as f64 / h);
    let timeout = Duration::from_millis(total.saturating_add(10_000))
        + Duration::from_secs_f64(paced_s.min(3600.0));
    let ok = procs.wait_all(timeout, Duration::from_secs(2));
    let failed = procs
        .children()
        .iter()
        .find(|c| !matches!(c.exit, Some(Ok(r)) if r.code == Some(0)));
    if !ok || failed.is_some() {
        let _ = std::fs::remove_file(&out);
        let (name, status) = failed.map_or(("floor".to_string(), "timeout".to_string()), |c| {
            (c.name.clone(), format!("{:?}", c.exit))
        });
        return Err(ProcError::Died {
            name,
            status,
            what: "the ping-pong",
        }
        .into());
    }
    let bytes = std::fs::read(&out);
    let _ = std::fs::remove_file(&out);
    let mut h = crate::report::new_histogram();
    for c in bytes?.chunks_exact(8) {
        let mut b = [0u8; 8];
        b.copy_from_slice(c);
        let _ = h.record(u64::from_le_bytes(b).max(1));
    }
    Ok(FloorResult {
        mechanism: cfg.mechanism,
        pin: cfg.pin,
        rate_hz: cfg.rate.hz().unwrap_or(0.0),
        one_way_ns: Summary::of(&h),
        loadavg: crate::report::loadavg(),
        histogram: h,
    })
}
