//! An independent reference for the planner: numerical minimisation of the time over the two
//! five-segment families `TGTGT` and `GTGTG` (every shorter alternating word is one of them with
//! some segments of length zero). It is written from the problem statement only (the structure
//! theorem of PLANNER.md §2: the optimum is such a sequence) and uses nothing of the closed-form
//! synthesis in [`super::time_optimal`]. It is slow (milliseconds to a second per goal) and meant
//! for tests.
//!
//! - `TGTGT`: parameterised by the headings `h1`, `h2` of the two straights; the straights follow
//!   from a 2×2 linear system, every turn is taken the short way. A 2-D grid, then a pattern search
//!   (8 directions, so that the kinks of the cost along `h1 = 0`, `h2 = θ`, `h1 = h2` and the
//!   goal bearing are followed) from the best grid points.
//! - `GTGTG`: the headings are `0`, `h`, `θ`; for a fixed `h` the three straights form a 1-D affine
//!   family and `|d1| + |d2| + |d3|` is convex piecewise linear on it, so its minimum is at a point
//!   where one straight is zero: three 2×2 systems. A 1-D grid over `h`, then a pattern search.
//! - Closed forms for the trivial sub-words that are degenerate in both parameterisations
//!   (turn in place; face the goal point forward or backward, drive, turn).
//!
//! Every candidate kept is integrated and must reach the goal within `1e-12·(1 + r)`.
//! Wheel speed 1 (divide times by `V` otherwise); frame: the start frame (REP-103).

use super::{Plan, Segment};
use crate::geometry::frames::Rep103Pose;
use crate::geometry::wrap_angle;
use std::f64::consts::PI;

/// Search resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BruteForceConfig {
    /// Grid points per axis for the 2-D `TGTGT` search.
    pub grid_2d: usize,
    /// Grid points for the 1-D `GTGTG` search.
    pub grid_1d: usize,
    /// How many of the best grid points start a local refinement.
    pub starts: usize,
}

impl Default for BruteForceConfig {
    fn default() -> Self {
        Self {
            grid_2d: 240,
            grid_1d: 4096,
            starts: 12,
        }
    }
}

#[derive(Clone, Copy)]
struct Goal {
    x: f64,
    y: f64,
    theta: f64,
    b: f64,
}

/// `TGTGT` with straight headings `h1`, `h2`: the cost and the segments.
fn tgtgt(g: &Goal, h1: f64, h2: f64) -> (f64, [Segment; 5]) {
    let (s1, c1) = h1.sin_cos();
    let (s2, c2) = h2.sin_cos();
    let det = c1 * s2 - s1 * c2;
    let none = (f64::INFINITY, [Segment::Go { distance_m: 0.0 }; 5]);
    if det.abs() < 1e-12 {
        return none;
    }
    // d1 e(h1) + d2 e(h2) = (x, y), Cramer's rule.
    let d1 = (g.x * s2 - g.y * c2) / det;
    let d2 = (c1 * g.y - s1 * g.x) / det;
    let a1 = wrap_angle(h1);
    let a2 = wrap_angle(h2 - h1);
    let a3 = wrap_angle(g.theta - h2);
    let cost = d1.abs() + d2.abs() + g.b * (a1.abs() + a2.abs() + a3.abs());
    (
        cost,
        [
            Segment::Turn { angle_rad: a1 },
            Segment::Go { distance_m: d1 },
            Segment::Turn { angle_rad: a2 },
            Segment::Go { distance_m: d2 },
            Segment::Turn { angle_rad: a3 },
        ],
    )
}

/// Solves `p e(α) + q e(β) = (x, y)`; `None` when nearly singular.
fn solve2(x: f64, y: f64, a: f64, b: f64) -> Option<(f64, f64)> {
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let det = ca * sb - sa * cb;
    if det.abs() < 1e-12 {
        return None;
    }
    Some(((x * sb - y * cb) / det, (ca * y - sa * x) / det))
}

/// `GTGTG` with headings `0`, `h`, `θ`: the cost and the segments (the best of the three kinks).
fn gtgtg(g: &Goal, h: f64) -> (f64, [Segment; 5]) {
    let a1 = wrap_angle(h);
    let a2 = wrap_angle(g.theta - h);
    let turns = g.b * (a1.abs() + a2.abs());
    let mut best = (f64::INFINITY, [0.0; 3]);
    let mut consider = |d: [f64; 3]| {
        let c = d[0].abs() + d[1].abs() + d[2].abs();
        if c < best.0 {
            best = (c, d);
        }
    };
    if let Some((p, q)) = solve2(g.x, g.y, h, g.theta) {
        consider([0.0, p, q]);
    }
    if let Some((p, q)) = solve2(g.x, g.y, 0.0, g.theta) {
        consider([p, 0.0, q]);
    }
    if let Some((p, q)) = solve2(g.x, g.y, 0.0, h) {
        consider([p, q, 0.0]);
    }
    let (c, d) = best;
    (
        c + turns,
        [
            Segment::Go { distance_m: d[0] },
            Segment::Turn { angle_rad: a1 },
            Segment::Go { distance_m: d[1] },
            Segment::Turn { angle_rad: a2 },
            Segment::Go { distance_m: d[2] },
        ],
    )
}

/// Pattern search (compass search with the diagonals) on `f` from `x0`, initial step `step`.
fn pattern_search<const N: usize>(
    f: &dyn Fn(&[f64; N]) -> f64,
    x0: [f64; N],
    step: f64,
) -> [f64; N] {
    let mut x = x0;
    let mut fx = f(&x);
    let mut h = step;
    let dirs: Vec<[f64; N]> = {
        let mut v = Vec::new();
        // Every vector with components in {-1, 0, 1}, except 0.
        let total = 3usize.pow(N as u32);
        for k in 0..total {
            let mut d = [0.0; N];
            let mut r = k;
            for di in d.iter_mut() {
                *di = (r % 3) as f64 - 1.0;
                r /= 3;
            }
            if d.iter().any(|&c| c != 0.0) {
                v.push(d);
            }
        }
        v
    };
    while h > 1e-14 {
        let mut best = (fx, x);
        for d in &dirs {
            let mut y = x;
            for i in 0..N {
                y[i] += h * d[i];
            }
            let fy = f(&y);
            if fy < best.0 {
                best = (fy, y);
            }
        }
        if best.0 < fx {
            fx = best.0;
            x = best.1;
        } else {
            h *= 0.5;
        }
    }
    x
}

/// The indices of the `k` smallest values.
fn best_indices(values: &[f64], k: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..values.len())
        .filter(|&i| values[i].is_finite())
        .collect();
    idx.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    idx.truncate(k);
    idx
}

/// Drops zero-length segments and merges neighbours of the same kind.
fn tidy(segs: &[Segment]) -> Vec<Segment> {
    let mut out: Vec<Segment> = Vec::new();
    for s in segs.iter().filter(|s| !s.is_zero()) {
        match (out.last_mut(), *s) {
            (Some(Segment::Turn { angle_rad }), Segment::Turn { angle_rad: a }) => {
                *angle_rad = wrap_angle(*angle_rad + a)
            }
            (Some(Segment::Go { distance_m }), Segment::Go { distance_m: d }) => *distance_m += d,
            _ => out.push(*s),
        }
    }
    out.retain(|s| !s.is_zero());
    out
}

/// Whether a segment list, run from the start, reaches the goal within `1e-12·(1 + r)`. Tight on
/// purpose: a looser tolerance lets the search "win" by missing the goal (an ill-conditioned 2×2
/// solve that misses by 1e-8 saves about 1e-8 s).
fn reaches(segs: &[Segment], g: &Goal) -> bool {
    let q = segs.iter().fold(Rep103Pose::default(), |q, s| s.apply(q));
    let tol = 1e-12 * (1.0 + g.x.hypot(g.y));
    (q.x_m - g.x).abs() <= tol
        && (q.y_m - g.y).abs() <= tol
        && wrap_angle(q.yaw_rad - g.theta).abs() <= 1e-12
}

/// The fastest plan the search finds to `goal` (start frame), for half axle `b` and wheel speed 1.
/// Its `time_s` is the duration of the returned segments, which reach the goal.
pub fn brute_force(goal: Rep103Pose, b: f64, cfg: &BruteForceConfig) -> Plan {
    let g = Goal {
        x: goal.x_m,
        y: goal.y_m,
        theta: wrap_angle(goal.yaw_rad),
        b,
    };
    let unit = super::PlannerParams {
        half_axle_m: b,
        wheel_speed_m_s: 1.0,
    };
    let mut best: (f64, Vec<Segment>) = (f64::INFINITY, Vec::new());
    let mut offer = |segs: &[Segment]| {
        let segs = tidy(segs);
        let t = Plan::time_of(&segs, &unit);
        if t < best.0 && reaches(&segs, &g) {
            best = (t, segs);
        }
    };

    // Trivial sub-words: turn in place; face the goal point (forward or backward), go, turn.
    let r = g.x.hypot(g.y);
    if r == 0.0 {
        offer(&[Segment::Turn { angle_rad: g.theta }]);
    } else {
        let bearing = g.y.atan2(g.x);
        for (h, d) in [(bearing, r), (bearing + PI, -r)] {
            offer(&[
                Segment::Turn {
                    angle_rad: wrap_angle(h),
                },
                Segment::Go { distance_m: d },
                Segment::Turn {
                    angle_rad: wrap_angle(g.theta - h),
                },
            ]);
        }
    }

    // TGTGT over (h1, h2).
    let n = cfg.grid_2d.max(8);
    let step = 2.0 * PI / n as f64;
    let at = |i: usize| -PI + (i as f64 + 0.5) * step;
    let mut values = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            values[i * n + j] = tgtgt(&g, at(i), at(j)).0;
        }
    }
    let f2 = |p: &[f64; 2]| tgtgt(&g, p[0], p[1]).0;
    for k in best_indices(&values, cfg.starts) {
        let p = pattern_search(&f2, [at(k / n), at(k % n)], step);
        offer(&tgtgt(&g, p[0], p[1]).1);
    }

    // GTGTG over h.
    let m = cfg.grid_1d.max(8);
    let step1 = 2.0 * PI / m as f64;
    let at1 = |i: usize| -PI + (i as f64 + 0.5) * step1;
    let values: Vec<f64> = (0..m).map(|i| gtgtg(&g, at1(i)).0).collect();
    let f1 = |p: &[f64; 1]| gtgtg(&g, p[0]).0;
    for k in best_indices(&values, cfg.starts) {
        let p = pattern_search(&f1, [at1(k)], step1);
        offer(&gtgtg(&g, p[0]).1);
    }

    Plan {
        time_s: best.0,
        segments: best.1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_solvable_cases() {
        let cfg = BruteForceConfig {
            grid_2d: 64,
            grid_1d: 512,
            starts: 4,
        };
        // Straight ahead, pure rotation, reversed heading: times known by hand.
        let p = brute_force(Rep103Pose::new(3.0, 0.0, 0.0), 1.0, &cfg);
        assert!((p.time_s - 3.0).abs() < 1e-12, "{p:?}");
        let p = brute_force(Rep103Pose::new(0.0, 0.0, -2.0), 0.5, &cfg);
        assert!((p.time_s - 1.0).abs() < 1e-12, "{p:?}");
        let p = brute_force(Rep103Pose::new(2.0, 0.0, PI), 1.0, &cfg);
        assert!((p.time_s - (2.0 + PI)).abs() < 1e-9, "{p:?}");
    }
}
