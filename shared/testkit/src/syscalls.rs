//! Counting the system calls of threads: a seccomp filter that hands every system call of the
//! traced threads to a supervisor thread (`SECCOMP_RET_USER_NOTIF`), which writes it down while
//! a window is open and lets it run unchanged (`SECCOMP_USER_NOTIF_FLAG_CONTINUE`, Linux 5.5+).
//!
//! The "no syscall in the hot path besides the wake-up" tests use it the way the allocation
//! tests use [`crate::CountingAlloc`]:
//!
//! ```ignore
//! let tracer = lodestar_testkit::SyscallTracer::install(1 << 16)?; // this thread and its children
//! let (_, calls) = tracer.record(|| hot_path());
//! assert!(calls.iter().all(|c| c.name() == "futex"));
//! ```
//!
//! - The filter applies to the thread that installs it and to every thread it creates
//!   afterwards, for the rest of their lives (a seccomp filter cannot be removed): install it in
//!   a test of its own. Other threads of the test binary are not traced.
//! - Every traced system call costs a round trip to the supervisor (tens of µs), so traced code
//!   runs slower; what it calls does not change.
//! - The supervisor neither allocates nor takes a lock (a traced thread inside `malloc` or
//!   holding a lock waits for the supervisor's answer): the log is a preallocated array of
//!   atomics, appended to by the supervisor alone.
//! - A call that a thread entered just before a window opened may be answered, and written
//!   down, just after: a window's edges are exact to one call per traced thread.

use std::cell::Cell;
use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64, AtomicUsize, Ordering};

/// One system call of a traced thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Syscall {
    /// The calling thread (`gettid`).
    pub tid: u32,
    /// The system call's number (`libc::SYS_*`).
    pub nr: i64,
    /// Its first three arguments.
    pub args: [u64; 3],
}

/// Names of the system calls a data path could make, for messages (`libc::SYS_*`; the
/// legacy calls that newer architectures lack only where they exist).
const NAMES: &[(i64, &str)] = &[
    (libc::SYS_read, "read"),
    (libc::SYS_write, "write"),
    (libc::SYS_openat, "openat"),
    (libc::SYS_close, "close"),
    #[cfg(target_arch = "x86_64")]
    (libc::SYS_poll, "poll"),
    (libc::SYS_ppoll, "ppoll"),
    (libc::SYS_mmap, "mmap"),
    (libc::SYS_munmap, "munmap"),
    (libc::SYS_mprotect, "mprotect"),
    (libc::SYS_madvise, "madvise"),
    (libc::SYS_brk, "brk"),
    (libc::SYS_ioctl, "ioctl"),
    (libc::SYS_sched_yield, "sched_yield"),
    (libc::SYS_sched_getattr, "sched_getattr"),
    (libc::SYS_nanosleep, "nanosleep"),
    (libc::SYS_clock_nanosleep, "clock_nanosleep"),
    (libc::SYS_clock_gettime, "clock_gettime"),
    (libc::SYS_gettid, "gettid"),
    (libc::SYS_getpid, "getpid"),
    (libc::SYS_kill, "kill"),
    (libc::SYS_sendto, "sendto"),
    (libc::SYS_recvfrom, "recvfrom"),
    (libc::SYS_sendmsg, "sendmsg"),
    (libc::SYS_recvmsg, "recvmsg"),
    #[cfg(target_arch = "x86_64")]
    (libc::SYS_epoll_wait, "epoll_wait"),
    (libc::SYS_epoll_pwait, "epoll_pwait"),
    (libc::SYS_futex, "futex"),
    (libc::SYS_rt_sigaction, "rt_sigaction"),
    (libc::SYS_rt_sigprocmask, "rt_sigprocmask"),
    (libc::SYS_timerfd_settime, "timerfd_settime"),
    (libc::SYS_fstat, "fstat"),
    (libc::SYS_statx, "statx"),
    (libc::SYS_ftruncate, "ftruncate"),
    (libc::SYS_fcntl, "fcntl"),
    (libc::SYS_flock, "flock"),
    #[cfg(target_arch = "x86_64")]
    (libc::SYS_unlink, "unlink"),
    (libc::SYS_getdents64, "getdents64"),
];

impl Syscall {
    /// Its name (`"futex"`), or `"syscall <nr>"` for one this table does not know.
    pub fn name(&self) -> String {
        NAMES
            .iter()
            .find(|(nr, _)| *nr == self.nr)
            .map_or_else(|| format!("syscall {}", self.nr), |(_, n)| (*n).to_string())
    }

    /// For a `futex` call, its operation without the private and clock flags
    /// (`libc::FUTEX_WAIT`, `FUTEX_WAKE`, `FUTEX_WAIT_BITSET`, …).
    pub fn futex_op(&self) -> Option<i32> {
        (self.nr == libc::SYS_futex)
            .then(|| self.args[1] as i32 & !(libc::FUTEX_PRIVATE_FLAG | libc::FUTEX_CLOCK_REALTIME))
    }

    /// A futex wait (`FUTEX_WAIT` or `FUTEX_WAIT_BITSET`).
    pub fn is_futex_wait(&self) -> bool {
        matches!(
            self.futex_op(),
            Some(libc::FUTEX_WAIT | libc::FUTEX_WAIT_BITSET)
        )
    }

    /// A futex wake (`FUTEX_WAKE` or `FUTEX_WAKE_BITSET`).
    pub fn is_futex_wake(&self) -> bool {
        matches!(
            self.futex_op(),
            Some(libc::FUTEX_WAKE | libc::FUTEX_WAKE_BITSET)
        )
    }
}

/// The log: `capacity` records of four words (tid and number, three arguments), appended to
/// by the supervisor only.
struct Log {
    words: Box<[AtomicU64]>,
    len: AtomicUsize,
    dropped: AtomicU64,
    recording: AtomicBool,
}

impl Log {
    const WORDS: usize = 4;

    /// The words of record `i`, if the log has room for it.
    fn record(&self, i: usize) -> Option<&[AtomicU64]> {
        self.words.get(i * Self::WORDS..(i + 1) * Self::WORDS)
    }

    fn push(&self, tid: u32, nr: i32, args: &[u64; 6]) {
        let i = self.len.load(Ordering::Relaxed);
        let Some(w) = self.record(i) else {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        };
        w[0].store(
            u64::from(tid) << 32 | u64::from(nr as u32),
            Ordering::Relaxed,
        );
        for k in 0..3 {
            w[k + 1].store(args[k], Ordering::Relaxed);
        }
        self.len.store(i + 1, Ordering::Release);
    }

    fn read(&self, from: usize, to: usize) -> Vec<Syscall> {
        (from..to)
            .filter_map(|i| self.record(i))
            .map(|w| {
                let head = w[0].load(Ordering::Relaxed);
                Syscall {
                    tid: (head >> 32) as u32,
                    nr: i64::from(head as u32 as i32),
                    args: [1, 2, 3].map(|k| w[k].load(Ordering::Relaxed)),
                }
            })
            .collect()
    }
}

/// Traces the system calls of the thread that installed it and of the threads it creates
/// afterwards (see the module docs).
pub struct SyscallTracer {
    log: Arc<Log>,
    /// Where the open window starts in the log.
    window_start: Cell<usize>,
}

impl std::fmt::Debug for SyscallTracer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SyscallTracer")
            .field("logged", &self.log.len.load(Ordering::Relaxed))
            .finish()
    }
}

impl SyscallTracer {
    /// Installs the filter on the calling thread (and the threads it creates from now on),
    /// with room for `capacity` calls across all windows (calls beyond it are counted in
    /// [`SyscallTracer::dropped`]). Sets the thread's `no_new_privs` (needed without
    /// `CAP_SYS_ADMIN`). Fails where seccomp user notification is not available.
    pub fn install(capacity: usize) -> io::Result<Self> {
        let log = Arc::new(Log {
            words: (0..capacity * Log::WORDS)
                .map(|_| AtomicU64::new(0))
                .collect(),
            len: AtomicUsize::new(0),
            dropped: AtomicU64::new(0),
            recording: AtomicBool::new(false),
        });
        // -1 = not yet, -2 = installing failed, else the listener's fd.
        let fd = Arc::new(AtomicI32::new(-1));
        let (slog, sfd) = (log.clone(), fd.clone());
        // Started before the filter exists, so the supervisor itself is not traced.
        std::thread::Builder::new()
            .name("syscall-tracer".into())
            .spawn(move || supervise(&sfd, &slog))?;
        match install_filter() {
            Ok(listener) => {
                // Not a system call: the supervisor sees it and starts answering.
                fd.store(listener, Ordering::Release);
                Ok(Self {
                    log,
                    window_start: Cell::new(0),
                })
            }
            Err(e) => {
                fd.store(-2, Ordering::Release);
                Err(e)
            }
        }
    }

    /// Opens a window: the calls from now on are written down (see the module docs for its
    /// edges).
    pub fn start(&self) {
        self.window_start.set(self.log.len.load(Ordering::Acquire));
        self.log.recording.store(true, Ordering::SeqCst);
    }

    /// Closes the window and returns its calls, in the order the supervisor received them.
    pub fn stop(&self) -> Vec<Syscall> {
        self.log.recording.store(false, Ordering::SeqCst);
        let to = self.log.len.load(Ordering::Acquire);
        self.log.read(self.window_start.get(), to)
    }

    /// Runs `f` in a window and returns its result with the window's calls (of every traced
    /// thread, not only this one).
    pub fn record<R>(&self, f: impl FnOnce() -> R) -> (R, Vec<Syscall>) {
        self.start();
        let r = f();
        (r, self.stop())
    }

    /// Calls not written down for want of room.
    pub fn dropped(&self) -> u64 {
        self.log.dropped.load(Ordering::Relaxed)
    }
}

/// The calling thread's id.
pub fn gettid() -> u32 {
    // SAFETY: gettid has no arguments and cannot fail.
    #[allow(unsafe_code)]
    let tid = unsafe { libc::gettid() };
    tid as u32
}

/// `no_new_privs`, then one BPF instruction: every system call to the listener.
#[allow(unsafe_code)]
fn install_filter() -> io::Result<i32> {
    // SAFETY: prctl with integer arguments.
    if unsafe { libc::prctl(libc::PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) } != 0 {
        return Err(io::Error::last_os_error());
    }
    let mut program = [libc::sock_filter {
        code: (libc::BPF_RET | libc::BPF_K) as u16,
        jt: 0,
        jf: 0,
        k: libc::SECCOMP_RET_USER_NOTIF,
    }];
    let prog = libc::sock_fprog {
        len: program.len() as u16,
        filter: program.as_mut_ptr(),
    };
    // SAFETY: `prog` points at a valid one-instruction program that outlives the call (the
    // kernel copies it).
    let fd = unsafe {
        libc::syscall(
            libc::SYS_seccomp,
            libc::SECCOMP_SET_MODE_FILTER,
            libc::SECCOMP_FILTER_FLAG_NEW_LISTENER,
            &prog as *const libc::sock_fprog,
        )
    };
    if fd < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(fd as i32)
}

/// The supervisor: answers every notification with "continue", writing it down while a
/// window is open, until no traced thread is left (the listener hangs up). No allocation, no
/// lock.
#[allow(unsafe_code)]
fn supervise(fd: &AtomicI32, log: &Log) {
    // A spin, not a blocking wait, for the few µs until the filter exists: any wake-up call
    // the installing thread made once its filter is in place would itself be held for this
    // thread's answer.
    let fd = loop {
        match fd.load(Ordering::Acquire) {
            -1 => std::thread::yield_now(),
            -2 => return,
            fd => break fd,
        }
    };
    loop {
        let mut p = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd.
        if unsafe { libc::poll(&mut p, 1, -1) } < 0 {
            if io::Error::last_os_error().kind() == io::ErrorKind::Interrupted {
                continue;
            }
            break;
        }
        if p.revents & libc::POLLIN == 0 {
            break; // POLLHUP: every traced thread has exited
        }
        // SAFETY: an all-zero seccomp_notif is valid (and what the kernel requires).
        let mut req: libc::seccomp_notif = unsafe { std::mem::zeroed() };
        // SAFETY: the ioctl fills `req`, whose size its number encodes.
        if unsafe { libc::ioctl(fd, libc::SECCOMP_IOCTL_NOTIF_RECV, &mut req) } < 0 {
            continue; // ENOENT: the caller died or was interrupted before we received it
        }
        if log.recording.load(Ordering::SeqCst) {
            let a = &req.data.args;
            log.push(req.pid, req.data.nr, a);
        }
        let resp = libc::seccomp_notif_resp {
            id: req.id,
            val: 0,
            error: 0,
            flags: libc::SECCOMP_USER_NOTIF_FLAG_CONTINUE as u32,
        };
        // SAFETY: a valid response for the notification just received; ENOENT (the caller is
        // gone) is fine.
        let _ = unsafe { libc::ioctl(fd, libc::SECCOMP_IOCTL_NOTIF_SEND, &resp) };
    }
    // SAFETY: our own fd, closed once.
    unsafe { libc::close(fd) };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In a thread of its own (the filter stays): the calls of the window are seen, with
    /// their arguments and threads, and nothing outside the window is.
    #[test]
    fn sees_the_calls_of_the_window_only() {
        std::thread::spawn(|| {
            let tracer = SyscallTracer::install(1024).unwrap();
            let me = gettid();
            // Outside any window.
            // SAFETY: getppid has no arguments.
            #[allow(unsafe_code)]
            let _ = unsafe { libc::getppid() };
            let (child, calls) = tracer.record(|| {
                // SAFETY: a write of zero bytes to fd 1 (a valid fd in any test harness).
                #[allow(unsafe_code)]
                let _ = unsafe { libc::write(1, std::ptr::null(), 0) };
                std::thread::spawn(|| {
                    // SAFETY: getpid has no arguments.
                    #[allow(unsafe_code)]
                    let _ = unsafe { libc::syscall(libc::SYS_getpid) };
                    gettid()
                })
                .join()
                .unwrap()
            });
            assert_ne!(child, me);
            let write = calls
                .iter()
                .find(|c| c.nr == libc::SYS_write)
                .expect("the write was seen");
            assert_eq!((write.tid, write.args[0], write.args[2]), (me, 1, 0));
            assert_eq!(write.name(), "write");
            assert!(
                calls
                    .iter()
                    .any(|c| c.nr == libc::SYS_getpid && c.tid == child),
                "a thread created in the window is traced: {calls:?}"
            );
            assert!(
                !calls.iter().any(|c| c.nr == libc::SYS_getppid),
                "the call before the window is not in it"
            );
            let (_, none) = tracer.record(|| std::hint::black_box(1 + 1));
            assert!(none.is_empty(), "no call in an empty window: {none:?}");
            assert_eq!(tracer.dropped(), 0);
        })
        .join()
        .unwrap();
    }
}
