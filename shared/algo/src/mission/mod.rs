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
//!
//! # Velocity profile (issue 8 §1)
//! [`MissionConfig::limits`]`.profile` selects the references' profile (cosine, the paper's, or
//! trapezoid; see [`crate::control`]). The report gives the executed time against the planner's
//! optimum and the peak wheel speed and acceleration commanded
//! ([`MissionReport::peak_wheel_speed_m_s`], [`MissionReport::peak_wheel_accel_m_s2`]).
//!
//! # Replanning (issue 8 §3)
//! With [`ReplanPolicy::max_attempts`] `> 0` ([`MissionConfig::replan`]; default 0 = off, the
//! paper's behaviour), a mission whose plan ended ([`Status::Done`]) outside tolerance *by its
//! own estimate* plans a corrective trajectory and executes it, at most `max_attempts` times.
//! At the controller tick `k` at which the executor reports done, with that tick's reading `r_k`
//! and the heading as the controller saw it, `θ̃_k`:
//!
//! 1. **Estimate the pose** ([`estimated_pose`]): the landmark's world position `L` is the first
//!    reading `r_0` (the start pose is the reduced space's identity), so the robot is at
//!    `R = `[`robot_position`]`(L, r_k, θ̃_k)` with heading `θ̃_k`. Ground truth is never used.
//! 2. **Check the tolerance** ([`ReplanPolicy::within`]): `|R − goal| ≤ position_tol_m` and
//!    `|wrap(θ̃_k − θ_goal)| ≤ yaw_tol_rad` (goal in the paper's frame). Within tolerance, or no
//!    attempts left: the mission ends at this tick as before.
//! 3. **Plan** ([`corrective_references`]): the time-optimal plan from the estimated pose to the
//!    goal (both converted to REP-103 and [`plan_between`]), and its references built with
//!    [`References::build`] from `r_k` at the estimated pose, so the corrective primitives track
//!    the same landmark (`reduced_to_world(R, r_k) = L`).
//! 4. **Execute**: a fresh executor steps on the same observation at the same tick, and its
//!    command is the one held; the estimator keeps running. Without an explicit
//!    [`MissionConfig::max_time_s`] the time limit becomes `t_k + Σ(τ + settle) + 5 s` of the new
//!    references; an explicit limit bounds the whole mission.
//!
//! Every execution (the original plan first) is reported as an [`Attempt`], with its plan, its
//! start estimate, how it ended, and its final errors both by the estimate and by ground truth.
//! No random stream is touched by replanning, so with replanning off a mission is bit-identical
//! to one without the option.
//!
//! The process graph does the same across processes (`[mission] replan` in the graph file; the
//! supervisor decides and plans, the controller holds tick `k` until the verdict; see the
//! `lodestar-supervisor` crate docs), and reproduces this runner bit for bit in lockstep.

use crate::control::{
    Command, Desired, ExecutorConfig, ExecutorState, Feedforward, Gains, Limits, Mode, Observation,
    Primitive, PrimitiveStats, ReferenceError, References, Status, Tolerances, step,
};
use crate::estimator::{Estimator, HeadingSource};
use crate::geometry::frames::{Rep103Point, Rep103Pose, pose_from_rep103, pose_to_rep103};
use crate::geometry::{Pose, Reduced, World, robot_position, wrap_angle};
use crate::planner::{Plan, PlanError, PlannerParams, plan, plan_between};
use crate::sim::{SimConfig, SimError, Simulator};
use serde::{Deserialize, Serialize};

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

/// When and how often a mission replans (see the module docs, "Replanning").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplanPolicy {
    /// Corrective plans allowed after the original one; 0 (the default) turns replanning off.
    pub max_attempts: u32,
    /// Replan when the estimated position is farther than this from the goal, metres
    /// (default 5 mm: half the missions' 1 cm success criterion, leaving room for the
    /// estimate's own error).
    pub position_tol_m: f64,
    /// Replan when the estimated heading is farther than this from the goal's, radians
    /// (default 0.25°, half the 0.5° criterion).
    pub yaw_tol_rad: f64,
}

impl Default for ReplanPolicy {
    /// Off (`max_attempts = 0`), 5 mm, 0.25°.
    fn default() -> Self {
        Self {
            max_attempts: 0,
            position_tol_m: 0.005,
            yaw_tol_rad: 0.25_f64.to_radians(),
        }
    }
}

impl ReplanPolicy {
    /// At most `max_attempts` corrective plans, default tolerances.
    pub fn attempts(max_attempts: u32) -> Self {
        Self {
            max_attempts,
            ..Self::default()
        }
    }

    /// True when replanning is on.
    pub fn enabled(&self) -> bool {
        self.max_attempts > 0
    }

    /// True when `estimate` is within the tolerances of `goal` (both paper frame; the heading
    /// error is wrapped).
    pub fn within(&self, estimate: &Pose, goal: &Pose) -> bool {
        let d = (estimate.x_m - goal.x_m).hypot(estimate.y_m - goal.y_m);
        d <= self.position_tol_m
            && wrap_angle(estimate.theta_rad - goal.theta_rad).abs() <= self.yaw_tol_rad
    }

    /// Checks the tolerances are finite and `>= 0`.
    pub fn validate(&self) -> Result<(), MissionError> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(ok(self.position_tol_m) && ok(self.yaw_tol_rad)) {
            return Err(MissionError::Config {
                what: "replan tolerances",
                why: "must be finite numbers >= 0",
            });
        }
        Ok(())
    }
}

/// The robot's pose as estimated from the landmark (paper frame): the position
/// [`robot_position`]`(landmark, reading, θ̂)` and the heading `θ̂` (unwrapped, as given).
pub fn estimated_pose(landmark: World, reading: Reduced, theta_hat_rad: f64) -> Pose {
    let r = robot_position(landmark, reading, theta_hat_rad);
    Pose::new(r.x_m, r.y_m, theta_hat_rad)
}

/// The corrective plan from the estimated pose `from` (paper frame) to `goal` (REP-103 start
/// frame) and its references, built from the current `reading` at `from` (step 3 of the module
/// docs, "Replanning").
pub fn corrective_references(
    from: Pose,
    goal: Rep103Pose,
    reading: Reduced,
    limits: &Limits,
) -> Result<(Plan, References), MissionError> {
    let params = PlannerParams {
        half_axle_m: limits.half_axle_m,
        wheel_speed_m_s: limits.wheel_speed_max_m_s,
    };
    let p = plan_between(pose_to_rep103(from), goal, &params)?;
    let mut prims = [Primitive::default(); crate::control::MAX_PRIMITIVES];
    let mut n = 0;
    for s in p.segments.iter().filter(|s| !s.is_zero()) {
        if n == prims.len() {
            return Err(ReferenceError::TooManyPrimitives { count: n + 1 }.into());
        }
        prims[n] = Primitive::from_segment(s);
        n += 1;
    }
    let refs = References::build(&prims[..n], reading, from, limits)?;
    Ok((p, refs))
}

/// One execution of a plan within a mission: the original plan (index 0) or a corrective one.
#[derive(Debug, Clone, PartialEq)]
pub struct Attempt {
    /// 0 for the original plan, then 1, 2, … for the corrective plans.
    pub index: u32,
    /// The plan executed.
    pub plan: Plan,
    /// The estimated pose it was planned from, paper frame ([`Pose::START`] for the original).
    pub start_estimate: Pose,
    /// The mission time it started at, seconds.
    pub t_start_s: f64,
    /// The mission time it ended at, seconds.
    pub t_end_s: f64,
    /// How it ended ([`Outcome::Done`]: every primitive ended).
    pub outcome: Outcome,
    /// The estimated pose at its end, paper frame.
    pub end_estimate: Pose,
    /// Distance of the estimated position from the goal at its end, metres.
    pub estimated_position_error_m: f64,
    /// `wrap(θ̃ − θ_goal)` at its end, radians.
    pub estimated_yaw_error_rad: f64,
    /// Distance of the true position from the goal at its end, metres (ground truth).
    pub position_error_m: f64,
    /// `wrap(θ − θ_goal)` at its end, radians (ground truth).
    pub yaw_error_rad: f64,
    /// True when the estimate was within the [`ReplanPolicy`] tolerances at its end.
    pub within_tolerance: bool,
    /// Its primitives' tracking statistics.
    pub primitives: Vec<PrimitiveStats>,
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
    /// Replanning when the plan ends outside tolerance (default off).
    pub replan: ReplanPolicy,
}

impl Default for MissionConfig {
    /// Goal 2 m ahead, landmark at (2, 1); `K = I`, P3-DX limits, [`Rates::PAPER_SIM`], geometric
    /// estimator, no disturbance, closed loop, hold feedforward, default tolerances, 1 s settle,
    /// cosine profile, no replanning.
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
            replan: ReplanPolicy::default(),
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
    /// Per-primitive tracking statistics, in order (of the original plan; see
    /// [`MissionReport::attempts`] for the corrective ones).
    pub primitives: Vec<PrimitiveStats>,
    /// One row per tick when [`MissionConfig::record_trace`] is on, else empty.
    pub trace: Vec<TraceRow>,
    /// Every execution, the original plan first; one entry unless the mission replanned (empty
    /// only if it never reached its first controller tick).
    pub attempts: Vec<Attempt>,
    /// The largest wheel ground speed commanded, `max |v ± bω|`, m/s.
    pub peak_wheel_speed_m_s: f64,
    /// The largest change of a commanded wheel speed between consecutive controller ticks over
    /// the control period, m/s² (the step to zero at the end included).
    pub peak_wheel_accel_m_s2: f64,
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
    /// The landmark's world position from the first reading (once the references are built).
    landmark_estimate: World,
    /// The original plan's executor, once a corrective plan replaced it.
    first_executor: Option<ExecutorState>,
    attempts: Vec<Attempt>,
    attempt_plan: Plan,
    attempt_start: (Pose, f64),
    peak_wheel_m_s: f64,
    peak_wheel_accel_m_s2: f64,
    last_wheels: (f64, f64),
}

impl Mission {
    /// Plans the mission and sets up the simulator and estimator (tick 0 not yet run).
    pub fn new(cfg: MissionConfig) -> Result<Self, MissionError> {
        cfg.rates.validate()?;
        cfg.limits.validate()?;
        cfg.gains.validate()?;
        cfg.replan.validate()?;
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
            // Σ τ of the profile, the settle time, and a margin; a hint only.
            let t = plan
                .segments
                .iter()
                .map(|s| {
                    crate::control::reference::timing_for(&Primitive::from_segment(s), &cfg.limits)
                        .0
                })
                .sum::<f64>()
                + cfg.settle_s * plan.segments.len() as f64
                + 5.0;
            (t * cfg.rates.sim_rate_hz).min(1e7) as usize
        } else {
            0
        };
        let attempt_plan = plan.clone();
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
            landmark_estimate: World::default(),
            first_executor: None,
            attempts: Vec::new(),
            attempt_plan,
            attempt_start: (Pose::START, 0.0),
            peak_wheel_m_s: 0.0,
            peak_wheel_accel_m_s2: 0.0,
            last_wheels: (0.0, 0.0),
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
        let t = tick_time_s(self.cfg.rates.sim_rate_hz, k);

        // 1. The simulator publishes truth, reading, odometry.
        let truth = self.sim.pose();
        let reading = self.sim.reading();
        let odom = self.sim.odometry();

        // 2. Estimator (the window estimator uses the odometry's whole pose, the others θ).
        if k.is_multiple_of(u64::from(self.cfg.rates.estimator_divisor)) {
            self.theta_hat_rad = self.estimator.update_pose(reading, odom).theta_rad;
        }

        // 3. Controller.
        let control_tick = k.is_multiple_of(u64::from(self.cfg.rates.control_divisor));
        if control_tick {
            if self.executor.is_none() {
                let refs = References::from_plan(&self.plan, reading, &self.cfg.limits)?;
                self.landmark_estimate = refs.landmark;
                self.max_time_s = self.deadline(t, &refs);
                self.executor = Some(ExecutorState::new(refs));
            }
            let theta_seen = self.sim.measure_heading(self.theta_hat_rad);
            let obs = Observation {
                reading,
                theta_hat_rad: theta_seen,
                t_s: t,
                valid: true,
            };
            self.control_step(&obs);
            // An attempt that ends at once (a corrective plan too small to take a tick) is
            // recorded and may be followed by the next one at the same tick.
            while self.command.status == Status::Done {
                self.end_attempt(t, &truth, reading, theta_seen, Outcome::Done);
                let last = self.attempts.last().expect("just pushed");
                if last.within_tolerance
                    || last.index >= self.cfg.replan.max_attempts
                    || !self.cfg.replan.enabled()
                {
                    break;
                }
                let from = last.end_estimate;
                let (p, refs) =
                    corrective_references(from, self.cfg.goal, reading, &self.cfg.limits)?;
                if refs.is_empty() {
                    break;
                }
                self.max_time_s = self.deadline(t, &refs);
                let old = self.executor.replace(ExecutorState::new(refs));
                if self.first_executor.is_none() {
                    self.first_executor = old;
                }
                self.attempt_plan = p;
                self.attempt_start = (from, t);
                self.control_step(&obs);
            }
            let (l, r) = (self.command.wheel_left_m_s, self.command.wheel_right_m_s);
            let period = self.cfg.rates.control_period_s();
            self.peak_wheel_m_s = self.peak_wheel_m_s.max(l.abs()).max(r.abs());
            let accel = (l - self.last_wheels.0)
                .abs()
                .max((r - self.last_wheels.1).abs())
                / period;
            self.peak_wheel_accel_m_s2 = self.peak_wheel_accel_m_s2.max(accel);
            self.last_wheels = (l, r);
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
            if out_of_time && self.executor.is_some() {
                let theta = self.theta_hat_rad;
                self.end_attempt(t, &truth, reading, theta, o);
            }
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

    /// The time limit for references started at `t_s` ([`deadline_s`]).
    fn deadline(&self, t_s: f64, refs: &References) -> f64 {
        deadline_s(self.cfg.max_time_s, self.cfg.settle_s, t_s, refs)
    }

    /// Steps the current executor on `obs` and counts bad and saturated steps.
    fn control_step(&mut self, obs: &Observation) {
        let ex = self.executor.as_mut().expect("built before the first step");
        self.command = step(ex, obs, &self.exec_cfg);
        match self.command.status {
            Status::Running | Status::Done => {}
            Status::LandmarkLost | Status::InvalidObservation => self.bad_steps += 1,
        }
        if self.command.saturated {
            self.saturated_steps += 1;
        }
    }

    /// Records the end of the current attempt at `t_s`.
    fn end_attempt(
        &mut self,
        t_s: f64,
        truth: &Pose,
        reading: Reduced,
        theta_seen_rad: f64,
        outcome: Outcome,
    ) {
        let est = estimated_pose(self.landmark_estimate, reading, theta_seen_rad);
        let g = &self.goal;
        let primitives = self
            .executor
            .as_ref()
            .map(|e| e.stats().to_vec())
            .unwrap_or_default();
        self.attempts.push(Attempt {
            index: self.attempts.len() as u32,
            plan: self.attempt_plan.clone(),
            start_estimate: self.attempt_start.0,
            t_start_s: self.attempt_start.1,
            t_end_s: t_s,
            outcome,
            end_estimate: est,
            estimated_position_error_m: (est.x_m - g.x_m).hypot(est.y_m - g.y_m),
            estimated_yaw_error_rad: wrap_angle(est.theta_rad - g.theta_rad),
            position_error_m: (truth.x_m - g.x_m).hypot(truth.y_m - g.y_m),
            yaw_error_rad: wrap_angle(truth.theta_rad - g.theta_rad),
            within_tolerance: self.cfg.replan.within(&est, g),
            primitives,
        });
    }

    /// The attempts so far (the original plan first).
    pub fn attempts(&self) -> &[Attempt] {
        &self.attempts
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
        let (references, primitives) = match self.first_executor.as_ref().or(self.executor.as_ref())
        {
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
            attempts: self.attempts,
            peak_wheel_speed_m_s: self.peak_wheel_m_s,
            peak_wheel_accel_m_s2: self.peak_wheel_accel_m_s2,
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

/// The simulated time of tick `k`, `k / sim_rate_hz` seconds: the one formula that the runner and
/// the process graph in lockstep share, so that both see bit-identical times.
pub fn tick_time_s(sim_rate_hz: f64, k: u64) -> f64 {
    k as f64 / sim_rate_hz
}

/// The time limit of a mission for references started at `t_s`: `max_time_s` when given, else
/// `t_s + Σ(τ + settle) + 5 s`. The process graph's supervisor uses the same limit.
pub fn deadline_s(max_time_s: Option<f64>, settle_s: f64, t_s: f64, refs: &References) -> f64 {
    max_time_s.unwrap_or_else(|| {
        t_s + refs
            .as_slice()
            .iter()
            .map(|r| r.tau_s + settle_s)
            .sum::<f64>()
            + 5.0
    })
}
