//! Small statistics over samples: means, mean squared and absolute errors, quantiles.
//!
//! All functions return `NaN` for an empty input instead of panicking, so a degenerate run shows
//! up in a table rather than aborting it.

/// The arithmetic mean.
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// The mean of the squares (the MSE of errors `xs`).
pub fn mse(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64
}

/// The mean of the absolute values (the MAE of errors `xs`).
pub fn mae(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.iter().map(|x| x.abs()).sum::<f64>() / xs.len() as f64
}

/// The maximum (NaN-free input assumed; NaNs are skipped).
pub fn max(xs: &[f64]) -> f64 {
    xs.iter()
        .copied()
        .filter(|x| !x.is_nan())
        .fold(f64::NAN, |m, x| if m.is_nan() || x > m { x } else { m })
}

/// The `q`-quantile (`0 ≤ q ≤ 1`) by linear interpolation between order statistics
/// (NaNs are skipped).
pub fn quantile(xs: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = xs.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    let f = pos - lo as f64;
    v[lo] + (v[hi] - v[lo]) * f
}

/// Median, 90th percentile and maximum of a sample.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Spread {
    /// The median.
    pub median: f64,
    /// The 90th percentile.
    pub p90: f64,
    /// The maximum.
    pub max: f64,
}

impl Spread {
    /// The spread of `xs`.
    pub fn of(xs: &[f64]) -> Self {
        Self {
            median: quantile(xs, 0.5),
            p90: quantile(xs, 0.9),
            max: max(xs),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basic_statistics() {
        let xs = [1.0, -2.0, 3.0, -4.0];
        assert_eq!(mean(&xs), -0.5);
        assert_eq!(mse(&xs), 7.5);
        assert_eq!(mae(&xs), 2.5);
        assert_eq!(max(&xs), 3.0);
        assert!(mean(&[]).is_nan() && mse(&[]).is_nan() && mae(&[]).is_nan());
        assert!(max(&[]).is_nan());
    }

    #[test]
    fn quantiles_interpolate() {
        let xs = [4.0, 1.0, 3.0, 2.0, 5.0];
        assert_eq!(quantile(&xs, 0.5), 3.0);
        assert_eq!(quantile(&xs, 0.0), 1.0);
        assert_eq!(quantile(&xs, 1.0), 5.0);
        assert!((quantile(&xs, 0.9) - 4.6).abs() < 1e-12);
        let s = Spread::of(&xs);
        assert_eq!((s.median, s.max), (3.0, 5.0));
        assert!(quantile(&[], 0.5).is_nan());
    }
}
