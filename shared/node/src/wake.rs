//! How lodestar's processes wake up: one **wake word** per waiting thread, a futex in shared
//! memory that every notifier of every input of that thread bumps, and [`Ipc`], the iceoryx2
//! service type whose events ring it.
//!
//! # Why
//! iceoryx2 0.10's `ipc::Service` event is a Unix datagram socket per listener: a notify is a
//! `sendto` per listener, a wake-up is an `epoll_wait` in the WaitSet and then a drain of every
//! woken socket (`recvfrom` until `EAGAIN`). Measured on this kind of machine (issue 6), that is
//! slower per hop than a plain Unix socket carrying the serialised sample. A futex costs one
//! `FUTEX_WAKE` on the notifier's side (and none when the consumer is not asleep) and one
//! `FUTEX_WAIT` on the consumer's.
//!
//! # How
//! [`Ipc`] is `iceoryx2::service::ipc::Service` with one concept swapped: its event is
//! iceoryx2-cal's own event implementation (the counting bit set of event ids and the
//! notification state in the listener's shared memory, unchanged) with a trigger of ours:
//! - A listener, when created, joins the **wake word of its thread in its domain**
//!   ([`thread_wake`]: a page `/dev/shm/<prefix>wake_<pid>_<n>`, created on first use, removed
//!   when the thread's last listener and wait set of that domain are dropped). Its shared
//!   management block records the word's file name.
//! - Each listener of a thread has a **slot**, one of 64 bits of the wake word's `ready` mask
//!   (the listeners after the 63rd share the last bit), also recorded in its management block.
//! - A notifier, when it connects to a listener, maps that file; a notify is then
//!   `ready |= slot bit`, `pending += 1` and, only if the thread sleeps, `FUTEX_WAKE`.
//! - An [`crate::Inbox`] is no listener: it takes a [`WakeSlot`] of its thread's word and
//!   registers it with its topic, whose outboxes ring it the same way without iceoryx2's event
//!   service in between ([`crate::direct`]). Bells and raw iceoryx2 listeners use the event.
//! - The thread waits on the one word for all its inputs ([`crate::waitloop::WaitSet`]) with a
//!   timeout (the nearest deadline or interval), then takes `pending` and the `ready` mask and
//!   checks, without blocking, only the listeners whose bits are set: a wake-up costs the
//!   inputs that were notified, not every input of the thread.
//!
//! So a process's listeners must be waited on by the thread that created them (every lodestar
//! process creates its ports and runs its loop in one thread; helper threads only notify).
//! `Listener::timed_wait` / `blocking_wait` on a single listener return when *any* input of the
//! thread is notified (or on the timeout); the event ids they report are the listener's own.
//!
//! Crashes: a wake word is a file with the run's prefix, so the run's cleanup
//! ([`crate::Domain::remove_all`]) removes what a killed process left.
#![allow(unsafe_code)]

use crate::sys::{AtomicsOnly, Mapping, futex_wait, futex_wake};
use core::fmt::Debug;
use core::mem::MaybeUninit;
use core::time::Duration;
use iceoryx2::prelude::SemanticString;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_cal::dynamic_storage::posix_shared_memory;
use iceoryx2_cal::event::common::EventImpl;
use iceoryx2_cal::event::event_state::EventState;
use iceoryx2_cal::event::trigger::{Configuration, HandlerInterface, State, WaiterInterface};
use iceoryx2_cal::event::{
    FileName, ListenerCreateError, ListenerWaitError, NotifierNotifyError, NotifierOpenError, Path,
};
use iceoryx2_cal::named_concept::{NamedConceptPathHintRemoveError, NamedConceptRemoveError};
use std::cell::RefCell;
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, Weak};

/// Where wake words live (as iceoryx2's shared memory).
const SHM_DIR: &str = "/dev/shm";
/// The size of a wake word's file (one page).
const WAKE_FILE_LEN: usize = 4096;
/// The longest wake word file name recorded in a listener's management block.
const NAME_CAP: usize = 120;

/// The shared part of a wake word.
#[repr(C)]
struct WakeShared {
    /// Wake-ups not yet taken (the futex word).
    pending: AtomicU32,
    /// Threads in (or about to enter) `FUTEX_WAIT` on `pending`.
    sleepers: AtomicU32,
    /// The slots of the listeners notified since the last [`Wake::take`].
    ready: AtomicU64,
}

// SAFETY: `WakeShared` is `#[repr(C)]` and made of two `AtomicU32` and an `AtomicU64`.
unsafe impl AtomicsOnly for WakeShared {}

/// Listener slots of a wake word: bits of its `ready` mask.
pub const SLOTS: u32 = 64;
/// The slot every listener beyond the first 63 of a thread shares.
const SHARED_SLOT: u32 = SLOTS - 1;

/// Which slots the creator's listeners hold (process-local, the creator's side only).
#[derive(Debug, Default)]
struct SlotTable {
    /// Bit `k`: slot `k` is held (the shared slot is never marked).
    used: u64,
    /// (listener id, slot) of the live listeners.
    by_listener: Vec<(u128, u32)>,
}

/// One thread's wake word in one domain (the creator), or a notifier's view of it.
pub struct Wake {
    map: Mapping,
    name: String,
    /// The number `n` of `<prefix>wake_<pid>_<n>` (the creator's side; 0 for a view).
    number: u32,
    owner: bool,
    slots: Mutex<SlotTable>,
}

impl Debug for Wake {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Wake")
            .field("name", &self.name)
            .field("owner", &self.owner)
            .finish()
    }
}

impl Wake {
    /// Creates a fresh wake word `<prefix>wake_<pid>_<n>` in `/dev/shm`.
    pub fn create(prefix: &str) -> std::io::Result<Self> {
        use std::os::unix::fs::OpenOptionsExt;
        static NEXT: AtomicU32 = AtomicU32::new(0);
        loop {
            let n = NEXT.fetch_add(1, Ordering::Relaxed);
            let name = Self::name_of(prefix, std::process::id(), n);
            if name.len() > NAME_CAP {
                return Err(std::io::Error::other(format!(
                    "wake word name {name:?} is longer than {NAME_CAP} bytes"
                )));
            }
            let path = std::path::Path::new(SHM_DIR).join(&name);
            let file = match std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(&path)
            {
                Ok(f) => f,
                // A crashed process with the same pid left it: take the next number.
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(e),
            };
            let mapped = file
                .set_len(WAKE_FILE_LEN as u64)
                .and_then(|()| Mapping::new(&file, WAKE_FILE_LEN));
            return match mapped {
                Ok(map) => Ok(Self {
                    map,
                    name,
                    number: n,
                    owner: true,
                    slots: Mutex::default(),
                }),
                Err(e) => {
                    let _ = std::fs::remove_file(&path);
                    Err(e)
                }
            };
        }
    }

    /// Maps the existing wake word `name` (a notifier's side; the file stays when dropped).
    pub fn open(name: &str) -> std::io::Result<Self> {
        let path = std::path::Path::new(SHM_DIR).join(name);
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)?;
        if file.metadata()?.len() < WAKE_FILE_LEN as u64 {
            return Err(std::io::Error::other(format!(
                "wake word {name} is not initialised"
            )));
        }
        Ok(Self {
            map: Mapping::new(&file, WAKE_FILE_LEN)?,
            name: name.to_string(),
            number: 0,
            owner: false,
            slots: Mutex::default(),
        })
    }

    /// The file name in `/dev/shm`.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The file name of wake word `n` of process `pid` in the domain with `prefix`.
    pub fn name_of(prefix: &str, pid: u32, n: u32) -> String {
        format!("{prefix}wake_{pid}_{n}")
    }

    /// The number `n` of this wake word's name `<prefix>wake_<pid>_<n>` (the creator's side).
    pub fn number(&self) -> u32 {
        self.number
    }

    fn shared(&self) -> &WakeShared {
        self.map.as_atomics()
    }

    /// Gives listener `id` of this thread a slot: the lowest free one, or the shared last one
    /// when the other 63 are held.
    pub fn join(&self, id: u128) -> u32 {
        let mut t = self.slots.lock().unwrap_or_else(|p| p.into_inner());
        let free = !t.used & ((1u64 << SHARED_SLOT) - 1);
        let slot = if free == 0 {
            SHARED_SLOT
        } else {
            free.trailing_zeros()
        };
        if slot != SHARED_SLOT {
            t.used |= 1 << slot;
        }
        t.by_listener.push((id, slot));
        slot
    }

    /// Frees listener `id`'s slot (a dropped listener).
    pub fn leave(&self, id: u128) {
        let mut t = self.slots.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(k) = t.by_listener.iter().position(|&(l, _)| l == id) {
            let (_, slot) = t.by_listener.swap_remove(k);
            if slot != SHARED_SLOT {
                t.used &= !(1 << slot);
            }
        }
    }

    /// The `ready` bit of listener `id` of this thread (by its iceoryx2 id), if it joined this
    /// wake word.
    pub fn mask_of(&self, id: u128) -> Option<u64> {
        let t = self.slots.lock().unwrap_or_else(|p| p.into_inner());
        t.by_listener
            .iter()
            .find(|&&(l, _)| l == id)
            .map(|&(_, slot)| 1u64 << slot)
    }

    /// Wakes the thread for no listener in particular (`pending += 1`, `FUTEX_WAKE` only if it
    /// sleeps): a ring that [`Wake::take`] reports with an empty mask.
    pub fn notify(&self) -> std::io::Result<()> {
        self.notify_mask(0)
    }

    /// Wakes the thread for the listeners of `mask`: `ready |= mask`, `pending += 1`, and
    /// `FUTEX_WAKE` only if it sleeps.
    pub fn notify_mask(&self, mask: u64) -> std::io::Result<()> {
        let s = self.shared();
        // Before `pending`: a loop that takes the wake-up after this increment sees the bit.
        s.ready.fetch_or(mask, Ordering::SeqCst);
        s.pending.fetch_add(1, Ordering::SeqCst);
        // Dekker with `wait`: either this load sees the sleeper, or the sleeper's FUTEX_WAIT
        // sees `pending` changed and does not sleep.
        if s.sleepers.load(Ordering::SeqCst) > 0 {
            futex_wake(&s.pending, i32::MAX)?;
        }
        Ok(())
    }

    /// Takes the pending wake-ups and the slots notified since the last take; returns that
    /// mask (0: no listener was notified, maybe a plain [`Wake::notify`] or a signal). A notify
    /// that comes later makes the next [`Wake::wait`] return at once.
    pub fn take(&self) -> u64 {
        let s = self.shared();
        s.pending.swap(0, Ordering::SeqCst);
        s.ready.swap(0, Ordering::SeqCst)
    }

    /// Takes the pending wake-ups but leaves the `ready` mask to the thread's loop (a single
    /// listener's blocking wait); returns whether there was any.
    fn take_pending(&self) -> bool {
        self.shared().pending.swap(0, Ordering::SeqCst) > 0
    }

    /// Blocks until a wake-up is pending, `timeout` passed (`None`: no timeout) or a signal
    /// arrived; does not take the wake-up. Spurious returns are possible: re-check.
    pub fn wait(&self, timeout: Option<Duration>) -> std::io::Result<()> {
        let s = self.shared();
        s.sleepers.fetch_add(1, Ordering::SeqCst);
        let r = if s.pending.load(Ordering::SeqCst) == 0 {
            match futex_wait(&s.pending, 0, timeout) {
                // A signal: the caller's loop checks what it means.
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(()),
                r => r,
            }
        } else {
            Ok(())
        };
        s.sleepers.fetch_sub(1, Ordering::SeqCst);
        r
    }

    /// The futex word (for the termination handler's wake-up).
    pub(crate) fn word(&self) -> &AtomicU32 {
        &self.shared().pending
    }
}

impl Drop for Wake {
    fn drop(&mut self) {
        if self.owner {
            let _ = std::fs::remove_file(std::path::Path::new(SHM_DIR).join(&self.name));
        }
    }
}

thread_local! {
    /// This thread's wake words, by domain prefix (weak: listeners and wait sets own them).
    static THREAD_WAKES: RefCell<Vec<(String, Weak<Wake>)>> = const { RefCell::new(Vec::new()) };
}

/// The wake word of the calling thread in the domain with `prefix`: the one its live listeners
/// and wait sets share, or a new one.
pub fn thread_wake(prefix: &str) -> std::io::Result<Arc<Wake>> {
    THREAD_WAKES.with(|cell| {
        let mut wakes = cell.borrow_mut();
        wakes.retain(|(_, w)| w.strong_count() > 0);
        if let Some(w) = wakes
            .iter()
            .find(|(p, _)| p == prefix)
            .and_then(|(_, w)| w.upgrade())
        {
            return Ok(w);
        }
        let w = Arc::new(Wake::create(prefix)?);
        wakes.push((prefix.to_string(), Arc::downgrade(&w)));
        Ok(w)
    })
}

/// The trigger's part of a listener's shared management block: the file name of the wake word
/// the listener joined and its slot there.
#[derive(Debug)]
#[repr(C)]
pub struct WakeMgmt {
    len: u32,
    slot: u32,
    name: [u8; NAME_CAP],
}

// SAFETY: `#[repr(C)]` plain bytes and an integer: no pointers or process-local handles.
unsafe impl ZeroCopySend for WakeMgmt {}

impl WakeMgmt {
    fn name(&self) -> Option<&str> {
        let len = (self.len as usize).min(NAME_CAP);
        std::str::from_utf8(&self.name[..len]).ok()
    }
}

/// The notifier's connection to one listener: that listener's wake word, mapped, and its slot
/// bit.
#[derive(Debug)]
pub struct WakeHandle {
    wake: Wake,
    mask: u64,
}

/// The listener's side: the wake word it joined, under its iceoryx2 id.
#[derive(Debug)]
pub struct WakeWaiter {
    wake: Arc<Wake>,
    id: u128,
}

impl Drop for WakeWaiter {
    fn drop(&mut self) {
        self.wake.leave(self.id);
    }
}

/// A thread's slot for an input that is not an iceoryx2 listener: a direct inbox
/// ([`crate::direct`]), whose outboxes ring the wake word with [`WakeSlot::mask`] themselves.
/// Dropping it frees the slot.
#[derive(Debug)]
pub struct WakeSlot {
    waiter: WakeWaiter,
    mask: u64,
}

impl WakeSlot {
    /// Joins the calling thread's wake word in the domain with `prefix`.
    pub fn join(prefix: &str) -> std::io::Result<Self> {
        // Ids of their own, with the top bit set: an iceoryx2 listener id's top 32 bits are its
        // process's count of ids made, which never reaches 2^31.
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let id = (1u128 << 127) | u128::from(NEXT.fetch_add(1, Ordering::Relaxed));
        let wake = thread_wake(prefix)?;
        let mask = 1u64 << wake.join(id);
        Ok(Self {
            waiter: WakeWaiter { wake, id },
            mask,
        })
    }

    /// The id the thread's wait set knows this slot by.
    pub fn id(&self) -> u128 {
        self.waiter.id
    }

    /// The slot's bit of the wake word's `ready` mask.
    pub fn mask(&self) -> u64 {
        self.mask
    }

    /// The wake word.
    pub fn wake(&self) -> &Wake {
        &self.waiter.wake
    }
}

impl Abandonable for WakeHandle {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl Abandonable for WakeWaiter {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

type Storage<E> = posix_shared_memory::Storage<State<E, WakeMgmt>>;

impl<E: EventState> HandlerInterface<E, WakeMgmt, Storage<E>> for WakeHandle {
    fn open(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &WakeMgmt,
    ) -> Result<Self, NotifierOpenError> {
        let name = mgmt.name().ok_or(NotifierOpenError::InternalFailure)?;
        let mask = 1u64 << mgmt.slot.min(SHARED_SLOT);
        match Wake::open(name) {
            Ok(wake) => Ok(Self { wake, mask }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                Err(NotifierOpenError::DoesNotExist)
            }
            Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => {
                Err(NotifierOpenError::InsufficientPermissions)
            }
            Err(_) => Err(NotifierOpenError::InternalFailure),
        }
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        self.wake
            .notify_mask(self.mask)
            .map_err(|_| NotifierNotifyError::InternalFailure)
    }
}

fn wait_result(r: std::io::Result<()>) -> Result<(), ListenerWaitError> {
    r.map_err(|_| ListenerWaitError::InternalFailure)
}

impl<E: EventState> WaiterInterface<E, WakeMgmt, Storage<E>> for WakeWaiter {
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    unsafe fn remove(
        _name: &FileName,
        _config: &Configuration,
    ) -> Result<bool, NamedConceptRemoveError> {
        // Nothing of the trigger is named after the listener; the wake word belongs to its
        // thread (and to the run's cleanup when the process died).
        Ok(true)
    }

    fn remove_path_hint(_value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        name: &FileName,
        config: &Configuration,
        mgmt: &mut MaybeUninit<WakeMgmt>,
    ) -> Result<Self, ListenerCreateError> {
        let prefix = std::str::from_utf8(config.prefix.as_bytes())
            .map_err(|_| ListenerCreateError::InternalFailure)?;
        let wake = thread_wake(prefix).map_err(|e| match e.kind() {
            std::io::ErrorKind::PermissionDenied => ListenerCreateError::InsufficientPermissions,
            _ => ListenerCreateError::InternalFailure,
        })?;
        // iceoryx2 names a listener's event after its id (`UniqueListenerId::value`, decimal):
        // the wait set finds the slot by that id. A name that is no number is registered under
        // id 0, which no wait set looks up: such a listener is checked on every wake-up.
        let id = listener_id_of(name).unwrap_or(0);
        let slot = wake.join(id);
        let mut block = WakeMgmt {
            len: wake.name().len() as u32,
            slot,
            name: [0; NAME_CAP],
        };
        block.name[..wake.name().len()].copy_from_slice(wake.name().as_bytes());
        mgmt.write(block);
        Ok(Self { wake, id })
    }

    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        // The wake word is the thread's, not this listener's: leave it to the thread's loop.
        Ok(())
    }

    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        wait_result(self.wake.wait(Some(timeout)))?;
        self.wake.take_pending();
        Ok(())
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        wait_result(self.wake.wait(None))?;
        self.wake.take_pending();
        Ok(())
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        Ok(())
    }
}

/// The iceoryx2 listener id an event concept's file name stands for (its decimal value).
fn listener_id_of(name: &FileName) -> Option<u128> {
    std::str::from_utf8(name.as_bytes()).ok()?.parse().ok()
}

/// The event concept of [`Ipc`]: iceoryx2-cal's event with the wake word trigger.
pub type WakeEvent = EventImpl<
    RelocatableCountingBitSet,
    WakeMgmt,
    Storage<RelocatableCountingBitSet>,
    WakeHandle,
    WakeWaiter,
>;

/// The crates [`ipc_service_with_event!`](crate::ipc_service_with_event) expands to (so that a
/// user of the macro needs no dependency of its own on them).
#[doc(hidden)]
pub mod __deps {
    pub use iceoryx2;
    pub use iceoryx2_bb_elementary_traits;
    pub use iceoryx2_cal;
}

/// Defines an iceoryx2 service type that is `iceoryx2::service::ipc::Service` in every concept but
/// the event: `ipc_service_with_event!(/// docs\n Name, EventType);`. lodestar's [`Ipc`] is one;
/// `lodestar-bench` defines its futex variants with it.
#[macro_export]
macro_rules! ipc_service_with_event {
    ($(#[$doc:meta])* $name:ident, $event:ty) => {
        $(#[$doc])*
        #[derive(Debug, Clone)]
        pub struct $name {}

        impl $crate::wake::__deps::iceoryx2::service::Service for $name {
            type StaticStorage =
                $crate::wake::__deps::iceoryx2_cal::static_storage::recommended::Ipc;
            type ConfigSerializer =
                $crate::wake::__deps::iceoryx2_cal::serialize::recommended::Recommended;
            type PersistentDynamicStorage<
                T: ::core::fmt::Debug
                    + Send
                    + Sync
                    + $crate::wake::__deps::iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend
                    + 'static,
            > = $crate::wake::__deps::iceoryx2_cal::dynamic_storage::recommended::PersistentIpc<T>;
            type Bag = $crate::wake::__deps::iceoryx2_cal::bag::recommended::Recommended;
            type DynamicStorage<
                T: ::core::fmt::Debug
                    + Send
                    + Sync
                    + $crate::wake::__deps::iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend
                    + 'static,
            > = $crate::wake::__deps::iceoryx2_cal::dynamic_storage::recommended::Ipc<T>;
            type ServiceNameHasher =
                $crate::wake::__deps::iceoryx2_cal::hash::recommended::Recommended;
            type SharedMemory = $crate::wake::__deps::iceoryx2_cal::shared_memory::recommended::Ipc<
                $crate::wake::__deps::iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator,
            >;
            type ResizableSharedMemory =
                $crate::wake::__deps::iceoryx2_cal::resizable_shared_memory::recommended::Ipc<
                    $crate::wake::__deps::iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator,
                >;
            type Connection =
                $crate::wake::__deps::iceoryx2_cal::zero_copy_connection::recommended::Ipc;
            type Event = $event;
            type Monitoring = $crate::wake::__deps::iceoryx2_cal::monitoring::recommended::Ipc;
            type Reactor = $crate::wake::__deps::iceoryx2_cal::reactor::recommended::Ipc;
            type ArcThreadSafetyPolicy<
                T: Send
                    + ::core::fmt::Debug
                    + $crate::wake::__deps::iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable,
            > = $crate::wake::__deps::iceoryx2_cal::arc_sync_policy::single_threaded::SingleThreaded<T>;
            type BlackboardMgmt<
                KeyType: Send
                    + Sync
                    + ::core::fmt::Debug
                    + $crate::wake::__deps::iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend
                    + 'static,
            > = $crate::wake::__deps::iceoryx2_cal::dynamic_storage::recommended::Ipc<KeyType>;
            type BlackboardPayload =
                $crate::wake::__deps::iceoryx2_cal::shared_memory::recommended::Ipc<
                    $crate::wake::__deps::iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator,
                >;
            type UniqueId = $crate::wake::__deps::iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
        }

        impl $crate::wake::__deps::iceoryx2::service::internal::ServiceInternal<$name> for $name {}
    };
}

crate::ipc_service_with_event!(
    /// lodestar's iceoryx2 service type: `iceoryx2::service::ipc::Service` in every concept but
    /// the event, which is [`WakeEvent`] (see the module docs). Every lodestar process of a run
    /// must use it (the launcher, the services, the tests' probes): a service is opened with one
    /// type.
    Ipc,
    WakeEvent
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_notify_from_another_mapping_wakes_the_waiter_and_the_file_goes_with_its_owner() {
        let prefix = format!("lodestar_waketest_{}_", std::process::id());
        let owner = Wake::create(&prefix).unwrap();
        let path = std::path::Path::new(SHM_DIR).join(owner.name());
        assert!(path.exists());
        let remote = Wake::open(owner.name()).unwrap();
        assert!(!owner.take_pending());
        let t = std::thread::spawn(move || {
            remote.notify().unwrap();
            remote
        });
        // Blocks until the notify (no timeout): a lost wake-up would hang the test.
        while !owner.take_pending() {
            owner.wait(None).unwrap();
        }
        let remote = t.join().unwrap();
        // A timed wait with nothing pending returns (timeout), without a wake-up to take.
        owner.wait(Some(Duration::from_millis(5))).unwrap();
        assert!(!owner.take_pending());
        drop(remote);
        assert!(path.exists(), "a notifier's view does not remove the file");
        drop(owner);
        assert!(!path.exists());
    }

    /// A notify marks its listener's slot: the taker sees which listeners were notified since
    /// the last take, all of them when several were, and nothing twice.
    #[test]
    fn a_take_reports_the_slots_notified_since_the_last_one() {
        let prefix = format!("lodestar_waketest_{}_slots_", std::process::id());
        let owner = Wake::create(&prefix).unwrap();
        let (a, b, c) = (owner.join(11), owner.join(12), owner.join(13));
        assert_eq!((a, b, c), (0, 1, 2), "lowest free slots first");
        assert_eq!(owner.mask_of(12), Some(0b010));
        assert_eq!(owner.mask_of(99), None, "not a listener of this wake word");
        let remote = Wake::open(owner.name()).unwrap();
        remote.notify_mask(0b100).unwrap();
        remote.notify_mask(0b001).unwrap();
        owner.wait(None).unwrap(); // pending: returns at once
        assert_eq!(owner.take(), 0b101);
        assert_eq!(owner.take(), 0, "taken");
        remote.notify().unwrap();
        assert_eq!(owner.take(), 0, "a plain ring names no listener");
        // A single listener's wait leaves the mask to the thread's loop.
        remote.notify_mask(0b010).unwrap();
        owner.wait(None).unwrap();
        assert!(owner.take_pending());
        assert_eq!(owner.take(), 0b010);
        // Freed slots are reused; beyond 63 listeners share the last slot.
        owner.leave(12);
        assert_eq!(owner.join(14), 1);
        let more: Vec<u32> = (100..170).map(|id| owner.join(id)).collect();
        assert_eq!(more[..60], (3..63).collect::<Vec<_>>()[..]);
        assert!(more[60..].iter().all(|&s| s == SHARED_SLOT));
        owner.leave(100);
        owner.leave(165);
        assert_eq!(
            owner.join(200),
            3,
            "the shared slot is never handed out as free"
        );
        assert_eq!(owner.mask_of(166), Some(1 << SHARED_SLOT));
    }

    #[test]
    fn a_thread_shares_one_wake_per_domain_while_it_is_held() {
        let a = format!("lodestar_waketest_{}_a_", std::process::id());
        let b = format!("lodestar_waketest_{}_b_", std::process::id());
        let w1 = thread_wake(&a).unwrap();
        let w2 = thread_wake(&a).unwrap();
        let w3 = thread_wake(&b).unwrap();
        assert_eq!(w1.name(), w2.name());
        assert_ne!(w1.name(), w3.name());
        let other = std::thread::spawn(move || thread_wake(&a).unwrap().name().to_string())
            .join()
            .unwrap();
        assert_ne!(other, w1.name(), "another thread has its own");
        let name = w1.name().to_string();
        drop((w1, w2, w3));
        assert!(!std::path::Path::new(SHM_DIR).join(name).exists());
    }
}
