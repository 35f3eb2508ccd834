//! [`Scan`]: the merged omnidirectional laser sweep.

use crate::enums::{SensorStatus, UnknownVariant};
use crate::header::Header;
use crate::sample::impl_sample;
use iceoryx2::prelude::ZeroCopySend;

/// Beams a [`Scan`] can hold (two URG-04LX give 2 × 682 in their default range).
pub const SCAN_MAX_BEAMS: usize = 2048;
/// Laser sensors merged into one [`Scan`].
pub const SCAN_MAX_SENSORS: usize = 2;
/// Bytes of a sensor's serial number / id string (ASCII, NUL-padded).
pub const SERIAL_LEN: usize = 16;

/// One laser sensor's contribution to a [`Scan`].
///
/// Mount pose in the REP-103 body frame: x forward, y left, yaw counter-clockwise from forward.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.LaserInfo.v2")]
pub struct LaserInfo {
    /// `CLOCK_MONOTONIC` (or simulated) time of this sensor's sweep (its first beam), ns.
    pub stamp_ns: u64,
    /// The sensor's own timestamp of the sweep (SCIP: 24-bit milliseconds, wraps), 0 if none.
    pub device_stamp_ms: u32,
    /// Index of this sensor's first beam in the scan's beam arrays.
    pub first_beam: u32,
    /// Number of this sensor's beams (consecutive from `first_beam`).
    pub beam_count: u32,
    /// Mount position, forward, metres (body frame).
    pub mount_x_m: f32,
    /// Mount position, left, metres (body frame).
    pub mount_y_m: f32,
    /// Mount yaw, counter-clockwise from the robot's forward axis, radians.
    pub mount_yaw_rad: f32,
    /// Nominal angle between consecutive beams, radians (> 0).
    pub angle_increment_rad: f32,
    /// Shortest valid range, metres.
    pub range_min_m: f32,
    /// Longest valid range, metres.
    pub range_max_m: f32,
    /// Serial number or id, ASCII, NUL-padded (see [`LaserInfo::serial`]).
    pub serial: [u8; SERIAL_LEN],
    /// [`SensorStatus`] as a `u8`.
    pub status: u8,
    /// 1 if mounted upside down (its angles were sign-flipped before adding the yaw), else 0.
    pub upside_down: u8,
    /// 1 if the block covers the full circle (its last beam is adjacent to its first), else 0.
    pub full_circle: u8,
    /// Zero.
    pub reserved: u8,
    /// When this block's first beam (`first_beam`) was measured, seconds after the scan's
    /// `header.source_stamp_ns` (SCIP2 §6: step `s` at `s/(ARES·rate)` after step 0); 0 if
    /// unknown.
    pub time_offset_s: f32,
    /// Time from one beam of the block to the next, seconds (negative when the block stores the
    /// steps in reverse, upside down); 0 if unknown.
    pub time_increment_s: f32,
}

impl LaserInfo {
    /// The all-zero value.
    pub const ZEROED: LaserInfo = LaserInfo {
        stamp_ns: 0,
        device_stamp_ms: 0,
        first_beam: 0,
        beam_count: 0,
        mount_x_m: 0.0,
        mount_y_m: 0.0,
        mount_yaw_rad: 0.0,
        angle_increment_rad: 0.0,
        range_min_m: 0.0,
        range_max_m: 0.0,
        serial: [0; SERIAL_LEN],
        status: 0,
        upside_down: 0,
        full_circle: 0,
        reserved: 0,
        time_offset_s: 0.0,
        time_increment_s: 0.0,
    };

    /// The sensor's status.
    pub fn status(&self) -> Result<SensorStatus, UnknownVariant> {
        SensorStatus::try_from(self.status)
    }

    /// The serial number up to the first NUL; `None` if it is not UTF-8.
    pub fn serial(&self) -> Option<&str> {
        let end = self
            .serial
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(SERIAL_LEN);
        core::str::from_utf8(&self.serial[..end]).ok()
    }

    /// Stores `serial`, truncated to [`SERIAL_LEN`] bytes at a character boundary.
    pub fn set_serial(&mut self, serial: &str) {
        let mut end = serial.len().min(SERIAL_LEN);
        while !serial.is_char_boundary(end) {
            end -= 1;
        }
        self.serial = [0; SERIAL_LEN];
        self.serial[..end].copy_from_slice(&serial.as_bytes()[..end]);
    }
}

/// One beam of a [`Scan`], as returned by [`Scan::beams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beam {
    /// Range, metres (meaningless when not `valid`).
    pub range_m: f32,
    /// Bearing in the body frame, counter-clockwise from forward, radians.
    pub bearing_rad: f32,
    /// Whether the sensor reported a usable range.
    pub valid: bool,
}

/// A [`Scan`] has no room for another beam.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("scan is full ({SCAN_MAX_BEAMS} beams)")]
pub struct ScanFull;

/// Two URG-04LX-class lasers mounted back to back, merged into one omnidirectional sweep.
///
/// - Service `lodestar/scan/points` ([`topics::SCAN`](crate::topics::SCAN)).
/// - Publisher: role `scan` (the laser driver on the robot, the simulator in simulation).
/// - Rate: one per sweep, 10 Hz for the URG-04LX (100 ms per sweep).
/// - Frame: REP-103 body frame, polar about the robot's centre (ranges and bearings already
///   corrected for each sensor's mount): bearing counter-clockwise from forward, in (−π, π].
/// - Layout: beams `0..beam_count` of `range_m`, `bearing_rad`, `valid`; they are stored
///   sensor by sensor (see `sensors[k].first_beam`), each block in increasing bearing.
///   `valid[i]` is 1 for a usable range, 0 otherwise (too near, too far, sensor error code).
/// - Header: `source_stamp_ns` is the earliest sensor stamp of the sweep.
///
/// ~18 KB (iceoryx2 0.10 carries it over `ipc` and `local`, see the transport tests): loan it
/// with [`loan_zeroed`](crate::loan_zeroed) or
/// [`TopicPublisher::publish_with`](crate::TopicPublisher::publish_with) and fill it in place.
#[derive(Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("lodestar.Scan.v2")]
pub struct Scan {
    /// Common header.
    pub header: Header,
    /// Number of valid entries in `sensors`.
    pub sensor_count: u8,
    /// Zero.
    pub reserved: [u8; 3],
    /// Number of valid beams (at most [`SCAN_MAX_BEAMS`]).
    pub beam_count: u32,
    /// The merged sensors.
    pub sensors: [LaserInfo; SCAN_MAX_SENSORS],
    /// Range of each beam from the robot's centre, metres.
    pub range_m: [f32; SCAN_MAX_BEAMS],
    /// Bearing of each beam, body frame, counter-clockwise from forward, radians.
    pub bearing_rad: [f32; SCAN_MAX_BEAMS],
    /// 1 if the beam's range is usable, else 0.
    pub valid: [u8; SCAN_MAX_BEAMS],
}

const _: () = assert!(size_of::<LaserInfo>() == 72);
const _: () = assert!(align_of::<LaserInfo>() == 8);
const _: () = assert!(size_of::<Scan>() == 18_736);
const _: () = assert!(align_of::<Scan>() == 8);
const _: () = assert!(SCAN_MAX_BEAMS <= u32::MAX as usize);

impl_sample!(
    Scan,
    "lodestar.Scan.v2",
    Scan {
        header: Header::ZEROED,
        sensor_count: 0,
        reserved: [0; 3],
        beam_count: 0,
        sensors: [LaserInfo::ZEROED; SCAN_MAX_SENSORS],
        range_m: [0.0; SCAN_MAX_BEAMS],
        bearing_rad: [0.0; SCAN_MAX_BEAMS],
        valid: [0; SCAN_MAX_BEAMS],
    }
);

impl Scan {
    /// Number of beams, clamped to [`SCAN_MAX_BEAMS`] (robust to a corrupt `beam_count`).
    pub fn len(&self) -> usize {
        (self.beam_count as usize).min(SCAN_MAX_BEAMS)
    }

    /// Whether the scan holds no beam.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The beams `0..len()`.
    pub fn beams(&self) -> impl ExactSizeIterator<Item = Beam> + '_ {
        let n = self.len();
        self.range_m[..n]
            .iter()
            .zip(&self.bearing_rad[..n])
            .zip(&self.valid[..n])
            .map(|((&range_m, &bearing_rad), &v)| Beam {
                range_m,
                bearing_rad,
                valid: v != 0,
            })
    }

    /// Beam `i`, if `i < len()`.
    pub fn beam(&self, i: usize) -> Option<Beam> {
        (i < self.len()).then(|| Beam {
            range_m: self.range_m[i],
            bearing_rad: self.bearing_rad[i],
            valid: self.valid[i] != 0,
        })
    }

    /// Appends a beam.
    pub fn push_beam(
        &mut self,
        range_m: f32,
        bearing_rad: f32,
        valid: bool,
    ) -> Result<(), ScanFull> {
        let n = self.len();
        if n >= SCAN_MAX_BEAMS {
            return Err(ScanFull);
        }
        self.range_m[n] = range_m;
        self.bearing_rad[n] = bearing_rad;
        self.valid[n] = u8::from(valid);
        self.beam_count = (n + 1) as u32;
        Ok(())
    }

    /// The valid sensors `0..sensor_count` (clamped).
    pub fn sensors(&self) -> &[LaserInfo] {
        &self.sensors[..(self.sensor_count as usize).min(SCAN_MAX_SENSORS)]
    }

    /// The beams of sensor `k` (clamped to the scan's beams); empty if `k` is not a sensor.
    pub fn sensor_beams(&self, k: usize) -> impl Iterator<Item = Beam> + '_ {
        let (first, count) = self
            .sensors()
            .get(k)
            .map_or((0, 0), |s| (s.first_beam as usize, s.beam_count as usize));
        let n = self.len();
        let start = first.min(n);
        let end = first.saturating_add(count).min(n);
        (start..end).filter_map(move |i| self.beam(i))
    }
}

impl core::fmt::Debug for Scan {
    /// Summarises the beams (count and valid count) instead of printing 6 000 numbers.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Scan")
            .field("header", &self.header)
            .field("sensors", &self.sensors())
            .field("beam_count", &self.beam_count)
            .field("valid_beams", &self.beams().filter(|b| b.valid).count())
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Sample;
    use core::mem::offset_of;

    #[test]
    fn layout_is_stable() {
        assert_eq!(size_of::<Scan>(), 18_736);
        assert_eq!(offset_of!(Scan, header), 0);
        assert_eq!(offset_of!(Scan, sensor_count), 152);
        assert_eq!(offset_of!(Scan, beam_count), 156);
        assert_eq!(offset_of!(Scan, sensors), 160);
        assert_eq!(offset_of!(Scan, range_m), 304);
        assert_eq!(offset_of!(Scan, bearing_rad), 304 + 4 * SCAN_MAX_BEAMS);
        assert_eq!(offset_of!(Scan, valid), 304 + 8 * SCAN_MAX_BEAMS);
        assert_eq!(size_of::<LaserInfo>(), 72);
        assert_eq!(offset_of!(LaserInfo, stamp_ns), 0);
        assert_eq!(offset_of!(LaserInfo, first_beam), 12);
        assert_eq!(offset_of!(LaserInfo, mount_yaw_rad), 28);
        assert_eq!(offset_of!(LaserInfo, range_max_m), 40);
        assert_eq!(offset_of!(LaserInfo, serial), 44);
        assert_eq!(offset_of!(LaserInfo, status), 60);
        assert_eq!(offset_of!(LaserInfo, full_circle), 62);
        assert_eq!(offset_of!(LaserInfo, time_offset_s), 64);
        assert_eq!(offset_of!(LaserInfo, time_increment_s), 68);
    }

    #[test]
    fn push_and_iterate_beams() {
        let mut s = Box::new(Scan::ZEROED);
        assert!(s.is_empty());
        s.push_beam(1.5, 0.25, true).unwrap();
        s.push_beam(0.0, 0.5, false).unwrap();
        let b: Vec<_> = s.beams().collect();
        assert_eq!(b.len(), 2);
        assert_eq!(
            b[0],
            Beam {
                range_m: 1.5,
                bearing_rad: 0.25,
                valid: true
            }
        );
        assert!(!b[1].valid);
        assert_eq!(s.beam(2), None);
        for _ in 2..SCAN_MAX_BEAMS {
            s.push_beam(1.0, 0.0, true).unwrap();
        }
        assert_eq!(s.push_beam(1.0, 0.0, true), Err(ScanFull));
        s.beam_count = u32::MAX; // a corrupt peer
        assert_eq!(s.beams().len(), SCAN_MAX_BEAMS);
    }

    #[test]
    fn sensor_blocks_are_clamped() {
        let mut s = Box::new(Scan::ZEROED);
        for i in 0..10 {
            s.push_beam(i as f32, 0.0, true).unwrap();
        }
        s.sensor_count = 2;
        s.sensors[0].first_beam = 0;
        s.sensors[0].beam_count = 4;
        s.sensors[1].first_beam = 4;
        s.sensors[1].beam_count = 100; // overruns the scan
        assert_eq!(s.sensor_beams(0).count(), 4);
        assert_eq!(s.sensor_beams(1).count(), 6);
        assert_eq!(s.sensor_beams(2).count(), 0);
        s.sensor_count = 9;
        assert_eq!(s.sensors().len(), SCAN_MAX_SENSORS);
        s.sensors[1].first_beam = u32::MAX;
        s.sensors[1].beam_count = u32::MAX;
        assert_eq!(s.sensor_beams(1).count(), 0);
    }

    #[test]
    fn serials_round_trip_and_truncate() {
        let mut l = LaserInfo::ZEROED;
        assert_eq!(l.serial(), Some(""));
        l.set_serial("H0812345");
        assert_eq!(l.serial(), Some("H0812345"));
        l.set_serial("0123456789abcdefXYZ");
        assert_eq!(l.serial(), Some("0123456789abcdef"));
        l.set_serial("ééééééééé"); // 18 bytes: cut at a char boundary
        assert_eq!(l.serial(), Some("éééééééé"));
        l.serial[0] = 0xff;
        assert_eq!(l.serial(), None);
        l.status = SensorStatus::Fault.into();
        assert_eq!(l.status(), Ok(SensorStatus::Fault));
    }

    #[test]
    fn debug_is_short() {
        let s = Scan::ZEROED;
        assert!(format!("{s:?}").len() < 2_000);
    }
}
