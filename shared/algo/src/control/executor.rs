//! The primitive executor: a pure state machine that runs the references primitive by primitive.
//!
//! [`step`] takes the state, one [`Observation`] (the landmark reading, the heading estimate and
//! its time) and the configuration, and returns the [`Command`] to hold until the next step. It
//! does not allocate and never returns a non-finite command.
//!
//! # Time
//! Each primitive has its own clock, `t = 0` at the step that starts it. The clock advances by the
//! observation-time difference between consecutive steps, but only over an interval in which the
//! executor was tracking (it had issued a tracking command at the earlier step): while the
//! landmark is lost the robot is commanded to stop and the reference waits for it.
//!
//! # Switching
//! A primitive ends at the first step with `t ≥ τ` at which its errors are within
//! [`Tolerances`] (line: `|e_x|, |e_y| ≤ position_m` and `|e_θ| ≤ angle_rad`; rotation:
//! `|e_ϕ| ≤ angle_rad`), or, failing that, at the first step with `t ≥ τ + settle_s` (the
//! primitive is then recorded as `timed_out`). The next primitive starts at that same step, so its
//! command is computed from the same observation. In [`Mode::OpenLoop`] a primitive ends at the
//! first step with `t ≥ τ`. After the last primitive the executor is [`Status::Done`] and commands
//! zero.
//!
//! # Bad input
//! An observation with `valid = false` (landmark lost) gives a zero command and
//! [`Status::LandmarkLost`]; non-finite values, or a landmark closer than `min_range_m` (its
//! bearing is meaningless), give a zero command and [`Status::InvalidObservation`]. The open loop
//! does not need observations and keeps running on its clock (it still needs finite times).

use super::line::line_velocities;
use super::reference::{
    Desired, MAX_PRIMITIVES, PrimitiveKind, PrimitiveRef, References, TrackingErrors,
};
use super::rotation::rotation_velocities;
use super::saturation::saturate;
use super::{Gains, Limits};
use crate::geometry::Reduced;

/// Closed loop (the paper's controllers) or open loop (the nominal feedforward commands only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Eq. 20/28 for lines, Eq. 40 for rotations.
    #[default]
    ClosedLoop,
    /// `v = −ẏ*`, `ω = 0` for lines and `v = 0`, `ω = ϕ̇*` for rotations: the references' nominal
    /// commands without feedback, switched on time only.
    OpenLoop,
}

/// How the reference rate (`ẏ*`, `ϕ̇*`) enters the command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Feedforward {
    /// The paper's instantaneous rate at the observation time (Eq. 14, Eq. 36).
    #[default]
    Continuous,
    /// The mean rate over the coming control period (the command is held for `period_s`), which
    /// a zero-order-held command follows exactly.
    Hold {
        /// The control period, seconds.
        period_s: f64,
    },
}

impl Feedforward {
    fn hold(&self) -> Option<f64> {
        match *self {
            Feedforward::Continuous => None,
            Feedforward::Hold { period_s } => Some(period_s),
        }
    }
}

/// Convergence tolerances of the switching rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// On `|e_x|` and `|e_y|` of a line, metres.
    pub position_m: f64,
    /// On `|e_θ|` of a line and `|e_ϕ|` of a rotation, radians.
    pub angle_rad: f64,
}

impl Default for Tolerances {
    /// 2 mm and 0.1°.
    fn default() -> Self {
        Self {
            position_m: 0.002,
            angle_rad: 0.1_f64.to_radians(),
        }
    }
}

/// The executor's configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecutorConfig {
    /// `K = diag(k₁, k₂, k₃)`.
    pub gains: Gains,
    /// Wheel-speed bound and half axle for the saturation.
    pub limits: Limits,
    /// Closed or open loop.
    pub mode: Mode,
    /// How the reference rate enters the command.
    pub feedforward: Feedforward,
    /// Convergence tolerances.
    pub tolerances: Tolerances,
    /// How long after τ a primitive may take to converge before it is switched anyway, seconds.
    pub settle_s: f64,
    /// Readings closer than this are invalid (the bearing is meaningless), metres.
    pub min_range_m: f64,
}

impl Default for ExecutorConfig {
    /// Closed loop, `K = I`, the P3-DX limits, continuous feedforward, default tolerances, 1 s to
    /// settle, 5 cm minimum range.
    fn default() -> Self {
        Self {
            gains: Gains::default(),
            limits: Limits::default(),
            mode: Mode::ClosedLoop,
            feedforward: Feedforward::Continuous,
            tolerances: Tolerances::default(),
            settle_s: 1.0,
            min_range_m: 0.05,
        }
    }
}

/// One input of the executor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Observation {
    /// The landmark in the reduced space, metres.
    pub reading: Reduced,
    /// The heading estimate θ̂ in the realistic space, radians (counter-clockwise, unwrapped).
    pub theta_hat_rad: f64,
    /// The time of the reading, seconds (any origin; only differences are used).
    pub t_s: f64,
    /// False when the landmark was not seen.
    pub valid: bool,
}

/// The executor's status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum Status {
    /// Executing a primitive.
    #[default]
    Running = 0,
    /// All primitives done; the command is zero.
    Done = 1,
    /// The landmark is lost: the command is zero and the primitive's clock waits.
    LandmarkLost = 2,
    /// The observation is non-finite or too close to be used: zero command, the clock waits.
    InvalidObservation = 3,
}

impl TryFrom<u8> for Status {
    type Error = u8;

    /// The inverse of `status as u8`; an unknown value is returned as the error.
    fn try_from(v: u8) -> Result<Self, u8> {
        match v {
            0 => Ok(Self::Running),
            1 => Ok(Self::Done),
            2 => Ok(Self::LandmarkLost),
            3 => Ok(Self::InvalidObservation),
            other => Err(other),
        }
    }
}

/// The executor's output: the command to hold until the next step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Linear velocity, m/s, forward positive.
    pub v_m_s: f64,
    /// Angular velocity, rad/s, counter-clockwise positive.
    pub omega_rad_s: f64,
    /// Left wheel ground speed, m/s.
    pub wheel_left_m_s: f64,
    /// Right wheel ground speed, m/s.
    pub wheel_right_m_s: f64,
    /// The primitive being executed (the number of primitives once done).
    pub primitive_index: usize,
    /// What happened.
    pub status: Status,
    /// True when the wheel-speed saturation scaled the controller's command.
    pub saturated: bool,
}

impl Command {
    fn zero(index: usize, status: Status) -> Self {
        Self {
            primitive_index: index,
            status,
            ..Self::default()
        }
    }
}

/// Tracking statistics of one primitive.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PrimitiveStats {
    /// Line or rotation.
    pub kind: PrimitiveKind,
    /// Observation time of the step that started it, seconds (NaN until started).
    pub t_start_s: f64,
    /// Observation time of the step that ended it, seconds (NaN until finished).
    pub t_end_s: f64,
    /// The primitive's own clock when it ended (excludes the time the landmark was lost), s.
    pub duration_s: f64,
    /// Steps with a usable observation.
    pub steps: u32,
    /// Steps with a lost or invalid observation.
    pub bad_steps: u32,
    /// Steps whose command was saturated.
    pub saturated_steps: u32,
    /// Sum of the squared errors over the usable steps (the fields are squared units).
    pub sum_sq: TrackingErrors,
    /// Largest absolute errors over the usable steps.
    pub max_abs: TrackingErrors,
    /// The errors at the step that ended it.
    pub final_errors: TrackingErrors,
    /// True when it has ended.
    pub finished: bool,
    /// True when it ended on the timeout, not on convergence (closed loop only).
    pub timed_out: bool,
}

impl PrimitiveStats {
    fn new(kind: PrimitiveKind) -> Self {
        Self {
            kind,
            t_start_s: f64::NAN,
            t_end_s: f64::NAN,
            ..Self::default()
        }
    }

    /// Root-mean-square errors over the usable steps (zeros when there were none).
    pub fn rms(&self) -> TrackingErrors {
        if self.steps == 0 {
            return TrackingErrors::default();
        }
        let n = f64::from(self.steps);
        let s = &self.sum_sq;
        TrackingErrors {
            x_m: (s.x_m / n).sqrt(),
            y_m: (s.y_m / n).sqrt(),
            theta_rad: (s.theta_rad / n).sqrt(),
            phi_rad: (s.phi_rad / n).sqrt(),
            rho_m: (s.rho_m / n).sqrt(),
        }
    }

    fn record(&mut self, e: &TrackingErrors) {
        self.steps += 1;
        let (s, m) = (&mut self.sum_sq, &mut self.max_abs);
        s.x_m += e.x_m * e.x_m;
        s.y_m += e.y_m * e.y_m;
        s.theta_rad += e.theta_rad * e.theta_rad;
        s.phi_rad += e.phi_rad * e.phi_rad;
        s.rho_m += e.rho_m * e.rho_m;
        m.x_m = m.x_m.max(e.x_m.abs());
        m.y_m = m.y_m.max(e.y_m.abs());
        m.theta_rad = m.theta_rad.max(e.theta_rad.abs());
        m.phi_rad = m.phi_rad.max(e.phi_rad.abs());
        m.rho_m = m.rho_m.max(e.rho_m.abs());
    }
}

/// The executor's state (`Copy`, fixed size).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecutorState {
    refs: References,
    index: usize,
    elapsed_s: f64,
    last_t_s: f64,
    tracking: bool,
    started: bool,
    done: bool,
    stats: [PrimitiveStats; MAX_PRIMITIVES],
    desired: Desired,
    errors: TrackingErrors,
}

impl ExecutorState {
    /// A fresh executor for `refs`, at the start of its first primitive.
    pub fn new(refs: References) -> Self {
        let mut stats = [PrimitiveStats::default(); MAX_PRIMITIVES];
        for (s, r) in stats.iter_mut().zip(refs.as_slice()) {
            *s = PrimitiveStats::new(r.kind);
        }
        let desired = refs.get(0).map(|r| r.desired(0.0)).unwrap_or_default();
        Self {
            refs,
            index: 0,
            elapsed_s: 0.0,
            last_t_s: f64::NAN,
            tracking: false,
            started: false,
            done: refs.is_empty(),
            stats,
            desired,
            errors: TrackingErrors::default(),
        }
    }

    /// The references being executed.
    pub fn references(&self) -> &References {
        &self.refs
    }

    /// The index of the current primitive (`references().len()` once done).
    pub fn index(&self) -> usize {
        self.index
    }

    /// The current primitive's own clock, seconds.
    pub fn elapsed_s(&self) -> f64 {
        self.elapsed_s
    }

    /// True once every primitive has ended.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The reference at the last step.
    pub fn desired(&self) -> &Desired {
        &self.desired
    }

    /// The tracking errors at the last step with a usable observation.
    pub fn errors(&self) -> &TrackingErrors {
        &self.errors
    }

    /// The statistics of every primitive, in order.
    pub fn stats(&self) -> &[PrimitiveStats] {
        &self.stats[..self.refs.len()]
    }
}

fn converged(kind: PrimitiveKind, e: &TrackingErrors, tol: &Tolerances) -> bool {
    match kind {
        PrimitiveKind::Line => {
            e.x_m.abs() <= tol.position_m
                && e.y_m.abs() <= tol.position_m
                && e.theta_rad.abs() <= tol.angle_rad
        }
        PrimitiveKind::Rotation => e.phi_rad.abs() <= tol.angle_rad,
    }
}

fn usable(obs: &Observation, cfg: &ExecutorConfig) -> Result<(), Status> {
    if !obs.valid {
        return Err(Status::LandmarkLost);
    }
    let finite =
        obs.reading.x_m.is_finite() && obs.reading.y_m.is_finite() && obs.theta_hat_rad.is_finite();
    if !finite || obs.reading.x_m.hypot(obs.reading.y_m) < cfg.min_range_m {
        return Err(Status::InvalidObservation);
    }
    Ok(())
}

/// Small slack on `t ≥ τ`: the clock is a sum of float periods.
const TIME_EPS_S: f64 = 1e-9;

fn velocities(
    r: &PrimitiveRef,
    obs: &Observation,
    e: &TrackingErrors,
    t: f64,
    cfg: &ExecutorConfig,
) -> (f64, f64) {
    let ff = r.feedforward(t, cfg.feedforward.hold());
    match (cfg.mode, r.kind) {
        (Mode::ClosedLoop, PrimitiveKind::Line) => line_velocities(obs.reading, e, ff, &cfg.gains),
        (Mode::ClosedLoop, PrimitiveKind::Rotation) => {
            rotation_velocities(e.phi_rad, ff, cfg.gains.k3)
        }
        (Mode::OpenLoop, PrimitiveKind::Line) => (-ff, 0.0),
        (Mode::OpenLoop, PrimitiveKind::Rotation) => (0.0, ff),
    }
}

/// One step of the executor (see the module docs): the command to hold until the next step.
pub fn step(state: &mut ExecutorState, obs: &Observation, cfg: &ExecutorConfig) -> Command {
    let n = state.refs.len();
    if state.done {
        state.tracking = false;
        return Command::zero(n, Status::Done);
    }
    if !obs.t_s.is_finite() {
        state.tracking = false;
        if let Some(s) = state.stats.get_mut(state.index) {
            s.bad_steps += 1;
        }
        return Command::zero(state.index, Status::InvalidObservation);
    }
    // Advance the primitive's clock over the interval in which a tracking command was held.
    if state.tracking && state.last_t_s.is_finite() {
        state.elapsed_s += (obs.t_s - state.last_t_s).max(0.0);
    }
    state.last_t_s = obs.t_s;
    if !state.started {
        state.started = true;
        state.stats[0].t_start_s = obs.t_s;
    }

    let open = cfg.mode == Mode::OpenLoop;
    let ok = usable(obs, cfg);
    if let Err(status) = ok
        && !open
    {
        state.tracking = false;
        state.stats[state.index].bad_steps += 1;
        return Command::zero(state.index, status);
    }
    let have_obs = ok.is_ok();

    // Switch primitives while the current one has ended (a zero-τ primitive ends at once).
    loop {
        let r = state.refs.as_slice()[state.index];
        let t = state.elapsed_s;
        state.desired = r.desired(t);
        let e = if have_obs {
            TrackingErrors::new(obs.reading, obs.theta_hat_rad, &state.desired)
        } else {
            TrackingErrors::default()
        };
        if have_obs {
            state.errors = e;
        }
        if t + TIME_EPS_S < r.tau_s {
            break;
        }
        let conv = open || (have_obs && converged(r.kind, &e, &cfg.tolerances));
        let timeout = t + TIME_EPS_S >= r.tau_s + cfg.settle_s.max(0.0);
        if !(conv || timeout) {
            break;
        }
        let s = &mut state.stats[state.index];
        if have_obs {
            s.record(&e);
            s.final_errors = e;
        }
        s.finished = true;
        s.timed_out = !conv;
        s.duration_s = t;
        s.t_end_s = obs.t_s;
        state.index += 1;
        state.elapsed_s = 0.0;
        if state.index == n {
            state.done = true;
            state.tracking = false;
            return Command::zero(n, Status::Done);
        }
        state.stats[state.index].t_start_s = obs.t_s;
    }

    let r = state.refs.as_slice()[state.index];
    let e = state.errors;
    let (v, w) = velocities(&r, obs, &e, state.elapsed_s, cfg);
    let sat = saturate(v, w, &cfg.limits);
    let s = &mut state.stats[state.index];
    if have_obs {
        s.record(&e);
        s.final_errors = e;
    } else {
        s.bad_steps += 1;
    }
    // Non-finite gains or limits (the configuration is not validated here) end up here too.
    if !(v.is_finite() && w.is_finite() && sat.v_m_s.is_finite() && sat.omega_rad_s.is_finite()) {
        state.tracking = false;
        return Command::zero(state.index, Status::InvalidObservation);
    }
    let saturated = sat.scale < 1.0;
    if saturated {
        s.saturated_steps += 1;
    }
    state.tracking = true;
    Command {
        v_m_s: sat.v_m_s,
        omega_rad_s: sat.omega_rad_s,
        wheel_left_m_s: sat.wheel_left_m_s,
        wheel_right_m_s: sat.wheel_right_m_s,
        primitive_index: state.index,
        status: Status::Running,
        saturated,
    }
}
