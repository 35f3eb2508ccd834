//! The closed-form Balkcom–Mason synthesis (PLANNER.md §4–§5): the reduction of any goal to the
//! canonical domain by the symmetries `F`, `N`, `R`, the five canonical regions R0–R4, and the map
//! of the canonical plan back to the goal.
//!
//! Frame: the start frame (REP-103: x forward, y left, yaw counter-clockwise, start = origin).
//! Times here are for a wheel speed bound of 1; [`super::plan`] divides by the real bound.
//! Nothing in this file allocates.

use super::{Region, Segment};
use crate::geometry::wrap_angle;

/// At most four segments: the synthesis never needs more (PLANNER.md §2, §5).
pub(super) const MAX_SEGMENTS: usize = 4;

/// A plan in a fixed-size buffer (no allocation on the query path).
#[derive(Debug, Clone, Copy)]
pub(super) struct RawPlan {
    /// The segments, in execution order; only the first `len` are meaningful.
    pub segs: [Segment; MAX_SEGMENTS],
    /// How many segments are used.
    pub len: usize,
    /// The canonical region that produced the plan.
    pub region: Region,
}

impl RawPlan {
    const fn empty(region: Region) -> Self {
        Self {
            segs: [Segment::Go { distance_m: 0.0 }; MAX_SEGMENTS],
            len: 0,
            region,
        }
    }

    fn push(&mut self, s: Segment) {
        self.segs[self.len] = s;
        self.len += 1;
    }

    /// The used segments.
    pub fn segments(&self) -> &[Segment] {
        &self.segs[..self.len]
    }
}

const fn turn(a: f64) -> Segment {
    Segment::Turn { angle_rad: a }
}

const fn go(d: f64) -> Segment {
    Segment::Go { distance_m: d }
}

/// `κ(a) = 4b sin²(a/2)` (= `2b(1 − cos a)`, the stable form; PLANNER.md §6.3).
fn kappa(a: f64, b: f64) -> f64 {
    let s = (0.5 * a).sin();
    4.0 * b * s * s
}

/// The canonical synthesis (PLANNER.md §5) for a canonical goal: `θ ∈ [0, π]`, `Y ≥ 0` and the
/// bearing `φ = atan2(Y, X) ∈ [θ/2, θ/2 + π/2]`. Returns the alternating segment list (zero-length
/// segments included; only the first or the last can be zero).
fn canonical(x: f64, y: f64, theta: f64, b: f64) -> RawPlan {
    let d = x.hypot(y);
    if d == 0.0 {
        let mut p = RawPlan::empty(Region::R0);
        p.push(turn(theta));
        return p;
    }
    let phi = y.atan2(x);
    if phi <= theta {
        // R1: the lower bound d + bθ is attained.
        let mut p = RawPlan::empty(Region::R1);
        p.push(turn(phi));
        p.push(go(d));
        p.push(turn(theta - phi));
        return p;
    }
    if y <= kappa(theta, b) {
        // R2: back up, turn by θ, go forward. Here 0 < θ < π (θ = 0 or π always lands in R1).
        let mut p = RawPlan::empty(Region::R2);
        p.push(go(x - y / theta.tan()));
        p.push(turn(theta));
        p.push(go(y / theta.sin()));
        return p;
    }
    if y >= kappa(phi, b) {
        // R3: turn past the goal heading, drive, turn back.
        let mut p = RawPlan::empty(Region::R3);
        p.push(turn(phi));
        p.push(go(d));
        p.push(turn(theta - phi));
        return p;
    }
    // R4: the interior stationary point of the GTGT family, sin²(ψ/2) = Y/(4b).
    let psi = 2.0 * (y / (4.0 * b)).sqrt().min(1.0).asin();
    let g = 2.0 * b * (0.5 * psi).tan();
    let mut p = RawPlan::empty(Region::R4);
    p.push(go(x - g * psi.cos()));
    p.push(turn(psi));
    p.push(go(g));
    p.push(turn(theta - psi));
    p
}

/// The optimal plan to the goal `(x, y, θ)` (start frame, finite values) for half axle `b > 0`
/// and wheel speed 1: the reduction of PLANNER.md §4, the synthesis of §5, and the map back.
/// Zero-length segments are dropped and every turn is wrapped to `(−π, π]`.
pub(super) fn solve(x: f64, y: f64, theta: f64, b: f64) -> RawPlan {
    let mut theta = wrap_angle(theta);
    let mut y = y;
    let flip = theta < 0.0;
    if flip {
        y = -y;
        theta = -theta;
    }
    let (s, c) = (0.5 * theta).sin_cos();
    let mut u = c * x + s * y;
    let mut v = -s * x + c * y;
    let neg = u < 0.0;
    if neg {
        u = -u;
        v = -v;
    }
    let rev = v < 0.0;
    // |·| also clears signed zeros.
    let u = u.abs();
    let v = v.abs();
    let cx = c * u - s * v;
    let cy = s * u + c * v;

    let raw = canonical(cx, cy, theta, b);
    let mut out = RawPlan::empty(raw.region);
    let n = raw.len;
    for i in 0..n {
        let seg = if rev {
            raw.segs[n - 1 - i]
        } else {
            raw.segs[i]
        };
        let seg = match seg {
            Segment::Turn { angle_rad } => {
                let a = if flip { -angle_rad } else { angle_rad };
                turn(wrap_angle(a))
            }
            Segment::Go { distance_m } => go(if neg { -distance_m } else { distance_m }),
        };
        if !seg.is_zero() {
            out.push(seg);
        }
    }
    out
}

/// The region of the canonical image of a goal, without building the plan's map back.
pub(super) fn region(x: f64, y: f64, theta: f64, b: f64) -> Region {
    solve(x, y, theta, b).region
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn time(p: &RawPlan, b: f64) -> f64 {
        p.segments()
            .iter()
            .map(|s| match *s {
                Segment::Turn { angle_rad } => b * angle_rad.abs(),
                Segment::Go { distance_m } => distance_m.abs(),
            })
            .sum()
    }

    #[test]
    fn worked_examples_of_the_spec() {
        // PLANNER.md §5 "Worked examples", b = 1.
        let cases = [
            ((1.0, 1.0, FRAC_PI_2), Region::R1, 2.985010),
            ((-0.5, 1.5, FRAC_PI_2), Region::R2, 3.570796),
            ((0.0, 3.0, 0.0), Region::R3, 6.141593),
            ((0.3, 0.4, 0.2), Region::R4, 1.987002),
            ((0.5, -1.5, FRAC_PI_2), Region::R2, 3.570796),
        ];
        for ((x, y, t), r, want) in cases {
            let p = solve(x, y, t, 1.0);
            assert_eq!(p.region, r, "goal {x},{y},{t}");
            assert!((time(&p, 1.0) - want).abs() < 1e-6, "goal {x},{y},{t}");
        }
    }

    #[test]
    fn reversed_heading_is_r1() {
        let p = solve(-3.0, 0.2, PI, 0.5);
        assert_eq!(p.region, Region::R1);
    }

    #[test]
    fn tiny_r4_does_not_divide_by_zero() {
        // PLANNER.md §6.3: acos(1 − Y/2b) rounds to 0 here.
        let p = solve(1e-9, 1e-17, 1e-12, 1.0);
        assert!(p.segments().iter().all(|s| s.amount().is_finite()));
    }
}
