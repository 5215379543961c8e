//! Batch Q-learning from a fixed set of transitions ([`learn_batch`], offline learning): value
//! iteration on the empirical transitions by synchronous sweeps of sample-average backups
//! ([`BatchSettings`]), with a report of what it used ([`BatchReport`]).

use std::collections::{BTreeMap, HashMap};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{QSettings, QTable, Source, Transition, action_of_slot, slot};
use crate::state::{Decision, State};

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
///
/// The transitions are indexed once — each (state, action) tried, each distinct next decision
/// point and the tried actions legal there — so that a sweep is arithmetic on arrays: the max at
/// every next decision, then every backup, both in parallel. A backup sums its transitions in
/// their given order, so the table does not depend on the number of threads, and it is the one a
/// sweep over the transitions themselves computes, bit for bit.
pub fn learn_batch(
    transitions: &[Transition],
    q: &QSettings,
    batch: &BatchSettings,
) -> (QTable, BatchReport) {
    let mut by_source = BTreeMap::new();
    for t in transitions {
        *by_source.entry(t.source).or_insert(0) += 1;
    }
    // Group the transitions by (state, action slot), in sorted key order.
    let mut groups: HashMap<(State, usize), Vec<usize>> = HashMap::new();
    for (i, t) in transitions.iter().enumerate() {
        groups
            .entry((t.state.clone(), slot(t.action)))
            .or_default()
            .push(i);
    }
    let mut keys: Vec<(State, usize)> = groups.keys().cloned().collect();
    keys.sort();
    let key_index: HashMap<&(State, usize), usize> =
        keys.iter().enumerate().map(|(i, k)| (k, i)).collect();
    // Each distinct next decision point: its legal actions' keys (`None`: untried, q_init).
    let mut decision_index: HashMap<&Decision, usize> = HashMap::new();
    let mut decisions: Vec<Vec<Option<usize>>> = Vec::new();
    // Each key's transitions, in order: (reward, next decision).
    let members: Vec<Vec<(f64, Option<usize>)>> = keys
        .iter()
        .map(|key| {
            groups[key]
                .iter()
                .map(|&j| {
                    let t = &transitions[j];
                    let next = t.next_state.as_ref().map(|d| {
                        *decision_index.entry(d).or_insert_with(|| {
                            decisions.push(
                                d.legal_actions()
                                    .map(|a| key_index.get(&(d.state.clone(), slot(a))).copied())
                                    .collect(),
                            );
                            decisions.len() - 1
                        })
                    });
                    (t.reward, next)
                })
                .collect()
        })
        .collect();
    let mut values = vec![q.q_init; keys.len()];
    let mut sweeps = 0;
    let mut last_change = 0.0;
    while sweeps < batch.max_sweeps {
        let best: Vec<f64> = decisions
            .par_iter()
            .map(|legal| {
                legal
                    .iter()
                    .map(|k| k.map_or(q.q_init, |k| values[k]))
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .collect();
        let next: Vec<f64> = members
            .par_iter()
            .map(|of| {
                let total: f64 = of
                    .iter()
                    .map(|&(reward, next)| reward + next.map_or(0.0, |d| q.gamma * best[d]))
                    .sum();
                total / of.len() as f64
            })
            .collect();
        let change = values
            .iter()
            .zip(&next)
            .map(|(old, new)| (new - old).abs())
            .fold(0.0, f64::max);
        values = next;
        sweeps += 1;
        last_change = change;
        if change <= batch.tolerance {
            break;
        }
    }
    let mut table = QTable::new();
    for ((state, i), (value, of)) in keys.iter().zip(values.iter().zip(&members)) {
        table.set(state, action_of_slot(*i), *value, of.len() as u32);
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
