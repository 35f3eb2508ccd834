//! The few operating-system calls the launcher needs that std does not offer: blocking and
//! waiting for termination signals, sending a signal to a pid, and asking the kernel to signal a
//! child when the launcher dies, CPU affinity, an absolute-deadline sleep for paced sources, and
//! the CPU time of a child. This module holds the crate's only `unsafe` code.
#![allow(unsafe_code)]

use std::process::Command;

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

/// Sleeps until `CLOCK_MONOTONIC` reaches `deadline_ns` (an absolute deadline: pacing does not
/// drift); returns at once for a deadline in the past, early (`false`) if a signal arrived.
/// For paced sources only (the bench scan source): the data path never sleeps.
pub fn sleep_until_ns(deadline_ns: u64) -> bool {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `ts` is a live timespec; the remaining-time pointer may be null with TIMER_ABSTIME.
    let rc = unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
    rc != libc::EINTR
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

#[cfg(test)]
mod tests {
    use super::*;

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
