//! The forward-Euler plant: our reading of the paper's simulator.
//!
//! lodestar's simulator integrates each step of constant inputs exactly (an arc), so the
//! geometric estimator fed one reading per step is exact (Theorem 2). The paper's Section 8
//! reports small but non-zero errors at the simulation rate (3.85e-7 rad² in 8.1, 0.032° on the
//! straight line of 8.3) and degrees on the half circle (2.897°): what a forward-Euler step —
//! translate along the old heading, then turn — gives, since such a step is not an arc, the less
//! so the faster the robot turns. The experiments re-run their draws (the simulator as the noise
//! source, through `Simulator::applied`) through this integrator and label the rows "Euler plant
//! (hypothesis)"; it never replaces the simulator.

use lodestar_algo::geometry::Pose;

/// One forward-Euler step of `dt` seconds: `x += v cos θ·dt`, `y += v sin θ·dt`, then
/// `θ += ω·dt` (paper world frame).
pub fn euler_step(q: &Pose, v_m_s: f64, omega_rad_s: f64, dt_s: f64) -> Pose {
    let (s, c) = q.theta_rad.sin_cos();
    Pose::new(
        q.x_m + v_m_s * c * dt_s,
        q.y_m + v_m_s * s * dt_s,
        q.theta_rad + omega_rad_s * dt_s,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use lodestar_algo::geometry::integrate;

    #[test]
    fn euler_matches_the_exact_arc_only_without_turning() {
        let q = Pose::START;
        let line_e = euler_step(&q, 1.0, 0.0, 0.05);
        let line_x = integrate(&q, 1.0, 0.0, 0.05);
        assert!((line_e.x_m - line_x.x_m).abs() < 1e-15 && (line_e.y_m - line_x.y_m).abs() < 1e-15);
        let arc_e = euler_step(&q, 1.0, 1.0, 0.05);
        let arc_x = integrate(&q, 1.0, 1.0, 0.05);
        assert_eq!(arc_e.theta_rad, arc_x.theta_rad);
        // The position differs at second order: v·ω·dt²/2 sideways.
        let d = (arc_e.x_m - arc_x.x_m).hypot(arc_e.y_m - arc_x.y_m);
        assert!((d - 0.5 * 0.05 * 0.05).abs() < 1e-5, "{d}");
    }
}
