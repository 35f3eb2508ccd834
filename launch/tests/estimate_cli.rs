//! `lodestar estimate` end to end, with the built binary (issue 3 §1).
//!
//! Ground truth comes from the simulator (exact arcs under a Gaussian disturbance) or from hand
//! geometry; the readings are written in REP-103 and the output checked in REP-103 yaw.

use lodestar_algo::geometry::frames::pose_to_rep103;
use lodestar_algo::geometry::{Pose, World};
use lodestar_algo::sim::{Disturbance, SimConfig, Simulator};
use std::path::PathBuf;
use std::process::{Command, Output};

fn lodestar() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lodestar"))
}

mod common;
use common::lodestar_stdin as with_stdin;

fn temp_file(name: &str, contents: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("estimate_cli_{}_{name}.csv", std::process::id()));
    std::fs::write(&p, contents).unwrap();
    p
}

/// Parses the output: (t text, yaw, quality word) per row, after checking the header.
fn rows(out: &Output) -> Vec<(String, f64, String)> {
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t_s,yaw_rad,quality"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 3, "{l}");
            (f[0].to_string(), f[1].parse().unwrap(), f[2].to_string())
        })
        .collect()
}

/// A 10 s disturbed arc drive at 20 Hz: CSV of the REP-103 readings and the true REP-103 yaw.
fn arc_drive() -> (String, Vec<f64>) {
    let cfg = SimConfig {
        disturbance: Disturbance::Gaussian { sigma: 0.3 },
        seed: 8,
        ..SimConfig::default()
    };
    // The landmark 3 m ahead and 1 m to the left of the start (REP-103), i.e. world (−1, 3).
    let mut sim = Simulator::new(cfg, Pose::START, World::new(-1.0, 3.0)).unwrap();
    let mut csv = String::from("t_s,x_m,y_m\n");
    let mut yaw = Vec::new();
    for k in 0..=200 {
        if k > 0 {
            sim.step(0.4, 0.35, 0.05).unwrap();
        }
        let r = sim.reading().to_rep103();
        csv.push_str(&format!("{},{},{}\n", sim.time_s(), r.x_m, r.y_m));
        yaw.push(pose_to_rep103(sim.pose()).yaw_rad);
    }
    (csv, yaw)
}

#[test]
fn arc_drive_heading_matches_the_truth() {
    let (csv, truth) = arc_drive();
    assert!(
        truth.last().unwrap() > &std::f64::consts::PI,
        "the drive turns more than half a circle, so the output must unwrap"
    );
    let path = temp_file("arc", &csv);
    let from_file = lodestar()
        .args(["estimate", "--input", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(from_file.status.success(), "{from_file:?}");
    let out = rows(&from_file);
    assert_eq!(out.len(), truth.len(), "one output row per input row");
    assert_eq!(out[0].1, 0.0, "0 on the first row");
    for ((t, yaw, q), want) in out.iter().zip(&truth) {
        assert!((yaw - want).abs() < 1e-9, "t = {t}: {yaw} vs {want}");
        assert_eq!(q, "good");
    }
    // Times are echoed as written.
    let first_times: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    for ((t, _, _), want) in out.iter().zip(first_times) {
        assert_eq!(t, want);
    }
    // Stdin (explicit `-` and the default) gives byte-identical output.
    let dash = with_stdin(&["estimate", "--input", "-"], &csv);
    let default = with_stdin(&["estimate"], &csv);
    assert!(dash.status.success() && default.status.success());
    assert_eq!(dash.stdout, from_file.stdout);
    assert_eq!(default.stdout, from_file.stdout);
    std::fs::remove_file(path).unwrap();
}

#[test]
fn rotation_in_place_by_hand() {
    // The landmark 2 m ahead; the robot turns 0.1 rad CCW per row, so the landmark appears to
    // turn clockwise (towards the right, y < 0) in the REP-103 body frame.
    let mut csv = String::from("t_s,x_m,y_m\n");
    for k in 0..40 {
        let a = 0.1 * k as f64;
        csv.push_str(&format!("{},{},{}\n", k, 2.0 * a.cos(), -2.0 * a.sin()));
    }
    let out = with_stdin(&["estimate"], &csv);
    assert!(out.status.success(), "{out:?}");
    for (k, (_, yaw, q)) in rows(&out).iter().enumerate() {
        assert!((yaw - 0.1 * k as f64).abs() < 1e-9, "row {k}: {yaw}");
        assert_eq!(q, "good");
    }
}

#[test]
fn abeam_step_is_flagged_and_held() {
    // Driving straight past a landmark 1 m to the left: the middle step is 0/0.
    let csv = "t_s,x_m,y_m\n0,0.15,1\n1,0.05,1\n2,-0.05,1.000000000001\n3,-0.15,1\n";
    let out = with_stdin(&["estimate"], csv);
    assert!(out.status.success(), "{out:?}");
    let r = rows(&out);
    let q: Vec<&str> = r.iter().map(|x| x.2.as_str()).collect();
    assert_eq!(q, ["good", "good", "ill_conditioned", "good"]);
    assert!(r.iter().all(|x| x.1.abs() < 1e-9));
}

#[test]
fn header_only_prints_the_header() {
    let out = with_stdin(&["estimate"], "t_s,x_m,y_m\n");
    assert!(out.status.success());
    assert_eq!(out.stdout, b"t_s,yaw_rad,quality\n");
}

fn assert_rejected(input: &str, line: usize) {
    let out = with_stdin(&["estimate"], input);
    assert_eq!(out.status.code(), Some(2), "{input:?}: {out:?}");
    assert!(
        out.stdout.is_empty(),
        "nothing printed for a malformed input"
    );
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains(&format!("line {line}:")),
        "{input:?}: stderr {err:?}"
    );
}

#[test]
fn malformed_inputs_exit_2_naming_the_line() {
    let ok = "t_s,x_m,y_m\n0,2,0\n0.05,2,0.1\n";
    assert_rejected("", 1);
    assert_rejected("0,2,0\n", 1); // no header
    assert_rejected("t,x,y\n0,2,0\n", 1); // wrong header
    assert_rejected(&format!("{ok}0.1,2\n"), 4); // too few columns
    assert_rejected(&format!("{ok}0.1,2,0,0\n"), 4); // too many columns
    assert_rejected(&format!("{ok}0.1,two,0\n"), 4); // not a number
    assert_rejected(&format!("{ok}0.1,NaN,0\n"), 4);
    assert_rejected(&format!("{ok}0.1,2,inf\n"), 4);
    assert_rejected(&format!("{ok}0.01,2,0\n"), 4); // back in time
    assert_rejected(&format!("{ok}\n0.2,2,0\n"), 4); // empty row in the middle
    // The same malformed row late in a long file: still nothing printed.
    let (mut csv, _) = arc_drive();
    csv.push_str("99,1,\n");
    assert_rejected(&csv, 203);
}

#[test]
fn bad_arguments_exit_2() {
    let out = lodestar()
        .args(["estimate", "--input", "/nonexistent/readings.csv"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8(out.stderr)
            .unwrap()
            .contains("/nonexistent/readings.csv")
    );
    let out = lodestar().args(["estimate", "--bogus"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    // Not UTF-8.
    let path = temp_file("latin1", "");
    std::fs::write(&path, b"t_s,x_m,y_m\n0,\xe9,1\n").unwrap();
    let out = lodestar()
        .args(["estimate", "--input", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    std::fs::remove_file(path).unwrap();
}
