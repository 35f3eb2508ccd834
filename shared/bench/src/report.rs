//! Results: percentile summaries of hdrhistograms, per-run results, and issue 6's JSON shape.

use crate::config::{Pin, Transport};
use hdrhistogram::Histogram;
use serde::Serialize;

/// A new latency histogram: 1 ns .. 60 s, 3 significant digits (callers ignore the error of a
/// value beyond 60 s).
pub fn new_histogram() -> Histogram<u64> {
    // Not input dependent: these constant bounds are valid for hdrhistogram 7.
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("constant histogram bounds are valid")
}

/// Percentiles of a latency distribution, nanoseconds (issue 6's `e2e_ns` keys plus extras).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Summary {
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Largest.
    pub max: u64,
    /// Smallest.
    pub min: u64,
    /// Mean.
    pub mean: f64,
    /// Samples.
    pub count: u64,
}

impl Summary {
    /// The summary of `h` (all zero when empty).
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        Self {
            p50: h.value_at_quantile(0.50),
            p90: h.value_at_quantile(0.90),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            max: h.max(),
            min: h.min(),
            mean: h.mean(),
            count: h.len(),
        }
    }
}

/// A latency split in two, per sample: the **wake-up** (from a publish to the return of the
/// consumer's blocking wait: the transport and the scheduler) and the **work** (from that
/// wake-up to the consumer's own publish, or its receipt at a sink: receiving, decoding,
/// computing, publishing). The two add up to the latency of each sample.
#[derive(Debug, Clone)]
pub struct Split {
    /// Wake-ups, ns.
    pub wakeup: Histogram<u64>,
    /// Work, ns.
    pub work: Histogram<u64>,
}

impl Split {
    /// Empty histograms.
    pub fn new() -> Self {
        Self {
            wakeup: new_histogram(),
            work: new_histogram(),
        }
    }

    /// The percentiles of the wake-ups and of the work.
    pub fn summaries(&self) -> (Summary, Summary) {
        (Summary::of(&self.wakeup), Summary::of(&self.work))
    }

    /// Adds `other`'s samples.
    pub fn add(&mut self, other: &Split) -> Result<(), hdrhistogram::AdditionError> {
        self.wakeup.add(&other.wakeup)?;
        self.work.add(&other.work)
    }
}

impl Default for Split {
    fn default() -> Self {
        Self::new()
    }
}

/// One hop's latency (issue 6's `per_hop_ns` entry: `from`, `to`, `p50`, `p99`, plus the rest,
/// and its split into wake-up and work when every stage stamped its work).
#[derive(Debug, Clone, Serialize)]
pub struct HopStats {
    /// Publishing stage.
    pub from: String,
    /// Receiving stage.
    pub to: String,
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Largest.
    pub max: u64,
    /// The publish → the consumer's wake-up part (see [`Split`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wakeup_ns: Option<Summary>,
    /// The consumer's work part (see [`Split`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub work_ns: Option<Summary>,
    /// The histogram (for plots).
    #[serde(skip)]
    pub histogram: Histogram<u64>,
    /// The split's histograms (for merging).
    #[serde(skip)]
    pub split: Option<Split>,
}

impl HopStats {
    /// Stats of `h` for the hop `from` → `to`.
    pub fn new(from: &str, to: &str, h: Histogram<u64>) -> Self {
        let s = Summary::of(&h);
        Self {
            from: from.to_string(),
            to: to.to_string(),
            p50: s.p50,
            p90: s.p90,
            p99: s.p99,
            p999: s.p999,
            max: s.max,
            wakeup_ns: None,
            work_ns: None,
            histogram: h,
            split: None,
        }
    }

    /// With the hop's split into wake-up and work (`None`: not measured).
    pub fn with_split(mut self, split: Option<Split>) -> Self {
        (self.wakeup_ns, self.work_ns) = split.as_ref().map(Split::summaries).unzip();
        self.split = split;
        self
    }
}

/// A chain's latencies accumulated sample by sample from its stamps: end to end, per link,
/// and, while every sample carries every consumer's work, each split into wake-up and work
/// ([`Split`]).
#[derive(Debug, Clone)]
pub struct Breakdown {
    e2e: Histogram<u64>,
    links: Vec<Histogram<u64>>,
    /// Per link, then end to end (`None` once a sample came without the work of each link).
    split: Option<(Vec<Split>, Split)>,
    samples: u64,
}

impl Breakdown {
    /// For a chain of `links` links.
    pub fn new(links: usize) -> Self {
        Self {
            e2e: new_histogram(),
            links: (0..links).map(|_| new_histogram()).collect(),
            split: Some(((0..links).map(|_| Split::new()).collect(), Split::new())),
            samples: 0,
        }
    }

    /// One sample that reached the sink at `receipt`: `stamps` are its publish stamps (the
    /// source's first, one per link), `works[k]` the work of link `k`'s consumer (from its
    /// wake-up to its publish, or to `receipt` for the sink; 0: not measured). A sample with
    /// another number of stamps is left out (`false`). Link `k`'s wake-up is its latency
    /// minus its consumer's work, 0 when the consumer was already awake (it found the sample
    /// while working on an earlier one); the end-to-end wake-up is the sum of the links', the
    /// end-to-end work the rest.
    pub fn add(&mut self, stamps: &[u64], receipt: u64, works: &[u64]) -> bool {
        let n = self.links.len();
        if stamps.len() != n || n == 0 {
            return false;
        }
        self.samples += 1;
        let e2e = receipt.saturating_sub(stamps[0]);
        let _ = self.e2e.record(e2e.max(1));
        let measured = works.len() == n && works.iter().all(|&w| w > 0);
        if !measured {
            self.split = None;
        }
        let mut wake_sum = 0u64;
        for k in 0..n {
            let next = stamps.get(k + 1).copied().unwrap_or(receipt);
            let lat = next.saturating_sub(stamps[k]);
            let _ = self.links[k].record(lat.max(1));
            if let Some((links, _)) = &mut self.split {
                let work = works[k].min(lat);
                let wake = lat - work;
                wake_sum += wake;
                let _ = links[k].wakeup.record(wake.max(1));
                let _ = links[k].work.record(work.max(1));
            }
        }
        if let Some((_, total)) = &mut self.split {
            let _ = total.wakeup.record(wake_sum.max(1));
            let _ = total.work.record(e2e.saturating_sub(wake_sum).max(1));
        }
        true
    }

    /// Samples added.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The end-to-end histogram.
    pub fn e2e(&self) -> &Histogram<u64> {
        &self.e2e
    }

    /// The end-to-end split (`None`: not every sample carried every work).
    pub fn e2e_split(&self) -> Option<&Split> {
        self.split.as_ref().map(|(_, t)| t)
    }

    /// Each link's stats, named by `name(k)` = (from, to).
    pub fn hop_stats(&self, name: impl Fn(usize) -> (String, String)) -> Vec<HopStats> {
        self.links
            .iter()
            .enumerate()
            .map(|(k, h)| {
                let (from, to) = name(k);
                let split = self.split.as_ref().map(|(l, _)| l[k].clone());
                HopStats::new(&from, &to, h.clone()).with_split(split)
            })
            .collect()
    }
}

/// CPU used by one process of a run.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessCpu {
    /// The stage's name.
    pub name: String,
    /// CPU it was pinned to.
    pub cpu: Option<usize>,
    /// User + system CPU time (`wait4` rusage), nanoseconds.
    pub cpu_ns: u64,
    /// `cpu_ns` over the run's wall time (cores).
    pub cores: f64,
}

/// The result of one chain run ([`run_chain`](crate::run_chain)); serialises to one entry of
/// issue 6's `runs` (with extra fields).
#[derive(Debug, Clone, Serialize)]
pub struct ChainResult {
    /// `"iceoryx2"` or `"uds-bincode"`.
    pub transport: &'static str,
    /// The exact variant, e.g. `iox2-ipc-max1`, `iox2-futex-max1`, `uds-bincode`.
    pub variant: Transport,
    /// Source rate, Hz; 0 for saturation.
    pub rate_hz: f64,
    /// Beams per scan.
    pub beams: usize,
    /// Subscribers of the first hop.
    pub subscribers: usize,
    /// CPU placement.
    pub pin: Pin,
    /// Scheduling policy.
    pub sched: crate::config::Sched,
    /// Links of the main chain.
    pub hops: usize,
    /// Samples measured at the final sink (warm-up excluded).
    pub samples: u64,
    /// Samples sent but not received, summed over every sink.
    pub dropped: u64,
    /// Samples the source sent (warm-up included).
    pub sent: u64,
    /// Received samples per second at the final sink over the publishing phase.
    pub achieved_rate_hz: f64,
    /// Scan published → received at the final sink.
    pub e2e_ns: Summary,
    /// Each link of the main chain (publish stamp → next publish stamp, or → receipt).
    pub per_hop_ns: Vec<HopStats>,
    /// The end-to-end wake-ups: the sum of each link's publish → its consumer's wake-up
    /// ([`Split`]; absent when a stage did not stamp its work).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wakeup_ns: Option<Summary>,
    /// The end-to-end work: the rest of the end-to-end latency.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub work_ns: Option<Summary>,
    /// The extra subscribers of the first link (scan published → received).
    pub fanout_ns: Vec<HopStats>,
    /// CPU per process.
    pub cpu: Vec<ProcessCpu>,
    /// Every sink saw strictly increasing sequence numbers and source stamps.
    pub in_order: bool,
    /// Every sample's stamps never went backwards.
    pub stamps_monotonic: bool,
    /// Lost wake-ups seen by the consumers (samples found only when a deadline passed).
    pub lost_wakeups: u64,
    /// Wall time from `go` to the last exit, seconds.
    pub wall_s: f64,
    /// 1-, 5- and 15-minute load averages when the run ended.
    pub loadavg: [f64; 3],
    /// The run's iceoryx2 prefix (its `/dev/shm` files were removed after the run).
    pub prefix: String,
    /// The end-to-end histogram (for plots).
    #[serde(skip)]
    pub e2e_histogram: Histogram<u64>,
    /// The end-to-end split's histograms (for merging).
    #[serde(skip)]
    pub e2e_split: Option<Split>,
}

impl ChainResult {
    /// Sets the end-to-end split and its summaries.
    pub fn set_split(&mut self, split: Option<Split>) {
        (self.wakeup_ns, self.work_ns) = split.as_ref().map(Split::summaries).unzip();
        self.e2e_split = split;
    }
}

/// Issue 6 §4's JSON document: `{"runs": [...], "floor_one_way_ns": {"p50", "p99"}}` (the
/// floor's other percentiles and extra fields ride along).
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// The chain runs.
    pub runs: Vec<ChainResult>,
    /// The floor's one-way latency (the placement of the runs).
    pub floor_one_way_ns: Summary,
    /// What machine and load the numbers come from.
    pub machine: Machine,
}

/// Where the numbers come from.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// CPUs available.
    pub cpus: usize,
    /// The CPU's model name (`/proc/cpuinfo`; empty if unknown): results from two machines
    /// are not comparable, and a VM's host can change between runs.
    pub cpu_model: String,
    /// Whether the kernel runs under a hypervisor (the `hypervisor` CPU flag).
    pub virtualized: bool,
    /// Kernel release (`/proc/sys/kernel/osrelease`).
    pub kernel: String,
    /// `CLOCK_MONOTONIC` at the report, ns (runs are comparable within one report only).
    pub stamp_ns: u64,
    /// Load averages at the report.
    pub loadavg: [f64; 3],
    /// The folder of the running binaries (e.g. `…/target/release`, or `…/target/pgo/release`
    /// for the profile-guided build of `launch/pgo`); empty if unknown.
    pub binaries: String,
}

impl Machine {
    /// This machine now.
    pub fn now() -> Self {
        let (cpu_model, virtualized) =
            cpu_identity(&std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default());
        Self {
            cpus: crate::sys::available_cpus(),
            cpu_model,
            virtualized,
            kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
                .map(|s| s.trim().to_string())
                .unwrap_or_default(),
            stamp_ns: lodestar_msgs::monotonic_now_ns(),
            loadavg: loadavg(),
            binaries: std::env::current_exe()
                .ok()
                .and_then(|p| p.parent().map(|d| d.display().to_string()))
                .unwrap_or_default(),
        }
    }
}

impl std::fmt::Display for Machine {
    /// One line: `AMD EPYC, 2 CPUs, virtualized, Linux 6.18.44, load 0.41`, then the
    /// binaries' folder if known (`, binaries …/target/release`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let model = if self.cpu_model.is_empty() {
            "unknown CPU"
        } else {
            &self.cpu_model
        };
        write!(
            f,
            "{model}, {} CPU{}, {}, Linux {}, load {:.2}",
            self.cpus,
            if self.cpus == 1 { "" } else { "s" },
            if self.virtualized {
                "virtualized"
            } else {
                "bare metal"
            },
            self.kernel,
            self.loadavg[0]
        )?;
        if !self.binaries.is_empty() {
            write!(f, ", binaries {}", self.binaries)?;
        }
        Ok(())
    }
}

/// The first CPU's model name and whether the `hypervisor` flag is set, from the text of
/// `/proc/cpuinfo` (x86 field names; other architectures give an empty model, not virtualized).
pub fn cpu_identity(cpuinfo: &str) -> (String, bool) {
    let field = |name: &str| {
        cpuinfo.lines().find_map(|l| {
            let (k, v) = l.split_once(':')?;
            (k.trim() == name).then(|| v.trim().to_string())
        })
    };
    let model = field("model name").unwrap_or_default();
    let virtualized =
        field("flags").is_some_and(|f| f.split_whitespace().any(|x| x == "hypervisor"));
    (model, virtualized)
}

/// The 1-, 5- and 15-minute load averages (`/proc/loadavg`; zeros if unreadable).
pub fn loadavg() -> [f64; 3] {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut out = [0.0; 3];
    for (o, w) in out.iter_mut().zip(text.split_whitespace()) {
        *o = w.parse().unwrap_or(0.0);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cpu_is_read_from_cpuinfo() {
        let text = "processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC\n\
                    flags\t\t: fpu sse2 hypervisor lahf_lm\n\nprocessor\t: 1\n\
                    model name\t: other\n";
        assert_eq!(cpu_identity(text), ("AMD EPYC".to_string(), true));
        let bare = "model name\t: Intel(R) Xeon(R) Gold 6338 CPU @ 2.00GHz\nflags\t: fpu sse2\n";
        assert_eq!(
            cpu_identity(bare),
            (
                "Intel(R) Xeon(R) Gold 6338 CPU @ 2.00GHz".to_string(),
                false
            )
        );
        // No x86 fields (another architecture), or nothing readable.
        assert_eq!(
            cpu_identity("processor : 0\nBogoMIPS : 50.00\n"),
            (String::new(), false)
        );
        assert_eq!(cpu_identity(""), (String::new(), false));
        // `hypervisor` must be a whole flag.
        assert!(!cpu_identity("flags : fpu nohypervisorx\n").1);
        let m = Machine {
            cpus: 2,
            cpu_model: "AMD EPYC".into(),
            virtualized: true,
            kernel: "6.18.44".into(),
            stamp_ns: 0,
            loadavg: [0.41, 0.0, 0.0],
            binaries: String::new(),
        };
        assert_eq!(
            m.to_string(),
            "AMD EPYC, 2 CPUs, virtualized, Linux 6.18.44, load 0.41"
        );
        let m = Machine {
            binaries: "/src/lodestar/target/pgo/release".into(),
            ..m
        };
        assert_eq!(
            m.to_string(),
            "AMD EPYC, 2 CPUs, virtualized, Linux 6.18.44, load 0.41, \
             binaries /src/lodestar/target/pgo/release"
        );
    }

    #[test]
    fn summaries_of_known_values() {
        let mut h = new_histogram();
        for v in 1..=1000u64 {
            h.record(v * 1000).unwrap();
        }
        let s = Summary::of(&h);
        assert!((499_000..=501_000).contains(&s.p50), "{s:?}");
        assert!((989_000..=991_000).contains(&s.p99), "{s:?}");
        assert!(s.max >= 999_000 && s.count == 1000);
        assert_eq!(Summary::of(&new_histogram()), Summary::default());
        let hop = HopStats::new("scan", "landmarks", h);
        let json = serde_json::to_value(&hop).unwrap();
        assert_eq!(json["from"], "scan");
        assert!(json.get("histogram").is_none());
    }

    #[test]
    fn loadavg_reads_three_numbers() {
        let l = loadavg();
        assert!(l.iter().all(|v| *v >= 0.0));
    }
}
