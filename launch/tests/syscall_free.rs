//! Issue 6 §3: a data-path process makes no system call in steady state besides its wake-ups.
//!
//! The graph's data path runs here as the services' own `run` functions, each in a thread of
//! its own with its own node in one private domain (in the graph each is a process of its
//! own; the code is the same): the bench graph's `lodestar-landmarks`, `lodestar-orientation`,
//! `lodestar-controller`, `lodestar-motor-bridge` (recording the hop stamps, as in `lodestar
//! bench`) and `lodestar-supervisor`, fed by this thread with the bench scan source's own
//! per-sample step (`lodestar_scan::bench::Source::step`: the periodic timer's `read`, then
//! `send_copy` of the sweep; `lodestar-scan` in `mode = "bench"` loops on it). A seccomp tracer
//! ([`lodestar_testkit::SyscallTracer`]) writes down every system call of these threads over
//! a window of steady-state scans, and the test asserts what each thread may call per scan:
//! - a consumer stage: `futex` only — waits (its loop blocking on its wake word, at most two
//!   per sample it is rung for) and at most one wake per thread it rings (an outbox calls
//!   `FUTEX_WAKE` only for a receiver that sleeps);
//! - the source: its timer's `read` once per scan and the landmarks' wake;
//! - the supervisor (beside the data path, not on it) is reported, and held to `futex` too.

use lodestar_msgs::VelocityCommand;
use lodestar_node::port::Bell;
use lodestar_node::{Ctx, Domain, Inbox, NodeEnv, ServiceConfig, Shutdown, topics};
use lodestar_testkit::{Syscall, SyscallTracer, gettid};
use std::collections::BTreeMap;
use std::sync::mpsc;

/// The scans' rate: low enough for a debug build of the detector (1024 beams) under the
/// tracer, whose every system call is a round trip to its supervisor thread.
const RATE_HZ: f64 = 100.0;
const WARM_UP: u64 = 100;
/// Scans sent in the window (3 s).
const WINDOW: u64 = 300;
/// Calls per thread allowed beyond the per-scan bounds: one entered before the window opened,
/// and the wake-ups that are not the scans' (the supervisor's mission status, 1 Hz).
const SLACK: u64 = 5;

/// A service of the bench graph in a thread: its tid, once its node exists, and its exit.
struct Stage {
    id: &'static str,
    tid: u32,
    thread: std::thread::JoinHandle<()>,
}

fn env(domain: &Domain, id: &str, params: serde_json::Value) -> NodeEnv {
    let mut env = lodestar_bench::work::bench_env(id, params);
    env.domain = domain.clone();
    env
}

/// Starts `run` as service `id` (stopped by the bell `test/stop/<id>`).
fn stage<C: ServiceConfig + Send + 'static>(
    domain: &Domain,
    id: &'static str,
    params: serde_json::Value,
    run: fn(Ctx, C, Shutdown) -> Result<lodestar_node::LoopExit, lodestar_node::NodeError>,
) -> Stage {
    let env = env(domain, id, params);
    let cfg = C::from_env(&env).unwrap();
    let (tx, rx) = mpsc::channel();
    let thread = std::thread::spawn(move || {
        let ctx = Ctx::new(env).unwrap();
        tx.send(gettid()).unwrap();
        run(ctx, cfg, Shutdown::on_event(&format!("test/stop/{id}"))).unwrap();
    });
    Stage {
        id,
        tid: rx.recv().unwrap(),
        thread,
    }
}

/// Removes the domain's files when the test ends, also when it fails (the stages' mappings
/// stay valid until the process exits).
struct Cleanup(Domain);

impl Drop for Cleanup {
    fn drop(&mut self) {
        self.0.remove_all();
    }
}

/// `name × count` of one thread's calls, for messages.
fn summary(calls: &[&Syscall]) -> BTreeMap<String, usize> {
    let mut m = BTreeMap::new();
    for c in calls {
        *m.entry(match c.futex_op() {
            Some(op) if c.is_futex_wait() => format!("futex wait ({op})"),
            Some(op) if c.is_futex_wake() => format!("futex wake ({op})"),
            Some(op) => format!("futex op {op}"),
            None => c.name(),
        })
        .or_insert(0) += 1;
    }
    m
}

#[test]
fn issue_6_data_path_calls_nothing_but_its_wake_ups() {
    // Installed before any thread of the test starts: they are all traced.
    let tracer = SyscallTracer::install(1 << 18).expect(
        "the system call tracer needs seccomp user notification (Linux 5.5+); a container \
             runtime's seccomp profile can forbid installing a filter",
    );
    let me = gettid();
    let domain = Domain::with_prefix(&format!("lodestar_sys_{}_", std::process::id()));
    let cleanup = Cleanup(domain.clone());
    let record = std::env::temp_dir().join(format!("lodestar-sys-{}.json", std::process::id()));
    let diameter = lodestar_bench::work::LANDMARK_DIAMETER_M;
    // The bench graph's processes and params (`lodestar bench`'s generated graph), the
    // consumers first so that no scan is sent before they subscribed.
    let stages = vec![
        stage(
            &domain,
            "motor-bridge",
            serde_json::json!({"watchdog_periods": 3, "record_path": record.display().to_string(),
                "record_capacity": 2000}),
            lodestar_motor_bridge::run,
        ),
        stage(
            &domain,
            "controller",
            serde_json::json!({"watchdog_periods": 3}),
            lodestar_controller::run,
        ),
        stage(
            &domain,
            "orientation",
            serde_json::json!({"source": "geometric"}),
            lodestar_orientation::run,
        ),
        stage(
            &domain,
            "landmarks",
            serde_json::json!({"landmark_diameter_m": diameter}),
            lodestar_landmarks::run,
        ),
        stage(
            &domain,
            "supervisor",
            serde_json::json!({}),
            lodestar_supervisor::run,
        ),
    ];
    // This thread is the bench source, configured as the bench graph configures
    // `lodestar-scan` (and reads what the motor bridge passes on to the base).
    let scan_env = env(
        &domain,
        "scan",
        serde_json::json!({"mode": "bench", "rate_hz": RATE_HZ, "beams": 1024,
            "record_capacity": 2000, "landmark_diameter_m": diameter}),
    );
    let bench = lodestar_scan::Config::from_env(&scan_env)
        .unwrap()
        .bench
        .expect("mode = \"bench\"");
    let ctx = Ctx::new(scan_env).unwrap();
    let mut source = lodestar_scan::bench::Source::open(&ctx, &bench).unwrap();
    let base: Inbox<VelocityCommand> = ctx.subscribe(&topics::BASE_COMMAND).unwrap();
    source.start(bench.rate_hz).unwrap();
    let mut delivered = 0u64;
    let tick = |source: &mut lodestar_scan::bench::Source, delivered: &mut u64| {
        assert!(source.step().unwrap(), "no signal here");
        while base.receive().unwrap().is_some() {
            *delivered += 1;
        }
    };
    // Warm-up: every stage has planned, loaned and rung once, the commands flow.
    let mut sent = 0;
    while delivered < WARM_UP {
        tick(&mut source, &mut delivered);
        sent += 1;
        assert!(
            sent < 20 * WARM_UP,
            "no commands reach the base ({delivered})"
        );
    }
    let before = delivered;
    let ((), calls) = tracer.record(|| {
        for _ in 0..WINDOW {
            tick(&mut source, &mut delivered);
        }
    });
    let passed = delivered - before;
    assert_eq!(tracer.dropped(), 0);
    for s in &stages {
        Bell::open(&ctx.node, &format!("test/stop/{}", s.id))
            .unwrap()
            .ring()
            .unwrap();
    }
    let mut per_thread: BTreeMap<&str, Vec<&Syscall>> = BTreeMap::new();
    let mut ids: BTreeMap<u32, &str> = stages.iter().map(|s| (s.tid, s.id)).collect();
    ids.insert(me, "scan");
    for c in &calls {
        per_thread
            .entry(ids.get(&c.tid).copied().unwrap_or("other"))
            .or_default()
            .push(c);
    }
    let report: BTreeMap<&str, BTreeMap<String, usize>> =
        per_thread.iter().map(|(id, c)| (*id, summary(c))).collect();
    eprintln!("system calls over {WINDOW} scans ({passed} commands reached the base): {report:#?}");
    assert!(
        passed >= WINDOW / 2,
        "the data path kept flowing while traced: {passed} of {WINDOW} commands"
    );
    assert!(
        !per_thread.contains_key("other"),
        "no other thread called anything: {report:?}"
    );
    // Per scan, each thread's wake-ups (its inputs that carry one sample per scan) and the
    // threads it rings (the receiving threads of its outputs):
    // - the source: none (it blocks in its timer's `read`), rings landmarks;
    // - landmarks: the scan and the command (its tracker's motion), rings orientation and
    //   the supervisor;
    // - orientation: the detection, rings the controller;
    // - controller: the estimate, rings the motor bridge, landmarks and the supervisor;
    // - motor bridge: the command, rings this thread (the base command, read here after the
    //   timer: never asleep on its wake word, so never a `FUTEX_WAKE`);
    // - supervisor: the detection and the command; it publishes the plan and the status only
    //   on change and at 1 Hz (within `SLACK`).
    let per_scan: BTreeMap<&str, (u64, u64)> = [
        ("scan", (0, 1)),
        ("landmarks", (2, 2)),
        ("orientation", (1, 1)),
        ("controller", (1, 3)),
        ("motor-bridge", (1, 1)),
        ("supervisor", (2, 0)),
    ]
    .into();
    for (id, c) in &per_thread {
        let unexpected: Vec<String> = c
            .iter()
            .filter(|c| {
                let wake_up = c.is_futex_wait() || c.is_futex_wake();
                let timer = *id == "scan" && c.nr == libc::SYS_read;
                !(wake_up || timer)
            })
            .map(|c| c.name())
            .collect();
        assert!(
            unexpected.is_empty(),
            "{id} called more than its wake-ups in steady state: {:?}",
            report[id]
        );
        let waits = c.iter().filter(|c| c.is_futex_wait()).count() as u64;
        let wakes = c.iter().filter(|c| c.is_futex_wake()).count() as u64;
        let (inputs, rings) = per_scan[id];
        // A wait returns for a notify's increment of the wake word (at once, if it came
        // between the loop's check and the wait) or for its `FUTEX_WAKE` (which a notifier
        // makes when it saw the loop asleep, and which can come late and end the next wait
        // instead, an empty wake-up): at most two waits per notify. Traced, every notifier's
        // `FUTEX_WAKE` is late by the tracer's round trip (the supervisor, with two inputs
        // per scan, made 621 waits for 600 notifies in one run).
        assert!(
            waits <= 2 * inputs * WINDOW + SLACK,
            "{id}: {waits} futex waits for {WINDOW} scans ({inputs} wake-ups per scan)"
        );
        assert!(
            wakes <= rings * WINDOW + SLACK,
            "{id}: {wakes} futex wakes for {WINDOW} scans (rings {rings} threads)"
        );
    }
    let reads = per_thread["scan"]
        .iter()
        .filter(|c| c.nr == libc::SYS_read)
        .count() as u64;
    // At most once per scan (a source that fell behind reads several expirations at once).
    assert!(
        (WINDOW / 2..=WINDOW + 1).contains(&reads),
        "the source reads its timer once per scan: {reads}"
    );
    // The consumers did block between scans (a loop that never waited would be polling; one
    // that fell behind on a loaded machine waits less often than once per scan).
    for id in ["landmarks", "orientation", "controller", "motor-bridge"] {
        let waits = per_thread
            .get(id)
            .map_or(0, |c| c.iter().filter(|c| c.is_futex_wait()).count())
            as u64;
        assert!(
            waits >= WINDOW / 4,
            "{id} blocked in its wait loop between scans: {waits} waits for {WINDOW} scans"
        );
    }
    for s in stages {
        s.thread.join().unwrap();
    }
    drop((source, base, ctx));
    let _ = std::fs::remove_file(&record);
    drop(cleanup);
    assert!(domain.shm_files().is_empty());
}
