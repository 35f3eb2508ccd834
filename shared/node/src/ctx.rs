//! The context of one process: its environment, its iceoryx2 node in the run's domain, its clock.

use crate::clock::RunClock;
use crate::env::{NodeEnv, signal_ready};
use crate::error::NodeError;
use crate::port::{Inbox, Outbox, Reader};
use crate::waitloop::WaitSet;
use crate::wake::Ipc;
use iceoryx2::prelude::*;
use lodestar_msgs::{NodeRole, Sample, Topic};

/// One process's runtime context.
pub struct Ctx {
    /// What the launcher handed over.
    pub env: NodeEnv,
    /// The iceoryx2 node (name = process id), in the run's domain.
    pub node: Node<Ipc>,
    /// Monotonic in real time, simulated in lockstep.
    pub clock: RunClock,
}

impl Ctx {
    /// Creates the node of process `env.id` in `env.domain`. Dead nodes of the domain (a crashed
    /// predecessor) are cleaned on creation.
    pub fn new(env: NodeEnv) -> Result<Self, NodeError> {
        let config = env.domain.iox2_config()?;
        let name = NodeName::new(&env.id).map_err(|e| NodeError::setup("node name", e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            // Signals are lodestar's own (`waitloop::run`), never iceoryx2's handler.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| NodeError::setup("node", e))?;
        let clock = RunClock::for_run(env.lockstep);
        Ok(Self { env, node, clock })
    }

    /// The process id.
    pub fn id(&self) -> &str {
        &self.env.id
    }

    /// Opens `topic` for publishing as `role`.
    pub fn publish<T: Sample>(
        &self,
        topic: &Topic<T>,
        role: NodeRole,
    ) -> Result<Outbox<T>, NodeError> {
        // Work stamps need real time: a lockstep run's stamps are simulated.
        let real = matches!(self.clock, RunClock::Monotonic(_));
        Ok(Outbox::open(&self.node, topic, role)?.with_work_stamps(real))
    }

    /// Opens `topic` for receiving.
    pub fn subscribe<T: Sample>(&self, topic: &Topic<T>) -> Result<Inbox<T>, NodeError> {
        Inbox::open(&self.node, topic)
    }

    /// Opens `topic` for reading on other inputs' wake-ups (no listener: never woken by it).
    pub fn read<T: Sample>(&self, topic: &Topic<T>) -> Result<Reader<T>, NodeError> {
        Reader::open(&self.node, topic)
    }

    /// A wait set for this thread's inputs (see [`crate::waitloop`]).
    pub fn waitset<'a>(&self) -> Result<WaitSet<'a>, NodeError> {
        WaitSet::new(&self.node)
    }

    /// The readiness handshake: tells the launcher this process's ports are open.
    pub fn ready(&self) -> Result<(), NodeError> {
        tracing::debug!(id = %self.env.id, "ready");
        signal_ready()
    }
}
