//! Every sample type through iceoryx2: `local::Service` (no shared memory) for all of them,
//! `ipc::Service` in an isolated domain that is cleaned up afterwards.

use core::sync::atomic::{AtomicU32, Ordering};
use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{FileName, Path, PortFactory, SemanticString, ZeroCopySend};
use iceoryx2::service::{Service, ipc, local};
use lodestar_msgs::topics::{self, EVENT_SAMPLE, Topic};
use lodestar_msgs::*;
use std::path::PathBuf;

/// An iceoryx2 domain of its own: unique prefix and root directory, removed on drop together
/// with everything the prefix left in /dev/shm (including the `<prefix>*global_mgmt` file).
struct Domain {
    config: Config,
    prefix: String,
    root: PathBuf,
}

impl Domain {
    fn new(tag: &str) -> Self {
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        let prefix = format!("lodestar_msgs_{tag}_{pid}_{n}_");
        let root = std::env::temp_dir().join(format!("lodestar-msgs-{tag}-{pid}-{n}"));
        std::fs::create_dir_all(&root).unwrap();
        let mut config = Config::default();
        config.global.prefix = FileName::new(prefix.as_bytes()).unwrap();
        let root_str = format!("{}/", root.display());
        config
            .global
            .set_root_path(&Path::new(root_str.as_bytes()).unwrap());
        Domain {
            config,
            prefix,
            root,
        }
    }

    fn node<S: Service>(&self) -> Node<S> {
        NodeBuilder::new()
            .config(&self.config)
            .create::<S>()
            .unwrap()
    }

    /// Entries of /dev/shm that belong to this domain.
    fn shm_entries(&self) -> Vec<String> {
        std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.starts_with(&self.prefix))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Removes the leftovers; returns what was left in /dev/shm besides `global_mgmt`.
    fn clean(&self) -> Vec<String> {
        let mut unexpected = Vec::new();
        for name in self.shm_entries() {
            if !name.ends_with("global_mgmt") {
                unexpected.push(name.clone());
            }
            let _ = std::fs::remove_file(format!("/dev/shm/{name}"));
        }
        let _ = std::fs::remove_dir_all(&self.root);
        unexpected
    }
}

impl Drop for Domain {
    fn drop(&mut self) {
        self.clean();
    }
}

fn header(seq: u64, role: NodeRole) -> Header {
    let scan = Header::source(seq, NodeRole::Scan, 1_000 + seq, 2_000 + seq);
    Header::derive_from(&scan, seq + 100, role, 3_000 + seq)
}

fn fill_scan(s: &mut Scan) {
    s.header = Header::source(42, NodeRole::Scan, 123_456, 123_999);
    s.sensor_count = 2;
    for (k, info) in s.sensors.iter_mut().enumerate() {
        info.stamp_ns = 123_456 + k as u64;
        info.device_stamp_ms = 77 + k as u32;
        info.first_beam = 1000 * k as u32;
        info.beam_count = 1000;
        info.mount_x_m = if k == 0 { 0.1 } else { -0.1 };
        info.mount_yaw_rad = k as f32 * core::f32::consts::PI;
        info.status = SensorStatus::Ok.into();
        info.set_serial(&format!("H08{k:05}"));
    }
    for i in 0..2000 {
        s.push_beam(0.02 + i as f32 * 1e-3, -3.0 + i as f32 * 3e-3, i % 7 != 0)
            .unwrap();
    }
}

fn landmark() -> LandmarkObservation {
    LandmarkObservation {
        header: header(1, NodeRole::Landmarks),
        scan_seq: 42,
        x_m: 2.0,
        y_m: -0.5,
        range_m: 2.0615528128088303,
        bearing_rad: -0.24497866312686414,
        radius_m: 0.1,
        fit_residual_m: 0.002,
        beam_count: 17,
        status: LandmarkStatus::Detected.into(),
        lost_reason: LostReason::None.into(),
        reserved: [0; 2],
    }
}

fn heading() -> HeadingEstimate {
    HeadingEstimate {
        header: header(2, NodeRole::Orientation),
        yaw_rad: 0.3,
        delta_yaw_rad: 0.01,
        landmark_x_m: 2.0,
        landmark_y_m: -0.5,
        update_count: 30,
        source: HeadingSource::Geometric.into(),
        quality: HeadingQuality::Good.into(),
        landmark_status: LandmarkStatus::Detected.into(),
        reserved: 0,
    }
}

fn plan() -> Plan {
    let mut p = Plan {
        header: header(3, NodeRole::Plan),
        plan_id: 7,
        goal: Pose2::new(3.0, 1.0, 0.5),
        optimal_time_s: 12.5,
        reference_time_s: 19.6,
        half_axle_m: 0.165,
        wheel_speed_m_s: 0.5,
        landmark_x_m: 2.0,
        landmark_y_m: -0.5,
        start_stamp_ns: 5_000_000,
        ..Plan::ZEROED
    };
    let kinds = [
        PrimitiveKind::Rotate,
        PrimitiveKind::Translate,
        PrimitiveKind::Rotate,
    ];
    for (i, k) in kinds.into_iter().enumerate() {
        let f = i as f64;
        p.push_primitive(PrimitiveRef {
            kind: k.into(),
            angle_rad: if k == PrimitiveKind::Rotate {
                0.3 + f
            } else {
                0.0
            },
            distance_m: if k == PrimitiveKind::Translate {
                3.1
            } else {
                0.0
            },
            duration_s: 1.0 + f,
            tau_s: 1.5 + f,
            start_time_s: 2.0 * f,
            x_ref_m: 2.0 - f,
            y_ref_m: -0.5 + f,
            yaw_ref_rad: 0.1 * f,
            bearing_ref_rad: -0.2 * f,
            ..PrimitiveRef::ZEROED
        })
        .unwrap();
    }
    p
}

fn command() -> VelocityCommand {
    VelocityCommand {
        header: header(4, NodeRole::Control),
        v_m_s: 0.4,
        omega_rad_s: -0.2,
        v_left_m_s: 0.43,
        v_right_m_s: 0.37,
        v_sat_m_s: 0.4,
        omega_sat_rad_s: -0.2,
        primitive_time_s: 0.8,
        err_x_m: 0.01,
        err_y_m: -0.02,
        err_yaw_rad: 0.003,
        err_bearing_rad: 0.0,
        plan_id: 7,
        primitive_index: 1,
        mode: CommandMode::Tracking.into(),
        saturated: 0,
        reserved: 0,
    }
}

fn odometry() -> Odometry {
    Odometry {
        header: Header::source(5, NodeRole::Motor, 9_000, 9_100),
        pose: Pose2::new(1.0, 0.2, 0.1),
        v_m_s: 0.5,
        omega_rad_s: 0.05,
        v_left_m_s: 0.49,
        v_right_m_s: 0.51,
    }
}

fn ground_truth() -> GroundTruth {
    GroundTruth {
        header: Header::source(6, NodeRole::Sim, 50_000_000, 50_000_000),
        sim_time_ns: 50_000_000,
        pose: Pose2::new(1.01, 0.19, 0.11),
        v_m_s: 0.5,
        omega_rad_s: 0.04,
        landmark_x_m: 2.0,
        landmark_y_m: -0.5,
    }
}

fn mission_status() -> MissionStatus {
    MissionStatus {
        header: header(7, NodeRole::Mission),
        plan_id: 7,
        state: MissionState::Aborted.into(),
        abort_reason: AbortReason::LandmarkLost.into(),
        primitive_index: 2,
        primitive_count: 3,
        goal: Pose2::new(3.0, 1.0, 0.5),
        optimal_time_s: 12.5,
        executed_time_s: 8.0,
        final_err_x_m: 0.03,
        final_err_y_m: -0.01,
        final_err_yaw_rad: 0.02,
        final_err_bearing_rad: 0.01,
    }
}

fn mission_command() -> MissionCommand {
    MissionCommand {
        header: Header::source(8, NodeRole::Operator, 1, 2),
        command_id: 7,
        kind: MissionCommandKind::Go.into(),
        reserved: [0; 3],
        goal: Pose2::new(3.0, 1.0, 0.5),
    }
}

/// Publishes `value` on `topic` and checks that one listener wake-up and one identical sample
/// arrive, and that the service carries the type's versioned name and size.
fn round_trip<S: Service, T: Sample + PartialEq>(node: &Node<S>, topic: &Topic<T>, value: &T) {
    let ch = topic.open(node).unwrap();
    let details = ch.pubsub.static_config().message_type_details();
    assert_eq!(details.payload.type_name().to_string(), T::TYPE_NAME);
    assert_eq!(details.payload.size(), size_of::<T>());

    let sub = ch.subscriber().unwrap();
    let publ = ch.publisher().unwrap();
    assert!(sub.receive().unwrap().is_none());
    assert_eq!(publ.publish(value).unwrap(), 1);

    let mut events = 0;
    sub.listener
        .try_wait(|a| {
            assert_eq!(a.id, EVENT_SAMPLE);
            events += a.count;
        })
        .unwrap();
    assert_eq!(events, 1);
    assert!(!sub.drain_events().unwrap());

    let got = sub.receive().unwrap().expect("a sample");
    assert_eq!(*got, *value);
    assert_eq!(got.sample_header(), value.sample_header());
    drop(got);
    assert!(sub.receive().unwrap().is_none());
}

fn every_sample_round_trips<S: Service>(node: &Node<S>) {
    round_trip(node, &topics::LANDMARK, &landmark());
    round_trip(node, &topics::HEADING, &heading());
    round_trip(node, &topics::PLAN, &plan());
    round_trip(node, &topics::COMMAND, &command());
    round_trip(node, &topics::ODOMETRY, &odometry());
    round_trip(node, &topics::GROUND_TRUTH, &ground_truth());
    round_trip(node, &topics::MISSION_STATUS, &mission_status());
    round_trip(node, &topics::MISSION_COMMAND, &mission_command());
    scan_in_place(node);
}

/// The scan is filled in place in the loaned shared memory and arrives intact.
fn scan_in_place<S: Service>(node: &Node<S>) {
    let ch = topics::SCAN.open(node).unwrap();
    assert_eq!(
        ch.pubsub
            .static_config()
            .message_type_details()
            .payload
            .type_name()
            .to_string(),
        "lodestar.Scan.v2"
    );
    let sub = ch.subscriber().unwrap();
    let publ = ch.publisher().unwrap();
    assert_eq!(publ.publish_with(fill_scan).unwrap(), 1);
    let got = sub.receive().unwrap().expect("a scan");
    let mut expect = Box::new(Scan::ZEROED);
    fill_scan(&mut expect);
    assert_eq!(*got, *expect);
    assert_eq!(got.len(), 2000);
    assert_eq!(got.sensors()[1].serial(), Some("H0800001"));
    assert_eq!(got.sensor_beams(1).count(), 1000);
    assert_eq!(got.beams().filter(|b| !b.valid).count(), 286);
    assert_eq!(got.header.latency_ns(), Some(543));
    drop(got);
    // A copy of a template, with its own header: the whole template arrives, over whatever
    // the loaned memory held before (the scan above).
    let mut template = Box::new(Scan::ZEROED);
    template.beam_count = 3;
    template.range_m[..3].copy_from_slice(&[1.0, 2.0, 3.0]);
    let h = Header::source(9, NodeRole::Scan, 1_000, 1_100);
    let mut copy = lodestar_msgs::loan_copy(&publ.publisher, &template).unwrap();
    copy.payload_mut().header = h;
    assert_eq!(copy.send().unwrap(), 1);
    let got = sub.receive().unwrap().expect("a copied scan");
    let mut expect = template.clone();
    expect.header = h;
    assert_eq!(*got, *expect);
}

#[test]
fn every_sample_round_trips_over_local() {
    let d = Domain::new("local");
    let node = d.node::<local::Service>();
    every_sample_round_trips(&node);
}

#[test]
fn every_sample_round_trips_over_ipc_and_cleans_up() {
    let d = Domain::new("ipc");
    {
        let node = d.node::<ipc::Service>();
        every_sample_round_trips(&node);
        assert!(!d.shm_entries().is_empty(), "ipc must use shared memory");
    }
    let unexpected = d.clean();
    assert!(unexpected.is_empty(), "left in /dev/shm: {unexpected:?}");
    assert!(d.shm_entries().is_empty());
    assert!(!d.root.exists());
}

#[test]
fn a_wrong_type_on_a_topic_name_is_an_error() {
    let d = Domain::new("mismatch");
    let node = d.node::<local::Service>();
    let _scan = topics::SCAN.open(&node).unwrap();
    let impostor: Topic<Odometry> = Topic::new(topics::SCAN.name(), *topics::ODOMETRY.qos());
    let err = impostor.open(&node).unwrap_err();
    assert!(matches!(err, TopicError::PubSub { .. }), "{err}");
    assert!(err.to_string().contains("lodestar/scan/points"));
}

#[test]
fn a_slow_consumer_gets_the_latest_and_never_blocks_the_producer() {
    let d = Domain::new("overflow");
    let node = d.node::<local::Service>();
    let ch = topics::COMMAND.open(&node).unwrap();
    let sub = ch.subscriber().unwrap();
    let publ = ch.publisher().unwrap();
    let buffer = topics::COMMAND.qos().subscriber_max_buffer_size as u64;
    let n = buffer + 42;
    for seq in 0..n {
        let c = VelocityCommand {
            header: Header::source(seq, NodeRole::Control, seq, seq),
            ..command()
        };
        assert_eq!(publ.publish(&c).unwrap(), 1);
    }
    let mut seqs = Vec::new();
    sub.drain(|c| seqs.push(c.header.seq)).unwrap();
    let expect: Vec<u64> = (n - buffer..n).collect();
    assert_eq!(seqs, expect);
    assert_eq!(sub.latest().unwrap(), None);
}

#[test]
fn a_late_subscriber_gets_the_plan_but_not_an_old_command() {
    let d = Domain::new("history");
    let node = d.node::<local::Service>();

    let plan_ch = topics::PLAN.open(&node).unwrap();
    let plan_pub = plan_ch.publisher().unwrap();
    plan_pub.publish(&plan()).unwrap();
    let late = plan_ch.subscriber().unwrap();
    plan_pub.publisher.update_connections().unwrap();
    assert_eq!(late.latest().unwrap(), Some(plan()));

    let cmd_ch = topics::MISSION_COMMAND.open(&node).unwrap();
    let cmd_pub = cmd_ch.publisher().unwrap();
    cmd_pub.publish(&mission_command()).unwrap();
    let late = cmd_ch.subscriber().unwrap();
    cmd_pub.publisher.update_connections().unwrap();
    assert_eq!(late.latest().unwrap(), None);
}

#[test]
fn hops_accumulate_along_a_pipeline() {
    // scan -> landmarks -> orientation -> control, each a separate publish on its topic.
    let d = Domain::new("hops");
    let node = d.node::<local::Service>();
    let scan_ch = topics::SCAN.open(&node).unwrap();
    let lm_ch = topics::LANDMARK.open(&node).unwrap();
    let cmd_ch = topics::COMMAND.open(&node).unwrap();
    let (scan_pub, scan_sub) = (scan_ch.publisher().unwrap(), scan_ch.subscriber().unwrap());
    let (lm_pub, lm_sub) = (lm_ch.publisher().unwrap(), lm_ch.subscriber().unwrap());
    let (cmd_pub, cmd_sub) = (cmd_ch.publisher().unwrap(), cmd_ch.subscriber().unwrap());

    scan_pub
        .publish_with(|s| s.header = Header::source(0, NodeRole::Scan, 100, 110))
        .unwrap();
    let scan = scan_sub.receive().unwrap().unwrap();
    lm_pub
        .publish_with(|o| {
            o.header = Header::derive_from(&scan.header, 0, NodeRole::Landmarks, 150);
            o.set_lost(LostReason::NoCandidate);
        })
        .unwrap();
    let lm = lm_sub.latest().unwrap().unwrap();
    cmd_pub
        .publish(&VelocityCommand::zero(
            Header::derive_from(&lm.header, 0, NodeRole::Control, 190),
            CommandMode::Stale,
        ))
        .unwrap();
    let cmd = cmd_sub.latest().unwrap().unwrap();
    let roles: Vec<_> = cmd
        .header
        .hops()
        .iter()
        .map(|h| h.role().unwrap())
        .collect();
    assert_eq!(
        roles,
        [NodeRole::Scan, NodeRole::Landmarks, NodeRole::Control]
    );
    assert_eq!(cmd.header.latency_ns(), Some(90));
    let delays: Vec<_> = cmd
        .header
        .hop_delays_ns()
        .map(|(_, d)| d.unwrap())
        .collect();
    assert_eq!(delays, [10, 40, 40]);
}

#[test]
fn an_event_deadline_can_be_set_by_the_caller() {
    let d = Domain::new("deadline");
    let node = d.node::<local::Service>();
    let period = core::time::Duration::from_millis(250);
    let ch = topics::HEADING
        .open_with(&node, |e| e.deadline(period))
        .unwrap();
    let sub = ch.subscriber().unwrap();
    assert_eq!(sub.listener.deadline(), Some(period));
    // A second opener that does not care about the deadline still opens the service.
    let again = topics::HEADING.open(&node).unwrap();
    assert_eq!(
        again.subscriber().unwrap().listener.deadline(),
        Some(period)
    );
}

/// Same size and alignment as [`HeadingEstimate`], but a bumped version: a peer built with a
/// different layout version must not connect.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.HeadingEstimate.v3")]
struct HeadingV3 {
    words: [u64; 24],
}

#[test]
fn a_bumped_type_version_does_not_connect() {
    const _: () = assert!(size_of::<HeadingV3>() == size_of::<HeadingEstimate>());
    let d = Domain::new("version");
    let node = d.node::<local::Service>();
    let _v2 = topics::HEADING.open(&node).unwrap();
    let name = topics::HEADING.service_name().unwrap();
    let v3 = node
        .service_builder(&name)
        .publish_subscribe::<HeadingV3>()
        .open_or_create();
    use iceoryx2::service::builder::publish_subscribe::{
        PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
    };
    assert_eq!(
        v3.err(),
        Some(
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::IncompatibleTypes
            )
        ),
        "a v3 peer must not connect to a v2 service"
    );
}

#[test]
fn a_stream_has_exactly_one_publisher() {
    let d = Domain::new("onepub");
    let node = d.node::<local::Service>();
    let ch = topics::LANDMARK.open(&node).unwrap();
    let _first = ch.publisher().unwrap();
    let err = ch.publisher().unwrap_err();
    assert!(matches!(err, TopicError::Publisher { .. }), "{err}");
    // Operators may be several.
    let ch = topics::MISSION_COMMAND.open(&node).unwrap();
    let _a = ch.publisher().unwrap();
    let _b = ch.publisher().unwrap();
}
