//! `lodestar plan` as a user runs it: the built binary, human output, the `--jsonl` round trip on
//! public vector goals (`shared/algo/tests/data/planner_vectors_public.json`, a copy of the
//! project's shared planner vectors), malformed lines, and exit code 2 on bad arguments.

use std::process::{Command, Output};

const VECTORS: &str = include_str!("../../shared/algo/tests/data/planner_vectors_public.json");

fn lodestar(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lodestar"))
        .args(args)
        .output()
        .expect("run lodestar")
}

mod common;
use common::lodestar_stdin;

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

#[test]
fn human_output_lists_primitives_and_total_time() {
    // Sideways 3 m with b = 1, V = 1: turn 90°, go 3 m, turn −90°, time 3 + π.
    let o = lodestar(&[
        "plan",
        "--goal",
        "0,3,0",
        "--half-axle",
        "1",
        "--wheel-speed",
        "1",
    ]);
    assert!(o.status.success(), "{o:?}");
    let s = stdout(&o);
    assert!(s.contains("total time: 6.141593 s"), "{s}");
    assert!(s.contains("rotate"), "{s}");
    assert!(s.contains("translate by    +3.000000 m"), "{s}");
    assert!(
        s.contains("+90.000000 deg") && s.contains("-90.000000 deg"),
        "{s}"
    );
    // The yaw is in degrees: 90° in place with b = 0.5, V = 0.5 takes π/2 s.
    let o = lodestar(&[
        "plan",
        "--goal",
        "0,0,90",
        "--half-axle",
        "0.5",
        "--wheel-speed",
        "0.5",
    ]);
    assert!(stdout(&o).contains("total time: 1.570796 s"), "{o:?}");
    // The empty plan.
    let o = lodestar(&["plan", "--goal", "0,0,360"]);
    assert!(stdout(&o).contains("total time: 0.000000 s"), "{o:?}");
    // Negative values after --goal are values, not options.
    let o = lodestar(&["plan", "--goal", "-1,0,0", "--wheel-speed", "2"]);
    assert!(o.status.success(), "{o:?}");
    assert!(stdout(&o).contains("total time: 0.500000 s"), "{o:?}");
}

#[test]
fn defaults_come_from_the_p3dx_profile() {
    // 1 m ahead at the P3-DX's 0.5 m/s.
    let o = lodestar(&["plan", "--goal", "1,0,0"]);
    assert!(o.status.success(), "{o:?}");
    assert!(
        stdout(&o).contains("total time: 2.000000 s"),
        "{}",
        stdout(&o)
    );
}

#[test]
fn jsonl_round_trip_on_vector_goals() {
    let v: serde_json::Value = serde_json::from_str(VECTORS).unwrap();
    let vectors = v["vectors"].as_array().unwrap();
    let input: String = vectors
        .iter()
        .map(|e| {
            format!(
                "{{\"goal\": {}, \"half_axle_m\": {}, \"wheel_speed_m_s\": 1.0}}\n",
                e["goal"], e["b"]
            )
        })
        .collect();
    let o = lodestar_stdin(&["plan", "--jsonl"], &input);
    assert!(o.status.success(), "{o:?}");
    let out = stdout(&o);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), vectors.len());
    for (e, line) in vectors.iter().zip(lines) {
        let r: serde_json::Value = serde_json::from_str(line).unwrap();
        let want = e["time"].as_f64().unwrap();
        let got = r["time_s"].as_f64().unwrap();
        assert!((got - want).abs() <= 1e-9 * want + 1e-15, "{e} → {line}");
        // Integrate the primitives: they reach the goal.
        let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.0f64);
        for p in r["primitives"].as_array().unwrap() {
            if let Some(a) = p.get("rotate_rad") {
                yaw += a.as_f64().unwrap();
            } else {
                let d = p["translate_m"].as_f64().unwrap();
                x += d * yaw.cos();
                y += d * yaw.sin();
            }
        }
        let g: Vec<f64> = e["goal"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let tol = 1e-9 * (1.0 + g[0].hypot(g[1]));
        let dyaw = (yaw - g[2])
            .sin()
            .abs()
            .max((1.0 - (yaw - g[2]).cos()).abs());
        assert!(
            (x - g[0]).abs() <= tol && (y - g[1]).abs() <= tol && dyaw <= 1e-9,
            "{line}"
        );
    }
}

#[test]
fn jsonl_malformed_lines_get_an_error_line_and_the_run_goes_on() {
    let input = [
        r#"{"goal": [0, 3, 0], "half_axle_m": 1, "wheel_speed_m_s": 1}"#,
        "not json",
        "",
        r#"{"goal": [1, 2]}"#,
        r#"{"goal": [1, 2, "NaN"]}"#,
        r#"{"goal": [1, 2, 3], "half_axle_m": 0}"#,
        r#"{"goal": [1, 2, 3], "wheel_speed_m_s": -1}"#,
        r#"{"goal": [1, 2, 3], "half_axle_m": 1e999}"#,
        r#"[1, 2, 3]"#,
        r#"{"goal": [2, 0, 0]}"#,
    ]
    .join("\n");
    let o = lodestar_stdin(&["plan", "--jsonl"], &input);
    assert!(o.status.success(), "{o:?}");
    let out = stdout(&o);
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 10, "{out}");
    assert!((lines[0]["time_s"].as_f64().unwrap() - (3.0 + std::f64::consts::PI)).abs() < 1e-12);
    for (i, l) in lines.iter().enumerate().take(9).skip(1) {
        assert!(l["error"].is_string(), "line {i}: {l}");
        assert!(l.get("time_s").is_none(), "line {i}: {l}");
    }
    // Defaults (P3-DX, 0.5 m/s) when the parameters are left out.
    assert!(
        (lines[9]["time_s"].as_f64().unwrap() - 4.0).abs() < 1e-12,
        "{}",
        lines[9]
    );
}

#[test]
fn bad_arguments_exit_2_with_a_message() {
    for args in [
        &["plan"][..],
        &["plan", "--goal", "1,2"],
        &["plan", "--goal", "1,2,3,4"],
        &["plan", "--goal", "1,nan,3"],
        &["plan", "--goal", "1,x,3"],
        &["plan", "--goal", "1,2,inf"],
        &["plan", "--goal", "1,2,3", "--half-axle", "0"],
        &["plan", "--goal", "1,2,3", "--half-axle", "-0.2"],
        &["plan", "--goal", "1,2,3", "--half-axle", "NaN"],
        &["plan", "--goal", "1,2,3", "--wheel-speed", "0"],
        &["plan", "--goal", "1,2,3", "--wheel-speed", "-1"],
        &[
            "plan",
            "--goal",
            "1,2,3",
            "--profile",
            "/nonexistent/profile.toml",
        ],
        &["plan", "--goal", "1,2,3", "--jsonl"],
        &["plan", "--bogus"],
    ] {
        let o = lodestar(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {o:?}");
        assert!(!o.stderr.is_empty(), "{args:?}: no message");
        assert!(
            !String::from_utf8_lossy(&o.stderr).contains("panicked"),
            "{args:?}: {o:?}"
        );
    }
}
