//! The conventional transport: the same chain over Unix domain stream sockets, each message a
//! little-endian `u32` length followed by the bincode encoding ([`crate::payload`]).
//!
//! Every consumer listens on its own socket per input and blocks in `read` (through a 64 KiB
//! `BufReader`, so a whole message usually costs one `read`); every producer writes each message
//! with one `write_all` per consumer. The stages do the real services' work
//! ([`crate::work`]); one message per hop (orientation → control carries the estimate with its
//! observation). The supervisor reads two sockets (observations, commands) and blocks in
//! `poll(2)` on both. Sends block when a consumer lags (stream sockets have no latest-value
//! mode), so this transport never drops: at saturation the source is throttled to the slowest
//! consumer instead.

use crate::payload::{MAX_WIRE_BYTES, Payload, decode_into, encode_into};
use crate::stage::{
    Consumers, Pacer, Recorder, Relay, STOP_SEQ, SUPERVISOR_LINKS, StageReport, StageSpec,
    announce_ready, await_go, dispatch, relay,
};
use crate::work::{SupervisorWork, WorkError, bench_scan};
use lodestar_msgs::{Header, LandmarkObservation, VelocityCommand, monotonic_now_ns};
use std::io::{self, BufReader, Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;

/// Bytes of the length prefix.
const LEN_BYTES: usize = 4;

/// The read buffer of every input.
const READ_BUFFER: usize = 64 * 1024;

/// Runs this process's stage of a UDS chain.
pub fn run_stage(spec: &StageSpec) -> io::Result<StageReport> {
    if spec.is_source() {
        return source(spec);
    }
    dispatch(spec, Uds(spec))
}

impl From<WorkError> for io::Error {
    fn from(e: WorkError) -> Self {
        io::Error::other(e)
    }
}

/// The UDS consumer loops of one stage.
struct Uds<'a>(&'a StageSpec);

impl Consumers for Uds<'_> {
    type Error = io::Error;

    fn relay<I: Payload, O: Payload, W: Relay<I, O>>(self, work: W) -> io::Result<StageReport> {
        relay_stage::<I, O, W>(self.0, work)
    }

    fn sink<I: Payload>(self) -> io::Result<StageReport> {
        sink_stage::<I>(self.0)
    }

    fn supervisor(self) -> io::Result<StageReport> {
        supervisor(self.0)
    }
}

/// A producer's connections and its encode buffer.
struct Out {
    streams: Vec<UnixStream>,
    buf: Vec<u8>,
    sent: u64,
}

impl Out {
    fn connect(spec: &StageSpec, link: usize) -> io::Result<Self> {
        let streams = spec
            .consumers_of(link)
            .into_iter()
            .map(|c| UnixStream::connect(spec.socket_path(c, link)))
            .collect::<io::Result<Vec<_>>>()?;
        Ok(Self {
            streams,
            buf: vec![0u8; LEN_BYTES + MAX_WIRE_BYTES],
            sent: 0,
        })
    }

    /// Encodes `sample` once and writes it to every consumer.
    fn send<T: Payload>(&mut self, sample: &T) -> io::Result<()> {
        let n = encode_into(sample, &mut self.buf[LEN_BYTES..]).map_err(io::Error::other)?;
        let len = u32::try_from(n).map_err(io::Error::other)?;
        self.buf[..LEN_BYTES].copy_from_slice(&len.to_le_bytes());
        for s in &mut self.streams {
            s.write_all(&self.buf[..LEN_BYTES + n])?;
        }
        if sample.header().seq != STOP_SEQ {
            self.sent += 1;
        }
        Ok(())
    }
}

/// A consumer's listening socket for one input (removed when dropped).
struct Input {
    path: PathBuf,
    listener: UnixListener,
}

impl Input {
    fn bind(spec: &StageSpec, link: usize) -> io::Result<Self> {
        let path = spec.socket_path((spec.index, spec.branch), link);
        let _ = std::fs::remove_file(&path);
        let listener = UnixListener::bind(&path)?;
        Ok(Self { path, listener })
    }

    /// Waits for the producer's connection.
    fn accept(&self) -> io::Result<BufReader<UnixStream>> {
        let (stream, _) = self.listener.accept()?;
        Ok(BufReader::with_capacity(READ_BUFFER, stream))
    }
}

impl Drop for Input {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Reads the next framed message into `buf`; `Ok(None)` at a clean end of stream. With it, the
/// time the blocking read of its length returned (`CLOCK_MONOTONIC`): the reader's wake-up, as
/// a graph process's wait loop stamps it; the body's read and decoding are the reader's work.
fn read_frame<'b>(r: &mut impl Read, buf: &'b mut [u8]) -> io::Result<Option<(&'b [u8], u64)>> {
    let mut len = [0u8; LEN_BYTES];
    match r.read_exact(&mut len) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => return Ok(None),
        Err(e) => return Err(e),
    }
    let woke = monotonic_now_ns();
    let n = u32::from_le_bytes(len) as usize;
    let Some(body) = buf.get_mut(..n) else {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("frame of {n} bytes exceeds {MAX_WIRE_BYTES}"),
        ));
    };
    r.read_exact(body)?;
    Ok(Some((body, woke)))
}

fn source(spec: &StageSpec) -> io::Result<StageReport> {
    let mut out = Out::connect(spec, 0)?;
    // The bench source's sweep; only the header changes from sample to sample.
    let mut scan = bench_scan(spec.beams);
    announce_ready()?;
    await_go()?;
    let mut pacer = Pacer::start(spec.rate_hz)?;
    for seq in 0..spec.samples {
        pacer.wait()?;
        let now = monotonic_now_ns();
        scan.header = Header::source(seq, spec.role(), now, now);
        out.send(&*scan)?;
    }
    let now = monotonic_now_ns();
    scan.header = Header::source(STOP_SEQ, spec.role(), now, now);
    out.send(&*scan)?;
    let report = StageReport {
        name: spec.name(),
        sent: out.sent,
        in_order: true,
        stamps_monotonic: true,
        ..StageReport::default()
    };
    crate::stage::finish(spec, report)
}

fn input_link(spec: &StageSpec) -> io::Result<usize> {
    spec.input_link()
        .ok_or_else(|| io::Error::other("a consumer without input"))
}

/// A relay: decode, the service's work, stamp, encode and send; until the stop marker.
fn relay_stage<I: Payload, O: Payload, W: Relay<I, O>>(
    spec: &StageSpec,
    mut work: W,
) -> io::Result<StageReport> {
    let input = Input::bind(spec, input_link(spec)?)?;
    let mut out = Out::connect(spec, spec.index)?;
    let mut sample = Box::new(I::ZERO);
    let mut output = Box::new(O::ZERO);
    let mut buf = vec![0u8; MAX_WIRE_BYTES];
    announce_ready()?;
    let mut reader = input.accept()?;
    let mut seq = 0u64;
    let mut received = 0u64;
    while let Some((frame, woke)) = read_frame(&mut reader, &mut buf)? {
        decode_into(frame, &mut *sample).map_err(io::Error::other)?;
        let stop = sample.header().seq == STOP_SEQ;
        // A fresh output, as an iceoryx2 loan (and the service's) starts zeroed.
        *output = O::ZERO;
        relay(&mut work, &*sample, &mut *output, seq, spec.role(), woke);
        out.send(&*output)?;
        seq += 1;
        if stop {
            break;
        }
        received += 1;
    }
    drop(input);
    let report = StageReport {
        name: spec.name(),
        sent: out.sent,
        received,
        in_order: true,
        stamps_monotonic: true,
        ..StageReport::default()
    };
    crate::stage::finish(spec, report)
}

fn record_capacity(spec: &StageSpec) -> usize {
    usize::try_from(spec.samples)
        .unwrap_or(usize::MAX)
        .min(1 << 24)
}

/// A sink: decode, stamp the receipt, record; until the stop marker.
fn sink_stage<I: Payload>(spec: &StageSpec) -> io::Result<StageReport> {
    let input = Input::bind(spec, input_link(spec)?)?;
    let mut rec = Recorder::new(spec.name(), record_capacity(spec));
    let mut sample = Box::new(I::ZERO);
    let mut buf = vec![0u8; MAX_WIRE_BYTES];
    announce_ready()?;
    let mut reader = input.accept()?;
    while let Some((frame, woke)) = read_frame(&mut reader, &mut buf)? {
        decode_into(frame, &mut *sample).map_err(io::Error::other)?;
        let now = monotonic_now_ns();
        if rec.record(sample.header(), now, woke) {
            break;
        }
    }
    drop(input);
    let report = rec.finish(&spec.record_path())?;
    crate::stage::finish(spec, report)
}

/// The supervisor: observations and commands on two sockets, `poll(2)` on both (no timeout),
/// the supervisor's state machine on each; ends once the stop marker (or the end of the
/// stream) came on both.
fn supervisor(spec: &StageSpec) -> io::Result<StageReport> {
    let [obs_link, cmd_link] = SUPERVISOR_LINKS;
    let inputs = [Input::bind(spec, obs_link)?, Input::bind(spec, cmd_link)?];
    let mut work = SupervisorWork::new()?;
    let mut obs = Box::new(LandmarkObservation::ZERO);
    let mut cmd = Box::new(VelocityCommand::ZERO);
    let mut buf = vec![0u8; MAX_WIRE_BYTES];
    announce_ready()?;
    // The observations' producer (landmarks) starts after the commands' (control): its
    // connection comes last, the other one waits in its listener's backlog meanwhile.
    let mut readers = [inputs[0].accept()?, inputs[1].accept()?];
    let mut open = [true; 2];
    let mut received = 0u64;
    while open.iter().any(|&o| o) {
        let fd = |k: usize| {
            if open[k] {
                readers[k].get_ref().as_raw_fd()
            } else {
                -1
            }
        };
        let ready = crate::sys::poll_readable([fd(0), fd(1)])?;
        // Observations first (the graph's supervisor drains them before the commands).
        for k in 0..2 {
            if !ready[k] {
                continue;
            }
            // One message the kernel has, then every one the read buffer already holds (poll
            // only sees the socket).
            loop {
                let Some((frame, _)) = read_frame(&mut readers[k], &mut buf)? else {
                    open[k] = false;
                    break;
                };
                let stop = if k == 0 {
                    decode_into(frame, &mut *obs).map_err(io::Error::other)?;
                    let stop = obs.header.seq == STOP_SEQ;
                    if !stop {
                        work.on_observation(&obs);
                    }
                    stop
                } else {
                    decode_into(frame, &mut *cmd).map_err(io::Error::other)?;
                    let stop = cmd.header.seq == STOP_SEQ;
                    if !stop {
                        work.on_command(&cmd);
                    }
                    stop
                };
                if stop {
                    open[k] = false;
                    break;
                }
                received += 1;
                if readers[k].buffer().is_empty() {
                    break;
                }
            }
        }
    }
    drop(inputs);
    let report = StageReport {
        name: spec.name(),
        received,
        in_order: true,
        stamps_monotonic: true,
        ..StageReport::default()
    };
    crate::stage::finish(spec, report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_round_trip_and_bad_lengths_are_errors() {
        let mut wire = Vec::new();
        wire.extend_from_slice(&3u32.to_le_bytes());
        wire.extend_from_slice(b"abc");
        let mut buf = [0u8; 8];
        let mut r = &wire[..];
        let (frame, woke) = read_frame(&mut r, &mut buf).unwrap().unwrap();
        assert_eq!(frame, b"abc");
        assert!(woke > 0);
        assert_eq!(read_frame(&mut r, &mut buf).unwrap(), None);
        let big = 100u32.to_le_bytes();
        assert!(read_frame(&mut &big[..], &mut buf).is_err());
        let mut cut = Vec::from(5u32.to_le_bytes());
        cut.push(1);
        assert!(read_frame(&mut &cut[..], &mut buf).is_err());
    }
}
