//! The golden vectors of SCIP2.md §13–§14 (data files: see `tests/data/README.md`).

use lodestar_drivers::scip::ScipError;
use lodestar_drivers::scip::codec::{self, Encoding, Status};
use lodestar_drivers::scip::command::{Command, Request, ScanRange, TimeControl, parse_request};
use lodestar_drivers::scip::emulator::{ScanInfo, UrgEmulatorConfig, UrgEmulatorCore};
use lodestar_drivers::scip::reply::{
    InvalidReason, LineSplitter, RawReply, Reading, ReplyAssembler, SensorParams, VersionInfo,
};
use std::time::Duration;

const G3: &[u8] = include_bytes!("data/scip_g3_vv.bin");
const G4: &[u8] = include_bytes!("data/scip_g4_pp.bin");
const G5: &[u8] = include_bytes!("data/scip_g5_ii.bin");
const G6: &[u8] = include_bytes!("data/scip_g6_gd_full_range.bin");

/// Splits a byte stream into the replies whose echo is `echo`.
fn replies(bytes: &[u8], is_echo: impl Fn(&[u8]) -> bool) -> Vec<Result<RawReply, ScipError>> {
    let mut s = LineSplitter::new();
    s.push(bytes);
    let mut a = ReplyAssembler::new();
    let mut out = Vec::new();
    while let Some(line) = s.next_line() {
        if let Some(r) = a.push_line(line.unwrap(), &is_echo) {
            out.push(r);
        }
    }
    out
}

fn one_reply(bytes: &[u8], echo: &[u8]) -> RawReply {
    let mut r = replies(bytes, |l| l == echo);
    assert_eq!(r.len(), 1, "exactly one reply");
    r.pop().unwrap().unwrap()
}

#[test]
fn g_c1_gd_three_steps() {
    let req = Request::new(Command::GetScan {
        range: ScanRange {
            start: 384,
            end: 386,
            cluster: 1,
        },
        encoding: Encoding::Three,
    });
    assert_eq!(req.encode().unwrap(), b"GD0384038601\n");
    let sensor = b"GD0384038601\n00P\nm2@0?\n1Dh0CB00Ce\n\n";
    let hex = [
        0x47, 0x44, 0x30, 0x33, 0x38, 0x34, 0x30, 0x33, 0x38, 0x36, 0x30, 0x31, 0x0A, 0x30, 0x30,
        0x50, 0x0A, 0x6D, 0x32, 0x40, 0x30, 0x3F, 0x0A, 0x31, 0x44, 0x68, 0x30, 0x43, 0x42, 0x30,
        0x30, 0x43, 0x65, 0x0A, 0x0A,
    ];
    assert_eq!(&sensor[..], &hex[..]);
    assert_eq!(sensor.len(), 35);
    let r = one_reply(sensor, b"GD0384038601");
    let range = ScanRange {
        start: 384,
        end: 386,
        cluster: 1,
    };
    let f = r.scan(&range, Encoding::Three).unwrap();
    assert_eq!(f.status, Status::OK);
    assert_eq!(f.timestamp_ms, 16_000_000);
    assert_eq!(f.values, vec![5432, 1234, 19]);
    let p = SensorParams::urg04lx();
    assert_eq!(
        p.reading(19),
        Reading::Invalid {
            raw: 19,
            reason: InvalidReason::NonMeasurable
        }
    );
    assert_eq!(p.reading(5432), Reading::Range { mm: 5432 });

    // The emulator produces exactly these bytes for this scan.
    let mut cfg = UrgEmulatorConfig::urg04lx("H0000001");
    cfg.start_in_scip1 = false;
    cfg.timer_start_ms = 16_000_000;
    let src = |_: &ScanInfo, _: &[f64], out: &mut [u32]| out.copy_from_slice(&[5432, 1234, 19]);
    let mut emu = UrgEmulatorCore::new(cfg, Box::new(src));
    assert!(emu.handle_line(b"BM", Duration::ZERO).ends_with(b"00P\n\n"));
    // GD returns the latest completed revolution: at t = 150 ms that is revolution 0 (t0 = 0).
    let reply = emu.handle_line(b"GD0384038601", Duration::from_millis(150));
    assert_eq!(reply, sensor);
}

#[test]
fn g_c2_end_step_out_of_range() {
    let r = one_reply(b"GD0044080001\n04T\n\n", b"GD0044080001");
    assert_eq!(r.status(false).unwrap(), Status(*b"04"));
    assert!(r.body.is_empty());
    assert_eq!(parse_request(b"GD0044080001"), Err(Status(*b"04")));
    let mut cfg = UrgEmulatorConfig::urg04lx("H0000001");
    cfg.start_in_scip1 = false;
    let mut emu = UrgEmulatorCore::new(
        cfg,
        Box::new(|_: &ScanInfo, _: &[f64], o: &mut [u32]| o.fill(1000)),
    );
    assert_eq!(
        emu.handle_line(b"GD0044080001", Duration::ZERO),
        b"GD0044080001\n04T\n\n"
    );
}

#[test]
fn g_c3_md_one_scan() {
    let cmd = Command::Stream {
        range: ScanRange {
            start: 384,
            end: 386,
            cluster: 1,
        },
        encoding: Encoding::Three,
        interval: 0,
        count: 1,
    };
    assert_eq!(Request::new(cmd).encode().unwrap(), b"MD0384038601001\n");
    let sensor: &[u8] = b"MD0384038601001\n00P\n\nMD0384038601000\n99b\nm2@0?\n1Dh0CB00Ce\n\n";
    let sent = b"MD0384038601001";
    let rs = replies(sensor, |l| cmd.echo_matches(sent, l));
    assert_eq!(rs.len(), 2);
    let ack = rs[0].as_ref().unwrap();
    assert_eq!(ack.status(false).unwrap(), Status::OK);
    let data = rs[1].as_ref().unwrap();
    assert_eq!(data.echo, b"MD0384038601000");
    let f = data
        .scan(
            &ScanRange {
                start: 384,
                end: 386,
                cluster: 1,
            },
            Encoding::Three,
        )
        .unwrap();
    assert_eq!(f.status, Status::SCAN_DATA);
    assert_eq!(f.values, vec![5432, 1234, 19]);

    // The emulator: ack now, the frame once the next revolution is complete, then nothing.
    let mut cfg = UrgEmulatorConfig::urg04lx("H0000001");
    cfg.start_in_scip1 = false;
    cfg.timer_start_ms = 16_000_000 - 100;
    let src = |_: &ScanInfo, _: &[f64], out: &mut [u32]| out.copy_from_slice(&[5432, 1234, 19]);
    let mut emu = UrgEmulatorCore::new(cfg, Box::new(src));
    let ack = emu.handle_line(sent, Duration::from_millis(50));
    assert_eq!(ack, b"MD0384038601001\n00P\n\n");
    assert!(emu.tick(Duration::from_millis(150)).is_empty());
    let frame = emu.tick(Duration::from_millis(201));
    assert_eq!(frame, &sensor[21..]);
    assert!(!emu.is_streaming());
    assert!(emu.tick(Duration::from_millis(400)).is_empty());
}

#[test]
fn g1_switch_to_scip2() {
    assert_eq!(
        Request::new(Command::Scip20).encode().unwrap(),
        [0x53, 0x43, 0x49, 0x50, 0x32, 0x2E, 0x30, 0x0A]
    );
    let from_11 = one_reply(b"SCIP2.0\n0\n\n", b"SCIP2.0");
    assert_eq!(from_11.status(true).unwrap(), Status::OK);
    assert!(
        from_11.status(false).is_err(),
        "one-character status only for SCIP2.0"
    );
    let already = one_reply(b"SCIP2.0\n0Ee\n\n", b"SCIP2.0");
    assert_eq!(already.status(true).unwrap(), Status::UNDEFINED);
    // Emulator: both variants.
    let mut cfg = UrgEmulatorConfig::urg04lx("H1");
    let mut emu = UrgEmulatorCore::new(
        cfg.clone(),
        Box::new(|_: &ScanInfo, _: &[f64], o: &mut [u32]| o.fill(0)),
    );
    assert_eq!(
        emu.handle_line(b"SCIP2.0", Duration::ZERO),
        b"SCIP2.0\n0\n\n"
    );
    assert_eq!(
        emu.handle_line(b"SCIP2.0", Duration::ZERO),
        b"SCIP2.0\n0Ee\n\n"
    );
    cfg.start_in_scip1 = false;
    let mut emu = UrgEmulatorCore::new(
        cfg,
        Box::new(|_: &ScanInfo, _: &[f64], o: &mut [u32]| o.fill(0)),
    );
    assert_eq!(
        emu.handle_line(b"SCIP2.0", Duration::ZERO),
        b"SCIP2.0\n0Ee\n\n"
    );
}

#[test]
fn g2_laser_on_off_reset() {
    for (cmd, bytes) in [
        (Command::LaserOn, &b"BM\n"[..]),
        (Command::Quit, b"QT\n"),
        (Command::Reset, b"RS\n"),
        (Command::Time(TimeControl::Enter), b"TM0\n"),
    ] {
        assert_eq!(Request::new(cmd).encode().unwrap(), bytes);
    }
    assert_eq!(
        one_reply(b"BM\n00P\n\n", b"BM").status(false).unwrap(),
        Status::OK
    );
    assert_eq!(
        one_reply(b"BM\n02R\n\n", b"BM").status(false).unwrap(),
        Status::ALREADY
    );
    let mut cfg = UrgEmulatorConfig::urg04lx("H1");
    cfg.start_in_scip1 = false;
    let mut emu = UrgEmulatorCore::new(
        cfg,
        Box::new(|_: &ScanInfo, _: &[f64], o: &mut [u32]| o.fill(0)),
    );
    let t = Duration::ZERO;
    assert_eq!(
        emu.handle_line(b"BM", t),
        [0x42, 0x4D, 0x0A, 0x30, 0x30, 0x50, 0x0A, 0x0A]
    );
    assert_eq!(
        emu.handle_line(b"BM", t),
        [0x42, 0x4D, 0x0A, 0x30, 0x32, 0x52, 0x0A, 0x0A]
    );
    assert_eq!(
        emu.handle_line(b"QT", t),
        [0x51, 0x54, 0x0A, 0x30, 0x30, 0x50, 0x0A, 0x0A]
    );
    assert_eq!(
        emu.handle_line(b"RS", t),
        [0x52, 0x53, 0x0A, 0x30, 0x30, 0x50, 0x0A, 0x0A]
    );
    // GD with the laser off: status 10.
    assert_eq!(
        emu.handle_line(b"GD0044072501", t),
        b"GD0044072501\n10Q\n\n"
    );
    // Time-adjust mode: QT is answered 0E (start-up §2 detects this and sends TM2).
    assert!(emu.handle_line(b"TM0", t).ends_with(b"00P\n\n"));
    assert_eq!(emu.handle_line(b"QT", t), b"QT\n0Ee\n\n");
    let tm1 = emu.handle_line(b"TM1", Duration::from_millis(513));
    let r = one_reply(&tm1, b"TM1");
    assert_eq!(codec::decode_timestamp_line(&r.body[0]).unwrap(), 513);
    assert!(emu.handle_line(b"TM2", t).ends_with(b"00P\n\n"));
}

#[test]
fn g3_vv() {
    assert_eq!(G3.len(), 132);
    assert_eq!(
        Request::new(Command::Version).encode().unwrap(),
        [0x56, 0x56, 0x0A]
    );
    let r = one_reply(G3, b"VV");
    assert_eq!(r.status(false).unwrap(), Status::OK);
    let v = VersionInfo::from_fields(&r.fields().unwrap()).unwrap();
    assert_eq!(v.vendor, "Hokuyo Automatic Co.,Ltd.");
    assert_eq!(v.product, "SOKUIKI Sensor URG-04LX");
    assert_eq!(v.firmware, "3.1.00(18/Jan./2007)");
    assert_eq!(v.protocol, "SCIP 2.0");
    assert_eq!(v.serial, "H0614967");
    // The emulator's VV reply is byte-identical for the same fields.
    let mut cfg = UrgEmulatorConfig::urg04lx("H0614967");
    cfg.start_in_scip1 = false;
    cfg.version = v;
    let mut emu = UrgEmulatorCore::new(
        cfg,
        Box::new(|_: &ScanInfo, _: &[f64], o: &mut [u32]| o.fill(0)),
    );
    assert_eq!(emu.handle_line(b"VV", Duration::ZERO), G3);
}

#[test]
fn g4_pp() {
    assert_eq!(G4.len(), 128);
    let r = one_reply(G4, b"PP");
    let p = SensorParams::from_fields(&r.fields().unwrap()).unwrap();
    assert_eq!(p, SensorParams::urg04lx());
    let mut cfg = UrgEmulatorConfig::urg04lx("H1");
    cfg.start_in_scip1 = false;
    let mut emu = UrgEmulatorCore::new(
        cfg,
        Box::new(|_: &ScanInfo, _: &[f64], o: &mut [u32]| o.fill(0)),
    );
    assert_eq!(emu.handle_line(b"PP", Duration::ZERO), G4);
    // The PDF's OCR-damaged variant does not verify.
    let bad = one_reply(b"PP\n00P\nARES: 1024;/\n\n", b"PP");
    assert!(bad.fields().is_err());
}

#[test]
fn g4_step_geometry() {
    let p = SensorParams::urg04lx();
    let deg = |s| p.step_angle_rad(s).to_degrees();
    for (step, want) in [
        (0, -135.0),
        (44, -119.53125),
        (128, -90.0),
        (384, 0.0),
        (640, 90.0),
        (725, 119.8828125),
        (768, 135.0),
    ] {
        assert!((deg(step) - want).abs() < 1e-9, "step {step}");
    }
    assert!((p.scan_period_s() - 0.1).abs() < 1e-12);
}

#[test]
fn g5_ii() {
    assert_eq!(G5.len(), 207);
    let r = one_reply(G5, b"II");
    let f = r.fields().unwrap();
    let get = |k: &str| f.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str());
    assert_eq!(get("LASR"), Some("OFF"));
    assert_eq!(get("MESM"), Some("IDLE"));
    assert_eq!(get("STAT"), Some("Sensor works well."));
    assert_eq!(
        get("SCSP"),
        Some("Initial(600[rpm])<-Default setting by user")
    );
    assert_eq!(f.len(), 7);
}

fn g6_values() -> Vec<u32> {
    let r = one_reply(G6, b"GD0044072501");
    r.scan(&ScanRange::URG04LX_FULL, Encoding::Three)
        .unwrap()
        .values
}

#[test]
fn g6_real_capture() {
    assert_eq!(G6.len(), 2134);
    let r = one_reply(G6, b"GD0044072501");
    assert_eq!(r.status_line, b"00P");
    assert_eq!(r.body[0], b"ZR3h7");
    assert_eq!(r.body.len(), 33);
    let data = &r.body[1..];
    assert_eq!(data.len(), 32);
    assert!(data[..31].iter().all(|l| l.len() == 65));
    assert_eq!(data[31].len(), 63);
    let f = r.scan(&ScanRange::URG04LX_FULL, Encoding::Three).unwrap();
    assert_eq!(f.timestamp_ms, 11_149_560);
    let v = &f.values;
    assert_eq!(v.len(), 682);
    assert_eq!(&v[..10], &[6, 6, 6, 4190, 6, 7, 6, 6, 7, 6]);
    assert_eq!(&v[672..], &[0, 6, 0, 6, 6, 6, 0, 0, 0, 0]);
    assert_eq!(v[340], 293);
    assert_eq!(ScanRange::URG04LX_FULL.first_step_of(340), 384);
    let p = SensorParams::urg04lx();
    let readings: Vec<Reading> = v.iter().map(|&x| p.reading(x)).collect();
    let count = |code| v.iter().filter(|&&x| x == code).count();
    assert_eq!(v.iter().filter(|&&x| x < 20).count(), 85);
    assert_eq!((count(0), count(6), count(7)), (53, 24, 8));
    let invalid = readings.iter().filter(|r| r.range_m().is_none()).count();
    assert_eq!(invalid, 85);
    let valid: Vec<u32> = v.iter().copied().filter(|&x| x >= 20).collect();
    assert_eq!(valid.iter().min(), Some(&90));
    assert_eq!(valid.iter().max(), Some(&5461));
    assert_eq!(v.iter().map(|&x| u64::from(x)).sum::<u64>(), 383_352);
    assert!(matches!(
        readings[0],
        Reading::Invalid {
            raw: 6,
            reason: InvalidReason::Other
        }
    ));
    assert!(matches!(
        readings[5],
        Reading::Invalid {
            raw: 7,
            reason: InvalidReason::NeighbourErrors
        }
    ));
    assert!(matches!(
        readings[672],
        Reading::Invalid {
            raw: 0,
            reason: InvalidReason::NoReturn
        }
    ));
}

#[test]
fn g6_data_block_is_what_the_encoder_produces() {
    // Re-encoding the decoded values gives back the capture's data lines byte for byte: the
    // emulator's encoder and the sensor agree (including the value straddling line 1 and 2).
    let values = g6_values();
    let block = codec::encode_data_block(&values, Encoding::Three).unwrap();
    let start = b"GD0044072501\n00P\nZR3h7\n".len();
    assert_eq!(&block[..], &G6[start..G6.len() - 1]);
}

#[test]
fn g6_every_single_corruption_is_rejected() {
    // Change each data character of the capture to another valid character: the line sum
    // catches it (6-bit sum, the change is never a multiple of 64).
    let start = b"GD0044072501\n00P\n".len();
    let mut rejected = 0;
    for i in start..G6.len() - 2 {
        if G6[i] == b'\n' {
            continue;
        }
        let mut bad = G6.to_vec();
        bad[i] = if bad[i] == b'0' { b'1' } else { b'0' };
        let r = one_reply(&bad, b"GD0044072501");
        assert!(
            r.scan(&ScanRange::URG04LX_FULL, Encoding::Three).is_err(),
            "byte {i}"
        );
        rejected += 1;
    }
    assert!(rejected > 2000);
}

#[test]
fn g6_truncated_is_an_error_not_a_panic() {
    for cut in [20, 100, 1000, 2000, 2131] {
        let mut bytes = G6[..cut].to_vec();
        bytes.extend_from_slice(b"\n\n");
        let rs = replies(&bytes, |l| l == b"GD0044072501");
        assert_eq!(rs.len(), 1, "cut {cut}");
        for r in rs {
            let bad = match r {
                Ok(r) => r.scan(&ScanRange::URG04LX_FULL, Encoding::Three).is_err(),
                Err(_) => true,
            };
            assert!(bad, "cut {cut}");
        }
    }
}
