//! [`MissionStatus`] from the supervisor and the operator's [`MissionCommand`].

use crate::enums::{AbortReason, MissionCommandKind, MissionState, UnknownVariant};
use crate::header::Header;
use crate::plan::MAX_PRIMITIVES;
use crate::pose::Pose2;
use crate::sample::impl_sample;
use iceoryx2::prelude::ZeroCopySend;

/// The state of the mission.
///
/// - Service `lodestar/mission/status` ([`topics::MISSION_STATUS`](crate::topics::MISSION_STATUS)).
/// - Publisher: role `mission` (the supervisor), on every state or primitive change and at
///   1 Hz; kept in the service history for late subscribers.
/// - Frame: `goal` in the REP-103 start frame; final errors as in
///   [`VelocityCommand`](crate::VelocityCommand) (landmark in the body frame, heading in the start
///   frame), valid once the state is done or aborted.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.MissionStatus.v1")]
pub struct MissionStatus {
    /// Common header.
    pub header: Header,
    /// The plan being executed (0 = none yet).
    pub plan_id: u32,
    /// [`MissionState`] as a `u8`.
    pub state: u8,
    /// [`AbortReason`] as a `u8` (`None` unless aborted).
    pub abort_reason: u8,
    /// Index of the active primitive (meaningful while executing).
    pub primitive_index: u8,
    /// Number of primitives of the plan (at most [`MAX_PRIMITIVES`]).
    pub primitive_count: u8,
    /// The goal, REP-103 start frame.
    pub goal: Pose2,
    /// Planned (time-optimal) time, seconds.
    pub optimal_time_s: f64,
    /// Time spent executing so far (total once done), seconds.
    pub executed_time_s: f64,
    /// Final landmark error, forward, metres (body frame).
    pub final_err_x_m: f64,
    /// Final landmark error, left, metres (body frame).
    pub final_err_y_m: f64,
    /// Final heading error θ̂ − θ*, radians.
    pub final_err_yaw_rad: f64,
    /// Final landmark bearing error, radians.
    pub final_err_bearing_rad: f64,
}

const _: () = assert!(size_of::<MissionStatus>() == 232);
const _: () = assert!(align_of::<MissionStatus>() == 8);
const _: () = assert!(MAX_PRIMITIVES <= u8::MAX as usize);

impl_sample!(
    MissionStatus,
    "lodestar.MissionStatus.v1",
    MissionStatus {
        header: Header::ZEROED,
        plan_id: 0,
        state: 0,
        abort_reason: 0,
        primitive_index: 0,
        primitive_count: 0,
        goal: Pose2::ZEROED,
        optimal_time_s: 0.0,
        executed_time_s: 0.0,
        final_err_x_m: 0.0,
        final_err_y_m: 0.0,
        final_err_yaw_rad: 0.0,
        final_err_bearing_rad: 0.0,
    }
);

impl MissionStatus {
    /// The mission state.
    pub fn state(&self) -> Result<MissionState, UnknownVariant> {
        MissionState::try_from(self.state)
    }

    /// Why it was aborted (`None` unless aborted).
    pub fn abort_reason(&self) -> Result<AbortReason, UnknownVariant> {
        AbortReason::try_from(self.abort_reason)
    }
}

/// A command to the supervisor: go to a goal, or abort.
///
/// - Service `lodestar/operator/command` ([`topics::MISSION_COMMAND`](crate::topics::MISSION_COMMAND)).
/// - Publisher: role `operator` (the `lodestar` CLI or a test), on demand. Not kept in history:
///   a restarted supervisor must not replay an old "go".
/// - Frame: `goal` in the REP-103 start frame (x forward, y left, yaw counter-clockwise from the
///   start heading), the frame of `lodestar plan --goal`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.MissionCommand.v1")]
pub struct MissionCommand {
    /// Common header.
    pub header: Header,
    /// Identifies the command (echoed by the supervisor as the plan id of a go).
    pub command_id: u32,
    /// [`MissionCommandKind`] as a `u8`.
    pub kind: u8,
    /// Zero.
    pub reserved: [u8; 3],
    /// The goal (for [`MissionCommandKind::Go`]), REP-103 start frame.
    pub goal: Pose2,
}

const _: () = assert!(size_of::<MissionCommand>() == 184);
const _: () = assert!(align_of::<MissionCommand>() == 8);

impl_sample!(
    MissionCommand,
    "lodestar.MissionCommand.v1",
    MissionCommand {
        header: Header::ZEROED,
        command_id: 0,
        kind: 0,
        reserved: [0; 3],
        goal: Pose2::ZEROED,
    }
);

impl MissionCommand {
    /// What is asked.
    pub fn kind(&self) -> Result<MissionCommandKind, UnknownVariant> {
        MissionCommandKind::try_from(self.kind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::offset_of;

    #[test]
    fn layout_is_stable() {
        assert_eq!(offset_of!(MissionStatus, plan_id), 152);
        assert_eq!(offset_of!(MissionStatus, state), 156);
        assert_eq!(offset_of!(MissionStatus, abort_reason), 157);
        assert_eq!(offset_of!(MissionStatus, goal), 160);
        assert_eq!(offset_of!(MissionStatus, executed_time_s), 192);
        assert_eq!(offset_of!(MissionStatus, final_err_bearing_rad), 224);
        assert_eq!(offset_of!(MissionCommand, command_id), 152);
        assert_eq!(offset_of!(MissionCommand, kind), 156);
        assert_eq!(offset_of!(MissionCommand, goal), 160);
    }
}
