//! Property tests of both parsers: arbitrary bytes never panic; encode → decode round trips;
//! a corrupted byte is caught by the checksum.

use lodestar_drivers::arcos::packet::{Arg, Command, Decoder, Packet};
use lodestar_drivers::arcos::sip::{RobotIdentity, Sip, SonarReading};
use lodestar_drivers::scip::codec::{self, Encoding};
use lodestar_drivers::scip::command::{ScanRange, parse_request};
use lodestar_drivers::scip::emulator::{ScanInfo, UrgEmulatorConfig, UrgEmulatorCore};
use lodestar_drivers::scip::reply::{LineSplitter, ReplyAssembler};
use proptest::prelude::*;
use std::time::Duration;

fn scip_feed(bytes: &[u8], range: ScanRange) -> usize {
    let mut s = LineSplitter::new();
    let mut a = ReplyAssembler::new();
    s.push(bytes);
    let mut n = 0;
    while let Some(line) = s.next_line() {
        let Ok(line) = line else { continue };
        if let Some(Ok(r)) = a.push_line(line, |l| l.starts_with(b"GD") || l.starts_with(b"VV")) {
            let _ = r.status(true);
            let _ = r.fields();
            let _ = r.scan(&range, Encoding::Three);
            let _ = r.scan(&range, Encoding::Two);
            n += 1;
        }
    }
    n
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn scip_arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..3000)) {
        scip_feed(&bytes, ScanRange::URG04LX_FULL);
        let _ = parse_request(&bytes);
        let _ = codec::decode_value(&bytes[..bytes.len().min(4)]);
        let _ = codec::parse_field_line(&bytes);
        let _ = codec::parse_status_line(&bytes, true);
        let _ = codec::decode_timestamp_line(&bytes);
    }

    #[test]
    fn scip_line_soup_never_panics(
        lines in proptest::collection::vec(
            prop_oneof![
                Just(b"GD0044072501".to_vec()),
                Just(b"00P".to_vec()),
                Just(Vec::new()),
                proptest::collection::vec(0x30u8..0x70, 0..70),
            ],
            0..60,
        )
    ) {
        let mut bytes = Vec::new();
        for l in lines {
            bytes.extend_from_slice(&l);
            bytes.push(b'\n');
        }
        scip_feed(&bytes, ScanRange::URG04LX_FULL);
        scip_feed(&bytes, ScanRange { start: 0, end: 3, cluster: 2 });
    }

    #[test]
    fn scip_emulator_survives_arbitrary_request_lines(line in proptest::collection::vec(any::<u8>(), 0..40)) {
        let mut cfg = UrgEmulatorConfig::urg04lx("H1");
        cfg.start_in_scip1 = false;
        let mut emu = UrgEmulatorCore::new(cfg, Box::new(|_: &ScanInfo, _: &[f64], o: &mut [u32]| o.fill(500)));
        let _ = emu.handle_line(b"BM", Duration::ZERO);
        let line: Vec<u8> = line.into_iter().filter(|&b| b != b'\n').collect();
        let out = emu.handle_line(&line, Duration::from_millis(250));
        let _ = emu.tick(Duration::from_millis(900));
        if !line.is_empty() {
            prop_assert!(out.ends_with(b"\n\n"));
        }
    }

    #[test]
    fn scip_values_round_trip(v in 0u32..(1 << 24), w in 2usize..=4) {
        let enc = match w { 2 => Encoding::Two, 3 => Encoding::Three, _ => Encoding::Four };
        let v = v & enc.max_value();
        let mut out = Vec::new();
        codec::encode_value(v, enc, &mut out).unwrap();
        prop_assert_eq!(out.len(), w);
        prop_assert!(out.iter().all(|c| (0x30..=0x6F).contains(c)));
        prop_assert_eq!(codec::decode_value(&out).unwrap(), v);
    }

    #[test]
    fn scip_data_blocks_round_trip(values in proptest::collection::vec(0u32..262_144, 1..700), three in any::<bool>()) {
        let enc = if three { Encoding::Three } else { Encoding::Two };
        let values: Vec<u32> = values.into_iter().map(|v| v & enc.max_value()).collect();
        let block = codec::encode_data_block(&values, enc).unwrap();
        let lines: Vec<&[u8]> = block.split(|&b| b == b'\n').filter(|l| !l.is_empty()).collect();
        prop_assert!(lines.iter().all(|l| l.len() <= 65));
        prop_assert_eq!(codec::decode_data_lines(&lines, enc).unwrap(), values);
    }

    #[test]
    fn scip_a_corrupted_character_is_detected(
        values in proptest::collection::vec(0u32..262_144, 1..300),
        pos in any::<prop::sample::Index>(),
        new in 0x30u8..0x70,
    ) {
        let block = codec::encode_data_block(&values, Encoding::Three).unwrap();
        let i = pos.index(block.len());
        prop_assume!(block[i] != b'\n' && block[i] != new);
        let mut bad = block.clone();
        bad[i] = new;
        let lines: Vec<&[u8]> = bad.split(|&b| b == b'\n').filter(|l| !l.is_empty()).collect();
        prop_assert!(codec::decode_data_lines(&lines, Encoding::Three).is_err());
    }

    #[test]
    fn arcos_arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let mut d = Decoder::new();
        d.push(&bytes);
        while let Some(p) = d.next_packet() {
            let _ = Sip::parse(&p);
            let _ = Command::decode(&p);
            let _ = RobotIdentity::parse(&p);
        }
        let _ = Packet::parse(&bytes);
        // Arbitrary data inside a valid envelope.
        if bytes.len() < 250 {
            for kind in [0x02u8, 0x32, 0x33] {
                let p = Packet::new(kind, bytes.clone());
                let _ = Sip::parse(&p);
                let _ = RobotIdentity::parse(&p);
            }
        }
    }

    #[test]
    fn arcos_decoder_finds_packets_among_garbage(
        garbage in proptest::collection::vec(any::<u8>().prop_filter("no header start", |b| *b != 0xFA), 0..100),
        chunk in 1usize..20,
        v in -65535i32..=65535,
    ) {
        let cmd = Command::vel(v);
        let mut bytes = garbage.clone();
        bytes.extend_from_slice(&cmd.encode().unwrap());
        bytes.extend_from_slice(&garbage);
        bytes.extend_from_slice(&Command::e_stop().encode().unwrap());
        let mut d = Decoder::new();
        let mut got = Vec::new();
        for c in bytes.chunks(chunk) {
            d.push(c);
            while let Some(p) = d.next_packet() {
                got.push(Command::decode(&p).unwrap());
            }
        }
        prop_assert_eq!(got, vec![cmd, Command::e_stop()]);
    }

    #[test]
    fn arcos_commands_round_trip(number in any::<u8>(), v in -65535i32..=65535, s in proptest::collection::vec(any::<u8>(), 0..100), which in 0u8..3) {
        let arg = match which { 0 => Arg::None, 1 => Arg::Int(v), _ => Arg::Str(s) };
        let cmd = Command { number, arg };
        let bytes = cmd.encode().unwrap();
        prop_assert!(bytes.len() <= 207);
        prop_assert_eq!(Command::decode(&Packet::parse(&bytes).unwrap()).unwrap(), cmd);
    }

    #[test]
    fn arcos_vel2_round_trips(l in any::<i8>(), r in any::<i8>()) {
        let c = Command::vel2(l, r);
        let back = Command::decode(&Packet::parse(&c.encode().unwrap()).unwrap()).unwrap();
        prop_assert_eq!(back.vel2_wheels(), Some((l, r)));
    }

    #[test]
    fn arcos_sips_round_trip(
        x in any::<u16>(), y in any::<u16>(), th in any::<i16>(), l in any::<i16>(), r in any::<i16>(),
        flags in any::<u16>(), sonar in proptest::collection::vec((any::<u8>(), any::<u16>()), 0..16),
        tail in 0usize..=13,
    ) {
        let mut s = Sip {
            moving: flags & 2 != 0, xpos: x, ypos: y, thpos: th, left_vel: l, right_vel: r,
            battery_dv: 120, stall_bumpers: flags.rotate_left(3), control: th, flags, compass: 7,
            sonar: sonar.into_iter().map(|(disc, range_mm)| SonarReading { disc, range_mm }).collect(),
            ..Sip::default()
        };
        // The first `tail` optional fields present.
        let n = tail;
        if n > 0 { s.grip_state = Some(1); }
        if n > 1 { s.anport = Some(2); }
        if n > 2 { s.analog = Some(3); }
        if n > 3 { s.digin = Some(4); }
        if n > 4 { s.digout = Some(5); }
        if n > 5 { s.battery_x10 = Some(126); }
        if n > 6 { s.charge_state = Some(1); }
        if n > 7 { s.rotvel = Some(th); }
        if n > 8 { s.fault_flags = Some(flags); }
        if n > 9 { s.latvel = Some(l); }
        if n > 10 { s.temperature = Some(-127); }
        if n > 11 { s.soc = Some(80); }
        if n > 12 { s.extra = vec![1, 2, 3]; }
        let bytes = s.packet().unwrap().encode().unwrap();
        prop_assert_eq!(Sip::parse(&Packet::parse(&bytes).unwrap()).unwrap(), s);
    }

    #[test]
    fn arcos_a_corrupted_byte_is_detected(
        number in any::<u8>(), v in -65535i32..=65535,
        pos in any::<prop::sample::Index>(), delta in 1u8..=255,
    ) {
        let bytes = Command::int(number, v).encode().unwrap();
        // Any byte after the header: count, body or checksum.
        let i = 2 + pos.index(bytes.len() - 2);
        let mut bad = bytes.clone();
        bad[i] = bad[i].wrapping_add(delta);
        prop_assert!(Packet::parse(&bad).is_err());
        // With the count intact, the stream decoder finds no packet at all. (A changed count can
        // frame a different, shorter packet: that one is not the command either.)
        let mut d = Decoder::new();
        d.push(&bad);
        match d.next_packet() {
            None => {}
            Some(p) => {
                prop_assert!(i == 2);
                prop_assert_ne!(Command::decode(&p).ok(), Some(Command::int(number, v)));
            }
        }
    }
}

mod sessions {
    //! The sessions fed arbitrary device bytes: a typed error or success, never a panic, and
    //! bounded time (the scripted link reads as a timeout once exhausted).
    use super::*;
    use lodestar_algo::profile::RobotProfile;
    use lodestar_drivers::arcos::emulator::{RobotEmulatorConfig, RobotEmulatorCore};
    use lodestar_drivers::arcos::{ArcosConfig, ArcosSession};
    use lodestar_drivers::scip::{AcquisitionMode, UrgConfig, UrgSession};
    use lodestar_drivers::transport::ScriptedLink;

    fn urg_cfg(mode: AcquisitionMode) -> UrgConfig {
        UrgConfig {
            reply_timeout: Duration::from_millis(2),
            quiet_period: Duration::from_millis(1),
            drain_limit: Duration::from_millis(5),
            scan_timeout: Duration::from_millis(2),
            mode,
            ..UrgConfig::default()
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        #[test]
        fn urg_session_on_arbitrary_replies(replies in proptest::collection::vec(
            prop_oneof![
                proptest::collection::vec(any::<u8>(), 0..80),
                Just(b"SCIP2.0\n0\n\n".to_vec()),
                Just(b"VV\n00P\nPROT:SCIP 2.0;N\nSERI:H1;x\n\n".to_vec()),
                Just(b"QT\n00P\n\n".to_vec()),
            ],
            0..8,
        ), poll in any::<bool>()) {
            let mode = if poll { AcquisitionMode::Poll } else { AcquisitionMode::Stream };
            let link = ScriptedLink::responder(replies);
            if let Ok(mut s) = UrgSession::start(link, urg_cfg(mode)) {
                let _ = s.next_scan();
            }
        }

        #[test]
        fn arcos_session_on_arbitrary_replies(replies in proptest::collection::vec(
            prop_oneof![
                proptest::collection::vec(any::<u8>(), 0..60),
                Just(Command::sync0().encode().unwrap()),
                Just(Command::sync1().encode().unwrap()),
                Just(Packet::new(2, b"a\0b\0c\0".to_vec()).encode().unwrap()),
                Just(Packet::new(0x32, vec![0; 20]).encode().unwrap()),
            ],
            0..8,
        )) {
            let mut cfg = ArcosConfig::from_profile(&RobotProfile::p3dx());
            cfg.sync_timeout = Duration::from_millis(2);
            cfg.sip_timeout = Duration::from_millis(2);
            cfg.min_command_gap = Duration::ZERO;
            if let Ok(mut s) = ArcosSession::connect(ScriptedLink::responder(replies), cfg) {
                let _ = s.set_velocity(0.3, 0.1);
                let _ = s.poll(Duration::from_millis(1));
            }
        }

        #[test]
        fn arcos_emulator_survives_arbitrary_commands(cmds in proptest::collection::vec(
            (any::<u8>(), -65535i32..=65535, any::<bool>()), 0..40,
        )) {
            let mut r = RobotEmulatorCore::new(RobotEmulatorConfig::default(), None);
            let mut t = Duration::ZERO;
            for c in [Command::sync0(), Command::sync1(), Command::sync2(), Command::open(), Command::enable(true)] {
                r.on_packet(&c.packet().unwrap(), t);
            }
            for (number, v, plain) in cmds {
                let c = if plain { Command { number, arg: Arg::None } } else { Command::int(number, v) };
                t += Duration::from_millis(30);
                r.on_packet(&c.packet().unwrap(), t);
                let _ = r.advance(t);
            }
            let s = r.snapshot();
            prop_assert!(s.pose.x_m.is_finite() && s.pose.y_m.is_finite() && s.pose.theta_rad.is_finite());
            prop_assert!(s.v_m_s.abs() <= 1.5 + 1e-9);
        }
    }
}
