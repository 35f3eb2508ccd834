//! `lodestar detect` (not yet implemented).

use std::process::ExitCode;

/// Arguments of `lodestar detect`.
#[derive(Debug, clap::Args)]
pub struct DetectArgs {}

/// Runs `lodestar detect`.
pub fn run(_args: DetectArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("lodestar detect is not implemented yet")
}
