//! The Pioneer P3-DX base over ARCOS (spec: ARCOS.md).
//!
//! # Layout
//! - [`packet`]: framing, the checksum, commands, the streaming decoder.
//! - [`sip`]: SIPs, the SYNC2 identity, odometry in SI units and REP-103.
//! - [`session`]: [`ArcosSession`] (sync, open, enable, pulse watchdog, velocity commands, safe
//!   stops) and [`ArcosBridge`] (reconnection).
//! - [`emulator`]: a P3-DX on TCP or a pseudo-terminal.

pub mod emulator;
pub mod packet;
pub mod session;
pub mod sip;

pub use packet::{Arg, Command, Decoder, Packet};
pub use session::{ArcosBridge, ArcosConfig, ArcosSession, VelocityMode};
pub use sip::{Odometry, OdometryIntegrator, RobotIdentity, Sip};

use std::io;
use std::time::Duration;

/// Errors of the ARCOS codec and session.
#[derive(Debug, thiserror::Error)]
pub enum ArcosError {
    /// The link failed (port unplugged, connection reset …).
    #[error("link error: {0}")]
    Io(#[from] io::Error),
    /// The peer closed the connection.
    #[error("connection closed by the robot side")]
    Closed,
    /// A packet or field that does not follow the protocol.
    #[error("malformed packet: {0}")]
    Malformed(&'static str),
    /// A packet's checksum is wrong.
    #[error("checksum mismatch: got {got:#06x}, want {want:#06x}")]
    Checksum {
        /// Received.
        got: u16,
        /// Computed.
        want: u16,
    },
    /// A packet longer than the protocol allows.
    #[error("packet too long ({0} bytes)")]
    PacketTooLong(usize),
    /// An integer argument outside −65535..=65535.
    #[error("integer argument {0} out of range")]
    ArgumentOutOfRange(i32),
    /// The robot did not complete SYNC0/1/2.
    #[error("robot did not sync (stuck at SYNC{stage} after {attempts} attempts)")]
    SyncFailed {
        /// The SYNC packet that got no valid reply.
        stage: u8,
        /// Attempts made.
        attempts: u32,
    },
    /// No SIP within the timeout (after OPEN, or while connected).
    #[error("no SIP for {0:?}")]
    SipTimeout(Duration),
    /// The controller reported a reset (packet type 0xFF/0xFE).
    #[error("controller reset")]
    ControllerReset,
    /// A velocity command that is not a finite number.
    #[error("velocity command is not finite")]
    InvalidVelocity,
    /// The session is closed or failed; reconnect.
    #[error("not connected")]
    NotConnected,
    /// The transport could not be opened.
    #[error(transparent)]
    Transport(#[from] crate::transport::TransportError),
}
