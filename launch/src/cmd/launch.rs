//! `lodestar launch GRAPH.toml [options]`: run a process graph (see `launcher`).

use super::args::{parse_floats, usage_error};
use crate::launcher::{self, Options};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `lodestar launch`.
#[derive(Debug, Args)]
pub struct LaunchArgs {
    /// The graph file, e.g. `launch/sim.toml`.
    pub graph: PathBuf,
    /// Goal `X,Y,YAW_DEG` (REP-103 start frame: x forward, y left, yaw counter-clockwise).
    #[arg(long, value_name = "X,Y,YAW_DEG", allow_hyphen_values = true)]
    pub goal: Option<String>,
    /// Landmark (cylinder centre) `X,Y` (REP-103 start frame).
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true)]
    pub landmark: Option<String>,
    /// Seed of every random source.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Lockstep: the simulation advances only when the command for its last scan arrived
    /// (deterministic, as fast as the pipeline runs).
    #[arg(long)]
    pub lockstep: bool,
    /// Print the result as one JSON object on the last line of stdout.
    #[arg(long)]
    pub json: bool,
    /// Give up after this many seconds of wall-clock time.
    #[arg(long, value_name = "S")]
    pub timeout: Option<f64>,
    /// Use this iceoryx2 config prefix instead of a fresh one (tests, tools).
    #[arg(long, value_name = "PREFIX")]
    pub prefix: Option<String>,
    /// Where the process binaries are (default: beside `lodestar`).
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
    /// Only validate the graph file (exit 0 valid, 2 invalid); start nothing.
    #[arg(long)]
    pub check: bool,
}

/// Runs `lodestar launch`.
pub fn run(a: LaunchArgs) -> anyhow::Result<ExitCode> {
    let goal = match a.goal.as_deref().map(parse_floats::<3>).transpose() {
        Ok(g) => g,
        Err(e) => return Ok(usage_error(format!("--goal: {e}"))),
    };
    let landmark = match a.landmark.as_deref().map(parse_floats::<2>).transpose() {
        Ok(l) => l,
        Err(e) => return Ok(usage_error(format!("--landmark: {e}"))),
    };
    if let Some(t) = a.timeout
        && !(t.is_finite() && t > 0.0)
    {
        return Ok(usage_error("--timeout must be a number of seconds > 0"));
    }
    let opts = Options {
        graph: a.graph,
        goal,
        landmark,
        seed: a.seed,
        lockstep: a.lockstep,
        json: a.json,
        timeout_s: a.timeout,
        prefix: a.prefix,
        bin_dir: a.bin_dir,
        check: a.check,
    };
    let mut topics: Vec<&str> = lodestar_msgs::topics::ALL.iter().map(|(n, _)| *n).collect();
    topics.push(lodestar_node::topics::BASE_COMMAND.name());
    Ok(launcher::launch(opts, check_params, &topics))
}

/// The services' own parameter checks, so that a bad graph fails before anything starts.
fn check_params(binary: &str, params: &serde_json::Value) -> Option<Result<(), String>> {
    let name = std::path::Path::new(binary).file_name()?.to_str()?;
    use lodestar_node::check_params as check;
    Some(match name {
        "lodestar-sim" => check::<lodestar_sim::Config>(params),
        "lodestar-orientation" => check::<lodestar_orientation::Config>(params),
        "lodestar-supervisor" => check::<lodestar_supervisor::Config>(params),
        "lodestar-controller" => check::<lodestar_controller::Config>(params),
        "lodestar-motor-bridge" => check::<lodestar_motor_bridge::Config>(params),
        "lodestar-scan" => check::<lodestar_scan::Config>(params),
        "lodestar-landmarks" => check::<lodestar_landmarks::Config>(params),
        _ => return None,
    })
}
