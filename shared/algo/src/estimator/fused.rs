//! θ from the paper's geometric increments fused with the wheel odometry (issue 8 §2).
//!
//! The paper's estimator ([`super::GeometricEstimator`]) integrates
//! `Δθ_i = 2·atan((x_i − x_{i−1}) / (y_i + y_{i−1}))`. With noisy readings its error per step is
//! about `2·√2·σ / |y_i + y_{i−1}|`: small while the landmark is well ahead or behind (and the
//! x-noise of one reading even cancels between two consecutive increments), large when the
//! landmark is abeam (`y ≈ 0`), where two readings cannot tell a forward translation from a turn.
//! The odometry is the opposite: blind to the landmark geometry, but drifting with every
//! disturbance. [`FusedEstimator`] is a small Kalman filter that weighs the two step by step.
//!
//! # Model
//! The filter keeps, at the **anchor** (the last reading it used), the Gaussian of
//! `[θ_a, n_a, b]`: the heading, the anchor reading's own noise `n_a = (n_x, n_y)` (metres) and
//! the odometry's heading bias `b` (radians per update), mean and 4×4 covariance. Between
//! readings the odometry's `m` heading increments are summed into `D`, each with white noise of
//! variance `σ_o² + (k_o·|δ_odom|)²` ([`FusedConfig::odometry_sigma_rad`],
//! [`FusedConfig::odometry_sigma_per_rad`]) summing to `Q`, and each biased by `b`:
//! `θ_i = θ_a + D − m·b + w`, `w ~ N(0, Q)`. The bias starts at `N(0, σ_b²)`
//! ([`FusedConfig::odometry_bias_sigma_rad`]) and walks by `η ~ N(0, m·σ_η²)` per span
//! ([`FusedConfig::odometry_bias_walk_rad`]); it is what carries a constant or slow odometry error
//! (a wheel-radius mismatch, the paper's bias C) through the steps where the geometry is weak.
//!
//! The geometric increment from the anchor to the new reading is the measurement, linearised
//! in both readings' noise:
//!
//! ```text
//! z = 2·atan(Δx / S) = (θ_i − θ_a) + J_a·n_a + J_i·n_i,
//! S = y_i + y_a, Δx = x_i − x_a, J_i = (2S, −2Δx)/(S² + Δx²), J_a = (−2S, −2Δx)/(S² + Δx²),
//! ```
//!
//! with `n_i ~ N(0, σ(ρ_i)² I)`, `σ(ρ) = max(reading_sigma_m, reading_sigma_rel·ρ)`. The update
//! is an exact linear-Gaussian conditioning of `[θ_a, n_a, b, w, η, n_i]` (8 dimensions, no
//! separate measurement noise: all of it is in the state) on `z`, after which
//! `[θ_i, n_i, b + η]` becomes the new anchor's state. Carrying `n_a` is what lets the filter keep
//! the cancellation of one reading's noise between two consecutive increments (an
//! increment-by-increment weighting would lose it): the measurement noise of consecutive
//! increments is correlated, and the state says how. The output between readings is
//! `θ_a + D − m·b̂`.
//!
//! # Properties
//! - **Exact on noiseless arcs** (Theorem 2's setting) whenever the odometry agrees with the
//!   motion: the innovation `z − D` is then zero up to rounding and nothing is changed (the bias
//!   estimate stays 0). With
//!   `reading_sigma_m = reading_sigma_rel = 0` the update is the paper's increment exactly,
//!   whatever the odometry says (then the filter *is* the paper's method).
//! - Abeam (`|S|` small): `J` is large, the geometric increment's variance `≈ 8σ²/S²` exceeds
//!   the odometry's, and the odometry carries the step. At `|S| ≤ min_denominator_m` the step
//!   is not used at all ([`Quality::IllConditioned`]).
//! - An innovation beyond [`FusedConfig::gate_sigmas`] standard deviations (a detector outlier,
//!   a wrong association) is rejected: θ follows the odometry and the step is flagged
//!   [`Quality::IllConditioned`]. A single rejected reading is dropped (the next one is measured
//!   from the same anchor, so one outlier costs one step); a second rejection in a row, or an
//!   ill-conditioned step, makes the reading the new anchor with θ from the odometry (so a real
//!   jump the odometry missed cannot lock the filter out).
//! - A lost reading (non-finite, [`Quality::InvalidInput`]): θ follows the odometry; the next
//!   reading is measured from the old anchor over the whole span.
//! - A missing odometry sample (non-finite) makes that step's increment unknown: its variance is
//!   [`UNKNOWN_ODOMETRY_VAR_RAD2`] and the next odometry sample only sets a new reference. With
//!   no odometry at all the filter reduces to the paper's method (an ill-conditioned step then
//!   holds θ and keeps the anchor, as the paper's does).
//! - θ is never NaN: every non-finite intermediate leaves the state unchanged.
//!
//! The per-reading update works on nalgebra fixed-size matrices and does not allocate.

use super::{HeadingEstimate, Quality};
use crate::geometry::{Reduced, wrap_angle};
use nalgebra::{Matrix4, SMatrix, SVector, Vector4};
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

/// Variance given to an odometry increment that is unknown (odometry missing), rad²: large
/// enough that the geometric increment decides, small enough to keep the arithmetic exact to
/// about `1e-12` rad per step.
pub const UNKNOWN_ODOMETRY_VAR_RAD2: f64 = 1e4;

/// Largest reading standard deviation used, metres (keeps `σ²` finite for absurd readings).
const MAX_READING_SIGMA_M: f64 = 1e3;

/// Configuration of the [`FusedEstimator`]. In TOML, every field is optional:
/// `[estimator.fused]` / `reading_sigma_m = 0.004`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FusedConfig {
    /// θ at the start, radians (the paper: `π/2`).
    pub theta0_rad: f64,
    /// Standard deviation of each coordinate (x and y) of a landmark reading at short range,
    /// metres (default `0.003`; the detector's centre error on simulated URG-04LX scans is about
    /// 2 mm, see the `estimator-noise` experiment).
    pub reading_sigma_m: f64,
    /// Standard deviation of a reading coordinate per metre of range (default `0.001`); the
    /// reading's σ is `max(reading_sigma_m, reading_sigma_rel·ρ)`.
    pub reading_sigma_rel: f64,
    /// Standard deviation of the odometry's heading increment per update, radians (default
    /// `0.02`, > 0). With the paper's disturbances and odometry that dead-reckons the commands this
    /// is the disturbance on ω times the step (Table 1's G at 10 Hz: about `0.027`).
    pub odometry_sigma_rad: f64,
    /// Additional standard deviation of the odometry's heading increment per radian turned
    /// (wheel slip while turning; default `0.05`).
    pub odometry_sigma_per_rad: f64,
    /// Prior standard deviation of the odometry's heading **bias**, radians per update
    /// (default `0.01`; 0 = no bias): a constant or slowly varying error of every increment (a
    /// wheel-radius mismatch, a steady or periodic disturbance), estimated from the well
    /// conditioned geometric steps and removed from the odometry where the geometry is weak.
    pub odometry_bias_sigma_rad: f64,
    /// Random walk of that bias, radians per update per update (default `0.001`).
    pub odometry_bias_walk_rad: f64,
    /// Innovation gate, standard deviations: a geometric increment farther than this from the
    /// odometry's prediction is rejected (default `5`; `f64::INFINITY` never rejects).
    pub gate_sigmas: f64,
    /// A step with `|y_i + y_a|` at or below this, metres, is ill-conditioned and not used
    /// (default `1e-6`, as the paper's method).
    pub min_denominator_m: f64,
}

impl Default for FusedConfig {
    fn default() -> Self {
        Self {
            theta0_rad: FRAC_PI_2,
            reading_sigma_m: 0.003,
            reading_sigma_rel: 0.001,
            odometry_sigma_rad: 0.02,
            odometry_sigma_per_rad: 0.05,
            odometry_bias_sigma_rad: 0.01,
            odometry_bias_walk_rad: 0.001,
            gate_sigmas: 5.0,
            min_denominator_m: 1e-6,
        }
    }
}

/// A [`FusedConfig`] value out of range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("invalid fused heading estimator configuration: {field} {why}")]
pub struct InvalidFusedConfig {
    /// The field.
    pub field: &'static str,
    /// What it must be.
    pub why: &'static str,
}

impl FusedConfig {
    /// Checks every value's range: `theta0_rad` finite; the sigmas finite and ≥ 0, with
    /// `odometry_sigma_rad > 0`; `gate_sigmas > 0` (may be infinite); `min_denominator_m`
    /// finite and ≥ 0.
    pub fn validate(&self) -> Result<(), InvalidFusedConfig> {
        let bad = |field, why| Err(InvalidFusedConfig { field, why });
        let non_neg = |v: f64| v.is_finite() && v >= 0.0;
        if !self.theta0_rad.is_finite() {
            return bad("theta0_rad", "must be finite");
        }
        if !non_neg(self.reading_sigma_m) {
            return bad("reading_sigma_m", "must be a finite number >= 0");
        }
        if !non_neg(self.reading_sigma_rel) {
            return bad("reading_sigma_rel", "must be a finite number >= 0");
        }
        if !(self.odometry_sigma_rad.is_finite() && self.odometry_sigma_rad > 0.0) {
            return bad("odometry_sigma_rad", "must be a finite number > 0");
        }
        if !non_neg(self.odometry_sigma_per_rad) {
            return bad("odometry_sigma_per_rad", "must be a finite number >= 0");
        }
        if !non_neg(self.odometry_bias_sigma_rad) {
            return bad("odometry_bias_sigma_rad", "must be a finite number >= 0");
        }
        if !non_neg(self.odometry_bias_walk_rad) {
            return bad("odometry_bias_walk_rad", "must be a finite number >= 0");
        }
        if self.gate_sigmas.is_nan() || self.gate_sigmas <= 0.0 {
            return bad("gate_sigmas", "must be > 0 (infinity disables the gate)");
        }
        if !non_neg(self.min_denominator_m) {
            return bad("min_denominator_m", "must be a finite number >= 0");
        }
        Ok(())
    }

    /// The configuration with every out-of-range value replaced by its default.
    fn sanitized(self) -> Self {
        let d = Self::default();
        let non_neg = |v: f64, dv: f64| if v.is_finite() && v >= 0.0 { v } else { dv };
        Self {
            theta0_rad: if self.theta0_rad.is_finite() {
                self.theta0_rad
            } else {
                d.theta0_rad
            },
            reading_sigma_m: non_neg(self.reading_sigma_m, d.reading_sigma_m),
            reading_sigma_rel: non_neg(self.reading_sigma_rel, d.reading_sigma_rel),
            odometry_sigma_rad: if self.odometry_sigma_rad.is_finite()
                && self.odometry_sigma_rad > 0.0
            {
                self.odometry_sigma_rad
            } else {
                d.odometry_sigma_rad
            },
            odometry_sigma_per_rad: non_neg(self.odometry_sigma_per_rad, d.odometry_sigma_per_rad),
            odometry_bias_sigma_rad: non_neg(
                self.odometry_bias_sigma_rad,
                d.odometry_bias_sigma_rad,
            ),
            odometry_bias_walk_rad: non_neg(self.odometry_bias_walk_rad, d.odometry_bias_walk_rad),
            gate_sigmas: if self.gate_sigmas > 0.0 {
                self.gate_sigmas
            } else {
                d.gate_sigmas
            },
            min_denominator_m: non_neg(self.min_denominator_m, d.min_denominator_m),
        }
    }

    /// σ of a reading coordinate at range `rho_m`, metres.
    fn reading_sigma(&self, rho_m: f64) -> f64 {
        self.reading_sigma_m
            .max(self.reading_sigma_rel * rho_m)
            .min(MAX_READING_SIGMA_M)
    }
}

/// The odometry since the anchor.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Span {
    /// Sum of the odometry's heading increments, radians.
    delta_rad: f64,
    /// Variance of their white noise, rad².
    var_rad2: f64,
    /// Number of known increments (each carries the bias once).
    count: f64,
    /// Whether every increment of the span was known.
    known: bool,
}

impl Span {
    const EMPTY: Span = Span {
        delta_rad: 0.0,
        var_rad2: 0.0,
        count: 0.0,
        known: true,
    };
}

/// What became of one geometric increment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    /// Fused.
    Used,
    /// `|S|` too small, or a non-finite intermediate.
    IllConditioned,
    /// Rejected by the innovation gate.
    Gated,
}

/// The joint prior of one step: `a = [θ_a, n_ax, n_ay, b_a, w, η, n_ix, n_iy]`.
type Joint = (SVector<f64, 8>, SMatrix<f64, 8, 8>);

/// The fused heading estimator (see the module docs), stateful over updates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusedEstimator {
    cfg: FusedConfig,
    /// Mean of `[θ_a, n_ax, n_ay, b]` at the anchor (before the first reading: `[θ₀, 0, 0, 0]`).
    mean: Vector4<f64>,
    /// Covariance of the same.
    cov: Matrix4<f64>,
    /// The anchor reading, as measured; `None` before the first finite reading.
    anchor: Option<Reduced>,
    span: Span,
    /// The odometry's last finite heading, if the previous update had one.
    last_odom_rad: Option<f64>,
    /// Whether any update has been made.
    started: bool,
    /// Readings rejected by the innovation gate so far.
    rejected: u64,
    /// Rejections in a row (0 or 1).
    consecutive_rejections: u8,
}

impl FusedEstimator {
    /// An estimator starting at `theta0_rad` with the default configuration.
    pub fn new(theta0_rad: f64) -> Self {
        Self::with_config(FusedConfig {
            theta0_rad,
            ..FusedConfig::default()
        })
    }

    /// An estimator with a full configuration; every out-of-range value (see
    /// [`FusedConfig::validate`]) is replaced by its default, so that θ is never NaN.
    pub fn with_config(cfg: FusedConfig) -> Self {
        let cfg = cfg.sanitized();
        let b0 = cfg.odometry_bias_sigma_rad;
        Self {
            cfg,
            mean: Vector4::new(cfg.theta0_rad, 0.0, 0.0, 0.0),
            cov: Matrix4::from_diagonal(&Vector4::new(0.0, 0.0, 0.0, b0 * b0)),
            anchor: None,
            span: Span::EMPTY,
            last_odom_rad: None,
            started: false,
            rejected: 0,
            consecutive_rejections: 0,
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> FusedConfig {
        self.cfg
    }

    /// The current heading, radians (unwrapped): the anchor's plus the odometry since, corrected
    /// by the estimated bias.
    pub fn theta_rad(&self) -> f64 {
        self.mean[0] + self.span.delta_rad - self.span.count * self.mean[3]
    }

    /// The filter's variance of the current heading, rad² (relative to θ₀, which is exact by
    /// definition).
    pub fn variance_rad2(&self) -> f64 {
        let m = self.span.count;
        let v = self.cov[(0, 0)] - 2.0 * m * self.cov[(0, 3)]
            + m * m * self.cov[(3, 3)]
            + self.span.var_rad2;
        v.max(0.0)
    }

    /// The estimated bias of the odometry's heading increment, radians per update.
    pub fn odometry_bias_rad(&self) -> f64 {
        self.mean[3]
    }

    /// Readings rejected by the innovation gate since the start.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Forgets everything and returns to `theta0_rad`.
    pub fn reset(&mut self) {
        *self = Self::with_config(self.cfg);
    }

    /// Feeds one observation: the landmark reading (non-finite = lost) and the odometry's heading,
    /// radians (any counter-clockwise frame, only differences are used; non-finite = missing).
    pub fn update(&mut self, reading: Reduced, odom_theta_rad: f64) -> HeadingEstimate {
        self.advance_odometry(odom_theta_rad);
        self.started = true;
        if !(reading.x_m.is_finite() && reading.y_m.is_finite()) {
            return self.estimate(Quality::InvalidInput);
        }
        let Some(anchor) = self.anchor else {
            self.anchor_without_measurement(reading);
            return self.estimate(Quality::Good);
        };
        match self.measure(anchor, reading) {
            Step::Used => {
                self.consecutive_rejections = 0;
                self.estimate(Quality::Good)
            }
            Step::Gated if self.consecutive_rejections == 0 && self.span.known => {
                // A single outlier: drop the reading, measure the next one from the same anchor.
                self.consecutive_rejections = 1;
                self.estimate(Quality::IllConditioned)
            }
            Step::Gated | Step::IllConditioned => {
                self.consecutive_rejections = 0;
                if self.span.known {
                    // The odometry carries the step; the reading starts a fresh span.
                    self.anchor_without_measurement(reading);
                }
                // Without odometry: hold θ and keep the anchor (the paper's behaviour).
                self.estimate(Quality::IllConditioned)
            }
        }
    }

    /// Adds this update's odometry increment to the span.
    fn advance_odometry(&mut self, odom_theta_rad: f64) {
        if !odom_theta_rad.is_finite() {
            if self.started {
                self.add_unknown_increment();
            }
            self.last_odom_rad = None;
            return;
        }
        match self.last_odom_rad {
            Some(last) => {
                let inc = wrap_angle(odom_theta_rad - last);
                let s = self.cfg.odometry_sigma_rad;
                let k = self.cfg.odometry_sigma_per_rad * inc;
                self.span.delta_rad += inc;
                self.span.var_rad2 += s * s + k * k;
                self.span.count += 1.0;
            }
            None if self.started => self.add_unknown_increment(),
            None => {}
        }
        self.last_odom_rad = Some(odom_theta_rad);
    }

    fn add_unknown_increment(&mut self) {
        self.span.var_rad2 += UNKNOWN_ODOMETRY_VAR_RAD2;
        self.span.known = false;
    }

    /// The joint prior of the anchor state, the span's odometry noise `w`, the bias walk `η`
    /// and the new reading's noise `n_i` (σ at `reading`'s range).
    fn joint(&self, reading: Reduced) -> Joint {
        let sigma = self.cfg.reading_sigma(reading.x_m.hypot(reading.y_m));
        let walk = self.cfg.odometry_bias_walk_rad;
        let mut c = SMatrix::<f64, 8, 8>::zeros();
        c.fixed_view_mut::<4, 4>(0, 0).copy_from(&self.cov);
        c[(4, 4)] = self.span.var_rad2;
        c[(5, 5)] = self.span.count * walk * walk;
        c[(6, 6)] = sigma * sigma;
        c[(7, 7)] = sigma * sigma;
        let mut m = SVector::<f64, 8>::zeros();
        m.fixed_rows_mut::<4>(0).copy_from(&self.mean);
        (m, c)
    }

    /// The new anchor's state `[θ_i, n_ix, n_iy, b_i] = T·a + (D, 0, 0, 0)` from a joint
    /// `(m, c)`, with `θ_i = θ_a + D − count·b_a + w` and `b_i = b_a + η`; `None` if not finite.
    fn advance(&mut self, (m, c): Joint, reading: Reduced) -> Option<()> {
        let mut t = SMatrix::<f64, 4, 8>::zeros();
        t[(0, 0)] = 1.0;
        t[(0, 3)] = -self.span.count;
        t[(0, 4)] = 1.0;
        t[(1, 6)] = 1.0;
        t[(2, 7)] = 1.0;
        t[(3, 3)] = 1.0;
        t[(3, 5)] = 1.0;
        let mean = t * m + Vector4::new(self.span.delta_rad, 0.0, 0.0, 0.0);
        let cov = t * c * t.transpose();
        let mut cov = 0.5 * (cov + cov.transpose());
        for i in 0..4 {
            cov[(i, i)] = cov[(i, i)].max(0.0);
        }
        if !(mean.iter().all(|v| v.is_finite()) && cov.iter().all(|v| v.is_finite())) {
            return None;
        }
        self.mean = mean;
        self.cov = cov;
        self.anchor = Some(reading);
        self.span = Span::EMPTY;
        Some(())
    }

    /// Makes `reading` the anchor, θ from the (bias-corrected) odometry alone, its noise fresh.
    fn anchor_without_measurement(&mut self, reading: Reduced) {
        let joint = self.joint(reading);
        // A failure leaves the state as it was (θ held); it needs absurd inputs.
        let _ = self.advance(joint, reading);
    }

    /// Conditions the state on the geometric increment from `anchor` to `reading`. Nothing is
    /// changed unless the result is [`Step::Used`] (a gated reading is counted).
    fn measure(&mut self, anchor: Reduced, reading: Reduced) -> Step {
        let s = reading.y_m + anchor.y_m;
        let dx = reading.x_m - anchor.x_m;
        if !(s.is_finite() && dx.is_finite()) || s.abs() <= self.cfg.min_denominator_m {
            return Step::IllConditioned;
        }
        let z = 2.0 * (dx / s).atan();
        let d = s * s + dx * dx;
        let (js, jx) = (2.0 * s / d, -2.0 * dx / d);
        // z − D = −count·b_a + w + J_a·n_a + J_i·n_i.
        let h = SVector::<f64, 8>::from([0.0, -js, jx, -self.span.count, 1.0, 0.0, js, jx]);
        let (m, c) = self.joint(reading);
        let ch = c * h;
        let s_inn = h.dot(&ch);
        let nu = (z - self.span.delta_rad) - h.dot(&m);
        if !(z.is_finite() && s_inn.is_finite() && s_inn > 0.0 && nu.is_finite()) {
            return Step::IllConditioned;
        }
        if nu * nu > self.cfg.gate_sigmas * self.cfg.gate_sigmas * s_inn {
            self.rejected += 1;
            return Step::Gated;
        }
        let k = ch / s_inn;
        let posterior = (m + k * nu, c - k * ch.transpose());
        match self.advance(posterior, reading) {
            Some(()) => Step::Used,
            None => Step::IllConditioned,
        }
    }

    fn estimate(&self, quality: Quality) -> HeadingEstimate {
        HeadingEstimate {
            theta_rad: self.theta_rad(),
            quality,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::GeometricEstimator;
    use crate::estimator::test_support::random_arc;
    use crate::geometry::{Pose, World, integrate, world_to_reduced};
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;
    use std::f64::consts::PI;

    /// Theorem 2's setting: 100 random arcs, one noiseless reading per arc. With the true
    /// odometry and the default (noisy) configuration, and with a biased odometry and a
    /// noiseless configuration, the fused heading equals the truth to rounding.
    #[test]
    fn theorem_2_exact_on_noiseless_arcs() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut exact = 0;
        for trial in 0..200 {
            let l = World::new(rng.random_range(-4.0..4.0), rng.random_range(0.5..6.0));
            let mut q = Pose::START;
            let mut agree = FusedEstimator::new(FRAC_PI_2);
            let mut biased = FusedEstimator::with_config(FusedConfig {
                reading_sigma_m: 0.0,
                reading_sigma_rel: 0.0,
                ..FusedConfig::default()
            });
            let mut odo_bias = 0.0;
            agree.update(world_to_reduced(&q, l), q.theta_rad);
            biased.update(world_to_reduced(&q, l), q.theta_rad);
            let mut good = true;
            for _ in 0..100 {
                let (v, w) = random_arc(&mut rng);
                q = integrate(&q, v, w, 0.05);
                odo_bias += rng.random_range(-0.05..0.05);
                let r = world_to_reduced(&q, l);
                good &= agree.update(r, q.theta_rad).quality == Quality::Good;
                good &= biased.update(r, q.theta_rad + odo_bias).quality == Quality::Good;
            }
            if good {
                let (a, b) = (
                    agree.theta_rad() - q.theta_rad,
                    biased.theta_rad() - q.theta_rad,
                );
                assert!(a.abs() < 1e-9 && b.abs() < 1e-9, "trial {trial}: {a} {b}");
                exact += 1;
            }
            assert!(agree.theta_rad().is_finite() && biased.theta_rad().is_finite());
        }
        assert!(exact >= 190, "only {exact} of 200 trials well conditioned");
    }

    /// Without odometry the filter is the paper's method (to rounding).
    #[test]
    fn without_odometry_it_is_the_paper_method() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let l = World::new(1.0, 3.0);
        let mut q = Pose::START;
        let mut f = FusedEstimator::new(FRAC_PI_2);
        let mut g = GeometricEstimator::new(FRAC_PI_2);
        for _ in 0..200 {
            let mut r = world_to_reduced(&q, l);
            r.x_m += 0.003 * rng.sample::<f64, _>(StandardNormal);
            r.y_m += 0.003 * rng.sample::<f64, _>(StandardNormal);
            let (a, b) = (f.update(r, f64::NAN), g.update(r));
            assert_eq!(a.quality, b.quality);
            assert!((a.theta_rad - b.theta_rad).abs() < 1e-7, "{a:?} {b:?}");
            let (v, w) = random_arc(&mut rng);
            q = integrate(&q, v * 0.3, w * 0.3, 0.05);
        }
    }

    #[test]
    fn lost_readings_follow_the_odometry_and_the_next_reading_spans_them() {
        // A rotation in place at 1 rad/s, 0.1 s steps, readings lost in steps 3..6.
        let l = World::new(0.5, 2.0);
        let mut q = Pose::START;
        let mut f = FusedEstimator::new(FRAC_PI_2);
        f.update(world_to_reduced(&q, l), 10.0);
        for k in 1..=10 {
            q = integrate(&q, 0.0, 1.0, 0.1);
            let odo = 10.0 + 0.1 * k as f64 + 0.01 * k as f64; // 10 % too fast
            let lost = (3..6).contains(&k);
            let r = if lost {
                Reduced::new(f64::NAN, f64::NAN)
            } else {
                world_to_reduced(&q, l)
            };
            let e = f.update(r, odo);
            if lost {
                assert_eq!(e.quality, Quality::InvalidInput);
                assert!(e.theta_rad > f.mean[0] + 0.05, "moves with the odometry");
            } else {
                assert_eq!(e.quality, Quality::Good);
                // Noiseless readings are far more precise than a 10 % odometry error.
                assert!((e.theta_rad - q.theta_rad).abs() < 5e-3, "k={k}: {e:?}");
            }
        }
    }

    #[test]
    fn abeam_steps_follow_the_odometry() {
        // Driving past the landmark: y goes 0.05 → −0.05 with x constant, the 0/0 step.
        let mut f = FusedEstimator::new(FRAC_PI_2);
        f.update(Reduced::new(1.0, 0.15), 0.0);
        assert_eq!(
            f.update(Reduced::new(1.0, 0.05), 0.0).quality,
            Quality::Good
        );
        let e = f.update(Reduced::new(1.0 + 1e-12, -0.05), 0.02);
        assert_eq!(e.quality, Quality::IllConditioned);
        assert!((e.theta_rad - (FRAC_PI_2 + 0.02)).abs() < 1e-12, "{e:?}");
        let e = f.update(Reduced::new(1.0, -0.15), 0.02);
        assert_eq!(e.quality, Quality::Good);
        assert!(e.theta_rad.is_finite());
    }

    #[test]
    fn outliers_are_gated() {
        let l = World::new(0.5, 2.5);
        let mut q = Pose::START;
        let mut f = FusedEstimator::new(FRAC_PI_2);
        f.update(world_to_reduced(&q, l), 0.0);
        for k in 1..=20 {
            q = integrate(&q, 0.3, 0.0, 0.1);
            let mut r = world_to_reduced(&q, l);
            if k == 10 {
                r.x_m += 0.5; // a wrong association
            }
            let e = f.update(r, 0.0);
            assert_eq!(
                e.quality,
                if k == 10 {
                    Quality::IllConditioned
                } else {
                    Quality::Good
                }
            );
            assert!((e.theta_rad - q.theta_rad).abs() < 1e-9, "k={k}: {e:?}");
        }
        assert_eq!(f.rejected(), 1);
    }

    #[test]
    fn missing_odometry_then_odometry_again() {
        let l = World::new(1.0, 2.0);
        let mut q = Pose::START;
        let mut f = FusedEstimator::new(FRAC_PI_2);
        for k in 0..30 {
            let odo = if (10..15).contains(&k) {
                f64::NAN
            } else {
                q.theta_rad - 3.0
            };
            let e = f.update(world_to_reduced(&q, l), odo);
            assert_eq!(e.quality, Quality::Good);
            assert!((e.theta_rad - q.theta_rad).abs() < 1e-9, "k={k}: {e:?}");
            q = integrate(&q, 0.2, 0.4, 0.1);
        }
    }

    #[test]
    fn config_serde_and_validation() {
        let c: FusedConfig = toml::from_str("reading_sigma_m = 0.01\ngate_sigmas = 4.0").unwrap();
        assert_eq!(c.reading_sigma_m, 0.01);
        assert_eq!(c.gate_sigmas, 4.0);
        assert_eq!(
            c.odometry_sigma_rad,
            FusedConfig::default().odometry_sigma_rad
        );
        c.validate().unwrap();
        assert!(toml::from_str::<FusedConfig>("reading_sigma = 0.01").is_err());
        let back: FusedConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        let bad = |c: FusedConfig| c.validate().unwrap_err().field;
        let d = FusedConfig::default();
        assert_eq!(
            bad(FusedConfig {
                odometry_sigma_rad: 0.0,
                ..d
            }),
            "odometry_sigma_rad"
        );
        assert_eq!(
            bad(FusedConfig {
                reading_sigma_m: -1.0,
                ..d
            }),
            "reading_sigma_m"
        );
        assert_eq!(
            bad(FusedConfig {
                gate_sigmas: f64::NAN,
                ..d
            }),
            "gate_sigmas"
        );
        FusedConfig {
            gate_sigmas: f64::INFINITY,
            ..d
        }
        .validate()
        .unwrap();
        // Out-of-range values are replaced, never propagated.
        let e = FusedEstimator::with_config(FusedConfig {
            theta0_rad: f64::NAN,
            odometry_sigma_rad: -1.0,
            ..d
        });
        assert_eq!(e.theta_rad(), FRAC_PI_2);
        assert_eq!(e.config().odometry_sigma_rad, d.odometry_sigma_rad);
    }

    #[test]
    fn reset_returns_to_theta0() {
        let mut f = FusedEstimator::new(1.0);
        f.update(Reduced::new(0.0, 2.0), 0.0);
        f.update(Reduced::new(2.0 * 0.1f64.sin(), 2.0 * 0.1f64.cos()), 0.1);
        assert!((f.theta_rad() - 1.1).abs() < 1e-12);
        assert!(f.variance_rad2() > 0.0);
        f.reset();
        assert_eq!((f.theta_rad(), f.variance_rad2()), (1.0, 0.0));
    }

    proptest! {
        #[test]
        fn never_nan(xs in proptest::collection::vec(
            (prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(0.0), Just(1e-300),
                         Just(1e300), -10.0f64..10.0],
             prop_oneof![Just(f64::NAN), Just(f64::NEG_INFINITY), Just(0.0), Just(-1e-300),
                         Just(1e300), -10.0f64..10.0],
             prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(1e300), -PI..PI]), 1..50)) {
            let mut e = FusedEstimator::new(FRAC_PI_2);
            for (x, y, o) in xs {
                let s = e.update(Reduced::new(x, y), o);
                prop_assert!(s.theta_rad.is_finite());
                prop_assert!(e.variance_rad2().is_finite());
            }
        }
    }
}
