//! Order statistics of a sample: the percentile by linear interpolation between closest ranks
//! (Hyndman and Fan's type 7, the default of NumPy, R and spreadsheets' `PERCENTILE.INC`), and
//! the empirical CDF the plots draw.
//!
//! For the sample sorted ascending, x_0 <= ... <= x_(n-1), the p-quantile (0 <= p <= 1) is
//!
//! ```text
//! h = (n - 1) p,   Q(p) = x_floor(h) + (h - floor(h)) (x_(floor(h)+1) - x_floor(h))
//! ```
//!
//! so Q(0) is the minimum, Q(1) the maximum and Q(0.5) the usual median (the middle value, or
//! the mean of the two middle values). Example: for 1, 2, 3, 4, 5 the 0.95-quantile has
//! h = 3.8 and is 4 + 0.8 (5 - 4) = 4.8.

/// Median, 95th percentile and maximum of one figure over the runs of a group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Runs that had the figure.
    pub count: usize,
    /// Q(0.5).
    pub median: f64,
    /// Q(0.95).
    pub p95: f64,
    /// The largest value.
    pub max: f64,
}

impl Spread {
    /// The spread of `values` (any order); `None` for an empty sample. Values must be finite
    /// (JSON cannot hold anything else).
    pub fn of(values: &[f64]) -> Option<Self> {
        let sorted = sorted(values);
        Some(Self {
            count: sorted.len(),
            median: quantile_sorted(&sorted, 0.5)?,
            p95: quantile_sorted(&sorted, 0.95)?,
            max: *sorted.last()?,
        })
    }
}

/// The values sorted ascending (total order, so the sort never panics).
pub fn sorted(values: &[f64]) -> Vec<f64> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted
}

/// The p-quantile of an ascending sample (type 7, see the module doc); `None` when the sample is
/// empty. `p` is clamped to 0..=1.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let h = last as f64 * p.clamp(0.0, 1.0);
    let below = (h.floor() as usize).min(last);
    let above = (below + 1).min(last);
    let fraction = h - below as f64;
    Some(sorted[below] + fraction * (sorted[above] - sorted[below]))
}

/// The empirical CDF of an ascending sample as the corners of its staircase: (x, share of values
/// <= x), starting at share 0 at the smallest value and reaching 1 at the largest.
pub fn cdf_steps(sorted: &[f64]) -> Vec<(f64, f64)> {
    let n = sorted.len() as f64;
    let mut steps = Vec::with_capacity(2 * sorted.len());
    for (i, &x) in sorted.iter().enumerate() {
        steps.push((x, i as f64 / n));
        steps.push((x, (i + 1) as f64 / n));
    }
    steps
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(values: &[f64], p: f64) -> f64 {
        quantile_sorted(&sorted(values), p).unwrap()
    }

    #[test]
    fn quantiles_of_one_to_five_by_hand() {
        let x = [5.0, 3.0, 1.0, 4.0, 2.0];
        // h = 4 p: 0 -> x0, 0.25 -> x1, 0.5 -> x2, 0.95 -> h 3.8, 1 -> x4.
        assert_eq!(q(&x, 0.0), 1.0);
        assert_eq!(q(&x, 0.25), 2.0);
        assert_eq!(q(&x, 0.5), 3.0);
        assert!((q(&x, 0.95) - 4.8).abs() < 1e-12);
        assert_eq!(q(&x, 1.0), 5.0);
    }

    #[test]
    fn median_of_an_even_sample_is_the_mean_of_the_middle_two() {
        assert!((q(&[0.1, 0.4, 0.2, 0.3], 0.5) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn p95_of_twenty_values_by_hand() {
        // 1..=20: h = 19 * 0.95 = 18.05, Q = 19 + 0.05 * (20 - 19) = 19.05.
        let x: Vec<f64> = (1..=20).map(f64::from).collect();
        let spread = Spread::of(&x).unwrap();
        assert!((spread.p95 - 19.05).abs() < 1e-9);
        assert!((spread.median - 10.5).abs() < 1e-12);
        assert_eq!(spread.max, 20.0);
        assert_eq!(spread.count, 20);
    }

    #[test]
    fn p95_with_an_outlier_by_hand() {
        // Sorted: 0.1 0.2 0.2 0.3 0.9 1.7; h = 5 * 0.95 = 4.75, Q = 0.9 + 0.75 * 0.8 = 1.5.
        let spread = Spread::of(&[0.2, 1.7, 0.1, 0.9, 0.3, 0.2]).unwrap();
        assert!((spread.p95 - 1.5).abs() < 1e-12);
        assert!((spread.median - 0.25).abs() < 1e-12);
        assert_eq!(spread.max, 1.7);
    }

    #[test]
    fn one_value_is_every_quantile_and_none_is_none() {
        let spread = Spread::of(&[0.42]).unwrap();
        assert_eq!((spread.median, spread.p95, spread.max), (0.42, 0.42, 0.42));
        assert_eq!(Spread::of(&[]), None);
        assert_eq!(quantile_sorted(&[], 0.5), None);
    }

    #[test]
    fn cdf_steps_climb_by_one_over_n() {
        assert_eq!(
            cdf_steps(&[1.0, 2.0]),
            vec![(1.0, 0.0), (1.0, 0.5), (2.0, 0.5), (2.0, 1.0)]
        );
    }
}
