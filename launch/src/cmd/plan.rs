//! `lodestar plan`: the Balkcom–Mason time-optimal plan to a goal (issue 2 §5).
//!
//! Frame of every goal and output: REP-103 start frame (the start pose is the origin, x forward,
//! y left, yaw counter-clockwise with 0 = the start heading). Turn angles are counter-clockwise
//! positive, distances forward positive. time = Σ|d|/V + b·Σ|α|/V.
//!
//! - `lodestar plan --goal X,Y,YAW_DEG [--half-axle M] [--wheel-speed M_PER_S] [--profile FILE]`:
//!   the plan for humans.
//! - `lodestar plan --jsonl`: one JSON object per stdin line,
//!   `{"goal": [x_m, y_m, yaw_rad], "half_axle_m": b, "wheel_speed_m_s": v}` (the last two
//!   optional: defaults from the options / profile), and exactly one output line per input line:
//!   `{"time_s": t, "primitives": [{"rotate_rad": a} | {"translate_m": d}, ...], "durations_s":
//!   [...], "word": "TGT", "region": "R1"}`, or `{"error": "..."}` for a malformed line (blank
//!   lines included); the run goes on and exits 0. An `"id"` in the input is echoed.

use super::args::{parse_floats, parse_positive, usage_error};
use anyhow::Context;
use lodestar_algo::geometry::frames::Rep103Pose;
use lodestar_algo::planner::{PlannerParams, Segment, plan_with_region};
use lodestar_algo::profile::RobotProfile;
use serde_json::{Map, Value, json};
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `lodestar plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// Goal relative to the start, REP-103: x forward (m), y left (m), yaw counter-clockwise
    /// (degrees), e.g. `--goal 1,0.5,90` (or `--goal=-1,0,180`).
    #[arg(long, value_name = "X,Y,YAW_DEG", allow_hyphen_values = true,
          value_parser = parse_floats::<3>, required_unless_present = "jsonl")]
    pub goal: Option<[f64; 3]>,

    /// Half axle length b (centre to wheel), metres [default: the profile's].
    #[arg(long, value_name = "M", value_parser = parse_positive)]
    pub half_axle: Option<f64>,

    /// Bound on each wheel's ground speed, m/s [default: the profile's].
    #[arg(long, value_name = "M_PER_S", value_parser = parse_positive)]
    pub wheel_speed: Option<f64>,

    /// Robot profile (TOML) for the defaults [default: the compiled-in Pioneer P3-DX].
    #[arg(long, value_name = "FILE")]
    pub profile: Option<PathBuf>,

    /// Read goals as JSON lines on stdin, write one JSON result line per input line.
    #[arg(long, conflicts_with = "goal")]
    pub jsonl: bool,
}

/// Runs `lodestar plan`.
pub fn run(args: PlanArgs) -> anyhow::Result<ExitCode> {
    let profile = match &args.profile {
        Some(path) => match RobotProfile::from_file(path) {
            Ok(p) => p,
            Err(e) => return Ok(usage_error(e)),
        },
        None => RobotProfile::p3dx(),
    };
    let mut params = PlannerParams::from_profile(&profile);
    if let Some(b) = args.half_axle {
        params.half_axle_m = b;
    }
    if let Some(v) = args.wheel_speed {
        params.wheel_speed_m_s = v;
    }
    if let Err(e) = params.validate() {
        return Ok(usage_error(e));
    }
    if args.jsonl {
        let stdin = std::io::stdin();
        let stdout = std::io::stdout();
        run_jsonl(stdin.lock(), stdout.lock(), &params)?;
        return Ok(ExitCode::SUCCESS);
    }
    let Some([x, y, yaw_deg]) = args.goal else {
        return Ok(usage_error("--goal X,Y,YAW_DEG is required (or --jsonl)"));
    };
    let goal = Rep103Pose::new(x, y, yaw_deg.to_radians());
    let (plan, region) = match plan_with_region(goal, &params) {
        Ok(p) => p,
        Err(e) => return Ok(usage_error(e)),
    };
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "goal (REP-103 start frame): x = {x} m, y = {y} m, yaw = {yaw_deg} deg"
    )?;
    writeln!(
        out,
        "robot: half axle b = {} m, wheel speed bound V = {} m/s",
        params.half_axle_m, params.wheel_speed_m_s
    )?;
    let word = plan.word();
    writeln!(
        out,
        "plan: {} ({} primitive{}, region {region})",
        if word.is_empty() { "empty" } else { &word },
        plan.segments.len(),
        if plan.segments.len() == 1 { "" } else { "s" }
    )?;
    for (i, s) in plan.segments.iter().enumerate() {
        let what = match *s {
            Segment::Turn { angle_rad } => {
                format!("rotate    by {:+12.6} deg", angle_rad.to_degrees())
            }
            Segment::Go { distance_m } => format!("translate by {distance_m:+12.6} m  "),
        };
        writeln!(out, "  {}. {what}  {:10.6} s", i + 1, s.duration_s(&params))?;
    }
    writeln!(out, "total time: {:.6} s", plan.time_s)?;
    Ok(ExitCode::SUCCESS)
}

/// The `--jsonl` loop: exactly one output line per input line, flushed per line.
fn run_jsonl(
    mut input: impl BufRead,
    mut out: impl Write,
    defaults: &PlannerParams,
) -> anyhow::Result<()> {
    let mut buf = Vec::new();
    loop {
        buf.clear();
        let n = input.read_until(b'\n', &mut buf).context("reading stdin")?;
        if n == 0 {
            return Ok(());
        }
        let reply = match std::str::from_utf8(&buf) {
            Ok(line) => answer(line.trim_end_matches(['\n', '\r']), defaults),
            Err(_) => error_line("input line is not valid UTF-8"),
        };
        writeln!(out, "{reply}").context("writing stdout")?;
        out.flush().context("writing stdout")?;
    }
}

fn error_line(msg: impl std::fmt::Display) -> Value {
    json!({ "error": msg.to_string() })
}

/// One input line → one output object.
fn answer(line: &str, defaults: &PlannerParams) -> Value {
    match request(line, defaults) {
        Ok((id, goal, params)) => match plan_with_region(goal, &params) {
            Ok((plan, region)) => {
                let primitives: Vec<Value> = plan
                    .segments
                    .iter()
                    .map(|s| match *s {
                        Segment::Turn { angle_rad } => json!({ "rotate_rad": angle_rad }),
                        Segment::Go { distance_m } => json!({ "translate_m": distance_m }),
                    })
                    .collect();
                let mut m = Map::new();
                if let Some(id) = id {
                    m.insert("id".into(), id);
                }
                m.insert("time_s".into(), json!(plan.time_s));
                m.insert("primitives".into(), Value::Array(primitives));
                m.insert("durations_s".into(), json!(plan.durations_s(&params)));
                m.insert("word".into(), json!(plan.word()));
                m.insert("region".into(), json!(region.name()));
                Value::Object(m)
            }
            Err(e) => error_line(e),
        },
        Err(msg) => error_line(msg),
    }
}

type Request = (Option<Value>, Rep103Pose, PlannerParams);

/// Parses and validates one request line.
fn request(line: &str, defaults: &PlannerParams) -> Result<Request, String> {
    if line.trim().is_empty() {
        return Err("empty line: expected a JSON object with \"goal\"".into());
    }
    let v: Value = serde_json::from_str(line).map_err(|e| format!("invalid JSON: {e}"))?;
    let Value::Object(obj) = v else {
        return Err("expected a JSON object".into());
    };
    let goal = obj
        .get("goal")
        .ok_or("missing \"goal\": [x_m, y_m, yaw_rad]")?;
    let g = goal
        .as_array()
        .ok_or("\"goal\" must be an array [x_m, y_m, yaw_rad]")?;
    if g.len() != 3 {
        return Err(format!(
            "\"goal\" must have 3 numbers [x_m, y_m, yaw_rad], got {}",
            g.len()
        ));
    }
    let mut xyz = [0.0; 3];
    for (o, e) in xyz.iter_mut().zip(g) {
        *o = e
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("\"goal\" entries must be finite numbers, got {e}"))?;
    }
    let positive = |key: &str, default: f64| -> Result<f64, String> {
        match obj.get(key) {
            None | Some(Value::Null) => Ok(default),
            Some(e) => e
                .as_f64()
                .filter(|x| x.is_finite() && *x > 0.0)
                .ok_or_else(|| format!("\"{key}\" must be a finite number > 0, got {e}")),
        }
    };
    let params = PlannerParams {
        half_axle_m: positive("half_axle_m", defaults.half_axle_m)?,
        wheel_speed_m_s: positive("wheel_speed_m_s", defaults.wheel_speed_m_s)?,
    };
    Ok((
        obj.get("id").cloned(),
        Rep103Pose::new(xyz[0], xyz[1], xyz[2]),
        params,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_lines(input: &str) -> Vec<Value> {
        let mut out = Vec::new();
        let d = PlannerParams::new(1.0, 1.0).unwrap();
        run_jsonl(input.as_bytes(), &mut out, &d).unwrap();
        String::from_utf8(out)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }

    #[test]
    fn one_line_out_per_line_in() {
        let out = run_lines(
            "{\"goal\": [0, 3, 0]}\n\n{\"goal\": [1, 2]}\nnot json\r\n{\"goal\": [1, 0, 0], \"half_axle_m\": -1}\n{\"goal\": [2, 0, 0], \"id\": 7}",
        );
        assert_eq!(out.len(), 6);
        assert!((out[0]["time_s"].as_f64().unwrap() - (3.0 + std::f64::consts::PI)).abs() < 1e-12);
        for e in &out[1..5] {
            assert!(e["error"].is_string(), "{e}");
        }
        assert_eq!(out[5]["id"], 7);
        assert_eq!(out[5]["primitives"][0]["translate_m"], 2.0);
    }
}
