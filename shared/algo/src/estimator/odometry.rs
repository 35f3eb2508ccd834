//! θ from the odometry's heading (the alternative source of the paper's experiments).

use super::{HeadingEstimate, Quality};
use crate::geometry::wrap_angle;
use std::f64::consts::FRAC_PI_2;

/// θ from odometry, relative to where the odometry was at the first update:
/// `θ = θ_0 + (odom_θ − odom_θ_first)`.
///
/// The difference is accumulated as a sum of wrapped increments, `Σ wrap(odom_i − odom_{i−1})`,
/// so the odometry's heading may be wrapped (as a base reports it) or continuous, provided it
/// changes by less than π between two updates. The result is continuous (unwrapped). A non-finite
/// heading is ignored and flagged [`Quality::InvalidInput`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryHeading {
    theta0_rad: f64,
    theta_rad: f64,
    last_odom_rad: Option<f64>,
}

impl OdometryHeading {
    /// Starts at `theta0_rad` (the paper: `π/2`; a non-finite value is replaced by `π/2`).
    pub fn new(theta0_rad: f64) -> Self {
        let theta0_rad = if theta0_rad.is_finite() {
            theta0_rad
        } else {
            FRAC_PI_2
        };
        Self {
            theta0_rad,
            theta_rad: theta0_rad,
            last_odom_rad: None,
        }
    }

    /// The current heading, radians (unwrapped).
    pub fn theta_rad(&self) -> f64 {
        self.theta_rad
    }

    /// Forgets the odometry's reference and returns to `theta0_rad`.
    pub fn reset(&mut self) {
        self.theta_rad = self.theta0_rad;
        self.last_odom_rad = None;
    }

    /// Feeds the odometry's heading, radians (any frame whose yaw is counter-clockwise: only
    /// differences are used). The first finite value returns θ_0.
    pub fn update(&mut self, odom_theta_rad: f64) -> HeadingEstimate {
        if !odom_theta_rad.is_finite() {
            return HeadingEstimate {
                theta_rad: self.theta_rad,
                quality: Quality::InvalidInput,
            };
        }
        if let Some(last) = self.last_odom_rad {
            self.theta_rad += wrap_angle(odom_theta_rad - last);
        }
        self.last_odom_rad = Some(odom_theta_rad);
        HeadingEstimate {
            theta_rad: self.theta_rad,
            quality: Quality::Good,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn relative_to_the_first_value() {
        let mut o = OdometryHeading::new(FRAC_PI_2);
        assert_eq!(o.update(2.0).theta_rad, FRAC_PI_2);
        assert!((o.update(2.5).theta_rad - (FRAC_PI_2 + 0.5)).abs() < 1e-15);
        assert!((o.update(1.0).theta_rad - (FRAC_PI_2 - 1.0)).abs() < 1e-15);
    }

    #[test]
    fn wrapped_and_continuous_odometry_agree() {
        // Three full turns CCW in steps of 0.3 rad.
        let mut wrapped = OdometryHeading::new(0.0);
        let mut continuous = OdometryHeading::new(0.0);
        for k in 0..64 {
            let a = 0.3 * k as f64;
            wrapped.update(wrap_angle(a));
            continuous.update(a);
        }
        let truth = 0.3 * 63.0;
        assert!(truth > 2.0 * PI * 3.0);
        assert!((wrapped.theta_rad() - truth).abs() < 1e-12);
        assert!((continuous.theta_rad() - truth).abs() < 1e-12);
    }

    #[test]
    fn non_finite_is_ignored() {
        let mut o = OdometryHeading::new(1.0);
        assert_eq!(o.update(f64::NAN).quality, Quality::InvalidInput);
        o.update(0.5);
        let s = o.update(f64::INFINITY);
        assert_eq!((s.theta_rad, s.quality), (1.0, Quality::InvalidInput));
        assert!((o.update(0.75).theta_rad - 1.25).abs() < 1e-15);
        o.reset();
        assert_eq!(o.update(3.0).theta_rad, 1.0);
        assert_eq!(OdometryHeading::new(f64::NAN).theta_rad(), FRAC_PI_2);
    }
}
