//! The controllers against the exact DDR kinematics (`geometry::integrate` as the plant), checked
//! against the paper's theorems and ground-truth poses.

use lodestar_algo::control::{
    ExecutorConfig, ExecutorState, Feedforward, Gains, Limits, Mode, Observation, Primitive,
    References, Status, Tolerances, step,
};
use lodestar_algo::geometry::{Pose, World, integrate, world_to_reduced, wrap_angle};

/// The exact plant: start pose, landmark, control period and time limit.
struct Plant {
    start: Pose,
    landmark: World,
    dt: f64,
    t_max: f64,
}

/// Runs `refs` on the exact plant, one control step every `dt` seconds, feeding the executor the
/// true reading and `heading(t, θ)` as θ̂. Calls `each(t, state, pose)` before every step.
/// Returns the final state and pose.
fn run(
    refs: References,
    plant: &Plant,
    cfg: &ExecutorConfig,
    heading: impl Fn(f64, f64) -> f64,
    mut each: impl FnMut(f64, &ExecutorState, &Pose),
) -> (ExecutorState, Pose) {
    let (landmark, dt, t_max) = (plant.landmark, plant.dt, plant.t_max);
    let mut st = ExecutorState::new(refs);
    let mut q = plant.start;
    let mut k = 0u64;
    loop {
        let t = k as f64 * dt;
        each(t, &st, &q);
        let obs = Observation {
            reading: world_to_reduced(&q, landmark),
            theta_hat_rad: heading(t, q.theta_rad),
            t_s: t,
            valid: true,
        };
        let c = step(&mut st, &obs, cfg);
        if c.status == Status::Done || t > t_max {
            return (st, q);
        }
        assert_eq!(c.status, Status::Running);
        q = integrate(&q, c.v_m_s, c.omega_rad_s, dt);
        k += 1;
    }
}

fn headroom_limits() -> Limits {
    Limits {
        reference_speed_fraction: 0.5,
        ..Limits::default()
    }
}

/// Theorem 5: with `v = 0` the bearing error obeys `ė_ϕ = −k₃ e_ϕ`, so `e_ϕ(t) = e_ϕ(0)·e^{−k₃t}`.
/// With the hold feedforward and a 1 ms step the discrete loop is `(1 − k₃ dt)^k`, within 0.5 % of
/// the exponential over the run.
#[test]
fn theorem5_rotation_error_decays_like_exp_minus_k3_t() {
    let landmark = World::new(1.2, 2.0);
    let first = world_to_reduced(&Pose::START, landmark);
    let limits = headroom_limits();
    for (dtheta, e0, k3) in [(1.0, 0.2, 2.0), (-2.5, -0.3, 1.0), (3.0, 0.05, 4.0)] {
        let refs =
            References::build(&[Primitive::rotation(dtheta)], first, Pose::START, &limits).unwrap();
        let tau = refs.get(0).unwrap().tau_s;
        let dt = 1e-3;
        let cfg = ExecutorConfig {
            gains: Gains {
                k1: 0.0,
                k2: 0.0,
                k3,
            },
            limits,
            feedforward: Feedforward::Hold { period_s: dt },
            // Never converged: the primitive runs to its timeout.
            tolerances: Tolerances {
                position_m: 0.0,
                angle_rad: 0.0,
            },
            settle_s: 1.0,
            ..ExecutorConfig::default()
        };
        // The robot starts turned by e0 (ϕ̇ = θ̇, so the bearing error is e0).
        let start = Pose::new(0.0, 0.0, Pose::START.theta_rad + e0);
        let mut checked = 0;
        let (st, q) = run(
            refs,
            &Plant {
                start,
                landmark,
                dt,
                t_max: 100.0,
            },
            &cfg,
            |_, th| th,
            |t, st, q| {
                if st.is_done() {
                    return;
                }
                let r = st.references().get(0).unwrap();
                let d = r.desired(t);
                let e = wrap_angle(world_to_reduced(q, landmark).to_polar().phi_rad - d.phi_rad);
                let want = e0 * (-k3 * t).exp();
                assert!(
                    (e - want).abs() <= 5e-3 * e0.abs() + 1e-12,
                    "t = {t}: e_ϕ = {e}, e0·exp(−k3 t) = {want}"
                );
                checked += 1;
            },
        );
        assert!(checked as f64 >= (tau + 1.0) / dt - 2.0);
        // Ground truth: the robot has not moved, and its heading error is the decayed e0.
        let t_end = st.stats()[0].duration_s;
        let e_end = wrap_angle(q.theta_rad - (Pose::START.theta_rad + dtheta));
        assert!((e_end - e0 * (-k3 * t_end).exp()).abs() <= 5e-3 * e0.abs());
        assert!(q.x_m.abs() < 1e-15 && q.y_m.abs() < 1e-15);
    }
}

/// Theorem 3: noiseless, the errors of a robot started on the nominal line with an along-track
/// offset and a heading error converge. Not exactly to zero (see `control` module docs): while the
/// heading error decays the robot drifts sideways, and a lateral offset with `e_y = 0`,
/// `e_θ = −(k₁/k₃)·y·e_x` is an equilibrium of Eq. 20. So: `e_y → 0`, the residual lies on that
/// equilibrium set and is small against the initial error; the along-track offset is gone.
#[test]
fn theorem3_line_errors_converge_noiseless() {
    let limits = headroom_limits();
    let cases = [
        // (landmark, d, along-track offset m, heading error rad, gains)
        (World::new(1.0, 4.0), 2.0, 0.1, 0.05, Gains::uniform(1.0)),
        (World::new(-1.5, 1.0), 3.0, -0.2, -0.1, Gains::uniform(5.0)),
        (
            World::new(0.5, -2.0),
            -1.5,
            0.05,
            0.08,
            Gains {
                k1: 2.0,
                k2: 1.0,
                k3: 3.0,
            },
        ),
        (World::new(2.0, 1.5), 1.0, 0.0, 0.0, Gains::uniform(1.0)),
    ];
    for (landmark, d, along, dth, gains) in cases {
        let first = world_to_reduced(&Pose::START, landmark);
        let refs = References::build(&[Primitive::line(d)], first, Pose::START, &limits).unwrap();
        let tau = refs.get(0).unwrap().tau_s;
        let dt = 1e-3;
        let cfg = ExecutorConfig {
            gains,
            limits,
            tolerances: Tolerances {
                position_m: 0.0,
                angle_rad: 0.0,
            },
            settle_s: 15.0,
            ..ExecutorConfig::default()
        };
        let start = Pose::new(0.0, along, Pose::START.theta_rad + dth);
        let (st, q) = run(
            refs,
            &Plant {
                start,
                landmark,
                dt,
                t_max: 100.0,
            },
            &cfg,
            |_, th| th,
            |_, _, _| {},
        );
        let s = st.stats()[0];
        assert!(s.timed_out && s.finished);
        let e = s.final_errors;
        let y_end = first.y_m - d;
        let e0 = along.abs() + dth.abs() * first.x_m.hypot(first.y_m);
        assert!(e.y_m.abs() < 1e-8, "final errors {e:?} (τ = {tau})");
        assert!(
            (e.theta_rad + gains.k1 / gains.k3 * y_end * e.x_m).abs() < 1e-8,
            "residual off the equilibrium set: {e:?}"
        );
        assert!(
            e.x_m.abs() <= 0.01 * e0 + 1e-12,
            "lateral residual {e:?}, initial {e0}"
        );
        // Ground truth: near the nominal end pose (0, d, π/2). Measured: the residual is 0.1 %
        // of the initial error with the landmark ahead at the end, 4 % with it behind (the
        // lateral coupling changes sign when the landmark is passed).
        assert!((q.y_m - d).abs() <= 0.05 * e0 + 1e-9, "pose {q:?}");
        assert!(q.x_m.abs() <= 0.05 * e0 + 1e-9, "pose {q:?}");
        assert!(wrap_angle(q.theta_rad - Pose::START.theta_rad).abs() <= 0.05 * e0 + 1e-9);
    }
}

/// Theorem 4: with a bounded heading-estimation error ε_θ (bias plus oscillation) the measured
/// errors `ê` stay bounded, and so does the true terminal position error.
#[test]
fn theorem4_line_errors_bounded_with_estimation_error() {
    let limits = headroom_limits();
    let landmark = World::new(1.0, 2.5);
    let first = world_to_reduced(&Pose::START, landmark);
    let d = 3.0;
    let refs = References::build(&[Primitive::line(d)], first, Pose::START, &limits).unwrap();
    for eps in [0.005, 0.02, 0.05] {
        let dt = 0.01;
        let cfg = ExecutorConfig {
            gains: Gains::uniform(5.0),
            limits,
            settle_s: 5.0,
            ..ExecutorConfig::default()
        };
        let mut worst: f64 = 0.0;
        let (st, q) = run(
            refs,
            &Plant {
                start: Pose::START,
                landmark,
                dt,
                t_max: 100.0,
            },
            &cfg,
            |t, th| th + eps * (0.5 + 0.5 * (3.0 * t).sin()),
            |_, st, _| {
                let e = st.errors();
                worst = worst
                    .max(e.x_m.abs())
                    .max(e.y_m.abs())
                    .max(e.theta_rad.abs());
            },
        );
        // ê is bounded by a small multiple of the estimation error (ε_θ ≤ eps).
        assert!(worst <= 2.0 * eps, "eps = {eps}: max |ê| = {worst}");
        // The true robot ends within a bounded distance of the nominal end (0, d): the heading
        // error of up to eps over the whole line moves it by at most about d·eps sideways.
        let err = q.x_m.hypot(q.y_m - d);
        assert!(err <= 2.0 * d * eps, "eps = {eps}: terminal error {err}");
        assert!(st.is_done());
    }
}

/// Open loop with the hold feedforward follows the references exactly on the exact plant: the
/// nominal commands are right, so whatever the closed loop adds is correction.
#[test]
fn open_loop_nominal_commands_reach_the_nominal_goal() {
    let limits = Limits::default();
    let landmark = World::new(-0.7, 1.9);
    let prims = [
        Primitive::rotation(0.7),
        Primitive::line(2.2),
        Primitive::rotation(-1.9),
    ];
    let first = world_to_reduced(&Pose::START, landmark);
    let refs = References::build(&prims, first, Pose::START, &limits).unwrap();
    let dt = 0.08;
    let cfg = ExecutorConfig {
        mode: Mode::OpenLoop,
        limits,
        feedforward: Feedforward::Hold { period_s: dt },
        ..ExecutorConfig::default()
    };
    let (st, q) = run(
        refs,
        &Plant {
            start: Pose::START,
            landmark,
            dt,
            t_max: 100.0,
        },
        &cfg,
        |_, th| th,
        |_, _, _| {},
    );
    let goal = refs.end_pose();
    assert!((q.x_m - goal.x_m).abs() < 1e-12 && (q.y_m - goal.y_m).abs() < 1e-12);
    assert!((q.theta_rad - goal.theta_rad).abs() < 1e-12);
    assert!(st.stats().iter().all(|s| s.finished && !s.timed_out));
}
