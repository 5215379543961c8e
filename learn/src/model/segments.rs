//! The input of model fitting: the (ε, ε̇) observations of one converged segment of one
//! controller, with its trial's object label — read from a live [`TrialRecord`]'s log
//! ([`SegmentObservations::from_record`]) or from a dataset's tables
//! ([`crate::offline::read_segments`]).

use grasp::contact::ContactSet;
use grasp::log::{Timeline, protocol_events};
use grasp::trial::TrialRecord;
use serde::{Deserialize, Serialize};

/// The observations of one segment of one controller — the input of model fitting, from a live
/// [`TrialRecord`] ([`SegmentObservations::from_record`]) or from a dataset's tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentObservations {
    /// The segment's controller π_c.
    pub controller: ContactSet,
    /// The object label of the trial ("cylinder", "cube", …), when known.
    pub label: Option<String>,
    /// (εⱼ, ε̇ⱼ) per probe of the segment, in probe order. Pairs with a NaN are skipped by the fit.
    pub observations: Vec<(f64, f64)>,
}

impl SegmentObservations {
    /// The **converged** segments of a trial as it ran: the segments its log has
    /// ([`grasp::log`], docs/design.md §4), each with the observations of its probes up to its
    /// convergence. The label is the object's, `None` when it is "".
    pub fn from_record(record: &TrialRecord) -> Vec<SegmentObservations> {
        let label = (!record.object.label.is_empty()).then(|| record.object.label.clone());
        let (timeline, _) = Timeline::from_events(
            record.steps.iter().map(|s| s.observation.probe_index),
            protocol_events(record),
            None,
        );
        timeline
            .segments()
            .iter()
            .filter(|seg| seg.converged)
            .map(|seg| SegmentObservations {
                controller: seg.contact_set,
                label: label.clone(),
                observations: record
                    .steps
                    .iter()
                    .filter(|s| seg.contains(s.observation.probe_index))
                    .map(|s| (s.observation.epsilon, s.observation.epsilon_dot))
                    .collect(),
            })
            .collect()
    }
}
