//! # grasp — the domain core
//!
//! Section numbers (§N) in this crate's docs are those of docs/design.md; "the paper" is
//! docs/paper.md.
//!
//! Contact sets, observations and actions, the wrench residual ε and its gradient, the control
//! basis Π = {π_T1, π_T2, π_12, π_T12}, μ0, and the traits that cross crates (docs/design.md §1, §3).
//! Pure functions, no I/O.
//!
//! ```
//! use grasp::contact::ContactSet;
//! assert_eq!(ContactSet::ALL.map(|c| c.as_str()), ["T1", "T2", "12", "T12"]);
//! ```

#![deny(missing_docs)]

pub mod contact;
pub mod controller;
pub mod epsilon;
pub mod log;
pub mod math;
pub mod mu0;
pub mod policies;
pub mod show;
pub mod stats;
pub mod trial;
