//! Controllers (paper Section 7), references and the primitive executor (issue 3 §2).
//!
//! Everything here works in the paper's frames ([`crate::geometry`]): the landmark reading is a
//! [`Reduced`](crate::geometry::Reduced) point (+y heading, +x right), θ is counter-clockwise in
//! the realistic space, the bearing ϕ is clockwise-positive.
//!
//! # The two primitives
//! - **Straight line** of signed length `d` over `[0, τ]` (Eq. 11–20; with estimation error
//!   Eq. 28, i.e. the same law fed the *estimated* heading): references `x* = x₀`,
//!   `y*(t) = y₀ − d·s(t)`, `θ* = θ₀`; errors `e = (x − x*, y − y*, wrap(θ̂ − θ*))`; command
//!   `V = L⁺(−K e − R)` ([`line::line_velocities`]).
//! - **Rotation in place** by a signed angle `Δθ` (counter-clockwise positive; the paper's α is
//!   clockwise-positive, `α = −Δθ`): `ϕ*(t) = ϕ₀ + Δθ·s(t)`, `v = 0`,
//!   `ω = −k₃·wrap(ϕ − ϕ*) + ϕ̇*` (Eq. 40, [`rotation::rotation_velocities`]).
//!
//! Both use, by default, the cosine profile `s(t) = (1 − cos(πt/τ))/2` (`s = 1` after τ), whose
//! peak rate is π/2 times its mean, so `τ = π|d|/(2 v_max)` and `τ = π|Δθ|/(2 ω_max)` with
//! `ω_max = v_max/b` ([`reference`](mod@reference)). Commands are saturated at the wheels keeping
//! the curvature ([`saturation::saturate`]).
//!
//! # Velocity profiles (issue 8 §1)
//! [`Limits::profile`] selects the profile `s(t)` of every primitive ([`ReferenceProfile`],
//! serialised lowercase, default `cosine`, the paper's). The cosine profile runs each primitive
//! at 2/π of its peak on average, so a mission takes π/2 times the planner's (bang-bang) optimal
//! time. `trapezoid` accelerates at the wheel bound `a_max` ([`Limits::wheel_accel_max_m_s2`]),
//! cruises at `f·v_max` and decelerates; a rotation's wheels run at `b·ω`, so it cruises at
//! `f·v_max/b` and accelerates at `a_max/b` ([`reference::timing_for`]). The controllers are the
//! same, fed the trapezoid's rate `ṡ` as feedforward (its mean over the hold with
//! [`Feedforward::Hold`]). With `f < 1` ([`TRAPEZOID_SPEED_FRACTION`] = 0.9) the feedback keeps
//! `(1 − f)·v_max` of headroom at cruise. A primitive of amount `A` takes `A/V + V/a` (or
//! `2√(A/a)` when too short to reach `V`) against the planner's `A/v_max`: the ratio approaches
//! `1/f` only when the acceleration phases `V/a` are short against the primitive.
//!
//! # References
//! [`References::build`] precomputes every primitive's reference from the plan and the **first**
//! landmark reading (paper Section 2): the landmark's world position is known from that reading
//! (at the start frame the reading *is* the world position), so the nominal pose at the start of
//! each primitive, and the reading and heading expected there, follow from the plan alone. A
//! primitive therefore tracks the nominal landmark path, and corrects the errors left by the
//! previous primitives instead of inheriting them.
//!
//! # Executor
//! [`executor::step`] runs the references primitive by primitive: a pure state machine over
//! [`Observation`]s that returns a [`Command`] (see its docs for the switching rule and the
//! handling of a lost landmark).
//!
//! # A limitation of the straight-line law (not in the paper)
//! `L` (Eq. 13) has rank 2 and `Lᵀ n = 0` for `n = (1, 0, −y)`: the combination `e_x − y·e_θ`
//! (the robot's lateral offset from the nominal line, to first order) cannot be changed by a
//! rotation, only by driving with a heading error. With `K e ∥ n`, i.e. `e_y = 0` and
//! `e_θ = −(k₁/k₃)·y·e_x`, Eq. 20 commands `v = ω = 0`: a lateral offset left at the end of a line
//! is an equilibrium. Theorem 3's global convergence therefore holds for errors in the range of
//! `L` (along-track and heading errors), not for a lateral offset of the robot; see the tests in
//! `line.rs`.

pub mod executor;
pub mod line;
pub mod reference;
pub mod rotation;
pub mod saturation;

pub use executor::{
    Command, ExecutorConfig, ExecutorState, Feedforward, Mode, Observation, PrimitiveStats, Status,
    Tolerances, step,
};
pub use reference::{
    Desired, MAX_PRIMITIVES, Primitive, PrimitiveKind, PrimitiveRef, ReferenceError,
    ReferenceProfile, References, TrackingErrors,
};
pub use saturation::{Saturated, saturate};

use serde::{Deserialize, Serialize};

/// Controller gains `K = diag(k₁, k₂, k₃)` (Eq. 18). `k₁` acts on `e_x`, `k₂` on `e_y`, `k₃` on
/// `e_θ` of a straight line and on `e_ϕ` of a rotation (Eq. 40). Units: 1/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// Gain on `e_x`, 1/s.
    pub k1: f64,
    /// Gain on `e_y`, 1/s.
    pub k2: f64,
    /// Gain on `e_θ` (line) and `e_ϕ` (rotation), 1/s.
    pub k3: f64,
}

impl Gains {
    /// `K = k·I`.
    pub const fn uniform(k: f64) -> Self {
        Self {
            k1: k,
            k2: k,
            k3: k,
        }
    }

    /// The paper's gains without disturbance, `K = I` (Section 8.2).
    pub const PAPER_ND: Gains = Gains::uniform(1.0);

    /// The paper's gains with disturbances, `K = 5·I` (Section 8.2).
    pub const PAPER_DISTURBED: Gains = Gains::uniform(5.0);

    /// Checks that every gain is finite and `≥ 0`.
    pub fn validate(&self) -> Result<(), ReferenceError> {
        for (what, g) in [("k1", self.k1), ("k2", self.k2), ("k3", self.k3)] {
            if !(g.is_finite() && g >= 0.0) {
                return Err(ReferenceError::InvalidParameter {
                    what,
                    why: "gains must be finite and >= 0",
                });
            }
        }
        Ok(())
    }
}

impl Default for Gains {
    /// [`Gains::PAPER_ND`].
    fn default() -> Self {
        Self::PAPER_ND
    }
}

/// The velocity limits the references and the saturation use.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Half axle length `b` (centre to each wheel), metres.
    pub half_axle_m: f64,
    /// Bound `v_max` on each wheel's ground speed, m/s (the saturation bound).
    pub wheel_speed_max_m_s: f64,
    /// The references peak at this fraction of the limits (`0 < f ≤ 1`): `τ = π|d|/(2 f v_max)`,
    /// `τ = π|Δθ|/(2 f ω_max)`. 1 (the default) puts the reference's peak exactly at the wheel
    /// bound; a smaller value leaves the feedback some headroom before the saturation. The
    /// trapezoid cruises at `f·v_max` (`f·ω_max`); [`TRAPEZOID_SPEED_FRACTION`] is the value the
    /// experiments use with it.
    pub reference_speed_fraction: f64,
    /// Bound on each wheel's acceleration, m/s², used by the [`ReferenceProfile::Trapezoid`]
    /// profile only (a line accelerates at `a_max`, a rotation at `a_max/b`). Defaults to the
    /// P3-DX profile's `base.wheel_accel_max_m_s2` (0.3 m/s²).
    #[serde(default = "default_wheel_accel")]
    pub wheel_accel_max_m_s2: f64,
    /// The velocity profile of the references; default [`ReferenceProfile::Cosine`] (the
    /// paper's). Serialised lowercase: `profile = "trapezoid"`.
    #[serde(default)]
    pub profile: ReferenceProfile,
}

/// The speed fraction `f` the experiments use with the trapezoid (issue 8 §1): the reference
/// cruises at 90 % of the wheel bound, which leaves 10 % (0.05 m/s on the P3-DX) to the feedback
/// before the saturation scales the command down. The cosine profile keeps the paper's `f = 1`
/// (its peak is reached for an instant only).
pub const TRAPEZOID_SPEED_FRACTION: f64 = 0.9;

fn default_wheel_accel() -> f64 {
    crate::profile::RobotProfile::p3dx()
        .base
        .wheel_accel_max_m_s2
}

impl Limits {
    /// The P3-DX's wheel acceleration bound, m/s² (`profiles/p3dx.toml`; what
    /// [`Limits::new`] uses).
    pub const P3DX_WHEEL_ACCEL_M_S2: f64 = 0.3;

    /// Limits with `reference_speed_fraction = 1`, the cosine profile and the P3-DX's wheel
    /// acceleration bound ([`Limits::P3DX_WHEEL_ACCEL_M_S2`]).
    pub const fn new(half_axle_m: f64, wheel_speed_max_m_s: f64) -> Self {
        Self {
            half_axle_m,
            wheel_speed_max_m_s,
            reference_speed_fraction: 1.0,
            wheel_accel_max_m_s2: Self::P3DX_WHEEL_ACCEL_M_S2,
            profile: ReferenceProfile::Cosine,
        }
    }

    /// The limits of a robot base (its speed and acceleration bounds), cosine profile.
    pub fn from_base(base: &crate::profile::Base) -> Self {
        Self {
            wheel_accel_max_m_s2: base.wheel_accel_max_m_s2,
            ..Self::new(base.half_axle_m, base.wheel_speed_max_m_s)
        }
    }

    /// The same limits with the trapezoidal profile cruising at `speed_fraction` of the bounds
    /// (e.g. [`TRAPEZOID_SPEED_FRACTION`]).
    pub const fn trapezoid(self, speed_fraction: f64) -> Self {
        Self {
            profile: ReferenceProfile::Trapezoid,
            reference_speed_fraction: speed_fraction,
            ..self
        }
    }

    /// The largest angular acceleration in place, `a_max / b`, rad/s².
    pub fn angular_accel_max_rad_s2(&self) -> f64 {
        self.wheel_accel_max_m_s2 / self.half_axle_m
    }

    /// The largest rotation rate in place, `ω_max = v_max / b`, rad/s.
    pub fn omega_max_rad_s(&self) -> f64 {
        self.wheel_speed_max_m_s / self.half_axle_m
    }

    /// Checks that `b` and `v_max` are finite and `> 0`, and the fraction in `(0, 1]`.
    pub fn validate(&self) -> Result<(), ReferenceError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.half_axle_m) {
            return Err(ReferenceError::InvalidParameter {
                what: "half_axle_m",
                why: "must be a finite number > 0",
            });
        }
        if !pos(self.wheel_speed_max_m_s) {
            return Err(ReferenceError::InvalidParameter {
                what: "wheel_speed_max_m_s",
                why: "must be a finite number > 0",
            });
        }
        let f = self.reference_speed_fraction;
        if !(f.is_finite() && f > 0.0 && f <= 1.0) {
            return Err(ReferenceError::InvalidParameter {
                what: "reference_speed_fraction",
                why: "must be in (0, 1]",
            });
        }
        if self.profile == ReferenceProfile::Trapezoid && !pos(self.wheel_accel_max_m_s2) {
            return Err(ReferenceError::InvalidParameter {
                what: "wheel_accel_max_m_s2",
                why: "must be a finite number > 0 for the trapezoid profile",
            });
        }
        Ok(())
    }
}

impl Default for Limits {
    /// The P3-DX base ([`crate::profile::RobotProfile::p3dx`]).
    fn default() -> Self {
        Self::from_base(&crate::profile::RobotProfile::p3dx().base)
    }
}
