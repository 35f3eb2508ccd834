//! Balkcom–Mason time-optimal trajectories for a differential drive with bounded wheel speeds
//! (issue 2 §4; the spec is PLANNER.md).
//!
//! The optimal trajectories are rotations in place and straight lines, all at full wheel speed,
//! at most four of them. [`plan`] gives the exact optimum in closed form ([`time_optimal`]); the
//! time is `Σ|d|/V + b·Σ|α|/V` for half axle `b` and wheel speed bound `V`.
//!
//! # Frame
//! The planner's frame is the **start frame**, which is exactly REP-103: the robot starts at the
//! origin facing +x, y to its left, yaw counter-clockwise. Turn angles are counter-clockwise
//! positive and distances forward positive, which is the same in every frame, so a [`Plan`] can be
//! executed from a goal given in the paper's realistic space too ([`plan_from_paper`]).
//!
//! # Layout
//! - this file: the types ([`Segment`], [`PlannerParams`], [`Plan`], [`Region`], [`PlanError`])
//!   and the entry points;
//! - [`time_optimal`]: the reduction to the canonical domain and the synthesis over R0–R4;
//! - [`brute_force`]: an independent numerical minimiser over the TGTGT and GTGTG families, written
//!   from the problem statement only, used to validate the synthesis.

pub mod brute_force;
pub mod time_optimal;

use crate::geometry::frames::{Rep103Pose, pose_to_rep103};
use crate::geometry::{Pose, wrap_angle};
use crate::profile::RobotProfile;

/// One motion primitive of a time-optimal plan, run at full wheel speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// Rotation in place by a signed angle (counter-clockwise positive), `|angle| ≤ π`.
    /// Wheels: `v_l = −sign(α)·V`, `v_r = +sign(α)·V`.
    Turn {
        /// Signed angle, radians, counter-clockwise positive.
        angle_rad: f64,
    },
    /// Straight line by a signed distance (forward positive). Wheels: `v_l = v_r = sign(d)·V`.
    Go {
        /// Signed distance, metres, forward positive.
        distance_m: f64,
    },
}

impl Segment {
    /// The time this segment takes at full wheel speed: `|d|/V`, or `b·|α|/V`.
    pub fn duration_s(&self, params: &PlannerParams) -> f64 {
        match *self {
            Segment::Turn { angle_rad } => {
                params.half_axle_m * angle_rad.abs() / params.wheel_speed_m_s
            }
            Segment::Go { distance_m } => distance_m.abs() / params.wheel_speed_m_s,
        }
    }

    /// The signed amount: the angle (rad) of a turn, the distance (m) of a straight.
    pub fn amount(&self) -> f64 {
        match *self {
            Segment::Turn { angle_rad } => angle_rad,
            Segment::Go { distance_m } => distance_m,
        }
    }

    /// True when the amount is exactly zero.
    pub fn is_zero(&self) -> bool {
        self.amount() == 0.0
    }

    /// `'T'` for a turn, `'G'` for a straight.
    pub fn letter(&self) -> char {
        match self {
            Segment::Turn { .. } => 'T',
            Segment::Go { .. } => 'G',
        }
    }

    /// The body velocities `(v m/s forward, ω rad/s counter-clockwise)` at full wheel speed while
    /// this segment runs (0 for a zero-length segment).
    pub fn body_velocity(&self, params: &PlannerParams) -> (f64, f64) {
        let sign = |a: f64| {
            if a > 0.0 {
                1.0
            } else if a < 0.0 {
                -1.0
            } else {
                0.0
            }
        };
        match *self {
            Segment::Turn { angle_rad } => (
                0.0,
                sign(angle_rad) * params.wheel_speed_m_s / params.half_axle_m,
            ),
            Segment::Go { distance_m } => (sign(distance_m) * params.wheel_speed_m_s, 0.0),
        }
    }

    /// The pose reached by running this segment from `start` (exact; yaw is not wrapped).
    pub fn apply(&self, start: Rep103Pose) -> Rep103Pose {
        match *self {
            Segment::Turn { angle_rad } => Rep103Pose {
                yaw_rad: start.yaw_rad + angle_rad,
                ..start
            },
            Segment::Go { distance_m } => {
                let (s, c) = start.yaw_rad.sin_cos();
                Rep103Pose {
                    x_m: start.x_m + distance_m * c,
                    y_m: start.y_m + distance_m * s,
                    yaw_rad: start.yaw_rad,
                }
            }
        }
    }
}

/// The robot parameters the planner needs. Both must be finite and `> 0`
/// ([`PlannerParams::new`] checks; [`plan`] checks again, since the fields are public).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerParams {
    /// Half axle length `b` (centre to each wheel), metres.
    pub half_axle_m: f64,
    /// Bound `V` on each wheel's ground speed, m/s.
    pub wheel_speed_m_s: f64,
}

impl PlannerParams {
    /// Validated parameters.
    pub fn new(half_axle_m: f64, wheel_speed_m_s: f64) -> Result<Self, PlanError> {
        let p = Self {
            half_axle_m,
            wheel_speed_m_s,
        };
        p.validate()?;
        Ok(p)
    }

    /// The planner parameters of a robot profile (its base's half axle and wheel speed bound;
    /// a loaded profile is already validated).
    pub fn from_profile(profile: &RobotProfile) -> Self {
        Self {
            half_axle_m: profile.base.half_axle_m,
            wheel_speed_m_s: profile.base.wheel_speed_max_m_s,
        }
    }

    /// Checks that both values are finite and `> 0`.
    pub fn validate(&self) -> Result<(), PlanError> {
        if !(self.half_axle_m.is_finite() && self.half_axle_m > 0.0) {
            return Err(PlanError::HalfAxle(self.half_axle_m));
        }
        if !(self.wheel_speed_m_s.is_finite() && self.wheel_speed_m_s > 0.0) {
            return Err(PlanError::WheelSpeed(self.wheel_speed_m_s));
        }
        Ok(())
    }
}

impl Default for PlannerParams {
    /// The Pioneer P3-DX ([`RobotProfile::p3dx`]).
    fn default() -> Self {
        Self::from_profile(&RobotProfile::p3dx())
    }
}

/// Why a plan could not be made.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A goal component is NaN or infinite.
    #[error("goal ({x_m}, {y_m}, {yaw_rad}) is not finite")]
    NonFiniteGoal {
        /// x, metres.
        x_m: f64,
        /// y, metres.
        y_m: f64,
        /// yaw, radians.
        yaw_rad: f64,
    },
    /// The half axle length is not a finite number `> 0`.
    #[error("half axle length {0} m must be a finite number > 0")]
    HalfAxle(f64),
    /// The wheel speed bound is not a finite number `> 0`.
    #[error("wheel speed bound {0} m/s must be a finite number > 0")]
    WheelSpeed(f64),
    /// The goal is so far that the plan's time overflows `f64`.
    #[error("goal is too far: the plan's time is not finite")]
    TooFar,
}

/// The region of the canonical image of a goal (PLANNER.md §5), i.e. which formula made the plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Region {
    /// The goal position is the start position: one turn (or nothing).
    R0,
    /// Bearing between 0 and the heading change: turn, go, turn the same way (the lower bound).
    R1,
    /// Close to the start's heading line: go (back), turn, go (GTG).
    R2,
    /// Far to the side: turn past the goal heading, go, turn back (TGT, opposite turns).
    R3,
    /// Lateral offset of the order of the track width: four segments (GTGT or TGTG).
    R4,
}

impl Region {
    /// `"R0"` … `"R4"`.
    pub fn name(&self) -> &'static str {
        match self {
            Region::R0 => "R0",
            Region::R1 => "R1",
            Region::R2 => "R2",
            Region::R3 => "R3",
            Region::R4 => "R4",
        }
    }
}

impl std::fmt::Display for Region {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A time-optimal plan: its segments in execution order and its duration.
///
/// The planner guarantees `segments.len() <= 4` ([`Plan::MAX_SEGMENTS`]), no zero-length segment,
/// alternating turns and straights, and every turn in `(−π, π]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Total time at full wheel speed, seconds: `Σ|d|/V + b·Σ|α|/V`.
    pub time_s: f64,
    /// The primitives, in execution order (at most four).
    pub segments: Vec<Segment>,
}

impl Plan {
    /// The most segments a plan from [`plan`] has.
    pub const MAX_SEGMENTS: usize = time_optimal::MAX_SEGMENTS;

    /// The pose reached by executing the plan from `start` (exact composition of the segments;
    /// the yaw is not wrapped).
    pub fn integrate(&self, start: Rep103Pose) -> Rep103Pose {
        self.segments.iter().fold(start, |q, s| s.apply(q))
    }

    /// The word of the plan, e.g. `"TGT"`, `"GTGT"`; `""` for the empty plan.
    pub fn word(&self) -> String {
        self.segments.iter().map(Segment::letter).collect()
    }

    /// The duration of each segment, seconds, in execution order.
    pub fn durations_s(&self, params: &PlannerParams) -> Vec<f64> {
        self.segments.iter().map(|s| s.duration_s(params)).collect()
    }

    /// `Σ|d|/V + b·Σ|α|/V` of a segment list.
    /// (The empty list takes `+0.0` s; `Iterator::sum` would give `-0.0`.)
    pub fn time_of(segments: &[Segment], params: &PlannerParams) -> f64 {
        segments.iter().fold(0.0, |t, s| t + s.duration_s(params))
    }
}

fn check_goal(goal: &Rep103Pose) -> Result<(), PlanError> {
    if goal.x_m.is_finite() && goal.y_m.is_finite() && goal.yaw_rad.is_finite() {
        Ok(())
    } else {
        Err(PlanError::NonFiniteGoal {
            x_m: goal.x_m,
            y_m: goal.y_m,
            yaw_rad: goal.yaw_rad,
        })
    }
}

/// The time-optimal plan to `goal` (start frame = REP-103, relative to the start) together with
/// the region of its canonical image.
pub fn plan_with_region(
    goal: Rep103Pose,
    params: &PlannerParams,
) -> Result<(Plan, Region), PlanError> {
    params.validate()?;
    check_goal(&goal)?;
    let raw = time_optimal::solve(goal.x_m, goal.y_m, goal.yaw_rad, params.half_axle_m);
    let segments = raw.segments();
    let time_s = Plan::time_of(segments, params);
    if !time_s.is_finite() {
        return Err(PlanError::TooFar);
    }
    Ok((
        Plan {
            time_s,
            segments: segments.to_vec(),
        },
        raw.region,
    ))
}

/// The time-optimal plan to `goal`, given in the start frame (REP-103: x forward, y left, yaw
/// counter-clockwise, start at the origin). NaN/inf goals and invalid parameters are errors.
pub fn plan(goal: Rep103Pose, params: &PlannerParams) -> Result<Plan, PlanError> {
    plan_with_region(goal, params).map(|(p, _)| p)
}

/// The region (PLANNER.md §5) that the goal's canonical image lies in.
pub fn region_of(goal: Rep103Pose, params: &PlannerParams) -> Result<Region, PlanError> {
    params.validate()?;
    check_goal(&goal)?;
    Ok(time_optimal::region(
        goal.x_m,
        goal.y_m,
        goal.yaw_rad,
        params.half_axle_m,
    ))
}

/// The time-optimal plan to a goal in the paper's realistic space (start `(0, 0, π/2)`,
/// [`Pose::START`]); converted with [`pose_to_rep103`].
pub fn plan_from_paper(goal: Pose, params: &PlannerParams) -> Result<Plan, PlanError> {
    plan(pose_to_rep103(goal), params)
}

/// The goal `s⁻¹·g` relative to `start`, both in one REP-103 frame (PLANNER.md §1).
pub fn relative_goal(start: Rep103Pose, goal: Rep103Pose) -> Rep103Pose {
    let (s, c) = start.yaw_rad.sin_cos();
    let dx = goal.x_m - start.x_m;
    let dy = goal.y_m - start.y_m;
    Rep103Pose {
        x_m: c * dx + s * dy,
        y_m: -s * dx + c * dy,
        yaw_rad: wrap_angle(goal.yaw_rad - start.yaw_rad),
    }
}

/// The time-optimal plan from `start` to `goal`, both in one REP-103 frame.
pub fn plan_between(
    start: Rep103Pose,
    goal: Rep103Pose,
    params: &PlannerParams,
) -> Result<Plan, PlanError> {
    check_goal(&start)?;
    plan(relative_goal(start, goal), params)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_input_is_an_error() {
        let p = PlannerParams::new(0.2, 0.5).unwrap();
        assert!(matches!(
            plan(Rep103Pose::new(f64::NAN, 0.0, 0.0), &p),
            Err(PlanError::NonFiniteGoal { .. })
        ));
        assert!(plan(Rep103Pose::new(0.0, 0.0, f64::INFINITY), &p).is_err());
        assert_eq!(PlannerParams::new(0.0, 1.0), Err(PlanError::HalfAxle(0.0)));
        assert_eq!(
            PlannerParams::new(1.0, -1.0),
            Err(PlanError::WheelSpeed(-1.0))
        );
        let bad = PlannerParams {
            half_axle_m: f64::NAN,
            wheel_speed_m_s: 1.0,
        };
        assert!(plan(Rep103Pose::new(1.0, 0.0, 0.0), &bad).is_err());
        assert_eq!(
            plan(Rep103Pose::new(1e308, -1e308, 0.0), &p),
            Err(PlanError::TooFar)
        );
    }

    #[test]
    fn paper_goal_is_converted() {
        // One metre ahead of the start in the paper's realistic space is +y_W.
        let p = PlannerParams::new(0.2, 0.5).unwrap();
        let plan = plan_from_paper(Pose::new(0.0, 1.0, Pose::START.theta_rad), &p).unwrap();
        assert_eq!(plan.segments, vec![Segment::Go { distance_m: 1.0 }]);
        assert!((plan.time_s - 2.0).abs() < 1e-15);
    }
}
