//! Circle fits on small point sets (no allocation): the known-radius fit for the landmark's
//! centre (Levenberg–Marquardt on the centre only), and the algebraic free-radius fit (Kåsa)
//! used to tell cylinders of other diameters apart.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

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
