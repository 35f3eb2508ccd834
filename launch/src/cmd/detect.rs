//! `lodestar detect --jsonl`: the cylinder landmark detector on scans read from stdin.
//!
//! One scan per input line (REP-103 robot frame, beam `i` at `angle_min_rad + i·angle_increment_rad`
//! counter-clockwise from forward, ranges from the robot's centre; a range outside
//! `[range_min_m, range_max_m]`, `null` or not finite is an invalid beam):
//!
//! ```text
//! {"angle_min_rad": a, "angle_increment_rad": da, "range_min_m": rmin, "range_max_m": rmax,
//!  "landmark_diameter_m": D, "ranges_m": [r0, r1, ...]}
//! ```
//!
//! One output line per input line, flushed at once: `{"detected": true, "x_m": x, "y_m": y, ...}`
//! (the centre, x forward, y left, plus `range_m`, `bearing_rad`, `residual_m`, `beams`, the
//! naive estimate `naive_x_m`/`naive_y_m`), `{"detected": false, "x_m": null, "y_m": null,
//! "reason": ...}`, or `{"error": "..."}` for a malformed line (the run goes on). Lines are
//! independent (no tracking).

use super::args::usage_error;
use lodestar_algo::detector::{Detector, DetectorConfig, Observation};
use lodestar_algo::laser::Scan;
use serde::Deserialize;
use serde_json::{Value, json};
use std::io::{BufRead, Write};
use std::process::ExitCode;

/// Arguments of `lodestar detect`.
#[derive(Debug, clap::Args)]
pub struct DetectArgs {
    /// Read one scan per line of JSON from stdin and write one JSON result line per scan.
    #[arg(long)]
    pub jsonl: bool,
}

/// One input line.
#[derive(Debug, Deserialize)]
struct ScanLine {
    angle_min_rad: f64,
    angle_increment_rad: f64,
    range_min_m: f64,
    range_max_m: f64,
    landmark_diameter_m: f64,
    /// Numbers; anything else (`null`, `"nan"`) is an invalid beam.
    ranges_m: Vec<Value>,
}

/// Runs `lodestar detect`.
pub fn run(args: DetectArgs) -> anyhow::Result<ExitCode> {
    if !args.jsonl {
        return Ok(usage_error(
            "lodestar detect reads scans with --jsonl (one JSON scan per stdin line)",
        ));
    }
    let stdin = std::io::stdin();
    let stdout = std::io::stdout();
    run_jsonl(stdin.lock(), stdout.lock())?;
    Ok(ExitCode::SUCCESS)
}

/// The `--jsonl` loop over any reader and writer: one result line per input line.
pub fn run_jsonl(mut input: impl BufRead, mut output: impl Write) -> anyhow::Result<()> {
    let mut scan = Scan::new_boxed();
    let mut detector: Option<Detector> = None;
    let mut buf = Vec::new();
    loop {
        buf.clear();
        if input.read_until(b'\n', &mut buf)? == 0 {
            break;
        }
        let line = match std::str::from_utf8(&buf) {
            Ok(s) => s.trim(),
            Err(_) => {
                writeln!(output, "{}", json!({"error": "line is not UTF-8"}))?;
                output.flush()?;
                continue;
            }
        };
        let out = match process(line, &mut scan, &mut detector) {
            Ok(v) => v,
            Err(e) => json!({ "error": e }),
        };
        writeln!(output, "{out}")?;
        output.flush()?;
    }
    Ok(())
}

/// Parses and detects one line.
fn process(line: &str, scan: &mut Scan, detector: &mut Option<Detector>) -> Result<Value, String> {
    if line.is_empty() {
        return Err("empty line (expected one JSON scan)".into());
    }
    // Python's json module writes non-finite floats as bare NaN / Infinity: read them as invalid
    // beams (null) rather than rejecting the scan.
    let s: ScanLine = serde_json::from_str(line)
        .or_else(|e| {
            let patched = line
                .replace("-Infinity", "null")
                .replace("Infinity", "null")
                .replace("NaN", "null");
            serde_json::from_str(&patched).map_err(|_| e)
        })
        .map_err(|e| format!("malformed scan: {e}"))?;
    let d = s.landmark_diameter_m;
    if !(d.is_finite() && d > 0.0) {
        return Err(format!(
            "landmark_diameter_m must be a finite number > 0, got {d}"
        ));
    }
    scan.fill_uniform(
        s.angle_min_rad,
        s.angle_increment_rad,
        s.range_min_m,
        s.range_max_m,
        s.ranges_m.iter().map(Value::as_f64),
    )
    .map_err(|e| e.to_string())?;
    let det = match detector {
        Some(det) if det.config().landmark_diameter_m == d => det,
        _ => detector.insert(Detector::new(DetectorConfig::new(d)).map_err(|e| e.to_string())?),
    };
    Ok(to_json(&det.detect(scan)))
}

/// The output line of one observation (REP-103 body frame).
fn to_json(obs: &Observation) -> Value {
    match obs.lost {
        None => {
            let c = obs.candidate.centre.to_rep103();
            let n = obs.candidate.naive.to_rep103();
            json!({
                "detected": true,
                "x_m": c.x_m,
                "y_m": c.y_m,
                "range_m": c.x_m.hypot(c.y_m),
                "bearing_rad": c.y_m.atan2(c.x_m),
                "residual_m": obs.candidate.residual_rms_m,
                "beams": obs.candidate.beams,
                "naive_x_m": n.x_m,
                "naive_y_m": n.y_m,
            })
        }
        Some(reason) => json!({
            "detected": false,
            "x_m": null,
            "y_m": null,
            "reason": reason.to_string(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_lines(input: &str) -> Vec<Value> {
        let mut out = Vec::new();
        run_jsonl(input.as_bytes(), &mut out).unwrap();
        String::from_utf8(out)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }

    #[test]
    fn malformed_lines_give_error_lines_and_the_run_goes_on() {
        let good = r#"{"angle_min_rad": 0, "angle_increment_rad": 0.01, "range_min_m": 0.02, "range_max_m": 5.6, "landmark_diameter_m": 0.2, "ranges_m": [1, NaN, null, "x", 1]}"#;
        let input = format!(
            "not json\n\n{good}\n{}\n{}\n{}\n",
            good.replace("0.2,", "-1,"),
            good.replace("\"ranges_m\"", "\"r\""),
            good.replace("0.01", "0")
        );
        let out = run_lines(&input);
        assert_eq!(out.len(), 6);
        for (i, v) in out.iter().enumerate() {
            if i == 2 {
                assert_eq!(v["detected"], false, "{v}");
                assert!(v["x_m"].is_null());
            } else {
                assert!(v["error"].is_string(), "line {i}: {v}");
            }
        }
    }
}
