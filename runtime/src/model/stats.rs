//! The sufficient statistics of a set of (ε, ε̇) observations ([`SufficientStats`]): counts,
//! means, centred sums of squares and products and the ε range — all the fit, the likelihood and
//! the merge test need — pooled exactly when two sets are merged.

use serde::{Deserialize, Serialize};

use super::{Regressor, Theta};

/// Sufficient statistics of a set of (ε, ε̇) observations: everything the fit, the likelihood and
/// the merge need. Centred sums, so that pooling stays accurate (Chan et al.'s parallel update).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SufficientStats {
    /// Number of observations.
    pub n: u64,
    /// mean(ε).
    pub mean_epsilon: f64,
    /// mean(ε̇).
    pub mean_epsilon_dot: f64,
    /// Σ (ε − mean ε)².
    pub sxx: f64,
    /// Σ (ε − mean ε)(ε̇ − mean ε̇).
    pub sxy: f64,
    /// Σ (ε̇ − mean ε̇)².
    pub syy: f64,
    /// The smallest ε.
    pub epsilon_min: f64,
    /// The largest ε.
    pub epsilon_max: f64,
}

impl SufficientStats {
    /// The statistics of the finite pairs of `observations` (`None` when there are none).
    pub fn from_observations(observations: &[(f64, f64)]) -> Option<SufficientStats> {
        SufficientStats::from_regression(observations, Regressor::Current)
    }

    /// The statistics of the finite (ε, ε̇) pairs of `observations` as (x, ε̇) pairs, x the
    /// `regressor` of each: the "ε" of these statistics (its mean, sums and range) is x.
    pub fn from_regression(
        observations: &[(f64, f64)],
        regressor: Regressor,
    ) -> Option<SufficientStats> {
        let finite: Vec<(f64, f64)> = observations
            .iter()
            .copied()
            .filter(|(e, d)| e.is_finite() && d.is_finite())
            .map(|(e, d)| (regressor.of(e, d), d))
            .collect();
        if finite.is_empty() {
            return None;
        }
        let n = finite.len() as f64;
        let mx = finite.iter().map(|p| p.0).sum::<f64>() / n;
        let my = finite.iter().map(|p| p.1).sum::<f64>() / n;
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(x, y) in &finite {
            sxx += (x - mx) * (x - mx);
            sxy += (x - mx) * (y - my);
            syy += (y - my) * (y - my);
            lo = lo.min(x);
            hi = hi.max(x);
        }
        Some(SufficientStats {
            n: finite.len() as u64,
            mean_epsilon: mx,
            mean_epsilon_dot: my,
            sxx,
            sxy,
            syy,
            epsilon_min: lo,
            epsilon_max: hi,
        })
    }

    /// The statistics of the union of two sets of observations.
    pub fn pool(&self, other: &SufficientStats) -> SufficientStats {
        let (na, nb) = (self.n as f64, other.n as f64);
        let n = na + nb;
        let dx = other.mean_epsilon - self.mean_epsilon;
        let dy = other.mean_epsilon_dot - self.mean_epsilon_dot;
        let w = na * nb / n;
        SufficientStats {
            n: self.n + other.n,
            mean_epsilon: self.mean_epsilon + dx * nb / n,
            mean_epsilon_dot: self.mean_epsilon_dot + dy * nb / n,
            sxx: self.sxx + other.sxx + dx * dx * w,
            sxy: self.sxy + other.sxy + dx * dy * w,
            syy: self.syy + other.syy + dy * dy * w,
            epsilon_min: self.epsilon_min.min(other.epsilon_min),
            epsilon_max: self.epsilon_max.max(other.epsilon_max),
        }
    }

    /// Σ (ε̇ − ε̇̂(ε))² of these observations about the line of `theta`.
    pub fn rss(&self, theta: &Theta) -> f64 {
        let b = -theta.k;
        let a = theta.k * theta.epsilon0;
        let n = self.n as f64;
        let offset = self.mean_epsilon_dot - a - b * self.mean_epsilon;
        (self.syy - 2.0 * b * self.sxy + b * b * self.sxx + n * offset * offset).max(0.0)
    }

    /// The Gaussian part of the log-likelihood of these observations under `theta`:
    /// Σⱼ ln N(ε̇ⱼ; −K(εⱼ − ε0), σ²) (the −n ln L of the 1/L factor left out).
    pub fn log_likelihood(&self, theta: &Theta) -> f64 {
        let n = self.n as f64;
        -0.5 * n * (2.0 * std::f64::consts::PI * theta.sigma2).ln()
            - self.rss(theta) / (2.0 * theta.sigma2)
    }
}
