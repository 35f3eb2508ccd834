//! The geometric θ estimator of the paper's Section 6.1, in closed form.
//!
//! Between two readings `L_{i−1} = (x_{i−1}, y_{i−1})` and `L_i = (x_i, y_i)` (reduced space) the
//! robot is assumed to have moved on one arc of constant `(v, ω)`. The arc's centre is fixed in the
//! robot frame on its x axis, at some `(c, 0)`, and the landmark turns about it by `Δθ` (clockwise
//! in the robot frame as the robot turns counter-clockwise). Writing `L − (c, 0) = r·(sin ψ, cos ψ)`,
//! `x_i − x_{i−1} = 2r·cos ψ̄·sin(Δθ/2)` and `y_i + y_{i−1} = 2r·cos ψ̄·cos(Δθ/2)` for the mean angle
//! `ψ̄`: the centre drops out and
//!
//! ```text
//! Δθ_i = 2·atan((x_i − x_{i−1}) / (y_i + y_{i−1})),    θ_i = θ_{i−1} + Δθ_i.
//! ```
//!
//! A straight line (`c → ∞`) gives `x_i = x_{i−1}`, `Δθ = 0`; a rotation in place is `c = 0`.
//! The principal `atan` limits the method to `|Δθ_i| < π` between two readings (a faster turn
//! aliases). The paper's own construction (bisector ∩ x axis, two circle intersections, tangent test
//! with the corrected `arccos(u·v/‖v‖)`) is implemented independently in this module's tests and
//! agrees with the closed form.
//!
//! # Ill-conditioned steps
//! When `|y_i + y_{i−1}|` is at most [`GeometricConfig::min_denominator_m`], the landmark is abeam of
//! the arc centre (`cos ψ̄ ≈ 0`): the chord is parallel to the robot's y axis and any centre on the x
//! axis fits it, so the two readings do not determine `Δθ` (0/0 in the formula). The estimator then
//! **holds** θ, flags [`Quality::IllConditioned`], and keeps `L_{i−1}` as the reference, so the next
//! well-conditioned reading measures the turn over the whole skipped interval (exact again if that
//! interval was one arc, e.g. a straight line driving past the landmark or a rotation in place).
//! A landmark that does not move in the frame (the robot stopped) gives `Δθ = 0`, which is exact and
//! flagged good unless the landmark is also abeam. Non-finite readings are ignored
//! ([`Quality::InvalidInput`]). θ is never NaN.
//!
//! With noisy readings the error of `Δθ` is about `2σ/|y_i + y_{i−1}|` per step and integrates as a
//! random walk: the method is the paper's baseline; raise `min_denominator_m` to a few σ to hold
//! instead of integrating noise near abeam.

use super::{HeadingEstimate, Quality};
use crate::geometry::Reduced;
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

/// Configuration of the [`GeometricEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeometricConfig {
    /// θ at the first reading, radians (the paper: `π/2`).
    pub theta0_rad: f64,
    /// A step with `|y_i + y_{i−1}|` at or below this, metres, is ill-conditioned (default
    /// `1e-6`: only the numerically degenerate cases; not a noise threshold).
    pub min_denominator_m: f64,
}

impl Default for GeometricConfig {
    fn default() -> Self {
        Self {
            theta0_rad: FRAC_PI_2,
            min_denominator_m: 1e-6,
        }
    }
}

/// The closed form of the paper's construction: the heading change `Δθ` (radians, CCW) between the
/// readings `prev` and `cur`, or `None` when the step is ill-conditioned
/// (`|y_i + y_{i−1}| ≤ min_denominator_m`) or an input is not finite. The result is in `(−π, π)`.
pub fn delta_theta(prev: Reduced, cur: Reduced, min_denominator_m: f64) -> Option<f64> {
    let num = cur.x_m - prev.x_m;
    let den = cur.y_m + prev.y_m;
    if !num.is_finite() || !den.is_finite() || den.abs() <= min_denominator_m {
        return None;
    }
    Some(2.0 * (num / den).atan())
}

/// The geometric heading estimator, stateful over readings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometricEstimator {
    cfg: GeometricConfig,
    theta_rad: f64,
    /// The reference reading `L_{i−1}`; `None` until the first finite reading.
    anchor: Option<Reduced>,
}

impl GeometricEstimator {
    /// An estimator starting at `theta0_rad` with the default configuration.
    pub fn new(theta0_rad: f64) -> Self {
        Self::with_config(GeometricConfig {
            theta0_rad,
            ..GeometricConfig::default()
        })
    }

    /// An estimator with a full configuration. A non-finite `theta0_rad` is replaced by `π/2`, and
    /// a negative or NaN `min_denominator_m` by 0, so that θ is never NaN.
    pub fn with_config(cfg: GeometricConfig) -> Self {
        let cfg = GeometricConfig {
            theta0_rad: if cfg.theta0_rad.is_finite() {
                cfg.theta0_rad
            } else {
                FRAC_PI_2
            },
            min_denominator_m: if cfg.min_denominator_m >= 0.0 {
                cfg.min_denominator_m
            } else {
                0.0
            },
        };
        Self {
            cfg,
            theta_rad: cfg.theta0_rad,
            anchor: None,
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> GeometricConfig {
        self.cfg
    }

    /// The current heading, radians (unwrapped).
    pub fn theta_rad(&self) -> f64 {
        self.theta_rad
    }

    /// Forgets every reading and returns to `theta0_rad`.
    pub fn reset(&mut self) {
        self.theta_rad = self.cfg.theta0_rad;
        self.anchor = None;
    }

    /// Feeds the next reading. The first finite reading initialises the estimator and returns θ_0.
    pub fn update(&mut self, reading: Reduced) -> HeadingEstimate {
        if !(reading.x_m.is_finite() && reading.y_m.is_finite()) {
            return self.estimate(Quality::InvalidInput);
        }
        let Some(prev) = self.anchor else {
            self.anchor = Some(reading);
            return self.estimate(Quality::Good);
        };
        match delta_theta(prev, reading, self.cfg.min_denominator_m) {
            Some(d) => {
                self.theta_rad += d;
                self.anchor = Some(reading);
                self.estimate(Quality::Good)
            }
            None => self.estimate(Quality::IllConditioned),
        }
    }

    fn estimate(&self, quality: Quality) -> HeadingEstimate {
        HeadingEstimate {
            theta_rad: self.theta_rad,
            quality,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::test_support::random_arc;
    use crate::geometry::{Pose, World, integrate, reduced_to_world, world_to_reduced, wrap_angle};
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::PI;

    /// The paper's construction (Section 6.1, steps 1–3, with the corrected arccos), from the
    /// previous configuration `q_prev` (known), the landmark `l` (world), and the readings at
    /// `q_prev` and at the new configuration. Returns the new configuration. Independent of the
    /// closed form: circles and tangents in the realistic space.
    fn paper_construction(q_prev: Pose, l: World, prev: Reduced, cur: Reduced) -> Pose {
        let (xp, yp, xc, yc) = (prev.x_m, prev.y_m, cur.x_m, cur.y_m);
        if (xc - xp).abs() <= 1e-12 * (1.0 + xp.abs()) {
            // Case I: a straight line; the landmark moved by −d along the heading.
            let d = yp - yc;
            return integrate(&q_prev, d, 0.0, 1.0);
        }
        // Step 1: the chord's perpendicular bisector meets the x axis at c0 = (c, 0).
        let c = (xc * xc + yc * yc - xp * xp - yp * yp) / (2.0 * (xc - xp));
        let centre = reduced_to_world(&q_prev, Reduced::new(c, 0.0));
        let r0 = c.abs();
        // Step 2: C0 (centre, r0) ∩ C̄1 (l, ρ1).
        let rho1 = xc.hypot(yc);
        let (dx, dy) = (l.x_m - centre.x_m, l.y_m - centre.y_m);
        let d = dx.hypot(dy);
        let a = (r0 * r0 - rho1 * rho1 + d * d) / (2.0 * d);
        let h = (r0 * r0 - a * a).max(0.0).sqrt();
        let (mx, my) = (centre.x_m + a * dx / d, centre.y_m + a * dy / d);
        let candidates = [
            (mx - h * dy / d, my + h * dx / d),
            (mx + h * dy / d, my - h * dx / d),
        ];
        // Step 3: the tangent test. The centre at c < 0 is on the robot's left: the robot goes
        // counter-clockwise about it and θ = (polar angle about the centre) + π/2; else − π/2.
        let side = if c < 0.0 { FRAC_PI_2 } else { -FRAC_PI_2 };
        let phi1 = xc.atan2(yc); // clockwise from the heading
        let mut best = (f64::INFINITY, Pose::default());
        for (px, py) in candidates {
            let polar = (py - centre.y_m).atan2(px - centre.x_m);
            let theta = polar + side;
            let u = (theta.cos(), theta.sin());
            let v = (l.x_m - px, l.y_m - py);
            let norm_v = v.0.hypot(v.1);
            let alpha = ((u.0 * v.0 + u.1 * v.1) / norm_v).clamp(-1.0, 1.0).acos();
            // arccos is unsigned: the side of the landmark (cross product, clockwise positive)
            // gives the sign to compare with ϕ1.
            let cw = u.1 * v.0 - u.0 * v.1;
            let alpha = if cw >= 0.0 { alpha } else { -alpha };
            let miss = wrap_angle(alpha - phi1).abs();
            if miss < best.0 {
                // Unwrap θ next to the previous heading.
                let theta = q_prev.theta_rad + wrap_angle(theta - q_prev.theta_rad);
                best = (miss, Pose::new(px, py, theta));
            }
        }
        best.1
    }

    #[test]
    fn closed_form_matches_the_paper_construction_on_random_arcs() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut checked = 0;
        for _ in 0..2000 {
            let l = World::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
            let q0 = Pose::new(
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-PI..PI),
            );
            let v = rng.random_range(-1.0..1.0);
            let w = rng.random_range(-3.0..3.0);
            let dt = rng.random_range(0.01..0.5);
            let q1 = integrate(&q0, v, w, dt);
            let (a, b) = (world_to_reduced(&q0, l), world_to_reduced(&q1, l));
            if a.x_m.hypot(a.y_m) < 0.3 || (a.y_m + b.y_m).abs() < 0.1 || w.abs() < 0.05 {
                continue; // keep the oracle's circle intersections well conditioned
            }
            let oracle = paper_construction(q0, l, a, b);
            let d = delta_theta(a, b, 0.0).unwrap();
            assert!(
                (oracle.theta_rad - q0.theta_rad - d).abs() < 1e-7,
                "oracle Δθ {} vs closed form {d}",
                oracle.theta_rad - q0.theta_rad
            );
            assert!((d - w * dt).abs() < 1e-9, "both match the truth");
            assert!((oracle.x_m - q1.x_m).abs() < 1e-6 && (oracle.y_m - q1.y_m).abs() < 1e-6);
            checked += 1;
        }
        assert!(checked > 1000, "only {checked} cases checked");
    }

    #[test]
    fn paper_construction_straight_line_case() {
        let l = World::new(1.0, 3.0);
        let q1 = integrate(&Pose::START, 0.7, 0.0, 1.0);
        let (a, b) = (world_to_reduced(&Pose::START, l), world_to_reduced(&q1, l));
        let o = paper_construction(Pose::START, l, a, b);
        assert!((o.y_m - 0.7).abs() < 1e-12 && o.x_m.abs() < 1e-12);
        assert!(delta_theta(a, b, 0.0).unwrap().abs() < 1e-15);
    }

    /// Drives `arcs` (v, ω, dt) from the start, reading after every `every`-th arc; returns the
    /// final heading error and whether all steps were good.
    fn run(arcs: &[(f64, f64, f64)], l: World, every: usize) -> (f64, bool) {
        let mut q = Pose::START;
        let mut est = GeometricEstimator::new(FRAC_PI_2);
        est.update(world_to_reduced(&q, l));
        let mut all_good = true;
        for (k, &(v, w, dt)) in arcs.iter().enumerate() {
            q = integrate(&q, v, w, dt);
            if (k + 1) % every == 0 {
                all_good &= est.update(world_to_reduced(&q, l)).quality == Quality::Good;
            }
        }
        (est.theta_rad() - q.theta_rad, all_good)
    }

    #[test]
    fn theorem_2_one_reading_per_arc_is_exact() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut exact = 0;
        for trial in 0..200 {
            let l = World::new(rng.random_range(-4.0..4.0), rng.random_range(0.5..6.0));
            let arcs: Vec<_> = (0..100)
                .map(|_| {
                    let (v, w) = random_arc(&mut rng);
                    (v, w, 0.05)
                })
                .collect();
            let (err, good) = run(&arcs, l, 1);
            if good {
                assert!(err.abs() < 1e-9, "trial {trial}: error {err}");
                exact += 1;
            } else {
                // Only an exactly-degenerate step may hold; it is flagged, never NaN.
                assert!(err.is_finite());
            }
        }
        assert!(
            exact >= 190,
            "only {exact} of 200 trials were well conditioned throughout"
        );
    }

    #[test]
    fn straight_lines_rotations_and_stops_are_exact() {
        let l = World::new(1.5, 2.0);
        let arcs = [
            (0.5, 0.0, 0.1),
            (0.0, 0.0, 0.5),
            (0.0, 1.0, 0.1),
            (0.0, -2.5, 0.2),
            (-0.3, 0.0, 0.3),
            (0.0, 0.0, 1.0),
        ];
        let (err, good) = run(&arcs, l, 1);
        assert!(good && err.abs() < 1e-12, "{err}");
        // A stop: the landmark does not move, Δθ = 0 exactly and the step is good.
        let mut e = GeometricEstimator::new(0.3);
        e.update(Reduced::new(1.0, 1.0));
        let s = e.update(Reduced::new(1.0, 1.0));
        assert_eq!((s.theta_rad, s.quality), (0.3, Quality::Good));
    }

    #[test]
    fn sparse_readings_show_an_error() {
        // n < N: five arcs of different curvature between readings are not one arc.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let arcs: Vec<_> = (0..100)
            .map(|_| {
                (
                    rng.random_range(0.2..1.0),
                    rng.random_range(-3.0..3.0),
                    0.05,
                )
            })
            .collect();
        let l = World::new(3.0, 3.0);
        let (dense, _) = run(&arcs, l, 1);
        let (sparse, _) = run(&arcs, l, 5);
        assert!(dense.abs() < 1e-9);
        assert!(sparse.abs() > 1e-4, "sparse error {sparse}");
    }

    #[test]
    fn abeam_straight_line_holds_then_recovers() {
        // Driving past the landmark: y goes 0.05 → −0.05, x is constant: 0/0.
        let mut e = GeometricEstimator::new(FRAC_PI_2);
        e.update(Reduced::new(1.0, 0.15));
        assert_eq!(e.update(Reduced::new(1.0, 0.05)).quality, Quality::Good);
        let s = e.update(Reduced::new(1.0 + 1e-12, -0.05)); // a rounding-level wobble in x
        assert_eq!(s.quality, Quality::IllConditioned);
        assert_eq!(s.theta_rad, FRAC_PI_2, "held");
        // The next reading spans both intervals from the kept reference (1, 0.05).
        let s = e.update(Reduced::new(1.0, -0.15));
        assert_eq!(s.quality, Quality::Good);
        assert_eq!(s.theta_rad, FRAC_PI_2);
    }

    #[test]
    fn abeam_rotation_in_place_holds_then_recovers() {
        // The landmark at ϕ = π/2 − 0.05 rotates to π/2 + 0.05 (a CCW turn of 0.1): 0/0.
        let l = World::new(2.0, 0.0);
        let mut q = Pose::new(0.0, 0.0, FRAC_PI_2 - 0.05);
        let mut e = GeometricEstimator::new(q.theta_rad);
        e.update(world_to_reduced(&q, l));
        q = integrate(&q, 0.0, 1.0, 0.1);
        let s = e.update(world_to_reduced(&q, l));
        assert_eq!(s.quality, Quality::IllConditioned);
        assert_eq!(s.theta_rad, FRAC_PI_2 - 0.05);
        q = integrate(&q, 0.0, 1.0, 0.2);
        let s = e.update(world_to_reduced(&q, l));
        assert_eq!(s.quality, Quality::Good);
        assert!(
            (s.theta_rad - q.theta_rad).abs() < 1e-12,
            "one arc over the span"
        );
    }

    #[test]
    fn invalid_input_is_ignored() {
        let mut e = GeometricEstimator::new(1.0);
        let s = e.update(Reduced::new(f64::NAN, 1.0));
        assert_eq!((s.theta_rad, s.quality), (1.0, Quality::InvalidInput));
        e.update(Reduced::new(0.0, 2.0));
        let s = e.update(Reduced::new(f64::INFINITY, 2.0));
        assert_eq!((s.theta_rad, s.quality), (1.0, Quality::InvalidInput));
        let s = e.update(Reduced::new(2.0 * 0.1f64.sin(), 2.0 * 0.1f64.cos()));
        assert!((s.theta_rad - 1.1).abs() < 1e-15 && s.quality == Quality::Good);
        e.reset();
        assert_eq!(e.theta_rad(), 1.0);
        let e = GeometricEstimator::new(f64::NAN);
        assert_eq!(e.theta_rad(), FRAC_PI_2);
    }

    #[test]
    fn aliasing_beyond_half_a_turn() {
        // |Δθ| < π only: a CCW turn of 0.75·2π between readings reads as −π/2.
        let (a, b) = (Reduced::new(0.0, 1.0), Polar(1.0, 1.5 * PI));
        let d = delta_theta(a, b, 0.0).unwrap();
        assert!((d - (-FRAC_PI_2)).abs() < 1e-12, "{d}");
        #[allow(non_snake_case)]
        fn Polar(r: f64, phi: f64) -> Reduced {
            Reduced::new(r * phi.sin(), r * phi.cos())
        }
    }

    proptest! {
        #[test]
        fn never_nan(xs in proptest::collection::vec(
            (prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(0.0), Just(1e-300),
                         Just(1e300), -10.0f64..10.0],
             prop_oneof![Just(f64::NAN), Just(f64::NEG_INFINITY), Just(0.0), Just(-1e-300),
                         Just(1e300), -10.0f64..10.0]), 1..50)) {
            let mut e = GeometricEstimator::new(FRAC_PI_2);
            for (x, y) in xs {
                let s = e.update(Reduced::new(x, y));
                prop_assert!(s.theta_rad.is_finite());
            }
        }

        #[test]
        fn single_arc_exact(v in -1.0f64..1.0, w in -5.0f64..5.0, dt in 0.001f64..0.5,
                            lx in -5.0f64..5.0, ly in -5.0f64..5.0, th in -PI..PI) {
            let q0 = Pose::new(0.2, -0.1, th);
            let l = World::new(lx, ly);
            let q1 = integrate(&q0, v, w, dt);
            let (a, b) = (world_to_reduced(&q0, l), world_to_reduced(&q1, l));
            prop_assume!((a.y_m + b.y_m).abs() > 1e-3);
            let d = delta_theta(a, b, 0.0).unwrap();
            let scale = 1.0 + a.x_m.hypot(a.y_m);
            prop_assert!((d - w * dt).abs() < 1e-12 * scale / (a.y_m + b.y_m).abs());
        }
    }
}
