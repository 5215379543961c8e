//! Tabular Q-learning of controller switching (docs/design.md §5; the paper's §5.2 and §6).
//!
//! The agent learns Q(s, a) over states s = (π_c, q) and the actions legal at a decision point
//! ([`Decision::legal_actions`]). Between two decision points it keeps the active controller.
//!
//! - **Reward**: the score max(0, 1 − μ0) of the final grasp at the end of the trial, and nothing
//!   else. A trial whose score was not computed (NaN) teaches nothing at its end.
//! - **Discount** γ per decision, default **γ = 0.9** ([`QSettings::gamma`]): the backup after
//!   decision t is r + γ·max_{a′} Q(s_{t+1}, a′), the max over the actions legal at the next
//!   decision point. With γ = 1 a prototype of this design switched back and forth about 17 times a
//!   trial and learned worse (78% of grasps above 0.8 against 90% at γ = 0.9; docs/design.md §5):
//!   γ < 1 makes every detour cost.
//! - **Learning rate** α = n^(−ω) with n the number of updates of (s, a) so far, this one included,
//!   ω = [`QSettings::learning_rate_exponent`], default **0.6** (polynomial rate; the first update
//!   sets Q to its target). Untried actions count as Q = [`QSettings::q_init`] (default 0) in
//!   the backups' max.
//! - **Exploration**: Boltzmann, P(a | s) ∝ exp(Q(s, a) / T), with the temperature decaying per
//!   trial: T(n) = T_min + (T_0 − T_min)·2^(−n / h), n the number of trials learned so far;
//!   defaults T_0 = **0.4**, T_min = **0.01**, half-life h = **400** trials ([`Temperature`]).
//!   Scores lie in [0, 1], so at T_0 an advantage of 0.4 makes an action e ≈ 2.7 times likelier;
//!   by the 1600th trial T = 0.034 and the agent is nearly greedy. The schedule was chosen by
//!   measurement: docs/results.md (Learning settings).
//! - **The first controller** of a trial is drawn uniformly at random (it is not learned).
//!
//! The online learner [`QLearner`] implements [`Policy`]: it updates from each decision and from
//! [`Policy::end_trial`], and [`learn_online`] drives it through an [`Environment`] trial by trial
//! in order (the paper's protocol). The batch learner [`learn_batch`] learns from a set of
//! [`Transition`]s — logged and re-probed ones, each carrying its [`Source`] — by synchronous
//! sweeps of sample-average backups (value iteration on the empirical transitions, see
//! [`BatchSettings`]).
//!
//! [`Decision::legal_actions`]: crate::state::Decision::legal_actions
//! [`Policy`]: grasp::trial::Policy
//! [`Policy::end_trial`]: grasp::trial::Policy::end_trial
//! [`Environment`]: grasp::trial::Environment

mod batch;
mod online;
mod transitions;

#[cfg(test)]
mod tests;

pub use batch::{BatchReport, BatchSettings, TransitionSet, learn_batch, learn_set};
pub use online::{LearnCounts, OnlineRun, QLearner, learn_online};
pub use runtime::qlearn::{
    ACTION_SLOTS, LearnSettings, QSettings, QTable, Row, Temperature, action_of_slot, slot,
};
pub use transitions::{
    Source, Transition, TransitionBuilder, transitions_from_record, transitions_from_reprobe,
    transitions_from_steps,
};
