//! The primitive executor as a state machine: switching, timeouts, statistics, bad input,
//! saturation. The plant is the exact DDR kinematics (`geometry::integrate`).

use lodestar_algo::control::line::line_velocities;
use lodestar_algo::control::rotation::rotation_velocities;
use lodestar_algo::control::{
    ExecutorConfig, ExecutorState, Feedforward, Gains, Limits, Observation, Primitive,
    PrimitiveKind, References, Status, Tolerances, TrackingErrors, step,
};
use lodestar_algo::geometry::{
    Pose, Reduced, World, integrate, wheels_from_body, world_to_reduced,
};
use proptest::prelude::*;

const LANDMARK: World = World::new(1.5, 2.0);

fn refs(prims: &[Primitive]) -> References {
    References::build(
        prims,
        world_to_reduced(&Pose::START, LANDMARK),
        Pose::START,
        &Limits::default(),
    )
    .unwrap()
}

fn obs(q: &Pose, t: f64) -> Observation {
    Observation {
        reading: world_to_reduced(q, LANDMARK),
        theta_hat_rad: q.theta_rad,
        t_s: t,
        valid: true,
    }
}

#[test]
fn empty_plan_is_done_at_once() {
    let mut st = ExecutorState::new(refs(&[]));
    let c = step(&mut st, &obs(&Pose::START, 0.0), &ExecutorConfig::default());
    assert_eq!(c.status, Status::Done);
    assert_eq!((c.v_m_s, c.omega_rad_s, c.primitive_index), (0.0, 0.0, 0));
}

#[test]
fn switches_on_time_and_convergence_and_records_stats() {
    let r = refs(&[
        Primitive::rotation(0.8),
        Primitive::line(1.2),
        Primitive::rotation(-0.4),
    ]);
    let dt = 0.05;
    // The hold feedforward is exact on this plant: the errors stay at rounding level.
    let cfg = ExecutorConfig {
        feedforward: Feedforward::Hold { period_s: dt },
        ..ExecutorConfig::default()
    };
    let mut st = ExecutorState::new(r);
    let mut q = Pose::START;
    let mut t = 0.0;
    let mut last_index = 0;
    let mut switches = Vec::new();
    loop {
        let c = step(&mut st, &obs(&q, t), &cfg);
        if c.primitive_index != last_index {
            switches.push(t);
            last_index = c.primitive_index;
        }
        if c.status == Status::Done {
            break;
        }
        assert_eq!(c.status, Status::Running);
        q = integrate(&q, c.v_m_s, c.omega_rad_s, dt);
        t += dt;
        assert!(t < 60.0);
    }
    // Each primitive ended at the first tick at or after its τ (noiseless: converged at once).
    let mut start = 0.0;
    for (i, (s, p)) in st.stats().iter().zip(r.as_slice()).enumerate() {
        assert!(s.finished && !s.timed_out, "primitive {i}: {s:?}");
        assert_eq!(s.kind, p.kind);
        assert!(s.duration_s >= p.tau_s - 1e-9 && s.duration_s < p.tau_s + dt + 1e-9);
        assert!((s.t_start_s - start).abs() < 1e-9);
        assert!((s.t_end_s - switches[i]).abs() < 1e-12);
        assert!(s.steps > 0 && s.bad_steps == 0);
        let rms = s.rms();
        assert!(rms.x_m < 1e-9 && rms.y_m < 1e-9 && rms.theta_rad < 1e-9 && rms.phi_rad < 1e-9);
        start = s.t_end_s;
    }
    // Ground truth: the nominal end pose.
    let goal = r.end_pose();
    assert!((q.x_m - goal.x_m).abs() < 1e-9 && (q.y_m - goal.y_m).abs() < 1e-9);
    assert!((q.theta_rad - goal.theta_rad).abs() < 1e-9);
    // Once done, it stays done with a zero command.
    let c = step(&mut st, &obs(&q, t + 1.0), &cfg);
    assert_eq!((c.status, c.v_m_s, c.omega_rad_s), (Status::Done, 0.0, 0.0));
}

#[test]
fn a_primitive_that_cannot_converge_times_out_and_is_recorded() {
    // The robot never moves (a stuck plant): the rotation cannot converge.
    let r = refs(&[Primitive::rotation(1.0), Primitive::line(0.5)]);
    let cfg = ExecutorConfig {
        settle_s: 2.0,
        ..ExecutorConfig::default()
    };
    let tau0 = r.get(0).unwrap().tau_s;
    let mut st = ExecutorState::new(r);
    let dt = 0.01;
    let mut k = 0;
    while st.index() == 0 {
        step(&mut st, &obs(&Pose::START, k as f64 * dt), &cfg);
        k += 1;
    }
    let s = st.stats()[0];
    assert!(s.finished && s.timed_out);
    assert!(s.duration_s >= tau0 + 2.0 - 1e-9 && s.duration_s < tau0 + 2.0 + dt);
    // The whole rotation remains as the final bearing error (ϕ did not move, ϕ* did by +1).
    assert!((s.final_errors.phi_rad + 1.0).abs() < 1e-9);
    assert!((s.max_abs.phi_rad - 1.0).abs() < 1e-9);
    assert!(!st.stats()[1].finished);
}

#[test]
fn lost_landmark_stops_the_robot_and_pauses_the_reference() {
    let r = refs(&[Primitive::line(1.0)]);
    let tau = r.get(0).unwrap().tau_s;
    let dt = 0.05;
    // The hold feedforward is exact on this plant: the errors stay at rounding level.
    let cfg = ExecutorConfig {
        feedforward: Feedforward::Hold { period_s: dt },
        ..ExecutorConfig::default()
    };
    let mut st = ExecutorState::new(r);
    let mut q = Pose::START;
    let mut t = 0.0;
    let (lose_at, find_at) = (1.0, 3.0);
    loop {
        let mut o = obs(&q, t);
        let lost = t >= lose_at - 1e-9 && t < find_at - 1e-9;
        o.valid = !lost;
        let before = st.elapsed_s();
        let c = step(&mut st, &o, &cfg);
        if lost {
            assert_eq!(c.status, Status::LandmarkLost);
            assert_eq!((c.v_m_s, c.omega_rad_s), (0.0, 0.0));
            assert_eq!((c.wheel_left_m_s, c.wheel_right_m_s), (0.0, 0.0));
            // The clock advances at most over the interval before the loss was seen.
            if t > lose_at + 1e-9 {
                assert_eq!(st.elapsed_s(), before);
            }
        }
        if c.status == Status::Done {
            break;
        }
        q = integrate(&q, c.v_m_s, c.omega_rad_s, dt);
        t += dt;
        assert!(t < 60.0);
    }
    let s = st.stats()[0];
    assert_eq!(s.bad_steps, 40);
    // The reference waited: the primitive's own clock is τ, the wall time τ + 2 s of loss.
    assert!(s.duration_s < tau + dt + 1e-9);
    assert!(s.t_end_s >= tau + (find_at - lose_at) - 1e-9);
    // Ground truth: it still gets there.
    assert!(q.x_m.abs() < 1e-3 && (q.y_m - 1.0).abs() < 1e-3, "{q:?}");
}

#[test]
fn non_finite_observations_give_zero_and_a_status() {
    let r = refs(&[Primitive::line(1.0)]);
    let cfg = ExecutorConfig::default();
    let mut st = ExecutorState::new(r);
    step(&mut st, &obs(&Pose::START, 0.0), &cfg);
    let bad = [
        Observation {
            reading: Reduced::new(f64::NAN, 1.0),
            ..obs(&Pose::START, 0.1)
        },
        Observation {
            theta_hat_rad: f64::INFINITY,
            ..obs(&Pose::START, 0.2)
        },
        Observation {
            t_s: f64::NAN,
            ..obs(&Pose::START, 0.3)
        },
        // Too close for the bearing to mean anything.
        Observation {
            reading: Reduced::new(0.01, 0.0),
            ..obs(&Pose::START, 0.4)
        },
    ];
    for o in bad {
        let c = step(&mut st, &o, &cfg);
        assert_eq!(c.status, Status::InvalidObservation, "{o:?}");
        assert_eq!((c.v_m_s, c.omega_rad_s), (0.0, 0.0));
    }
    assert_eq!(st.stats()[0].bad_steps, 4);
}

/// The controller's unsaturated command for the executor's current errors.
fn raw_command(st: &ExecutorState, o: &Observation, cfg: &ExecutorConfig) -> (f64, f64) {
    let r = st.references().get(st.index()).unwrap();
    let ff = r.feedforward(st.elapsed_s(), None);
    let e: TrackingErrors = *st.errors();
    match r.kind {
        PrimitiveKind::Line => line_velocities(o.reading, &e, ff, &cfg.gains),
        PrimitiveKind::Rotation => rotation_velocities(e.phi_rad, ff, cfg.gains.k3),
    }
}

proptest! {
    /// Far from the reference with large gains the commands saturate: never above the wheel
    /// bound, always along the controller's own direction (the curvature is kept).
    #[test]
    fn saturation_keeps_curvature_in_closed_loop(dx in -0.5f64..0.5, dy in -0.5f64..0.5,
                                                dth in -1.0f64..1.0, k in 1.0f64..20.0) {
        let r = refs(&[Primitive::rotation(0.5), Primitive::line(1.5)]);
        let cfg = ExecutorConfig { gains: Gains::uniform(k), ..ExecutorConfig::default() };
        let vmax = cfg.limits.wheel_speed_max_m_s;
        let mut st = ExecutorState::new(r);
        let mut q = Pose::new(dx, dy, Pose::START.theta_rad + dth);
        let dt = 0.05;
        let mut saturated = 0;
        for i in 0..400 {
            let o = obs(&q, i as f64 * dt);
            let c = step(&mut st, &o, &cfg);
            if c.status == Status::Done {
                break;
            }
            prop_assert_eq!(c.status, Status::Running);
            prop_assert!(c.wheel_left_m_s.abs() <= vmax && c.wheel_right_m_s.abs() <= vmax);
            let (l, rr) = wheels_from_body(c.v_m_s, c.omega_rad_s, cfg.limits.half_axle_m);
            prop_assert!((l - c.wheel_left_m_s).abs() < 1e-12 && (rr - c.wheel_right_m_s).abs() < 1e-12);
            let (v, w) = raw_command(&st, &o, &cfg);
            // Parallel and same direction as the raw command.
            prop_assert!((c.v_m_s * w - c.omega_rad_s * v).abs() <= 1e-9 * (v.abs() + w.abs()));
            prop_assert!(c.v_m_s * v + c.omega_rad_s * w >= 0.0);
            if c.saturated {
                saturated += 1;
                let m = c.wheel_left_m_s.abs().max(c.wheel_right_m_s.abs());
                prop_assert!((m - vmax).abs() < 1e-12);
            } else {
                prop_assert!((c.v_m_s - v).abs() < 1e-15 && (c.omega_rad_s - w).abs() < 1e-15);
            }
            q = integrate(&q, c.v_m_s, c.omega_rad_s, dt);
        }
        let stats_sat: u32 = st.stats().iter().map(|s| s.saturated_steps).sum();
        prop_assert_eq!(stats_sat, saturated);
    }

    /// Whatever the observation, the command is finite and within the wheel bound.
    #[test]
    fn garbage_in_never_gives_nan_or_too_fast(x in prop::num::f64::ANY, y in prop::num::f64::ANY,
                                              th in prop::num::f64::ANY, t in prop::num::f64::ANY,
                                              valid in any::<bool>()) {
        let r = refs(&[Primitive::line(1.0), Primitive::rotation(-2.0)]);
        let cfg = ExecutorConfig::default();
        let mut st = ExecutorState::new(r);
        let o = Observation {
            reading: Reduced::new(x, y),
            theta_hat_rad: th,
            t_s: t,
            valid,
        };
        for _ in 0..3 {
            let c = step(&mut st, &o, &cfg);
            prop_assert!(c.v_m_s.is_finite() && c.omega_rad_s.is_finite());
            prop_assert!(c.wheel_left_m_s.abs() <= cfg.limits.wheel_speed_max_m_s);
            prop_assert!(c.wheel_right_m_s.abs() <= cfg.limits.wheel_speed_max_m_s);
        }
    }
}

#[test]
fn tolerances_gate_the_switch() {
    // An observation with a constant along-track error of 1 cm: with a 2 mm tolerance the line
    // cannot converge and times out; with a 2 cm tolerance it ends at τ.
    let r = refs(&[Primitive::line(0.5)]);
    let tau = r.get(0).unwrap().tau_s;
    for (tol, timed_out) in [(0.002, true), (0.02, false)] {
        let cfg = ExecutorConfig {
            tolerances: Tolerances {
                position_m: tol,
                angle_rad: 0.01,
            },
            settle_s: 1.0,
            ..ExecutorConfig::default()
        };
        let mut st = ExecutorState::new(r);
        let dt = 0.05;
        let mut k = 0;
        while !st.is_done() {
            let t = k as f64 * dt;
            let d = st.references().get(0).unwrap().desired(t.min(tau));
            let o = Observation {
                reading: Reduced::new(d.x_m, d.y_m + 0.01),
                theta_hat_rad: d.theta_rad,
                t_s: t,
                valid: true,
            };
            step(&mut st, &o, &cfg);
            k += 1;
        }
        let s = st.stats()[0];
        assert_eq!(s.timed_out, timed_out);
        let want = if timed_out { tau + 1.0 } else { tau };
        assert!(
            s.duration_s >= want - 1e-9 && s.duration_s < want + dt,
            "{s:?}"
        );
        assert!((s.final_errors.y_m - 0.01).abs() < 1e-9);
    }
}

#[test]
fn status_codes_round_trip() {
    for s in [
        Status::Running,
        Status::Done,
        Status::LandmarkLost,
        Status::InvalidObservation,
    ] {
        assert_eq!(Status::try_from(s as u8), Ok(s));
    }
    assert_eq!(Status::try_from(9), Err(9));
    for k in [PrimitiveKind::Line, PrimitiveKind::Rotation] {
        assert_eq!(PrimitiveKind::try_from(k as u8), Ok(k));
    }
}

/// Paper Section 2: the references come from the plan and the first reading, so a line corrects
/// the heading error left by the rotation before it instead of inheriting it. A heading kick of
/// 0.1 rad is applied to the robot when the line starts; inheriting it would leave the robot
/// `d·sin(0.1)` ≈ 20 cm off the nominal end.
#[test]
fn later_primitives_correct_the_errors_of_earlier_ones() {
    let d = 2.0;
    let r = refs(&[Primitive::rotation(-0.6), Primitive::line(d)]);
    let dt = 0.05;
    let cfg = ExecutorConfig {
        gains: Gains::uniform(3.0),
        feedforward: Feedforward::Hold { period_s: dt },
        ..ExecutorConfig::default()
    };
    let mut st = ExecutorState::new(r);
    let mut q = Pose::START;
    let mut kicked = false;
    let mut t = 0.0;
    loop {
        let c = step(&mut st, &obs(&q, t), &cfg);
        if c.status == Status::Done {
            break;
        }
        // The kick: at the step that starts the line, turn the robot and observe again.
        if c.primitive_index == 1 && !kicked {
            q.theta_rad += 0.1;
            kicked = true;
            continue;
        }
        q = integrate(&q, c.v_m_s, c.omega_rad_s, dt);
        t += dt;
        assert!(t < 60.0);
    }
    assert!(kicked);
    let goal = r.end_pose();
    let err = (q.x_m - goal.x_m).hypot(q.y_m - goal.y_m);
    let inherited = d * 0.1f64.sin();
    eprintln!("end error {err} m (inherited: {inherited} m)");
    assert!(
        err < 0.05 * inherited,
        "error {err} m vs {inherited} m if inherited"
    );
    assert!(
        (q.theta_rad - goal.theta_rad).abs() < 0.01,
        "{q:?} vs {goal:?}"
    );
}

#[test]
fn a_broken_configuration_gives_zero_not_nan() {
    let r = refs(&[Primitive::line(1.0)]);
    let bad = [
        ExecutorConfig {
            gains: Gains::uniform(f64::NAN),
            ..ExecutorConfig::default()
        },
        ExecutorConfig {
            limits: Limits::new(0.2, f64::NAN),
            ..ExecutorConfig::default()
        },
    ];
    for cfg in bad {
        let mut st = ExecutorState::new(r);
        for k in 0..20 {
            let c = step(
                &mut st,
                &obs(&Pose::new(0.01, 0.0, 1.6), k as f64 * 0.1),
                &cfg,
            );
            assert!(
                c.v_m_s.is_finite() && c.omega_rad_s.is_finite(),
                "{cfg:?}: {c:?}"
            );
            assert!(c.wheel_left_m_s.is_finite() && c.wheel_right_m_s.is_finite());
        }
    }
}
