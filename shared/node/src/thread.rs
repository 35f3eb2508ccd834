//! Helper threads of a process (device readers, device owners): each has its own iceoryx2 node
//! (ports are per thread) to ring the main thread's wake event, and reports once whether it is
//! ready.

use crate::Domain;
use crate::error::NodeError;
use crate::port::Bell;
use crate::wake::Ipc;
use iceoryx2::prelude::*;
use std::sync::mpsc::Receiver;
use std::time::Duration;

/// How long the spawning thread waits for a helper thread's readiness.
pub const READY_TIMEOUT: Duration = Duration::from_secs(5);

/// Opens event `wake` from a helper thread: the thread's own node `node_name` in `domain`
/// (signal handling stays with the main thread). The node is returned too and must outlive the
/// bell.
pub fn open_bell(
    domain: &Domain,
    node_name: &str,
    wake: &str,
) -> Result<(Node<Ipc>, Bell), String> {
    let config = domain.iox2_config().map_err(|e| e.to_string())?;
    let name = NodeName::new(node_name).map_err(|e| format!("{e:?}"))?;
    let node = NodeBuilder::new()
        .name(&name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| format!("node: {e:?}"))?;
    let bell = Bell::open(&node, wake).map_err(|e| e.to_string())?;
    Ok((node, bell))
}

/// Waits (at most [`READY_TIMEOUT`]) for one helper thread's readiness report; its error, or
/// the timeout, is a setup error of `what`.
pub fn await_ready(
    ready: &Receiver<Result<(), String>>,
    what: &'static str,
) -> Result<(), NodeError> {
    match ready.recv_timeout(READY_TIMEOUT) {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(NodeError::setup(what, e)),
        Err(e) => Err(NodeError::setup(what, e)),
    }
}
