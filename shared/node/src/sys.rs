//! The few operating-system calls that std does not offer: blocking and waiting for termination
//! signals (the launcher), the processes' termination handler that wakes their waiting loops,
//! futex wait and wake, shared mappings, sending a signal to a pid, and asking the kernel to
//! signal a child when the launcher dies, CPU affinity, nice values and real-time priorities, a
//! periodic timer for paced sources, and the CPU time of a child. With [`crate::wake`]'s
//! iceoryx2 trait implementations, this module holds the crate's `unsafe` code.
#![allow(unsafe_code)]

use std::process::Command;
use std::sync::atomic::{AtomicI32, AtomicPtr, AtomicU32, AtomicUsize, Ordering};

/// Blocks SIGINT and SIGTERM in the calling thread (and the threads it spawns afterwards) so that
/// [`wait_termination_signal`] can take them synchronously. Call first thing in `main`.
/// Children spawned with `std::process::Command` start with an empty signal mask.
pub fn block_termination_signals() -> std::io::Result<()> {
    let set = termination_set();
    // SAFETY: `set` is a valid, initialised sigset_t; the old-mask pointer may be null.
    let rc = unsafe { libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::from_raw_os_error(rc))
    }
}

/// Waits until SIGINT or SIGTERM is pending (they must be blocked, see
/// [`block_termination_signals`]) and returns its number.
pub fn wait_termination_signal() -> i32 {
    let set = termination_set();
    loop {
        let mut sig: libc::c_int = 0;
        // SAFETY: `set` is initialised and `sig` is a valid out-pointer for the call.
        let rc = unsafe { libc::sigwait(&set, &mut sig) };
        if rc == 0 {
            return sig;
        }
    }
}

fn termination_set() -> libc::sigset_t {
    // SAFETY: sigemptyset initialises the zeroed set before sigaddset uses it; both only write
    // into `set`.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGINT);
        libc::sigaddset(&mut set, libc::SIGTERM);
        set
    }
}

/// Sends `sig` to process `pid`. Returns false if the process does not exist (any more).
pub fn send_signal(pid: u32, sig: i32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    if pid <= 0 {
        return false;
    }
    // SAFETY: kill(2) takes plain integers; a positive pid addresses one process only.
    unsafe { libc::kill(pid, sig) == 0 }
}

/// Prepares the child started by `cmd`: SIGINT and SIGTERM unblocked again (the launcher blocks
/// them, and a child inherits the mask), and the kernel sends `sig` to the child when the
/// spawning thread of the launcher dies (a SIGKILLed launcher leaves no orphans behind).
pub fn kill_child_with_parent(cmd: &mut Command, sig: i32) {
    use std::os::unix::process::CommandExt;
    let set = termination_set();
    // SAFETY: the closure runs in the forked child before exec and calls only sigprocmask, prctl,
    // getppid and raise, which are async-signal-safe; it reads only `set`, a copy it owns.
    unsafe {
        cmd.pre_exec(move || {
            if libc::sigprocmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut()) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::prctl(libc::PR_SET_PDEATHSIG, sig as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent may have died before prctl: then we were re-parented already.
            if libc::getppid() == 1 {
                libc::raise(sig);
            }
            Ok(())
        });
    }
}

/// The conventional name of a signal number (`SIGKILL`), or `signal N`.
pub fn signal_name(sig: i32) -> String {
    let name = match sig {
        libc::SIGHUP => "SIGHUP",
        libc::SIGINT => "SIGINT",
        libc::SIGQUIT => "SIGQUIT",
        libc::SIGILL => "SIGILL",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGKILL => "SIGKILL",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGTERM => "SIGTERM",
        _ => return format!("signal {sig}"),
    };
    name.to_string()
}

/// SIGINT.
pub const SIGINT: i32 = libc::SIGINT;
/// SIGTERM.
pub const SIGTERM: i32 = libc::SIGTERM;
/// SIGKILL.
pub const SIGKILL: i32 = libc::SIGKILL;

/// Restricts process (thread) `pid` to the CPUs `cpus` (`sched_setaffinity`); `pid` 0 is the
/// calling thread. Threads the process creates afterwards inherit the mask. An empty list is a
/// no-op.
pub fn set_affinity(pid: u32, cpus: &[usize]) -> std::io::Result<()> {
    if cpus.is_empty() {
        return Ok(());
    }
    let pid = libc::pid_t::try_from(pid)
        .map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
    // SAFETY: CPU_ZERO/CPU_SET only write into the zero-initialised set we own; CPU_SET ignores
    // nothing out of range because every index is checked against CPU_SETSIZE first.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &c in cpus {
        if c >= libc::CPU_SETSIZE as usize {
            return Err(std::io::Error::from(std::io::ErrorKind::InvalidInput));
        }
        // SAFETY: `c` < CPU_SETSIZE (checked above) and `set` is a valid cpu_set_t.
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    // SAFETY: `set` is a valid cpu_set_t of the size passed.
    let rc = unsafe { libc::sched_setaffinity(pid, size_of::<libc::cpu_set_t>(), &set) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Sets the nice value (−20..=19, higher = yields the CPU to the others) of process (thread) `pid`
/// (`setpriority(PRIO_PROCESS)`); threads it creates afterwards inherit it. Lowering a nice
/// value below the current one needs `CAP_SYS_NICE` (`EACCES`/`EPERM` otherwise).
pub fn set_nice(pid: u32, nice: i32) -> std::io::Result<()> {
    if !(-20..=19).contains(&nice) {
        return Err(std::io::Error::from(std::io::ErrorKind::InvalidInput));
    }
    let pid = libc::id_t::try_from(pid)
        .map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
    // SAFETY: setpriority takes plain integers and touches no memory of ours.
    let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, pid, nice) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// The nice value of process (thread) `pid` (`getpriority(PRIO_PROCESS)`).
pub fn nice_of(pid: u32) -> std::io::Result<i32> {
    let pid = libc::id_t::try_from(pid)
        .map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
    // getpriority may legitimately return -1: errno tells (cleared first).
    // SAFETY: clearing errno through the libc pointer to this thread's errno.
    unsafe { *libc::__errno_location() = 0 };
    // SAFETY: getpriority takes plain integers and touches no memory of ours.
    let v = unsafe { libc::getpriority(libc::PRIO_PROCESS, pid) };
    let e = std::io::Error::last_os_error();
    if v == -1 && e.raw_os_error().is_some_and(|c| c != 0) {
        Err(e)
    } else {
        Ok(v)
    }
}

/// Puts process (thread) `pid` under `SCHED_FIFO` at `priority` (1..=99; threads it creates
/// afterwards inherit it): it then runs before every `SCHED_OTHER` thread of its CPU and
/// preempts lower real-time priorities as soon as it is woken. Needs `CAP_SYS_NICE` or an
/// `RLIMIT_RTPRIO` of at least `priority` (`EPERM` otherwise). The kernel's real-time
/// throttling (`/proc/sys/kernel/sched_rt_runtime_us`, 95 % by default) keeps a runaway
/// real-time process from starving the rest of the system entirely.
pub fn set_fifo(pid: u32, priority: i32) -> std::io::Result<()> {
    if !(1..=99).contains(&priority) {
        return Err(std::io::Error::from(std::io::ErrorKind::InvalidInput));
    }
    let pid = libc::pid_t::try_from(pid)
        .map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a live sched_param; the call reads it and nothing else of ours.
    let rc = unsafe { libc::sched_setscheduler(pid, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// The kernel's `struct sched_attr` (`sched_setattr(2)`), its first published size
/// (`SCHED_ATTR_SIZE_VER0`, 48 bytes: no utilisation clamps).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy)]
struct SchedAttr {
    size: u32,
    sched_policy: u32,
    sched_flags: u64,
    sched_nice: i32,
    sched_priority: u32,
    sched_runtime: u64,
    sched_deadline: u64,
    sched_period: u64,
}

/// The shortest and the longest slice the kernel accepts for a normal-policy process
/// (it clamps to 0.1–100 ms).
pub const SLICE_US_RANGE: core::ops::RangeInclusive<u32> = 100..=100_000;

/// Gives process (thread) `pid` a time slice of `slice_us` µs under its normal policy
/// (`SCHED_OTHER`, `SCHED_BATCH` or `SCHED_IDLE`, kept, with its nice value and flags):
/// `sched_setattr(2)` with `sched_runtime`, the custom slices of the EEVDF scheduler (Linux
/// 6.12 and later). A shorter slice is an earlier virtual deadline: a woken process with a
/// shorter slice than the running one preempts it, and among runnable processes of equal
/// standing the one with the shortest slice runs first. Needs no privilege. Errors:
/// `InvalidInput` for a slice outside [`SLICE_US_RANGE`] or a process under a real-time or
/// deadline policy; `Unsupported` where the kernel accepted the call but kept its own slice
/// (before Linux 6.12: the slice is read back); the call's own error otherwise (a sandbox
/// refusing it).
pub fn set_slice(pid: u32, slice_us: u32) -> std::io::Result<()> {
    let mut attr = sched_attr_of(pid)?;
    if !SLICE_US_RANGE.contains(&slice_us) || !is_normal_policy(attr.sched_policy) {
        return Err(std::io::Error::from(std::io::ErrorKind::InvalidInput));
    }
    attr.size = core::mem::size_of::<SchedAttr>() as u32;
    attr.sched_runtime = u64::from(slice_us) * 1000;
    let tid = libc::pid_t::try_from(pid)
        .map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
    // SAFETY: `attr` is a live sched_attr whose `size` is its own; the kernel only reads it.
    let rc = unsafe { libc::syscall(libc::SYS_sched_setattr, tid, &attr as *const SchedAttr, 0) };
    if rc != 0 {
        let e = std::io::Error::last_os_error();
        return Err(std::io::Error::new(e.kind(), format!("sched_setattr: {e}")));
    }
    if slice_of(pid)? != Some(slice_us) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            "this kernel does not take per-process time slices (EEVDF custom slices, Linux 6.12+)",
        ));
    }
    Ok(())
}

/// Whether `policy` is one of the normal (fair) policies.
fn is_normal_policy(policy: u32) -> bool {
    [libc::SCHED_OTHER, libc::SCHED_BATCH, libc::SCHED_IDLE]
        .iter()
        .any(|&p| policy == p as u32)
}

/// Whether `policy` is one of the real-time policies.
fn is_realtime_policy(policy: u32) -> bool {
    [libc::SCHED_FIFO, libc::SCHED_RR]
        .iter()
        .any(|&p| policy == p as u32)
}

/// Process (thread) `pid`'s scheduling attributes (`sched_getattr(2)`).
fn sched_attr_of(pid: u32) -> std::io::Result<SchedAttr> {
    let tid = libc::pid_t::try_from(pid)
        .map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
    let mut attr = SchedAttr::default();
    let size = core::mem::size_of::<SchedAttr>() as libc::c_uint;
    // SAFETY: `attr` is a live, writable sched_attr of `size` bytes; the kernel writes at most
    // `size` bytes into it.
    let rc = unsafe {
        libc::syscall(
            libc::SYS_sched_getattr,
            tid,
            &mut attr as *mut SchedAttr,
            size,
            0,
        )
    };
    if rc == 0 {
        Ok(attr)
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// What the scheduler says of a process (one `sched_getattr(2)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SchedParams {
    /// Its real-time priority under `SCHED_FIFO`/`SCHED_RR`, `None` under the other policies.
    pub rt_priority: Option<i32>,
    /// Its time slice in µs under a normal policy (custom or the kernel's default), `None`
    /// under the others and on kernels that report none (before Linux 6.12).
    pub slice_us: Option<u32>,
    /// Its nice value (0 under the non-normal policies).
    pub nice: i32,
}

/// Process (thread) `pid`'s scheduling parameters ([`SchedParams`]).
pub fn sched_params_of(pid: u32) -> std::io::Result<SchedParams> {
    let attr = sched_attr_of(pid)?;
    let normal = is_normal_policy(attr.sched_policy);
    let realtime = is_realtime_policy(attr.sched_policy);
    let us = u32::try_from(attr.sched_runtime / 1000).unwrap_or(u32::MAX);
    Ok(SchedParams {
        rt_priority: realtime.then(|| i32::try_from(attr.sched_priority).unwrap_or(i32::MAX)),
        slice_us: (normal && us > 0).then_some(us),
        nice: if normal { attr.sched_nice } else { 0 },
    })
}

/// The time slice the scheduler gives process (thread) `pid`, in µs: a custom one
/// ([`set_slice`]) or the kernel's default ([`SchedParams::slice_us`]).
pub fn slice_of(pid: u32) -> std::io::Result<Option<u32>> {
    Ok(sched_params_of(pid)?.slice_us)
}

/// Whether this kernel takes custom time slices ([`set_slice`]): tried on a short-lived thread
/// of this process (which then exits), so nothing of the caller changes.
pub fn probe_slice() -> bool {
    std::thread::spawn(|| {
        // SAFETY: gettid takes no arguments.
        let tid = u32::try_from(unsafe { libc::gettid() }).unwrap_or(0);
        set_slice(tid, *SLICE_US_RANGE.start()).is_ok()
    })
    .join()
    .unwrap_or(false)
}

/// Whether this process may put a thread under `SCHED_FIFO` at `priority`: tried on a
/// short-lived thread of its own (which then exits), so nothing of the caller changes.
pub fn probe_fifo(priority: i32) -> std::io::Result<()> {
    std::thread::spawn(move || {
        // SAFETY: gettid takes no arguments.
        let tid = unsafe { libc::gettid() };
        set_fifo(u32::try_from(tid).unwrap_or(0), priority)
    })
    .join()
    .unwrap_or_else(|_| Err(std::io::Error::other("probe thread panicked")))
}

/// The real-time priority of process (thread) `pid`: `Some(priority)` under `SCHED_FIFO` or
/// `SCHED_RR`, `None` under the normal policies ([`SchedParams::rt_priority`]).
pub fn rt_priority_of(pid: u32) -> std::io::Result<Option<i32>> {
    Ok(sched_params_of(pid)?.rt_priority)
}

/// A periodic `CLOCK_MONOTONIC` timer (a `timerfd`) for paced sources: ticks at `first_ns`,
/// `first_ns + period_ns`, … (absolute, so pacing does not drift).
///
/// Unlike a `clock_nanosleep` to each deadline, the kernel re-arms the timer itself when it
/// fires, so a source that publishes and then waits arms nothing after its publish. That
/// matters on one CPU: the rest of the source's turn after its publish (all of it, or what is
/// left when the consumer preempts it on its wake-up) mostly runs before the pipeline's next
/// stage, and arming a timer there (programming the clock event device, a VM exit in a guest:
/// about 8 µs on the machine of the README's figures) lands on the pipeline's critical path.
#[derive(Debug)]
pub struct Periodic {
    fd: std::os::fd::OwnedFd,
    /// Ticks read from the timer but not yet taken by [`Periodic::wait`].
    owed: u64,
}

impl Periodic {
    /// The period of `rate_hz` ticks per second, nanoseconds (rounded, at least 1); `None` for a
    /// rate that is not finite and positive (saturation: no pacing).
    pub fn period_ns(rate_hz: f64) -> Option<u64> {
        (rate_hz.is_finite() && rate_hz > 0.0).then(|| ((1e9 / rate_hz).round() as u64).max(1))
    }

    /// A timer whose first tick is at `first_ns` (`CLOCK_MONOTONIC`; in the past: at once) and
    /// then every `period_ns` (> 0).
    pub fn start(first_ns: u64, period_ns: u64) -> std::io::Result<Self> {
        use std::os::fd::FromRawFd;
        if period_ns == 0 {
            return Err(std::io::Error::from(std::io::ErrorKind::InvalidInput));
        }
        let ts = |ns: u64| libc::timespec {
            tv_sec: (ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (ns % 1_000_000_000) as libc::c_long,
        };
        // A first tick of 0 would disarm the timer: the earliest meaningful time instead.
        let spec = libc::itimerspec {
            it_interval: ts(period_ns),
            it_value: ts(first_ns.max(1)),
        };
        // SAFETY: plain integer arguments; the descriptor is owned below.
        let fd = unsafe { libc::timerfd_create(libc::CLOCK_MONOTONIC, libc::TFD_CLOEXEC) };
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: `fd` was just created and is owned by nothing else.
        let fd = unsafe { std::os::fd::OwnedFd::from_raw_fd(fd) };
        // SAFETY: `spec` is a live itimerspec; the old-value pointer may be null.
        let rc = unsafe {
            libc::timerfd_settime(
                std::os::fd::AsRawFd::as_raw_fd(&fd),
                libc::TFD_TIMER_ABSTIME,
                &spec,
                std::ptr::null_mut(),
            )
        };
        if rc != 0 {
            return Err(std::io::Error::last_os_error());
        }
        Ok(Self { fd, owed: 0 })
    }

    /// Blocks until the next tick is due and takes it: at once while earlier ticks are owed (a
    /// source that fell behind catches up, one sample per tick, as with absolute deadlines).
    /// `Ok(false)` if a signal interrupted the wait (no tick taken).
    pub fn wait(&mut self) -> std::io::Result<bool> {
        if self.owed == 0 {
            let mut buf = [0u8; 8];
            // SAFETY: `buf` is 8 writable bytes, the size a timerfd read needs.
            let n = unsafe {
                libc::read(
                    std::os::fd::AsRawFd::as_raw_fd(&self.fd),
                    buf.as_mut_ptr().cast(),
                    buf.len(),
                )
            };
            if n < 0 {
                let e = std::io::Error::last_os_error();
                return if e.raw_os_error() == Some(libc::EINTR) {
                    Ok(false)
                } else {
                    Err(e)
                };
            }
            if n != 8 {
                return Err(std::io::Error::from(std::io::ErrorKind::UnexpectedEof));
            }
            self.owed = u64::from_ne_bytes(buf);
        }
        self.owed = self.owed.saturating_sub(1);
        Ok(true)
    }
}

/// User + system CPU time of process `pid` so far, nanoseconds (`/proc/PID/stat`, clock-tick
/// resolution); `None` if it is gone.
pub fn cpu_time_ns(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces, so split after its ')').
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of stat(5): indices 11 and 12 after the name.
    let ticks: u64 = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    // SAFETY: sysconf takes a plain integer and has no memory effects.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    let hz = if hz > 0 { hz as u64 } else { 100 };
    Some(ticks * (1_000_000_000 / hz))
}

/// Blocks while `word` holds `expected`: `FUTEX_WAIT` (shared, so that processes mapping the
/// same memory meet), with a relative `CLOCK_MONOTONIC` timeout (`None`: none). Returns `Ok` on
/// a wake-up, a changed value (`EAGAIN`) or the timeout — the caller re-checks — and
/// `Err(Interrupted)` on a signal (`EINTR`).
pub fn futex_wait(
    word: &AtomicU32,
    expected: u32,
    timeout: Option<std::time::Duration>,
) -> std::io::Result<()> {
    let ts = timeout.map(|t| libc::timespec {
        tv_sec: t.as_secs().min(i64::MAX as u64) as libc::time_t,
        tv_nsec: t.subsec_nanos() as libc::c_long,
    });
    let ts_ptr = ts
        .as_ref()
        .map_or(std::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: `word` is a live, aligned u32; FUTEX_WAIT only reads it and the timespec, which
    // lives on this stack frame for the call (or is null: no timeout).
    let rc = unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAIT,
            expected,
            ts_ptr,
        )
    };
    if rc == 0 {
        return Ok(());
    }
    let e = std::io::Error::last_os_error();
    match e.raw_os_error() {
        Some(libc::EAGAIN) | Some(libc::ETIMEDOUT) => Ok(()),
        _ => Err(e),
    }
}

/// Wakes up to `n` waiters blocked in [`futex_wait`] on `word` (async-signal-safe: one syscall).
pub fn futex_wake(word: &AtomicU32, n: i32) -> std::io::Result<()> {
    // SAFETY: `word` is a live, aligned u32; FUTEX_WAKE does not access memory beyond it.
    let rc = unsafe { libc::syscall(libc::SYS_futex, word.as_ptr(), libc::FUTEX_WAKE, n) };
    if rc >= 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// A shared read-write mapping of a whole file (the wake words of [`crate::wake`]).
pub(crate) struct Mapping {
    ptr: std::ptr::NonNull<u8>,
    len: usize,
}

// SAFETY: the mapping is plain memory that stays mapped until `Drop`; everything placed in it
// is accessed through atomics.
unsafe impl Send for Mapping {}
// SAFETY: as above.
unsafe impl Sync for Mapping {}

impl Mapping {
    /// Maps `len` bytes of `file` shared, read-write.
    pub(crate) fn new(file: &std::fs::File, len: usize) -> std::io::Result<Self> {
        use std::os::fd::AsRawFd;
        // SAFETY: a fresh mapping (address chosen by the kernel) of an open file descriptor;
        // the result is checked for MAP_FAILED before use.
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if p == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error());
        }
        let ptr = std::ptr::NonNull::new(p.cast::<u8>())
            .ok_or_else(|| std::io::Error::other("mmap returned null"))?;
        Ok(Self { ptr, len })
    }

    /// The mapping's first bytes as a `T` made of atomics (page-aligned, zero-initialised by the
    /// kernel for a fresh file).
    pub(crate) fn as_atomics<T: AtomicsOnly>(&self) -> &T {
        assert!(size_of::<T>() <= self.len);
        // SAFETY: the mapping is page-aligned, at least `size_of::<T>()` long and lives as long
        // as `&self`; `T: AtomicsOnly` is valid for any bit pattern (zero included) and is only
        // accessed through shared references to atomics.
        unsafe { &*self.ptr.as_ptr().cast::<T>() }
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: `ptr`/`len` are exactly what mmap returned; nothing borrows the mapping any
        // more (`as_atomics` borrows `self`).
        unsafe {
            libc::munmap(self.ptr.as_ptr().cast(), self.len);
        }
    }
}

/// Types made only of atomic integers (`#[repr(C)]`): valid for every bit pattern, so they may be
/// laid over shared memory.
///
/// # Safety
/// Implement only for `#[repr(C)]` structs whose fields are all `Atomic*` integers.
pub(crate) unsafe trait AtomicsOnly {}

/// The termination signal (SIGINT or SIGTERM) received so far, if any ([`install_termination_handler`]).
static TERMINATION: AtomicI32 = AtomicI32::new(0);
/// Futex words to bump and wake when a termination signal arrives (the waiting loops' words).
/// A service has one loop; a test process may run a whole graph's loops in threads.
static SIGNAL_WAKES: [AtomicPtr<AtomicU32>; 64] =
    [const { AtomicPtr::new(std::ptr::null_mut()) }; 64];
/// Signal handlers running right now (a slot is released only when this is zero).
static IN_HANDLER: AtomicUsize = AtomicUsize::new(0);

extern "C" fn on_termination(sig: libc::c_int) {
    IN_HANDLER.fetch_add(1, Ordering::SeqCst);
    TERMINATION.store(sig, Ordering::SeqCst);
    for slot in &SIGNAL_WAKES {
        let p = slot.load(Ordering::SeqCst);
        if !p.is_null() {
            // SAFETY: a registered word stays valid until its `SignalWake` is dropped, which
            // clears the slot and then waits for running handlers (IN_HANDLER) to finish.
            let word = unsafe { &*p };
            word.fetch_add(1, Ordering::SeqCst);
            let _ = futex_wake(word, i32::MAX);
        }
    }
    IN_HANDLER.fetch_sub(1, Ordering::SeqCst);
}

/// Installs lodestar's SIGINT/SIGTERM handler (idempotent; without `SA_RESTART`, so that a
/// blocked wait returns): it records the signal ([`termination_signal`]) and wakes every
/// registered waiting loop (`SignalWake`), so that a signal arriving just before a loop blocks
/// is not lost.
pub fn install_termination_handler() -> std::io::Result<()> {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction is valid; the handler is an `extern "C" fn(c_int)` that
        // only uses atomics and the futex syscall (async-signal-safe); the mask blocks both
        // termination signals while it runs.
        let rc = unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_termination as *const () as libc::sighandler_t;
            sa.sa_mask = termination_set();
            sa.sa_flags = 0;
            libc::sigaction(sig, &sa, std::ptr::null_mut())
        };
        if rc != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// The termination signal received since [`install_termination_handler`], if any (it stays set:
/// a process that was asked to stop stays asked).
pub fn termination_signal() -> Option<i32> {
    match TERMINATION.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// A futex word that the termination handler wakes while this value lives.
pub(crate) struct SignalWake {
    slot: usize,
}

impl SignalWake {
    /// Registers `word` (which must outlive the returned value); `None` if every slot is taken.
    pub(crate) fn register(word: &AtomicU32) -> Option<Self> {
        let p = word as *const AtomicU32 as *mut AtomicU32;
        SIGNAL_WAKES.iter().enumerate().find_map(|(slot, s)| {
            s.compare_exchange(std::ptr::null_mut(), p, Ordering::SeqCst, Ordering::SeqCst)
                .ok()
                .map(|_| Self { slot })
        })
    }
}

impl Drop for SignalWake {
    fn drop(&mut self) {
        SIGNAL_WAKES[self.slot].store(std::ptr::null_mut(), Ordering::SeqCst);
        // A handler that read the pointer before the store may still be using it.
        while IN_HANDLER.load(Ordering::SeqCst) > 0 {
            std::hint::spin_loop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ticks are never early (tick `k` at or after `first + k·period`), and a reader that fell
    /// behind takes the ticks it owes without waiting, one per call, then waits again.
    #[test]
    fn a_periodic_timer_is_never_early_and_owes_missed_ticks() {
        let now = || lodestar_msgs::monotonic_now_ns();
        let period = 5_000_000;
        let first = now() + period;
        let mut t = Periodic::start(first, period).unwrap();
        // Ticks taken so far: the next one taken is tick `taken`.
        let mut taken = 0;
        for _ in 0..3 {
            assert!(t.wait().unwrap());
            assert!(now() >= first + taken * period, "tick {taken} early");
            taken += 1;
        }
        // A loaded machine may have delayed those waits past later ticks, read with them: take
        // those first, so that the next wait reads the timer again.
        while t.owed > 0 {
            assert!(t.wait().unwrap());
            taken += 1;
        }
        // Fall 4+ periods behind: the next read finds at least 4 expirations (the sleep is
        // never short), takes one and owes the rest.
        std::thread::sleep(std::time::Duration::from_nanos(4 * period + period / 2));
        assert!(t.wait().unwrap());
        taken += 1;
        let owed = t.owed;
        assert!(owed >= 3, "owed {owed}");
        for _ in 0..owed {
            assert!(t.wait().unwrap());
            taken += 1;
        }
        assert_eq!(t.owed, 0);
        // Every tick taken so far came in order; the next is never before its time.
        assert!(t.wait().unwrap());
        assert!(now() >= first + taken * period, "tick {taken} early");
        // Rates to periods: exact for the bench's rates, none without a finite positive rate.
        assert_eq!(Periodic::period_ns(1000.0), Some(1_000_000));
        assert_eq!(Periodic::period_ns(12.5), Some(80_000_000));
        assert_eq!(Periodic::period_ns(3.0), Some(333_333_333));
        for r in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(Periodic::period_ns(r), None, "{r}");
        }
        // A first tick in the past fires at once; a zero period is refused.
        let mut p = Periodic::start(1, period).unwrap();
        assert!(p.wait().unwrap());
        assert_eq!(
            Periodic::start(first, 0).unwrap_err().kind(),
            std::io::ErrorKind::InvalidInput
        );
    }

    #[test]
    fn nice_is_set_on_another_process_and_checked() {
        let mut child = Command::new("sleep").arg("30").spawn().unwrap();
        let before = nice_of(child.id()).unwrap();
        let target = (before + 7).min(19);
        set_nice(child.id(), target).unwrap();
        assert_eq!(nice_of(child.id()).unwrap(), target);
        assert_eq!(
            set_nice(child.id(), 20).unwrap_err().kind(),
            std::io::ErrorKind::InvalidInput
        );
        send_signal(child.id(), SIGKILL);
        let _ = child.wait();
    }

    /// A slice is set on another process and read back (on a kernel with custom slices; an
    /// older one keeps what it had), its nice value kept; out-of-range slices are refused.
    #[test]
    fn a_slice_is_set_on_another_process_keeping_its_nice_value() {
        let mut child = Command::new("sleep").arg("30").spawn().unwrap();
        let before = slice_of(child.id()).unwrap();
        set_nice(child.id(), 5).unwrap();
        let set = set_slice(child.id(), 250);
        let after = slice_of(child.id()).unwrap();
        match &set {
            Ok(()) => assert_eq!(after, Some(250)),
            Err(e) => {
                assert_eq!(e.kind(), std::io::ErrorKind::Unsupported, "{e}");
                assert_eq!(after, before, "an older kernel keeps its slice");
            }
        }
        assert_eq!(probe_slice(), set.is_ok(), "the probe agrees");
        assert_eq!(
            sched_params_of(child.id()).unwrap(),
            SchedParams {
                rt_priority: None,
                slice_us: after,
                nice: 5
            }
        );
        assert_eq!(nice_of(child.id()).unwrap(), 5, "the nice value is kept");
        // SAFETY: `param` is a live sched_param; plain integer arguments otherwise.
        let batch = unsafe {
            let param = libc::sched_param { sched_priority: 0 };
            libc::sched_setscheduler(child.id() as libc::pid_t, libc::SCHED_BATCH, &param)
        };
        assert_eq!(batch, 0, "{}", std::io::Error::last_os_error());
        assert_eq!(set_slice(child.id(), 300).is_ok(), set.is_ok());
        // SAFETY: plain integer argument.
        let policy = unsafe { libc::sched_getscheduler(child.id() as libc::pid_t) };
        assert_eq!(policy, libc::SCHED_BATCH, "the policy is kept");
        assert_eq!(nice_of(child.id()).unwrap(), 5);
        for bad in [0, 99, 100_001] {
            assert_eq!(
                set_slice(child.id(), bad).unwrap_err().kind(),
                std::io::ErrorKind::InvalidInput
            );
        }
        send_signal(child.id(), SIGKILL);
        let _ = child.wait();
    }

    /// As root (or with an `RLIMIT_RTPRIO`) the policy is set and read back; without the
    /// privilege the call fails with `EPERM` and changes nothing. Out-of-range priorities are
    /// refused either way.
    #[test]
    fn fifo_is_set_on_another_process_or_refused_without_the_privilege() {
        let mut child = Command::new("sleep").arg("30").spawn().unwrap();
        assert_eq!(rt_priority_of(child.id()).unwrap(), None);
        let fifo = set_fifo(child.id(), 7);
        match &fifo {
            Ok(()) => assert_eq!(rt_priority_of(child.id()).unwrap(), Some(7)),
            Err(e) => {
                assert_eq!(e.raw_os_error(), Some(libc::EPERM), "{e}");
                assert_eq!(rt_priority_of(child.id()).unwrap(), None);
            }
        }
        // SAFETY: plain integer argument.
        let policy = unsafe { libc::sched_getscheduler(child.id() as libc::pid_t) };
        assert_eq!(
            policy == libc::SCHED_FIFO,
            fifo.is_ok(),
            "the kernel's own reading"
        );
        let params = sched_params_of(child.id()).unwrap();
        assert_eq!(params.rt_priority, fifo.is_ok().then_some(7));
        if params.rt_priority.is_some() {
            assert_eq!(
                (params.slice_us, params.nice),
                (None, 0),
                "no slice under FIFO"
            );
        }
        // The probe agrees with what was possible on the child, and changes nothing here.
        assert_eq!(
            probe_fifo(7).is_ok(),
            rt_priority_of(child.id()).unwrap() == Some(7)
        );
        assert_eq!(rt_priority_of(std::process::id()).unwrap(), None);
        for bad in [0, 100] {
            assert_eq!(
                set_fifo(child.id(), bad).unwrap_err().kind(),
                std::io::ErrorKind::InvalidInput
            );
        }
        send_signal(child.id(), SIGKILL);
        let _ = child.wait();
    }

    #[test]
    fn names_and_signals() {
        assert_eq!(signal_name(SIGKILL), "SIGKILL");
        assert_eq!(signal_name(64), "signal 64");
        let mut child = Command::new("sleep").arg("30").spawn().unwrap();
        assert!(send_signal(child.id(), SIGTERM));
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(child.wait().unwrap().signal(), Some(SIGTERM));
        assert!(!send_signal(0, SIGTERM));
    }
}
