//! In-process mission runner: plan → references → closed loop until done (issue 3 §4).
//!
//! [`run`] plans a time-optimal path to the goal, precomputes the primitives' references from the
//! first landmark reading, and runs the loop **simulator → landmark reading → θ estimator →
//! controller** until the executor reports [`Status::Done`] (or the time limit). It is the
//! reference that the multi-process graph reproduces exactly in lockstep, so the loop is a
//! sequence of explicit, ordered steps, one [`Mission::tick`] per simulator step.
//!
//! # Frames
//! The goal and the landmark are REP-103 at the API ([`MissionConfig::goal`] in the start frame,
//! [`MissionConfig::landmark`] in the start frame) and converted once through
//! [`crate::geometry::frames`]; everything inside is in the paper's frames, the report gives the
//! final pose both ways.
//!
//! # One tick
//! Tick `k` (`k = 0, 1, …`) is at simulated time `t_k = k·Δ`, `Δ = 1 / sim_rate_hz`. In order:
//!
//! 1. **Simulator publishes** the ground-truth pose `q_k`, the landmark reading
//!    `r_k = Simulator::reading()` (Eq. 3 at `q_k`, plus NM on x and y when configured: two draws
//!    from the noise stream, every tick) and the odometry heading `θ_odo,k`.
//! 2. **Estimator**, on ticks with `k mod estimator_divisor = 0`: `θ̂ ← update(r_k, θ_odo,k)`.
//!    Between its ticks θ̂ is held.
//! 3. **Controller**, on ticks with `k mod control_divisor = 0`:
//!    at `k = 0` first the references are built from `r_0` (the landmark's world position is
//!    `r_0`, since the start pose is the reduced space's identity); then the heading as the
//!    controller sees it, `θ̃ = Simulator::measure_heading(θ̂)` (NM on θ when configured: one draw
//!    from the noise stream), and the executor steps on
//!    `Observation { reading: r_k, theta_hat_rad: θ̃, t_s: t_k, valid: true }`. The resulting
//!    command `u` is held until the next controller tick. If the executor is done, the mission
//!    ends here: the final pose is `q_k`, the executed time `t_k`.
//! 4. **Simulator steps** over `[t_k, t_{k+1}]` with the held command `u` (plus its disturbance),
//!    which gives `q_{k+1}`. Before the first controller tick `u = 0`.
//!
//! With the default hold feedforward ([`FeedforwardKind::Hold`]) the controller's feedforward is
//! the reference's mean rate over the coming control period, `control_divisor·Δ`.

use crate::control::{
    Command, Desired, ExecutorConfig, ExecutorState, Feedforward, Gains, Limits, Mode, Observation,
    PrimitiveStats, ReferenceError, References, Status, Tolerances, step,
};
use crate::estimator::{Estimator, HeadingSource};
use crate::geometry::frames::{Rep103Point, Rep103Pose, pose_from_rep103, pose_to_rep103};
use crate::geometry::{Pose, Reduced, World, wrap_angle};
use crate::planner::{Plan, PlanError, PlannerParams, plan};
use crate::sim::{SimConfig, SimError, Simulator};

/// Why a mission could not run.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum MissionError {
    /// The planner rejected the goal or the limits.
    #[error("planning failed: {0}")]
    Plan(#[from] PlanError),
    /// The references could not be built.
    #[error("references: {0}")]
    Reference(#[from] ReferenceError),
    /// The simulator rejected its configuration or a step.
    #[error("simulator: {0}")]
    Sim(#[from] SimError),
    /// A mission parameter is out of range.
    #[error("invalid mission configuration: {what}: {why}")]
    Config {
        /// The parameter.
        what: &'static str,
        /// Why it is rejected.
        why: &'static str,
    },
}

/// Loop rates: the simulator's, and the estimator's and controller's as divisors of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates {
    /// Simulator steps per second, Hz.
    pub sim_rate_hz: f64,
    /// The estimator runs every this many simulator ticks (≥ 1).
    pub estimator_divisor: u32,
    /// The controller runs every this many simulator ticks (≥ 1).
    pub control_divisor: u32,
}

impl Rates {
    /// The paper's simulations (Section 8): 20 Hz, estimator and controller every step.
    pub const PAPER_SIM: Rates = Rates {
        sim_rate_hz: 20.0,
        estimator_divisor: 1,
        control_divisor: 1,
    };

    /// The paper's robot (Section 9): control cycle 12.5 Hz (estimator with it), on a 100 Hz
    /// simulator.
    pub const ROBOT: Rates = Rates {
        sim_rate_hz: 100.0,
        estimator_divisor: 8,
        control_divisor: 8,
    };

    /// The simulator step `Δ`, seconds.
    pub fn dt_s(&self) -> f64 {
        1.0 / self.sim_rate_hz
    }

    /// The control period, seconds.
    pub fn control_period_s(&self) -> f64 {
        f64::from(self.control_divisor) / self.sim_rate_hz
    }

    fn validate(&self) -> Result<(), MissionError> {
        if !(self.sim_rate_hz.is_finite() && self.sim_rate_hz > 0.0) {
            return Err(MissionError::Config {
                what: "rates.sim_rate_hz",
                why: "must be a finite number > 0",
            });
        }
        if self.estimator_divisor == 0 || self.control_divisor == 0 {
            return Err(MissionError::Config {
                what: "rates divisors",
                why: "must be >= 1",
            });
        }
        Ok(())
    }
}

impl Default for Rates {
    /// [`Rates::PAPER_SIM`].
    fn default() -> Self {
        Self::PAPER_SIM
    }
}

/// How the controller's feedforward is computed (see [`Feedforward`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FeedforwardKind {
    /// The paper's instantaneous reference rate.
    Continuous,
    /// The mean reference rate over the coming control period (exact for held commands).
    #[default]
    Hold,
}

/// A mission: where to go, what the robot sees, how it is controlled and simulated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionConfig {
    /// The goal pose, REP-103 start frame (x forward, y left, yaw counter-clockwise).
    pub goal: Rep103Pose,
    /// The landmark's position, REP-103 start frame.
    pub landmark: Rep103Point,
    /// Controller gains.
    pub gains: Gains,
    /// Wheel-speed bound and half axle (planner, references and saturation).
    pub limits: Limits,
    /// Loop rates.
    pub rates: Rates,
    /// Where θ̂ comes from.
    pub heading_source: HeadingSource,
    /// The simulated base (disturbance, measurement noise, encoders, seed).
    pub sim: SimConfig,
    /// Closed loop, or the nominal commands without feedback.
    pub mode: Mode,
    /// How the feedforward is computed.
    pub feedforward: FeedforwardKind,
    /// Convergence tolerances of the executor's switching rule.
    pub tolerances: Tolerances,
    /// Time a primitive may take after its τ to converge, seconds.
    pub settle_s: f64,
    /// Readings closer than this are unusable, metres.
    pub min_range_m: f64,
    /// Stop after this much simulated time, seconds; `None`: `Σ(τ + settle) + 5 s`.
    pub max_time_s: Option<f64>,
    /// Record a [`TraceRow`] per tick in the report (allocates; off by default).
    pub record_trace: bool,
}

impl Default for MissionConfig {
    /// Goal 2 m ahead, landmark at (2, 1); `K = I`, P3-DX limits, [`Rates::PAPER_SIM`], geometric
    /// estimator, no disturbance, closed loop, hold feedforward, default tolerances, 1 s settle.
    fn default() -> Self {
        let ex = ExecutorConfig::default();
        Self {
            goal: Rep103Pose::new(2.0, 0.0, 0.0),
            landmark: Rep103Point::new(2.0, 1.0),
            gains: Gains::default(),
            limits: Limits::default(),
            rates: Rates::default(),
            heading_source: HeadingSource::Geometric,
            sim: SimConfig::default(),
            mode: Mode::ClosedLoop,
            feedforward: FeedforwardKind::Hold,
            tolerances: ex.tolerances,
            settle_s: ex.settle_s,
            min_range_m: ex.min_range_m,
            max_time_s: None,
            record_trace: false,
        }
    }
}

impl MissionConfig {
    /// The executor configuration this mission uses.
    pub fn executor_config(&self) -> ExecutorConfig {
        ExecutorConfig {
            gains: self.gains,
            limits: self.limits,
            mode: self.mode,
            feedforward: match self.feedforward {
                FeedforwardKind::Continuous => Feedforward::Continuous,
                FeedforwardKind::Hold => Feedforward::Hold {
                    period_s: self.rates.control_period_s(),
                },
            },
            tolerances: self.tolerances,
            settle_s: self.settle_s,
            min_range_m: self.min_range_m,
        }
    }

    /// The planner parameters (the limits' half axle and wheel-speed bound).
    pub fn planner_params(&self) -> PlannerParams {
        PlannerParams {
            half_axle_m: self.limits.half_axle_m,
            wheel_speed_m_s: self.limits.wheel_speed_max_m_s,
        }
    }
}

/// One tick of the loop, as recorded in the trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Tick index `k`.
    pub tick: u64,
    /// `t_k`, seconds.
    pub t_s: f64,
    /// Ground-truth pose `q_k` (paper frame).
    pub truth: Pose,
    /// The reading `r_k` (with NM when configured).
    pub reading: Reduced,
    /// The estimator's θ̂ after this tick, radians.
    pub theta_hat_rad: f64,
    /// The heading estimate's error against the truth, `wrap(θ̂ − θ_k)`, radians.
    pub theta_error_rad: f64,
    /// True on controller ticks.
    pub control_tick: bool,
    /// The executor's reference at its last step.
    pub desired: Desired,
    /// The command held over `[t_k, t_{k+1}]`.
    pub command: Command,
}

/// How a mission ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every primitive ended.
    Done,
    /// The time limit was reached first.
    TimeLimit,
}

/// The result of a mission.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionReport {
    /// How it ended.
    pub outcome: Outcome,
    /// The plan.
    pub plan: Plan,
    /// The references executed.
    pub references: References,
    /// The goal, paper frame.
    pub goal: Pose,
    /// The final ground-truth pose, paper frame.
    pub final_pose: Pose,
    /// The final ground-truth pose, REP-103 start frame.
    pub final_pose_rep103: Rep103Pose,
    /// Final position error from ground truth, metres.
    pub position_error_m: f64,
    /// Final heading error from ground truth, `wrap(θ − θ_goal)`, radians.
    pub yaw_error_rad: f64,
    /// The final heading estimate's error, `wrap(θ̂ − θ)`, radians.
    pub theta_estimate_error_rad: f64,
    /// The planner's optimal time (bang-bang wheels), seconds.
    pub optimal_time_s: f64,
    /// The references' total time, `Σ τ`, seconds.
    pub reference_time_s: f64,
    /// The executed time (simulated), seconds.
    pub executed_time_s: f64,
    /// Simulator ticks run.
    pub ticks: u64,
    /// Controller steps that were not [`Status::Running`] or [`Status::Done`].
    pub bad_steps: u64,
    /// Controller steps whose command was saturated.
    pub saturated_steps: u64,
    /// Per-primitive tracking statistics, in order.
    pub primitives: Vec<PrimitiveStats>,
    /// One row per tick when [`MissionConfig::record_trace`] is on, else empty.
    pub trace: Vec<TraceRow>,
}

/// A mission in progress: the loop state, advanced one tick at a time.
#[derive(Debug, Clone)]
pub struct Mission {
    cfg: MissionConfig,
    exec_cfg: ExecutorConfig,
    plan: Plan,
    goal: Pose,
    sim: Simulator,
    estimator: Estimator,
    executor: Option<ExecutorState>,
    theta_hat_rad: f64,
    command: Command,
    tick: u64,
    max_time_s: f64,
    finished: Option<Outcome>,
    end_pose: Pose,
    end_t_s: f64,
    bad_steps: u64,
    saturated_steps: u64,
    trace: Vec<TraceRow>,
}

impl Mission {
    /// Plans the mission and sets up the simulator and estimator (tick 0 not yet run).
    pub fn new(cfg: MissionConfig) -> Result<Self, MissionError> {
        cfg.rates.validate()?;
        cfg.limits.validate()?;
        cfg.gains.validate()?;
        if !(cfg.settle_s.is_finite() && cfg.settle_s >= 0.0) {
            return Err(MissionError::Config {
                what: "settle_s",
                why: "must be a finite number >= 0",
            });
        }
        if let Some(t) = cfg.max_time_s
            && !(t.is_finite() && t >= 0.0)
        {
            return Err(MissionError::Config {
                what: "max_time_s",
                why: "must be a finite number >= 0",
            });
        }
        let plan = plan(cfg.goal, &cfg.planner_params())?;
        let goal = pose_from_rep103(cfg.goal);
        let landmark = World::from_rep103(cfg.landmark);
        let sim = Simulator::new(cfg.sim, Pose::START, landmark)?;
        let estimator = Estimator::new(cfg.heading_source, Pose::START.theta_rad);
        let capacity = if cfg.record_trace {
            // Σ|d|/v + Σ|α|b/v times π/2, the settle time, and a margin; a hint only.
            let t = plan.time_s * std::f64::consts::FRAC_PI_2 / cfg.limits.reference_speed_fraction
                + cfg.settle_s * plan.segments.len() as f64
                + 5.0;
            (t * cfg.rates.sim_rate_hz).min(1e7) as usize
        } else {
            0
        };
        Ok(Self {
            exec_cfg: cfg.executor_config(),
            cfg,
            plan,
            goal,
            sim,
            estimator,
            executor: None,
            theta_hat_rad: Pose::START.theta_rad,
            command: Command::default(),
            tick: 0,
            max_time_s: f64::INFINITY,
            finished: None,
            end_pose: Pose::START,
            end_t_s: 0.0,
            bad_steps: 0,
            saturated_steps: 0,
            trace: Vec::with_capacity(capacity),
        })
    }

    /// The plan.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The simulator (read-only).
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// The executor, once tick 0 has built the references.
    pub fn executor(&self) -> Option<&ExecutorState> {
        self.executor.as_ref()
    }

    /// How the mission ended, once it has.
    pub fn outcome(&self) -> Option<Outcome> {
        self.finished
    }

    /// Runs one tick (see the module docs). Returns `Ok(None)` while running and the outcome at
    /// the tick the mission ends; further calls change nothing.
    pub fn tick(&mut self) -> Result<Option<Outcome>, MissionError> {
        if let Some(o) = self.finished {
            return Ok(Some(o));
        }
        let k = self.tick;
        let dt = self.cfg.rates.dt_s();
        let t = k as f64 / self.cfg.rates.sim_rate_hz;

        // 1. The simulator publishes truth, reading, odometry.
        let truth = self.sim.pose();
        let reading = self.sim.reading();
        let odom_theta = self.sim.odometry().theta_rad;

        // 2. Estimator.
        if k.is_multiple_of(u64::from(self.cfg.rates.estimator_divisor)) {
            self.theta_hat_rad = self.estimator.update(reading, odom_theta).theta_rad;
        }

        // 3. Controller.
        let control_tick = k.is_multiple_of(u64::from(self.cfg.rates.control_divisor));
        if control_tick {
            if self.executor.is_none() {
                let refs = References::from_plan(&self.plan, reading, &self.cfg.limits)?;
                self.max_time_s = self.cfg.max_time_s.unwrap_or_else(|| {
                    refs.as_slice()
                        .iter()
                        .map(|r| r.tau_s + self.cfg.settle_s)
                        .sum::<f64>()
                        + 5.0
                });
                self.executor = Some(ExecutorState::new(refs));
            }
            let theta_seen = self.sim.measure_heading(self.theta_hat_rad);
            let obs = Observation {
                reading,
                theta_hat_rad: theta_seen,
                t_s: t,
                valid: true,
            };
            let ex = self.executor.as_mut().expect("built above");
            self.command = step(ex, &obs, &self.exec_cfg);
            match self.command.status {
                Status::Running => {}
                Status::Done => {}
                Status::LandmarkLost | Status::InvalidObservation => self.bad_steps += 1,
            }
            if self.command.saturated {
                self.saturated_steps += 1;
            }
        }
        let done = self.command.status == Status::Done;
        let out_of_time = !done && t >= self.max_time_s;
        if self.cfg.record_trace {
            let desired = self
                .executor
                .as_ref()
                .map(|e| *e.desired())
                .unwrap_or_default();
            self.trace.push(TraceRow {
                tick: k,
                t_s: t,
                truth,
                reading,
                theta_hat_rad: self.theta_hat_rad,
                theta_error_rad: wrap_angle(self.theta_hat_rad - truth.theta_rad),
                control_tick,
                desired,
                command: self.command,
            });
        }
        if done || out_of_time {
            let o = if done {
                Outcome::Done
            } else {
                Outcome::TimeLimit
            };
            self.finished = Some(o);
            self.end_pose = truth;
            self.end_t_s = t;
            return Ok(Some(o));
        }

        // 4. The simulator steps with the held command.
        self.sim
            .step(self.command.v_m_s, self.command.omega_rad_s, dt)?;
        self.tick += 1;
        Ok(None)
    }

    /// The report (call after the mission ended; before, it reports the state so far).
    pub fn report(self) -> MissionReport {
        let (pose, t) = if self.finished.is_some() {
            (self.end_pose, self.end_t_s)
        } else {
            (self.sim.pose(), self.sim.time_s())
        };
        let dx = pose.x_m - self.goal.x_m;
        let dy = pose.y_m - self.goal.y_m;
        let (references, primitives) = match &self.executor {
            Some(e) => (*e.references(), e.stats().to_vec()),
            None => (References::default(), Vec::new()),
        };
        MissionReport {
            outcome: self.finished.unwrap_or(Outcome::TimeLimit),
            reference_time_s: references.total_tau_s(),
            references,
            optimal_time_s: self.plan.time_s,
            plan: self.plan,
            goal: self.goal,
            final_pose: pose,
            final_pose_rep103: pose_to_rep103(pose),
            position_error_m: dx.hypot(dy),
            yaw_error_rad: wrap_angle(pose.theta_rad - self.goal.theta_rad),
            theta_estimate_error_rad: wrap_angle(self.theta_hat_rad - pose.theta_rad),
            executed_time_s: t,
            ticks: self.tick,
            bad_steps: self.bad_steps,
            saturated_steps: self.saturated_steps,
            primitives,
            trace: self.trace,
        }
    }
}

/// Runs a whole mission (see the module docs) and reports it. Deterministic: the same
/// configuration (seed included) gives a bit-identical report.
pub fn run(cfg: MissionConfig) -> Result<MissionReport, MissionError> {
    let mut m = Mission::new(cfg)?;
    while m.tick()?.is_none() {}
    Ok(m.report())
}
