//! The Q-table and its file format: a [`Row`] of values and update counts per visited state, one
//! slot per action in the order greedy ties are broken ([`slot`]), greedy choice and the
//! polynomial-rate update, and the JSON a policy file holds it in (rows sorted by state, tried
//! actions only, named by [`Action`]'s one spelling).

use std::collections::{BTreeMap, HashMap};

use grasp::contact::ContactSet;
use grasp::trial::Action;
use serde::{Deserialize, Serialize};

use crate::state::{Decision, DecisionKind, State, StateKey, legal_actions};

/// The number of action slots of a Q-table row.
pub const ACTION_SLOTS: usize = 6;

/// The slot of `action` in a row: Switch(T1), Switch(T2), Switch(12), Switch(T12), Keep,
/// Terminate — the order greedy ties are broken in.
pub fn slot(action: Action) -> usize {
    match action {
        Action::Switch(c) => c.index(),
        Action::Keep => 4,
        Action::Terminate => 5,
    }
}

/// The action of slot `i` (see [`slot`]).
pub fn action_of_slot(i: usize) -> Action {
    match i {
        0..=3 => Action::Switch(ContactSet::ALL[i]),
        4 => Action::Keep,
        5 => Action::Terminate,
        _ => panic!("no action slot {i}"),
    }
}

/// Q(s, ·) of one state: a value and an update count per action slot ([`slot`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Row {
    /// Q(s, a) per slot (meaningful where `visits` > 0).
    pub values: [f64; ACTION_SLOTS],
    /// How many updates each Q(s, a) had; 0 = untried.
    pub visits: [u32; ACTION_SLOTS],
}

impl Row {
    /// Q(s, a) when (s, a) was tried.
    pub fn value(&self, action: Action) -> Option<f64> {
        let i = slot(action);
        (self.visits[i] > 0).then_some(self.values[i])
    }

    /// The greedy action of this row at a decision point of `kind` under `controller`, among
    /// the legal actions that were tried, ties broken in the order of [`legal_actions`]; `None`
    /// when no legal action was tried.
    pub fn greedy(&self, controller: ContactSet, kind: DecisionKind) -> Option<Action> {
        let mut best: Option<(Action, f64)> = None;
        for a in legal_actions(controller, kind) {
            if let Some(v) = self.value(a)
                && best.is_none_or(|(_, b)| v > b)
            {
                best = Some((a, v));
            }
        }
        best.map(|(a, _)| a)
    }
}

/// The Q-table: a [`Row`] per visited state.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct QTable {
    rows: HashMap<State, Row>,
}

impl QTable {
    /// An empty table.
    pub fn new() -> QTable {
        QTable::default()
    }

    /// The number of states with a row (states visited at a decision point).
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether no state has a row.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The row of `state`.
    pub fn row(&self, state: &State) -> Option<&Row> {
        self.rows.get(state)
    }

    /// The rows, in no particular order.
    pub fn rows(&self) -> impl Iterator<Item = (&State, &Row)> {
        self.rows.iter()
    }

    /// The number of (state, action) pairs tried.
    pub fn pairs(&self) -> usize {
        self.rows
            .values()
            .map(|r| r.visits.iter().filter(|&&v| v > 0).count())
            .sum()
    }

    /// Q(s, a), or `default` when (s, a) was never tried.
    pub fn value_or(&self, state: &State, action: Action, default: f64) -> f64 {
        self.row(state)
            .and_then(|r| r.value(action))
            .unwrap_or(default)
    }

    /// max over the legal actions of `decision` of Q, untried actions counting as `default`.
    pub fn max_value(&self, decision: &Decision, default: f64) -> f64 {
        decision
            .legal_actions()
            .map(|a| self.value_or(&decision.state, a, default))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The greedy action at `decision` among the legal actions that were tried, ties broken in
    /// the order of [`Decision::legal_actions`]; `None` when no legal action was tried (the state
    /// is unknown to the table).
    pub fn greedy(&self, decision: &Decision) -> Option<Action> {
        self.row(&decision.state)?
            .greedy(decision.state.controller, decision.kind)
    }

    /// The row of the state (`controller`, `pattern`), found without making a [`State`] (so
    /// that a policy's step allocates nothing).
    pub fn row_of(&self, controller: ContactSet, pattern: &[u32]) -> Option<&Row> {
        self.rows.get(&(controller, pattern) as &dyn StateKey)
    }

    /// Moves Q(s, a) towards `target` with the rate n^(−ω); returns the new value.
    pub fn update(&mut self, state: &State, action: Action, target: f64, exponent: f64) -> f64 {
        let row = self.rows.entry(state.clone()).or_default();
        let i = slot(action);
        row.visits[i] = row.visits[i].saturating_add(1);
        let alpha = f64::from(row.visits[i]).powf(-exponent);
        // α = 1 at the first update: Q becomes its target.
        row.values[i] += alpha * (target - row.values[i]);
        row.values[i]
    }

    /// Sets Q(s, a) and its count outright.
    pub fn set(&mut self, state: &State, action: Action, value: f64, visits: u32) {
        let row = self.rows.entry(state.clone()).or_default();
        row.values[slot(action)] = value;
        row.visits[slot(action)] = visits;
    }

    /// The model ids that appear in the table's states, with their controllers.
    pub fn referenced_models(&self) -> impl Iterator<Item = (ContactSet, u32)> + '_ {
        self.rows
            .keys()
            .flat_map(|s| s.pattern.ids().iter().map(move |&id| (s.controller, id)))
    }
}

/// One tried action of a state, as a file holds it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct QEntry {
    value: f64,
    visits: u32,
}

/// One row of a Q-table, as a file holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct QRow {
    state: State,
    actions: BTreeMap<String, QEntry>,
}

impl Serialize for QTable {
    /// A list of rows `{"state": "T12:3,7", "actions": {"switch:T1": {"value", "visits"}, …}}`
    /// sorted by state, tried actions only.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut states: Vec<&State> = self.rows.keys().collect();
        states.sort();
        let rows: Vec<QRow> = states
            .into_iter()
            .map(|state| {
                let row = &self.rows[state];
                let actions = (0..ACTION_SLOTS)
                    .filter(|&i| row.visits[i] > 0)
                    .map(|i| {
                        (
                            action_of_slot(i).to_string(),
                            QEntry {
                                value: row.values[i],
                                visits: row.visits[i],
                            },
                        )
                    })
                    .collect();
                QRow {
                    state: state.clone(),
                    actions,
                }
            })
            .collect();
        rows.serialize(s)
    }
}

impl<'de> Deserialize<'de> for QTable {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let rows = Vec::<QRow>::deserialize(d)?;
        let mut table = QTable::new();
        for row in rows {
            if table.rows.contains_key(&row.state) {
                return Err(D::Error::custom(format!(
                    "state {} appears twice",
                    row.state
                )));
            }
            let mut r = Row::default();
            for (name, entry) in row.actions {
                let action = name.parse::<Action>().map_err(|_| {
                    D::Error::custom(format!("state {}: unknown action {name:?}", row.state))
                })?;
                if action == Action::Switch(row.state.controller) {
                    return Err(D::Error::custom(format!(
                        "state {}: {name} switches to the active controller",
                        row.state
                    )));
                }
                if !entry.value.is_finite() || entry.visits == 0 {
                    return Err(D::Error::custom(format!(
                        "state {}: {name} needs a finite value and visits ≥ 1",
                        row.state
                    )));
                }
                r.values[slot(action)] = entry.value;
                r.visits[slot(action)] = entry.visits;
            }
            table.rows.insert(row.state, r);
        }
        Ok(table)
    }
}
