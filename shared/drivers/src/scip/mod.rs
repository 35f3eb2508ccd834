//! Hokuyo URG-04LX over SCIP 2.0 (spec: SCIP2.md).
//!
//! # Layout
//! - [`codec`]: the checksum, the 2/3/4-character encodings, data blocks, status and field lines.
//! - [`command`]: request encoders for every command of §7, and the request parser.
//! - [`reply`]: line splitting, reply assembly with resynchronisation, typed replies, readings.
//! - [`time`]: the 24-bit timer unwrap and the sensor → host time mapping.
//! - [`session`]: [`UrgSession`], the start-up procedure, VV/PP, streaming, recovery.
//! - [`device`]: [`UrgDevice`], a session that restarts and reopens by itself.
//! - [`merge`]: two scans + mount poses → one omnidirectional sweep (`lodestar_algo::laser::Scan`).
//! - [`emulator`]: a URG-04LX on a pseudo-terminal.
//!
//! # Angle convention
//! A value of a reply to `start..end` with cluster `c` is given the angle of its **first** step,
//! `start + i·c` (the vendor library's choice), `angle = (step − AFRT) · 2π / ARES`,
//! counter-clockwise positive seen from above, 0 on the sensor's front axis (§6). With the
//! sensor's z axis up this is REP-103 in the sensor frame.

pub mod codec;
pub mod command;
pub mod device;
pub mod emulator;
pub mod merge;
pub mod reply;
pub mod session;
pub mod time;

pub use codec::{Encoding, Status};
pub use command::{Command, Request, ScanRange, TimeControl};
pub use device::{UrgDevice, UrgDeviceError, UrgOpener};
pub use merge::{MergeError, OMNI_CAPACITY, SweepMerger, earliest_stamp};
pub use reply::{InvalidReason, Reading, SensorParams, VersionInfo};
pub use session::{AcquisitionMode, UrgConfig, UrgError, UrgScan, UrgSession, UrgStats};

/// A byte-level SCIP error: a reply or a value that does not follow the protocol.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ScipError {
    /// A value does not fit its encoding.
    #[error("value {value} does not fit {width} characters")]
    ValueTooLarge {
        /// The value.
        value: u32,
        /// The character count.
        width: usize,
    },
    /// A character outside `0x30..=0x6F` in encoded data.
    #[error("byte 0x{0:02X} is not an encoded character")]
    BadCharacter(u8),
    /// A line's sum does not match its payload.
    #[error("checksum mismatch on line {line}: got {got:#04x}, want {want:#04x}")]
    Checksum {
        /// Line index within its part of the reply.
        line: usize,
        /// The sum received.
        got: u8,
        /// The sum computed.
        want: u8,
    },
    /// A reply or line that does not have the expected shape.
    #[error("malformed reply: {0}")]
    Malformed(&'static str),
    /// A scan reply with the wrong number of values.
    #[error("scan has {got} values, expected {want}")]
    ValueCount {
        /// Values decoded.
        got: usize,
        /// Values expected from the request.
        want: usize,
    },
    /// A run of bytes without line feed longer than any SCIP line.
    #[error("line too long (garbage on the link)")]
    LineTooLong,
    /// A VV/PP/II reply without a field.
    #[error("reply lacks field {0}")]
    MissingField(&'static str),
    /// A field whose value cannot be used.
    #[error("field {0} has an invalid value")]
    BadField(&'static str),
    /// A request that cannot be encoded (out-of-range parameter, bad tag).
    #[error("invalid request: {0}")]
    InvalidRequest(&'static str),
}
