//! The few Linux calls the benchmarks need that std does not offer: CPU affinity, eventfd,
//! futex on shared memory (memfd + mmap), absolute-deadline sleeps, `poll` on several sockets,
//! `wait4` with the child's resource usage, and signals to our own children.
//!
//! This is the only module with `unsafe`; every block says why it is sound.

use core::sync::atomic::{AtomicU32, AtomicU64};
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};

/// Puts this helper process under the run's policy for its place in the chain (a chain stage's
/// or a floor side's): `SCHED_FIFO` at `rt_priority`, or the normal policy with a time slice of
/// `slice_us` µs; nothing for neither. The error names what could not be set.
pub fn set_own_policy(rt_priority: Option<i32>, slice_us: Option<u32>) -> io::Result<()> {
    let me = std::process::id();
    let named = |what: String| move |e: io::Error| io::Error::new(e.kind(), format!("{what}: {e}"));
    if let Some(n) = rt_priority {
        lodestar_node::sys::set_fifo(me, n).map_err(named(format!("SCHED_FIFO {n}")))?;
    }
    if let Some(us) = slice_us {
        lodestar_node::sys::set_slice(me, us).map_err(named(format!("slice {us} µs")))?;
    }
    Ok(())
}

/// Pins the calling thread (the whole process when it is single-threaded) to `cpu`.
#[allow(unsafe_code)]
pub fn pin_to_cpu(cpu: usize) -> io::Result<()> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("cpu {cpu} is beyond CPU_SETSIZE"),
        ));
    }
    // SAFETY: `cpu_set_t` is a plain bit array for which all-zero is the empty set; CPU_SET only
    // writes inside it (the index was checked against CPU_SETSIZE above); sched_setaffinity
    // reads `size_of::<cpu_set_t>()` bytes of it.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// The CPU the calling thread runs on now (`None` if unknown).
#[allow(unsafe_code)]
pub fn current_cpu() -> Option<usize> {
    // SAFETY: sched_getcpu takes no arguments and only returns a number.
    let c = unsafe { libc::sched_getcpu() };
    usize::try_from(c).ok()
}

/// CPUs this process may run on.
pub fn available_cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// An eventfd created **without** `EFD_CLOEXEC`, so that a spawned helper inherits it and can
/// open it again by number ([`EventFd::from_inherited`]).
#[derive(Debug)]
pub struct EventFd {
    fd: OwnedFd,
}

impl EventFd {
    /// A new blocking eventfd with counter 0, inheritable by children.
    #[allow(unsafe_code)]
    pub fn new_inheritable() -> io::Result<Self> {
        // SAFETY: eventfd takes two integers and returns a new descriptor or -1.
        let fd = unsafe { libc::eventfd(0, 0) };
        if fd < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: `fd` was just returned by eventfd and is owned by nobody else.
        Ok(Self {
            fd: unsafe { OwnedFd::from_raw_fd(fd) },
        })
    }

    /// Takes ownership of inherited descriptor `fd` after checking that it is an open eventfd.
    #[allow(unsafe_code)]
    pub fn from_inherited(fd: RawFd) -> io::Result<Self> {
        check_fd_kind(fd, "anon_inode:[eventfd]")?;
        // SAFETY: the descriptor is open (checked above), refers to an eventfd, and this process
        // received it from its parent for exactly this use: nothing else owns it.
        Ok(Self {
            fd: unsafe { OwnedFd::from_raw_fd(fd) },
        })
    }

    /// The descriptor number (to pass to a child).
    pub fn raw(&self) -> RawFd {
        self.fd.as_raw_fd()
    }

    /// Adds 1 to the counter (wakes a blocked reader).
    #[allow(unsafe_code)]
    pub fn signal(&self) -> io::Result<()> {
        let one: u64 = 1;
        // SAFETY: writes 8 bytes from a live local u64 to our own descriptor.
        let n = unsafe {
            libc::write(
                self.fd.as_raw_fd(),
                (&one as *const u64).cast(),
                size_of::<u64>(),
            )
        };
        if n == size_of::<u64>() as isize {
            Ok(())
        } else {
            Err(io::Error::last_os_error())
        }
    }

    /// Blocks until the counter is non-zero, then reads and resets it (returns the count).
    #[allow(unsafe_code)]
    pub fn wait(&self) -> io::Result<u64> {
        loop {
            let mut v: u64 = 0;
            // SAFETY: reads at most 8 bytes into a live local u64 from our own descriptor.
            let n = unsafe {
                libc::read(
                    self.fd.as_raw_fd(),
                    (&mut v as *mut u64).cast(),
                    size_of::<u64>(),
                )
            };
            if n == size_of::<u64>() as isize {
                return Ok(v);
            }
            let e = io::Error::last_os_error();
            if e.kind() != io::ErrorKind::Interrupted {
                return Err(e);
            }
        }
    }
}

/// Checks that `fd` is open and that `/proc/self/fd/<fd>` starts with `kind`.
fn check_fd_kind(fd: RawFd, kind: &str) -> io::Result<()> {
    let target = std::fs::read_link(format!("/proc/self/fd/{fd}"))?;
    if target.to_string_lossy().starts_with(kind) {
        Ok(())
    } else {
        Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("fd {fd} is {} and not {kind}", target.display()),
        ))
    }
}

/// One page of shared memory (a memfd, inheritable by children, mapped `MAP_SHARED`) seen as
/// 64-byte-apart atomic slots: the futex words and stamps of the ping-pong.
#[derive(Debug)]
pub struct SharedPage {
    fd: OwnedFd,
    ptr: *mut u8,
}

/// Bytes of a [`SharedPage`].
pub const PAGE_BYTES: usize = 4096;
/// Slots of a [`SharedPage`] (one per cache line).
pub const PAGE_SLOTS: usize = PAGE_BYTES / 64;

impl SharedPage {
    /// A new zero-filled page, inheritable by children.
    #[allow(unsafe_code)]
    pub fn new_inheritable() -> io::Result<Self> {
        // SAFETY: the name is a NUL-terminated literal; flags 0 (no MFD_CLOEXEC) on purpose.
        let fd = unsafe { libc::memfd_create(c"lodestar-bench-floor".as_ptr(), 0) };
        if fd < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: `fd` was just returned by memfd_create and is owned by nobody else.
        let fd = unsafe { OwnedFd::from_raw_fd(fd) };
        // SAFETY: ftruncate on our own descriptor.
        if unsafe { libc::ftruncate(fd.as_raw_fd(), PAGE_BYTES as libc::off_t) } != 0 {
            return Err(io::Error::last_os_error());
        }
        Self::map(fd)
    }

    /// Maps inherited memfd `fd` (checked to be a memfd of at least one page).
    #[allow(unsafe_code)]
    pub fn from_inherited(fd: RawFd) -> io::Result<Self> {
        check_fd_kind(fd, "/memfd:lodestar-bench-floor")?;
        let len = std::fs::metadata(format!("/proc/self/fd/{fd}"))?.len();
        if len < PAGE_BYTES as u64 {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "shared page too small",
            ));
        }
        // SAFETY: the descriptor is open and is the memfd the parent passed for this use.
        Self::map(unsafe { OwnedFd::from_raw_fd(fd) })
    }

    #[allow(unsafe_code)]
    fn map(fd: OwnedFd) -> io::Result<Self> {
        // SAFETY: maps PAGE_BYTES of a file that is at least that long, shared, read-write; the
        // kernel picks the address. The mapping lives until `Drop` unmaps it.
        let ptr = unsafe {
            libc::mmap(
                core::ptr::null_mut(),
                PAGE_BYTES,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                fd.as_raw_fd(),
                0,
            )
        };
        if ptr == libc::MAP_FAILED {
            return Err(io::Error::last_os_error());
        }
        Ok(Self {
            fd,
            ptr: ptr.cast(),
        })
    }

    /// The descriptor number (to pass to a child).
    pub fn raw(&self) -> RawFd {
        self.fd.as_raw_fd()
    }

    /// Slot `i` (clamped to the page) as a 32-bit atomic: a futex word.
    #[allow(unsafe_code)]
    pub fn u32_slot(&self, i: usize) -> &AtomicU32 {
        let i = i.min(PAGE_SLOTS - 1);
        // SAFETY: the offset is inside the mapping and 64-byte aligned (the mapping is page
        // aligned), so it is valid and aligned for an AtomicU32 for as long as `self` lives;
        // other processes only touch it atomically too.
        unsafe { &*self.ptr.add(i * 64).cast::<AtomicU32>() }
    }

    /// Slot `i` (clamped to the page) as a 64-bit atomic: a stamp.
    #[allow(unsafe_code)]
    pub fn u64_slot(&self, i: usize) -> &AtomicU64 {
        let i = i.min(PAGE_SLOTS - 1);
        // SAFETY: as for `u32_slot`: in bounds, 64-byte aligned, accessed atomically only.
        unsafe { &*self.ptr.add(i * 64).cast::<AtomicU64>() }
    }
}

impl Drop for SharedPage {
    #[allow(unsafe_code)]
    fn drop(&mut self) {
        // SAFETY: unmaps exactly the mapping made in `map`; no reference into it outlives
        // `self` (the slot accessors borrow `self`).
        unsafe {
            libc::munmap(self.ptr.cast(), PAGE_BYTES);
        }
    }
}

/// Blocks while `word` holds `expected` (a shared futex wait, no timeout). Returns on a
/// wake-up, a changed value or a signal: the caller re-checks.
pub fn futex_wait(word: &AtomicU32, expected: u32) -> io::Result<()> {
    match futex_wait_for(word, expected, None) {
        Err(e) if e.kind() == io::ErrorKind::Interrupted => Ok(()),
        r => r,
    }
}

/// [`futex_wait`] with a relative `CLOCK_MONOTONIC` timeout (`None`: none); a signal is
/// `Err(Interrupted)`; and the wake. lodestar-node's, which the graph's wake words use.
pub use lodestar_node::sys::{futex_wait as futex_wait_for, futex_wake};

/// Blocks in `poll(2)` (no timeout) until one of `fds` can be read, has hung up or is in error;
/// a negative fd is ignored. Returns, per fd, whether it is ready. Restarts after signals.
#[allow(unsafe_code)]
pub fn poll_readable<const N: usize>(fds: [RawFd; N]) -> io::Result<[bool; N]> {
    let mut pfds = fds.map(|fd| libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    });
    loop {
        // SAFETY: `pfds` is a live array of `N` pollfds on this stack frame; poll writes only
        // their `revents`.
        let rc = unsafe { libc::poll(pfds.as_mut_ptr(), N as libc::nfds_t, -1) };
        if rc >= 0 {
            return Ok(pfds.map(|p| p.fd >= 0 && p.revents != 0));
        }
        let e = io::Error::last_os_error();
        if e.raw_os_error() != Some(libc::EINTR) {
            return Err(e);
        }
    }
}

/// Sleeps until `CLOCK_MONOTONIC` reaches `deadline_ns` (an absolute deadline, so pacing does not
/// drift); restarts after signals. Returns at once for a deadline in the past.
#[allow(unsafe_code)]
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a live timespec; the remaining-time pointer may be null with
        // TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                core::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// How a reaped child ended and what it cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reaped {
    /// Exit code, if it exited.
    pub code: Option<i32>,
    /// Terminating signal, if it was killed.
    pub signal: Option<i32>,
    /// User CPU time, nanoseconds.
    pub user_ns: u64,
    /// System CPU time, nanoseconds.
    pub system_ns: u64,
}

/// Waits for our child `pid` to end (blocking) and returns its status and CPU usage.
#[allow(unsafe_code)]
pub fn wait_child(pid: i32) -> io::Result<Reaped> {
    loop {
        let mut status: libc::c_int = 0;
        // SAFETY: `rusage` is plain data for which all-zero is valid; wait4 writes `status` and
        // `ru` (both live locals) for a child of ours.
        let (rc, ru) = unsafe {
            let mut ru: libc::rusage = core::mem::zeroed();
            let rc = libc::wait4(pid, &mut status, 0, &mut ru);
            (rc, ru)
        };
        if rc == pid {
            let tv =
                |t: libc::timeval| (t.tv_sec as u64) * 1_000_000_000 + (t.tv_usec as u64) * 1_000;
            let (code, signal) = if libc::WIFEXITED(status) {
                (Some(libc::WEXITSTATUS(status)), None)
            } else if libc::WIFSIGNALED(status) {
                (None, Some(libc::WTERMSIG(status)))
            } else {
                (None, None)
            };
            return Ok(Reaped {
                code,
                signal,
                user_ns: tv(ru.ru_utime),
                system_ns: tv(ru.ru_stime),
            });
        }
        let e = io::Error::last_os_error();
        if e.kind() != io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
}

/// Blocks until our child `pid` has ended, **without reaping it** (`waitid` with `WNOWAIT`):
/// the zombie keeps the pid reserved, so signalling it stays safe until [`wait_child`] reaps.
#[allow(unsafe_code)]
pub fn wait_exited(pid: i32) -> io::Result<()> {
    loop {
        // SAFETY: `siginfo_t` is plain data for which all-zero is valid; waitid writes into the
        // live local only.
        let rc = unsafe {
            let mut info: libc::siginfo_t = core::mem::zeroed();
            libc::waitid(
                libc::P_PID,
                pid as libc::id_t,
                &mut info,
                libc::WEXITED | libc::WNOWAIT,
            )
        };
        if rc == 0 {
            return Ok(());
        }
        let e = io::Error::last_os_error();
        if e.kind() != io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
}

/// Sends `sig` to our child `pid` (not yet reaped, so the pid cannot have been reused).
#[allow(unsafe_code)]
pub fn signal_child(pid: i32, sig: i32) {
    if pid <= 0 {
        return; // never a process group or "every process"
    }
    // SAFETY: kill takes two integers; the pid is positive and names our own unreaped child.
    unsafe {
        libc::kill(pid, sig);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::sync::atomic::Ordering;

    #[test]
    fn eventfd_counts() {
        let e = EventFd::new_inheritable().unwrap();
        e.signal().unwrap();
        e.signal().unwrap();
        assert_eq!(e.wait().unwrap(), 2);
    }

    #[test]
    fn shared_page_slots_are_distinct_and_clamped() {
        let p = SharedPage::new_inheritable().unwrap();
        p.u64_slot(1).store(7, Ordering::SeqCst);
        p.u32_slot(0).store(3, Ordering::SeqCst);
        assert_eq!(p.u64_slot(1).load(Ordering::SeqCst), 7);
        assert_eq!(p.u32_slot(0).load(Ordering::SeqCst), 3);
        p.u64_slot(10_000).store(1, Ordering::SeqCst); // clamped, no UB
        // A futex wait on a value that differs returns at once.
        futex_wait(p.u32_slot(0), 99).unwrap();
        futex_wake(p.u32_slot(0), 1).unwrap();
    }

    #[test]
    fn bad_inherited_fds_are_rejected() {
        assert!(EventFd::from_inherited(987_654).is_err());
        assert!(SharedPage::from_inherited(987_654).is_err());
        assert!(pin_to_cpu(1 << 20).is_err());
    }

    #[test]
    fn sleeping_to_a_past_deadline_returns() {
        sleep_until_ns(1);
    }
}
