//! The model set — models.json: every model of the control basis with its θ, L, support and
//! labels ([`Model`]), how it was built ([`ModelSettings`], [`ModelCounts`]; the building is
//! `learn::model::build`), and its file format (format name and version, validation, JSON).

use std::collections::BTreeMap;
use std::path::Path;

use grasp::contact::ContactSet;
use serde::{Deserialize, Serialize};

use super::{FitSettings, MergeSettings, Regressor, SufficientStats, Theta};
use crate::Error;

/// One generative model M_πc(θ, o).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// Its index in [`ModelSet::models`]: the id that membership patterns name.
    pub id: u32,
    /// The controller whose dynamics it describes.
    pub controller: ContactSet,
    /// θ = [σ², K, ε0].
    pub theta: Theta,
    /// L, the normalising width of the ε axis (the controller's ε range).
    pub l: f64,
    /// How many segments were merged into it; the prior P(M) is proportional to it.
    pub support: u32,
    /// The object labels of those segments, label → count ("" for unknown objects).
    pub labels: BTreeMap<String, u32>,
    /// The pooled sufficient statistics of its data.
    pub stats: SufficientStats,
}

impl Model {
    /// ln P(o | M) = ln N(ε̇; −K(x − ε0), σ²) − ln L, x the `regressor` of (ε, ε̇) (the set's
    /// `settings.fit.regressor`).
    pub fn log_density(&self, regressor: Regressor, epsilon: f64, epsilon_dot: f64) -> f64 {
        let r = epsilon_dot - self.theta.predict(regressor.of(epsilon, epsilon_dot));
        -0.5 * (2.0 * std::f64::consts::PI * self.theta.sigma2).ln()
            - r * r / (2.0 * self.theta.sigma2)
            - self.l.ln()
    }
}

/// How many segments and models model building saw and kept.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModelCounts {
    /// Segments given to the builder.
    pub segments: usize,
    /// Segments with too few finite observations: no model.
    pub skipped: usize,
    /// Models before merging (one per fitted segment).
    pub before: usize,
    /// Models after merging.
    pub after: usize,
}

/// The settings a model set was built with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSettings {
    /// The fit's rules.
    pub fit: FitSettings,
    /// The merge rule.
    pub merge: MergeSettings,
    /// L of each controller that has models.
    pub l: BTreeMap<ContactSet, f64>,
}

/// The format name in models.json.
pub const MODELS_FORMAT: &str = "graspbag-models";
/// The version of the models.json format.
pub const MODELS_VERSION: u32 = 1;

/// All the models of the control basis — the content of models.json.
///
/// Deserialising one validates it ([`ModelSet::validate`]): no reader can skip the check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "UncheckedModelSet")]
pub struct ModelSet {
    /// Always [`MODELS_FORMAT`].
    pub format: String,
    /// [`MODELS_VERSION`].
    pub version: u32,
    /// How they were built.
    pub settings: ModelSettings,
    /// Segment and model counts.
    pub counts: ModelCounts,
    /// The models, ordered by controller (T1, T2, 12, T12), then by decreasing support; a model's
    /// `id` is its index here.
    pub models: Vec<Model>,
}

/// A [`ModelSet`] as serde reads it, before [`ModelSet::validate`]: the fields of models.json.
#[derive(Debug, Clone, Deserialize)]
pub(crate) struct UncheckedModelSet {
    format: String,
    version: u32,
    settings: ModelSettings,
    counts: ModelCounts,
    models: Vec<Model>,
}

impl UncheckedModelSet {
    /// The set, not yet validated (a policy file validates its models itself, naming them).
    pub(crate) fn unchecked(self) -> ModelSet {
        ModelSet {
            format: self.format,
            version: self.version,
            settings: self.settings,
            counts: self.counts,
            models: self.models,
        }
    }
}

impl TryFrom<UncheckedModelSet> for ModelSet {
    type Error = String;
    fn try_from(raw: UncheckedModelSet) -> Result<ModelSet, String> {
        let set = raw.unchecked();
        set.validate()?;
        Ok(set)
    }
}

/// The smallest σ² a model may have: below it the Gaussian density of ε̇ overflows or loses all
/// precision (r²/2σ² for residuals of order 1), and a model of σ² = 1e-320 matches nothing — the
/// policy then runs every trial to the probe limit. The fit's own floor,
/// [`FitSettings::sigma2_floor`], defaults to 1e-6, far above it.
pub const MIN_SIGMA2: f64 = 1e-12;
/// The largest |K| a model may have (per probe): ε̇ = −K(ε − ε0) with |K| above it predicts
/// changes of ε beyond any recorded (a stable approach has 0 < K < 2), and K = 1e308 overflows
/// the prediction.
pub const MAX_ABS_K: f64 = 1e6;
/// The largest |ε0| and L a model may have: ε of unit contacts is of order 1 to 100 for any hand
/// the size of ℓ, far below it.
pub const MAX_EPSILON_SCALE: f64 = 1e6;

impl ModelSet {
    /// A model set with no models (for policies that need none, such as "always π_T12").
    pub fn empty() -> ModelSet {
        ModelSet {
            format: MODELS_FORMAT.to_owned(),
            version: MODELS_VERSION,
            settings: ModelSettings {
                fit: FitSettings::default(),
                merge: MergeSettings::default(),
                l: BTreeMap::new(),
            },
            counts: ModelCounts::default(),
            models: Vec::new(),
        }
    }

    /// The models of controller `c`.
    pub fn of(&self, c: ContactSet) -> impl Iterator<Item = &Model> {
        self.models.iter().filter(move |m| m.controller == c)
    }

    /// Checks what serde cannot: the format, the version, ids equal to positions, finite
    /// parameters, σ² ≥ [`MIN_SIGMA2`], |K| ≤ [`MAX_ABS_K`], |ε0| ≤ [`MAX_EPSILON_SCALE`],
    /// 0 < L ≤ [`MAX_EPSILON_SCALE`], support ≥ 1.
    pub fn validate(&self) -> Result<(), String> {
        use grasp::show::real;
        if self.format != MODELS_FORMAT {
            return Err(format!(
                "format is {:?}, expected {MODELS_FORMAT:?}",
                self.format
            ));
        }
        if self.version != MODELS_VERSION {
            return Err(format!(
                "version is {}, this build reads {MODELS_VERSION}",
                self.version
            ));
        }
        for (i, m) in self.models.iter().enumerate() {
            if m.id as usize != i {
                return Err(format!("model at position {i} has id {}", m.id));
            }
            let t = &m.theta;
            let finite = t.k.is_finite() && t.epsilon0.is_finite() && t.sigma2.is_finite();
            if !finite || t.sigma2 <= 0.0 || !(m.l.is_finite() && m.l > 0.0) || m.support == 0 {
                return Err(format!(
                    "model {i}: θ = [{}, {}, {}], L = {}, support {}: parameters must be finite, \
                     σ² and L positive, support at least 1",
                    real(t.sigma2),
                    real(t.k),
                    real(t.epsilon0),
                    real(m.l),
                    m.support
                ));
            }
            let bound = |name: &str, value: f64, limit: &str| {
                Err(format!(
                    "model {i} (of {}): {name} = {value:e} is {limit}",
                    m.controller
                ))
            };
            if t.sigma2 < MIN_SIGMA2 {
                return bound("σ²", t.sigma2, "below the floor of 1e-12");
            }
            if t.k.abs() > MAX_ABS_K {
                return bound("K", t.k, "beyond the limit |K| ≤ 1e6");
            }
            if t.epsilon0.abs() > MAX_EPSILON_SCALE {
                return bound("ε0", t.epsilon0, "beyond the limit |ε0| ≤ 1e6");
            }
            if m.l > MAX_EPSILON_SCALE {
                return bound("L", m.l, "beyond the limit L ≤ 1e6");
            }
        }
        Ok(())
    }
}

impl ModelSet {
    /// Parses and validates models.json text.
    pub fn from_json(text: &str) -> Result<ModelSet, Error> {
        let raw: UncheckedModelSet = crate::from_json(text, MODELS_FORMAT)?;
        ModelSet::try_from(raw).map_err(|reason| Error::Invalid {
            path: None,
            reason: format!("invalid models file: {reason}"),
        })
    }

    /// The pretty-printed JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a model set serialises")
    }

    /// Reads and validates models.json.
    pub fn read(path: &Path) -> Result<ModelSet, Error> {
        let text = crate::read_text(path)?;
        ModelSet::from_json(&text).map_err(|e| e.at(path))
    }

    /// The JSON of the set, checked to be a file its readers accept (at most `max_bytes`,
    /// reading back as exactly this set); an error says why.
    pub fn checked_json(&self, max_bytes: u64) -> Result<String, Error> {
        crate::checked_json(
            "model set",
            self.validate(),
            self.to_json(),
            max_bytes,
            |text| ModelSet::from_json(text).map(|back| back.to_json()),
        )
    }
}
