//! [`Odometry`] from the base and the simulator's [`GroundTruth`].

use crate::header::Header;
use crate::pose::Pose2;
use crate::sample::impl_sample;
use iceoryx2::prelude::ZeroCopySend;

/// Wheel odometry of the base: dead-reckoned pose and measured velocities.
///
/// - Service `lodestar/motor/odometry` ([`topics::ODOMETRY`](crate::topics::ODOMETRY)).
/// - Publisher: role `motor` (the ARCOS motor bridge: one per SIP, 10 Hz on the P3-DX; the
///   simulator's base in simulation: one per simulation step).
/// - Frame: `pose` in the REP-103 start frame (0 at the mission start); velocities in the
///   REP-103 body frame (v forward, ω counter-clockwise); wheel speeds forward positive.
/// - Header: a source sample (`source_stamp_ns` = when the base's report was read).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.Odometry.v1")]
pub struct Odometry {
    /// Common header.
    pub header: Header,
    /// Dead-reckoned pose, REP-103 start frame.
    pub pose: Pose2,
    /// Measured forward velocity, metres per second.
    pub v_m_s: f64,
    /// Measured angular velocity, counter-clockwise, radians per second.
    pub omega_rad_s: f64,
    /// Measured left wheel speed, metres per second.
    pub v_left_m_s: f64,
    /// Measured right wheel speed, metres per second.
    pub v_right_m_s: f64,
}

const _: () = assert!(size_of::<Odometry>() == 208);
const _: () = assert!(align_of::<Odometry>() == 8);

impl_sample!(
    Odometry,
    "lodestar.Odometry.v1",
    Odometry {
        header: Header::ZEROED,
        pose: Pose2::ZEROED,
        v_m_s: 0.0,
        omega_rad_s: 0.0,
        v_left_m_s: 0.0,
        v_right_m_s: 0.0,
    }
);

/// The simulator's true state (never available on the robot; for evaluation only).
///
/// - Service `lodestar/sim/ground_truth` ([`topics::GROUND_TRUTH`](crate::topics::GROUND_TRUTH)).
/// - Publisher: role `sim` (the simulator), one per simulation step.
/// - Frame: `pose` and the landmark in the REP-103 start frame; velocities (the ones actually
///   applied, disturbances included) in the REP-103 body frame.
/// - Header: a source sample; stamps are simulated nanoseconds in a lockstep run.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.GroundTruth.v1")]
pub struct GroundTruth {
    /// Common header.
    pub header: Header,
    /// Simulated time since the simulation started, nanoseconds.
    pub sim_time_ns: u64,
    /// True pose, REP-103 start frame.
    pub pose: Pose2,
    /// Applied forward velocity, metres per second.
    pub v_m_s: f64,
    /// Applied angular velocity, counter-clockwise, radians per second.
    pub omega_rad_s: f64,
    /// True landmark centre, forward of the start, metres.
    pub landmark_x_m: f64,
    /// True landmark centre, left of the start, metres.
    pub landmark_y_m: f64,
}

const _: () = assert!(size_of::<GroundTruth>() == 216);
const _: () = assert!(align_of::<GroundTruth>() == 8);

impl_sample!(
    GroundTruth,
    "lodestar.GroundTruth.v1",
    GroundTruth {
        header: Header::ZEROED,
        sim_time_ns: 0,
        pose: Pose2::ZEROED,
        v_m_s: 0.0,
        omega_rad_s: 0.0,
        landmark_x_m: 0.0,
        landmark_y_m: 0.0,
    }
);

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::offset_of;

    #[test]
    fn layout_is_stable() {
        assert_eq!(offset_of!(Odometry, pose), 152);
        assert_eq!(offset_of!(Odometry, v_m_s), 176);
        assert_eq!(offset_of!(Odometry, v_right_m_s), 200);
        assert_eq!(offset_of!(GroundTruth, sim_time_ns), 152);
        assert_eq!(offset_of!(GroundTruth, pose), 160);
        assert_eq!(offset_of!(GroundTruth, landmark_y_m), 208);
        assert_eq!(offset_of!(Pose2, x_m), 0);
        assert_eq!(offset_of!(Pose2, y_m), 8);
        assert_eq!(offset_of!(Pose2, yaw_rad), 16);
    }
}
