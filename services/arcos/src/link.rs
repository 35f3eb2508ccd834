//! [`SplitLink`]: the base's byte link with its reads done by a reader thread of its own.
//!
//! The driver's session reads and writes one [`Link`]. To apply a controller command the moment
//! it arrives (not at the next SIP), the device thread must never sit in a serial or socket read:
//! a reader thread blocks in the transport's reads instead, queues the bytes and wakes the device
//! thread (the `wake` callback). The session's reads then only take queued bytes, waiting on a
//! condition variable for the rest of a packet within its read timeout.

use lodestar_drivers::transport::{Endpoint, Link, TransportError, connect_tcp, open_serial};
use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::net::{Shutdown, TcpStream};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

#[derive(Default)]
struct Queue {
    bytes: VecDeque<u8>,
    closed: bool,
}

#[derive(Default)]
struct Inbound {
    queue: Mutex<Queue>,
    cond: Condvar,
}

impl Inbound {
    fn lock(&self) -> MutexGuard<'_, Queue> {
        self.queue.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// A [`Link`] whose reads come from a reader thread (see the module docs).
pub struct SplitLink {
    inbound: Arc<Inbound>,
    writer: Box<dyn Write + Send>,
    read_timeout: Duration,
    closer: Option<TcpStream>,
}

impl SplitLink {
    /// Opens `endpoint` (TCP within `timeout`, or a serial port raw 8N1) and starts its reader
    /// thread; `wake` is called after every chunk of bytes and when the link closes.
    pub fn open(
        endpoint: &Endpoint,
        timeout: Duration,
        wake: impl Fn() + Send + 'static,
    ) -> Result<Self, TransportError> {
        let inbound = Arc::new(Inbound::default());
        let (reader, writer, closer): (Box<dyn Read + Send>, Box<dyn Write + Send>, _) =
            match endpoint {
                Endpoint::Tcp { addr } => {
                    let err = |source| TransportError::Tcp {
                        addr: addr.clone(),
                        source,
                    };
                    let s = connect_tcp(addr, timeout)?;
                    let r = s.try_clone().map_err(err)?;
                    r.set_read_timeout(None).map_err(err)?;
                    let c = s.try_clone().map_err(err)?;
                    (Box::new(r), Box::new(s), Some(c))
                }
                Endpoint::Serial { path, baud } => {
                    let err = |source| TransportError::Serial {
                        path: path.clone(),
                        source,
                    };
                    let p = open_serial(path, *baud)?;
                    let mut r = p.try_clone_native().map_err(err)?;
                    // Long: the reader only wakes to notice that the link was dropped.
                    serialport::SerialPort::set_timeout(&mut r, Duration::from_secs(1))
                        .map_err(err)?;
                    (Box::new(r), Box::new(p), None)
                }
            };
        let shared = inbound.clone();
        std::thread::Builder::new()
            .name("arcos-reader".into())
            .spawn(move || read_loop(reader, &shared, wake))
            .map_err(|source| TransportError::Tcp {
                addr: endpoint.to_string(),
                source,
            })?;
        Ok(Self {
            inbound,
            writer,
            read_timeout: Duration::from_millis(100),
            closer,
        })
    }
}

/// The reader thread: blocking reads until the link closes or the [`SplitLink`] is dropped.
fn read_loop(mut reader: Box<dyn Read + Send>, inbound: &Arc<Inbound>, wake: impl Fn()) {
    let mut buf = [0u8; 512];
    loop {
        match reader.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => {
                inbound.lock().bytes.extend(&buf[..n]);
                inbound.cond.notify_all();
                wake();
            }
            Err(e) if lodestar_drivers::transport::is_timeout(&e) => {
                // Nobody holds the link any more: stop.
                if Arc::strong_count(inbound) == 1 {
                    return;
                }
            }
            Err(_) => break,
        }
    }
    inbound.lock().closed = true;
    inbound.cond.notify_all();
    wake();
}

impl Read for SplitLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let deadline = Instant::now() + self.read_timeout;
        let mut q = self.inbound.lock();
        loop {
            if !q.bytes.is_empty() {
                let n = buf.len().min(q.bytes.len());
                for (dst, src) in buf.iter_mut().zip(q.bytes.drain(..n)) {
                    *dst = src;
                }
                return Ok(n);
            }
            if q.closed {
                return Ok(0);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(io::Error::new(io::ErrorKind::TimedOut, "no bytes"));
            }
            q = self
                .inbound
                .cond
                .wait_timeout(q, left)
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0);
        }
    }
}

impl Write for SplitLink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.writer.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.writer.flush()
    }
}

impl Link for SplitLink {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.read_timeout = timeout.max(Duration::from_millis(1));
        Ok(())
    }
}

impl Drop for SplitLink {
    fn drop(&mut self) {
        // TCP: unblocks the reader (it reads end of file). Serial: it notices within 1 s.
        if let Some(c) = &self.closer {
            let _ = c.shutdown(Shutdown::Both);
        }
    }
}
