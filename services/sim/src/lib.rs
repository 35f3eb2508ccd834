//! # lodestar-sim
//!
//! The simulated base, the "motor bridge or sim" end of the pipeline: applies the wheel commands
//! of `lodestar/motor/wheel_cmd` to the simulated robot (`lodestar_algo::sim`, with the configured
//! disturbance) and publishes, on every control tick, the ground truth
//! (`lodestar/sim/ground_truth`) and the encoder odometry (`lodestar/motor/odometry`); with
//! `landmark_source = "oracle"` also the landmark reading of the simulator itself
//! (`lodestar/landmarks/detections`, Eq. 3 plus the configured measurement noise), in place of
//! the laser and the detector.
//!
//! The loop mirrors `lodestar_algo::mission::Mission::tick`: tick `k` at `t_k = k·Δ` first
//! observes (truth, reading — drawn every tick, odometry), publishes on control ticks
//! (`k mod control_divisor = 0`), then steps with the held command.
//! - **Real time**: a WaitSet interval of `Δ` drives the ticks; the newest command is held;
//!   no command for `watchdog_periods` control periods → zero.
//! - **Lockstep**: after publishing tick `k` the simulator waits for the command derived from
//!   it (same source stamp, not a watchdog zero), then steps: deterministic, as fast as the
//!   pipeline runs. Stamps are simulated nanoseconds `k·Δ`.
//!
//! Nothing moves before the launcher's start bell (`lodestar/launch/start`).

use lodestar_algo::geometry::{Pose, Reduced, World};
use lodestar_algo::sim::{SimConfig, Simulator};
use lodestar_msgs::convert::world_from_start;
use lodestar_msgs::{
    CommandMode, GroundTruth, LandmarkObservation, LandmarkStatus, LostReason, NodeRole, Odometry,
    Pose2, VelocityCommand, topics,
};
use lodestar_node::config::{ConfigError, ServiceConfig, positive};
use lodestar_node::port::Doorbell;
use lodestar_node::{
    Clock, Ctx, Flow, Inbox, LoopExit, MissionSettings, NodeEnv, NodeError, Outbox, Shutdown,
    Stamp, topics as node_topics, waitloop,
};
use serde::Deserialize;
use std::time::Duration;

/// Where the landmark observations come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LandmarkSource {
    /// The laser simulation and the detector (other processes).
    #[default]
    Scan,
    /// The simulator's own reading (Eq. 3 + noise), published by this process.
    Oracle,
}

/// The `params` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// The simulated base (`lodestar_algo::sim::SimConfig`; its seed is the mission's).
    #[serde(default)]
    pub sim: SimConfig,
    /// Where observations come from.
    #[serde(default)]
    pub landmark_source: LandmarkSource,
    /// Real time: no command for this many control periods → zero.
    #[serde(default = "default_watchdog")]
    pub watchdog_periods: f64,
}

fn default_watchdog() -> f64 {
    3.0
}

/// The validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// The simulated base (seed from the mission).
    pub sim: SimConfig,
    /// Where observations come from.
    pub landmark_source: LandmarkSource,
    /// Staleness limit of the command, seconds.
    pub watchdog_s: f64,
    /// Rates, goal, landmark.
    pub mission: MissionSettings,
    /// Lockstep mode.
    pub lockstep: bool,
}

impl ServiceConfig for Config {
    type Raw = RawConfig;

    fn validate(raw: RawConfig, env: &NodeEnv) -> Result<Self, ConfigError> {
        let mut sim = raw.sim;
        sim.seed = env.mission.seed;
        sim.validate()
            .map_err(|e| ConfigError::invalid("sim", e.to_string()))?;
        let periods = positive("watchdog_periods", raw.watchdog_periods)?;
        Ok(Config {
            sim,
            landmark_source: raw.landmark_source,
            watchdog_s: periods * env.mission.control_period_s(),
            mission: env.mission,
            lockstep: env.lockstep,
        })
    }
}

/// What one tick observed (published on control ticks).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observed {
    /// Tick index `k`.
    pub tick: u64,
    /// A control tick: publish and (lockstep) wait for the command.
    pub control: bool,
    /// Simulated time `k·Δ`, ns.
    pub sim_time_ns: u64,
    /// Ground truth `q_k` (paper frame).
    pub truth: Pose,
    /// The inputs applied in the last step.
    pub applied: (f64, f64),
    /// Odometry (paper frame).
    pub odometry: Pose,
    /// The reading `r_k` (with measurement noise when configured).
    pub reading: Reduced,
}

/// The simulator's state.
#[derive(Debug, Clone)]
pub struct State {
    sim: Simulator,
    mission: MissionSettings,
    tick: u64,
    held: (f64, f64),
}

impl State {
    /// A simulator at the start pose with the mission's landmark.
    pub fn new(cfg: &Config) -> Result<Self, String> {
        let l = cfg.mission.landmark;
        let landmark: World = world_from_start(l[0], l[1]);
        let sim = Simulator::new(cfg.sim, Pose::START, landmark).map_err(|e| e.to_string())?;
        Ok(Self {
            sim,
            mission: cfg.mission,
            tick: 0,
            held: (0.0, 0.0),
        })
    }

    /// Step 1 of tick `k`: truth, reading (every tick, as the runner draws its noise), odometry.
    pub fn observe(&mut self) -> Observed {
        let k = self.tick;
        Observed {
            tick: k,
            control: k.is_multiple_of(u64::from(self.mission.control_divisor)),
            sim_time_ns: k * self.mission.tick_ns(),
            truth: self.sim.pose(),
            applied: self.sim.applied(),
            reading: self.sim.reading(),
            odometry: self.sim.odometry(),
        }
    }

    /// Holds a command `(v, ω)` until the next control tick.
    pub fn hold(&mut self, v_m_s: f64, omega_rad_s: f64) {
        self.held = if v_m_s.is_finite() && omega_rad_s.is_finite() {
            (v_m_s, omega_rad_s)
        } else {
            (0.0, 0.0)
        };
    }

    /// Step 4 of tick `k`: integrate over `Δ` with the held command; `k ← k + 1`.
    pub fn advance(&mut self) -> Result<(), String> {
        self.sim
            .step(self.held.0, self.held.1, 1.0 / self.mission.sim_rate_hz)
            .map_err(|e| e.to_string())?;
        self.tick += 1;
        Ok(())
    }

    /// The tick about to be observed.
    pub fn tick(&self) -> u64 {
        self.tick
    }
}

struct Ports {
    truth: Outbox<GroundTruth>,
    odometry: Outbox<Odometry>,
    landmark: Option<Outbox<LandmarkObservation>>,
}

impl Ports {
    fn publish(
        &mut self,
        o: &Observed,
        stamp: u64,
        now: u64,
        landmark_w: (f64, f64),
    ) -> Result<(), NodeError> {
        self.odometry.send(Stamp::Source(stamp), now, |s| {
            s.pose = Pose2::from_paper(&o.odometry);
            s.v_m_s = o.applied.0;
            s.omega_rad_s = o.applied.1;
        })?;
        self.truth.send(Stamp::Source(stamp), now, |s| {
            s.sim_time_ns = o.sim_time_ns;
            s.pose = Pose2::from_paper(&o.truth);
            s.v_m_s = o.applied.0;
            s.omega_rad_s = o.applied.1;
            s.landmark_x_m = landmark_w.0;
            s.landmark_y_m = landmark_w.1;
        })?;
        if let Some(l) = &mut self.landmark {
            l.send(Stamp::Source(stamp), now, |s| {
                s.scan_seq = o.tick;
                s.set_reduced(o.reading);
                s.status = LandmarkStatus::Detected.into();
                s.lost_reason = LostReason::None.into();
            })?;
        }
        Ok(())
    }
}

/// Runs the simulator until a signal or the shutdown event.
pub fn run(ctx: Ctx, cfg: Config, shutdown: Shutdown) -> Result<LoopExit, NodeError> {
    let mut state = State::new(&cfg).map_err(NodeError::Env)?;
    let mut ports = Ports {
        truth: ctx.publish(&topics::GROUND_TRUTH, NodeRole::Sim)?,
        odometry: ctx.publish(&topics::ODOMETRY, NodeRole::Motor)?,
        landmark: match cfg.landmark_source {
            LandmarkSource::Oracle => Some(ctx.publish(&topics::LANDMARK, NodeRole::Landmarks)?),
            LandmarkSource::Scan => None,
        },
    };
    let commands: Inbox<VelocityCommand> = ctx.subscribe(&node_topics::BASE_COMMAND)?;
    let start = Doorbell::open(&ctx.node, node_topics::LAUNCH_START)?;
    let ws = ctx.waitset()?;
    let attach_err = |e| NodeError::setup("waitset attachment", e);
    let g_start = ws
        .attach_notification(start.listener())
        .map_err(attach_err)?;
    let watchdog = Duration::from_secs_f64(if cfg.lockstep { 5.0 } else { cfg.watchdog_s });
    let g_cmd = ws
        .attach_deadline(&commands, watchdog)
        .map_err(attach_err)?;
    let dt = Duration::from_secs_f64(1.0 / cfg.mission.sim_rate_hz);
    let g_tick = ws.attach_interval(dt).map_err(attach_err)?;
    ctx.ready()?;

    let l = cfg.mission.landmark;
    let mut started = false;
    let mut awaiting: Option<u64> = None; // lockstep: the stamp whose command we wait for
    let mut last_cmd_ns = 0u64;
    let mut stale = false;
    let clock = &ctx.clock;

    // Lockstep: run ticks until the next control tick has been published.
    let pump = |state: &mut State,
                ports: &mut Ports,
                awaiting: &mut Option<u64>|
     -> Result<(), NodeError> {
        loop {
            let o = state.observe();
            if o.control {
                ports.publish(&o, o.sim_time_ns, o.sim_time_ns, (l[0], l[1]))?;
                *awaiting = Some(o.sim_time_ns);
                return Ok(());
            }
            state.advance().map_err(NodeError::Env)?;
        }
    };

    waitloop::run(&ctx.node, &ws, &shutdown, |id| {
        if id.has_event_from(&g_start) {
            start.take()?;
            if !started {
                started = true;
                last_cmd_ns = clock.now_ns();
                tracing::info!(lockstep = cfg.lockstep, "start");
                if cfg.lockstep {
                    pump(&mut state, &mut ports, &mut awaiting)?;
                }
            }
        }
        if id.has_event_from(&g_cmd) {
            while let Some(c) = commands.receive()? {
                let mode = c.mode().ok();
                if cfg.lockstep {
                    let matches = awaiting == Some(c.header.source_stamp_ns)
                        && mode != Some(CommandMode::Stale);
                    if started && matches {
                        state.hold(c.v_m_s, c.omega_rad_s);
                        awaiting = None;
                        state.advance().map_err(NodeError::Env)?;
                        pump(&mut state, &mut ports, &mut awaiting)?;
                    }
                } else {
                    state.hold(c.v_m_s, c.omega_rad_s);
                    last_cmd_ns = clock.now_ns();
                    stale = false;
                }
            }
        }
        if id.has_missed_deadline(&g_cmd) && started {
            if cfg.lockstep {
                tracing::warn!(
                    tick = state.tick(),
                    "still waiting for the command of the last control tick"
                );
            } else if !stale {
                tracing::warn!(
                    "no command for {:.0} ms: zero velocity",
                    cfg.watchdog_s * 1e3
                );
                state.hold(0.0, 0.0);
                stale = true;
            }
        }
        if id.has_event_from(&g_tick) && started && !cfg.lockstep {
            let o = state.observe();
            if o.control {
                let now = clock.now_ns();
                ports.publish(&o, now, now, (l[0], l[1]))?;
            }
            if clock.now_ns().saturating_sub(last_cmd_ns) as f64 * 1e-9 > cfg.watchdog_s && !stale {
                tracing::warn!("command stale: zero velocity");
                state.hold(0.0, 0.0);
                stale = true;
            }
            state.advance().map_err(NodeError::Env)?;
        }
        Ok(Flow::Continue)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_mirror_the_runner_order() {
        let mut env = NodeEnv::standalone("sim");
        env.mission.control_divisor = 2;
        let cfg = Config::from_env(&env).unwrap();
        let mut s = State::new(&cfg).unwrap();
        let o0 = s.observe();
        assert!(o0.control && o0.tick == 0 && o0.sim_time_ns == 0);
        assert_eq!(o0.truth, Pose::START);
        s.hold(0.5, 0.0);
        s.advance().unwrap();
        let o1 = s.observe();
        assert!(!o1.control);
        assert!(o1.truth.y_m > 0.0, "moved forward (paper +y)");
        assert_eq!(o1.sim_time_ns, env.mission.tick_ns());
        s.hold(f64::NAN, 0.0);
        assert_eq!(s.held, (0.0, 0.0), "non-finite commands become zero");
    }

    #[test]
    fn params_are_typed() {
        let mut env = NodeEnv::standalone("sim");
        env.params = serde_json::json!({"landmark_source": "oracle", "sim": {"disturbance": {"kind": "gaussian", "sigma": 0.1}}});
        let c = Config::from_env(&env).unwrap();
        assert_eq!(c.landmark_source, LandmarkSource::Oracle);
        env.params = serde_json::json!({"landmark_sourc": "oracle"});
        assert!(Config::from_env(&env).is_err());
    }
}
