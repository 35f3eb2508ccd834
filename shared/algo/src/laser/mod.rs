//! Laser simulation: two URG-04LX-class scanners back to back, ray casting (issue 4 §1).
//!
//! # Layout
//! - [`urg`]: the URG-04LX step geometry (SCIP2 §6), its range readings and error codes (§8), the
//!   datasheet noise model, and [`urg::simulate_sweep`] (one sensor's raw sweep by ray casting).
//! - [`scene`]: the world to ray-cast, in the paper's realistic space: cylinders (the landmark and
//!   distractors), wall segments and boxes (oriented rectangles).
//! - [`merge`]: raw sweeps → the merged [`Scan`] (robot frame, polar about the robot's centre),
//!   exactly as the scan acquisition process publishes it; [`merge::LaserRig`] simulates and merges
//!   all the profile's sensors in one call.
//! - [`rooms`]: seeded random test scenes (rooms, clutter, a landmark at a chosen range).
//!
//! # Frames
//! The scene and the robot pose are in the paper's realistic space ([`crate::geometry::Pose`]).
//! Mount poses ([`crate::profile::LaserMount`]) and every [`Scan`] are REP-103 (body frame: x
//! forward, y left, bearings counter-clockwise from forward); mount positions are converted with
//! [`crate::geometry::frames`].

pub mod merge;
pub mod rooms;
pub mod scene;
pub mod urg;

pub use merge::{LaserRig, Merger};
pub use scene::{BoxObstacle, Cylinder, Hit, HitKind, Scene, Wall};
pub use urg::{NoiseModel, Reading, UrgConfig};

/// Beams a [`Scan`] can hold (the wire sample `lodestar_msgs::Scan` holds as many).
pub const SCAN_CAPACITY: usize = 2048;
/// Sensors a [`Scan`] can merge.
pub const MAX_SENSORS: usize = 2;

/// One sensor's block of beams in a [`Scan`].
///
/// Mount pose in the REP-103 body frame (x forward, y left, yaw counter-clockwise from forward).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorMeta {
    /// Index of this sensor's first beam in the scan's arrays.
    pub first_beam: usize,
    /// Number of this sensor's beams (consecutive from `first_beam`, in increasing bearing
    /// modulo 2π).
    pub beam_count: usize,
    /// Mount position, forward, metres.
    pub mount_x_m: f64,
    /// Mount position, left, metres.
    pub mount_y_m: f64,
    /// Mount yaw, counter-clockwise, radians.
    pub mount_yaw_rad: f64,
    /// Mounted upside down (its angles were sign-flipped before adding the yaw).
    pub upside_down: bool,
    /// Nominal angle between consecutive beams, radians (> 0).
    pub angle_increment_rad: f64,
    /// Shortest valid range, metres.
    pub range_min_m: f64,
    /// Longest valid range, metres.
    pub range_max_m: f64,
    /// The block covers the full circle: its last beam is adjacent to its first.
    pub full_circle: bool,
    /// Whether the sensor delivered this sweep (when false its beams are all invalid).
    pub ok: bool,
    /// When the block's first beam (`first_beam`) was measured, seconds after the scan's
    /// [`Scan::stamp_s`] (0 when unknown). See [`SensorMeta::beam_time_s`].
    pub time_offset_s: f64,
    /// Time from one stored beam to the next, seconds: `+1/(ARES·rate)` for a URG whose steps are
    /// stored in measurement order, negative when they are stored in reverse (upside down); 0
    /// when unknown (every beam is then taken as measured at `time_offset_s`).
    pub time_increment_s: f64,
}

impl SensorMeta {
    /// When beam `i` of the scan (an index in this block) was measured, seconds after the
    /// scan's stamp: `time_offset_s + (i − first_beam)·time_increment_s` (SCIP2 §6: step `s` of
    /// a URG is measured `s/(ARES·rate)` after its step 0; [`urg::step_time_s`]).
    pub fn beam_time_s(&self, i: usize) -> f64 {
        self.time_offset_s + (i as f64 - self.first_beam as f64) * self.time_increment_s
    }
}

/// The merged omnidirectional sweep, as the scan acquisition process publishes it
/// (`lodestar_msgs::Scan`, field for field).
///
/// - Frame: REP-103 body frame, **polar about the robot's centre** (each sensor's ranges and
///   bearings already corrected for its mount): bearing counter-clockwise from forward, in
///   (−π, π].
/// - Layout: beams `0..beam_count`, stored sensor by sensor (`sensors[k].first_beam`), each block
///   in the sensor's step order (increasing bearing modulo 2π). Two URG-04LX give 2 × 682 beams;
///   the overlap sectors at the sides are kept (the detector handles the seam).
/// - Invalid beams (error codes, out of range, dropouts) have `valid[i] == false`; their range is
///   0 and their bearing is the beam's direction seen from the robot's centre at 1 m.
///
/// Fixed capacity (~20 KB): allocate once (e.g. [`Scan::new_boxed`]) and refill in place.
#[derive(Clone, PartialEq)]
pub struct Scan {
    /// Number of beams in use (≤ [`SCAN_CAPACITY`]).
    pub beam_count: usize,
    /// Range of each beam from the robot's centre, metres.
    pub range_m: [f32; SCAN_CAPACITY],
    /// Bearing of each beam, counter-clockwise from forward, radians, in (−π, π].
    pub bearing_rad: [f32; SCAN_CAPACITY],
    /// Whether each beam holds a usable range.
    pub valid: [bool; SCAN_CAPACITY],
    /// Number of sensors in `sensors`.
    pub sensor_count: usize,
    /// Per-sensor metadata.
    pub sensors: [SensorMeta; MAX_SENSORS],
    /// Time of the sweep (its first sensor's first step), seconds, on the caller's clock.
    pub stamp_s: f64,
}

impl Default for Scan {
    fn default() -> Self {
        Self {
            beam_count: 0,
            range_m: [0.0; SCAN_CAPACITY],
            bearing_rad: [0.0; SCAN_CAPACITY],
            valid: [false; SCAN_CAPACITY],
            sensor_count: 0,
            sensors: [SensorMeta::default(); MAX_SENSORS],
            stamp_s: 0.0,
        }
    }
}

impl std::fmt::Debug for Scan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.beam_count.min(SCAN_CAPACITY);
        f.debug_struct("Scan")
            .field("beam_count", &self.beam_count)
            .field(
                "valid_beams",
                &self.valid[..n].iter().filter(|v| **v).count(),
            )
            .field("sensors", &self.sensors())
            .field("stamp_s", &self.stamp_s)
            .finish_non_exhaustive()
    }
}

/// Why a uniform sweep could not be stored in a [`Scan`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// More beams than [`SCAN_CAPACITY`].
    #[error("too many beams: {0} (at most {SCAN_CAPACITY})")]
    TooManyBeams(usize),
    /// No beam at all.
    #[error("the scan has no beams")]
    Empty,
    /// A geometry parameter is not finite or out of range.
    #[error("invalid scan parameter {0}")]
    BadParameter(&'static str),
}

impl Scan {
    /// A zeroed scan on the heap (the array is too large to move around on the stack freely).
    pub fn new_boxed() -> Box<Self> {
        Box::default()
    }

    /// The sensors `0..sensor_count`.
    pub fn sensors(&self) -> &[SensorMeta] {
        &self.sensors[..self.sensor_count.min(MAX_SENSORS)]
    }

    /// Marks every beam as measured at the stamp (an instantaneous sweep: a simulation without
    /// motion skew, or a source without per-beam timing).
    pub fn clear_beam_timing(&mut self) {
        for s in &mut self.sensors {
            s.time_offset_s = 0.0;
            s.time_increment_s = 0.0;
        }
    }

    /// Empties the scan (keeps the buffers).
    pub fn clear(&mut self) {
        self.beam_count = 0;
        self.sensor_count = 0;
    }

    /// Fills the scan with one uniform sweep measured **from the robot's centre**: beam `i` at
    /// bearing `angle_min + i·increment` (REP-103, counter-clockwise), range `ranges[i]`; a
    /// range outside `[range_min, range_max]` or not finite (`None`, NaN) is an invalid beam. A
    /// sweep covering at least 2π − increment/2 is marked `full_circle` (it wraps around). Ranges
    /// are stored as `f32`; one that does not fit is invalid too.
    ///
    /// This is the input of `lodestar detect --jsonl` (a `sensor_msgs/LaserScan`-like sweep).
    pub fn fill_uniform(
        &mut self,
        angle_min_rad: f64,
        angle_increment_rad: f64,
        range_min_m: f64,
        range_max_m: f64,
        ranges_m: impl ExactSizeIterator<Item = Option<f64>>,
    ) -> Result<(), ScanError> {
        let n = ranges_m.len();
        if n > SCAN_CAPACITY {
            return Err(ScanError::TooManyBeams(n));
        }
        if n == 0 {
            return Err(ScanError::Empty);
        }
        if !angle_min_rad.is_finite() {
            return Err(ScanError::BadParameter("angle_min_rad"));
        }
        if !(angle_increment_rad.is_finite() && angle_increment_rad != 0.0)
            || angle_increment_rad.abs() * n as f64 > 2.0 * std::f64::consts::PI + 1e-6
        {
            return Err(ScanError::BadParameter("angle_increment_rad"));
        }
        if !(range_min_m.is_finite() && range_min_m >= 0.0) {
            return Err(ScanError::BadParameter("range_min_m"));
        }
        if !(range_max_m.is_finite() && range_max_m > range_min_m) {
            return Err(ScanError::BadParameter("range_max_m"));
        }
        for (i, r) in ranges_m.enumerate() {
            let a = crate::geometry::wrap_angle(angle_min_rad + i as f64 * angle_increment_rad);
            match r {
                Some(r)
                    if r.is_finite()
                        && (r as f32).is_finite()
                        && r >= range_min_m
                        && r <= range_max_m =>
                {
                    self.range_m[i] = r as f32;
                    self.valid[i] = true;
                }
                _ => {
                    self.range_m[i] = 0.0;
                    self.valid[i] = false;
                }
            }
            self.bearing_rad[i] = a as f32;
        }
        // Negative increments: store in increasing bearing order (reverse in place).
        if angle_increment_rad < 0.0 {
            self.range_m[..n].reverse();
            self.bearing_rad[..n].reverse();
            self.valid[..n].reverse();
        }
        let inc = angle_increment_rad.abs();
        self.beam_count = n;
        self.sensor_count = 1;
        self.sensors[0] = SensorMeta {
            first_beam: 0,
            beam_count: n,
            mount_x_m: 0.0,
            mount_y_m: 0.0,
            mount_yaw_rad: 0.0,
            upside_down: false,
            angle_increment_rad: inc,
            range_min_m,
            range_max_m,
            full_circle: inc * n as f64 >= 2.0 * std::f64::consts::PI - 0.5 * inc,
            ok: true,
            // A `LaserScan`-like sweep without timing: every beam at the stamp.
            time_offset_s: 0.0,
            time_increment_s: 0.0,
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_fill_marks_invalid_and_full_circle() {
        let mut s = Scan::new_boxed();
        let da = 2.0 * std::f64::consts::PI / 8.0;
        let r = [1.0, f64::NAN, 0.01, 10.0, 2.0, 3.0, 4.0, 5.0];
        s.fill_uniform(-3.0, da, 0.02, 5.6, r.iter().map(|&x| Some(x)))
            .unwrap();
        assert_eq!(s.beam_count, 8);
        assert_eq!(
            &s.valid[..8],
            &[true, false, false, false, true, true, true, true]
        );
        assert!(s.sensors[0].full_circle);
        assert!((s.bearing_rad[0] as f64 + 3.0).abs() < 1e-6);
        // 7 beams of 2π/8 do not close the circle.
        s.fill_uniform(-3.0, da, 0.02, 5.6, r[..7].iter().map(|&x| Some(x)))
            .unwrap();
        assert!(!s.sensors[0].full_circle);
    }

    #[test]
    fn negative_increment_is_stored_in_increasing_bearing() {
        let mut s = Scan::new_boxed();
        let r = [1.0, 2.0, 3.0];
        s.fill_uniform(0.2, -0.1, 0.02, 5.6, r.iter().map(|&x| Some(x)))
            .unwrap();
        // Beams at 0.2, 0.1, 0.0 → stored at 0.0, 0.1, 0.2 with their ranges.
        assert!((s.bearing_rad[0]).abs() < 1e-6 && (s.bearing_rad[2] - 0.2).abs() < 1e-6);
        assert_eq!(&s.range_m[..3], &[3.0, 2.0, 1.0]);
    }

    #[test]
    fn uniform_fill_rejects_bad_geometry() {
        let mut s = Scan::new_boxed();
        let one = [Some(1.0)];
        assert!(s.fill_uniform(0.0, 0.0, 0.0, 1.0, one.into_iter()).is_err());
        assert!(s.fill_uniform(0.0, 0.1, 2.0, 1.0, one.into_iter()).is_err());
        assert!(
            s.fill_uniform(f64::NAN, 0.1, 0.0, 1.0, one.into_iter())
                .is_err()
        );
        assert_eq!(
            s.fill_uniform(0.0, 0.1, 0.0, 1.0, std::iter::empty()),
            Err(ScanError::Empty)
        );
        let many = vec![Some(1.0); SCAN_CAPACITY + 1];
        assert_eq!(
            s.fill_uniform(0.0, 1e-4, 0.0, 1.0, many.into_iter()),
            Err(ScanError::TooManyBeams(SCAN_CAPACITY + 1))
        );
    }
}
