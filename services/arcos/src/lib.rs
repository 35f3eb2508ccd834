//! # lodestar-arcos
//!
//! The motor bridge of the real base: a Pioneer P3-DX (or MobileSim, or the project's
//! emulator) over ARCOS (`lodestar_drivers::arcos`), on a serial port or `tcp:HOST:PORT`
//! (MobileSim listens on 8101). It takes the place of `lodestar-motor-bridge` **and**
//! `lodestar-sim` in a robot graph:
//! - **in**: the controller's `lodestar/control/wheel_cmd` (v forward, ω counter-clockwise) and
//!   the operator's abort `lodestar/operator/command` (e.g. the launcher when a process died);
//! - **out**: the base's odometry on `lodestar/motor/odometry` (the topic the simulator publishes
//!   it on), one sample per SIP (10 Hz), REP-103 start frame (0 at the first SIP), converted once
//!   here from the driver's odometry; optionally (`laser_pose_from_odometry`, for MobileSim,
//!   which has no Hokuyo) the same pose on `lodestar/sim/ground_truth` so that the laser
//!   simulation `lodestar-scan` casts its rays from where the base believes it is.
//!
//! Safety, as in `lodestar-motor-bridge`:
//! - **stale commands**: no command for `watchdog_periods` control periods (a WaitSet deadline)
//!   → zero velocity, repeated while it lasts; the driver also zeroes a command older than that
//!   by itself (its own command timeout), so a stuck WaitSet thread cannot keep the robot moving;
//! - **abort**: the operator's abort latches `E_STOP` + zero;
//! - **errors**: the driver sends `E_STOP` + zero on any link error, SIP timeout or controller
//!   reset, then reconnects (sync, open, enable, zero) every `retry_ms`; odometry continues;
//! - **shutdown**: on SIGINT/SIGTERM (or the shutdown event) `E_STOP`, zero velocity and `CLOSE`.
//!
//! # Threads
//! A device thread owns the [`ArcosBridge`]; it blocks on one channel that carries the WaitSet
//! thread's requests (applied the moment they arrive) and the wake-ups of the link's reader
//! thread ([`link::SplitLink`]: the only thread that sits in serial or socket reads). It hands
//! each SIP's odometry to the WaitSet thread through a channel and rings the private wake event
//! `lodestar/<id>/device` from its own iceoryx2 node. The WaitSet thread never touches the link
//! and never polls; the device thread's only timeout paces the driver's housekeeping (PULSE
//! every 500 ms on a quiet line, SIP timeout) and the reconnection attempts.

pub mod link;

use iceoryx2::prelude::Node;
use link::SplitLink;
use lodestar_algo::profile::RobotProfile;
use lodestar_drivers::arcos::{
    ArcosBridge, ArcosConfig, ArcosError, Odometry as DeviceOdometry, VelocityMode,
};
use lodestar_drivers::transport::Endpoint;
use lodestar_msgs::{
    CommandMode, GroundTruth, MissionCommand, MissionCommandKind, NodeRole, Odometry, Pose2,
    VelocityCommand, topics,
};
use lodestar_node::config::{ConfigError, ServiceConfig, millis, positive, real_time_only};
use lodestar_node::port::{Bell, Doorbell};
use lodestar_node::{
    Clock, Ctx, Domain, Flow, Inbox, LoopExit, NodeEnv, NodeError, Outbox, Shutdown, Stamp,
    waitloop,
};
use serde::Deserialize;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How velocities are sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RawVelocityMode {
    /// `VEL` + `RVEL` (1 mm/s, 1 °/s).
    #[default]
    VelRvel,
    /// `VEL2` (each wheel, 20 mm/s units on the P3-DX).
    Vel2,
}

/// The `params` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// The base: a serial device (`/dev/ttyS0`, `{run}/…`) or `tcp:HOST:PORT` (the launcher's
    /// `--base`).
    #[serde(default = "default_base")]
    pub base: String,
    /// Bit rate of a serial port (ARCOS connects at 9600).
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// No command for this many control periods → zero velocity.
    #[serde(default = "default_watchdog")]
    pub watchdog_periods: f64,
    /// `vel-rvel` (default) or `vel2`.
    #[serde(default)]
    pub velocity_mode: RawVelocityMode,
    /// Wait for each SYNC reply, ms.
    #[serde(default = "default_1000")]
    pub sync_timeout_ms: u64,
    /// Longest gap between SIPs before the link counts as lost, ms.
    #[serde(default = "default_1000")]
    pub sip_timeout_ms: u64,
    /// TCP connection timeout, ms.
    #[serde(default = "default_1000")]
    pub connect_timeout_ms: u64,
    /// Wait between reconnection attempts, ms.
    #[serde(default = "default_retry")]
    pub retry_ms: u64,
    /// Also publish the odometry pose as `lodestar/sim/ground_truth` (MobileSim: the pose the
    /// laser simulation casts from).
    #[serde(default)]
    pub laser_pose_from_odometry: bool,
}

fn default_base() -> String {
    "/dev/ttyS0".into()
}
fn default_baud() -> u32 {
    9600
}
fn default_watchdog() -> f64 {
    3.0
}
fn default_1000() -> u64 {
    1000
}
fn default_retry() -> u64 {
    500
}

/// The validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// Where the base is (`{run}` resolved).
    pub endpoint: Endpoint,
    /// Staleness limit of the command.
    pub watchdog: Duration,
    /// The driver's settings (the P3-DX profile's factors).
    pub arcos: ArcosConfig,
    /// TCP connection timeout.
    pub connect_timeout: Duration,
    /// Wait between reconnection attempts.
    pub retry: Duration,
    /// Publish the odometry pose as ground truth for the laser simulation.
    pub laser_pose_from_odometry: bool,
    /// The mission's landmark (REP-103 start frame), for that ground truth.
    pub landmark: [f64; 2],
}

/// Resolves a leading `{run}` to the run's folder (the domain root).
pub use lodestar_node::domain::resolve_run_path;

impl ServiceConfig for Config {
    type Raw = RawConfig;

    fn validate(raw: RawConfig, env: &NodeEnv) -> Result<Self, ConfigError> {
        real_time_only(env, "a real base runs in real time only")?;
        if raw.baud == 0 {
            return Err(ConfigError::invalid("baud", "must be > 0"));
        }
        let endpoint = Endpoint::parse(&resolve_run_path(&raw.base, &env.domain), raw.baud)
            .map_err(|e| ConfigError::invalid("base", e.to_string()))?;
        let watchdog = Duration::from_secs_f64(
            positive("watchdog_periods", raw.watchdog_periods)? * env.mission.control_period_s(),
        );
        let mut arcos = ArcosConfig::from_profile(&RobotProfile::p3dx());
        arcos.sync_timeout = millis("sync_timeout_ms", raw.sync_timeout_ms)?;
        arcos.sip_timeout = millis("sip_timeout_ms", raw.sip_timeout_ms)?;
        arcos.command_timeout = watchdog;
        arcos.mode = match raw.velocity_mode {
            RawVelocityMode::VelRvel => VelocityMode::VelRvel,
            RawVelocityMode::Vel2 => VelocityMode::Vel2,
        };
        Ok(Config {
            endpoint,
            watchdog,
            arcos,
            connect_timeout: millis("connect_timeout_ms", raw.connect_timeout_ms)?,
            retry: millis("retry_ms", raw.retry_ms)?,
            laser_pose_from_odometry: raw.laser_pose_from_odometry,
            landmark: env.mission.landmark,
        })
    }
}

/// One input of [`step`].
#[derive(Debug, Clone, Copy)]
pub enum Input<'a> {
    /// A command of the controller.
    Command(&'a VelocityCommand),
    /// The command watchdog fired (no command for `watchdog_periods` periods).
    Stale,
    /// The operator's abort.
    Abort,
}

/// What to ask of the base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Nothing (already stopped for good).
    Nothing,
    /// Command this body velocity (v forward m/s, ω counter-clockwise rad/s).
    Velocity(f64, f64),
    /// Zero velocity.
    Zero,
    /// `E_STOP` and zero velocity.
    EStop,
}

/// The bridge's state: the e-stop latch.
#[derive(Debug, Clone, Copy, Default)]
pub struct State {
    /// Latched by the operator's abort.
    pub estopped: bool,
}

/// The pure step: an input → what to ask of the base.
pub fn step(state: &mut State, input: Input<'_>) -> Action {
    match input {
        _ if state.estopped => Action::Nothing,
        Input::Abort => {
            state.estopped = true;
            Action::EStop
        }
        Input::Stale => Action::Zero,
        Input::Command(c) => {
            let finite = c.v_m_s.is_finite() && c.omega_rad_s.is_finite();
            if finite && c.mode() == Ok(CommandMode::Tracking) {
                Action::Velocity(c.v_m_s, c.omega_rad_s)
            } else {
                Action::Zero
            }
        }
    }
}

/// The odometry sample of one SIP: the driver's REP-103 odometry (start frame = the first SIP's
/// pose) copied into the wire type, the one conversion of this process.
pub fn odometry_sample(o: &DeviceOdometry, out: &mut Odometry) {
    out.pose = Pose2::from(o.pose);
    out.v_m_s = o.v_m_s;
    out.omega_rad_s = o.omega_rad_s;
    out.v_left_m_s = o.left_m_s;
    out.v_right_m_s = o.right_m_s;
}

/// `CLOCK_MONOTONIC` nanoseconds of an `Instant` (both are `CLOCK_MONOTONIC` on Linux).
pub use lodestar_node::clock::instant_ns;

/// What wakes the device thread.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Request {
    /// From the WaitSet thread: do this now.
    Act(Action),
    /// From the WaitSet thread: stop the robot, close, end.
    Shutdown,
    /// From the link's reader thread: bytes arrived (or the link closed).
    Readable,
}

/// What the device thread reports.
#[derive(Debug)]
enum Report {
    Connected(String),
    Odometry(Box<DeviceOdometry>),
    Error(String),
}

struct DeviceThread {
    tx: Sender<Request>,
    thread: Option<JoinHandle<()>>,
}

impl DeviceThread {
    fn spawn(
        ctx: &Ctx,
        cfg: &Config,
        wake: &str,
        reports: Sender<Report>,
    ) -> Result<Self, NodeError> {
        let (tx, rx) = mpsc::channel();
        let self_tx = tx.clone();
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
        let job = DeviceJob {
            cfg: cfg.clone(),
            domain: ctx.env.domain.clone(),
            node_name: format!("{}-device", ctx.id()),
            wake: wake.to_owned(),
        };
        let thread = std::thread::Builder::new()
            .name("arcos-device".into())
            .spawn(move || job.run((self_tx, rx), reports, ready_tx))
            .map_err(|e| NodeError::setup("device thread", e))?;
        let me = DeviceThread {
            tx,
            thread: Some(thread),
        };
        lodestar_node::thread::await_ready(&ready_rx, "device thread")?;
        Ok(me)
    }

    fn request(&self, a: Action) {
        if a != Action::Nothing {
            let _ = self.tx.send(Request::Act(a));
        }
    }

    /// Asks the thread to stop the robot (E_STOP, zero, CLOSE) and waits for it.
    fn stop(self) {
        drop(self);
    }
}

impl Drop for DeviceThread {
    /// Also on an early return or a panic of the WaitSet thread: the robot is stopped.
    fn drop(&mut self) {
        let _ = self.tx.send(Request::Shutdown);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

struct DeviceJob {
    cfg: Config,
    domain: Domain,
    node_name: String,
    wake: String,
}

impl DeviceJob {
    fn open_bell(&self) -> Result<(Node<lodestar_node::Ipc>, Bell), String> {
        lodestar_node::thread::open_bell(&self.domain, &self.node_name, &self.wake)
    }

    fn run(
        self,
        (self_tx, rx): (Sender<Request>, Receiver<Request>),
        tx: Sender<Report>,
        ready: Sender<Result<(), String>>,
    ) {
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
        let endpoint = self.cfg.endpoint.clone();
        let timeout = self.cfg.connect_timeout;
        // Coalesces the reader's wake-ups: one `Readable` in the channel at a time.
        let readable = Arc::new(AtomicBool::new(false));
        let (flag, wake_tx) = (readable.clone(), self_tx);
        let mut bridge: ArcosBridge<SplitLink> = ArcosBridge::new(
            Box::new(move || {
                let (flag, tx) = (flag.clone(), wake_tx.clone());
                SplitLink::open(&endpoint, timeout, move || {
                    if !flag.swap(true, Ordering::SeqCst) {
                        let _ = tx.send(Request::Readable);
                    }
                })
            }),
            self.cfg.arcos.clone(),
        );
        bridge.retry_period = self.cfg.retry;
        let report = |r: Report| {
            let ok = tx.send(r).is_ok();
            let _ = bell.ring();
            ok
        };
        // Blocks on the channel: commands are applied as they come, bytes read as they arrive.
        // The timeout only paces the driver's housekeeping (PULSE, SIP timeout) when the line
        // is quiet, and the reconnection attempts.
        let housekeeping = Duration::from_millis(100);
        let mut next_poll = Instant::now();
        loop {
            let wait = next_poll.saturating_duration_since(Instant::now());
            let due = match rx.recv_timeout(wait) {
                Ok(Request::Shutdown) | Err(mpsc::RecvTimeoutError::Disconnected) => break,
                Ok(Request::Act(a)) => {
                    if bridge.is_connected() && !apply(&mut bridge, a, &report) {
                        break;
                    }
                    Instant::now() >= next_poll
                }
                Ok(Request::Readable) | Err(mpsc::RecvTimeoutError::Timeout) => true,
            };
            if !due {
                continue;
            }
            readable.store(false, Ordering::SeqCst);
            let was = bridge.is_connected();
            // The bytes that arrived (waiting at most 1 ms for the rest of a packet), then the
            // packets already decoded.
            let mut polled = bridge.poll(Duration::from_millis(1));
            let mut alive = true;
            loop {
                if !was && bridge.is_connected() {
                    let who = bridge
                        .session()
                        .map(|s| {
                            let id = s.identity();
                            format!("{} {} {}", id.name, id.class, id.subclass)
                        })
                        .unwrap_or_default();
                    alive &= report(Report::Connected(who));
                }
                match polled {
                    Ok(Some(o)) => alive &= report(Report::Odometry(Box::new(o))),
                    Ok(None) => break,
                    Err(e) => {
                        alive &= report(Report::Error(e.to_string()));
                        break;
                    }
                }
                if !bridge.is_connected() {
                    break;
                }
                polled = bridge.poll(Duration::ZERO);
            }
            if !alive {
                break;
            }
            next_poll = Instant::now()
                + if bridge.is_connected() {
                    housekeeping
                } else {
                    self.cfg.retry
                };
        }
        if let Err(e) = bridge.shutdown() {
            tracing::warn!("stopping the base: {e}");
        }
    }
}

/// Applies one action on a connected bridge; reports a failure. Returns false when the WaitSet
/// thread is gone.
fn apply(bridge: &mut ArcosBridge<SplitLink>, a: Action, report: &impl Fn(Report) -> bool) -> bool {
    let r = match a {
        Action::Velocity(v, w) => bridge.set_velocity(v, w).map(|_| ()),
        Action::Zero => bridge.set_velocity(0.0, 0.0).map(|_| ()),
        Action::EStop => bridge
            .session()
            .map_or(Err(ArcosError::NotConnected), |s| s.stop_motion()),
        Action::Nothing => Ok(()),
    };
    match r {
        Ok(()) => true,
        Err(e) => report(Report::Error(format!("command: {e}"))),
    }
}

/// Runs the bridge until a signal or the shutdown event; always ends with E_STOP, zero and
/// CLOSE.
pub fn run(ctx: Ctx, cfg: Config, shutdown: Shutdown) -> Result<LoopExit, NodeError> {
    let commands: Inbox<VelocityCommand> = ctx.subscribe(&topics::COMMAND)?;
    let operator: Inbox<MissionCommand> = ctx.subscribe(&topics::MISSION_COMMAND)?;
    let mut odometry: Outbox<Odometry> = ctx.publish(&topics::ODOMETRY, NodeRole::Motor)?;
    let mut truth: Option<Outbox<GroundTruth>> = if cfg.laser_pose_from_odometry {
        Some(ctx.publish(&topics::GROUND_TRUTH, NodeRole::Sim)?)
    } else {
        None
    };
    let wake = format!("lodestar/{}/device", ctx.id());
    let doorbell = Doorbell::open(&ctx.node, &wake)?;
    let ws = ctx.waitset()?;
    let attach_err = |e| NodeError::setup("waitset attachment", e);
    let g_cmd = ws
        .attach_deadline(&commands, cfg.watchdog)
        .map_err(attach_err)?;
    let g_op = ws.attach_notification(&operator).map_err(attach_err)?;
    let g_dev = ws
        .attach_notification(doorbell.listener())
        .map_err(attach_err)?;
    let (rtx, rrx) = mpsc::channel();
    let device = DeviceThread::spawn(&ctx, &cfg, &wake, rtx)?;
    ctx.ready()?;
    tracing::info!(base = %cfg.endpoint, watchdog = ?cfg.watchdog, "bridging to ARCOS");
    let mut state = State::default();
    let clock = &ctx.clock;
    let mut first_sip_ns: Option<u64> = None;
    let mut stale = false;
    let exit = waitloop::run(&ctx.node, &ws, &shutdown, |id| {
        if id.has_event_from(&g_op) {
            let mut abort = false;
            operator.for_each(|c| abort |= c.kind() == Ok(MissionCommandKind::Abort))?;
            if abort && !state.estopped {
                tracing::warn!("operator abort: E_STOP (latched)");
            }
            if abort {
                device.request(step(&mut state, Input::Abort));
            }
        }
        if id.has_missed_deadline(&g_cmd) {
            if !stale {
                tracing::warn!("commands stale: zero velocity");
                stale = true;
            }
            device.request(step(&mut state, Input::Stale));
        } else if id.has_event_from(&g_cmd)
            && let Some(c) = commands.latest()?
        {
            stale = false;
            device.request(step(&mut state, Input::Command(&c)));
        }
        if id.has_event_from(&g_dev) {
            doorbell.take()?;
            while let Ok(r) = rrx.try_recv() {
                match r {
                    Report::Connected(who) => tracing::info!(robot = %who, "base connected"),
                    Report::Error(e) => tracing::warn!("base: {e} (robot stopped; reconnecting)"),
                    Report::Odometry(o) => {
                        let source = instant_ns(o.stamp);
                        let t0 = *first_sip_ns.get_or_insert(source);
                        odometry.send(Stamp::Source(source), clock.now_ns(), |s| {
                            odometry_sample(&o, s)
                        })?;
                        if let Some(t) = truth.as_mut() {
                            t.send(Stamp::Source(source), clock.now_ns(), |g| {
                                g.sim_time_ns = source.saturating_sub(t0);
                                g.pose = Pose2::from(o.pose);
                                g.v_m_s = o.v_m_s;
                                g.omega_rad_s = o.omega_rad_s;
                                g.landmark_x_m = cfg.landmark[0];
                                g.landmark_y_m = cfg.landmark[1];
                            })?;
                        }
                    }
                }
            }
        }
        Ok(Flow::Continue)
    });
    device.stop();
    tracing::info!("stopped: E_STOP, zero velocity, CLOSE sent");
    exit
}

#[cfg(test)]
mod tests {
    use super::*;
    use lodestar_msgs::Sample;

    #[test]
    fn tracking_commands_pass_everything_else_stops() {
        let mut s = State::default();
        let mut c = VelocityCommand::ZEROED;
        c.v_m_s = 0.3;
        c.omega_rad_s = -0.2;
        c.mode = CommandMode::Tracking.into();
        assert_eq!(
            step(&mut s, Input::Command(&c)),
            Action::Velocity(0.3, -0.2)
        );
        c.omega_rad_s = f64::NAN;
        assert_eq!(step(&mut s, Input::Command(&c)), Action::Zero);
        c.omega_rad_s = 0.0;
        c.mode = CommandMode::Stopped.into();
        assert_eq!(step(&mut s, Input::Command(&c)), Action::Zero);
        c.mode = 77; // a corrupt peer
        assert_eq!(step(&mut s, Input::Command(&c)), Action::Zero);
        assert_eq!(step(&mut s, Input::Stale), Action::Zero);
        assert_eq!(step(&mut s, Input::Abort), Action::EStop);
        c.mode = CommandMode::Tracking.into();
        assert_eq!(step(&mut s, Input::Command(&c)), Action::Nothing);
        assert_eq!(step(&mut s, Input::Abort), Action::Nothing);
    }

    #[test]
    fn endpoints_and_run_paths_parse() {
        let mut env = NodeEnv::standalone("arcos");
        env.params = serde_json::json!({"base": "tcp:127.0.0.1:8101"});
        let c = Config::from_env(&env).unwrap();
        assert_eq!(c.endpoint.to_string(), "tcp:127.0.0.1:8101");
        assert!((c.watchdog.as_secs_f64() - 0.24).abs() < 1e-9);
        env.params = serde_json::json!({"base": "{run}/base"});
        let c = Config::from_env(&env).unwrap();
        assert!(c.endpoint.to_string().starts_with("/tmp/lodestar/"));
        env.params = serde_json::json!({"base": "tcp:nohost"});
        assert!(Config::from_env(&env).is_err());
        env.params = serde_json::json!({"bogus": 1});
        assert!(Config::from_env(&env).is_err());
        env.params = serde_json::json!({});
        env.lockstep = true;
        assert!(Config::from_env(&env).is_err());
    }
}
