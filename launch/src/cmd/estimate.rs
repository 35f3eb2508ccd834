//! `lodestar estimate`: the heading from landmark readings (paper Section 6.1, geometric method).
//!
//! Input (a file or stdin): CSV with the header `t_s,x_m,y_m`, one landmark reading per row in the
//! robot's REP-103 body frame (x forward, y left, metres), times in seconds, non-decreasing.
//! Output (stdout): CSV with the header `t_s,yaw_rad,quality`, one row per input row: `t_s` as
//! given, the heading relative to the first row (counter-clockwise, radians, unwrapped, 0 on the
//! first row, 12 decimals), and the estimator's quality flag (`good`, `ill_conditioned`).
//!
//! The whole input is read and validated before anything is printed: a malformed row (wrong number
//! of columns, not a finite number, time going backwards, a missing or wrong header, an empty line
//! in the middle) prints one error naming its line number on stderr, nothing on stdout, and exits
//! with code 2. Trailing blank lines are ignored.

use super::args::usage_error;
use anyhow::Context;
use lodestar_algo::estimator::GeometricEstimator;
use lodestar_algo::geometry::Pose;
use lodestar_algo::geometry::Reduced;
use lodestar_algo::geometry::frames::{Rep103Point, pose_to_rep103};
use std::io::{Read, Write};
use std::process::ExitCode;

/// The required input header.
const HEADER: [&str; 3] = ["t_s", "x_m", "y_m"];

/// Arguments of `lodestar estimate`.
#[derive(Debug, clap::Args)]
pub struct EstimateArgs {
    /// CSV of landmark readings (header `t_s,x_m,y_m`, REP-103 body frame: x forward, y left,
    /// metres), or `-` for stdin.
    #[arg(long, value_name = "FILE|-", default_value = "-")]
    pub input: String,
}

/// One validated input row.
#[derive(Debug, Clone, Copy)]
struct Row<'a> {
    /// The time exactly as written.
    t_text: &'a str,
    /// The reading, REP-103 body frame.
    reading: Rep103Point,
}

/// Parses and validates the whole input. `Err` is a message that starts with the line number.
fn parse(text: &str) -> Result<Vec<Row<'_>>, String> {
    let lines: Vec<&str> = text.lines().collect();
    let used = lines
        .iter()
        .rposition(|l| !l.trim().is_empty())
        .map_or(0, |i| i + 1);
    let Some(first) = lines.first().filter(|_| used > 0) else {
        return Err("line 1: missing header (expected `t_s,x_m,y_m`)".into());
    };
    let header: Vec<&str> = first
        .trim_start_matches('\u{feff}')
        .split(',')
        .map(str::trim)
        .collect();
    if header != HEADER {
        return Err(format!(
            "line 1: expected the header `t_s,x_m,y_m`, got `{}`",
            first.trim()
        ));
    }
    let mut rows = Vec::with_capacity(used.saturating_sub(1));
    let mut last_t = f64::NEG_INFINITY;
    for (i, line) in lines.iter().enumerate().take(used).skip(1) {
        let n = i + 1;
        if line.trim().is_empty() {
            return Err(format!("line {n}: empty row"));
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != 3 {
            return Err(format!(
                "line {n}: expected 3 columns (t_s,x_m,y_m), got {}",
                fields.len()
            ));
        }
        let mut v = [0.0; 3];
        for ((slot, text), name) in v.iter_mut().zip(&fields).zip(HEADER) {
            let x: f64 = text
                .parse()
                .map_err(|_| format!("line {n}: {name}: `{text}` is not a number"))?;
            if !x.is_finite() {
                return Err(format!("line {n}: {name}: `{text}` is not a finite number"));
            }
            *slot = x;
        }
        if v[0] < last_t {
            return Err(format!(
                "line {n}: t_s = {} goes back in time (previous row: {last_t})",
                fields[0]
            ));
        }
        last_t = v[0];
        rows.push(Row {
            t_text: fields[0],
            reading: Rep103Point::new(v[1], v[2]),
        });
    }
    Ok(rows)
}

/// `x` with 12 decimals, without a sign on zero.
fn fmt_yaw(x: f64) -> String {
    let s = format!("{x:.12}");
    match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => s,
    }
}

/// Runs `lodestar estimate`.
pub fn run(args: EstimateArgs) -> anyhow::Result<ExitCode> {
    let mut bytes = Vec::new();
    if args.input == "-" {
        std::io::stdin()
            .lock()
            .read_to_end(&mut bytes)
            .context("reading stdin")?;
    } else {
        match std::fs::read(&args.input) {
            Ok(b) => bytes = b,
            Err(e) => return Ok(usage_error(format!("cannot read {}: {e}", args.input))),
        }
    }
    let Ok(text) = String::from_utf8(bytes) else {
        return Ok(usage_error("the input is not UTF-8 text"));
    };
    let rows = match parse(&text) {
        Ok(r) => r,
        Err(msg) => return Ok(usage_error(msg)),
    };

    // The paper's frame: θ_0 = π/2 at the start; REP-103 yaw relative to the start is θ − π/2.
    let mut est = GeometricEstimator::new(Pose::START.theta_rad);
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let result = (|| -> std::io::Result<()> {
        writeln!(out, "t_s,yaw_rad,quality")?;
        for row in &rows {
            let e = est.update(Reduced::from_rep103(row.reading));
            let yaw = pose_to_rep103(Pose::new(0.0, 0.0, e.theta_rad)).yaw_rad;
            writeln!(out, "{},{},{}", row.t_text, fmt_yaw(yaw), e.quality)?;
        }
        out.flush()
    })();
    match result {
        Ok(()) => Ok(ExitCode::SUCCESS),
        // A closed pipe (`| head`) is not a failure.
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(ExitCode::SUCCESS),
        Err(e) => Err(e).context("writing stdout"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_good_file() {
        let rows = parse("t_s, x_m ,y_m\n0,2,0\n0.05, 1.9 ,-0.1\n\n\n").unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1].t_text, "0.05");
        assert_eq!(rows[1].reading, Rep103Point::new(1.9, -0.1));
        assert!(parse("t_s,x_m,y_m\n").unwrap().is_empty());
        assert!(parse("t_s,x_m,y_m\r\n0,1,1\r\n").is_ok());
    }

    #[test]
    fn names_the_line() {
        let err = |s: &str| parse(s).unwrap_err();
        assert!(err("").starts_with("line 1: missing header"));
        assert!(err("\n\n").starts_with("line 1: missing header"));
        assert!(err("t,x,y\n0,1,1").starts_with("line 1: expected the header"));
        assert!(err("0,1,1\n").starts_with("line 1:"));
        assert!(err("t_s,x_m,y_m\n0,1,1\n1,2\n").starts_with("line 3: expected 3 columns"));
        assert!(err("t_s,x_m,y_m\n0,1,1,4\n").starts_with("line 2: expected 3 columns"));
        assert!(err("t_s,x_m,y_m\n0,abc,1\n").starts_with("line 2: x_m: `abc` is not a number"));
        assert!(err("t_s,x_m,y_m\n0,1,NaN\n").starts_with("line 2: y_m: `NaN` is not a finite"));
        assert!(err("t_s,x_m,y_m\ninf,1,1\n").starts_with("line 2: t_s"));
        assert!(err("t_s,x_m,y_m\n0,1,1\n\n1,1,1\n").starts_with("line 3: empty row"));
        assert!(err("t_s,x_m,y_m\n1,1,1\n0.5,1,1\n").starts_with("line 3: t_s = 0.5 goes back"));
    }

    #[test]
    fn yaw_format() {
        assert_eq!(fmt_yaw(-1e-17), "0.000000000000");
        assert_eq!(fmt_yaw(0.0), "0.000000000000");
        assert_eq!(fmt_yaw(-0.5), "-0.500000000000");
        assert_eq!(fmt_yaw(7.0), "7.000000000000");
    }
}
