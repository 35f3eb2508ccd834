//! Wheel-speed saturation that keeps the curvature.
//!
//! The wheel ground speeds of `(v, ω)` are `v_l = v − bω`, `v_r = v + bω`. When
//! `max(|v_l|, |v_r|) > v_max`, `v` and `ω` are scaled by the same factor
//! `v_max / max(|v_l|, |v_r|)`: the path's curvature `ω / v` (and so the direction of motion) is
//! kept, only the speed along it is reduced.

use super::Limits;
use crate::geometry::wheels_from_body;

/// A saturated command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Saturated {
    /// Linear velocity, m/s.
    pub v_m_s: f64,
    /// Angular velocity, rad/s, counter-clockwise.
    pub omega_rad_s: f64,
    /// Left wheel ground speed, m/s.
    pub wheel_left_m_s: f64,
    /// Right wheel ground speed, m/s.
    pub wheel_right_m_s: f64,
    /// The factor applied to `v` and `ω` (1 when within the bound; 0 for non-finite input).
    pub scale: f64,
}

/// Scales `(v, ω)` so that both wheels stay within `±v_max`, keeping the curvature. Non-finite
/// input, or limits that are not finite (`v_max ≥ 0`, `b > 0`), give a zero command with
/// `scale = 0`.
pub fn saturate(v_m_s: f64, omega_rad_s: f64, limits: &Limits) -> Saturated {
    let b = limits.half_axle_m;
    let vmax = limits.wheel_speed_max_m_s;
    let limits_ok = b.is_finite() && b > 0.0 && vmax.is_finite() && vmax >= 0.0;
    if !(v_m_s.is_finite() && omega_rad_s.is_finite() && limits_ok) {
        return Saturated::default();
    }
    let (l, r) = wheels_from_body(v_m_s, omega_rad_s, b);
    let m = l.abs().max(r.abs());
    if m <= vmax {
        return Saturated {
            v_m_s,
            omega_rad_s,
            wheel_left_m_s: l,
            wheel_right_m_s: r,
            scale: 1.0,
        };
    }
    let k = vmax / m;
    let (v, w) = (v_m_s * k, omega_rad_s * k);
    let (l, r) = wheels_from_body(v, w, b);
    // Rounding can leave a wheel a few ulps above the bound: clamp the wheels themselves (the
    // change is at rounding level and keeps the ratio).
    Saturated {
        v_m_s: v,
        omega_rad_s: w,
        wheel_left_m_s: l.clamp(-vmax, vmax),
        wheel_right_m_s: r.clamp(-vmax, vmax),
        scale: k,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn within_bound_is_unchanged_and_nan_is_zero() {
        let l = Limits::new(0.2, 0.5);
        let s = saturate(0.3, 0.5, &l);
        assert_eq!((s.v_m_s, s.omega_rad_s, s.scale), (0.3, 0.5, 1.0));
        let s = saturate(f64::NAN, 0.5, &l);
        assert_eq!(s, Saturated::default());
        let s = saturate(0.1, f64::INFINITY, &l);
        assert_eq!((s.v_m_s, s.omega_rad_s), (0.0, 0.0));
        for bad in [
            Limits::new(0.2, f64::NAN),
            Limits::new(f64::NAN, 0.5),
            Limits::new(0.0, 0.5),
        ] {
            assert_eq!(saturate(0.3, 0.5, &bad), Saturated::default());
        }
    }

    #[test]
    fn pure_rotation_saturates_at_omega_max() {
        let l = Limits::new(0.2, 0.5);
        let s = saturate(0.0, 10.0, &l);
        assert!((s.omega_rad_s - l.omega_max_rad_s()).abs() < 1e-12);
        assert_eq!(s.v_m_s, 0.0);
        assert!((s.wheel_right_m_s - 0.5).abs() < 1e-12);
        assert!((s.wheel_left_m_s + 0.5).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn never_exceeds_the_wheel_bound_and_keeps_the_curvature(
            v in -20.0f64..20.0, w in -50.0f64..50.0, b in 0.05f64..0.5, vmax in 0.1f64..2.0) {
            let l = Limits::new(b, vmax);
            let s = saturate(v, w, &l);
            prop_assert!(s.wheel_left_m_s.abs() <= vmax && s.wheel_right_m_s.abs() <= vmax);
            // Same direction of motion: (v, ω) is a non-negative multiple of the input.
            prop_assert!(s.scale > 0.0 && s.scale <= 1.0);
            prop_assert!((s.v_m_s - s.scale * v).abs() <= 1e-12 * v.abs().max(1.0));
            prop_assert!((s.omega_rad_s - s.scale * w).abs() <= 1e-12 * w.abs().max(1.0));
            // Curvature ω·v_in = ω_in·v (cross product zero), independent of the scale.
            prop_assert!((s.omega_rad_s * v - w * s.v_m_s).abs() <= 1e-9 * (v.abs() + w.abs()));
            // The bound is reached whenever the input exceeded it.
            let (lw, rw) = wheels_from_body(v, w, b);
            if lw.abs().max(rw.abs()) > vmax {
                let m = s.wheel_left_m_s.abs().max(s.wheel_right_m_s.abs());
                prop_assert!((m - vmax).abs() < 1e-12);
            }
            // The wheel speeds are those of the returned body velocities.
            let (l2, r2) = wheels_from_body(s.v_m_s, s.omega_rad_s, b);
            prop_assert!((l2 - s.wheel_left_m_s).abs() < 1e-12 && (r2 - s.wheel_right_m_s).abs() < 1e-12);
        }
    }
}
