//! The dataset directory: manifest.json, the merge of old and new rows, and the atomic commit.
//!
//! Every output is first written to a temporary file in the dataset directory (named
//! `.graspbag-tmp-<pid>-<table>`), synced, and renamed into place only when all three tables
//! and the manifest are complete; manifest.json is renamed last. Temporary files that an
//! interrupted ingest left behind are deleted by the next one. Rows of sessions already in the
//! dataset are streamed from the old tables batch by batch and merged with the new sessions'
//! rows in session order, so every table stays sorted as docs/design.md §4 requires.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::{Array, RecordBatch, StringArray};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use schemas::dataset::{
    MANIFEST_FILE, Manifest, PROBES_FILE, RowCounts, SEGMENTS_FILE, TRIALS_FILE,
};

use crate::assemble::Assembled;
use crate::error::Error;
use crate::table::{
    BATCH_ROWS, ProbesBuilder, SegmentsBuilder, TableBuilder, TableWriter, TrialsBuilder,
};

const TMP_PREFIX: &str = ".graspbag-tmp-";

/// Reads `dir/manifest.json`; an absent manifest is an empty dataset.
pub(crate) fn read_manifest(dir: &Path) -> Result<Option<Manifest>, Error> {
    Manifest::read(dir).map_err(|e| match e {
        schemas::error::Error::Manifest { path, source } => Error::Manifest { path, source },
        source => Error::Read { source },
    })
}

/// Deletes temporary files an interrupted ingest left in `dir`.
pub fn remove_stale_temporaries(dir: &Path) -> Result<(), Error> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        if entry.file_name().to_string_lossy().starts_with(TMP_PREFIX) {
            let path = entry.path();
            std::fs::remove_file(&path).map_err(|e| Error::io(path, e))?;
        }
    }
    Ok(())
}

/// The rows of one new session.
pub struct NewSession<'a> {
    /// Its name.
    pub session: &'a str,
    /// Its rows.
    pub rows: &'a Assembled,
}

/// Temporary files of one commit; deleted on drop unless committed.
struct Temporaries {
    files: Vec<(PathBuf, PathBuf)>,
    keep: bool,
}

impl Drop for Temporaries {
    fn drop(&mut self) {
        if !self.keep {
            for (tmp, _) in &self.files {
                let _ = std::fs::remove_file(tmp);
            }
        }
    }
}

/// Rewrites the dataset in `dir` with the old rows plus `new` (sessions sorted by name, none of
/// them in the old tables) and `manifest`, atomically as far as the file system allows.
/// `abort_after_temp` stops after the first temporary file, leaving it behind as a crash would.
pub fn write_dataset(
    dir: &Path,
    had_tables: bool,
    new: &[NewSession<'_>],
    mut manifest: Manifest,
    abort_after_temp: bool,
) -> Result<RowCounts, Error> {
    let pid = std::process::id();
    let mut temps = Temporaries {
        files: Vec::new(),
        keep: false,
    };
    let mut temp = |name: &str| -> PathBuf {
        let tmp = dir.join(format!("{TMP_PREFIX}{pid}-{name}"));
        temps.files.push((tmp.clone(), dir.join(name)));
        tmp
    };
    let tmp_probes = temp(PROBES_FILE);
    let tmp_segments = temp(SEGMENTS_FILE);
    let tmp_trials = temp(TRIALS_FILE);
    let tmp_manifest = temp(MANIFEST_FILE);

    let old = |name: &str| had_tables.then(|| dir.join(name));
    let probes =
        merge_table::<ProbesBuilder>(old(PROBES_FILE).as_deref(), &tmp_probes, new, |a| &a.probes)?;
    #[cfg(test)]
    if abort_after_temp {
        temps.keep = true;
        return Err(Error::AbortedForTest { path: tmp_probes });
    }
    #[cfg(not(test))]
    let _ = abort_after_temp;
    let segments =
        merge_table::<SegmentsBuilder>(old(SEGMENTS_FILE).as_deref(), &tmp_segments, new, |a| {
            &a.segments
        })?;
    let trials =
        merge_table::<TrialsBuilder>(old(TRIALS_FILE).as_deref(), &tmp_trials, new, |a| &a.trials)?;
    manifest.row_counts = RowCounts {
        probes,
        segments,
        trials,
    };
    manifest.graspbag_version = env!("CARGO_PKG_VERSION").to_string();
    let mut json = serde_json::to_string_pretty(&manifest).expect("a manifest serialises");
    json.push('\n');
    {
        use std::io::Write;
        let mut f = File::create(&tmp_manifest).map_err(|e| Error::io(&tmp_manifest, e))?;
        f.write_all(json.as_bytes())
            .and_then(|()| f.sync_all())
            .map_err(|e| Error::io(&tmp_manifest, e))?;
    }
    // Commit: the tables, then the manifest.
    for (tmp, dest) in &temps.files {
        std::fs::rename(tmp, dest).map_err(|e| Error::io(dest, e))?;
    }
    temps.keep = true;
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(manifest.row_counts)
}

/// Writes `tmp` with the rows of `old` (if any) and of `new`, merged in session order.
fn merge_table<B: TableBuilder>(
    old: Option<&Path>,
    tmp: &Path,
    new: &[NewSession<'_>],
    rows: fn(&Assembled) -> &Vec<B::Row>,
) -> Result<u64, Error> {
    let mut writer = TableWriter::<B>::create(tmp)?;
    let mut pending = new.iter().peekable();
    let emit = |writer: &mut TableWriter<B>, s: &NewSession<'_>| -> Result<(), Error> {
        for row in rows(s.rows) {
            writer.append(s.session, row)?;
        }
        Ok(())
    };
    if let Some(old) = old.filter(|p| p.exists()) {
        for batch in read_table::<B>(old)? {
            let batch = batch?;
            for (session, slice) in session_runs(&batch, old)? {
                while let Some(s) = pending.next_if(|s| s.session < session.as_str()) {
                    emit(&mut writer, s)?;
                }
                writer.append_batch(&slice)?;
            }
        }
    }
    for s in pending {
        emit(&mut writer, s)?;
    }
    writer.close()
}

/// Streams the batches of an existing table, checking its schema.
fn read_table<B: TableBuilder>(
    path: &Path,
) -> Result<impl Iterator<Item = Result<RecordBatch, Error>>, Error> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|source| Error::Parquet {
            path: path.to_owned(),
            source,
        })?
        .with_batch_size(BATCH_ROWS);
    let expected = B::schema();
    if builder.schema().fields() != expected.fields() {
        return Err(Error::IncompatibleTable {
            path: path.to_owned(),
            what: format!(
                "its schema is {:?}, expected {:?}",
                builder.schema().fields(),
                expected.fields()
            ),
        });
    }
    let reader = builder.build().map_err(|source| Error::Parquet {
        path: path.to_owned(),
        source,
    })?;
    let path = path.to_owned();
    Ok(reader.map(move |b| {
        b.map_err(|source| Error::Arrow {
            path: path.clone(),
            source,
        })
    }))
}

/// Splits a batch into runs of one session (column 0).
fn session_runs(batch: &RecordBatch, path: &Path) -> Result<Vec<(String, RecordBatch)>, Error> {
    let sessions = batch
        .column(0)
        .as_any()
        .downcast_ref::<StringArray>()
        .ok_or_else(|| Error::IncompatibleTable {
            path: path.to_owned(),
            what: "column 0 is not the session".into(),
        })?;
    let mut runs = Vec::new();
    let mut start = 0;
    for i in 1..=sessions.len() {
        if i == sessions.len() || sessions.value(i) != sessions.value(start) {
            runs.push((
                sessions.value(start).to_string(),
                batch.slice(start, i - start),
            ));
            start = i;
        }
    }
    Ok(runs)
}

/// Sessions of `new` sorted by name, for [`write_dataset`].
pub fn sorted_sessions<'a>(new: &'a [(String, Assembled)]) -> Vec<NewSession<'a>> {
    let by_name: BTreeMap<&str, &Assembled> = new.iter().map(|(s, a)| (s.as_str(), a)).collect();
    by_name
        .into_iter()
        .map(|(session, rows)| NewSession { session, rows })
        .collect()
}
