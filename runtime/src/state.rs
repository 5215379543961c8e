//! The membership state estimator and the decision points (docs/design.md §5; the paper's §5.2.1 and
//! §5.2.3).
//!
//! Under controller π_c, after a probe with observation o = (ε, ε̇), the estimator computes the
//! posterior over π_c's models
//!
//! ```text
//!     P(M_k | o) = P(o | M_k) P(M_k) / Σᵢ P(o | Mᵢ) P(Mᵢ),    P(M_k) ∝ support_k
//! ```
//!
//! and the membership pattern q = { k : P(M_k | o) ≥ τ } ∪ { argmax_k P(M_k | o) }, with the
//! **membership threshold** τ = [`EstimatorSettings::membership_threshold`], default **0.1**
//! (docs/design.md §5a; measured: docs/results.md (Learning settings)). q is undefined when ε or
//! ε̇ is NaN — at a segment's first probe, or when an enlisted finger lost contact. A controller
//! without models has the empty pattern (defined, and never changing).
//!
//! The state is (π_c, q): a [`State`], hashable, written "T12:3,7" (controller, sorted model ids).
//!
//! **Decision points** ([`DecisionTracker`]): after each probe, if π_c converged the agent
//! terminates or switches ([`DecisionKind::Converged`]); else if q changed — q at this probe ≠ q at
//! the previous probe of the same segment, both defined — it keeps or switches
//! ([`DecisionKind::PatternChanged`]); otherwise it keeps, and no decision is asked. A switch is to
//! one of the three other controllers. At a converged probe whose q is undefined the state has the
//! empty pattern.

use std::fmt;
use std::str::FromStr;

use grasp::contact::ContactSet;
use grasp::trial::{Action, Observation};
use serde::{Deserialize, Serialize};

use crate::model::ModelSet;

/// The settings of the state estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EstimatorSettings {
    /// τ: a model is in q when its posterior is at least this (default 0.1).
    pub membership_threshold: f64,
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        EstimatorSettings {
            membership_threshold: 0.1,
        }
    }
}

/// A membership pattern q: the ids of the models consistent with the last observation, sorted.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Pattern(Box<[u32]>);

impl Pattern {
    /// The pattern of these model ids (sorted and deduplicated).
    pub fn new(mut ids: Vec<u32>) -> Pattern {
        ids.sort_unstable();
        ids.dedup();
        Pattern(ids.into_boxed_slice())
    }

    /// The model ids, ascending.
    pub fn ids(&self) -> &[u32] {
        &self.0
    }

    /// Whether no model is in it (a controller without models, or q undefined at a convergence).
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// The discrete state (π_c, q).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct State {
    /// The active controller.
    pub controller: ContactSet,
    /// The membership pattern.
    pub pattern: Pattern,
}

/// A state seen as (controller, model ids), so that a table keyed by [`State`] can be looked up
/// with a borrowed pattern, without making a `State` ([`crate::qlearn::QTable::row_of`]).
pub(crate) trait StateKey {
    /// The controller and the sorted model ids.
    fn key(&self) -> (ContactSet, &[u32]);
}

impl StateKey for State {
    fn key(&self) -> (ContactSet, &[u32]) {
        (self.controller, self.pattern.ids())
    }
}

impl StateKey for (ContactSet, &[u32]) {
    fn key(&self) -> (ContactSet, &[u32]) {
        (self.0, self.1)
    }
}

impl<'a> std::borrow::Borrow<dyn StateKey + 'a> for State {
    fn borrow(&self) -> &(dyn StateKey + 'a) {
        self
    }
}

impl std::hash::Hash for dyn StateKey + '_ {
    fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
        self.key().hash(h)
    }
}

impl PartialEq for dyn StateKey + '_ {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}

impl Eq for dyn StateKey + '_ {}

impl std::hash::Hash for State {
    /// As its (controller, model ids) key, so that a borrowed key finds the same entry.
    fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
        self.key().hash(h)
    }
}

impl fmt::Display for State {
    /// "T12:3,7"; "T12:" for the empty pattern.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:", self.controller)?;
        for (i, id) in self.pattern.ids().iter().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            write!(f, "{id}")?;
        }
        Ok(())
    }
}

/// A string that is not a state "C:id,id,…".
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BadState {
    /// Not a contact set, ':', and model ids separated by commas.
    #[error(
        "not a state {:?} (expected a contact set, ':', and model ids separated by commas)",
        grasp::show::echo(.0)
    )]
    Syntax(String),
    /// A model id named twice ("T1:0,0"): a state's models are a set, each named once.
    #[error(
        "not a state {:?}: model {id} is named twice (a state names each of its models once)",
        grasp::show::echo(.text)
    )]
    Repeated {
        /// The text.
        text: String,
        /// The repeated id.
        id: u32,
    },
}

impl FromStr for State {
    type Err = BadState;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || BadState::Syntax(s.to_owned());
        let (c, ids) = s.split_once(':').ok_or_else(bad)?;
        let controller = c.parse().map_err(|_| bad())?;
        let ids: Vec<u32> = if ids.is_empty() {
            Vec::new()
        } else {
            ids.split(',')
                .map(|id| id.parse::<u32>().map_err(|_| bad()))
                .collect::<Result<_, _>>()?
        };
        let mut sorted = ids.clone();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(BadState::Repeated {
                text: s.to_owned(),
                id: w[0],
            });
        }
        Ok(State {
            controller,
            pattern: Pattern::new(ids),
        })
    }
}

impl Serialize for State {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for State {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[derive(Debug, Clone)]
struct Component {
    id: u32,
    k: f64,
    epsilon0: f64,
    sigma2: f64,
    /// ln P(M) − ln L − ½ ln(2πσ²): everything but the residual term.
    log_weight: f64,
}

/// The Bayesian membership estimator over a [`ModelSet`].
#[derive(Debug, Clone)]
pub struct Estimator {
    settings: EstimatorSettings,
    /// w of the models' regressor x = ε − w·ε̇.
    regressor_weight: f64,
    by_controller: [Vec<Component>; 4],
}

impl Estimator {
    /// An estimator over `models`; priors ∝ support within each controller.
    pub fn new(models: &ModelSet, settings: EstimatorSettings) -> Estimator {
        let mut by_controller: [Vec<Component>; 4] = Default::default();
        for c in ContactSet::ALL {
            let total: f64 = models.of(c).map(|m| f64::from(m.support)).sum();
            by_controller[c.index()] = models
                .of(c)
                .map(|m| Component {
                    id: m.id,
                    k: m.theta.k,
                    epsilon0: m.theta.epsilon0,
                    sigma2: m.theta.sigma2,
                    log_weight: (f64::from(m.support) / total).ln()
                        - m.l.ln()
                        - 0.5 * (2.0 * std::f64::consts::PI * m.theta.sigma2).ln(),
                })
                .collect();
        }
        Estimator {
            settings,
            regressor_weight: models.settings.fit.regressor.weight(),
            by_controller,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &EstimatorSettings {
        &self.settings
    }

    /// How many models controller `c` has.
    pub fn model_count(&self, c: ContactSet) -> usize {
        self.by_controller[c.index()].len()
    }

    /// The most models any controller has (the capacity the in-place methods need).
    pub fn max_models(&self) -> usize {
        self.by_controller.iter().map(Vec::len).max().unwrap_or(0)
    }

    /// P(M_k | o) for each model k of `controller`, as (model id, posterior) in id order; `None`
    /// when ε or ε̇ is not finite. Empty when the controller has no models.
    pub fn posterior(
        &self,
        controller: ContactSet,
        epsilon: f64,
        epsilon_dot: f64,
    ) -> Option<Vec<(u32, f64)>> {
        let mut posterior = Vec::new();
        self.posterior_into(controller, epsilon, epsilon_dot, &mut posterior)
            .then_some(posterior)
    }

    /// [`Estimator::posterior`] into `out` (cleared first), allocating nothing when `out` has
    /// room for [`Estimator::max_models`]; false when ε or ε̇ is not finite.
    pub fn posterior_into(
        &self,
        controller: ContactSet,
        epsilon: f64,
        epsilon_dot: f64,
        out: &mut Vec<(u32, f64)>,
    ) -> bool {
        out.clear();
        if !(epsilon.is_finite() && epsilon_dot.is_finite()) {
            return false;
        }
        let components = &self.by_controller[controller.index()];
        let x = epsilon - self.regressor_weight * epsilon_dot;
        let mut max = f64::NEG_INFINITY;
        for m in components {
            let r = epsilon_dot + m.k * (x - m.epsilon0);
            let log = m.log_weight - r * r / (2.0 * m.sigma2);
            max = max.max(log);
            out.push((m.id, log));
        }
        let mut total = 0.0;
        for (_, p) in out.iter_mut() {
            *p = (*p - max).exp();
            total += *p;
        }
        for (_, p) in out.iter_mut() {
            *p /= total;
        }
        true
    }

    /// The membership pattern q of `o` under `controller`; `None` when q is undefined.
    pub fn pattern(
        &self,
        controller: ContactSet,
        epsilon: f64,
        epsilon_dot: f64,
    ) -> Option<Pattern> {
        let (mut posterior, mut ids) = (Vec::new(), Vec::new());
        self.pattern_into(controller, epsilon, epsilon_dot, &mut posterior, &mut ids)
            .then(|| Pattern::new(ids))
    }

    /// [`Estimator::pattern`] into `out` (sorted model ids; cleared first), with `posterior` as
    /// scratch: allocates nothing when both have room for [`Estimator::max_models`]. False
    /// (and `out` empty) when q is undefined.
    pub fn pattern_into(
        &self,
        controller: ContactSet,
        epsilon: f64,
        epsilon_dot: f64,
        posterior: &mut Vec<(u32, f64)>,
        out: &mut Vec<u32>,
    ) -> bool {
        out.clear();
        if !self.posterior_into(controller, epsilon, epsilon_dot, posterior) {
            return false;
        }
        let argmax = posterior
            .iter()
            .copied()
            .reduce(|best, x| if x.1 > best.1 { x } else { best })
            .map(|(id, _)| id);
        let tau = self.settings.membership_threshold;
        out.extend(
            posterior
                .iter()
                .filter(|&&(id, p)| p >= tau || Some(id) == argmax)
                .map(|&(id, _)| id),
        );
        out.sort_unstable();
        true
    }
}

/// Why the agent is asked to choose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DecisionKind {
    /// π_c converged: terminate or switch.
    Converged,
    /// q changed: keep or switch.
    PatternChanged,
}

/// A decision point: the state and what may be done there.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Decision {
    /// (π_c, q) at the probe.
    pub state: State,
    /// Why a decision is asked.
    pub kind: DecisionKind,
}

impl Decision {
    /// The legal actions in the order greedy ties are broken in: Switch(T1), Switch(T2),
    /// Switch(12), Switch(T12) (the current controller left out), then Keep (at a q change) or
    /// Terminate (at convergence).
    pub fn legal_actions(&self) -> impl Iterator<Item = Action> + '_ {
        legal_actions(self.state.controller, self.kind)
    }

    /// Whether `action` is legal here.
    pub fn is_legal(&self, action: Action) -> bool {
        self.legal_actions().any(|a| a == action)
    }
}

/// The actions legal at a decision point of `kind` under `controller`, in the order greedy ties
/// are broken in ([`Decision::legal_actions`]).
pub fn legal_actions(controller: ContactSet, kind: DecisionKind) -> impl Iterator<Item = Action> {
    let stay = match kind {
        DecisionKind::Converged => Action::Terminate,
        DecisionKind::PatternChanged => Action::Keep,
    };
    controller
        .others()
        .into_iter()
        .map(Action::Switch)
        .chain(std::iter::once(stay))
}

/// Follows one trial's observations and says where the decision points are.
///
/// It keeps q of the last probe and of the one before in buffers of its own, so that, made
/// [`DecisionTracker::with_capacity`] of the estimator's [`Estimator::max_models`],
/// [`DecisionTracker::step`] allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct DecisionTracker {
    /// The controller of the previous probe and whether its q was defined; `None` before the
    /// first probe and after a switch.
    last: Option<(ContactSet, bool)>,
    /// q at the last probe (empty when undefined).
    now: Vec<u32>,
    /// q at the probe before it.
    before: Vec<u32>,
    /// Scratch for the posterior.
    posterior: Vec<(u32, f64)>,
}

impl DecisionTracker {
    /// A tracker at the start of a trial.
    pub fn new() -> DecisionTracker {
        DecisionTracker::default()
    }

    /// A tracker whose steps allocate nothing for patterns of up to `models` models.
    pub fn with_capacity(models: usize) -> DecisionTracker {
        DecisionTracker {
            last: None,
            now: Vec::with_capacity(models),
            before: Vec::with_capacity(models),
            posterior: Vec::with_capacity(models),
        }
    }

    /// Forgets the previous probe (call at the start of every trial).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// The kind of decision point at this probe, if any (module docs); q is then
    /// [`DecisionTracker::pattern`].
    pub fn step(&mut self, estimator: &Estimator, obs: &Observation) -> Option<DecisionKind> {
        std::mem::swap(&mut self.now, &mut self.before);
        let defined = estimator.pattern_into(
            obs.contact_set,
            obs.epsilon,
            obs.epsilon_dot,
            &mut self.posterior,
            &mut self.now,
        );
        let previous = match self.last.take() {
            Some((c, defined)) if c == obs.contact_set => defined,
            _ => false,
        };
        self.last = Some((obs.contact_set, defined));
        if obs.converged {
            Some(DecisionKind::Converged)
        } else if previous && defined && self.before != self.now {
            Some(DecisionKind::PatternChanged)
        } else {
            None
        }
    }

    /// q at the last probe stepped ([`DecisionTracker::step`]): the sorted model ids; empty
    /// when undefined.
    pub fn pattern(&self) -> &[u32] {
        &self.now
    }

    /// The decision point at this probe, if any (module docs): [`DecisionTracker::step`] with
    /// its state.
    pub fn observe(&mut self, estimator: &Estimator, obs: &Observation) -> Option<Decision> {
        let kind = self.step(estimator, obs)?;
        Some(Decision {
            state: State {
                controller: obs.contact_set,
                pattern: Pattern::new(self.now.clone()),
            },
            kind,
        })
    }

    /// Tells the tracker the agent switched controllers after the last probe: the next probe
    /// starts a segment, and q is compared only within a segment.
    pub fn switched(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{FitSettings, Model, SufficientStats};

    /// Two well-separated models under T12 (support 3 and 1) and one under T1, each fitted to
    /// the pooled observations of its segments (what merging would make of them).
    fn models() -> ModelSet {
        let line = |k: f64, e0: f64, jitter: f64| -> Vec<(f64, f64)> {
            (0..12)
                .map(|i| {
                    let e = 0.1 + 0.1 * i as f64;
                    (
                        e,
                        -k * (e - e0) + jitter * if i % 2 == 0 { 1.0 } else { -1.0 },
                    )
                })
                .collect()
        };
        let groups = [
            (
                ContactSet::T12,
                [
                    line(0.5, 0.1, 0.004),
                    line(0.5, 0.1, 0.005),
                    line(0.5, 0.1, 0.003),
                ]
                .concat(),
                3,
            ),
            (ContactSet::T12, line(0.1, 0.9, 0.004), 1),
            (ContactSet::T1, line(0.3, 0.3, 0.004), 1),
        ];
        let mut set = ModelSet::empty();
        for (id, (controller, observations, support)) in groups.into_iter().enumerate() {
            let stats = SufficientStats::from_observations(&observations).unwrap();
            let theta = FitSettings::default().fit(&stats).unwrap();
            set.models.push(Model {
                id: id as u32,
                controller,
                theta,
                l: 1.1,
                support,
                labels: Default::default(),
                stats,
            });
        }
        set.validate().unwrap();
        set
    }

    #[test]
    fn posterior_sums_to_one_and_q_holds_the_argmax() {
        let set = models();
        assert_eq!(set.of(ContactSet::T12).count(), 2);
        let est = Estimator::new(&set, EstimatorSettings::default());
        for (e, d) in [
            (0.5, -0.2),
            (0.5, 0.04),
            (1.0, -0.01),
            (3.0, 5.0),
            (0.1, 0.0),
        ] {
            let post = est.posterior(ContactSet::T12, e, d).unwrap();
            let total: f64 = post.iter().map(|p| p.1).sum();
            assert!((total - 1.0).abs() < 1e-12, "{post:?}");
            let argmax = post.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap().0;
            let q = est.pattern(ContactSet::T12, e, d).unwrap();
            assert!(q.ids().contains(&argmax));
            for (id, p) in post {
                assert_eq!(q.ids().contains(&id), p >= 0.1 || id == argmax);
            }
        }
        // The fast model (support 3, id 0) explains a fast approach to 0.1.
        let fast = set
            .of(ContactSet::T12)
            .find(|m| m.theta.k > 0.3)
            .unwrap()
            .id;
        let q = est.pattern(ContactSet::T12, 0.5, -0.2).unwrap();
        assert_eq!(q.ids(), &[fast]);
        assert!(est.pattern(ContactSet::T12, 0.5, f64::NAN).is_none());
        assert!(est.pattern(ContactSet::T12, f64::NAN, 0.1).is_none());
        // No models under π_12: the empty pattern.
        assert!(est.pattern(ContactSet::F12, 0.5, 0.1).unwrap().is_empty());
    }

    #[test]
    fn the_posterior_is_bayes_rule_over_the_model_densities() {
        for regressor in crate::model::Regressor::ALL {
            let mut set = models();
            set.settings.fit.regressor = regressor;
            let est = Estimator::new(&set, EstimatorSettings::default());
            let (e, d) = (0.45, -0.12);
            let total: f64 = set.of(ContactSet::T12).map(|m| f64::from(m.support)).sum();
            let joint: Vec<(u32, f64)> = set
                .of(ContactSet::T12)
                .map(|m| {
                    let density = m.log_density(regressor, e, d).exp();
                    (m.id, density * f64::from(m.support) / total)
                })
                .collect();
            let evidence: f64 = joint.iter().map(|j| j.1).sum();
            let posterior = est.posterior(ContactSet::T12, e, d).unwrap();
            for ((id, p), (jid, j)) in posterior.into_iter().zip(joint) {
                assert_eq!(id, jid);
                let expected = j / evidence;
                assert!(
                    (p - expected).abs() < 1e-9,
                    "{regressor:?}: {p} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn a_lower_threshold_lets_more_models_in() {
        let set = models();
        // Halfway between the two lines, both are plausible.
        let (e, d) = (0.5, -0.1);
        let tight = Estimator::new(
            &set,
            EstimatorSettings {
                membership_threshold: 0.999,
            },
        );
        let loose = Estimator::new(
            &set,
            EstimatorSettings {
                membership_threshold: 1e-300,
            },
        );
        assert_eq!(tight.pattern(ContactSet::T12, e, d).unwrap().ids().len(), 1);
        assert_eq!(loose.pattern(ContactSet::T12, e, d).unwrap().ids().len(), 2);
    }

    #[test]
    fn states_print_and_parse() {
        let s = State {
            controller: ContactSet::F12,
            pattern: Pattern::new(vec![7, 3]),
        };
        assert_eq!(s.to_string(), "12:3,7");
        assert_eq!("12:3,7".parse::<State>().unwrap(), s);
        let empty: State = "T12:".parse().unwrap();
        assert!(empty.pattern.is_empty());
        assert!("T3:1".parse::<State>().is_err());
        assert!("T1:a".parse::<State>().is_err());
        assert!("T1".parse::<State>().is_err());
        let json = serde_json::to_string(&s).unwrap();
        assert_eq!(json, "\"12:3,7\"");
        assert_eq!(serde_json::from_str::<State>(&json).unwrap(), s);
    }

    /// Issue 17.18: a policy's state "T1:0,0" was read as T1:0 and then reported as "T1:0
    /// appears twice" (beside a real T1:0); a repeated model id is refused by name.
    #[test]
    fn finding_18_a_state_naming_a_model_twice_is_refused_by_name() {
        let e = "T1:0,0".parse::<State>().unwrap_err();
        assert_eq!(
            e,
            BadState::Repeated {
                text: "T1:0,0".into(),
                id: 0
            }
        );
        assert!(e.to_string().contains("model 0 is named twice"), "{e}");
        assert!("T1:3,1,3".parse::<State>().is_err());
        let text = r#"{"format": "graspbag-policy", "version": 1, "first_controller": "T1",
            "q_table": [{"state": "T1:0", "actions": {"keep": {"value": 0.5, "visits": 1}}},
                        {"state": "T1:0,0", "actions": {"keep": {"value": 0.5, "visits": 1}}}]}"#;
        let e = crate::policy::PolicyFile::from_json(text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"T1:0,0\": model 0 is named twice"), "{e}");
        assert!(!e.contains("appears twice"), "{e}");
    }

    fn obs(probe: u32, c: ContactSet, e: f64, d: f64, converged: bool) -> Observation {
        Observation {
            probe_index: probe,
            contact_set: c,
            epsilon: e,
            epsilon_dot: d,
            converged,
        }
    }

    #[test]
    fn decisions_at_convergence_and_at_q_changes_only() {
        let set = models();
        let est = Estimator::new(&set, EstimatorSettings::default());
        let fast = set
            .of(ContactSet::T12)
            .find(|m| m.theta.k > 0.3)
            .unwrap()
            .id;
        let slow = set
            .of(ContactSet::T12)
            .find(|m| m.theta.k < 0.3)
            .unwrap()
            .id;
        let t12 = ContactSet::T12;
        let mut tr = DecisionTracker::new();
        // First probe of a segment: ε̇ NaN, q undefined, no decision.
        assert_eq!(tr.observe(&est, &obs(0, t12, 1.0, f64::NAN, false)), None);
        // q defined for the first time: no previous q, no decision.
        assert_eq!(tr.observe(&est, &obs(1, t12, 0.5, -0.2, false)), None);
        // Same q again: keep without a decision.
        assert_eq!(tr.observe(&est, &obs(2, t12, 0.4, -0.15, false)), None);
        // q changes to the slow model: a decision, keep or switch.
        let d = tr.observe(&est, &obs(3, t12, 0.3, 0.06, false)).unwrap();
        assert_eq!(d.kind, DecisionKind::PatternChanged);
        assert_eq!(d.state.pattern.ids(), &[slow]);
        assert_eq!(d.state.to_string(), format!("T12:{slow}"));
        assert_eq!(
            d.legal_actions().collect::<Vec<_>>(),
            vec![
                Action::Switch(ContactSet::T1),
                Action::Switch(ContactSet::T2),
                Action::Switch(ContactSet::F12),
                Action::Keep
            ]
        );
        assert!(!d.is_legal(Action::Terminate) && !d.is_legal(Action::Switch(t12)));
        // NaN in between: undefined q is never a change, on either side.
        assert_eq!(
            tr.observe(&est, &obs(4, t12, f64::NAN, f64::NAN, false)),
            None
        );
        assert_eq!(tr.observe(&est, &obs(5, t12, 0.5, -0.2, false)), None);
        // Convergence always asks, whatever q did.
        let d = tr.observe(&est, &obs(6, t12, 0.1, 0.001, true)).unwrap();
        assert_eq!(d.kind, DecisionKind::Converged);
        assert_eq!(d.state.pattern.ids(), &[fast]);
        assert_eq!(
            d.legal_actions().last(),
            Some(Action::Terminate),
            "terminate, not keep, at convergence"
        );
        // After a switch, q of the new controller is not compared with the old one's.
        tr.switched();
        assert_eq!(
            tr.observe(&est, &obs(7, ContactSet::T1, 0.5, f64::NAN, false)),
            None
        );
        assert_eq!(
            tr.observe(&est, &obs(8, ContactSet::T1, 0.5, -0.1, false)),
            None
        );
        // A converged probe with undefined q: the empty pattern.
        let d = tr
            .observe(&est, &obs(9, ContactSet::T1, f64::NAN, f64::NAN, true))
            .unwrap();
        assert!(d.state.pattern.is_empty());
    }
}
