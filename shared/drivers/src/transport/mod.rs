//! Byte transports for the device sessions: serial ports (`serialport`), TCP (MobileSim, the
//! ARCOS emulator) and pseudo-terminals (the emulators, [`pty`]).
//!
//! A session runs over any [`Link`]: `Read + Write` plus a read timeout. A read that times out
//! returns an error for which [`is_timeout`] is true (`TimedOut` or `WouldBlock`); any other
//! error (or a read of 0 bytes) means the link is gone.

pub mod pty;

use std::io::{self, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// A byte link with a read timeout.
pub trait Link: Read + Write + Send {
    /// Sets the timeout of the following reads (clamped to at least 1 ms).
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()>;
}

/// Whether an I/O error is a read timeout rather than a broken link.
pub fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
    )
}

/// `now + d`, saturating (a huge configured timeout must not overflow `Instant`): at most a
/// day ahead.
pub(crate) fn after(d: Duration) -> std::time::Instant {
    later(std::time::Instant::now(), d)
}

/// `t + d`, saturating like [`after`].
pub(crate) fn later(t: std::time::Instant, d: Duration) -> std::time::Instant {
    let d = d.min(Duration::from_secs(86_400));
    t.checked_add(d).unwrap_or(t)
}

fn at_least_1ms(t: Duration) -> Duration {
    t.max(Duration::from_millis(1))
}

impl Link for TcpStream {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        TcpStream::set_read_timeout(self, Some(at_least_1ms(timeout)))
    }
}

impl Link for serialport::TTYPort {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        serialport::SerialPort::set_timeout(self, at_least_1ms(timeout)).map_err(io::Error::from)
    }
}

impl Link for Box<dyn serialport::SerialPort> {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.set_timeout(at_least_1ms(timeout))
            .map_err(io::Error::from)
    }
}

impl<L: Link + ?Sized> Link for Box<L> {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        (**self).set_read_timeout(timeout)
    }
}

/// Errors opening a transport.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The serial port could not be opened or configured.
    #[error("cannot open serial port {path}: {source}")]
    Serial {
        /// The device path.
        path: String,
        /// The cause.
        source: serialport::Error,
    },
    /// The TCP connection failed.
    #[error("cannot connect to {addr}: {source}")]
    Tcp {
        /// The address.
        addr: String,
        /// The cause.
        source: io::Error,
    },
    /// The endpoint text is not `PATH` or `tcp:HOST:PORT`.
    #[error("invalid endpoint {0:?}: expected a device path or tcp:HOST:PORT")]
    BadEndpoint(String),
}

/// Where a device is: a serial device path or a TCP address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// A serial device (`/dev/ttyACM0`, `/dev/ttyS0`, a pty path).
    Serial {
        /// The device path.
        path: String,
        /// Bit rate (irrelevant on USB CDC-ACM and ptys).
        baud: u32,
    },
    /// A TCP server (`127.0.0.1:8101`).
    Tcp {
        /// `HOST:PORT`.
        addr: String,
    },
}

impl Endpoint {
    /// Parses `tcp:HOST:PORT` or a device path; `baud` is used for a path.
    pub fn parse(text: &str, baud: u32) -> Result<Self, TransportError> {
        if let Some(addr) = text.strip_prefix("tcp:") {
            if addr
                .rsplit_once(':')
                .is_none_or(|(h, p)| h.is_empty() || p.parse::<u16>().is_err())
            {
                return Err(TransportError::BadEndpoint(text.to_owned()));
            }
            return Ok(Endpoint::Tcp {
                addr: addr.to_owned(),
            });
        }
        if text.is_empty() {
            return Err(TransportError::BadEndpoint(text.to_owned()));
        }
        Ok(Endpoint::Serial {
            path: text.to_owned(),
            baud,
        })
    }

    /// Opens the endpoint. TCP connects within `timeout`; a serial port is opened raw, 8N1, no
    /// flow control.
    pub fn open(&self, timeout: Duration) -> Result<Box<dyn Link>, TransportError> {
        match self {
            Endpoint::Serial { path, baud } => Ok(Box::new(open_serial(path, *baud)?)),
            Endpoint::Tcp { addr } => Ok(Box::new(connect_tcp(addr, timeout)?)),
        }
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Endpoint::Serial { path, .. } => write!(f, "{path}"),
            Endpoint::Tcp { addr } => write!(f, "tcp:{addr}"),
        }
    }
}

/// Opens a serial port raw, 8N1, no flow control, exclusive access.
pub fn open_serial(path: &str, baud: u32) -> Result<serialport::TTYPort, TransportError> {
    serialport::new(path, baud)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .timeout(Duration::from_millis(100))
        .open_native()
        .map_err(|source| TransportError::Serial {
            path: path.to_owned(),
            source,
        })
}

/// Connects to a TCP server within `timeout`, with `TCP_NODELAY` (packets are small).
pub fn connect_tcp(addr: &str, timeout: Duration) -> Result<TcpStream, TransportError> {
    let err = |source| TransportError::Tcp {
        addr: addr.to_owned(),
        source,
    };
    let mut last = io::Error::new(io::ErrorKind::NotFound, "address resolved to nothing");
    for a in addr.to_socket_addrs().map_err(err)? {
        match TcpStream::connect_timeout(&a, at_least_1ms(timeout)) {
            Ok(s) => {
                s.set_nodelay(true).map_err(err)?;
                s.set_write_timeout(Some(Duration::from_secs(1)))
                    .map_err(err)?;
                return Ok(s);
            }
            Err(e) => last = e,
        }
    }
    Err(err(last))
}

/// An in-memory link for tests: reads come from a script, writes are recorded; an exhausted
/// script reads as a timeout. With [`ScriptedLink::responder`], each write releases the next
/// scripted reply (a device that answers requests).
#[derive(Debug, Default)]
pub struct ScriptedLink {
    /// Bytes readable now.
    pub input: std::collections::VecDeque<u8>,
    /// Replies released one per write, in order.
    pub replies: std::collections::VecDeque<Vec<u8>>,
    /// Everything written.
    pub output: Vec<u8>,
    /// Largest chunk returned by one read (0 = unlimited).
    pub chunk: usize,
}

impl ScriptedLink {
    /// A link that will read `input`.
    pub fn new(input: &[u8]) -> Self {
        Self {
            input: input.iter().copied().collect(),
            ..Self::default()
        }
    }

    /// A link whose `k`-th write makes `replies[k]` readable.
    pub fn responder(replies: Vec<Vec<u8>>) -> Self {
        Self {
            replies: replies.into(),
            ..Self::default()
        }
    }
}

impl Read for ScriptedLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.input.is_empty() {
            return Err(io::Error::new(io::ErrorKind::TimedOut, "script exhausted"));
        }
        let mut n = buf.len().min(self.input.len());
        if self.chunk > 0 {
            n = n.min(self.chunk);
        }
        for b in buf.iter_mut().take(n) {
            *b = self.input.pop_front().unwrap_or(0);
        }
        Ok(n)
    }
}

impl Write for ScriptedLink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.output.extend_from_slice(buf);
        if let Some(r) = self.replies.pop_front() {
            self.input.extend(r);
        }
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Link for ScriptedLink {
    fn set_read_timeout(&mut self, _timeout: Duration) -> io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_parse() {
        assert_eq!(
            Endpoint::parse("tcp:127.0.0.1:8101", 9600).unwrap(),
            Endpoint::Tcp {
                addr: "127.0.0.1:8101".into()
            }
        );
        assert_eq!(
            Endpoint::parse("/dev/ttyS0", 9600).unwrap(),
            Endpoint::Serial {
                path: "/dev/ttyS0".into(),
                baud: 9600
            }
        );
        assert!(Endpoint::parse("tcp:nohost", 9600).is_err());
        assert!(Endpoint::parse("tcp::80", 9600).is_err());
        assert!(Endpoint::parse("", 9600).is_err());
    }

    #[test]
    fn huge_timeouts_saturate() {
        let t = after(Duration::MAX);
        assert!(t > std::time::Instant::now());
        let _ = later(t, Duration::MAX);
    }

    #[test]
    fn a_missing_serial_port_is_an_error() {
        assert!(matches!(
            open_serial("/dev/lodestar-does-not-exist", 115_200),
            Err(TransportError::Serial { .. })
        ));
    }
}
