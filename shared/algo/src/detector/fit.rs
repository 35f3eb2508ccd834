//! Circle fits on small point sets (no allocation): the known-radius fit for the landmark's
//! centre (Levenberg–Marquardt on the centre only), and the algebraic free-radius fit (Kåsa)
//! used to tell cylinders of other diameters apart.

use nalgebra::{Matrix3, Vector3};

/// Result of [`fit_known_radius`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleFit {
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
pub fn fit_known_radius(points: &[(f64, f64)], r: f64, init: (f64, f64)) -> Option<CircleFit> {
    fit_known_radius_weighted(points, None, r, init)
}

/// [`fit_known_radius`] with a weight per point (`Σ w (‖p − c‖ − r)²`; `None`: all 1). The
/// returned `rms_m` is the unweighted RMS.
pub fn fit_known_radius_weighted(
    points: &[(f64, f64)],
    weights: Option<&[f64]>,
    r: f64,
    init: (f64, f64),
) -> Option<CircleFit> {
    let (cx, cy, cost, iterations) = lm_centre(points, weights, r, init)?;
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
        iterations,
    })
}

/// The centre of [`fit_known_radius_weighted`] alone (the detector's fits: no RMS pass).
pub(crate) fn fit_centre(
    points: &[(f64, f64)],
    weights: Option<&[f64]>,
    r: f64,
    init: (f64, f64),
) -> Option<(f64, f64)> {
    lm_centre(points, weights, r, init).map(|(cx, cy, _, _)| (cx, cy))
}

/// The normal equations of `Σ w (‖p − c‖ − r)²` at one centre: `Σ w u uᵀ` (`axx, axy, ayy`),
/// `Σ w e u` (`gx, gy`) and the cost `Σ w e²`, with `e = ‖p − c‖ − r`, `u = (p − c)/‖p − c‖`.
#[derive(Debug, Clone, Copy, Default)]
struct Normal {
    axx: f64,
    axy: f64,
    ayy: f64,
    gx: f64,
    gy: f64,
    cost: f64,
}

/// Accumulates the points `p` (two at a time, in two lanes, so that the square roots and
/// divisions of both go through the vector unit together) with weights `w` into the lanes of
/// `acc` (`[Σ w ux², Σ w ux uy, Σ w uy², Σ w e ux, Σ w e uy, Σ w e²]`). A point at the centre
/// (‖p − c‖ < 1e-12) contributes nothing.
// `!(d < 1e-12)`: a NaN distance is not skipped (as in the scalar loop it replaced).
#[allow(clippy::neg_cmp_op_on_partial_ord)]
#[inline(always)]
fn accumulate2(acc: &mut [[f64; 2]; 6], p: [(f64, f64); 2], w: [f64; 2], c: (f64, f64), r: f64) {
    let dx = [p[0].0 - c.0, p[1].0 - c.0];
    let dy = [p[0].1 - c.1, p[1].1 - c.1];
    let d = [
        (dx[0] * dx[0] + dy[0] * dy[0]).sqrt(),
        (dx[1] * dx[1] + dy[1] * dy[1]).sqrt(),
    ];
    let far = [!(d[0] < 1e-12), !(d[1] < 1e-12)];
    let w = [
        if far[0] { w[0] } else { 0.0 },
        if far[1] { w[1] } else { 0.0 },
    ];
    let inv = [
        1.0 / if far[0] { d[0] } else { 1.0 },
        1.0 / if far[1] { d[1] } else { 1.0 },
    ];
    for l in 0..2 {
        let e = d[l] - r;
        let (ux, uy) = (dx[l] * inv[l], dy[l] * inv[l]);
        acc[0][l] += w[l] * ux * ux;
        acc[1][l] += w[l] * ux * uy;
        acc[2][l] += w[l] * uy * uy;
        acc[3][l] += w[l] * e * ux;
        acc[4][l] += w[l] * e * uy;
        acc[5][l] += w[l] * e * e;
    }
}

/// One pass over the points: the [`Normal`] equations at `c`.
fn normal(points: &[(f64, f64)], weights: Option<&[f64]>, c: (f64, f64), r: f64) -> Normal {
    let mut acc = [[0.0f64; 2]; 6];
    let pairs = points.chunks_exact(2);
    let last = pairs.remainder().first().copied();
    match weights {
        Some(ws) => {
            for (p, w) in pairs.zip(ws.chunks_exact(2)) {
                accumulate2(&mut acc, [p[0], p[1]], [w[0], w[1]], c, r);
            }
            if let (Some(p), Some(&w)) = (last, ws.last()) {
                accumulate2(&mut acc, [p, p], [w, 0.0], c, r);
            }
        }
        None => {
            for p in pairs {
                accumulate2(&mut acc, [p[0], p[1]], [1.0, 1.0], c, r);
            }
            if let Some(p) = last {
                accumulate2(&mut acc, [p, p], [1.0, 0.0], c, r);
            }
        }
    }
    let s = |k: usize| acc[k][0] + acc[k][1];
    Normal {
        axx: s(0),
        axy: s(1),
        ayy: s(2),
        gx: s(3),
        gy: s(4),
        cost: s(5),
    }
}

/// The Levenberg–Marquardt iteration of [`fit_known_radius_weighted`]: `(cx, cy, cost,
/// iterations)`. The 2 × 2 algebra is written out (the same operations as `nalgebra`'s inverse
/// and product).
fn lm_centre(
    points: &[(f64, f64)],
    weights: Option<&[f64]>,
    r: f64,
    init: (f64, f64),
) -> Option<(f64, f64, f64, u32)> {
    if points.len() < 2 || weights.is_some_and(|w| w.len() != points.len()) {
        return None;
    }
    let (mut cx, mut cy) = init;
    let mut a = normal(points, weights, (cx, cy), r);
    let mut lambda = 1e-6;
    let mut it = 0;
    while it < 12 {
        it += 1;
        let trace = (a.axx + a.ayy).max(1e-12);
        // (A + λ·tr(A)·I)⁻¹ g.
        let (m11, m12, m21, m22) = (a.axx + lambda * trace, a.axy, a.axy, a.ayy + lambda * trace);
        let det = m11 * m22 - m21 * m12;
        if det == 0.0 {
            return None;
        }
        let (i11, i12, i21, i22) = (m22 / det, -m12 / det, -m21 / det, m11 / det);
        let (mut sx, mut sy) = (i11 * a.gx + i12 * a.gy, i21 * a.gx + i22 * a.gy);
        let mut norm = (sx * sx + sy * sy).sqrt();
        if norm > 0.5 * r {
            let k = 0.5 * r / norm;
            (sx, sy) = (sx * k, sy * k);
            norm = (sx * sx + sy * sy).sqrt();
        }
        let (nx, ny) = (cx + sx, cy + sy);
        let na = normal(points, weights, (nx, ny), r);
        if na.cost <= a.cost {
            let done = (a.cost - na.cost) <= 1e-8 * a.cost.max(1e-18) || norm < 1e-5;
            (cx, cy, a) = (nx, ny, na);
            lambda = (lambda * 0.3f64).max(1e-9);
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
    Some((cx, cy, a.cost, it))
}

/// The algebraic (Kåsa) circle fit: minimises `Σ (x² + y² + a x + b y + c)²`. Returns the
/// radius, or `None` for fewer than 3 points or a (near-)collinear set.
pub fn fit_free_radius(points: &[(f64, f64)]) -> Option<f64> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn arc(cx: f64, cy: f64, r: f64, a0: f64, a1: f64, n: usize) -> Vec<(f64, f64)> {
        (0..n)
            .map(|i| {
                let a = a0 + (a1 - a0) * i as f64 / (n - 1) as f64;
                (cx + r * a.cos(), cy + r * a.sin())
            })
            .collect()
    }

    #[test]
    fn known_radius_fit_recovers_the_centre_of_an_exact_arc() {
        // The visible half of a cylinder of r = 0.1 at (2, 0.3), seen from the origin.
        let pts = arc(2.0, 0.3, 0.1, 2.0, 4.2, 15);
        let f = fit_known_radius(&pts, 0.1, (1.95, 0.25)).unwrap();
        assert!(
            (f.cx - 2.0).abs() < 1e-9 && (f.cy - 0.3).abs() < 1e-9,
            "{f:?}"
        );
        assert!(f.rms_m < 1e-9);
    }

    #[test]
    fn known_radius_fit_of_a_short_arc_converges_from_the_naive_start() {
        let pts = arc(4.0, 0.0, 0.1, 2.8, 3.5, 4);
        // Naive start: the nearest point pushed back by r along its bearing.
        let f = fit_known_radius(&pts, 0.1, (4.0, 0.02)).unwrap();
        assert!((f.cx - 4.0).abs() < 1e-6 && f.cy.abs() < 1e-6, "{f:?}");
    }

    #[test]
    fn free_radius_fit_recovers_radii_and_rejects_lines() {
        for r in [0.05, 0.1, 0.3] {
            let pts = arc(1.0, -1.0, r, 1.0, 2.5, 12);
            let got = fit_free_radius(&pts).unwrap();
            assert!((got - r).abs() < 1e-9, "{got} vs {r}");
        }
        let line: Vec<(f64, f64)> = (0..10).map(|i| (1.0, i as f64 * 0.01)).collect();
        assert!(fit_free_radius(&line).is_none_or(|r| r > 1e3));
        assert!(fit_known_radius(&line[..1], 0.1, (1.1, 0.0)).is_none());
    }
}
