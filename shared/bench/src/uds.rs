//! The conventional transport: the same chain over Unix domain stream sockets, each message a
//! little-endian `u32` length followed by the bincode encoding ([`crate::payload`]).
//!
//! Every consumer listens on its own socket and blocks in `read` (through a 64 KiB `BufReader`,
//! so a whole message usually costs one `read`); every producer writes each message with one
//! `write_all` per consumer. Sends block when a consumer lags (stream sockets have no
//! latest-value mode), so this transport never drops: at saturation the source is throttled to
//! the slowest consumer instead.

use crate::payload::{Kind, MAX_WIRE_BYTES, Payload, decode_into, encode_into, fill_scan};
use crate::stage::{
    Pacer, Recorder, STOP_SEQ, StageReport, StageSpec, announce_ready, await_go, relay,
};
use lodestar_msgs::{
    Header, HeadingEstimate, LandmarkObservation, Sample, Scan, VelocityCommand, monotonic_now_ns,
};
use std::io::{self, BufReader, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};

/// Bytes of the length prefix.
const LEN_BYTES: usize = 4;

/// Runs this process's stage of a UDS chain.
pub fn run_stage(spec: &StageSpec) -> io::Result<StageReport> {
    if spec.is_source() {
        return source(spec);
    }
    macro_rules! consume {
        ($in:ty) => {
            match spec.output_kind() {
                None => consume::<$in, Scan>(spec, false),
                Some(Kind::Landmark) => consume::<$in, LandmarkObservation>(spec, true),
                Some(Kind::Heading) => consume::<$in, HeadingEstimate>(spec, true),
                Some(Kind::Command) => consume::<$in, VelocityCommand>(spec, true),
                Some(Kind::Scan) => Err(io::Error::other("only the source publishes scans")),
            }
        };
    }
    match spec.input_kind() {
        Some(Kind::Scan) => consume!(Scan),
        Some(Kind::Landmark) => consume!(LandmarkObservation),
        Some(Kind::Heading) => consume!(HeadingEstimate),
        Some(Kind::Command) => consume!(VelocityCommand),
        None => Err(io::Error::other("a consumer without input")),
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
            .map(|(i, b)| UnixStream::connect(spec.socket_path(i, b)))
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
        if sample.sample_header().seq != STOP_SEQ {
            self.sent += 1;
        }
        Ok(())
    }
}

/// Reads the next framed message into `buf`; `Ok(None)` at a clean end of stream.
fn read_frame<'b>(r: &mut impl Read, buf: &'b mut [u8]) -> io::Result<Option<&'b [u8]>> {
    let mut len = [0u8; LEN_BYTES];
    match r.read_exact(&mut len) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => return Ok(None),
        Err(e) => return Err(e),
    }
    let n = u32::from_le_bytes(len) as usize;
    let Some(body) = buf.get_mut(..n) else {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("frame of {n} bytes exceeds {MAX_WIRE_BYTES}"),
        ));
    };
    r.read_exact(body)?;
    Ok(Some(body))
}

fn source(spec: &StageSpec) -> io::Result<StageReport> {
    let mut out = Out::connect(spec, 0)?;
    let mut scan = Box::new(Scan::ZEROED);
    announce_ready()?;
    await_go()?;
    let pacer = Pacer::start(spec.rate_hz);
    for seq in 0..spec.samples {
        pacer.wait_for(seq);
        fill_scan(&mut scan, spec.beams, seq);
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

fn consume<I: Payload, O: Payload>(spec: &StageSpec, has_output: bool) -> io::Result<StageReport> {
    let path = spec.socket_path(spec.index, spec.branch);
    let _ = std::fs::remove_file(&path);
    let listener = UnixListener::bind(&path)?;
    let mut out = if has_output {
        Some(Out::connect(spec, spec.index)?)
    } else {
        None
    };
    let capacity = usize::try_from(spec.samples)
        .unwrap_or(usize::MAX)
        .min(1 << 24);
    let mut rec = (!has_output).then(|| Recorder::new(spec.name(), capacity));
    let mut input = Box::new(I::ZEROED);
    let mut output = Box::new(O::ZEROED);
    let mut buf = vec![0u8; MAX_WIRE_BYTES];
    announce_ready()?;
    let (stream, _) = listener.accept()?;
    let mut reader = BufReader::with_capacity(64 * 1024, stream);
    let mut seq = 0u64;
    let mut received = 0u64;
    while let Some(frame) = read_frame(&mut reader, &mut buf)? {
        decode_into(frame, &mut *input).map_err(io::Error::other)?;
        let now = monotonic_now_ns();
        let stop = input.sample_header().seq == STOP_SEQ;
        if let Some(o) = out.as_mut() {
            relay(&*input, &mut *output, seq, spec.role());
            o.send(&*output)?;
            seq += 1;
            if !stop {
                received += 1;
            }
        } else if let Some(r) = rec.as_mut() {
            r.record(input.sample_header(), now);
        }
        if stop {
            break;
        }
    }
    let _ = std::fs::remove_file(&path);
    let report = match rec {
        Some(r) => r.finish(&spec.record_path())?,
        None => StageReport {
            name: spec.name(),
            sent: out.as_ref().map_or(0, |o| o.sent),
            received,
            in_order: true,
            stamps_monotonic: true,
            ..StageReport::default()
        },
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
        assert_eq!(read_frame(&mut r, &mut buf).unwrap(), Some(&b"abc"[..]));
        assert_eq!(read_frame(&mut r, &mut buf).unwrap(), None);
        let big = 100u32.to_le_bytes();
        assert!(read_frame(&mut &big[..], &mut buf).is_err());
        let mut cut = Vec::from(5u32.to_le_bytes());
        cut.push(1);
        assert!(read_frame(&mut &cut[..], &mut buf).is_err());
    }
}
