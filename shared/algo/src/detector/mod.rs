//! The cylinder landmark detector and tracker (paper Section 9; issue 4 §2).
//!
//! # Method
//! The paper's detector finds two range **gaps** (jumps between consecutive beams above a
//! threshold) whose points span about one landmark diameter ([`baseline::GapBaseline`] keeps it
//! as the baseline). lodestar keeps that test and adds a known-diameter circle fit for the
//! **centre**, with tests that reject what the gap test alone accepts:
//!
//! 1. **Seeds** (range only, cheap): in each sensor's block (consecutive beams, wrapping around
//!    when the block covers the full circle), a valid beam whose range is the smallest within half
//!    the landmark's angular half-width on both sides (a convex object always has one), and with
//!    a gap or a run of no returns within 1.5 half-widths on at least one side.
//! 2. **Silhouette walk**: from the seed, the consecutive beams whose rays (from the sensor's
//!    mount) pass inside the circle of the current centre estimate are the arc — selected by
//!    geometry, not by residual, so that the tests below are unbiased. Up to `max_missing`
//!    invalid beams are bridged; more end the arc with [`Edge::NoReturn`]. A range jump ends it
//!    with a [`Edge::Gap`] (farther: the paper's test) or [`Edge::Occluded`] (nearer); leaving
//!    the silhouette at about the same range is [`Edge::Continuous`] (a wall behind, a larger
//!    object); a block end is [`Edge::Open`] (a sensor's field-of-view edge).
//! 3. **Fit**: Levenberg–Marquardt on the centre with the radius fixed, from the seed pushed back
//!    by R (the first walk takes a wider silhouette), then `fit_rounds − 1` more rounds and a
//!    last fit on the final silhouette with each point weighted by its noise: range noise along
//!    the beam (datasheet σ), a small term across it. Within the silhouette a range jump only ends
//!    the arc if the beam is also off the circle (steep stretches near the edges stay in). The
//!    naive estimate (nearest fitted point pushed back by R) is kept for comparison.
//! 4. **Accept** ([`Rejection`] says why not): at least one edge is a gap or no return; the
//!    normalised residual RMS and χ² are within bounds; the landmark is expected to cover at
//!    least `min_expected_beams` beams at that range and at least ¾ of them are there; the chord
//!    span is about the visible chord `2R√(1 − R²/ρ²)` (minus the sampling loss at the edges);
//!    not straight (walls, box faces) and not a corner (two lines), tested only when the arc's
//!    own curvature is measurable in the noise ([`Candidate::curvature_snr`]). With a gap on one
//!    side only (against a wall, at the seam, partly occluded) the curvature must be measurable,
//!    the free-radius (Kåsa) fit within `radius_tolerance` and the residual tighter.
//! 5. Candidates of the two sensors that are the same cylinder (centres closer than R) are merged
//!    (the view with gaps on both sides, then more beams, kept); the best remaining candidate
//!    (lowest normalised residual) is the detection.
//!
//! The detector allocates its buffers once ([`Detector::new`]); [`Detector::detect`] does not
//! allocate. Measured figures: `tests/detector_scenes.rs` (README table) and
//! `benches/detector.rs`.
//!
//! # Cost
//! Per scan: one branch-free pass over the beams for the seed pre-test (step 1's nearest-of-±2,
//! vectorised), the seed and gap tests for the few beams that pass it, then the walks and fits of
//! the few seeds left (in a 1024-beam room scan about 7 seeds, 18 walks, 15 fits of ~70
//! Levenberg–Marquardt passes in all: most of the time). Each seed's beams are converted to its
//! frame once and shared by its walks; a seed is dropped as soon as a rejection is certain
//! (beyond the range, or decided by its final members before the last fit; not in diagnostic
//! mode, which records every rejection). These savings were checked against the computation
//! they replaced on 4,000 random rooms (identical candidates, lengths within 1e-13 m).
//!
//! # Frames
//! Scans are REP-103 (polar about the robot's centre); the work is done there and the results are
//! converted once per candidate with [`Reduced::from_rep103`] into the paper's reduced space.

pub mod baseline;
pub mod fit;
pub mod tracker;

pub use baseline::GapBaseline;
pub use tracker::{Tracker, TrackerConfig};

use crate::geometry::Reduced;
use crate::geometry::frames::Rep103Point;
use crate::laser::{NoiseModel, SCAN_CAPACITY, Scan};
use fit::{fit_centre, fit_free_radius};
use std::f64::consts::PI;

/// Most candidates kept per scan.
pub const MAX_CANDIDATES: usize = 32;

/// Settings of the detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// The landmark's diameter, metres.
    pub landmark_diameter_m: f64,
    /// Range noise assumed for the thresholds.
    pub noise: NoiseModel,
    /// The paper's gap threshold: the smallest range jump that is a gap, metres (raised to
    /// `4σ(r)` when the noise is larger).
    pub jump_m: f64,
    /// Invalid beams bridged inside an arc (dropouts).
    pub max_missing: usize,
    /// Walk-and-fit rounds (the first unweighted, the others weighted), at least 1.
    pub fit_rounds: usize,
    /// Fewest beams on an accepted landmark.
    pub min_beams: usize,
    /// Fewest beams the landmark must be *expected* to cover at the candidate's range (its angular
    /// width over the increment): sets the detector's maximum range (7 beams: 4.65 m for a 0.2 m
    /// landmark on a URG-04LX). Farther, a cylinder cannot be told from clutter in this noise.
    pub min_expected_beams: f64,
    /// Accepted RMS of the normalised residuals (each point's radial residual over its standard
    /// deviation: range noise along the beam, a small term across it).
    pub rms_sigmas: f64,
    /// [`DetectorConfig::rms_sigmas`] for an arc with a gap on one side only (stricter: box
    /// corners and larger cylinders seen against their own continuation fit within about 1.2).
    pub rms_sigmas_one_sided: f64,
    /// Added to the range σ (millimetre quantisation, model error), metres.
    pub rms_floor_m: f64,
    /// Accepted relative error of the free-radius fit when an edge is not a gap.
    pub radius_tolerance: f64,
    /// Fewest beams for the free-radius test (fewer and no gap on both sides → rejected).
    pub min_beams_free_fit: usize,
    /// Curvature signal (see [`Candidate::curvature_snr`]) from which the straight-line test
    /// is applied (below it, an arc with gaps on both sides is accepted on the paper's test).
    pub min_curvature_snr: f64,
    /// Curvature signal needed to accept an arc that has a gap on one side only.
    pub min_curvature_snr_one_sided: f64,
    /// Diagnostics (tests, tuning): also keep rejected seeds, with their [`Rejection`], in
    /// [`Detector::candidates`]. Off in production.
    pub diagnostic: bool,
}

impl DetectorConfig {
    /// Defaults for a landmark of `diameter_m` seen by URG-04LX-class sensors.
    pub fn new(diameter_m: f64) -> Self {
        Self {
            landmark_diameter_m: diameter_m,
            noise: NoiseModel::DATASHEET,
            jump_m: 0.05,
            max_missing: 2,
            fit_rounds: 2,
            min_beams: 3,
            min_expected_beams: 7.0,
            rms_sigmas: 1.8,
            rms_sigmas_one_sided: 1.05,
            rms_floor_m: 0.001,
            radius_tolerance: 0.3,
            min_beams_free_fit: 6,
            min_curvature_snr: 4.0,
            min_curvature_snr_one_sided: 7.0,
            diagnostic: false,
        }
    }
}

/// Why a [`Detector`] cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DetectorError {
    /// The landmark diameter is not a finite number > 0.
    #[error("landmark diameter must be a finite number > 0, got {0}")]
    BadDiameter(f64),
    /// Another setting is out of range.
    #[error("invalid detector setting {0}")]
    BadSetting(&'static str),
}

/// How one end of a candidate arc ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Edge {
    /// The next beam is farther by more than the jump threshold (the paper's gap).
    Gap,
    /// More than `max_missing` invalid beams follow (nothing behind within range).
    NoReturn,
    /// The next beam is nearer by more than the jump threshold (something in front).
    Occluded,
    /// The next beam is at about the same range but off the circle (a wall behind, a larger
    /// object).
    #[default]
    Continuous,
    /// The sensor's block ends (its field-of-view edge).
    Open,
}

impl Edge {
    /// Gap or no return: the arc is cut off from the background (the paper's condition).
    pub fn is_confirmed(self) -> bool {
        matches!(self, Edge::Gap | Edge::NoReturn)
    }
}

/// A cylinder of the landmark's diameter found in one scan.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Candidate {
    /// Fitted centre, reduced space.
    pub centre: Reduced,
    /// The naive estimate: the nearest of the fitted points pushed back by the radius along its
    /// bearing, reduced space.
    pub naive: Reduced,
    /// RMS distance of the fitted points from the circle, metres.
    pub residual_rms_m: f64,
    /// Beams used by the fit.
    pub beams: usize,
    /// Distance between the first and last fitted points, metres.
    pub span_m: f64,
    /// The free-radius fit, metres, when computed.
    pub free_radius_m: Option<f64>,
    /// Edge on the lower-bearing side (clockwise / right).
    pub edge_low: Edge,
    /// Edge on the higher-bearing side (counter-clockwise / left).
    pub edge_high: Edge,
    /// Sensor block it was found in.
    pub sensor: usize,
    /// RMS distance of the fitted points from their best straight line, metres (walls: about
    /// the noise; the landmark: its curvature).
    pub line_rms_m: f64,
    /// Curvature signal of the arc: `√n ·` (straight-line RMS of the fitted arc) / σ. Below about
    /// 4 an arc cannot be told from a straight segment in this noise.
    pub curvature_snr: f64,
    /// Quality score (lower is better): normalised residual, +1 unless both edges are gaps.
    pub score: f64,
    /// Diagnostics only: why this seed was rejected (`None` for a detection).
    pub rejected: Option<Rejection>,
    /// When the fitted arc was measured, seconds after the scan's stamp: the mean of its first
    /// and last beams' times ([`crate::laser::SensorMeta::beam_time_s`]; 0 without beam
    /// timing). The detector reports `centre` as seen then; the [`Tracker`] brings it to the
    /// stamp with the commanded motion (the scan's motion skew).
    pub time_offset_s: f64,
}

/// Why a seed was not accepted (see [`DetectorConfig::diagnostic`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// Fewer points on the circle than `min_beams`.
    TooFewBeams,
    /// Neither end of the arc is a gap or a run of no returns.
    NoGap,
    /// The circle fit's RMS is too large.
    PoorFit,
    /// The points are about as straight as they are round (a wall, a box face).
    Straight,
    /// The chord span is too short or too long for the landmark's diameter.
    Span,
    /// Free-radius fit far from the landmark's radius (another cylinder, a corner).
    Radius,
    /// One edge is not a gap and the arc is too short or too noisy to show its curvature.
    Ambiguous,
    /// Two straight lines meeting at an apex fit at least as well (a box corner).
    Corner,
    /// The fitted centre is not behind the surface.
    Geometry,
}

/// Why the landmark is not in an [`Observation`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LossReason {
    /// No cylinder of the landmark's diameter in the scan.
    NoCandidate,
    /// Tracking: the predicted position is hidden behind something nearer.
    Occluded,
    /// Tracking: the predicted position is outside the sensors' range.
    OutOfRange,
    /// Tracking: candidates exist, but none within the gate around the prediction.
    NothingInGate,
    /// The scan holds no usable beam.
    BadScan,
}

impl std::fmt::Display for LossReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LossReason::NoCandidate => "no_candidate",
            LossReason::Occluded => "occluded",
            LossReason::OutOfRange => "out_of_range",
            LossReason::NothingInGate => "nothing_in_gate",
            LossReason::BadScan => "bad_scan",
        })
    }
}

/// The landmark as seen in one scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// `None` when detected, else why not.
    pub lost: Option<LossReason>,
    /// The detection (valid when `lost` is `None`).
    pub candidate: Candidate,
    /// Tracking only: the predicted centre this scan was gated against.
    pub predicted: Option<Reduced>,
}

impl Observation {
    /// A loss.
    pub fn lost(reason: LossReason, predicted: Option<Reduced>) -> Self {
        Self {
            lost: Some(reason),
            candidate: Candidate::default(),
            predicted,
        }
    }

    /// Whether the landmark was detected.
    pub fn is_detected(&self) -> bool {
        self.lost.is_none()
    }

    /// The fitted centre (reduced space), if detected.
    pub fn centre(&self) -> Option<Reduced> {
        self.is_detected().then_some(self.candidate.centre)
    }
}

/// `(sin x, cos x)` by Taylor polynomials, accurate to ~1e-11 for |x| ≤ 0.8 (cheaper than libm
/// in the walk; the coefficients are multiplications, which pipeline, not divisions).
#[inline]
fn sin_cos_small(x: f64) -> (f64, f64) {
    const S: [f64; 5] = [1.0 / 6.0, 1.0 / 20.0, 1.0 / 42.0, 1.0 / 72.0, 1.0 / 110.0];
    const C: [f64; 6] = [
        1.0 / 2.0,
        1.0 / 12.0,
        1.0 / 30.0,
        1.0 / 56.0,
        1.0 / 90.0,
        1.0 / 132.0,
    ];
    let x2 = x * x;
    let s = x
        * (1.0
            - x2 * S[0]
                * (1.0 - x2 * S[1] * (1.0 - x2 * S[2] * (1.0 - x2 * S[3] * (1.0 - x2 * S[4])))));
    let c = 1.0
        - x2 * C[0]
            * (1.0
                - x2 * C[1]
                    * (1.0
                        - x2 * C[2] * (1.0 - x2 * C[3] * (1.0 - x2 * C[4] * (1.0 - x2 * C[5])))));
    (s, c)
}

/// `√(x² + y²)` (no overflow care needed at scan scales; cheaper than `hypot`).
#[inline]
fn norm(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// `asin(x)` for `0 ≤ x ≤ 1/2` to ~4e-4 rad (window sizes only), exact-enough and cheap.
#[inline]
fn asin_small(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    if x > 0.5 {
        return x.asin();
    }
    let x2 = x * x;
    x * (1.0 + x2 * (1.0 / 6.0 + x2 * 3.0 / 40.0))
}

/// Largest bearing offset from the seed handled by the walk (the polynomial's domain).
const MAX_OFFSET_RAD: f64 = 0.8;

/// One side of the paper's gap test, over the beams walked away from a seed at range `r`
/// (validity, range): `true` on a jump farther than `jump` or more than `max_missing` beams
/// without a return in a row; the walk ends on a jump nearer (something in front).
fn gap_side<'a>(
    beams: impl Iterator<Item = (&'a bool, &'a f32)>,
    r: f64,
    jump: f64,
    max_missing: usize,
) -> bool {
    let (mut last, mut missing) = (r, 0usize);
    for (&v, &rj) in beams {
        if !v {
            missing += 1;
            if missing > max_missing {
                return true;
            }
            continue;
        }
        missing = 0;
        let rj = f64::from(rj);
        if rj > last + jump {
            return true;
        }
        if rj < last - jump {
            break;
        }
        last = rj;
    }
    false
}

/// A view of one sensor's block.
#[derive(Debug, Clone, Copy)]
struct Block {
    first: usize,
    len: usize,
    wrap: bool,
    inc: f64,
    rmin: f64,
    rmax: f64,
    sensor: usize,
    mount_x: f64,
    mount_y: f64,
    /// Ranges below which the seed window exceeds ±2 beams.
    r_wide: f64,
    /// `1/inc`.
    inv_inc: f64,
}

impl Block {
    /// The beam `k` steps from `j` (k = ±1), if in the block.
    #[inline]
    fn step(&self, j: usize, forward: bool) -> Option<usize> {
        let local = j - self.first;
        if forward {
            if local + 1 < self.len {
                Some(j + 1)
            } else if self.wrap {
                Some(self.first)
            } else {
                None
            }
        } else if local > 0 {
            Some(j - 1)
        } else if self.wrap {
            Some(self.first + self.len - 1)
        } else {
            None
        }
    }

    /// The beams visited walking from `i` at most `n` steps in one direction: it stops at the
    /// block's end, or on coming back to `i` (a wrapping block).
    #[inline]
    fn walk(&self, i: usize, forward: bool, n: usize) -> impl Iterator<Item = usize> + '_ {
        let mut j = i;
        (0..n).map_while(move |_| match self.step(j, forward) {
            Some(k) if k != i => {
                j = k;
                Some(k)
            }
            _ => None,
        })
    }
}

/// The noise of one scan point, for the radial residual `‖p − c‖ − R`: range noise along the
/// beam (`along2`, m²) and a small across-beam term (`across2`: beam footprint, centre error).
#[derive(Debug, Clone, Copy)]
struct Noise {
    /// The sensor's position (rays start there), local frame.
    origin: (f64, f64),
    along2: f64,
    across2: f64,
}

impl Noise {
    /// Variance of the radial residual of `p` for the circle centred at `c`: the beam direction
    /// `u` projected on the circle's normal `n`: `σ_r²(n·u)² + σ_t²(1 − (n·u)²)`.
    #[inline]
    fn var(&self, p: (f64, f64), c: (f64, f64)) -> f64 {
        let (ux, uy) = (p.0 - self.origin.0, p.1 - self.origin.1);
        let (nx, ny) = (p.0 - c.0, p.1 - c.1);
        let nn = (ux * ux + uy * uy) * (nx * nx + ny * ny);
        let cos2 = if nn > 0.0 {
            let dot = ux * nx + uy * ny;
            dot * dot / nn
        } else {
            1.0
        };
        self.along2 * cos2 + self.across2 * (1.0 - cos2) + 1e-12
    }
}

/// A seed and the constants of its walks.
#[derive(Debug, Clone, Copy)]
struct Seed {
    /// Beam index.
    index: usize,
    /// Its bearing (the local frame's x axis), radians.
    bearing: f64,
    /// The sensor's position in the local frame.
    origin: (f64, f64),
    /// Range jump that ends an arc, metres.
    jump: f64,
    /// Tolerance of the silhouette test, metres.
    slack: f64,
    /// The seed's point (seed frame) and its distance from the robot's centre.
    p0: (f64, f64),
    r0: f64,
}

/// Outcome of one side of a walk.
#[derive(Debug, Clone, Copy)]
struct Side {
    edge: Edge,
    /// Extreme member point (local frame).
    end: (f64, f64),
    /// Its beam index.
    end_index: usize,
}

/// The cylinder landmark detector (no tracking: every scan on its own).
#[derive(Debug, Clone)]
pub struct Detector {
    cfg: DetectorConfig,
    radius: f64,
    points: Vec<(f64, f64)>,
    weights: Vec<f64>,
    /// Points of the last walk in bearing order (for the corner test).
    ordered: Vec<(f64, f64)>,
    /// Members of the last walk on the low-bearing side (`points[1..=n_low]`, outwards).
    n_low: usize,
    /// Candidate buffer (capacity fixed at construction: never grows in `detect`).
    candidates: Vec<Candidate>,
    cap: usize,
    /// The current seed's beams, walking outwards on the low (`[0]`) and high (`[1]`) bearing
    /// side, converted to the seed's frame once and reused by all the seed's walks.
    steps: [Vec<Step>; 2],
    /// The valid beams among `steps`, per side: their points (seed frame) and indices.
    side_points: [Vec<(f64, f64)>; 2],
    side_index: [Vec<usize>; 2],
    /// Range of the last valid beam cached on each side (the seed's before the first).
    side_last_r: [f64; 2],
    /// Each beam's range, NaN if invalid (this scan).
    keyed: Vec<f32>,
    /// Seed pre-test results of one block's interior beams.
    flags: Vec<bool>,
    /// The block beams that passed the pre-test, in order.
    passed: Vec<u32>,
    /// Per point of the last walk: distance from the final centre.
    dists: Vec<f64>,
    /// Per point of the last walk: projected on the final circle.
    proj: Vec<(f64, f64)>,
    /// The beam index of the last cached step of each side.
    last_index: [usize; 2],
}

/// The `t`-th beam from the seed on one side of a walk, as the walks need it (cached in
/// [`Detector`] for the seed's walks: everything that does not depend on the centre).
#[derive(Debug, Clone, Copy)]
enum Step {
    /// The block ends (a field-of-view edge).
    End,
    /// Back at the seed (a full-circle block walked all around).
    Seed,
    /// An invalid beam (no range, or a range or bearing that is not finite).
    Missing,
    /// Too far from the seed's bearing for the small-angle polynomial.
    Far,
    /// A valid beam.
    Beam {
        /// Its place among the side's valid beams (`Detector::side_points`, `side_index`).
        m: u32,
        /// Its ray from the sensor (`p − origin`, seed frame) and its squared length.
        ux: f64,
        uy: f64,
        ul2: f64,
        /// Its range differs from the previous valid beam's (or the seed's) by more than the
        /// seed's jump threshold, and is the larger.
        jump: bool,
        farther: bool,
    },
}

impl Detector {
    /// A detector with `cfg`; allocates its buffers.
    pub fn new(cfg: DetectorConfig) -> Result<Self, DetectorError> {
        let d = cfg.landmark_diameter_m;
        if !(d.is_finite() && d > 0.0) {
            return Err(DetectorError::BadDiameter(d));
        }
        if !(cfg.jump_m.is_finite() && cfg.jump_m > 0.0) {
            return Err(DetectorError::BadSetting("jump_m"));
        }
        if !(cfg.rms_sigmas.is_finite() && cfg.rms_sigmas > 0.0 && cfg.rms_floor_m >= 0.0) {
            return Err(DetectorError::BadSetting("rms_sigmas/rms_floor_m"));
        }
        if !(cfg.radius_tolerance.is_finite() && cfg.radius_tolerance > 0.0) {
            return Err(DetectorError::BadSetting("radius_tolerance"));
        }
        if cfg.min_beams < 2 {
            return Err(DetectorError::BadSetting("min_beams"));
        }
        if cfg.fit_rounds == 0 {
            return Err(DetectorError::BadSetting("fit_rounds"));
        }
        Ok(Self {
            cfg,
            radius: 0.5 * d,
            points: Vec::with_capacity(SCAN_CAPACITY),
            weights: Vec::with_capacity(SCAN_CAPACITY),
            ordered: Vec::with_capacity(SCAN_CAPACITY),
            n_low: 0,
            candidates: Vec::with_capacity(if cfg.diagnostic { 4096 } else { MAX_CANDIDATES }),
            cap: if cfg.diagnostic { 4096 } else { MAX_CANDIDATES },
            steps: [
                Vec::with_capacity(SCAN_CAPACITY + 1),
                Vec::with_capacity(SCAN_CAPACITY + 1),
            ],
            side_points: [
                Vec::with_capacity(SCAN_CAPACITY),
                Vec::with_capacity(SCAN_CAPACITY),
            ],
            side_index: [
                Vec::with_capacity(SCAN_CAPACITY),
                Vec::with_capacity(SCAN_CAPACITY),
            ],
            side_last_r: [0.0; 2],
            keyed: Vec::with_capacity(SCAN_CAPACITY),
            flags: Vec::with_capacity(SCAN_CAPACITY),
            passed: Vec::with_capacity(SCAN_CAPACITY),
            dists: Vec::with_capacity(SCAN_CAPACITY),
            proj: Vec::with_capacity(SCAN_CAPACITY),
            last_index: [0; 2],
        })
    }

    /// The settings.
    pub fn config(&self) -> &DetectorConfig {
        &self.cfg
    }

    /// The candidates found by the last [`Detector::detect`] / [`Detector::find_candidates`],
    /// best first (in diagnostic mode followed by the rejected seeds).
    pub fn candidates(&self) -> &[Candidate] {
        &self.candidates[..]
    }

    /// Detects the landmark in `scan`: the best candidate, or the reason there is none.
    pub fn detect(&mut self, scan: &Scan) -> Observation {
        match self.find_candidates(scan) {
            Err(reason) => Observation::lost(reason, None),
            Ok([]) => Observation::lost(LossReason::NoCandidate, None),
            Ok([best, ..]) => Observation {
                lost: None,
                candidate: *best,
                predicted: None,
            },
        }
    }

    /// Finds every cylinder of the landmark's diameter in `scan`, best (lowest score) first
    /// (accepted ones only). `Err(BadScan)` when the scan has no valid beam.
    pub fn find_candidates(&mut self, scan: &Scan) -> Result<&[Candidate], LossReason> {
        self.candidates.clear();
        let n = scan.beam_count.min(SCAN_CAPACITY);
        if n == 0 || !scan.valid[..n].iter().any(|v| *v) {
            return Err(LossReason::BadScan);
        }
        // Each beam's range, NaN when invalid: one comparison then tests "valid and nearer".
        self.keyed.clear();
        self.keyed.extend(
            scan.range_m[..n]
                .iter()
                .zip(&scan.valid[..n])
                // Branch-free: an invalid beam's bits or'ed with a quiet NaN's are a NaN.
                .map(|(&r, &v)| f32::from_bits(r.to_bits() | (u32::from(!v) * 0x7fc0_0000))),
        );
        for (k, s) in scan.sensors().iter().enumerate() {
            if !s.ok || s.beam_count == 0 || s.first_beam >= n {
                continue;
            }
            let block = Block {
                first: s.first_beam,
                len: s.beam_count.min(n - s.first_beam),
                wrap: s.full_circle,
                inc: if s.angle_increment_rad > 0.0 {
                    s.angle_increment_rad
                } else {
                    crate::laser::urg::STEP_RAD
                },
                rmin: s.range_min_m,
                rmax: s.range_max_m,
                sensor: k,
                mount_x: s.mount_x_m,
                mount_y: s.mount_y_m,
                r_wide: 0.0,
                inv_inc: 0.0,
            };
            let mut block = block;
            block.inv_inc = 1.0 / block.inc;
            // w ≥ 3 ⇔ asin(R/(r+R)) ≥ 6·inc.
            let a = 6.0 * block.inc;
            block.r_wide = if a < std::f64::consts::FRAC_PI_2 {
                self.radius / a.sin() - self.radius
            } else {
                f64::INFINITY
            };
            self.scan_block(scan, &block);
        }
        let c = &mut self.candidates[..];
        c.sort_unstable_by(|a, b| {
            (a.rejected.is_some(), a.score)
                .partial_cmp(&(b.rejected.is_some(), b.score))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let accepted = c.iter().take_while(|c| c.rejected.is_none()).count();
        Ok(&self.candidates[..accepted])
    }

    /// σ of the range at `r`.
    fn sigma(&self, r: f64) -> f64 {
        self.cfg.noise.sigma_m(r)
    }

    /// Finds the seeds of one block (in beam order) and evaluates them.
    ///
    /// Pre-test (most beams fail it): a valid beam in range, not farther than its first and
    /// second neighbours (ties: the first). The block's interior beams (`2..n − 2`, no wrap) are
    /// tested branch-free in one pass; the four end beams the general way.
    fn scan_block(&mut self, scan: &Scan, b: &Block) {
        let n = b.len;
        // Interior beams: `2..n − 2` (none in a block of fewer than 5 beams).
        let (lo, hi) = if n >= 5 { (2, n - 2) } else { (n, n) };
        for li in 0..lo {
            self.pretest_and_evaluate(scan, b, li);
        }
        if lo < hi {
            let mut flags = std::mem::take(&mut self.flags);
            let mut passed = std::mem::take(&mut self.passed);
            interior_pretest(
                &self.keyed[b.first..b.first + n],
                (b.rmin as f32, b.rmax as f32),
                &mut flags,
            );
            // The passed beams' indices, without a branch per beam.
            passed.clear();
            passed.resize(flags.len() + 1, 0);
            let mut count = 0usize;
            for (k, &f) in flags.iter().enumerate() {
                passed[count] = (lo + k) as u32;
                count += usize::from(f);
            }
            for &li in &passed[..count] {
                self.seed_and_evaluate(scan, b, li as usize);
            }
            self.flags = flags;
            self.passed = passed;
        }
        for li in hi.max(lo)..n {
            self.pretest_and_evaluate(scan, b, li);
        }
    }

    /// The seed pre-test of block beam `li` (any position, wrapping), then
    /// [`Detector::seed_and_evaluate`].
    fn pretest_and_evaluate(&mut self, scan: &Scan, b: &Block, li: usize) {
        let (f, n) = (b.first, b.len);
        let ranges = &scan.range_m[f..f + n];
        let valid = &scan.valid[f..f + n];
        let (rmin, rmax) = (b.rmin as f32, b.rmax as f32);
        if !valid[li] {
            return;
        }
        let r32 = ranges[li];
        if !(r32 >= rmin && r32 <= rmax) {
            return; // also NaN
        }
        // The immediate neighbours.
        let prev = if li > 0 {
            Some(li - 1)
        } else {
            b.wrap.then(|| n - 1)
        };
        let next = if li + 1 < n {
            Some(li + 1)
        } else {
            b.wrap.then_some(0)
        };
        if prev.is_some_and(|k| k != li && valid[k] && ranges[k] <= r32)
            || next.is_some_and(|k| k != li && valid[k] && ranges[k] < r32)
        {
            return;
        }
        // And the second neighbours (the window is at least ±2 beams).
        let prev2 = prev.and_then(|k| {
            if k > 0 {
                Some(k - 1)
            } else {
                b.wrap.then(|| n - 1)
            }
        });
        let next2 = next.and_then(|k| {
            if k + 1 < n {
                Some(k + 1)
            } else {
                b.wrap.then_some(0)
            }
        });
        if prev2.is_some_and(|k| k != li && valid[k] && ranges[k] <= r32)
            || next2.is_some_and(|k| k != li && valid[k] && ranges[k] < r32)
        {
            return;
        }
        self.seed_and_evaluate(scan, b, li);
    }

    /// Block beam `li` passed the pre-test: the seed and gap tests, then the fit.
    fn seed_and_evaluate(&mut self, scan: &Scan, b: &Block, li: usize) {
        let i = b.first + li;
        let r = f64::from(scan.range_m[i]);
        if !scan.bearing_rad[i].is_finite() {
            return;
        }
        // The landmark's angular half-width at this range (`asin_small(R/(r + R))`, with the
        // polynomial's division by 40 as a multiplication: the windows below are computed from it
        // only where that cannot change them).
        let x = (self.radius / (r + self.radius)).clamp(0.0, 1.0);
        let half = if x > 0.5 {
            x.asin()
        } else {
            let x2 = x * x;
            x * (1.0 + x2 * (1.0 / 6.0 + x2 * (3.0 / 40.0)))
        };
        if self.is_seed(scan, b, i, r, half) && self.gap_nearby(scan, b, i, r, half) {
            self.evaluate(scan, b, i, r, self.radius);
        }
    }

    /// Whether beam `i` (range `r`) is the strict minimum (ties: the first) over half the
    /// landmark's angular half-width on both sides (at least ±2 beams: a cylinder's nearest beam
    /// is a minimum over any window within its beams, and its neighbours beyond are farther).
    /// `half`: about `asin_small(R/(r + R))` (see [`beams_within`]).
    fn is_seed(&self, scan: &Scan, b: &Block, i: usize, r: f64, half: f64) -> bool {
        // Half the landmark's angular half-width, at least 2 beams (the caller checked those).
        let w = if r < b.r_wide {
            beams_within(0.5, half, b, || asin_small(self.radius / (r + self.radius))).max(2)
        } else {
            2
        };
        let r = r as f32;
        let li = i - b.first;
        if li >= w && li + w < b.len {
            // Inside the block: no wrap, no end. The first two beams each side passed the
            // pre-test already; invalid beams are NaN in `keyed` (never nearer).
            if w <= 2 {
                return true;
            }
            let k = &self.keyed;
            let nearer_after = k[i + 3..=i + w].iter().fold(false, |a, &rj| a | (rj < r));
            let nearer_before = k[i - w..=i - 3].iter().fold(false, |a, &rj| a | (rj <= r));
            return !(nearer_after | nearer_before);
        }
        for forward in [false, true] {
            for j in b.walk(i, forward, w) {
                if scan.valid[j] {
                    let rj = scan.range_m[j];
                    if (forward && rj < r) || (!forward && rj <= r) {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// The paper's test, range only and cheap: within 1.5 landmark half-widths of the seed, at
    /// least one side ends in a gap (a jump to a farther range) or a run of no returns. Walls and
    /// large objects fail it and are not fitted at all.
    /// `half`: about `asin_small(R/(r + R))` (see [`beams_within`]).
    fn gap_nearby(&self, scan: &Scan, b: &Block, i: usize, r: f64, half: f64) -> bool {
        let rr = self.radius;
        let limit = beams_within(1.5, half, b, || asin_small(rr / (r + rr))).saturating_add(2);
        let jump = self.cfg.jump_m.max(4.0 * self.sigma(r + rr));
        let li = i - b.first;
        let max_missing = self.cfg.max_missing;
        if li >= limit && li + limit < b.len {
            // No wrap, no end within the window: straight over the slices.
            let (v, rg) = (&scan.valid, &scan.range_m);
            let below = v[i - limit..i]
                .iter()
                .rev()
                .zip(rg[i - limit..i].iter().rev());
            let above = v[i + 1..=i + limit].iter().zip(&rg[i + 1..=i + limit]);
            return gap_side(below, r, jump, max_missing) || gap_side(above, r, jump, max_missing);
        }
        [false, true].into_iter().any(|forward| {
            let beams = b
                .walk(i, forward, limit)
                .map(|j| (&scan.valid[j], &scan.range_m[j]));
            gap_side(beams, r, jump, max_missing)
        })
    }

    /// Point of beam `j` in the seed's local frame (x along the seed's bearing `b0`).
    #[inline]
    fn local(scan: &Scan, j: usize, b0: f64) -> Option<(f64, f64)> {
        let mut d = f64::from(scan.bearing_rad[j]) - b0;
        if d > PI {
            d -= 2.0 * PI;
        } else if d < -PI {
            d += 2.0 * PI;
        }
        if d.abs() > MAX_OFFSET_RAD {
            return None;
        }
        let (s, c) = sin_cos_small(d);
        let r = f64::from(scan.range_m[j]);
        Some((r * c, r * s))
    }

    /// The `t`-th beam (`t ≥ 1`) from the seed on side `side` (0: lower bearings), prepared once
    /// per seed ([`Detector::evaluate`] clears the cache) and shared by all its walks (which all
    /// go outwards from the seed one beam at a time, so that `t − 1` beams are cached).
    #[inline]
    fn step_at(&mut self, scan: &Scan, b: &Block, sd: &Seed, side: usize, t: usize) -> Step {
        if let Some(&st) = self.steps[side].get(t - 1) {
            return st;
        }
        debug_assert_eq!(t, self.steps[side].len() + 1);
        // The beam before this one: the seed, or the last cached one (walks stop at an end or
        // back at the seed, so those are never stepped past).
        if let Some(&last @ (Step::End | Step::Seed)) = self.steps[side].last() {
            return last;
        }
        let from = if t == 1 {
            sd.index
        } else {
            self.last_index[side]
        };
        let next = match b.step(from, side == 1) {
            None => Step::End,
            Some(k) if k == sd.index => Step::Seed,
            Some(j) => {
                self.last_index[side] = j;
                if t == 1 {
                    self.side_last_r[side] = sd.r0;
                }
                if !scan.valid[j]
                    || !scan.range_m[j].is_finite()
                    || !scan.bearing_rad[j].is_finite()
                {
                    Step::Missing
                } else {
                    match Self::local(scan, j, sd.bearing) {
                        None => Step::Far,
                        Some(p) => {
                            let rj = f64::from(scan.range_m[j]);
                            let last_r = std::mem::replace(&mut self.side_last_r[side], rj);
                            let (ux, uy) = (p.0 - sd.origin.0, p.1 - sd.origin.1);
                            let m = self.side_points[side].len() as u32;
                            self.side_points[side].push(p);
                            self.side_index[side].push(j);
                            Step::Beam {
                                m,
                                ux,
                                uy,
                                ul2: ux * ux + uy * uy,
                                jump: (rj - last_r).abs() > sd.jump,
                                farther: rj > last_r,
                            }
                        }
                    }
                }
            }
        };
        self.steps[side].push(next);
        next
    }

    /// Collects the beams around `seed` that fall inside the **silhouette** of the circle centred
    /// at `c` (rays from the sensor passing closer than R to the centre) into `self.points`, with
    /// no selection by residual (unbiased for the tests). Walking outwards, a range jump ends the
    /// arc (a gap if farther, occluded if nearer); leaving the silhouette without a jump is a
    /// continuous edge. Returns the two sides (low bearing, high bearing).
    fn walk(&mut self, scan: &Scan, b: &Block, sd: &Seed, c: (f64, f64)) -> (Side, Side) {
        let Seed {
            index: seed,
            origin,
            jump,
            slack,
            p0,
            ..
        } = *sd;
        let r = self.radius;
        let (ocx, ocy) = (c.0 - origin.0, c.1 - origin.1);
        let silhouette2 = (r + slack) * (r + slack);
        let max_steps = b.len.saturating_sub(1);
        let mut sides = [Side {
            edge: Edge::Open,
            end: p0,
            end_index: seed,
        }; 2];
        let mut members = [0usize; 2];
        let mut visited = 0usize;
        for (s, forward) in [(0usize, false), (1usize, true)] {
            let mut t = 0usize;
            let mut missing = 0usize;
            let mut edge = Edge::Open;
            while visited < max_steps {
                t += 1;
                let (m, ux, uy, ul2, jumped, farther) = match self.step_at(scan, b, sd, s, t) {
                    Step::End => {
                        edge = Edge::Open;
                        break;
                    }
                    Step::Seed => break,
                    Step::Missing => {
                        visited += 1;
                        missing += 1;
                        if missing > self.cfg.max_missing {
                            edge = Edge::NoReturn;
                            break;
                        }
                        continue;
                    }
                    Step::Far => {
                        visited += 1;
                        edge = Edge::Open;
                        break;
                    }
                    Step::Beam {
                        m,
                        ux,
                        uy,
                        ul2,
                        jump,
                        farther,
                    } => {
                        visited += 1;
                        (m as usize, ux, uy, ul2, jump, farther)
                    }
                };
                // Perpendicular distance of the beam's ray from the centre: h = |cross| / |u|.
                let cross = ocx * uy - ocy * ux;
                let dot = ocx * ux + ocy * uy;
                if jumped {
                    // A jump from the previous beam ends the arc, unless the beam still lands on
                    // the circle where its ray crosses it (a steep stretch near the edge).
                    let on_circle = dot > 0.0 && cross * cross < r * r * ul2 && {
                        let ul = ul2.sqrt();
                        let t_pred = (dot - (r * r * ul2 - cross * cross).sqrt()) / ul;
                        (ul - t_pred).abs() <= jump
                    };
                    if !on_circle {
                        edge = if farther { Edge::Gap } else { Edge::Occluded };
                        break;
                    }
                }
                // h = |cross| / |u| ≥ r + slack, without the square root.
                if cross * cross >= silhouette2 * ul2 || dot <= 0.0 {
                    let h = cross.abs() / ul2.sqrt().max(1e-12);
                    // Left the silhouette at about the same range: continuous, unless this beam
                    // is just past the edge (the fitted centre is a little off sideways) and the
                    // next one jumps.
                    edge = Edge::Continuous;
                    let j = self.side_index[s][m];
                    if h < r + 3.0 * slack
                        && let Some(k2) = b.step(j, forward)
                        && k2 != seed
                        && scan.valid[k2]
                    {
                        let rj = f64::from(scan.range_m[j]);
                        let r2 = f64::from(scan.range_m[k2]);
                        if r2 > rj + jump {
                            edge = Edge::Gap;
                        } else if r2 < rj - jump {
                            edge = Edge::Occluded;
                        }
                    }
                    break;
                }
                members[s] = m + 1;
                missing = 0;
            }
            sides[s].edge = edge;
            if members[s] > 0 {
                sides[s].end = self.side_points[s][members[s] - 1];
                sides[s].end_index = self.side_index[s][members[s] - 1];
            }
        }
        // The members: the seed, then each side outwards.
        self.points.clear();
        self.points.push(p0);
        self.points
            .extend_from_slice(&self.side_points[0][..members[0]]);
        self.points
            .extend_from_slice(&self.side_points[1][..members[1]]);
        self.n_low = members[0];
        (sides[0], sides[1])
    }

    /// Copies the walk's points (`projected`: their projections on the final circle,
    /// `self.proj`) into `self.ordered` in bearing order.
    fn order_points(&mut self, projected: bool) {
        let src = if projected { &self.proj } else { &self.points };
        self.ordered.clear();
        let nl = self.n_low.min(src.len().saturating_sub(1));
        for k in (1..=nl).rev() {
            self.ordered.push(src[k]);
        }
        self.ordered.extend_from_slice(&src[..1]);
        self.ordered.extend_from_slice(&src[nl + 1..]);
    }

    /// Fills `self.weights` (1/variance of each point's radial residual) for the centre `c`.
    fn weigh(&mut self, c: (f64, f64), noise: &Noise) {
        self.weights.clear();
        for &p in &self.points {
            self.weights.push(1.0 / noise.var(p, c));
        }
    }

    /// Evaluates the seed at beam `i` (range `r`) and records a candidate if it passes (or, in
    /// diagnostic mode, with its rejection).
    fn evaluate(&mut self, scan: &Scan, b: &Block, i: usize, r: f64, rr: f64) {
        for side in 0..2 {
            self.steps[side].clear();
            self.side_points[side].clear();
            self.side_index[side].clear();
        }
        let b0 = f64::from(scan.bearing_rad[i]);
        let d0 = r + rr;
        let sig0 = self.sigma(d0);
        let spacing = d0 * b.inc;
        let jump = self.cfg.jump_m.max(4.0 * sig0);
        let (sb, cb) = b0.sin_cos();
        let to_reduced = |x: f64, y: f64| {
            Reduced::from_rep103(Rep103Point::new(cb * x - sb * y, sb * x + cb * y))
        };
        // The sensor's position in the seed's local frame (rays start there).
        let (mx, my) = (b.mount_x, b.mount_y);
        let origin = (cb * mx + sb * my, -sb * mx + cb * my);
        let mut cand = Candidate {
            naive: to_reduced(d0, 0.0),
            centre: to_reduced(d0, 0.0),
            sensor: b.sensor,
            ..Candidate::default()
        };
        // Walk the silhouette of the current centre and refit, three times: from the naive
        // centre (unweighted), then with the point noise model (weights from the current centre).
        let naive = (d0, 0.0);
        let sig_r = sig0 + self.cfg.rms_floor_m;
        let noise = Noise {
            origin,
            along2: sig_r * sig_r,
            across2: (0.15 * spacing + 0.0015).powi(2),
        };
        let expected = 2.0 * rr * (1.0 - (rr / d0).powi(2)).max(0.0).sqrt();
        let span_min = expected - 2.5 * spacing - 2.0 * sig0;
        // Beams expected on the landmark (its angular width over the increment).
        let expected_beams = 2.0 * (rr / d0).min(1.0).asin() / b.inc;
        if expected_beams < self.cfg.min_expected_beams && !self.cfg.diagnostic {
            // Beyond the detector's range: rejected below whatever the walks find (`TooFewBeams`),
            // so without diagnostics there is nothing to compute.
            return;
        }
        let slack = 0.5 * spacing;
        let p0 = Self::local(scan, i, b0).unwrap_or((r, 0.0));
        let sd = Seed {
            index: i,
            bearing: b0,
            origin,
            jump,
            slack,
            p0,
            r0: norm(p0.0, p0.1),
        };
        let mut c = naive;
        for round in 0..self.cfg.fit_rounds {
            // The first walk (from the naive centre, which can be a beam or two off sideways)
            // takes a wider silhouette, so that the first fit sees the whole arc; the gaps still
            // end it at the true edges.
            let wide = Seed {
                slack: 2.0 * spacing,
                ..sd
            };
            let (lo, hi) = self.walk(scan, b, if round == 0 { &wide } else { &sd }, c);
            let no_gap = round >= 1 && !(lo.edge.is_confirmed() || hi.edge.is_confirmed());
            if no_gap && !self.cfg.diagnostic {
                return; // a wall or a larger object: no gap on either side
            }
            if self.points.len() < self.cfg.min_beams
                || (round == 0 && span_of(&self.points) < 0.5 * span_min)
            {
                if self.cfg.diagnostic {
                    cand.beams = self.points.len();
                    cand.edge_low = lo.edge;
                    cand.edge_high = hi.edge;
                    cand.rejected = Some(Rejection::TooFewBeams);
                    self.push(cand);
                }
                return;
            }
            let f = if round == 0 {
                fit_centre(&self.points, None, rr, c)
            } else {
                self.weigh(c, &noise);
                fit_centre(&self.points, Some(&self.weights), rr, c)
            };
            match f {
                Some(f) => c = f,
                None => return,
            }
        }
        // The final members: the silhouette of the final centre, and a last weighted fit on them.
        let (lo, hi) = self.walk(scan, b, &sd, c);
        let span_m = norm(lo.end.0 - hi.end.0, lo.end.1 - hi.end.1);
        let span_max = 2.0 * rr + 4.0 * sig0 + 0.005;
        if !self.cfg.diagnostic {
            // What the final members alone decide (the tests below, without the fit): no
            // gap, too few beams, the span, a one-sided arc too short for the curvature tests.
            let n = self.points.len() as f64;
            let (lc, hc) = (lo.edge.is_confirmed(), hi.edge.is_confirmed());
            if !(lc || hc)
                || n < 0.75 * expected_beams - 1.0
                || span_m < span_min
                || span_m > span_max
                || (!(lc && hc) && n < self.cfg.min_beams_free_fit as f64)
            {
                return;
            }
        }
        if self.points.len() >= self.cfg.min_beams {
            self.weigh(c, &noise);
            if let Some(f) = fit_centre(&self.points, Some(&self.weights), rr, c) {
                c = f;
            }
        }
        let n = self.points.len();
        cand.beams = n;
        cand.edge_low = lo.edge;
        cand.edge_high = hi.edge;
        let reject = |this: &mut Self, mut c: Candidate, why: Rejection| {
            if this.cfg.diagnostic {
                c.rejected = Some(why);
                this.push(c);
            }
        };
        if n < self.cfg.min_beams {
            return reject(self, cand, Rejection::TooFewBeams);
        }
        self.weigh(c, &noise);
        // One pass: each point's distance from the centre (kept for the projections below), the
        // weighted (χ²) and plain sums of the squared residuals.
        let (mut chi2, mut se) = (0.0f64, 0.0f64);
        self.dists.clear();
        for (&(x, y), &w) in self.points.iter().zip(&self.weights) {
            let dist = norm(x - c.0, y - c.1);
            self.dists.push(dist);
            let e2 = (dist - rr).powi(2);
            chi2 += w * e2;
            se += e2;
        }
        let z_rms = (chi2 / n as f64).sqrt();
        let d = norm(c.0, c.1);
        cand.centre = to_reduced(c.0, c.1);
        let rms_m = (se / n as f64).sqrt();
        cand.residual_rms_m = rms_m;
        // The naive estimate: the nearest fitted point pushed back by R along its bearing.
        if let Some(&(px, py)) = self
            .points
            .iter()
            .min_by(|a, b| (a.0 * a.0 + a.1 * a.1).total_cmp(&(b.0 * b.0 + b.1 * b.1)))
        {
            let k = 1.0 + rr / norm(px, py).max(1e-12);
            cand.naive = to_reduced(k * px, k * py);
        }
        cand.span_m = span_m;
        if let Some(m) = scan.sensors().get(b.sensor) {
            cand.time_offset_s = 0.5 * (m.beam_time_s(lo.end_index) + m.beam_time_s(hi.end_index));
        }
        cand.line_rms_m = line_rms(&self.points);
        cand.score = z_rms;
        if !(d.is_finite() && d > r) {
            return reject(self, cand, Rejection::Geometry); // the centre must be behind the surface
        }
        let (lc, hc) = (lo.edge.is_confirmed(), hi.edge.is_confirmed());
        if !(lc || hc) {
            return reject(self, cand, Rejection::NoGap);
        }
        if z_rms > self.cfg.rms_sigmas || chi2 > chi2_quantile((n as f64 - 2.0).max(1.0)) {
            return reject(self, cand, Rejection::PoorFit);
        }
        if (n as f64) < 0.75 * expected_beams - 1.0 || expected_beams < self.cfg.min_expected_beams
        {
            return reject(self, cand, Rejection::TooFewBeams);
        }
        // Curvature signal: how far from straight the fitted arc itself is (its points projected
        // on the circle), against the noise: `snr = √n · line_rms(projected) / σ`.
        self.proj.clear();
        for (&(x, y), &dist) in self.points.iter().zip(&self.dists) {
            let (dx, dy) = (x - c.0, y - c.1);
            let k = rr / dist.max(1e-12);
            self.proj.push((c.0 + k * dx, c.1 + k * dy));
        }
        let proj_line = line_rms(&self.proj);
        let snr = (n as f64).sqrt() * proj_line / sig_r;
        cand.curvature_snr = snr;
        // Straight (a wall, a box face): a line explains the points about as well as the circle
        // (χ² difference below 9). Only decided when the test can tell (snr ≥ 4).
        let dchi2 = n as f64 * (cand.line_rms_m.powi(2) - rms_m.powi(2)) / (sig_r * sig_r);
        let decisive = snr >= self.cfg.min_curvature_snr;
        if decisive && dchi2 < 9.0 {
            return reject(self, cand, Rejection::Straight);
        }
        // A box corner: two straight lines meeting at an apex explain the points at least as
        // well as the circle. Decided only when the arc itself is clearly not a corner (its
        // projected points' corner fit leaves χ² ≥ 9).
        if n >= 7 {
            self.order_points(false);
            let sse_v = corner_sse(&self.ordered);
            self.order_points(true);
            let expected_v = corner_sse(&self.ordered);
            if expected_v / (sig_r * sig_r) >= 9.0 && sse_v <= se {
                return reject(self, cand, Rejection::Corner);
            }
        }
        if cand.span_m < span_min || cand.span_m > span_max {
            return reject(self, cand, Rejection::Span);
        }
        if !(lc && hc) {
            // One side is not a gap (a wall behind, an occluder, the seam): the arc itself must
            // show the landmark's curvature, which needs a stronger signal.
            cand.score += 1.0;
            if n < self.cfg.min_beams_free_fit || snr < self.cfg.min_curvature_snr_one_sided {
                return reject(self, cand, Rejection::Ambiguous);
            }
            if z_rms > self.cfg.rms_sigmas_one_sided {
                return reject(self, cand, Rejection::PoorFit);
            }
            cand.free_radius_m = fit_free_radius(&self.points);
            match cand.free_radius_m {
                Some(fr) if (fr / rr - 1.0).abs() <= self.cfg.radius_tolerance => {}
                _ => return reject(self, cand, Rejection::Radius),
            }
        }
        self.push(cand);
    }

    /// Adds a candidate, merging it with one of the same cylinder (centres closer than R).
    fn push(&mut self, c: Candidate) {
        let rr = self.radius;
        for e in self
            .candidates
            .iter_mut()
            .filter(|e| e.rejected.is_none() && c.rejected.is_none())
        {
            let dx = e.centre.x_m - c.centre.x_m;
            let dy = e.centre.y_m - c.centre.y_m;
            if norm(dx, dy) < rr {
                let better = |a: &Candidate, b: &Candidate| {
                    let ca = a.edge_low.is_confirmed() && a.edge_high.is_confirmed();
                    let cb = b.edge_low.is_confirmed() && b.edge_high.is_confirmed();
                    (ca, a.beams) > (cb, b.beams)
                };
                if better(&c, e) {
                    *e = c;
                }
                return;
            }
        }
        if self.candidates.len() < self.cap {
            self.candidates.push(c);
        }
    }
}

/// The seed pre-test of a block's interior beams `2..n − 2` (`keyed`: the block's `n ≥ 5`
/// ranges, NaN where invalid), into `flags[k]` for beam `k + 2`: valid, within `[rmin, rmax]`,
/// and no valid first or second neighbour nearer (before it: nearer or as near; NaN compares
/// false, so invalid neighbours never count). Branch-free, so that the compiler vectorises it:
/// the same test as [`Detector::pretest_and_evaluate`] away from the block's ends.
// `!(a <= b)`: also true when either is NaN (an invalid neighbour is never nearer).
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn interior_pretest(keyed: &[f32], (rmin, rmax): (f32, f32), flags: &mut Vec<bool>) {
    let m = keyed.len().saturating_sub(4);
    flags.clear();
    flags.resize(m, false);
    let flags = &mut flags[..m];
    let (r0, rm1, rp1, rm2, rp2) = (
        &keyed[2..2 + m],
        &keyed[1..1 + m],
        &keyed[3..3 + m],
        &keyed[..m],
        &keyed[4..4 + m],
    );
    for k in 0..m {
        let r = r0[k];
        flags[k] = (r >= rmin)
            & (r <= rmax)
            & !(rm1[k] <= r)
            & !(rp1[k] < r)
            & !(rm2[k] <= r)
            & !(rp2[k] < r);
    }
}

/// `⌊min(k·half/inc, len)⌋` (`k, half, inc > 0`), the number of beams within `k·half` radians,
/// computed with `inv_inc = 1/inc` instead of the division: the two differ by a few ulps, so they
/// have the same floor unless the product lies within 1e-9 of an integer, where it is recomputed
/// the original way. `exact` gives `half` (by the original formula) for that case.
#[inline]
fn beams_within(k: f64, half: f64, b: &Block, exact: impl FnOnce() -> f64) -> usize {
    let len = b.len as f64;
    let v = k * half * b.inv_inc;
    // ⌊v⌋ for v ≥ 0 (a conversion, not a library call); NaN, infinities and values too large
    // for it fail the test below.
    let f = v as u64 as f64;
    let margin = 1e-9 * (1.0 + v);
    if v - f > margin && f + 1.0 - v > margin {
        f.min(len) as usize
    } else {
        (k * exact() / b.inc).min(len) as usize
    }
}

/// Line moments of a point set (about a fixed reference point, for conditioning).
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    sxy: f64,
    syy: f64,
}

impl Moments {
    fn add(&mut self, (x, y): (f64, f64), sign: f64) {
        self.n += sign;
        self.sx += sign * x;
        self.sy += sign * y;
        self.sxx += sign * x * x;
        self.sxy += sign * x * y;
        self.syy += sign * y * y;
    }

    /// Sum of squared distances from the total-least-squares line.
    fn line_sse(&self) -> f64 {
        if self.n < 2.0 {
            return 0.0;
        }
        let (mx, my) = (self.sx / self.n, self.sy / self.n);
        let xx = self.sxx / self.n - mx * mx;
        let xy = self.sxy / self.n - mx * my;
        let yy = self.syy / self.n - my * my;
        let h = 0.5 * (xx + yy);
        (self.n * (h - (h * h - (xx * yy - xy * xy)).max(0.0).sqrt())).max(0.0)
    }
}

/// The best two-line ("corner") fit of ordered points: the smallest total squared distance of the
/// points before and after an apex (shared, at least 3 points per side) from their lines.
fn corner_sse(points: &[(f64, f64)]) -> f64 {
    let n = points.len();
    if n < 6 {
        return f64::INFINITY;
    }
    let o = points[0];
    let rel = |k: usize| (points[k].0 - o.0, points[k].1 - o.1);
    let mut total = Moments::default();
    for k in 0..n {
        total.add(rel(k), 1.0);
    }
    let mut left = Moments::default();
    let mut best = f64::INFINITY;
    for s in 0..n - 2 {
        left.add(rel(s), 1.0);
        if s < 2 {
            continue;
        }
        // right = total − left + apex
        let mut right = total;
        let mut before = left;
        before.add(rel(s), -1.0);
        for (a, b) in [
            (&mut right.n, before.n),
            (&mut right.sx, before.sx),
            (&mut right.sy, before.sy),
            (&mut right.sxx, before.sxx),
            (&mut right.sxy, before.sxy),
            (&mut right.syy, before.syy),
        ] {
            *a -= b;
        }
        best = best.min(left.line_sse() + right.line_sse());
    }
    best
}

/// The 99.5 % quantile of χ² with `k` degrees of freedom (Wilson–Hilferty).
fn chi2_quantile(k: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + 2.576 * a.sqrt()).powi(3)
}

/// RMS distance of `points` from their total-least-squares line (the smaller eigenvalue of the
/// scatter matrix).
fn line_rms(points: &[(f64, f64)]) -> f64 {
    line_rms_iter(points.iter().copied())
}

/// [`line_rms`] over an iterator (one pass: moments about the first point).
fn line_rms_iter(points: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (mut n, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut first = None;
    for (x, y) in points {
        let (x0, y0) = *first.get_or_insert((x, y));
        let (x, y) = (x - x0, y - y0);
        n += 1.0;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    if n < 2.0 {
        return 0.0;
    }
    let (mx, my) = (sx / n, sy / n);
    let (xx, xy, yy) = (sxx / n - mx * mx, sxy / n - mx * my, syy / n - my * my);
    let half_tr = 0.5 * (xx + yy);
    let det = xx * yy - xy * xy;
    let lmin = half_tr - (half_tr * half_tr - det).max(0.0).sqrt();
    lmin.max(0.0).sqrt()
}

/// Largest distance between consecutive-by-construction extreme points: the span of a small
/// point set (first point is the seed; the extremes are the farthest pair found in one pass).
fn span_of(points: &[(f64, f64)]) -> f64 {
    let mut best = 0.0f64;
    let p0 = points[0];
    // The farthest point from the seed, then the farthest from that one.
    let mut far = p0;
    for &p in points {
        let d = norm(p.0 - p0.0, p.1 - p0.1);
        if d > best {
            best = d;
            far = p;
        }
    }
    for &p in points {
        best = best.max(norm(p.0 - far.0, p.1 - far.1));
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_angle_sin_cos_is_accurate() {
        for k in -80..=80 {
            let x = k as f64 * 0.01;
            let (s, c) = sin_cos_small(x);
            assert!(
                (s - x.sin()).abs() < 1e-10 && (c - x.cos()).abs() < 1e-10,
                "{x}"
            );
        }
    }

    /// A noise-free uniform 360° scan of one cylinder, computed analytically from the robot's
    /// centre.
    fn analytic_scan(cx: f64, cy: f64, dia: f64, n: usize) -> Box<Scan> {
        let r = 0.5 * dia;
        let da = 2.0 * PI / n as f64;
        let ranges = (0..n).map(|i| {
            let a = -PI + i as f64 * da;
            let (uy, ux) = a.sin_cos();
            let b = -(cx * ux + cy * uy);
            let disc = b * b - (cx * cx + cy * cy - r * r);
            (disc >= 0.0).then(|| -b - disc.sqrt())
        });
        let mut s = Scan::new_boxed();
        s.fill_uniform(-PI, da, 0.02, 5.6, ranges.collect::<Vec<_>>().into_iter())
            .unwrap();
        s
    }

    #[test]
    fn exact_cylinder_is_found_at_its_centre_all_around_including_the_wrap() {
        let mut det = Detector::new(DetectorConfig::new(0.2)).unwrap();
        for k in 0..24 {
            // k = 12 puts the cylinder right behind the robot, across the ±π wrap of the sweep.
            let a = -PI + k as f64 * PI / 12.0;
            let (cx, cy) = (2.0 * a.cos(), 2.0 * a.sin());
            let scan = analytic_scan(cx, cy, 0.2, 1024);
            let obs = det.detect(&scan);
            let c = obs
                .centre()
                .unwrap_or_else(|| panic!("not found at {a}: {obs:?}"));
            let truth = Reduced::from_rep103(Rep103Point::new(cx, cy));
            let e = (c.x_m - truth.x_m).hypot(c.y_m - truth.y_m);
            assert!(e < 1e-3, "error {e} at {a}");
            assert_eq!(det.candidates().len(), 1);
            assert!(
                obs.candidate.edge_low == Edge::NoReturn
                    && obs.candidate.edge_high == Edge::NoReturn
            );
        }
    }

    #[test]
    fn other_diameters_are_rejected() {
        let mut det = Detector::new(DetectorConfig::new(0.2)).unwrap();
        for dia in [0.08, 0.1, 0.35, 0.5] {
            for dist in [0.8, 1.5, 3.0] {
                let scan = analytic_scan(dist, 0.3, dia, 1024);
                let obs = det.detect(&scan);
                assert!(!obs.is_detected(), "diameter {dia} at {dist}: {obs:?}");
            }
        }
    }

    #[test]
    fn empty_or_invalid_scans_are_bad_scans() {
        let mut det = Detector::new(DetectorConfig::new(0.2)).unwrap();
        let scan = Scan::new_boxed();
        assert_eq!(det.detect(&scan).lost, Some(LossReason::BadScan));
        let scan = analytic_scan(50.0, 0.0, 0.2, 512);
        assert_eq!(det.detect(&scan).lost, Some(LossReason::BadScan));
        assert!(Detector::new(DetectorConfig::new(f64::NAN)).is_err());
        assert!(Detector::new(DetectorConfig::new(-1.0)).is_err());
    }
}
