//! # lodestar-scan
//!
//! Scan acquisition. In simulation: the two simulated URG-04LX of the robot profile
//! (`lodestar_algo::laser`, ray casting with the datasheet noise and dropouts) at the
//! simulator's pose (`lodestar/sim/ground_truth`), one merged sweep (`lodestar/scan/points`)
//! per ground-truth sample, stamped with the sample's source stamp. The hardware issue adds the
//! URG-04LX source behind the same output.
//!
//! The world: the mission's landmark (a cylinder of `landmark_diameter_m`) and optional
//! distractor cylinders `[x, y, diameter]` (REP-103 start frame).
//!
//! `mode = "bench"`: the paced synthetic source of `lodestar bench` instead; `mode = "recorder"`:
//! an extra scan subscriber of its fan-out runs (see [`bench`]).

pub mod bench;

use lodestar_algo::geometry::Pose;
use lodestar_algo::laser::urg::Motion;
use lodestar_algo::laser::{Cylinder, LaserRig, NoiseModel, Scan as AlgoScan, Scene, UrgConfig};
use lodestar_algo::profile::RobotProfile;
use lodestar_msgs::convert::world_from_start;
use lodestar_msgs::{GroundTruth, NodeRole, Scan, topics};
use lodestar_node::config::{ConfigError, ServiceConfig, positive};
use lodestar_node::{
    Clock, Ctx, Flow, Inbox, LoopExit, NodeEnv, NodeError, Outbox, Shutdown, Stamp, waitloop,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

/// The `params` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// The landmark's diameter, metres.
    #[serde(default = "default_diameter")]
    pub landmark_diameter_m: f64,
    /// Datasheet range noise on (default) or off.
    #[serde(default = "default_true")]
    pub noise: bool,
    /// Probability that a beam returns no range.
    #[serde(default = "default_dropout")]
    pub dropout_probability: f64,
    /// Distractor cylinders `[x_m, y_m, diameter_m]`, REP-103 start frame.
    #[serde(default)]
    pub distractors: Vec<[f64; 3]>,
    /// Simulate the motion during a sweep (default true): a sweep takes 1/scan_rate, and the
    /// points are in the robot frame at its first step, as an acquisition without de-skew sees;
    /// the beams carry their measurement times (SCIP2 §6) for the tracker's de-skew. False: an
    /// instantaneous sweep, every beam at the stamp.
    #[serde(default = "default_true")]
    pub motion_skew: bool,
    /// `"sim"` (default: ray casting at the simulator's pose), `"bench"` (paced synthetic
    /// sweeps) or `"recorder"` (an extra scan subscriber that records stamps), see [`bench`].
    #[serde(default = "default_mode")]
    pub mode: String,
    /// Bench mode: sweeps per second (0 = back to back).
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Bench mode: beams per sweep (1..=2048).
    #[serde(default = "default_beams")]
    pub beams: usize,
    /// Bench mode: where to write the sent stamps at the end.
    #[serde(default)]
    pub record_path: Option<String>,
    /// Bench mode: how many stamps to keep (preallocated).
    #[serde(default = "default_capacity")]
    pub record_capacity: usize,
}

fn default_mode() -> String {
    "sim".into()
}
fn default_rate() -> f64 {
    1000.0
}
fn default_beams() -> usize {
    1024
}
fn default_capacity() -> usize {
    1 << 20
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

/// The validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// The world.
    pub scene: Scene,
    /// The URG settings.
    pub urg: UrgConfig,
    /// Seed of the laser noise.
    pub seed: u64,
    /// Simulate the motion during a sweep.
    pub motion_skew: bool,
    /// The bench source instead of the simulation (`mode = "bench"`).
    pub bench: Option<bench::BenchSource>,
    /// A scan recorder instead (`mode = "recorder"`): `(record_path, capacity)`.
    pub recorder: Option<(Option<String>, usize)>,
}

impl ServiceConfig for Config {
    type Raw = RawConfig;

    fn validate(raw: RawConfig, env: &NodeEnv) -> Result<Self, ConfigError> {
        let d = positive("landmark_diameter_m", raw.landmark_diameter_m)?;
        if !(0.0..=1.0).contains(&raw.dropout_probability) {
            return Err(ConfigError::invalid(
                "dropout_probability",
                "must be in [0, 1]",
            ));
        }
        let l = env.mission.landmark;
        let mut scene = Scene::new();
        scene.landmark = Some(Cylinder {
            centre: world_from_start(l[0], l[1]),
            diameter_m: d,
        });
        for c in &raw.distractors {
            scene.cylinders.push(Cylinder {
                centre: world_from_start(c[0], c[1]),
                diameter_m: positive("distractors", c[2])?,
            });
        }
        let urg = UrgConfig {
            noise: if raw.noise {
                NoiseModel::DATASHEET
            } else {
                NoiseModel::NONE
            },
            dropout_probability: raw.dropout_probability,
            ..UrgConfig::default()
        };
        let recorder =
            (raw.mode == "recorder").then(|| (raw.record_path.clone(), raw.record_capacity));
        let bench = match raw.mode.as_str() {
            "sim" | "recorder" => None,
            "bench" => {
                if !(raw.rate_hz.is_finite() && raw.rate_hz >= 0.0) {
                    return Err(ConfigError::invalid(
                        "rate_hz",
                        "must be >= 0 (0 = saturation)",
                    ));
                }
                if !(1..=lodestar_msgs::scan::SCAN_MAX_BEAMS).contains(&raw.beams) {
                    return Err(ConfigError::invalid("beams", "must be in 1..=2048"));
                }
                Some(bench::BenchSource {
                    rate_hz: raw.rate_hz,
                    beams: raw.beams,
                    record_path: raw.record_path.clone(),
                    record_capacity: raw.record_capacity,
                    landmark: l,
                    diameter_m: d,
                })
            }
            _ => {
                return Err(ConfigError::invalid(
                    "mode",
                    "must be \"sim\", \"bench\" or \"recorder\"",
                ));
            }
        };
        Ok(Config {
            scene,
            urg,
            seed: env.mission.seed,
            motion_skew: raw.motion_skew,
            bench,
            recorder,
        })
    }
}

/// The laser simulation state (buffers allocated once).
pub struct State {
    rig: LaserRig,
    scene: Scene,
    rng: ChaCha8Rng,
    scan: Box<AlgoScan>,
    motion_skew: bool,
}

impl State {
    /// The rig of the P3-DX profile's lasers.
    pub fn new(cfg: &Config) -> Result<Self, String> {
        let profile = RobotProfile::p3dx();
        let rig = LaserRig::new(&profile.lasers, cfg.urg).map_err(|e| e.to_string())?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng.set_stream(2);
        Ok(Self {
            rig,
            scene: cfg.scene.clone(),
            rng,
            scan: AlgoScan::new_boxed(),
            motion_skew: cfg.motion_skew,
        })
    }

    /// One merged sweep at `pose` moving with `(v, ω)`.
    pub fn step(&mut self, pose: &Pose, v_m_s: f64, omega_rad_s: f64, stamp_s: f64) -> &AlgoScan {
        let motion = Motion { v_m_s, omega_rad_s };
        self.rig.simulate(
            &self.scene,
            pose,
            motion,
            &mut self.rng,
            stamp_s,
            &mut self.scan,
        );
        if !self.motion_skew {
            // Simulated as instantaneous: every beam at the stamp (nothing to de-skew).
            self.scan.clear_beam_timing();
        }
        &self.scan
    }
}

/// Runs the scan acquisition until a signal or the shutdown event.
pub fn run(ctx: Ctx, cfg: Config, shutdown: Shutdown) -> Result<LoopExit, NodeError> {
    if let Some(b) = cfg.bench {
        return bench::run(ctx, b);
    }
    if let Some((path, capacity)) = cfg.recorder {
        return bench::record(ctx, path, capacity, shutdown);
    }
    let truth: Inbox<GroundTruth> = ctx.subscribe(&topics::GROUND_TRUTH)?;
    let mut out: Outbox<Scan> = ctx.publish(&topics::SCAN, NodeRole::Scan)?;
    let ws = ctx.waitset()?;
    let g = ws
        .attach_notification(&truth)
        .map_err(|e| NodeError::setup("waitset attachment", e))?;
    let mut state = State::new(&cfg).map_err(NodeError::Env)?;
    let skew = if cfg.motion_skew { 1.0 } else { 0.0 };
    ctx.ready()?;
    waitloop::run(&ctx.node, &ws, &shutdown, |id| {
        if id.has_event_from(&g) {
            while let Some(t) = truth.receive()? {
                let pose = t.pose.to_paper();
                let scan = state.step(
                    &pose,
                    skew * t.v_m_s,
                    skew * t.omega_rad_s,
                    t.sim_time_ns as f64 * 1e-9,
                );
                ctx.clock.observe(t.header.source_stamp_ns);
                out.send(
                    Stamp::Source(t.header.source_stamp_ns),
                    ctx.clock.now_ns(),
                    |s| s.copy_from_algo(scan),
                )?;
            }
        }
        Ok(Flow::Continue)
    })
}
