//! The one blocking loop of every process.
//!
//! Attach each input's listener to the WaitSet — with `attach_deadline` where staleness matters
//! (the watchdog: the callback sees `has_missed_deadline` when no event came for that long) — and
//! hand the WaitSet to [`run`]. On each wake-up the callback drains the woken listener and then
//! its subscriber. SIGINT and SIGTERM end the loop ([`LoopExit::Signal`]); so does a ring on the
//! optional [`Shutdown`] event (tests stop a service in a thread with it). No sleeps, no polling.

use crate::error::NodeError;
use crate::port::Doorbell;
use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSetAttachmentId, WaitSetRunResult};

/// What the callback wants next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep waiting.
    Continue,
    /// Leave the loop ([`LoopExit::Stopped`]).
    Stop,
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopExit {
    /// SIGINT.
    Interrupt,
    /// SIGTERM.
    Terminate,
    /// The callback returned [`Flow::Stop`].
    Stopped,
    /// The [`Shutdown`] event rang.
    Shutdown,
}

/// How a process is told to stop besides signals: optionally, an event service to listen to.
#[derive(Debug, Clone, Default)]
pub struct Shutdown {
    event: Option<String>,
}

impl Shutdown {
    /// Signals only (SIGINT, SIGTERM): what a process started by the launcher uses.
    pub fn signals() -> Self {
        Self { event: None }
    }

    /// Signals, or a notification on event service `name` (opened on the process's own node).
    pub fn on_event(name: &str) -> Self {
        Self {
            event: Some(name.to_string()),
        }
    }
}

/// Runs the blocking loop on `ws` until a signal, the shutdown event, [`Flow::Stop`] or an error.
pub fn run<E>(
    node: &Node<ipc::Service>,
    ws: &WaitSet<ipc::Service>,
    shutdown: &Shutdown,
    mut on_wake: impl FnMut(WaitSetAttachmentId<ipc::Service>) -> Result<Flow, E>,
) -> Result<LoopExit, E>
where
    E: From<NodeError>,
{
    let bell = match &shutdown.event {
        Some(name) => Some(Doorbell::open(node, name)?),
        None => None,
    };
    let guard = match &bell {
        Some(b) => Some(
            ws.attach_notification(b.listener())
                .map_err(|e| NodeError::setup("waitset attachment (shutdown)", e))?,
        ),
        None => None,
    };
    let mut error: Option<E> = None;
    let mut shut = false;
    let result = ws.wait_and_process(|id| {
        if let (Some(g), Some(b)) = (&guard, &bell)
            && id.has_event_from(g)
        {
            let _ = b.take();
            shut = true;
            return CallbackProgression::Stop;
        }
        match on_wake(id) {
            Ok(Flow::Continue) => CallbackProgression::Continue,
            Ok(Flow::Stop) => CallbackProgression::Stop,
            Err(e) => {
                error = Some(e);
                CallbackProgression::Stop
            }
        }
    });
    if let Some(e) = error {
        return Err(e);
    }
    match result {
        Ok(WaitSetRunResult::Interrupt) => Ok(LoopExit::Interrupt),
        Ok(WaitSetRunResult::TerminationRequest) => Ok(LoopExit::Terminate),
        Ok(WaitSetRunResult::StopRequest) if shut => Ok(LoopExit::Shutdown),
        Ok(_) => Ok(LoopExit::Stopped),
        Err(e) => Err(NodeError::Wait(format!("{e:?}")).into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::port::{Bell, Stamp};
    use crate::{Ctx, NodeEnv};
    use lodestar_msgs::{NodeRole, VelocityCommand, topics};
    use std::time::Duration;

    /// Two nodes in threads, one fresh domain: samples flow with their header, the deadline
    /// watchdog fires when the producer goes quiet, the shutdown event ends the loop.
    #[test]
    fn samples_flow_deadline_fires_shutdown_stops() {
        let env = NodeEnv::standalone("consumer");
        let domain = env.domain.clone();
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let consumer = std::thread::spawn(move || {
            let ctx = Ctx::new(env).unwrap();
            let inbox = ctx.subscribe(&topics::COMMAND).unwrap();
            let ws = ctx.waitset().unwrap();
            let g = ws
                .attach_deadline(inbox.listener(), Duration::from_millis(100))
                .unwrap();
            tx.send(()).unwrap();
            let mut seqs = Vec::new();
            let mut missed = 0;
            let exit = run::<NodeError>(&ctx.node, &ws, &Shutdown::on_event("test/stop"), |id| {
                if id.has_missed_deadline(&g) {
                    missed += 1;
                } else if id.has_event_from(&g) {
                    inbox.for_each(|c: &VelocityCommand| seqs.push((c.header.seq, c.v_m_s)))?;
                }
                Ok(Flow::Continue)
            })
            .unwrap();
            (exit, seqs, missed)
        });
        rx.recv().unwrap();
        let mut penv = NodeEnv::standalone("producer");
        penv.domain = domain.clone();
        let pctx = Ctx::new(penv).unwrap();
        let mut out = pctx.publish(&topics::COMMAND, NodeRole::Control).unwrap();
        let stop = Bell::open(&pctx.node, "test/stop").unwrap();
        for i in 0..3 {
            let h = out
                .send(Stamp::Source(100 + i), 200 + i, |c| c.v_m_s = i as f64)
                .unwrap();
            assert_eq!(h.seq, i);
            std::thread::sleep(Duration::from_millis(5)); // test pacing only
        }
        std::thread::sleep(Duration::from_millis(350)); // quiet: the deadline must fire
        stop.ring().unwrap();
        let (exit, seqs, missed) = consumer.join().unwrap();
        assert_eq!(exit, LoopExit::Shutdown);
        assert_eq!(seqs, vec![(0, 0.0), (1, 1.0), (2, 2.0)]);
        assert!(
            missed >= 2,
            "deadline fired {missed} times in 350 ms of silence"
        );
        drop(out);
        drop(stop);
        drop(pctx);
        domain.remove_all();
        assert!(domain.shm_files().is_empty());
    }
}
