//! The one end-to-end test binary of the `graspbag` CLI (docs/style.md "Tests": fewer test binaries
//! link faster). Each module tests one part of the command line through
//! `env!("CARGO_BIN_EXE_graspbag")`, or, for the study, through the library as the binary runs it;
//! `support` holds what they share. Snapshots of what a person reads are in `snapshots/`
//! (insta; a missing or changed snapshot fails, and under `CI` none is written).
//!
//! Run a part with `cargo test --release --test e2e -- replay::`.

#![allow(clippy::disallowed_methods)] // test set-up writes its inputs plainly

mod cli;
mod conform;
mod dataset;
mod export;
mod figures;
mod foreign;
mod offline;
mod outputs;
mod policy;
/// ingest's test recordings (the three protocol topics written by hand).
#[path = "../../ingest/tests/support/mod.rs"]
#[allow(dead_code)]
mod recordings;
mod replay;
mod runtime;
mod scale;
mod shards;
mod study;
mod support;
mod trial_log;
mod validate;
