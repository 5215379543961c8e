//! # replay — validate a policy against recordings
//!
//! Follows each recorded trial while a policy agrees with the log and re-probes in the simulator
//! from the first disagreement (DESIGN.md §6). Not built yet: `graspbag replay` says so and exits 2.
