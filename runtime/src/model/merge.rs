//! The merge rule of redundant models as a model set records it ([`MergeSettings`]); the merging
//! itself is `learn::model`'s.

use serde::{Deserialize, Serialize};

/// How redundant models are merged (module docs).
///
/// The default threshold on Λ is **16.27**, the 0.999 quantile of χ²(3). `target_models` fixes
/// the count instead: the closest pair is merged until that many models are left, whatever Λ.
/// Greedy merging may leave near-duplicate models of one generator; that is harmless for the
/// state, since two models with one θ share every membership pattern. How many models each
/// setting leaves, and how well they learn: docs/results.md (Models).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MergeSettings {
    /// Merge while the smallest likelihood-ratio statistic Λ is at most this (default 16.27).
    pub lr_threshold: f64,
    /// When set, merge the closest pair until this many models are left, whatever Λ.
    pub target_models: Option<usize>,
}

/// The 0.999 quantile of χ² with 3 degrees of freedom (the default merge threshold).
pub const CHI2_3_999: f64 = 16.266;
/// The 1 − 10⁻⁵ quantile of χ² with 3 degrees of freedom (a stricter merge threshold).
pub const CHI2_3_1E5: f64 = 25.902;

impl Default for MergeSettings {
    fn default() -> Self {
        MergeSettings {
            lr_threshold: CHI2_3_999,
            target_models: None,
        }
    }
}

impl MergeSettings {
    /// Merge until `n` models are left.
    pub fn with_target_models(mut self, n: usize) -> Self {
        self.target_models = Some(n);
        self
    }

    /// Merge while Λ ≤ `threshold`.
    pub fn with_lr_threshold(mut self, threshold: f64) -> Self {
        self.lr_threshold = threshold;
        self.target_models = None;
        self
    }
}
