//! Descriptive statistics of a sample, as the report tables and box plots show them.

use serde::{Deserialize, Serialize};

/// Count, mean, standard deviation and percentiles of a sample.
///
/// `std` is the population standard deviation (divides by n, numpy's default); percentiles
/// interpolate linearly between order statistics (numpy's default `linear` method).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Describe {
    /// Number of values.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// 5th percentile.
    pub p5: f64,
    /// 25th percentile.
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// 75th percentile.
    pub q3: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest value.
    pub max: f64,
}

impl Describe {
    /// Describes `values` (NaN everywhere for an empty sample).
    #[must_use]
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            let nan = f64::NAN;
            return Self {
                n: 0,
                mean: nan,
                std: nan,
                min: nan,
                p5: nan,
                q1: nan,
                median: nan,
                q3: nan,
                p95: nan,
                max: nan,
            };
        }
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        Self {
            n,
            mean,
            std: var.sqrt(),
            min: sorted[0],
            p5: percentile(&sorted, 0.05),
            q1: percentile(&sorted, 0.25),
            median: percentile(&sorted, 0.5),
            q3: percentile(&sorted, 0.75),
            p95: percentile(&sorted, 0.95),
            max: sorted[n - 1],
        }
    }
}

/// The `p`-quantile (`p` in [0, 1]) of an ascending, non-empty slice, linearly interpolated.
#[must_use]
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    let pos = p.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_numpy_on_a_small_sample() {
        // numpy: np.percentile([3, 1, 4, 1, 5], [25, 50, 75]) = [1, 3, 4]; np.std = 1.6
        let d = Describe::of(&[3.0, 1.0, 4.0, 1.0, 5.0]);
        assert_eq!(d.n, 5);
        assert!((d.mean - 2.8).abs() < 1e-12);
        assert!((d.std - 1.6).abs() < 1e-12);
        assert_eq!((d.q1, d.median, d.q3), (1.0, 3.0, 4.0));
        assert_eq!((d.min, d.max), (1.0, 5.0));
        // np.percentile([1, 2, 3, 4], 25) = 1.75 (interpolated)
        let e = Describe::of(&[4.0, 2.0, 1.0, 3.0]);
        assert!((e.q1 - 1.75).abs() < 1e-12);
        assert!((e.median - 2.5).abs() < 1e-12);
        assert!(Describe::of(&[]).mean.is_nan());
    }
}
