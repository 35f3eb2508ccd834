//! [`Plan`]: the time-optimal plan and the precomputed reference of each primitive.

use crate::enums::{PrimitiveKind, UnknownVariant};
use crate::header::Header;
use crate::pose::Pose2;
use crate::sample::impl_sample;
use iceoryx2::prelude::ZeroCopySend;

/// Primitives a [`Plan`] can hold (Balkcom–Mason optimal trajectories have at most 5).
pub const MAX_PRIMITIVES: usize = 5;

/// One primitive of a [`Plan`] with the start values of its reference.
///
/// Exactly one of `angle_rad` (for [`PrimitiveKind::Rotate`]) and `distance_m` (for
/// [`PrimitiveKind::Translate`]) is meaningful; the other is 0.
///
/// Frames: `x_ref_m`, `y_ref_m`, `bearing_ref_rad` are the landmark in the REP-103 body frame at
/// the primitive's start (x*, y*, ϕ* of the paper, converted; ϕ* becomes a counter-clockwise
/// bearing); `yaw_ref_rad` is θ* in the REP-103 start frame (0 = start heading).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.PrimitiveRef.v1")]
pub struct PrimitiveRef {
    /// [`PrimitiveKind`] as a `u8`.
    pub kind: u8,
    /// Zero.
    pub reserved: [u8; 7],
    /// Rotation in place, counter-clockwise positive, radians (0 for a translation).
    pub angle_rad: f64,
    /// Straight line, forward positive, metres (0 for a rotation).
    pub distance_m: f64,
    /// Time-optimal duration at the wheel speed bound, seconds.
    pub duration_s: f64,
    /// Duration τ of the controller's cosine reference profile, seconds.
    pub tau_s: f64,
    /// Start of this primitive's reference, seconds after the plan's `start_stamp_ns`.
    pub start_time_s: f64,
    /// Reference landmark position at the start, forward, metres (body frame).
    pub x_ref_m: f64,
    /// Reference landmark position at the start, left, metres (body frame).
    pub y_ref_m: f64,
    /// Reference heading θ* at the start, counter-clockwise from the start heading, radians.
    pub yaw_ref_rad: f64,
    /// Reference landmark bearing at the start, counter-clockwise from forward, radians.
    pub bearing_ref_rad: f64,
}

impl PrimitiveRef {
    /// The all-zero value.
    pub const ZEROED: PrimitiveRef = PrimitiveRef {
        kind: 0,
        reserved: [0; 7],
        angle_rad: 0.0,
        distance_m: 0.0,
        duration_s: 0.0,
        tau_s: 0.0,
        start_time_s: 0.0,
        x_ref_m: 0.0,
        y_ref_m: 0.0,
        yaw_ref_rad: 0.0,
        bearing_ref_rad: 0.0,
    };

    /// Rotation or translation.
    pub fn kind(&self) -> Result<PrimitiveKind, UnknownVariant> {
        PrimitiveKind::try_from(self.kind)
    }
}

/// A [`Plan`] already holds [`MAX_PRIMITIVES`] primitives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("plan is full ({MAX_PRIMITIVES} primitives)")]
pub struct PlanFull;

/// The time-optimal plan to the goal with every primitive's precomputed reference.
///
/// - Service `lodestar/plan/trajectory` ([`topics::PLAN`](crate::topics::PLAN)).
/// - Publisher: role `plan` (the planner in the supervisor), once per new goal (after the first
///   landmark reading fixes the references); kept in the service history for late subscribers.
/// - Frames: `goal`, landmark and `yaw_ref_rad` in the REP-103 start frame; per-primitive
///   landmark references in the REP-103 body frame (see [`PrimitiveRef`]).
/// - Header: derived from the landmark observation the references were computed from.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.Plan.v1")]
pub struct Plan {
    /// Common header.
    pub header: Header,
    /// Identifies this plan; a new goal gets a new id (never 0 for a real plan).
    pub plan_id: u32,
    /// Number of valid entries in `primitives` (at most [`MAX_PRIMITIVES`]).
    pub primitive_count: u8,
    /// Zero.
    pub reserved: [u8; 3],
    /// The goal pose, REP-103 start frame.
    pub goal: Pose2,
    /// Time-optimal total time Σ duration, seconds.
    pub optimal_time_s: f64,
    /// Total time of the reference, Σ τ, seconds.
    pub reference_time_s: f64,
    /// Half axle length b the plan was made for, metres.
    pub half_axle_m: f64,
    /// Wheel speed bound the plan was made for, metres per second.
    pub wheel_speed_m_s: f64,
    /// Landmark position, forward of the start, metres (the first reading).
    pub landmark_x_m: f64,
    /// Landmark position, left of the start, metres (the first reading).
    pub landmark_y_m: f64,
    /// Time origin of the reference (`start_time_s` = 0), `CLOCK_MONOTONIC` or simulated ns.
    pub start_stamp_ns: u64,
    /// The primitives in execution order.
    pub primitives: [PrimitiveRef; MAX_PRIMITIVES],
}

const _: () = assert!(size_of::<PrimitiveRef>() == 80);
const _: () = assert!(align_of::<PrimitiveRef>() == 8);
const _: () = assert!(size_of::<Plan>() == 640);
const _: () = assert!(align_of::<Plan>() == 8);

impl_sample!(
    Plan,
    "lodestar.Plan.v1",
    Plan {
        header: Header::ZEROED,
        plan_id: 0,
        primitive_count: 0,
        reserved: [0; 3],
        goal: Pose2::ZEROED,
        optimal_time_s: 0.0,
        reference_time_s: 0.0,
        half_axle_m: 0.0,
        wheel_speed_m_s: 0.0,
        landmark_x_m: 0.0,
        landmark_y_m: 0.0,
        start_stamp_ns: 0,
        primitives: [PrimitiveRef::ZEROED; MAX_PRIMITIVES],
    }
);

impl Plan {
    /// The valid primitives (robust to a corrupt `primitive_count`).
    pub fn primitives(&self) -> &[PrimitiveRef] {
        &self.primitives[..(self.primitive_count as usize).min(MAX_PRIMITIVES)]
    }

    /// Appends a primitive.
    pub fn push_primitive(&mut self, p: PrimitiveRef) -> Result<(), PlanFull> {
        let n = self.primitives().len();
        if n >= MAX_PRIMITIVES {
            return Err(PlanFull);
        }
        self.primitives[n] = p;
        self.primitive_count = (n + 1) as u8;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Sample;
    use core::mem::offset_of;

    #[test]
    fn layout_is_stable() {
        assert_eq!(offset_of!(PrimitiveRef, kind), 0);
        assert_eq!(offset_of!(PrimitiveRef, angle_rad), 8);
        assert_eq!(offset_of!(PrimitiveRef, tau_s), 32);
        assert_eq!(offset_of!(PrimitiveRef, bearing_ref_rad), 72);
        assert_eq!(offset_of!(Plan, plan_id), 152);
        assert_eq!(offset_of!(Plan, primitive_count), 156);
        assert_eq!(offset_of!(Plan, goal), 160);
        assert_eq!(offset_of!(Plan, optimal_time_s), 184);
        assert_eq!(offset_of!(Plan, start_stamp_ns), 232);
        assert_eq!(offset_of!(Plan, primitives), 240);
    }

    #[test]
    fn primitives_fill_up_and_clamp() {
        let mut p = Plan::ZEROED;
        for i in 0..MAX_PRIMITIVES {
            let r = PrimitiveRef {
                kind: PrimitiveKind::Rotate.into(),
                angle_rad: i as f64,
                ..PrimitiveRef::ZEROED
            };
            p.push_primitive(r).unwrap();
        }
        assert_eq!(p.push_primitive(PrimitiveRef::ZEROED), Err(PlanFull));
        assert_eq!(p.primitives().len(), MAX_PRIMITIVES);
        assert_eq!(p.primitives()[4].angle_rad, 4.0);
        assert_eq!(p.primitives()[0].kind(), Ok(PrimitiveKind::Rotate));
        p.primitive_count = 250;
        assert_eq!(p.primitives().len(), MAX_PRIMITIVES);
    }
}
