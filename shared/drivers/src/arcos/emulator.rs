//! A Pioneer P3-DX emulator speaking ARCOS (ARCOS.md §2–§6) on TCP (like MobileSim) or on a
//! pseudo-terminal (like the HOST serial port).
//!
//! [`RobotEmulatorCore`] is the pure state machine: it syncs (echoing SYNC0/SYNC1, answering
//! SYNC2 with its identity), opens, obeys the motion commands with acceleration limits,
//! integrates the motion exactly with `lodestar_algo::geometry::integrate` (paper frame; an
//! optional [`Disturbance`] perturbs v and ω first), honours the watchdog (no packet for the
//! watchdog period → the robot stops; it revives to its setpoints when packets come again,
//! §4.1), and produces a SIP every `sip_period`. SIP odometry is the emulated true motion,
//! converted to REP-103 through `lodestar_algo::geometry::frames` and re-origined by `SETO`.
//! [`RobotEmulator`] runs the core on its own thread.

use super::packet::{Command, Decoder, Packet, number};
use super::sip::{FLAG_MOTORS_ENABLED, RobotIdentity, Sip};
use crate::transport::{Link, is_timeout, pty::Pty};
use lodestar_algo::geometry::frames::{Rep103Pose, pose_to_rep103};
use lodestar_algo::geometry::{Pose, integrate};
use lodestar_algo::profile::{ArcosFactors, RobotProfile};
use lodestar_algo::sim::{Disturbance as SimDisturbanceKind, DisturbanceInput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Perturbs the body velocity before integration: `(t_s, v, ω) → (v', ω')`.
pub trait Disturbance: Send {
    /// The disturbed velocity.
    fn apply(&mut self, t_s: f64, v_m_s: f64, omega_rad_s: f64) -> (f64, f64);
}

impl<F: FnMut(f64, f64, f64) -> (f64, f64) + Send> Disturbance for F {
    fn apply(&mut self, t_s: f64, v_m_s: f64, omega_rad_s: f64) -> (f64, f64) {
        self(t_s, v_m_s, omega_rad_s)
    }
}

/// Zero-mean Gaussian noise on v and ω while the robot moves (seeded ChaCha8).
#[derive(Debug, Clone)]
pub struct GaussianDisturbance {
    /// σ of the v noise, m/s.
    pub sigma_v: f64,
    /// σ of the ω noise, rad/s.
    pub sigma_omega: f64,
    rng: ChaCha8Rng,
}

impl GaussianDisturbance {
    /// Noise with the given σ, seeded.
    pub fn new(sigma_v: f64, sigma_omega: f64, seed: u64) -> Self {
        Self {
            sigma_v,
            sigma_omega,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    fn normal(&mut self) -> f64 {
        // Box–Muller.
        let u1: f64 = self.rng.random_range(f64::EPSILON..1.0);
        let u2: f64 = self.rng.random_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

impl Disturbance for GaussianDisturbance {
    fn apply(&mut self, _t: f64, v: f64, w: f64) -> (f64, f64) {
        if v == 0.0 && w == 0.0 {
            return (v, w);
        }
        let (a, b) = (self.normal(), self.normal());
        (v + self.sigma_v * a, w + self.sigma_omega * b)
    }
}

/// The simulator's disturbance models (`lodestar_algo::sim::Disturbance`, paper Section 8.2):
/// `v = v_cmd + on_v·d(t)`, `ω = ω_cmd + on_omega·d(t)`, `d` drawn once per emulator physics
/// step (10 ms by default, so a Gaussian `σ` is per 10 ms step here, per 50 ms in the 20 Hz
/// simulator).
#[derive(Debug, Clone)]
pub struct SimDisturbance {
    kind: SimDisturbanceKind,
    input: DisturbanceInput,
    rng: ChaCha8Rng,
}

impl SimDisturbance {
    /// A disturbance as configured for the simulator; `seed` seeds the random kinds.
    pub fn new(kind: SimDisturbanceKind, input: DisturbanceInput, seed: u64) -> Self {
        Self {
            kind,
            input,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    fn normal(&mut self) -> f64 {
        let u1: f64 = self.rng.random_range(f64::EPSILON..1.0);
        let u2: f64 = self.rng.random_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

impl Disturbance for SimDisturbance {
    fn apply(&mut self, t: f64, v: f64, w: f64) -> (f64, f64) {
        let independent = self.input.independent_draws;
        let (dv, dw) = match self.kind {
            SimDisturbanceKind::None => (0.0, 0.0),
            SimDisturbanceKind::Constant { bias } => (bias, bias),
            SimDisturbanceKind::Periodic {
                amplitude,
                frequency_hz,
            } => {
                let d = amplitude * (std::f64::consts::TAU * frequency_hz * t).sin();
                (d, d)
            }
            SimDisturbanceKind::Gaussian { sigma } => {
                let a = sigma * self.normal();
                (
                    a,
                    if independent {
                        sigma * self.normal()
                    } else {
                        a
                    },
                )
            }
            SimDisturbanceKind::Uniform { half_width } => {
                let a = half_width * self.rng.random_range(-1.0..=1.0);
                let b = half_width * self.rng.random_range(-1.0..=1.0);
                (a, if independent { b } else { a })
            }
        };
        (v + self.input.on_v * dv, w + self.input.on_omega * dw)
    }
}

/// Whether the emulated robot answers the sync.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SyncBehaviour {
    /// Like a robot.
    Normal,
    /// Never answers anything (a robot that never syncs).
    Never,
}

/// What the emulated robot is.
#[derive(Debug, Clone)]
pub struct RobotEmulatorConfig {
    /// The SYNC2 reply.
    pub identity: RobotIdentity,
    /// SIP cycle (100 ms).
    pub sip_period: Duration,
    /// Physics step.
    pub step: Duration,
    /// Watchdog; `None` disables it (MobileSim only warns).
    pub watchdog: Option<Duration>,
    /// Sync behaviour.
    pub sync: SyncBehaviour,
    /// ARCOS conversion factors (SIP units).
    pub factors: ArcosFactors,
    /// Half axle length, m (VEL2 → body velocity, wheel speeds in SIPs).
    pub half_axle_m: f64,
    /// Translational acceleration and deceleration, mm/s².
    pub trans_accel_mm_s2: f64,
    /// Rotational acceleration and deceleration, deg/s².
    pub rot_accel_deg_s2: f64,
    /// Maximum translational velocity (SETV), mm/s.
    pub trans_vel_max_mm_s: f64,
    /// Maximum rotational velocity (SETRV), deg/s.
    pub rot_vel_max_deg_s: f64,
    /// Initial true pose (paper frame; [`Pose::START`] by default).
    pub start: Pose,
}

impl RobotEmulatorConfig {
    /// A P3-DX with the profile's factors.
    pub fn from_profile(p: &RobotProfile) -> Self {
        Self {
            identity: RobotIdentity {
                name: "lodestar-emulator".into(),
                class: "Pioneer".into(),
                subclass: "p3dx-sh".into(),
            },
            sip_period: Duration::from_millis(100),
            step: Duration::from_millis(10),
            watchdog: Some(Duration::from_secs(2)),
            sync: SyncBehaviour::Normal,
            factors: p.arcos,
            half_axle_m: p.base.half_axle_m,
            trans_accel_mm_s2: 300.0,
            rot_accel_deg_s2: 100.0,
            trans_vel_max_mm_s: 1500.0,
            rot_vel_max_deg_s: 300.0,
            start: Pose::START,
        }
    }
}

impl Default for RobotEmulatorConfig {
    fn default() -> Self {
        Self::from_profile(&RobotProfile::p3dx())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    WaitSync,
    Ready,
    Open,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Setpoint {
    VelRvel { v_mm_s: f64, w_deg_s: f64 },
    Vel2 { left_mm_s: f64, right_mm_s: f64 },
}

/// A snapshot of the emulated robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSnapshot {
    /// True pose (paper frame).
    pub pose: Pose,
    /// True pose in REP-103 (start frame).
    pub pose_rep103: Rep103Pose,
    /// Actual forward speed, m/s.
    pub v_m_s: f64,
    /// Actual yaw rate, rad/s.
    pub omega_rad_s: f64,
    /// Motors enabled.
    pub motors_enabled: bool,
    /// A client has opened the connection.
    pub open: bool,
    /// The watchdog has stopped the robot.
    pub watchdog_tripped: bool,
    /// SIPs sent.
    pub sips: u64,
}

/// The emulated robot's state machine.
pub struct RobotEmulatorCore {
    cfg: RobotEmulatorConfig,
    phase: Phase,
    motors: bool,
    setpoint: Setpoint,
    v: f64,
    w: f64,
    pose: Pose,
    origin: Pose,
    last_packet: Duration,
    sim_time: Duration,
    next_sip: Duration,
    disturbance: Option<Box<dyn Disturbance>>,
    log: Vec<Command>,
    sips: u64,
    trans_max: f64,
    rot_max: f64,
}

const ZERO: Setpoint = Setpoint::VelRvel {
    v_mm_s: 0.0,
    w_deg_s: 0.0,
};

impl RobotEmulatorCore {
    /// A robot waiting for a client.
    pub fn new(cfg: RobotEmulatorConfig, disturbance: Option<Box<dyn Disturbance>>) -> Self {
        let start = cfg.start;
        let (trans_max, rot_max) = (cfg.trans_vel_max_mm_s, cfg.rot_vel_max_deg_s);
        Self {
            cfg,
            phase: Phase::WaitSync,
            motors: false,
            setpoint: ZERO,
            v: 0.0,
            w: 0.0,
            pose: start,
            origin: start,
            last_packet: Duration::ZERO,
            sim_time: Duration::ZERO,
            next_sip: Duration::ZERO,
            disturbance,
            log: Vec::new(),
            sips: 0,
            trans_max,
            rot_max,
        }
    }

    /// Takes the commands received since the last call (sync packets included), in order.
    pub fn take_commands(&mut self) -> Vec<Command> {
        std::mem::take(&mut self.log)
    }

    /// The state now.
    pub fn snapshot(&self) -> RobotSnapshot {
        RobotSnapshot {
            pose: self.pose,
            pose_rep103: pose_to_rep103(self.pose),
            v_m_s: self.v,
            omega_rad_s: self.w,
            motors_enabled: self.motors,
            open: self.phase == Phase::Open,
            watchdog_tripped: self.watchdog_tripped(self.sim_time),
            sips: self.sips,
        }
    }

    fn watchdog_tripped(&self, now: Duration) -> bool {
        self.phase == Phase::Open
            && self
                .cfg
                .watchdog
                .is_some_and(|w| now.saturating_sub(self.last_packet) > w)
    }

    /// The client went away: back to the sync wait, motors disabled, setpoints zero.
    pub fn disconnect(&mut self) {
        self.phase = Phase::WaitSync;
        self.motors = false;
        self.setpoint = ZERO;
    }

    /// Handles one client packet received at `now`; returns the reply bytes.
    pub fn on_packet(&mut self, p: &Packet, now: Duration) -> Vec<u8> {
        if self.cfg.sync == SyncBehaviour::Never {
            return Vec::new();
        }
        let Ok(cmd) = Command::decode(p) else {
            return Vec::new();
        };
        self.last_packet = now;
        self.log.push(cmd.clone());
        let echo = |c: &Command| c.encode().unwrap_or_default();
        if self.phase == Phase::Open {
            self.command(&cmd);
            return Vec::new();
        }
        let plain = cmd.arg == super::Arg::None;
        match (self.phase, cmd.number) {
            (_, number::SYNC0) if plain => {
                self.phase = Phase::WaitSync;
                echo(&cmd)
            }
            (Phase::Ready, number::OPEN) => {
                self.phase = Phase::Open;
                self.motors = false;
                self.setpoint = ZERO;
                self.next_sip = now;
                Vec::new()
            }
            (Phase::WaitSync, number::SYNC1) if plain => echo(&cmd),
            (_, number::SYNC2) if plain => {
                self.phase = Phase::Ready;
                self.cfg.identity.packet().encode().unwrap_or_default()
            }
            _ => Vec::new(),
        }
    }

    fn command(&mut self, cmd: &Command) {
        let arg = f64::from(cmd.int_arg().unwrap_or(0));
        let (v_mm_s, w_deg_s) = match self.setpoint {
            Setpoint::VelRvel { v_mm_s, w_deg_s } => (v_mm_s, w_deg_s),
            Setpoint::Vel2 { .. } => (0.0, 0.0),
        };
        match cmd.number {
            number::CLOSE => self.disconnect(),
            number::ENABLE => self.motors = cmd.int_arg().unwrap_or(0) != 0,
            number::VEL => {
                self.setpoint = Setpoint::VelRvel {
                    v_mm_s: arg.clamp(-self.trans_max, self.trans_max),
                    w_deg_s,
                }
            }
            number::RVEL | number::ROTATE => {
                self.setpoint = Setpoint::VelRvel {
                    v_mm_s,
                    w_deg_s: arg.clamp(-self.rot_max, self.rot_max),
                }
            }
            number::VEL2 => {
                if let Some((l, r)) = cmd.vel2_wheels() {
                    let d = self.cfg.factors.vel2_divisor_mm_s;
                    let m = self.trans_max;
                    self.setpoint = Setpoint::Vel2 {
                        left_mm_s: (f64::from(l) * d).clamp(-m, m),
                        right_mm_s: (f64::from(r) * d).clamp(-m, m),
                    };
                }
            }
            number::STOP => self.setpoint = ZERO,
            number::E_STOP => {
                self.setpoint = ZERO;
                self.v = 0.0;
                self.w = 0.0;
            }
            number::SETV if arg > 0.0 => self.trans_max = arg.min(self.cfg.trans_vel_max_mm_s),
            number::SETRV if arg > 0.0 => self.rot_max = arg.min(self.cfg.rot_vel_max_deg_s),
            number::SETO => self.origin = self.pose,
            _ => {} // PULSE, SETA, SETRA, SONAR, CONFIG …: accepted, no effect here.
        }
    }

    fn targets(&self, now: Duration) -> (f64, f64) {
        if !self.motors || self.phase != Phase::Open || self.watchdog_tripped(now) {
            return (0.0, 0.0);
        }
        match self.setpoint {
            Setpoint::VelRvel { v_mm_s, w_deg_s } => (v_mm_s / 1000.0, w_deg_s.to_radians()),
            Setpoint::Vel2 {
                left_mm_s,
                right_mm_s,
            } => (
                (left_mm_s + right_mm_s) / 2000.0,
                (right_mm_s - left_mm_s) / 2000.0 / self.cfg.half_axle_m,
            ),
        }
    }

    /// Advances the simulation to `now`; returns the SIPs that are due.
    pub fn advance(&mut self, now: Duration) -> Vec<u8> {
        let mut out = Vec::new();
        let step = self.cfg.step.max(Duration::from_millis(1));
        // After a long stall, do not replay more than 1 s of physics.
        if now.saturating_sub(self.sim_time) > Duration::from_secs(1) {
            self.sim_time = now - Duration::from_secs(1);
        }
        while self.sim_time.saturating_add(step) <= now {
            let dt = step.as_secs_f64();
            let (vt, wt) = self.targets(self.sim_time);
            if !self.motors {
                self.v = 0.0;
                self.w = 0.0;
            }
            let a = self.cfg.trans_accel_mm_s2 / 1000.0 * dt;
            let ra = self.cfg.rot_accel_deg_s2.to_radians() * dt;
            self.v += (vt - self.v).clamp(-a, a);
            self.w += (wt - self.w).clamp(-ra, ra);
            // Disturbances act only on a powered robot.
            let (v, w) = match self.disturbance.as_mut() {
                Some(d) if self.motors => d.apply(self.sim_time.as_secs_f64(), self.v, self.w),
                _ => (self.v, self.w),
            };
            self.pose = integrate(&self.pose, v, w, dt);
            self.sim_time += step;
            if self.phase == Phase::Open && self.sim_time >= self.next_sip {
                self.next_sip = self.sim_time.saturating_add(self.cfg.sip_period);
                if let Ok(bytes) = self.sip(v, w).packet().and_then(|p| p.encode()) {
                    out.extend_from_slice(&bytes);
                    self.sips += 1;
                }
            }
        }
        out
    }

    /// The SIP of the current state (odometry relative to the SETO origin, REP-103).
    pub fn sip(&self, v: f64, w: f64) -> Sip {
        let f = &self.cfg.factors;
        let p = pose_to_rep103(self.pose);
        let o = pose_to_rep103(self.origin);
        let (s, c) = o.yaw_rad.sin_cos();
        let (dx, dy) = (p.x_m - o.x_m, p.y_m - o.y_m);
        let x_mm = (c * dx + s * dy) * 1000.0;
        let y_mm = (-s * dx + c * dy) * 1000.0;
        let th_units = ((p.yaw_rad - o.yaw_rad) / f.angle_conv_rad_per_unit).round() as i64;
        let th = (th_units + 2048).rem_euclid(4096) - 2048;
        let pos =
            |mm: f64| ((mm / f.dist_conv_mm_per_unit).round() as i64).rem_euclid(0x8000) as u16;
        let b_mm = self.cfg.half_axle_m * 1000.0;
        let (l, r) = (v * 1000.0 - b_mm * w, v * 1000.0 + b_mm * w);
        let vel = |mm_s: f64| {
            (mm_s / f.vel_conv_mm_s_per_unit)
                .round()
                .clamp(-32768.0, 32767.0) as i16
        };
        Sip {
            moving: self.v != 0.0 || self.w != 0.0,
            xpos: pos(x_mm),
            ypos: pos(y_mm),
            thpos: th as i16,
            left_vel: vel(l),
            right_vel: vel(r),
            battery_dv: 125,
            stall_bumpers: 0,
            control: th as i16,
            flags: if self.motors { FLAG_MOTORS_ENABLED } else { 0 },
            compass: 0,
            sonar: Vec::new(),
            grip_state: Some(0),
            anport: Some(0),
            analog: Some(0),
            digin: Some(0xFF),
            digout: Some(0),
            battery_x10: Some(125),
            charge_state: Some(0),
            rotvel: Some((w.to_degrees() * 10.0).round().clamp(-32768.0, 32767.0) as i16),
            fault_flags: Some(0),
            latvel: None,
            temperature: None,
            soc: None,
            extra: Vec::new(),
        }
    }
}

/// Most commands kept by [`RobotProbe::commands`].
pub const COMMAND_LOG_CAP: usize = 10_000;

struct Shared {
    stop: AtomicBool,
    silent: AtomicBool,
    drop_client: AtomicBool,
    state: Mutex<(RobotSnapshot, Vec<Command>)>,
}

/// Reads the emulated robot's state from another thread (e.g. a laser [`RangeSource`] that
/// needs the true pose).
///
/// [`RangeSource`]: crate::scip::emulator::RangeSource
#[derive(Clone)]
pub struct RobotProbe(Arc<Shared>);

impl RobotProbe {
    /// The latest snapshot (updated every loop of the emulator thread).
    pub fn snapshot(&self) -> RobotSnapshot {
        self.0
            .state
            .lock()
            .map(|s| s.0.clone())
            .unwrap_or_else(|e| e.into_inner().0.clone())
    }

    /// Every command received so far.
    pub fn commands(&self) -> Vec<Command> {
        self.0.state.lock().map(|s| s.1.clone()).unwrap_or_default()
    }
}

enum Port {
    Tcp {
        listener: TcpListener,
        client: Option<TcpStream>,
    },
    Pty(Pty),
}

/// An emulated P3-DX on its own thread.
pub struct RobotEmulator {
    addr: Option<SocketAddr>,
    path: Option<PathBuf>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl RobotEmulator {
    /// Serves on TCP at `addr` (e.g. `127.0.0.1:0` for any free port), one client at a time.
    pub fn spawn_tcp(
        cfg: RobotEmulatorConfig,
        addr: &str,
        disturbance: Option<Box<dyn Disturbance>>,
    ) -> io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let local = listener.local_addr()?;
        Self::spawn(
            cfg,
            Port::Tcp {
                listener,
                client: None,
            },
            disturbance,
            Some(local),
            None,
        )
    }

    /// Serves on a new pseudo-terminal (open [`RobotEmulator::path`] as a serial port).
    pub fn spawn_pty(
        cfg: RobotEmulatorConfig,
        disturbance: Option<Box<dyn Disturbance>>,
    ) -> io::Result<Self> {
        let mut pty = Pty::open()?;
        pty.set_write_timeout(Duration::from_millis(50));
        let path = pty.path().to_owned();
        Self::spawn(cfg, Port::Pty(pty), disturbance, None, Some(path))
    }

    fn spawn(
        cfg: RobotEmulatorConfig,
        port: Port,
        disturbance: Option<Box<dyn Disturbance>>,
        addr: Option<SocketAddr>,
        path: Option<PathBuf>,
    ) -> io::Result<Self> {
        let core = RobotEmulatorCore::new(cfg, disturbance);
        let shared = Arc::new(Shared {
            stop: AtomicBool::new(false),
            silent: AtomicBool::new(false),
            drop_client: AtomicBool::new(false),
            state: Mutex::new((core.snapshot(), Vec::new())),
        });
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("arcos-emulator".into())
            .spawn(move || run(port, core, &s))?;
        Ok(Self {
            addr,
            path,
            shared,
            thread: Some(thread),
        })
    }

    /// The TCP address (TCP emulators).
    pub fn addr(&self) -> Option<SocketAddr> {
        self.addr
    }

    /// The pty path (pty emulators).
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The endpoint text: `tcp:127.0.0.1:PORT` or the pty path.
    pub fn endpoint(&self) -> String {
        match (&self.addr, &self.path) {
            (Some(a), _) => format!("tcp:{a}"),
            (_, Some(p)) => p.display().to_string(),
            _ => String::new(),
        }
    }

    /// Stops answering (and ignores everything received) while `true`.
    pub fn set_silent(&self, silent: bool) {
        self.shared.silent.store(silent, Ordering::SeqCst);
    }

    /// TCP: closes the current client connection (the port disappears under the client).
    pub fn drop_connection(&self) {
        self.shared.drop_client.store(true, Ordering::SeqCst);
    }

    /// A probe for other threads.
    pub fn probe(&self) -> RobotProbe {
        RobotProbe(self.shared.clone())
    }

    /// The latest snapshot.
    pub fn snapshot(&self) -> RobotSnapshot {
        self.probe().snapshot()
    }

    /// Every command received so far.
    pub fn commands(&self) -> Vec<Command> {
        self.probe().commands()
    }

    /// Stops the thread and closes the port.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for RobotEmulator {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn run(mut port: Port, mut core: RobotEmulatorCore, s: &Shared) {
    let t0 = Instant::now();
    let mut decoder = Decoder::new();
    let mut buf = [0u8; 512];
    while !s.stop.load(Ordering::SeqCst) {
        let silent = s.silent.load(Ordering::SeqCst);
        // Receive.
        let mut gone = false;
        let received: Option<usize> = match &mut port {
            Port::Tcp { listener, client } => {
                if s.drop_client.swap(false, Ordering::SeqCst) {
                    *client = None;
                    gone = true;
                }
                if client.is_none() {
                    match listener.accept() {
                        Ok((c, _)) => {
                            let _ = c.set_nonblocking(false);
                            let _ = c.set_nodelay(true);
                            let _ = c.set_write_timeout(Some(Duration::from_millis(200)));
                            *client = Some(c);
                            decoder.clear();
                        }
                        Err(_) => std::thread::sleep(Duration::from_millis(5)),
                    }
                }
                match client.as_mut() {
                    Some(c) => {
                        let _ = TcpStream::set_read_timeout(c, Some(Duration::from_millis(5)));
                        match c.read(&mut buf) {
                            Ok(0) => {
                                *client = None;
                                gone = true;
                                None
                            }
                            Ok(n) => Some(n),
                            Err(e) if is_timeout(&e) => None,
                            Err(_) => {
                                *client = None;
                                gone = true;
                                None
                            }
                        }
                    }
                    None => None,
                }
            }
            Port::Pty(p) => {
                // See the URG emulator: keep the path re-openable by non-root clients.
                let _ = p.clear_exclusive();
                let _ = p.set_read_timeout(Duration::from_millis(5));
                match p.read(&mut buf) {
                    Ok(n) => Some(n),
                    Err(e) if is_timeout(&e) => None,
                    Err(_) => {
                        std::thread::sleep(Duration::from_millis(5));
                        None
                    }
                }
            }
        };
        if gone {
            core.disconnect();
            decoder.clear();
        }
        let now = t0.elapsed();
        let mut out = Vec::new();
        if let Some(n) = received
            && !silent
        {
            decoder.push(&buf[..n]);
            while let Some(p) = decoder.next_packet() {
                out.extend_from_slice(&core.on_packet(&p, now));
            }
        }
        let sips = core.advance(now);
        if !silent {
            out.extend_from_slice(&sips);
        }
        if !out.is_empty() {
            let failed = match &mut port {
                Port::Tcp { client, .. } => match client.as_mut() {
                    Some(c) => c.write_all(&out).is_err(),
                    None => false,
                },
                Port::Pty(p) => {
                    let _ = p.write_all(&out);
                    false
                }
            };
            if failed {
                if let Port::Tcp { client, .. } = &mut port {
                    *client = None;
                }
                core.disconnect();
            }
        }
        if let Ok(mut st) = s.state.lock() {
            st.0 = core.snapshot();
            st.1.extend(core.take_commands());
            // Keep the log bounded in long runs.
            if st.1.len() > COMMAND_LOG_CAP {
                let excess = st.1.len() - COMMAND_LOG_CAP;
                st.1.drain(..excess);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_robot(d: Option<Box<dyn Disturbance>>) -> RobotEmulatorCore {
        let mut r = RobotEmulatorCore::new(RobotEmulatorConfig::default(), d);
        let t = Duration::ZERO;
        for c in [
            Command::sync0(),
            Command::sync1(),
            Command::sync2(),
            Command::open(),
            Command::enable(true),
        ] {
            r.on_packet(&c.packet().unwrap(), t);
        }
        r
    }

    #[test]
    fn a_constant_bias_moves_a_powered_robot_like_the_simulator() {
        let input = DisturbanceInput {
            on_v: 1.0,
            on_omega: 0.0,
            independent_draws: false,
        };
        let d = SimDisturbance::new(SimDisturbanceKind::Constant { bias: 0.1 }, input, 1);
        let mut r = open_robot(Some(Box::new(d)));
        r.on_packet(
            &Command::pulse().packet().unwrap(),
            Duration::from_millis(900),
        );
        r.advance(Duration::from_secs(1));
        let p = r.snapshot().pose_rep103;
        assert!((p.x_m - 0.1).abs() < 1e-9 && p.y_m.abs() < 1e-9, "{p:?}");
        // Unpowered: no drift.
        r.on_packet(
            &Command::enable(false).packet().unwrap(),
            Duration::from_secs(1),
        );
        r.advance(Duration::from_secs(2));
        assert!((r.snapshot().pose_rep103.x_m - 0.1).abs() < 1e-9);
    }

    #[test]
    fn vel2_and_the_odometry_in_sips() {
        let mut r = open_robot(None);
        // Left 10 × 20 mm/s, right 20 × 20 mm/s: v = 0.3 m/s, ω = 0.2 / 0.357 rad/s.
        r.on_packet(&Command::vel2(10, 20).packet().unwrap(), Duration::ZERO);
        let mut out = Vec::new();
        for k in 1..=20 {
            out.extend(r.advance(Duration::from_millis(100 * k)));
        }
        let s = r.snapshot();
        assert!((s.v_m_s - 0.3).abs() < 1e-9);
        assert!((s.omega_rad_s - 0.1 / 0.17857).abs() < 1e-9);
        let mut d = Decoder::new();
        d.push(&out);
        let mut last = None;
        while let Some(p) = d.next_packet() {
            last = Some(Sip::parse(&p).unwrap());
        }
        let sip = last.take().unwrap();
        assert!(sip.moving && sip.motors_enabled());
        assert_eq!((sip.left_vel, sip.right_vel), (200, 400));
        // Stopped: the SIP position is the true pose in REP-103 (1 mm units, 4096 units/turn).
        r.on_packet(
            &Command::vel2(0, 0).packet().unwrap(),
            Duration::from_secs(2),
        );
        let mut out = Vec::new();
        for k in 21..=40 {
            out.extend(r.advance(Duration::from_millis(100 * k)));
        }
        d.push(&out);
        while let Some(p) = d.next_packet() {
            last = Some(Sip::parse(&p).unwrap());
        }
        let sip = last.unwrap();
        assert!(!sip.moving);
        let p = r.snapshot().pose_rep103;
        assert!(p.x_m > 0.3 && p.yaw_rad > 0.5, "{p:?}");
        assert!((f64::from(sip.xpos) - p.x_m * 1000.0).abs() <= 1.0);
        assert!((f64::from(sip.ypos) - p.y_m * 1000.0).abs() <= 1.0);
        assert!((f64::from(sip.thpos) * 0.001534 - p.yaw_rad).abs() < 0.002);
    }
}
