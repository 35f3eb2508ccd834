//! Pseudo-terminals for the emulators (`openpty` via libc): the emulator owns the master side,
//! a client opens the slave's path (`/dev/pts/N`) like any serial device.
//!
//! This is the one module of the crate with `unsafe` code: the libc calls `openpty`, `fcntl`,
//! `tcgetattr`/`cfmakeraw`/`tcsetattr`, `tcflush`, `ioctl(TIOCNXCL)` and `poll`, and taking
//! ownership of the file descriptors `openpty` returns.
#![allow(unsafe_code)]

use super::Link;
use std::fs::File;
use std::io::{self, Read, Write};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A pseudo-terminal pair. The slave side is kept open by this object (so the master never reads
/// EIO while no client has the path open) and set to raw mode.
#[derive(Debug)]
pub struct Pty {
    master: File,
    slave: OwnedFd,
    path: PathBuf,
    read_timeout: Duration,
    write_timeout: Duration,
}

fn check(r: libc::c_int) -> io::Result<libc::c_int> {
    if r < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(r)
    }
}

fn set_cloexec(fd: RawFd, nonblock: bool) -> io::Result<()> {
    // SAFETY: `fd` is an open descriptor owned by the caller; F_SETFD/F_GETFL/F_SETFL take and
    // return plain integers and touch no memory.
    unsafe {
        check(libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC))?;
        if nonblock {
            let fl = check(libc::fcntl(fd, libc::F_GETFL))?;
            check(libc::fcntl(fd, libc::F_SETFL, fl | libc::O_NONBLOCK))?;
        }
    }
    Ok(())
}

fn make_raw(fd: RawFd) -> io::Result<()> {
    // SAFETY: `termios` is a plain C struct for which all-zero bytes are a valid value;
    // tcgetattr fills it from the open descriptor `fd`, cfmakeraw edits it in place, and
    // tcsetattr reads it. The pointer is to a live local for the duration of each call.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        check(libc::tcgetattr(fd, &mut t))?;
        libc::cfmakeraw(&mut t);
        t.c_cflag |= libc::CLOCAL | libc::CREAD;
        check(libc::tcsetattr(fd, libc::TCSANOW, &t))?;
    }
    Ok(())
}

/// Waits until `fd` is ready for `events` or `timeout` passes. Returns `Ok(false)` on timeout.
fn wait(fd: RawFd, events: libc::c_short, timeout: Duration) -> io::Result<bool> {
    let ms = timeout.as_millis().min(i32::MAX as u128) as libc::c_int;
    let mut p = libc::pollfd {
        fd,
        events,
        revents: 0,
    };
    // SAFETY: `p` is one valid pollfd living on the stack for the call; nfds = 1 matches it.
    let r = unsafe { libc::poll(&mut p, 1, ms) };
    if r < 0 {
        let e = io::Error::last_os_error();
        if e.kind() == io::ErrorKind::Interrupted {
            return Ok(false);
        }
        return Err(e);
    }
    Ok(r > 0)
}

impl Pty {
    /// Opens a new pseudo-terminal pair in raw mode.
    pub fn open() -> io::Result<Self> {
        let mut master: libc::c_int = -1;
        let mut slave: libc::c_int = -1;
        // SAFETY: the two out-pointers point to live locals; name, termios and winsize are
        // allowed to be null. On success both descriptors are new and owned by nobody else.
        check(unsafe {
            libc::openpty(
                &mut master,
                &mut slave,
                std::ptr::null_mut(),
                std::ptr::null(),
                std::ptr::null(),
            )
        })?;
        // SAFETY: openpty succeeded, so `master` and `slave` are open descriptors that this
        // function exclusively owns; each is wrapped exactly once.
        let (master, slave) =
            unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
        set_cloexec(master.as_raw_fd(), true)?;
        set_cloexec(slave.as_raw_fd(), false)?;
        make_raw(slave.as_raw_fd())?;
        let path = std::fs::read_link(format!("/proc/self/fd/{}", slave.as_raw_fd()))?;
        Ok(Self {
            master: File::from(master),
            slave,
            path,
            read_timeout: Duration::from_millis(100),
            write_timeout: Duration::from_millis(200),
        })
    }

    /// The path a client opens (`/dev/pts/N`).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Sets how long a write may wait for the client to drain the terminal before it fails with
    /// `TimedOut` (the emulator then drops the data, as a USB device would).
    pub fn set_write_timeout(&mut self, timeout: Duration) {
        self.write_timeout = timeout;
    }

    /// Discards everything queued in both directions (an emulated power cycle).
    pub fn flush_all(&self) -> io::Result<()> {
        // SAFETY: `slave` is an open terminal descriptor owned by `self`; tcflush takes integers.
        check(unsafe { libc::tcflush(self.slave.as_raw_fd(), libc::TCIOFLUSH) })?;
        Ok(())
    }

    /// Clears the terminal's exclusive mode (`TIOCEXCL`, set by a client opening the path with
    /// exclusive access) so that the path can be opened again after that client closed it.
    pub fn clear_exclusive(&self) -> io::Result<()> {
        // SAFETY: `slave` is an open terminal descriptor owned by `self`; TIOCNXCL takes no
        // argument.
        check(unsafe { libc::ioctl(self.slave.as_raw_fd(), libc::TIOCNXCL) })?;
        Ok(())
    }
}

impl Read for Pty {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let deadline = super::after(self.read_timeout);
        loop {
            match self.master.read(buf) {
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() || !wait(self.master.as_raw_fd(), libc::POLLIN, left)? {
                        return Err(io::Error::new(io::ErrorKind::TimedOut, "pty read timeout"));
                    }
                }
                // No client has the slave open and ours is held: EIO cannot happen, but a
                // hang-up is reported as a timeout-free error to the caller.
                r => return r,
            }
        }
    }
}

impl Write for Pty {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let deadline = super::after(self.write_timeout);
        loop {
            match self.master.write(buf) {
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() || !wait(self.master.as_raw_fd(), libc::POLLOUT, left)? {
                        return Err(io::Error::new(io::ErrorKind::TimedOut, "pty write timeout"));
                    }
                }
                r => return r,
            }
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Link for Pty {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.read_timeout = timeout.max(Duration::from_millis(1));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_pass_unchanged_both_ways() {
        let mut pty = Pty::open().unwrap();
        let mut client = crate::transport::open_serial(pty.path().to_str().unwrap(), 115_200)
            .expect("open the slave path");
        let all: Vec<u8> = (0..=255u8).collect();
        pty.write_all(&all).unwrap();
        let mut got = vec![0u8; 256];
        client.read_exact(&mut got).unwrap();
        assert_eq!(got, all);
        client.write_all(b"\r\n\x11\x13").unwrap();
        let mut got = [0u8; 4];
        pty.read_exact(&mut got).unwrap();
        assert_eq!(&got, b"\r\n\x11\x13");
        // Nothing more: a timeout, not a hang.
        pty.set_read_timeout(Duration::from_millis(20)).unwrap();
        let e = pty.read(&mut got).unwrap_err();
        assert!(crate::transport::is_timeout(&e));
    }
}
