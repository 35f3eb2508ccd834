//! The straight-line controller (paper Eq. 11–20; Eq. 28 with an estimated heading).
//!
//! Error dynamics (Eq. 13, from Eq. 5): `ė = L V + R` with
//! `L = [[0, y], [−1, −x], [0, 1]]`, `V = (v, ω)`, `R = (0, −ẏ*, 0)`. The control
//! `V = L⁺(−K e − R)` (Eq. 19) with the pseudo-inverse of Eq. 17 expands to Eq. 20:
//!
//! ```text
//! v = [k₁ e_x x y + (k₂ e_y − ẏ*)(y² + 1) + k₃ e_θ x] / (y² + 1)
//! ω = (−k₁ e_x y − k₃ e_θ) / (y² + 1)
//! ```
//!
//! Fed the estimated heading (`e_θ = wrap(θ̂ − θ*)`) this is Eq. 28.

use super::Gains;
use super::reference::TrackingErrors;
use crate::geometry::Reduced;

/// Eq. 20 / Eq. 28: the body velocities `(v m/s, ω rad/s)` of the straight-line controller for the
/// current reading `(x, y)`, the tracking errors (`e_x`, `e_y`, `e_θ` are used) and the
/// reference rate `ẏ*` (m/s).
pub fn line_velocities(
    reading: Reduced,
    e: &TrackingErrors,
    y_ref_rate_m_s: f64,
    gains: &Gains,
) -> (f64, f64) {
    let (x, y) = (reading.x_m, reading.y_m);
    let den = y * y + 1.0;
    let v = (gains.k1 * e.x_m * x * y
        + (gains.k2 * e.y_m - y_ref_rate_m_s) * den
        + gains.k3 * e.theta_rad * x)
        / den;
    let w = (-gains.k1 * e.x_m * y - gains.k3 * e.theta_rad) / den;
    (v, w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3x2, Vector3};
    use proptest::prelude::*;

    fn errs(ex: f64, ey: f64, et: f64) -> TrackingErrors {
        TrackingErrors {
            x_m: ex,
            y_m: ey,
            theta_rad: et,
            ..TrackingErrors::default()
        }
    }

    proptest! {
        /// Eq. 20 is `L⁺(−K e − R)` with `L⁺` the Moore–Penrose pseudo-inverse of Eq. 13's `L`,
        /// computed here independently by nalgebra's SVD.
        #[test]
        fn eq20_is_the_pseudo_inverse_law(x in -5.0f64..5.0, y in -5.0f64..5.0,
                                          ex in -1.0f64..1.0, ey in -1.0f64..1.0, et in -1.0f64..1.0,
                                          yd in -1.0f64..1.0, k1 in 0.0f64..6.0, k2 in 0.0f64..6.0,
                                          k3 in 0.0f64..6.0) {
            let l = Matrix3x2::new(0.0, y, -1.0, -x, 0.0, 1.0);
            let pinv = l.pseudo_inverse(1e-12).unwrap();
            let rhs = Vector3::new(-k1 * ex, -k2 * ey + yd, -k3 * et);
            let want = pinv * rhs;
            let (v, w) = line_velocities(Reduced::new(x, y), &errs(ex, ey, et), yd,
                                         &Gains { k1, k2, k3 });
            prop_assert!((v - want[0]).abs() < 1e-9 * (1.0 + want[0].abs()));
            prop_assert!((w - want[1]).abs() < 1e-9 * (1.0 + want[1].abs()));
        }

        /// With errors in the range of `L` the closed loop is exactly `ė = −K e` (Eq. 18) when
        /// `K = k·I` (then `L L⁺ K e = k e`), and `R` is passed through.
        #[test]
        fn closed_loop_rate_is_minus_k_e_in_the_range_of_l(x in -5.0f64..5.0, y in -5.0f64..5.0,
                                                           a in -1.0f64..1.0, b in -1.0f64..1.0,
                                                           yd in -1.0f64..1.0, k in 0.1f64..6.0) {
            // e = L·(a, b) is in the range of L.
            let e = errs(b * y, -a - b * x, b);
            let (v, w) = line_velocities(Reduced::new(x, y), &e, yd, &Gains::uniform(k));
            // Eq. 13 with Eq. 5: ė_x = y ω, ė_y = −v − x ω − ẏ*, ė_θ = ω.
            let (xd, yd_land) = Reduced::new(x, y).rates(v, w);
            let edot = [xd, yd_land - yd, w];
            let want = [-k * e.x_m, -k * e.y_m, -k * e.theta_rad];
            for i in 0..3 {
                prop_assert!((edot[i] - want[i]).abs() < 1e-9);
            }
        }

        /// The erratum of the module docs: a lateral offset with `e_y = 0` and
        /// `e_θ = −(k₁/k₃)·y·e_x` commands nothing, so it is never corrected once stopped.
        #[test]
        fn a_lateral_offset_is_an_equilibrium(x in -5.0f64..5.0, y in -5.0f64..5.0,
                                               ex in -1.0f64..1.0, k1 in 0.1f64..6.0,
                                               k2 in 0.1f64..6.0, k3 in 0.1f64..6.0) {
            let e = errs(ex, 0.0, -(k1 / k3) * y * ex);
            let (v, w) = line_velocities(Reduced::new(x, y), &e, 0.0, &Gains { k1, k2, k3 });
            prop_assert!(v.abs() < 1e-12 && w.abs() < 1e-12);
        }
    }

    #[test]
    fn nominal_motion_is_pure_feedforward() {
        // No error: v = −ẏ*, ω = 0 (the landmark moves back at ẏ* while the robot drives on).
        let (v, w) = line_velocities(
            Reduced::new(0.7, 2.0),
            &errs(0.0, 0.0, 0.0),
            -0.4,
            &Gains::uniform(5.0),
        );
        assert_eq!((v, w), (0.4, 0.0));
    }

    #[test]
    fn signs_steer_the_right_way() {
        // Robot heading too far counter-clockwise (e_θ > 0), landmark straight ahead: turn
        // clockwise (ω < 0).
        let (_, w) = line_velocities(
            Reduced::new(0.0, 2.0),
            &errs(0.0, 0.0, 0.1),
            0.0,
            &Gains::uniform(1.0),
        );
        assert!(w < 0.0);
        // Landmark further ahead than the reference (e_y > 0): drive forward.
        let (v, _) = line_velocities(
            Reduced::new(0.0, 2.0),
            &errs(0.0, 0.1, 0.0),
            0.0,
            &Gains::uniform(1.0),
        );
        assert!(v > 0.0);
    }
}
