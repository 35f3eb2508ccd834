//! Issue 6 §3: the data path is allocation-free in steady state.
//!
//! A counting global allocator (counting only on the measuring thread, so the test harness's
//! own threads do not interfere) runs the data-path step loop of the graph — the bench scan
//! source's copy, `lodestar-landmarks` (scan → algo scan, detector + tracker, fill),
//! `lodestar-orientation` (`step`), `lodestar-controller` (`step`), `lodestar-motor-bridge`
//! (`step` + the bench recorder) — with every sample sent through the services' own ports
//! (`Outbox`: loan, fill, send, ring the inboxes' wake words; `Inbox`: receive) on the real
//! topics, for N iterations after a warm-up, and asserts that lodestar's own code allocates
//! nothing there.
//!
//! Measured (and asserted exactly, so a change shows): iceoryx2 0.10 itself allocates **one
//! block per sample sent** — `Publisher::loan_uninit` (also behind `send_copy` and `loan`)
//! `Rc::new`s the loaned chunk's shared state (`ChunkMutSharedState::new`,
//! `port/details/chunk_mut_shared_state.rs`); receiving, the outbox's direct ring, iceoryx2's
//! `notify`, `try_wait` and `Listener::timed_wait` allocate nothing; lodestar's wait loop
//! (`waitloop::run`) allocates its two tables once when it starts and nothing per wake-up
//! (iceoryx2's own WaitSet, used before the wake words, allocated two blocks per wake-up).
//! Avoiding the loan's block needs an iceoryx2 change (a pooled loan state).

use iceoryx2::prelude::*;
use lodestar_algo::detector::tracker::{Tracker, TrackerConfig};
use lodestar_algo::laser::Scan as AlgoScan;
use lodestar_msgs::{HeadingEstimate, NodeRole, Sample, Topic, VelocityCommand, topics};
use lodestar_node::{
    Domain, Flow, Inbox, Ipc, NodeEnv, NodeError, Outbox, ServiceConfig, Shutdown, Stamp, WaitSet,
    Waitable, waitloop,
};
use lodestar_testkit::{CountingAlloc, allocations};
use std::time::Duration;

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// A node of lodestar's service type in a fresh domain (removed by the caller).
fn test_node(test: &str) -> (Node<Ipc>, Domain) {
    let domain = Domain::with_prefix(&format!("lodestar_alloc_{}_{test}_", std::process::id()));
    let node = NodeBuilder::new()
        .config(&domain.iox2_config().unwrap())
        .create::<Ipc>()
        .unwrap();
    (node, domain)
}

/// The sending and receiving ends of `topic`, as the services open them.
fn ports<T: Sample>(node: &Node<Ipc>, topic: &Topic<T>, role: NodeRole) -> (Outbox<T>, Inbox<T>) {
    (
        Outbox::open(node, topic, role).unwrap(),
        Inbox::open(node, topic).unwrap(),
    )
}

#[test]
fn issue_6_data_path_allocates_only_iceoryx2_loans() {
    let (node, domain) = test_node("path");
    let (mut scan_p, scan_s) = ports(&node, &topics::SCAN, NodeRole::Scan);
    let (mut lm_p, lm_s) = ports(&node, &topics::LANDMARK, NodeRole::Landmarks);
    let (mut hd_p, hd_s) = ports(&node, &topics::HEADING, NodeRole::Orientation);
    let (mut cmd_p, cmd_s) = ports(&node, &topics::COMMAND, NodeRole::Control);

    let env = NodeEnv::standalone("alloc");
    let lm_cfg = lodestar_landmarks::Config::from_env(&env).unwrap();
    let or_cfg = lodestar_orientation::Config::from_env(&env).unwrap();
    let ct_cfg = lodestar_controller::Config::from_env(&env).unwrap();
    let mut tracker = Tracker::new(lm_cfg.detector, TrackerConfig::default()).unwrap();
    let mut algo = AlgoScan::new_boxed();
    let mut orientation = lodestar_orientation::State::new(&or_cfg);
    let mut control = lodestar_controller::State::default();
    let bridge = lodestar_motor_bridge::State::default();
    let mut recorder = lodestar_motor_bridge::Recorder::new(10_000);
    let template = lodestar_scan::bench::synthetic_scan(1024, [2.0, 1.0], 0.2);
    let radius = 0.5 * lm_cfg.detector.landmark_diameter_m;
    let mut delivered = 0u64;

    let mut iteration = || {
        let now = lodestar_msgs::monotonic_now_ns();
        // scan (bench source)
        scan_p
            .send_copy(Stamp::Source(now), now, &template)
            .unwrap();
        // landmarks (an inbox's ring is its event: the loop takes nothing, the service
        // receives)
        while let Some(s) = scan_s.receive().unwrap() {
            s.copy_to_algo(&mut algo);
            let o = tracker.update(&algo, 0.0, 0.0, 0.001);
            let h = s.header;
            lm_p.send(Stamp::Derived(&h), now, |m| {
                lodestar_landmarks::fill(&o, h.seq, radius, m);
            })
            .unwrap();
        }
        // orientation
        while let Some(obs) = lm_s.receive().unwrap() {
            let detected = obs.status == u8::from(lodestar_msgs::LandmarkStatus::Detected);
            let e =
                lodestar_orientation::step(&mut orientation, detected.then(|| obs.reduced()), 0.0);
            hd_p.send(Stamp::Derived(&obs.header), now, |m| {
                m.set_theta(e.theta_rad, e.delta_rad);
                m.set_landmark(&obs);
            })
            .unwrap();
        }
        // controller
        while let Some(h) = hd_s.receive().unwrap() {
            let h: HeadingEstimate = *h;
            let c = lodestar_controller::step(&mut control, &ct_cfg, &h, 0.0).unwrap_or(
                VelocityCommand::zero(h.header, lodestar_msgs::CommandMode::Stopped),
            );
            cmd_p
                .send(Stamp::Derived(&h.header), now, |m| *m = c)
                .unwrap();
        }
        // motor bridge
        while let Some(c) = cmd_s.receive().unwrap() {
            let _ = lodestar_motor_bridge::step(&bridge, &c);
            recorder.record(
                &c,
                lodestar_msgs::monotonic_now_ns(),
                lodestar_node::waitloop::woke_ns(),
            );
            delivered += 1;
        }
    };
    for _ in 0..200 {
        iteration();
    }
    let n = allocations(|| {
        for _ in 200..1200 {
            iteration();
        }
    });
    assert_eq!(delivered, 1200, "every scan became a command");
    // Four samples sent per iteration: iceoryx2's one allocation per loan, nothing of ours.
    assert_eq!(
        n,
        4 * 1000,
        "{n} allocations in 1000 steady-state iterations of the data path (expected exactly \
         iceoryx2's one per sent sample: 4000)"
    );
    drop((scan_p, scan_s, lm_p, lm_s, hd_p, hd_s, cmd_p, cmd_s));
    drop(node);
    domain.remove_all();
}

/// The allocations of 1000 wake-ups of lodestar's wait loop on `input` (with a deadline
/// attached, as in the services), each publishing the next sample from the callback (`send`:
/// it wakes this very thread's loop) after taking the samples (`drain`).
fn loop_allocations<W: Waitable>(
    node: &Node<Ipc>,
    input: &W,
    mut send: impl FnMut(),
    mut drain: impl FnMut(),
) -> u64 {
    let ws = WaitSet::new(node).unwrap();
    let g = ws.attach_deadline(input, Duration::from_secs(1)).unwrap();
    let mut wakes = 0;
    allocations(|| {
        send();
        waitloop::run::<NodeError>(node, &ws, &Shutdown::callback_only(), |id| {
            assert!(id.has_event_from(&g), "no deadline can pass here");
            drain();
            wakes += 1;
            if wakes == 1000 {
                return Ok(Flow::Stop);
            }
            send();
            Ok(Flow::Continue)
        })
        .unwrap();
    })
}

#[test]
fn issue_6_listener_and_waitset_allocations_are_as_measured() {
    let (node, domain) = test_node("wait");
    let t = topics::HEADING.open(&node).unwrap();
    let (p, s) = (t.publisher().unwrap(), t.subscriber().unwrap());
    let publish = || {
        p.publish(&HeadingEstimate::ZEROED).unwrap();
    };
    // A single listener waited on directly (its thread's wake word).
    let step = || {
        publish();
        s.listener
            .timed_wait(|_| {}, Duration::from_secs(1))
            .unwrap();
        while s.receive().unwrap().is_some() {}
    };
    for _ in 0..100 {
        step();
    }
    let listener = allocations(|| {
        for _ in 0..1000 {
            step();
        }
    });
    let parts = [
        allocations(|| {
            for _ in 0..1000 {
                p.publisher
                    .loan_uninit()
                    .unwrap()
                    .write_payload(HeadingEstimate::ZEROED)
                    .send()
                    .unwrap();
            }
        }),
        allocations(|| {
            for _ in 0..1000 {
                p.notify().unwrap();
            }
        }),
        allocations(|| {
            for _ in 0..1000 {
                s.drain_events().unwrap();
            }
        }),
        allocations(|| {
            for _ in 0..1000 {
                while s.receive().unwrap().is_some() {}
            }
        }),
    ];
    eprintln!("send/notify/drain/receive per 1000: {parts:?}");
    // lodestar's wait loop: 1000 wake-ups, each publishing the next sample from the callback
    // (the notify wakes this very thread's loop), with a deadline attached as in the services.
    let waitset = loop_allocations(&node, &s.listener, publish, || {
        while s.receive().unwrap().is_some() {}
    });
    eprintln!(
        "allocations per wake-up: listener.timed_wait {}, wait loop {waitset} for 1000 wake-ups",
        listener as f64 / 1000.0,
    );
    // The services' ports: an outbox ringing an inbox of this thread directly, in the loop.
    let mut out = Outbox::open(&node, &topics::COMMAND, NodeRole::Control).unwrap();
    let inbox = Inbox::open(&node, &topics::COMMAND).unwrap();
    out.send(Stamp::Source(0), 0, |_| {}).unwrap(); // the first send reads the registry
    while inbox.receive().unwrap().is_some() {}
    let send = || {
        out.send(Stamp::Source(0), 0, |c| c.v_m_s = 0.1).unwrap();
    };
    let direct = loop_allocations(&node, &inbox, send, || {
        while inbox.receive().unwrap().is_some() {}
    });
    eprintln!("allocations of the direct ports in the wait loop: {direct} for 1000 wake-ups");
    // One per send (iceoryx2's loan), nothing in notify, timed_wait, try_wait or receive.
    assert_eq!(parts, [1000, 0, 0, 0]);
    assert_eq!(listener, 1000, "publish + Listener::timed_wait + receive");
    // The loop allocates its two tables once on entry, nothing per wake-up.
    assert_eq!(
        waitset,
        1000 + 2,
        "1000 × (publish + wake-up + receive) + the loop's setup"
    );
    assert_eq!(
        direct,
        1000 + 2,
        "1000 × (outbox send + direct ring + wake-up + receive) + the loop's setup"
    );
    drop((inbox, out));
    drop((p, s, t, node));
    domain.remove_all();
    assert!(domain.shm_files().is_empty());
}
