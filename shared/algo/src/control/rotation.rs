//! The rotation-in-place controller (paper Eq. 33–40, with PAPER_NOTES' signs).
//!
//! For a counter-clockwise rotation by `Δθ` (the paper's `α = −Δθ`) the landmark's bearing,
//! clockwise-positive, follows `ϕ*(t) = ϕ₀ + Δθ·s(t)`; with `v = 0`, `ϕ̇ = ω` (Eq. 37), so
//! `ω = −k₃·e_ϕ + ϕ̇*` gives `ė_ϕ = −k₃ e_ϕ` (Theorem 5). `e_ϕ = wrap(ϕ − ϕ*)` always.

use crate::geometry::wrap_angle;

/// Eq. 40: `(v, ω) = (0, −k₃·wrap(e_ϕ) + ϕ̇*)`, with `e_ϕ` in radians and `ϕ̇*` in rad/s.
pub fn rotation_velocities(e_phi_rad: f64, phi_ref_rate_rad_s: f64, k3: f64) -> (f64, f64) {
    (0.0, -k3 * wrap_angle(e_phi_rad) + phi_ref_rate_rad_s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn error_is_wrapped_before_the_gain() {
        // ϕ just past −π while ϕ* is just below π: the error is small, not ≈ 2π.
        let e = (-PI + 0.01) - (PI - 0.01);
        let (_, w) = rotation_velocities(e, 0.0, 1.0);
        assert!((w + 0.02).abs() < 1e-12, "w = {w}");
    }

    #[test]
    fn no_error_is_pure_feedforward_and_v_is_zero() {
        assert_eq!(rotation_velocities(0.0, 0.3, 5.0), (0.0, 0.3));
        let (v, w) = rotation_velocities(0.1, 0.0, 2.0);
        assert_eq!(v, 0.0);
        assert!((w + 0.2).abs() < 1e-15);
    }
}
