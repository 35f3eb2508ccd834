//! # lodestar-testkit
//!
//! Test support shared by lodestar's crates. [`CountingAlloc`] is a global allocator that
//! forwards to [`System`] and counts allocations made on the measuring thread while
//! [`allocations`] runs its closure — the "allocation-free in steady state" tests use it:
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: lodestar_testkit::CountingAlloc = lodestar_testkit::CountingAlloc;
//!
//! assert_eq!(lodestar_testkit::allocations(|| hot_path()), 0);
//! ```
//!
//! Only the calling thread is counted (other test threads run concurrently); deallocations are
//! not counted.
//!
//! [`SyscallTracer`] does the same for system calls: a seccomp filter whose every call a
//! supervisor thread writes down and lets run (see its module docs).

mod syscalls;

pub use syscalls::{Syscall, SyscallTracer, gettid};

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// A global allocator that counts the allocations of the thread inside [`allocations`].
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAlloc;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn bump() {
    // `try_with`: the allocator may run while thread locals are being torn down.
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: every call forwards to `System` unchanged; the counters are thread-local `Cell`s with
// const initialisers (no allocation, no reentrancy).
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

/// Allocations (including reallocations) made by `f` on this thread; 0 unless the test binary
/// installed [`CountingAlloc`] as its `#[global_allocator]`.
pub fn allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|on| on.set(true));
    f();
    COUNTING.with(|on| on.set(false));
    COUNT.with(Cell::get)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static GLOBAL: CountingAlloc = CountingAlloc;

    #[test]
    fn counts_this_threads_allocations_only_inside() {
        let n = allocations(|| {
            let v: Vec<u64> = Vec::with_capacity(8);
            std::hint::black_box(&v);
            let b = Box::new(3u32);
            std::hint::black_box(&b);
        });
        assert_eq!(n, 2);
        assert_eq!(
            allocations(|| std::hint::black_box(1 + 1).to_string().clear()),
            1
        );
        let outside = Box::new(0u64);
        std::hint::black_box(&outside);
        assert_eq!(allocations(|| {}), 0);
    }
}
