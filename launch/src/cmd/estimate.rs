//! `lodestar estimate` (not yet implemented).

use std::process::ExitCode;

/// Arguments of `lodestar estimate`.
#[derive(Debug, clap::Args)]
pub struct EstimateArgs {}

/// Runs `lodestar estimate`.
pub fn run(_args: EstimateArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("lodestar estimate is not implemented yet")
}
