//! The samples a benchmark chain carries, and their bincode wire format for the UDS transport.
//!
//! A chain is the graph's data path: `scan` publishes [`Scan`]s, the next stage turns each into
//! a [`LandmarkObservation`], the next into a [`HeadingEstimate`], every later stage into a
//! [`VelocityCommand`]. Each relay does the same small, transport-independent work on every
//! transport: it reads its input ([`Payload::digest`], for a scan a pass over every beam, as
//! the detector would) and writes its output from it ([`Payload::fill`]).
//!
//! # The UDS wire format (bincode 2, written field by field)
//! The samples have no serde (they are `#[repr(C)]` iceoryx2 payloads), so each one is encoded
//! by hand, field by field, with bincode's own `Encode`/`Decode` impls of the primitives under
//! `bincode::config::standard()` (varint integers, little-endian floats): what
//! `#[derive(Encode, Decode)]` on a mirror struct would emit, without building the mirror.
//! Only the meaningful part is sent: the header's `hop_count` hops and a scan's `beam_count`
//! beams as three length-prefixed sequences, so a 256-beam scan is ~2.5 KB on the wire and a
//! 2048-beam scan ~18.7 KB. Decoding writes straight into a reused sample (no allocation per
//! message) and rejects anything inconsistent (too many hops or beams, trailing bytes) with
//! an error instead of panicking.

use bincode::de::{Decode, Decoder};
use bincode::enc::{Encode, Encoder};
use bincode::error::{DecodeError, EncodeError};
use lodestar_msgs::{
    HeadingEstimate, Hop, LandmarkObservation, MAX_HOPS, SCAN_MAX_BEAMS, Sample, Scan,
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

/// A sample type a chain can carry: the relay work and the hand-written bincode encoding.
pub trait Payload: Sample {
    /// Reads the sample as a consumer would (a scan: every beam) and condenses it to a number.
    fn digest(&self) -> f64;
    /// Writes the payload fields (not the header) from an upstream digest.
    fn fill(&mut self, digest: f64);
    /// Encodes the sample (bincode, field by field).
    fn encode_wire<E: Encoder>(&self, e: &mut E) -> Result<(), EncodeError>;
    /// Decodes into `self`, overwriting every field the encoding carries.
    fn decode_wire<D: Decoder<Context = ()>>(&mut self, d: &mut D) -> Result<(), DecodeError>;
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

fn encode_header<E: Encoder>(h: &lodestar_msgs::Header, e: &mut E) -> Result<(), EncodeError> {
    h.seq.encode(e)?;
    h.source_stamp_ns.encode(e)?;
    h.hops_dropped.encode(e)?;
    let hops = h.hops();
    (hops.len() as u64).encode(e)?;
    for hop in hops {
        hop.stamp_ns.encode(e)?;
        hop.role.encode(e)?;
    }
    Ok(())
}

fn decode_header<D: Decoder<Context = ()>>(
    h: &mut lodestar_msgs::Header,
    d: &mut D,
) -> Result<(), DecodeError> {
    h.seq = u64::decode(d)?;
    h.source_stamp_ns = u64::decode(d)?;
    h.hops_dropped = u8::decode(d)?;
    let n = decode_len(d, MAX_HOPS)?;
    for i in 0..MAX_HOPS {
        h.hops[i] = if i < n {
            let stamp_ns = u64::decode(d)?;
            let role = u8::decode(d)?;
            Hop {
                stamp_ns,
                role,
                reserved: [0; 7],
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
    fn digest(&self) -> f64 {
        let mut sum = 0.0f64;
        for b in self.beams() {
            if b.valid {
                sum += f64::from(b.range_m);
            }
        }
        sum
    }

    fn fill(&mut self, digest: f64) {
        // A scan is only ever produced by the source; see `fill_scan`.
        self.sensors[0].range_max_m = digest as f32;
    }

    fn encode_wire<E: Encoder>(&self, e: &mut E) -> Result<(), EncodeError> {
        encode_header(&self.header, e)?;
        self.sensor_count.encode(e)?;
        let n = self.len();
        self.range_m[..n].encode(e)?;
        self.bearing_rad[..n].encode(e)?;
        self.valid[..n].encode(e)?;
        for s in self.sensors() {
            s.stamp_ns.encode(e)?;
            s.first_beam.encode(e)?;
            s.beam_count.encode(e)?;
            s.angle_increment_rad.encode(e)?;
            s.range_max_m.encode(e)?;
            s.status.encode(e)?;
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
            s.stamp_ns = u64::decode(d)?;
            s.first_beam = u32::decode(d)?;
            s.beam_count = u32::decode(d)?;
            s.angle_increment_rad = f32::decode(d)?;
            s.range_max_m = f32::decode(d)?;
            s.status = u8::decode(d)?;
        }
        Ok(())
    }
}

/// Writes a synthetic `beams`-beam sweep (one sensor, a wall with a cylinder) into `scan`,
/// leaving the header alone. `seq` varies the ranges a little from sweep to sweep.
pub fn fill_scan(scan: &mut Scan, beams: usize, seq: u64) {
    let n = beams.min(SCAN_MAX_BEAMS);
    let step = core::f32::consts::TAU / n.max(1) as f32;
    let wobble = (seq % 7) as f32 * 1e-3;
    for i in 0..n {
        scan.range_m[i] = 3.0 + wobble + if (i % 97) < 5 { -1.0 } else { 0.0 };
        scan.bearing_rad[i] = -core::f32::consts::PI + step * i as f32;
        scan.valid[i] = u8::from(i % 31 != 0);
    }
    scan.beam_count = n as u32;
    scan.sensor_count = 1;
    scan.sensors[0].beam_count = n as u32;
    scan.sensors[0].angle_increment_rad = step;
    scan.sensors[0].range_max_m = 5.6;
    scan.sensors[0].status = lodestar_msgs::SensorStatus::Ok.into();
}

impl Payload for LandmarkObservation {
    fn digest(&self) -> f64 {
        self.x_m + self.y_m
    }

    fn fill(&mut self, digest: f64) {
        self.x_m = digest * 1e-3;
        self.y_m = 0.5;
        self.range_m = self.x_m.hypot(self.y_m);
        self.bearing_rad = self.y_m.atan2(self.x_m);
        self.radius_m = 0.1;
        self.beam_count = 12;
        self.status = lodestar_msgs::LandmarkStatus::Detected.into();
        self.lost_reason = lodestar_msgs::LostReason::None.into();
    }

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
    fn digest(&self) -> f64 {
        self.yaw_rad
    }

    fn fill(&mut self, digest: f64) {
        self.delta_yaw_rad = digest * 1e-4;
        self.yaw_rad += self.delta_yaw_rad;
        self.update_count = self.update_count.wrapping_add(1);
        self.source = lodestar_msgs::HeadingSource::try_from(1u8).map_or(0, u8::from);
        self.quality = lodestar_msgs::HeadingQuality::try_from(1u8).map_or(0, u8::from);
    }

    fn encode_wire<E: Encoder>(&self, e: &mut E) -> Result<(), EncodeError> {
        encode_header(&self.header, e)?;
        (
            self.yaw_rad,
            self.delta_yaw_rad,
            self.update_count,
            self.source,
            self.quality,
        )
            .encode(e)
    }

    fn decode_wire<D: Decoder<Context = ()>>(&mut self, d: &mut D) -> Result<(), DecodeError> {
        decode_header(&mut self.header, d)?;
        (
            self.yaw_rad,
            self.delta_yaw_rad,
            self.update_count,
            self.source,
            self.quality,
        ) = Decode::decode(d)?;
        Ok(())
    }
}

impl Payload for VelocityCommand {
    fn digest(&self) -> f64 {
        self.v_left_m_s - self.v_right_m_s
    }

    fn fill(&mut self, digest: f64) {
        self.v_m_s = 0.3;
        self.omega_rad_s = digest.clamp(-1.0, 1.0);
        self.v_left_m_s = self.v_m_s - 0.165 * self.omega_rad_s;
        self.v_right_m_s = self.v_m_s + 0.165 * self.omega_rad_s;
        self.v_sat_m_s = self.v_m_s;
        self.omega_sat_rad_s = self.omega_rad_s;
        self.mode = lodestar_msgs::CommandMode::try_from(1u8).map_or(0, u8::from);
    }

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
        let mut out = T::ZEROED;
        decode_into(&buf[..n], &mut out).unwrap();
        (out, n)
    }

    #[test]
    fn scans_round_trip_and_sizes_follow_the_beams() {
        let mut s = Box::new(Scan::ZEROED);
        s.header = Header::source(3, NodeRole::Scan, 10, 11);
        fill_scan(&mut s, 256, 3);
        let (out, n256) = round_trip(&*s);
        assert_eq!(out, *s);
        assert!(s.digest() > 0.0);
        fill_scan(&mut s, 2048, 4);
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
        l.fill(1234.0);
        assert_eq!(round_trip(&l).0, l);
        let mut hd = HeadingEstimate::ZEROED;
        hd.header = h;
        hd.fill(0.5);
        assert_eq!(round_trip(&hd).0, hd);
        let mut c = VelocityCommand::ZEROED;
        c.header = h;
        c.fill(0.2);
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
        fill_scan(&mut s, 10, 0);
        let mut small = [0u8; 16];
        assert!(encode_into(&*s, &mut small).is_err());
    }
}
