//! `ArcosSession` / `ArcosBridge` against the P3-DX emulator over loopback TCP (port 0) and a
//! pseudo-terminal opened with `serialport`.

use lodestar_algo::profile::RobotProfile;
use lodestar_drivers::arcos::emulator::{
    GaussianDisturbance, RobotEmulator, RobotEmulatorConfig, SyncBehaviour,
};
use lodestar_drivers::arcos::packet::{Command, number};
use lodestar_drivers::arcos::{ArcosBridge, ArcosConfig, ArcosError, ArcosSession, VelocityMode};
use lodestar_drivers::transport::{Endpoint, connect_tcp, open_serial};
use std::io::Write;
use std::net::TcpStream;
use std::time::{Duration, Instant};

fn fast() -> ArcosConfig {
    let mut c = ArcosConfig::from_profile(&RobotProfile::p3dx());
    c.sync_timeout = Duration::from_millis(100);
    c.sync_attempts = 2;
    c.sip_timeout = Duration::from_millis(500);
    c.pulse_period = Duration::from_millis(100);
    c.command_timeout = Duration::from_secs(5);
    c.min_command_gap = Duration::from_millis(1);
    c
}

/// A robot that accelerates quickly (keeps the tests short).
fn quick() -> RobotEmulatorConfig {
    RobotEmulatorConfig {
        trans_accel_mm_s2: 1500.0,
        rot_accel_deg_s2: 500.0,
        ..RobotEmulatorConfig::default()
    }
}

fn robot() -> RobotEmulator {
    RobotEmulator::spawn_tcp(quick(), "127.0.0.1:0", None).unwrap()
}

fn tcp(emu: &RobotEmulator) -> TcpStream {
    connect_tcp(&emu.addr().unwrap().to_string(), Duration::from_millis(200)).unwrap()
}

/// Polls for `d`, returning the last odometry.
fn run_for(
    s: &mut ArcosSession<TcpStream>,
    d: Duration,
) -> Option<lodestar_drivers::arcos::Odometry> {
    let end = Instant::now() + d;
    let mut last = None;
    while Instant::now() < end {
        if let Some(o) = s.poll(Duration::from_millis(20)).unwrap() {
            last = Some(o);
        }
    }
    last
}

/// A bridge to `emu` over loopback TCP, retrying every 50 ms, once it is connected (2 s at most).
fn connected_bridge(emu: &RobotEmulator) -> ArcosBridge<TcpStream> {
    let addr = emu.addr().unwrap().to_string();
    let mut bridge = ArcosBridge::new(
        Box::new(move || connect_tcp(&addr, Duration::from_millis(200))),
        fast(),
    );
    bridge.retry_period = Duration::from_millis(50);
    let t = Instant::now();
    while !bridge.is_connected() {
        let _ = bridge.poll(Duration::from_millis(20));
        assert!(t.elapsed() < Duration::from_secs(2));
    }
    bridge
}

#[test]
fn connect_drive_and_odometry_agree_with_the_emulated_robot() {
    let emu = robot();
    let mut s = ArcosSession::connect(tcp(&emu), fast()).unwrap();
    assert_eq!(s.identity().subclass, "p3dx-sh");
    let o = run_for(&mut s, Duration::from_millis(250)).unwrap();
    assert!(o.motors_enabled);
    assert_eq!((o.pose.x_m, o.pose.y_m), (0.0, 0.0));
    // Forward 0.3 m/s while turning left 0.5 rad/s for 1 s.
    s.set_velocity(0.3, 0.5).unwrap();
    let o = run_for(&mut s, Duration::from_millis(1000)).unwrap();
    s.set_velocity(0.0, 0.0).unwrap();
    // Deceleration 1.5 m/s² from 0.3 m/s: 0.2 s.
    let o2 = run_for(&mut s, Duration::from_millis(500)).unwrap();
    let truth = emu.snapshot().pose_rep103;
    assert!(o.pose.x_m > 0.15, "{o:?}");
    assert!(o.pose.y_m > 0.0, "turning left is +y in REP-103: {o:?}");
    assert!(o.pose.yaw_rad > 0.2, "{o:?}");
    // At rest the SIP odometry equals the emulated truth within the units (1 mm, 0.0015 rad).
    assert!(
        (o2.pose.x_m - truth.x_m).abs() < 0.002,
        "{o2:?} vs {truth:?}"
    );
    assert!((o2.pose.y_m - truth.y_m).abs() < 0.002);
    assert!((o2.pose.yaw_rad - truth.yaw_rad).abs() < 0.003);
    assert!(o2.v_m_s.abs() < 1e-9);
    assert!(s.stats().pulses > 0);
}

#[test]
fn e_stop_zero_and_close_on_drop() {
    let emu = robot();
    let mut s = ArcosSession::connect(tcp(&emu), fast()).unwrap();
    s.set_velocity(0.2, 0.0).unwrap();
    run_for(&mut s, Duration::from_millis(300));
    drop(s);
    std::thread::sleep(Duration::from_millis(100));
    let cmds = emu.commands();
    let tail: Vec<(u8, Option<i32>)> = cmds[cmds.len() - 4..]
        .iter()
        .map(|c| (c.number, c.int_arg()))
        .collect();
    assert_eq!(
        tail,
        vec![
            (number::E_STOP, None),
            (number::VEL, Some(0)),
            (number::RVEL, Some(0)),
            (number::CLOSE, None)
        ]
    );
    let snap = emu.snapshot();
    assert_eq!(snap.v_m_s, 0.0);
    assert!(!snap.open && !snap.motors_enabled);
}

#[test]
fn a_robot_that_never_syncs_is_an_error_within_the_timeout() {
    let cfg = RobotEmulatorConfig {
        sync: SyncBehaviour::Never,
        ..quick()
    };
    let emu = RobotEmulator::spawn_tcp(cfg, "127.0.0.1:0", None).unwrap();
    let t = Instant::now();
    let r = ArcosSession::connect(tcp(&emu), fast());
    assert!(matches!(
        r,
        Err(ArcosError::SyncFailed {
            stage: 0,
            attempts: 2
        })
    ));
    assert!(t.elapsed() < Duration::from_secs(1), "{:?}", t.elapsed());
}

#[test]
fn nothing_listening_is_a_transport_error() {
    let emu = robot();
    let addr = emu.addr().unwrap().to_string();
    emu.stop();
    let e = Endpoint::parse(&format!("tcp:{addr}"), 9600).unwrap();
    assert!(e.open(Duration::from_millis(200)).is_err());
}

#[test]
fn a_robot_that_stops_answering_is_an_error_and_is_told_to_stop() {
    let emu = robot();
    let mut s = ArcosSession::connect(tcp(&emu), fast()).unwrap();
    s.set_velocity(0.2, 0.0).unwrap();
    run_for(&mut s, Duration::from_millis(200));
    emu.set_silent(true);
    let t = Instant::now();
    let e = loop {
        match s.poll(Duration::from_millis(50)) {
            Ok(_) => {}
            Err(e) => break e,
        }
    };
    assert!(matches!(e, ArcosError::SipTimeout(_)), "{e}");
    assert!(t.elapsed() < Duration::from_millis(1500));
    assert!(!s.is_open());
    assert!(matches!(
        s.set_velocity(0.1, 0.0),
        Err(ArcosError::NotConnected)
    ));
}

#[test]
fn a_connection_that_disappears_is_an_error_and_the_bridge_reconnects() {
    let emu = robot();
    let mut bridge = connected_bridge(&emu);
    bridge.set_velocity(0.2, 0.0).unwrap();
    let mut moved = 0.0;
    let t = Instant::now();
    while t.elapsed() < Duration::from_millis(600) {
        if let Ok(Some(o)) = bridge.poll(Duration::from_millis(20)) {
            moved = o.pose.x_m;
        }
    }
    assert!(moved > 0.02);
    emu.drop_connection();
    let t = Instant::now();
    let e = loop {
        match bridge.poll(Duration::from_millis(20)) {
            Ok(_) => {}
            Err(e) => break e,
        }
        assert!(t.elapsed() < Duration::from_secs(2));
    };
    assert!(
        matches!(
            e,
            ArcosError::Closed | ArcosError::Io(_) | ArcosError::SipTimeout(_)
        ),
        "{e}"
    );
    assert!(!bridge.is_connected());
    // The emulated robot lost its client: motors off.
    std::thread::sleep(Duration::from_millis(50));
    assert!(!emu.snapshot().motors_enabled);
    // Reconnection; the odometry continues from where it was.
    let t = Instant::now();
    let mut after = None;
    while after.is_none() {
        if let Ok(Some(o)) = bridge.poll(Duration::from_millis(20)) {
            after = Some(o);
        }
        assert!(t.elapsed() < Duration::from_secs(3));
    }
    assert_eq!(bridge.connections, 2);
    let after = after.unwrap();
    assert!(after.pose.x_m >= moved - 1e-3, "{after:?} after {moved}");
    bridge.shutdown().unwrap();
}

#[test]
fn stale_commands_are_zeroed() {
    let emu = robot();
    let mut cfg = fast();
    cfg.command_timeout = Duration::from_millis(200);
    let mut s = ArcosSession::connect(tcp(&emu), cfg).unwrap();
    s.set_velocity(0.2, 0.0).unwrap();
    // No new command: after 200 ms the session zeroes the velocity itself.
    let end = Instant::now() + Duration::from_millis(700);
    while Instant::now() < end {
        s.poll(Duration::from_millis(20)).unwrap();
    }
    assert_eq!(s.stats().stale_stops, 1);
    assert_eq!(emu.snapshot().v_m_s, 0.0);
    let cmds = emu.commands();
    let vels: Vec<i32> = cmds
        .iter()
        .filter(|c| c.number == number::VEL)
        .filter_map(Command::int_arg)
        .collect();
    assert_eq!(vels, vec![0, 200, 0]);
}

#[test]
fn the_robot_watchdog_stops_a_silent_client_and_pulses_keep_it_alive() {
    let cfg = RobotEmulatorConfig {
        watchdog: Some(Duration::from_millis(300)),
        ..quick()
    };
    let emu = RobotEmulator::spawn_tcp(cfg, "127.0.0.1:0", None).unwrap();
    // A client that syncs, opens, drives and then goes quiet (raw packets, no session).
    let mut raw = tcp(&emu);
    raw.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    for c in [Command::sync0(), Command::sync1(), Command::sync2()] {
        raw.write_all(&c.encode().unwrap()).unwrap();
        std::thread::sleep(Duration::from_millis(30));
    }
    for c in [Command::open(), Command::enable(true), Command::vel(300)] {
        raw.write_all(&c.encode().unwrap()).unwrap();
        std::thread::sleep(Duration::from_millis(30));
    }
    std::thread::sleep(Duration::from_millis(200));
    assert!(emu.snapshot().v_m_s > 0.0);
    // Tripped 300 ms after the last packet, stopped 0.2 s later.
    std::thread::sleep(Duration::from_millis(700));
    let snap = emu.snapshot();
    assert!(snap.watchdog_tripped && snap.v_m_s == 0.0, "{snap:?}");
    // It revives to the last setpoint on the next packet (§4.1).
    raw.write_all(&Command::pulse().encode().unwrap()).unwrap();
    std::thread::sleep(Duration::from_millis(150));
    assert!(emu.snapshot().v_m_s > 0.0);
    drop(raw);

    // A session pulses every 100 ms: the watchdog never trips.
    let mut s = ArcosSession::connect(tcp(&emu), fast()).unwrap();
    s.set_velocity(0.2, 0.0).unwrap();
    let end = Instant::now() + Duration::from_millis(700);
    while Instant::now() < end {
        s.poll(Duration::from_millis(20)).unwrap();
        assert!(!emu.snapshot().watchdog_tripped);
    }
    assert!(emu.snapshot().v_m_s > 0.15);
}

#[test]
fn vel2_over_a_pseudo_terminal_with_disturbance() {
    let emu = RobotEmulator::spawn_pty(
        quick(),
        Some(Box::new(GaussianDisturbance::new(0.02, 0.02, 42))),
    )
    .unwrap();
    let path = emu.path().unwrap().to_str().unwrap().to_owned();
    let port = open_serial(&path, 9600).unwrap();
    let mut cfg = fast();
    cfg.mode = VelocityMode::Vel2;
    let mut s = ArcosSession::connect(port, cfg).unwrap();
    // v = 0.2 m/s, ω = 0.56 rad/s → wheels 0.1 and 0.3 m/s → VEL2 units 5 and 15.
    let c = s.set_velocity(0.2, 0.2 / 0.17857 * 0.5).unwrap();
    assert_eq!(c.raw, (5, 15));
    let end = Instant::now() + Duration::from_millis(800);
    let mut last = None;
    while Instant::now() < end {
        if let Some(o) = s.poll(Duration::from_millis(20)).unwrap() {
            last = Some(o);
        }
    }
    let o = last.unwrap();
    assert!(o.pose.x_m > 0.05 && o.pose.yaw_rad > 0.1, "{o:?}");
    let snap = emu.snapshot();
    assert!(
        (snap.v_m_s - 0.2).abs() < 1e-9 && snap.omega_rad_s > 0.5,
        "{snap:?}"
    );
    let cmds = emu.commands();
    assert!(cmds.iter().any(|c| c.vel2_wheels() == Some((5, 15))));
    s.shutdown().unwrap();
}

#[test]
fn velocity_saturation_keeps_the_curvature() {
    let emu = robot();
    let s = ArcosSession::connect(tcp(&emu), fast()).unwrap();
    // 1 m/s with ω = 2 rad/s: wheels 0.643 and 1.357 m/s exceed 0.5 m/s: scale by 0.368.
    let c = s.quantise(1.0, 2.0);
    let k: f64 = 0.5 / (1.0 + 2.0 * 0.17857);
    assert_eq!(c.raw.0, (1000.0 * k).round() as i32);
    assert_eq!(c.raw.1, (2.0 * k).to_degrees().round() as i32);
    let c = s.quantise(0.1, 0.0);
    assert_eq!(c.raw, (100, 0));
}

/// A rotation request under half of `RVEL`'s 1 °/s reaches the robot on average (the rounding
/// residual is carried), and a stop is exact and starts the next command afresh.
#[test]
fn a_slow_rotation_is_sent_on_average_and_a_stop_resets() {
    let emu = robot();
    let mut s = ArcosSession::connect(tcp(&emu), fast()).unwrap();
    let w = 0.3_f64.to_radians();
    let sent: Vec<i32> = (0..10)
        .map(|_| s.set_velocity(0.0, w).unwrap().raw.1)
        .collect();
    assert_eq!(sent.iter().sum::<i32>(), 3, "{sent:?}");
    // The first such command after a stop is plain rounding: 0.
    s.set_velocity(0.0, 0.0).unwrap();
    assert_eq!(s.set_velocity(0.0, w).unwrap().raw, (0, 0));
    // The RVEL packets the robot got carry the same values: the 10 above, the stop's and the
    // last (and the connection's zero before them). The emulator reads them on its own thread,
    // so wait until it has them all (2 s at most).
    let rvels_at_robot = || -> Vec<i32> {
        emu.commands()
            .iter()
            .filter(|c| c.number == lodestar_drivers::arcos::packet::number::RVEL)
            .filter_map(|c| c.int_arg())
            .collect()
    };
    let end = Instant::now() + Duration::from_secs(2);
    while rvels_at_robot().len() < 12 && Instant::now() < end {
        run_for(&mut s, Duration::from_millis(20));
    }
    let rvels = rvels_at_robot();
    assert!(rvels.len() >= 12, "{rvels:?}");
    assert_eq!(rvels.iter().sum::<i32>(), 3, "{rvels:?}");
    assert!(rvels.iter().all(|&r| r == 0 || r == 1), "{rvels:?}");
    s.shutdown().unwrap();
}

#[test]
fn non_finite_velocity_stops_and_errors() {
    let emu = robot();
    let mut s = ArcosSession::connect(tcp(&emu), fast()).unwrap();
    assert!(matches!(
        s.set_velocity(f64::NAN, 0.0),
        Err(ArcosError::InvalidVelocity)
    ));
    assert!(matches!(
        s.set_velocity(0.0, f64::INFINITY),
        Err(ArcosError::InvalidVelocity)
    ));
    assert!(s.is_open());
}

#[test]
fn a_robot_left_open_by_an_earlier_client_is_closed_and_resynced() {
    // Over a serial line the robot does not notice that a client went away: it stays open and
    // keeps sending SIPs. The next client sees SIPs while syncing, sends CLOSE and syncs again.
    let emu = RobotEmulator::spawn_pty(quick(), None).unwrap();
    let path = emu.path().unwrap().to_str().unwrap().to_owned();
    {
        let mut port = open_serial(&path, 9600).unwrap();
        for c in [
            Command::sync0(),
            Command::sync1(),
            Command::sync2(),
            Command::open(),
        ] {
            port.write_all(&c.encode().unwrap()).unwrap();
            std::thread::sleep(Duration::from_millis(30));
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    assert!(emu.snapshot().open);
    let mut cfg = fast();
    cfg.sync_attempts = 3;
    let mut s = ArcosSession::connect(open_serial(&path, 9600).unwrap(), cfg).unwrap();
    assert!(s.poll(Duration::from_millis(300)).unwrap().is_some());
    // Packets numbered 2: the first client's SYNC2, then this session's CLOSE and SYNC2.
    let twos = emu
        .commands()
        .iter()
        .filter(|c| c.number == number::CLOSE)
        .count();
    assert_eq!(twos, 3, "{:?}", emu.commands());
    s.shutdown().unwrap();
}

#[test]
fn a_serial_port_that_disappears_is_an_error_not_a_hang() {
    let emu = RobotEmulator::spawn_pty(quick(), None).unwrap();
    let path = emu.path().unwrap().to_str().unwrap().to_owned();
    let mut s = ArcosSession::connect(open_serial(&path, 9600).unwrap(), fast()).unwrap();
    s.set_velocity(0.1, 0.0).unwrap();
    assert!(s.poll(Duration::from_millis(300)).unwrap().is_some());
    emu.stop(); // the device node goes away
    let t = Instant::now();
    let e = loop {
        match s.poll(Duration::from_millis(50)) {
            Ok(_) => {}
            Err(e) => break e,
        }
        assert!(t.elapsed() < Duration::from_secs(2));
    };
    assert!(
        matches!(
            e,
            ArcosError::Io(_) | ArcosError::Closed | ArcosError::SipTimeout(_)
        ),
        "{e}"
    );
    assert!(!s.is_open());
    // Reopening the vanished path fails with a transport error.
    assert!(open_serial(&path, 9600).is_err());
}

#[test]
fn the_bridge_recovers_when_the_robot_answers_again() {
    let emu = robot();
    let mut bridge = connected_bridge(&emu);
    emu.set_silent(true);
    let t = Instant::now();
    let e = loop {
        if let Err(e) = bridge.poll(Duration::from_millis(20)) {
            break e;
        }
        assert!(t.elapsed() < Duration::from_secs(2));
    };
    assert!(matches!(e, ArcosError::SipTimeout(_)), "{e}");
    // While silent, reconnecting fails (no sync) without hanging.
    let t = Instant::now();
    assert!(bridge.poll(Duration::from_millis(20)).is_err() || !bridge.is_connected());
    assert!(t.elapsed() < Duration::from_secs(2));
    emu.set_silent(false);
    let t = Instant::now();
    loop {
        if let Ok(Some(o)) = bridge.poll(Duration::from_millis(20)) {
            assert!(o.motors_enabled);
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(3), "never reconnected");
    }
    assert!(bridge.connections >= 2);
    bridge.shutdown().unwrap();
}
