//! The futex event of `FutexTimedService`: `timed_wait` blocks until the deadline when nothing
//! comes (the watchdog) and returns early with the activation when a notifier rings.

use iceoryx2::prelude::*;
use lodestar_bench::chain::{clean_run, shm_leftovers};
use lodestar_bench::iox::{FutexTimedService, run_config};
use std::time::{Duration, Instant};

#[test]
fn timed_wait_blocks_to_the_deadline_and_wakes_on_notify() {
    let prefix = format!("lodestar_{}_futexev_", std::process::id());
    let dir = std::path::Path::new("/tmp/lodestar").join(&prefix);
    std::fs::create_dir_all(&dir).unwrap();
    {
        let cfg = run_config(&prefix, &dir).unwrap();
        let node = NodeBuilder::new()
            .config(&cfg)
            .create::<FutexTimedService>()
            .unwrap();
        let event = node
            .service_builder(&"bench/futex_event_test".try_into().unwrap())
            .event()
            .event_id_max_value(1)
            .open_or_create()
            .unwrap();
        let listener = event.listener_builder().create().unwrap();
        let notifier = event.notifier_builder().create().unwrap();

        // Nothing pending: the wait lasts at least the deadline and reports nothing.
        let t = Instant::now();
        let mut ids = Vec::new();
        listener
            .timed_wait(|a| ids.push(a.id), Duration::from_millis(50))
            .unwrap();
        assert!(t.elapsed() >= Duration::from_millis(50));
        assert!(ids.is_empty());

        // A notification from another thread ends a long wait early.
        std::thread::scope(|s| {
            let cfg = cfg.clone();
            s.spawn(move || {
                // Ports are !Send: the other thread has its own node and notifier.
                let node = NodeBuilder::new()
                    .config(&cfg)
                    .create::<FutexTimedService>()
                    .unwrap();
                let event = node
                    .service_builder(&"bench/futex_event_test".try_into().unwrap())
                    .event()
                    .event_id_max_value(1)
                    .open_or_create()
                    .unwrap();
                let notifier = event.notifier_builder().create().unwrap();
                std::thread::sleep(Duration::from_millis(20));
                notifier
                    .notify_with_custom_event_id(EventId::new(1))
                    .unwrap();
            });
            let t = Instant::now();
            listener
                .timed_wait(|a| ids.push(a.id), Duration::from_secs(30))
                .unwrap();
            assert!(t.elapsed() < Duration::from_secs(30));
        });
        assert_eq!(ids, [EventId::new(1)]);

        // A notification before the wait is not lost.
        notifier.notify().unwrap();
        listener
            .timed_wait(|a| ids.push(a.id), Duration::from_secs(30))
            .unwrap();
        assert_eq!(ids.len(), 2);
    }
    clean_run(&prefix, &dir);
    assert!(shm_leftovers(&prefix).is_empty());
}
