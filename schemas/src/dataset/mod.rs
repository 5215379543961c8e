//! The dataset contract (docs/design.md §4), in one place: what `ingest` writes and `learn` and
//! `replay` read.
//!
//! A dataset is a directory of three Parquet tables and a manifest:
//!
//! - [`PROBES_FILE`], [`SEGMENTS_FILE`], [`TRIALS_FILE`]: their Arrow schemas
//!   ([`probes_schema`], [`segments_schema`], [`trials_schema`]), spelled out exactly;
//! - [`MANIFEST_FILE`]: the [`Manifest`] — the sources (path, session, size, sha256, the topics
//!   they were read on, damage, warnings, their `graspbag` metadata record) and the row counts;
//! - [`Table`]: a typed, streaming column reader of one table that names the file, the column
//!   and the row of every fault.
//!
//! ```
//! use schemas::dataset::{Manifest, MANIFEST_FILE};
//! let dir = tempfile::tempdir().unwrap();
//! assert!(Manifest::read(dir.path()).unwrap().is_none(), "no manifest: an empty dataset");
//! std::fs::write(dir.path().join(MANIFEST_FILE), r#"{"graspbag_version": "0.1.0",
//!     "sources": [], "row_counts": {"probes": 0, "segments": 0, "trials": 0}}"#).unwrap();
//! assert_eq!(Manifest::read(dir.path()).unwrap().unwrap().sources.len(), 0);
//! ```

mod columns;
mod compat;
pub use compat::{check_schema, conform};
mod manifest;
mod tables;

pub use columns::{Batch, Col, Table};
pub use manifest::{Manifest, RowCounts, SourceEntry};
pub use tables::*;
