//! The generative models of a controller's (ε, ε̇) dynamics as a policy carries them
//! (docs/design.md §5; the paper's §5.2.1, eq. 3): models.json ([`ModelSet`]), each model's
//! θ = [σ², K, ε0], L and support ([`Model`]), the closed-form fit of θ from sufficient
//! statistics ([`FitSettings::fit`]) and the settings a set was built with.
//!
//! ```text
//!     P(o | M) = N(ε̇; −K(x − ε0), σ²) / L,   x = ε − w·ε̇ (w = 0 unless the set says otherwise)
//! ```
//!
//! Building a set from segments — one fit per segment, one L per controller, merging the
//! redundant ones by a likelihood-ratio test — is learning's (`learn::model`, whose docs give the
//! rules); the run time only reads the result.

mod fit;
mod merge;
mod set;
mod stats;

pub use fit::{FitSettings, Regressor, Theta};
pub use merge::{CHI2_3_1E5, CHI2_3_999, MergeSettings};
pub(crate) use set::UncheckedModelSet;
pub use set::{
    MAX_ABS_K, MAX_EPSILON_SCALE, MIN_SIGMA2, MODELS_FORMAT, MODELS_VERSION, Model, ModelCounts,
    ModelSet, ModelSettings,
};
pub use stats::SufficientStats;
