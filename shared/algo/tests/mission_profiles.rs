//! Issue 8 §1 and §3 against ground truth: the trapezoidal velocity profile (time, accuracy, wheel
//! bounds) and replanning (attempts, success under a seeded disturbance set).

use lodestar_algo::control::{Gains, Limits, ReferenceProfile, TRAPEZOID_SPEED_FRACTION};
use lodestar_algo::geometry::frames::{Rep103Point, Rep103Pose};
use lodestar_algo::mission::{MissionConfig, MissionReport, Outcome, ReplanPolicy, run};
use lodestar_algo::sim::{Disturbance, DisturbanceInput, SimConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// A goal 0.5–4 m away, any bearing and yaw, and a landmark 1–5 m from the start and at least
/// 1 m from the goal (the `missions` experiment's distribution), REP-103 start frame.
fn draw(rng: &mut ChaCha8Rng) -> (Rep103Pose, Rep103Point) {
    let r = rng.random_range(0.5..4.0);
    let b: f64 = rng.random_range(-PI..PI);
    let goal = Rep103Pose::new(r * b.cos(), r * b.sin(), rng.random_range(-PI..PI));
    loop {
        let rl = rng.random_range(1.0..5.0);
        let bl: f64 = rng.random_range(-PI..PI);
        let lm = Rep103Point::new(rl * bl.cos(), rl * bl.sin());
        if (lm.x_m - goal.x_m).hypot(lm.y_m - goal.y_m) >= 1.0 {
            return (goal, lm);
        }
    }
}

fn trapezoid(accel_m_s2: f64) -> Limits {
    Limits {
        wheel_accel_max_m_s2: accel_m_s2,
        ..Limits::default().trapezoid(TRAPEZOID_SPEED_FRACTION)
    }
}

fn mission(goal: Rep103Pose, landmark: Rep103Point, limits: Limits) -> MissionConfig {
    MissionConfig {
        goal,
        landmark,
        limits,
        ..MissionConfig::default()
    }
}

/// Prints the nominal time ratio of the trapezoid against the acceleration bound
/// (`cargo test -p lodestar-algo --test mission_profiles -- --ignored --nocapture`).
#[test]
#[ignore]
fn print_time_ratio_against_acceleration() {
    for a in [0.3, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0] {
        for f in [0.8, 0.9, 1.0] {
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            let mut ratios = Vec::new();
            let mut worst_err = 0.0f64;
            for _ in 0..100 {
                let (g, l) = draw(&mut rng);
                let lim = Limits {
                    wheel_accel_max_m_s2: a,
                    ..Limits::default().trapezoid(f)
                };
                let r = run(mission(g, l, lim)).unwrap();
                ratios.push(r.executed_time_s / r.optimal_time_s);
                worst_err = worst_err.max(r.position_error_m);
            }
            ratios.sort_by(f64::total_cmp);
            let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
            println!(
                "a = {a:>4} f = {f}: ratio mean {mean:.3} median {:.3} p90 {:.3} max {:.3}; worst err {worst_err:.2e}",
                ratios[50], ratios[90], ratios[99]
            );
        }
    }
}

fn time_ratio(r: &MissionReport) -> f64 {
    r.executed_time_s / r.optimal_time_s
}

#[test]
fn issue_8_trapezoid_missions_reach_the_goal_within_the_wheel_bounds() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let dt = 1.0 / 20.0;
    let mut fast_ratios = Vec::new();
    for i in 0..30 {
        let (goal, landmark) = draw(&mut rng);
        let cosine = run(mission(goal, landmark, Limits::default())).unwrap();
        for a in [Limits::P3DX_WHEEL_ACCEL_M_S2, 3.0] {
            let r = run(mission(goal, landmark, trapezoid(a))).unwrap();
            assert_eq!(r.outcome, Outcome::Done, "case {i}");
            assert!(
                r.references
                    .as_slice()
                    .iter()
                    .all(|p| p.profile == ReferenceProfile::Trapezoid)
            );
            // Ground truth: at the goal (< 1 cm, < 0.5°), and no worse than the cosine profile
            // beyond rounding (both track exactly with the hold feedforward).
            assert!(
                r.position_error_m < 0.01 && r.yaw_error_rad.abs() < 0.5f64.to_radians(),
                "case {i}, a = {a}: {} m, {} rad",
                r.position_error_m,
                r.yaw_error_rad
            );
            assert!(r.position_error_m <= cosine.position_error_m.max(1e-9));
            assert!(r.yaw_error_rad.abs() <= cosine.yaw_error_rad.abs().max(1e-9));
            // The wheels stay within f·v_max and a_max (the cosine's do not).
            assert!(r.peak_wheel_speed_m_s <= TRAPEZOID_SPEED_FRACTION * 0.5 + 1e-9);
            assert!(
                r.peak_wheel_accel_m_s2 <= a * (1.0 + 1e-9),
                "case {i}: {} m/s²",
                r.peak_wheel_accel_m_s2
            );
            assert_eq!(r.saturated_steps, 0);
            // The executed time is Σ τ plus at most one control tick per primitive.
            let n = r.references.len() as f64;
            assert!(r.executed_time_s >= r.reference_time_s - 1e-9);
            assert!(r.executed_time_s <= r.reference_time_s + n * dt + 1e-9);
            if a > 1.0 {
                fast_ratios.push(time_ratio(&r));
            }
        }
        assert!((time_ratio(&cosine) - PI / 2.0).abs() < 0.1);
    }
    // With a_max = 3 m/s² the trapezoid reaches the issue's aim on average (measured
    // 2026-12-13: mean 1.23, max 1.46 over the `missions` draws); with the P3-DX's 0.3 m/s² no
    // rest-to-rest profile within the bound can (see the control module docs).
    let mean = fast_ratios.iter().sum::<f64>() / fast_ratios.len() as f64;
    assert!(mean <= 1.25, "mean executed/optimal time {mean}");
    assert!(fast_ratios.iter().all(|&q| q < 1.5), "{fast_ratios:?}");
}

/// Table 1's Gaussian disturbance G with its calibrated input gains (`missions`' `closed_G`).
fn disturbed(
    goal: Rep103Pose,
    landmark: Rep103Point,
    seed: u64,
    replan: ReplanPolicy,
) -> MissionConfig {
    MissionConfig {
        gains: Gains::PAPER_DISTURBED,
        sim: SimConfig {
            disturbance: Disturbance::Gaussian { sigma: 0.5 },
            disturbance_input: DisturbanceInput {
                // lodestar_experiments::table1::CALIBRATED for G.
                on_v: 0.640685,
                on_omega: 0.536519,
                independent_draws: false,
            },
            seed,
            ..SimConfig::default()
        },
        replan,
        ..mission(goal, landmark, Limits::default())
    }
}

fn success(r: &MissionReport) -> bool {
    r.outcome == Outcome::Done
        && r.position_error_m < 0.01
        && r.yaw_error_rad.abs() < 0.5f64.to_radians()
}

#[test]
fn issue_8_replanning_raises_the_success_rate_under_a_seeded_disturbance_set() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let policy = ReplanPolicy::attempts(3);
    let (mut without, mut with) = (0, 0);
    let n = 20;
    for seed in 0..n {
        let (goal, landmark) = draw(&mut rng);
        let off = run(disturbed(goal, landmark, seed, ReplanPolicy::default())).unwrap();
        let on = run(disturbed(goal, landmark, seed, policy)).unwrap();
        without += usize::from(success(&off));
        with += usize::from(success(&on));
        // Without replanning: one attempt, the report's primitives are its primitives.
        assert_eq!(off.attempts.len(), 1);
        assert_eq!(off.attempts[0].primitives, off.primitives);
        assert_eq!(off.attempts[0].position_error_m, off.position_error_m);
        // The first attempt is the same run until it ends.
        let (a0, b0) = (&off.attempts[0], &on.attempts[0]);
        assert_eq!(a0.position_error_m, b0.position_error_m);
        assert_eq!(a0.plan, b0.plan);
        assert_eq!(on.primitives, b0.primitives);
        assert!(on.attempts.len() <= 1 + policy.max_attempts as usize);
        for (k, a) in on.attempts.iter().enumerate() {
            assert_eq!(a.index as usize, k);
            // Without measurement noise the estimate (landmark reading + θ̂) is the truth.
            assert!((a.estimated_position_error_m - a.position_error_m).abs() < 1e-6);
            assert!((a.estimated_yaw_error_rad - a.yaw_error_rad).abs() < 1e-6);
            if k > 0 {
                let prev = &on.attempts[k - 1];
                assert!(
                    !prev.within_tolerance,
                    "replanned although within tolerance"
                );
                assert_eq!(a.t_start_s, prev.t_end_s);
                assert_eq!(a.start_estimate, prev.end_estimate);
            }
        }
        let last = on.attempts.last().unwrap();
        assert!(last.within_tolerance || last.index == policy.max_attempts);
        assert_eq!(last.position_error_m, on.position_error_m);
        assert_eq!(last.t_end_s, on.executed_time_s);
    }
    // Measured (2026-12-13): 0/20 without, 5/20 with.
    eprintln!("success without replanning {without}/{n}, with {with}/{n}");
    assert!(
        with > without + n as usize / 5,
        "without {without}, with {with}"
    );
}

#[test]
fn issue_8_replanning_changes_nothing_when_the_plan_ends_within_tolerance() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..5 {
        let (goal, landmark) = draw(&mut rng);
        let off = run(mission(goal, landmark, Limits::default())).unwrap();
        let on = run(MissionConfig {
            replan: ReplanPolicy::attempts(3),
            ..mission(goal, landmark, Limits::default())
        })
        .unwrap();
        assert_eq!(off, on);
        assert_eq!(on.attempts.len(), 1);
        assert!(on.attempts[0].within_tolerance);
    }
    // Bad tolerances are a configuration error.
    let bad = MissionConfig {
        replan: ReplanPolicy {
            position_tol_m: f64::NAN,
            ..ReplanPolicy::attempts(1)
        },
        ..MissionConfig::default()
    };
    assert!(run(bad).is_err());
}

/// Prints the success rate under G against the number of corrective plans allowed
/// (`cargo test -p lodestar-algo --release --test mission_profiles -- --ignored --nocapture`).
#[test]
#[ignore]
fn print_replan_attempts_sweep() {
    for attempts in [0, 1, 2, 3, 5, 10] {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let (mut ok, mut execs, mut ratio) = (0, 0, 0.0);
        let n = 100;
        for seed in 0..n {
            let (goal, landmark) = draw(&mut rng);
            let r = run(disturbed(
                goal,
                landmark,
                seed,
                ReplanPolicy::attempts(attempts),
            ))
            .unwrap();
            ok += usize::from(success(&r));
            execs += r.attempts.len();
            ratio += time_ratio(&r);
        }
        println!(
            "max_attempts {attempts:>2}: success {ok}/{n}, executions {:.2}, time ratio {:.2}",
            execs as f64 / n as f64,
            ratio / n as f64
        );
    }
}

#[test]
fn issue_8_options_deserialise_with_their_defaults() {
    // The replanning policy as a graph's config would give it: missing keys take the defaults.
    let p: ReplanPolicy = serde_json::from_str(r#"{"max_attempts": 3}"#).unwrap();
    assert_eq!(p, ReplanPolicy::attempts(3));
    assert!(serde_json::from_str::<ReplanPolicy>(r#"{"attempts": 3}"#).is_err());
    assert!(!ReplanPolicy::default().enabled());
    // The profile is lowercase; the default is the paper's cosine.
    let l: Limits = serde_json::from_str(
        r#"{"half_axle_m": 0.17857, "wheel_speed_max_m_s": 0.5, "reference_speed_fraction": 0.9,
            "profile": "trapezoid"}"#,
    )
    .unwrap();
    assert_eq!(l, Limits::default().trapezoid(0.9));
    assert_eq!(Limits::default().profile, ReferenceProfile::Cosine);
    assert!(serde_json::from_str::<ReferenceProfile>(r#""Trapezoid""#).is_err());
}
