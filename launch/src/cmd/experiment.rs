//! `lodestar experiment <name> [--trials N] [--seed S] [--out DIR] [--json]`: runs one of the
//! paper's experiments (Section 8) or lodestar's own, from `lodestar_experiments`.
//!
//! Prints the experiment's markdown table (our numbers beside the paper's) and the plots written,
//! or with `--json` one JSON object on stdout. The progress bar goes to stderr, only when stderr
//! is a terminal and `--json` is off. The same seed gives byte-identical stdout and files.

use super::args::usage_error;
use lodestar_experiments::{ExperimentError, ExperimentName, ProgressMode, RunOptions};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `lodestar experiment`.
#[derive(Debug, clap::Args)]
pub struct ExperimentArgs {
    /// The experiment: `estimator-rate` (Section 8.1, Figure 6), `table1` (Section 8.2),
    /// `table2` (Section 8.3), `missions` (random goals), `estimator-noise` (issue 8 §2), or `list`.
    pub name: String,
    /// Number of trials (random repetitions); default: the experiment's own (30, or 100 for
    /// `missions`).
    #[arg(long, value_name = "N")]
    pub trials: Option<usize>,
    /// Master seed of every random draw.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Directory for the SVG plots (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out/experiments")]
    pub out: PathBuf,
    /// Print one JSON object on stdout instead of the markdown tables.
    #[arg(long)]
    pub json: bool,
}

/// Runs `lodestar experiment`.
pub fn run(args: ExperimentArgs) -> anyhow::Result<ExitCode> {
    if args.name == "list" {
        for n in ExperimentName::ALL {
            println!("{:<16} {}", n.as_str(), n.summary());
        }
        return Ok(ExitCode::SUCCESS);
    }
    let Some(name) = ExperimentName::parse(&args.name) else {
        return Ok(usage_error(format!(
            "unknown experiment {:?}; available: {} (or `list`)",
            args.name,
            ExperimentName::list()
        )));
    };
    if args.trials == Some(0) {
        return Ok(usage_error("--trials must be at least 1"));
    }
    if let Err(e) = std::fs::create_dir_all(&args.out) {
        return Ok(usage_error(format!(
            "cannot create --out directory {}: {e}",
            args.out.display()
        )));
    }
    let opts = RunOptions {
        trials: args.trials,
        seed: args.seed,
        out_dir: Some(args.out),
        progress: if args.json {
            ProgressMode::Hidden
        } else {
            ProgressMode::Stderr
        },
    };
    let outcome = match lodestar_experiments::run(name, &opts) {
        Ok(o) => o,
        Err(ExperimentError::InvalidOption(msg)) => return Ok(usage_error(msg)),
        Err(e) => return Err(anyhow::Error::new(e).context(format!("experiment {name}"))),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&outcome.json)?);
    } else {
        print!("{}", outcome.markdown);
        if !outcome.files.is_empty() {
            println!();
            println!("Plots:");
            for f in &outcome.files {
                println!("- {}", f.display());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
