//! The closed-form maximum-likelihood fit of a model's θ = [σ², K, ε0] ([`Theta`]) from
//! sufficient statistics, with the rules for degenerate segments ([`FitSettings`]; the module
//! docs give them).

use serde::{Deserialize, Serialize};

use super::SufficientStats;

/// Which ε a model regresses ε̇ on: its regressor x = ε − w·ε̇, and ε̇ = −K(x − ε0) + N(0, σ²).
///
/// With ε̇ₖ = εₖ − εₖ₋₁, `current` regresses on εₖ (w = 0: the paper's eq. 3 as written),
/// `previous` on εₖ₋₁ (w = 1: the discrete-time dynamics εₖ = εₖ₋₁ − K(εₖ₋₁ − ε0)), `midpoint`
/// on their mean (w = ½). On a noisy plateau εₖ = c + nₖ, `current` finds K = −1 (the noise nₖ on
/// both sides), `previous` K = +1, `midpoint` K = 0 (docs/decisions.md §5). In JSON: "current",
/// "previous", "midpoint".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Regressor {
    /// εₖ.
    #[default]
    Current,
    /// εₖ₋₁ = εₖ − ε̇ₖ.
    Previous,
    /// (εₖ + εₖ₋₁)/2 = εₖ − ε̇ₖ/2.
    Midpoint,
}

impl Regressor {
    /// All three, in order.
    pub const ALL: [Regressor; 3] = [Regressor::Current, Regressor::Previous, Regressor::Midpoint];

    /// w of x = ε − w·ε̇.
    pub fn weight(self) -> f64 {
        match self {
            Regressor::Current => 0.0,
            Regressor::Previous => 1.0,
            Regressor::Midpoint => 0.5,
        }
    }

    /// The regressor x of the observation (ε, ε̇).
    pub fn of(self, epsilon: f64, epsilon_dot: f64) -> f64 {
        epsilon - self.weight() * epsilon_dot
    }

    /// "current", "previous" or "midpoint".
    pub fn as_str(self) -> &'static str {
        match self {
            Regressor::Current => "current",
            Regressor::Previous => "previous",
            Regressor::Midpoint => "midpoint",
        }
    }
}

/// θ = [σ², K, ε0] of a model: ε̇ = −K(x − ε0) + N(0, σ²), x the model set's [`Regressor`] of
/// (ε, ε̇) (ε itself by default).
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
    /// The predicted ε̇ at the regressor value `x` (ε itself for [`Regressor::Current`]).
    pub fn predict(&self, x: f64) -> f64 {
        -self.k * (x - self.epsilon0)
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
    /// What ε̇ is regressed on (default `current`; written only when not the default).
    #[serde(skip_serializing_if = "is_current")]
    pub regressor: Regressor,
}

fn is_current(regressor: &Regressor) -> bool {
    *regressor == Regressor::Current
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            min_observations: 3,
            sigma2_floor: 1e-6,
            epsilon_var_min: 1e-12,
            k_min: 1e-6,
            l_floor: 1e-2,
            regressor: Regressor::Current,
        }
    }
}

impl FitSettings {
    /// The settings with another minimum number of observations.
    pub fn with_min_observations(mut self, n: u64) -> Self {
        self.min_observations = n;
        self
    }

    /// The settings with another regressor.
    pub fn with_regressor(mut self, regressor: Regressor) -> Self {
        self.regressor = regressor;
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
