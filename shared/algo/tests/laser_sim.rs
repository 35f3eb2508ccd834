//! The simulated URG rig against closed-form geometry: the merged scan's frame (REP-103 body,
//! polar about the robot's centre), the sweep timing (motion during the sweep, configurable
//! rate), the field of view and the no-return codes.

use lodestar_algo::geometry::{Pose, World};
use lodestar_algo::laser::urg::{self, Motion, codes};
use lodestar_algo::laser::{LaserRig, NoiseModel, Scan, Scene, UrgConfig, Wall};
use lodestar_algo::profile::RobotProfile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn quiet(rate_hz: f64) -> UrgConfig {
    UrgConfig {
        scan_rate_hz: rate_hz,
        noise: NoiseModel::NONE,
        dropout_probability: 0.0,
        ..UrgConfig::default()
    }
}

/// A wall across the start heading, 3 m ahead (paper y_W = 3).
fn wall_ahead() -> Scene {
    Scene {
        walls: vec![Wall {
            a: World::new(-20.0, 3.0),
            b: World::new(20.0, 3.0),
        }],
        ..Scene::default()
    }
}

/// The front sensor's beam straight ahead is step 384, measured 384/1024 of a sweep after step
/// 0: driving at v, the range is shorter by v·t — and half as much at twice the rate.
#[test]
fn motion_during_the_sweep_follows_the_step_timing() {
    let p = RobotProfile::p3dx();
    let mut scan = Scan::new_boxed();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let front = urg::AFRT as usize - urg::AMIN as usize;
    for (rate, v) in [(10.0, 0.5), (20.0, 0.5), (10.0, 0.0)] {
        let mut rig = LaserRig::new(&p.lasers, quiet(rate)).unwrap();
        let m = Motion {
            v_m_s: v,
            omega_rad_s: 0.0,
        };
        rig.simulate(&wall_ahead(), &Pose::START, m, &mut rng, 0.0, &mut scan);
        let t = f64::from(urg::AFRT) / f64::from(urg::ARES) / rate;
        // Sensor 0.12 m ahead of the centre; the scan is polar about the centre at step 0.
        let expect = 3.0 - v * t; // sensor range 2.88 − v t, plus the 0.12 m mount offset
        let got = f64::from(scan.range_m[front]);
        assert!(
            (got - expect).abs() < 1.5e-3,
            "rate {rate}: {got} vs {expect}"
        );
        assert!(scan.bearing_rad[front].abs() < 1e-6);
    }
}

/// Nothing within 5.6 m: every beam is invalid and the raw values are the no-return code.
#[test]
fn out_of_range_is_no_return() {
    let p = RobotProfile::p3dx();
    let mut rig = LaserRig::new(&p.lasers, quiet(10.0)).unwrap();
    let far = Scene {
        walls: vec![Wall {
            a: World::new(-20.0, 5.8),
            b: World::new(20.0, 5.8),
        }],
        ..Scene::default()
    };
    let mut scan = Scan::new_boxed();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    rig.simulate(
        &far,
        &Pose::START,
        Motion::default(),
        &mut rng,
        0.0,
        &mut scan,
    );
    assert_eq!(scan.beam_count, 2 * urg::STEPS);
    assert!(scan.valid[..scan.beam_count].iter().all(|v| !v));
    assert!(rig.raw(0).iter().all(|&r| r == codes::NO_RETURN));
    // Bearings of invalid beams still sweep in increasing order within each block.
    for s in scan.sensors() {
        let blk = &scan.bearing_rad[s.first_beam..s.first_beam + s.beam_count];
        let mut wraps = 0;
        for w in blk.windows(2) {
            if w[1] < w[0] {
                wraps += 1;
            }
        }
        assert!(wraps <= 1, "at most one wrap at ±π per block");
    }
}

/// The two sensors together see all around: a wall ring at 2 m gives valid beams in every
/// direction, and both sensors see the sides (the overlap sectors).
#[test]
fn two_sensors_cover_the_full_circle_with_overlap_at_the_sides() {
    let p = RobotProfile::p3dx();
    let mut rig = LaserRig::new(&p.lasers, quiet(10.0)).unwrap();
    let k = 64;
    let ring: Vec<Wall> = (0..k)
        .map(|i| {
            let a = |j: usize| 2.0 * std::f64::consts::PI * j as f64 / k as f64;
            Wall {
                a: World::new(2.0 * a(i).cos(), 2.0 * a(i).sin()),
                b: World::new(2.0 * a(i + 1).cos(), 2.0 * a(i + 1).sin()),
            }
        })
        .collect();
    let scene = Scene {
        walls: ring,
        ..Scene::default()
    };
    let mut scan = Scan::new_boxed();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    rig.simulate(
        &scene,
        &Pose::START,
        Motion::default(),
        &mut rng,
        0.0,
        &mut scan,
    );
    let mut seen = [0u8; 36];
    for i in 0..scan.beam_count {
        if scan.valid[i] {
            let deg = f64::from(scan.bearing_rad[i]).to_degrees() + 180.0;
            let bin = ((deg / 10.0) as usize).min(35);
            seen[bin] |= if i < urg::STEPS { 1 } else { 2 };
        }
    }
    assert!(
        seen.iter().all(|&s| s != 0),
        "a direction is blind: {seen:?}"
    );
    // 90° left (bin 27) and right (bin 9): both sensors.
    assert_eq!(seen[27], 3);
    assert_eq!(seen[9], 3);
    // Straight ahead only the front one, straight behind only the rear one.
    assert_eq!(seen[18], 1);
    assert_eq!(seen[0], 2);
}
