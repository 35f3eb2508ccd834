//! The runtime's error type.

use thiserror::Error;

/// Errors of the runtime: setting up the node, its ports and its loop, and moving samples.
///
/// Variants carry `&'static str` context and the iceoryx2 error rendered once, at setup; the
/// per-sample paths ([`Outbox::send`](crate::Outbox::send), [`Inbox::receive`](crate::Inbox::receive))
/// only return the allocation-free variants.
#[derive(Debug, Error)]
pub enum NodeError {
    /// The launcher's environment (`LODESTAR_NODE`) is missing or malformed.
    #[error("bad launcher environment: {0}")]
    Env(String),
    /// The iceoryx2 domain (prefix, root path) is invalid.
    #[error("bad iceoryx2 domain: {0}")]
    Domain(String),
    /// Creating the node, a service, a port or the WaitSet failed.
    #[error("iceoryx2 setup failed: {what}: {detail}")]
    Setup {
        /// What was being created.
        what: &'static str,
        /// The iceoryx2 error.
        detail: String,
    },
    /// Loaning or sending a sample failed.
    #[error("send failed on a publisher")]
    Send,
    /// Receiving a sample failed.
    #[error("receive failed on a subscriber")]
    Receive,
    /// Notifying or draining an event failed.
    #[error("event failed")]
    Event,
    /// The WaitSet failed while waiting.
    #[error("wait failed: {0}")]
    Wait(String),
    /// Writing the readiness line failed.
    #[error("readiness handshake failed: {0}")]
    Ready(String),
}

impl NodeError {
    /// A setup error from any displayable iceoryx2 error.
    pub fn setup(what: &'static str, e: impl core::fmt::Debug) -> Self {
        NodeError::Setup {
            what,
            detail: format!("{e:?}"),
        }
    }
}
