//! The launcher's own iceoryx2 participant, on a thread of its own (iceoryx2 ports are `!Send`):
//! it follows the mission status, the plan and the simulator's ground truth, rings the start
//! bell once every process is ready, and sends the operator's abort (which stops the motors)
//! when a process dies or the launcher is interrupted. The main thread talks to it through a
//! request queue and a doorbell; it reports through the launcher's event channel.

use super::Event;
use iceoryx2::prelude::*;
use lodestar_msgs::{
    GroundTruth, MissionCommand, MissionCommandKind, MissionStatus, NodeRole, Plan, topics,
};
use lodestar_node::port::{Bell, Doorbell};
use lodestar_node::{
    Domain, Flow, Inbox, Outbox, Shutdown, Stamp, topics as node_topics, waitloop,
};
use std::collections::VecDeque;
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// The doorbell the main thread rings after queueing a request.
const CONTROL: &str = "lodestar/launch/monitor";

/// What the main thread asks of the monitor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// Ring the start bell (every process is ready).
    Start,
    /// Send the operator's abort: the supervisor aborts, the motor bridge latches zero.
    Abort,
    /// Close the ports and end the thread.
    Quit,
}

/// Which topics to follow (those the graph publishes).
#[derive(Debug, Clone, Copy, Default)]
pub struct Watch {
    /// `lodestar/mission/status`.
    pub status: bool,
    /// `lodestar/sim/ground_truth`.
    pub truth: bool,
    /// `lodestar/plan/trajectory`.
    pub plan: bool,
}

/// The handle held by the main thread.
pub struct Monitor {
    queue: Arc<Mutex<VecDeque<Request>>>,
    bell: Bell,
    thread: Option<JoinHandle<()>>,
}

/// A node of the launcher in `domain` that leaves signals to the launcher.
pub fn launcher_node(domain: &Domain, name: &str) -> anyhow::Result<Node<lodestar_node::Ipc>> {
    let config = domain.iox2_config()?;
    let name = NodeName::new(name).map_err(|e| anyhow::anyhow!("node name: {e:?}"))?;
    NodeBuilder::new()
        .name(&name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<lodestar_node::Ipc>()
        .map_err(|e| anyhow::anyhow!("cannot create the launcher's iceoryx2 node: {e:?}"))
}

impl Monitor {
    /// Starts the monitor thread; it sends [`Event::MonitorReady`] once its ports are open (or
    /// [`Event::MonitorFailed`]).
    pub fn spawn(
        domain: &Domain,
        main_node: &Node<lodestar_node::Ipc>,
        watch: Watch,
        tx: Sender<Event>,
    ) -> anyhow::Result<Self> {
        let queue = Arc::new(Mutex::new(VecDeque::new()));
        let bell = Bell::open(main_node, CONTROL)?;
        let q = queue.clone();
        let domain = domain.clone();
        let thread = std::thread::Builder::new()
            .name("monitor".into())
            .spawn(move || {
                if let Err(e) = run(&domain, watch, &q, &tx) {
                    let _ = tx.send(Event::MonitorFailed(format!("{e:#}")));
                }
            })?;
        Ok(Self {
            queue,
            bell,
            thread: Some(thread),
        })
    }

    /// Queues a request and wakes the monitor.
    pub fn request(&self, r: Request) {
        self.queue.lock().expect("monitor queue").push_back(r);
        let _ = self.bell.ring();
    }

    /// Asks the monitor to quit and waits for it.
    pub fn quit(mut self) {
        self.request(Request::Quit);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn run(
    domain: &Domain,
    watch: Watch,
    queue: &Mutex<VecDeque<Request>>,
    tx: &Sender<Event>,
) -> anyhow::Result<()> {
    let node = launcher_node(domain, "launch_monitor")?;
    let control = Doorbell::open(&node, CONTROL)?;
    let start = Bell::open(&node, node_topics::LAUNCH_START)?;
    let mut command: Outbox<MissionCommand> =
        Outbox::open(&node, &topics::MISSION_COMMAND, NodeRole::Operator)?;
    let status: Option<Inbox<MissionStatus>> = watch
        .status
        .then(|| Inbox::open(&node, &topics::MISSION_STATUS))
        .transpose()?;
    let truth: Option<Inbox<GroundTruth>> = watch
        .truth
        .then(|| Inbox::open(&node, &topics::GROUND_TRUTH))
        .transpose()?;
    let plan: Option<Inbox<Plan>> = watch
        .plan
        .then(|| Inbox::open(&node, &topics::PLAN))
        .transpose()?;

    let ws = lodestar_node::WaitSet::new(&node)?;
    let err = |e| anyhow::anyhow!("waitset attach: {e:?}");
    let g_control = ws.attach_notification(control.listener()).map_err(err)?;
    for i in [
        status.as_ref().map(|i| i as &dyn lodestar_node::Waitable),
        truth.as_ref().map(|i| i as &dyn lodestar_node::Waitable),
        plan.as_ref().map(|i| i as &dyn lodestar_node::Waitable),
    ]
    .into_iter()
    .flatten()
    {
        ws.attach_notification(i).map_err(err)?;
    }
    let _ = tx.send(Event::MonitorReady);

    let mut quit = false;
    // The launcher's main thread handles the signals (sigwait): none here.
    waitloop::run::<anyhow::Error>(&node, &ws, &Shutdown::callback_only(), |id| {
        if id.has_event_from(&g_control) {
            control.take()?;
            loop {
                let r = queue.lock().expect("monitor queue").pop_front();
                match r {
                    None => break,
                    Some(Request::Start) => {
                        start.ring()?;
                    }
                    Some(Request::Abort) => {
                        let now = lodestar_msgs::monotonic_now_ns();
                        command.send(Stamp::Source(now), now, |c| {
                            c.kind = MissionCommandKind::Abort.into();
                        })?;
                    }
                    Some(Request::Quit) => quit = true,
                }
            }
        }
        // Drain every input on every wake-up (cheap; events coalesce).
        if let Some(i) = &status {
            i.for_each(|s| {
                let _ = tx.send(Event::Status(*s));
            })?;
        }
        if let Some(i) = &truth {
            i.for_each(|s| {
                let _ = tx.send(Event::Truth(*s));
            })?;
        }
        if let Some(i) = &plan {
            i.for_each(|s| {
                let _ = tx.send(Event::Plan(Box::new(*s)));
            })?;
        }
        Ok(if quit { Flow::Stop } else { Flow::Continue })
    })?;
    Ok(())
}
