//! `lodestar launch GRAPH.toml [options]`: run a process graph (see `launcher`).

use super::args::{parse_floats, usage_error};
use crate::launcher::{self, Options, graph::ParamOverride};
use clap::Args;
use lodestar_node::{NodeEnv, ServiceConfig};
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
    /// Replan up to N times when a plan ends outside tolerance by the robot's estimate
    /// (overrides `[mission] replan.max_attempts`; 0 = off).
    #[arg(long, value_name = "N")]
    pub replan: Option<u32>,
    /// The references' velocity profile, `cosine` or `trapezoid` (overrides
    /// `[mission] reference.profile`).
    #[arg(long, value_name = "PROFILE")]
    pub profile: Option<String>,
    /// Write each process's CPU time at the end of the run to this JSON file.
    #[arg(long, value_name = "FILE")]
    pub stats_out: Option<PathBuf>,
    /// The front URG-04LX's device (sets `front_port` of the graph's `lodestar-urg` process).
    #[arg(long, value_name = "PATH")]
    pub urg_front: Option<String>,
    /// The rear URG-04LX's device (sets `rear_port` of the graph's `lodestar-urg` process).
    #[arg(long, value_name = "PATH")]
    pub urg_rear: Option<String>,
    /// The P3-DX: a serial device or `tcp:HOST:PORT` (sets `base` of the graph's
    /// `lodestar-arcos` process).
    #[arg(long, value_name = "PATH|tcp:HOST:PORT")]
    pub base: Option<String>,
    /// Override one process parameter, `ID.KEY=VALUE` (repeatable; VALUE is a TOML value, or
    /// text taken as a string), before the graph is validated.
    #[arg(long = "set", value_name = "ID.KEY=VALUE")]
    pub set: Vec<String>,
}

/// The device options: option, binary, key.
const DEVICE_OPTIONS: [(&str, &str, &str); 3] = [
    ("--urg-front", "lodestar-urg", "front_port"),
    ("--urg-rear", "lodestar-urg", "rear_port"),
    ("--base", "lodestar-arcos", "base"),
];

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
    let profile = match a.profile.as_deref() {
        None => None,
        Some("cosine") => Some(lodestar_algo::control::ReferenceProfile::Cosine),
        Some("trapezoid") => Some(lodestar_algo::control::ReferenceProfile::Trapezoid),
        Some(other) => {
            return Ok(usage_error(format!(
                "--profile: {other:?}: expected cosine or trapezoid"
            )));
        }
    };
    let mut overrides = Vec::new();
    for s in &a.set {
        match ParamOverride::parse_set(s) {
            Ok(o) => overrides.push(o),
            Err(e) => return Ok(usage_error(e)),
        }
    }
    for ((option, binary, key), path) in
        DEVICE_OPTIONS
            .into_iter()
            .zip([&a.urg_front, &a.urg_rear, &a.base])
    {
        if let Some(path) = path {
            if path.trim().is_empty() {
                return Ok(usage_error(format!("{option}: empty path")));
            }
            overrides.push(ParamOverride::device(option, binary, key, path));
        }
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
        replan: a.replan,
        profile,
        stats_out: a.stats_out,
        overrides,
    };
    let mut topics: Vec<&str> = lodestar_msgs::topics::ALL.iter().map(|(n, _)| *n).collect();
    topics.push(lodestar_node::topics::BASE_COMMAND.name());
    Ok(launcher::launch(opts, check_params, &topics))
}

/// The services' own parameter checks, so that a bad graph (or a graph that cannot run in
/// lockstep) fails before anything starts.
fn check_params(
    binary: &str,
    params: &serde_json::Value,
    lockstep: bool,
) -> Option<Result<(), String>> {
    let name = std::path::Path::new(binary).file_name()?.to_str()?;
    let check = match name {
        "lodestar-sim" => check::<lodestar_sim::Config>,
        "lodestar-orientation" => check::<lodestar_orientation::Config>,
        "lodestar-supervisor" => check::<lodestar_supervisor::Config>,
        "lodestar-controller" => check::<lodestar_controller::Config>,
        "lodestar-motor-bridge" => check::<lodestar_motor_bridge::Config>,
        "lodestar-scan" => check::<lodestar_scan::Config>,
        "lodestar-landmarks" => check::<lodestar_landmarks::Config>,
        "lodestar-urg" => check::<lodestar_urg::Config>,
        "lodestar-arcos" => check::<lodestar_arcos::Config>,
        "lodestar-emulators" => check::<lodestar_emulators::Config>,
        _ => return None,
    };
    Some(check(params, lockstep))
}

/// [`lodestar_node::check_params`] in lockstep or real time.
fn check<C: ServiceConfig>(params: &serde_json::Value, lockstep: bool) -> Result<(), String> {
    let mut env = NodeEnv::standalone("check");
    env.params = params.clone();
    env.lockstep = lockstep;
    C::from_env(&env).map(|_| ()).map_err(|e| e.to_string())
}
