//! Tracking the landmark across scans: a gate around the position predicted from the previous
//! detection and the commanded motion, so that the right cylinder is kept in clutter and a loss is
//! reported in the scan where it happens.
//!
//! # Policy
//! - **Prediction**: between scans the robot is assumed to follow the commanded `(v, ω)` for `dt`
//!   (an exact arc, [`crate::geometry::integrate`]); the landmark moves rigidly in the robot
//!   frame: `p' = world_to_reduced(integrate(q0, v, ω, dt), p)` with the previous robot frame as
//!   the world (at `q0 = Pose::START` the reduced space *is* the world frame).
//! - **Motion skew**: a sweep takes 100 ms, and the landmark's beams are measured
//!   [`Candidate::time_offset_s`] after the scan's stamp (4–71 ms on a URG-04LX, SCIP2 §6), while
//!   the robot turns at up to 2.8 rad/s: seen then, the centre is off by `ω·δ·ρ` (up to ~25 cm
//!   at 1.8 m). With [`TrackerConfig::deskew`] (default) every candidate is brought back to the
//!   stamp with the same commanded motion, held over the sweep (the command in force while it
//!   was measured): `c(stamp) = propagate(c, v, ω, −δ)`. Tracks, gates and the reported centre
//!   are then all at the scan's stamp, the time the rest of the pipeline gives the reading.
//! - **Gate**: a disc around the prediction of radius
//!   `gate_m + gate_per_m·|v·dt| + gate_per_rad·|ω·dt|·ρ + gate_growth_m·lost_scans`, capped at
//!   `gate_max_m`. The nearest candidate inside is the detection.
//! - **Loss** (reported at once, with the prediction): `OutOfRange` if the predicted cylinder is
//!   outside the sensors' range, else `Occluded` if a quarter or more of the beams towards it
//!   end in front of it,
//!   else `NothingInGate` (candidates elsewhere) or `NoCandidate`.
//! - **Re-acquisition**: while lost the track coasts on the commanded motion and the gate grows;
//!   a candidate inside it re-acquires. After `max_coast` lost scans the track is dropped and the
//!   best candidate anywhere is acquired (as at start). Start with [`Tracker::set_prior`] (e.g.
//!   the planned landmark position) to gate the very first detection too.

use super::{Candidate, Detector, DetectorConfig, DetectorError, LossReason, Observation};
use crate::geometry::{Pose, Reduced, World, integrate, world_to_reduced};
use crate::laser::Scan;

/// Settings of the tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerConfig {
    /// Gate radius with no motion, metres.
    pub gate_m: f64,
    /// Gate growth per metre of commanded travel between scans.
    pub gate_per_m: f64,
    /// Gate growth per radian of commanded turn, times the landmark's range.
    pub gate_per_rad: f64,
    /// Gate growth per lost scan, metres.
    pub gate_growth_m: f64,
    /// Largest gate, metres.
    pub gate_max_m: f64,
    /// Lost scans after which the track is dropped.
    pub max_coast: usize,
    /// Bring every candidate from its measurement time to the scan's stamp with the commanded
    /// motion (see "Motion skew" in the module docs; default true).
    pub deskew: bool,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            gate_m: 0.15,
            gate_per_m: 0.3,
            gate_per_rad: 0.3,
            gate_growth_m: 0.03,
            gate_max_m: 0.5,
            max_coast: 50,
            deskew: true,
        }
    }
}

/// The landmark tracker: a [`Detector`] plus a gated track.
#[derive(Debug, Clone)]
pub struct Tracker {
    det: Detector,
    cfg: TrackerConfig,
    track: Option<Reduced>,
    lost_scans: usize,
}

/// The landmark's position after the robot moved with `(v, ω)` for `dt` (exact rigid motion).
pub fn propagate(p: Reduced, v_m_s: f64, omega_rad_s: f64, dt_s: f64) -> Reduced {
    let q = integrate(&Pose::START, v_m_s, omega_rad_s, dt_s);
    world_to_reduced(&q, World::new(p.x_m, p.y_m))
}

impl Tracker {
    /// A tracker for the landmark of `det` with `cfg`.
    pub fn new(det: DetectorConfig, cfg: TrackerConfig) -> Result<Self, DetectorError> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(ok(cfg.gate_m)
            && cfg.gate_m > 0.0
            && ok(cfg.gate_per_m)
            && ok(cfg.gate_per_rad)
            && ok(cfg.gate_growth_m)
            && ok(cfg.gate_max_m)
            && cfg.gate_max_m >= cfg.gate_m)
        {
            return Err(DetectorError::BadSetting("tracker gate"));
        }
        Ok(Self {
            det: Detector::new(det)?,
            cfg,
            track: None,
            lost_scans: 0,
        })
    }

    /// The detector (its candidates from the last update).
    pub fn detector(&self) -> &Detector {
        &self.det
    }

    /// The current track (last detection, or its coasted prediction while lost).
    pub fn track(&self) -> Option<Reduced> {
        self.track
    }

    /// Scans lost in a row.
    pub fn lost_scans(&self) -> usize {
        self.lost_scans
    }

    /// Starts from a known landmark position (reduced space), gating the first detection.
    pub fn set_prior(&mut self, p: Reduced) {
        self.track = Some(p);
        self.lost_scans = 0;
    }

    /// Forgets the track.
    pub fn reset(&mut self) {
        self.track = None;
        self.lost_scans = 0;
    }

    /// Processes one scan taken after the robot moved with the commanded `(v, ω)` for `dt`
    /// since the previous one (and still moves so during the sweep). The observation's centre is
    /// at the scan's stamp (see "Motion skew" in the module docs).
    pub fn update(&mut self, scan: &Scan, v_m_s: f64, omega_rad_s: f64, dt_s: f64) -> Observation {
        let predicted = self.track.map(|p| propagate(p, v_m_s, omega_rad_s, dt_s));
        let rr = 0.5 * self.det.config().landmark_diameter_m;
        let deskew = self.cfg.deskew;
        let at_stamp = |c: &Candidate| -> Candidate {
            let d = c.time_offset_s;
            if !deskew || d == 0.0 || !d.is_finite() {
                return *c;
            }
            Candidate {
                centre: propagate(c.centre, v_m_s, omega_rad_s, -d),
                naive: propagate(c.naive, v_m_s, omega_rad_s, -d),
                ..*c
            }
        };
        let cands: &[Candidate] = match self.det.find_candidates(scan) {
            Ok(c) => c,
            Err(reason) => return self.lose(reason, predicted),
        };
        let Some(p) = predicted else {
            // Acquisition: the best candidate anywhere.
            return match cands.first().map(at_stamp) {
                Some(c) => {
                    self.track = Some(c.centre);
                    self.lost_scans = 0;
                    Observation {
                        lost: None,
                        candidate: c,
                        predicted: None,
                    }
                }
                None => Observation::lost(LossReason::NoCandidate, None),
            };
        };
        let rho = p.x_m.hypot(p.y_m);
        let gate = (self.cfg.gate_m
            + self.cfg.gate_per_m * (v_m_s * dt_s).abs()
            + self.cfg.gate_per_rad * (omega_rad_s * dt_s).abs() * rho
            + self.cfg.gate_growth_m * self.lost_scans as f64)
            .min(self.cfg.gate_max_m);
        let nearest = cands
            .iter()
            .map(at_stamp)
            .map(|c| ((c.centre.x_m - p.x_m).hypot(c.centre.y_m - p.y_m), c))
            .filter(|(d, _)| *d <= gate)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, c)) = nearest {
            self.track = Some(c.centre);
            self.lost_scans = 0;
            return Observation {
                lost: None,
                candidate: c,
                predicted: Some(p),
            };
        }
        let any = !cands.is_empty();
        let reason = self.why_not_seen(scan, p, rr, any);
        self.lose(reason, Some(p))
    }

    fn lose(&mut self, reason: LossReason, predicted: Option<Reduced>) -> Observation {
        self.lost_scans += 1;
        self.track = predicted;
        if self.lost_scans > self.cfg.max_coast {
            self.track = None;
            self.lost_scans = 0;
        }
        Observation::lost(reason, predicted)
    }

    /// Out of range, occluded, or simply not there.
    // `!(|d| > half)`: a NaN bearing counts (as the `continue` it replaced did).
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    fn why_not_seen(&self, scan: &Scan, p: Reduced, rr: f64, any: bool) -> LossReason {
        let rho = p.x_m.hypot(p.y_m);
        let sensors = scan.sensors();
        let rmax = sensors
            .iter()
            .map(|s| s.range_max_m)
            .fold(f64::NEG_INFINITY, f64::max);
        let rmin = sensors
            .iter()
            .map(|s| s.range_min_m)
            .fold(f64::INFINITY, f64::min);
        if rho - rr > rmax || rho + rr < rmin {
            return LossReason::OutOfRange;
        }
        let b = p.to_rep103();
        let bearing = b.y_m.atan2(b.x_m);
        let half = if rho > rr {
            (rr / rho).asin()
        } else {
            std::f64::consts::PI
        };
        let jump = self.det.config().jump_m;
        let (mut total, mut front) = (0usize, 0usize);
        let n = scan.beam_count.min(crate::laser::SCAN_CAPACITY);
        let limit = rho - rr - jump;
        // Branch-free over the beams (no per-beam decision to mispredict): a beam counts when
        // its bearing is within `half` of the landmark's (a NaN bearing counts, as it is not
        // farther), and is in front when also valid and nearer than `limit`.
        let beams = || {
            scan.bearing_rad[..n]
                .iter()
                .zip(&scan.range_m[..n])
                .zip(&scan.valid[..n])
        };
        let near = |b: f32| (f64::from(b) - bearing).abs() < 2.0 * std::f64::consts::PI;
        if scan.bearing_rad[..n].iter().all(|&b| near(b)) {
            // Every difference within ±2π (bearings in (−π, π]): the wrap without its branch.
            for ((&b, &r), &v) in beams() {
                let d = wrap_within_2pi(f64::from(b) - bearing);
                let towards = !(d.abs() > half);
                total += usize::from(towards);
                front += usize::from(towards & v & (f64::from(r) < limit));
            }
        } else {
            for ((&b, &r), &v) in beams() {
                let d = crate::geometry::wrap_angle(f64::from(b) - bearing);
                let towards = !(d.abs() > half);
                total += usize::from(towards);
                front += usize::from(towards & v & (f64::from(r) < limit));
            }
        }
        if total > 0 && 4 * front >= total {
            LossReason::Occluded
        } else if any {
            LossReason::NothingInGate
        } else {
            LossReason::NoCandidate
        }
    }
}

/// [`crate::geometry::wrap_angle`] of `a` with `|a| < 2π`, where `a % 2π = a` exactly, so that
/// its `rem_euclid` (a library call) is `a` or `a + 2π`: the same result, without a call.
#[inline]
fn wrap_within_2pi(a: f64) -> f64 {
    use std::f64::consts::PI;
    let r = if a < 0.0 { a + 2.0 * PI } else { a };
    if r > PI { r - 2.0 * PI } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_near_wrap_is_wrap_angle() {
        use crate::geometry::wrap_angle;
        use std::f64::consts::PI;
        let mut a = -6.2;
        while a < 6.2 {
            assert_eq!(wrap_within_2pi(a).to_bits(), wrap_angle(a).to_bits(), "{a}");
            a += 0.001;
        }
        let below_2pi = f64::from_bits((2.0 * PI).to_bits() - 1);
        for a in [
            0.0,
            -0.0,
            PI,
            -PI,
            below_2pi,
            -below_2pi,
            f64::from_bits(PI.to_bits() + 1),
            -f64::from_bits(PI.to_bits() + 1),
            f64::from_bits(PI.to_bits() - 1),
            -f64::from_bits(PI.to_bits() - 1),
        ] {
            assert_eq!(wrap_within_2pi(a).to_bits(), wrap_angle(a).to_bits(), "{a}");
        }
    }

    #[test]
    fn propagation_is_exact_rigid_motion() {
        // Driving 1 m forward: a landmark 2 m ahead is 1 m ahead.
        let p = propagate(Reduced::new(0.0, 2.0), 1.0, 0.0, 1.0);
        assert!((p.x_m).abs() < 1e-12 && (p.y_m - 1.0).abs() < 1e-12);
        // Turning 90° counter-clockwise in place: a landmark ahead is now to the right (+x).
        let p = propagate(
            Reduced::new(0.0, 2.0),
            0.0,
            1.0,
            std::f64::consts::FRAC_PI_2,
        );
        assert!((p.x_m - 2.0).abs() < 1e-12 && p.y_m.abs() < 1e-12);
        // Agrees with Eq. 5 for a small step.
        let l = Reduced::new(0.7, 1.3);
        let (v, w, h) = (0.4, -0.8, 1e-6);
        let q = propagate(l, v, w, h);
        let (xd, yd) = l.rates(v, w);
        assert!(((q.x_m - l.x_m) / h - xd).abs() < 1e-5);
        assert!(((q.y_m - l.y_m) / h - yd).abs() < 1e-5);
    }
}
