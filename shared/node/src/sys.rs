//! The few operating-system calls the launcher needs that std does not offer: blocking and
//! waiting for termination signals, sending a signal to a pid, and asking the kernel to signal a
//! child when the launcher dies. This module holds the crate's only `unsafe` code.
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

#[cfg(test)]
mod tests {
    use super::*;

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
