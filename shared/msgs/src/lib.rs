//! lodestar-msgs: the contract between lodestar's processes.
//!
//! Fixed-size `#[repr(C)]`, `Copy`, [`ZeroCopySend`](iceoryx2::prelude::ZeroCopySend) samples,
//! one per service, and the service catalogue ([`topics`]) naming each service with its type
//! and QoS.
//!
//! # Frames
//! Everything on the wire is REP-103. Robot-frame quantities are in the **body frame** (x
//! forward, y left, bearings counter-clockwise from forward); world quantities are in the
//! **start frame** (origin at the robot's position when the mission started, x along the start
//! heading, y left, yaw counter-clockwise, 0 = the start heading). The algorithm library works
//! in the paper's frames; [`convert`] is the one place where samples meet
//! `lodestar_algo::geometry`, and it goes through `lodestar_algo::geometry::frames` only.
//!
//! # Layout
//! - [`header`]: [`Header`] (sequence number, source stamp, per-hop publish stamps),
//!   [`monotonic_now_ns`].
//! - [`enums`]: the `u8` wire enums with `TryFrom<u8>`.
//! - One module per sample: [`scan`], [`landmark`], [`heading`], [`plan`], [`command`],
//!   [`odometry`] (with ground truth), [`mission`] (status and commands), [`pose`].
//! - [`sample`]: the sealed [`Sample`] trait and in-place loans ([`loan_zeroed`], [`loan_copy`]).
//! - [`topics`]: names, types, QoS; opening a topic's pub/sub + event services on a node.
//! - [`convert`]: samples ↔ `lodestar_algo::geometry` (and the algorithm library's merged scan).
//!
//! # Rules for sample types
//! Units in field names; fixed arrays with a count field (accessors clamp a corrupt count);
//! enums as `u8` (0 = unset) read back with `TryFrom<u8>`; explicit `reserved` padding (zero);
//! no `usize`, pointers, `String` or `Vec`; const size/alignment asserts and offset tests. Any
//! layout change bumps the type's `vN` in its `type_name`, which iceoryx2 checks on open.

pub mod command;
pub mod convert;
pub mod enums;
pub mod header;
pub mod heading;
pub mod landmark;
pub mod mission;
pub mod odometry;
pub mod plan;
pub mod pose;
pub mod sample;
pub mod scan;
pub mod topics;

pub use command::{NO_PRIMITIVE, VelocityCommand};
pub use enums::{
    AbortReason, CommandMode, HeadingQuality, HeadingSource, LandmarkStatus, LostReason,
    MissionCommandKind, MissionState, NodeRole, PrimitiveKind, SensorStatus, UnknownVariant,
};
pub use header::{Header, Hop, MAX_HOPS, monotonic_now_ns, work_between};
pub use heading::HeadingEstimate;
pub use landmark::LandmarkObservation;
pub use mission::{MissionCommand, MissionStatus};
pub use odometry::{GroundTruth, Odometry};
pub use plan::{MAX_PRIMITIVES, Plan, PlanFull, PrimitiveRef};
pub use pose::Pose2;
pub use sample::{Sample, loan_copy, loan_zeroed, zero_in_place};
pub use scan::{Beam, LaserInfo, SCAN_MAX_BEAMS, SCAN_MAX_SENSORS, SERIAL_LEN, Scan, ScanFull};
pub use topics::{Channel, Qos, Topic, TopicError, TopicPublisher, TopicSubscriber};
