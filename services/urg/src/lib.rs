//! # lodestar-urg
//!
//! Scan acquisition from the robot's two Hokuyo URG-04LX (SCIP 2.0, `lodestar_drivers::scip`),
//! publishing the merged omnidirectional sweep on `lodestar/scan/points` — the topic the
//! simulated `lodestar-scan` publishes, so the rest of the graph cannot tell them apart.
//!
//! - **Identity by serial number**: the two ports (`front_port`, `rear_port`) are only places
//!   to look; each unit's scans go to the block of the mount whose serial (`front_serial`,
//!   `rear_serial`) the unit reports in `VV`. Swapped cables change nothing; a unit with an
//!   unknown serial is refused (logged, its scans dropped).
//! - **Threads**: one reader thread per port owns a self-recovering
//!   [`UrgDevice`](lodestar_drivers::scip::UrgDevice) and blocks in its serial reads (start-up,
//!   MD streaming, restart after a timeout, reopen after an unplug). It hands every scan or error
//!   to the WaitSet thread through a channel and rings the process's private wake event
//!   (`lodestar/<id>/device`, on the reader's own iceoryx2 node); the WaitSet thread never
//!   touches a device and never polls.
//! - **Merge** ([`step`]): a sweep is published as soon as every sensor that delivered recently
//!   (within `stale_ms`) has a scan pending, or when a sensor delivers its next scan before the
//!   other one did (the late one is marked missing), or when the wake deadline (`stale_ms`)
//!   passes with a scan pending. A missing unit's block is all invalid with status `Missing`.
//! - **Beams and time**: SCIP error codes become invalid beams (the merger); each sensor's step-0
//!   time is its timestamp mapped to host time (`TimeMapper`), on `CLOCK_MONOTONIC`; the header's
//!   source stamp is the earliest sensor stamp of the sweep.
//!
//! Device paths may start with `{run}` (the run's folder, e.g. where `lodestar-emulators` links
//! its pseudo-terminals). Real time only: a lockstep run is a configuration error.

use iceoryx2::prelude::Node;
use lodestar_algo::laser::Scan as AlgoScan;
use lodestar_algo::profile::RobotProfile;
use lodestar_drivers::scip::{ScanRange, SweepMerger, UrgConfig, UrgDevice, UrgScan};
use lodestar_drivers::transport::open_serial;
use lodestar_msgs::{NodeRole, Scan, SensorStatus, monotonic_now_ns, topics};
use lodestar_node::config::{ConfigError, ServiceConfig, millis, real_time_only};
use lodestar_node::port::{Bell, Doorbell};
use lodestar_node::{Clock, waitloop};
use lodestar_node::{Ctx, Domain, Flow, LoopExit, NodeEnv, NodeError, Outbox, Shutdown, Stamp};
use serde::Deserialize;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The `params` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// Serial port of one unit (the launcher's `--urg-front`); `{run}/…` is in the run's folder.
    #[serde(default = "default_front_port")]
    pub front_port: String,
    /// Serial port of the other unit (`--urg-rear`).
    #[serde(default = "default_rear_port")]
    pub rear_port: String,
    /// Serial number (`SERI` of `VV`) of the unit on the front mount.
    pub front_serial: String,
    /// Serial number of the unit on the rear mount.
    pub rear_serial: String,
    /// Bit rate (irrelevant over USB CDC-ACM).
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// Deadline of a simple command's reply, ms.
    #[serde(default = "default_reply_timeout")]
    pub reply_timeout_ms: u64,
    /// Deadline of the next scan, ms (then the unit is restarted).
    #[serde(default = "default_scan_timeout")]
    pub scan_timeout_ms: u64,
    /// The start-up's quiet period after `QT`, ms (SCIP2.md §2: about 200).
    #[serde(default = "default_quiet")]
    pub quiet_period_ms: u64,
    /// Wait between two recovery attempts of an absent unit, ms.
    #[serde(default = "default_retry")]
    pub retry_ms: u64,
    /// A unit that delivered nothing for this long is not waited for, ms.
    #[serde(default = "default_stale")]
    pub stale_ms: u64,
}

fn default_front_port() -> String {
    "/dev/ttyACM0".into()
}
fn default_rear_port() -> String {
    "/dev/ttyACM1".into()
}
fn default_baud() -> u32 {
    115_200
}
fn default_reply_timeout() -> u64 {
    500
}
fn default_scan_timeout() -> u64 {
    1000
}
fn default_quiet() -> u64 {
    200
}
fn default_retry() -> u64 {
    500
}
fn default_stale() -> u64 {
    250
}

/// The validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// The two ports (order irrelevant), `{run}` resolved.
    pub ports: [String; 2],
    /// `(mount name, serial)` of the profile's mounts.
    pub serials: [(String, String); 2],
    /// Bit rate.
    pub baud: u32,
    /// Session settings.
    pub urg: UrgConfig,
    /// Wait between recovery attempts.
    pub retry: Duration,
    /// A sensor silent this long is not waited for; also the wake deadline.
    pub stale: Duration,
}

/// Resolves a leading `{run}` to the run's folder (the domain root).
pub use lodestar_node::domain::resolve_run_path;

impl ServiceConfig for Config {
    type Raw = RawConfig;

    fn validate(raw: RawConfig, env: &NodeEnv) -> Result<Self, ConfigError> {
        real_time_only(env, "real sensors run in real time only")?;
        for (key, v) in [
            ("front_port", &raw.front_port),
            ("rear_port", &raw.rear_port),
            ("front_serial", &raw.front_serial),
            ("rear_serial", &raw.rear_serial),
        ] {
            if v.trim().is_empty() {
                return Err(ConfigError::invalid(key, "must not be empty"));
            }
        }
        if raw.front_serial == raw.rear_serial {
            return Err(ConfigError::invalid(
                "rear_serial",
                "the two units must have different serial numbers",
            ));
        }
        if raw.front_port == raw.rear_port {
            return Err(ConfigError::invalid("rear_port", "same port as front_port"));
        }
        if raw.baud == 0 {
            return Err(ConfigError::invalid("baud", "must be > 0"));
        }
        let urg = UrgConfig {
            reply_timeout: millis("reply_timeout_ms", raw.reply_timeout_ms)?,
            scan_timeout: millis("scan_timeout_ms", raw.scan_timeout_ms)?,
            quiet_period: millis("quiet_period_ms", raw.quiet_period_ms)?,
            range: Some(ScanRange::URG04LX_FULL),
            ..UrgConfig::default()
        };
        Ok(Config {
            ports: [
                resolve_run_path(&raw.front_port, &env.domain),
                resolve_run_path(&raw.rear_port, &env.domain),
            ],
            serials: [
                ("front".into(), raw.front_serial),
                ("rear".into(), raw.rear_serial),
            ],
            baud: raw.baud,
            urg,
            retry: millis("retry_ms", raw.retry_ms)?,
            stale: millis("stale_ms", raw.stale_ms)?,
        })
    }
}

/// What a reader thread reports.
#[derive(Debug)]
pub enum Report {
    /// A scan read on port `port`.
    Scan {
        /// Index into [`Config::ports`].
        port: usize,
        /// The scan (its serial says which mount).
        scan: UrgScan,
    },
    /// The unit on `port` failed or is absent (recovery goes on).
    Down {
        /// Index into [`Config::ports`].
        port: usize,
        /// Why.
        why: String,
    },
}

/// One input of [`step`].
#[derive(Debug)]
pub enum Input {
    /// A scan for block `block` (the mount its serial belongs to).
    Scan {
        /// Block index (mount order of the profile).
        block: usize,
        /// The scan.
        scan: UrgScan,
    },
    /// The wake deadline passed: flush what is pending.
    Deadline,
}

/// The merge state: the scans waiting for their partner.
#[derive(Debug)]
pub struct State {
    pending: Vec<Option<UrgScan>>,
    last_seen: Vec<Option<Instant>>,
    stale: Duration,
}

impl State {
    /// A state for `blocks` sensors; a sensor silent for `stale` is not waited for.
    pub fn new(blocks: usize, stale: Duration) -> Self {
        Self {
            pending: (0..blocks).map(|_| None).collect(),
            last_seen: vec![None; blocks],
            stale,
        }
    }

    fn take(&mut self) -> Option<Vec<UrgScan>> {
        let out: Vec<UrgScan> = self.pending.iter_mut().filter_map(Option::take).collect();
        (!out.is_empty()).then_some(out)
    }
}

/// The pure step: one input at `now` → the scans of a sweep to publish, if one is complete.
pub fn step(state: &mut State, input: Input, now: Instant) -> Option<Vec<UrgScan>> {
    match input {
        Input::Deadline => state.take(),
        Input::Scan { block, scan } => {
            if block >= state.pending.len() {
                return None;
            }
            // The same sensor again before its partner: the partner is late, publish without it.
            let flushed = if state.pending[block].is_some() {
                state.take()
            } else {
                None
            };
            state.pending[block] = Some(scan);
            state.last_seen[block] = Some(now);
            if flushed.is_some() {
                return flushed;
            }
            let complete = state.pending.iter().zip(&state.last_seen).all(|(p, seen)| {
                p.is_some() || seen.is_none_or(|t| now.saturating_duration_since(t) > state.stale)
            });
            if complete { state.take() } else { None }
        }
    }
}

/// `CLOCK_MONOTONIC` nanoseconds of an `Instant` (both are `CLOCK_MONOTONIC` on Linux; the
/// offset is read now).
pub use lodestar_node::clock::instant_ns;

/// Fills `out` (a zeroed sample in shared memory) from the merged sweep and its scans (block `k`
/// is the unit `block_serials[k]`): beams
/// and geometry from the merger, per sensor the mapped stamp (`stamps_ns[i]` of `scans[i]`), the
/// device stamp, the serial and the status.
pub fn fill_sample(
    out: &mut Scan,
    sweep: &AlgoScan,
    block_serials: &[String],
    scans: &[UrgScan],
    stamps_ns: &[u64],
) {
    out.copy_from_algo(sweep);
    for (k, serial) in block_serials.iter().enumerate() {
        let Some(info) = out.sensors.get_mut(k) else {
            continue;
        };
        info.set_serial(serial);
        match scans.iter().position(|s| &s.serial == serial) {
            Some(i) => {
                info.stamp_ns = stamps_ns.get(i).copied().unwrap_or(0);
                info.device_stamp_ms = scans[i].sensor_time_ms;
                info.status = SensorStatus::Ok.into();
            }
            None => info.status = SensorStatus::Missing.into(),
        }
    }
}

/// What the WaitSet thread last heard from a port (for logging transitions once).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PortState {
    Starting,
    Up,
    Down,
    Refused,
}

/// The reader threads of the ports.
struct Readers {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl Readers {
    fn spawn(ctx: &Ctx, cfg: &Config, wake: &str, tx: Sender<Report>) -> Result<Self, NodeError> {
        let stop = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
        for (k, port) in cfg.ports.iter().enumerate() {
            let job = ReaderJob {
                port_index: k,
                port: port.clone(),
                baud: cfg.baud,
                urg: cfg.urg.clone(),
                retry: cfg.retry,
                domain: ctx.env.domain.clone(),
                node_name: format!("{}-port{k}", ctx.id()),
                wake: wake.to_owned(),
                stop: stop.clone(),
                tx: tx.clone(),
            };
            let ready = ready_tx.clone();
            let t = std::thread::Builder::new()
                .name(format!("urg-port{k}"))
                .spawn(move || job.run(ready))
                .map_err(|e| NodeError::setup("reader thread", e))?;
            threads.push(t);
        }
        let readers = Readers { stop, threads };
        for _ in 0..cfg.ports.len() {
            lodestar_node::thread::await_ready(&ready_rx, "reader thread")?;
        }
        Ok(readers)
    }

    fn stop(self) {
        self.stop.store(true, Ordering::SeqCst);
        for t in self.threads {
            let _ = t.join();
        }
    }
}

struct ReaderJob {
    port_index: usize,
    port: String,
    baud: u32,
    urg: UrgConfig,
    retry: Duration,
    domain: Domain,
    node_name: String,
    wake: String,
    stop: Arc<AtomicBool>,
    tx: Sender<Report>,
}

impl ReaderJob {
    /// The thread: its own iceoryx2 node (ports are per thread) to ring the wake event, then
    /// blocking reads until told to stop.
    fn run(self, ready: Sender<Result<(), String>>) {
        let (_node, bell) = match self.open_bell() {
            Ok(b) => {
                let _ = ready.send(Ok(()));
                b
            }
            Err(e) => {
                let _ = ready.send(Err(e));
                return;
            }
        };
        drop(ready);
        let (path, baud) = (self.port.clone(), self.baud);
        let mut device = UrgDevice::new(
            Box::new(move || open_serial(&path, baud)),
            self.urg.clone(),
            None,
        );
        device.retry_period = self.retry;
        let k = self.port_index;
        while !self.stop.load(Ordering::SeqCst) {
            let report = match device.next_scan() {
                Ok(scan) => Report::Scan { port: k, scan },
                Err(e) => Report::Down {
                    port: k,
                    why: e.to_string(),
                },
            };
            if self.tx.send(report).is_err() {
                break;
            }
            if bell.ring().is_err() {
                tracing::warn!(port = %self.port, "cannot wake the publisher");
            }
        }
        device.stop();
    }

    fn open_bell(&self) -> Result<(Node<lodestar_node::Ipc>, Bell), String> {
        lodestar_node::thread::open_bell(&self.domain, &self.node_name, &self.wake)
    }
}

/// Runs the acquisition until a signal or the shutdown event.
pub fn run(ctx: Ctx, cfg: Config, shutdown: Shutdown) -> Result<LoopExit, NodeError> {
    let profile = RobotProfile::p3dx();
    let assignment: Vec<(&str, &str)> = cfg
        .serials
        .iter()
        .map(|(m, s)| (m.as_str(), s.as_str()))
        .collect();
    let mut merger = SweepMerger::new(&profile.lasers, &assignment, ScanRange::URG04LX_FULL)
        .map_err(|e| NodeError::Env(format!("laser mounts: {e}")))?;
    // The serial of each block (the profile's mount order, the merger's block order).
    let blocks: Vec<String> = profile
        .lasers
        .iter()
        .map(|m| {
            cfg.serials
                .iter()
                .find(|(mount, _)| *mount == m.name)
                .map(|(_, s)| s.clone())
                .unwrap_or_default()
        })
        .collect();
    let block_of = |serial: &str| blocks.iter().position(|s| s == serial);
    let mut out: Outbox<Scan> = ctx.publish(&topics::SCAN, NodeRole::Scan)?;
    let wake = format!("lodestar/{}/device", ctx.id());
    let doorbell = Doorbell::open(&ctx.node, &wake)?;
    let ws = ctx.waitset()?;
    let g = ws
        .attach_deadline(doorbell.listener(), cfg.stale)
        .map_err(|e| NodeError::setup("waitset attachment", e))?;
    let (tx, rx): (Sender<Report>, Receiver<Report>) = mpsc::channel();
    let readers = Readers::spawn(&ctx, &cfg, &wake, tx)?;
    ctx.ready()?;
    tracing::info!(
        ports = ?cfg.ports,
        front = %cfg.serials[0].1,
        rear = %cfg.serials[1].1,
        "acquiring (units identified by serial number)"
    );
    let mut state = State::new(cfg.serials.len(), cfg.stale);
    let mut sweep = AlgoScan::new_boxed();
    let mut ports = [PortState::Starting; 2];
    let clock = &ctx.clock;
    let mut publish = |scans: Vec<UrgScan>, sweep: &mut AlgoScan| -> Result<(), NodeError> {
        let stamps: Vec<u64> = scans.iter().map(|s| instant_ns(s.stamp)).collect();
        let source = stamps
            .iter()
            .copied()
            .min()
            .unwrap_or_else(monotonic_now_ns);
        let refs: Vec<&UrgScan> = scans.iter().collect();
        if let Err(e) = merger.merge(&refs, source as f64 * 1e-9, sweep) {
            tracing::warn!("sweep dropped: {e}");
            return Ok(());
        }
        out.send(Stamp::Source(source), clock.now_ns(), |s| {
            fill_sample(s, sweep, &blocks, &scans, &stamps)
        })?;
        tracing::trace!(sensors = scans.len(), "sweep published");
        Ok(())
    };
    let exit = waitloop::run(&ctx.node, &ws, &shutdown, |id| {
        let now = Instant::now();
        if id.has_missed_deadline(&g) {
            if let Some(scans) = step(&mut state, Input::Deadline, now) {
                publish(scans, &mut sweep)?;
            }
            return Ok(Flow::Continue);
        }
        if !id.has_event_from(&g) {
            return Ok(Flow::Continue);
        }
        doorbell.take()?;
        while let Ok(report) = rx.try_recv() {
            let (port, next) = match &report {
                Report::Scan { port, scan } => match block_of(&scan.serial) {
                    Some(_) => (*port, PortState::Up),
                    None => (*port, PortState::Refused),
                },
                Report::Down { port, .. } => (*port, PortState::Down),
            };
            let Some(slot) = ports.get_mut(port) else {
                continue;
            };
            let name = &cfg.ports[port];
            if *slot != next {
                match &report {
                    Report::Scan { scan, .. } if next == PortState::Up => tracing::info!(
                        port = %name, serial = %scan.serial, "unit acquiring"
                    ),
                    Report::Scan { scan, .. } => tracing::error!(
                        port = %name, serial = %scan.serial,
                        "unit with an unknown serial number: its scans are ignored"
                    ),
                    Report::Down { why, .. } => {
                        tracing::warn!(port = %name, "unit unavailable ({why}); recovering")
                    }
                }
                *slot = next;
            }
            if let Report::Scan { scan, .. } = report
                && let Some(block) = block_of(&scan.serial)
                && let Some(scans) = step(&mut state, Input::Scan { block, scan }, now)
            {
                publish(scans, &mut sweep)?;
            }
        }
        Ok(Flow::Continue)
    });
    readers.stop();
    exit
}

#[cfg(test)]
mod tests {
    use super::*;
    use lodestar_drivers::scip::session::StepGeometry;

    fn scan(serial: &str) -> UrgScan {
        UrgScan {
            serial: serial.into(),
            range: ScanRange::URG04LX_FULL,
            geometry: StepGeometry {
                ares: 1024,
                afrt: 384,
                scan_period_s: 0.1,
            },
            sensor_time_ms: 0,
            stamp: Instant::now(),
            received: Instant::now(),
            readings: Vec::new(),
        }
    }

    fn serials(out: &Option<Vec<UrgScan>>) -> Vec<String> {
        out.iter().flatten().map(|s| s.serial.clone()).collect()
    }

    #[test]
    fn pairs_wait_for_live_partners_only() {
        let ms = Duration::from_millis;
        let t = Instant::now();
        let mut st = State::new(2, ms(250));
        // Nothing heard from the rear yet: the front alone is a sweep.
        let out = step(
            &mut st,
            Input::Scan {
                block: 0,
                scan: scan("F"),
            },
            t,
        );
        assert_eq!(serials(&out), ["F"]);
        // The front is live now: the rear waits for it, then both are a sweep.
        let out = step(
            &mut st,
            Input::Scan {
                block: 1,
                scan: scan("R"),
            },
            t + ms(50),
        );
        assert!(out.is_none());
        let out = step(
            &mut st,
            Input::Scan {
                block: 0,
                scan: scan("F"),
            },
            t + ms(100),
        );
        assert_eq!(serials(&out), ["F", "R"]);
        assert!(
            step(
                &mut st,
                Input::Scan {
                    block: 1,
                    scan: scan("R")
                },
                t + ms(150)
            )
            .is_none()
        );
        let out = step(
            &mut st,
            Input::Scan {
                block: 0,
                scan: scan("F"),
            },
            t + ms(200),
        );
        assert_eq!(serials(&out), ["F", "R"]);
        // The rear goes quiet: the next front scan flushes the previous one alone.
        assert!(
            step(
                &mut st,
                Input::Scan {
                    block: 0,
                    scan: scan("F")
                },
                t + ms(300)
            )
            .is_none()
        );
        let out = step(
            &mut st,
            Input::Scan {
                block: 0,
                scan: scan("F2"),
            },
            t + ms(400),
        );
        assert_eq!(serials(&out), ["F"]);
        // The deadline flushes what waits; later the stale rear is not waited for.
        assert_eq!(
            serials(&step(&mut st, Input::Deadline, t + ms(560))),
            ["F2"]
        );
        let out = step(
            &mut st,
            Input::Scan {
                block: 0,
                scan: scan("F3"),
            },
            t + ms(600),
        );
        assert_eq!(serials(&out), ["F3"]);
        assert!(step(&mut st, Input::Deadline, t + ms(700)).is_none());
        // A corrupt block index is ignored.
        assert!(
            step(
                &mut st,
                Input::Scan {
                    block: 9,
                    scan: scan("X")
                },
                t
            )
            .is_none()
        );
    }
}
