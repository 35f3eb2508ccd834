//! # lodestar-node
//!
//! The runtime every lodestar process shares: the launcher ↔ process contract ([`env`](mod@env)), the
//! iceoryx2 node of one run's domain ([`domain`], [`Ctx`]), typed configuration ([`config`]),
//! tracing to stderr ([`init_tracing`]), clocks ([`clock`]), typed ports over the topics'
//! publish-subscribe services whose outboxes wake the inboxes' threads directly ([`port`],
//! [`direct`]), the service type whose events are futexes ([`wake`]) and the blocking wake-up
//! loop with deadline watchdogs ([`waitloop`]).
//!
//! # Layout
//! - [`env`](mod@env): what the launcher hands every child (`LODESTAR_NODE`, JSON) and the readiness line.
//! - [`domain`]: one run = one iceoryx2 domain (config prefix + root path); stale-run cleanup.
//! - [`config`]: `RawConfig` (serde, unknown keys rejected) → validated `Config`.
//! - [`clock`]: the [`Clock`] trait: monotonic in real time, the simulated clock in lockstep.
//! - [`port`]: [`Outbox`] (publisher, stamps the header, rings the topic's inboxes) and
//!   [`Inbox`] (subscriber with a slot of its thread's wake word, drained on every wake-up);
//!   [`Reader`] (subscriber only, read on other inputs' wake-ups); [`Bell`]/[`Doorbell`] (bare
//!   events).
//! - [`direct`]: each topic's registry of inboxes, through which outboxes ring their wake words.
//! - [`topics`]: the launcher's and the base's topics (beyond `lodestar_msgs::topics`).
//! - [`thread`]: helper threads' own node + wake bell, and their readiness handshake.
//! - [`sys`]: the few libc calls std lacks (signals, futexes, mappings, parent-death signal, affinity).
//! - [`wake`]: [`Ipc`], lodestar's iceoryx2 service type, whose events ring one futex per
//!   waiting thread (its wake word).
//! - [`waitloop`]: the one blocking loop ([`WaitSet`]: inboxes, listeners, deadlines, intervals;
//!   signals → shutdown).
#![deny(unsafe_code)]

pub mod clock;
pub mod config;
pub mod ctx;
pub mod direct;
pub mod domain;
pub mod env;
pub mod error;
pub mod port;
pub mod service;
pub mod sys;
pub mod thread;
pub mod topics;
pub mod trace;
pub mod waitloop;
pub mod wake;

pub use clock::{Clock, MonotonicClock, SimClock};
pub use config::{ConfigError, ServiceConfig};
pub use ctx::Ctx;
pub use domain::Domain;
pub use env::{MissionSettings, NodeEnv, ReferenceSettings};
pub use error::NodeError;
pub use port::{Bell, Doorbell, Inbox, Outbox, Reader, Stamp};
pub use service::{check_params, service_main};
pub use trace::init_tracing;
pub use waitloop::{AttachmentId, Flow, Guard, LoopExit, Shutdown, WaitSet, Waitable};
pub use wake::Ipc;

/// Exit code of a process that stopped cleanly (mission done, or asked to stop).
pub const EXIT_OK: u8 = 0;
/// Exit code of a runtime fault (the launcher may restart the process).
pub const EXIT_FAULT: u8 = 1;
/// Exit code of a configuration error (the launcher never restarts it).
pub const EXIT_CONFIG: u8 = 2;
