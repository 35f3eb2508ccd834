//! [`FutexEvent`]: an iceoryx2-cal event of our own whose listener waits in `FUTEX_WAIT` **with
//! a timeout**, so that `Listener::timed_wait` blocks until a notification or the deadline —
//! the watchdog that the semaphore event cannot give (its `timed_wait` polls).
//!
//! Built like iceoryx2-cal's `trigger::semaphore`: the event's shared state (counting bit set,
//! notification state) is iceoryx2's own `EventImpl`; only the trigger differs. The trigger's
//! shared part ([`FutexMgmt`]) is two 32-bit words in the event's shared memory: a count of
//! pending wake-ups (the futex word) and the number of sleeping waiters, so that a notifier
//! only makes the `FUTEX_WAKE` syscall when someone sleeps (as glibc's `sem_post` does).

use crate::sys::{futex_wait_for, futex_wake};
use core::fmt::Debug;
use core::mem::MaybeUninit;
use core::ptr::NonNull;
use core::sync::atomic::{AtomicU32, Ordering};
use core::time::Duration;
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
use std::time::Instant;

/// The trigger's part of the event's shared memory.
#[derive(Debug)]
#[repr(C)]
pub struct FutexMgmt {
    /// Pending wake-ups (the futex word).
    pending: AtomicU32,
    /// Waiters asleep (or about to sleep) in `FUTEX_WAIT`.
    sleepers: AtomicU32,
}

// SAFETY: `FutexMgmt` is `#[repr(C)]` and holds only two 32-bit atomics: no pointers, no
// process-local handles, valid for any bit pattern, so it may live in shared memory.
#[allow(unsafe_code)]
unsafe impl ZeroCopySend for FutexMgmt {}

/// The notifier side: a pointer to the [`FutexMgmt`] inside the event's shared memory.
#[derive(Debug)]
pub struct FutexHandle {
    mgmt: NonNull<FutexMgmt>,
}

/// The listener side: a pointer to the [`FutexMgmt`] inside the event's shared memory.
#[derive(Debug)]
pub struct FutexWaiter {
    mgmt: NonNull<FutexMgmt>,
}

// SAFETY (both types): the pointee is a pair of atomics in shared memory that the owning
// `EventImpl` handle keeps mapped for as long as this value exists; all access is atomic.
#[allow(unsafe_code)]
unsafe impl Send for FutexHandle {}
#[allow(unsafe_code)]
unsafe impl Sync for FutexHandle {}
#[allow(unsafe_code)]
unsafe impl Send for FutexWaiter {}
#[allow(unsafe_code)]
unsafe impl Sync for FutexWaiter {}

impl Abandonable for FutexHandle {
    #[allow(unsafe_code)]
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl Abandonable for FutexWaiter {
    #[allow(unsafe_code)]
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

#[allow(unsafe_code)]
fn mgmt_ref(p: &NonNull<FutexMgmt>) -> &FutexMgmt {
    // SAFETY: see the `Send`/`Sync` comment: the pointee stays mapped and initialised while
    // the handle or waiter that holds `p` lives, and is only accessed through atomics.
    unsafe { p.as_ref() }
}

type Storage<E> = posix_shared_memory::Storage<State<E, FutexMgmt>>;

impl<E: EventState> HandlerInterface<E, FutexMgmt, Storage<E>> for FutexHandle {
    fn open(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &FutexMgmt,
    ) -> Result<Self, NotifierOpenError> {
        Ok(Self {
            mgmt: NonNull::from(mgmt),
        })
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        let m = mgmt_ref(&self.mgmt);
        m.pending.fetch_add(1, Ordering::SeqCst);
        if m.sleepers.load(Ordering::SeqCst) > 0 {
            futex_wake(&m.pending, i32::MAX).map_err(|_| NotifierNotifyError::InternalFailure)?;
        }
        Ok(())
    }
}

impl FutexWaiter {
    /// Blocks until a wake-up is pending or `timeout` passed (`None`: forever).
    fn wait(&self, timeout: Option<Duration>) -> Result<(), ListenerWaitError> {
        let m = mgmt_ref(&self.mgmt);
        let deadline = timeout.map(|t| Instant::now() + t);
        loop {
            if m.pending.swap(0, Ordering::SeqCst) > 0 {
                return Ok(());
            }
            let left = match deadline {
                Some(d) => {
                    let left = d.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return Ok(());
                    }
                    Some(left)
                }
                None => None,
            };
            m.sleepers.fetch_add(1, Ordering::SeqCst);
            // A notify between the swap above and this wait changes `pending` from 0, so the
            // kernel returns at once (EAGAIN) instead of sleeping: no lost wake-up.
            let r = futex_wait_for(&m.pending, 0, left);
            m.sleepers.fetch_sub(1, Ordering::SeqCst);
            match r {
                Ok(()) => {}
                Err(e) if e.raw_os_error() == Some(libc::EINTR) => {
                    return Err(ListenerWaitError::InterruptSignal);
                }
                Err(_) => return Err(ListenerWaitError::InternalFailure),
            }
        }
    }
}

impl<E: EventState> WaiterInterface<E, FutexMgmt, Storage<E>> for FutexWaiter {
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    #[allow(unsafe_code)]
    unsafe fn remove(
        _name: &FileName,
        _config: &Configuration,
    ) -> Result<bool, NamedConceptRemoveError> {
        // Nothing outside the event's shared memory, which `EventImpl` removes.
        Ok(true)
    }

    fn remove_path_hint(_value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &mut MaybeUninit<FutexMgmt>,
    ) -> Result<Self, ListenerCreateError> {
        let m = mgmt.write(FutexMgmt {
            pending: AtomicU32::new(0),
            sleepers: AtomicU32::new(0),
        });
        Ok(Self {
            mgmt: NonNull::from(&*m),
        })
    }

    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        mgmt_ref(&self.mgmt).pending.store(0, Ordering::SeqCst);
        Ok(())
    }

    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        self.wait(Some(timeout))
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        self.wait(None)
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        mgmt_ref(&self.mgmt).pending.store(0, Ordering::SeqCst);
        Ok(())
    }
}

/// The futex event with a blocking timed wait (for [`crate::iox::FutexTimedService`]).
pub type FutexEvent = EventImpl<
    RelocatableCountingBitSet,
    FutexMgmt,
    Storage<RelocatableCountingBitSet>,
    FutexHandle,
    FutexWaiter,
>;
