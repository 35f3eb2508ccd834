//! Raw URG sweeps → the merged [`Scan`] (robot frame, polar about the robot's centre).
//!
//! Each sensor's readings become points in the REP-103 body frame with SCIP2 §11:
//! `θ_robot = ±θ_sensor + ψ`, `p = (x_m, y_m) + r·(cos θ_robot, sin θ_robot)`, then range and
//! bearing of `p` from the robot's centre. Sensors are stored block by block, each in increasing
//! bearing (an upside-down sensor's steps are reversed); the overlap sectors are kept.
//!
//! # Beam timing
//! Every block carries when its beams were measured ([`SensorMeta::time_offset_s`],
//! [`SensorMeta::time_increment_s`]), with the one convention of [`urg::step_time_s`]: step `s`
//! is measured `s/(ARES·rate)` after the sensor's step 0. [`Merger::merge`] takes every sensor's
//! step 0 at the scan's stamp (the simulation's synchronised sensors); [`Merger::merge_timed`]
//! takes each sensor's own step-0 time and rate (real units, independent clocks). Consumers
//! (the tracker) use it to bring what they see to the stamp's time while the robot moves.

use super::scene::Scene;
use super::urg::{self, DMAX_MM, DMIN_MM, Motion, UrgConfig, simulate_sweep};
use super::{MAX_SENSORS, SCAN_CAPACITY, Scan, SensorMeta};
use crate::geometry::Pose;
use crate::profile::LaserMount;
use rand::Rng;

/// Why a [`Merger`] or [`LaserRig`] cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MergeError {
    /// No sensor, or more than [`MAX_SENSORS`].
    #[error("need 1..={MAX_SENSORS} lasers, got {0}")]
    SensorCount(usize),
    /// The sensors' beams do not fit a [`Scan`].
    #[error("{0} beams do not fit a scan ({SCAN_CAPACITY})")]
    TooManyBeams(usize),
    /// Invalid URG settings.
    #[error("invalid URG settings")]
    BadConfig,
}

/// Per-sensor constants of the merge, computed once.
#[derive(Debug, Clone)]
struct Block {
    mount: LaserMount,
    steps: usize,
    /// `(cos, sin)` of each step's body angle, in **output** order.
    dir: Vec<(f64, f64)>,
    /// Index into the raw sweep of each output beam.
    raw_index: Vec<usize>,
    /// Bearing of an invalid beam (its ray at 1 m seen from the centre), output order.
    invalid_bearing: Vec<f32>,
    /// Step of the raw sweep's first value.
    first_step: u32,
}

/// When one sensor's sweep was measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepTiming {
    /// Time of the sensor's step 0, seconds, on the clock of the scan's stamp.
    pub step0_s: f64,
    /// Sweeps per second (10 Hz for a URG-04LX at 600 rpm).
    pub scan_rate_hz: f64,
}

/// Merges raw sweeps of up to [`MAX_SENSORS`] URG-04LX into a [`Scan`]; no allocation per scan.
#[derive(Debug, Clone)]
pub struct Merger {
    blocks: Vec<Block>,
    scan_rate_hz: f64,
}

impl Merger {
    /// A merger for `mounts` (in the order they are stored), each measuring steps
    /// `first_step..=last_step`.
    pub fn new(mounts: &[LaserMount], first_step: u32, last_step: u32) -> Result<Self, MergeError> {
        if mounts.is_empty() || mounts.len() > MAX_SENSORS {
            return Err(MergeError::SensorCount(mounts.len()));
        }
        if !(urg::AMIN <= first_step && first_step <= last_step && last_step <= urg::AMAX) {
            return Err(MergeError::BadConfig);
        }
        let steps = (last_step - first_step + 1) as usize;
        if steps * mounts.len() > SCAN_CAPACITY {
            return Err(MergeError::TooManyBeams(steps * mounts.len()));
        }
        let blocks = mounts
            .iter()
            .map(|m| {
                let order: Vec<usize> = if m.upside_down {
                    (0..steps).rev().collect()
                } else {
                    (0..steps).collect()
                };
                let mut dir = Vec::with_capacity(steps);
                let mut invalid_bearing = Vec::with_capacity(steps);
                for &k in &order {
                    let a = urg::body_angle_rad(m, first_step + k as u32);
                    let (s, c) = a.sin_cos();
                    dir.push((c, s));
                    invalid_bearing.push((m.y_m + s).atan2(m.x_m + c) as f32);
                }
                Block {
                    mount: m.clone(),
                    steps,
                    dir,
                    raw_index: order,
                    invalid_bearing,
                    first_step,
                }
            })
            .collect();
        Ok(Self {
            blocks,
            scan_rate_hz: UrgConfig::default().scan_rate_hz,
        })
    }

    /// The same merger for sensors sweeping at `scan_rate_hz` (default 10 Hz; a finite value
    /// > 0, else the default is kept), used by [`Merger::merge`] for the beam timing.
    pub fn with_scan_rate_hz(mut self, scan_rate_hz: f64) -> Self {
        if scan_rate_hz.is_finite() && scan_rate_hz > 0.0 {
            self.scan_rate_hz = scan_rate_hz;
        }
        self
    }

    /// Number of sensors.
    pub fn sensor_count(&self) -> usize {
        self.blocks.len()
    }

    /// Steps per sensor sweep.
    pub fn steps(&self) -> usize {
        self.blocks[0].steps
    }

    /// Merges one raw sweep per sensor (`raw[k]` = sensor `k`'s values of steps
    /// `first_step..=last_step`, mm or error codes; `None` = the sensor delivered nothing, its
    /// beams are stored invalid) into `out`. Values outside `DMIN..=DMAX` are invalid beams.
    /// Every sensor's step 0 is at `stamp_s` (synchronised sensors) at the merger's rate.
    pub fn merge(&self, raw: &[Option<&[u16]>], stamp_s: f64, out: &mut Scan) {
        self.merge_timed(raw, &[], stamp_s, out);
    }

    /// [`Merger::merge`] with each sensor's own timing: `timing[k]` for sensor `k` (missing
    /// entries: step 0 at `stamp_s`, the merger's rate). The blocks' beam times are relative to
    /// `stamp_s` (normally the earliest step 0).
    pub fn merge_timed(
        &self,
        raw: &[Option<&[u16]>],
        timing: &[SweepTiming],
        stamp_s: f64,
        out: &mut Scan,
    ) {
        out.beam_count = 0;
        out.sensor_count = self.blocks.len();
        out.stamp_s = stamp_s;
        let mut i = 0usize;
        for (k, b) in self.blocks.iter().enumerate() {
            let sweep = raw.get(k).copied().flatten();
            let first = i;
            for j in 0..b.steps {
                let mm = sweep.and_then(|s| s.get(b.raw_index[j]).copied());
                match mm {
                    Some(mm) if (DMIN_MM..=DMAX_MM).contains(&mm) => {
                        let r = f64::from(mm) / 1e3;
                        let (c, s) = b.dir[j];
                        let px = b.mount.x_m + r * c;
                        let py = b.mount.y_m + r * s;
                        out.range_m[i] = px.hypot(py) as f32;
                        out.bearing_rad[i] = py.atan2(px) as f32;
                        out.valid[i] = true;
                    }
                    _ => {
                        out.range_m[i] = 0.0;
                        out.bearing_rad[i] = b.invalid_bearing[j];
                        out.valid[i] = false;
                    }
                }
                i += 1;
            }
            out.sensors[k] = SensorMeta {
                first_beam: first,
                beam_count: b.steps,
                mount_x_m: b.mount.x_m,
                mount_y_m: b.mount.y_m,
                mount_yaw_rad: b.mount.yaw_rad,
                upside_down: b.mount.upside_down,
                angle_increment_rad: urg::STEP_RAD,
                range_min_m: f64::from(DMIN_MM) * 1e-3,
                range_max_m: f64::from(DMAX_MM) * 1e-3,
                full_circle: false,
                ok: sweep.is_some(),
                time_offset_s: 0.0,
                time_increment_s: 0.0,
            };
            let t = timing.get(k).copied().unwrap_or(SweepTiming {
                step0_s: stamp_s,
                scan_rate_hz: self.scan_rate_hz,
            });
            if t.step0_s.is_finite() && t.scan_rate_hz.is_finite() && t.scan_rate_hz > 0.0 {
                let first_raw = b.raw_index.first().copied().unwrap_or(0) as u32;
                let step_s = urg::step_time_s(1, t.scan_rate_hz);
                let m = &mut out.sensors[k];
                m.time_offset_s = t.step0_s - stamp_s
                    + urg::step_time_s(b.first_step + first_raw, t.scan_rate_hz);
                // Output order is step order, or its reverse (upside down).
                m.time_increment_s = if b.mount.upside_down { -step_s } else { step_s };
            }
        }
        out.beam_count = i;
    }
}

/// The simulated laser rig: the profile's sensors, each simulated by ray casting
/// ([`simulate_sweep`]) and merged ([`Merger`]). Buffers are allocated once here.
#[derive(Debug, Clone)]
pub struct LaserRig {
    mounts: Vec<LaserMount>,
    config: UrgConfig,
    merger: Merger,
    raw: Vec<[u16; urg::STEPS]>,
}

impl LaserRig {
    /// A rig of `mounts` (e.g. `RobotProfile::p3dx().lasers`), all with `config`.
    pub fn new(mounts: &[LaserMount], config: UrgConfig) -> Result<Self, MergeError> {
        if !config.is_valid() {
            return Err(MergeError::BadConfig);
        }
        let merger = Merger::new(mounts, config.first_step, config.last_step)?
            .with_scan_rate_hz(config.scan_rate_hz);
        Ok(Self {
            mounts: mounts.to_vec(),
            config,
            merger,
            raw: vec![[0; urg::STEPS]; mounts.len()],
        })
    }

    /// The URG settings.
    pub fn config(&self) -> &UrgConfig {
        &self.config
    }

    /// The mounts.
    pub fn mounts(&self) -> &[LaserMount] {
        &self.mounts
    }

    /// The raw sweep of sensor `k` from the last [`LaserRig::simulate`].
    pub fn raw(&self, k: usize) -> &[u16] {
        &self.raw[k][..self.config.steps()]
    }

    /// Simulates one merged sweep of a robot at `pose` (realistic space, at step 0 of both
    /// sensors, which are assumed synchronised) moving with `motion`, into `out`. The points are
    /// expressed in the robot frame at step 0, as an acquisition that does not de-skew would.
    pub fn simulate<R: Rng + ?Sized>(
        &mut self,
        scene: &Scene,
        pose: &Pose,
        motion: Motion,
        rng: &mut R,
        stamp_s: f64,
        out: &mut Scan,
    ) {
        for (m, raw) in self.mounts.iter().zip(self.raw.iter_mut()) {
            simulate_sweep(scene, pose, motion, m, &self.config, rng, raw);
        }
        let n = self.config.steps();
        let mut sweeps: [Option<&[u16]>; MAX_SENSORS] = [None; MAX_SENSORS];
        for (s, raw) in sweeps.iter_mut().zip(self.raw.iter()) {
            *s = Some(&raw[..n]);
        }
        self.merger
            .merge(&sweeps[..self.mounts.len()], stamp_s, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::frames::Rep103Point;
    use crate::geometry::{Reduced, World, world_to_reduced};
    use crate::laser::scene::Cylinder;
    use crate::laser::urg::NoiseModel;
    use crate::profile::RobotProfile;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn quiet() -> UrgConfig {
        UrgConfig {
            noise: NoiseModel::NONE,
            dropout_probability: 0.0,
            ..UrgConfig::default()
        }
    }

    /// Every valid beam's point lies on the surface of the obstacle (here a single cylinder), in
    /// the robot frame computed from the ground truth: the merge's frame handling is right.
    #[test]
    fn merged_points_lie_on_the_true_cylinder_all_around() {
        let p = RobotProfile::p3dx();
        let mut rig = LaserRig::new(&p.lasers, quiet()).unwrap();
        let mut scan = Scan::new_boxed();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let pose = Pose::new(0.4, -0.3, 1.0);
        for k in 0..16 {
            let a = k as f64 * std::f64::consts::PI / 8.0 + 0.1;
            let c = World::new(pose.x_m + 2.0 * a.cos(), pose.y_m + 2.0 * a.sin());
            let scene = Scene {
                landmark: Some(Cylinder {
                    centre: c,
                    diameter_m: 0.3,
                }),
                ..Scene::default()
            };
            rig.simulate(&scene, &pose, Motion::default(), &mut rng, 0.0, &mut scan);
            assert_eq!(scan.beam_count, 2 * urg::STEPS);
            let truth = world_to_reduced(&pose, c).to_rep103();
            let mut n = 0;
            for i in 0..scan.beam_count {
                if !scan.valid[i] {
                    continue;
                }
                let (r, b) = (scan.range_m[i] as f64, scan.bearing_rad[i] as f64);
                let d = (r * b.cos() - truth.x_m).hypot(r * b.sin() - truth.y_m);
                assert!((d - 0.15).abs() < 1.5e-3, "beam {i}: {d}");
                n += 1;
            }
            assert!(n >= 20, "direction {k}: only {n} beams");
            // The reduced-space bearing agrees too (one more frame check).
            let red = Reduced::from_rep103(Rep103Point::new(truth.x_m, truth.y_m));
            assert!((red.x_m.hypot(red.y_m) - 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn beams_carry_the_urg_step_times() {
        // SCIP2 §6 at 10 Hz: step s at s·97.65625 µs after step 0; the first stored beam of a
        // normal block is step 44 (4.3 ms), of an upside-down block step 725 (stored reversed).
        let p = RobotProfile::p3dx();
        let mut mounts = p.lasers.clone();
        mounts[1].upside_down = true;
        let m = Merger::new(&mounts, urg::AMIN, urg::AMAX).unwrap();
        let raw = [1000u16; urg::STEPS];
        let mut scan = Scan::new_boxed();
        m.merge(&[Some(&raw), Some(&raw)], 2.0, &mut scan);
        let step = urg::step_time_s(1, 10.0);
        let (a, b) = (scan.sensors[0], scan.sensors[1]);
        assert!((a.time_offset_s - urg::step_time_s(urg::AMIN, 10.0)).abs() < 1e-12);
        assert!((a.time_increment_s - step).abs() < 1e-15);
        assert!((a.beam_time_s(a.first_beam + 340) - urg::step_time_s(384, 10.0)).abs() < 1e-12);
        assert!((b.time_offset_s - urg::step_time_s(urg::AMAX, 10.0)).abs() < 1e-12);
        assert!((b.time_increment_s + step).abs() < 1e-15);
        let last = b.first_beam + b.beam_count - 1;
        assert!((b.beam_time_s(last) - urg::step_time_s(urg::AMIN, 10.0)).abs() < 1e-12);
        // Each sensor's own step 0 and rate (independent units): relative to the stamp.
        let timing = [
            SweepTiming {
                step0_s: 2.0,
                scan_rate_hz: 10.0,
            },
            SweepTiming {
                step0_s: 2.03,
                scan_rate_hz: 5.0,
            },
        ];
        m.merge_timed(&[Some(&raw), Some(&raw)], &timing, 2.0, &mut scan);
        let b = scan.sensors[1];
        assert!((b.time_offset_s - (0.03 + urg::step_time_s(urg::AMAX, 5.0))).abs() < 1e-9);
        assert!((b.time_increment_s + urg::step_time_s(1, 5.0)).abs() < 1e-15);
        scan.clear_beam_timing();
        assert_eq!(scan.sensors[1].beam_time_s(last), 0.0);
    }

    #[test]
    fn blocks_are_in_increasing_bearing_and_a_missing_sensor_is_invalid() {
        let p = RobotProfile::p3dx();
        let m = Merger::new(&p.lasers, urg::AMIN, urg::AMAX).unwrap();
        let raw = [1000u16; urg::STEPS];
        let mut scan = Scan::new_boxed();
        m.merge(&[Some(&raw), None], 1.5, &mut scan);
        assert_eq!(scan.sensor_count, 2);
        let s0 = scan.sensors[0];
        assert!(s0.ok && !scan.sensors[1].ok);
        for i in s0.first_beam + 1..s0.first_beam + s0.beam_count {
            assert!(scan.bearing_rad[i] > scan.bearing_rad[i - 1]);
        }
        let s1 = scan.sensors[1];
        assert!(
            scan.valid[s1.first_beam..s1.first_beam + s1.beam_count]
                .iter()
                .all(|v| !v)
        );
        // Upside down: still increasing bearing.
        let mut mounts = p.lasers.clone();
        mounts[0].upside_down = true;
        let m = Merger::new(&mounts, urg::AMIN, urg::AMAX).unwrap();
        m.merge(&[Some(&raw), Some(&raw)], 0.0, &mut scan);
        for i in 1..urg::STEPS {
            assert!(scan.bearing_rad[i] > scan.bearing_rad[i - 1]);
        }
        assert!(Merger::new(&[], urg::AMIN, urg::AMAX).is_err());
    }
}
