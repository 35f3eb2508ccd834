//! The iceoryx2 chains: `ipc::Service` with WaitSet-attached listeners, and
//! [`FutexService`], a service variant whose events are futexes (POSIX semaphores).
//!
//! The stages do the same work as on the UDS transport (the real services', [`crate::work`])
//! and send the same samples, one per hop, so the chains differ only in transport. The
//! supervisor's two inputs (observations, commands) are two listeners in its WaitSet (`ipc`) or
//! its one inbox (the futex variants).
//!
//! # The futex service variant
//! [`FutexService`] is `iceoryx2::service::ipc::Service` with one concept swapped: its `Event`
//! is iceoryx2-cal 0.10.0's `SemaphoreShmCountingBitSet` (a process-shared `sem_t` in the
//! event's shared memory: `sem_post` / `sem_wait` are futex calls) instead of
//! `UnixDatagramShmCountingBitSet` (a `sendto` / `recv` on a Unix datagram socket). Payload,
//! connections, monitoring and the reactor are unchanged.
//!
//! What that costs, read from the 0.10.0 sources and checked by building:
//! - **No WaitSet.** `WaitSet::attach_notification` / `attach_deadline` need
//!   `SynchronousMultiplexing`, which a `Listener` only has when the cal listener is
//!   `FileDescriptorBased`; the semaphore waiter is not (`IS_FILE_DESCRIPTOR_BASED = false`).
//!   Attaching does not compile:
//!   ```compile_fail
//!   use iceoryx2::prelude::*;
//!   use lodestar_bench::iox::FutexService;
//!   fn attach(ws: &WaitSet<FutexService>, l: &iceoryx2::port::listener::Listener<FutexService>) {
//!       let _ = ws.attach_notification(l);
//!   }
//!   ```
//!   So one thread can block on exactly one futex listener: a consumer with several inputs needs
//!   **one inbox event per consumer** (every upstream notifies the consumer's inbox; the event
//!   id or the subscribers tell which input has data), which is what these chains do.
//! - **No blocking deadline.** `Listener::timed_wait` on the semaphore event is, for the
//!   monotonic clock, iceoryx2's `AdaptiveWait` loop around `sem_trywait` (spin, then
//!   `sched_yield`, then growing sleeps): polling, which the graph forbids and which collapses
//!   on 2 vCPUs. Only `blocking_wait` (`sem_wait`) blocks; it has no timeout. The graph's
//!   watchdog (zero velocity after 3 silent control periods) therefore cannot come from the
//!   listener. What to do instead: keep the fd-based `ipc` event for the watchdogged inputs
//!   (WaitSet deadlines), or write a cal `Event` of our own whose waiter calls `FUTEX_WAIT`
//!   with a relative `CLOCK_MONOTONIC` timeout (blocking, with a deadline; not written yet).
//!   Signals: without a WaitSet nothing here installs iceoryx2's SIGTERM handler, so SIGTERM
//!   kills a futex consumer outright (checked: "signal 15"; its `/dev/shm` files are left to the
//!   run's cleanup). With a handler installed, `sem_wait` returns `EINTR` whatever `SA_RESTART`
//!   says, `blocking_wait` fails with `InterruptSignal`, and the loop below ends cleanly.

use crate::config::{IoxEvent, Transport};
use crate::payload::Payload;
use crate::stage::{
    Consumers, Pacer, Recorder, Relay, STOP_SEQ, SUPERVISOR_LINKS, StageReport, StageSpec,
    announce_ready, await_go, dispatch, relay,
};
use crate::work::{SupervisorWork, WorkError, bench_scan};
use core::fmt::Debug;
use core::time::Duration;
use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use lodestar_msgs::{Header, LandmarkObservation, Scan, VelocityCommand, monotonic_now_ns};

lodestar_node::ipc_service_with_event!(
    /// `iceoryx2::service::ipc::Service` with futex (semaphore) events: see the module docs.
    FutexService,
    iceoryx2_cal::event::SemaphoreShmCountingBitSet
);

lodestar_node::ipc_service_with_event!(
    /// [`FutexService`] with our own futex event ([`crate::futex_event::FutexEvent`]), whose
    /// `Listener::timed_wait` is a `FUTEX_WAIT` with a timeout: blocking, with a deadline. Still
    /// not attachable to a WaitSet (no file descriptor), so one inbox per consumer.
    FutexTimedService,
    crate::futex_event::FutexEvent
);

/// An iceoryx2 setup step failed (the message names it).
#[derive(Debug, Clone, thiserror::Error)]
#[error("iceoryx2 {step}: {detail}")]
pub struct IoxError {
    /// What was being done.
    pub step: &'static str,
    /// The iceoryx2 error, printed.
    pub detail: String,
}

impl From<WorkError> for IoxError {
    fn from(e: WorkError) -> Self {
        IoxError {
            step: "stage work",
            detail: e.to_string(),
        }
    }
}

fn err<E: Debug>(step: &'static str) -> impl FnOnce(E) -> IoxError {
    move |e| IoxError {
        step,
        detail: format!("{e:?}"),
    }
}

/// The iceoryx2 config of a run: its own prefix and root path (`dir`).
pub fn run_config(prefix: &str, dir: &std::path::Path) -> Result<Config, IoxError> {
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(prefix.as_bytes()).map_err(err("prefix"))?;
    let mut root = dir.display().to_string();
    if !root.ends_with('/') {
        root.push('/');
    }
    cfg.global
        .set_root_path(&Path::new(root.as_bytes()).map_err(err("root path"))?);
    Ok(cfg)
}

/// Runs this process's stage of an iceoryx2 chain.
pub fn run_stage(spec: &StageSpec) -> Result<StageReport, IoxError> {
    let cfg = run_config(&spec.prefix, &spec.dir)?;
    match spec.transport {
        Transport::Iceoryx2 {
            event: IoxEvent::UnixDatagram,
            ..
        } => run_on::<ipc::Service>(spec, &cfg),
        Transport::Iceoryx2 {
            event: IoxEvent::Semaphore,
            ..
        } => run_on::<FutexService>(spec, &cfg),
        Transport::Iceoryx2 {
            event: IoxEvent::FutexTimed,
            ..
        } => run_on::<FutexTimedService>(spec, &cfg),
        Transport::UdsBincode => Err(IoxError {
            step: "transport",
            detail: "not an iceoryx2 transport".into(),
        }),
    }
}

/// Deadline of the WaitSet attachment (the watchdog the graph uses; generous here).
const DEADLINE: Duration = Duration::from_secs(1);

fn event_id_max(spec: &StageSpec) -> usize {
    match spec.transport {
        Transport::Iceoryx2 {
            event_id_max_value, ..
        } => event_id_max_value,
        Transport::UdsBincode => 0,
    }
}

fn inbox_events(spec: &StageSpec) -> bool {
    matches!(
        spec.transport,
        Transport::Iceoryx2 {
            event: IoxEvent::Semaphore | IoxEvent::FutexTimed,
            ..
        }
    )
}

/// The event service a consumer listens on: the link's (one per topic) or the consumer's own
/// inbox (one per consumer).
fn event_name(spec: &StageSpec, link: usize, consumer: (usize, usize)) -> String {
    if inbox_events(spec) {
        format!(
            "bench/inbox/{}",
            crate::stage::stage_name(spec.hops, consumer.0, consumer.1)
        )
    } else {
        format!("bench/link{link}")
    }
}

fn open_pubsub<S: Service, T: Payload>(
    node: &Node<S>,
    spec: &StageSpec,
    link: usize,
) -> Result<publish_subscribe::PortFactory<S, T, ()>, IoxError> {
    let name = ServiceName::new(&format!("bench/link{link}")).map_err(err("service name"))?;
    node.service_builder(&name)
        .publish_subscribe::<T>()
        .history_size(0)
        .subscriber_max_buffer_size(spec.buffer)
        .subscriber_max_borrowed_samples(2)
        .enable_safe_overflow(true)
        .max_publishers(1)
        .max_subscribers(8)
        .max_nodes(16)
        .open_or_create()
        .map_err(err("publish-subscribe service"))
}

fn open_event<S: Service>(
    node: &Node<S>,
    spec: &StageSpec,
    name: &str,
) -> Result<event::PortFactory<S>, IoxError> {
    let name = ServiceName::new(name).map_err(err("event name"))?;
    node.service_builder(&name)
        .event()
        .event_id_max_value(event_id_max(spec))
        .max_notifiers(8)
        .max_listeners(8)
        .max_nodes(16)
        .open_or_create()
        .map_err(err("event service"))
}

/// A producer's ports: the publisher and one notifier per event service to ring.
struct Out<S: Service, T: Payload> {
    publisher: Publisher<S, T, ()>,
    notifiers: Vec<Notifier<S>>,
    // Keep the service factories alive for as long as the ports.
    _services: (
        publish_subscribe::PortFactory<S, T, ()>,
        Vec<event::PortFactory<S>>,
    ),
    sent: u64,
}

impl<S: Service, T: Payload> Out<S, T> {
    fn open(node: &Node<S>, spec: &StageSpec, link: usize) -> Result<Self, IoxError> {
        let pubsub = open_pubsub::<S, T>(node, spec, link)?;
        let publisher = pubsub
            .publisher_builder()
            .create()
            .map_err(err("publisher"))?;
        let mut names: Vec<String> = spec
            .consumers_of(link)
            .into_iter()
            .map(|c| event_name(spec, link, c))
            .collect();
        names.dedup();
        let mut events = Vec::new();
        let mut notifiers = Vec::new();
        for n in &names {
            let ev = open_event(node, spec, n)?;
            notifiers.push(ev.notifier_builder().create().map_err(err("notifier"))?);
            events.push(ev);
        }
        Ok(Self {
            publisher,
            notifiers,
            _services: (pubsub, events),
            sent: 0,
        })
    }

    /// Loans a zeroed sample, lets `fill` write it (the stamp last), sends it and rings.
    fn send_with(&mut self, fill: impl FnOnce(&mut T)) -> Result<(), IoxError> {
        let mut s = T::loan_zeroed(&self.publisher).map_err(err("loan"))?;
        fill(s.payload_mut());
        let stop = s.payload().header().seq == STOP_SEQ;
        s.send().map_err(err("send"))?;
        for n in &self.notifiers {
            n.notify().map_err(err("notify"))?;
        }
        if !stop {
            self.sent += 1;
        }
        Ok(())
    }
}

/// A consumer's ports for one input: the subscriber and, unless another input's listener
/// wakes it (one inbox per consumer), a listener.
struct In<S: Service, T: Payload> {
    subscriber: Subscriber<S, T, ()>,
    listener: Option<Listener<S>>,
    _services: (
        publish_subscribe::PortFactory<S, T, ()>,
        event::PortFactory<S>,
    ),
}

impl<S: Service, T: Payload> In<S, T> {
    fn open(node: &Node<S>, spec: &StageSpec, link: usize, listen: bool) -> Result<Self, IoxError> {
        let pubsub = open_pubsub::<S, T>(node, spec, link)?;
        let ev = open_event(
            node,
            spec,
            &event_name(spec, link, (spec.index, spec.branch)),
        )?;
        let subscriber = pubsub
            .subscriber_builder()
            .create()
            .map_err(err("subscriber"))?;
        let listener = if listen {
            Some(ev.listener_builder().create().map_err(err("listener"))?)
        } else {
            None
        };
        Ok(Self {
            subscriber,
            listener,
            _services: (pubsub, ev),
        })
    }

    /// Consumes the listener's pending notifications.
    fn drain_events(&self) -> Result<(), IoxError> {
        if let Some(l) = &self.listener {
            l.try_wait(|_| {}).map_err(err("listener try_wait"))?;
        }
        Ok(())
    }

    /// Receives every buffered sample (stamping its receipt); `on` says whether it was the
    /// stop marker.
    fn receive_all(
        &self,
        mut on: impl FnMut(&T, u64) -> Result<bool, IoxError>,
    ) -> Result<Drained, IoxError> {
        let mut d = Drained::default();
        while let Some(s) = self.subscriber.receive().map_err(err("receive"))? {
            let now = monotonic_now_ns();
            d.stop |= on(s.payload(), now)?;
            d.samples += 1;
        }
        Ok(d)
    }

    /// Drains the listener, then every buffered sample.
    fn drain(
        &self,
        on: impl FnMut(&T, u64) -> Result<bool, IoxError>,
    ) -> Result<Drained, IoxError> {
        self.drain_events()?;
        self.receive_all(on)
    }

    fn listener(&self) -> Result<&Listener<S>, IoxError> {
        self.listener.as_ref().ok_or_else(|| IoxError {
            step: "stage",
            detail: "an input without a listener".into(),
        })
    }
}

/// What one drain found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Drained {
    /// Samples received.
    pub samples: u64,
    /// The stop marker was among them.
    pub stop: bool,
}

fn node_of<S: Service>(spec: &StageSpec, cfg: &Config) -> Result<Node<S>, IoxError> {
    let name = NodeName::new(&spec.name()).map_err(err("node name"))?;
    NodeBuilder::new()
        .name(&name)
        .config(cfg)
        .create::<S>()
        .map_err(err("node"))
}

fn run_on<S: ChainService>(spec: &StageSpec, cfg: &Config) -> Result<StageReport, IoxError> {
    let node = node_of::<S>(spec, cfg)?;
    if spec.is_source() {
        return source::<S>(&node, spec);
    }
    dispatch(spec, Iox { node: &node, spec })
}

/// The iceoryx2 consumer loops of one stage.
struct Iox<'a, S: Service> {
    node: &'a Node<S>,
    spec: &'a StageSpec,
}

impl<S: ChainService> Consumers for Iox<'_, S> {
    type Error = IoxError;

    fn relay<I: Payload, O: Payload, W: Relay<I, O>>(
        self,
        work: W,
    ) -> Result<StageReport, IoxError> {
        relay_stage::<S, I, O, W>(self.node, self.spec, work)
    }

    fn sink<I: Payload>(self) -> Result<StageReport, IoxError> {
        sink_stage::<S, I>(self.node, self.spec)
    }

    fn supervisor(self) -> Result<StageReport, IoxError> {
        supervisor::<S>(self.node, self.spec)
    }
}

fn source<S: Service>(node: &Node<S>, spec: &StageSpec) -> Result<StageReport, IoxError> {
    let mut out = Out::<S, Scan>::open(node, spec, 0)?;
    // The bench source's sweep, copied into every loan as `lodestar-scan` does.
    let template = bench_scan(spec.beams);
    announce_ready().map_err(err("ready"))?;
    await_go().map_err(err("go"))?;
    let mut pacer = Pacer::start(spec.rate_hz).map_err(err("pacing timer"))?;
    for seq in 0..spec.samples {
        pacer.wait().map_err(err("pacing timer"))?;
        out.send_with(|s| {
            *s = *template;
            let now = monotonic_now_ns();
            s.header = Header::source(seq, spec.role(), now, now);
        })?;
    }
    out.send_with(|s| {
        let now = monotonic_now_ns();
        s.header = Header::source(STOP_SEQ, spec.role(), now, now);
    })?;
    let report = StageReport {
        name: spec.name(),
        sent: out.sent,
        in_order: true,
        stamps_monotonic: true,
        ..StageReport::default()
    };
    crate::stage::finish(spec, report).map_err(err("done"))
}

fn input_link(spec: &StageSpec) -> Result<usize, IoxError> {
    spec.input_link().ok_or_else(|| IoxError {
        step: "stage",
        detail: "a consumer without input".into(),
    })
}

/// A relay reading `I`, doing the service's work `W`, writing `O`.
fn relay_stage<S: ChainService, I: Payload, O: Payload, W: Relay<I, O>>(
    node: &Node<S>,
    spec: &StageSpec,
    mut work: W,
) -> Result<StageReport, IoxError> {
    let input = In::<S, I>::open(node, spec, input_link(spec)?, true)?;
    let mut output = Out::<S, O>::open(node, spec, spec.index)?;
    let mut seq = 0u64;
    let role = spec.role();
    let mut on_sample = |s: &I, _now: u64| -> Result<bool, IoxError> {
        let stop = s.header().seq == STOP_SEQ;
        // The synthetic transports do not stamp their wake-ups: no split.
        output.send_with(|o| relay(&mut work, s, o, seq, role, 0))?;
        seq += 1;
        Ok(stop)
    };
    announce_ready().map_err(err("ready"))?;
    let lost = S::wait_loop(&[input.listener()?], &mut || input.drain(&mut on_sample))?;
    let sent = output.sent;
    let report = StageReport {
        name: spec.name(),
        sent,
        received: sent,
        in_order: true,
        stamps_monotonic: true,
        lost_wakeups: lost,
        ..StageReport::default()
    };
    crate::stage::finish(spec, report).map_err(err("done"))
}

/// A sink reading `I`: it records every sample.
fn sink_stage<S: ChainService, I: Payload>(
    node: &Node<S>,
    spec: &StageSpec,
) -> Result<StageReport, IoxError> {
    let input = In::<S, I>::open(node, spec, input_link(spec)?, true)?;
    let capacity = usize::try_from(spec.samples)
        .unwrap_or(usize::MAX)
        .min(1 << 24);
    let mut rec = Recorder::new(spec.name(), capacity);
    let mut on_sample =
        |s: &I, now: u64| -> Result<bool, IoxError> { Ok(rec.record(s.header(), now, 0)) };
    announce_ready().map_err(err("ready"))?;
    let lost = S::wait_loop(&[input.listener()?], &mut || input.drain(&mut on_sample))?;
    let mut report = rec.finish(&spec.record_path()).map_err(err("records"))?;
    report.lost_wakeups = lost;
    crate::stage::finish(spec, report).map_err(err("done"))
}

/// The supervisor: the observations and the commands, woken by either (two listeners in the
/// WaitSet, or its one inbox), the supervisor's state machine on each; ends once the stop
/// marker came on both.
fn supervisor<S: ChainService>(node: &Node<S>, spec: &StageSpec) -> Result<StageReport, IoxError> {
    let [obs_link, cmd_link] = SUPERVISOR_LINKS;
    let observations = In::<S, LandmarkObservation>::open(node, spec, obs_link, true)?;
    // One inbox per consumer: the observations' listener is woken by the commands too.
    let commands = In::<S, VelocityCommand>::open(node, spec, cmd_link, !inbox_events(spec))?;
    let mut work = SupervisorWork::new()?;
    let mut stopped = [false; 2];
    let mut received = 0u64;
    let mut on_wake = || -> Result<Drained, IoxError> {
        observations.drain_events()?;
        commands.drain_events()?;
        // Observations first (the graph's supervisor drains them before the commands).
        let o = observations.receive_all(|s, _| {
            let stop = s.header.seq == STOP_SEQ;
            if !stop {
                work.on_observation(s);
            }
            Ok(stop)
        })?;
        let c = commands.receive_all(|s, _| {
            let stop = s.header.seq == STOP_SEQ;
            if !stop {
                work.on_command(s);
            }
            Ok(stop)
        })?;
        stopped[0] |= o.stop;
        stopped[1] |= c.stop;
        let samples = o.samples + c.samples;
        received += samples - u64::from(o.stop) - u64::from(c.stop);
        Ok(Drained {
            samples,
            stop: stopped[0] && stopped[1],
        })
    };
    announce_ready().map_err(err("ready"))?;
    let mut listeners = vec![observations.listener()?];
    if let Some(l) = &commands.listener {
        listeners.push(l);
    }
    let lost = S::wait_loop(&listeners, &mut on_wake)?;
    let report = StageReport {
        name: spec.name(),
        received,
        in_order: true,
        stamps_monotonic: true,
        lost_wakeups: lost,
        ..StageReport::default()
    };
    crate::stage::finish(spec, report).map_err(err("done"))
}

/// How a chain's consumer blocks on its listener, per service variant.
pub trait ChainService: Service {
    /// Blocks for wake-ups of `listeners` and calls `on_wake` (a drain of every input) after
    /// each until it finds the stop marker, a signal arrives, or an error. Returns the number of
    /// **lost wake-ups**: drains that were not woken by a listener (a missed deadline) and still
    /// found samples.
    fn wait_loop(
        listeners: &[&Listener<Self>],
        on_wake: &mut dyn FnMut() -> Result<Drained, IoxError>,
    ) -> Result<u64, IoxError>;
}

impl ChainService for ipc::Service {
    /// The graph's pattern: the listeners in a WaitSet, each with a deadline (the watchdog).
    ///
    /// A missed deadline drains too: iceoryx2 0.10.0's event can lose a wake-up for a WaitSet
    /// (see the crate README), and then only the deadline brings the samples in.
    fn wait_loop(
        listeners: &[&Listener<Self>],
        on_wake: &mut dyn FnMut() -> Result<Drained, IoxError>,
    ) -> Result<u64, IoxError> {
        let ws = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(err("waitset"))?;
        let guards = listeners
            .iter()
            .map(|l| ws.attach_deadline(*l, DEADLINE))
            .collect::<Result<Vec<_>, _>>()
            .map_err(err("waitset attach"))?;
        let mut failure = None;
        let mut lost = 0u64;
        let result = ws.wait_and_process(|id| {
            let woken = guards.iter().any(|g| id.has_event_from(g));
            // A missed deadline (no wake-up for DEADLINE) is the watchdog; drain anyway.
            if woken || guards.iter().any(|g| id.has_missed_deadline(g)) {
                match on_wake() {
                    Ok(d) => {
                        if !woken && d.samples > 0 {
                            lost += 1;
                        }
                        if d.stop {
                            return CallbackProgression::Stop;
                        }
                    }
                    Err(e) => {
                        failure = Some(e);
                        return CallbackProgression::Stop;
                    }
                }
            }
            CallbackProgression::Continue
        });
        if let Some(e) = failure {
            return Err(e);
        }
        result.map(|_| lost).map_err(err("waitset wait"))
    }
}

impl ChainService for FutexTimedService {
    /// `timed_wait(DEADLINE)`: blocks in `FUTEX_WAIT` until a notification or the deadline; a
    /// wait that ends with nothing is the watchdog's "stale input" (the graph would command
    /// zero velocity there). A drain that finds samples although the wait timed out counts as
    /// a lost wake-up.
    fn wait_loop(
        listeners: &[&Listener<Self>],
        on_wake: &mut dyn FnMut() -> Result<Drained, IoxError>,
    ) -> Result<u64, IoxError> {
        let listener = one_inbox(listeners)?;
        let mut lost = 0u64;
        loop {
            let mut woken = false;
            if let Err(e) = listener.timed_wait(|_| woken = true, DEADLINE) {
                if e == iceoryx2::port::listener::ListenerWaitError::InterruptSignal {
                    return Ok(lost);
                }
                return Err(err("timed_wait")(e));
            }
            let d = on_wake()?;
            if !woken && d.samples > 0 {
                lost += 1;
            }
            if d.stop {
                return Ok(lost);
            }
        }
    }
}

impl ChainService for FutexService {
    /// `blocking_wait` (`sem_wait`): the only blocking wait a futex listener has; no deadline.
    fn wait_loop(
        listeners: &[&Listener<Self>],
        on_wake: &mut dyn FnMut() -> Result<Drained, IoxError>,
    ) -> Result<u64, IoxError> {
        let listener = one_inbox(listeners)?;
        loop {
            if let Err(e) = listener.blocking_wait(|_| {}) {
                // SIGTERM / SIGINT interrupt sem_wait: end like a WaitSet would.
                if e == iceoryx2::port::listener::ListenerWaitError::InterruptSignal {
                    return Ok(0);
                }
                return Err(err("blocking_wait")(e));
            }
            if on_wake()?.stop {
                return Ok(0);
            }
        }
    }
}

/// The one listener (inbox) of a futex consumer: it cannot wait on more.
fn one_inbox<'a, S: Service>(listeners: &[&'a Listener<S>]) -> Result<&'a Listener<S>, IoxError> {
    match listeners {
        [l] => Ok(*l),
        _ => Err(IoxError {
            step: "wait",
            detail: format!(
                "a futex listener waits alone: {} listeners given",
                listeners.len()
            ),
        }),
    }
}
