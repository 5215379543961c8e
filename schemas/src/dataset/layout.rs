//! The dataset directory and the checks that its manifest and its tables agree.
//!
//! ```text
//! D/manifest.json              the commit point: the sources, each with its rows per table
//! D/probes/<part>.parquet      one part per source, <session>-<sha256 prefix>.parquet
//! D/segments/<part>.parquet
//! D/trials/<part>.parquet
//! D/.lock                      held by the ingest that is writing D
//! D/.pending.json              while (or if) a commit is interrupted: the parts it renamed in
//! ```
//!
//! A part is written once, under a hidden temporary name, and never changes after its rename;
//! a commit writes `.pending.json` (the parts it is about to rename), renames the parts, replaces
//! manifest.json in one rename, and deletes `.pending.json`. So a reader that reads the manifest
//! sees the old dataset or the new one, whole; parts named by `.pending.json` and not by the
//! manifest are an interrupted commit's, which the next ingest removes.

use std::collections::{BTreeSet, HashSet};
use std::fs::File;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{MANIFEST_FILE, Manifest, RowCounts, SourceEntry, Table, TableKind};
use crate::error::Error;

/// The lock file an ingest holds while it writes a dataset.
pub const LOCK_FILE: &str = ".lock";
/// The journal of a commit in progress: the parts it renames into the tables.
pub const PENDING_FILE: &str = ".pending.json";
/// The prefix of the temporary files a writer of a dataset makes (hidden, never a part).
pub const TEMP_PREFIX: &str = ".graspbag-tmp-";
/// The files of the single-file layout (version 1), which this graspbag refuses by name.
const OLD_LAYOUT_FILES: [&str; 3] = ["probes.parquet", "segments.parquet", "trials.parquet"];

/// The largest journal read (a commit of a million sources names fewer bytes).
const JOURNAL_CAP: u64 = 1 << 28;

/// The journal of a commit: the parts (relative to the dataset directory) it renames in.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pending {
    /// `<table>/<part>` of every part the commit adds.
    pub parts: Vec<String>,
}

impl Pending {
    /// Reads `dir/.pending.json`; an absent journal is an empty one.
    pub fn read(dir: &Path) -> Result<Pending, Error> {
        let path = dir.join(PENDING_FILE);
        match crate::input::read_to_string_capped(&path, JOURNAL_CAP) {
            Ok(text) => {
                serde_json::from_str(&text).map_err(|source| Error::Manifest { path, source })
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Pending::default()),
            Err(e) => Err(Error::io(path, e)),
        }
    }
}

/// A dataset whose manifest and tables agree (docs/design.md §4), opened for reading.
#[derive(Debug, Clone)]
pub struct Dataset {
    dir: PathBuf,
    manifest: Manifest,
}

impl Dataset {
    /// Opens the dataset in `dir`; a directory without a manifest is an error that says so.
    pub fn open(dir: &Path) -> Result<Dataset, Error> {
        Dataset::open_if_any(dir)?.ok_or_else(|| Error::Dataset {
            path: dir.to_owned(),
            what: format!("no {MANIFEST_FILE}: not a dataset"),
        })
    }

    /// Opens the dataset in `dir`, `None` when `dir` holds none (absent, or without a manifest
    /// and without tables). Checked:
    /// - the manifest: its format and layout version, sources sorted by session with no
    ///   session, sha256 or file twice, every metadata record a source names present, and row
    ///   counts that are the sum of the sources';
    /// - every source's part in every table: present, a regular file, a Parquet file whose
    ///   footer has the rows the manifest gives it;
    /// - nothing else in the tables' directories: a file the manifest does not name (hidden
    ///   files and the parts of an interrupted commit aside) means the dataset was changed by
    ///   hand, and is named;
    /// - tables without a manifest, and the files of the single-file layout, are refused.
    pub fn open_if_any(dir: &Path) -> Result<Option<Dataset>, Error> {
        if !dir.exists() {
            return Ok(None);
        }
        // Listing first, then the journal, then the manifest: a part listed here that the
        // manifest read afterwards does not name belongs to a commit whose journal is still
        // there (module docs), or to no one.
        let listed = list_tables(dir)?;
        let pending = Pending::read(dir)?;
        let Some(manifest) = Manifest::read(dir)? else {
            if let Some(old) = OLD_LAYOUT_FILES.iter().find(|f| dir.join(f).exists()) {
                return Err(Error::Dataset {
                    path: dir.join(old),
                    what: format!(
                        "a table of the single-file layout without {MANIFEST_FILE}: not a \
                         dataset this graspbag reads or appends to"
                    ),
                });
            }
            if let Some(part) = listed.iter().find(|p| !pending.parts.contains(p)) {
                return Err(Error::Dataset {
                    path: dir.join(part),
                    what: format!(
                        "a table part, but the dataset has no {MANIFEST_FILE}: the tables and \
                         the manifest disagree (restore the manifest, or ingest into a new \
                         directory)"
                    ),
                });
            }
            return Ok(None);
        };
        let dataset = Dataset {
            dir: dir.to_owned(),
            manifest,
        };
        dataset.check_manifest()?;
        let named: HashSet<String> = TableKind::ALL
            .iter()
            .flat_map(|&t| {
                dataset
                    .manifest
                    .sources
                    .iter()
                    .map(move |s| format!("{t}/{}", s.part_name()))
            })
            .collect();
        if let Some(extra) = listed
            .iter()
            .find(|p| !named.contains(*p) && !pending.parts.contains(p))
        {
            return Err(Error::Dataset {
                path: dir.join(extra),
                what: format!(
                    "in the tables, but {MANIFEST_FILE} does not name it: the tables and the \
                     manifest disagree (was the dataset changed by hand?)"
                ),
            });
        }
        dataset.check_parts()?;
        Ok(Some(dataset))
    }

    /// The dataset directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The manifest, the dataset closed.
    pub fn into_manifest(self) -> Manifest {
        self.manifest
    }

    /// Where `source`'s part of `table` is.
    pub fn part_path(&self, table: TableKind, source: &SourceEntry) -> PathBuf {
        self.dir.join(table.name()).join(source.part_name())
    }

    /// The parts of `table`, in manifest (session) order.
    pub fn parts(&self, table: TableKind) -> Vec<PathBuf> {
        self.manifest
            .sources
            .iter()
            .map(|s| self.part_path(table, s))
            .collect()
    }

    /// Where the recording of `source` is: its manifest path, relative to the dataset
    /// directory (or absolute).
    pub fn source_path(&self, source: &SourceEntry) -> PathBuf {
        self.dir.join(&source.path)
    }

    /// `table` opened for streaming, only `columns` read (see [`Table`]).
    pub fn table(&self, table: TableKind, columns: &[&'static str]) -> Result<Table, Error> {
        Table::from_parts(table, self.parts(table), columns)
    }

    fn error(&self, what: String) -> Error {
        Error::Dataset {
            path: self.dir.join(MANIFEST_FILE),
            what,
        }
    }

    fn check_manifest(&self) -> Result<(), Error> {
        let sources = &self.manifest.sources;
        for pair in sources.windows(2) {
            if pair[0].session >= pair[1].session {
                return Err(self.error(format!(
                    "sources are not sorted by session with each session once: {:?} before {:?}",
                    pair[0].session, pair[1].session
                )));
            }
        }
        let mut sha = HashSet::new();
        let mut files = HashSet::new();
        for s in sources {
            if s.session.is_empty() || s.session.contains(['/', '\\']) || s.session.starts_with('.')
            {
                return Err(self.error(format!("session {:?} is not a session name", s.session)));
            }
            if !sha.insert(s.sha256.as_str()) {
                return Err(self.error(format!(
                    "sha256 {} is listed twice (the second time as session {:?})",
                    s.sha256, s.session
                )));
            }
            if let Some(key) = s
                .metadata
                .as_ref()
                .filter(|k| !self.manifest.metadata.contains_key(*k))
            {
                return Err(self.error(format!(
                    "session {:?} names the metadata record {key}, which is not in \"metadata\"",
                    s.session
                )));
            }
            for f in &s.files {
                if !files.insert(f.as_str()) {
                    return Err(self.error(format!(
                        "file sha256 {f} is listed twice (the second time in session {:?})",
                        s.session
                    )));
                }
            }
        }
        let sum = sources
            .iter()
            .fold(RowCounts::default(), |acc, s| acc + s.rows);
        if sum != self.manifest.row_counts {
            return Err(self.error(format!(
                "row_counts {:?} are not the sum of the sources' rows {sum:?}",
                self.manifest.row_counts
            )));
        }
        Ok(())
    }

    /// Every source's part in every table, checked against its footer's row count, on every
    /// core (a footer costs a few syscalls and its decoding: 0.1–0.2 ms); the first error in
    /// manifest order.
    fn check_parts(&self) -> Result<(), Error> {
        let parts: Vec<(TableKind, &SourceEntry)> = TableKind::ALL
            .iter()
            .flat_map(|&t| self.manifest.sources.iter().map(move |s| (t, s)))
            .collect();
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        try_for_each_on_threads(&parts, threads, FOOTER_STACK, |&(table, source)| {
            self.check_part(table, source)
        })
    }

    fn check_part(&self, table: TableKind, source: &SourceEntry) -> Result<(), Error> {
        let path = self.part_path(table, source);
        let rows = part_rows(&path).map_err(|e| match e {
            Error::NotFound { path } => Error::Dataset {
                path,
                what: format!(
                    "missing: {MANIFEST_FILE} gives session {:?} {} rows in {table}",
                    source.session,
                    source.rows_in(table)
                ),
            },
            e => e,
        })?;
        if rows != source.rows_in(table) {
            return Err(Error::Dataset {
                path,
                what: format!(
                    "{rows} rows, but {MANIFEST_FILE} gives session {:?} {} in {table}",
                    source.session,
                    source.rows_in(table)
                ),
            });
        }
        Ok(())
    }
}

/// The stack of the threads that read parts' footers: the main thread's, since a footer is
/// input (one extra thread on two cores).
const FOOTER_STACK: usize = 8 << 20;

/// Runs `f` on every item, on up to `threads` threads of `stack` bytes (the calling thread one
/// of them), each taking a share in order; returns the first error in item order. A thread the
/// system will not give (under an address-space or thread limit) leaves its share to the
/// calling thread: this never fails, nor panics, for want of threads.
pub fn try_for_each_on_threads<T: Sync, E: Send>(
    items: &[T],
    threads: usize,
    stack: usize,
    f: impl Fn(&T) -> Result<(), E> + Sync,
) -> Result<(), E> {
    let per_thread = items.len().div_ceil(threads.max(1)).max(1);
    let f = &f;
    std::thread::scope(|scope| {
        let mut shares = items.chunks(per_thread);
        let own = shares.next().unwrap_or_default();
        let others: Vec<_> = shares
            .map(|share| {
                std::thread::Builder::new()
                    .stack_size(stack)
                    .spawn_scoped(scope, move || share.iter().try_for_each(f))
                    .map_err(|_| share)
            })
            .collect();
        own.iter().try_for_each(f)?;
        others.into_iter().try_for_each(|other| match other {
            Ok(thread) => thread
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
            Err(share) => share.iter().try_for_each(f),
        })
    })
}

/// The rows of a Parquet file, from its footer.
fn part_rows(path: &Path) -> Result<u64, Error> {
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(Error::NotFound {
                path: path.to_owned(),
            });
        }
        Err(e) => return Err(Error::io(path, e)),
    };
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::Dataset {
            path: path.to_owned(),
            what: "not a regular file".into(),
        });
    }
    // Only the row count is wanted: the columns' statistics are not decoded.
    use parquet::file::metadata::{ParquetMetaDataOptions, ParquetStatisticsPolicy};
    let options = ParquetMetaDataOptions::new()
        .with_column_stats_policy(ParquetStatisticsPolicy::SkipAll)
        .with_size_stats_policy(ParquetStatisticsPolicy::SkipAll)
        .with_encoding_stats_policy(ParquetStatisticsPolicy::SkipAll);
    let footer = parquet::file::metadata::ParquetMetaDataReader::new()
        .with_metadata_options(Some(options))
        .parse_and_finish(&file)
        .map_err(|source| Error::Parquet {
            path: path.to_owned(),
            source,
        })?;
    u64::try_from(footer.file_metadata().num_rows()).map_err(|_| Error::Dataset {
        path: path.to_owned(),
        what: "a negative row count in its footer".into(),
    })
}

/// `<table>/<name>` of every visible entry of the tables' directories.
fn list_tables(dir: &Path) -> Result<BTreeSet<String>, Error> {
    let mut listed = BTreeSet::new();
    for table in TableKind::ALL {
        let tdir = dir.join(table.name());
        let entries = match std::fs::read_dir(&tdir) {
            Ok(entries) => entries,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(Error::io(tdir, e)),
        };
        for entry in entries {
            let entry = entry.map_err(|e| Error::io(&tdir, e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if !name.starts_with('.') {
                listed.insert(format!("{table}/{name}"));
            }
        }
    }
    Ok(listed)
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // test set-up writes its inputs plainly
mod tests {
    use super::*;

    fn manifest_with(dir: &Path, json: &str) {
        std::fs::write(dir.join(MANIFEST_FILE), json).unwrap();
    }

    #[test]
    fn the_single_file_layout_and_other_versions_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        manifest_with(
            dir.path(),
            r#"{"graspbag_version": "0.1.0", "sources": [],
                "row_counts": {"probes": 0, "segments": 0, "trials": 0}}"#,
        );
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("single-file layout"), "{e}");
        manifest_with(
            dir.path(),
            r#"{"format": "graspbag-dataset", "version": 4, "sources": []}"#,
        );
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("layout version 4"), "{e}");
        manifest_with(dir.path(), r#"{"format": "graspbag-policy"}"#);
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("not a dataset manifest"), "{e}");
        std::fs::remove_file(dir.path().join(MANIFEST_FILE)).unwrap();
        std::fs::write(dir.path().join("probes.parquet"), b"").unwrap();
        let e = Dataset::open_if_any(dir.path()).unwrap_err().to_string();
        assert!(e.contains("single-file layout"), "{e}");
    }

    /// Every item is visited once, and the error is the first in item order, however the
    /// items are shared between threads.
    #[test]
    fn work_on_threads_gives_the_first_error_in_order() {
        let items: Vec<u32> = (0..100).collect();
        for threads in [1, 2, 3, 16, 200] {
            let seen = std::sync::Mutex::new(Vec::new());
            try_for_each_on_threads(&items, threads, 64 << 10, |&i| {
                seen.lock().unwrap().push(i);
                Ok::<(), u32>(())
            })
            .unwrap();
            let mut seen = seen.into_inner().unwrap();
            seen.sort_unstable();
            assert_eq!(seen, items, "{threads} threads");
            let first = try_for_each_on_threads(&items, threads, 64 << 10, |&i| match i {
                37 | 38 | 90 => Err(i),
                _ => Ok(()),
            });
            assert_eq!(first, Err(37), "{threads} threads");
        }
        assert_eq!(
            try_for_each_on_threads(&[] as &[u32], 4, 64 << 10, |_| Err(1)),
            Ok(())
        );
    }

    #[test]
    fn a_source_naming_a_metadata_record_the_manifest_lacks_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut m = Manifest::default();
        m.sources.push(SourceEntry {
            path: "../a".into(),
            session: "a".into(),
            size: 1,
            sha256: "ab".repeat(32),
            files: Vec::new(),
            topics: crate::topics::Topics::default(),
            partial: false,
            warnings: Vec::new(),
            metadata: Some("cd".repeat(32)),
            rows: RowCounts::default(),
        });
        manifest_with(dir.path(), &m.to_json());
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("session \"a\" names the metadata record cdcd")
                && e.contains("manifest.json"),
            "{e}"
        );
    }

    #[test]
    fn parts_of_an_interrupted_commit_are_not_read_and_unknown_parts_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        manifest_with(dir.path(), &Manifest::default().to_json());
        std::fs::create_dir(dir.path().join("probes")).unwrap();
        std::fs::write(dir.path().join("probes/x-0123.parquet"), b"junk").unwrap();
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("probes/x-0123.parquet") && e.contains("does not name it"),
            "{e}"
        );
        let pending = Pending {
            parts: vec!["probes/x-0123.parquet".into()],
        };
        std::fs::write(
            dir.path().join(PENDING_FILE),
            serde_json::to_string(&pending).unwrap(),
        )
        .unwrap();
        let dataset = Dataset::open(dir.path()).unwrap();
        assert!(dataset.parts(TableKind::Probes).is_empty());
        // Hidden files (temporaries) are never parts.
        std::fs::write(dir.path().join("probes/.graspbag-tmp-1"), b"").unwrap();
        Dataset::open(dir.path()).unwrap();
    }
}
