//! The small enumerations carried in samples as a `u8`.
//!
//! On the wire every enum is a plain `u8` field (a sample must stay valid for any byte a peer
//! writes); the typed view is recovered with `TryFrom<u8>`, which rejects unknown values with
//! [`UnknownVariant`] instead of panicking. `0` is never a valid value, so an all-zero
//! (uninitialised-looking) sample is always detectably "not set".

/// A `u8` read from a sample is not a value of the expected enum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{value} is not a valid {enum_name} (unknown or unset wire value)")]
pub struct UnknownVariant {
    /// The enum that was expected, e.g. `"MissionState"`.
    pub enum_name: &'static str,
    /// The offending wire value.
    pub value: u8,
}

/// Declares a `#[repr(u8)]` wire enum with `TryFrom<u8>`, `From<Self> for u8` and `ALL`.
macro_rules! wire_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $( $(#[$vmeta:meta])* $variant:ident = $value:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u8)]
        pub enum $name {
            $( $(#[$vmeta])* $variant = $value ),+
        }

        impl $name {
            /// Every variant, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The value of this variant on the wire.
            pub const fn as_u8(self) -> u8 {
                self as u8
            }

            /// A short lower-case name for logs and command-line output.
            pub const fn label(self) -> &'static str {
                match self {
                    $( $name::$variant => stringify!($variant) ),+
                }
            }
        }

        impl From<$name> for u8 {
            fn from(v: $name) -> u8 {
                v as u8
            }
        }

        impl TryFrom<u8> for $name {
            type Error = $crate::enums::UnknownVariant;

            fn try_from(value: u8) -> Result<Self, Self::Error> {
                match value {
                    $( $value => Ok($name::$variant), )+
                    _ => Err($crate::enums::UnknownVariant { enum_name: stringify!($name), value }),
                }
            }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.label())
            }
        }
    };
}

wire_enum! {
    /// The role of the process that published a sample (one per hop in
    /// [`Header`](crate::Header)). Roles are topic namespaces (`lodestar/<role>/..`), not binaries:
    /// the simulator publishes as [`Scan`](NodeRole::Scan) and [`Motor`](NodeRole::Motor).
    pub enum NodeRole {
        /// Laser driver / scan merger (`lodestar/scan/*`).
        Scan = 1,
        /// Landmark detector (`lodestar/landmarks/*`).
        Landmarks = 2,
        /// Heading estimator (`lodestar/orientation/*`).
        Orientation = 3,
        /// Planner inside the supervisor (`lodestar/plan/*`).
        Plan = 4,
        /// Feedback controller (`lodestar/control/*`).
        Control = 5,
        /// Motor bridge, or the simulator's base (`lodestar/motor/*`).
        Motor = 6,
        /// Simulator ground truth (`lodestar/sim/*`).
        Sim = 7,
        /// Mission supervisor (`lodestar/mission/*`).
        Mission = 8,
        /// A human or tool issuing commands (`lodestar/operator/*`).
        Operator = 9,
    }
}

wire_enum! {
    /// Per-sensor state in a merged [`Scan`](crate::Scan).
    pub enum SensorStatus {
        /// The sensor delivered this sweep.
        Ok = 1,
        /// The sensor is configured but delivered no sweep in time; its beams are absent.
        Missing = 2,
        /// The sensor reported an error; its beams are marked invalid.
        Fault = 3,
    }
}

wire_enum! {
    /// Whether a [`LandmarkObservation`](crate::LandmarkObservation) holds a detection.
    pub enum LandmarkStatus {
        /// The landmark was found; the position fields are valid.
        Detected = 1,
        /// The landmark was not found in this scan; see the lost reason.
        Lost = 2,
    }
}

wire_enum! {
    /// Why the landmark was not detected ([`LandmarkStatus::Lost`]).
    pub enum LostReason {
        /// Not lost (the value used with [`LandmarkStatus::Detected`]).
        None = 1,
        /// No pair of range gaps about one landmark diameter apart.
        NoCandidate = 2,
        /// Several candidates fit equally well.
        Ambiguous = 3,
        /// The candidate spans too few valid beams for a fit.
        TooFewBeams = 4,
        /// The circle fit's residual is above the threshold.
        PoorFit = 5,
        /// The candidate is too far from the predicted position (gated out).
        Gated = 6,
        /// The input scan was empty or invalid.
        BadScan = 7,
    }
}

wire_enum! {
    /// Where a [`HeadingEstimate`](crate::HeadingEstimate) comes from.
    pub enum HeadingSource {
        /// The paper's geometric estimator from two landmark readings (Section 6.1).
        Geometric = 1,
        /// Wheel odometry (the paper's baseline for comparison).
        Odometry = 2,
        /// A fusion of the two (must be measured against [`Geometric`](HeadingSource::Geometric)).
        Fused = 3,
        /// The sliding-window smoother of readings and odometry (`source = "window"`).
        Window = 4,
    }
}

wire_enum! {
    /// How much a [`HeadingEstimate`](crate::HeadingEstimate) can be trusted.
    pub enum HeadingQuality {
        /// The initial value θ₀ (no reading pair processed yet).
        Initial = 1,
        /// A regular update.
        Good = 2,
        /// The reading pair carried little information (landmark near abeam, small `y + y'`).
        Weak = 3,
        /// The reading pair carried no information (0/0); the previous heading is held.
        Held = 4,
    }
}

wire_enum! {
    /// The kind of one primitive of a [`Plan`](crate::Plan).
    pub enum PrimitiveKind {
        /// Rotation in place by `angle_rad` (counter-clockwise positive).
        Rotate = 1,
        /// Straight line of signed length `distance_m` (forward positive).
        Translate = 2,
    }
}

wire_enum! {
    /// Why a [`VelocityCommand`](crate::VelocityCommand) was produced.
    pub enum CommandMode {
        /// Tracking a primitive of the plan.
        Tracking = 1,
        /// Zero: no plan, plan finished or mission not executing.
        Stopped = 2,
        /// Zero: a required input is stale (watchdog).
        Stale = 3,
        /// Zero: the mission was aborted.
        Aborted = 4,
    }
}

wire_enum! {
    /// The state of the mission ([`MissionStatus`](crate::MissionStatus)).
    pub enum MissionState {
        /// No goal yet, or waiting for the first landmark reading.
        Waiting = 1,
        /// Executing a plan.
        Executing = 2,
        /// Every primitive executed.
        Done = 3,
        /// Stopped before the end; see the abort reason.
        Aborted = 4,
    }
}

wire_enum! {
    /// Why a mission was aborted ([`MissionState::Aborted`]).
    pub enum AbortReason {
        /// Not aborted.
        None = 1,
        /// The landmark was lost for too long.
        LandmarkLost = 2,
        /// A required input (scan, heading, odometry) went stale.
        StaleInput = 3,
        /// The goal was invalid or no plan could be made.
        PlanFailed = 4,
        /// Execution took far longer than planned.
        Timeout = 5,
        /// The operator asked for it.
        Operator = 6,
        /// A process of the pipeline died.
        NodeDied = 7,
    }
}

wire_enum! {
    /// What a [`MissionCommand`](crate::MissionCommand) asks the supervisor to do.
    pub enum MissionCommandKind {
        /// Plan for the goal and execute it.
        Go = 1,
        /// Stop now (commands go to zero, state becomes aborted).
        Abort = 2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip<E>(all: &[E])
    where
        E: Copy + PartialEq + core::fmt::Debug + Into<u8> + TryFrom<u8, Error = UnknownVariant>,
    {
        assert!(!all.is_empty());
        let mut seen = [false; 256];
        for &v in all {
            let b: u8 = v.into();
            assert_ne!(b, 0, "0 is reserved for 'unset'");
            assert!(!seen[b as usize], "duplicate wire value {b}");
            seen[b as usize] = true;
            assert_eq!(E::try_from(b), Ok(v));
        }
        for b in 0..=255u8 {
            if !seen[b as usize] {
                let e = E::try_from(b).unwrap_err();
                assert_eq!(e.value, b);
            }
        }
    }

    #[test]
    fn every_enum_round_trips_and_rejects_the_rest() {
        round_trip(NodeRole::ALL);
        round_trip(SensorStatus::ALL);
        round_trip(LandmarkStatus::ALL);
        round_trip(LostReason::ALL);
        round_trip(HeadingSource::ALL);
        round_trip(HeadingQuality::ALL);
        round_trip(PrimitiveKind::ALL);
        round_trip(CommandMode::ALL);
        round_trip(MissionState::ALL);
        round_trip(AbortReason::ALL);
        round_trip(MissionCommandKind::ALL);
    }

    #[test]
    fn wire_values_are_stable() {
        // Changing a value changes the wire format: bump the type names and this test together.
        assert_eq!(NodeRole::Scan.as_u8(), 1);
        assert_eq!(NodeRole::Operator.as_u8(), 9);
        assert_eq!(MissionState::Aborted.as_u8(), 4);
        assert_eq!(PrimitiveKind::Translate.as_u8(), 2);
        assert_eq!(CommandMode::Stale.as_u8(), 3);
        assert_eq!(LostReason::BadScan.as_u8(), 7);
        assert_eq!(AbortReason::NodeDied.as_u8(), 7);
    }

    #[test]
    fn error_names_the_enum() {
        let e = MissionState::try_from(0).unwrap_err();
        assert_eq!(e.enum_name, "MissionState");
        assert!(e.to_string().contains("MissionState"));
        assert_eq!(MissionState::Done.to_string(), "Done");
    }
}
