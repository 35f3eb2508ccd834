//! The stages' per-sample work is allocation-free in steady state: a counting global allocator
//! (counting only on the measuring thread) runs what every process of a chain does to a sample
//! — the source's sweep, the landmarks, orientation and control relays (the real services' work,
//! stamped), the supervisor's state machine, and the UDS transport's bincode encode and decode of
//! every message — for many samples after a warm-up (which includes the one-time planning), and
//! asserts that nothing allocates.

use lodestar_bench::payload::{MAX_WIRE_BYTES, Payload, decode_into, encode_into};
use lodestar_bench::stage::{Relay, relay};
use lodestar_bench::work::{
    ControlWork, LandmarksWork, OrientationWork, SupervisorWork, bench_scan,
};
use lodestar_msgs::{
    Header, HeadingEstimate, LandmarkObservation, NodeRole, Scan, VelocityCommand,
};
use lodestar_testkit::{CountingAlloc, allocations};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// Every process's buffers, made once (as the stages make them before `ready`).
struct Chain {
    landmarks: LandmarksWork,
    orientation: OrientationWork,
    control: ControlWork,
    supervisor: SupervisorWork,
    scan: Box<Scan>,
    scan_in: Box<Scan>,
    obs: Box<LandmarkObservation>,
    obs_in: Box<LandmarkObservation>,
    est: Box<HeadingEstimate>,
    est_in: Box<HeadingEstimate>,
    cmd: Box<VelocityCommand>,
    cmd_in: Box<VelocityCommand>,
    wire: Vec<u8>,
}

/// One message over the UDS transport: encoded by the producer, decoded by the consumer.
fn send<T: Payload>(wire: &mut [u8], from: &T, to: &mut T) {
    let n = encode_into(from, wire).unwrap();
    decode_into(&wire[..n], to).unwrap();
}

impl Chain {
    fn new(beams: usize) -> Self {
        Self {
            landmarks: LandmarksWork::new().unwrap(),
            orientation: OrientationWork::new().unwrap(),
            control: ControlWork::new().unwrap(),
            supervisor: SupervisorWork::new().unwrap(),
            scan: bench_scan(beams),
            scan_in: bench_scan(1),
            obs: Box::new(LandmarkObservation::ZERO),
            obs_in: Box::new(LandmarkObservation::ZERO),
            est: Box::new(HeadingEstimate::ZERO),
            est_in: Box::new(HeadingEstimate::ZERO),
            cmd: Box::new(VelocityCommand::ZERO),
            cmd_in: Box::new(VelocityCommand::ZERO),
            wire: vec![0u8; MAX_WIRE_BYTES],
        }
    }

    fn step(&mut self, seq: u64) {
        let now = lodestar_msgs::monotonic_now_ns();
        self.scan.header = Header::source(seq, NodeRole::Scan, now, now);
        send(&mut self.wire, &*self.scan, &mut *self.scan_in);
        fresh_relay(
            &mut self.landmarks,
            &self.scan_in,
            &mut self.obs,
            seq,
            NodeRole::Landmarks,
        );
        send(&mut self.wire, &*self.obs, &mut *self.obs_in);
        self.supervisor.on_observation(&self.obs_in);
        fresh_relay(
            &mut self.orientation,
            &self.obs_in,
            &mut self.est,
            seq,
            NodeRole::Orientation,
        );
        send(&mut self.wire, &*self.est, &mut *self.est_in);
        fresh_relay(
            &mut self.control,
            &self.est_in,
            &mut self.cmd,
            seq,
            NodeRole::Control,
        );
        send(&mut self.wire, &*self.cmd, &mut *self.cmd_in);
        self.supervisor.on_command(&self.cmd_in);
    }
}

/// A relay's step on a fresh (zeroed) output, as the stages do it.
fn fresh_relay<I: Payload, O: Payload, W: Relay<I, O>>(
    work: &mut W,
    input: &I,
    out: &mut O,
    seq: u64,
    role: NodeRole,
) {
    *out = O::ZERO;
    relay(
        work,
        input,
        out,
        seq,
        role,
        lodestar_msgs::monotonic_now_ns(),
    );
}

#[test]
fn the_stages_work_allocates_nothing_in_steady_state() {
    for beams in [256, 1024, 2048] {
        let mut chain = Chain::new(beams);
        // Warm-up: the first detected reading makes the plan (the planner may allocate).
        for seq in 0..20 {
            chain.step(seq);
        }
        // At 256 beams the bench sweep has too few beams on the cylinder for a detection (as
        // in the graph): no plan, zero commands; the work is measured all the same.
        let planned = beams >= 1024;
        assert_eq!(chain.control.has_plan(), planned, "{beams} beams: planned");
        let n = allocations(|| {
            for seq in 20..520 {
                chain.step(seq);
            }
        });
        assert_eq!(n, 0, "{beams} beams: allocations in 500 samples");
        let mode = if planned {
            lodestar_msgs::CommandMode::Tracking
        } else {
            lodestar_msgs::CommandMode::Stopped
        };
        assert_eq!(chain.cmd_in.mode, u8::from(mode), "{beams} beams");
    }
}
