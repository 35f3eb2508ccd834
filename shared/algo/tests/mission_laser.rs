//! Missions closed through the laser: the process graph's loop (`./launch/run sim --lockstep`),
//! in process. Per control tick (12.5 Hz on a 100 Hz simulator): the two simulated URG-04LX
//! sweep at the true pose with the motion of the last step (100 ms sweeps, motion skew on,
//! datasheet noise, dropouts), the tracker finds the landmark (gated, de-skewed with the
//! commanded motion), the θ estimator updates, the executor commands; the simulator steps with
//! the held command. Errors are from the simulator's ground truth.
//!
//! Regression of the long-rotation goals that missed by 0.2–1.5 m (issue 5 graph tests): the
//! landmark's beams are measured 4–71 ms after the scan's stamp while the robot turns at up to
//! 2.8 rad/s (readings 10–25 cm off, tracker losses), and the paper's geometric Δθ is 0/0 when a
//! line passes the landmark abeam (jumps of up to 0.4 rad).

use lodestar_algo::control::{ExecutorState, Observation, PrimitiveKind, References, Status, step};
use lodestar_algo::detector::DetectorConfig;
use lodestar_algo::detector::tracker::{Tracker, TrackerConfig};
use lodestar_algo::estimator::{Estimator, HeadingSource};
use lodestar_algo::geometry::frames::{Rep103Point, Rep103Pose, pose_from_rep103};
use lodestar_algo::geometry::{Pose, World, world_to_reduced, wrap_angle};
use lodestar_algo::laser::urg::Motion;
use lodestar_algo::laser::{Cylinder, LaserRig, NoiseModel, Scan, Scene, UrgConfig};
use lodestar_algo::mission::{MissionConfig, Rates};
use lodestar_algo::planner::plan;
use lodestar_algo::profile::RobotProfile;
use lodestar_algo::sim::Simulator;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The three goals `(x, y, yaw°)` and landmarks `(x, y)` (REP-103 start frame) of the report.
const LONG_ROTATIONS: [([f64; 3], [f64; 2]); 3] = [
    ([-0.8, 0.6, 180.0], [1.0, 1.5]),
    ([2.5, -1.0, -120.0], [1.5, 1.0]),
    ([-0.8, 0.6, 180.0], [-1.0, 1.0]),
];

#[derive(Debug, Clone, Copy)]
struct Setup {
    source: HeadingSource,
    deskew: bool,
    noise: bool,
}

#[derive(Debug, Clone, Copy)]
struct Outcome {
    done: bool,
    position_error_m: f64,
    yaw_error_rad: f64,
    /// Largest distance of a detected reading from the true landmark (Eq. 3 at the true pose of
    /// the scan's stamp) while rotating, metres.
    max_rotation_reading_error_m: f64,
}

fn run(goal: [f64; 3], landmark: [f64; 2], seed: u64, s: Setup) -> Outcome {
    let mut mc = MissionConfig {
        goal: Rep103Pose::new(goal[0], goal[1], goal[2].to_radians()),
        landmark: Rep103Point::new(landmark[0], landmark[1]),
        rates: Rates::ROBOT,
        ..MissionConfig::default()
    };
    mc.sim.seed = seed;
    let exec_cfg = mc.executor_config();
    let l = World::from_rep103(mc.landmark);
    let mut sim = Simulator::new(mc.sim, Pose::START, l).unwrap();
    let urg = UrgConfig {
        noise: if s.noise {
            NoiseModel::DATASHEET
        } else {
            NoiseModel::NONE
        },
        dropout_probability: if s.noise { 0.01 } else { 0.0 },
        ..UrgConfig::default()
    };
    let mut rig = LaserRig::new(&RobotProfile::p3dx().lasers, urg).unwrap();
    let mut scene = Scene::new();
    scene.landmark = Some(Cylinder {
        centre: l,
        diameter_m: 0.2,
    });
    // The scan process's laser stream.
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(2);
    let mut scan = Scan::new_boxed();
    let tracker_cfg = TrackerConfig {
        deskew: s.deskew,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(DetectorConfig::new(0.2), tracker_cfg).unwrap();
    let mut est = Estimator::new(s.source, Pose::START.theta_rad);
    let p = plan(mc.goal, &mc.planner_params()).unwrap();
    let goal_p = pose_from_rep103(mc.goal);
    let period = Rates::ROBOT.control_period_s();
    let (mut exec, mut t0): (Option<ExecutorState>, f64) = (None, 0.0);
    let mut cmd = (0.0, 0.0);
    let mut theta_hat = Pose::START.theta_rad;
    let mut worst = 0.0f64;
    for k in 0..1500u64 {
        let t = k as f64 * period;
        let truth = sim.pose();
        let (v, w) = sim.applied();
        rig.simulate(
            &scene,
            &truth,
            Motion {
                v_m_s: v,
                omega_rad_s: w,
            },
            &mut rng,
            t,
            &mut scan,
        );
        let o = tracker.update(&scan, cmd.0, cmd.1, if k == 0 { 0.0 } else { period });
        let reading = o.centre().or(o.predicted).unwrap_or_default();
        if o.is_detected() {
            theta_hat = est.update(reading, sim.odometry().theta_rad).theta_rad;
            if exec.is_none() {
                let refs = References::from_plan(&p, reading, &mc.limits).unwrap();
                exec = Some(ExecutorState::new(refs));
                t0 = t;
            }
        }
        let Some(ex) = exec.as_mut() else {
            continue;
        };
        let rotating = ex
            .references()
            .get(ex.index())
            .is_some_and(|r| r.kind == PrimitiveKind::Rotation);
        if o.is_detected() && rotating {
            let tr = world_to_reduced(&truth, l);
            worst = worst.max((reading.x_m - tr.x_m).hypot(reading.y_m - tr.y_m));
        }
        let obs = Observation {
            reading,
            theta_hat_rad: theta_hat,
            t_s: t - t0,
            valid: o.is_detected(),
        };
        let c = step(ex, &obs, &exec_cfg);
        if c.status == Status::Done {
            return Outcome {
                done: true,
                position_error_m: (truth.x_m - goal_p.x_m).hypot(truth.y_m - goal_p.y_m),
                yaw_error_rad: wrap_angle(truth.theta_rad - goal_p.theta_rad),
                max_rotation_reading_error_m: worst,
            };
        }
        cmd = (c.v_m_s, c.omega_rad_s);
        for _ in 0..Rates::ROBOT.control_divisor {
            sim.step(cmd.0, cmd.1, Rates::ROBOT.dt_s()).unwrap();
        }
    }
    Outcome {
        done: false,
        position_error_m: f64::INFINITY,
        yaw_error_rad: f64::INFINITY,
        max_rotation_reading_error_m: worst,
    }
}

const FIXED: Setup = Setup {
    source: HeadingSource::Fused,
    deskew: true,
    noise: true,
};

#[test]
fn issue_5_long_rotations_reach_their_goals_through_the_laser() {
    for (i, (g, l)) in LONG_ROTATIONS.iter().enumerate() {
        for seed in [1, 2, 3] {
            let o = run(*g, *l, seed, FIXED);
            println!(
                "case {i} seed {seed}: {:.1} mm, {:.2}°, reading error while rotating ≤ {:.1} mm",
                o.position_error_m * 1e3,
                o.yaw_error_rad.to_degrees(),
                o.max_rotation_reading_error_m * 1e3
            );
            assert!(o.done, "case {i} seed {seed}: not done");
            assert!(
                o.position_error_m < 0.05 && o.yaw_error_rad.abs() < 3f64.to_radians(),
                "case {i} seed {seed}: {o:?}"
            );
        }
    }
}

#[test]
fn issue_5_deskewed_readings_follow_the_truth_while_turning_fast() {
    // Noise off: what remains is the skew. Without the de-skew the readings are 10–25 cm off
    // the truth during the 2.8 rad/s rotations; with it, a few millimetres (the silhouette's
    // shear over the ~2 ms the landmark's beams take).
    let (g, l) = LONG_ROTATIONS[1];
    let quiet = Setup {
        noise: false,
        ..FIXED
    };
    let with = run(g, l, 1, quiet);
    let without = run(
        g,
        l,
        1,
        Setup {
            deskew: false,
            ..quiet
        },
    );
    println!(
        "reading error while rotating: {:.1} mm de-skewed, {:.1} mm raw",
        with.max_rotation_reading_error_m * 1e3,
        without.max_rotation_reading_error_m * 1e3
    );
    assert!(without.max_rotation_reading_error_m > 0.1);
    assert!(with.max_rotation_reading_error_m < 0.005, "{with:?}");
    assert!(with.done && with.position_error_m < 0.02, "{with:?}");
}
