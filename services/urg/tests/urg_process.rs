//! `lodestar-urg` against two URG-04LX emulators on pseudo-terminals, in a fresh iceoryx2
//! domain: sweeps are published, each unit lands in its mount's block by serial number (the
//! ports are given swapped), error codes are invalid beams, the stamps are host time, and a
//! unit that is unplugged is marked missing and comes back when replugged.

use lodestar_drivers::scip::emulator::{ConstantRange, ScanInfo, UrgEmulator, UrgEmulatorConfig};
use lodestar_msgs::{Scan, SensorStatus, monotonic_now_ns, topics};
use lodestar_node::port::Bell;
use lodestar_node::{Ctx, LoopExit, NodeEnv, ServiceConfig, Shutdown};
use std::time::{Duration, Instant};

const STOP: &str = "test/urg/stop";

/// What one received sweep says, per block: (serial, status, beams, valid beams).
type Blocks = Vec<(String, SensorStatus, usize, usize)>;

fn blocks(s: &Scan) -> Blocks {
    s.sensors()
        .iter()
        .enumerate()
        .map(|(k, info)| {
            let beams: Vec<_> = s.sensor_beams(k).collect();
            (
                info.serial().unwrap_or("?").to_owned(),
                info.status().unwrap_or(SensorStatus::Fault),
                beams.len(),
                beams.iter().filter(|b| b.valid).count(),
            )
        })
        .collect()
}

/// Waits (test pacing only: a short sleep between receives) for a sweep satisfying `pred`.
fn wait_for(
    inbox: &lodestar_node::Inbox<Scan>,
    within: Duration,
    what: &str,
    mut pred: impl FnMut(&Scan) -> bool,
) -> Box<Scan> {
    let t0 = Instant::now();
    let mut last = None;
    while t0.elapsed() < within {
        while let Some(s) = inbox.receive().unwrap() {
            let b = Box::new(*s);
            if pred(&b) {
                return b;
            }
            last = Some(blocks(&b));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!("no sweep with {what} within {within:?}; last: {last:?}");
}

#[test]
fn sweeps_by_serial_with_invalid_beams_and_unplug_recovery() {
    let front =
        UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("HFRONT1"), ConstantRange(1500)).unwrap();
    // The rear unit: every other step an error code (0 = no return).
    let rear = UrgEmulator::spawn(
        UrgEmulatorConfig::urg04lx("HREAR22"),
        |_: &ScanInfo, _: &[f64], out: &mut [u32]| {
            for (i, o) in out.iter_mut().enumerate() {
                *o = if i % 2 == 0 { 2500 } else { 0 };
            }
        },
    )
    .unwrap();

    let mut env = NodeEnv::standalone("urg");
    // Swapped on purpose: the "front" port holds the rear unit.
    env.params = serde_json::json!({
        "front_port": rear.path().display().to_string(),
        "rear_port": front.path().display().to_string(),
        "front_serial": "HFRONT1",
        "rear_serial": "HREAR22",
        "reply_timeout_ms": 200,
        "scan_timeout_ms": 300,
        "quiet_period_ms": 30,
        "retry_ms": 100,
    });
    let domain = env.domain.clone();
    let cfg = lodestar_urg::Config::from_env(&env).unwrap();
    let ctx = Ctx::new(env).unwrap();
    let service = std::thread::spawn(move || {
        lodestar_urg::run(ctx, cfg, Shutdown::on_event(STOP)).map_err(|e| e.to_string())
    });

    let mut tenv = NodeEnv::standalone("probe");
    tenv.domain = domain.clone();
    let tctx = Ctx::new(tenv).unwrap();
    let inbox = tctx.subscribe(&topics::SCAN).unwrap();
    let stop = Bell::open(&tctx.node, STOP).unwrap();

    let both_ok = |s: &Scan| {
        s.sensors().len() == 2
            && s.sensors()
                .iter()
                .all(|i| i.status() == Ok(SensorStatus::Ok))
    };
    let s = wait_for(&inbox, Duration::from_secs(10), "both units", both_ok);
    let b = blocks(&s);
    assert_eq!(b[0].0, "HFRONT1", "block 0 is the front mount: {b:?}");
    assert_eq!(b[1].0, "HREAR22");
    // URG-04LX full range: 682 steps per unit.
    assert_eq!((b[0].2, b[1].2), (682, 682), "{b:?}");
    // Front: a wall 1.5 m away in every direction, all valid. Rear: every other beam an error
    // code, hence invalid.
    assert_eq!(b[0].3, 682, "{b:?}");
    assert!(b[1].3 >= 340 && b[1].3 <= 342, "{b:?}");
    let valid_front: Vec<_> = s.sensor_beams(0).filter(|x| x.valid).collect();
    assert!(
        valid_front.iter().all(|x| (x.range_m - 1.5).abs() < 0.3),
        "front ranges from the robot centre near 1.5 m"
    );
    // Host time: the earliest sensor stamp, in the recent past.
    let st = s.sensors().iter().map(|i| i.stamp_ns).min().unwrap();
    assert_eq!(s.header.source_stamp_ns, st);
    let age = monotonic_now_ns().saturating_sub(st);
    assert!(age < 1_000_000_000, "stamp {age} ns old");
    assert!(s.header.latency_ns().is_some());

    // Unplug the front unit: sweeps keep coming with the front block missing.
    front.unplug();
    let s = wait_for(&inbox, Duration::from_secs(5), "front missing", |s| {
        s.sensors().len() == 2
            && s.sensors()[0].status() == Ok(SensorStatus::Missing)
            && s.sensors()[1].status() == Ok(SensorStatus::Ok)
    });
    assert_eq!(s.sensor_beams(0).filter(|b| b.valid).count(), 0);
    // Replug: it is started again and back in its block.
    front.replug();
    let s = wait_for(&inbox, Duration::from_secs(10), "front back", both_ok);
    assert_eq!(blocks(&s)[0].3, 682);

    stop.ring().unwrap();
    let exit = service.join().unwrap().unwrap();
    assert_eq!(exit, LoopExit::Shutdown);
    drop((inbox, stop, tctx));
    front.stop();
    rear.stop();
    domain.remove_all();
    assert!(domain.shm_files().is_empty());
}

#[test]
fn bad_params_are_rejected() {
    let mut env = NodeEnv::standalone("urg");
    env.params = serde_json::json!({"front_serial": "A", "rear_serial": "A"});
    assert!(lodestar_urg::Config::from_env(&env).is_err());
    env.params = serde_json::json!({"front_serial": "A"});
    assert!(lodestar_urg::Config::from_env(&env).is_err());
    env.params = serde_json::json!({"front_serial": "A", "rear_serial": "B", "stale_ms": 0});
    assert!(lodestar_urg::Config::from_env(&env).is_err());
    env.params = serde_json::json!({"front_serial": "A", "rear_serial": "B",
        "front_port": "{run}/urg_front"});
    let c = lodestar_urg::Config::from_env(&env).unwrap();
    assert!(
        c.ports[0].starts_with("/tmp/lodestar/lodestar_") && c.ports[0].ends_with("/urg_front")
    );
    env.lockstep = true;
    assert!(lodestar_urg::Config::from_env(&env).is_err());
}
