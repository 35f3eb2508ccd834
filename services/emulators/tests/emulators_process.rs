//! `lodestar-emulators` in a fresh iceoryx2 domain: the devices are linked at their paths and
//! speak their protocols (a URG session reads the configured serial number and a scan, an
//! ARCOS session syncs and moves the robot), the true pose is published as ground truth in the
//! start frame, and the shutdown event stops everything and removes the links. Plus the whole
//! robot-emulated mission through the launcher.

use lodestar_drivers::arcos::{ArcosConfig, ArcosSession};
use lodestar_drivers::scip::{UrgConfig, UrgSession};
use lodestar_drivers::transport::open_serial;
use lodestar_msgs::{GroundTruth, topics};
use lodestar_node::port::Bell;
use lodestar_node::{Ctx, Inbox, LoopExit, NodeEnv, ServiceConfig, Shutdown};
use std::time::{Duration, Instant};

const STOP: &str = "test/emulators/stop";

fn newest(inbox: &Inbox<GroundTruth>, within: Duration) -> GroundTruth {
    let t0 = Instant::now();
    loop {
        if let Some(s) = inbox.latest().unwrap() {
            return *s;
        }
        assert!(t0.elapsed() < within, "no ground truth");
        std::thread::sleep(Duration::from_millis(10)); // test pacing only
    }
}

#[test]
fn devices_answer_at_their_links_and_truth_is_published() {
    let _serial = lodestar_tests::serial();
    let mut env = NodeEnv::standalone("emulators");
    env.params = serde_json::json!({
        "front_serial": "HF123",
        "rear_serial": "HR456",
        "start_pose": [1.0, 2.0, 90.0],
        "trans_accel_mm_s2": 5000.0,
    });
    let domain = env.domain.clone();
    let cfg = lodestar_emulators::Config::from_env(&env).unwrap();
    let front = cfg.urgs[0].1.clone();
    let base = match &cfg.base {
        lodestar_emulators::BasePort::Pty(p) => p.clone(),
        other => panic!("{other:?}"),
    };
    let ctx = Ctx::new(env).unwrap();
    let service = std::thread::spawn(move || {
        lodestar_emulators::run(ctx, cfg, Shutdown::on_event(STOP)).map_err(|e| e.to_string())
    });

    let mut tenv = NodeEnv::standalone("probe");
    tenv.domain = domain.clone();
    let tctx = Ctx::new(tenv).unwrap();
    let truth = tctx.subscribe(&topics::GROUND_TRUTH).unwrap();
    let stop = Bell::open(&tctx.node, STOP).unwrap();
    let t0 = newest(&truth, Duration::from_secs(5));
    // The start frame: the start pose is the origin; the landmark is the mission's.
    assert!(t0.pose.x_m.abs() < 1e-9 && t0.pose.y_m.abs() < 1e-9 && t0.pose.yaw_rad.abs() < 1e-9);
    assert!((t0.landmark_x_m - 2.0).abs() < 1e-9 && (t0.landmark_y_m - 1.0).abs() < 1e-9);

    // A URG session on the front link finds the front serial and reads a scan.
    assert!(front.exists(), "{front:?}");
    let ucfg = UrgConfig {
        reply_timeout: Duration::from_millis(300),
        quiet_period: Duration::from_millis(30),
        scan_timeout: Duration::from_millis(500),
        ..UrgConfig::default()
    };
    let mut urg =
        UrgSession::start(open_serial(front.to_str().unwrap(), 115_200).unwrap(), ucfg).unwrap();
    assert_eq!(urg.serial(), Some("HF123"));
    let scan = urg.next_scan().unwrap();
    assert_eq!(scan.readings.len(), 682);

    // An ARCOS session on the base link drives the robot forward: the truth follows, in the
    // start frame (forward = +x whatever the world heading).
    let acfg = ArcosConfig {
        sync_timeout: Duration::from_millis(300),
        ..ArcosConfig::default()
    };
    let mut robot =
        ArcosSession::connect(open_serial(base.to_str().unwrap(), 9600).unwrap(), acfg).unwrap();
    let t = Instant::now();
    while t.elapsed() < Duration::from_millis(800) {
        robot.set_velocity(0.3, 0.0).unwrap();
        let _ = robot.poll(Duration::from_millis(50)).unwrap();
    }
    robot.shutdown().unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let t1 = newest(&truth, Duration::from_secs(1));
    assert!(t1.pose.x_m > 0.1, "{:?}", t1.pose);
    assert!(t1.pose.y_m.abs() < 0.01, "{:?}", t1.pose);
    assert!(t1.sim_time_ns > t0.sim_time_ns);

    drop(urg);
    stop.ring().unwrap();
    assert_eq!(service.join().unwrap().unwrap(), LoopExit::Shutdown);
    assert!(!front.exists() && !base.exists(), "links removed");
    drop((truth, stop, tctx));
    domain.remove_all();
    assert!(domain.shm_files().is_empty());
}

/// The whole mission through the launcher: emulators + lodestar-urg + lodestar-arcos + the
/// pipeline, `lodestar launch launch/robot-emulated.toml --json` on the binaries of this test's
/// profile (built by the harness, as in `tests/`; no release build).
#[test]
fn robot_emulated_mission_reaches_the_goal() {
    // Real time: alone on the machine's cores (not beside the other test of this binary).
    let _serial = lodestar_tests::serial();
    let prefix = lodestar_tests::unique_prefix("emu");
    let run = lodestar_tests::Launch::start(
        "launch/robot-emulated.toml",
        &["--json", "--timeout", "90"],
        &prefix,
    );
    let f = run.finish(Duration::from_secs(120));
    let tail = || {
        let mut t: Vec<&str> = f.stderr.iter().rev().take(30).map(String::as_str).collect();
        t.reverse();
        t.join("\n")
    };
    let v = f.json();
    eprintln!("{v}");
    assert_eq!(v["reached"], true, "{v}\n{}", tail());
    assert!(f.status.success(), "{:?}\n{}", f.status, tail());
    assert!(v["position_error_m"].as_f64().unwrap() < 0.05, "{v}");
    assert!(
        v["yaw_error_rad"].as_f64().unwrap().abs() < 3f64.to_radians(),
        "{v}"
    );
    assert!(lodestar_node::domain::shm_files_with_prefix(&prefix).is_empty());
}
