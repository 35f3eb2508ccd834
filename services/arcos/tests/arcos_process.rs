//! `lodestar-arcos` against the ARCOS robot emulator on loopback TCP, in a fresh iceoryx2
//! domain: the controller's commands reach the robot, odometry is published, stale input
//! zeroes the velocity, the operator's abort sends E_STOP, a dropped connection is
//! re-established, and shutdown sends E_STOP + CLOSE.

use lodestar_drivers::arcos::emulator::{RobotEmulator, RobotEmulatorConfig};
use lodestar_drivers::arcos::packet::{Arg, number};
use lodestar_msgs::{
    CommandMode, MissionCommand, MissionCommandKind, NodeRole, Odometry, VelocityCommand, topics,
};
use lodestar_node::port::Bell;
use lodestar_node::{Ctx, Inbox, LoopExit, NodeEnv, ServiceConfig, Shutdown, Stamp};
use std::time::{Duration, Instant};

const STOP: &str = "test/arcos/stop";

fn last_vel(robot: &RobotEmulator) -> Option<i32> {
    robot
        .commands()
        .iter()
        .rev()
        .find(|c| c.number == number::VEL)
        .map(|c| match c.arg {
            Arg::Int(v) => v,
            _ => i32::MIN,
        })
}

fn count(robot: &RobotEmulator, n: u8) -> usize {
    robot.commands().iter().filter(|c| c.number == n).count()
}

/// Test pacing only: polls `pred` every 10 ms.
fn eventually(within: Duration, what: &str, mut pred: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while t0.elapsed() < within {
        if pred() {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!("not within {within:?}: {what}");
}

fn latest(inbox: &Inbox<Odometry>) -> Option<Odometry> {
    inbox.latest().unwrap().map(|s| *s)
}

#[test]
fn commands_odometry_watchdog_abort_reconnect_and_shutdown() {
    let robot = RobotEmulator::spawn_tcp(
        RobotEmulatorConfig {
            trans_accel_mm_s2: 1500.0,
            ..RobotEmulatorConfig::default()
        },
        "127.0.0.1:0",
        None,
    )
    .unwrap();
    let mut env = NodeEnv::standalone("arcos");
    env.params = serde_json::json!({
        "base": robot.endpoint(),
        "sync_timeout_ms": 300,
        "sip_timeout_ms": 500,
        "retry_ms": 100,
    });
    let domain = env.domain.clone();
    let cfg = lodestar_arcos::Config::from_env(&env).unwrap();
    let watchdog = cfg.watchdog;
    let ctx = Ctx::new(env).unwrap();
    let service = std::thread::spawn(move || {
        lodestar_arcos::run(ctx, cfg, Shutdown::on_event(STOP)).map_err(|e| e.to_string())
    });

    let mut tenv = NodeEnv::standalone("controller");
    tenv.domain = domain.clone();
    let tctx = Ctx::new(tenv).unwrap();
    let mut cmd_out = tctx.publish(&topics::COMMAND, NodeRole::Control).unwrap();
    let mut op_out = tctx
        .publish(&topics::MISSION_COMMAND, NodeRole::Operator)
        .unwrap();
    let odo = tctx.subscribe(&topics::ODOMETRY).unwrap();
    let stop = Bell::open(&tctx.node, STOP).unwrap();

    eventually(Duration::from_secs(5), "the robot is open", || {
        robot.snapshot().open
    });
    let mut send = |v: f64| {
        let now = lodestar_msgs::monotonic_now_ns();
        cmd_out
            .send(Stamp::Source(now), now, |c| {
                c.v_m_s = v;
                c.omega_rad_s = 0.1;
                c.mode = CommandMode::Tracking.into();
            })
            .unwrap();
    };
    // 1 s of 0.3 m/s at the control rate (80 ms).
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(1) {
        send(0.3);
        std::thread::sleep(Duration::from_millis(80));
    }
    assert_eq!(
        last_vel(&robot),
        Some(300),
        "VEL 300 mm/s reached the robot"
    );
    assert!(robot.snapshot().v_m_s > 0.25, "{:?}", robot.snapshot());
    let mut o = None;
    eventually(Duration::from_secs(1), "odometry moving forward", || {
        if let Some(x) = latest(&odo) {
            o = Some(x);
        }
        o.is_some_and(|o| o.pose.x_m > 0.1 && o.v_m_s > 0.2)
    });
    let o = o.unwrap();
    assert_eq!(o.header.hops()[0].role(), Ok(NodeRole::Motor));
    let truth = robot.snapshot().pose_rep103;
    assert!((truth.x_m - o.pose.x_m).abs() < 0.1, "{truth:?} vs {o:?}");

    // Stale input: no command → VEL 0 within the watchdog plus a SIP cycle.
    let quiet = Instant::now();
    eventually(
        watchdog + Duration::from_millis(250),
        "VEL 0 after silence",
        || last_vel(&robot) == Some(0),
    );
    let reaction = quiet.elapsed();
    eventually(Duration::from_secs(2), "the robot stops", || {
        robot.snapshot().v_m_s.abs() < 1e-3
    });
    // Commands resume motion.
    for _ in 0..4 {
        send(0.2);
        std::thread::sleep(Duration::from_millis(80));
    }
    assert_eq!(last_vel(&robot), Some(200));

    // The connection drops: the bridge reconnects (a new sync) and odometry continues.
    let opened = count(&robot, number::OPEN);
    let before = latest(&odo).unwrap().pose.x_m;
    robot.drop_connection();
    eventually(Duration::from_secs(5), "reconnected", || {
        count(&robot, number::OPEN) > opened && robot.snapshot().open
    });
    let mut after = None;
    eventually(
        Duration::from_secs(2),
        "odometry after reconnection",
        || {
            after = latest(&odo).map(|o| o.pose.x_m).or(after);
            after.is_some_and(|a| a >= before - 1e-6)
        },
    );

    // Operator abort: E_STOP, latched (later commands do nothing).
    let estops = count(&robot, number::E_STOP);
    let now = lodestar_msgs::monotonic_now_ns();
    op_out
        .send(Stamp::Source(now), now, |c: &mut MissionCommand| {
            c.kind = MissionCommandKind::Abort.into()
        })
        .unwrap();
    eventually(Duration::from_secs(1), "E_STOP after abort", || {
        count(&robot, number::E_STOP) > estops
    });
    send(0.3);
    std::thread::sleep(Duration::from_millis(300));
    assert_ne!(last_vel(&robot), Some(300), "latched");

    // Shutdown: E_STOP, zero, CLOSE.
    let estops = count(&robot, number::E_STOP);
    stop.ring().unwrap();
    let exit = service.join().unwrap().unwrap();
    assert_eq!(exit, LoopExit::Shutdown);
    assert!(count(&robot, number::E_STOP) > estops);
    assert_eq!(last_vel(&robot), Some(0));
    assert_eq!(
        robot.commands().last().map(|c| c.number),
        Some(number::CLOSE)
    );
    eprintln!("stale reaction {reaction:?} (watchdog {watchdog:?})");
    drop((cmd_out, op_out, odo, stop, tctx));
    robot.stop();
    domain.remove_all();
    assert!(domain.shm_files().is_empty());
}

#[test]
fn a_command_type_is_zero_for_every_mode_but_tracking() {
    let mut s = lodestar_arcos::State::default();
    let c = VelocityCommand {
        v_m_s: 1.0,
        mode: CommandMode::Stale.into(),
        ..<VelocityCommand as lodestar_msgs::Sample>::ZEROED
    };
    assert_eq!(
        lodestar_arcos::step(&mut s, lodestar_arcos::Input::Command(&c)),
        lodestar_arcos::Action::Zero
    );
}
