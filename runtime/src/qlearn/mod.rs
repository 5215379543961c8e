//! The Q-table a policy carries ([`QTable`]: a row of values and update counts per state, greedy
//! choice, the polynomial-rate update, its JSON) and the Q-learning settings recorded with it
//! ([`QSettings`]). The learning itself is `learn::qlearn`'s, whose docs give the rules.

mod settings;
mod table;

pub use settings::{LearnSettings, QSettings, Temperature};
pub use table::{ACTION_SLOTS, QTable, Row, action_of_slot, slot};
