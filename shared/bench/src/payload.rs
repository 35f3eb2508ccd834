//! The samples a benchmark chain carries, and their bincode wire format for the UDS transport.
//!
//! A chain is the graph's data path: `scan` publishes [`Scan`]s, `landmarks` turns each into a
//! [`LandmarkObservation`], `orientation` into a [`HeadingEstimate`] (which carries the reading
//! it derives from: what the controller needs, in one message per hop), `control` into a
//! [`VelocityCommand`], any later relay forwards the command.
//! The work each stage does on its input is the real service's ([`crate::work`]); this module
//! only defines the samples and how they travel.
//!
//! # The UDS wire format (bincode 2, written field by field)
//! The samples have no serde (they are `#[repr(C)]` iceoryx2 payloads), so each one is encoded
//! by hand, field by field, with bincode's own `Encode`/`Decode` impls of the primitives under
//! `bincode::config::standard()` (varint integers, little-endian floats): what
//! `#[derive(Encode, Decode)]` on a mirror struct would emit, without building the mirror.
//! Only the meaningful part is sent: the header's `hop_count` hops and a scan's `beam_count`
//! beams as three length-prefixed sequences, so a 256-beam scan is ~2.5 KB on the wire and a
//! 2048-beam scan ~18.7 KB. Decoding writes straight into a reused sample (no allocation per
//! message) and rejects anything inconsistent (too many hops or beams, trailing bytes) with an
//! error instead of panicking.

use bincode::de::{Decode, Decoder};
use bincode::enc::{Encode, Encoder};
use bincode::error::{DecodeError, EncodeError};
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::service::Service;
use lodestar_msgs::{
    Header, HeadingEstimate, Hop, LandmarkObservation, MAX_HOPS, SCAN_MAX_BEAMS, Sample, Scan,
    VelocityCommand,
};

/// The bincode configuration of the UDS transport.
pub const WIRE_CONFIG: bincode::config::Configuration = bincode::config::standard();

/// Largest encoded sample, bytes (a full 2048-beam scan with 8 hops, with margin).
pub const MAX_WIRE_BYTES: usize = 24 * 1024;

/// Which sample type a link carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// [`Scan`].
    Scan,
    /// [`LandmarkObservation`].
    Landmark,
    /// [`HeadingEstimate`].
    Heading,
    /// [`VelocityCommand`].
    Command,
}

impl Kind {
    /// The type carried by link `k` (from stage `k` to stage `k + 1`).
    pub fn of_link(k: usize) -> Kind {
        match k {
            0 => Kind::Scan,
            1 => Kind::Landmark,
            2 => Kind::Heading,
            _ => Kind::Command,
        }
    }
}

/// A sample type a chain can carry: a `#[repr(C)]` iceoryx2 payload starting with a
/// [`Header`], with its hand-written bincode encoding.
pub trait Payload: Copy + core::fmt::Debug + ZeroCopySend + 'static {
    /// The all-zero value.
    const ZERO: Self;
    /// The header (the message's hop stamps).
    fn header(&self) -> &Header;
    /// The header, mutable.
    fn header_mut(&mut self) -> &mut Header;
    /// Encodes the sample (bincode, field by field).
    fn encode_wire<E: Encoder>(&self, e: &mut E) -> Result<(), EncodeError>;
    /// Decodes into `self`, overwriting every field the encoding carries.
    fn decode_wire<D: Decoder<Context = ()>>(&mut self, d: &mut D) -> Result<(), DecodeError>;
    /// Loans a sample from `publisher` with its payload zeroed (in place, without a stack
    /// temporary, for the `lodestar-msgs` samples).
    fn loan_zeroed<S: Service>(
        publisher: &iceoryx2::port::publisher::Publisher<S, Self, ()>,
    ) -> Result<SampleMut<S, Self, ()>, iceoryx2::port::LoanError>;
}

/// Implements the [`Payload`] plumbing of a `lodestar-msgs` [`Sample`] (its encoding is
/// written by hand below).
macro_rules! msg_payload {
    ($ty:ty) => {
        const ZERO: Self = <$ty as Sample>::ZEROED;
        fn header(&self) -> &Header {
            &self.header
        }
        fn header_mut(&mut self) -> &mut Header {
            &mut self.header
        }
        fn loan_zeroed<S: Service>(
            publisher: &iceoryx2::port::publisher::Publisher<S, Self, ()>,
        ) -> Result<SampleMut<S, Self, ()>, iceoryx2::port::LoanError> {
            lodestar_msgs::loan_zeroed(publisher)
        }
    };
}

/// Encodes `sample` into `buf`; returns the length.
pub fn encode_into<T: Payload>(sample: &T, buf: &mut [u8]) -> Result<usize, EncodeError> {
    let writer = bincode::enc::write::SliceWriter::new(buf);
    let mut enc = bincode::enc::EncoderImpl::new(writer, WIRE_CONFIG);
    sample.encode_wire(&mut enc)?;
    Ok(enc.into_writer().bytes_written())
}

/// Decodes `bytes` (exactly one sample) into `sample`.
pub fn decode_into<T: Payload>(bytes: &[u8], sample: &mut T) -> Result<(), DecodeError> {
    let mut reader = Bytes(bytes);
    {
        let mut dec = bincode::de::DecoderImpl::new(&mut reader, WIRE_CONFIG, ());
        sample.decode_wire(&mut dec)?;
    }
    if !reader.0.is_empty() {
        return Err(DecodeError::OtherString(format!(
            "{} trailing bytes",
            reader.0.len()
        )));
    }
    Ok(())
}

/// A slice reader that tells what is left (bincode's `SliceReader` keeps that private).
struct Bytes<'a>(&'a [u8]);

impl bincode::de::read::Reader for Bytes<'_> {
    fn read(&mut self, out: &mut [u8]) -> Result<(), DecodeError> {
        if out.len() > self.0.len() {
            return Err(DecodeError::UnexpectedEnd {
                additional: out.len() - self.0.len(),
            });
        }
        let (head, rest) = self.0.split_at(out.len());
        out.copy_from_slice(head);
        self.0 = rest;
        Ok(())
    }

    fn peek_read(&mut self, n: usize) -> Option<&[u8]> {
        self.0.get(..n)
    }

    fn consume(&mut self, n: usize) {
        self.0 = self.0.get(n..).unwrap_or(&[]);
    }
}

fn encode_header<E: Encoder>(h: &Header, e: &mut E) -> Result<(), EncodeError> {
    h.seq.encode(e)?;
    h.source_stamp_ns.encode(e)?;
    h.hops_dropped.encode(e)?;
    let hops = h.hops();
    (hops.len() as u64).encode(e)?;
    for hop in hops {
        hop.stamp_ns.encode(e)?;
        hop.role.encode(e)?;
        hop.work_ns.encode(e)?;
    }
    Ok(())
}

fn decode_header<D: Decoder<Context = ()>>(h: &mut Header, d: &mut D) -> Result<(), DecodeError> {
    h.seq = u64::decode(d)?;
    h.source_stamp_ns = u64::decode(d)?;
    h.hops_dropped = u8::decode(d)?;
    let n = decode_len(d, MAX_HOPS)?;
    for i in 0..MAX_HOPS {
        h.hops[i] = if i < n {
            let stamp_ns = u64::decode(d)?;
            let role = u8::decode(d)?;
            let work_ns = u32::decode(d)?;
            Hop {
                stamp_ns,
                role,
                reserved: [0; 3],
                work_ns,
            }
        } else {
            Hop::default()
        };
    }
    h.hop_count = n as u8;
    h.reserved = [0; 6];
    Ok(())
}

fn decode_len<D: Decoder<Context = ()>>(d: &mut D, max: usize) -> Result<usize, DecodeError> {
    let n = u64::decode(d)?;
    match usize::try_from(n) {
        Ok(n) if n <= max => Ok(n),
        _ => Err(DecodeError::OtherString(format!(
            "sequence of {n} exceeds {max}"
        ))),
    }
}

impl Payload for Scan {
    msg_payload!(Scan);

    fn encode_wire<E: Encoder>(&self, e: &mut E) -> Result<(), EncodeError> {
        encode_header(&self.header, e)?;
        self.sensor_count.encode(e)?;
        let n = self.len();
        self.range_m[..n].encode(e)?;
        self.bearing_rad[..n].encode(e)?;
        self.valid[..n].encode(e)?;
        // Every field of every sensor (the detector reads the range limits, the mounting and
        // the beam timing).
        for s in self.sensors() {
            (s.stamp_ns, s.device_stamp_ms, s.first_beam, s.beam_count).encode(e)?;
            (s.mount_x_m, s.mount_y_m, s.mount_yaw_rad).encode(e)?;
            (s.angle_increment_rad, s.range_min_m, s.range_max_m).encode(e)?;
            s.serial.encode(e)?;
            (s.status, s.upside_down, s.full_circle).encode(e)?;
            (s.time_offset_s, s.time_increment_s).encode(e)?;
        }
        Ok(())
    }

    fn decode_wire<D: Decoder<Context = ()>>(&mut self, d: &mut D) -> Result<(), DecodeError> {
        decode_header(&mut self.header, d)?;
        let sensors = u8::decode(d)?;
        if usize::from(sensors) > self.sensors.len() {
            return Err(DecodeError::OtherString(format!("{sensors} sensors")));
        }
        self.sensor_count = sensors;
        let n = decode_len(d, SCAN_MAX_BEAMS)?;
        for r in &mut self.range_m[..n] {
            *r = f32::decode(d)?;
        }
        if decode_len(d, SCAN_MAX_BEAMS)? != n {
            return Err(DecodeError::Other("bearing count differs from range count"));
        }
        for b in &mut self.bearing_rad[..n] {
            *b = f32::decode(d)?;
        }
        if decode_len(d, SCAN_MAX_BEAMS)? != n {
            return Err(DecodeError::Other("valid count differs from range count"));
        }
        for v in &mut self.valid[..n] {
            *v = u8::decode(d)?;
        }
        self.beam_count = n as u32;
        for s in &mut self.sensors[..usize::from(sensors)] {
            (s.stamp_ns, s.device_stamp_ms, s.first_beam, s.beam_count) = Decode::decode(d)?;
            (s.mount_x_m, s.mount_y_m, s.mount_yaw_rad) = Decode::decode(d)?;
            (s.angle_increment_rad, s.range_min_m, s.range_max_m) = Decode::decode(d)?;
            s.serial = Decode::decode(d)?;
            (s.status, s.upside_down, s.full_circle) = Decode::decode(d)?;
            (s.time_offset_s, s.time_increment_s) = Decode::decode(d)?;
            s.reserved = 0;
        }
        Ok(())
    }
}

impl Payload for LandmarkObservation {
    msg_payload!(LandmarkObservation);

    fn encode_wire<E: Encoder>(&self, e: &mut E) -> Result<(), EncodeError> {
        encode_header(&self.header, e)?;
        (
            self.scan_seq,
            self.x_m,
            self.y_m,
            self.range_m,
            self.bearing_rad,
            self.radius_m,
            self.fit_residual_m,
        )
            .encode(e)?;
        (self.beam_count, self.status, self.lost_reason).encode(e)
    }

    fn decode_wire<D: Decoder<Context = ()>>(&mut self, d: &mut D) -> Result<(), DecodeError> {
        decode_header(&mut self.header, d)?;
        (
            self.scan_seq,
            self.x_m,
            self.y_m,
            self.range_m,
            self.bearing_rad,
            self.radius_m,
            self.fit_residual_m,
        ) = Decode::decode(d)?;
        (self.beam_count, self.status, self.lost_reason) = Decode::decode(d)?;
        Ok(())
    }
}

impl Payload for HeadingEstimate {
    msg_payload!(HeadingEstimate);

    fn encode_wire<E: Encoder>(&self, e: &mut E) -> Result<(), EncodeError> {
        encode_header(&self.header, e)?;
        (
            self.yaw_rad,
            self.delta_yaw_rad,
            self.landmark_x_m,
            self.landmark_y_m,
            self.update_count,
            self.source,
            self.quality,
            self.landmark_status,
        )
            .encode(e)
    }

    fn decode_wire<D: Decoder<Context = ()>>(&mut self, d: &mut D) -> Result<(), DecodeError> {
        decode_header(&mut self.header, d)?;
        (
            self.yaw_rad,
            self.delta_yaw_rad,
            self.landmark_x_m,
            self.landmark_y_m,
            self.update_count,
            self.source,
            self.quality,
            self.landmark_status,
        ) = Decode::decode(d)?;
        Ok(())
    }
}

impl Payload for VelocityCommand {
    msg_payload!(VelocityCommand);

    fn encode_wire<E: Encoder>(&self, e: &mut E) -> Result<(), EncodeError> {
        encode_header(&self.header, e)?;
        (
            self.v_m_s,
            self.omega_rad_s,
            self.v_left_m_s,
            self.v_right_m_s,
            self.v_sat_m_s,
            self.omega_sat_rad_s,
            self.primitive_time_s,
            self.err_x_m,
            self.err_y_m,
            self.err_yaw_rad,
            self.err_bearing_rad,
        )
            .encode(e)?;
        (
            self.plan_id,
            self.primitive_index,
            self.mode,
            self.saturated,
        )
            .encode(e)
    }

    fn decode_wire<D: Decoder<Context = ()>>(&mut self, d: &mut D) -> Result<(), DecodeError> {
        decode_header(&mut self.header, d)?;
        (
            self.v_m_s,
            self.omega_rad_s,
            self.v_left_m_s,
            self.v_right_m_s,
            self.v_sat_m_s,
            self.omega_sat_rad_s,
            self.primitive_time_s,
            self.err_x_m,
            self.err_y_m,
            self.err_yaw_rad,
            self.err_bearing_rad,
        ) = Decode::decode(d)?;
        (
            self.plan_id,
            self.primitive_index,
            self.mode,
            self.saturated,
        ) = Decode::decode(d)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lodestar_msgs::{Header, NodeRole};

    fn round_trip<T: Payload + PartialEq>(v: &T) -> (T, usize) {
        let mut buf = vec![0u8; MAX_WIRE_BYTES];
        let n = encode_into(v, &mut buf).unwrap();
        let mut out = T::ZERO;
        decode_into(&buf[..n], &mut out).unwrap();
        (out, n)
    }

    fn sweep(beams: usize) -> Box<Scan> {
        crate::work::bench_scan(beams)
    }

    #[test]
    fn scans_round_trip_and_sizes_follow_the_beams() {
        let mut s = sweep(256);
        s.header = Header::source(3, NodeRole::Scan, 10, 11);
        let (out, n256) = round_trip(&*s);
        assert_eq!(out, *s);
        let mut s = sweep(2048);
        s.header = Header::source(4, NodeRole::Scan, 10, 11);
        let (out, n2048) = round_trip(&*s);
        assert_eq!(out, *s);
        assert!(n256 < 2_700, "{n256}");
        assert!(n2048 > 18_000 && n2048 < MAX_WIRE_BYTES, "{n2048}");
    }

    #[test]
    fn small_samples_round_trip() {
        let h = Header::derive_from(
            &Header::source(1, NodeRole::Scan, 5, 6),
            2,
            NodeRole::Landmarks,
            9,
        );
        let mut l = LandmarkObservation::ZEROED;
        l.header = h;
        l.x_m = 1.234;
        l.y_m = 0.5;
        l.beam_count = 12;
        l.status = lodestar_msgs::LandmarkStatus::Detected.into();
        assert_eq!(round_trip(&l).0, l);
        let mut hd = HeadingEstimate::ZEROED;
        hd.header = Header::derive_from(&h, 3, NodeRole::Orientation, 10);
        hd.yaw_rad = 0.5;
        hd.update_count = 7;
        hd.set_landmark(&l);
        assert_eq!(round_trip(&hd).0, hd);
        let mut c = VelocityCommand::ZEROED;
        c.header = h;
        c.v_m_s = 0.3;
        c.omega_rad_s = -0.2;
        assert_eq!(round_trip(&c).0, c);
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        let mut s = Box::new(Scan::ZEROED);
        for bytes in [&[][..], &[1, 2, 3][..], &[0xff; 64][..]] {
            assert!(decode_into(bytes, &mut *s).is_err());
        }
        let mut c = VelocityCommand::ZEROED;
        let mut buf = vec![0u8; 512];
        let n = encode_into(&c, &mut buf).unwrap();
        assert!(decode_into(&buf[..n + 1], &mut c).is_err()); // trailing byte
        assert!(decode_into(&buf[..n - 1], &mut c).is_err()); // truncated
        let mut hd = HeadingEstimate::ZEROED;
        let n = encode_into(&hd, &mut buf).unwrap();
        assert!(decode_into(&buf[..n - 1], &mut hd).is_err()); // the reading cut short
        let s = sweep(10);
        let mut small = [0u8; 16];
        assert!(encode_into(&*s, &mut small).is_err());
    }
}
