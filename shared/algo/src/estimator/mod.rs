//! θ estimation: the paper's geometric method (Section 6.1) and odometry (issue 3 §1).
//!
//! The robot's heading θ (paper world frame: counter-clockwise from +x_W, start `π/2`) cannot be
//! read from one landmark reading; it is integrated over consecutive readings.
//!
//! - [`GeometricEstimator`]: the paper's construction in closed form (PAPER_NOTES.md),
//!   `Δθ_i = 2·atan((x_i − x_{i−1}) / (y_i + y_{i−1}))`. Exact when the robot moves on one arc
//!   (constant v, ω) between readings: the paper's Theorem 2.
//! - [`OdometryHeading`]: θ from the odometry's heading, relative to where it started.
//! - [`FusedEstimator`]: the geometric increments fused with the odometry by a small Kalman
//!   filter (issue 8 §2); exact on noiseless arcs, robust abeam. Not the default.
//! - [`WindowEstimator`]: a sliding window of the last readings and the odometry (heading and,
//!   with [`Estimator::update_pose`], distance) fitted jointly by Gauss–Newton, a fixed-lag
//!   smoother of the poses about the landmark (issue 8 §2); exact on noiseless arcs, never
//!   0/0 abeam. Not the default.
//! - [`Estimator`]: one of the four, selected by a [`HeadingSource`] (configuration:
//!   `geometric`, the default, `odometry`, `fused` or `window`).
//!
//! Every update returns a [`HeadingEstimate`]: the heading and a [`Quality`] flag. The heading is
//! never NaN: a step that carries no information holds the previous heading and says so.

mod fused;
mod geometric;
mod odometry;
mod window;

/// Test support shared by the estimators' tests.
#[cfg(test)]
pub(crate) mod test_support {
    use rand::Rng;
    use rand_chacha::ChaCha8Rng;

    /// A random arc `(v, ω)` of the kind Theorem 2 covers: mostly general arcs, 1 in 5 straight,
    /// 1 in 10 a rotation in place, 1 in 10 a stop.
    pub(crate) fn random_arc(rng: &mut ChaCha8Rng) -> (f64, f64) {
        let v = rng.random_range(-1.0..1.0);
        let w = match rng.random_range(0..5) {
            0 => 0.0, // straight line
            _ => rng.random_range(-3.0..3.0),
        };
        match rng.random_range(0..10) {
            0 => (0.0, w),   // rotation in place
            1 => (0.0, 0.0), // stop
            _ => (v, w),
        }
    }
}

pub use fused::{FusedConfig, FusedEstimator, InvalidFusedConfig, UNKNOWN_ODOMETRY_VAR_RAD2};
pub use geometric::{GeometricConfig, GeometricEstimator, delta_theta};
pub use odometry::OdometryHeading;
pub use window::{InvalidWindowConfig, MAX_INPUT_M, MAX_WINDOW, WindowConfig, WindowEstimator};

use crate::geometry::{Pose, Reduced};
use serde::{Deserialize, Serialize};

/// How much an estimate can be trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Quality {
    /// The step was well conditioned (or the estimator was initialised): θ is updated.
    Good = 0,
    /// The step was ill-conditioned (the landmark abeam of the arc centre, `y_i + y_{i−1} ≈ 0`,
    /// including the 0/0 case): θ is held at its previous value and the previous reading is kept
    /// as the reference, so the next good step spans the skipped interval.
    IllConditioned = 1,
    /// The input was not finite (NaN or ±∞): it is ignored and θ is held.
    InvalidInput = 2,
}

impl Quality {
    /// The flag as a lower-case word: `good`, `ill_conditioned`, `invalid_input`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Quality::Good => "good",
            Quality::IllConditioned => "ill_conditioned",
            Quality::InvalidInput => "invalid_input",
        }
    }
}

impl std::fmt::Display for Quality {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A `u8` that is not a [`Quality`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{0} is not a heading quality (0 = good, 1 = ill_conditioned, 2 = invalid_input)")]
pub struct InvalidQuality(pub u8);

impl TryFrom<u8> for Quality {
    type Error = InvalidQuality;

    fn try_from(v: u8) -> Result<Self, Self::Error> {
        match v {
            0 => Ok(Quality::Good),
            1 => Ok(Quality::IllConditioned),
            2 => Ok(Quality::InvalidInput),
            other => Err(InvalidQuality(other)),
        }
    }
}

/// A heading estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingEstimate {
    /// θ, radians, counter-clockwise from +x_W (paper world frame), unwrapped; never NaN.
    pub theta_rad: f64,
    /// How the estimate came about.
    pub quality: Quality,
}

/// Where the heading comes from (the paper's experiments compare both).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HeadingSource {
    /// The geometric method of Section 6.1 on landmark readings.
    #[default]
    Geometric,
    /// The odometry's heading.
    Odometry,
    /// The geometric increments fused with the odometry ([`FusedEstimator`], parameters in
    /// [`FusedConfig`]; issue 8 §2). Not the default.
    Fused,
    /// A sliding window of readings and the odometry fitted jointly ([`WindowEstimator`],
    /// parameters in [`WindowConfig`]; issue 8 §2). Not the default.
    Window,
}

/// A heading estimator selected by configuration.
// One per mission or process, never moved in the loop: the fused filter's state stays inline
// (no allocation) rather than boxed.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Estimator {
    /// The geometric method.
    Geometric(GeometricEstimator),
    /// Odometry.
    Odometry(OdometryHeading),
    /// The fusion of both.
    Fused(FusedEstimator),
    /// The sliding-window fit.
    Window(WindowEstimator),
}

impl Estimator {
    /// An estimator of the given source starting at `theta0_rad` (the paper: `π/2`).
    pub fn new(source: HeadingSource, theta0_rad: f64) -> Self {
        match source {
            HeadingSource::Geometric => Estimator::Geometric(GeometricEstimator::new(theta0_rad)),
            HeadingSource::Odometry => Estimator::Odometry(OdometryHeading::new(theta0_rad)),
            HeadingSource::Fused => Estimator::Fused(FusedEstimator::new(theta0_rad)),
            HeadingSource::Window => Estimator::Window(WindowEstimator::new(theta0_rad)),
        }
    }

    /// The source.
    pub fn source(&self) -> HeadingSource {
        match self {
            Estimator::Geometric(_) => HeadingSource::Geometric,
            Estimator::Odometry(_) => HeadingSource::Odometry,
            Estimator::Fused(_) => HeadingSource::Fused,
            Estimator::Window(_) => HeadingSource::Window,
        }
    }

    /// Feeds one observation: the landmark reading (used by the geometric source) and the
    /// odometry's heading in radians (used by the odometry source); the other is ignored. The
    /// fused and window sources use both.
    pub fn update(&mut self, reading: Reduced, odom_theta_rad: f64) -> HeadingEstimate {
        match self {
            Estimator::Geometric(g) => g.update(reading),
            Estimator::Odometry(o) => o.update(odom_theta_rad),
            Estimator::Fused(f) => f.update(reading, odom_theta_rad),
            Estimator::Window(w) => w.update(reading, odom_theta_rad),
        }
    }

    /// [`Self::update`] with the odometry's whole pose: the window source also uses its
    /// distance ([`WindowEstimator::update_pose`]); the others only its heading.
    pub fn update_pose(&mut self, reading: Reduced, odom: Pose) -> HeadingEstimate {
        match self {
            Estimator::Window(w) => w.update_pose(reading, odom),
            other => other.update(reading, odom.theta_rad),
        }
    }

    /// The current heading, radians (paper world frame).
    pub fn theta_rad(&self) -> f64 {
        match self {
            Estimator::Geometric(g) => g.theta_rad(),
            Estimator::Odometry(o) => o.theta_rad(),
            Estimator::Fused(f) => f.theta_rad(),
            Estimator::Window(w) => w.theta_rad(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn quality_words_and_codes() {
        for q in [
            Quality::Good,
            Quality::IllConditioned,
            Quality::InvalidInput,
        ] {
            assert_eq!(Quality::try_from(q as u8), Ok(q));
            let json = serde_json::to_string(&q).unwrap();
            assert_eq!(json, format!("\"{}\"", q.as_str()));
        }
        assert_eq!(Quality::IllConditioned.to_string(), "ill_conditioned");
        assert_eq!(Quality::try_from(3), Err(InvalidQuality(3)));
    }

    #[test]
    fn source_serde_is_lowercase() {
        let s: HeadingSource = serde_json::from_str("\"odometry\"").unwrap();
        assert_eq!(s, HeadingSource::Odometry);
        assert_eq!(
            serde_json::to_string(&HeadingSource::Geometric).unwrap(),
            "\"geometric\""
        );
        assert!(serde_json::from_str::<HeadingSource>("\"Geometric\"").is_err());
        let f: HeadingSource = serde_json::from_str("\"fused\"").unwrap();
        assert_eq!(f, HeadingSource::Fused);
        assert_eq!(serde_json::to_string(&f).unwrap(), "\"fused\"");
        let w: HeadingSource = serde_json::from_str("\"window\"").unwrap();
        assert_eq!(w, HeadingSource::Window);
        assert_eq!(serde_json::to_string(&w).unwrap(), "\"window\"");
        assert_eq!(
            Estimator::new(HeadingSource::Window, FRAC_PI_2).source(),
            HeadingSource::Window
        );
        assert_eq!(HeadingSource::default(), HeadingSource::Geometric);
        assert_eq!(
            Estimator::new(HeadingSource::Fused, FRAC_PI_2).source(),
            HeadingSource::Fused
        );
    }

    #[test]
    fn estimator_selects_its_source() {
        // A rotation in place by 0.1 rad: the landmark turns clockwise in the robot frame and the
        // odometry says +0.1 rad. Each source uses only its own input.
        let a = Reduced::new(0.0, 2.0);
        let b = Reduced::new(2.0 * 0.1f64.sin(), 2.0 * 0.1f64.cos());
        let mut g = Estimator::new(HeadingSource::Geometric, FRAC_PI_2);
        assert_eq!(g.source(), HeadingSource::Geometric);
        g.update(a, 123.0);
        let e = g.update(b, -50.0);
        assert!((e.theta_rad - (FRAC_PI_2 + 0.1)).abs() < 1e-15);
        let mut o = Estimator::new(HeadingSource::Odometry, FRAC_PI_2);
        assert_eq!(o.source(), HeadingSource::Odometry);
        o.update(a, 1.0);
        let e = o.update(Reduced::new(f64::NAN, 0.0), 1.25);
        assert_eq!(e.quality, Quality::Good);
        assert!((e.theta_rad - (FRAC_PI_2 + 0.25)).abs() < 1e-15);
        assert_eq!(o.theta_rad(), e.theta_rad);
        // update_pose: the odometry's heading for the others, its whole pose for the window.
        let mut o = Estimator::new(HeadingSource::Odometry, FRAC_PI_2);
        o.update_pose(a, Pose::new(7.0, 7.0, 1.0));
        let e = o.update_pose(a, Pose::new(-7.0, 3.0, 1.5));
        assert!((e.theta_rad - (FRAC_PI_2 + 0.5)).abs() < 1e-15);
        let mut w = Estimator::new(HeadingSource::Window, FRAC_PI_2);
        w.update_pose(a, Pose::new(0.0, 0.0, 0.0));
        let e = w.update_pose(b, Pose::new(0.0, 0.0, 0.1));
        assert!((e.theta_rad - (FRAC_PI_2 + 0.1)).abs() < 1e-12, "{e:?}");
        assert_eq!(w.theta_rad(), e.theta_rad);
    }
}
