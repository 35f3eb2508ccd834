//! Every transport carries a short chain (fan-out and supervisor included) completely and in
//! order, with hop stamps that never go backwards, and leaves nothing behind; the stop marker
//! ends every process. No timing assertions: the machine is shared and noisy.

use lodestar_bench::chain::{RUN_BASE, shm_leftovers};
use lodestar_bench::{
    ChainConfig, FloorConfig, Mechanism, Pin, Rate, Sched, Transport, run_chain, run_floor,
};
use std::path::{Path, PathBuf};
use std::time::Duration;

fn helper() -> Option<PathBuf> {
    Some(PathBuf::from(env!("CARGO_BIN_EXE_lodestar-bench")))
}

fn short(transport: Transport) -> ChainConfig {
    ChainConfig {
        transport,
        hops: 4,
        beams: 256,
        subscribers: 3,
        rate: Rate::Hz(200.0),
        duration: Duration::from_millis(150),
        warmup: 5,
        pin: Pin::None,
        // Deep enough that a descheduled relay on a loaded machine loses nothing.
        buffer: 64,
        helper: helper(),
        ..ChainConfig::default()
    }
}

fn check(transport: Transport) {
    let cfg = short(transport);
    let r = run_chain(&cfg).unwrap_or_else(|e| panic!("{transport}: {e}"));
    assert_eq!(r.sent, 30 + 5, "{transport}");
    assert_eq!(r.dropped, 0, "{transport}: {r:?}");
    assert_eq!(r.samples, 30, "{transport}");
    assert!(r.in_order, "{transport}");
    assert!(r.stamps_monotonic, "{transport}");
    let hops: Vec<_> = r
        .per_hop_ns
        .iter()
        .map(|h| (h.from.as_str(), h.to.as_str()))
        .collect();
    assert_eq!(
        hops,
        [
            ("scan", "landmarks"),
            ("landmarks", "orientation"),
            ("orientation", "control"),
            ("control", "motor")
        ]
    );
    let fan: Vec<_> = r.fanout_ns.iter().map(|h| h.to.as_str()).collect();
    assert_eq!(fan, ["recorder", "viewer"]);
    // The main chain, the extra sinks and the supervisor all ran and ended by themselves.
    let mut names: Vec<_> = r.cpu.iter().map(|c| c.name.as_str()).collect();
    names.sort_unstable();
    assert_eq!(
        names,
        [
            "control",
            "landmarks",
            "motor",
            "orientation",
            "recorder",
            "scan",
            "supervisor",
            "viewer"
        ]
    );
    assert!(r.e2e_ns.p50 > 0 && r.e2e_ns.max >= r.e2e_ns.p50);
    assert!(
        shm_leftovers(&r.prefix).is_empty(),
        "{:?}",
        shm_leftovers(&r.prefix)
    );
    assert!(!Path::new(RUN_BASE).join(&r.prefix).exists());
    let json = serde_json::to_value(&r).unwrap();
    for key in [
        "transport",
        "rate_hz",
        "beams",
        "subscribers",
        "pin",
        "hops",
        "samples",
        "dropped",
    ] {
        assert!(json.get(key).is_some(), "{key}");
    }
    for key in ["p50", "p90", "p99", "p999", "max"] {
        assert!(json["e2e_ns"].get(key).is_some(), "{key}");
    }
    assert!(json["per_hop_ns"][0].get("p99").is_some());
}

#[test]
fn uds_bincode_chain_delivers_everything_in_order() {
    check(Transport::UdsBincode);
}

#[test]
fn iceoryx2_ipc_default_chain_delivers_everything_in_order() {
    check(Transport::IOX2_DEFAULT);
}

#[test]
fn iceoryx2_ipc_max0_chain_delivers_everything_in_order() {
    check(Transport::IOX2_MAX0);
}

#[test]
fn iceoryx2_ipc_max1_chain_delivers_everything_in_order() {
    check(Transport::IOX2_MAX1);
}

#[test]
fn iceoryx2_futex_inbox_chain_delivers_everything_in_order() {
    check(Transport::IOX2_FUTEX);
}

#[test]
fn iceoryx2_futex_deadline_chain_delivers_everything_in_order() {
    check(Transport::IOX2_FUTEX_DEADLINE);
}

#[test]
fn chains_without_the_supervisor_or_longer_than_the_graph_run() {
    for transport in [Transport::UdsBincode, Transport::IOX2_FUTEX_DEADLINE] {
        let r = run_chain(&ChainConfig {
            supervisor: false,
            subscribers: 1,
            ..short(transport)
        })
        .unwrap_or_else(|e| panic!("{transport}: {e}"));
        assert_eq!(
            (r.samples, r.dropped, r.cpu.len()),
            (30, 0, 5),
            "{transport}"
        );
        // 6 hops: two command relays after control; the supervisor still reads links 1 and 3.
        let r = run_chain(&ChainConfig {
            hops: 6,
            subscribers: 1,
            ..short(transport)
        })
        .unwrap_or_else(|e| panic!("{transport}: {e}"));
        assert_eq!(
            (r.samples, r.dropped, r.cpu.len()),
            (30, 0, 8),
            "{transport}"
        );
        assert!(r.in_order && r.stamps_monotonic, "{transport}");
    }
}

#[test]
fn a_single_hop_saturated_chain_ends() {
    let cfg = ChainConfig {
        hops: 1,
        subscribers: 1,
        rate: Rate::Saturation,
        saturation_samples: 200,
        ..short(Transport::IOX2_MAX1)
    };
    let r = run_chain(&cfg).unwrap();
    eprintln!(
        "saturated: lost wake-ups {} dropped {}",
        r.lost_wakeups, r.dropped
    );
    assert_eq!(r.sent, 205);
    assert!(r.in_order && r.stamps_monotonic);
    assert!(shm_leftovers(&r.prefix).is_empty());
}

#[test]
fn bad_configs_and_helpers_fail_cleanly() {
    assert!(
        run_chain(&ChainConfig {
            hops: 0,
            ..short(Transport::UdsBincode)
        })
        .is_err()
    );
    let missing = ChainConfig {
        helper: Some("/nonexistent/lodestar-bench".into()),
        ..short(Transport::UdsBincode)
    };
    assert!(run_chain(&missing).is_err());
    // A helper that dies at once: the error names the stage, nothing hangs or is left running.
    let dies = ChainConfig {
        helper: Some("/bin/false".into()),
        ..short(Transport::UdsBincode)
    };
    let e = run_chain(&dies).unwrap_err().to_string();
    assert!(e.contains("ended early"), "{e}");
}

#[test]
fn floor_both_mechanisms() {
    for mechanism in Mechanism::ALL {
        let r = run_floor(&FloorConfig {
            mechanism,
            pin: Pin::Same,
            sched: Default::default(),
            round_trips: 200,
            warmup: 10,
            rate: if mechanism == Mechanism::Futex {
                Rate::Hz(2000.0)
            } else {
                Rate::Saturation
            },
            helper: helper(),
        })
        .unwrap();
        assert_eq!(r.one_way_ns.count, 400);
        assert!(r.one_way_ns.p50 > 0);
    }
}

/// Under `Sched::Fifo` (where this process may use SCHED_FIFO up to the chain's top priority)
/// the UDS chain and the floor run completely, as under the normal policy; where it may not,
/// the run fails (the stage ends before it is ready, its SCHED_FIFO error on stderr) instead of
/// running unprioritised. (`lodestar bench --sched fifo` checks with `probe_fifo` first.)
#[test]
fn a_fifo_chain_and_floor_run_completely_or_fail_clearly() {
    let cfg = ChainConfig {
        sched: Sched::Fifo,
        pin: Pin::Same,
        ..short(Transport::UdsBincode)
    };
    let top = Sched::Fifo.rt_priority_of(cfg.hops).unwrap();
    let permitted = lodestar_node::sys::probe_fifo(top).is_ok();
    let floor = FloorConfig {
        mechanism: Mechanism::Futex,
        pin: Pin::Same,
        sched: Sched::Fifo,
        round_trips: 100,
        warmup: 10,
        rate: Rate::Hz(2000.0),
        helper: helper(),
    };
    match (run_chain(&cfg), permitted) {
        (Ok(r), true) => {
            assert_eq!((r.samples, r.dropped), (30, 0), "{r:?}");
            assert!(r.in_order && r.stamps_monotonic);
            assert_eq!(serde_json::to_value(&r).unwrap()["sched"], "fifo");
            let f = run_floor(&floor).expect("fifo floor");
            assert!(f.one_way_ns.p50 > 0);
        }
        (Err(e), false) => {
            assert!(e.to_string().contains("ended early"), "{e}");
            assert!(run_floor(&floor).is_err());
        }
        (Ok(_), false) => panic!("ran under SCHED_FIFO without the privilege?"),
        (Err(e), true) => panic!("fifo chain failed: {e}"),
    }
}
