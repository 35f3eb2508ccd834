//! `UrgSession` against the URG-04LX emulator over real pseudo-terminals opened with
//! `serialport` (the code path of a real `/dev/ttyACM*`).

use lodestar_algo::laser::Scan;
use lodestar_algo::profile::RobotProfile;
use lodestar_drivers::scip::emulator::{ConstantRange, ScanInfo, UrgEmulator, UrgEmulatorConfig};
use lodestar_drivers::scip::{
    AcquisitionMode, MergeError, Reading, ScanRange, SweepMerger, UrgConfig, UrgError, UrgSession,
};
use lodestar_drivers::transport::open_serial;
use std::time::{Duration, Instant};

fn fast() -> UrgConfig {
    UrgConfig {
        reply_timeout: Duration::from_millis(300),
        quiet_period: Duration::from_millis(30),
        drain_limit: Duration::from_millis(500),
        scan_timeout: Duration::from_millis(600),
        ..UrgConfig::default()
    }
}

/// A room: 1 m + 1 mm per degree of |angle|, no return behind ±100°.
fn room(_info: &ScanInfo, angles: &[f64], out: &mut [u32]) {
    for (a, o) in angles.iter().zip(out.iter_mut()) {
        let d = a.to_degrees();
        *o = if d.abs() > 100.0 {
            0
        } else {
            1000 + d.abs() as u32
        };
    }
}

fn open(emu: &UrgEmulator) -> serialport::TTYPort {
    open_serial(emu.path().to_str().unwrap(), 115_200).unwrap()
}

#[test]
fn startup_from_scip11_and_streaming() {
    let emu = UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("H0614967"), room).unwrap();
    let mut s = UrgSession::start(open(&emu), fast()).unwrap();
    assert_eq!(s.serial(), Some("H0614967"));
    assert_eq!(s.params().unwrap().ares, 1024);
    let mut last = None;
    for _ in 0..4 {
        let scan = s.next_scan().unwrap();
        assert_eq!(scan.readings.len(), 682);
        assert_eq!(scan.serial, "H0614967");
        // Index 340 is step 384, straight ahead: 1000 mm.
        assert_eq!(scan.step_of(340), 384);
        assert_eq!(scan.readings[340], Reading::Range { mm: 1000 });
        assert!(scan.angle_rad(340).abs() < 1e-12);
        // Step 128 (−90°) → 1090 mm; beyond ±100° no return.
        assert_eq!(scan.readings[128 - 44], Reading::Range { mm: 1090 });
        assert!(scan.readings[0].range_m().is_none());
        // Sensor time advances by one revolution per scan (±1 ms rounding).
        if let Some(t) = last {
            let dt = scan.sensor_time_ms.wrapping_sub(t);
            assert!((99..=101).contains(&dt), "dt {dt}");
        }
        last = Some(scan.sensor_time_ms);
        assert!(scan.stamp <= scan.received);
    }
    assert_eq!(s.stats().startups, 1);
    s.stop().unwrap();
    emu.stop();
}

#[test]
fn startup_when_already_in_scip2_and_streaming_from_an_earlier_session() {
    let mut cfg = UrgEmulatorConfig::urg04lx("H1620274");
    cfg.start_in_scip1 = false;
    let emu = UrgEmulator::spawn(cfg, ConstantRange(2500)).unwrap();
    // An earlier process started streaming and died without QT.
    {
        use std::io::Write;
        let mut port = open(&emu);
        port.write_all(b"MD0044072501000\n").unwrap();
        std::thread::sleep(Duration::from_millis(250));
    }
    // The second one finds a streaming sensor and starts anyway.
    let mut s = UrgSession::start(open(&emu), fast()).unwrap();
    let scan = s.next_scan().unwrap();
    assert!(
        scan.readings
            .iter()
            .all(|r| *r == Reading::Range { mm: 2500 })
    );
}

#[test]
fn poll_mode_with_clustering() {
    let emu = UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("H2"), room).unwrap();
    let cfg = UrgConfig {
        mode: AcquisitionMode::Poll,
        range: Some(ScanRange {
            start: 128,
            end: 640,
            cluster: 4,
        }),
        ..fast()
    };
    let mut s = UrgSession::start(open(&emu), cfg).unwrap();
    let scan = s.next_scan().unwrap();
    assert_eq!(scan.readings.len(), 129);
    // Cluster minimum: steps 128..131 are −90°..−88.9°, the minimum distance is the last one.
    assert_eq!(scan.readings[0], Reading::Range { mm: 1088 });
    assert_eq!(scan.step_of(64), 384);
    assert!(s.next_scan().is_ok());
}

#[test]
fn garbage_and_corrupted_frames_are_dropped_and_the_stream_resyncs() {
    let emu = UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("H3"), ConstantRange(777)).unwrap();
    let mut s = UrgSession::start(open(&emu), fast()).unwrap();
    s.next_scan().unwrap();
    emu.corrupt_next_frames(2);
    emu.inject(b"\x00\xff garbage without newline");
    emu.inject(&[b'x'; 600]);
    emu.inject(b"\nMD0044\n99b\n\n");
    for _ in 0..3 {
        let scan = s.next_scan().unwrap();
        assert_eq!(scan.readings[10], Reading::Range { mm: 777 });
    }
    let st = s.stats();
    assert!(st.dropped_frames >= 2, "{st:?}");
}

#[test]
fn unplug_replug_recovery() {
    let emu = UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("H4"), ConstantRange(1234)).unwrap();
    let mut s = UrgSession::start(open(&emu), fast()).unwrap();
    s.next_scan().unwrap();
    emu.unplug();
    let t = Instant::now();
    let e = loop {
        match s.next_scan() {
            Ok(_) => continue, // frames already in flight
            Err(e) => break e,
        }
    };
    assert!(matches!(e, UrgError::Timeout(_)), "{e}");
    assert!(e.needs_restart());
    assert!(t.elapsed() < Duration::from_secs(2));
    assert!(matches!(s.next_scan(), Err(UrgError::NotStarted)));
    // Still unplugged: restarting fails, quickly.
    let t = Instant::now();
    assert!(s.restart().is_err());
    assert!(t.elapsed() < Duration::from_secs(2));
    emu.replug();
    // The sensor powers up in SCIP 1.1 again; restart switches it and streams.
    s.restart().unwrap();
    let scan = s.next_scan().unwrap();
    assert_eq!(scan.readings[0], Reading::Range { mm: 1234 });
    assert_eq!(s.stats().startups, 3);
}

#[test]
fn a_port_that_disappears_is_an_error_not_a_hang() {
    let emu = UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("H5"), ConstantRange(1000)).unwrap();
    let mut s = UrgSession::start(open(&emu), fast()).unwrap();
    s.next_scan().unwrap();
    emu.stop(); // the pty is closed: the device node is gone
    let t = Instant::now();
    let e = loop {
        match s.next_scan() {
            Ok(_) => continue,
            Err(e) => break e,
        }
    };
    assert!(e.needs_restart(), "{e}");
    assert!(t.elapsed() < Duration::from_secs(2));
    assert!(s.restart().is_err());
}

#[test]
fn a_silent_port_fails_startup_within_the_timeouts() {
    let emu = UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("H6"), ConstantRange(1000)).unwrap();
    emu.unplug();
    let t = Instant::now();
    let r = UrgSession::start(open(&emu), fast());
    assert!(matches!(r, Err(UrgError::Timeout(_))));
    assert!(t.elapsed() < Duration::from_secs(1));
}

#[test]
fn timestamps_unwrap_across_the_24_bit_wrap() {
    let mut cfg = UrgEmulatorConfig::urg04lx("H7");
    cfg.timer_start_ms = (1 << 24) - 250;
    let emu = UrgEmulator::spawn(cfg, ConstantRange(1000)).unwrap();
    let mut s = UrgSession::start(open(&emu), fast()).unwrap();
    let mut raws = Vec::new();
    let mut stamps = Vec::new();
    for _ in 0..8 {
        let scan = s.next_scan().unwrap();
        raws.push(scan.sensor_time_ms);
        stamps.push(scan.stamp);
    }
    assert!(
        raws.windows(2).any(|w| w[1] < w[0]),
        "the timer wrapped: {raws:?}"
    );
    // Host stamps stay monotonic through the wrap and about 100 ms apart.
    for w in stamps.windows(2) {
        let d = w[1].duration_since(w[0]).as_secs_f64();
        assert!((0.05..0.2).contains(&d), "{d}");
    }
}

#[test]
fn two_sensors_merge_by_serial_not_by_device_order() {
    // Front unit sees 2 m everywhere, the rear unit 1 m.
    let front =
        UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("HFRONT01"), ConstantRange(2000)).unwrap();
    let rear =
        UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("HREAR002"), ConstantRange(1000)).unwrap();
    let profile = RobotProfile::p3dx();
    let mut merger = SweepMerger::new(
        &profile.lasers,
        &[("rear", "HREAR002"), ("front", "HFRONT01")],
        ScanRange::URG04LX_FULL,
    )
    .unwrap();
    // Open in the "wrong" order: device A is the rear unit.
    let mut a = UrgSession::start(open(&rear), fast()).unwrap();
    let mut b = UrgSession::start(open(&front), fast()).unwrap();
    let (sa, sb) = (a.next_scan().unwrap(), b.next_scan().unwrap());
    let mut sweep = Scan::new_boxed();
    let mut sweep2 = Scan::new_boxed();
    merger.merge(&[&sa, &sb], 1.0, &mut sweep).unwrap();
    merger.merge(&[&sb, &sa], 1.0, &mut sweep2).unwrap();
    assert_eq!(sweep, sweep2);
    assert_eq!(sweep.beam_count, 2 * 682);
    assert_eq!(sweep.sensor_count, 2);
    // Block 0 is the profile's first mount (front), whatever the device order.
    let blocks = sweep.sensors();
    assert_eq!(blocks[0].mount_yaw_rad, 0.0);
    assert!(blocks[0].ok && blocks[1].ok);
    for (k, (x_m, r)) in [(0.12, 2.0), (-0.12, 1.0)].into_iter().enumerate() {
        let blk = blocks[k];
        for i in blk.first_beam..blk.first_beam + blk.beam_count {
            assert!(sweep.valid[i]);
            // A circle of radius r about a sensor at (x_m, 0), seen from the centre at
            // bearing β: range = x_m cos β + sqrt(r² − x_m² sin² β).
            let (sb, cb) = f64::from(sweep.bearing_rad[i]).sin_cos();
            let expect = x_m * cb + (r * r - x_m * x_m * sb * sb).sqrt();
            assert!(
                (f64::from(sweep.range_m[i]) - expect).abs() < 1e-3,
                "block {k} beam {i}"
            );
        }
    }
    // Straight ahead (front block, step 384) is 2.12 m from the centre.
    assert!((sweep.range_m[340] - 2.12).abs() < 1e-4);
    // A missing unit: its block is invalid, the other still merges.
    merger.merge(&[&sb], 2.0, &mut sweep).unwrap();
    let blocks = sweep.sensors();
    assert!(blocks[0].ok && !blocks[1].ok);
    assert!(!sweep.valid[blocks[1].first_beam]);
    // A scan from an unknown unit, or two from one, is rejected.
    let mut unknown = sa.clone();
    unknown.serial = "HXXXX".into();
    assert!(matches!(
        merger.merge(&[&unknown], 0.0, &mut sweep),
        Err(MergeError::UnknownSerial(_))
    ));
    assert!(matches!(
        merger.merge(&[&sa, &sa], 0.0, &mut sweep),
        Err(MergeError::DuplicateSerial(_))
    ));
    // Every mount needs a serial, and serials are distinct.
    assert!(SweepMerger::new(&profile.lasers, &[("front", "A")], ScanRange::URG04LX_FULL).is_err());
    assert!(
        SweepMerger::new(
            &profile.lasers,
            &[("front", "A"), ("rear", "A")],
            ScanRange::URG04LX_FULL
        )
        .is_err()
    );
}

#[test]
fn a_device_recovers_from_unplug_and_from_a_new_device_node_and_checks_the_serial() {
    use lodestar_drivers::scip::{UrgDevice, UrgDeviceError};
    use std::sync::{Arc, Mutex};
    let emu = UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("H9"), ConstantRange(900)).unwrap();
    let path = Arc::new(Mutex::new(emu.path().to_str().unwrap().to_owned()));
    let p = path.clone();
    let mut dev = UrgDevice::new(
        Box::new(move || open_serial(&p.lock().unwrap(), 115_200)),
        fast(),
        Some("H9".into()),
    );
    dev.retry_period = Duration::from_millis(50);
    let until_ok = |dev: &mut UrgDevice<serialport::TTYPort>| {
        let t = Instant::now();
        loop {
            match dev.next_scan() {
                Ok(s) => return s,
                Err(e) => assert!(t.elapsed() < Duration::from_secs(4), "never recovered: {e}"),
            }
        }
    };
    let until_err = |dev: &mut UrgDevice<serialport::TTYPort>| {
        let t = Instant::now();
        loop {
            match dev.next_scan() {
                Ok(_) => assert!(t.elapsed() < Duration::from_secs(3), "never failed"),
                Err(e) => return e,
            }
        }
    };
    assert_eq!(until_ok(&mut dev).serial, "H9");
    // Unplug and replug on the same node: restart.
    emu.unplug();
    until_err(&mut dev);
    emu.replug();
    assert_eq!(until_ok(&mut dev).readings[0], Reading::Range { mm: 900 });
    // The node disappears; the unit comes back on another node: reopen.
    emu.stop();
    until_err(&mut dev);
    let emu2 = UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("H9"), ConstantRange(901)).unwrap();
    *path.lock().unwrap() = emu2.path().to_str().unwrap().to_owned();
    assert_eq!(until_ok(&mut dev).readings[0], Reading::Range { mm: 901 });
    // Another unit on that node is refused.
    emu2.stop();
    until_err(&mut dev);
    let other = UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("H10"), ConstantRange(5)).unwrap();
    *path.lock().unwrap() = other.path().to_str().unwrap().to_owned();
    let t = Instant::now();
    loop {
        match dev.next_scan() {
            Err(UrgDeviceError::WrongSensor { expected, found }) => {
                assert_eq!((expected.as_str(), found.as_str()), ("H9", "H10"));
                break;
            }
            Ok(_) => panic!("scan from the wrong unit"),
            Err(_) => assert!(t.elapsed() < Duration::from_secs(3)),
        }
    }
    assert!(dev.startups >= 3);
}

#[test]
fn startup_leaves_time_adjust_mode() {
    let emu = UrgEmulator::spawn(UrgEmulatorConfig::urg04lx("H11"), ConstantRange(1500)).unwrap();
    // An earlier process left the sensor in time-adjust mode (TM0).
    {
        use std::io::Write;
        let mut port = open(&emu);
        port.write_all(b"SCIP2.0\nTM0\n").unwrap();
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut s = UrgSession::start(open(&emu), fast()).unwrap();
    assert_eq!(
        s.next_scan().unwrap().readings[0],
        Reading::Range { mm: 1500 }
    );
    // TM1 reads the sensor time on demand (stops streaming; restart resumes).
    let t = s.read_sensor_time().unwrap();
    assert!(t > 0);
    s.restart().unwrap();
    assert!(s.next_scan().is_ok());
}
