//! `lodestar`: the one user-facing command line of lodestar.
#![forbid(unsafe_code)]

mod cmd;
mod launcher;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = cmd::Cli::parse();
    cmd::init_tracing();
    match cmd::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("lodestar: error: {e:#}");
            ExitCode::from(1)
        }
    }
}
