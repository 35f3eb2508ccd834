//! `lodestar plan` (not yet implemented).

use std::process::ExitCode;

/// Arguments of `lodestar plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {}

/// Runs `lodestar plan`.
pub fn run(_args: PlanArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("lodestar plan is not implemented yet")
}
