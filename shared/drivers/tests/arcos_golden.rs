//! The golden vectors of ARCOS.md §10: command packets, the SYNC2 reply, the SIPs, and the
//! session transcript of §10.4 (against the emulator core and through `ArcosSession`).

use lodestar_algo::profile::RobotProfile;
use lodestar_drivers::arcos::emulator::{RobotEmulatorConfig, RobotEmulatorCore};
use lodestar_drivers::arcos::packet::{Command, Decoder, Packet, checksum, number};
use lodestar_drivers::arcos::sip::{OdometryIntegrator, RobotIdentity, Sip};
use lodestar_drivers::arcos::{ArcosConfig, ArcosError, ArcosSession};
use lodestar_drivers::transport::ScriptedLink;
use std::time::Duration;

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

#[test]
fn checksum_worked_examples() {
    assert_eq!(checksum(&[0x04, 0x3B, 0x01, 0x00]), 0x053B);
    assert_eq!(checksum(&[0x37]), 0x0037);
    assert_eq!(checksum(&[0x06, 0x3B, 0x90, 0x01]), 0x963C);
    assert_eq!(checksum(&[0x08, 0x3B, 0xE8, 0x03]), 0xF03E);
}

#[test]
fn command_packets() {
    let table: Vec<(Command, &str)> = vec![
        (Command::sync0(), "FA FB 03 00 00 00"),
        (Command::pulse(), "FA FB 03 00 00 00"),
        (Command::sync1(), "FA FB 03 01 00 01"),
        (Command::open(), "FA FB 03 01 00 01"),
        (Command::sync2(), "FA FB 03 02 00 02"),
        (Command::close(), "FA FB 03 02 00 02"),
        (Command::int(number::OPEN, 1), "FA FB 06 01 3B 01 00 02 3B"),
        (Command::enable(true), "FA FB 06 04 3B 01 00 05 3B"),
        (Command::enable(false), "FA FB 06 04 3B 00 00 04 3B"),
        (Command::seto(), "FA FB 03 07 00 07"),
        (Command::vel(200), "FA FB 06 0B 3B C8 00 D3 3B"),
        (Command::vel(-200), "FA FB 06 0B 1B C8 00 D3 1B"),
        (Command::vel(0), "FA FB 06 0B 3B 00 00 0B 3B"),
        (Command::rvel(30), "FA FB 06 15 3B 1E 00 33 3B"),
        (Command::rvel(-30), "FA FB 06 15 1B 1E 00 33 1B"),
        (Command::rotate(20), "FA FB 06 09 3B 14 00 1D 3B"),
        (Command::setv(400), "FA FB 06 06 3B 90 01 96 3C"),
        (Command::setrv(100), "FA FB 06 0A 3B 64 00 6E 3B"),
        (Command::seta(300), "FA FB 06 05 3B 2C 01 31 3C"),
        (Command::seta(-300), "FA FB 06 05 1B 2C 01 31 1C"),
        (Command::setra(100), "FA FB 06 17 3B 64 00 7B 3B"),
        (Command::move_by(1000), "FA FB 06 08 3B E8 03 F0 3E"),
        (Command::stop(), "FA FB 03 1D 00 1D"),
        (Command::e_stop(), "FA FB 03 37 00 37"),
        (
            Command::int(number::E_STOP, 1),
            "FA FB 06 37 3B 01 00 38 3B",
        ),
        (Command::int(number::CLOSE, 1), "FA FB 06 02 3B 01 00 03 3B"),
        (Command::vel2(10, 5), "FA FB 06 20 3B 05 0A 25 45"),
        (Command::vel2(-5, 5), "FA FB 06 20 1B FB 04 1B 1F"),
        (Command::config(), "FA FB 06 12 3B 01 00 13 3B"),
        (Command::sonar(false), "FA FB 06 1C 3B 00 00 1C 3B"),
        (Command::hostbaud(2), "FA FB 06 32 3B 02 00 34 3B"),
        (Command::say(&[0x0A, 0x3C]), "FA FB 07 0F 2B 02 0A 3C 11 09"),
    ];
    for (cmd, bytes) in table {
        let want = hex(bytes);
        assert_eq!(cmd.encode().unwrap(), want, "{cmd:?}");
        // And back.
        let p = Packet::parse(&want).unwrap();
        assert_eq!(Command::decode(&p).unwrap(), cmd);
    }
    assert_eq!(Command::vel2(10, 5).vel2_wheels(), Some((10, 5)));
    assert_eq!(Command::vel2(-5, 5).vel2_wheels(), Some((-5, 5)));
    assert_eq!(Command::vel2(-5, 5).int_arg(), Some(-1275));
    assert!(matches!(
        Command::vel(70_000).encode(),
        Err(ArcosError::ArgumentOutOfRange(70_000))
    ));
    assert!(Command::say(&[0u8; 200]).encode().is_err());
}

const SYNC2_REPLY: &str =
    "FA FB 1A 02 4D 6F 62 69 6C 65 53 69 6D 00 50 69 6F 6E 65 65 72 00 70 33 64 78 00 93 45";

fn mobilesim() -> RobotIdentity {
    RobotIdentity {
        name: "MobileSim".into(),
        class: "Pioneer".into(),
        subclass: "p3dx".into(),
    }
}

#[test]
fn sync2_reply() {
    let p = Packet::parse(&hex(SYNC2_REPLY)).unwrap();
    assert_eq!(RobotIdentity::parse(&p).unwrap(), mobilesim());
    assert_eq!(mobilesim().packet().encode().unwrap(), hex(SYNC2_REPLY));
}

const SIP_A: &str = "FA FB 25 32 E8 03 D0 07 00 04 64 00 64 00 7D 00 00 00 00 01 00 00 01 03 DC 05
    00 00 00 FF 00 7D 00 00 00 00 00 00 C8 DA";
const SIP_B: &str = "FA FB 26 32 F0 7F 05 00 00 F8 96 00 FA 00 82 01 01 00 00 1F 00 00 00 00 00 00
    00 00 82 00 00 A0 00 00 00 00 00 81 00 ED 8A";

#[test]
fn sip_a() {
    let bytes = hex(SIP_A);
    assert_eq!(bytes.len(), 40);
    let p = Packet::parse(&bytes).unwrap();
    let s = Sip::parse(&p).unwrap();
    assert!(!s.moving);
    assert_eq!((s.xpos, s.ypos, s.thpos), (1000, 2000, 1024));
    assert_eq!((s.left_vel, s.right_vel), (100, 100));
    assert_eq!(s.battery_dv, 125);
    assert_eq!(
        (s.stall_bumpers, s.control, s.flags, s.compass),
        (0, 0, 1, 0)
    );
    assert!(s.motors_enabled());
    assert_eq!(s.sonar.len(), 1);
    assert_eq!((s.sonar[0].disc, s.sonar[0].range_mm), (3, 1500));
    assert_eq!(
        (s.grip_state, s.anport, s.analog, s.digin, s.digout),
        (Some(0), Some(0), Some(0), Some(0xFF), Some(0))
    );
    assert_eq!(
        (s.battery_x10, s.charge_state, s.rotvel, s.fault_flags),
        (Some(125), Some(0), Some(0), Some(0))
    );
    assert_eq!((s.latvel, s.temperature, s.soc), (None, None, None));
    assert_eq!(s.packet().unwrap().encode().unwrap(), bytes);
    // THPOS 1024 units = 90°.
    let f = RobotProfile::p3dx().arcos;
    assert!(
        (f64::from(s.thpos) * f.angle_conv_rad_per_unit - std::f64::consts::FRAC_PI_2).abs() < 1e-3
    );
}

#[test]
fn sip_b() {
    let bytes = hex(SIP_B);
    assert_eq!(bytes.len(), 41);
    let s = Sip::parse(&Packet::parse(&bytes).unwrap()).unwrap();
    assert_eq!((s.xpos, s.ypos, s.thpos), (0x7FF0, 5, -2048));
    assert_eq!((s.left_vel, s.right_vel), (150, 250));
    assert_eq!(s.battery_dv, 130);
    assert!(s.left_stalled() && s.right_stalled());
    assert_eq!(s.flags, 0x001F);
    assert!(s.sonar.is_empty());
    assert_eq!(
        (s.battery_x10, s.charge_state, s.rotvel),
        (Some(130), Some(0), Some(160))
    );
    assert_eq!(
        (s.fault_flags, s.latvel, s.temperature, s.soc),
        (Some(0), Some(0), Some(-127), Some(0))
    );
    assert_eq!(s.packet().unwrap().encode().unwrap(), bytes);
    // ROTVEL 16.0 °/s equals (250 − 150)/2 × 0.0056 rad/s within the units' rounding.
    let mut odo = OdometryIntegrator::new(RobotProfile::p3dx().arcos);
    let o = odo.update(&s, std::time::Instant::now());
    assert!((o.omega_rad_s - 16f64.to_radians()).abs() < 1e-9);
    assert!((o.omega_rad_s - 0.28).abs() < 0.002);
    assert!((o.v_m_s - 0.2).abs() < 1e-12);
    assert!(o.stalled && o.motors_enabled);
    assert!((o.battery_v - 13.0).abs() < 1e-12);
    // The start of the odometry is the paper's start configuration.
    let q = o.paper_pose();
    assert_eq!((q.x_m, q.y_m), (0.0, 0.0));
    assert!((q.theta_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
}

#[test]
fn odometry_handles_the_15_bit_wrap_and_heading_wrap() {
    let f = RobotProfile::p3dx().arcos;
    let mut odo = OdometryIntegrator::new(f);
    let mut s = Sip::parse(&Packet::parse(&hex(SIP_B)).unwrap()).unwrap();
    // First SIP: the origin, heading −180°.
    let o = odo.update(&s, std::time::Instant::now());
    assert_eq!((o.pose.x_m, o.pose.y_m, o.pose.yaw_rad), (0.0, 0.0, 0.0));
    // XPOS wraps from 0x7FF0 to 0x0010 (+32 mm), THPOS from −2048 to +2047 (−1 unit).
    s.xpos = 0x0010;
    s.thpos = 2047;
    let o = odo.update(&s, std::time::Instant::now());
    // Raw +x is backwards for a robot facing −180° at the origin.
    // (0.001534 rad/unit is not exactly 2π/4096, so −2048 units is π within 4e-5 rad.)
    assert!((o.pose.x_m + 0.032).abs() < 1e-6, "{:?}", o.pose);
    assert!(o.pose.y_m.abs() < 2e-6);
    assert!((o.pose.yaw_rad + f.angle_conv_rad_per_unit).abs() < 1e-12);
}

/// §10.4 against the emulator core: the replies the robot sends to the client's packets.
#[test]
fn transcript_against_the_emulator_core() {
    let mut cfg = RobotEmulatorConfig::from_profile(&RobotProfile::p3dx());
    cfg.identity = mobilesim();
    let mut robot = RobotEmulatorCore::new(cfg, None);
    let mut t = Duration::ZERO;
    let mut send = |robot: &mut RobotEmulatorCore, c: &str| {
        let mut d = Decoder::new();
        d.push(&hex(c));
        let p = d.next_packet().unwrap();
        t += Duration::from_millis(20);
        robot.on_packet(&p, t)
    };
    assert_eq!(
        send(&mut robot, "FA FB 03 00 00 00"),
        hex("FA FB 03 00 00 00")
    );
    assert_eq!(
        send(&mut robot, "FA FB 03 01 00 01"),
        hex("FA FB 03 01 00 01")
    );
    assert_eq!(send(&mut robot, "FA FB 03 02 00 02"), hex(SYNC2_REPLY));
    assert!(send(&mut robot, "FA FB 03 01 00 01").is_empty()); // OPEN
    // SIPs every 100 ms from now on.
    let sips = robot.advance(Duration::from_millis(380));
    let mut d = Decoder::new();
    d.push(&sips);
    let mut n = 0;
    while let Some(p) = d.next_packet() {
        let s = Sip::parse(&p).unwrap();
        assert!(!s.motors_enabled());
        n += 1;
    }
    assert!((3..=4).contains(&n), "{n} SIPs in 300 ms");
    for c in [
        "FA FB 06 04 3B 01 00 05 3B",
        "FA FB 06 0B 3B C8 00 D3 3B",
        "FA FB 06 15 3B 1E 00 33 3B",
        "FA FB 03 00 00 00",
    ] {
        assert!(send(&mut robot, c).is_empty());
    }
    robot.advance(Duration::from_millis(1500));
    let s = robot.snapshot();
    assert!(s.motors_enabled && s.open);
    assert!(s.v_m_s > 0.19 && s.omega_rad_s > 0.5, "{s:?}");
    assert!(send(&mut robot, "FA FB 03 37 00 37").is_empty()); // E_STOP
    assert_eq!(robot.snapshot().v_m_s, 0.0);
    assert!(send(&mut robot, "FA FB 03 02 00 02").is_empty()); // CLOSE
    let s = robot.snapshot();
    assert!(!s.open && !s.motors_enabled);
    let names: Vec<u8> = robot.take_commands().iter().map(|c| c.number).collect();
    assert_eq!(names, vec![0, 1, 2, 1, 4, 11, 21, 0, 55, 2]);
}

/// §10.4 through the client: the robot's side replayed from a script; the client's bytes are
/// the transcript's (plus the zero velocity this crate sends before anything else).
#[test]
fn transcript_through_the_session() {
    // The robot answers SYNC0, SYNC1, SYNC2, and OPEN with a SIP.
    let link = ScriptedLink::responder(
        ["FA FB 03 00 00 00", "FA FB 03 01 00 01", SYNC2_REPLY, SIP_A]
            .iter()
            .map(|p| hex(p))
            .collect(),
    );
    let mut cfg = ArcosConfig::from_profile(&RobotProfile::p3dx());
    cfg.min_command_gap = Duration::ZERO;
    cfg.sync_timeout = Duration::from_millis(50);
    let mut s = ArcosSession::connect(link, cfg).unwrap();
    assert_eq!(s.identity(), &mobilesim());
    let c = s.set_velocity(0.2, 30f64.to_radians()).unwrap();
    assert_eq!(c.raw, (200, 30));
    s.stop_motion().unwrap();
    s.shutdown().unwrap();
}

#[test]
fn transcript_bytes_of_the_session() {
    // Same as above but with the link kept to inspect the bytes.
    struct Tap(std::sync::Arc<std::sync::Mutex<ScriptedLink>>);
    impl std::io::Read for Tap {
        fn read(&mut self, b: &mut [u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().read(b)
        }
    }
    impl std::io::Write for Tap {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().write(b)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    impl lodestar_drivers::transport::Link for Tap {
        fn set_read_timeout(&mut self, _: Duration) -> std::io::Result<()> {
            Ok(())
        }
    }
    let shared = std::sync::Arc::new(std::sync::Mutex::new(ScriptedLink::responder(
        ["FA FB 03 00 00 00", "FA FB 03 01 00 01", SYNC2_REPLY, SIP_A]
            .iter()
            .map(|p| hex(p))
            .collect(),
    )));
    let mut cfg = ArcosConfig::from_profile(&RobotProfile::p3dx());
    cfg.min_command_gap = Duration::ZERO;
    cfg.sync_timeout = Duration::from_millis(50);
    let mut s = ArcosSession::connect(Tap(shared.clone()), cfg).unwrap();
    s.set_velocity(0.2, 30f64.to_radians()).unwrap();
    drop(s); // E_STOP, zero, CLOSE
    let out = shared.lock().unwrap().output.clone();
    let mut want = Vec::new();
    for p in [
        "FA FB 03 00 00 00",          // SYNC0
        "FA FB 03 01 00 01",          // SYNC1
        "FA FB 03 02 00 02",          // SYNC2
        "FA FB 03 01 00 01",          // OPEN
        "FA FB 06 04 3B 01 00 05 3B", // ENABLE 1
        "FA FB 06 0B 3B 00 00 0B 3B", // VEL 0   (this crate: zero setpoints first)
        "FA FB 06 15 3B 00 00 15 3B", // RVEL 0
        "FA FB 06 0B 3B C8 00 D3 3B", // VEL 200
        "FA FB 06 15 3B 1E 00 33 3B", // RVEL 30
        "FA FB 03 37 00 37",          // E_STOP (drop)
        "FA FB 06 0B 3B 00 00 0B 3B", // VEL 0
        "FA FB 06 15 3B 00 00 15 3B", // RVEL 0
        "FA FB 03 02 00 02",          // CLOSE
    ] {
        want.extend_from_slice(&hex(p));
    }
    assert_eq!(out, want);
}
