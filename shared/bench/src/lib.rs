//! lodestar-bench: the foundations of latency benchmarking (issue 6).
//!
//! - **The floor** ([`floor`]): a raw two-process blocking ping-pong (eventfd or futex on
//!   shared memory), one-way latency, CPU placement `same` / `split` / `none`.
//! - **Chains** ([`run_chain`]): `hops + 1` processes shaped like the graph's data path (scan →
//!   landmarks → orientation → control → motor, optionally 3 subscribers of the scan) plus the
//!   supervisor (fed the observations and the commands, as the graph's), carrying the real
//!   `lodestar-msgs` samples with per-hop stamps in their headers. Every stage does the real
//!   service's per-sample work with the bench graph's configuration ([`work`]: the bench
//!   source's sweep, detector + tracker, geometric heading estimator, the primitive executor on
//!   the supervisor's plan, the supervisor's state machine), so the chains compare transports,
//!   not workloads. Over
//!   - `uds-bincode` ([`uds`]): bincode over Unix domain stream sockets, blocking reads;
//!   - iceoryx2 ([`iox`]): `ipc::Service` with `event_id_max_value` 255 / 1 / 0 and WaitSet
//!     deadlines; [`iox::FutexService`], a service variant with iceoryx2-cal's semaphore (futex)
//!     events and one inbox per consumer; [`iox::FutexTimedService`], the same with our own
//!     futex event ([`futex_event`]) whose `timed_wait` blocks with a deadline.
//!
//! Results are hdrhistograms per hop and end to end, achieved rate, drops and CPU time per
//! process ([`ChainResult`]), serialisable to issue 6 §4's JSON ([`BenchReport`]).
//!
//! # Layout
//! - [`config`]: [`ChainConfig`], [`Transport`], [`Pin`], [`Rate`] and their parsing.
//! - [`chain`]: [`run_chain`] (the parent side: spawn, go, reap, clean, histograms).
//! - [`stage`]: one process of a chain ([`StageSpec`]), the relay step, sink records, the
//!   dispatch of a consumer to its work.
//! - [`work`]: the real services' per-sample work, configured as in the bench graph.
//! - [`payload`]: the samples and their hand-written bincode wire format.
//! - [`uds`], [`iox`]: the transports' stage loops.
//! - [`futex_event`]: the futex event with a blocking timed wait.
//! - [`floor`]: the ping-pong.
//! - [`procs`]: child processes, always reaped.
//! - [`report`]: summaries and the JSON shape.
//! - [`sys`]: the few `unsafe` Linux calls (affinity, eventfd, futex, mmap, wait4).
//! - [`cli`]: the `lodestar-bench` binary (also the helper every run spawns: `node`).
//!
//! # Helper processes
//! Every process of a run is the `lodestar-bench` binary started as `lodestar-bench node
//! '<json NodeSpec>'`. [`run_chain`] finds it next to the calling executable (or takes
//! [`ChainConfig::helper`]): build it with `cargo build -p lodestar-bench [--release]` before
//! calling the library from another binary.

pub mod chain;
pub mod cli;
pub mod config;
pub mod floor;
pub mod futex_event;
pub mod iox;
pub mod payload;
pub mod procs;
pub mod report;
pub mod stage;
pub mod sys;
pub mod uds;
pub mod work;

pub use chain::{ChainError, run_chain};
pub use config::{ChainConfig, Pin, Rate, Sched, Transport};
pub use floor::{FloorConfig, FloorResult, Mechanism, run_floor};
pub use report::{BenchReport, Breakdown, ChainResult, HopStats, Split, Summary};
pub use stage::StageSpec;

use serde::{Deserialize, Serialize};

/// What a helper process is asked to do (`lodestar-bench node '<json>'`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NodeSpec {
    /// One process of a chain.
    Stage(StageSpec),
    /// One side of the floor ping-pong.
    Floor(floor::FloorSpec),
}

/// Runs a helper process: parses `json`, pins, sets its policy (and renices the supervisor),
/// runs the stage or floor side. The error is a printable message (the helper exits 1 with it).
pub fn run_node(json: &str) -> Result<(), String> {
    let spec: NodeSpec = serde_json::from_str(json).map_err(|e| format!("bad node spec: {e}"))?;
    match spec {
        NodeSpec::Floor(f) => floor::run_side(&f).map_err(|e| format!("floor: {e}")),
        NodeSpec::Stage(s) => {
            if let Some(cpu) = s.cpu {
                sys::pin_to_cpu(cpu).map_err(|e| format!("{}: pin to cpu {cpu}: {e}", s.name()))?;
            }
            sys::set_own_policy(s.rt_priority, s.slice_us)
                .map_err(|e| format!("{}: {e}", s.name()))?;
            if s.is_supervisor() {
                let nice = stage::SUPERVISOR_NICE;
                lodestar_node::sys::set_nice(std::process::id(), nice)
                    .map_err(|e| format!("{}: nice {nice}: {e}", s.name()))?;
            }
            let report = match s.transport {
                Transport::UdsBincode => uds::run_stage(&s).map_err(|e| e.to_string()),
                Transport::Iceoryx2 { .. } => iox::run_stage(&s).map_err(|e| e.to_string()),
            }
            .map_err(|e| format!("{}: {e}", s.name()))?;
            // The stage announced `done` itself (`stage::finish`), with its ports still open.
            let _ = report;
            Ok(())
        }
    }
}
