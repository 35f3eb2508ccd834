//! Typed ports over the catalogue of `lodestar_msgs::topics`. Every topic is a
//! publish-subscribe service (plus an event service of the same name, for the raw
//! `lodestar_msgs::TopicPublisher`/`TopicSubscriber` pair): an [`Outbox`] stamps the header,
//! sends and rings the wake words of the topic's [`Inbox`]es directly ([`crate::direct`]); an
//! [`Inbox`], attached to its thread's wait set (see [`waitloop`](crate::waitloop)), is called
//! back when rung and then drains its subscriber.
//! Never assume one wake-up per sample: wake-ups coalesce, and a loop's first pass calls every
//! input back.
//!
//! An outbox wakes inboxes only: a raw `TopicSubscriber`'s listener hears a raw
//! `TopicPublisher`, not an outbox (every lodestar process uses these ports).

use crate::direct::{Fanout, Registration};
use crate::error::NodeError;
use crate::waitloop::{Source, Waitable};
use crate::wake::{Ipc, WakeSlot};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample as IoxSample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::service::port_factory::event;
use lodestar_msgs::{Channel, Header, NodeRole, Sample, Topic};

/// Where a sample's header comes from.
#[derive(Debug, Clone, Copy)]
pub enum Stamp<'a> {
    /// A source sample (sensor reading, simulator tick) taken at this stamp.
    Source(u64),
    /// A sample derived from this upstream header (copies its source stamp and hops).
    Derived(&'a Header),
}

/// The sending end of a topic: a publisher and the fan-out to the topic's inboxes, a sequence
/// counter and the publisher's role.
pub struct Outbox<T: Sample> {
    name: &'static str,
    role: NodeRole,
    seq: u64,
    /// Stamp each derived hop's work ([`lodestar_msgs::Hop::work_ns`]): the stamps are
    /// `CLOCK_MONOTONIC`, as the wait loop's wake-up.
    work_stamps: bool,
    port: Publisher<Ipc, T, ()>,
    fanout: Fanout,
    _channel: Channel<Ipc, T>,
}

/// The node's domain prefix (its iceoryx2 `global.prefix`).
pub(crate) fn prefix_of(node: &Node<Ipc>) -> Result<String, NodeError> {
    let prefix = node.config().global.prefix;
    std::str::from_utf8(prefix.as_bytes())
        .map(str::to_string)
        .map_err(|e| NodeError::setup("domain prefix", e))
}

impl<T: Sample> Outbox<T> {
    /// Opens `topic` for publishing as `role`. The stamps passed to its sends are taken to be
    /// `CLOCK_MONOTONIC` (see [`Outbox::with_work_stamps`]).
    pub fn open(node: &Node<Ipc>, topic: &Topic<T>, role: NodeRole) -> Result<Self, NodeError> {
        let channel = open_channel(node, topic)?;
        let port = channel
            .pubsub
            .publisher_builder()
            .create()
            .map_err(|e| NodeError::setup("publisher", (topic.name(), e)))?;
        let fanout = Fanout::open(&prefix_of(node)?, topic.name())
            .map_err(|e| NodeError::setup("topic registry", (topic.name(), e)))?;
        Ok(Self {
            name: topic.name(),
            role,
            seq: 0,
            work_stamps: true,
            port,
            fanout,
            _channel: channel,
        })
    }

    /// The topic name.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Samples sent so far (the next sample's `seq`).
    pub fn seq(&self) -> u64 {
        self.seq
    }

    /// Whether a derived sample's hop carries the publisher's work: the time from the thread's
    /// wake-up in its wait loop ([`crate::waitloop::woke_ns`]) to the hop's stamp. On by
    /// default; off when the stamps are not `CLOCK_MONOTONIC` (a lockstep run's simulated
    /// clock: [`crate::Ctx::publish`] sets it from its clock).
    pub fn with_work_stamps(mut self, on: bool) -> Self {
        self.work_stamps = on;
        self
    }

    /// The header of the next sample: `stamp`, this outbox's `seq` and role, hop at `now_ns`
    /// (a derived one with the work since the thread's wake-up).
    fn header(&self, stamp: Stamp<'_>, now_ns: u64) -> Header {
        match stamp {
            Stamp::Source(source_ns) => Header::source(self.seq, self.role, source_ns, now_ns),
            Stamp::Derived(up) => {
                let woke = if self.work_stamps {
                    crate::waitloop::woke_ns()
                } else {
                    0
                };
                Header::derive_after_wake(up, self.seq, self.role, now_ns, woke)
            }
        }
    }

    /// Loans a zeroed sample in shared memory, lets `fill` write the payload in place, sets the
    /// header (`stamp`, this outbox's `seq` and role, hop at `now_ns`), sends and notifies.
    /// Returns the header sent.
    pub fn send(
        &mut self,
        stamp: Stamp<'_>,
        now_ns: u64,
        fill: impl FnOnce(&mut T),
    ) -> Result<Header, NodeError> {
        let header = self.header(stamp, now_ns);
        let sample = lodestar_msgs::loan_zeroed(&self.port).map_err(|_| NodeError::Send)?;
        self.fill_and_send(sample, |payload| {
            fill(payload);
            *payload.sample_header_mut() = header;
        })?;
        Ok(header)
    }

    /// Lets `fill` write the loaned `sample`, sends it, rings the inboxes and counts it.
    fn fill_and_send(
        &mut self,
        mut sample: SampleMut<Ipc, T, ()>,
        fill: impl FnOnce(&mut T),
    ) -> Result<(), NodeError> {
        fill(sample.payload_mut());
        sample.send().map_err(|_| NodeError::Send)?;
        self.seq += 1;
        self.fanout.notify().map_err(|_| NodeError::Event)
    }

    /// Like [`Outbox::send`], but the loaned sample starts as a copy of `value` (one pass over
    /// the payload instead of a zero-fill and a second write): for samples written whole, such
    /// as a scan from a template. The header is set as [`Outbox::send`] sets it.
    pub fn send_copy(
        &mut self,
        stamp: Stamp<'_>,
        now_ns: u64,
        value: &T,
    ) -> Result<Header, NodeError> {
        let header = self.header(stamp, now_ns);
        let sample = lodestar_msgs::loan_copy(&self.port, value).map_err(|_| NodeError::Send)?;
        self.fill_and_send(sample, |payload| *payload.sample_header_mut() = header)?;
        Ok(header)
    }

    /// Hands the topic's history (its last sample, for topics that keep one) to subscribers
    /// that connected since the last send and rings the inboxes that registered since (only
    /// those: it is cheap to call on every input); without it a late subscriber sees the last
    /// plan only when the next one is sent.
    pub fn update_connections(&mut self) -> Result<(), NodeError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        // The registry first: an inbox registers after its subscriber exists, so iceoryx2's
        // connections, updated next, include every inbox found here.
        self.fanout.update();
        self.port
            .update_connections()
            .map_err(|_| NodeError::Send)?;
        self.fanout.ring_fresh().map_err(|_| NodeError::Event)
    }
}

/// The receiving end of a topic: a subscriber (a [`Reader`]), rung directly by the topic's
/// outboxes through its thread's wake word (attach the inbox itself to that thread's wait set).
pub struct Inbox<T: Sample> {
    // Declaration order is drop order: unregistered first, then the subscriber goes, then the
    // wake word slot is freed.
    _registration: Registration,
    reader: Reader<T>,
    slot: WakeSlot,
}

impl<T: Sample> Inbox<T> {
    /// Opens `topic` for receiving. Wait on it in the thread that opened it.
    pub fn open(node: &Node<Ipc>, topic: &Topic<T>) -> Result<Self, NodeError> {
        let reader = Reader::open(node, topic)?.counting_gaps(topic);
        let prefix = prefix_of(node)?;
        let slot = WakeSlot::join(&prefix).map_err(|e| NodeError::setup("inbox (wake word)", e))?;
        // After the subscriber exists: an outbox that sees the registration reaches it.
        let registration = Registration::register(&prefix, topic.name(), slot.wake(), slot.mask())
            .map_err(|e| NodeError::setup("topic registry", (topic.name(), e)))?;
        Ok(Self {
            _registration: registration,
            reader,
            slot,
        })
    }

    /// The topic name.
    pub fn name(&self) -> &'static str {
        self.reader.name()
    }

    /// Samples missed so far (see [`Reader::missed`]).
    pub fn missed(&self) -> u64 {
        self.reader.missed()
    }

    /// The next received sample, oldest first (zero copy).
    pub fn receive(&self) -> Result<Option<IoxSample<Ipc, T, ()>>, NodeError> {
        self.reader.receive()
    }

    /// Takes every pending sample, keeping only the newest (latest-value consumers).
    pub fn latest(&self) -> Result<Option<IoxSample<Ipc, T, ()>>, NodeError> {
        let mut last = None;
        while let Some(s) = self.receive()? {
            last = Some(s);
        }
        Ok(last)
    }

    /// Calls `f` on every pending sample, oldest first. Returns the count.
    pub fn for_each(&self, f: impl FnMut(&T)) -> Result<usize, NodeError> {
        self.reader.for_each(f)
    }
}

impl<T: Sample> Waitable for Inbox<T> {
    fn source(&self) -> Source<'_> {
        Source::Slot(self.slot.id())
    }
}

/// Calls `f` on every sample `receive` yields until it yields none; returns the count.
fn each_sample<S: core::ops::Deref>(
    mut receive: impl FnMut() -> Result<Option<S>, NodeError>,
    mut f: impl FnMut(&S::Target),
) -> Result<usize, NodeError> {
    let mut n = 0;
    while let Some(s) = receive()? {
        f(&s);
        n += 1;
    }
    Ok(n)
}

/// The receiving end of a topic that never wakes this process: a subscriber without a listener.
/// For an input that is always read on another input's wake-up (e.g. the landmark observation,
/// which the controller reads when the heading estimate derived from it wakes it): the producer
/// does not notify it, so it costs neither a wake-up nor an event syscall on the data path.
pub struct Reader<T: Sample> {
    name: &'static str,
    port: Subscriber<Ipc, T, ()>,
    _channel: Channel<Ipc, T>,
    /// Gap accounting (topics with one publisher only, whose `seq` counts its sends).
    gaps: Option<Gaps>,
}

/// The last `seq` received and the samples missed between received ones.
#[derive(Debug, Default)]
struct Gaps {
    last: core::cell::Cell<Option<u64>>,
    missed: core::cell::Cell<u64>,
    /// `missed` when last logged, and when (at most one warning per second: an overloaded
    /// consumer of a latest-value topic misses samples on every read).
    reported: core::cell::Cell<u64>,
    logged_at: core::cell::Cell<Option<std::time::Instant>>,
}

impl Gaps {
    /// Takes `seq`; a jump forward past `last + 1` is a gap (samples overwritten before they
    /// were read), a jump back a restarted publisher (counting starts again).
    fn take(&self, topic: &str, seq: u64) {
        if let Some(last) = self.last.get()
            && seq > last + 1
        {
            self.missed.set(self.missed.get() + (seq - last - 1));
            let now = std::time::Instant::now();
            if self
                .logged_at
                .get()
                .is_none_or(|t| now.duration_since(t) >= std::time::Duration::from_secs(1))
            {
                tracing::warn!(
                    topic,
                    missed = self.missed.get() - self.reported.get(),
                    total = self.missed.get(),
                    "samples overwritten before they were read (the buffer was full)"
                );
                self.reported.set(self.missed.get());
                self.logged_at.set(Some(now));
            }
        }
        self.last.set(Some(seq));
    }
}

impl<T: Sample> Reader<T> {
    /// Opens `topic` for reading without a listener.
    pub fn open(node: &Node<Ipc>, topic: &Topic<T>) -> Result<Self, NodeError> {
        let channel = open_channel(node, topic)?;
        let port = channel
            .pubsub
            .subscriber_builder()
            .create()
            .map_err(|e| NodeError::setup("subscriber", (topic.name(), e)))?;
        Ok(Self {
            name: topic.name(),
            port,
            _channel: channel,
            gaps: None,
        })
    }

    /// Counts (and logs) the samples this reader misses; on topics with one publisher only (see
    /// [`Reader::missed`]). Inboxes count; a plain reader samples another input's moments, where
    /// missing some is its purpose (the odometry read at each scan).
    fn counting_gaps(mut self, topic: &Topic<T>) -> Self {
        self.gaps = (topic.qos().max_publishers == 1).then(Gaps::default);
        self
    }

    /// Samples this reader missed so far: overwritten in its buffer before it read them
    /// (latest-value topics), counted from the gaps in the single publisher's `seq` between
    /// received samples (and logged: the first gap at once, then at most once a second). Counted
    /// for an [`Inbox`]'s reader on topics with one publisher; always 0 for a plain reader and
    /// on topics that may have several. Samples sent before the first received one do not
    /// count.
    pub fn missed(&self) -> u64 {
        self.gaps.as_ref().map_or(0, |g| g.missed.get())
    }

    /// The topic name.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// The next received sample, oldest first (zero copy).
    pub fn receive(&self) -> Result<Option<IoxSample<Ipc, T, ()>>, NodeError> {
        let s = self.port.receive().map_err(|_| NodeError::Receive)?;
        if let (Some(s), Some(g)) = (&s, &self.gaps) {
            g.take(self.name, s.sample_header().seq);
        }
        Ok(s)
    }

    /// Calls `f` on every pending sample, oldest first. Returns the count.
    pub fn for_each(&self, f: impl FnMut(&T)) -> Result<usize, NodeError> {
        each_sample(|| self.receive(), f)
    }
}

/// Opens (or creates) `topic`'s services on `node`.
fn open_channel<T: Sample>(
    node: &Node<Ipc>,
    topic: &Topic<T>,
) -> Result<Channel<Ipc, T>, NodeError> {
    topic
        .open(node)
        .map_err(|e| NodeError::setup("topic", e.to_string()))
}

fn service_name(name: &str) -> Result<ServiceName, NodeError> {
    ServiceName::new(name).map_err(|e| NodeError::setup("service name", e))
}

/// Opens (or creates) the bare event service `name`.
pub fn open_event(node: &Node<Ipc>, name: &str) -> Result<event::PortFactory<Ipc>, NodeError> {
    node.service_builder(&service_name(name)?)
        .event()
        .open_or_create()
        .map_err(|e| NodeError::setup("event service", (name.to_string(), e)))
}

/// A bare event, sending end (e.g. the launcher's start signal).
pub struct Bell {
    notifier: Notifier<Ipc>,
    _event: event::PortFactory<Ipc>,
}

impl Bell {
    /// Opens event `name` for notifying.
    pub fn open(node: &Node<Ipc>, name: &str) -> Result<Self, NodeError> {
        let event = open_event(node, name)?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| NodeError::setup("notifier", (name.to_string(), e)))?;
        Ok(Self {
            notifier,
            _event: event,
        })
    }

    /// Rings; returns how many listeners were notified.
    pub fn ring(&self) -> Result<usize, NodeError> {
        self.notifier.notify().map_err(|_| NodeError::Event)
    }
}

/// A bare event, receiving end (e.g. waiting for the launcher's start signal).
pub struct Doorbell {
    listener: Listener<Ipc>,
    _event: event::PortFactory<Ipc>,
}

impl Doorbell {
    /// Opens event `name` for listening.
    pub fn open(node: &Node<Ipc>, name: &str) -> Result<Self, NodeError> {
        let event = open_event(node, name)?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| NodeError::setup("listener", (name.to_string(), e)))?;
        Ok(Self {
            listener,
            _event: event,
        })
    }

    /// The listener, to attach to a WaitSet.
    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    /// Consumes pending rings; returns whether there was any. (A wait loop with this doorbell
    /// attached has consumed the ring that woke it: `has_event_from` is the ring.)
    pub fn take(&self) -> Result<bool, NodeError> {
        let mut any = false;
        self.listener
            .try_wait(|_| any = true)
            .map_err(|_| NodeError::Event)?;
        Ok(any)
    }
}

#[cfg(test)]
mod tests {
    use crate::{Ctx, NodeEnv, Stamp};
    use lodestar_msgs::{NodeRole, Odometry, topics};

    /// Samples overwritten in a full inbox are gaps in the single publisher's `seq`: counted
    /// between received samples (not before the first), nothing when read in time, nothing for
    /// a plain reader.
    #[test]
    fn an_inbox_counts_the_samples_overwritten_in_its_buffer() {
        let ctx = Ctx::new(NodeEnv::standalone("gaps")).unwrap();
        // A stream of 8 samples per subscriber, one publisher.
        assert_eq!(topics::ODOMETRY.qos().subscriber_max_buffer_size, 8);
        let inbox = ctx.subscribe::<Odometry>(&topics::ODOMETRY).unwrap();
        let mut out = ctx.publish(&topics::ODOMETRY, NodeRole::Motor).unwrap();
        let mut send = |n: usize| {
            for _ in 0..n {
                out.send(Stamp::Source(1), 1, |_| {}).unwrap();
            }
        };
        send(1);
        assert_eq!(inbox.receive().unwrap().map(|s| s.header.seq), Some(0));
        // 20 more without reading: the buffer keeps the newest 8 (seq 13..=20).
        send(20);
        let mut seqs = Vec::new();
        inbox.for_each(|o| seqs.push(o.header.seq)).unwrap();
        assert_eq!(seqs, (13..=20).collect::<Vec<_>>());
        assert_eq!(inbox.missed(), 12);
        // Read in time: nothing more is missed.
        for _ in 0..5 {
            send(3);
            assert_eq!(inbox.for_each(|_| {}).unwrap(), 3);
        }
        assert_eq!(inbox.missed(), 12);
        // A late reader does not count what was sent before it first received.
        let late = ctx.subscribe::<Odometry>(&topics::ODOMETRY).unwrap();
        send(2);
        assert_eq!(late.for_each(|_| {}).unwrap(), 2);
        assert_eq!(late.missed(), 0);
        // A plain reader samples: it does not count.
        let reader = ctx.read::<Odometry>(&topics::ODOMETRY).unwrap();
        send(1);
        assert!(reader.receive().unwrap().is_some());
        send(20);
        assert_eq!(reader.for_each(|_| {}).unwrap(), 8);
        assert_eq!(reader.missed(), 0);
    }
}
