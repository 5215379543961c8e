//! The uncertainty every claim carries (DESIGN.md §5): Wilson intervals for fractions of
//! independent trials, McNemar's exact test for two policies on the same objects, and
//! percentile-bootstrap intervals.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::math::Real;
use crate::trial::TrialRecord;

/// z for a two-sided 95% interval.
pub const Z95: Real = 1.959_963_984_540_054;

/// The name of the Wilson score interval, for `ci_method` keys.
pub const WILSON: &str = "wilson";

/// The Wilson score interval of `successes` out of `n` at normal quantile `z`; (0, 1) when
/// `n` is 0.
pub fn wilson(successes: u64, n: u64, z: Real) -> (Real, Real) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let n_f = n as Real;
    let p = successes as Real / n_f;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n_f)) / (1.0 + z2 / n_f);
    let half = z / (1.0 + z2 / n_f) * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Two-sided exact McNemar p-value from the discordant counts: `b` pairs where only the first
/// policy succeeded, `c` where only the second did. Under H0 min(b, c) ~ Binomial(b + c, ½).
pub fn mcnemar_exact(b: u64, c: u64) -> Real {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    let k = b.min(c);
    // P(X ≤ k) for X ~ Bin(n, 1/2), summed in log space for large n.
    let ln_half_n = -(n as Real) * std::f64::consts::LN_2;
    let mut ln_choose = 0.0; // ln C(n, 0)
    let mut tail = 0.0;
    for i in 0..=k {
        if i > 0 {
            ln_choose += ((n - i + 1) as Real).ln() - (i as Real).ln();
        }
        tail += (ln_choose + ln_half_n).exp();
    }
    (2.0 * tail).min(1.0)
}

/// The name of the percentile bootstrap, for `ci_method` keys.
pub const BOOTSTRAP_PERCENTILE: &str = "bootstrap_percentile";

/// The percentile-bootstrap interval of `statistic` over `values` at confidence `level` (0.95
/// for 95%): `resamples` resamples of `values` with replacement, each of the same size, drawn
/// from a ChaCha8 generator seeded with `seed`; the interval runs from the ⌊B·(1 − level)/2⌋-th
/// to the ⌈B·(1 + level)/2⌉-th smallest resampled statistic (1-based order statistics, B =
/// `resamples`). (NaN, NaN) when `values` is empty or `resamples` is 0; NaN statistics (an
/// undefined figure on some resample) sort last.
pub fn bootstrap_percentile(
    values: &[Real],
    statistic: impl Fn(&[Real]) -> Real,
    resamples: usize,
    level: Real,
    seed: u64,
) -> (Real, Real) {
    use rand::{Rng, SeedableRng};
    if values.is_empty() || resamples == 0 {
        return (Real::NAN, Real::NAN);
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut sample = vec![0.0; values.len()];
    let mut stats: Vec<Real> = (0..resamples)
        .map(|_| {
            for s in sample.iter_mut() {
                *s = values[rng.random_range(0..values.len())];
            }
            statistic(&sample)
        })
        .collect();
    stats.sort_by(|a, b| match (a.is_nan(), b.is_nan()) {
        (false, false) => a.total_cmp(b),
        (x, y) => x.cmp(&y),
    });
    let b = resamples as Real;
    let alpha = ((1.0 - level) / 2.0).clamp(0.0, 0.5);
    let lo = ((b * alpha).floor() as usize).clamp(1, resamples);
    let hi = ((b * (1.0 - alpha)).ceil() as usize).clamp(lo, resamples);
    (stats[lo - 1], stats[hi - 1])
}

/// Fraction of `scores` above `threshold` (0 for none).
pub fn frac_above(scores: &[Real], threshold: Real) -> Real {
    if scores.is_empty() {
        return 0.0;
    }
    scores.iter().filter(|&&s| s > threshold).count() as Real / scores.len() as Real
}

/// Mean of `values` (NaN for none).
pub fn mean(values: &[Real]) -> Real {
    values.iter().sum::<Real>() / values.len() as Real
}

/// The score threshold of the paper's headline: a grasp "scores above 0.8".
pub const GOOD_SCORE: Real = 0.8;

/// How a set of independent trials scored: the fraction above 0.8 with its Wilson interval and
/// the mean score (the JSON shape of DESIGN.md §5 and §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoreSummary {
    /// Fraction of trials scoring above 0.8.
    #[serde(rename = "frac_above_0.8")]
    pub frac_above: Real,
    /// Its 95% interval.
    #[serde(rename = "frac_above_0.8_ci")]
    pub frac_above_ci: (Real, Real),
    /// How the interval was computed.
    pub ci_method: String,
    /// Mean score.
    pub mean_score: Real,
    /// Trials counted.
    pub trials: u64,
}

impl ScoreSummary {
    /// The summary of `scores` (NaN scores — not computed — are left out).
    pub fn of(scores: &[Real]) -> ScoreSummary {
        let scores: Vec<Real> = scores.iter().copied().filter(|s| !s.is_nan()).collect();
        let n = scores.len() as u64;
        let good = scores.iter().filter(|&&s| s > GOOD_SCORE).count() as u64;
        ScoreSummary {
            frac_above: frac_above(&scores, GOOD_SCORE),
            frac_above_ci: wilson(good, n, Z95),
            ci_method: WILSON.to_owned(),
            mean_score: if scores.is_empty() {
                Real::NAN
            } else {
                mean(&scores)
            },
            trials: n,
        }
    }
}

/// Overall and per-family summaries of simulated trials (`simulate`'s summary).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialsSummary {
    /// All trials.
    #[serde(flatten)]
    pub overall: ScoreSummary,
    /// By object label.
    pub per_family: BTreeMap<String, ScoreSummary>,
}

impl TrialsSummary {
    /// The summary of `records`' scores, overall and by object label.
    pub fn of(records: &[TrialRecord]) -> TrialsSummary {
        let scores: Vec<Real> = records.iter().map(|r| r.outcome.score).collect();
        let mut by_label: BTreeMap<String, Vec<Real>> = BTreeMap::new();
        for r in records {
            by_label
                .entry(r.object.label.clone())
                .or_default()
                .push(r.outcome.score);
        }
        TrialsSummary {
            overall: ScoreSummary::of(&scores),
            per_family: by_label
                .into_iter()
                .map(|(k, v)| (k, ScoreSummary::of(&v)))
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_a_worked_example() {
        // 81 of 263: (0.2553, 0.3662) (Wilson 1927 / standard tables).
        let (lo, hi) = wilson(81, 263, Z95);
        assert!(
            (lo - 0.2553).abs() < 5e-4 && (hi - 0.3662).abs() < 5e-4,
            "{lo} {hi}"
        );
        assert_eq!(wilson(0, 0, Z95), (0.0, 1.0));
        let (lo, hi) = wilson(10, 10, Z95);
        // All successes: the lower bound is n / (n + z²).
        assert!(
            (hi - 1.0).abs() < 1e-12 && (lo - 10.0 / (10.0 + Z95 * Z95)).abs() < 1e-12,
            "{lo}"
        );
    }

    #[test]
    fn mcnemar_matches_the_binomial() {
        // b = 1, c = 9: 2 * P(X ≤ 1), X ~ Bin(10, ½) = 2 * 11/1024.
        assert!((mcnemar_exact(1, 9) - 22.0 / 1024.0).abs() < 1e-12);
        assert_eq!(mcnemar_exact(5, 5), 1.0);
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        // Large and lopsided: tiny but positive, no underflow to a wrong value.
        let p = mcnemar_exact(3, 200);
        assert!(p > 0.0 && p < 1e-50, "{p}");
    }

    #[test]
    fn summaries_serialize_with_the_contract_keys() {
        let s = ScoreSummary::of(&[0.9, 0.5, Real::NAN, 1.0]);
        assert_eq!(s.trials, 3);
        let v = serde_json::to_value(&s).unwrap();
        assert!((v["frac_above_0.8"].as_f64().unwrap() - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(v["frac_above_0.8_ci"].as_array().unwrap().len(), 2);
        assert_eq!(v["ci_method"], "wilson");
        assert!((v["mean_score"].as_f64().unwrap() - 0.8).abs() < 1e-12);
    }

    #[test]
    fn bootstrap_percentile_brackets_the_mean_like_the_normal_theory() {
        // 400 values 0..399 / 399: sd of the mean = sd / sqrt(n) ≈ 0.289 / 20; the 95%
        // percentile interval of the mean is close to mean ± 1.96 · that.
        let values: Vec<Real> = (0..400).map(|i| i as Real / 399.0).collect();
        let (lo, hi) = bootstrap_percentile(&values, mean, 2000, 0.95, 7);
        let half = Z95 * (1.0 / 12.0 as Real).sqrt() * (400.0 / 399.0 as Real).sqrt() / 20.0;
        assert!((lo - (0.5 - half)).abs() < 0.006, "{lo}");
        assert!((hi - (0.5 + half)).abs() < 0.006, "{hi}");
        // Seeded: the same seed gives the same interval, another seed another one.
        assert_eq!(bootstrap_percentile(&values, mean, 2000, 0.95, 7), (lo, hi));
        assert_ne!(bootstrap_percentile(&values, mean, 2000, 0.95, 8), (lo, hi));
        // Degenerate inputs.
        assert_eq!(bootstrap_percentile(&[0.3], mean, 100, 0.95, 1), (0.3, 0.3));
        assert!(bootstrap_percentile(&[], mean, 100, 0.95, 1).0.is_nan());
        // A fraction of 3 successes in 4 at 99% reaches both ends of what resamples can give.
        let (lo, hi) = bootstrap_percentile(&[1.0, 1.0, 1.0, 0.0], mean, 2000, 0.99, 3);
        assert!(lo <= 0.25 && hi == 1.0, "{lo} {hi}");
    }

    #[test]
    fn fractions_count_strictly_above() {
        assert_eq!(frac_above(&[0.8, 0.81, 0.5, 1.0], 0.8), 0.5);
        assert_eq!(frac_above(&[], 0.8), 0.0);
    }
}
