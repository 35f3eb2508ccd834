//! The Hokuyo URG-04LX: step geometry (SCIP2 §6), readings and error codes (§8), the datasheet
//! noise model, and one simulated sweep by ray casting.
//!
//! Conventions (SCIP2 §6): `angle(step) = (step − AFRT)·2π/ARES`, counter-clockwise seen from
//! above, 0 on the sensor's front axis; a beam is assigned the angle of its step (cluster 1, the
//! vendor library's "first step" convention). Step `s` is measured `s/ARES` of a revolution after
//! step 0 (the scan's timestamp).

use super::scene::Scene;
use crate::geometry::frames::Rep103Point;
use crate::geometry::{Pose, Reduced, integrate, reduced_to_world};
use crate::profile::LaserMount;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// Steps per full revolution (`ARES`).
pub const ARES: u32 = 1024;
/// First measured step (`AMIN`).
pub const AMIN: u32 = 44;
/// Last measured step (`AMAX`).
pub const AMAX: u32 = 725;
/// Step on the sensor's front axis (`AFRT`).
pub const AFRT: u32 = 384;
/// Measured steps per sweep (`AMAX − AMIN + 1` = 682, 239.77°).
pub const STEPS: usize = (AMAX - AMIN + 1) as usize;
/// Shortest valid distance, mm (`DMIN`); smaller values are error codes.
pub const DMIN_MM: u16 = 20;
/// Longest valid distance, mm (`DMAX`).
pub const DMAX_MM: u16 = 5600;
/// Angle between steps, radians (360°/1024).
pub const STEP_RAD: f64 = 2.0 * PI / ARES as f64;

/// URG-04LX error codes for no return (SCIP2 §8; any value below [`DMIN_MM`]).
pub mod codes {
    /// No valid return ("possibly at 22 m").
    pub const NO_RETURN: u16 = 0;
    /// Reflected light of low intensity.
    pub const LOW_INTENSITY: u16 = 1;
    /// Others.
    pub const OTHERS: u16 = 6;
    /// The preceding and succeeding steps have errors.
    pub const NEIGHBOUR_ERRORS: u16 = 7;
    /// Non-measurable step.
    pub const NON_MEASURABLE: u16 = 19;
    /// The codes a simulated dropout draws from (those seen in a real capture, SCIP2 §8, plus
    /// low intensity).
    pub const DROPOUT: [u16; 4] = [NO_RETURN, LOW_INTENSITY, OTHERS, NEIGHBOUR_ERRORS];
}

/// When step `step` is measured, seconds after step 0 (the scan's timestamp), at `scan_rate_hz`
/// sweeps per second (SCIP2 §6: one revolution per sweep, `ARES` steps per revolution; at 10 Hz a
/// step lasts ≈ 97.7 µs and step 44 is measured ≈ 4.3 ms after step 0). The one timing convention
/// of the simulation ([`simulate_sweep`]) and of the merged scans ([`super::Merger`]), real or
/// simulated.
pub fn step_time_s(step: u32, scan_rate_hz: f64) -> f64 {
    f64::from(step) / f64::from(ARES) / scan_rate_hz
}

/// The angle of a step in the sensor's frame, radians, counter-clockwise from its front.
pub fn step_angle_rad(step: u32) -> f64 {
    (step as f64 - AFRT as f64) * STEP_RAD
}

/// One decoded URG reading (SCIP2 §8's recommended model).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reading {
    /// A distance, mm (`DMIN..=DMAX`).
    Range(u16),
    /// An error code (a value below `DMIN`), or a value above `DMAX` (kept as is).
    Error(u16),
}

impl Reading {
    /// Classifies a raw value.
    pub const fn from_raw(mm: u16) -> Self {
        if mm < DMIN_MM || mm > DMAX_MM {
            Reading::Error(mm)
        } else {
            Reading::Range(mm)
        }
    }

    /// The range in metres, if valid.
    pub fn range_m(self) -> Option<f64> {
        match self {
            Reading::Range(mm) => Some(f64::from(mm) / 1e3),
            Reading::Error(_) => None,
        }
    }
}

/// Range noise of the URG-04LX datasheet: accuracy ±10 mm up to 1 m, ±1 % of the distance
/// beyond. Modelled as Gaussian with the datasheet limit at 3σ:
/// `σ(r) = max(abs, rel·r)` with `abs = 10/3 mm`, `rel = 1/3 %` (the knee is at 1 m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseModel {
    /// σ below the knee, metres.
    pub sigma_abs_m: f64,
    /// σ as a fraction of the range beyond the knee.
    pub sigma_rel: f64,
}

impl NoiseModel {
    /// The datasheet model (3σ = ±10 mm / ±1 %).
    pub const DATASHEET: NoiseModel = NoiseModel {
        sigma_abs_m: 0.010 / 3.0,
        sigma_rel: 0.01 / 3.0,
    };
    /// No noise (only the millimetre quantisation remains).
    pub const NONE: NoiseModel = NoiseModel {
        sigma_abs_m: 0.0,
        sigma_rel: 0.0,
    };

    /// σ at range `r_m`, metres.
    pub fn sigma_m(&self, r_m: f64) -> f64 {
        self.sigma_abs_m.max(self.sigma_rel * r_m)
    }
}

impl Default for NoiseModel {
    fn default() -> Self {
        Self::DATASHEET
    }
}

/// Simulation settings of one URG-04LX.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UrgConfig {
    /// Sweeps per second (10 Hz at the default 600 rpm; `CR` changes it). Only the time at which
    /// each step is measured depends on it.
    pub scan_rate_hz: f64,
    /// Range noise.
    pub noise: NoiseModel,
    /// Probability that a beam returns an error code instead of a range (independent per beam).
    pub dropout_probability: f64,
    /// First measured step (≥ [`AMIN`]).
    pub first_step: u32,
    /// Last measured step (≤ [`AMAX`]).
    pub last_step: u32,
}

impl Default for UrgConfig {
    fn default() -> Self {
        Self {
            scan_rate_hz: 10.0,
            noise: NoiseModel::DATASHEET,
            dropout_probability: 0.01,
            first_step: AMIN,
            last_step: AMAX,
        }
    }
}

impl UrgConfig {
    /// Number of steps measured per sweep.
    pub fn steps(&self) -> usize {
        (self.last_step.saturating_sub(self.first_step) + 1) as usize
    }

    /// Whether the settings are usable.
    pub fn is_valid(&self) -> bool {
        self.scan_rate_hz.is_finite()
            && self.scan_rate_hz > 0.0
            && (0.0..=1.0).contains(&self.dropout_probability)
            && self.noise.sigma_abs_m >= 0.0
            && self.noise.sigma_rel >= 0.0
            && AMIN <= self.first_step
            && self.first_step <= self.last_step
            && self.last_step <= AMAX
    }
}

/// The robot's commanded motion during a sweep (constant over it): forward speed and turn rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Forward speed, m/s.
    pub v_m_s: f64,
    /// Turn rate, counter-clockwise, rad/s.
    pub omega_rad_s: f64,
}

/// A mount's direction of step `step` in the REP-103 body frame, radians counter-clockwise from
/// forward (`θ_robot = ±θ_sensor + ψ`, SCIP2 §11).
pub fn body_angle_rad(mount: &LaserMount, step: u32) -> f64 {
    let a = step_angle_rad(step);
    mount.yaw_rad + if mount.upside_down { -a } else { a }
}

/// Simulates one sweep of one sensor mounted at `mount` on a robot at `pose` (realistic space,
/// the robot's pose at step 0), moving with `motion` during the sweep: writes the raw values of
/// steps `cfg.first_step..=cfg.last_step` into `out[..cfg.steps()]` (mm, or an error code below
/// 20) and returns the number written. No allocation.
///
/// Model: exact ray casting from the sensor's position at each step's time; no hit or a hit
/// beyond DMAX → code 0 (no return); a hit closer than DMIN → code 19; otherwise the true
/// distance plus Gaussian noise ([`NoiseModel`]), rounded to the millimetre and clamped to
/// `DMIN..`; with probability `dropout_probability` a random code of [`codes::DROPOUT`].
///
/// # Panics
/// If `out` is shorter than `cfg.steps()`.
pub fn simulate_sweep<R: Rng + ?Sized>(
    scene: &Scene,
    pose: &Pose,
    motion: Motion,
    mount: &LaserMount,
    cfg: &UrgConfig,
    rng: &mut R,
    out: &mut [u16],
) -> usize {
    let n = cfg.steps();
    assert!(out.len() >= n, "output buffer too short");
    // The mount's position in the reduced space (through the one frame boundary).
    let mount_reduced = Reduced::from_rep103(Rep103Point::new(mount.x_m, mount.y_m));
    let moving = motion.v_m_s != 0.0 || motion.omega_rad_s != 0.0;
    for (k, o) in out[..n].iter_mut().enumerate() {
        let step = cfg.first_step + k as u32;
        let q = if moving {
            integrate(
                pose,
                motion.v_m_s,
                motion.omega_rad_s,
                step_time_s(step, cfg.scan_rate_hz),
            )
        } else {
            *pose
        };
        let origin = reduced_to_world(&q, mount_reduced);
        // REP-103 body angles and the paper's heading are both counter-clockwise, and the paper's
        // world frame is right-handed: the world direction is θ + β.
        let dir = q.theta_rad + body_angle_rad(mount, step);
        let true_m = scene.cast(origin, dir).map(|h| h.distance_m);
        let mut value = match true_m {
            None => codes::NO_RETURN,
            Some(t) if t > f64::from(DMAX_MM) * 1e-3 => codes::NO_RETURN,
            Some(t) if t < f64::from(DMIN_MM) * 1e-3 => codes::NON_MEASURABLE,
            Some(t) => {
                let e: f64 = StandardNormal.sample(rng);
                let mm = ((t + e * cfg.noise.sigma_m(t)) * 1e3).round();
                mm.clamp(f64::from(DMIN_MM), f64::from(u16::MAX)) as u16
            }
        };
        if cfg.dropout_probability > 0.0 && rng.random_bool(cfg.dropout_probability) {
            value = codes::DROPOUT[rng.random_range(0..codes::DROPOUT.len())];
        }
        *o = value;
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::World;
    use crate::laser::scene::{Cylinder, Wall};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn step_geometry_matches_the_spec_table() {
        let deg = |s| step_angle_rad(s).to_degrees();
        assert!((deg(0) + 135.0).abs() < 1e-12);
        assert!((deg(44) + 119.53125).abs() < 1e-12);
        assert!((deg(128) + 90.0).abs() < 1e-12);
        assert_eq!(deg(384), 0.0);
        assert!((deg(640) - 90.0).abs() < 1e-12);
        assert!((deg(725) - 119.8828125).abs() < 1e-12);
        assert_eq!(STEPS, 682);
    }

    #[test]
    fn step_timing_matches_the_spec() {
        // SCIP2 §6: 100 ms per revolution at 10 Hz, step 44 ≈ 4.3 ms, step 725 ≈ 70.8 ms.
        assert!((step_time_s(1, 10.0) - 97.65625e-6).abs() < 1e-12);
        assert!((step_time_s(AMIN, 10.0) - 4.296875e-3).abs() < 1e-12);
        assert!((step_time_s(AMAX, 10.0) - 70.80078125e-3).abs() < 1e-12);
        assert_eq!(step_time_s(0, 10.0), 0.0);
    }

    #[test]
    fn readings_below_dmin_are_errors() {
        assert_eq!(Reading::from_raw(0), Reading::Error(0));
        assert_eq!(Reading::from_raw(19), Reading::Error(19));
        assert_eq!(Reading::from_raw(20).range_m(), Some(0.020));
        assert_eq!(Reading::from_raw(5600).range_m(), Some(5.6));
        assert_eq!(Reading::from_raw(5601).range_m(), None);
    }

    #[test]
    fn datasheet_noise_limits_are_three_sigma() {
        let n = NoiseModel::DATASHEET;
        assert!((3.0 * n.sigma_m(0.5) - 0.010).abs() < 1e-15);
        assert!((3.0 * n.sigma_m(1.0) - 0.010).abs() < 1e-15);
        assert!((3.0 * n.sigma_m(4.0) - 0.040).abs() < 1e-15);
    }

    fn front() -> LaserMount {
        LaserMount {
            name: "front".into(),
            x_m: 0.12,
            y_m: 0.0,
            yaw_rad: 0.0,
            upside_down: false,
        }
    }

    /// The sensor without range noise or dropouts.
    fn noiseless() -> UrgConfig {
        UrgConfig {
            noise: NoiseModel::NONE,
            dropout_probability: 0.0,
            ..UrgConfig::default()
        }
    }

    /// One sweep from the start pose, standing still; returns the number of steps written.
    fn still_sweep(
        scene: &Scene,
        mount: &LaserMount,
        cfg: &UrgConfig,
        rng: &mut ChaCha8Rng,
        out: &mut [u16; STEPS],
    ) -> usize {
        simulate_sweep(scene, &Pose::START, Motion::default(), mount, cfg, rng, out)
    }

    #[test]
    fn noise_free_sweep_hits_a_wall_ahead_at_the_right_distance() {
        // Wall 2 m ahead of the start (y_W = 2): the front sensor at 0.12 m forward sees it at
        // 1.88 m on its front step, and at 1.88/cos(a) at angle a.
        let scene = Scene {
            walls: vec![Wall {
                a: World::new(-10.0, 2.0),
                b: World::new(10.0, 2.0),
            }],
            ..Scene::default()
        };
        let cfg = noiseless();
        let mut out = [0u16; STEPS];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = still_sweep(&scene, &front(), &cfg, &mut rng, &mut out);
        assert_eq!(n, STEPS);
        let at = |step: u32| out[(step - AMIN) as usize];
        assert_eq!(at(AFRT), 1880);
        let a = step_angle_rad(300);
        assert_eq!(at(300), (1880.0 / a.cos()).round() as u16);
        // Sideways and backwards there is nothing: no return.
        assert_eq!(at(640), codes::NO_RETURN);
        assert_eq!(at(AMAX), codes::NO_RETURN);
    }

    #[test]
    fn upside_down_flips_left_and_right() {
        // A cylinder to the robot's left (REP-103 y > 0) is at a positive sensor angle on a normal
        // mount and at a negative one upside down.
        let scene = Scene {
            landmark: Some(Cylinder {
                centre: World::new(-1.0, 1.0), // start frame: ahead-left
                diameter_m: 0.2,
            }),
            ..Scene::default()
        };
        let cfg = noiseless();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut m = front();
        m.x_m = 0.0;
        let mut out = [0u16; STEPS];
        still_sweep(&scene, &m, &cfg, &mut rng, &mut out);
        let left = AFRT + 128 - AMIN; // +45°
        let right = AFRT - 128 - AMIN; // −45°
        assert!(Reading::from_raw(out[left as usize]).range_m().is_some());
        assert!(Reading::from_raw(out[right as usize]).range_m().is_none());
        m.upside_down = true;
        still_sweep(&scene, &m, &cfg, &mut rng, &mut out);
        assert!(Reading::from_raw(out[left as usize]).range_m().is_none());
        assert!(Reading::from_raw(out[right as usize]).range_m().is_some());
        let expect = ((2f64.sqrt() - 0.1) * 1e3).round() as u16;
        assert_eq!(out[right as usize], expect);
    }

    #[test]
    fn noise_statistics_match_the_model_and_dropouts_happen() {
        let scene = Scene {
            walls: vec![Wall {
                a: World::new(-30.0, 3.0),
                b: World::new(30.0, 3.0),
            }],
            ..Scene::default()
        };
        let cfg = UrgConfig {
            dropout_probability: 0.05,
            ..UrgConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut m = front();
        m.x_m = 0.0;
        let mut out = [0u16; STEPS];
        let (mut n, mut s2, mut drops) = (0usize, 0.0, 0usize);
        for _ in 0..50 {
            still_sweep(&scene, &m, &cfg, &mut rng, &mut out);
            // Beams within ±10° of the front: true range 3/cos(a) ≤ 3.05 m.
            for step in (AFRT - 28)..=(AFRT + 28) {
                let a = step_angle_rad(step);
                match Reading::from_raw(out[(step - AMIN) as usize]).range_m() {
                    Some(r) => {
                        let e = (r - 3.0 / a.cos()) / NoiseModel::DATASHEET.sigma_m(3.0 / a.cos());
                        s2 += e * e;
                        n += 1;
                    }
                    None => drops += 1,
                }
            }
        }
        let z = (s2 / n as f64).sqrt();
        assert!((0.9..1.1).contains(&z), "normalised RMS {z}");
        let rate = drops as f64 / (drops + n) as f64;
        assert!((0.03..0.07).contains(&rate), "dropout rate {rate}");
    }
}
