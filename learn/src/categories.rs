//! Haptic categories (docs/paper.md §6: "given several grasps on an object, we can often
//! recognize the object type by virtue of the models visited while grasping"; docs/design.md §5).
//!
//! The models carry the object labels of the segments they were fitted from (models.json's
//! `labels`, label → count). A grasp is categorised by the models it visits: at each probe with a
//! defined observation o of the active controller π_c, the membership posterior P(M | o) over
//! π_c's models ([`Estimator::posterior`]) gives P(label | o) = Σ_M P(M | o) P(label | M), with
//! P(label | M) the model's label counts plus one (Laplace). A grasp's evidence for a label is
//! the mean over its probes of ln P(label | o), so that every grasp weighs the same whatever its
//! length; k grasps of one object pool by summing their evidence, and the prediction is the label
//! of most evidence (ties: the first label in order).
//!
//! The categories are the labels in the models (not a fixed list): in the simulator the object
//! families, on a robot whatever the lab names its objects. Grasps must be held out from the
//! models' own segments: the study categorises its evaluation trials (seed S + 1; the models come
//! from seed S + 2), `graspbag categorize` a dataset the caller did not fit the models from.
//!
//! ```
//! use grasp::contact::ContactSet;
//! use grasp::trial::Observation;
//! use learn::categories::Categorizer;
//! use learn::model::{FitSettings, MergeSettings, SegmentObservations};
//!
//! // π_T12 approaches 0.1 fast on cubes and creeps to 0.9 on cylinders.
//! let segment = |label: &str, k: f64, e0: f64| SegmentObservations {
//!     controller: ContactSet::T12,
//!     label: Some(label.into()),
//!     observations: (0..10)
//!         .map(|i| {
//!             let e = 0.2 + 0.1 * i as f64;
//!             (e, -k * (e - e0) + if i % 2 == 0 { 0.003 } else { -0.003 })
//!         })
//!         .collect(),
//! };
//! let segments = [segment("cube", 0.5, 0.1), segment("cylinder", 0.1, 0.9)];
//! let models =
//!     learn::model::build(&segments, &FitSettings::default(), &MergeSettings::default());
//! let categorizer = Categorizer::new(&models, Default::default()).unwrap();
//! assert_eq!(categorizer.labels(), ["cube", "cylinder"]);
//!
//! let probe = |epsilon: f64, epsilon_dot: f64| Observation {
//!     probe_index: 0,
//!     contact_set: ContactSet::T12,
//!     epsilon,
//!     epsilon_dot,
//!     converged: false,
//! };
//! // A fast approach is the cube's.
//! let evidence = categorizer.evidence(&[probe(0.5, -0.2), probe(0.3, -0.1)]).unwrap();
//! assert_eq!(categorizer.labels()[evidence.predict()], "cube");
//! ```

use std::collections::BTreeMap;

use grasp::stats::{WILSON, Z95, wilson};
use grasp::trial::Observation;
use serde::Serialize;

use crate::Error;
use crate::model::ModelSet;
use crate::state::{Estimator, EstimatorSettings};

/// The pooled-grasp counts the study and `graspbag categorize` report.
pub const POOLED_GRASPS: [usize; 4] = [1, 2, 3, 5];

/// Predicts an object's label from the models its grasps visit (module docs).
#[derive(Debug, Clone)]
pub struct Categorizer {
    estimator: Estimator,
    labels: Vec<String>,
    /// P(label | M), by model id, then label index.
    label_given_model: Vec<Vec<f64>>,
}

/// One grasp's (or k pooled grasps') evidence: ln P(label | o) averaged over each grasp's
/// probes, summed over grasps, by label index.
#[derive(Debug, Clone, PartialEq)]
pub struct Evidence {
    /// By label index ([`Categorizer::labels`]).
    pub log_scores: Vec<f64>,
    /// The probes it rests on.
    pub probes: usize,
}

impl Evidence {
    /// The index of the label of most evidence (ties: the first).
    pub fn predict(&self) -> usize {
        let mut best = 0;
        for (i, s) in self.log_scores.iter().enumerate() {
            if *s > self.log_scores[best] {
                best = i;
            }
        }
        best
    }

    /// The evidence of `self` and `other` pooled (grasps of one object).
    pub fn pooled(mut self, other: &Evidence) -> Evidence {
        for (a, b) in self.log_scores.iter_mut().zip(&other.log_scores) {
            *a += b;
        }
        self.probes += other.probes;
        self
    }
}

impl Categorizer {
    /// The categoriser of `models` (their labels, "" left out, are the categories); an error
    /// when fewer than two labels are known.
    pub fn new(models: &ModelSet, settings: EstimatorSettings) -> Result<Categorizer, Error> {
        let labels: Vec<String> = models
            .models
            .iter()
            .flat_map(|m| m.labels.iter())
            .filter(|(label, count)| !label.is_empty() && **count > 0)
            .map(|(label, _)| label.clone())
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        if labels.len() < 2 {
            return Err(Error::Invalid {
                path: None,
                reason: format!(
                    "the models know {} object label(s) ({}): categorising needs at least two",
                    labels.len(),
                    labels.join(", ")
                ),
            });
        }
        let label_given_model = models
            .models
            .iter()
            .map(|m| {
                let counts: Vec<f64> = labels
                    .iter()
                    .map(|l| f64::from(m.labels.get(l).copied().unwrap_or(0)) + 1.0)
                    .collect();
                let total: f64 = counts.iter().sum();
                counts.into_iter().map(|c| c / total).collect()
            })
            .collect();
        Ok(Categorizer {
            estimator: Estimator::new(models, settings),
            labels,
            label_given_model,
        })
    }

    /// The categories, sorted.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// The index of `label` among [`Categorizer::labels`].
    pub fn label_index(&self, label: &str) -> Option<usize> {
        self.labels.binary_search_by(|l| l.as_str().cmp(label)).ok()
    }

    /// One grasp's evidence from its probes' observations; `None` when no probe has a defined
    /// observation of a controller with models (nothing to categorise by).
    pub fn evidence<'a>(
        &self,
        observations: impl IntoIterator<Item = &'a Observation>,
    ) -> Option<Evidence> {
        let mut sums = vec![0.0; self.labels.len()];
        let mut mixture = vec![0.0; self.labels.len()];
        let mut posterior = Vec::with_capacity(self.estimator.max_models());
        let mut probes = 0;
        for o in observations {
            if !self.estimator.posterior_into(
                o.contact_set,
                o.epsilon,
                o.epsilon_dot,
                &mut posterior,
            ) || posterior.is_empty()
            {
                continue;
            }
            mixture.iter_mut().for_each(|x| *x = 0.0);
            for &(id, p) in &posterior {
                for (x, q) in mixture.iter_mut().zip(&self.label_given_model[id as usize]) {
                    *x += p * q;
                }
            }
            for (s, x) in sums.iter_mut().zip(&mixture) {
                *s += x.ln();
            }
            probes += 1;
        }
        (probes > 0).then(|| Evidence {
            log_scores: sums.into_iter().map(|s| s / probes as f64).collect(),
            probes,
        })
    }
}

/// The accuracy of categorising from k pooled grasps of one object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PooledAccuracy {
    /// Grasps pooled per prediction.
    pub k: usize,
    /// Predictions made: each object's grasps in order, in disjoint groups of k (a label's
    /// last incomplete group left out).
    pub groups: u64,
    /// Predictions that named the true label.
    pub correct: u64,
    /// correct / groups.
    pub accuracy: f64,
    /// Its 95% interval.
    pub accuracy_ci: (f64, f64),
    /// "wilson".
    pub ci_method: String,
    /// The accuracy of always naming the most frequent label among the groups: what knowing
    /// nothing of the grasp achieves.
    pub chance: f64,
    /// Predictions by true label, then predicted label.
    pub confusion: BTreeMap<String, BTreeMap<String, u64>>,
}

/// Haptic categories over a set of grasps (summary.json's `categories`, `graspbag categorize`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CategoryReport {
    /// The categories: the models' labels.
    pub labels: Vec<String>,
    /// Grasps offered.
    pub grasps: u64,
    /// Grasps categorised (a known label among the models', and evidence).
    pub categorized: u64,
    /// Grasps left out because their label is not one of the models' (or unknown).
    pub unknown_label: u64,
    /// Grasps left out because no probe had a defined observation of a controller with models.
    pub no_evidence: u64,
    /// By the number of pooled grasps, [`POOLED_GRASPS`].
    pub pooled: Vec<PooledAccuracy>,
}

impl CategoryReport {
    /// The accuracies of `categorizer` on `grasps` (true label, probes), pooled k at a time for
    /// each k of `ks`; grasps of one label pool in the order given.
    pub fn of<'a, I>(
        categorizer: &Categorizer,
        grasps: impl IntoIterator<Item = (Option<&'a str>, I)>,
        ks: &[usize],
    ) -> CategoryReport
    where
        I: IntoIterator<Item = &'a Observation>,
    {
        let mut tally = Tally::new(categorizer);
        for (label, observations) in grasps {
            tally.add(label, observations);
        }
        tally.report(ks)
    }
}

/// Grasps' evidence gathered one grasp at a time (a dataset's trials as they stream by), for a
/// [`CategoryReport`]: it keeps each grasp's evidence, not its probes.
#[derive(Debug, Clone)]
pub struct Tally<'a> {
    categorizer: &'a Categorizer,
    by_label: Vec<Vec<Evidence>>,
    offered: u64,
    unknown_label: u64,
    no_evidence: u64,
}

impl<'a> Tally<'a> {
    /// No grasps yet.
    pub fn new(categorizer: &'a Categorizer) -> Tally<'a> {
        Tally {
            categorizer,
            by_label: vec![Vec::new(); categorizer.labels().len()],
            offered: 0,
            unknown_label: 0,
            no_evidence: 0,
        }
    }

    /// One grasp of an object labelled `label`, from its probes' observations.
    pub fn add<'o>(
        &mut self,
        label: Option<&str>,
        observations: impl IntoIterator<Item = &'o Observation>,
    ) {
        self.offered += 1;
        let Some(truth) = label.and_then(|l| self.categorizer.label_index(l)) else {
            self.unknown_label += 1;
            return;
        };
        match self.categorizer.evidence(observations) {
            Some(e) => self.by_label[truth].push(e),
            None => self.no_evidence += 1,
        }
    }

    /// The accuracies, pooled k at a time for each k of `ks` (grasps of one label pool in the
    /// order they were added).
    pub fn report(self, ks: &[usize]) -> CategoryReport {
        let labels = self.categorizer.labels();
        let pooled = ks
            .iter()
            .filter(|k| **k > 0)
            .map(|&k| pooled_accuracy(labels, &self.by_label, k))
            .collect();
        CategoryReport {
            labels: labels.to_vec(),
            grasps: self.offered,
            categorized: self.by_label.iter().map(|v| v.len() as u64).sum(),
            unknown_label: self.unknown_label,
            no_evidence: self.no_evidence,
            pooled,
        }
    }
}

fn pooled_accuracy(labels: &[String], by_label: &[Vec<Evidence>], k: usize) -> PooledAccuracy {
    let mut confusion: BTreeMap<String, BTreeMap<String, u64>> = labels
        .iter()
        .map(|t| (t.clone(), labels.iter().map(|p| (p.clone(), 0)).collect()))
        .collect();
    let (mut groups, mut correct, mut largest) = (0u64, 0u64, 0u64);
    for (truth, evidence) in by_label.iter().enumerate() {
        let mut of_label = 0;
        for chunk in evidence.chunks_exact(k) {
            let pooled = chunk[1..]
                .iter()
                .fold(chunk[0].clone(), |acc, e| acc.pooled(e));
            let predicted = pooled.predict();
            *confusion
                .get_mut(&labels[truth])
                .and_then(|row| row.get_mut(&labels[predicted]))
                .expect("every label has a row and a column") += 1;
            of_label += 1;
            correct += u64::from(predicted == truth);
        }
        groups += of_label;
        largest = largest.max(of_label);
    }
    let share = |x: u64| {
        if groups == 0 {
            f64::NAN
        } else {
            x as f64 / groups as f64
        }
    };
    PooledAccuracy {
        k,
        groups,
        correct,
        accuracy: share(correct),
        accuracy_ci: wilson(correct, groups, Z95),
        ci_method: WILSON.to_owned(),
        chance: share(largest),
        confusion,
    }
}

#[cfg(test)]
mod tests;
