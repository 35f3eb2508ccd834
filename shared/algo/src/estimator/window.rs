//! θ from a sliding window of landmark readings and the wheel odometry, fitted jointly
//! (issue 8 §2): a fixed-lag smoother of the robot's recent poses about the landmark.
//!
//! The paper's method ([`super::GeometricEstimator`]) and the fused filter
//! ([`super::FusedEstimator`]) reduce every pair of readings to one heading increment
//! `2·atan(Δx / (y_i + y_{i−1}))` and linearise it at the *measured* readings, which is where
//! it is worst: abeam (`y_i + y_{i−1} ≈ 0`) the increment is 0/0 and its noise is unbounded.
//! [`WindowEstimator`] instead keeps the robot's last `N` poses as unknowns and explains the
//! readings themselves, so nothing is ever divided by `y_i + y_{i−1}`: abeam a reading still
//! fixes the range and bearing, and what it leaves open (how far the robot moved tangentially)
//! is taken from the odometry, both its heading and — through
//! [`WindowEstimator::update_pose`] — its distance.
//!
//! # Model
//! The frame is the paper's world frame moved to the landmark (`L = 0`). Slot `j` of the window
//! holds `s_j = (x_j, y_j, θ_j, b^θ_j, b^s_j)`: the robot's position and heading and the
//! odometry's heading and distance **biases** (per update). Every update adds one slot; the
//! window's cost, minimised by Gauss–Newton, is `½·Σ wᵢ·eᵢ²` over
//!
//! ```text
//! reading j:   h(s_j) − z_j,  h = (−x sin θ + y cos θ, −x cos θ − y sin θ)      σ(ρ_j) each
//! arc j:       l_j = −Δx sin θ̄ + Δy cos θ̄                                    arc_sigma_m
//! heading j:   (θ_j − θ_{j−1}) − (δθ^odo_j − b^θ_j)                          σ_o² + (k_o δθ)²
//! distance j:  t_j / sinc(Δθ_j/2) − (δs^odo_j − b^s_j)                        σ_s² + (k_s δs)²
//!              (heading and distance jointly Gaussian, correlation ρ; the distance only with
//!              update_pose)
//! bias walk j: b_j − b_{j−1}                                                  walk σ per update
//! prior:       the marginal of everything that left the window (θ₀ exact at the start)
//! ```
//!
//! with `(Δx, Δy) = p_j − p_{j−1}`, `θ̄ = (θ_{j−1} + θ_j)/2`, `t_j = Δx cos θ̄ + Δy sin θ̄`: one
//! arc of constant `(v, ω)` per update (Theorem 2's assumption) has `l_j = 0` and length
//! `t_j / sinc(Δθ_j/2)`. The normal equations are block-tridiagonal (each slot touches its
//! neighbours only) and are solved by block elimination from the oldest slot to the newest, whose
//! last block is the newest pose's marginal information
//! ([`WindowEstimator::variance_rad2`]). When the window is full, the oldest slot is
//! marginalised out (Schur complement of the factors that touch it) into the prior on the next.
//! The estimate is the newest slot's `θ`: it uses the readings up to the current one only.
//!
//! # Properties
//! - **Exact on noiseless arcs** when the odometry agrees with the motion: the true poses then
//!   make every residual zero, and Gauss–Newton, started from the previous estimate advanced by
//!   the odometry, stays there. Without odometry it starts from the paper's increment and is
//!   exact too, except after a 0/0 step (as the paper's method, which holds there). With noisy
//!   odometry and noiseless readings it is not exact (the fit is a compromise weighted by the
//!   configured σ's).
//! - **Abeam**, the reading's information on the tangential motion vanishes smoothly and the
//!   odometry's heading and distance carry it; the biases, learnt on the well-conditioned steps
//!   before, are removed from both. Nothing is ill-conditioned in the arithmetic (a Levenberg
//!   damping of `1e-9` relative keeps every block positive definite).
//! - A **lost reading** ([`Quality::InvalidInput`]) leaves its slot to the odometry. With
//!   neither a reading nor an odometry increment, no slot is added and the next one spans the gap
//!   as one arc.
//! - An **outlier**: the increase of the minimal cost caused by the new reading is twice its
//!   innovation's squared Mahalanobis distance; beyond [`WindowConfig::gate_sigmas`]² the reading
//!   is dropped ([`Quality::IllConditioned`]). A second rejection in a row restarts the window at
//!   the new reading (θ and its variance carried over), so a real jump cannot lock it out.
//! - Readings or odometry beyond [`MAX_INPUT_M`] are treated as missing; θ is never NaN.
//!
//! The per-update work is a few passes over a window of at most [`MAX_WINDOW`] slots held in
//! fixed-size arrays (`nalgebra` 5×5 blocks): nothing is allocated.
//!
//! # Measured
//! `lodestar experiment estimator-noise` compares it with the paper's method and the fused
//! filter. Most of its gain over the fused filter comes from the odometry's **distance**
//! (`update_pose`): fed the heading only ([`WindowEstimator::update`]) it is about as good as
//! the fused filter; the window's length adds a little (2 slots vs 12).

use super::{HeadingEstimate, Quality, delta_theta};
use crate::geometry::{Pose, Reduced, wrap_angle};
use nalgebra::{Matrix5, Vector5};
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

/// Largest window, slots.
pub const MAX_WINDOW: usize = 32;

/// Readings and odometry displacements larger than this, metres, are treated as missing.
pub const MAX_INPUT_M: f64 = 1e4;

/// Standard deviation of `θ₀`, radians: the start heading is known (it defines the frame); a
/// small finite value keeps the arithmetic uniform.
const THETA0_SIGMA_RAD: f64 = 1e-6;

/// Smallest standard deviation turned into a weight (a zero σ means "as good as exact").
const MIN_SIGMA: f64 = 1e-6;

/// Variance of a heading increment before the first reading when the odometry is missing, rad².
const UNKNOWN_VAR_RAD2: f64 = 1e4;

const X: usize = 0;
const Y: usize = 1;
const TH: usize = 2;
const BT: usize = 3;
const BS: usize = 4;

/// Configuration of the [`WindowEstimator`]. In TOML every field is optional.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindowConfig {
    /// θ at the start, radians (the paper: `π/2`).
    pub theta0_rad: f64,
    /// Slots in the window, `2..=MAX_WINDOW` (default 12; one slot per update).
    pub window: usize,
    /// Gauss–Newton iterations per update, at least 1 (default 3; it stops earlier once the
    /// step is below `1e-10`).
    pub iterations: usize,
    /// Standard deviation of each coordinate of a reading at short range, metres (default
    /// `0.003`, as the fused estimator).
    pub reading_sigma_m: f64,
    /// Standard deviation of a reading coordinate per metre of range (default `0.001`); the
    /// reading's σ is `max(reading_sigma_m, reading_sigma_rel·ρ)`.
    pub reading_sigma_rel: f64,
    /// Standard deviation of the sideways offset from one arc per update, metres (default
    /// `0.001`; the motion between two readings is assumed to be one arc, as the paper's).
    pub arc_sigma_m: f64,
    /// Standard deviation of the odometry's heading increment per update, radians (default
    /// `0.02`).
    pub odometry_sigma_rad: f64,
    /// Additional standard deviation of the heading increment per radian turned (default `0.05`).
    pub odometry_sigma_per_rad: f64,
    /// Standard deviation of the odometry's distance increment per update, metres (default
    /// `0.02`; only with [`WindowEstimator::update_pose`]).
    pub odometry_sigma_m: f64,
    /// Additional standard deviation of the distance increment per metre driven (default
    /// `0.05`).
    pub odometry_sigma_per_m: f64,
    /// Correlation of the odometry's heading and distance errors in one update, in `(−1, 1)`
    /// (default 0).
    pub odometry_correlation: f64,
    /// Prior standard deviation of the odometry's heading bias, radians per update (default
    /// `0.01`).
    pub odometry_bias_sigma_rad: f64,
    /// Random walk of the heading bias, radians per update per update (default `0.001`).
    pub odometry_bias_walk_rad: f64,
    /// Prior standard deviation of the odometry's distance bias, metres per update (default
    /// `0.01`).
    pub odometry_bias_sigma_m: f64,
    /// Random walk of the distance bias, metres per update per update (default `0.001`).
    pub odometry_bias_walk_m: f64,
    /// Innovation gate, standard deviations (default `5`; `f64::INFINITY` never rejects).
    pub gate_sigmas: f64,
}

impl Default for WindowConfig {
    fn default() -> Self {
        Self {
            theta0_rad: FRAC_PI_2,
            window: 12,
            iterations: 3,
            reading_sigma_m: 0.003,
            reading_sigma_rel: 0.001,
            arc_sigma_m: 0.001,
            odometry_sigma_rad: 0.02,
            odometry_sigma_per_rad: 0.05,
            odometry_sigma_m: 0.02,
            odometry_sigma_per_m: 0.05,
            odometry_correlation: 0.0,
            odometry_bias_sigma_rad: 0.01,
            odometry_bias_walk_rad: 0.001,
            odometry_bias_sigma_m: 0.01,
            odometry_bias_walk_m: 0.001,
            gate_sigmas: 5.0,
        }
    }
}

/// A [`WindowConfig`] value out of range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("invalid window heading estimator configuration: {field} {why}")]
pub struct InvalidWindowConfig {
    /// The field.
    pub field: &'static str,
    /// What it must be.
    pub why: &'static str,
}

impl WindowConfig {
    /// Checks every value's range: `theta0_rad` finite; `window` in `2..=MAX_WINDOW`;
    /// `iterations ≥ 1`; every σ finite and ≥ 0, the odometry's `odometry_sigma_rad` and
    /// `odometry_sigma_m` > 0; `gate_sigmas > 0` (may be infinite).
    pub fn validate(&self) -> Result<(), InvalidWindowConfig> {
        let bad = |field, why| Err(InvalidWindowConfig { field, why });
        let non_neg = |v: f64| v.is_finite() && v >= 0.0;
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !self.theta0_rad.is_finite() {
            return bad("theta0_rad", "must be finite");
        }
        if !(2..=MAX_WINDOW).contains(&self.window) {
            return bad("window", "must be in 2..=32");
        }
        if self.iterations == 0 {
            return bad("iterations", "must be at least 1");
        }
        for (field, v) in [
            ("reading_sigma_m", self.reading_sigma_m),
            ("reading_sigma_rel", self.reading_sigma_rel),
            ("arc_sigma_m", self.arc_sigma_m),
            ("odometry_sigma_per_rad", self.odometry_sigma_per_rad),
            ("odometry_sigma_per_m", self.odometry_sigma_per_m),
            ("odometry_bias_sigma_rad", self.odometry_bias_sigma_rad),
            ("odometry_bias_walk_rad", self.odometry_bias_walk_rad),
            ("odometry_bias_sigma_m", self.odometry_bias_sigma_m),
            ("odometry_bias_walk_m", self.odometry_bias_walk_m),
        ] {
            if !non_neg(v) {
                return bad(field, "must be a finite number >= 0");
            }
        }
        if !pos(self.odometry_sigma_rad) {
            return bad("odometry_sigma_rad", "must be a finite number > 0");
        }
        if !pos(self.odometry_sigma_m) {
            return bad("odometry_sigma_m", "must be a finite number > 0");
        }
        if self.odometry_correlation.is_nan() || self.odometry_correlation.abs() >= 1.0 {
            return bad("odometry_correlation", "must be in (-1, 1)");
        }
        if self.gate_sigmas.is_nan() || self.gate_sigmas <= 0.0 {
            return bad("gate_sigmas", "must be > 0 (infinity disables the gate)");
        }
        Ok(())
    }

    /// The configuration with every out-of-range value replaced by its default.
    fn sanitized(self) -> Self {
        let d = Self::default();
        let non_neg = |v: f64, dv: f64| if v.is_finite() && v >= 0.0 { v } else { dv };
        let pos = |v: f64, dv: f64| if v.is_finite() && v > 0.0 { v } else { dv };
        Self {
            theta0_rad: if self.theta0_rad.is_finite() {
                self.theta0_rad
            } else {
                d.theta0_rad
            },
            window: if (2..=MAX_WINDOW).contains(&self.window) {
                self.window
            } else {
                d.window
            },
            iterations: if self.iterations >= 1 {
                self.iterations
            } else {
                d.iterations
            },
            reading_sigma_m: non_neg(self.reading_sigma_m, d.reading_sigma_m),
            reading_sigma_rel: non_neg(self.reading_sigma_rel, d.reading_sigma_rel),
            arc_sigma_m: non_neg(self.arc_sigma_m, d.arc_sigma_m),
            odometry_sigma_rad: pos(self.odometry_sigma_rad, d.odometry_sigma_rad),
            odometry_sigma_per_rad: non_neg(self.odometry_sigma_per_rad, d.odometry_sigma_per_rad),
            odometry_sigma_m: pos(self.odometry_sigma_m, d.odometry_sigma_m),
            odometry_sigma_per_m: non_neg(self.odometry_sigma_per_m, d.odometry_sigma_per_m),
            odometry_correlation: if self.odometry_correlation.abs() < 1.0 {
                self.odometry_correlation
            } else {
                d.odometry_correlation
            },
            odometry_bias_sigma_rad: non_neg(
                self.odometry_bias_sigma_rad,
                d.odometry_bias_sigma_rad,
            ),
            odometry_bias_walk_rad: non_neg(self.odometry_bias_walk_rad, d.odometry_bias_walk_rad),
            odometry_bias_sigma_m: non_neg(self.odometry_bias_sigma_m, d.odometry_bias_sigma_m),
            odometry_bias_walk_m: non_neg(self.odometry_bias_walk_m, d.odometry_bias_walk_m),
            gate_sigmas: if self.gate_sigmas > 0.0 {
                self.gate_sigmas
            } else {
                d.gate_sigmas
            },
        }
    }

    /// σ of a reading coordinate at range `rho_m`, metres (at least [`MIN_SIGMA`]).
    fn reading_sigma(&self, rho_m: f64) -> f64 {
        self.reading_sigma_m
            .max(self.reading_sigma_rel * rho_m)
            .max(MIN_SIGMA)
    }
}

/// `1/σ²` with σ floored at [`MIN_SIGMA`].
fn weight(sigma: f64) -> f64 {
    let s = sigma.max(MIN_SIGMA);
    1.0 / (s * s)
}

/// `sin(u)/u` and its derivative, accurate near zero.
fn sinc_and_derivative(u: f64) -> (f64, f64) {
    if u.abs() < 1e-3 {
        let u2 = u * u;
        (1.0 - u2 / 6.0 + u2 * u2 / 120.0, -u / 3.0 + u * u2 / 30.0)
    } else {
        let (s, c) = u.sin_cos();
        (s / u, (u * c - s) / (u * u))
    }
}

/// The odometry's increment into a slot: `(value, variance)` of the heading and of the
/// distance, each `None` when unknown.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Increment {
    theta: Option<(f64, f64)>,
    dist: Option<(f64, f64)>,
}

impl Increment {
    const UNKNOWN: Increment = Increment {
        theta: None,
        dist: None,
    };
}

/// One slot of the window.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Slot {
    /// `(x, y, θ, b^θ, b^s)`.
    s: Vector5<f64>,
    /// The reading, if one was used.
    reading: Option<Reduced>,
    /// The odometry from the previous slot (unused in slot 0).
    odo: Increment,
}

impl Slot {
    const EMPTY: Slot = Slot {
        s: Vector5::new(0.0, 0.0, 0.0, 0.0, 0.0),
        reading: None,
        odo: Increment::UNKNOWN,
    };
}

/// The prior on slot 0: cost `½·dᵀ·H·d − gᵀ·d`, `d = s_0 − lin`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Prior {
    h: Matrix5<f64>,
    g: Vector5<f64>,
    lin: Vector5<f64>,
}

/// The linearised window: `H = tridiag(bᵀ, a, b)`, the negative gradient `g`, and the cost at
/// the linearisation point. `b[j]` is the block `H_{j−1, j}`.
struct System {
    build: bool,
    a: [Matrix5<f64>; MAX_WINDOW],
    b: [Matrix5<f64>; MAX_WINDOW],
    g: [Vector5<f64>; MAX_WINDOW],
    cost: f64,
}

impl System {
    fn new(build: bool) -> Self {
        Self {
            build,
            a: [Matrix5::zeros(); MAX_WINDOW],
            b: [Matrix5::zeros(); MAX_WINDOW],
            g: [Vector5::zeros(); MAX_WINDOW],
            cost: 0.0,
        }
    }

    /// One scalar residual `e` of weight `w`, with Jacobian `ja` on slot `i` and, if given,
    /// `jb` on slot `i + 1`.
    fn row(&mut self, i: usize, ja: Vector5<f64>, jb: Option<Vector5<f64>>, e: f64, w: f64) {
        self.cost += 0.5 * w * e * e;
        if !self.build {
            return;
        }
        let wa = w * ja;
        outer_add(&mut self.a[i], &wa, &ja);
        self.g[i] -= e * wa;
        if let Some(jb) = jb {
            let wb = w * jb;
            outer_add(&mut self.a[i + 1], &wb, &jb);
            self.g[i + 1] -= e * wb;
            outer_add(&mut self.b[i + 1], &wa, &jb);
        }
    }
}

/// `m += u·vᵀ`, skipping the zero entries of `u` (most rows touch one to three states).
fn outer_add(m: &mut Matrix5<f64>, u: &Vector5<f64>, v: &Vector5<f64>) {
    for r in 0..5 {
        let ur = u[r];
        if ur != 0.0 {
            for c in 0..5 {
                m[(r, c)] += ur * v[c];
            }
        }
    }
}

/// The inverse of a symmetrised diagonal block, damped (Levenberg–Marquardt) just enough to be
/// positive definite: `λ = 1e-9` relative to the diagonal (plus `1e-12`), raised by 1000× up to
/// twice if the Cholesky factorisation still fails (a direction without information, e.g. the
/// position of a slot with neither a reading nor a distance, meets rounding). Damping slows
/// the step in weak directions; it does not move the minimum.
fn damped_inverse(m: &Matrix5<f64>) -> Option<Matrix5<f64>> {
    let sym = 0.5 * (m + m.transpose());
    let mut lambda = 1e-9;
    for _ in 0..3 {
        let mut d = sym;
        for i in 0..5 {
            d[(i, i)] += lambda * sym[(i, i)].abs() + 1e-12;
        }
        if let Some(inv) = spd_inverse(&d) {
            return Some(inv);
        }
        lambda *= 1e3;
    }
    None
}

/// The inverse of a symmetric positive definite 5×5 matrix by its Cholesky factor `L`
/// (`M⁻¹ = L⁻ᵀ·L⁻¹`), or `None` if a pivot is not positive and finite. Written out for the
/// fixed size: several times faster than the generic factorisation's `inverse`.
// Triangular index loops read as the textbook recurrences.
#[allow(clippy::needless_range_loop)]
fn spd_inverse(m: &Matrix5<f64>) -> Option<Matrix5<f64>> {
    let mut l = [[0.0f64; 5]; 5];
    for j in 0..5 {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let djj = d.sqrt();
        l[j][j] = djj;
        for i in j + 1..5 {
            let mut v = m[(i, j)];
            for k in 0..j {
                v -= l[i][k] * l[j][k];
            }
            l[i][j] = v / djj;
        }
    }
    // L⁻¹, lower triangular.
    let mut li = [[0.0f64; 5]; 5];
    for j in 0..5 {
        li[j][j] = 1.0 / l[j][j];
        for i in j + 1..5 {
            let mut v = 0.0;
            for k in j..i {
                v -= l[i][k] * li[k][j];
            }
            li[i][j] = v / l[i][i];
        }
    }
    let mut inv = Matrix5::zeros();
    for i in 0..5 {
        for j in 0..=i {
            let mut v = 0.0;
            for k in i..5 {
                v += li[k][i] * li[k][j];
            }
            inv[(i, j)] = v;
            inv[(j, i)] = v;
        }
    }
    Some(inv)
}

/// Solves the block-tridiagonal system of `n` slots; returns the step and the newest slot's
/// marginal covariance, or `None` if a block is not positive definite or a value not finite.
fn solve(sys: &System, n: usize) -> Option<([Vector5<f64>; MAX_WINDOW], Matrix5<f64>)> {
    let mut dinv: [Matrix5<f64>; MAX_WINDOW] = [Matrix5::zeros(); MAX_WINDOW];
    let mut y = [Vector5::zeros(); MAX_WINDOW];
    let mut d = sys.a[0];
    y[0] = sys.g[0];
    for j in 0..n {
        if j > 0 {
            // D_j = A_j − B_jᵀ·D_{j−1}⁻¹·B_j,  y_j = g_j − B_jᵀ·D_{j−1}⁻¹·y_{j−1}.
            let x: Matrix5<f64> = dinv[j - 1] * sys.b[j];
            d = sys.a[j] - sys.b[j].transpose() * x;
            y[j] = sys.g[j] - x.transpose() * y[j - 1];
        }
        dinv[j] = damped_inverse(&d)?;
    }
    let mut delta = [Vector5::zeros(); MAX_WINDOW];
    delta[n - 1] = dinv[n - 1] * y[n - 1];
    for j in (0..n - 1).rev() {
        delta[j] = dinv[j] * (y[j] - sys.b[j + 1] * delta[j + 1]);
    }
    let finite = delta[..n].iter().all(|v| v.iter().all(|x| x.is_finite()));
    finite.then_some((delta, dinv[n - 1]))
}

/// The sliding-window heading estimator (see the module docs), stateful over updates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowEstimator {
    cfg: WindowConfig,
    slots: [Slot; MAX_WINDOW],
    len: usize,
    prior: Prior,
    /// Before the first reading: the odometry's heading change and its variance.
    pre_rad: (f64, f64),
    /// The last odometry sample: heading and, if known, position.
    last_odom: Option<(f64, Option<(f64, f64)>)>,
    /// Whether any update has been made.
    started: bool,
    /// Whether an update without any information was skipped since the newest slot.
    gap: bool,
    /// Marginal covariance of the newest slot.
    newest_cov: Matrix5<f64>,
    rejected: u64,
    consecutive_rejections: u8,
}

impl WindowEstimator {
    /// An estimator starting at `theta0_rad` with the default configuration.
    pub fn new(theta0_rad: f64) -> Self {
        Self::with_config(WindowConfig {
            theta0_rad,
            ..WindowConfig::default()
        })
    }

    /// An estimator with a full configuration; every out-of-range value (see
    /// [`WindowConfig::validate`]) is replaced by its default, so that θ is never NaN.
    pub fn with_config(cfg: WindowConfig) -> Self {
        let cfg = cfg.sanitized();
        Self {
            cfg,
            slots: [Slot::EMPTY; MAX_WINDOW],
            len: 0,
            prior: Prior {
                h: Matrix5::zeros(),
                g: Vector5::zeros(),
                lin: Vector5::zeros(),
            },
            pre_rad: (0.0, 0.0),
            last_odom: None,
            started: false,
            gap: false,
            newest_cov: Matrix5::zeros(),
            rejected: 0,
            consecutive_rejections: 0,
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> WindowConfig {
        self.cfg
    }

    /// The current heading, radians (unwrapped): the newest slot's.
    pub fn theta_rad(&self) -> f64 {
        match self.len {
            0 => self.cfg.theta0_rad + self.pre_rad.0,
            n => self.slots[n - 1].s[TH],
        }
    }

    /// The window's marginal variance of the current heading, rad² (relative to θ₀).
    pub fn variance_rad2(&self) -> f64 {
        match self.len {
            0 => self.pre_rad.1,
            _ => self.newest_cov[(TH, TH)].max(0.0),
        }
    }

    /// The estimated odometry biases `(heading rad, distance m)` per update.
    pub fn odometry_bias(&self) -> (f64, f64) {
        match self.len {
            0 => (0.0, 0.0),
            n => (self.slots[n - 1].s[BT], self.slots[n - 1].s[BS]),
        }
    }

    /// Readings rejected by the innovation gate since the start.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Forgets everything and returns to `theta0_rad`.
    pub fn reset(&mut self) {
        *self = Self::with_config(self.cfg);
    }

    /// Feeds one observation: the landmark reading (non-finite = lost) and the odometry's
    /// heading, radians (any counter-clockwise frame; non-finite = missing). The odometry's
    /// distance is unknown: abeam only its heading bridges the readings.
    pub fn update(&mut self, reading: Reduced, odom_theta_rad: f64) -> HeadingEstimate {
        self.step(reading, odom_theta_rad, None)
    }

    /// [`Self::update`] with the odometry's whole pose (any frame whose yaw is counter-clockwise;
    /// only the motion between two samples is used): its distance is used too.
    pub fn update_pose(&mut self, reading: Reduced, odom: Pose) -> HeadingEstimate {
        self.step(reading, odom.theta_rad, Some((odom.x_m, odom.y_m)))
    }

    fn step(
        &mut self,
        reading: Reduced,
        odom_theta_rad: f64,
        odom_xy: Option<(f64, f64)>,
    ) -> HeadingEstimate {
        let mut inc = self.odometry_increment(odom_theta_rad, odom_xy);
        if self.gap {
            inc = Increment::UNKNOWN;
        }
        let was_started = self.started;
        self.started = true;
        let reading = (reading.x_m.is_finite()
            && reading.y_m.is_finite()
            && reading.x_m.abs() <= MAX_INPUT_M
            && reading.y_m.abs() <= MAX_INPUT_M)
            .then_some(reading);
        if self.len == 0 {
            match inc.theta {
                Some((d, v)) => {
                    self.pre_rad.0 += d;
                    self.pre_rad.1 += v;
                }
                None if was_started => self.pre_rad.1 += UNKNOWN_VAR_RAD2,
                None => {}
            }
            let Some(r) = reading else {
                return self.estimate(Quality::InvalidInput);
            };
            let theta = self.cfg.theta0_rad + self.pre_rad.0;
            let var = THETA0_SIGMA_RAD * THETA0_SIGMA_RAD + self.pre_rad.1;
            self.restart(r, theta, var, (0.0, 0.0));
            return self.estimate(Quality::Good);
        }
        if reading.is_none() && inc.theta.is_none() && inc.dist.is_none() {
            // Nothing is known of this step: the next slot spans it as one arc, from the last
            // slot, without odometry.
            self.gap = true;
            return self.estimate(Quality::InvalidInput);
        }
        if self.len == self.cfg.window {
            self.marginalize_oldest();
        }
        let before = *self;
        self.push(reading, inc);
        let gated = match reading {
            Some(_) if self.cfg.gate_sigmas.is_finite() => {
                // Without the reading, the new slot at the prediction adds no cost.
                let c0 = before.cost();
                let ok = self.optimise();
                let c1 = self.cost();
                let g2 = self.cfg.gate_sigmas * self.cfg.gate_sigmas;
                !ok || !c1.is_finite() || 2.0 * (c1 - c0) > g2
            }
            _ => !self.optimise(),
        };
        if !gated {
            self.consecutive_rejections = 0;
            return self.estimate(match reading {
                Some(_) => Quality::Good,
                None => Quality::InvalidInput,
            });
        }
        // Rejected (or the solve failed): back to the prediction, without the reading.
        let prev_var = before.variance_rad2();
        *self = before;
        self.push(None, inc);
        if !self.optimise() {
            self.newest_cov[(TH, TH)] = prev_var + inc.theta.map_or(UNKNOWN_VAR_RAD2, |t| t.1);
        }
        let Some(r) = reading else {
            return self.estimate(Quality::InvalidInput);
        };
        self.rejected += 1;
        if self.consecutive_rejections == 0 {
            self.consecutive_rejections = 1;
            return self.estimate(Quality::IllConditioned);
        }
        // Two in a row: start afresh at this reading, θ and its variance from the prediction.
        self.consecutive_rejections = 0;
        let p = self.slots[self.len - 1].s;
        let var = self.variance_rad2();
        self.restart(r, p[TH], var, (p[BT], p[BS]));
        self.estimate(Quality::IllConditioned)
    }

    /// The odometry's increment since the last sample, and the new reference.
    fn odometry_increment(&mut self, theta: f64, xy: Option<(f64, f64)>) -> Increment {
        if !theta.is_finite() {
            self.last_odom = None;
            return Increment::UNKNOWN;
        }
        let xy = xy.filter(|(x, y)| {
            x.is_finite() && y.is_finite() && x.abs() <= MAX_INPUT_M && y.abs() <= MAX_INPUT_M
        });
        let inc = match self.last_odom {
            None => Increment::UNKNOWN,
            Some((last_theta, last_xy)) => {
                let dth = wrap_angle(theta - last_theta);
                let (s, k) = (
                    self.cfg.odometry_sigma_rad,
                    self.cfg.odometry_sigma_per_rad * dth,
                );
                let dist = match (last_xy, xy) {
                    (Some((x0, y0)), Some((x1, y1))) => {
                        // The arc's length from its chord in the last sample's frame.
                        let (sn, cs) = last_theta.sin_cos();
                        let (dx, dy) = (x1 - x0, y1 - y0);
                        let (fwd, left) = (dx * cs + dy * sn, -dx * sn + dy * cs);
                        let u = 0.5 * dth;
                        let (f, _) = sinc_and_derivative(u);
                        let (su, cu) = u.sin_cos();
                        let ds = (fwd * cu + left * su) / f;
                        let (s, k) = (
                            self.cfg.odometry_sigma_m,
                            self.cfg.odometry_sigma_per_m * ds,
                        );
                        ds.is_finite().then_some((ds, s * s + k * k))
                    }
                    _ => None,
                };
                Increment {
                    theta: Some((dth, s * s + k * k)),
                    dist,
                }
            }
        };
        self.last_odom = Some((theta, xy));
        inc
    }

    /// Starts the window at `reading` with heading `theta` of variance `var_rad2` and the given
    /// biases (their prior σ from the configuration).
    fn restart(&mut self, reading: Reduced, theta: f64, var_rad2: f64, bias: (f64, f64)) {
        let (x, y) = position(reading, theta);
        let s = Vector5::new(x, y, theta, bias.0, bias.1);
        self.slots[0] = Slot {
            s,
            reading: Some(reading),
            odo: Increment::UNKNOWN,
        };
        self.len = 1;
        self.gap = false;
        let h = Matrix5::from_diagonal(&Vector5::new(
            0.0,
            0.0,
            1.0 / var_rad2.max(MIN_SIGMA * MIN_SIGMA),
            weight(self.cfg.odometry_bias_sigma_rad),
            weight(self.cfg.odometry_bias_sigma_m),
        ));
        self.prior = Prior {
            h,
            g: Vector5::zeros(),
            lin: s,
        };
        self.newest_cov = Matrix5::from_diagonal(&Vector5::new(0.0, 0.0, var_rad2, 0.0, 0.0));
    }

    /// The newest slot advanced by the odometry (bias removed) or, without it, by the paper's
    /// increment from the newest slot's reading (0 if there is none or it is 0/0); the position
    /// from `reading` when there is one.
    fn predict(&self, reading: Option<Reduced>, inc: Increment) -> Vector5<f64> {
        let last = self.slots[self.len - 1];
        let prev = last.s;
        let geometric = || match (last.reading, reading) {
            (Some(a), Some(b)) => delta_theta(a, b, 1e-6).unwrap_or(0.0),
            _ => 0.0,
        };
        let dth = inc.theta.map_or_else(geometric, |(d, _)| d - prev[BT]);
        let theta = prev[TH] + dth;
        let (x, y) = match reading {
            Some(r) => position(r, theta),
            None => {
                let ds = inc.dist.map_or(0.0, |(d, _)| d - prev[BS]);
                let chord = ds * sinc_and_derivative(0.5 * dth).0;
                let mid = prev[TH] + 0.5 * dth;
                (prev[X] + chord * mid.cos(), prev[Y] + chord * mid.sin())
            }
        };
        Vector5::new(x, y, theta, prev[BT], prev[BS])
    }

    /// Appends a slot at the prediction.
    fn push(&mut self, reading: Option<Reduced>, odo: Increment) {
        let s = self.predict(reading, odo);
        self.slots[self.len] = Slot { s, reading, odo };
        self.len += 1;
        self.gap = false;
    }

    /// Adds the prior on slot 0.
    fn add_prior(&self, sys: &mut System) {
        let d = self.slots[0].s - self.prior.lin;
        let hd = self.prior.h * d;
        sys.cost += 0.5 * d.dot(&hd) - self.prior.g.dot(&d);
        if sys.build {
            sys.a[0] += self.prior.h;
            sys.g[0] += self.prior.g - hd;
        }
    }

    /// Adds slot `j`'s reading, if any.
    fn add_reading(&self, sys: &mut System, j: usize) {
        let Some(z) = self.slots[j].reading else {
            return;
        };
        let s = self.slots[j].s;
        let (sn, cs) = s[TH].sin_cos();
        let hx = -s[X] * sn + s[Y] * cs;
        let hy = -s[X] * cs - s[Y] * sn;
        let w = weight(self.cfg.reading_sigma(z.x_m.hypot(z.y_m)));
        sys.row(j, Vector5::new(-sn, cs, hy, 0.0, 0.0), None, hx - z.x_m, w);
        sys.row(
            j,
            Vector5::new(-cs, -sn, -hx, 0.0, 0.0),
            None,
            hy - z.y_m,
            w,
        );
    }

    /// Adds the motion from slot `j − 1` to slot `j`: the arc, the odometry, the bias walks.
    fn add_motion(&self, sys: &mut System, j: usize) {
        let (a, b, inc) = (self.slots[j - 1].s, self.slots[j].s, self.slots[j].odo);
        let i = j - 1;
        let dth = b[TH] - a[TH];
        let (sm, cm) = (a[TH] + 0.5 * dth).sin_cos();
        let (dx, dy) = (b[X] - a[X], b[Y] - a[Y]);
        let t = dx * cm + dy * sm;
        let l = -dx * sm + dy * cm;
        sys.row(
            i,
            Vector5::new(sm, -cm, -0.5 * t, 0.0, 0.0),
            Some(Vector5::new(-sm, cm, -0.5 * t, 0.0, 0.0)),
            l,
            weight(self.cfg.arc_sigma_m),
        );
        // The odometry's heading and distance rows, whitened jointly (correlation ρ).
        let heading = inc.theta.map(|(d, v)| {
            let sd = v.sqrt();
            (
                Vector5::new(0.0, 0.0, -1.0, 0.0, 0.0) / sd,
                Vector5::new(0.0, 0.0, 1.0, 1.0, 0.0) / sd,
                (dth - d + b[BT]) / sd,
            )
        });
        let distance = inc.dist.map(|(d, v)| {
            let sd = v.sqrt();
            let (f, fp) = sinc_and_derivative(0.5 * dth);
            let q = 0.5 * t * fp / (f * f);
            let l2 = 0.5 * l / f;
            (
                Vector5::new(-cm / f, -sm / f, l2 + q, 0.0, 0.0) / sd,
                Vector5::new(cm / f, sm / f, l2 - q, 0.0, 1.0) / sd,
                (t / f - d + b[BS]) / sd,
            )
        });
        let rho = self.cfg.odometry_correlation;
        match (heading, distance) {
            (Some(h), Some(s)) if rho != 0.0 => {
                sys.row(i, h.0, Some(h.1), h.2, 1.0);
                let k = 1.0 / (1.0 - rho * rho).sqrt();
                sys.row(
                    i,
                    (s.0 - rho * h.0) * k,
                    Some((s.1 - rho * h.1) * k),
                    (s.2 - rho * h.2) * k,
                    1.0,
                );
            }
            (h, s) => {
                for (ja, jb, e) in h.into_iter().chain(s) {
                    sys.row(i, ja, Some(jb), e, 1.0);
                }
            }
        }
        sys.row(
            i,
            Vector5::new(0.0, 0.0, 0.0, -1.0, 0.0),
            Some(Vector5::new(0.0, 0.0, 0.0, 1.0, 0.0)),
            b[BT] - a[BT],
            weight(self.cfg.odometry_bias_walk_rad),
        );
        sys.row(
            i,
            Vector5::new(0.0, 0.0, 0.0, 0.0, -1.0),
            Some(Vector5::new(0.0, 0.0, 0.0, 0.0, 1.0)),
            b[BS] - a[BS],
            weight(self.cfg.odometry_bias_walk_m),
        );
    }

    /// Linearises the whole window (or only evaluates its cost).
    fn linearize(&self, sys: &mut System) {
        self.add_prior(sys);
        for j in 0..self.len {
            self.add_reading(sys, j);
            if j > 0 {
                self.add_motion(sys, j);
            }
        }
    }

    /// The window's cost at the current estimate.
    fn cost(&self) -> f64 {
        let mut sys = System::new(false);
        self.linearize(&mut sys);
        sys.cost
    }

    /// Gauss–Newton on the window; `false` (state unchanged by the failing step) if a solve
    /// fails.
    fn optimise(&mut self) -> bool {
        let n = self.len;
        for _ in 0..self.cfg.iterations {
            let mut sys = System::new(true);
            self.linearize(&mut sys);
            let Some((delta, cov)) = solve(&sys, n) else {
                return false;
            };
            let mut largest: f64 = 0.0;
            for (slot, d) in self.slots[..n].iter_mut().zip(&delta[..n]) {
                slot.s += d;
                largest = largest.max(d.amax());
            }
            self.newest_cov = cov;
            if largest < 1e-10 {
                break;
            }
        }
        true
    }

    /// Moves the factors that touch slot 0 into a prior on slot 1 and drops slot 0.
    fn marginalize_oldest(&mut self) {
        let mut sys = System::new(true);
        self.add_prior(&mut sys);
        self.add_reading(&mut sys, 0);
        self.add_motion(&mut sys, 1);
        let inv = damped_inverse(&sys.a[0]);
        let prior = inv.and_then(|inv| {
            let k = sys.b[1].transpose() * inv;
            let h = sys.a[1] - k * sys.b[1];
            let g = sys.g[1] - k * sys.g[0];
            let h = 0.5 * (h + h.transpose());
            (h.iter().all(|v| v.is_finite()) && g.iter().all(|v| v.is_finite())).then_some(Prior {
                h,
                g,
                lin: self.slots[1].s,
            })
        });
        // A failure (absurd inputs) keeps only slot 1's heading with the newest variance.
        self.prior = prior.unwrap_or(Prior {
            h: Matrix5::from_diagonal(&Vector5::new(
                0.0,
                0.0,
                1.0 / self.variance_rad2().max(MIN_SIGMA * MIN_SIGMA),
                weight(self.cfg.odometry_bias_sigma_rad),
                weight(self.cfg.odometry_bias_sigma_m),
            )),
            g: Vector5::zeros(),
            lin: self.slots[1].s,
        });
        self.slots.copy_within(1..self.len, 0);
        self.len -= 1;
    }

    fn estimate(&self, quality: Quality) -> HeadingEstimate {
        HeadingEstimate {
            theta_rad: self.theta_rad(),
            quality,
        }
    }
}

/// The robot's position in the landmark's frame from a reading and the heading.
fn position(r: Reduced, theta: f64) -> (f64, f64) {
    let (s, c) = theta.sin_cos();
    (-r.x_m * s - r.y_m * c, r.x_m * c - r.y_m * s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::GeometricEstimator;
    use crate::estimator::test_support::random_arc;
    use crate::geometry::{World, integrate, world_to_reduced};
    use crate::sim::{SimConfig, Simulator};
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;
    use std::f64::consts::PI;

    /// How the odometry reaches the estimator in a test.
    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Feed {
        Pose,
        Heading,
        None,
    }

    fn feed(e: &mut WindowEstimator, how: Feed, r: Reduced, odom: Pose) -> HeadingEstimate {
        match how {
            Feed::Pose => e.update_pose(r, odom),
            Feed::Heading => e.update(r, odom.theta_rad),
            Feed::None => e.update(r, f64::NAN),
        }
    }

    /// Theorem 2's setting on the simulator: 100 random arcs (one per 0.1 s step, no
    /// disturbance), one noiseless reading per arc, the default (noisy) configuration. With the
    /// simulator's odometry (whole pose or heading only) the heading equals the simulator's true
    /// heading to 1e-9 at every step, abeam passes included; without odometry too, in the trials
    /// without a 0/0 step (as the paper's method).
    #[test]
    fn exact_on_noiseless_arcs_against_the_simulator() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut exact_without_odometry = 0;
        for trial in 0..120 {
            let l = World::new(rng.random_range(-4.0..4.0), rng.random_range(-3.0..6.0));
            let arcs: Vec<(f64, f64)> = (0..100).map(|_| random_arc(&mut rng)).collect();
            let window = rng.random_range(2..=MAX_WINDOW);
            for how in [Feed::Pose, Feed::Heading, Feed::None] {
                let mut sim = Simulator::new(SimConfig::default(), Pose::START, l).unwrap();
                let mut e = WindowEstimator::with_config(WindowConfig {
                    window,
                    ..WindowConfig::default()
                });
                feed(&mut e, how, sim.true_reading(), sim.odometry());
                let (mut worst, mut degenerate) = (0.0f64, false);
                for &(v, w) in &arcs {
                    let before = sim.true_reading();
                    sim.step(v, w, 0.1).unwrap();
                    let r = sim.true_reading();
                    degenerate |= (r.y_m + before.y_m).abs() < 1e-3;
                    let est = feed(&mut e, how, r, sim.odometry());
                    assert_eq!(est.quality, Quality::Good);
                    worst = worst.max((est.theta_rad - sim.pose().theta_rad).abs());
                }
                match how {
                    Feed::Pose | Feed::Heading => {
                        assert!(worst < 1e-9, "trial {trial} {how:?} N={window}: {worst}")
                    }
                    Feed::None if !degenerate => {
                        assert!(worst < 1e-9, "trial {trial} without odometry: {worst}");
                        exact_without_odometry += 1;
                    }
                    Feed::None => assert!(worst.is_finite()),
                }
            }
        }
        assert!(exact_without_odometry >= 60, "{exact_without_odometry}");
    }

    /// A straight line past the landmark abeam (`y: 0.05 → −0.05`, the paper's 0/0 step) with
    /// the odometry: nothing is held, the heading stays exact.
    #[test]
    fn abeam_is_not_ill_conditioned() {
        let l = World::new(1.0, 1.0);
        let mut q = Pose::new(0.0, 1.0 - 0.25, FRAC_PI_2);
        let mut e = WindowEstimator::new(q.theta_rad);
        let mut odom = Pose::new(5.0, -3.0, 0.3);
        e.update_pose(world_to_reduced(&q, l), odom);
        for _ in 0..5 {
            q = integrate(&q, 1.0, 0.0, 0.1);
            odom = integrate(&odom, 1.0, 0.0, 0.1);
            let r = world_to_reduced(&q, l);
            let est = e.update_pose(r, odom);
            assert_eq!(est.quality, Quality::Good);
            assert!(
                (est.theta_rad - FRAC_PI_2).abs() < 1e-12,
                "{est:?} at y = {}",
                r.y_m
            );
        }
        assert!(e.variance_rad2() > 0.0 && e.variance_rad2().is_finite());
    }

    /// A wheel-radius-like bias (5 % too far, 0.01 rad per step too much turn) with noiseless
    /// readings: the biases are learnt and the heading stays within 5e-4 rad.
    #[test]
    fn a_constant_odometry_bias_is_learnt() {
        let l = World::new(1.5, 2.5);
        let mut q = Pose::START;
        let mut odom = Pose::START;
        let mut e = WindowEstimator::new(FRAC_PI_2);
        e.update_pose(world_to_reduced(&q, l), odom);
        let mut worst: f64 = 0.0;
        for k in 0..300 {
            let w = 0.6 * (0.05 * k as f64).sin();
            q = integrate(&q, 0.3, w, 0.1);
            odom = integrate(&odom, 0.3 * 1.05, w + 0.1, 0.1);
            let est = e.update_pose(world_to_reduced(&q, l), odom);
            if k > 50 {
                worst = worst.max((est.theta_rad - q.theta_rad).abs());
            }
        }
        let (bt, bs) = e.odometry_bias();
        assert!((bt - 0.01).abs() < 1e-3, "heading bias {bt}");
        assert!((bs - 0.0015).abs() < 3e-4, "distance bias {bs}");
        assert!(worst < 5e-4, "{worst}");
    }

    #[test]
    fn lost_readings_follow_the_odometry_and_gaps_span_one_arc() {
        // A rotation in place at 1 rad/s, 0.1 s steps; readings lost in steps 3..6, and in step
        // 8 the odometry too.
        let l = World::new(0.5, 2.0);
        let mut q = Pose::START;
        let mut e = WindowEstimator::new(FRAC_PI_2);
        e.update(world_to_reduced(&q, l), 10.0);
        for k in 1..=12 {
            q = integrate(&q, 0.0, 1.0, 0.1);
            let lost = (3..6).contains(&k) || k == 8;
            let r = if lost {
                Reduced::new(f64::NAN, f64::NAN)
            } else {
                world_to_reduced(&q, l)
            };
            let odo = if k == 8 {
                f64::NAN
            } else {
                10.0 + 0.1 * k as f64
            };
            let est = e.update(r, odo);
            let expected = if lost {
                Quality::InvalidInput
            } else {
                Quality::Good
            };
            assert_eq!(est.quality, expected, "k={k}");
            if k == 8 {
                assert!((est.theta_rad - (q.theta_rad - 0.1)).abs() < 1e-9, "held");
            } else {
                assert!((est.theta_rad - q.theta_rad).abs() < 1e-9, "k={k}: {est:?}");
            }
        }
    }

    #[test]
    fn outliers_are_gated_and_a_real_jump_restarts_the_window() {
        let l = World::new(0.5, 2.5);
        let mut q = Pose::START;
        let mut e = WindowEstimator::new(FRAC_PI_2);
        e.update(world_to_reduced(&q, l), 0.0);
        for k in 1..=30 {
            q = integrate(&q, 0.3, 0.0, 0.1);
            let mut r = world_to_reduced(&q, l);
            if k == 10 {
                r.x_m += 0.5; // a wrong association
            }
            if k >= 20 {
                r.x_m += 0.3; // the landmark really moved
            }
            let est = e.update(r, 0.0);
            let expected = if k == 10 || k == 20 || k == 21 {
                Quality::IllConditioned
            } else {
                Quality::Good
            };
            assert_eq!(est.quality, expected, "k={k}");
            if k < 20 {
                assert!((est.theta_rad - q.theta_rad).abs() < 1e-9, "k={k}: {est:?}");
            }
            assert!(est.theta_rad.is_finite());
        }
        assert_eq!(e.rejected(), 3);
        // After the restart the moved landmark is tracked: θ holds on the straight line.
        let theta = e.theta_rad();
        for _ in 0..5 {
            q = integrate(&q, 0.3, 0.0, 0.1);
            let mut r = world_to_reduced(&q, l);
            r.x_m += 0.3;
            let est = e.update(r, 0.0);
            assert_eq!(est.quality, Quality::Good);
            assert!((est.theta_rad - theta).abs() < 1e-3, "{est:?}");
        }
    }

    #[test]
    fn the_odometry_alone_before_the_first_reading() {
        let mut e = WindowEstimator::new(1.0);
        assert_eq!(
            e.update(Reduced::new(f64::NAN, 0.0), 5.0).quality,
            Quality::InvalidInput
        );
        let est = e.update(Reduced::new(f64::NAN, 0.0), 5.25);
        assert!((est.theta_rad - 1.25).abs() < 1e-15);
        assert!(e.variance_rad2() > 0.0);
        let est = e.update(Reduced::new(0.0, 2.0), 5.5);
        assert_eq!(est.quality, Quality::Good);
        assert!((est.theta_rad - 1.5).abs() < 1e-15);
    }

    /// Without odometry and with noise the window is no worse than the paper's method on a
    /// well-conditioned drive.
    #[test]
    fn without_odometry_noise_is_no_worse_than_the_paper_method() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let l = World::new(1.0, 3.0);
        let (mut se_w, mut se_g) = (0.0, 0.0);
        for _ in 0..20 {
            let mut q = Pose::START;
            let mut w = WindowEstimator::new(FRAC_PI_2);
            let mut g = GeometricEstimator::new(FRAC_PI_2);
            for _ in 0..40 {
                let mut r = world_to_reduced(&q, l);
                r.x_m += 0.003 * rng.sample::<f64, _>(StandardNormal);
                r.y_m += 0.003 * rng.sample::<f64, _>(StandardNormal);
                se_w += (w.update(r, f64::NAN).theta_rad - q.theta_rad).powi(2);
                se_g += (g.update(r).theta_rad - q.theta_rad).powi(2);
                q = integrate(&q, 0.1, 0.2, 0.1);
            }
        }
        assert!(se_w <= 1.01 * se_g, "window {se_w} paper {se_g}");
    }

    #[test]
    fn config_serde_and_validation() {
        let c: WindowConfig = toml::from_str("window = 8\nodometry_sigma_m = 0.04").unwrap();
        assert_eq!((c.window, c.odometry_sigma_m), (8, 0.04));
        assert_eq!(c.gate_sigmas, WindowConfig::default().gate_sigmas);
        c.validate().unwrap();
        assert!(toml::from_str::<WindowConfig>("windows = 8").is_err());
        let back: WindowConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        let d = WindowConfig::default();
        let bad = |c: WindowConfig| c.validate().unwrap_err().field;
        assert_eq!(bad(WindowConfig { window: 1, ..d }), "window");
        assert_eq!(bad(WindowConfig { window: 33, ..d }), "window");
        assert_eq!(bad(WindowConfig { iterations: 0, ..d }), "iterations");
        assert_eq!(
            bad(WindowConfig {
                odometry_sigma_m: 0.0,
                ..d
            }),
            "odometry_sigma_m"
        );
        assert_eq!(
            bad(WindowConfig {
                arc_sigma_m: f64::NAN,
                ..d
            }),
            "arc_sigma_m"
        );
        assert_eq!(
            bad(WindowConfig {
                odometry_correlation: 1.0,
                ..d
            }),
            "odometry_correlation"
        );
        WindowConfig {
            gate_sigmas: f64::INFINITY,
            ..d
        }
        .validate()
        .unwrap();
        let e = WindowEstimator::with_config(WindowConfig {
            theta0_rad: f64::INFINITY,
            window: 0,
            odometry_sigma_rad: -1.0,
            ..d
        });
        assert_eq!(e.theta_rad(), FRAC_PI_2);
        assert_eq!(e.config().window, d.window);
        assert_eq!(e.config().odometry_sigma_rad, d.odometry_sigma_rad);
    }

    #[test]
    fn correlated_odometry_is_still_exact_on_noiseless_arcs() {
        let l = World::new(-1.0, 2.0);
        let mut sim = Simulator::new(SimConfig::default(), Pose::START, l).unwrap();
        let mut e = WindowEstimator::with_config(WindowConfig {
            odometry_correlation: 0.9,
            ..WindowConfig::default()
        });
        e.update_pose(sim.true_reading(), sim.odometry());
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for _ in 0..60 {
            let (v, w) = random_arc(&mut rng);
            sim.step(v, w, 0.1).unwrap();
            let est = e.update_pose(sim.true_reading(), sim.odometry());
            assert!((est.theta_rad - sim.pose().theta_rad).abs() < 1e-9);
        }
    }

    #[test]
    fn reset_returns_to_theta0() {
        let mut e = WindowEstimator::new(1.0);
        e.update(Reduced::new(0.0, 2.0), 0.0);
        e.update(Reduced::new(2.0 * 0.1f64.sin(), 2.0 * 0.1f64.cos()), 0.1);
        assert!((e.theta_rad() - 1.1).abs() < 1e-12);
        e.reset();
        assert_eq!((e.theta_rad(), e.variance_rad2()), (1.0, 0.0));
    }

    proptest! {
        #[test]
        fn never_nan(xs in proptest::collection::vec(
            (prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(0.0), Just(1e-300),
                         Just(1e300), -10.0f64..10.0],
             prop_oneof![Just(f64::NAN), Just(f64::NEG_INFINITY), Just(0.0), Just(-1e-300),
                         Just(1e300), -10.0f64..10.0],
             prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(1e300), -PI..PI],
             prop_oneof![Just(f64::NAN), Just(1e300), Just(0.0), -10.0f64..10.0]), 1..60)) {
            let mut a = WindowEstimator::new(FRAC_PI_2);
            let mut b = WindowEstimator::with_config(WindowConfig {
                window: 3,
                ..WindowConfig::default()
            });
            for (x, y, o, p) in xs {
                let r = Reduced::new(x, y);
                prop_assert!(a.update(r, o).theta_rad.is_finite());
                prop_assert!(b.update_pose(r, Pose::new(p, -p, o)).theta_rad.is_finite());
                prop_assert!(a.variance_rad2().is_finite() && b.variance_rad2().is_finite());
            }
        }
    }
}
