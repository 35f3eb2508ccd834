//! `estimator-rate` — the paper's Section 8.1 and Figure 6: the geometric θ estimator
//! (Section 6.1) run at 20, 4 and 1 Hz on a noisy straight drive.
//!
//! # Setup
//! - 5 s simulated at 20 Hz from `q₀ = (0, 0, π/2)`, commanded `v = 1 m/s`, `ω = 0`, with the
//!   inputs held constant over each step, so the robot moves on one arc per step (the paper's
//!   words). The simulator integrates each arc exactly.
//! - The noise on the inputs: the paper does not give it; we use Table 1's Gaussian disturbance G
//!   (σ = 0.5 units, one draw per step for both channels) with its calibrated input gains
//!   ([`crate::table1::DisturbanceKind::calibrated`]), and Table 1's landmark
//!   ([`crate::table1::LANDMARK`]).
//! - The estimator gets a noise-free reading every 1, 5 or 20 steps (20, 4, 1 Hz) and its
//!   estimate is held between readings (Figure 6's caption); `ε_θ = θ̂ − θ` is sampled at every
//!   20 Hz step `t = 0.05 … 5 s`, and its MSE averaged over `--trials` trials.
//!
//! At 20 Hz the motion between readings *is* one arc, so by Theorem 2 the error is zero up to
//! rounding (the paper reports 3.85e-7 rad², presumably its own integrator's error). At 4 and
//! 1 Hz the error comes from the arcs the estimator does not see and from holding the estimate.

use crate::euler::euler_step;
use crate::paper;
use crate::plot::{self, LineChart, Series};
use crate::table::{Table, cell, fmt_num};
use crate::table1::{DisturbanceKind, LANDMARK};
use crate::{
    ExperimentError, ExperimentName, Outcome, Progress, RunOptions, Session, files_json, num,
    trial_seeds,
};
use lodestar_algo::estimator::GeometricEstimator;
use lodestar_algo::geometry::{Pose, world_to_reduced};
use lodestar_algo::sim::{SimConfig, Simulator};
use serde_json::json;

/// Simulation step, seconds (20 Hz).
pub const DT_S: f64 = 0.05;
/// Number of steps (5 s).
pub const STEPS: usize = 100;
/// Commanded forward speed, m/s.
pub const V_M_S: f64 = 1.0;
/// Steps between estimator updates for 20, 4 and 1 Hz.
pub const DECIMATION: [usize; 3] = [1, 5, 20];

/// The errors of one trial: `ε_θ(t_k)` for `k = 1 … STEPS` at each rate.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// Sample times, seconds.
    pub t_s: Vec<f64>,
    /// `ε_θ` per rate (in [`DECIMATION`] order), radians.
    pub eps_rad: [Vec<f64>; 3],
    /// The same with the forward-Euler plant ([`crate::euler`]), same draws.
    pub eps_euler_rad: [Vec<f64>; 3],
}

/// Runs one trial with simulator seed `seed`.
pub fn run_trial(seed: u64) -> Result<Trial, ExperimentError> {
    let kind = DisturbanceKind::G;
    let cfg = SimConfig {
        disturbance: kind.disturbance(),
        disturbance_input: kind.calibrated(),
        seed,
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(cfg, Pose::START, LANDMARK)?;
    let mut ests = DECIMATION.map(|_| GeometricEstimator::new(Pose::START.theta_rad));
    let mut ests_euler = ests;
    let mut euler = Pose::START;
    for e in ests.iter_mut().chain(ests_euler.iter_mut()) {
        e.update(sim.true_reading());
    }
    let mut t_s = Vec::with_capacity(STEPS);
    let mut eps_rad: [Vec<f64>; 3] = Default::default();
    let mut eps_euler_rad: [Vec<f64>; 3] = Default::default();
    for k in 1..=STEPS {
        sim.step(V_M_S, 0.0, DT_S)?;
        let (va, wa) = sim.applied();
        euler = euler_step(&euler, va, wa, DT_S);
        let reading = sim.true_reading();
        let reading_euler = world_to_reduced(&euler, LANDMARK);
        let theta = sim.pose().theta_rad;
        t_s.push(k as f64 * DT_S);
        for i in 0..DECIMATION.len() {
            if k % DECIMATION[i] == 0 {
                ests[i].update(reading);
                ests_euler[i].update(reading_euler);
            }
            eps_rad[i].push(ests[i].theta_rad() - theta);
            eps_euler_rad[i].push(ests_euler[i].theta_rad() - euler.theta_rad);
        }
    }
    Ok(Trial {
        t_s,
        eps_rad,
        eps_euler_rad,
    })
}

/// The results: per rate, the MSE averaged over trials and the largest |ε_θ|; the first trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Results {
    /// Mean over trials of the per-trial MSE(ε_θ), rad², per rate.
    pub mse_rad2: [f64; 3],
    /// Largest |ε_θ| over all trials and samples, rad, per rate.
    pub max_abs_rad: [f64; 3],
    /// Mean MSE(ε_θ) with the Euler plant, rad², per rate.
    pub mse_euler_rad2: [f64; 3],
    /// Number of trials.
    pub trials: usize,
    /// The first trial (for Figure 6).
    pub first: Trial,
}

/// Runs `trials` trials seeded from `seed`.
pub fn compute(trials: usize, seed: u64, progress: &Progress) -> Result<Results, ExperimentError> {
    let mut mse = [0.0; 3];
    let mut mse_euler = [0.0; 3];
    let mut max_abs = [0.0f64; 3];
    let mut first = None;
    for s in trial_seeds(seed, 0, trials) {
        let tr = run_trial(s)?;
        for i in 0..3 {
            mse[i] += crate::stats::mse(&tr.eps_rad[i]) / trials as f64;
            mse_euler[i] += crate::stats::mse(&tr.eps_euler_rad[i]) / trials as f64;
            max_abs[i] = max_abs[i].max(crate::stats::max(
                &tr.eps_rad[i].iter().map(|e| e.abs()).collect::<Vec<_>>(),
            ));
        }
        first.get_or_insert(tr);
        progress.inc();
    }
    let first = first.ok_or_else(|| ExperimentError::InvalidOption("no trials".into()))?;
    Ok(Results {
        mse_rad2: mse,
        max_abs_rad: max_abs,
        mse_euler_rad2: mse_euler,
        trials,
        first,
    })
}

/// The markdown table.
pub fn markdown(r: &Results) -> String {
    let mut t = Table::new(
        "Section 8.1: geometric θ estimator at 20 / 4 / 1 Hz — ours (paper)",
        &["statistic", "20 Hz (n = N)", "4 Hz", "1 Hz"],
    );
    t.row(
        "MSE ε_θ [rad²]",
        (0..3)
            .map(|i| cell(r.mse_rad2[i], Some(paper::ESTIMATOR_RATE_MSE_RAD2[i])))
            .collect(),
    );
    t.row(
        "MSE ε_θ, Euler plant (hypothesis) [rad²]",
        (0..3)
            .map(|i| cell(r.mse_euler_rad2[i], Some(paper::ESTIMATOR_RATE_MSE_RAD2[i])))
            .collect(),
    );
    t.row(
        "max |ε_θ| [rad]",
        (0..3)
            .map(|i| {
                format!(
                    "{} (< {})",
                    fmt_num(r.max_abs_rad[i]),
                    fmt_num(paper::ESTIMATOR_RATE_BOUND_RAD)
                )
            })
            .collect(),
    );
    let g = DisturbanceKind::G.calibrated();
    t.note("Cells: ours (paper). ε_θ = θ̂ − θ, the estimate held between readings, sampled at 20 Hz over 5 s.");
    t.note(format!(
        "Straight drive v = 1 m/s, ω = 0, 20 Hz, inputs held per step (exact arcs); noise = Table 1's G (σ = 0.5, on_v = {:.4}, on_ω = {:.4}); landmark ({}, {}) m; MSE averaged over {} trials. At 20 Hz the estimator is exact (Theorem 2): ours is rounding error; the Euler row re-runs the same draws through a forward-Euler integrator (what we infer the paper's simulation was), which is not an arc per step.",
        g.on_v, g.on_omega, LANDMARK.x_m, LANDMARK.y_m, r.trials
    ));
    t.to_markdown()
}

/// The JSON object.
pub fn to_json(r: &Results, seed: u64, files: &[std::path::PathBuf]) -> serde_json::Value {
    let rates: Vec<serde_json::Value> = (0..3)
        .map(|i| {
            json!({
                "rate_hz": paper::ESTIMATOR_RATE_HZ[i],
                "mse_rad2": num(r.mse_rad2[i]),
                "mse_euler_rad2": num(r.mse_euler_rad2[i]),
                "max_abs_rad": num(r.max_abs_rad[i]),
                "paper_mse_rad2": paper::ESTIMATOR_RATE_MSE_RAD2[i],
            })
        })
        .collect();
    json!({
        "experiment": ExperimentName::EstimatorRate.as_str(),
        "seed": seed,
        "trials": r.trials,
        "rates": rates,
        "paper_bound_rad": paper::ESTIMATOR_RATE_BOUND_RAD,
        "files": files_json(files),
    })
}

/// Figure 6: ε_θ against t for the three rates (first trial), held between readings; with the
/// exact plant or (`euler`) the forward-Euler one.
pub fn figure6(r: &Results, euler: bool) -> LineChart {
    let eps = if euler {
        &r.first.eps_euler_rad
    } else {
        &r.first.eps_rad
    };
    let series = (0..3)
        .map(|i| {
            Series::held(
                format!("{} Hz", paper::ESTIMATOR_RATE_HZ[i]),
                None,
                &r.first.t_s,
                eps[i].iter().copied(),
            )
        })
        .collect();
    let b = paper::ESTIMATOR_RATE_BOUND_RAD;
    LineChart {
        title: format!(
            "Figure 6: error of the geometric θ estimate at 20 / 4 / 1 Hz{}",
            if euler { " (Euler plant)" } else { "" }
        ),
        x_label: "t [s]".into(),
        y_label: "ε_θ = θ̂ − θ [rad]".into(),
        series,
        guides: vec![(b, format!("+{b} rad")), (-b, format!("−{b} rad"))],
    }
}

/// `lodestar experiment estimator-rate`.
pub fn run(opts: &RunOptions) -> Result<Outcome, ExperimentError> {
    let mut s = Session::new(ExperimentName::EstimatorRate, opts)?;
    let r = s.compute(s.trials(), compute)?;
    for (name, euler) in [
        ("estimator_rate_fig6.svg", false),
        ("estimator_rate_fig6_euler.svg", true),
    ] {
        s.svg(name, || plot::line_chart(&figure6(&r, euler)))?;
    }
    Ok(s.outcome(&r, markdown, to_json))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_grows_as_the_rate_drops_and_is_exact_at_the_simulation_rate() {
        let p = Progress::hidden();
        let r = compute(3, 4, &p).unwrap();
        assert!(r.mse_rad2[0] < 1e-20, "{:?}", r.mse_rad2);
        assert!(r.mse_rad2[0] < r.mse_rad2[1] && r.mse_rad2[1] < r.mse_rad2[2]);
        assert!(r.max_abs_rad[2] > 0.0);
        // The Euler plant is not an arc per step: a small error at the simulation rate too.
        assert!(r.mse_euler_rad2[0] > 1e-12 && r.mse_euler_rad2[0] < r.mse_euler_rad2[1]);
        assert_eq!(r.first.t_s.len(), STEPS);
    }

    /// Finding 1 of the README: the forward-Euler plant gives the paper's order of magnitude at
    /// 20 Hz (3.85e-7 rad²), where the exact plant gives rounding error.
    #[test]
    fn euler_plant_gives_the_papers_order_of_magnitude_at_20_hz() {
        let p = Progress::hidden();
        let r = compute(30, 8, &p).unwrap();
        let paper = paper::ESTIMATOR_RATE_MSE_RAD2[0];
        assert!(
            r.mse_euler_rad2[0] > 0.1 * paper && r.mse_euler_rad2[0] < 10.0 * paper,
            "{:?}",
            r.mse_euler_rad2
        );
    }
}
