//! `lodestar experiment` (not yet implemented).

use std::process::ExitCode;

/// Arguments of `lodestar experiment`.
#[derive(Debug, clap::Args)]
pub struct ExperimentArgs {}

/// Runs `lodestar experiment`.
pub fn run(_args: ExperimentArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("lodestar experiment is not implemented yet")
}
