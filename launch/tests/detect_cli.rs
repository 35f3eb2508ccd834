//! `lodestar detect --jsonl` end to end with the built binary: scans generated from known scenes
//! (ray casting from the robot's centre, 1024 beams over 360°, datasheet-like noise and mm
//! quantisation, REP-103 robot frame), one JSON line each; the answers are compared with the
//! scenes' ground truth. Malformed lines must give `{"error": ...}` lines without stopping the run.

use lodestar_algo::geometry::frames::Rep103Point;
use lodestar_algo::geometry::{Pose, World};
use lodestar_algo::laser::{BoxObstacle, Cylinder, Scene, Wall};
use serde_json::{Value, json};
use std::f64::consts::PI;
use std::process::{Command, Stdio};

const D: f64 = 0.2;

/// A small deterministic noise source (xorshift + Box–Muller); the test needs no RNG crate.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * PI * v).cos()
    }
}

/// A room (REP-103 start frame: x forward, y left) with the robot at the origin facing +x.
fn scene(landmark_rep103: Option<(f64, f64)>) -> Scene {
    let p = |x: f64, y: f64| World::from_rep103(Rep103Point::new(x, y));
    let walls = [(-2.0, -3.0), (5.0, -3.0), (5.0, 3.5), (-2.0, 3.5)];
    Scene {
        landmark: landmark_rep103.map(|(x, y)| Cylinder {
            centre: p(x, y),
            diameter_m: D,
        }),
        cylinders: vec![
            Cylinder {
                centre: p(-1.0, -1.5),
                diameter_m: 0.45,
            },
            Cylinder {
                centre: p(3.5, -2.0),
                diameter_m: 0.08,
            },
        ],
        walls: (0..4)
            .map(|i| Wall {
                a: p(walls[i].0, walls[i].1),
                b: p(walls[(i + 1) % 4].0, walls[(i + 1) % 4].1),
            })
            .collect(),
        boxes: vec![BoxObstacle {
            centre: p(-1.2, 2.5),
            half_length_m: 0.3,
            half_width_m: 0.2,
            yaw_rad: 0.4,
        }],
    }
}

/// One JSON scan line of `scene` seen from the start pose (beam i at −π + i·2π/1024).
fn scan_line(scene: &Scene, noise: &mut Noise) -> String {
    let n = 1024;
    let da = 2.0 * PI / n as f64;
    let ranges: Vec<Value> = (0..n)
        .map(|i| {
            // REP-103 bearing b is the paper's world direction θ + b at the start (θ = π/2).
            let b = -PI + i as f64 * da;
            match scene.cast(Pose::START.position(), PI / 2.0 + b) {
                Some(h) if h.distance_m <= 5.6 => {
                    let s = (0.01f64).max(0.01 * h.distance_m) / 3.0;
                    let r = h.distance_m + s * noise.gauss();
                    json!((r * 1000.0).round() / 1000.0)
                }
                _ => Value::Null,
            }
        })
        .collect();
    json!({
        "angle_min_rad": -PI,
        "angle_increment_rad": da,
        "range_min_m": 0.02,
        "range_max_m": 5.6,
        "landmark_diameter_m": D,
        "ranges_m": ranges,
    })
    .to_string()
}

mod common;

fn run_detect(input: &str) -> Vec<Value> {
    let out = common::lodestar_stdin(&["detect", "--jsonl"], input);
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("each output line is JSON"))
        .collect()
}

#[test]
fn detects_known_landmarks_in_rep103_and_survives_malformed_lines() {
    let mut noise = Noise(0x9e37_79b9_7f4a_7c15);
    // Landmarks all around (left, right, behind — across the ±π wrap of the sweep).
    let truths = [
        (2.0, 0.5),
        (1.0, 2.0),
        (-1.5, -0.3),
        (-1.8, 0.0),
        (0.6, -1.2),
        (3.8, 1.5),
        (0.0, 1.0),
    ];
    let mut input = String::new();
    for &(x, y) in &truths {
        input += &scan_line(&scene(Some((x, y))), &mut noise);
        input.push('\n');
    }
    // No landmark: must not detect one among the clutter.
    input += &scan_line(&scene(None), &mut noise);
    input.push('\n');
    // Malformed lines.
    input += "{\"angle_min_rad\": 0}\n";
    input += "this is not json\n";
    input += &scan_line(&scene(Some((2.0, 0.5))), &mut noise).replace(
        "\"landmark_diameter_m\":0.2",
        "\"landmark_diameter_m\":-0.2",
    );
    input.push('\n');
    // And a good line after them.
    input += &scan_line(&scene(Some((1.5, -1.0))), &mut noise);
    input.push('\n');
    let out = run_detect(&input);
    assert_eq!(
        out.len(),
        truths.len() + 5,
        "one output line per input line"
    );
    for (k, &(x, y)) in truths.iter().enumerate() {
        let v = &out[k];
        assert_eq!(v["detected"], true, "scan {k}: {v}");
        let (gx, gy) = (v["x_m"].as_f64().unwrap(), v["y_m"].as_f64().unwrap());
        let e = (gx - x).hypot(gy - y);
        assert!(
            e < 0.03,
            "scan {k}: ({gx:.3}, {gy:.3}) vs ({x}, {y}): {e:.3} m"
        );
        assert!(v["beams"].as_u64().unwrap() >= 3);
    }
    let empty = &out[truths.len()];
    assert_eq!(empty["detected"], false, "{empty}");
    assert!(empty["x_m"].is_null());
    for (k, v) in out.iter().enumerate().skip(truths.len() + 1).take(3) {
        assert!(v["error"].is_string(), "line {k}: {v}");
    }
    let last = &out[truths.len() + 4];
    assert_eq!(last["detected"], true);
    assert!((last["x_m"].as_f64().unwrap() - 1.5).abs() < 0.03);
    assert!((last["y_m"].as_f64().unwrap() + 1.0).abs() < 0.03);
}

#[test]
fn without_jsonl_it_is_a_usage_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_lodestar"))
        .arg("detect")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn nan_tokens_and_nulls_are_invalid_beams_not_errors() {
    // Python's json writes NaN as a bare token: a scan of nothing but NaN/null is valid input
    // (a scan with no usable beam), not a malformed line.
    let line = "{\"angle_min_rad\": 0, \"angle_increment_rad\": 0.01, \"range_min_m\": 0.02, \"range_max_m\": 5.6, \"landmark_diameter_m\": 0.2, \"ranges_m\": [NaN, null, Infinity]}\n";
    let out = run_detect(line);
    assert_eq!(out.len(), 1);
    assert_eq!(out[0]["detected"], false, "{}", out[0]);
    assert_eq!(out[0]["reason"], "bad_scan");
}
