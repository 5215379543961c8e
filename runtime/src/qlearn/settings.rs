//! The settings of Q-learning (the module docs give their meaning and defaults): the discount,
//! the learning rate's exponent, the Boltzmann temperature schedule ([`Temperature`]) and the
//! value of untried actions ([`QSettings`]), with the estimator's ([`LearnSettings`]).

use serde::{Deserialize, Serialize};

use crate::state::EstimatorSettings;

/// The Boltzmann temperature schedule T(n) = T_min + (T_0 − T_min)·2^(−n / h).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Temperature {
    /// T_0, at the first trial (default 0.4).
    pub initial: f64,
    /// T_min, approached as trials accumulate (default 0.01).
    pub floor: f64,
    /// h, the trials over which T − T_min halves (default 400).
    pub half_life_trials: f64,
}

impl Default for Temperature {
    fn default() -> Self {
        Temperature {
            initial: 0.4,
            floor: 0.01,
            half_life_trials: 400.0,
        }
    }
}

impl Temperature {
    /// T after `trials` learning trials.
    pub fn at(&self, trials: u64) -> f64 {
        self.floor + (self.initial - self.floor) * (-(trials as f64) / self.half_life_trials).exp2()
    }
}

/// The settings of Q-learning (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct QSettings {
    /// γ, the discount per decision (default 0.9).
    pub gamma: f64,
    /// ω of the learning rate α = n^(−ω) (default 0.6).
    pub learning_rate_exponent: f64,
    /// The exploration schedule.
    pub temperature: Temperature,
    /// Q of untried actions in backups and in exploration (default 0).
    pub q_init: f64,
}

impl Default for QSettings {
    fn default() -> Self {
        QSettings {
            gamma: 0.9,
            learning_rate_exponent: 0.6,
            temperature: Temperature::default(),
            q_init: 0.0,
        }
    }
}

impl QSettings {
    /// The settings with another discount.
    pub fn with_gamma(mut self, gamma: f64) -> Self {
        self.gamma = gamma;
        self
    }

    /// The settings with another temperature schedule.
    pub fn with_temperature(mut self, temperature: Temperature) -> Self {
        self.temperature = temperature;
        self
    }
}

/// The settings of learning: the estimator's and Q-learning's.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct LearnSettings {
    /// The state estimator.
    pub estimator: EstimatorSettings,
    /// Q-learning.
    pub q: QSettings,
}
