//! The in-process mission runner against ground truth: random goals and landmarks, the paper's
//! disturbances, open against closed loop, reproducibility.

use lodestar_algo::control::{Gains, Mode, Status};
use lodestar_algo::estimator::HeadingSource;
use lodestar_algo::geometry::frames::{Rep103Point, Rep103Pose};
use lodestar_algo::mission::{FeedforwardKind, MissionConfig, MissionReport, Outcome, Rates, run};
use lodestar_algo::planner::{PlannerParams, plan};
use lodestar_algo::sim::{Disturbance, DisturbanceInput, MeasurementNoise, SimConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// Distance from `p` to the segment `a`–`b`.
fn dist_to_segment(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let u = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - a.0 - u * dx).hypot(p.1 - a.1 - u * dy)
}

/// A random goal and a landmark 0.5–4.5 m from the start, at least 0.3 m from the planned path
/// (REP-103 start frame).
fn scenario(rng: &mut ChaCha8Rng) -> (Rep103Pose, Rep103Point) {
    let params = PlannerParams::default();
    loop {
        let goal = Rep103Pose::new(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-PI..PI),
        );
        let r = rng.random_range(0.5..4.5);
        let a = rng.random_range(-PI..PI);
        let lm = (r * a.cos(), r * a.sin());
        let p = plan(goal, &params).unwrap();
        let mut q = Rep103Pose::default();
        let mut clear = true;
        for s in &p.segments {
            let n = s.apply(q);
            clear &= dist_to_segment(lm, (q.x_m, q.y_m), (n.x_m, n.y_m)) >= 0.3;
            q = n;
        }
        if clear {
            return (goal, Rep103Point::new(lm.0, lm.1));
        }
    }
}

fn base(goal: Rep103Pose, landmark: Rep103Point) -> MissionConfig {
    MissionConfig {
        goal,
        landmark,
        ..MissionConfig::default()
    }
}

#[test]
fn closed_loop_without_disturbance_reaches_random_goals() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut worst = [(0.0f64, 0.0f64); 3];
    for i in 0..40 {
        let (goal, landmark) = scenario(&mut rng);
        // The hold feedforward (the default) tracks exactly with K = I. The paper's continuous
        // feedforward lags the held command (and saturates at the reference's peak, which is at
        // the wheel bound); it needs K = 3·I to converge within the settle time.
        for (v, (rates, ff, gains)) in [
            (Rates::PAPER_SIM, FeedforwardKind::Hold, Gains::PAPER_ND),
            (Rates::ROBOT, FeedforwardKind::Hold, Gains::PAPER_ND),
            (
                Rates::PAPER_SIM,
                FeedforwardKind::Continuous,
                Gains::uniform(3.0),
            ),
        ]
        .into_iter()
        .enumerate()
        {
            let cfg = MissionConfig {
                rates,
                feedforward: ff,
                gains,
                ..base(goal, landmark)
            };
            let r = run(cfg).unwrap();
            assert_eq!(r.outcome, Outcome::Done, "case {i}: {goal:?} {landmark:?}");
            assert!(
                r.position_error_m < 0.01 && r.yaw_error_rad.abs() < 0.5f64.to_radians(),
                "case {i} {rates:?} {ff:?}: goal {goal:?}, landmark {landmark:?}: \
                 error {} m, {} rad",
                r.position_error_m,
                r.yaw_error_rad
            );
            assert_eq!(r.bad_steps, 0);
            worst[v].0 = worst[v].0.max(r.position_error_m);
            worst[v].1 = worst[v].1.max(r.yaw_error_rad.abs());
            // The executed time is the references' (π/2 of the optimum) plus a few ticks.
            assert!(r.executed_time_s >= r.reference_time_s - 1e-9);
            assert!(
                (r.reference_time_s - r.optimal_time_s * PI / 2.0).abs() < 1e-9,
                "Σ τ = π/2 · optimal time"
            );
        }
    }
    // Measured (2026-12-13): hold 20 Hz and hold 12.5 Hz ~6e-13 m / 2e-13 rad; continuous
    // 20 Hz with K = 3·I 2.2 mm / 3.0 mrad (the switching tolerances).
    eprintln!("worst (position m, heading rad) per variant: {worst:?}");
    for w in &worst[..2] {
        assert!(
            w.0 < 1e-6 && w.1 < 1e-6,
            "hold feedforward is exact: {worst:?}"
        );
    }
}

/// The paper's disturbances with the sim's gains scaled to the P3-DX speeds (0.1 (m/s)/unit and
/// 0.1 (rad/s)/unit; the paper's units are not specified) and `K = 5·I`.
fn disturbed(
    d: Disturbance,
    seed: u64,
    goal: Rep103Pose,
    landmark: Rep103Point,
    mode: Mode,
) -> MissionReport {
    let cfg = MissionConfig {
        gains: Gains::PAPER_DISTURBED,
        mode,
        sim: SimConfig {
            disturbance: d,
            disturbance_input: DisturbanceInput {
                on_v: 0.1,
                on_omega: 0.1,
                independent_draws: false,
            },
            seed,
            ..SimConfig::default()
        },
        ..base(goal, landmark)
    };
    run(cfg).unwrap()
}

#[test]
fn closed_loop_beats_open_loop_under_each_disturbance() {
    let disturbances = [
        ("G", Disturbance::Gaussian { sigma: 0.5 }),
        (
            "P",
            Disturbance::Periodic {
                amplitude: 0.5,
                frequency_hz: 1.0,
            },
        ),
        ("C", Disturbance::Constant { bias: 1.0 }),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let scenarios: Vec<_> = (0..12).map(|_| scenario(&mut rng)).collect();
    for (name, d) in disturbances {
        let (mut open, mut closed, mut wins) = (0.0, 0.0, 0);
        for (seed, &(goal, lm)) in scenarios.iter().enumerate() {
            let o = disturbed(d, seed as u64, goal, lm, Mode::OpenLoop);
            let c = disturbed(d, seed as u64, goal, lm, Mode::ClosedLoop);
            assert_eq!(o.outcome, Outcome::Done);
            assert_eq!(c.outcome, Outcome::Done);
            open += o.position_error_m;
            closed += c.position_error_m;
            wins += usize::from(c.position_error_m < o.position_error_m);
        }
        let n = scenarios.len() as f64;
        eprintln!(
            "{name}: mean final position error open {:.4} m, closed {:.4} m, closed better in \
             {wins}/{}",
            open / n,
            closed / n,
            scenarios.len()
        );
        assert!(
            closed < 0.75 * open,
            "{name}: closed {closed} vs open {open}"
        );
        assert!(
            wins * 4 >= scenarios.len() * 3,
            "{name}: closed better in {wins} cases"
        );
    }
}

#[test]
fn same_seed_gives_a_bit_identical_report() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (goal, landmark) = scenario(&mut rng);
    let cfg = |seed| MissionConfig {
        gains: Gains::PAPER_DISTURBED,
        record_trace: true,
        rates: Rates::ROBOT,
        heading_source: HeadingSource::Geometric,
        sim: SimConfig {
            disturbance: Disturbance::Gaussian { sigma: 0.05 },
            measurement_noise: Some(MeasurementNoise {
                mean: 0.0,
                sigma: 0.005,
            }),
            seed,
            ..SimConfig::default()
        },
        ..base(goal, landmark)
    };
    let a = run(cfg(42)).unwrap();
    let b = run(cfg(42)).unwrap();
    let c = run(cfg(43)).unwrap();
    assert!(!a.trace.is_empty());
    // `{:?}` prints every f64 in its shortest round-trip form: equal strings are equal bits.
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    assert_ne!(format!("{a:?}"), format!("{c:?}"));
    // The trace is off by default and then empty.
    let d = run(MissionConfig {
        record_trace: false,
        ..cfg(42)
    })
    .unwrap();
    assert!(d.trace.is_empty());
    assert_eq!(d.position_error_m.to_bits(), a.position_error_m.to_bits());
}

#[test]
fn trace_follows_the_documented_tick_order() {
    let cfg = MissionConfig {
        record_trace: true,
        rates: Rates {
            sim_rate_hz: 50.0,
            estimator_divisor: 2,
            control_divisor: 5,
        },
        goal: Rep103Pose::new(1.0, 0.5, 0.3),
        landmark: Rep103Point::new(2.0, -1.0),
        ..MissionConfig::default()
    };
    let r = run(cfg).unwrap();
    assert_eq!(r.outcome, Outcome::Done);
    let rows = &r.trace;
    assert_eq!(rows.len() as u64, r.ticks + 1);
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row.tick, k as u64);
        assert_eq!(row.t_s, k as f64 / 50.0);
        assert_eq!(row.control_tick, k % 5 == 0);
        // Commands are held between controller ticks.
        if !row.control_tick {
            assert_eq!(row.command, rows[k - 1].command);
        }
        // θ̂ changes only on estimator ticks.
        if k % 2 != 0 {
            assert_eq!(row.theta_hat_rad, rows[k - 1].theta_hat_rad);
        }
    }
    // The first reading is the landmark's world position (start = identity).
    let lm = lodestar_algo::geometry::World::from_rep103(Rep103Point::new(2.0, -1.0));
    assert!((r.references.landmark.x_m - lm.x_m).abs() < 1e-15);
    assert!((r.references.landmark.y_m - lm.y_m).abs() < 1e-15);
    let last = rows.last().unwrap();
    assert_eq!(last.command.status, Status::Done);
    assert_eq!(last.truth, r.final_pose);
    assert_eq!(last.t_s, r.executed_time_s);
}

#[test]
fn bad_configuration_is_an_error_not_a_panic() {
    let bad = [
        MissionConfig {
            goal: Rep103Pose::new(f64::NAN, 0.0, 0.0),
            ..MissionConfig::default()
        },
        MissionConfig {
            rates: Rates {
                sim_rate_hz: 0.0,
                ..Rates::default()
            },
            ..MissionConfig::default()
        },
        MissionConfig {
            rates: Rates {
                control_divisor: 0,
                ..Rates::default()
            },
            ..MissionConfig::default()
        },
        MissionConfig {
            settle_s: f64::NAN,
            ..MissionConfig::default()
        },
        MissionConfig {
            landmark: Rep103Point::new(f64::INFINITY, 0.0),
            ..MissionConfig::default()
        },
        MissionConfig {
            gains: Gains::uniform(-1.0),
            ..MissionConfig::default()
        },
    ];
    for cfg in bad {
        assert!(run(cfg).is_err(), "{cfg:?}");
    }
    // The goal at the start: nothing to do.
    let r = run(MissionConfig {
        goal: Rep103Pose::default(),
        ..MissionConfig::default()
    })
    .unwrap();
    assert_eq!(r.outcome, Outcome::Done);
    assert_eq!(r.position_error_m, 0.0);
    assert_eq!(r.executed_time_s, 0.0);
}

#[test]
fn time_limit_ends_the_mission_and_is_reported() {
    let r = run(MissionConfig {
        goal: Rep103Pose::new(3.0, 1.0, 0.5),
        max_time_s: Some(1.0),
        ..MissionConfig::default()
    })
    .unwrap();
    assert_eq!(r.outcome, Outcome::TimeLimit);
    assert!((r.executed_time_s - 1.0).abs() < 1e-12);
    assert!(r.position_error_m > 0.5);
    assert!(!r.primitives.iter().all(|p| p.finished));
}

/// The heading source matters under a disturbance the encoders do not see (`at_wheels = 0`):
/// the geometric estimator follows the true heading, odometry dead-reckons the commands, so the
/// controller steers the wrong way and the robot ends far off.
#[test]
fn geometric_heading_beats_blind_odometry_under_disturbance() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    // [source] -> (Σ final position error m, Σ |final θ̂ error| rad)
    let mut sums = [(0.0, 0.0); 2];
    for seed in 0..8 {
        let (goal, landmark) = scenario(&mut rng);
        for (i, source) in [HeadingSource::Geometric, HeadingSource::Odometry]
            .into_iter()
            .enumerate()
        {
            let cfg = MissionConfig {
                heading_source: source,
                gains: Gains::PAPER_DISTURBED,
                sim: SimConfig {
                    disturbance: Disturbance::Constant { bias: 1.0 },
                    disturbance_input: DisturbanceInput {
                        on_v: 0.0,
                        on_omega: 0.05,
                        independent_draws: false,
                    },
                    seed,
                    ..SimConfig::default()
                },
                ..base(goal, landmark)
            };
            let r = run(cfg).unwrap();
            sums[i].0 += r.position_error_m / 8.0;
            sums[i].1 += r.theta_estimate_error_rad.abs() / 8.0;
        }
    }
    let [geo, odo] = sums;
    eprintln!("means (position m, |θ̂ − θ| rad): geometric {geo:?}, odometry {odo:?}");
    assert!(
        geo.0 < 0.2 * odo.0 && geo.1 < 0.2 * odo.1,
        "geometric {geo:?} vs odometry {odo:?}"
    );
}
