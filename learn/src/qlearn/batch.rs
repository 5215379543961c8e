//! Batch Q-learning from a fixed set of transitions ([`learn_batch`], offline learning): value
//! iteration on the empirical transitions by synchronous sweeps of sample-average backups
//! ([`BatchSettings`]), with a report of what it used ([`BatchReport`]).

use std::collections::{BTreeMap, HashMap};

use serde::{Deserialize, Serialize};

use super::{QSettings, QTable, Source, Transition, action_of_slot, slot};
use crate::state::State;

/// How the batch learner sweeps its transitions.
///
/// Each sweep replaces every tried Q(s, a) at once by the mean over the transitions from (s, a)
/// of r + γ·max_{a′} Q(s′, a′), the max over the actions legal at s′ and tried in the data
/// (untried ones count as [`QSettings::q_init`]); Q starts at `q_init`. This is value iteration on
/// the empirical transition model, so it converges geometrically (by γ per sweep) to the fixed
/// point regardless of the order of the transitions; it stops after [`BatchSettings::max_sweeps`]
/// sweeps (default 200: 0.9²⁰⁰ ≈ 7e-10) or when no value moved by more than
/// [`BatchSettings::tolerance`] (default 1e-9). The stored visit count is the number of
/// transitions from (s, a).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BatchSettings {
    /// The most sweeps (default 200).
    pub max_sweeps: usize,
    /// Stop when a sweep moves no value by more than this (default 1e-9).
    pub tolerance: f64,
}

impl Default for BatchSettings {
    fn default() -> Self {
        BatchSettings {
            max_sweeps: 200,
            tolerance: 1e-9,
        }
    }
}

/// What batch learning used and did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchReport {
    /// Transitions used, by source ("log", "reprobe", "online").
    pub transitions: BTreeMap<Source, usize>,
    /// Sweeps made.
    pub sweeps: usize,
    /// The largest change in the last sweep.
    pub last_change: f64,
}

/// Learns a Q-table from `transitions` by sweeps of sample-average backups ([`BatchSettings`]).
/// Every transition given is used: reading them right (legal actions, finite rewards) is the
/// caller's business, as [`transitions_from_record`](super::transitions_from_record) does it.
pub fn learn_batch(
    transitions: &[Transition],
    q: &QSettings,
    batch: &BatchSettings,
) -> (QTable, BatchReport) {
    let mut by_source = BTreeMap::new();
    for t in transitions {
        *by_source.entry(t.source).or_insert(0) += 1;
    }
    // Group the transitions by (state, action slot).
    let mut groups: HashMap<(State, usize), Vec<usize>> = HashMap::new();
    for (i, t) in transitions.iter().enumerate() {
        groups
            .entry((t.state.clone(), slot(t.action)))
            .or_default()
            .push(i);
    }
    let mut keys: Vec<(State, usize)> = groups.keys().cloned().collect();
    keys.sort();
    let mut table = QTable::new();
    for (state, i) in &keys {
        let n = groups[&(state.clone(), *i)].len() as u32;
        table.set(state, action_of_slot(*i), q.q_init, n);
    }
    let mut sweeps = 0;
    let mut last_change = 0.0;
    while sweeps < batch.max_sweeps {
        let mut next = table.clone();
        let mut change: f64 = 0.0;
        for key in &keys {
            let members = &groups[key];
            let total: f64 = members
                .iter()
                .map(|&j| {
                    let t = &transitions[j];
                    t.reward
                        + t.next_state
                            .as_ref()
                            .map_or(0.0, |d| q.gamma * table.max_value(d, q.q_init))
                })
                .sum();
            let value = total / members.len() as f64;
            let old = table.value_or(&key.0, action_of_slot(key.1), q.q_init);
            change = change.max((value - old).abs());
            next.set(&key.0, action_of_slot(key.1), value, members.len() as u32);
        }
        table = next;
        sweeps += 1;
        last_change = change;
        if change <= batch.tolerance {
            break;
        }
    }
    (
        table,
        BatchReport {
            transitions: by_source,
            sweeps,
            last_change,
        },
    )
}
