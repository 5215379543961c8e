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

/// The transitions from one (state, action) as a [`TransitionSet`] keeps them: their number, the
/// exact sum of their rewards, and how many led to each next decision point (by id). Their
/// sample-average backup is (Σ r + γ·Σ_d n_d·max Q(d)) / n, so this is all a sweep needs.
#[derive(Debug, Clone, Default)]
struct Summary {
    transitions: u64,
    rewards: ExactSum,
    next: HashMap<u32, u64>,
}

/// The exact sum of finite f64s, rounded to the nearest f64 (ties to even) only when read: the
/// non-overlapping partials of Shewchuk's algorithm, as Python's `math.fsum` keeps them. The sum
/// read does not depend on the order the numbers were added in (so a set built in parts, or
/// from shards, learns the table of one built at once). A handful of partials holds the sum of
/// any number of scores in [0, 1].
#[derive(Debug, Clone, Default)]
struct ExactSum {
    partials: Vec<f64>,
}

impl ExactSum {
    /// Adds the finite `x` (an overflowing sum is not kept exact).
    fn add(&mut self, mut x: f64) {
        let mut kept = 0;
        for j in 0..self.partials.len() {
            let mut y = self.partials[j];
            if x.abs() < y.abs() {
                std::mem::swap(&mut x, &mut y);
            }
            let hi = x + y;
            let lo = y - (hi - x);
            if lo != 0.0 {
                self.partials[kept] = lo;
                kept += 1;
            }
            x = hi;
        }
        self.partials.truncate(kept);
        if x != 0.0 {
            self.partials.push(x);
        }
    }

    /// The sum, rounded to the nearest f64, ties to even (`math.fsum`'s final step).
    fn value(&self) -> f64 {
        let p = &self.partials;
        let mut n = p.len();
        if n == 0 {
            return 0.0;
        }
        n -= 1;
        let mut hi = p[n];
        let mut lo = 0.0;
        while n > 0 {
            let x = hi;
            n -= 1;
            let y = p[n];
            hi = x + y;
            lo = y - (hi - x);
            if lo != 0.0 {
                break;
            }
        }
        // Half-way between two f64s, the partials below decide the rounding.
        if n > 0 && ((lo < 0.0 && p[n - 1] < 0.0) || (lo > 0.0 && p[n - 1] > 0.0)) {
            let y = lo * 2.0;
            let x = hi + y;
            if y == x - hi {
                hi = x;
            }
        }
        hi
    }
}

/// Transitions summarised for batch learning ("transitions that can be summarised", issue 14):
/// each distinct state and next decision point stored once, and under each (state, action) the
/// number of its transitions, the exact sum of their rewards and the count of each next
/// decision point. Memory grows with the distinct (state, action, next decision)
/// triples, not with the transitions; the table learned does not depend on the order they
/// were added in.
#[derive(Debug, Clone, Default)]
pub struct TransitionSet {
    states: Vec<State>,
    state_ids: HashMap<State, u32>,
    decisions: Vec<Decision>,
    decision_ids: HashMap<Decision, u32>,
    groups: HashMap<(u32, usize), Summary>,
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

    /// Transitions held from `source`.
    pub fn count_of(&self, source: Source) -> usize {
        self.by_source.get(&source).copied().unwrap_or(0)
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

    /// Adds one transition (its reward must be finite).
    pub fn push(&mut self, t: &Transition) {
        let state = self.state_id(&t.state);
        let next = t.next_state.as_ref().map(|d| self.decision_id(d));
        let summary = self.groups.entry((state, slot(t.action))).or_default();
        summary.transitions += 1;
        if t.reward != 0.0 {
            summary.rewards.add(t.reward);
        }
        if let Some(d) = next {
            *summary.next.entry(d).or_insert(0) += 1;
        }
        *self.by_source.entry(t.source).or_insert(0) += 1;
        self.len += 1;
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
/// every backup (Σ r + γ·Σ_d n_d·max Q(d)) / n, both in parallel. Each backup sums over its next
/// decision points in the order of their states (then kinds), and its rewards exactly, so the
/// table depends neither on the number of threads nor on the order of the transitions.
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
    // The decision points' rank in (state, kind) order: the order each backup sums them in.
    let mut by_rank: Vec<u32> = (0..set.decisions.len() as u32).collect();
    by_rank.sort_by(|&a, &b| {
        let (a, b) = (&set.decisions[a as usize], &set.decisions[b as usize]);
        a.state.cmp(&b.state).then(kind_rank(a).cmp(&kind_rank(b)))
    });
    let mut rank = vec![0u32; by_rank.len()];
    for (r, &d) in by_rank.iter().enumerate() {
        rank[d as usize] = r as u32;
    }
    // Each key's backup: its transitions, its rewards' sum, its next decisions and their counts.
    struct Backup {
        transitions: f64,
        rewards: f64,
        next: Vec<(u32, f64)>,
    }
    let backups: Vec<Backup> = keys
        .iter()
        .map(|k| {
            let summary = &set.groups[k];
            let mut next: Vec<(u32, f64)> =
                summary.next.iter().map(|(&d, &n)| (d, n as f64)).collect();
            next.sort_by_key(|&(d, _)| rank[d as usize]);
            Backup {
                transitions: summary.transitions as f64,
                rewards: summary.rewards.value(),
                next,
            }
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
        let next: Vec<f64> = backups
            .par_iter()
            .map(|b| {
                let onward: f64 = b.next.iter().map(|&(d, n)| n * best[d as usize]).sum();
                (b.rewards + q.gamma * onward) / b.transitions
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
    for (&(state, i), value) in keys.iter().zip(&values) {
        let visits = set.groups[&(state, i)].transitions;
        table.set(
            &set.states[state as usize],
            action_of_slot(i),
            *value,
            u32::try_from(visits).unwrap_or(u32::MAX),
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

/// A decision point's kind as a rank (converged first).
fn kind_rank(d: &Decision) -> u8 {
    match d.kind {
        crate::state::DecisionKind::Converged => 0,
        crate::state::DecisionKind::PatternChanged => 1,
    }
}

#[cfg(test)]
mod tests {
    use super::ExactSum;

    fn fsum(xs: &[f64]) -> f64 {
        let mut sum = ExactSum::default();
        xs.iter().for_each(|&x| sum.add(x));
        sum.value()
    }

    /// `math.fsum`'s own examples: the exact sum, rounded once.
    #[test]
    fn the_sum_is_exact_and_rounded_once() {
        assert_eq!(fsum(&[0.1; 10]), 1.0);
        assert_eq!(fsum(&[1e16, 1.0, -1e16]), 1.0);
        assert_eq!(fsum(&[1.0, 1e100, 1.0, -1e100]), 2.0);
        // Half-way between two f64s: the partial below rounds it up.
        assert_eq!(fsum(&[1e16, 1.0, 1e-16]), 10000000000000002.0);
        assert_eq!(fsum(&[]), 0.0);
        assert_eq!(fsum(&[0.25, -0.25]), 0.0);
    }

    /// 20,000 scores in [0, 1] sum to the same bits in any order, within rounding of the naive
    /// sum.
    #[test]
    fn the_sum_does_not_depend_on_the_order() {
        use rand::seq::SliceRandom;
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut scores: Vec<f64> = (0..20_000).map(|_| rng.random::<f64>()).collect();
        let forward = fsum(&scores);
        scores.reverse();
        assert_eq!(fsum(&scores).to_bits(), forward.to_bits());
        scores.shuffle(&mut rng);
        assert_eq!(fsum(&scores).to_bits(), forward.to_bits());
        let naive: f64 = scores.iter().sum();
        assert!((naive - forward).abs() < 1e-9, "{naive} {forward}");
    }
}
