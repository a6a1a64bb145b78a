//! Aggregates over training seeds as RL results are reported (Agarwal et al. 2021,
//! "Deep reinforcement learning at the edge of the statistical precipice", the rliable
//! library): the mean over seeds, the interquartile mean, and a percentile interval
//! from a stratified bootstrap over seeds and their episodes.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Resamples of [`bootstrap_interval`].
pub const BOOTSTRAP_RESAMPLES: usize = 2000;

/// Seed of [`bootstrap_interval`]'s draws: fixed, so that tables are reproducible.
pub const BOOTSTRAP_SEED: u64 = 0x7ab1e3;

/// The arithmetic mean (NaN for no values).
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        f64::NAN
    } else {
        xs.iter().sum::<f64>() / xs.len() as f64
    }
}

/// The interquartile mean: the mean of the values left after dropping
/// `floor(n / 4)` from each end of the sorted values (as rliable, through
/// `scipy.stats.trim_mean(x, 0.25)`); NaN for no values.
pub fn iqm(xs: &[f64]) -> f64 {
    let mut v: Vec<f64> = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    mean(&v[cut..v.len() - cut])
}

/// The `q` quantile of sorted values, interpolated linearly between order statistics
/// (position `q (n - 1)`, numpy's default); NaN for no values.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (i, f) = (h.floor() as usize, h - h.floor());
    match sorted.get(i + 1) {
        Some(next) => sorted[i] + f * (next - sorted[i]),
        None => sorted[i],
    }
}

/// A 95 % percentile interval of the mean over seeds of each seed's success rate, by
/// a stratified bootstrap: each of [`BOOTSTRAP_RESAMPLES`] resamples draws the seeds
/// with replacement and, within each drawn seed, its episodes with replacement (the
/// episodes are the strata of a seed, the seeds the runs). `seeds[k]` holds seed
/// `k`'s episode outcomes. `(NaN, NaN)` without seeds or episodes.
pub fn bootstrap_interval(seeds: &[Vec<bool>]) -> (f64, f64) {
    if seeds.is_empty() || seeds.iter().any(Vec::is_empty) {
        return (f64::NAN, f64::NAN);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let n = seeds.len();
    let mut means: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            let total: f64 = (0..n)
                .map(|_| {
                    let episodes = &seeds[rng.random_range(0..n)];
                    let m = episodes.len();
                    let hits = (0..m).filter(|_| episodes[rng.random_range(0..m)]).count();
                    hits as f64 / m as f64
                })
                .sum();
            total / n as f64
        })
        .collect();
    means.sort_by(f64::total_cmp);
    (
        quantile_sorted(&means, 0.025),
        quantile_sorted(&means, 0.975),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interquartile_mean_drops_a_quarter_at_each_end() {
        // Five seeds: one dropped at each end, the mean of 0.5, 0.6 and 0.9.
        let x = [0.9, 0.1, 1.0, 0.5, 0.6];
        assert!((iqm(&x) - 2.0 / 3.0).abs() < 1e-12);
        // Eight: two at each end.
        let y = [8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0];
        assert!((iqm(&y) - 4.5).abs() < 1e-12);
        // Three: nothing dropped.
        assert!((iqm(&[1.0, 2.0, 6.0]) - 3.0).abs() < 1e-12);
        assert!((mean(&x) - 0.62).abs() < 1e-12);
    }

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile_sorted(&v, 0.5), 2.0);
        assert_eq!(quantile_sorted(&v, 0.1), 0.4);
        assert_eq!(quantile_sorted(&v, 1.0), 4.0);
    }

    /// Hand-computed cases. One seed that always succeeds: every resample is 1. Two
    /// seeds, one always succeeding and one always failing: a resample's mean is 1, 0.5
    /// or 0 with probabilities 1/4, 1/2, 1/4, so the 2.5 % and 97.5 % quantiles of 2000
    /// resamples are 0 and 1 (about 500 of each extreme, far more than the 50 needed).
    /// Ten seeds, each with 2 episodes, one success: the interval is within the range
    /// of the means and holds 0.5; more episodes per seed narrow it.
    #[test]
    fn the_bootstrap_interval_matches_hand_computed_cases() {
        assert_eq!(bootstrap_interval(&[vec![true; 100]]), (1.0, 1.0));
        assert_eq!(
            bootstrap_interval(&[vec![true; 100], vec![false; 100]]),
            (0.0, 1.0)
        );
        let few: Vec<Vec<bool>> = (0..10).map(|_| vec![true, false]).collect();
        let (lo, hi) = bootstrap_interval(&few);
        assert!(lo < 0.5 && 0.5 < hi && lo >= 0.0 && hi <= 1.0, "{lo} {hi}");
        let many: Vec<Vec<bool>> = (0..10)
            .map(|_| (0..100).map(|e| e % 2 == 0).collect())
            .collect();
        let (lo2, hi2) = bootstrap_interval(&many);
        assert!(
            lo2 > lo && hi2 < hi && lo2 < 0.5 && 0.5 < hi2,
            "{lo2} {hi2}"
        );
        assert!(bootstrap_interval(&[]).0.is_nan());
    }
}
