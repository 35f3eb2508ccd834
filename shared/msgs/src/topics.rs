//! The service catalogue: every lodestar service with its sample type and QoS.
//!
//! Each topic is a publish-subscribe service **and** an event service of the same name
//! (`lodestar/<role>/<topic>`): the producer sends, then notifies; the consumer attaches the
//! listener to a WaitSet (optionally with a deadline as the staleness watchdog), and on every
//! wake-up drains the listener and then the subscriber. Events are coalesced in iceoryx2 0.10:
//! never assume one wake-up per sample.
//!
//! Every topic is latest-value (`enable_safe_overflow`): a slow consumer loses the oldest
//! samples and never blocks the producer. Services are kept apart between runs by the iceoryx2
//! config prefix (domain), never by renaming.

use crate::sample::{Sample, loan_zeroed};
use crate::{
    GroundTruth, HeadingEstimate, LandmarkObservation, MissionCommand, MissionStatus, Odometry,
    Plan, Scan, VelocityCommand,
};
use core::marker::PhantomData;
use iceoryx2::node::Node;
use iceoryx2::port::event_id::EventId;
use iceoryx2::port::listener::{Listener, ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::sample::Sample as IoxSample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::service::Service;
use iceoryx2::service::builder::event::{Builder as EventBuilder, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use iceoryx2::service::service_name::{ServiceName, ServiceNameError};

/// Event id of "a new sample was sent" (the notifier's default).
pub const EVENT_SAMPLE: EventId = EventId::new(0);
/// Event id iceoryx2 emits when a notifier's node is found dead (liveness).
pub const EVENT_PUBLISHER_DEAD: EventId = EventId::new(1);
/// The largest event id of every lodestar event service. Small on purpose: a listener's wait
/// drains every id up to this (the default of 255 costs ~1.4 µs per hop, see ICEORYX2 notes).
pub const EVENT_ID_MAX_VALUE: usize = 1;

/// Quality of service of one topic (publish-subscribe part; the event part follows from it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Samples a late subscriber receives on connection (0 = none).
    pub history_size: usize,
    /// Samples a subscriber buffers before the oldest is overwritten / dropped.
    pub subscriber_max_buffer_size: usize,
    /// Samples a subscriber may hold (borrow) at once.
    pub subscriber_max_borrowed_samples: usize,
    /// Overwrite the oldest sample when a subscriber's buffer is full (latest-value semantics:
    /// the producer never blocks).
    pub enable_safe_overflow: bool,
    /// Publishers (and notifiers) at most.
    pub max_publishers: usize,
    /// Subscribers (and listeners) at most: the consumers of the graph plus tools.
    pub max_subscribers: usize,
    /// Nodes that may open the service at once.
    pub max_nodes: usize,
}

impl Qos {
    /// A latest-value stream: no history, `buffer` samples, safe overflow, one publisher.
    pub const fn stream(buffer: usize) -> Self {
        Qos {
            history_size: 0,
            subscriber_max_buffer_size: buffer,
            subscriber_max_borrowed_samples: 2,
            enable_safe_overflow: true,
            max_publishers: 1,
            max_subscribers: 8,
            max_nodes: 16,
        }
    }

    /// A latest-value state: like [`Qos::stream`], and the last sample reaches late subscribers.
    pub const fn state(buffer: usize) -> Self {
        Qos {
            history_size: 1,
            ..Qos::stream(buffer)
        }
    }
}

/// A named service with its sample type `T` and QoS.
#[derive(Debug)]
pub struct Topic<T> {
    name: &'static str,
    qos: Qos,
    _payload: PhantomData<fn() -> T>,
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Topic<T> {}

/// Samples each data-path topic (scan, detections, estimates, commands) buffers per subscriber:
/// a consumer stopped for up to this many periods (128 ms at 1 kHz: this VM's stalls reach
/// 100 ms) catches up instead of losing samples. Measured with `lodestar bench` at 1 kHz while
/// `lodestar-landmarks` was stopped (SIGSTOP) for 20 / 50 ms: with 8 it lost 14 / 44 samples,
/// with 64 none; with 128, none at 50 and 100 ms either. The cost is shared memory (the scan's
/// segment: 8 subscribers × 130 samples × 18.7 KB ≈ 19 MB), not time: freed samples are reused
/// first.
pub const DATA_PATH_BUFFER: usize = 128;

/// The merged laser sweep ([`Scan`]): 10 Hz (1 kHz in `lodestar bench`), latest value, a
/// [`DATA_PATH_BUFFER`] deep.
pub const SCAN: Topic<Scan> = Topic::new("lodestar/scan/points", Qos::stream(DATA_PATH_BUFFER));
/// Landmark detections ([`LandmarkObservation`]): one per scan.
pub const LANDMARK: Topic<LandmarkObservation> = Topic::new(
    "lodestar/landmarks/detections",
    Qos::stream(DATA_PATH_BUFFER),
);
/// Heading estimates ([`HeadingEstimate`]): one per detection.
pub const HEADING: Topic<HeadingEstimate> = Topic::new(
    "lodestar/orientation/estimate",
    Qos::stream(DATA_PATH_BUFFER),
);
/// The plan ([`Plan`]): per goal, kept for late subscribers.
pub const PLAN: Topic<Plan> = Topic::new("lodestar/plan/trajectory", Qos::state(2));
/// Velocity commands ([`VelocityCommand`]): the control cycle.
pub const COMMAND: Topic<VelocityCommand> =
    Topic::new("lodestar/control/wheel_cmd", Qos::stream(DATA_PATH_BUFFER));
/// Odometry of the base ([`Odometry`]): 10 Hz (P3-DX SIP) or per simulation step.
pub const ODOMETRY: Topic<Odometry> = Topic::new("lodestar/motor/odometry", Qos::stream(8));
/// Simulator ground truth ([`GroundTruth`]): per simulation step, buffered for recorders (64
/// samples: a recorder that is not part of the lockstep barrier may fall behind under load).
pub const GROUND_TRUTH: Topic<GroundTruth> =
    Topic::new("lodestar/sim/ground_truth", Qos::stream(64));
/// Mission status ([`MissionStatus`]): on change and 1 Hz, kept for late subscribers.
pub const MISSION_STATUS: Topic<MissionStatus> =
    Topic::new("lodestar/mission/status", Qos::state(4));
/// Commands to the supervisor ([`MissionCommand`]): on demand, no history, several operators.
pub const MISSION_COMMAND: Topic<MissionCommand> = Topic::new(
    "lodestar/operator/command",
    Qos {
        max_publishers: 4,
        ..Qos::stream(4)
    },
);

/// Every topic's name and type name, for listings, graph checks and tests.
pub const ALL: &[(&str, &str)] = &[
    (SCAN.name, Scan::TYPE_NAME),
    (LANDMARK.name, LandmarkObservation::TYPE_NAME),
    (HEADING.name, HeadingEstimate::TYPE_NAME),
    (PLAN.name, Plan::TYPE_NAME),
    (COMMAND.name, VelocityCommand::TYPE_NAME),
    (ODOMETRY.name, Odometry::TYPE_NAME),
    (GROUND_TRUTH.name, GroundTruth::TYPE_NAME),
    (MISSION_STATUS.name, MissionStatus::TYPE_NAME),
    (MISSION_COMMAND.name, MissionCommand::TYPE_NAME),
];

/// Opening a topic or one of its ports failed.
#[derive(Debug, Clone, thiserror::Error)]
pub enum TopicError {
    /// The topic's name is not a valid iceoryx2 service name.
    #[error("invalid service name {name:?}: {source:?}")]
    InvalidName {
        /// The name.
        name: &'static str,
        /// Why.
        source: ServiceNameError,
    },
    /// The publish-subscribe service could not be opened or created (e.g. another process
    /// created it with a different type or incompatible QoS).
    #[error("publish-subscribe service {name:?}: {source}")]
    PubSub {
        /// The topic.
        name: &'static str,
        /// Why.
        source: PublishSubscribeOpenOrCreateError,
    },
    /// The event service could not be opened or created.
    #[error("event service {name:?}: {source}")]
    Event {
        /// The topic.
        name: &'static str,
        /// Why.
        source: EventOpenOrCreateError,
    },
    /// A publisher could not be created.
    #[error("publisher on {name:?}: {source}")]
    Publisher {
        /// The topic.
        name: &'static str,
        /// Why.
        source: PublisherCreateError,
    },
    /// A subscriber could not be created.
    #[error("subscriber on {name:?}: {source}")]
    Subscriber {
        /// The topic.
        name: &'static str,
        /// Why.
        source: SubscriberCreateError,
    },
    /// A notifier could not be created.
    #[error("notifier on {name:?}: {source}")]
    Notifier {
        /// The topic.
        name: &'static str,
        /// Why.
        source: NotifierCreateError,
    },
    /// A listener could not be created.
    #[error("listener on {name:?}: {source}")]
    Listener {
        /// The topic.
        name: &'static str,
        /// Why.
        source: ListenerCreateError,
    },
}

/// Sending a sample on a topic failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PublishError {
    /// No sample could be loaned (all in use).
    #[error("loan failed: {0}")]
    Loan(LoanError),
    /// The sample could not be delivered.
    #[error("send failed: {0}")]
    Send(SendError),
    /// The sample was sent but the listeners could not be woken.
    #[error("notify failed: {0}")]
    Notify(NotifierNotifyError),
    /// New subscribers could not be connected.
    #[error("connecting new subscribers failed")]
    Connections,
}

/// Receiving from a topic failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TakeError {
    /// The subscriber could not receive.
    #[error("receive failed: {0}")]
    Receive(ReceiveError),
    /// The listener could not be drained.
    #[error("listener failed: {0}")]
    Wait(ListenerWaitError),
}

impl<T> Topic<T> {
    /// A topic named `name` with `qos`.
    pub const fn new(name: &'static str, qos: Qos) -> Self {
        Topic {
            name,
            qos,
            _payload: PhantomData,
        }
    }

    /// The service name, `lodestar/<role>/<topic>`.
    pub const fn name(&self) -> &'static str {
        self.name
    }

    /// The QoS.
    pub const fn qos(&self) -> &Qos {
        &self.qos
    }

    /// The iceoryx2 service name.
    pub fn service_name(&self) -> Result<ServiceName, TopicError> {
        ServiceName::new(self.name).map_err(|source| TopicError::InvalidName {
            name: self.name,
            source,
        })
    }
}

impl<T: Sample> Topic<T> {
    /// Opens (or creates) the topic's publish-subscribe and event services on `node`.
    pub fn open<S: Service>(&self, node: &Node<S>) -> Result<Channel<S, T>, TopicError> {
        self.open_with(node, |e| e)
    }

    /// Like [`Topic::open`], with a hook to adjust the event service before it is opened, e.g.
    /// `|e| e.deadline(Duration::from_millis(250))` so that a WaitSet's `attach_deadline` or the
    /// listener's `deadline()` serves as the staleness watchdog. Every opener must agree on what
    /// the hook sets (iceoryx2 verifies it against the existing service).
    pub fn open_with<S: Service>(
        &self,
        node: &Node<S>,
        event_hook: impl FnOnce(EventBuilder<S>) -> EventBuilder<S>,
    ) -> Result<Channel<S, T>, TopicError> {
        let name = self.service_name()?;
        let q = &self.qos;
        let pubsub = node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .history_size(q.history_size)
            .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
            .subscriber_max_borrowed_samples(q.subscriber_max_borrowed_samples)
            .enable_safe_overflow(q.enable_safe_overflow)
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .open_or_create()
            .map_err(|source| TopicError::PubSub {
                name: self.name,
                source,
            })?;
        let event = node
            .service_builder(&name)
            .event()
            .event_id_max_value(EVENT_ID_MAX_VALUE)
            .notifier_dead_event(EVENT_PUBLISHER_DEAD)
            .max_notifiers(q.max_publishers)
            .max_listeners(q.max_subscribers)
            .max_nodes(q.max_nodes);
        let event = event_hook(event)
            .open_or_create()
            .map_err(|source| TopicError::Event {
                name: self.name,
                source,
            })?;
        Ok(Channel {
            topic: *self,
            pubsub,
            event,
        })
    }
}

/// An opened topic: its publish-subscribe and event services.
#[derive(Debug)]
pub struct Channel<S: Service, T: Sample> {
    topic: Topic<T>,
    /// The publish-subscribe service.
    pub pubsub: publish_subscribe::PortFactory<S, T, ()>,
    /// The event service of the same name.
    pub event: event::PortFactory<S>,
}

impl<S: Service, T: Sample> Channel<S, T> {
    /// The topic this channel was opened from.
    pub fn topic(&self) -> &Topic<T> {
        &self.topic
    }

    /// A publisher + notifier pair.
    pub fn publisher(&self) -> Result<TopicPublisher<S, T>, TopicError> {
        let name = self.topic.name;
        let publisher = self
            .pubsub
            .publisher_builder()
            .create()
            .map_err(|source| TopicError::Publisher { name, source })?;
        let notifier = self
            .event
            .notifier_builder()
            .default_event_id(EVENT_SAMPLE)
            .create()
            .map_err(|source| TopicError::Notifier { name, source })?;
        Ok(TopicPublisher {
            publisher,
            notifier,
        })
    }

    /// A subscriber + listener pair.
    pub fn subscriber(&self) -> Result<TopicSubscriber<S, T>, TopicError> {
        let name = self.topic.name;
        let subscriber = self
            .pubsub
            .subscriber_builder()
            .create()
            .map_err(|source| TopicError::Subscriber { name, source })?;
        let listener = self
            .event
            .listener_builder()
            .create()
            .map_err(|source| TopicError::Listener { name, source })?;
        Ok(TopicSubscriber {
            subscriber,
            listener,
        })
    }
}

/// Producer end of a topic: send, then wake the listeners.
#[derive(Debug)]
pub struct TopicPublisher<S: Service, T: Sample> {
    /// The publisher.
    pub publisher: Publisher<S, T, ()>,
    /// The notifier of the event service.
    pub notifier: Notifier<S>,
}

impl<S: Service, T: Sample> TopicPublisher<S, T> {
    /// Sends a copy of `value` and notifies; returns the number of subscribers reached.
    pub fn publish(&self, value: &T) -> Result<usize, PublishError> {
        let sample = self.publisher.loan_uninit().map_err(PublishError::Loan)?;
        let n = sample
            .write_payload(*value)
            .send()
            .map_err(PublishError::Send)?;
        self.notify()?;
        Ok(n)
    }

    /// Loans a sample zero-filled in place, lets `fill` write it (no stack copy of the payload),
    /// sends and notifies; returns the number of subscribers reached.
    pub fn publish_with(&self, fill: impl FnOnce(&mut T)) -> Result<usize, PublishError> {
        let mut sample = self.loan()?;
        fill(sample.payload_mut());
        let n = sample.send().map_err(PublishError::Send)?;
        self.notify()?;
        Ok(n)
    }

    /// A loaned, zero-filled sample to fill and `send()` yourself (then call
    /// [`TopicPublisher::notify`]).
    pub fn loan(&self) -> Result<SampleMut<S, T, ()>, PublishError> {
        loan_zeroed(&self.publisher).map_err(PublishError::Loan)
    }

    /// Connects subscribers that appeared since the last send and hands them the topic's
    /// history (iceoryx2 otherwise delivers history to a late subscriber only on the next send).
    pub fn update_connections(&self) -> Result<(), PublishError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.publisher
            .update_connections()
            .map_err(|_| PublishError::Connections)
    }

    /// Wakes the listeners.
    pub fn notify(&self) -> Result<(), PublishError> {
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(PublishError::Notify)
    }
}

/// Consumer end of a topic: attach `listener` to a WaitSet, then drain on each wake-up.
#[derive(Debug)]
pub struct TopicSubscriber<S: Service, T: Sample> {
    /// The subscriber.
    pub subscriber: Subscriber<S, T, ()>,
    /// The listener of the event service (attach this to a WaitSet).
    pub listener: Listener<S>,
}

impl<S: Service, T: Sample> TopicSubscriber<S, T> {
    /// Drains pending events without blocking; returns whether a publisher was reported dead.
    pub fn drain_events(&self) -> Result<bool, TakeError> {
        let mut dead = false;
        self.listener
            .try_wait(|a| dead |= a.id == EVENT_PUBLISHER_DEAD)
            .map_err(TakeError::Wait)?;
        Ok(dead)
    }

    /// The next buffered sample, if any (zero copy: the sample borrows shared memory).
    pub fn receive(&self) -> Result<Option<IoxSample<S, T, ()>>, TakeError> {
        self.subscriber.receive().map_err(TakeError::Receive)
    }

    /// Drains every buffered sample, calling `f` on each in order; returns how many.
    pub fn drain(&self, mut f: impl FnMut(&T)) -> Result<usize, TakeError> {
        let mut n = 0;
        while let Some(s) = self.receive()? {
            f(s.payload());
            n += 1;
        }
        Ok(n)
    }

    /// Drains every buffered sample and returns a copy of the newest.
    pub fn latest(&self) -> Result<Option<T>, TakeError> {
        let mut last = None;
        self.drain(|s| last = Some(*s))?;
        Ok(last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_style_and_are_unique() {
        let mut names: Vec<_> = ALL.iter().map(|(n, _)| *n).collect();
        for n in &names {
            let parts: Vec<_> = n.split('/').collect();
            assert_eq!(parts.len(), 3, "{n}");
            assert_eq!(parts[0], "lodestar");
            for p in &parts[1..] {
                assert!(
                    !p.is_empty() && p.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
                    "{n}"
                );
            }
            assert!(ServiceName::new(n).is_ok());
        }
        names.sort();
        names.dedup();
        assert_eq!(names.len(), ALL.len());
        let mut types: Vec<_> = ALL.iter().map(|(_, t)| *t).collect();
        types.sort();
        types.dedup();
        assert_eq!(types.len(), ALL.len());
    }

    #[test]
    fn every_topic_is_latest_value() {
        let qos = [
            SCAN.qos,
            LANDMARK.qos,
            HEADING.qos,
            PLAN.qos,
            COMMAND.qos,
            ODOMETRY.qos,
            GROUND_TRUTH.qos,
            MISSION_STATUS.qos,
            MISSION_COMMAND.qos,
        ];
        assert_eq!(qos.len(), ALL.len());
        for q in qos {
            assert!(q.enable_safe_overflow);
            assert!(q.subscriber_max_buffer_size >= 1);
            assert!(q.max_publishers >= 1 && q.max_subscribers >= 1);
            assert!(q.max_nodes >= q.max_publishers + q.max_subscribers);
        }
        assert_eq!(PLAN.qos.history_size, 1);
        assert_eq!(MISSION_STATUS.qos.history_size, 1);
        assert_eq!(MISSION_COMMAND.qos.history_size, 0);
        assert!(EVENT_PUBLISHER_DEAD.as_value() <= EVENT_ID_MAX_VALUE);
    }
}
