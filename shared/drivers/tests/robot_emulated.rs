//! The emulated robot end to end, through the code paths of the real one: the ARCOS emulator on
//! TCP moves the robot; two URG emulators on ptys see the scene from the robot's true pose with
//! `lodestar_algo::laser` ray casting; the sessions read them; the scans are merged by serial.

use lodestar_algo::geometry::World;
use lodestar_algo::laser::urg::{NoiseModel, UrgConfig as LaserConfig};
use lodestar_algo::laser::{Cylinder, Scan, Scene, Wall};
use lodestar_algo::profile::RobotProfile;
use lodestar_drivers::arcos::emulator::{RobotEmulator, RobotEmulatorConfig};
use lodestar_drivers::arcos::{ArcosConfig, ArcosSession};
use lodestar_drivers::scip::emulator::{SimulatedLaser, UrgEmulator, UrgEmulatorConfig};
use lodestar_drivers::scip::{ScanRange, SweepMerger, UrgConfig, UrgSession};
use lodestar_drivers::transport::{connect_tcp, open_serial};
use std::time::{Duration, Instant};

fn scene() -> Scene {
    // Paper frame: the robot starts at the origin heading +y. A wall 3 m ahead, a landmark
    // 1.5 m behind.
    Scene {
        landmark: Some(Cylinder {
            centre: World::new(0.0, -1.5),
            diameter_m: 0.2,
        }),
        walls: vec![Wall {
            a: World::new(-5.0, 3.0),
            b: World::new(5.0, 3.0),
        }],
        ..Scene::default()
    }
}

#[test]
fn the_robot_drives_towards_the_wall_and_the_lasers_see_it_coming() {
    let profile = RobotProfile::p3dx();
    let robot = RobotEmulator::spawn_tcp(
        RobotEmulatorConfig {
            trans_accel_mm_s2: 1500.0,
            ..RobotEmulatorConfig::from_profile(&profile)
        },
        "127.0.0.1:0",
        None,
    )
    .unwrap();
    let laser = LaserConfig {
        noise: NoiseModel::NONE,
        dropout_probability: 0.0,
        ..LaserConfig::default()
    };
    let front_mount = profile.lasers[0].clone();
    let rear_mount = profile.lasers[1].clone();
    let front = UrgEmulator::spawn(
        UrgEmulatorConfig::urg04lx("HFRONT"),
        SimulatedLaser::new(scene(), front_mount, laser, robot.probe(), 1),
    )
    .unwrap();
    let rear = UrgEmulator::spawn(
        UrgEmulatorConfig::urg04lx("HREAR"),
        SimulatedLaser::new(scene(), rear_mount, laser, robot.probe(), 2),
    )
    .unwrap();
    let ucfg = UrgConfig {
        reply_timeout: Duration::from_millis(300),
        quiet_period: Duration::from_millis(30),
        scan_timeout: Duration::from_millis(500),
        ..UrgConfig::default()
    };
    let mut urg_a = UrgSession::start(
        open_serial(rear.path().to_str().unwrap(), 115_200).unwrap(),
        ucfg.clone(),
    )
    .unwrap();
    let mut urg_b = UrgSession::start(
        open_serial(front.path().to_str().unwrap(), 115_200).unwrap(),
        ucfg,
    )
    .unwrap();
    let mut merger = SweepMerger::new(
        &profile.lasers,
        &[("front", "HFRONT"), ("rear", "HREAR")],
        ScanRange::URG04LX_FULL,
    )
    .unwrap();
    let mut acfg = ArcosConfig::from_profile(&profile);
    acfg.sip_timeout = Duration::from_millis(500);
    acfg.sync_timeout = Duration::from_millis(200);
    let addr = robot.addr().unwrap().to_string();
    let mut base = ArcosSession::connect(
        connect_tcp(&addr, Duration::from_millis(200)).unwrap(),
        acfg,
    )
    .unwrap();

    let mut sweep = Scan::new_boxed();
    // (range straight ahead, range straight behind, earliest step-0 stamp)
    let mut ahead = |urg_a: &mut UrgSession<_>, urg_b: &mut UrgSession<_>, sweep: &mut Scan| {
        let (a, b) = (urg_a.next_scan().unwrap(), urg_b.next_scan().unwrap());
        merger.merge(&[&a, &b], 0.0, sweep).unwrap();
        // Front block, step 384: straight ahead, range from the robot's centre.
        let i = sweep.sensors()[0].first_beam + 340;
        assert!(sweep.valid[i]);
        let behind = sweep.sensors()[1].first_beam + 340;
        (
            f64::from(sweep.range_m[i]),
            f64::from(sweep.range_m[behind]),
            a.stamp.min(b.stamp),
        )
    };
    let (d0, back0, _) = ahead(&mut urg_a, &mut urg_b, &mut sweep);
    assert!(
        (d0 - 3.0).abs() < 0.01,
        "wall 3 m ahead of the centre: {d0}"
    );
    // The landmark's near face, 1.5 − 0.1 m behind the centre.
    assert!((back0 - 1.4).abs() < 0.01, "landmark behind: {back0}");

    // Drive forward at 0.3 m/s for 1 s, then stop; like the services, keep reading the
    // lasers all along (a sensor's stream must be consumed or its frames queue up).
    let t = Instant::now();
    let mut odom = None;
    let mut rest_at = None;
    let (d1, back1) = loop {
        let v = if t.elapsed() < Duration::from_secs(1) {
            0.3
        } else {
            0.0
        };
        base.set_velocity(v, 0.0).unwrap();
        if let Some(o) = base.poll(Duration::from_millis(10)).unwrap() {
            odom = Some(o);
        }
        if v == 0.0 && rest_at.is_none() && robot.snapshot().v_m_s == 0.0 {
            rest_at = Some(Instant::now());
        }
        let (d, b, stamp) = ahead(&mut urg_a, &mut urg_b, &mut sweep);
        // The first sweep whose step 0 (host time, from the sensor timestamps) is after the
        // robot came to rest.
        if rest_at.is_some_and(|r| stamp > r) {
            break (d, b);
        }
        assert!(
            t.elapsed() < Duration::from_secs(4),
            "no sweep after the stop"
        );
    };
    while let Some(o) = base.poll(Duration::from_millis(10)).unwrap() {
        odom = Some(o);
    }
    let odom = odom.unwrap();
    let moved = odom.pose.x_m;
    assert!(moved > 0.2, "odometry {odom:?}");
    assert!(
        (d0 - d1 - moved).abs() < 0.01,
        "laser {d0} → {d1} vs odometry {moved}"
    );
    assert!((back1 - back0 - moved).abs() < 0.01);
    let truth = robot.snapshot().pose_rep103;
    assert!((truth.x_m - moved).abs() < 0.003);
    base.shutdown().unwrap();
}
