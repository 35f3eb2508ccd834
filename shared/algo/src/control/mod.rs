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
//! Both use the cosine profile `s(t) = (1 − cos(πt/τ))/2` (`s = 1` after τ), whose peak rate is
//! π/2 times its mean, so `τ = π|d|/(2 v_max)` and `τ = π|Δθ|/(2 ω_max)` with `ω_max = v_max/b`
//! ([`reference`](mod@reference)). Commands are saturated at the wheels keeping the curvature
//! ([`saturation::saturate`]).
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
    Desired, MAX_PRIMITIVES, Primitive, PrimitiveKind, PrimitiveRef, ReferenceError, References,
    TrackingErrors,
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
    /// bound; a smaller value leaves the feedback some headroom before the saturation.
    pub reference_speed_fraction: f64,
}

impl Limits {
    /// Limits with `reference_speed_fraction = 1`.
    pub const fn new(half_axle_m: f64, wheel_speed_max_m_s: f64) -> Self {
        Self {
            half_axle_m,
            wheel_speed_max_m_s,
            reference_speed_fraction: 1.0,
        }
    }

    /// The limits of a robot base.
    pub fn from_base(base: &crate::profile::Base) -> Self {
        Self::new(base.half_axle_m, base.wheel_speed_max_m_s)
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
        Ok(())
    }
}

impl Default for Limits {
    /// The P3-DX base ([`crate::profile::RobotProfile::p3dx`]).
    fn default() -> Self {
        Self::from_base(&crate::profile::RobotProfile::p3dx().base)
    }
}
