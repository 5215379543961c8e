//! The closed-form maximum-likelihood fit of a model's θ = [σ², K, ε0] ([`Theta`]) from
//! sufficient statistics, with the rules for degenerate segments ([`FitSettings`]; the module
//! docs give them).

use serde::{Deserialize, Serialize};

use super::SufficientStats;

/// θ = [σ², K, ε0] of a model: ε̇ = −K(ε − ε0) + N(0, σ²).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Theta {
    /// σ², the residual variance of ε̇ (per probe², ε units²).
    pub sigma2: f64,
    /// K, the rate per probe at which ε approaches ε0 (dimensionless; negative = diverging).
    pub k: f64,
    /// ε0, the equilibrium residual.
    pub epsilon0: f64,
}

impl Theta {
    /// The predicted ε̇ at `epsilon`.
    pub fn predict(&self, epsilon: f64) -> f64 {
        -self.k * (epsilon - self.epsilon0)
    }
}

/// The rules of the closed-form fit (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FitSettings {
    /// Fewest finite (ε, ε̇) observations a segment needs to get a model (default 3).
    pub min_observations: u64,
    /// The floor on σ² (default 1e-6).
    pub sigma2_floor: f64,
    /// Below this S_εε / n, ε did not vary and K = 0 (default 1e-12).
    pub epsilon_var_min: f64,
    /// A fitted |K| below this is taken as K = 0 (default 1e-6).
    pub k_min: f64,
    /// The floor on L, a controller's ε range (default 0.01).
    pub l_floor: f64,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            min_observations: 3,
            sigma2_floor: 1e-6,
            epsilon_var_min: 1e-12,
            k_min: 1e-6,
            l_floor: 1e-2,
        }
    }
}

impl FitSettings {
    /// The settings with another minimum number of observations.
    pub fn with_min_observations(mut self, n: u64) -> Self {
        self.min_observations = n;
        self
    }

    /// The settings with another floor on σ².
    pub fn with_sigma2_floor(mut self, floor: f64) -> Self {
        self.sigma2_floor = floor;
        self
    }

    /// The maximum-likelihood θ of observations with statistics `stats` (module docs), or `None`
    /// when there are too few of them.
    pub fn fit(&self, stats: &SufficientStats) -> Option<Theta> {
        if stats.n < self.min_observations.max(1) {
            return None;
        }
        let n = stats.n as f64;
        let flat = stats.sxx / n <= self.epsilon_var_min;
        let slope = if flat { 0.0 } else { stats.sxy / stats.sxx };
        let mut theta = if flat || slope.abs() < self.k_min {
            Theta {
                sigma2: 0.0,
                k: 0.0,
                epsilon0: stats.mean_epsilon,
            }
        } else {
            let intercept = stats.mean_epsilon_dot - slope * stats.mean_epsilon;
            Theta {
                sigma2: 0.0,
                k: -slope,
                epsilon0: intercept / -slope,
            }
        };
        theta.sigma2 = (stats.rss(&theta) / n).max(self.sigma2_floor);
        Some(theta)
    }
}
