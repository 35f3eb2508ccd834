//! References of the motion primitives, precomputed from the plan and the first landmark reading
//! (paper Section 2, Eq. 11, Eq. 33 with PAPER_NOTES' signs).
//!
//! Every primitive's reference is a small `Copy` [`PrimitiveRef`]: its kind, signed amount, τ and
//! the **nominal** state at its start — the robot pose the plan reaches there, the landmark reading
//! expected at that pose, and its bearing and range. [`References`] holds up to
//! [`MAX_PRIMITIVES`] of them in a fixed-size array, so a process can publish it as one sample.

use super::Limits;
use crate::geometry::{Pose, Reduced, World, reduced_to_world, world_to_reduced, wrap_angle};
use crate::planner::{Plan, Segment};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The most primitives a [`References`] holds (the paper: "at most five motion primitives").
pub const MAX_PRIMITIVES: usize = 5;

/// Why references could not be built.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ReferenceError {
    /// The plan has more non-zero primitives than [`MAX_PRIMITIVES`].
    #[error("the plan has {count} primitives, at most {MAX_PRIMITIVES} are supported")]
    TooManyPrimitives {
        /// The number of non-zero primitives.
        count: usize,
    },
    /// An input is NaN or infinite.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// A parameter is out of range.
    #[error("invalid parameter {what}: {why}")]
    InvalidParameter {
        /// The parameter.
        what: &'static str,
        /// Why it is rejected.
        why: &'static str,
    },
    /// The nominal robot position at the start of a rotation is on the landmark: its bearing
    /// (the rotation's feedback) is not defined.
    #[error("the landmark is at the robot's nominal position at the start of primitive {index}")]
    LandmarkAtRobot {
        /// The primitive's index.
        index: usize,
    },
}

/// The kind of a motion primitive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[repr(u8)]
pub enum PrimitiveKind {
    /// A straight line (Eq. 11–20); the amount is the signed distance, metres, forward positive.
    #[default]
    Line = 0,
    /// A rotation in place (Eq. 33–40); the amount is the signed angle, radians,
    /// counter-clockwise positive.
    Rotation = 1,
}

impl TryFrom<u8> for PrimitiveKind {
    type Error = u8;

    /// `0` → line, `1` → rotation; anything else is returned as the error.
    fn try_from(v: u8) -> Result<Self, u8> {
        match v {
            0 => Ok(Self::Line),
            1 => Ok(Self::Rotation),
            other => Err(other),
        }
    }
}

/// One primitive of a plan, before its reference is computed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Primitive {
    /// Line or rotation.
    pub kind: PrimitiveKind,
    /// Signed distance (m, forward positive) or angle (rad, counter-clockwise positive).
    pub amount: f64,
}

impl Primitive {
    /// A straight line of signed length `d_m` (forward positive).
    pub const fn line(d_m: f64) -> Self {
        Self {
            kind: PrimitiveKind::Line,
            amount: d_m,
        }
    }

    /// A rotation in place by the signed angle `dtheta_rad` (counter-clockwise positive).
    pub const fn rotation(dtheta_rad: f64) -> Self {
        Self {
            kind: PrimitiveKind::Rotation,
            amount: dtheta_rad,
        }
    }

    /// The primitive of a planner segment (the planner's signs are the same in every frame).
    pub fn from_segment(s: &Segment) -> Self {
        match *s {
            Segment::Turn { angle_rad } => Self::rotation(angle_rad),
            Segment::Go { distance_m } => Self::line(distance_m),
        }
    }

    /// The nominal pose reached by running this primitive from `q` (exact).
    pub fn apply(&self, q: &Pose) -> Pose {
        match self.kind {
            PrimitiveKind::Line => {
                let (s, c) = q.theta_rad.sin_cos();
                Pose::new(
                    q.x_m + self.amount * c,
                    q.y_m + self.amount * s,
                    q.theta_rad,
                )
            }
            PrimitiveKind::Rotation => Pose::new(q.x_m, q.y_m, q.theta_rad + self.amount),
        }
    }
}

/// The cosine profile `s(t) = (1 − cos(πt/τ))/2` on `[0, τ]`, 0 before and 1 after; a primitive
/// with `τ = 0` is complete at once.
pub fn shape(t_s: f64, tau_s: f64) -> f64 {
    if tau_s <= 0.0 || t_s >= tau_s {
        1.0
    } else if t_s <= 0.0 {
        0.0
    } else {
        0.5 * (1.0 - (PI * t_s / tau_s).cos())
    }
}

/// The rate of [`shape`]: `ṡ(t) = (π/2τ)·sin(πt/τ)` inside `(0, τ)`, 0 elsewhere, 1/s.
pub fn shape_rate(t_s: f64, tau_s: f64) -> f64 {
    if tau_s <= 0.0 || t_s <= 0.0 || t_s >= tau_s {
        0.0
    } else {
        PI / (2.0 * tau_s) * (PI * t_s / tau_s).sin()
    }
}

/// The velocity profile of the references (issue 8 §1): how a primitive's progress `s(t)` goes
/// from 0 to 1 over `[0, τ]`. In TOML/JSON: `"cosine"` or `"trapezoid"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[repr(u8)]
pub enum ReferenceProfile {
    /// The paper's half cosine `s(t) = (1 − cos(πt/τ))/2` ([`shape`]): smooth, but its mean rate is
    /// 2/π of its peak, so a primitive takes π/2 of its time at the speed bound.
    #[default]
    Cosine = 0,
    /// Trapezoidal rate ([`trapezoid_shape`]): constant acceleration `a` up to the peak rate,
    /// cruise, constant deceleration `a` to rest (a triangle when the primitive is too short to
    /// reach the peak). The peak rate is `f·v_max` (line) or `f·ω_max = f·v_max/b` (rotation), the
    /// acceleration `a_max` (line) or `a_max/b` (rotation), with `f` =
    /// [`Limits::reference_speed_fraction`] and `a_max` = [`Limits::wheel_accel_max_m_s2`]: the
    /// wheels never exceed `f·v_max` nor `a_max` on the reference.
    Trapezoid = 1,
}

impl ReferenceProfile {
    /// The configuration name, `"cosine"` or `"trapezoid"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            ReferenceProfile::Cosine => "cosine",
            ReferenceProfile::Trapezoid => "trapezoid",
        }
    }

    /// Parses [`ReferenceProfile::as_str`]; `None` for anything else.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "cosine" => Some(ReferenceProfile::Cosine),
            "trapezoid" => Some(ReferenceProfile::Trapezoid),
            _ => None,
        }
    }
}

impl std::fmt::Display for ReferenceProfile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl TryFrom<u8> for ReferenceProfile {
    type Error = u8;

    /// `0` → cosine, `1` → trapezoid; anything else is returned as the error.
    fn try_from(v: u8) -> Result<Self, u8> {
        match v {
            0 => Ok(Self::Cosine),
            1 => Ok(Self::Trapezoid),
            other => Err(other),
        }
    }
}

/// The trapezoidal profile on `[0, τ]` with ramp time `t_a` (`0 < t_a ≤ τ/2`; clamped to
/// `τ/2`): with peak rate `r = 1/(τ − t_a)`, `s = r t²/(2 t_a)` while accelerating,
/// `s = r (t − t_a/2)` while cruising and `s = 1 − r (τ − t)²/(2 t_a)` while decelerating; 0
/// before, 1 after; `τ = 0` (or `t_a ≤ 0`) is complete at once.
pub fn trapezoid_shape(t_s: f64, tau_s: f64, ramp_s: f64) -> f64 {
    if tau_s <= 0.0 || ramp_s <= 0.0 || t_s >= tau_s {
        return 1.0;
    }
    if t_s <= 0.0 {
        return 0.0;
    }
    let ta = ramp_s.min(0.5 * tau_s);
    let r = 1.0 / (tau_s - ta);
    if t_s < ta {
        0.5 * r * t_s * t_s / ta
    } else if t_s <= tau_s - ta {
        r * (t_s - 0.5 * ta)
    } else {
        let u = tau_s - t_s;
        1.0 - 0.5 * r * u * u / ta
    }
}

/// The rate of [`trapezoid_shape`] (continuous, piecewise linear), 1/s.
pub fn trapezoid_shape_rate(t_s: f64, tau_s: f64, ramp_s: f64) -> f64 {
    if tau_s <= 0.0 || ramp_s <= 0.0 || t_s <= 0.0 || t_s >= tau_s {
        return 0.0;
    }
    let ta = ramp_s.min(0.5 * tau_s);
    let r = 1.0 / (tau_s - ta);
    if t_s < ta {
        r * t_s / ta
    } else if t_s <= tau_s - ta {
        r
    } else {
        r * (tau_s - t_s) / ta
    }
}

/// The reference state of a primitive at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Desired {
    /// `x*`: the landmark's reference x in the reduced space, metres.
    pub x_m: f64,
    /// `y*`: the landmark's reference y in the reduced space, metres.
    pub y_m: f64,
    /// `θ*`: the reference heading in the realistic space, radians (not wrapped).
    pub theta_rad: f64,
    /// `ϕ*`: the landmark's reference bearing, radians, clockwise-positive (not wrapped).
    pub phi_rad: f64,
    /// `ρ*`: the landmark's reference range, metres.
    pub rho_m: f64,
    /// The nominal robot pose in the realistic space at this instant.
    pub pose: Pose,
}

/// Tracking errors of a reading and heading against a [`Desired`] state. Angles are wrapped to
/// `(−π, π]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingErrors {
    /// `e_x = x − x*`, metres.
    pub x_m: f64,
    /// `e_y = y − y*`, metres.
    pub y_m: f64,
    /// `e_θ = wrap(θ̂ − θ*)`, radians.
    pub theta_rad: f64,
    /// `e_ϕ = wrap(ϕ − ϕ*)`, radians.
    pub phi_rad: f64,
    /// `e_ρ = ρ − ρ*`, metres.
    pub rho_m: f64,
}

impl TrackingErrors {
    /// The errors of `reading` and the heading `theta_rad` (estimated, or true) against `d`.
    pub fn new(reading: Reduced, theta_rad: f64, d: &Desired) -> Self {
        let p = reading.to_polar();
        Self {
            x_m: reading.x_m - d.x_m,
            y_m: reading.y_m - d.y_m,
            theta_rad: wrap_angle(theta_rad - d.theta_rad),
            phi_rad: wrap_angle(p.phi_rad - d.phi_rad),
            rho_m: p.rho_m - d.rho_m,
        }
    }
}

/// The precomputed reference of one primitive: kind, amount, τ and the nominal start state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PrimitiveRef {
    /// Line or rotation.
    pub kind: PrimitiveKind,
    /// Signed distance (m) or angle (rad, counter-clockwise positive).
    pub amount: f64,
    /// Duration of the reference profile, seconds.
    pub tau_s: f64,
    /// The velocity profile (the default, [`ReferenceProfile::Cosine`], is the paper's).
    pub profile: ReferenceProfile,
    /// The ramp time `t_a` of a [`ReferenceProfile::Trapezoid`] (acceleration and deceleration
    /// each take `t_a`), seconds; unused by the cosine profile.
    pub ramp_s: f64,
    /// The nominal robot pose at the start (realistic space).
    pub pose0: Pose,
    /// The landmark reading expected at `pose0` (`x₀`, `y₀`; reduced space).
    pub reading0: Reduced,
    /// Its bearing `ϕ₀ = atan2(x₀, y₀)`, radians, clockwise-positive.
    pub phi0_rad: f64,
    /// Its range `ρ₀`, metres.
    pub rho0_m: f64,
}

impl PrimitiveRef {
    /// The progress `s(t)` of the primitive's profile, from 0 at `t = 0` to 1 at `t ≥ τ`.
    pub fn progress(&self, t_s: f64) -> f64 {
        match self.profile {
            ReferenceProfile::Cosine => shape(t_s, self.tau_s),
            ReferenceProfile::Trapezoid => trapezoid_shape(t_s, self.tau_s, self.ramp_s),
        }
    }

    /// The rate `ṡ(t)` of [`PrimitiveRef::progress`], 1/s.
    pub fn progress_rate(&self, t_s: f64) -> f64 {
        match self.profile {
            ReferenceProfile::Cosine => shape_rate(t_s, self.tau_s),
            ReferenceProfile::Trapezoid => trapezoid_shape_rate(t_s, self.tau_s, self.ramp_s),
        }
    }

    /// The reference at time `t_s` since the primitive started (held at its final value after τ).
    pub fn desired(&self, t_s: f64) -> Desired {
        let s = self.progress(t_s);
        let q = &self.pose0;
        match self.kind {
            PrimitiveKind::Line => {
                let x = self.reading0.x_m;
                let y = self.reading0.y_m - self.amount * s;
                let (sn, cs) = q.theta_rad.sin_cos();
                let along = self.amount * s;
                Desired {
                    x_m: x,
                    y_m: y,
                    theta_rad: q.theta_rad,
                    phi_rad: x.atan2(y),
                    rho_m: x.hypot(y),
                    pose: Pose::new(q.x_m + along * cs, q.y_m + along * sn, q.theta_rad),
                }
            }
            PrimitiveKind::Rotation => {
                let turn = self.amount * s;
                let phi = self.phi0_rad + turn;
                let (sn, cs) = phi.sin_cos();
                Desired {
                    x_m: self.rho0_m * sn,
                    y_m: self.rho0_m * cs,
                    theta_rad: q.theta_rad + turn,
                    phi_rad: phi,
                    rho_m: self.rho0_m,
                    pose: Pose::new(q.x_m, q.y_m, q.theta_rad + turn),
                }
            }
        }
    }

    /// The feedforward rate of the primitive's reference at `t_s`: `ẏ*` (m/s) of a line, `ϕ̇*`
    /// (rad/s) of a rotation.
    ///
    /// With `hold_s = None` it is the paper's instantaneous rate (Eq. 14, Eq. 36). With
    /// `Some(h)` it is the mean rate over the coming hold `[t, t + h]`, `(r*(t+h) − r*(t))/h`,
    /// which a zero-order-held command follows exactly.
    pub fn feedforward(&self, t_s: f64, hold_s: Option<f64>) -> f64 {
        let rate = match hold_s {
            Some(h) if h > 0.0 => (self.progress(t_s + h) - self.progress(t_s)) / h,
            _ => self.progress_rate(t_s),
        };
        match self.kind {
            PrimitiveKind::Line => -self.amount * rate,
            PrimitiveKind::Rotation => self.amount * rate,
        }
    }

    /// The nominal pose at the end of the primitive.
    pub fn end_pose(&self) -> Pose {
        Primitive {
            kind: self.kind,
            amount: self.amount,
        }
        .apply(&self.pose0)
    }
}

/// τ of a primitive from the velocity limits: the cosine profile's peak rate is π/2 times its
/// mean, so `τ = π|d|/(2 f v_max)` for a line and `τ = π|Δθ|/(2 f ω_max)` for a rotation
/// (`ω_max = v_max / b`, `f` = [`Limits::reference_speed_fraction`]). At the peak the wheels run at
/// exactly `f·v_max`.
///
/// This is the cosine profile's τ whatever [`Limits::profile`] says; [`timing_for`] gives the
/// profile's own τ and ramp.
pub fn tau_for(p: &Primitive, limits: &Limits) -> f64 {
    let f = limits.reference_speed_fraction;
    match p.kind {
        PrimitiveKind::Line => PI * p.amount.abs() / (2.0 * f * limits.wheel_speed_max_m_s),
        PrimitiveKind::Rotation => PI * p.amount.abs() / (2.0 * f * limits.omega_max_rad_s()),
    }
}

/// `(τ, t_a)` of a primitive under [`Limits::profile`]: for the cosine profile
/// `(`[`tau_for`]`, 0)`; for the trapezoid, with amount `A = |d|` or `|Δθ|`, peak rate
/// `V = f·v_max` or `f·v_max/b` and acceleration `a = a_max` or `a_max/b` (the wheel speed of a
/// rotation is `b·ω`): `t_a = V/a`, `τ = A/V + V/a` when `A ≥ V²/a`, else the triangle
/// `t_a = √(A/a)`, `τ = 2 t_a`.
pub fn timing_for(p: &Primitive, limits: &Limits) -> (f64, f64) {
    match limits.profile {
        ReferenceProfile::Cosine => (tau_for(p, limits), 0.0),
        ReferenceProfile::Trapezoid => {
            let f = limits.reference_speed_fraction;
            let a_wheel = limits.wheel_accel_max_m_s2;
            let (v, a) = match p.kind {
                PrimitiveKind::Line => (f * limits.wheel_speed_max_m_s, a_wheel),
                PrimitiveKind::Rotation => {
                    (f * limits.omega_max_rad_s(), a_wheel / limits.half_axle_m)
                }
            };
            let amount = p.amount.abs();
            if amount == 0.0 {
                (0.0, 0.0)
            } else if amount >= v * v / a {
                (amount / v + v / a, v / a)
            } else {
                let ta = (amount / a).sqrt();
                (2.0 * ta, ta)
            }
        }
    }
}

/// The references of a whole plan, in order, in a fixed-size array.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct References {
    prims: [PrimitiveRef; MAX_PRIMITIVES],
    len: usize,
    /// The landmark's world position, from the first reading.
    pub landmark: World,
    /// The robot's pose at the start of the plan (realistic space).
    pub start: Pose,
}

impl References {
    /// Precomputes the references of `primitives` run from `start` (normally [`Pose::START`]),
    /// knowing the landmark's first reading there. Zero-amount primitives are dropped.
    pub fn build(
        primitives: &[Primitive],
        first_reading: Reduced,
        start: Pose,
        limits: &Limits,
    ) -> Result<Self, ReferenceError> {
        limits.validate()?;
        if !(first_reading.x_m.is_finite() && first_reading.y_m.is_finite()) {
            return Err(ReferenceError::NonFinite {
                what: "first reading",
            });
        }
        if !(start.x_m.is_finite() && start.y_m.is_finite() && start.theta_rad.is_finite()) {
            return Err(ReferenceError::NonFinite { what: "start pose" });
        }
        if primitives.iter().any(|p| !p.amount.is_finite()) {
            return Err(ReferenceError::NonFinite {
                what: "primitive amount",
            });
        }
        let count = primitives.iter().filter(|p| p.amount != 0.0).count();
        if count > MAX_PRIMITIVES {
            return Err(ReferenceError::TooManyPrimitives { count });
        }
        let landmark = reduced_to_world(&start, first_reading);
        let mut out = References {
            prims: [PrimitiveRef::default(); MAX_PRIMITIVES],
            len: 0,
            landmark,
            start,
        };
        let mut q = start;
        for p in primitives.iter().filter(|p| p.amount != 0.0) {
            let reading0 = world_to_reduced(&q, landmark);
            let polar = reading0.to_polar();
            if p.kind == PrimitiveKind::Rotation && (polar.rho_m.is_nan() || polar.rho_m <= 1e-9) {
                return Err(ReferenceError::LandmarkAtRobot { index: out.len });
            }
            let (tau_s, ramp_s) = timing_for(p, limits);
            out.prims[out.len] = PrimitiveRef {
                kind: p.kind,
                amount: p.amount,
                tau_s,
                profile: limits.profile,
                ramp_s,
                pose0: q,
                reading0,
                phi0_rad: polar.phi_rad,
                rho0_m: polar.rho_m,
            };
            out.len += 1;
            q = p.apply(&q);
        }
        Ok(out)
    }

    /// The references of a planner [`Plan`] (its segments in order) from [`Pose::START`].
    pub fn from_plan(
        plan: &Plan,
        first_reading: Reduced,
        limits: &Limits,
    ) -> Result<Self, ReferenceError> {
        let mut prims = [Primitive::default(); MAX_PRIMITIVES];
        let mut n = 0;
        for s in plan.segments.iter().filter(|s| !s.is_zero()) {
            if n == MAX_PRIMITIVES {
                return Err(ReferenceError::TooManyPrimitives {
                    count: plan.segments.iter().filter(|s| !s.is_zero()).count(),
                });
            }
            prims[n] = Primitive::from_segment(s);
            n += 1;
        }
        Self::build(&prims[..n], first_reading, Pose::START, limits)
    }

    /// The same references with explicit durations instead of the ones from the limits (e.g.
    /// the paper's Section 8.2: `d = 3 m` in `τ = 3 s`), one per primitive, each finite and
    /// `≥ 0`. The commands may then exceed the limits and be saturated. A trapezoid keeps its
    /// ramp's share of τ (`t_a/τ`).
    pub fn with_durations(mut self, taus_s: &[f64]) -> Result<Self, ReferenceError> {
        if taus_s.len() != self.len {
            return Err(ReferenceError::InvalidParameter {
                what: "durations",
                why: "need exactly one per primitive",
            });
        }
        if taus_s.iter().any(|t| !(t.is_finite() && *t >= 0.0)) {
            return Err(ReferenceError::InvalidParameter {
                what: "durations",
                why: "must be finite and >= 0",
            });
        }
        for (p, &t) in self.prims.iter_mut().zip(taus_s) {
            if p.tau_s > 0.0 {
                p.ramp_s *= t / p.tau_s;
            }
            p.tau_s = t;
        }
        Ok(self)
    }

    /// The number of primitives.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there is no primitive (the goal is the start).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The references, in order.
    pub fn as_slice(&self) -> &[PrimitiveRef] {
        &self.prims[..self.len]
    }

    /// The `i`-th reference.
    pub fn get(&self, i: usize) -> Option<&PrimitiveRef> {
        self.as_slice().get(i)
    }

    /// The sum of the primitives' τ, seconds.
    pub fn total_tau_s(&self) -> f64 {
        self.as_slice().iter().map(|p| p.tau_s).sum()
    }

    /// The nominal pose at the end of the plan.
    pub fn end_pose(&self) -> Pose {
        self.as_slice()
            .last()
            .map_or(self.start, PrimitiveRef::end_pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::integrate;
    use proptest::prelude::*;

    fn limits() -> Limits {
        Limits::new(0.2, 0.5)
    }

    #[test]
    fn shape_is_a_half_cosine_with_peak_rate_pi_over_two_times_the_mean() {
        let tau = 2.0;
        assert_eq!(shape(0.0, tau), 0.0);
        assert_eq!(shape(tau, tau), 1.0);
        assert!((shape(1.0, tau) - 0.5).abs() < 1e-15);
        // The mean rate is 1/τ; the peak (at τ/2) is π/2 of it.
        assert!((shape_rate(1.0, tau) - PI / 2.0 / tau).abs() < 1e-15);
        assert_eq!(shape_rate(3.0, tau), 0.0);
        assert_eq!(shape(0.3, 0.0), 1.0);
    }

    #[test]
    fn tau_puts_the_reference_peak_at_the_wheel_bound() {
        let l = limits();
        // Line: peak of |ẏ*| is the wheel speed bound.
        let p = Primitive::line(-1.3);
        let tau = tau_for(&p, &l);
        let peak = 1.3 * shape_rate(tau / 2.0, tau);
        assert!((peak - 0.5).abs() < 1e-12);
        // Rotation: peak ω·b is the wheel speed bound.
        let p = Primitive::rotation(2.0);
        let tau = tau_for(&p, &l);
        let peak = 2.0 * shape_rate(tau / 2.0, tau) * l.half_axle_m;
        assert!((peak - 0.5).abs() < 1e-12);
    }

    fn trapezoid_limits() -> Limits {
        Limits {
            wheel_accel_max_m_s2: 0.3,
            ..limits().trapezoid(0.9)
        }
    }

    #[test]
    fn trapezoid_shape_is_continuous_and_monotone_with_the_rate_as_its_derivative() {
        for (tau, ta) in [(3.0, 1.0), (2.0, 1.0), (2.0, 5.0), (1.0, 0.01)] {
            assert_eq!(trapezoid_shape(0.0, tau, ta), 0.0);
            assert_eq!(trapezoid_shape(tau, tau, ta), 1.0);
            let n = 4000;
            let h = tau / f64::from(n);
            let mut prev = 0.0;
            for i in 1..=n {
                let t = f64::from(i) * h;
                let s = trapezoid_shape(t, tau, ta);
                assert!(s >= prev - 1e-15 && s <= 1.0, "monotone at t = {t}");
                assert!(
                    s - prev < 2.0 * h / (tau - ta.min(tau / 2.0)),
                    "continuous at t = {t}"
                );
                // The midpoint rate is the chord's slope (exact on each quadratic piece; off by
                // at most the acceleration times h on a chord across a kink).
                let ta_c = ta.min(tau / 2.0);
                let accel = 1.0 / ((tau - ta_c) * ta_c);
                let mid = trapezoid_shape_rate(t - 0.5 * h, tau, ta);
                assert!(
                    ((s - prev) / h - mid).abs() < 1e-9 + accel * h,
                    "rate at t = {t}"
                );
                prev = s;
            }
        }
        // Peak rate 1/(τ − t_a) (the mean rate over [0, τ] is 1/τ).
        assert!((trapezoid_shape_rate(1.5, 3.0, 1.0) - 0.5).abs() < 1e-15);
        assert_eq!(trapezoid_shape(0.5, 0.0, 0.1), 1.0);
        assert_eq!(trapezoid_shape_rate(3.5, 3.0, 1.0), 0.0);
    }

    #[test]
    fn trapezoid_timing_respects_the_wheel_speed_and_acceleration_bounds() {
        let l = trapezoid_limits();
        let (b, vmax, amax, f) = (l.half_axle_m, l.wheel_speed_max_m_s, 0.3, 0.9);
        for p in [
            Primitive::line(3.0),
            Primitive::line(-0.2),
            Primitive::rotation(3.0),
            Primitive::rotation(-0.4),
            Primitive::rotation(40.0),
        ] {
            let refs = References::build(&[p], Reduced::new(1.0, 2.0), Pose::START, &l).unwrap();
            let r = refs.get(0).unwrap();
            assert_eq!(r.profile, ReferenceProfile::Trapezoid);
            // Wheel speed of the reference: |ẏ*| for a line, b·|ϕ̇*| for a rotation.
            let wheel = |t: f64| {
                let rate = r.feedforward(t, None).abs();
                if p.kind == PrimitiveKind::Line {
                    rate
                } else {
                    b * rate
                }
            };
            let (mut peak_v, mut peak_a) = (0.0f64, 0.0f64);
            let h = r.tau_s / 2000.0;
            for i in 0..2000 {
                let t = f64::from(i) * h;
                peak_v = peak_v.max(wheel(t));
                peak_a = peak_a.max((wheel(t + h) - wheel(t)).abs() / h);
            }
            assert!(peak_v <= f * vmax + 1e-12, "{p:?}: {peak_v}");
            assert!(peak_a <= amax * (1.0 + 1e-6), "{p:?}: {peak_a}");
            // Long primitives cruise at f·v_max; short ones are triangles at a_max.
            let (tau, ta) = timing_for(&p, &l);
            let a = p.amount.abs()
                * if p.kind == PrimitiveKind::Line {
                    1.0
                } else {
                    b
                };
            if a >= (f * vmax).powi(2) / amax {
                assert!((peak_v - f * vmax).abs() < 1e-9);
                assert!((tau - (a / (f * vmax) + f * vmax / amax)).abs() < 1e-12);
            } else {
                assert!((tau - 2.0 * ta).abs() < 1e-15);
                assert!((tau - 2.0 * (a / amax).sqrt()).abs() < 1e-12);
            }
            assert!((r.desired(r.tau_s).pose.theta_rad - r.end_pose().theta_rad).abs() < 1e-12);
        }
        // The cosine profile is unchanged by the acceleration bound.
        let p = Primitive::line(1.0);
        assert_eq!(timing_for(&p, &limits()), (tau_for(&p, &limits()), 0.0));
        // A trapezoid needs an acceleration bound.
        let bad = Limits {
            wheel_accel_max_m_s2: 0.0,
            ..trapezoid_limits()
        };
        assert!(References::build(&[p], Reduced::new(1.0, 2.0), Pose::START, &bad).is_err());
    }

    #[test]
    fn profile_names_round_trip() {
        for p in [ReferenceProfile::Cosine, ReferenceProfile::Trapezoid] {
            assert_eq!(ReferenceProfile::parse(p.as_str()), Some(p));
            assert_eq!(ReferenceProfile::try_from(p as u8), Ok(p));
            let j = serde_json::to_string(&p).unwrap();
            assert_eq!(j, format!("\"{}\"", p.as_str()));
            assert_eq!(serde_json::from_str::<ReferenceProfile>(&j).unwrap(), p);
        }
        assert_eq!(ReferenceProfile::default(), ReferenceProfile::Cosine);
        assert_eq!(ReferenceProfile::parse("Cosine"), None);
        // Limits without the new keys still deserialise (cosine, the P3-DX acceleration).
        let l: Limits = serde_json::from_str(
            r#"{"half_axle_m": 0.2, "wheel_speed_max_m_s": 0.5, "reference_speed_fraction": 1.0}"#,
        )
        .unwrap();
        assert_eq!(l, Limits::new(0.2, 0.5));
        let l: Limits = serde_json::from_str(
            r#"{"half_axle_m": 0.2, "wheel_speed_max_m_s": 0.5, "reference_speed_fraction": 0.9,
                "wheel_accel_max_m_s2": 1.0, "profile": "trapezoid"}"#,
        )
        .unwrap();
        assert_eq!(l.profile, ReferenceProfile::Trapezoid);
    }

    #[test]
    fn errors_and_bad_input() {
        let l = limits();
        let r = Reduced::new(1.0, 2.0);
        let six = [Primitive::line(1.0); 6];
        assert_eq!(
            References::build(&six, r, Pose::START, &l),
            Err(ReferenceError::TooManyPrimitives { count: 6 })
        );
        assert!(matches!(
            References::build(&[Primitive::line(f64::NAN)], r, Pose::START, &l),
            Err(ReferenceError::NonFinite { .. })
        ));
        assert!(matches!(
            References::build(&[], Reduced::new(f64::NAN, 0.0), Pose::START, &l),
            Err(ReferenceError::NonFinite { .. })
        ));
        // A line onto the landmark, then a rotation there: the bearing is undefined.
        let at = References::build(
            &[Primitive::line(2.0), Primitive::rotation(1.0)],
            Reduced::new(0.0, 2.0),
            Pose::START,
            &l,
        );
        assert_eq!(at, Err(ReferenceError::LandmarkAtRobot { index: 1 }));
        // Zero primitives are dropped.
        let refs = References::build(
            &[
                Primitive::rotation(0.0),
                Primitive::line(1.0),
                Primitive::line(0.0),
            ],
            r,
            Pose::START,
            &l,
        )
        .unwrap();
        assert_eq!(refs.len(), 1);
        assert!(References::build(&[], r, Pose::START, &Limits::new(0.0, 1.0)).is_err());
    }

    #[test]
    fn explicit_durations_replace_the_limits() {
        let refs = References::build(
            &[Primitive::line(3.0)],
            Reduced::new(1.0, 4.0),
            Pose::START,
            &limits(),
        )
        .unwrap();
        let paper = refs.with_durations(&[3.0]).unwrap();
        let p = paper.get(0).unwrap();
        assert_eq!(p.tau_s, 3.0);
        // Section 8.2: the reference's mean speed is d/τ = 1 m/s, its peak π/2 m/s.
        assert!((p.feedforward(1.5, None) + PI / 2.0).abs() < 1e-12);
        assert!((p.desired(3.0).y_m - 1.0).abs() < 1e-15);
        assert!(refs.with_durations(&[]).is_err());
        assert!(refs.with_durations(&[-1.0]).is_err());
        assert!(refs.with_durations(&[f64::NAN]).is_err());
    }

    #[test]
    fn landmark_path_of_a_rotation_and_a_line_matches_the_paper_section_2() {
        // A clockwise rotation by α moves the landmark counter-clockwise in the reduced space (ϕ
        // decreases by α); a forward line of d decreases y by d at constant x.
        let l = limits();
        let refs = References::build(
            &[Primitive::rotation(-0.5), Primitive::line(1.0)],
            Reduced::new(1.0, 2.0),
            Pose::START,
            &l,
        )
        .unwrap();
        let rot = refs.get(0).unwrap();
        let end = rot.desired(rot.tau_s);
        assert!((end.phi_rad - (rot.phi0_rad - 0.5)).abs() < 1e-15);
        let line = refs.get(1).unwrap();
        assert!((line.reading0.x_m - end.x_m).abs() < 1e-12);
        assert!((line.reading0.y_m - end.y_m).abs() < 1e-12);
        let lend = line.desired(line.tau_s + 1.0);
        assert!((lend.x_m - line.reading0.x_m).abs() < 1e-15);
        assert!((lend.y_m - (line.reading0.y_m - 1.0)).abs() < 1e-15);
    }

    proptest! {
        /// Ground truth: the reference reading at every instant is the landmark as seen (Eq. 3)
        /// from the nominal pose, obtained by integrating the plan's nominal velocities exactly.
        #[test]
        fn references_are_the_landmark_seen_from_the_nominal_trajectory(
            a1 in -3.0f64..3.0, d in -3.0f64..3.0, a2 in -3.0f64..3.0,
            lx in -4.0f64..4.0, ly in -4.0f64..4.0, frac in 0.0f64..1.3, trap in any::<bool>()) {
            let l = if trap { trapezoid_limits() } else { limits() };
            let landmark = World::new(lx, ly);
            prop_assume!(lx.hypot(ly) > 0.1);
            let first = world_to_reduced(&Pose::START, landmark);
            let prims = [Primitive::rotation(a1), Primitive::line(d), Primitive::rotation(a2)];
            let refs = References::build(&prims, first, Pose::START, &l);
            prop_assume!(refs.is_ok());
            let refs = refs.unwrap();
            prop_assert_eq!(refs.len(), 3);
            prop_assert!((refs.landmark.x_m - lx).abs() < 1e-15);
            let mut q = Pose::START;
            for (p, r) in prims.iter().zip(refs.as_slice()) {
                let t = frac * r.tau_s;
                // The nominal motion: (v, ω) held constant over [0, t] reproduces s(t) only at
                // the ends; integrate the profile's exact displacement instead.
                let s = r.progress(t);
                if !trap {
                    prop_assert_eq!(s, shape(t, r.tau_s));
                }
                let qt = match p.kind {
                    PrimitiveKind::Line => integrate(&q, p.amount * s, 0.0, 1.0),
                    PrimitiveKind::Rotation => integrate(&q, 0.0, p.amount * s, 1.0),
                };
                let want = world_to_reduced(&qt, landmark);
                let got = r.desired(t);
                prop_assert!((got.x_m - want.x_m).abs() < 1e-9);
                prop_assert!((got.y_m - want.y_m).abs() < 1e-9);
                prop_assert!((got.theta_rad - qt.theta_rad).abs() < 1e-12);
                prop_assert!((got.pose.x_m - qt.x_m).abs() < 1e-12);
                prop_assert!((got.pose.y_m - qt.y_m).abs() < 1e-12);
                let polar = want.to_polar();
                prop_assert!(wrap_angle(got.phi_rad - polar.phi_rad).abs() < 1e-9);
                prop_assert!((got.rho_m - polar.rho_m).abs() < 1e-9);
                q = p.apply(&q);
                let end = r.end_pose();
                prop_assert!((end.x_m - q.x_m).abs() < 1e-12 && (end.y_m - q.y_m).abs() < 1e-12);
            }
        }

        /// The discrete feedforward summed over the holds gives the exact total amount.
        #[test]
        fn discrete_feedforward_integrates_to_the_amount(d in -3.0f64..3.0, h in 0.01f64..0.3,
                                                          trap in any::<bool>()) {
            let l = if trap { trapezoid_limits() } else { limits() };
            let r = References::build(&[Primitive::line(d)], Reduced::new(1.0, 1.0),
                                      Pose::START, &l).unwrap();
            prop_assume!(r.len() == 1);
            let p = r.get(0).unwrap();
            let mut sum = 0.0;
            let mut t = 0.0;
            while t < p.tau_s {
                sum += p.feedforward(t, Some(h)) * h;
                t += h;
            }
            prop_assert!((sum + d).abs() < 1e-9);
        }
    }
}
