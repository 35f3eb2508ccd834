//! [`VelocityCommand`]: what the controller asks of the base.

use crate::enums::{CommandMode, UnknownVariant};
use crate::header::Header;
use crate::sample::impl_sample;
use iceoryx2::prelude::ZeroCopySend;

/// `primitive_index` value meaning "no primitive is active".
pub const NO_PRIMITIVE: u8 = u8::MAX;

/// The controller's velocity command: requested body velocities and the wheel speeds actually
/// commanded after saturation.
///
/// - Service `lodestar/control/wheel_cmd` ([`topics::COMMAND`](crate::topics::COMMAND)).
/// - Publisher: role `control` (the controller), one per heading estimate / landmark
///   observation (the control cycle: 10–12.5 Hz), also when stopped (zero command).
/// - Frame: REP-103 body frame: v forward, ω counter-clockwise; wheel speeds forward positive.
///   Errors are the tracking errors of the active primitive (landmark in the body frame,
///   heading in the start frame).
/// - Header: derived from the input that triggered the cycle.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.VelocityCommand.v1")]
pub struct VelocityCommand {
    /// Common header.
    pub header: Header,
    /// Requested forward velocity (before saturation), metres per second.
    pub v_m_s: f64,
    /// Requested angular velocity (before saturation), counter-clockwise, radians per second.
    pub omega_rad_s: f64,
    /// Left wheel speed after saturation, metres per second.
    pub v_left_m_s: f64,
    /// Right wheel speed after saturation, metres per second.
    pub v_right_m_s: f64,
    /// Forward velocity after saturation, metres per second.
    pub v_sat_m_s: f64,
    /// Angular velocity after saturation, radians per second.
    pub omega_sat_rad_s: f64,
    /// Time since the active primitive's reference started, seconds.
    pub primitive_time_s: f64,
    /// Tracking error of the landmark, forward, metres (x − x*, body frame).
    pub err_x_m: f64,
    /// Tracking error of the landmark, left, metres (body frame).
    pub err_y_m: f64,
    /// Heading error θ̂ − θ*, radians (wrapped to (−π, π]).
    pub err_yaw_rad: f64,
    /// Landmark bearing error (rotations), radians (wrapped to (−π, π]).
    pub err_bearing_rad: f64,
    /// The plan being executed (0 = none).
    pub plan_id: u32,
    /// Index of the active primitive, or [`NO_PRIMITIVE`].
    pub primitive_index: u8,
    /// [`CommandMode`] as a `u8`: anything but tracking means the command is zero.
    pub mode: u8,
    /// 1 if saturation scaled the command down, else 0.
    pub saturated: u8,
    /// Zero.
    pub reserved: u8,
}

const _: () = assert!(size_of::<VelocityCommand>() == 248);
const _: () = assert!(align_of::<VelocityCommand>() == 8);

impl_sample!(
    VelocityCommand,
    "lodestar.VelocityCommand.v1",
    VelocityCommand {
        header: Header::ZEROED,
        v_m_s: 0.0,
        omega_rad_s: 0.0,
        v_left_m_s: 0.0,
        v_right_m_s: 0.0,
        v_sat_m_s: 0.0,
        omega_sat_rad_s: 0.0,
        primitive_time_s: 0.0,
        err_x_m: 0.0,
        err_y_m: 0.0,
        err_yaw_rad: 0.0,
        err_bearing_rad: 0.0,
        plan_id: 0,
        primitive_index: NO_PRIMITIVE,
        mode: 0,
        saturated: 0,
        reserved: 0,
    }
);

impl VelocityCommand {
    /// Why this command was produced.
    pub fn mode(&self) -> Result<CommandMode, UnknownVariant> {
        CommandMode::try_from(self.mode)
    }

    /// A zero command for `mode` (stopped, stale, aborted) with `header`.
    pub fn zero(header: Header, mode: CommandMode) -> Self {
        VelocityCommand {
            header,
            mode: mode.into(),
            ..<Self as crate::Sample>::ZEROED
        }
    }

    /// The active primitive, if any.
    pub fn active_primitive(&self) -> Option<usize> {
        (self.primitive_index != NO_PRIMITIVE).then_some(self.primitive_index as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::NodeRole;
    use core::mem::offset_of;

    #[test]
    fn layout_is_stable() {
        assert_eq!(offset_of!(VelocityCommand, v_m_s), 152);
        assert_eq!(offset_of!(VelocityCommand, v_left_m_s), 168);
        assert_eq!(offset_of!(VelocityCommand, v_right_m_s), 176);
        assert_eq!(offset_of!(VelocityCommand, err_bearing_rad), 232);
        assert_eq!(offset_of!(VelocityCommand, plan_id), 240);
        assert_eq!(offset_of!(VelocityCommand, primitive_index), 244);
        assert_eq!(offset_of!(VelocityCommand, mode), 245);
        assert_eq!(offset_of!(VelocityCommand, saturated), 246);
    }

    #[test]
    fn zero_commands_are_zero() {
        let h = crate::Header::source(1, NodeRole::Control, 5, 6);
        let c = VelocityCommand::zero(h, CommandMode::Stale);
        assert_eq!(c.mode(), Ok(CommandMode::Stale));
        assert_eq!((c.v_left_m_s, c.v_right_m_s), (0.0, 0.0));
        assert_eq!(c.active_primitive(), None);
        assert_eq!(c.header, h);
        let c = VelocityCommand {
            primitive_index: 2,
            ..c
        };
        assert_eq!(c.active_primitive(), Some(2));
    }
}
