//! Generative models of a controller's (ε, ε̇) dynamics (docs/design.md §5; the paper's §5.2.1, eq. 3).
//!
//! Each converged segment of a controller π_c gives observations oⱼ = (εⱼ, ε̇ⱼ). Its model
//! M = M_πc(θ, o), θ = [σ², K, ε0], says
//!
//! ```text
//!     P(o | M) = N(ε̇; −K(ε − ε0), σ²) / L
//! ```
//!
//! — the line ε̇ = −K(ε − ε0) through the equilibrium [ε0, 0] with Gaussian residuals of variance
//! σ², and a uniform density 1/L over the ε axis.
//!
//! # Fitting (closed form)
//!
//! The maximum-likelihood θ is the least-squares line of ε̇ on ε: slope b = S_εε̇ / S_εε, intercept
//! a = mean(ε̇) − b·mean(ε); then K = −b, ε0 = a / K, and σ² = RSS / n (the ML variance, dividing
//! by n). All of it comes from the segment's [`SufficientStats`] (n, the means, the centred sums of
//! squares and products, the ε range), which pool exactly when models merge.
//!
//! Degenerate segments, by rule:
//! - fewer than [`FitSettings::min_observations`] (default 3) finite observations: no model (the
//!   segment is counted in [`ModelCounts::skipped`]). Observations with a NaN ε or ε̇ — ε̇ is NaN
//!   at a segment's first probe — are dropped first;
//! - no variance of ε (S_εε / n ≤ [`FitSettings::epsilon_var_min`], default 1e-12) or a rate
//!   |K| < [`FitSettings::k_min`] (default 1e-6): the controller did not move the residual, and the
//!   model is K = 0, ε0 = mean(ε) (the equilibrium is where it sat), σ² = mean(ε̇²);
//! - σ² is floored at [`FitSettings::sigma2_floor`] (default 1e-6, a per-probe standard deviation
//!   of 1e-3, a tenth of the convergence threshold δ = 1e-2), so that a segment that happens to
//!   lie on a line does not become a spike that swallows every posterior.
//!
//! # The constant L
//!
//! L is the width of the ε range of **all** the segments of the controller that were fitted
//! (max ε − min ε, at least [`FitSettings::l_floor`] = 0.01): every model of π_c is then a proper
//! density over the same strip of the (ε, ε̇) plane (uniform in ε over the controller's observed
//! range, Gaussian in ε̇ around the model's line). One L per controller cancels in the posterior
//! over that controller's models and in the merge test, so the state estimate and merging depend
//! on the dynamics alone, not on where a segment happened to start. (A per-model L — the range of
//! the model's own data — would make narrow models win every posterior by the ratio of widths,
//! whatever the observation.)
//!
//! # Merging (the paper's "elimination of redundant models")
//!
//! Greedy agglomerative merging within each controller: the pair of models A, B of one
//! controller whose likelihood-ratio statistic
//!
//! ```text
//!     Λ = 2 [ ℓ(A; θ_A) + ℓ(B; θ_B) − ℓ(A ∪ B; θ_AB) ]
//! ```
//!
//! is smallest is merged — θ_AB refitted from the pooled sufficient statistics, ℓ the
//! log-likelihood of a model's data under θ — and the statistics of the merged model's pairs are
//! recomputed. Under "A and B come from one model" Λ is asymptotically χ² with 3 degrees of
//! freedom (θ has 3 parameters). Merging stops when the smallest Λ exceeds
//! [`MergeSettings::lr_threshold`], or, when [`MergeSettings::target_models`] is set, when that
//! many models are left (the threshold is then ignored). See [`MergeSettings`] for the defaults.

mod build;
mod merge;
mod segments;

#[cfg(test)]
mod tests;

pub use build::{
    SegmentFit, build, build_from_fits, build_with_progress, fit_segment, fit_segments,
};
pub use runtime::model::*;
pub use segments::SegmentObservations;
