//! Direct notification of a topic's inboxes: an [`crate::Outbox`] rings the wake words of the
//! topic's [`crate::Inbox`]es itself, without iceoryx2's event service in between.
//!
//! # Why
//! Through the event service, a notify walks the notifier's listener connections and, for each,
//! activates the event id in the listener's management segment and then rings its wake word;
//! the woken loop then takes the activation back out of that segment (`try_wait`) before the
//! service reads its sample. Each is a handful of atomics, but on a different shared-memory
//! segment from the sample's, which is what a hop costs after an address-space switch. A
//! direct notify touches one page (the receiving thread's wake word) and the loop fires on the
//! wake word's bit alone. Measured with the prototype of this module (issue 6 notes, session 4):
//! the small-sample hops 0.3–0.9 µs faster.
//!
//! # How
//! Each topic of a run has a **registry**, one page `/dev/shm/<prefix>inboxes_<hash>` (the hash
//! of the topic's service name; the run's cleanup removes it with every file of the prefix).
//! All zeros is an empty registry, so whoever opens it first creates it with no initialisation
//! race. It holds a generation counter and [`CAPACITY`] slots; a slot names one inbox: its
//! process, the number of its thread's wake word (`<prefix>wake_<pid>_<n>`) and its bit there.
//! - An inbox, once its subscriber exists, claims a free slot ([`Registration`]): free → busy,
//!   fill, → live, generation + 1. Dropped, it frees the slot (generation + 1).
//! - An outbox ([`Fanout`]) keeps the wake words of the live slots mapped, with the bits of each
//!   word's inboxes merged. Before every notify it loads the generation; only when that changed
//!   does it read the slots again (and only then allocates). A notify is then one
//!   [`Wake::notify_mask`] per receiving thread, the most urgent process first (real-time
//!   priority, then the shortest time slice, then the lowest nice value, read when the slots
//!   are; registration order among equals): on a shared CPU the first woken runs first.
//! - Order: a sample is sent before the generation is loaded, and an inbox registers after its
//!   subscriber exists and before its loop's first pass (which checks every input). Either the
//!   outbox sees the registration and rings, or the inbox registered later and its first pass
//!   finds the sample (all sequentially consistent).
//!
//! Crashes: a killed inbox leaves its slot live. Outboxes that read the registry again (after any
//! claim or release, such as the restarted process's) skip the slots of processes that no longer
//! exist; until then they ring a wake word nobody waits on, which is harmless. An inbox that
//! finds no free slot takes over the live slots of processes that no longer exist.
#![allow(unsafe_code)]

use crate::sys::{AtomicsOnly, Mapping};
use crate::wake::Wake;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

/// Where registries live (as iceoryx2's shared memory).
const SHM_DIR: &str = "/dev/shm";
/// A registry's size: one page.
const PAGE: usize = 4096;
/// Inboxes one topic's registry can hold (a topic's QoS allows 8 subscribers).
pub const CAPACITY: usize = 127;

const FREE: u32 = 0;
const BUSY: u32 = 1;
const LIVE: u32 = 2;

/// One inbox's entry.
#[repr(C)]
struct Slot {
    /// [`FREE`], [`BUSY`] (being written) or [`LIVE`].
    state: AtomicU32,
    /// The inbox's process.
    pid: AtomicU32,
    /// The number `n` of its thread's wake word `<prefix>wake_<pid>_<n>`.
    wake_n: AtomicU32,
    _reserved: AtomicU32,
    /// The inbox's bit of that wake word's `ready` mask.
    mask: AtomicU64,
    _reserved2: AtomicU64,
}

/// The shared page of a topic's registry.
#[repr(C)]
struct Page {
    /// Bumped after every claim and release.
    generation: AtomicU32,
    _reserved: [AtomicU32; 7],
    slots: [Slot; CAPACITY],
}

// SAFETY: `Slot` and `Page` are `#[repr(C)]` and made of atomic integers only.
unsafe impl AtomicsOnly for Page {}

const _: () = assert!(size_of::<Page>() == PAGE);

/// A topic's registry, mapped.
struct Registry {
    map: Mapping,
}

impl Registry {
    /// Opens (creating it empty when it does not exist yet) the registry of the topic with
    /// iceoryx2 service name `service` in the domain with `prefix`.
    fn open(prefix: &str, service: &str) -> std::io::Result<Self> {
        use std::os::unix::fs::OpenOptionsExt;
        let path = std::path::Path::new(SHM_DIR).join(file_name(prefix, service));
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .open(path)?;
        // Every opener extends it to one page; the new bytes are zeros, an empty registry.
        if file.metadata()?.len() < PAGE as u64 {
            file.set_len(PAGE as u64)?;
        }
        Ok(Self {
            map: Mapping::new(&file, PAGE)?,
        })
    }

    fn page(&self) -> &Page {
        self.map.as_atomics()
    }
}

/// The file name of a topic's registry: the run's prefix, then a hash of the service name
/// (service names hold `/`).
fn file_name(prefix: &str, service: &str) -> String {
    // FNV-1a, 64 bits: stable across processes and builds.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in service.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{prefix}inboxes_{h:016x}")
}

/// Whether the process `pid` of a filled slot is gone (so its slots may be skipped or taken
/// over).
fn process_gone(pid: u32) -> bool {
    i32::try_from(pid).is_ok_and(|p| p > 0 && !crate::domain::pid_alive(p))
}

/// An inbox's entry in its topic's registry; dropping it frees the slot.
pub struct Registration {
    registry: Registry,
    slot: usize,
}

impl core::fmt::Debug for Registration {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Registration")
            .field("slot", &self.slot)
            .finish()
    }
}

/// Registering failed.
#[derive(Debug, thiserror::Error)]
pub enum RegisterError {
    /// The registry file could not be opened or mapped.
    #[error("topic registry: {0}")]
    Io(#[from] std::io::Error),
    /// Every slot is held by a live process.
    #[error("topic registry is full ({CAPACITY} inboxes)")]
    Full,
}

impl Registration {
    /// Registers an inbox of the topic `service` whose thread's wake word is `wake` and whose
    /// bit there is `mask`. Call it once the inbox's subscriber exists.
    pub fn register(
        prefix: &str,
        service: &str,
        wake: &Wake,
        mask: u64,
    ) -> Result<Self, RegisterError> {
        let registry = Registry::open(prefix, service)?;
        let page = registry.page();
        let me = std::process::id();
        let fill = |s: &Slot| {
            s.pid.store(me, Ordering::SeqCst);
            s.wake_n.store(wake.number(), Ordering::SeqCst);
            s.mask.store(mask, Ordering::SeqCst);
            s.state.store(LIVE, Ordering::SeqCst);
            page.generation.fetch_add(1, Ordering::SeqCst);
        };
        let claim = |from: u32, s: &Slot| {
            s.state
                .compare_exchange(from, BUSY, Ordering::SeqCst, Ordering::SeqCst)
                .is_ok()
        };
        if let Some(k) = page.slots.iter().position(|s| claim(FREE, s)) {
            fill(&page.slots[k]);
            return Ok(Self { registry, slot: k });
        }
        // Full: take over a slot whose process is gone (a crash left it live).
        let taken = page.slots.iter().position(|s| {
            let pid = s.pid.load(Ordering::SeqCst);
            s.state.load(Ordering::SeqCst) == LIVE
                && pid != me
                && process_gone(pid)
                && s.pid.load(Ordering::SeqCst) == pid
                && claim(LIVE, s)
        });
        match taken {
            Some(k) => {
                fill(&page.slots[k]);
                Ok(Self { registry, slot: k })
            }
            None => Err(RegisterError::Full),
        }
    }
}

impl Drop for Registration {
    fn drop(&mut self) {
        let page = self.registry.page();
        page.slots[self.slot].state.store(FREE, Ordering::SeqCst);
        page.generation.fetch_add(1, Ordering::SeqCst);
    }
}

/// One receiving thread of a topic, as an outbox sees it.
struct Target {
    pid: u32,
    wake_n: u32,
    /// The bits of this thread's inboxes of the topic.
    mask: u64,
    /// The bits of `mask` that joined since the thread was last rung ([`Fanout::ring_fresh`]).
    fresh: u64,
    wake: Wake,
}

/// An outbox's view of its topic's inboxes: the wake words to ring.
pub struct Fanout {
    registry: Registry,
    prefix: String,
    seen: u32,
    targets: Vec<Target>,
}

impl core::fmt::Debug for Fanout {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Fanout")
            .field("seen", &self.seen)
            .field("targets", &self.targets.len())
            .finish()
    }
}

impl Fanout {
    /// The fan-out of the topic `service` in the domain with `prefix`.
    pub fn open(prefix: &str, service: &str) -> std::io::Result<Self> {
        let registry = Registry::open(prefix, service)?;
        let seen = registry.page().generation.load(Ordering::SeqCst);
        let mut f = Self {
            registry,
            prefix: prefix.to_string(),
            seen,
            targets: Vec::new(),
        };
        f.refresh(seen);
        // Fresh means joined since this outbox looked: none yet.
        for t in &mut f.targets {
            t.fresh = 0;
        }
        Ok(f)
    }

    /// The receiving threads (wake words) rung per notify.
    #[cfg(test)]
    fn targets(&self) -> usize {
        self.targets.len()
    }

    /// Rings every registered inbox's wake word (call it after the sample was sent). Reads the
    /// registry again only when it changed since the last call.
    pub fn notify(&mut self) -> std::io::Result<()> {
        self.update();
        for t in &mut self.targets {
            t.fresh = 0;
            t.wake.notify_mask(t.mask)?;
        }
        Ok(())
    }

    /// Reads the registry again if it changed since the last read (the only time a fan-out
    /// allocates); the inboxes that joined since are then [`Fanout::ring_fresh`]'s to ring.
    pub fn update(&mut self) {
        let g = self.registry.page().generation.load(Ordering::SeqCst);
        if g != self.seen {
            self.refresh(g);
        }
    }

    /// Rings only the inboxes that joined since they were last rung, once they can find what
    /// they are rung for (a late subscriber's history: see
    /// [`crate::Outbox::update_connections`]).
    pub fn ring_fresh(&mut self) -> std::io::Result<()> {
        for t in &mut self.targets {
            if t.fresh != 0 {
                t.wake.notify_mask(std::mem::take(&mut t.fresh))?;
            }
        }
        Ok(())
    }

    /// Reads the live slots (generation `g` was loaded before) into the targets, keeping the
    /// wake words already mapped. A slot that changes while it is read bumps the generation, so
    /// the next notify reads again. The slots of processes that are gone (killed: they could
    /// not release them) and wake words that cannot be opened are skipped.
    fn refresh(&mut self, g: u32) {
        let page = self.registry.page();
        let mut live: Vec<(u32, u32, u64)> = Vec::new();
        for s in &page.slots {
            if s.state.load(Ordering::SeqCst) != LIVE {
                continue;
            }
            let key = (
                s.pid.load(Ordering::SeqCst),
                s.wake_n.load(Ordering::SeqCst),
            );
            let mask = s.mask.load(Ordering::SeqCst);
            if process_gone(key.0) {
                continue;
            }
            match live.iter_mut().find(|l| (l.0, l.1) == key) {
                Some(l) => l.2 |= mask,
                None => live.push((key.0, key.1, mask)),
            }
        }
        let mut old = std::mem::take(&mut self.targets);
        for (pid, wake_n, mask) in live {
            // A thread already rung keeps its mapping; its new bits are fresh.
            let (wake, fresh) = match old.iter().position(|t| (t.pid, t.wake_n) == (pid, wake_n)) {
                Some(k) => {
                    let t = old.swap_remove(k);
                    (t.wake, t.fresh | (mask & !t.mask))
                }
                None => match Wake::open(&Wake::name_of(&self.prefix, pid, wake_n)) {
                    Ok(w) => (w, mask),
                    Err(_) => continue,
                },
            };
            self.targets.push(Target {
                pid,
                wake_n,
                mask,
                fresh,
                wake,
            });
        }
        // The most urgent receiver first (stable: registration order among equals).
        self.targets.sort_by_cached_key(|t| urgency(t.pid));
        self.seen = g;
    }
}

/// How urgent process `pid` is to the scheduler, as a sort key (smaller = rung first): a
/// real-time priority before the normal policy (the highest first), then the shortest time
/// slice, then the lowest nice value. An outbox rings its receivers in this order, so that on a
/// shared CPU the data path's consumer (a short `slice_us` or an `rt_priority` in the graph) is
/// woken before a recorder or a viewer, and a supervisor at `nice = 10` after every consumer at
/// 0, whatever order they registered in. A process that cannot be read comes last.
fn urgency(pid: u32) -> (i32, u32, i32) {
    match crate::sys::sched_params_of(pid) {
        Ok(p) => match p.rt_priority {
            Some(rt) => (-rt, 0, 0),
            None => (0, p.slice_us.unwrap_or(0), p.nice),
        },
        Err(_) => LEAST_URGENT,
    }
}

/// The key of a process that cannot be read (gone): after every other.
const LEAST_URGENT: (i32, u32, i32) = (0, u32::MAX, i32::MAX);

#[cfg(test)]
mod tests {
    use super::*;

    fn prefix(tag: &str) -> String {
        format!("lodestar_directtest_{}_{tag}_", std::process::id())
    }

    fn cleanup(prefix: &str) {
        for e in std::fs::read_dir(SHM_DIR).unwrap().flatten() {
            if e.file_name().to_string_lossy().starts_with(prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }

    /// Inboxes registered before and after the outbox opened are rung with their own bits,
    /// merged per wake word; a dropped inbox is rung no more, and its slot is reused.
    #[test]
    fn an_outbox_rings_the_inboxes_registered_and_forgets_the_dropped() {
        let p = prefix("fanout");
        let svc = "lodestar/test/topic";
        let w1 = Wake::create(&p).unwrap();
        let w2 = Wake::create(&p).unwrap();
        let early = Registration::register(&p, svc, &w1, 0b001).unwrap();
        let mut out = Fanout::open(&p, svc).unwrap();
        assert_eq!(out.targets(), 1);
        out.notify().unwrap();
        assert_eq!(w1.take(), 0b001);
        // Late inboxes: a second one on the same thread, one on another thread.
        let same = Registration::register(&p, svc, &w1, 0b100).unwrap();
        let other = Registration::register(&p, svc, &w2, 0b010).unwrap();
        out.notify().unwrap();
        assert_eq!(out.targets(), 2, "one ring per wake word");
        assert_eq!((w1.take(), w2.take()), (0b101, 0b010));
        // Another topic's registry is another file.
        let elsewhere = Registration::register(&p, "lodestar/test/other", &w2, 0b1000).unwrap();
        out.notify().unwrap();
        assert_eq!(w2.take(), 0b010);
        drop(other);
        out.notify().unwrap();
        assert_eq!(out.targets(), 1);
        assert_eq!((w1.take(), w2.take()), (0b101, 0));
        let slot = same.slot;
        drop(same);
        let again = Registration::register(&p, svc, &w2, 0b010).unwrap();
        assert_eq!(again.slot, slot, "the freed slot is reused");
        out.notify().unwrap();
        assert_eq!((w1.take(), w2.take()), (0b001, 0b010));
        // Only the inboxes that joined since they were last rung are rung fresh, with their
        // own bits.
        out.update();
        out.ring_fresh().unwrap();
        assert_eq!((w1.take(), w2.take()), (0, 0), "nothing joined");
        let late = Registration::register(&p, svc, &w1, 0b1000).unwrap();
        out.update();
        out.ring_fresh().unwrap();
        assert_eq!((w1.take(), w2.take()), (0b1000, 0));
        out.ring_fresh().unwrap();
        assert_eq!(w1.take(), 0, "rung once");
        drop((early, again, elsewhere, late, out, w1, w2));
        cleanup(&p);
    }

    /// The ring order's key: a real-time process first (when this machine allows one), then
    /// the shorter slice (on kernels with custom slices), then the lower nice value; a process
    /// that is gone last.
    #[test]
    fn receivers_are_ordered_by_priority_then_slice_then_nice() {
        use crate::sys::{SIGKILL, send_signal, set_fifo, set_nice, set_slice};
        let spawn = || {
            std::process::Command::new("sleep")
                .arg("30")
                .spawn()
                .unwrap()
        };
        let (mut plain, mut short, mut niced, mut rt) = (spawn(), spawn(), spawn(), spawn());
        let slices = set_slice(short.id(), 250).is_ok();
        set_nice(niced.id(), 10).unwrap();
        let key = |c: &std::process::Child| urgency(c.id());
        if slices {
            assert!(
                key(&short) < key(&plain),
                "{:?} {:?}",
                key(&short),
                key(&plain)
            );
        } else {
            assert_eq!(key(&short), key(&plain), "no custom slices: equal");
        }
        assert!(
            key(&plain) < key(&niced),
            "{:?} {:?}",
            key(&plain),
            key(&niced)
        );
        if set_fifo(rt.id(), 5).is_ok() {
            assert!(key(&rt) < key(&short), "{:?} {:?}", key(&rt), key(&short));
        }
        for c in [&mut plain, &mut short, &mut niced, &mut rt] {
            send_signal(c.id(), SIGKILL);
            let _ = c.wait();
        }
        assert_eq!(key(&niced), LEAST_URGENT, "a reaped process comes last");
    }

    /// A slot left live by a process that is gone is not rung (even while its wake word is
    /// still there), and is taken over when the registry is full.
    #[test]
    fn a_dead_inboxs_slot_is_skipped_and_taken_over_when_full() {
        let p = prefix("dead");
        let svc = "lodestar/test/dead";
        let w = Wake::create(&p).unwrap();
        // A child that exits at once: a pid that is certainly gone.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let reg = Registry::open(&p, svc).unwrap();
        let page = reg.page();
        for s in &page.slots {
            s.pid.store(dead, Ordering::SeqCst);
            s.wake_n.store(999_999, Ordering::SeqCst);
            s.mask.store(1, Ordering::SeqCst);
            s.state.store(LIVE, Ordering::SeqCst);
        }
        page.generation.fetch_add(1, Ordering::SeqCst);
        // The dead process's wake word is still there (no cleanup ran yet).
        let left = std::path::Path::new(SHM_DIR).join(Wake::name_of(&p, dead, 999_999));
        std::fs::write(&left, vec![0u8; PAGE]).unwrap();
        assert!(Wake::open(&Wake::name_of(&p, dead, 999_999)).is_ok());
        let mut out = Fanout::open(&p, svc).unwrap();
        assert_eq!(out.targets(), 0);
        let mine = Registration::register(&p, svc, &w, 0b10).unwrap();
        out.notify().unwrap();
        assert_eq!(out.targets(), 1);
        assert_eq!(w.take(), 0b10);
        // Full of live processes (this one): an error, not a panic or an overwrite.
        for s in &page.slots {
            if s.pid.load(Ordering::SeqCst) == dead {
                s.pid.store(std::process::id(), Ordering::SeqCst);
            }
        }
        assert!(matches!(
            Registration::register(&p, svc, &w, 0b100),
            Err(RegisterError::Full)
        ));
        drop((mine, out, reg, w));
        cleanup(&p);
    }
}
