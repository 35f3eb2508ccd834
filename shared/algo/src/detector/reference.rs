//! The detector and tracker as they were before the per-scan cost was cut (test-only): the
//! straightforward computation (every walk converts its beams afresh, every statistic has its own
//! pass, the tracker wraps every bearing with [`crate::geometry::wrap_angle`]) kept verbatim as
//! the oracle of `tests::optimised_path_matches_the_reference`. Do not optimise this file.
#![allow(dead_code, missing_docs, clippy::all)]

use super::{
    Candidate, DetectorConfig, DetectorError, Edge, LossReason, Observation, Rejection,
    TrackerConfig, tracker::propagate,
};
use crate::geometry::Reduced;
use crate::geometry::frames::Rep103Point;
use crate::laser::{SCAN_CAPACITY, Scan};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use std::f64::consts::PI;

const MAX_CANDIDATES: usize = super::MAX_CANDIDATES;

// # The fits (`fit.rs`)

/// Result of [`fit_known_radius`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct CircleFit {
    /// Centre x, metres (same frame as the points).
    pub cx: f64,
    /// Centre y, metres.
    pub cy: f64,
    /// RMS of `‖p − c‖ − R` over the points, metres.
    pub rms_m: f64,
    /// Iterations used.
    pub iterations: u32,
}

/// Fits the centre of a circle of known radius `r` to `points` by damped Gauss–Newton
/// (Levenberg–Marquardt) from `init`, minimising `Σ (‖p − c‖ − r)²`. Each step is limited to
/// `r/2`. Returns `None` for fewer than 2 points or a degenerate system.
pub(super) fn fit_known_radius(
    points: &[(f64, f64)],
    r: f64,
    init: (f64, f64),
) -> Option<CircleFit> {
    fit_known_radius_weighted(points, None, r, init)
}

/// [`fit_known_radius`] with a weight per point (`Σ w (‖p − c‖ − r)²`; `None`: all 1). The
/// returned `rms_m` is the unweighted RMS.
pub(super) fn fit_known_radius_weighted(
    points: &[(f64, f64)],
    weights: Option<&[f64]>,
    r: f64,
    init: (f64, f64),
) -> Option<CircleFit> {
    if points.len() < 2 || weights.is_some_and(|w| w.len() != points.len()) {
        return None;
    }
    let w = |k: usize| weights.map_or(1.0, |w| w[k]);
    // One pass: the normal equations and the cost at `c`.
    let pass = |cx: f64, cy: f64| {
        let (mut axx, mut axy, mut ayy, mut gx, mut gy, mut cost) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for (k, &(x, y)) in points.iter().enumerate() {
            let (dx, dy) = (x - cx, y - cy);
            let d = (dx * dx + dy * dy).sqrt();
            if d < 1e-12 {
                continue;
            }
            // e = d − r; ∂e/∂c = −u, u = (p − c)/d. Normal equations (Σ w u uᵀ) δ = Σ w u e.
            let wk = w(k);
            let e = d - r;
            let (ux, uy) = (dx / d, dy / d);
            axx += wk * ux * ux;
            axy += wk * ux * uy;
            ayy += wk * uy * uy;
            gx += wk * e * ux;
            gy += wk * e * uy;
            cost += wk * e * e;
        }
        (Matrix2::new(axx, axy, axy, ayy), Vector2::new(gx, gy), cost)
    };
    let (mut cx, mut cy) = init;
    let (mut a, mut g, mut cost) = pass(cx, cy);
    let mut lambda = 1e-6;
    let mut it = 0;
    while it < 12 {
        it += 1;
        let trace = a.trace().max(1e-12);
        let damped = a + Matrix2::identity() * (lambda * trace);
        let mut step = damped.try_inverse()? * g;
        let norm = step.norm();
        if norm > 0.5 * r {
            step *= 0.5 * r / norm;
        }
        let (nx, ny) = (cx + step.x, cy + step.y);
        let (na, ng, ncost) = pass(nx, ny);
        if ncost <= cost {
            let done = (cost - ncost) <= 1e-8 * cost.max(1e-18) || step.norm() < 1e-5;
            (cx, cy, a, g, cost) = (nx, ny, na, ng, ncost);
            lambda = (lambda * 0.3).max(1e-9);
            if done {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e6 {
                break;
            }
        }
    }
    let se: f64 = if weights.is_none() {
        cost
    } else {
        points
            .iter()
            .map(|&(x, y)| (((x - cx) * (x - cx) + (y - cy) * (y - cy)).sqrt() - r).powi(2))
            .sum()
    };
    Some(CircleFit {
        cx,
        cy,
        rms_m: (se / points.len() as f64).sqrt(),
        iterations: it,
    })
}

/// The algebraic (Kåsa) circle fit: minimises `Σ (x² + y² + a x + b y + c)²`. Returns the
/// radius, or `None` for fewer than 3 points or a (near-)collinear set.
pub(super) fn fit_free_radius(points: &[(f64, f64)]) -> Option<f64> {
    let n = points.len();
    if n < 3 {
        return None;
    }
    // Centre the points for conditioning.
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(sx, sy), &(x, y)| (sx + x, sy + y));
    let (mx, my) = (mx / n as f64, my / n as f64);
    let mut m = Matrix3::<f64>::zeros();
    let mut v = Vector3::<f64>::zeros();
    for &(x, y) in points {
        let (x, y) = (x - mx, y - my);
        let z = x * x + y * y;
        let row = Vector3::new(x, y, 1.0);
        m += row * row.transpose();
        v -= row * z;
    }
    let s = m.lu().solve(&v)?;
    let (a, b, c) = (s.x, s.y, s.z);
    let r2 = 0.25 * (a * a + b * b) - c;
    (r2.is_finite() && r2 > 0.0).then(|| r2.sqrt())
}

// # The detector (`mod.rs`)

/// `(sin x, cos x)` by Taylor polynomials, accurate to ~1e-11 for |x| ≤ 0.8 (cheaper than libm
/// in the walk).
#[inline]
fn sin_cos_small(x: f64) -> (f64, f64) {
    let x2 = x * x;
    let s = x
        * (1.0
            - x2 / 6.0
                * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0 * (1.0 - x2 / 110.0)))));
    let c = 1.0
        - x2 / 2.0
            * (1.0
                - x2 / 12.0
                    * (1.0
                        - x2 / 30.0 * (1.0 - x2 / 56.0 * (1.0 - x2 / 90.0 * (1.0 - x2 / 132.0)))));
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
pub(super) struct RefDetector {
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
}

impl RefDetector {
    /// A detector with `cfg`; allocates its buffers.
    pub(super) fn new(cfg: DetectorConfig) -> Result<Self, DetectorError> {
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
        })
    }

    /// The settings.
    pub(super) fn config(&self) -> &DetectorConfig {
        &self.cfg
    }

    /// The candidates found by the last [`Detector::detect`] / [`Detector::find_candidates`],
    /// best first (in diagnostic mode followed by the rejected seeds).
    pub(super) fn candidates(&self) -> &[Candidate] {
        &self.candidates[..]
    }

    /// Detects the landmark in `scan`: the best candidate, or the reason there is none.
    pub(super) fn detect(&mut self, scan: &Scan) -> Observation {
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
    pub(super) fn find_candidates(&mut self, scan: &Scan) -> Result<&[Candidate], LossReason> {
        self.candidates.clear();
        let n = scan.beam_count.min(SCAN_CAPACITY);
        if n == 0 || !scan.valid[..n].iter().any(|v| *v) {
            return Err(LossReason::BadScan);
        }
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
            };
            let mut block = block;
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

    fn scan_block(&mut self, scan: &Scan, b: &Block) {
        let rr = self.radius;
        let (f, n) = (b.first, b.len);
        let ranges = &scan.range_m[f..f + n];
        let valid = &scan.valid[f..f + n];
        let (rmin, rmax) = (b.rmin as f32, b.rmax as f32);
        for li in 0..n {
            if !valid[li] {
                continue;
            }
            let r32 = ranges[li];
            if !(r32 >= rmin && r32 <= rmax) {
                continue; // also NaN
            }
            // Cheap pre-test on the immediate neighbours (most beams fail here).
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
                continue;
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
                continue;
            }
            let i = f + li;
            let r = f64::from(r32);
            if scan.bearing_rad[i].is_finite()
                && self.is_seed(scan, b, i, r)
                && self.gap_nearby(scan, b, i, r)
            {
                self.evaluate(scan, b, i, r, rr);
            }
        }
    }

    /// Whether beam `i` (range `r`) is the strict minimum (ties: the first) over half the
    /// landmark's angular half-width on both sides (at least ±2 beams: a cylinder's nearest beam
    /// is a minimum over any window within its beams, and its neighbours beyond are farther).
    fn is_seed(&self, scan: &Scan, b: &Block, i: usize, r: f64) -> bool {
        // Half the landmark's angular half-width, at least 2 beams (the caller checked those).
        let w = if r < b.r_wide {
            ((0.5 * asin_small(self.radius / (r + self.radius)) / b.inc).min(b.len as f64) as usize)
                .max(2)
        } else {
            2
        };
        let r = r as f32;
        for forward in [false, true] {
            let mut j = i;
            for _ in 0..w {
                match b.step(j, forward) {
                    Some(k) if k != i => j = k,
                    _ => break,
                }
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
    fn gap_nearby(&self, scan: &Scan, b: &Block, i: usize, r: f64) -> bool {
        let rr = self.radius;
        let half = asin_small(rr / (r + rr));
        let limit = ((1.5 * half / b.inc).min(b.len as f64) as usize).saturating_add(2);
        let jump = self.cfg.jump_m.max(4.0 * self.sigma(r + rr));
        for forward in [false, true] {
            let (mut j, mut last, mut missing) = (i, r, 0usize);
            for _ in 0..limit {
                match b.step(j, forward) {
                    Some(k) if k != i => j = k,
                    _ => break,
                }
                if !scan.valid[j] {
                    missing += 1;
                    if missing > self.cfg.max_missing {
                        return true;
                    }
                    continue;
                }
                missing = 0;
                let rj = f64::from(scan.range_m[j]);
                if rj > last + jump {
                    return true;
                }
                if rj < last - jump {
                    break;
                }
                last = rj;
            }
        }
        false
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

    /// Collects the beams around `seed` that fall inside the **silhouette** of the circle centred
    /// at `c` (rays from the sensor passing closer than R to the centre) into `self.points`, with
    /// no selection by residual (unbiased for the tests). Walking outwards, a range jump ends the
    /// arc (a gap if farther, occluded if nearer); leaving the silhouette without a jump is a
    /// continuous edge. Returns the two sides (low bearing, high bearing).
    fn walk(&mut self, scan: &Scan, b: &Block, sd: &Seed, c: (f64, f64)) -> (Side, Side) {
        let Seed {
            index: seed,
            bearing: b0,
            origin,
            jump,
            slack,
        } = *sd;
        self.points.clear();
        let p0 = Self::local(scan, seed, b0).unwrap_or((f64::from(scan.range_m[seed]), 0.0));
        self.points.push(p0);
        let r = self.radius;
        let (ocx, ocy) = (c.0 - origin.0, c.1 - origin.1);
        let max_steps = b.len.saturating_sub(1);
        let mut sides = [Side {
            edge: Edge::Open,
            end: p0,
            end_index: seed,
        }; 2];
        let mut visited = 0usize;
        for (s, forward) in [(0usize, false), (1usize, true)] {
            let mut j = seed;
            let mut last_r = norm(p0.0, p0.1);
            let mut missing = 0usize;
            let mut edge = Edge::Open;
            while visited < max_steps {
                let Some(k) = b.step(j, forward) else {
                    edge = Edge::Open;
                    break;
                };
                if k == seed {
                    break;
                }
                j = k;
                visited += 1;
                if !scan.valid[j]
                    || !scan.range_m[j].is_finite()
                    || !scan.bearing_rad[j].is_finite()
                {
                    missing += 1;
                    if missing > self.cfg.max_missing {
                        edge = Edge::NoReturn;
                        break;
                    }
                    continue;
                }
                let Some(p) = Self::local(scan, j, b0) else {
                    edge = Edge::Open;
                    break;
                };
                let rj = f64::from(scan.range_m[j]);
                // Perpendicular distance of the beam's ray from the centre: h = |cross| / |u|.
                let (ux, uy) = (p.0 - origin.0, p.1 - origin.1);
                let cross = ocx * uy - ocy * ux;
                let ul2 = ux * ux + uy * uy;
                let dot = ocx * ux + ocy * uy;
                if (rj - last_r).abs() > jump {
                    // A jump from the previous beam ends the arc, unless the beam still lands on
                    // the circle where its ray crosses it (a steep stretch near the edge).
                    let on_circle = dot > 0.0 && cross * cross < r * r * ul2 && {
                        let ul = ul2.sqrt();
                        let t_pred = (dot - (r * r * ul2 - cross * cross).sqrt()) / ul;
                        (ul - t_pred).abs() <= jump
                    };
                    if !on_circle {
                        edge = if rj > last_r {
                            Edge::Gap
                        } else {
                            Edge::Occluded
                        };
                        break;
                    }
                }
                // h = |cross| / |u| ≥ r + slack, without the square root.
                if cross * cross >= (r + slack) * (r + slack) * ul2 || dot <= 0.0 {
                    let h = cross.abs() / ul2.sqrt().max(1e-12);
                    // Left the silhouette at about the same range: continuous, unless this beam
                    // is just past the edge (the fitted centre is a little off sideways) and the
                    // next one jumps.
                    edge = Edge::Continuous;
                    if h < r + 3.0 * slack
                        && let Some(k2) = b.step(j, forward)
                        && k2 != seed
                        && scan.valid[k2]
                    {
                        let r2 = f64::from(scan.range_m[k2]);
                        if r2 > rj + jump {
                            edge = Edge::Gap;
                        } else if r2 < rj - jump {
                            edge = Edge::Occluded;
                        }
                    }
                    break;
                }
                self.points.push(p);
                sides[s].end = p;
                sides[s].end_index = j;
                last_r = rj;
                missing = 0;
            }
            sides[s].edge = edge;
            if s == 0 {
                self.n_low = self.points.len() - 1;
            }
        }
        (sides[0], sides[1])
    }

    /// Copies the walk's points into `self.ordered` in bearing order.
    fn order_points(&mut self) {
        self.ordered.clear();
        let nl = self.n_low.min(self.points.len().saturating_sub(1));
        for k in (1..=nl).rev() {
            self.ordered.push(self.points[k]);
        }
        self.ordered.extend_from_slice(&self.points[..1]);
        self.ordered.extend_from_slice(&self.points[nl + 1..]);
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
        let slack = 0.5 * spacing;
        let sd = Seed {
            index: i,
            bearing: b0,
            origin,
            jump,
            slack,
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
                fit_known_radius(&self.points, rr, c)
            } else {
                self.weigh(c, &noise);
                fit_known_radius_weighted(&self.points, Some(&self.weights), rr, c)
            };
            match f {
                Some(f) => c = (f.cx, f.cy),
                None => return,
            }
        }
        // The final members: the silhouette of the final centre, and a last weighted fit on them.
        let (lo, hi) = self.walk(scan, b, &sd, c);
        if self.points.len() >= self.cfg.min_beams {
            self.weigh(c, &noise);
            if let Some(f) = fit_known_radius_weighted(&self.points, Some(&self.weights), rr, c) {
                c = (f.cx, f.cy);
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
        let chi2: f64 = self
            .points
            .iter()
            .zip(&self.weights)
            .map(|(&(x, y), &w)| w * (norm(x - c.0, y - c.1) - rr).powi(2))
            .sum();
        let z_rms = (chi2 / n as f64).sqrt();
        let d = norm(c.0, c.1);
        cand.centre = to_reduced(c.0, c.1);
        let se: f64 = self
            .points
            .iter()
            .map(|&(x, y)| (norm(x - c.0, y - c.1) - rr).powi(2))
            .sum();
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
        cand.span_m = norm(lo.end.0 - hi.end.0, lo.end.1 - hi.end.1);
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
        let proj_line = line_rms_iter(self.points.iter().map(|&(x, y)| {
            let (dx, dy) = (x - c.0, y - c.1);
            let k = rr / norm(dx, dy).max(1e-12);
            (c.0 + k * dx, c.1 + k * dy)
        }));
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
            self.order_points();
            let sse_v = corner_sse(&self.ordered);
            for q in &mut self.ordered {
                let (dx, dy) = (q.0 - c.0, q.1 - c.1);
                let k = rr / norm(dx, dy).max(1e-12);
                *q = (c.0 + k * dx, c.1 + k * dy);
            }
            let expected_v = corner_sse(&self.ordered);
            if expected_v / (sig_r * sig_r) >= 9.0 && sse_v <= se {
                return reject(self, cand, Rejection::Corner);
            }
        }
        let span_max = 2.0 * rr + 4.0 * sig0 + 0.005;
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

// # The tracker (`tracker.rs`)

pub(super) struct RefTracker {
    det: RefDetector,
    cfg: TrackerConfig,
    track: Option<Reduced>,
    lost_scans: usize,
}

impl RefTracker {
    /// A tracker for the landmark of `det` with `cfg`.
    pub(super) fn new(det: DetectorConfig, cfg: TrackerConfig) -> Result<Self, DetectorError> {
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
            det: RefDetector::new(det)?,
            cfg,
            track: None,
            lost_scans: 0,
        })
    }

    /// The detector (its candidates from the last update).
    pub(super) fn detector(&self) -> &RefDetector {
        &self.det
    }

    /// The current track (last detection, or its coasted prediction while lost).
    pub(super) fn track(&self) -> Option<Reduced> {
        self.track
    }

    /// Scans lost in a row.
    pub(super) fn lost_scans(&self) -> usize {
        self.lost_scans
    }

    /// Starts from a known landmark position (reduced space), gating the first detection.
    pub(super) fn set_prior(&mut self, p: Reduced) {
        self.track = Some(p);
        self.lost_scans = 0;
    }

    /// Forgets the track.
    pub(super) fn reset(&mut self) {
        self.track = None;
        self.lost_scans = 0;
    }

    /// Processes one scan taken after the robot moved with the commanded `(v, ω)` for `dt`
    /// since the previous one (and still moves so during the sweep). The observation's centre is
    /// at the scan's stamp (see "Motion skew" in the module docs).
    pub(super) fn update(
        &mut self,
        scan: &Scan,
        v_m_s: f64,
        omega_rad_s: f64,
        dt_s: f64,
    ) -> Observation {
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
        for i in 0..n {
            let d = crate::geometry::wrap_angle(f64::from(scan.bearing_rad[i]) - bearing);
            if d.abs() > half {
                continue;
            }
            total += 1;
            if scan.valid[i] && f64::from(scan.range_m[i]) < rho - rr - jump {
                front += 1;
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
