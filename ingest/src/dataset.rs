//! Writing the dataset directory of [`schemas::dataset`]: the lock, recovery from an
//! interrupted commit, each new source's parts staged under hidden names, and the commit.
//!
//! - **The lock.** An ingest holds an exclusive lock on `D/.lock` from start to end (released
//!   by the kernel if the process dies); a second ingest of `D` fails at once with
//!   [`Error::Locked`] ("another ingest is writing D") instead of waiting.
//! - **Staging.** Each new source's three parts are written, as it is read, to hidden
//!   temporary files in the tables' directories; nothing is renamed until every source is
//!   read, so a failure leaves the dataset as it was.
//! - **The commit.** The new parts are synced to disk, sixteen at a time; `.pending.json`
//!   names the parts about to appear; the parts are renamed into place; manifest.json is
//!   replaced in one rename (the commit point); `.pending.json` is deleted. Old parts are never
//!   rewritten: adding recordings costs the new ones only.
//! - **Recovery** (at the start of every ingest, under the lock): hidden temporaries are
//!   deleted, and so are the parts an interrupted commit's `.pending.json` names that the
//!   manifest does not (that commit did not happen). A kill at any point therefore leaves the
//!   previous dataset, readable as it was, or the new one, whole; and a retry never adds a
//!   source twice, because a source's part is named by its session and sha256.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use schemas::dataset::{
    LOCK_FILE, MANIFEST_FILE, Manifest, PENDING_FILE, Pending, RowCounts, SourceEntry, TEMP_PREFIX,
    TableKind,
};

use crate::assemble::Assembled;
use crate::error::Error;
use crate::options::Pipeline;
use crate::table::{ProbesBuilder, SegmentsBuilder, TableBuilder, TableWriter, TrialsBuilder};

/// The exclusive lock of a dataset directory, held while an ingest writes it.
pub(crate) struct Lock {
    _file: File,
}

/// Creates `dir` if needed and locks it; `created` says whether `dir` was made here.
pub(crate) fn lock(dir: &Path) -> Result<(Lock, bool), Error> {
    let created = !dir.exists();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let path = dir.join(LOCK_FILE);
    let file = File::options()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| Error::io(&path, e))?;
    match file.try_lock() {
        Ok(()) => Ok((Lock { _file: file }, created)),
        Err(std::fs::TryLockError::WouldBlock) => Err(Error::Locked {
            dir: dir.to_owned(),
        }),
        Err(std::fs::TryLockError::Error(e)) => Err(Error::io(path, e)),
    }
}

/// Undoes what an interrupted ingest left (module docs); returns the files it deleted.
pub(crate) fn recover(dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let mut removed = Vec::new();
    for sub in
        std::iter::once(dir.to_owned()).chain(TableKind::ALL.iter().map(|t| dir.join(t.name())))
    {
        let entries = match std::fs::read_dir(&sub) {
            Ok(entries) => entries,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(Error::io(sub, e)),
        };
        for entry in entries {
            let entry = entry.map_err(|e| Error::io(&sub, e))?;
            if entry.file_name().to_string_lossy().starts_with(TEMP_PREFIX) {
                let path = entry.path();
                std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
                removed.push(path);
            }
        }
    }
    let pending_path = dir.join(PENDING_FILE);
    if pending_path.exists() {
        let pending = Pending::read(dir).map_err(|source| Error::Read { source })?;
        let manifest = Manifest::read(dir)
            .map_err(|source| Error::Read { source })?
            .unwrap_or_default();
        let committed: std::collections::HashSet<String> = TableKind::ALL
            .iter()
            .flat_map(|t| {
                manifest
                    .sources
                    .iter()
                    .map(move |s| format!("{t}/{}", s.part_name()))
            })
            .collect();
        for part in pending.parts.iter().filter(|p| !committed.contains(*p)) {
            let path = dir.join(part);
            match std::fs::remove_file(&path) {
                Ok(()) => removed.push(path),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(Error::io(path, e)),
            }
        }
        std::fs::remove_file(&pending_path).map_err(|e| Error::io(&pending_path, e))?;
        removed.push(pending_path);
        sync_dir(dir)?;
    }
    Ok(removed)
}

/// Where the crash test stops an ingest, as a kill would (nothing is cleaned up after it).
#[derive(Debug, Default)]
pub(crate) struct Faults {
    /// Stop at the write or rename of this ordinal (0-based); never when `None`.
    #[cfg(test)]
    pub(crate) stop_at: Option<usize>,
    #[cfg(test)]
    pub(crate) steps: std::sync::atomic::AtomicUsize,
    /// Read every recording whole, never streamed (the reference of the streaming test).
    #[cfg(test)]
    pub(crate) whole: bool,
    /// Recordings streamed.
    #[cfg(test)]
    pub(crate) streamed: std::sync::atomic::AtomicUsize,
    /// The pipeline of every recording, whatever their number.
    #[cfg(test)]
    pub(crate) pipeline: Option<Pipeline>,
    /// A recording read whole is read in memory, never spilled (the reference of the spill).
    #[cfg(test)]
    pub(crate) in_memory: bool,
    /// The runs of a spill, in bytes, when not [`crate::whole::RUN_BYTES`].
    #[cfg(test)]
    pub(crate) run_bytes: Option<usize>,
}

impl Faults {
    /// Whether recordings may be streamed ([`crate::stream`]).
    #[cfg_attr(not(test), allow(clippy::unused_self))]
    pub(crate) fn may_stream(&self) -> bool {
        #[cfg(test)]
        if self.whole {
            return false;
        }
        true
    }

    /// The pipeline of the recordings: `chosen`, unless a test forces one.
    #[cfg_attr(not(test), allow(clippy::unused_self))]
    pub(crate) fn pipeline(&self, chosen: Pipeline) -> Pipeline {
        #[cfg(test)]
        if let Some(forced) = self.pipeline {
            return forced;
        }
        chosen
    }

    /// The runs, in bytes, of a recording read whole and spilled ([`crate::whole`]); `None`
    /// when a test reads it in memory instead.
    #[cfg_attr(not(test), allow(clippy::unused_self))]
    pub(crate) fn spill_runs(&self) -> Option<usize> {
        #[cfg(test)]
        if self.in_memory {
            return None;
        }
        #[cfg(test)]
        if let Some(n) = self.run_bytes {
            return Some(n);
        }
        Some(crate::whole::RUN_BYTES)
    }

    /// One recording was streamed.
    #[cfg_attr(not(test), allow(clippy::unused_self))]
    pub(crate) fn streamed(&self) {
        #[cfg(test)]
        self.streamed
            .fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    }

    /// One write or rename, of `path`, is done.
    #[cfg_attr(not(test), allow(clippy::unused_self))]
    fn step(&self, path: &Path) -> Result<(), Error> {
        #[cfg(test)]
        {
            let n = self.steps.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            if self.stop_at == Some(n) {
                return Err(Error::AbortedForTest {
                    path: path.to_owned(),
                });
            }
        }
        let _ = path;
        Ok(())
    }
}

/// The `graspbag` metadata records of the sources an ingest adds, each kept once by its key
/// ([`schemas::dataset::metadata_key`]): a record is handed in as soon as its recording is
/// read, so memory holds the distinct records, not one per recording.
#[derive(Default)]
pub(crate) struct Records(Mutex<BTreeMap<String, serde_json::Value>>);

impl Records {
    /// Keeps `record`, unless an equal one is kept already; returns its key.
    pub(crate) fn keep(&self, record: serde_json::Value) -> String {
        let key = schemas::dataset::metadata_key(&record);
        let mut records = self
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        records.entry(key.clone()).or_insert(record);
        key
    }

    /// The records, for the commit.
    fn into_inner(self) -> BTreeMap<String, serde_json::Value> {
        self.0
            .into_inner()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// One new source's parts, written and synced under hidden names.
pub(crate) struct Staged {
    /// Its manifest entry (rows filled in).
    pub(crate) entry: SourceEntry,
    /// (temporary file, part) of each table.
    parts: Vec<(tempfile::TempPath, PathBuf)>,
}

impl Staged {
    /// Leaves the temporary files where they are, as a killed process would.
    fn abandon(self) {
        for (tmp, _) in self.parts {
            let _ = tmp.keep();
        }
    }
}

/// Writes `rows` as `entry`'s parts of the dataset in `dir` (module docs: staging).
pub(crate) fn stage(
    dir: &Path,
    entry: SourceEntry,
    rows: &mut Assembled,
    pipeline: Pipeline,
    faults: &Faults,
) -> Result<Staged, Error> {
    let mut parts = PartWriters::new(dir, pipeline)?;
    parts.append(&entry.session, rows)?;
    parts.stage(dir, entry, faults)
}

/// The three parts of one new source being written, under hidden names in the tables'
/// directories, rows appended as they come (a recording's trials as they are assembled).
pub(crate) struct PartWriters {
    probes: (TableWriter<ProbesBuilder>, tempfile::TempPath),
    segments: (TableWriter<SegmentsBuilder>, tempfile::TempPath),
    trials: (TableWriter<TrialsBuilder>, tempfile::TempPath),
}

fn temp_part<B: TableBuilder>(
    dir: &Path,
    table: TableKind,
    pipeline: Pipeline,
) -> Result<(TableWriter<B>, tempfile::TempPath), Error> {
    let tdir = dir.join(table.name());
    std::fs::create_dir_all(&tdir).map_err(|e| Error::io(&tdir, e))?;
    let tmp = tempfile::Builder::new()
        .prefix(TEMP_PREFIX)
        .suffix(".parquet")
        .tempfile_in(&tdir)
        .map_err(|e| Error::io(&tdir, e))?;
    let (file, tmp) = tmp.into_parts();
    Ok((TableWriter::<B>::new(file, &tmp, pipeline)?, tmp))
}

impl PartWriters {
    /// Opens the three temporary parts in the dataset `dir`. The probes part, nearly all of
    /// the bytes, is encoded as `pipeline` says; the two small ones inline.
    pub(crate) fn new(dir: &Path, pipeline: Pipeline) -> Result<PartWriters, Error> {
        Ok(PartWriters {
            probes: temp_part(dir, TableKind::Probes, pipeline)?,
            segments: temp_part(dir, TableKind::Segments, Pipeline::Inline)?,
            trials: temp_part(dir, TableKind::Trials, Pipeline::Inline)?,
        })
    }

    /// Appends `rows`' probes, segments and trials (of `session`), leaving them empty; their
    /// warnings stay.
    pub(crate) fn append(&mut self, session: &str, rows: &mut Assembled) -> Result<(), Error> {
        for row in rows.probes.drain(..) {
            self.probes.0.append(session, &row)?;
        }
        for row in rows.segments.drain(..) {
            self.segments.0.append(session, &row)?;
        }
        for row in rows.trials.drain(..) {
            self.trials.0.append(session, &row)?;
        }
        Ok(())
    }

    /// Closes and syncs the parts as `entry`'s (their row counts filled in).
    pub(crate) fn stage(
        self,
        dir: &Path,
        mut entry: SourceEntry,
        faults: &Faults,
    ) -> Result<Staged, Error> {
        let part = entry.part_name();
        let target = |table: TableKind| dir.join(table.name()).join(&part);
        let mut parts = Vec::with_capacity(3);
        let mut stopped = false;
        let mut closed = |n: Result<u64, Error>, tmp: tempfile::TempPath, table| {
            let n = n?;
            let fault = faults.step(&tmp);
            stopped = fault.is_err();
            parts.push((tmp, target(table)));
            fault.map(|()| n)
        };
        let counts = (|| {
            Ok::<_, Error>(RowCounts {
                probes: closed(self.probes.0.close(), self.probes.1, TableKind::Probes)?,
                segments: closed(
                    self.segments.0.close(),
                    self.segments.1,
                    TableKind::Segments,
                )?,
                trials: closed(self.trials.0.close(), self.trials.1, TableKind::Trials)?,
            })
        })();
        match counts {
            Ok(counts) => {
                entry.rows = counts;
                Ok(Staged { entry, parts })
            }
            Err(e) => {
                // A stop at a step leaves what a kill would.
                if stopped {
                    Staged { entry, parts }.abandon();
                }
                Err(e)
            }
        }
    }
}

/// Commits `staged` onto the dataset whose manifest is `old` (module docs: the commit), with
/// the metadata records of `records` that the new sources name. Returns the new row counts.
pub(crate) fn commit(
    dir: &Path,
    old: Manifest,
    staged: Vec<Staged>,
    records: Records,
    faults: &Faults,
) -> Result<RowCounts, Error> {
    let mut manifest = old;
    let mut records = records.into_inner();
    for key in staged.iter().filter_map(|s| s.entry.metadata.as_ref()) {
        if let Some(record) = records.remove(key) {
            manifest.metadata.insert(key.clone(), record);
        }
    }
    let pending = Pending {
        parts: staged
            .iter()
            .flat_map(|s| TableKind::ALL.map(|t| format!("{t}/{}", s.entry.part_name())))
            .collect(),
    };
    manifest
        .sources
        .extend(staged.iter().map(|s| s.entry.clone()));
    manifest.sources.sort_by(|a, b| a.session.cmp(&b.session));
    manifest.row_counts = manifest
        .sources
        .iter()
        .fold(RowCounts::default(), |acc, s| acc + s.rows);
    manifest.graspbag_version = env!("CARGO_PKG_VERSION").to_string();

    let abandon = |staged: Vec<Staged>, e: Error| -> Error {
        staged.into_iter().for_each(Staged::abandon);
        e
    };
    let parts: Vec<&Path> = staged
        .iter()
        .flat_map(|s| s.parts.iter().map(|(tmp, _)| tmp.as_ref()))
        .collect();
    sync_files(&parts)?;
    let pending_path = dir.join(PENDING_FILE);
    let json = serde_json::to_string_pretty(&pending).expect("a journal serialises");
    schemas::atomic::write(&pending_path, json.as_bytes())
        .map_err(|e| Error::io(&pending_path, e))?;
    if let Err(e) = sync_dir(dir).and_then(|()| faults.step(&pending_path)) {
        return Err(abandon(staged, e));
    }
    let mut staged = staged;
    let mut tdirs = Vec::new();
    while let Some(mut source) = staged.pop() {
        while let Some((tmp, part)) = source.parts.pop() {
            tmp.persist(&part).map_err(|e| Error::io(&part, e.error))?;
            if let Some(d) = part
                .parent()
                .filter(|d| !tdirs.iter().any(|t: &PathBuf| t == d))
            {
                tdirs.push(d.to_owned());
            }
            if let Err(e) = faults.step(&part) {
                staged.push(source);
                return Err(abandon(staged, e));
            }
        }
    }
    for d in &tdirs {
        sync_dir(d)?;
    }
    let manifest_path = dir.join(MANIFEST_FILE);
    write_manifest(&manifest_path, &manifest).map_err(|e| Error::io(&manifest_path, e))?;
    sync_dir(dir)?;
    faults.step(&manifest_path)?;
    std::fs::remove_file(&pending_path).map_err(|e| Error::io(&pending_path, e))?;
    sync_dir(dir)?;
    faults.step(&pending_path)?;
    Ok(manifest.row_counts)
}

/// Writes `manifest` to `path` atomically, serialised straight into the file.
fn write_manifest(path: &Path, manifest: &Manifest) -> std::io::Result<()> {
    let mut out = schemas::atomic::AtomicFile::create(path)?;
    let mut writer = std::io::BufWriter::new(out.file());
    manifest.write_json(&mut writer)?;
    writer.flush()?;
    drop(writer);
    out.commit()
}

/// Threads that sync the new parts: they wait on the disk, not on the cores.
const SYNC_THREADS: usize = 16;
/// Their stacks: a sync needs little, and sixteen of the default 2 MiB took 32 MB of address
/// space (under the 128 MB test, a thread that could not be had).
const SYNC_STACK: usize = 256 << 10;

/// Syncs `files` to disk, many at a time: the file system commits concurrent syncs together.
/// (One sync per part on the thread that wrote it, as it was closed, kept the cores waiting on
/// the disk for a fifth of an ingest of many small recordings: docs/decisions.md §4.) The
/// first error names its file.
fn sync_files(files: &[&Path]) -> Result<(), Error> {
    schemas::dataset::try_for_each_on_threads(files, SYNC_THREADS, SYNC_STACK, |path| {
        File::options()
            .write(true)
            .open(path)
            .and_then(|f| f.sync_all())
            .map_err(|e| Error::io(path, e))
    })
}

/// Syncs a directory, so that the renames in it are on disk.
fn sync_dir(dir: &Path) -> Result<(), Error> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| Error::io(dir, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parts are synced many at a time, and a part that cannot be synced is an error
    /// naming it, whichever thread met it.
    #[test]
    fn syncing_parts_names_the_one_that_failed() {
        let dir = tempfile::tempdir().unwrap();
        let parts: Vec<PathBuf> = (0..40).map(|i| dir.path().join(format!("p{i}"))).collect();
        for p in &parts {
            File::create(p).unwrap();
        }
        let all: Vec<&Path> = parts.iter().map(PathBuf::as_path).collect();
        sync_files(&all).unwrap();
        sync_files(&[]).unwrap();
        std::fs::remove_file(&parts[33]).unwrap();
        let err = sync_files(&all).unwrap_err();
        assert!(
            matches!(&err, Error::Io { path, .. } if path == &parts[33]),
            "{err}"
        );
    }
}
