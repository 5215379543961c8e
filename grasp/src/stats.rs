//! The uncertainty every claim carries (docs/design.md §5): Wilson intervals for fractions of
//! independent trials (and, with the mean in place of the fraction, for mean scores, at an
//! integer or an effective sample size), McNemar's exact test and Newcombe's interval for two
//! policies on the same objects.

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
    wilson_bounded(successes as Real / n as Real, n, z)
}

/// The name of [`wilson_bounded`], for `ci_method` keys.
pub const WILSON_BOUNDED: &str = "wilson_bounded";

/// A 95%-style interval for the mean of `n` values in [0, 1] with sample mean `mean`: the Wilson
/// score interval with the mean in place of the fraction. A value in [0, 1] with mean μ has
/// variance at most μ(1 − μ), the variance of a fraction, so the interval is at least as wide
/// as the one the values' own variance would give, and stays honest at small n (at n = 1 it is
/// the Wilson interval of one trial, never a point); (0, 1) when `n` is 0 or `mean` is not
/// finite.
pub fn wilson_bounded(mean: Real, n: u64, z: Real) -> (Real, Real) {
    wilson_effective(mean, n as Real, z)
}

/// [`wilson_bounded`] at a real-valued effective sample size `n` (Kish's, for a weighted
/// mean); (0, 1) when `n` is not positive or `mean` is not finite.
pub fn wilson_effective(mean: Real, n: Real, z: Real) -> (Real, Real) {
    if n.is_nan() || n <= 0.0 || !mean.is_finite() {
        return (0.0, 1.0);
    }
    let n_f = n;
    let p = mean.clamp(0.0, 1.0);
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

/// The name of [`paired_difference_ci`]'s interval, for `ci_method` keys.
pub const NEWCOMBE_PAIRED: &str = "newcombe_paired";

/// The interval of the difference p₁ − p₂ of two success fractions measured **on the same
/// objects** (two policies on the shared evaluation objects), at normal quantile `z`:
/// Newcombe's hybrid score interval for paired proportions ("square and add", Newcombe 1998,
/// Statistics in Medicine 17:2635, method 10).
///
/// The counts are the paired 2×2 table: `both` objects where both succeeded, `first_only` where
/// only the first did, `second_only` where only the second did, `neither`. With n their sum,
/// p₁ = (both + first_only)/n, p₂ = (both + second_only)/n, D = p₁ − p₂ and (lᵢ, uᵢ) the Wilson
/// intervals of pᵢ, the interval is
///
/// ```text
///     D − √((p₁ − l₁)² − 2φ(p₁ − l₁)(u₂ − p₂) + (u₂ − p₂)²),
///     D + √((p₂ − l₂)² − 2φ(p₂ − l₂)(u₁ − p₁) + (u₁ − p₁)²)
/// ```
///
/// where φ is the correlation of the pairs with Newcombe's continuity correction: with
/// A = both·neither − first_only·second_only, φ = (A − n/2)/√(margins) when A > n/2, 0 when
/// 0 ≤ A ≤ n/2, A/√(margins) when A < 0, and 0 when a margin is empty. Unlike the Wald interval
/// it stays inside [−1, 1] and keeps its coverage near 0 and 1, where the fractions of a good
/// policy live. n = 0 gives (−1, 1).
pub fn paired_difference_ci(
    both: u64,
    first_only: u64,
    second_only: u64,
    neither: u64,
    z: Real,
) -> (Real, Real) {
    let n = both + first_only + second_only + neither;
    if n == 0 {
        return (-1.0, 1.0);
    }
    let n_f = n as Real;
    let (s1, s2) = (both + first_only, both + second_only);
    let (p1, p2) = (s1 as Real / n_f, s2 as Real / n_f);
    let d = p1 - p2;
    let (l1, u1) = wilson(s1, n, z);
    let (l2, u2) = wilson(s2, n, z);
    let margins = [s1, n - s1, s2, n - s2];
    let phi = if margins.contains(&0) {
        0.0
    } else {
        let product: Real = margins.iter().map(|&m| m as Real).product();
        let a = both as Real * neither as Real - first_only as Real * second_only as Real;
        if a > n_f / 2.0 {
            (a - n_f / 2.0) / product.sqrt()
        } else if a >= 0.0 {
            0.0
        } else {
            a / product.sqrt()
        }
    };
    let half = |x: Real, y: Real| (x * x - 2.0 * phi * x * y + y * y).max(0.0).sqrt();
    let lo = d - half(p1 - l1, u2 - p2);
    let hi = d + half(p2 - l2, u1 - p1);
    (lo.max(-1.0), hi.min(1.0))
}

/// Fraction of `scores` above `threshold` (NaN for none: a fraction of nothing is undefined,
/// `null` in JSON, not 0).
pub fn frac_above(scores: &[Real], threshold: Real) -> Real {
    if scores.is_empty() {
        return Real::NAN;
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
/// the mean score (the JSON shape of docs/design.md §5 and §7).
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
            frac_above_ci: if n == 0 {
                (Real::NAN, Real::NAN)
            } else {
                wilson(good, n, Z95)
            },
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
        TrialsSummary::of_scores(
            records
                .iter()
                .map(|r| (r.object.label.as_str(), r.outcome.score)),
        )
    }

    /// The summary of (object label, score) pairs, overall and by label: what [`Self::of`]
    /// needs of each record, for a caller that does not keep its records.
    pub fn of_scores<'a>(scores: impl IntoIterator<Item = (&'a str, Real)>) -> TrialsSummary {
        let mut all = Vec::new();
        let mut by_label: BTreeMap<String, Vec<Real>> = BTreeMap::new();
        for (label, score) in scores {
            all.push(score);
            match by_label.get_mut(label) {
                Some(v) => v.push(score),
                None => {
                    by_label.insert(label.to_owned(), vec![score]);
                }
            }
        }
        let scores = all;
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

    /// Scores like a policy's (30% failures at 0, the rest between 0.8 and 1): over 2000
    /// seeded samples of n scores, [`wilson_bounded`] covers the true mean (0.7 · 0.9 = 0.63) in
    /// at least 94% of them at every n. (The percentile bootstrap replay used before issue 13
    /// covered under 90% at n ≤ 5, and a single trial's interval was a point.)
    #[test]
    fn the_bounded_wilson_interval_of_a_mean_is_honest_at_small_n() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let truth = 0.7 * 0.9;
        for n in [1usize, 2, 5, 10, 30, 100] {
            let mut covered = 0;
            for _ in 0..2000 {
                let scores: Vec<Real> = (0..n)
                    .map(|_| {
                        if rng.random_bool(0.3) {
                            0.0
                        } else {
                            rng.random_range(0.8..1.0)
                        }
                    })
                    .collect();
                let (lo, hi) = wilson_bounded(mean(&scores), n as u64, Z95);
                covered += usize::from(lo <= truth && truth <= hi);
            }
            let coverage = covered as Real / 2000.0;
            assert!(coverage >= 0.94, "n = {n}: coverage {coverage}");
        }
        assert_eq!(wilson_bounded(Real::NAN, 3, Z95), (0.0, 1.0));
        assert_eq!(wilson_bounded(0.5, 0, Z95), (0.0, 1.0));
        let (lo, hi) = wilson_bounded(1.0, 1, Z95);
        assert!(lo < 0.25 && hi == 1.0, "one perfect trial: {lo}–{hi}");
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
    fn paired_difference_matches_a_worked_example() {
        // Fagerland, Lydersen & Laake (2017), Statistical Analysis of Contingency Tables, ch. 8:
        // complete response before and after consolidation therapy (Cavo et al., 2012),
        // [[59, 6], [16, 80]]: −0.0621 (95% CI −0.1186 to −0.0046), as their R package's tests
        // print it.
        let (lo, hi) = paired_difference_ci(59, 6, 16, 80, Z95);
        assert!(
            (lo - -0.1186).abs() < 5e-5 && (hi - -0.0046).abs() < 5e-5,
            "{lo} {hi}"
        );
        // Swapping the two policies negates the interval.
        let (lo2, hi2) = paired_difference_ci(59, 16, 6, 80, Z95);
        assert!((lo2 + hi).abs() < 1e-12 && (hi2 + lo).abs() < 1e-12);
        assert_eq!(paired_difference_ci(0, 0, 0, 0, Z95), (-1.0, 1.0));
        // All agree, all succeed: the difference is 0 and the interval straddles it.
        let (lo, hi) = paired_difference_ci(50, 0, 0, 0, Z95);
        assert!(lo < 0.0 && hi > 0.0 && lo >= -1.0 && hi <= 1.0, "{lo} {hi}");
    }

    #[test]
    fn paired_difference_covers_about_95_percent() {
        // Pairs drawn with P(both) = 0.55, P(first only) = 0.3, P(second only) = 0.05: the true
        // difference is 0.25. 2000 replicates of 200 pairs; Newcombe's interval is known to be
        // close to nominal (slightly conservative) here.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut covered, reps) = (0, 2000);
        for _ in 0..reps {
            let mut c = [0u64; 4];
            for _ in 0..200 {
                let u: Real = rng.random();
                let cell = if u < 0.55 {
                    0
                } else if u < 0.85 {
                    1
                } else if u < 0.9 {
                    2
                } else {
                    3
                };
                c[cell] += 1;
            }
            let (lo, hi) = paired_difference_ci(c[0], c[1], c[2], c[3], Z95);
            covered += usize::from(lo <= 0.25 && 0.25 <= hi);
        }
        let coverage = covered as Real / reps as Real;
        assert!((0.93..=0.975).contains(&coverage), "{coverage}");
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
    fn fractions_count_strictly_above() {
        assert_eq!(frac_above(&[0.8, 0.81, 0.5, 1.0], 0.8), 0.5);
    }

    /// Issue 17.18: `simulate --trials 0` printed `frac_above_0.8: 0.0`; a fraction (and its
    /// interval) of no trials is undefined: `null` in the JSON, like the mean.
    #[test]
    fn finding_18_a_fraction_of_no_trials_is_null() {
        assert!(frac_above(&[], 0.8).is_nan());
        let v = serde_json::to_value(ScoreSummary::of(&[])).unwrap();
        assert!(v["frac_above_0.8"].is_null(), "{v}");
        assert!(v["frac_above_0.8_ci"][0].is_null(), "{v}");
        assert!(v["mean_score"].is_null(), "{v}");
        assert_eq!(v["trials"], 0);
    }
}
