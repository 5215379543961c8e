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

/// One transition as a [`TransitionSet`] keeps it: its reward and its next decision point's id.
type Member = (f64, Option<u32>);

/// Transitions kept compactly for batch learning ("transitions that can be summarised", issue
/// 14): each distinct state and next decision point stored once, and each transition as its
/// reward and next decision under its (state, action), in the order added — 16 bytes a
/// transition, against two states' worth for a [`Transition`].
#[derive(Debug, Clone, Default)]
pub struct TransitionSet {
    states: Vec<State>,
    state_ids: HashMap<State, u32>,
    decisions: Vec<Decision>,
    decision_ids: HashMap<Decision, u32>,
    groups: HashMap<(u32, usize), Vec<Member>>,
    by_source: BTreeMap<Source, usize>,
    len: usize,
}

impl TransitionSet {
    /// No transitions.
    pub fn new() -> TransitionSet {
        TransitionSet::default()
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn state_id(&mut self, state: &State) -> u32 {
        if let Some(&id) = self.state_ids.get(state) {
            return id;
        }
        let id = self.states.len() as u32;
        self.states.push(state.clone());
        self.state_ids.insert(state.clone(), id);
        id
    }

    fn decision_id(&mut self, decision: &Decision) -> u32 {
        if let Some(&id) = self.decision_ids.get(decision) {
            return id;
        }
        let id = self.decisions.len() as u32;
        self.decisions.push(decision.clone());
        self.decision_ids.insert(decision.clone(), id);
        id
    }

    /// Adds one transition after those held.
    pub fn push(&mut self, t: &Transition) {
        let state = self.state_id(&t.state);
        let next = t.next_state.as_ref().map(|d| self.decision_id(d));
        self.groups
            .entry((state, slot(t.action)))
            .or_default()
            .push((t.reward, next));
        *self.by_source.entry(t.source).or_insert(0) += 1;
        self.len += 1;
    }

    /// Adds `other`'s transitions after those held.
    pub fn append(&mut self, other: TransitionSet) {
        let states: Vec<u32> = other.states.iter().map(|s| self.state_id(s)).collect();
        let decisions: Vec<u32> = other
            .decisions
            .iter()
            .map(|d| self.decision_id(d))
            .collect();
        let mut groups: Vec<_> = other.groups.into_iter().collect();
        groups.sort_by_key(|((s, a), _)| (*s, *a));
        for ((s, a), members) in groups {
            self.groups
                .entry((states[s as usize], a))
                .or_default()
                .extend(
                    members
                        .into_iter()
                        .map(|(r, d)| (r, d.map(|d| decisions[d as usize]))),
                );
        }
        for (source, n) in other.by_source {
            *self.by_source.entry(source).or_insert(0) += n;
        }
        self.len += other.len;
    }
}

impl<'a> FromIterator<&'a Transition> for TransitionSet {
    fn from_iter<I: IntoIterator<Item = &'a Transition>>(iter: I) -> Self {
        let mut set = TransitionSet::new();
        for t in iter {
            set.push(t);
        }
        set
    }
}

/// Learns a Q-table from `transitions` by sweeps of sample-average backups ([`BatchSettings`]):
/// [`learn_set`] of them.
pub fn learn_batch(
    transitions: &[Transition],
    q: &QSettings,
    batch: &BatchSettings,
) -> (QTable, BatchReport) {
    learn_set(&transitions.iter().collect(), q, batch)
}

/// Learns a Q-table from the transitions of `set` by sweeps of sample-average backups
/// ([`BatchSettings`]). Every transition given is used: reading them right (legal actions,
/// finite rewards) is the caller's business, as
/// [`transitions_from_record`](super::transitions_from_record) does it.
///
/// Each (state, action) tried, each next decision point and the tried actions legal there are
/// indexed once, so that a sweep is arithmetic on arrays: the max at every next decision, then
/// every backup, both in parallel. A backup sums its transitions in the order they were added,
/// so the table does not depend on the number of threads, and it is the one a sweep over the
/// transitions themselves computes, bit for bit.
pub fn learn_set(
    set: &TransitionSet,
    q: &QSettings,
    batch: &BatchSettings,
) -> (QTable, BatchReport) {
    // The (state, action) keys in (State, slot) order.
    let mut keys: Vec<(u32, usize)> = set.groups.keys().copied().collect();
    keys.sort_by(|a, b| {
        set.states[a.0 as usize]
            .cmp(&set.states[b.0 as usize])
            .then(a.1.cmp(&b.1))
    });
    let key_index: HashMap<(u32, usize), usize> =
        keys.iter().enumerate().map(|(i, k)| (*k, i)).collect();
    // Each next decision point: its legal actions' keys (`None`: untried, q_init).
    let decisions: Vec<Vec<Option<usize>>> = set
        .decisions
        .iter()
        .map(|d| {
            let state = set.state_ids.get(&d.state);
            d.legal_actions()
                .map(|a| state.and_then(|&s| key_index.get(&(s, slot(a))).copied()))
                .collect()
        })
        .collect();
    let members: Vec<&Vec<Member>> = keys.iter().map(|k| &set.groups[k]).collect();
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
                    .map(|&(reward, next)| {
                        reward + next.map_or(0.0, |d| q.gamma * best[d as usize])
                    })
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
    for (&(state, i), (value, of)) in keys.iter().zip(values.iter().zip(&members)) {
        table.set(
            &set.states[state as usize],
            action_of_slot(i),
            *value,
            of.len() as u32,
        );
    }
    (
        table,
        BatchReport {
            transitions: set.by_source.clone(),
            sweeps,
            last_change,
        },
    )
}
