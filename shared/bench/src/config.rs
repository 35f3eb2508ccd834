//! What to run: transports, CPU placement, rate, and the validated [`ChainConfig`].

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

/// A configuration value is out of range or unknown.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what}: {why}")]
pub struct ConfigError {
    /// The field or value.
    pub what: String,
    /// What is wrong with it.
    pub why: String,
}

fn bad(what: impl Into<String>, why: impl Into<String>) -> ConfigError {
    ConfigError {
        what: what.into(),
        why: why.into(),
    }
}

/// Where the benchmark's processes run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Pin {
    /// Every process pinned to CPU 0 (`sched_setaffinity`).
    Same,
    /// Consecutive processes on different CPUs (stage `i` on CPU `i % cpus`): every hop crosses.
    Split,
    /// No pinning: the scheduler decides.
    None,
}

impl Pin {
    /// Every placement, in table order.
    pub const ALL: [Pin; 3] = [Pin::Same, Pin::Split, Pin::None];

    /// The CPU of process `index` (0 = the source) under this placement.
    pub fn cpu_of(self, index: usize, cpus: usize) -> Option<usize> {
        match self {
            Pin::Same => Some(0),
            Pin::Split => Some(index % cpus.max(1)),
            Pin::None => None,
        }
    }

    /// `same`, `split` or `none`.
    pub fn label(self) -> &'static str {
        match self {
            Pin::Same => "same",
            Pin::Split => "split",
            Pin::None => "none",
        }
    }
}

impl FromStr for Pin {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "same" => Ok(Pin::Same),
            "split" => Ok(Pin::Split),
            "none" => Ok(Pin::None),
            _ => Err(bad("pin", format!("{s:?} is not same|split|none"))),
        }
    }
}

impl fmt::Display for Pin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

/// The scheduling policy of the pipelines' processes (the same for the graph, the chain and
/// the floor of one run).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sched {
    /// The normal policy (`SCHED_OTHER`), the supervisor at nice 10.
    #[default]
    Other,
    /// `SCHED_FIFO` for the data path, priorities rising along the chain from
    /// [`Sched::FIFO_BASE`] (the source) to the final sink; the supervisor and the extra scan
    /// subscribers stay normal. Each consumer then preempts its producer when woken, and what is
    /// left of the producers' turns runs after the chain. Needs `CAP_SYS_NICE` or an
    /// `RLIMIT_RTPRIO` of at least `FIFO_BASE + hops`.
    Fifo,
    /// The normal policy with EEVDF time slices (`sched_setattr`, Linux 6.12+, no privilege)
    /// shortening along the data path ([`Sched::slice_us_of`]): a shorter slice is an earlier
    /// virtual deadline, so each consumer preempts its producer when woken and runs before the
    /// rest of the producer's turn, as under [`Sched::Fifo`]. The supervisor and the extra scan
    /// subscribers keep the kernel's default slice.
    Slices,
}

impl Sched {
    /// The source's real-time priority under [`Sched::Fifo`].
    pub const FIFO_BASE: i32 = 10;

    /// The final sink's slice under [`Sched::Slices`], µs (the kernel's shortest).
    pub const SLICE_MIN_US: u32 = 100;
    /// How much longer each process's slice is than its consumer's under [`Sched::Slices`], µs.
    pub const SLICE_STEP_US: u32 = 150;

    /// The real-time priority of main-chain process `index` (0 = the source, `hops` = the final
    /// sink), `None` for the normal policies.
    pub fn rt_priority_of(self, index: usize) -> Option<i32> {
        match self {
            Sched::Other | Sched::Slices => None,
            Sched::Fifo => Some(Self::FIFO_BASE + i32::try_from(index).unwrap_or(0).min(80)),
        }
    }

    /// The time slice of main-chain process `index` of a chain of `hops` under
    /// [`Sched::Slices`], µs: [`Sched::SLICE_MIN_US`] at the final sink, [`Sched::SLICE_STEP_US`]
    /// more per process upstream (at 4 hops: 700, 550, 400, 250, 100 µs from the source; the
    /// kernel's default on 2 CPUs is 1400). `None` otherwise.
    pub fn slice_us_of(self, index: usize, hops: usize) -> Option<u32> {
        let above = u32::try_from(hops.saturating_sub(index)).unwrap_or(u32::MAX);
        match self {
            Sched::Slices => Some(
                Self::SLICE_STEP_US
                    .saturating_mul(above)
                    .saturating_add(Self::SLICE_MIN_US)
                    .min(*lodestar_node::sys::SLICE_US_RANGE.end()),
            ),
            Sched::Other | Sched::Fifo => None,
        }
    }

    /// `other`, `fifo` or `slices`.
    pub fn label(self) -> &'static str {
        match self {
            Sched::Other => "other",
            Sched::Fifo => "fifo",
            Sched::Slices => "slices",
        }
    }
}

impl FromStr for Sched {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "other" => Ok(Sched::Other),
            "fifo" => Ok(Sched::Fifo),
            "slices" => Ok(Sched::Slices),
            _ => Err(bad("sched", format!("{s:?} is not other|fifo|slices"))),
        }
    }
}

impl fmt::Display for Sched {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

/// The event (wake-up) implementation of an iceoryx2 service variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IoxEvent {
    /// `ipc::Service`: iceoryx2-cal's `UnixDatagramShmCountingBitSet` (a Unix datagram socket
    /// per listener plus a counting bit set); listeners attach to a WaitSet (with a deadline).
    UnixDatagram,
    /// [`FutexService`](crate::iox::FutexService): iceoryx2-cal's `SemaphoreShmCountingBitSet`
    /// (a process-shared POSIX semaphore = futex); one inbox event per consumer; listeners
    /// cannot join a WaitSet (no file descriptor), so consumers block in `blocking_wait`.
    Semaphore,
    /// [`FutexTimedService`](crate::iox::FutexTimedService): our own futex event
    /// ([`FutexEvent`](crate::futex_event::FutexEvent)), one inbox per consumer; consumers block
    /// in `timed_wait(deadline)` (`FUTEX_WAIT` with a timeout): the watchdog without a WaitSet.
    FutexTimed,
}

/// How samples travel between the processes of a chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum Transport {
    /// bincode over Unix domain stream sockets with length framing, blocking reads.
    UdsBincode,
    /// iceoryx2 publish-subscribe plus events.
    Iceoryx2 {
        /// The event implementation.
        event: IoxEvent,
        /// The event services' `event_id_max_value` (each wait drains this many + 1 counters).
        event_id_max_value: usize,
    },
}

impl Transport {
    /// `ipc::Service` events with iceoryx2's default `event_id_max_value` (255).
    pub const IOX2_DEFAULT: Transport = Transport::Iceoryx2 {
        event: IoxEvent::UnixDatagram,
        event_id_max_value: 255,
    };
    /// `ipc::Service` events with `event_id_max_value(1)` (what lodestar's topics use: id 1 is
    /// "publisher dead").
    pub const IOX2_MAX1: Transport = Transport::Iceoryx2 {
        event: IoxEvent::UnixDatagram,
        event_id_max_value: 1,
    };
    /// `ipc::Service` events with `event_id_max_value(0)`.
    pub const IOX2_MAX0: Transport = Transport::Iceoryx2 {
        event: IoxEvent::UnixDatagram,
        event_id_max_value: 0,
    };
    /// The futex (semaphore) service variant, one inbox per consumer, `event_id_max_value(1)`.
    pub const IOX2_FUTEX: Transport = Transport::Iceoryx2 {
        event: IoxEvent::Semaphore,
        event_id_max_value: 1,
    };

    /// Our own futex event with a blocking deadline, one inbox per consumer,
    /// `event_id_max_value(1)`.
    pub const IOX2_FUTEX_DEADLINE: Transport = Transport::Iceoryx2 {
        event: IoxEvent::FutexTimed,
        event_id_max_value: 1,
    };

    /// Every transport, in table order.
    pub const ALL: [Transport; 6] = [
        Transport::UdsBincode,
        Transport::IOX2_DEFAULT,
        Transport::IOX2_MAX1,
        Transport::IOX2_MAX0,
        Transport::IOX2_FUTEX,
        Transport::IOX2_FUTEX_DEADLINE,
    ];

    /// The family for issue 6's JSON: `"iceoryx2"` or `"uds-bincode"`.
    pub fn family(self) -> &'static str {
        match self {
            Transport::UdsBincode => "uds-bincode",
            Transport::Iceoryx2 { .. } => "iceoryx2",
        }
    }
}

impl fmt::Display for Transport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Transport::UdsBincode => f.write_str("uds-bincode"),
            Transport::Iceoryx2 {
                event: IoxEvent::UnixDatagram,
                event_id_max_value,
            } => write!(f, "iox2-ipc-max{event_id_max_value}"),
            Transport::Iceoryx2 {
                event: IoxEvent::Semaphore,
                event_id_max_value,
            } => write!(f, "iox2-futex-max{event_id_max_value}"),
            Transport::Iceoryx2 {
                event: IoxEvent::FutexTimed,
                event_id_max_value,
            } => write!(f, "iox2-futexdl-max{event_id_max_value}"),
        }
    }
}

impl FromStr for Transport {
    type Err = ConfigError;
    /// `uds-bincode`, `iox2` (= `iox2-ipc-max255`), `iox2-ipc-maxN`, `iox2-futex` (=
    /// `iox2-futex-max1`), `iox2-futex-maxN`, `iox2-futexdl` (= `iox2-futexdl-max1`),
    /// `iox2-futexdl-maxN`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let max = |rest: &str| -> Result<usize, ConfigError> {
            rest.parse::<usize>()
                .ok()
                .filter(|&n| n <= 255)
                .ok_or_else(|| bad("transport", format!("{s:?}: max must be 0..=255")))
        };
        match s {
            "uds-bincode" | "uds" => Ok(Transport::UdsBincode),
            "iox2" | "iceoryx2" => Ok(Transport::IOX2_DEFAULT),
            "iox2-futex" => Ok(Transport::IOX2_FUTEX),
            "iox2-futexdl" => Ok(Transport::IOX2_FUTEX_DEADLINE),
            _ => {
                if let Some(r) = s.strip_prefix("iox2-ipc-max") {
                    Ok(Transport::Iceoryx2 {
                        event: IoxEvent::UnixDatagram,
                        event_id_max_value: max(r)?,
                    })
                } else if let Some(r) = s.strip_prefix("iox2-futex-max") {
                    Ok(Transport::Iceoryx2 {
                        event: IoxEvent::Semaphore,
                        event_id_max_value: max(r)?,
                    })
                } else if let Some(r) = s.strip_prefix("iox2-futexdl-max") {
                    Ok(Transport::Iceoryx2 {
                        event: IoxEvent::FutexTimed,
                        event_id_max_value: max(r)?,
                    })
                } else {
                    Err(bad(
                        "transport",
                        format!(
                            "{s:?} is not uds-bincode | iox2 | iox2-ipc-maxN | iox2-futex[-maxN] | iox2-futexdl[-maxN]"
                        ),
                    ))
                }
            }
        }
    }
}

impl From<Transport> for String {
    fn from(t: Transport) -> String {
        t.to_string()
    }
}

impl TryFrom<String> for Transport {
    type Error = ConfigError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

/// How fast the source publishes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Rate {
    /// A fixed rate, paced by a periodic timer (absolute ticks) in the source only.
    Hz(f64),
    /// Back to back: the next sample as soon as the previous one is sent (iceoryx2 drops the
    /// oldest where a consumer lags; UDS blocks the sender instead).
    Saturation,
}

impl Rate {
    /// The rates of issue 6: the paper's 12.5 Hz, 100 Hz, 1 kHz, saturation.
    pub const ISSUE_6: [Rate; 4] = [
        Rate::Hz(12.5),
        Rate::Hz(100.0),
        Rate::Hz(1000.0),
        Rate::Saturation,
    ];

    /// The rate in Hz, `None` for saturation (issue 6's JSON writes 0 then).
    pub fn hz(self) -> Option<f64> {
        match self {
            Rate::Hz(h) => Some(h),
            Rate::Saturation => None,
        }
    }
}

impl FromStr for Rate {
    type Err = ConfigError;
    /// A number of Hz, or `saturation` / `max`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "saturation" | "max" | "sat" => Ok(Rate::Saturation),
            _ => s
                .parse::<f64>()
                .ok()
                .filter(|h| h.is_finite() && *h > 0.0 && *h <= 1e6)
                .map(Rate::Hz)
                .ok_or_else(|| bad("rate", format!("{s:?} is not 0 < Hz <= 1e6 or saturation"))),
        }
    }
}

impl fmt::Display for Rate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rate::Hz(h) => write!(f, "{h} Hz"),
            Rate::Saturation => f.write_str("saturation"),
        }
    }
}

/// Most hops a chain can have (the header keeps [`lodestar_msgs::MAX_HOPS`] publish stamps).
pub const MAX_CHAIN_HOPS: usize = lodestar_msgs::MAX_HOPS;
/// Most subscribers of the first hop.
pub const MAX_SUBSCRIBERS: usize = 4;

/// One chain benchmark: `hops + 1` processes (source, `hops − 1` relays, a sink) plus
/// `subscribers − 1` extra sinks on the first hop (recorder, viewer) and, with
/// [`ChainConfig::supervisor`], the supervisor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChainConfig {
    /// The transport.
    pub transport: Transport,
    /// Links from the source to the final sink (1..=8); 4 is the graph's
    /// scan → landmarks → orientation → control → motor.
    pub hops: usize,
    /// Beams per scan (1..=2048; issue 6 uses 256, 1024, 2048).
    pub beams: usize,
    /// Subscribers of the first hop (1..=4; issue 6 uses 1 and 3).
    pub subscribers: usize,
    /// Source rate.
    pub rate: Rate,
    /// How long the source publishes (after the warm-up).
    pub duration: Duration,
    /// Samples at saturation (there the duration only bounds the run).
    pub saturation_samples: u64,
    /// Samples sent first and left out of the statistics.
    pub warmup: u64,
    /// CPU placement.
    pub pin: Pin,
    /// Scheduling policy of the chain's processes.
    #[serde(default)]
    pub sched: Sched,
    /// iceoryx2 subscriber buffer (latest value: the oldest is dropped beyond it).
    pub buffer: usize,
    /// The helper binary (`lodestar-bench`); `None`: next to the current executable, then
    /// `$CARGO_BIN_EXE_lodestar-bench`, then `target/{release,debug}/lodestar-bench`.
    pub helper: Option<PathBuf>,
    /// How long a run may take beyond its expected duration before its processes are killed.
    pub grace: Duration,
    /// Run the supervisor too (default): a consumer of the observations and the commands
    /// that runs the supervisor's state machine on each, as the graph's is woken by both. Off
    /// the measured path, but competing for the CPU. Only with `hops >= 4` (it reads links 1
    /// and 3).
    #[serde(default = "default_supervisor")]
    pub supervisor: bool,
}

fn default_supervisor() -> bool {
    true
}

impl Default for ChainConfig {
    fn default() -> Self {
        Self {
            transport: Transport::IOX2_MAX1,
            hops: 4,
            beams: 1024,
            subscribers: 1,
            rate: Rate::Hz(100.0),
            duration: Duration::from_secs(5),
            saturation_samples: 20_000,
            warmup: 20,
            pin: Pin::Same,
            sched: Sched::Other,
            buffer: 2,
            helper: None,
            grace: Duration::from_secs(10),
            supervisor: true,
        }
    }
}

impl ChainConfig {
    /// Checks every field; returns the number of samples the source will send (warm-up
    /// included).
    pub fn validate(&self) -> Result<u64, ConfigError> {
        if !(1..=MAX_CHAIN_HOPS).contains(&self.hops) {
            return Err(bad(
                "hops",
                format!("{} not in 1..={MAX_CHAIN_HOPS}", self.hops),
            ));
        }
        if !(1..=lodestar_msgs::SCAN_MAX_BEAMS).contains(&self.beams) {
            return Err(bad("beams", format!("{} not in 1..=2048", self.beams)));
        }
        if !(1..=MAX_SUBSCRIBERS).contains(&self.subscribers) {
            return Err(bad(
                "subscribers",
                format!("{} not in 1..={MAX_SUBSCRIBERS}", self.subscribers),
            ));
        }
        if !(1..=1024).contains(&self.buffer) {
            return Err(bad("buffer", format!("{} not in 1..=1024", self.buffer)));
        }
        if self.duration.is_zero() || self.duration > Duration::from_secs(3600) {
            return Err(bad("duration", "must be in (0, 1 h]"));
        }
        let measured = match self.rate {
            Rate::Hz(h) if h.is_finite() && h > 0.0 && h <= 1e6 => {
                (self.duration.as_secs_f64() * h).round().max(1.0) as u64
            }
            Rate::Hz(h) => return Err(bad("rate", format!("{h} Hz"))),
            Rate::Saturation => self.saturation_samples.max(1),
        };
        let total = measured.saturating_add(self.warmup);
        if total > 10_000_000 {
            return Err(bad("samples", format!("{total} > 10 000 000")));
        }
        Ok(total)
    }

    /// Whether the run has the supervisor process ([`ChainConfig::supervisor`] and at least
    /// the 4 hops whose links it reads).
    pub fn has_supervisor(&self) -> bool {
        self.supervisor && self.hops >= 4
    }

    /// The expected wall time of the publishing phase.
    pub fn expected_duration(&self) -> Duration {
        match self.rate {
            Rate::Hz(_) => self.duration,
            Rate::Saturation => self.duration.min(Duration::from_secs(60)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The policies parse and print back; slices shorten by a step per process along the
    /// chain down to the kernel's shortest at the final sink, within the kernel's range; the
    /// real-time priorities rise; each policy has only its own.
    #[test]
    fn policies_parse_and_give_their_own_parameters_only() {
        for s in [Sched::Other, Sched::Fifo, Sched::Slices] {
            assert_eq!(s.label().parse::<Sched>().unwrap(), s);
        }
        assert!("rr".parse::<Sched>().is_err());
        let slices: Vec<_> = (0..=4).map(|i| Sched::Slices.slice_us_of(i, 4)).collect();
        assert_eq!(
            slices,
            [Some(700), Some(550), Some(400), Some(250), Some(100)]
        );
        assert_eq!(
            (
                Sched::Slices.slice_us_of(0, 1),
                Sched::Slices.slice_us_of(1, 1)
            ),
            (Some(250), Some(100)),
            "the floor: a one-hop chain"
        );
        let range = lodestar_node::sys::SLICE_US_RANGE;
        assert_eq!(Sched::Slices.slice_us_of(0, 10_000), Some(*range.end()));
        assert!(slices.iter().flatten().all(|us| range.contains(us)));
        for i in 0..=4 {
            assert_eq!(Sched::Slices.rt_priority_of(i), None);
            assert_eq!(Sched::Other.rt_priority_of(i), None);
            assert_eq!(Sched::Other.slice_us_of(i, 4), None);
            assert_eq!(Sched::Fifo.slice_us_of(i, 4), None);
            assert_eq!(Sched::Fifo.rt_priority_of(i), Some(10 + i as i32));
        }
    }

    #[test]
    fn transports_parse_and_print_back() {
        for t in Transport::ALL {
            assert_eq!(t.to_string().parse::<Transport>().unwrap(), t);
        }
        assert_eq!(
            "iox2".parse::<Transport>().unwrap(),
            Transport::IOX2_DEFAULT
        );
        assert!("iox2-ipc-max999".parse::<Transport>().is_err());
        assert!("tcp".parse::<Transport>().is_err());
        let json = serde_json::to_string(&Transport::IOX2_FUTEX).unwrap();
        assert_eq!(json, "\"iox2-futex-max1\"");
        assert_eq!(
            serde_json::from_str::<Transport>(&json).unwrap(),
            Transport::IOX2_FUTEX
        );
    }

    #[test]
    fn rates_and_pins_parse() {
        assert_eq!("12.5".parse::<Rate>().unwrap(), Rate::Hz(12.5));
        assert_eq!("saturation".parse::<Rate>().unwrap(), Rate::Saturation);
        assert!("-3".parse::<Rate>().is_err());
        assert!("nan".parse::<Rate>().is_err());
        assert_eq!("split".parse::<Pin>().unwrap(), Pin::Split);
        assert!("both".parse::<Pin>().is_err());
        assert_eq!(Pin::Split.cpu_of(3, 2), Some(1));
        assert_eq!(Pin::Same.cpu_of(3, 2), Some(0));
        assert_eq!(Pin::None.cpu_of(3, 2), None);
    }

    #[test]
    fn configs_are_validated() {
        let c = ChainConfig::default();
        assert_eq!(c.validate().unwrap(), 500 + 20);
        for bad in [
            ChainConfig {
                hops: 0,
                ..c.clone()
            },
            ChainConfig {
                hops: 9,
                ..c.clone()
            },
            ChainConfig {
                beams: 0,
                ..c.clone()
            },
            ChainConfig {
                beams: 4096,
                ..c.clone()
            },
            ChainConfig {
                subscribers: 0,
                ..c.clone()
            },
            ChainConfig {
                rate: Rate::Hz(f64::NAN),
                ..c.clone()
            },
            ChainConfig {
                duration: Duration::ZERO,
                ..c.clone()
            },
            ChainConfig {
                buffer: 0,
                ..c.clone()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
