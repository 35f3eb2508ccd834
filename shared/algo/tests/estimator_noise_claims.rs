//! The fused heading estimator against the paper's geometric method and the odometry, over fixed
//! seeds, against the simulator's true heading (issue 8 §2).
//!
//! The `estimator-noise` experiment (`lodestar experiment estimator-noise`) measured, over 30
//! trials with the detector's readings on simulated URG-04LX scans and the paper's G
//! disturbance, a fused heading RMS of about 0.2× the paper method's on a drive past the
//! landmark and on a spin in place. These tests check the claims with slack (≤ 0.5×) on fewer,
//! different seeds, plus exactness on noiseless arcs and robustness to lost readings and abeam
//! passes. `cargo test -p lodestar-algo --test estimator_noise_claims`.

use lodestar_algo::detector::{Detector, DetectorConfig};
use lodestar_algo::estimator::{
    FusedConfig, FusedEstimator, GeometricEstimator, OdometryHeading, Quality,
};
use lodestar_algo::geometry::{Pose, Reduced, World};
use lodestar_algo::laser::urg::Motion;
use lodestar_algo::laser::{Cylinder, LaserRig, Scan, Scene, UrgConfig};
use lodestar_algo::profile::RobotProfile;
use lodestar_algo::sim::{Disturbance, DisturbanceInput, EncoderModel, SimConfig, Simulator};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::FRAC_PI_2;

/// The paper's G disturbance (σ = 0.5) with Table 1's calibrated input gains
/// (`lodestar_experiments::table1::CALIBRATED`).
fn paper_g(seed: u64) -> SimConfig {
    SimConfig {
        disturbance: Disturbance::Gaussian { sigma: 0.5 },
        disturbance_input: DisturbanceInput {
            on_v: 0.640685,
            on_omega: 0.536519,
            independent_draws: false,
        },
        seed,
        ..SimConfig::default()
    }
}

/// The experiment's fused configuration for detector readings.
fn fused_cfg() -> FusedConfig {
    FusedConfig {
        reading_sigma_m: 0.002,
        reading_sigma_rel: 0.0,
        odometry_sigma_rad: 0.03,
        ..FusedConfig::default()
    }
}

#[derive(Debug, Clone, Copy)]
enum Drive {
    /// Straight 4 m at 0.5 m/s past a landmark 1 m to the right.
    Past,
    /// 6.4 rad in place at 0.8 rad/s.
    Spin,
}

impl Drive {
    fn landmark(self) -> World {
        match self {
            Drive::Past => World::new(1.0, 2.0),
            Drive::Spin => World::new(0.5, 2.0),
        }
    }
    fn command(self) -> (f64, f64) {
        match self {
            Drive::Past => (0.5, 0.0),
            Drive::Spin => (0.0, 0.8),
        }
    }
}

/// Mean squared heading errors `[paper, odometry, fused]` over one 80-step (8 s) run at 10 Hz
/// with detector readings; `drop` is the probability that a reading is lost.
fn run(drive: Drive, cfg: SimConfig, drop: f64) -> [f64; 3] {
    let l = drive.landmark();
    let mut sim = Simulator::new(cfg, Pose::START, l).unwrap();
    let profile = RobotProfile::p3dx();
    let mut rig = LaserRig::new(&profile.lasers, UrgConfig::default()).unwrap();
    let mut det = Detector::new(DetectorConfig::new(0.2)).unwrap();
    let scene = Scene {
        landmark: Some(Cylinder {
            centre: l,
            diameter_m: 0.2,
        }),
        ..Scene::default()
    };
    let mut scan = Scan::new_boxed();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(7);
    let mut paper = GeometricEstimator::new(FRAC_PI_2);
    let mut odo = OdometryHeading::new(FRAC_PI_2);
    let mut fused = FusedEstimator::with_config(fused_cfg());
    let mut se = [0.0; 3];
    for k in 0..=80 {
        if k > 0 {
            let (v, w) = drive.command();
            sim.step(v, w, 0.1).unwrap();
        }
        rig.simulate(
            &scene,
            &sim.pose(),
            Motion::default(),
            &mut rng,
            0.0,
            &mut scan,
        );
        let mut r = det
            .detect(&scan)
            .centre()
            .unwrap_or(Reduced::new(f64::NAN, f64::NAN));
        if k > 0 && rng.random::<f64>() < drop {
            r = Reduced::new(f64::NAN, f64::NAN);
        }
        let odom = sim.odometry().theta_rad;
        let est = [
            paper.update(r).theta_rad,
            odo.update(odom).theta_rad,
            fused.update(r, odom).theta_rad,
        ];
        if k > 0 {
            for (s, e) in se.iter_mut().zip(est) {
                assert!(e.is_finite());
                *s += (e - sim.pose().theta_rad).powi(2) / 80.0;
            }
        }
    }
    se
}

/// RMS over trials (√ of the mean MSE) per estimator.
fn rms(drive: Drive, seeds: std::ops::Range<u64>, drop: f64) -> [f64; 3] {
    let n = seeds.end - seeds.start;
    let mut m = [0.0; 3];
    for s in seeds {
        for (a, b) in m.iter_mut().zip(run(drive, paper_g(1000 + s), drop)) {
            *a += b / n as f64;
        }
    }
    m.map(f64::sqrt)
}

#[test]
fn fused_halves_the_paper_method_driving_past_the_landmark() {
    let [paper, odo, fused] = rms(Drive::Past, 0..6, 0.0);
    // Measured over 30 trials: 8.0° paper, 9.1° odometry, 1.6° fused.
    assert!(fused < 0.5 * paper, "fused {fused} vs paper {paper}");
    assert!(fused < 0.5 * odo, "fused {fused} vs odometry {odo}");
}

#[test]
fn fused_halves_the_paper_method_spinning_in_place() {
    let [paper, odo, fused] = rms(Drive::Spin, 0..6, 0.0);
    // Measured over 30 trials: 8.6° paper, 10.1° odometry, 1.5° fused.
    assert!(fused < 0.5 * paper, "fused {fused} vs paper {paper}");
    assert!(fused < 0.5 * odo, "fused {fused} vs odometry {odo}");
}

#[test]
fn lost_readings_cost_the_fused_estimator_little() {
    // A fifth of the readings lost at random: the paper's method spans the gaps with one arc
    // (wrong under G); the fused one coasts on the odometry and measures across the gap.
    let [paper, _, fused] = rms(Drive::Past, 0..6, 0.2);
    let [_, _, fused_all] = rms(Drive::Past, 0..6, 0.0);
    assert!(fused < 0.5 * paper, "fused {fused} vs paper {paper}");
    assert!(fused < 2.0 * fused_all, "lost {fused} vs all {fused_all}");
}

/// Theorem 2's setting through the simulator: piecewise-constant random inputs with the G
/// disturbance, one noiseless reading per step. Exact with the default configuration when the
/// odometry sees the disturbance (`at_wheels = 1`), and with a noiseless reading configuration
/// whatever the odometry (here dead reckoning of the commands, off by degrees).
#[test]
fn exact_on_noiseless_arcs() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    for trial in 0..20 {
        for at_wheels in [0.0, 1.0] {
            let cfg = SimConfig {
                encoder: EncoderModel {
                    at_wheels,
                    ticks_per_m: None,
                },
                ..paper_g(trial)
            };
            let l = World::new(rng.random_range(-3.0..3.0), rng.random_range(1.0..4.0));
            let mut sim = Simulator::new(cfg, Pose::START, l).unwrap();
            let mut fused = FusedEstimator::with_config(if at_wheels == 1.0 {
                FusedConfig::default()
            } else {
                FusedConfig {
                    reading_sigma_m: 0.0,
                    reading_sigma_rel: 0.0,
                    ..FusedConfig::default()
                }
            });
            fused.update(sim.true_reading(), sim.odometry().theta_rad);
            let mut all_good = true;
            for _ in 0..100 {
                let (v, w) = (rng.random_range(-0.5..0.5), rng.random_range(-1.5..1.5));
                sim.step(v, w, 0.05).unwrap();
                let e = fused.update(sim.true_reading(), sim.odometry().theta_rad);
                all_good &= e.quality == Quality::Good;
            }
            let err = fused.theta_rad() - sim.pose().theta_rad;
            if all_good {
                assert!(
                    err.abs() < 1e-9,
                    "trial {trial} at_wheels {at_wheels}: {err}"
                );
            }
            if at_wheels == 0.0 {
                let odo_err = sim.odometry().theta_rad - sim.pose().theta_rad;
                assert!(
                    odo_err.abs() > 1e-3,
                    "the odometry should be off: {odo_err}"
                );
            }
        }
    }
}

#[test]
fn abeam_pass_is_flagged_or_weighted_never_nan() {
    // A noisy straight drive exactly through abeam (y: 0.25 → −0.25 in 0.05 m steps): the paper's
    // method integrates the noise divided by |y_i + y_{i−1}|; the fused one leans on the (here
    // exact) odometry there.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut se_paper, mut se_fused) = (0.0, 0.0);
    for _ in 0..50 {
        let mut paper = GeometricEstimator::new(FRAC_PI_2);
        let mut fused = FusedEstimator::with_config(fused_cfg());
        for k in 0..=10 {
            let y = 0.25 - 0.05 * k as f64;
            let n = |rng: &mut ChaCha8Rng| 0.002 * (rng.random::<f64>() - 0.5) * 3.46;
            let r = Reduced::new(1.0 + n(&mut rng), y + n(&mut rng));
            let p = paper.update(r);
            let f = fused.update(r, 0.0);
            assert!(p.theta_rad.is_finite() && f.theta_rad.is_finite());
        }
        se_paper += (paper.theta_rad() - FRAC_PI_2).powi(2) / 50.0;
        se_fused += (fused.theta_rad() - FRAC_PI_2).powi(2) / 50.0;
    }
    let (paper, fused) = (se_paper.sqrt(), se_fused.sqrt());
    println!("abeam final RMS: paper {paper}, fused {fused}");
    assert!(fused < 0.5 * paper, "fused {fused}, paper {paper}");
}
