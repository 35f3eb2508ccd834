//! [`Pose2`]: a planar pose on the wire.

use iceoryx2::prelude::ZeroCopySend;

/// A planar pose in the REP-103 start frame: origin at the robot's position when the mission
/// started, x forward (the start heading), y left, yaw counter-clockwise, 0 = the start heading.
///
/// Convert to the paper's realistic space with [`Pose2::to_paper`](crate::convert) only.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.Pose2.v1")]
pub struct Pose2 {
    /// Forward of the start, metres.
    pub x_m: f64,
    /// Left of the start, metres.
    pub y_m: f64,
    /// Counter-clockwise from the start heading, radians.
    pub yaw_rad: f64,
}

const _: () = assert!(size_of::<Pose2>() == 24);
const _: () = assert!(align_of::<Pose2>() == 8);

impl Pose2 {
    /// The start pose (all zero).
    pub const ZEROED: Pose2 = Pose2 {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad: 0.0,
    };

    /// A pose from its REP-103 components.
    pub const fn new(x_m: f64, y_m: f64, yaw_rad: f64) -> Self {
        Self { x_m, y_m, yaw_rad }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.yaw_rad.is_finite()
    }
}
