//! # lodestar-emulators
//!
//! The robot, emulated at its device interfaces, so that a graph runs through exactly the code
//! paths of the real robot (`lodestar-urg`, `lodestar-arcos`): one process that starts
//! - two URG-04LX emulators on pseudo-terminals (SCIP 2.0, `lodestar_drivers::scip::emulator`),
//!   front and rear serial numbers from the params, whose scans are ray cast
//!   (`lodestar_algo::laser`) from the emulated robot's true pose at each sensor's mount;
//! - the ARCOS robot emulator (`lodestar_drivers::arcos::emulator`) on a pseudo-terminal
//!   (`base = "pty"`) or on TCP (`base = "tcp:HOST:PORT"`), integrating the commanded motion
//!   with the simulator's optional disturbance, SIPs every 100 ms;
//!
//! from a world description in its params: the landmark (default: the mission's), distractor
//! cylinders, the start pose, the disturbance. It links the pseudo-terminals at fixed paths
//! (default `{run}/urg_front`, `{run}/urg_rear`, `{run}/base`: the run's folder, so two runs
//! never meet) and prints them (`device <name> <pty> <link>` lines on stdout, before the
//! readiness line), so a graph passes the same paths to `lodestar-urg` and `lodestar-arcos`.
//!
//! It also publishes the emulated robot's true pose as `lodestar/sim/ground_truth` (REP-103
//! start frame, every `truth_period_ms`): the launcher judges the mission by it, as in
//! simulation. On SIGINT/SIGTERM it stops the emulators and removes its links.
//!
//! # World frame
//! `start_pose`, `landmark` and `distractors` are in one REP-103 world frame; with the default
//! `start_pose = [0, 0, 0]` it is the mission's start frame. The ground truth is the pose
//! relative to `start_pose`; the default landmark is the mission's landmark (start frame) placed
//! in the world through `start_pose`.

use lodestar_algo::geometry::World;
use lodestar_algo::laser::urg::{NoiseModel, UrgConfig as LaserConfig};
use lodestar_algo::laser::{Cylinder, Scene};
use lodestar_algo::profile::RobotProfile;
use lodestar_algo::sim::{Disturbance, DisturbanceInput};
use lodestar_drivers::arcos::emulator::{
    RobotEmulator, RobotEmulatorConfig, RobotProbe, SimDisturbance,
};
use lodestar_drivers::scip::emulator::{SimulatedLaser, UrgEmulator, UrgEmulatorConfig};
use lodestar_msgs::convert::world_from_start;
use lodestar_msgs::{GroundTruth, NodeRole, Pose2, monotonic_now_ns, topics};
use lodestar_node::config::{ConfigError, ServiceConfig, positive, real_time_only};
use lodestar_node::{
    Clock, Ctx, Domain, Flow, LoopExit, NodeEnv, NodeError, Outbox, Shutdown, Stamp, waitloop,
};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The `params` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// Serial number of the front URG.
    #[serde(default = "default_front_serial")]
    pub front_serial: String,
    /// Serial number of the rear URG.
    #[serde(default = "default_rear_serial")]
    pub rear_serial: String,
    /// Where to link the front URG's pseudo-terminal (`{run}` = the run's folder).
    #[serde(default = "default_front_link")]
    pub front_link: String,
    /// Where to link the rear URG's pseudo-terminal.
    #[serde(default = "default_rear_link")]
    pub rear_link: String,
    /// The base: `"pty"` (linked at `base_link`) or `"tcp:HOST:PORT"` (port 0 = any).
    #[serde(default = "default_base")]
    pub base: String,
    /// Where to link the base's pseudo-terminal.
    #[serde(default = "default_base_link")]
    pub base_link: String,
    /// Start pose `[x_m, y_m, yaw_deg]`, REP-103 world frame.
    #[serde(default)]
    pub start_pose: [f64; 3],
    /// Landmark centre `[x_m, y_m]`, world frame (default: the mission's).
    #[serde(default)]
    pub landmark: Option<[f64; 2]>,
    /// Landmark diameter, metres.
    #[serde(default = "default_diameter")]
    pub landmark_diameter_m: f64,
    /// Distractor cylinders `[x_m, y_m, diameter_m]`, world frame.
    #[serde(default)]
    pub distractors: Vec<[f64; 3]>,
    /// The simulator's disturbance, e.g. `{ kind = "gaussian", sigma = 0.05 }`.
    #[serde(default)]
    pub disturbance: Disturbance,
    /// How the disturbance enters v and ω.
    #[serde(default)]
    pub disturbance_input: DisturbanceInput,
    /// Datasheet range noise on the lasers.
    #[serde(default = "default_true")]
    pub laser_noise: bool,
    /// Probability that a beam returns no range.
    #[serde(default = "default_dropout")]
    pub dropout_probability: f64,
    /// The base's translational acceleration, mm/s² (the P3-DX default 300).
    #[serde(default = "default_trans_accel")]
    pub trans_accel_mm_s2: f64,
    /// The base's rotational acceleration, deg/s² (the P3-DX default 100).
    #[serde(default = "default_rot_accel")]
    pub rot_accel_deg_s2: f64,
    /// Ground truth period, ms.
    #[serde(default = "default_truth_period")]
    pub truth_period_ms: u64,
}

fn default_front_serial() -> String {
    "H0000001".into()
}
fn default_rear_serial() -> String {
    "H0000002".into()
}
fn default_front_link() -> String {
    "{run}/urg_front".into()
}
fn default_rear_link() -> String {
    "{run}/urg_rear".into()
}
fn default_base() -> String {
    "pty".into()
}
fn default_base_link() -> String {
    "{run}/base".into()
}
fn default_diameter() -> f64 {
    0.2
}
fn default_true() -> bool {
    true
}
fn default_dropout() -> f64 {
    0.01
}
fn default_trans_accel() -> f64 {
    300.0
}
fn default_rot_accel() -> f64 {
    100.0
}
fn default_truth_period() -> u64 {
    20
}

/// Where the base emulator listens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BasePort {
    /// A pseudo-terminal linked at this path.
    Pty(PathBuf),
    /// TCP at `HOST:PORT`.
    Tcp(String),
}

/// The validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// `(serial, link)` of the front and rear URG.
    pub urgs: [(String, PathBuf); 2],
    /// The base.
    pub base: BasePort,
    /// Start pose, REP-103 world frame.
    pub start: Pose2,
    /// The world (paper frame, as the laser simulation wants it).
    pub scene: Scene,
    /// Landmark centre, world frame (REP-103).
    pub landmark: [f64; 2],
    /// Disturbance of the base.
    pub disturbance: Disturbance,
    /// How it enters.
    pub disturbance_input: DisturbanceInput,
    /// Laser simulation settings.
    pub laser: LaserConfig,
    /// Base accelerations (mm/s², deg/s²).
    pub accel: (f64, f64),
    /// Ground-truth period.
    pub truth_period: Duration,
    /// Seed of the noise.
    pub seed: u64,
}

/// Resolves a leading `{run}` to the run's folder (the domain root).
pub fn resolve_run_path(path: &str, domain: &Domain) -> PathBuf {
    PathBuf::from(lodestar_node::domain::resolve_run_path(path, domain))
}

/// A pose of the start frame in the world frame (REP-103 both).
pub fn start_to_world(start: &Pose2, x: f64, y: f64) -> (f64, f64) {
    let (s, c) = start.yaw_rad.sin_cos();
    (start.x_m + c * x - s * y, start.y_m + s * x + c * y)
}

/// A world pose in the start frame (REP-103 both).
pub fn world_to_start(start: &Pose2, p: &Pose2) -> Pose2 {
    let (s, c) = start.yaw_rad.sin_cos();
    let (dx, dy) = (p.x_m - start.x_m, p.y_m - start.y_m);
    let yaw = p.yaw_rad - start.yaw_rad;
    Pose2::new(
        c * dx + s * dy,
        -s * dx + c * dy,
        yaw.sin().atan2(yaw.cos()),
    )
}

impl ServiceConfig for Config {
    type Raw = RawConfig;

    fn validate(raw: RawConfig, env: &NodeEnv) -> Result<Self, ConfigError> {
        real_time_only(env, "the emulated devices run in real time only")?;
        if raw.front_serial.is_empty() || raw.front_serial == raw.rear_serial {
            return Err(ConfigError::invalid(
                "rear_serial",
                "two different, non-empty serial numbers are needed",
            ));
        }
        let base = if raw.base == "pty" {
            BasePort::Pty(resolve_run_path(&raw.base_link, &env.domain))
        } else if let Some(addr) = raw.base.strip_prefix("tcp:") {
            BasePort::Tcp(addr.to_owned())
        } else {
            return Err(ConfigError::invalid(
                "base",
                format!("{:?}: expected \"pty\" or \"tcp:HOST:PORT\"", raw.base),
            ));
        };
        if !raw.start_pose.iter().all(|v| v.is_finite()) {
            return Err(ConfigError::invalid("start_pose", "must be finite"));
        }
        let start = Pose2::new(
            raw.start_pose[0],
            raw.start_pose[1],
            raw.start_pose[2].to_radians(),
        );
        let landmark = match raw.landmark {
            Some(l) if l.iter().all(|v| v.is_finite()) => l,
            Some(_) => return Err(ConfigError::invalid("landmark", "must be finite")),
            None => {
                let (x, y) =
                    start_to_world(&start, env.mission.landmark[0], env.mission.landmark[1]);
                [x, y]
            }
        };
        let mut scene = Scene::new();
        scene.landmark = Some(Cylinder {
            centre: world(landmark[0], landmark[1]),
            diameter_m: positive("landmark_diameter_m", raw.landmark_diameter_m)?,
        });
        for c in &raw.distractors {
            if !(c[0].is_finite() && c[1].is_finite()) {
                return Err(ConfigError::invalid("distractors", "must be finite"));
            }
            scene.cylinders.push(Cylinder {
                centre: world(c[0], c[1]),
                diameter_m: positive("distractors", c[2])?,
            });
        }
        if !(0.0..=1.0).contains(&raw.dropout_probability) {
            return Err(ConfigError::invalid(
                "dropout_probability",
                "must be in [0, 1]",
            ));
        }
        let laser = LaserConfig {
            noise: if raw.laser_noise {
                NoiseModel::DATASHEET
            } else {
                NoiseModel::NONE
            },
            dropout_probability: raw.dropout_probability,
            ..LaserConfig::default()
        };
        let di = raw.disturbance_input;
        if !(di.on_v.is_finite() && di.on_omega.is_finite()) {
            return Err(ConfigError::invalid(
                "disturbance_input",
                "gains must be finite",
            ));
        }
        if !(1..=10_000).contains(&raw.truth_period_ms) {
            return Err(ConfigError::invalid(
                "truth_period_ms",
                "must be in 1..=10000",
            ));
        }
        Ok(Config {
            urgs: [
                (
                    raw.front_serial,
                    resolve_run_path(&raw.front_link, &env.domain),
                ),
                (
                    raw.rear_serial,
                    resolve_run_path(&raw.rear_link, &env.domain),
                ),
            ],
            base,
            start,
            scene,
            landmark,
            disturbance: raw.disturbance,
            disturbance_input: raw.disturbance_input,
            laser,
            accel: (
                positive("trans_accel_mm_s2", raw.trans_accel_mm_s2)?,
                positive("rot_accel_deg_s2", raw.rot_accel_deg_s2)?,
            ),
            truth_period: Duration::from_millis(raw.truth_period_ms),
            seed: env.mission.seed,
        })
    }
}

fn world(x: f64, y: f64) -> World {
    world_from_start(x, y)
}

/// The running emulators and their links.
pub struct Emulators {
    /// The robot.
    pub robot: RobotEmulator,
    /// Front and rear URG.
    pub urgs: Vec<UrgEmulator>,
    /// `(name, device, link)` of every device.
    pub devices: Vec<(String, String, Option<PathBuf>)>,
    start: Pose2,
}

impl Emulators {
    /// Starts the robot and the two lasers, links the pseudo-terminals.
    pub fn start(cfg: &Config) -> std::io::Result<Self> {
        let profile = RobotProfile::p3dx();
        let rcfg = RobotEmulatorConfig {
            start: cfg.start.to_paper(),
            trans_accel_mm_s2: cfg.accel.0,
            rot_accel_deg_s2: cfg.accel.1,
            ..RobotEmulatorConfig::from_profile(&profile)
        };
        let disturbance = (cfg.disturbance != Disturbance::None).then(|| {
            Box::new(SimDisturbance::new(
                cfg.disturbance,
                cfg.disturbance_input,
                cfg.seed,
            )) as Box<dyn lodestar_drivers::arcos::emulator::Disturbance>
        });
        let mut devices = Vec::new();
        let robot = match &cfg.base {
            BasePort::Pty(link) => {
                let r = RobotEmulator::spawn_pty(rcfg, disturbance)?;
                let dev = r.endpoint();
                relink(Path::new(&dev), link)?;
                devices.push(("base".into(), dev, Some(link.clone())));
                r
            }
            BasePort::Tcp(addr) => {
                let r = RobotEmulator::spawn_tcp(rcfg, addr, disturbance)?;
                devices.push(("base".into(), r.endpoint(), None));
                r
            }
        };
        let mut urgs = Vec::new();
        for (k, ((serial, link), mount)) in cfg.urgs.iter().zip(&profile.lasers).enumerate() {
            let laser = SimulatedLaser::new(
                cfg.scene.clone(),
                mount.clone(),
                cfg.laser,
                robot.probe(),
                cfg.seed.wrapping_mul(31).wrapping_add(k as u64 + 1),
            );
            let u = UrgEmulator::spawn(UrgEmulatorConfig::urg04lx(serial), laser)?;
            relink(u.path(), link)?;
            devices.push((
                format!("urg-{}", mount.name),
                u.path().display().to_string(),
                Some(link.clone()),
            ));
            urgs.push(u);
        }
        Ok(Self {
            robot,
            urgs,
            devices,
            start: cfg.start,
        })
    }

    /// The probe of the robot's true state.
    pub fn probe(&self) -> RobotProbe {
        self.robot.probe()
    }

    /// The true pose in the start frame (REP-103) and the applied velocities.
    pub fn truth(&self) -> (Pose2, f64, f64) {
        let s = self.robot.snapshot();
        let world_pose = Pose2::from_paper(&s.pose);
        (
            world_to_start(&self.start, &world_pose),
            s.v_m_s,
            s.omega_rad_s,
        )
    }

    /// Stops everything and removes the links.
    pub fn stop(self) {
        for (_, _, link) in &self.devices {
            if let Some(l) = link {
                let _ = std::fs::remove_file(l);
            }
        }
        for u in self.urgs {
            u.stop();
        }
        self.robot.stop();
    }
}

/// Replaces `link` by a symbolic link to `target` (creating the folder).
fn relink(target: &Path, link: &Path) -> std::io::Result<()> {
    if let Some(dir) = link.parent() {
        std::fs::create_dir_all(dir)?;
    }
    match std::fs::remove_file(link) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e),
    }
    std::os::unix::fs::symlink(target, link)
}

/// Runs the emulators until a signal or the shutdown event.
pub fn run(ctx: Ctx, cfg: Config, shutdown: Shutdown) -> Result<LoopExit, NodeError> {
    let mut truth: Outbox<GroundTruth> = ctx.publish(&topics::GROUND_TRUTH, NodeRole::Sim)?;
    let ws = ctx.waitset()?;
    let tick = ws
        .attach_interval(cfg.truth_period)
        .map_err(|e| NodeError::setup("waitset interval", e))?;
    let emu = Emulators::start(&cfg).map_err(|e| NodeError::setup("emulators", e.to_string()))?;
    for (name, dev, link) in &emu.devices {
        let link = link.as_ref().map(|l| l.display().to_string());
        println!("device {name} {dev} {}", link.as_deref().unwrap_or("-"));
        tracing::info!(device = %name, path = %dev, link = ?link, "emulated");
    }
    let t0 = monotonic_now_ns();
    let clock = &ctx.clock;
    let landmark = {
        let l = world_to_start(
            &cfg.start,
            &Pose2::new(cfg.landmark[0], cfg.landmark[1], 0.0),
        );
        [l.x_m, l.y_m]
    };
    ctx.ready()?;
    let exit = waitloop::run(&ctx.node, &ws, &shutdown, |id| {
        if id.has_event_from(&tick) {
            let (pose, v, w) = emu.truth();
            let now = clock.now_ns();
            truth.send(Stamp::Source(now), now, |g| {
                g.sim_time_ns = now.saturating_sub(t0);
                g.pose = pose;
                g.v_m_s = v;
                g.omega_rad_s = w;
                g.landmark_x_m = landmark[0];
                g.landmark_y_m = landmark[1];
            })?;
        }
        Ok(Flow::Continue)
    });
    emu.stop();
    tracing::info!("emulators stopped");
    exit
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_round_trip() {
        let start = Pose2::new(1.0, -2.0, 0.7);
        let (x, y) = start_to_world(&start, 0.5, 0.25);
        let back = world_to_start(&start, &Pose2::new(x, y, 0.7 + 0.1));
        assert!((back.x_m - 0.5).abs() < 1e-12 && (back.y_m - 0.25).abs() < 1e-12);
        assert!((back.yaw_rad - 0.1).abs() < 1e-12);
        let o = world_to_start(&start, &start);
        assert!(o.x_m.abs() < 1e-12 && o.y_m.abs() < 1e-12 && o.yaw_rad.abs() < 1e-12);
    }

    #[test]
    fn params_are_checked() {
        let mut env = NodeEnv::standalone("emulators");
        let c = Config::from_env(&env).unwrap();
        assert!(matches!(c.base, BasePort::Pty(_)));
        assert_eq!(c.landmark, env.mission.landmark);
        env.params = serde_json::json!({"base": "tcp:127.0.0.1:0",
            "disturbance": {"kind": "gaussian", "sigma": 0.05}});
        let c = Config::from_env(&env).unwrap();
        assert_eq!(c.base, BasePort::Tcp("127.0.0.1:0".into()));
        env.params = serde_json::json!({"base": "serial"});
        assert!(Config::from_env(&env).is_err());
        env.params = serde_json::json!({"rear_serial": "H0000001"});
        assert!(Config::from_env(&env).is_err());
        env.params = serde_json::json!({"typo": 1});
        assert!(Config::from_env(&env).is_err());
    }
}
