//! The one blocking loop of every process, and its [`WaitSet`].
//!
//! Attach each input (an [`crate::Inbox`], a [`crate::Doorbell`]'s listener) to the
//! [`WaitSet`] — with [`WaitSet::attach_deadline`] where staleness matters (the watchdog: the
//! callback sees [`AttachmentId::has_missed_deadline`] when no event came for that long),
//! [`WaitSet::attach_interval`] for a periodic tick — and hand it to [`run`]. On each wake-up
//! the callback is called once per attachment that has something (an event, a missed deadline,
//! a due tick) and drains that input's subscriber. SIGINT and SIGTERM end the loop
//! ([`LoopExit::Interrupt`], [`LoopExit::Terminate`]); so does a ring on the optional
//! [`Shutdown`] event (tests stop a service in a thread with it). No sleeps, no polling.
//!
//! # Mechanism
//! The thread blocks in one `FUTEX_WAIT` on its wake word ([`crate::wake`]), which every
//! notifier of every attached input bumps, with the time to the nearest deadline or tick as
//! the timeout. Woken, it takes the wake-ups and the mask of the inputs notified since, then
//! calls back: an inbox whose bit is set at once (its outboxes ring it directly,
//! [`crate::direct`]: the bit is the event), a listener whose bit is set once it took its events
//! without blocking (a few atomic operations, no syscall). The first pass calls every inbox back
//! and checks every listener: samples may predate the loop. Because the wake-ups are taken
//! *before* the inputs are checked, a notify that lands during the check or the callbacks makes
//! the next wait return at once: no wake-up is lost, and events coalesce (never assume one
//! wake-up per sample).
//!
//! The same attachment API as iceoryx2's WaitSet (which needs file-descriptor events:
//! [`crate::wake::Ipc`]'s are futexes), with the same deadline and interval semantics: a
//! deadline restarts at every event and is reported once per period without one; an interval
//! is reported once whenever one or more of its periods elapsed.

use crate::error::NodeError;
use crate::port::Doorbell;
use crate::sys::{self, SignalWake};
use crate::wake::{Ipc, Wake, thread_wake};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use std::cell::{Cell, RefCell};
use std::sync::Arc;
use std::time::Duration;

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

/// How a process is told to stop besides [`Flow::Stop`]: termination signals, and optionally an
/// event service to listen to.
#[derive(Debug, Clone)]
pub struct Shutdown {
    signals: bool,
    event: Option<String>,
}

impl Default for Shutdown {
    fn default() -> Self {
        Self::signals()
    }
}

impl Shutdown {
    /// SIGINT and SIGTERM: what a process started by the launcher uses. [`run`] installs
    /// lodestar's termination handler ([`sys::install_termination_handler`]); it stays installed
    /// and the signal stays recorded, so a later loop of the process returns at once (a process
    /// asked to stop stays asked; in a test binary that runs services in threads, Ctrl-C ends
    /// the loops rather than the binary).
    pub fn signals() -> Self {
        Self {
            signals: true,
            event: None,
        }
    }

    /// Signals, or a notification on event service `name` (opened on the process's own node).
    pub fn on_event(name: &str) -> Self {
        Self {
            signals: true,
            event: Some(name.to_string()),
        }
    }

    /// Neither: only the callback's [`Flow::Stop`] ends the loop, and signals are left to their
    /// current disposition (a helper thread of a process that handles signals itself, such as
    /// the launcher's monitor).
    pub fn callback_only() -> Self {
        Self {
            signals: false,
            event: None,
        }
    }
}

/// Where an input's wake-ups come from.
#[derive(Clone, Copy)]
pub enum Source<'a> {
    /// An iceoryx2 listener of [`Ipc`] (a bell's, or a raw subscriber's): on its bit the loop
    /// takes its events (`try_wait`) and calls back if there were any.
    Listener(&'a Listener<Ipc>),
    /// A slot of the thread's wake word that is rung directly (an [`crate::Inbox`], see
    /// [`crate::direct`]), by its [`crate::wake::WakeSlot`] id: its bit is the event.
    Slot(u128),
}

/// What a [`WaitSet`] can wait on.
pub trait Waitable {
    /// Where its wake-ups come from.
    fn source(&self) -> Source<'_>;
}

impl Waitable for Listener<Ipc> {
    fn source(&self) -> Source<'_> {
        Source::Listener(self)
    }
}

/// What an attachment waits for; an input's with its bit of the wake word's `ready` mask (all
/// bits: checked on every wake-up).
enum Kind<'a> {
    Notification(Source<'a>, u64),
    Deadline(Source<'a>, Duration, u64),
    Interval(Duration),
}

/// The inputs of one waiting thread: listeners (plain or with a deadline) and intervals.
/// Attach everything before [`run`], which holds the attachments while it runs.
pub struct WaitSet<'a> {
    wake: Arc<Wake>,
    attachments: RefCell<Vec<Kind<'a>>>,
}

/// An attachment of a [`WaitSet`]; compare the [`AttachmentId`]s the callback gets with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Guard {
    index: usize,
}

/// What woke the callback: one attachment, with an event (or a due tick) or a missed deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AttachmentId {
    index: usize,
    missed: bool,
}

impl AttachmentId {
    /// An event on `g`'s listener, or `g`'s interval elapsed.
    pub fn has_event_from(&self, g: &Guard) -> bool {
        self.index == g.index && !self.missed
    }

    /// No event on `g`'s listener for its deadline.
    pub fn has_missed_deadline(&self, g: &Guard) -> bool {
        self.index == g.index && self.missed
    }
}

/// Attaching failed (an interval or deadline of zero).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct AttachError(&'static str);

impl<'a> WaitSet<'a> {
    /// A wait set for the calling thread's listeners in `node`'s domain. Listeners must have
    /// been created by this thread ([`crate::wake`]).
    pub fn new(node: &Node<Ipc>) -> Result<Self, NodeError> {
        let prefix = crate::port::prefix_of(node)?;
        let wake = thread_wake(&prefix).map_err(|e| NodeError::setup("waitset (wake word)", e))?;
        Ok(Self {
            wake,
            attachments: RefCell::new(Vec::new()),
        })
    }

    /// An input's bit of the wake word's `ready` mask; all bits for an input that joined
    /// another wake word (made by another thread: then it is checked, or called back, on every
    /// wake-up, and its notifications wake that thread, see [`crate::wake`]).
    fn mask_of(&self, source: Source<'_>) -> u64 {
        let id = match source {
            Source::Listener(l) => l.id().value(),
            Source::Slot(id) => id,
        };
        self.wake.mask_of(id).unwrap_or(u64::MAX)
    }

    fn push(&self, k: Kind<'a>) -> Guard {
        let mut a = self.attachments.borrow_mut();
        a.push(k);
        Guard { index: a.len() - 1 }
    }

    /// Calls back with [`AttachmentId::has_event_from`] when `input` (an [`crate::Inbox`], a
    /// listener) is notified.
    pub fn attach_notification<W: Waitable + ?Sized>(
        &self,
        input: &'a W,
    ) -> Result<Guard, AttachError> {
        let source = input.source();
        Ok(self.push(Kind::Notification(source, self.mask_of(source))))
    }

    /// Like [`WaitSet::attach_notification`], and with [`AttachmentId::has_missed_deadline`]
    /// when `deadline` passed without a notification (then again every `deadline`).
    pub fn attach_deadline<W: Waitable + ?Sized>(
        &self,
        input: &'a W,
        deadline: Duration,
    ) -> Result<Guard, AttachError> {
        if deadline.is_zero() {
            return Err(AttachError("a deadline must be longer than zero"));
        }
        let source = input.source();
        Ok(self.push(Kind::Deadline(source, deadline, self.mask_of(source))))
    }

    /// Calls back with [`AttachmentId::has_event_from`] every `period` (once when several
    /// elapsed since the last call: ticks do not pile up).
    pub fn attach_interval(&self, period: Duration) -> Result<Guard, AttachError> {
        if period.is_zero() {
            return Err(AttachError("an interval must be longer than zero"));
        }
        Ok(self.push(Kind::Interval(period)))
    }

    /// The number of attachments.
    pub fn len(&self) -> usize {
        self.attachments.borrow().len()
    }

    /// Whether nothing is attached.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// `d` in nanoseconds (saturated).
fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// The next grid point `start + k·period` after `now` (k ≥ 1), `CLOCK_MONOTONIC` ns.
fn next_on_grid(start: u64, period: Duration, now: u64) -> u64 {
    let behind = now.saturating_sub(start);
    let p = nanos(period).max(1);
    let k = behind / p + 1;
    start.saturating_add(k.saturating_mul(p))
}

thread_local! {
    /// When this thread's [`run`] last woke (`CLOCK_MONOTONIC` ns; 0: never).
    static WOKE_NS: Cell<u64> = const { Cell::new(0) };
}

/// When the calling thread's wait loop ([`run`]) last woke, `CLOCK_MONOTONIC` nanoseconds (0
/// outside a loop): the start of its work on what it woke for. [`crate::Outbox::send`] stamps a
/// derived sample's hop with the time since ([`lodestar_msgs::Hop::work_ns`]), so that a
/// hop's latency splits into the transport's part (publish → the consumer's wake-up) and the
/// consumer's own work. A sink reads it to stamp its own share.
pub fn woke_ns() -> u64 {
    WOKE_NS.with(Cell::get)
}

/// Runs the blocking loop on `ws` until a signal, the shutdown event, [`Flow::Stop`] or an error.
pub fn run<E>(
    node: &Node<Ipc>,
    ws: &WaitSet<'_>,
    shutdown: &Shutdown,
    mut on_wake: impl FnMut(AttachmentId) -> Result<Flow, E>,
) -> Result<LoopExit, E>
where
    E: From<NodeError>,
{
    let bell = match &shutdown.event {
        Some(name) => Some(Doorbell::open(node, name)?),
        None => None,
    };
    let _signal_wake = if shutdown.signals {
        sys::install_termination_handler()
            .map_err(|e| NodeError::setup("termination signal handler", e))?;
        Some(
            SignalWake::register(ws.wake.word())
                .ok_or_else(|| NodeError::setup("termination signal handler", "no free slot"))?,
        )
    } else {
        None
    };
    let attachments = ws.attachments.borrow();
    let start = lodestar_msgs::monotonic_now_ns();
    // When each deadline or interval is due next, CLOCK_MONOTONIC ns (None: a plain
    // notification).
    let mut due: Vec<Option<u64>> = attachments
        .iter()
        .map(|k| match k {
            Kind::Notification(..) => None,
            Kind::Deadline(_, d, _) | Kind::Interval(d) => Some(start.saturating_add(nanos(*d))),
        })
        .collect();
    // The first pass checks every listener: events may predate the loop.
    let mut check_all = u64::MAX;
    let mut fired: Vec<AttachmentId> = Vec::with_capacity(attachments.len());
    loop {
        if shutdown.signals
            && let Some(sig) = sys::termination_signal()
        {
            return Ok(if sig == sys::SIGINT {
                LoopExit::Interrupt
            } else {
                LoopExit::Terminate
            });
        }
        // Take the wake-ups first: a notify from here on makes the next wait return at once.
        let ready = ws.wake.take() | std::mem::take(&mut check_all);
        if let Some(b) = &bell
            && b.take()?
        {
            return Ok(LoopExit::Shutdown);
        }
        fired.clear();
        // One clock reading per wake-up: the deadlines' "now" and the start of the work.
        let now = lodestar_msgs::monotonic_now_ns();
        WOKE_NS.with(|w| w.set(now));
        for (index, kind) in attachments.iter().enumerate() {
            let event = AttachmentId {
                index,
                missed: false,
            };
            match kind {
                Kind::Notification(src, mask) => {
                    if ready & mask != 0 && take_events(src)? {
                        fired.push(event);
                    }
                }
                Kind::Deadline(src, d, mask) => {
                    if ready & mask != 0 && take_events(src)? {
                        fired.push(event);
                        due[index] = Some(now.saturating_add(nanos(*d)));
                    } else if let Some(t) = due[index]
                        && now >= t
                    {
                        fired.push(AttachmentId {
                            index,
                            missed: true,
                        });
                        due[index] = Some(next_on_grid(t, *d, now));
                    }
                }
                Kind::Interval(p) => {
                    if let Some(t) = due[index]
                        && now >= t
                    {
                        fired.push(event);
                        due[index] = Some(next_on_grid(t, *p, now));
                    }
                }
            }
        }
        for id in &fired {
            if on_wake(*id)? == Flow::Stop {
                return Ok(LoopExit::Stopped);
            }
        }
        let timeout = due
            .iter()
            .flatten()
            .min()
            .map(|t| Duration::from_nanos(t.saturating_sub(lodestar_msgs::monotonic_now_ns())));
        if timeout == Some(Duration::ZERO) {
            continue;
        }
        ws.wake
            .wait(timeout)
            .map_err(|e| NodeError::Wait(e.to_string()))?;
    }
}

/// Consumes an input's pending events (its bit was set); returns whether there was any. A
/// directly rung slot's bit is its event.
fn take_events(src: &Source<'_>) -> Result<bool, NodeError> {
    match src {
        Source::Listener(l) => l
            .try_wait(|_| {})
            .map(|n| n > 0)
            .map_err(|_| NodeError::Event),
        Source::Slot(_) => Ok(true),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::port::{Bell, Stamp};
    use crate::{Ctx, NodeEnv};
    use lodestar_msgs::{HeadingEstimate, NodeRole, VelocityCommand, topics};
    use std::time::Duration;

    /// Each input of a loop has its own bit of the wake word's mask, and a loop with several
    /// inputs, fed from another thread in an irregular order, sees the last sample of every
    /// input: calling back only the notified inputs leaves no event unnoticed (a lost one would
    /// stall the loop until the stall interval fails the test).
    #[test]
    fn a_loop_with_several_inputs_checks_the_notified_ones_and_misses_none() {
        use lodestar_msgs::{LandmarkObservation, MissionStatus};
        const N: u64 = 3_000;
        let env = NodeEnv::standalone("inputs");
        let domain = env.domain.clone();
        let ctx = Ctx::new(env).unwrap();
        let a = ctx.subscribe::<VelocityCommand>(&topics::COMMAND).unwrap();
        let b = ctx
            .subscribe::<LandmarkObservation>(&topics::LANDMARK)
            .unwrap();
        let c = ctx
            .subscribe::<MissionStatus>(&topics::MISSION_STATUS)
            .unwrap();
        let ws = ctx.waitset().unwrap();
        let masks = [
            ws.mask_of(a.source()),
            ws.mask_of(b.source()),
            ws.mask_of(c.source()),
        ];
        for m in masks {
            assert_eq!(m.count_ones(), 1, "a slot of its own: {m:#x}");
        }
        assert_eq!((masks[0] | masks[1] | masks[2]).count_ones(), 3);
        let ga = ws.attach_notification(&a).unwrap();
        let gb = ws.attach_deadline(&b, Duration::from_secs(30)).unwrap();
        let gc = ws.attach_notification(&c).unwrap();
        let stall = ws.attach_interval(Duration::from_secs(10)).unwrap();
        // An irregular order of inputs (a linear congruential sequence), fixed before the
        // feeder starts: the loop knows what is coming and stops at the last sample of each
        // input (learning the totals from the feeder would race its last sample's wake-up).
        let mut x = 12_345u64;
        let order: Vec<usize> = (0..N)
            .map(|_| {
                x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                ((x >> 33) % 3) as usize
            })
            .collect();
        let mut sent = [0u64; 3];
        for &k in &order {
            sent[k] += 1;
        }
        let mut fenv = NodeEnv::standalone("feeder");
        fenv.domain = domain.clone();
        let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
        let feeder = std::thread::spawn(move || {
            let ctx = Ctx::new(fenv).unwrap();
            let mut pa = ctx.publish(&topics::COMMAND, NodeRole::Control).unwrap();
            let mut pb = ctx.publish(&topics::LANDMARK, NodeRole::Landmarks).unwrap();
            let mut pc = ctx
                .publish(&topics::MISSION_STATUS, NodeRole::Mission)
                .unwrap();
            std::thread::sleep(Duration::from_millis(100)); // let the ports connect
            for (i, &k) in order.iter().enumerate() {
                let i = i as u64;
                match k {
                    0 => pa.send(Stamp::Source(i), 0, |_| {}).unwrap(),
                    1 => pb.send(Stamp::Source(i), 0, |_| {}).unwrap(),
                    _ => pc.send(Stamp::Source(i), 0, |_| {}).unwrap(),
                };
                if i.is_multiple_of(97) {
                    std::thread::yield_now();
                }
            }
            // The publishers stay until the loop has seen their last samples.
            let _ = done_rx.recv();
            drop((pa, pb, pc, ctx));
        });
        // The next sequence number expected on each input (latest-value topics may drop
        // samples when the loop falls behind; the last one always arrives).
        let mut next = [0u64; 3];
        run::<NodeError>(&ctx.node, &ws, &Shutdown::callback_only(), |id| {
            assert!(!id.has_event_from(&stall), "stalled: {next:?} of {sent:?}");
            assert!(
                !id.has_missed_deadline(&gb),
                "stalled: {next:?} of {sent:?}"
            );
            let mut take = |k: usize, seq: u64| {
                assert!(seq >= next[k], "in order");
                next[k] = seq + 1;
            };
            if id.has_event_from(&ga) {
                a.for_each(|s| take(0, s.header.seq))?;
            }
            if id.has_event_from(&gb) {
                b.for_each(|s| take(1, s.header.seq))?;
            }
            if id.has_event_from(&gc) {
                c.for_each(|s| take(2, s.header.seq))?;
            }
            Ok(if next == sent {
                Flow::Stop
            } else {
                Flow::Continue
            })
        })
        .unwrap();
        assert!(
            next.iter().all(|&n| n > N / 6),
            "every input was used: {next:?}"
        );
        done_tx.send(()).unwrap();
        feeder.join().unwrap();
        drop(ws);
        drop((a, b, c, ctx));
        domain.remove_all();
    }

    /// Two threads ping-pong 20,000 samples over two topics, each blocked in its own loop:
    /// every sample is answered, in order, and no wait ever needs its (10 s) deadline — a lost
    /// wake-up would stall the exchange and show as a missed deadline.
    #[test]
    fn ping_pong_loses_no_wake_up() {
        const N: u64 = 20_000;
        let env = NodeEnv::standalone("ping");
        let domain = env.domain.clone();
        let ctx = Ctx::new(env).unwrap();
        let mut ping = ctx.publish(&topics::COMMAND, NodeRole::Control).unwrap();
        let pongs = ctx.subscribe(&topics::HEADING).unwrap();
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let mut penv = NodeEnv::standalone("pong");
        penv.domain = domain.clone();
        let echo = std::thread::spawn(move || {
            let ctx = Ctx::new(penv).unwrap();
            let pings = ctx.subscribe(&topics::COMMAND).unwrap();
            let mut pong = ctx
                .publish(&topics::HEADING, NodeRole::Orientation)
                .unwrap();
            let ws = ctx.waitset().unwrap();
            let g = ws.attach_deadline(&pings, Duration::from_secs(10)).unwrap();
            tx.send(()).unwrap();
            let mut seen = 0u64;
            run::<NodeError>(&ctx.node, &ws, &Shutdown::callback_only(), |id| {
                assert!(!id.has_missed_deadline(&g), "pong stalled after {seen}");
                while let Some(c) = pings.receive()? {
                    assert_eq!(c.header.seq, seen, "pings arrive in order, none lost");
                    seen += 1;
                    pong.send(Stamp::Derived(&c.header), 0, |h| h.set_theta(c.v_m_s, 0.0))?;
                }
                Ok(if seen == N {
                    Flow::Stop
                } else {
                    Flow::Continue
                })
            })
            .unwrap();
            seen
        });
        rx.recv().unwrap();
        let ws = ctx.waitset().unwrap();
        let g = ws.attach_deadline(&pongs, Duration::from_secs(10)).unwrap();
        let mut answered = 0u64;
        ping.send(Stamp::Source(0), 0, |c| c.v_m_s = 0.0).unwrap();
        run::<NodeError>(&ctx.node, &ws, &Shutdown::callback_only(), |id| {
            assert!(!id.has_missed_deadline(&g), "ping stalled after {answered}");
            while let Some(h) = pongs.receive()? {
                let h: &HeadingEstimate = &h;
                assert_eq!(h.theta_rad(), answered as f64);
                answered += 1;
                if answered < N {
                    ping.send(Stamp::Source(answered), 0, |c| c.v_m_s = answered as f64)?;
                }
            }
            Ok(if answered == N {
                Flow::Stop
            } else {
                Flow::Continue
            })
        })
        .unwrap();
        assert_eq!(echo.join().unwrap(), N);
        assert_eq!(answered, N);
        drop(ws);
        drop((ping, pongs, ctx));
        domain.remove_all();
        assert!(domain.shm_files().is_empty());
    }

    /// A sample derived in a loop carries its publisher's work: from the loop's wake-up for the
    /// input to the publish, exactly, here at least the 200 µs the echo spins; the rest of the
    /// hop (the input's publish → that wake-up) is not negative. Outside a loop, and on an outbox
    /// without work stamps, the work is "not measured" (0).
    #[test]
    fn a_derived_hop_carries_the_work_since_the_wake_up() {
        use lodestar_msgs::monotonic_now_ns;
        assert_eq!(woke_ns(), 0, "no loop ran on this thread");
        let env = NodeEnv::standalone("ask");
        let domain = env.domain.clone();
        let ctx = Ctx::new(env).unwrap();
        let mut ask = ctx.publish(&topics::COMMAND, NodeRole::Control).unwrap();
        let answers = ctx.subscribe(&topics::HEADING).unwrap();
        let (tx, rx) = std::sync::mpsc::channel::<u64>();
        let (release, released) = std::sync::mpsc::channel::<()>();
        let mut eenv = NodeEnv::standalone("echo");
        eenv.domain = domain.clone();
        let echo = std::thread::spawn(move || {
            let ctx = Ctx::new(eenv).unwrap();
            let asks = ctx.subscribe(&topics::COMMAND).unwrap();
            let mut answer = ctx
                .publish(&topics::HEADING, NodeRole::Orientation)
                .unwrap();
            let ws = ctx.waitset().unwrap();
            let _g = ws.attach_notification(&asks).unwrap();
            tx.send(0).unwrap();
            let mut done = false;
            run::<NodeError>(&ctx.node, &ws, &Shutdown::callback_only(), |_| {
                while let Some(c) = asks.receive()? {
                    let woke = woke_ns();
                    while monotonic_now_ns() < woke + 200_000 {
                        std::hint::spin_loop();
                    }
                    let now = monotonic_now_ns();
                    answer.send(Stamp::Derived(&c.header), now, |h| h.set_theta(1.0, 0.0))?;
                    tx.send(woke).unwrap();
                    done = true;
                }
                Ok(if done { Flow::Stop } else { Flow::Continue })
            })
            .unwrap();
            // The answer goes with its publisher: keep it until it was taken.
            released.recv().unwrap();
        });
        rx.recv().unwrap();
        let t0 = monotonic_now_ns();
        let sent = ask.send(Stamp::Source(t0), t0, |c| c.v_m_s = 1.0).unwrap();
        assert_eq!(sent.hops()[0].work_ns, 0, "a source's hop has no work");
        let ws = ctx.waitset().unwrap();
        let _g = ws.attach_notification(&answers).unwrap();
        let mut got = None;
        run::<NodeError>(&ctx.node, &ws, &Shutdown::callback_only(), |_| {
            if let Some(h) = answers.receive()? {
                got = Some(h.header);
            }
            Ok(if got.is_some() {
                Flow::Stop
            } else {
                Flow::Continue
            })
        })
        .unwrap();
        release.send(()).unwrap();
        echo.join().unwrap();
        let woke = rx.recv().unwrap();
        let h = got.unwrap();
        let (ask_hop, echo_hop) = (h.hops()[0], h.hops()[1]);
        assert_eq!(ask_hop.work_ns, 0);
        assert_eq!(u64::from(echo_hop.work_ns), echo_hop.stamp_ns - woke);
        assert!(echo_hop.work_ns >= 200_000, "{}", echo_hop.work_ns);
        assert!(woke >= ask_hop.stamp_ns, "the echo woke after the publish");
        // An outbox without work stamps (a lockstep run's) leaves the work unmeasured.
        let mut plain = ctx
            .publish(&topics::HEADING, NodeRole::Orientation)
            .unwrap()
            .with_work_stamps(false);
        let d = plain
            .send(Stamp::Derived(&sent), monotonic_now_ns(), |_| {})
            .unwrap();
        assert_eq!(d.hops()[1].work_ns, 0);
        let _ = _g;
        drop(ws);
        drop((plain, ask, answers, ctx));
        domain.remove_all();
        assert!(domain.shm_files().is_empty());
    }

    /// An interval ticks while nothing else happens (and a zero period is refused).
    #[test]
    fn intervals_tick_while_nothing_else_happens() {
        let env = NodeEnv::standalone("ticker");
        let domain = env.domain.clone();
        let ctx = Ctx::new(env).unwrap();
        let ws = ctx.waitset().unwrap();
        let g = ws.attach_interval(Duration::from_millis(10)).unwrap();
        let mut ticks = 0;
        let exit = run::<NodeError>(&ctx.node, &ws, &Shutdown::callback_only(), |id| {
            assert!(id.has_event_from(&g));
            ticks += 1;
            Ok(if ticks == 5 {
                Flow::Stop
            } else {
                Flow::Continue
            })
        })
        .unwrap();
        assert_eq!(exit, LoopExit::Stopped);
        assert_eq!(ticks, 5);
        assert!(ws.attach_interval(Duration::ZERO).is_err());
        drop(ws);
        drop(ctx);
        domain.remove_all();
    }

    /// Deadlines and intervals fall due on the grid `start + k·period`, the next point after
    /// now: once per elapsed period, never twice for one, and periods missed while the thread
    /// was busy do not pile up.
    #[test]
    fn due_times_follow_the_period_grid() {
        let s = lodestar_msgs::monotonic_now_ns();
        let p = Duration::from_millis(10);
        let at = |ms: u64| s + ms * 1_000_000;
        assert_eq!(next_on_grid(s, p, s), at(10), "due again one period later");
        assert_eq!(next_on_grid(s, p, at(9)), at(10));
        assert_eq!(
            next_on_grid(s, p, at(10)),
            at(20),
            "a due point is not due twice"
        );
        assert_eq!(
            next_on_grid(s, p, at(25)),
            at(30),
            "missed periods are skipped"
        );
        assert_eq!(
            next_on_grid(at(10), p, s),
            at(20),
            "a clock before the grid's start"
        );
    }

    /// A subscriber that comes after the plan was sent gets it from the topic's history when the
    /// publisher updates its connections, and is rung for it: a loop that has been through its
    /// first pass without the plan wakes and finds it (without the ring it would sleep into the
    /// 10 s stall check).
    #[test]
    fn a_late_inbox_is_rung_for_the_history_update_connections_hands_it() {
        use lodestar_msgs::Plan;
        let env = NodeEnv::standalone("planner");
        let domain = env.domain.clone();
        let ctx = Ctx::new(env).unwrap();
        let mut plans = ctx.publish(&topics::PLAN, NodeRole::Plan).unwrap();
        plans.send(Stamp::Source(7), 7, |p| p.plan_id = 42).unwrap();
        let mut lenv = NodeEnv::standalone("late");
        lenv.domain = domain.clone();
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let late = std::thread::spawn(move || {
            let ctx = Ctx::new(lenv).unwrap();
            let inbox = ctx.subscribe(&topics::PLAN).unwrap();
            let ws = ctx.waitset().unwrap();
            let g = ws.attach_notification(&inbox).unwrap();
            let stall = ws.attach_interval(Duration::from_secs(10)).unwrap();
            let mut got = None;
            run::<NodeError>(&ctx.node, &ws, &Shutdown::callback_only(), |id| {
                assert!(!id.has_event_from(&stall), "never rung for the plan");
                if id.has_event_from(&g) {
                    inbox.for_each(|p: &Plan| got = Some(p.plan_id))?;
                    // The first pass calls every input back: the history is not here yet.
                    if got.is_none() {
                        let _ = tx.send(());
                    }
                }
                Ok(if got.is_some() {
                    Flow::Stop
                } else {
                    Flow::Continue
                })
            })
            .unwrap();
            got
        });
        // After the late loop's first pass (it found nothing): only a ring wakes it now.
        rx.recv()
            .expect("the late loop's first pass found the plan: history came by itself");
        plans.update_connections().unwrap();
        assert_eq!(late.join().unwrap(), Some(42));
        drop((plans, ctx));
        domain.remove_all();
    }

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
                .attach_deadline(&inbox, Duration::from_millis(100))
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
