//! The θ estimators driven by the simulator (issue 3 §1, §3): ground truth is the simulator's pose.
//!
//! - Theorem 2 (n ≥ N): the simulator holds its disturbed inputs constant over each step, so with
//!   one reading per step the geometric estimate is exact, whatever the disturbance.
//! - n < N (the paper's Section 8.1 at 4 Hz and 1 Hz): the error grows as readings thin out.
//! - Odometry: exact when the disturbance is all at the wheels, blind to it when at the ground.

use lodestar_algo::estimator::{Estimator, HeadingSource, Quality};
use lodestar_algo::geometry::{Pose, World};
use lodestar_algo::sim::{Disturbance, EncoderModel, SimConfig, Simulator};
use std::f64::consts::FRAC_PI_2;

const DT: f64 = 0.05; // the paper's 20 Hz

/// A 5 s straight-line drive at 0.6 m/s under `d`; the estimator sees every `every`-th step.
/// Returns the mean squared heading error over the run (held between readings, as Figure 6) and
/// the final error.
fn drive(cfg: SimConfig, source: HeadingSource, every: usize) -> (f64, f64) {
    let mut sim = Simulator::new(cfg, Pose::START, World::new(1.0, 4.0)).unwrap();
    let mut est = Estimator::new(source, FRAC_PI_2);
    est.update(sim.reading(), sim.odometry().theta_rad);
    let mut sq = 0.0;
    let n = 100;
    for k in 1..=n {
        sim.step(0.6, 0.0, DT).unwrap();
        if k % every == 0 {
            let e = est.update(sim.reading(), sim.odometry().theta_rad);
            assert_eq!(e.quality, Quality::Good);
        }
        sq += (est.theta_rad() - sim.pose().theta_rad).powi(2);
    }
    (sq / n as f64, est.theta_rad() - sim.pose().theta_rad)
}

fn gaussian(seed: u64) -> SimConfig {
    SimConfig {
        disturbance: Disturbance::Gaussian { sigma: 0.5 },
        seed,
        ..SimConfig::default()
    }
}

#[test]
fn theorem_2_under_every_disturbance() {
    let ds = [
        Disturbance::None,
        Disturbance::Gaussian { sigma: 0.5 },
        Disturbance::Uniform { half_width: 0.5 },
        Disturbance::Periodic {
            amplitude: 0.5,
            frequency_hz: 1.0,
        },
        Disturbance::Constant { bias: 0.3 },
    ];
    for d in ds {
        let cfg = SimConfig {
            disturbance: d,
            seed: 11,
            ..SimConfig::default()
        };
        let (mse, last) = drive(cfg, HeadingSource::Geometric, 1);
        assert!(last.abs() < 1e-9, "{d:?}: final error {last}");
        assert!(mse < 1e-18, "{d:?}: mse {mse}");
    }
}

#[test]
fn sparser_readings_give_larger_errors() {
    // Averaged over seeds so that the ordering is not luck.
    let mut mse = [0.0; 3];
    for seed in 0..10 {
        for (m, every) in mse.iter_mut().zip([1, 5, 20]) {
            *m += drive(gaussian(seed), HeadingSource::Geometric, every).0 / 10.0;
        }
    }
    assert!(mse[0] < 1e-18, "20 Hz: {}", mse[0]);
    assert!(mse[1] > 1e-6, "4 Hz: {}", mse[1]);
    assert!(mse[2] > mse[1], "1 Hz {} vs 4 Hz {}", mse[2], mse[1]);
}

#[test]
fn odometry_sees_only_the_wheel_share() {
    let at = |f| SimConfig {
        encoder: EncoderModel {
            at_wheels: f,
            ticks_per_m: None,
        },
        ..gaussian(5)
    };
    let (_, exact) = drive(at(1.0), HeadingSource::Odometry, 1);
    assert!(exact.abs() < 1e-12, "{exact}");
    // At the ground: the odometry heading stays at π/2 and the error is the truth's drift.
    let (_, blind) = drive(at(0.0), HeadingSource::Odometry, 1);
    assert!(blind.abs() > 0.05, "{blind}");
    let (_, geometric) = drive(at(0.0), HeadingSource::Geometric, 1);
    assert!(geometric.abs() < 1e-9);
}
