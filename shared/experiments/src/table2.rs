//! `table2` — the paper's Section 8.3 and Table 2: a straight line against a half-circle arc,
//! both from (0, 0) to (0, 2), under uniform input noise; the final heading by odometry and by
//! the geometric estimator, and the final distance to (0, 2).
//!
//! # Setup
//! - Both trajectories run open loop at `v = 1 m/s` (the paper gives no speed), 20 Hz, inputs
//!   held per step: the line `ω = 0` for 2 s from `(0, 0, π/2)`; the half circle of radius 1 m
//!   `ω = v/r` counter-clockwise for π s from `(0, 0, 0)` (the last step shortened to end at π s),
//!   ending at `(0, 2, π)`. Positions are in the paper's frame of the section, `(0, 0) → (0, 2)`.
//! - Noise: the sim's uniform disturbance `d ~ U(−a, a)`, one draw per step for both channels,
//!   `v += on_v·d`, `ω += d`. The paper gives neither `a` nor how it enters, so [`calibrate`]
//!   fits `a` to the paper's odometry MAE on the line (2.691°; the odometry error is linear in
//!   `a`: closed form) and then `on_v` by bisection to the paper's final distance on the line
//!   (0.055 m). The arc's column is then a prediction.
//! - Odometry: the simulator's encoders with `at_wheels = 0`, i.e. dead reckoning of the
//!   commanded inputs (the paper's "numerical simulation of odometry"). Geometric: the estimator
//!   of Section 6.1 fed a noise-free reading every step. The landmark: Table 1's
//!   ([`crate::table1::LANDMARK`]).
//! - MAE over `--trials` trials of `|θ̂_final − θ_final|`, degrees.
//!
//! # Why a second plant
//! Our simulator integrates each step's arc exactly, so the geometric estimator, fed one reading
//! per step, is exact on both trajectories (Theorem 2). The paper's 0.032° / 2.897° (and its
//! 3.85e-7 rad² at 20 Hz in Section 8.1) are not zero: they are what a forward-**Euler**
//! integrator gives (translate along the old heading, then turn), which is not an arc, the more so
//! the faster the robot turns. The row "geometric, Euler plant" re-runs the same draws (the
//! simulator as the noise source, [`Simulator::applied`]) through an Euler integrator, as we
//! infer the paper's simulation did. It is a hypothesis, labelled as such.

use crate::euler::euler_step;
use crate::paper;
use crate::plot::{self, LineChart, PointGroup, Series};
use crate::table::{Table, cell};
use crate::table1::LANDMARK;
use crate::{
    ExperimentError, ExperimentName, Outcome, Progress, RunOptions, Session, bisect, files_json,
    num, trial_seeds,
};
use lodestar_algo::estimator::{Estimator, HeadingSource};
use lodestar_algo::geometry::frames::point_to_rep103;
use lodestar_algo::geometry::{Pose, Reduced, world_to_reduced};
use lodestar_algo::sim::{Disturbance, DisturbanceInput, SimConfig, Simulator};
use serde_json::json;
use std::f64::consts::PI;

/// Simulation step, seconds (20 Hz).
pub const DT_S: f64 = 0.05;
/// Forward speed, m/s.
pub const V_M_S: f64 = 1.0;
/// Radius of the half circle, metres.
pub const ARC_RADIUS_M: f64 = 1.0;
/// The goal of both trajectories (the section's frame), metres.
pub const GOAL: (f64, f64) = (0.0, 2.0);
/// Seed of the calibration runs.
pub const CALIBRATION_SEED: u64 = 0x7AB1E2;
/// Trials of the calibration runs.
pub const CALIBRATION_TRIALS: usize = 30;

/// The calibrated noise: half width `a` of `U(−a, a)` and its gain on v (see [`calibrate`]).
pub const CALIBRATED: Noise = Noise {
    half_width: 0.345173,
    on_v: 0.077913,
};

/// The input noise of a run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Noise {
    /// Half width `a` of the uniform draw, units (rad/s on ω).
    pub half_width: f64,
    /// Gain of the draw on v, (m/s) per unit.
    pub on_v: f64,
}

/// The two trajectories.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Path {
    /// The straight line (a time-optimal primitive).
    Line,
    /// The half-circle arc (not time-optimal).
    Arc,
}

impl Path {
    /// The start pose (the section's frame).
    pub fn start(self) -> Pose {
        match self {
            Path::Line => Pose::START,
            Path::Arc => Pose::new(0.0, 0.0, 0.0),
        }
    }

    /// The commanded inputs `(v, ω)` and the duration, seconds.
    pub fn inputs(self) -> (f64, f64, f64) {
        match self {
            Path::Line => (V_M_S, 0.0, GOAL.1 / V_M_S),
            Path::Arc => (V_M_S, V_M_S / ARC_RADIUS_M, PI * ARC_RADIUS_M / V_M_S),
        }
    }
}

/// The outcome of one run of one trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// `|θ̂ − θ|` at the end by odometry, degrees.
    pub odometry_err_deg: f64,
    /// `|θ̂ − θ|` at the end by the geometric estimator, degrees (exact plant).
    pub geometric_err_deg: f64,
    /// The same with the Euler plant, degrees.
    pub geometric_euler_err_deg: f64,
    /// Final distance to [`GOAL`], metres (exact plant).
    pub distance_m: f64,
    /// The true path (exact plant), the section's frame.
    pub path: Vec<Pose>,
}

/// Runs `path` once with `noise` and simulator seed `seed`.
pub fn run_once(path: Path, noise: Noise, seed: u64) -> Result<Run, ExperimentError> {
    let cfg = SimConfig {
        disturbance: Disturbance::Uniform {
            half_width: noise.half_width,
        },
        disturbance_input: DisturbanceInput {
            on_v: noise.on_v,
            on_omega: 1.0,
            independent_draws: false,
        },
        seed,
        ..SimConfig::default()
    };
    let start = path.start();
    let mut sim = Simulator::new(cfg, start, LANDMARK)?;
    let mut odo = Estimator::new(HeadingSource::Odometry, start.theta_rad);
    let mut geo = Estimator::new(HeadingSource::Geometric, start.theta_rad);
    let mut geo_euler = Estimator::new(HeadingSource::Geometric, start.theta_rad);
    let mut euler = start;
    let none = Reduced::new(f64::NAN, f64::NAN);
    odo.update(none, sim.odometry().theta_rad);
    geo.update(sim.true_reading(), f64::NAN);
    geo_euler.update(world_to_reduced(&euler, LANDMARK), f64::NAN);
    let (v, w, duration) = path.inputs();
    let mut out = vec![start];
    let mut t = 0.0;
    while duration - t > 1e-9 {
        let dt = DT_S.min(duration - t);
        sim.step(v, w, dt)?;
        let (va, wa) = sim.applied();
        euler = euler_step(&euler, va, wa, dt);
        odo.update(none, sim.odometry().theta_rad);
        geo.update(sim.true_reading(), f64::NAN);
        geo_euler.update(world_to_reduced(&euler, LANDMARK), f64::NAN);
        out.push(sim.pose());
        t += dt;
    }
    let q = sim.pose();
    let err = |a: f64, b: f64| (a - b).abs().to_degrees();
    Ok(Run {
        odometry_err_deg: err(odo.theta_rad(), q.theta_rad),
        geometric_err_deg: err(geo.theta_rad(), q.theta_rad),
        geometric_euler_err_deg: err(geo_euler.theta_rad(), euler.theta_rad),
        distance_m: (q.x_m - GOAL.0).hypot(q.y_m - GOAL.1),
        path: out,
    })
}

/// Means over trials of one trajectory.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Summary {
    /// MAE of the final heading by odometry, degrees.
    pub mae_odometry_deg: f64,
    /// MAE of the final heading by the geometric estimator (exact plant), degrees.
    pub mae_geometric_deg: f64,
    /// MAE of the final heading by the geometric estimator (Euler plant), degrees.
    pub mae_geometric_euler_deg: f64,
    /// Mean final distance to the goal, metres.
    pub mean_distance_m: f64,
}

fn summarize(runs: &[Run]) -> Summary {
    let m = |f: fn(&Run) -> f64| crate::stats::mean(&runs.iter().map(f).collect::<Vec<_>>());
    Summary {
        mae_odometry_deg: m(|r| r.odometry_err_deg),
        mae_geometric_deg: m(|r| r.geometric_err_deg),
        mae_geometric_euler_deg: m(|r| r.geometric_euler_err_deg),
        mean_distance_m: m(|r| r.distance_m),
    }
}

/// Runs `path` over `seeds`.
pub fn run_path(path: Path, noise: Noise, seeds: &[u64]) -> Result<Vec<Run>, ExperimentError> {
    seeds.iter().map(|&s| run_once(path, noise, s)).collect()
}

/// Calibrates the noise (see the module docs): `a` from the odometry MAE on the line, then
/// `on_v` by bisection on `[0, 4]` from the final distance on the line.
pub fn calibrate() -> Result<Noise, ExperimentError> {
    let seeds = trial_seeds(CALIBRATION_SEED, 0, CALIBRATION_TRIALS);
    let eval = |n: Noise| run_path(Path::Line, n, &seeds).map(|r| summarize(&r));
    let unit = eval(Noise {
        half_width: 1.0,
        on_v: 0.0,
    })?
    .mae_odometry_deg;
    if unit.is_nan() || unit <= 0.0 {
        return Err(ExperimentError::Algo(
            "table2 calibration: the noise does not turn the robot".into(),
        ));
    }
    let half_width = paper::TABLE2_ODOMETRY_LINE_DEG / unit;
    let goal = paper::TABLE2_DISTANCE_LINE_M;
    let dist = |on_v: f64| eval(Noise { half_width, on_v }).map(|s| s.mean_distance_m - goal);
    let on_v = bisect(dist, 0.0, 4.0)?;
    Ok(Noise { half_width, on_v })
}

/// The results of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Results {
    /// The line's summary.
    pub line: Summary,
    /// The arc's summary.
    pub arc: Summary,
    /// Trials per trajectory.
    pub trials: usize,
    /// The line's runs.
    pub line_runs: Vec<Run>,
    /// The arc's runs.
    pub arc_runs: Vec<Run>,
}

/// Runs both trajectories `trials` times with [`CALIBRATED`] noise, seeded from `seed`.
pub fn compute(trials: usize, seed: u64, progress: &Progress) -> Result<Results, ExperimentError> {
    let line_runs = run_path(Path::Line, CALIBRATED, &trial_seeds(seed, 0, trials))?;
    progress.inc();
    let arc_runs = run_path(Path::Arc, CALIBRATED, &trial_seeds(seed, 1, trials))?;
    progress.inc();
    Ok(Results {
        line: summarize(&line_runs),
        arc: summarize(&arc_runs),
        trials,
        line_runs,
        arc_runs,
    })
}

/// The markdown table.
pub fn markdown(r: &Results) -> String {
    let mut t = Table::new(
        "Table 2 (Section 8.3): final heading, straight line vs half circle — ours (paper)",
        &["", "straight line", "arc of circle"],
    );
    // One row: the statistic `ours` of the line and of the arc, beside the paper's `(line, arc)`.
    let mut row = |label: &str, ours: fn(&Summary) -> f64, paper: (f64, f64)| {
        t.row(
            label,
            vec![
                cell(ours(&r.line), Some(paper.0)),
                cell(ours(&r.arc), Some(paper.1)),
            ],
        );
    };
    row(
        "MAE odometry [°]",
        |s| s.mae_odometry_deg,
        (
            paper::TABLE2_ODOMETRY_LINE_DEG,
            paper::TABLE2_ODOMETRY_ARC_DEG,
        ),
    );
    row(
        "MAE geometric estimator [°]",
        |s| s.mae_geometric_deg,
        (
            paper::TABLE2_GEOMETRIC_LINE_DEG,
            paper::TABLE2_GEOMETRIC_ARC_DEG,
        ),
    );
    row(
        "MAE geometric, Euler plant (hypothesis) [°]",
        |s| s.mae_geometric_euler_deg,
        (
            paper::TABLE2_GEOMETRIC_LINE_DEG,
            paper::TABLE2_GEOMETRIC_ARC_DEG,
        ),
    );
    row(
        "mean final distance to (0, 2) [m]",
        |s| s.mean_distance_m,
        (paper::TABLE2_DISTANCE_LINE_M, paper::TABLE2_DISTANCE_ARC_M),
    );
    t.note("Cells: ours (paper). Positions in the paper's frame of Section 8.3, (0, 0) → (0, 2); headings are differences, frame-free.");
    t.note(format!(
        "Open loop, v = 1 m/s, 20 Hz, {} trials each; uniform noise d ~ U(−a, a) per step, ω += d, v += on_v·d with a = {:.4}, on_v = {:.4}, calibrated on the line's odometry MAE and final distance (the arc is a prediction). Landmark ({}, {}) m. Odometry = dead reckoning of the commands.",
        r.trials, CALIBRATED.half_width, CALIBRATED.on_v, LANDMARK.x_m, LANDMARK.y_m
    ));
    t.note("Our simulator integrates exact arcs, so the geometric estimator (one reading per step) is exact (Theorem 2). The Euler row re-runs the same draws through a forward-Euler integrator, which we infer the paper used: it reproduces the paper's shape (≈ 0 on the line, degrees on the arc).");
    t.to_markdown()
}

/// The JSON object.
pub fn to_json(r: &Results, seed: u64, files: &[std::path::PathBuf]) -> serde_json::Value {
    let s = |x: &Summary| {
        json!({
            "mae_odometry_deg": num(x.mae_odometry_deg),
            "mae_geometric_deg": num(x.mae_geometric_deg),
            "mae_geometric_euler_deg": num(x.mae_geometric_euler_deg),
            "mean_distance_m": num(x.mean_distance_m),
        })
    };
    json!({
        "experiment": ExperimentName::Table2.as_str(),
        "seed": seed,
        "trials": r.trials,
        "line": s(&r.line),
        "arc": s(&r.arc),
        "paper": {
            "line": {"mae_odometry_deg": paper::TABLE2_ODOMETRY_LINE_DEG,
                     "mae_geometric_deg": paper::TABLE2_GEOMETRIC_LINE_DEG,
                     "mean_distance_m": paper::TABLE2_DISTANCE_LINE_M},
            "arc": {"mae_odometry_deg": paper::TABLE2_ODOMETRY_ARC_DEG,
                    "mae_geometric_deg": paper::TABLE2_GEOMETRIC_ARC_DEG,
                    "mean_distance_m": paper::TABLE2_DISTANCE_ARC_M},
        },
        "model": {"dt_s": DT_S, "v_m_s": V_M_S, "noise": {"half_width": num(CALIBRATED.half_width), "on_v": num(CALIBRATED.on_v)},
                  "landmark_world_m": [LANDMARK.x_m, LANDMARK.y_m]},
        "files": files_json(files),
    })
}

/// Points of a pose list in REP-103 (x = the section's y, y = −the section's x).
fn rep(poses: &[Pose]) -> Vec<(f64, f64)> {
    poses
        .iter()
        .map(|q| {
            let p = point_to_rep103(q.x_m, q.y_m);
            (p.x_m, p.y_m)
        })
        .collect()
}

fn paths_chart(r: &Results) -> LineChart {
    let mut series = Vec::new();
    for (k, (name, runs)) in [
        ("straight line", &r.line_runs),
        ("half circle", &r.arc_runs),
    ]
    .into_iter()
    .enumerate()
    {
        for (i, run) in runs.iter().take(10).enumerate() {
            series.push(Series {
                label: if i == 0 {
                    format!("{name} (10 trials)")
                } else {
                    String::new()
                },
                points: rep(&run.path),
                step: false,
                color: Some(k),
            });
        }
    }
    LineChart {
        title: "Section 8.3: noisy straight line and half circle, (0, 0) → (0, 2)".into(),
        x_label: "x [m] (REP-103: the section's y)".into(),
        y_label: "y [m] (REP-103: −the section's x)".into(),
        series,
        guides: Vec::new(),
    }
}

fn finals_chart(r: &Results) -> Result<String, ExperimentError> {
    let g = |label: &str, runs: &[Run]| PointGroup {
        label: label.into(),
        points: runs
            .iter()
            .filter_map(|run| run.path.last())
            .map(|q| {
                let p = point_to_rep103(q.x_m, q.y_m);
                (p.x_m, p.y_m)
            })
            .collect(),
    };
    let goal = point_to_rep103(GOAL.0, GOAL.1);
    plot::scatter(
        "Section 8.3: final positions (goal marked)",
        "x [m] (REP-103)",
        "y [m] (REP-103)",
        &[
            g("straight line", &r.line_runs),
            g("half circle", &r.arc_runs),
            PointGroup {
                label: "goal (0, 2)".into(),
                points: vec![(goal.x_m, goal.y_m)],
            },
        ],
    )
}

/// `lodestar experiment table2`.
pub fn run(opts: &RunOptions) -> Result<Outcome, ExperimentError> {
    let mut s = Session::new(ExperimentName::Table2, opts)?;
    let r = s.compute(2, compute)?;
    s.svg("table2_paths.svg", || plot::line_chart(&paths_chart(&r)))?;
    s.svg("table2_final_positions.svg", || finals_chart(&r))?;
    Ok(s.outcome(&r, markdown, to_json))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectories_end_at_the_goal_without_noise() {
        let quiet = Noise {
            half_width: 0.0,
            on_v: 0.0,
        };
        for p in [Path::Line, Path::Arc] {
            let r = run_once(p, quiet, 1).unwrap();
            assert!(r.distance_m < 1e-9, "{p:?}: {}", r.distance_m);
            assert!(r.odometry_err_deg < 1e-9 && r.geometric_err_deg < 1e-9);
        }
        // The Euler plant is not exact on the arc even without noise: the paper's error source.
        let arc = run_once(Path::Arc, quiet, 1).unwrap();
        assert!(
            arc.geometric_euler_err_deg > 0.1,
            "{}",
            arc.geometric_euler_err_deg
        );
    }

    #[test]
    fn geometric_beats_odometry_on_the_line_and_the_arc_costs_more() {
        let r = compute(8, 3, &Progress::hidden()).unwrap();
        assert!(
            r.line.mae_geometric_deg < 0.1 * r.line.mae_odometry_deg,
            "{:?}",
            r.line
        );
        assert!(
            r.line.mae_geometric_euler_deg < 0.1 * r.line.mae_odometry_deg,
            "{:?}",
            r.line
        );
        assert!(r.arc.mae_geometric_euler_deg > r.line.mae_geometric_euler_deg);
        assert!(r.arc.mae_odometry_deg > 0.0 && r.line.mae_odometry_deg > 0.0);
    }

    /// The constants are what the calibration gives with the current simulator.
    #[test]
    fn calibration_constants_are_current() {
        let got = calibrate().unwrap();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * (1.0 + b.abs());
        assert!(
            close(got.half_width, CALIBRATED.half_width) && close(got.on_v, CALIBRATED.on_v),
            "calibrated {got:?}, constant {CALIBRATED:?}"
        );
    }

    /// Prints the calibration, to paste into [`CALIBRATED`].
    #[test]
    #[ignore]
    fn print_calibration() {
        let n = calibrate().unwrap();
        println!("half_width = {:.6}, on_v = {:.6}", n.half_width, n.on_v);
        println!(
            "{}",
            markdown(&compute(30, 1, &Progress::hidden()).unwrap())
        );
    }
}
