//! The dataset contract (docs/design.md §4), in one place: what `ingest` writes and `learn` and
//! `replay` read.
//!
//! A dataset is a directory of three tables and a manifest (the layout is in `layout.rs`):
//!
//! - [`TableKind`]: probes, segments and trials, each a directory of one Parquet part per
//!   source; their Arrow schemas ([`probes_schema`], [`segments_schema`], [`trials_schema`]),
//!   spelled out exactly;
//! - [`MANIFEST_FILE`]: the [`Manifest`] — the sources (path relative to the dataset, session,
//!   size, sha256 and those of its files, the topics they were read on, damage, warnings, the
//!   key of their `graspbag` metadata record, their rows per table), the row counts, and each
//!   distinct metadata record once. It is the dataset's
//!   one commit point: a change is a new manifest, replaced in one rename;
//! - [`Dataset`]: a dataset opened for reading, its manifest checked against its tables;
//! - [`Table`]: a typed, streaming column reader of one table that names the part, the column
//!   and the row of every fault.
//!
//! ```
//! use schemas::dataset::{Dataset, Manifest, MANIFEST_FILE};
//! let dir = tempfile::tempdir().unwrap();
//! assert!(Dataset::open_if_any(dir.path()).unwrap().is_none(), "no manifest: no dataset");
//! std::fs::write(dir.path().join(MANIFEST_FILE), Manifest::default().to_json()).unwrap();
//! let dataset = Dataset::open(dir.path()).unwrap();
//! assert_eq!(dataset.manifest().sources.len(), 0);
//! ```

mod columns;
mod compat;
mod layout;
mod manifest;
mod tables;

pub use columns::{Batch, Col, ContactItem, Table};
pub use compat::{check_schema, conform};
pub use layout::{Dataset, LOCK_FILE, PENDING_FILE, Pending, TEMP_PREFIX, try_for_each_on_threads};
pub use manifest::{
    MANIFEST_FORMAT, MANIFEST_VERSION, Manifest, RowCounts, SourceEntry, metadata_key, part_name,
};
pub use tables::*;
