//! Typed ports over the catalogue of `lodestar_msgs::topics`. Every topic is a
//! publish-subscribe service plus an event service of the same name: an [`Outbox`] stamps the
//! header, sends and notifies; an [`Inbox`] is woken through its listener (attached to the
//! wait set, see [`waitloop`](crate::waitloop), which takes the events) and then drains the
//! subscriber.
//! Never assume one wake-up per sample: events coalesce.

use crate::error::NodeError;
use crate::wake::Ipc;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample as IoxSample;
use iceoryx2::service::port_factory::event;
use lodestar_msgs::{Channel, Header, NodeRole, Sample, Topic, TopicPublisher, TopicSubscriber};

/// Where a sample's header comes from.
#[derive(Debug, Clone, Copy)]
pub enum Stamp<'a> {
    /// A source sample (sensor reading, simulator tick) taken at this stamp.
    Source(u64),
    /// A sample derived from this upstream header (copies its source stamp and hops).
    Derived(&'a Header),
}

/// The sending end of a topic: publisher + notifier, a sequence counter and the publisher's role.
pub struct Outbox<T: Sample> {
    name: &'static str,
    role: NodeRole,
    seq: u64,
    port: TopicPublisher<Ipc, T>,
    _channel: Channel<Ipc, T>,
}

impl<T: Sample> Outbox<T> {
    /// Opens `topic` for publishing as `role`.
    pub fn open(node: &Node<Ipc>, topic: &Topic<T>, role: NodeRole) -> Result<Self, NodeError> {
        let channel = open_channel(node, topic)?;
        let port = channel
            .publisher()
            .map_err(|e| NodeError::setup("publisher", e.to_string()))?;
        Ok(Self {
            name: topic.name(),
            role,
            seq: 0,
            port,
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

    /// The header of the next sample: `stamp`, this outbox's `seq` and role, hop at `now_ns`.
    fn header(&self, stamp: Stamp<'_>, now_ns: u64) -> Header {
        match stamp {
            Stamp::Source(source_ns) => Header::source(self.seq, self.role, source_ns, now_ns),
            Stamp::Derived(up) => Header::derive_from(up, self.seq, self.role, now_ns),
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
        self.port
            .publish_with(|payload| {
                fill(payload);
                *payload.sample_header_mut() = header;
            })
            .map_err(|_| NodeError::Send)?;
        self.seq += 1;
        Ok(header)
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
        self.port
            .publish_copy_with(value, |payload| *payload.sample_header_mut() = header)
            .map_err(|_| NodeError::Send)?;
        self.seq += 1;
        Ok(header)
    }

    /// Hands the topic's history (its last sample, for topics that keep one) to subscribers
    /// that connected since the last send; without it a late subscriber sees the last plan only
    /// when the next one is sent.
    pub fn update_connections(&self) -> Result<(), NodeError> {
        self.port.update_connections().map_err(|_| NodeError::Send)
    }
}

/// The receiving end of a topic: subscriber + listener.
pub struct Inbox<T: Sample> {
    name: &'static str,
    port: TopicSubscriber<Ipc, T>,
    _channel: Channel<Ipc, T>,
}

impl<T: Sample> Inbox<T> {
    /// Opens `topic` for receiving.
    pub fn open(node: &Node<Ipc>, topic: &Topic<T>) -> Result<Self, NodeError> {
        let channel = open_channel(node, topic)?;
        let port = channel
            .subscriber()
            .map_err(|e| NodeError::setup("subscriber", e.to_string()))?;
        Ok(Self {
            name: topic.name(),
            port,
            _channel: channel,
        })
    }

    /// The topic name.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// The listener, to attach to a WaitSet.
    pub fn listener(&self) -> &Listener<Ipc> {
        &self.port.listener
    }

    /// Consumes the pending events: for an inbox read without a wait loop (a probe polling
    /// [`Inbox::latest`]). Inside a loop, never: the loop takes the events of the inputs attached
    /// to it, and an event taken here would not reach it (nor restart a deadline). Returns
    /// whether a publisher was reported dead among them.
    pub fn drain_events(&self) -> Result<bool, NodeError> {
        self.port.drain_events().map_err(|_| NodeError::Event)
    }

    /// The next received sample, oldest first (zero copy).
    pub fn receive(&self) -> Result<Option<IoxSample<Ipc, T, ()>>, NodeError> {
        self.port.receive().map_err(|_| NodeError::Receive)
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
        each_sample(|| self.receive(), f)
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
    port: iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>,
    _channel: Channel<Ipc, T>,
}

impl<T: Sample> Reader<T> {
    /// Opens `topic` for reading without a listener.
    pub fn open(node: &Node<Ipc>, topic: &Topic<T>) -> Result<Self, NodeError> {
        let channel = open_channel(node, topic)?;
        let port = channel
            .pubsub
            .subscriber_builder()
            .create()
            .map_err(|e| NodeError::setup("subscriber", e.to_string()))?;
        Ok(Self {
            name: topic.name(),
            port,
            _channel: channel,
        })
    }

    /// The topic name.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// The next received sample, oldest first (zero copy).
    pub fn receive(&self) -> Result<Option<IoxSample<Ipc, T, ()>>, NodeError> {
        self.port.receive().map_err(|_| NodeError::Receive)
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
