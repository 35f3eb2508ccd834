//! The one boundary between the paper's frames and REP-103.
//!
//! Every user-facing input and output of lodestar (CLI, files, recordings) is REP-103: x forward,
//! y left, yaw counter-clockwise from x. The algorithm library works in the paper's frames. These
//! four functions are the only place where one becomes the other.
//!
//! - Start frame (REP-103 `S`) ↔ realistic space (paper `W`): `x_S = y_W`, `y_S = −x_W`,
//!   `yaw_S = θ_W − π/2` (the start pose `(0, 0, π/2)` of the paper is `(0, 0, 0)` in REP-103).
//! - Body frame (REP-103 `B`, x forward, y left) ↔ reduced space (paper, +y heading, +x right):
//!   `x_B = y`, `y_B = −x` — the same rotation, so points share [`point_to_rep103`].

use super::{Pose, Reduced, World};
use std::f64::consts::FRAC_PI_2;

/// A pose in REP-103 (start frame): x forward, y left (metres), yaw counter-clockwise (radians).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rep103Pose {
    /// Forward, metres.
    pub x_m: f64,
    /// Left, metres.
    pub y_m: f64,
    /// Counter-clockwise from +x, radians (not wrapped).
    pub yaw_rad: f64,
}

impl Rep103Pose {
    /// Creates a REP-103 pose.
    pub const fn new(x_m: f64, y_m: f64, yaw_rad: f64) -> Self {
        Self { x_m, y_m, yaw_rad }
    }
}

/// A point in REP-103 (start or body frame): x forward, y left, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rep103Point {
    /// Forward, metres.
    pub x_m: f64,
    /// Left, metres.
    pub y_m: f64,
}

impl Rep103Point {
    /// Creates a REP-103 point.
    pub const fn new(x_m: f64, y_m: f64) -> Self {
        Self { x_m, y_m }
    }
}

/// Paper pose (realistic space) → REP-103 pose (start frame).
pub fn pose_to_rep103(q: Pose) -> Rep103Pose {
    Rep103Pose {
        x_m: q.y_m,
        y_m: -q.x_m,
        yaw_rad: q.theta_rad - FRAC_PI_2,
    }
}

/// REP-103 pose (start frame) → paper pose (realistic space).
pub fn pose_from_rep103(p: Rep103Pose) -> Pose {
    Pose {
        x_m: -p.y_m,
        y_m: p.x_m,
        theta_rad: p.yaw_rad + FRAC_PI_2,
    }
}

/// Paper point (reduced space, or realistic space) → REP-103 point (body, or start frame).
pub fn point_to_rep103(x_right_m: f64, y_ahead_m: f64) -> Rep103Point {
    Rep103Point {
        x_m: y_ahead_m,
        y_m: -x_right_m,
    }
}

/// REP-103 point (body, or start frame) → paper point `(x, y)` (reduced, or realistic space).
pub fn point_from_rep103(p: Rep103Point) -> (f64, f64) {
    (-p.y_m, p.x_m)
}

impl Reduced {
    /// This reduced-space point in the REP-103 body frame.
    pub fn to_rep103(&self) -> Rep103Point {
        point_to_rep103(self.x_m, self.y_m)
    }

    /// A REP-103 body-frame point in the reduced space.
    pub fn from_rep103(p: Rep103Point) -> Self {
        let (x_m, y_m) = point_from_rep103(p);
        Self { x_m, y_m }
    }
}

impl World {
    /// This realistic-space point in the REP-103 start frame.
    pub fn to_rep103(&self) -> Rep103Point {
        point_to_rep103(self.x_m, self.y_m)
    }

    /// A REP-103 start-frame point in the realistic space.
    pub fn from_rep103(p: Rep103Point) -> Self {
        let (x_m, y_m) = point_from_rep103(p);
        Self { x_m, y_m }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::world_to_reduced;
    use proptest::prelude::*;

    #[test]
    fn start_is_rep103_origin() {
        let p = pose_to_rep103(Pose::START);
        assert_eq!((p.x_m, p.y_m, p.yaw_rad), (0.0, 0.0, 0.0));
    }

    #[test]
    fn forward_is_x_and_left_is_y() {
        // One metre ahead of the start in the paper (+y_W) is x = 1 in REP-103.
        let p = World::new(0.0, 1.0).to_rep103();
        assert_eq!((p.x_m, p.y_m), (1.0, 0.0));
        // The paper's +x_W is the start's right, i.e. REP-103 y = −1.
        let p = World::new(1.0, 0.0).to_rep103();
        assert_eq!((p.x_m, p.y_m), (0.0, -1.0));
        // A robot turned 90° counter-clockwise in the paper has yaw +90° in REP-103.
        let q = pose_to_rep103(Pose::new(0.0, 0.0, std::f64::consts::PI));
        assert!((q.yaw_rad - FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn a_landmark_to_the_left_reads_left_in_both_frames() {
        // Landmark at REP-103 (0, 2): left of the start. Seen from the start in the reduced
        // space it must be at x < 0 (the robot's left), and back in REP-103 at y = +2.
        let l = World::from_rep103(Rep103Point::new(0.0, 2.0));
        let r = world_to_reduced(&Pose::START, l);
        assert!(r.x_m < 0.0);
        let b = r.to_rep103();
        assert!((b.x_m).abs() < 1e-15 && (b.y_m - 2.0).abs() < 1e-15);
    }

    proptest! {
        #[test]
        fn pose_round_trip(x in -1e3f64..1e3, y in -1e3f64..1e3, t in -10.0f64..10.0) {
            let q = Pose::new(x, y, t);
            let back = pose_from_rep103(pose_to_rep103(q));
            prop_assert_eq!(back.x_m, x);
            prop_assert_eq!(back.y_m, y);
            prop_assert!((back.theta_rad - t).abs() < 1e-12);
            let r = Rep103Pose::new(x, y, t);
            let back = pose_to_rep103(pose_from_rep103(r));
            prop_assert_eq!(back.x_m, x);
            prop_assert_eq!(back.y_m, y);
            prop_assert!((back.yaw_rad - t).abs() < 1e-12);
        }

        #[test]
        fn point_round_trip(x in -1e3f64..1e3, y in -1e3f64..1e3) {
            let r = Reduced::new(x, y);
            prop_assert_eq!(Reduced::from_rep103(r.to_rep103()), r);
            let p = Rep103Point::new(x, y);
            prop_assert_eq!(Reduced::from_rep103(p).to_rep103(), p);
        }

        #[test]
        fn body_reading_agrees_with_start_frame_geometry(x in -5.0f64..5.0, y in -5.0f64..5.0,
                                                         yaw in -4.0f64..4.0,
                                                         lx in -5.0f64..5.0, ly in -5.0f64..5.0) {
            // The landmark in the REP-103 body frame computed by the usual 2D rigid transform
            // must equal the paper's reading converted to REP-103.
            let (s, c) = yaw.sin_cos();
            let (dx, dy) = (lx - x, ly - y);
            let expect = Rep103Point::new(c * dx + s * dy, -s * dx + c * dy);
            let q = pose_from_rep103(Rep103Pose::new(x, y, yaw));
            let l = World::from_rep103(Rep103Point::new(lx, ly));
            let got = world_to_reduced(&q, l).to_rep103();
            prop_assert!((got.x_m - expect.x_m).abs() < 1e-12);
            prop_assert!((got.y_m - expect.y_m).abs() < 1e-12);
        }
    }
}
