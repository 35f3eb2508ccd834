//! Subcommands of `lodestar`, one module each. Every user-facing value is REP-103 (x forward,
//! y left, yaw counter-clockwise) in SI units; conversion to the paper's frames happens in
//! `lodestar_algo::geometry::frames`.
//!
//! Exit codes: 0 success, 1 runtime failure, 2 bad arguments or bad input.

pub mod args;
pub mod bench;
pub mod detect;
pub mod estimate;
pub mod experiment;
pub mod launch;
pub mod plan;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// lodestar: time-optimal navigation of a differential drive robot with one landmark.
#[derive(Debug, Parser)]
#[command(name = "lodestar", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Plan a time-optimal trajectory (Balkcom–Mason) to a goal.
    Plan(plan::PlanArgs),
    /// Estimate the heading from landmark readings (paper Section 6.1).
    Estimate(estimate::EstimateArgs),
    /// Detect the cylinder landmark in laser scans.
    Detect(detect::DetectArgs),
    /// Run one of the paper's experiments (Section 8) or lodestar's own.
    Experiment(experiment::ExperimentArgs),
    /// Run a process graph (e.g. `launch/sim.toml`): one whole mission in simulation.
    Launch(launch::LaunchArgs),
    /// Latency of the real process graph beside UDS + bincode and the floor (issue 6).
    Bench(bench::BenchArgs),
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Plan(a) => plan::run(a),
        Command::Estimate(a) => estimate::run(a),
        Command::Detect(a) => detect::run(a),
        Command::Experiment(a) => experiment::run(a),
        Command::Launch(a) => launch::run(a),
        Command::Bench(a) => bench::run(a),
    }
}

/// Logs go to stderr, filtered by `RUST_LOG` (default `warn`).
pub fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}
