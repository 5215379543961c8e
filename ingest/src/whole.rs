//! A recording read whole in bounded memory (issue 14): where streaming cannot give the rows of
//! assembling the whole recording (`stream.rs`: damage, a late or out-of-order event, a
//! conflict), its messages are spilled to an unnamed temporary file in the dataset directory
//! (for [`crate::TrialReader`], in the system's temporary directory), in runs sorted by (trial
//! id, file order), and the runs are merged back one trial at a time.
//!
//! The rows and warnings are those of [`crate::assemble::assemble`] on the whole recording, byte
//! for byte (a test holds the two to each other): repeats are dropped within their trial (a
//! repeat has its original's payload, so its trial); the first conflict in file order is the
//! error; and with damage, a first merge finds every trial's span, so that the damage rule can
//! read a trial's neighbours in log time, before a second merge assembles the trials it keeps.
//!
//! Memory holds one run being filled (at most [`RUN_BYTES`] of messages), a read buffer per run
//! (16 KiB to 4 MiB each, 16 MiB in all), one trial's events, and 64 bytes a trial for the
//! damage spans — not the recording. The spill takes about the recording's uncompressed size on
//! the dataset's disk while the recording is read, and nothing after: it has no name, and the
//! kernel frees it when ingest closes it or dies.
//!
//! A recording whose channels of one topic have different schemas is not read this way (`None`):
//! a repeat's payload could then decode to another trial on another channel. It is read whole
//! in memory, as before.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use crate::assemble::{self, Assembled, Conflict, TrialFiler};
use crate::dataset::PartWriters;
use crate::error::Error;
use crate::events::Event;
use crate::options::{IngestOptions, Pipeline};
use crate::source::{self, Decoding, Item, Messages, Seen, Topic};
use crate::stream::RowSink;

/// The most bytes of spilled messages one run holds in memory before it is sorted and written.
pub(crate) const RUN_BYTES: usize = 16 << 20;
/// The read buffers of a merge, all runs together (each 16 KiB at least, 4 MiB at most).
const MERGE_BYTES: usize = 16 << 20;

/// A recording read whole into its sink (a new source's three parts, not yet staged).
pub(crate) struct Whole<S> {
    /// The sink, every row handed to it.
    pub parts: S,
    /// What reading and assembly had to say, as a whole read in memory gives it.
    pub warnings: Vec<String>,
    /// The `graspbag` Metadata record as a JSON object.
    pub metadata: Option<serde_json::Value>,
    /// Damage was found (some trials may be missing).
    pub partial: bool,
}

/// Reads the recording at `path` whole into new parts of the dataset `dir`, its messages
/// spilled there in runs of `run_bytes` (module docs); `None` for a recording whose channels
/// of one topic have different schemas. Errors are those of reading it whole in memory.
pub(crate) fn write_whole(
    path: &Path,
    options: &IngestOptions,
    dir: &Path,
    pipeline: Pipeline,
    run_bytes: usize,
) -> Result<Option<Whole<PartWriters>>, Error> {
    read_whole_into(
        path,
        options,
        dir,
        || PartWriters::new(dir, pipeline),
        run_bytes,
    )
}

/// Reads the recording at `path` whole into the sink that `sink` makes, its messages spilled
/// to an unnamed file in `spill_dir` in runs of `run_bytes` (module docs); `None` for a
/// recording whose channels of one topic have different schemas. Errors are those of reading
/// it whole in memory.
pub(crate) fn read_whole_into<S: RowSink>(
    path: &Path,
    options: &IngestOptions,
    spill_dir: &Path,
    sink: impl FnOnce() -> Result<S, Error>,
    run_bytes: usize,
) -> Result<Option<Whole<S>>, Error> {
    let mut messages = Messages::open(path, options)?;
    let metadata = messages.metadata_record().map(source::metadata_json);
    let mut spill = Spill::new(path, spill_dir, run_bytes)?;
    let mut decodings: [Option<Decoding>; 3] = Default::default();
    let mut warnings = Vec::new();
    let mut damage = Vec::new();
    let mut undecodable = Seen::default();
    let (mut seq, mut decoded) = (0u64, 0u64);
    while let Some(item) = messages.next_item()? {
        let m = match item {
            Item::Warning(w) => {
                warnings.push(w);
                continue;
            }
            Item::Damage(d) => {
                damage.push(d);
                continue;
            }
            Item::Message(m) => m,
        };
        let decoding = m.decoding();
        match &decodings[topic_code(m.topic) as usize] {
            Some(first) if !first.same_as(&decoding) => return Ok(None),
            Some(_) => {}
            None => decodings[topic_code(m.topic) as usize] = Some(decoding),
        }
        let hash = source::payload_hash(m.topic, &m.data);
        match m.decode(path) {
            Ok(body) => {
                spill.push(body.trial_id(), seq, m.log_time, hash, m.topic, &m.data)?;
                decoded += 1;
            }
            // A repeat of a payload that does not decode is no more damage.
            Err(d) => {
                if undecodable.insert(hash) {
                    damage.push(d);
                }
            }
        }
        seq += 1;
    }
    warnings.extend(damage.iter().map(|d| d.what.clone()));
    if decoded == 0 {
        return Err(source::nothing_decoded(
            path,
            &source::wanted(options),
            warnings.first(),
        ));
    }
    if let Some(d) = damage.first().filter(|_| options.strict) {
        return Err(Error::Damaged {
            path: path.to_owned(),
            what: d.what.clone(),
        });
    }
    spill.finish()?;

    // The first conflict in file order, and the events' own warnings, from the pass that files
    // every trial.
    let mut filed = Filed::default();
    let mut dropped: Vec<(u32, String)> = Vec::new();
    let first_pass = !damage.is_empty();
    if first_pass {
        let mut spans = Vec::new();
        spill.each_trial(&decodings, |mut filer| {
            filed.take(&mut filer);
            spans.extend(filer.span());
            Ok(())
        })?;
        if let Some((_, c)) = filed.conflict {
            return Err(crate::conflict_error(path, c));
        }
        dropped = assemble::damaged(&mut spans, &damage);
    }
    let session = source::session_name(path);
    let mut parts = sink()?;
    let keep_logs = parts.keep_logs();
    let mut rows = Assembled::default();
    spill.each_trial(&decodings, |mut filer| {
        if !first_pass {
            filed.take(&mut filer);
        }
        let kept = dropped
            .binary_search_by_key(&filer.trial_id(), |(id, _)| *id)
            .is_err();
        // After a conflict the recording is an error: no more rows are wanted.
        if kept && filed.conflict.is_none() {
            filer.assemble(crate::measured_mu0, keep_logs, &mut rows);
            parts.take(&session, &mut rows)?;
        }
        Ok(())
    })?;
    let Filed {
        conflict,
        warnings: mut event_warnings,
    } = filed;
    if let Some((_, c)) = conflict {
        return Err(crate::conflict_error(path, c));
    }
    // As `assemble` gives them: the events' warnings in file order, the dropped trials', then
    // each trial's.
    event_warnings.sort_by_key(|(seq, _)| *seq);
    warnings.extend(event_warnings.into_iter().map(|(_, w)| w));
    warnings.extend(
        dropped
            .iter()
            .map(|(id, what)| assemble::dropped_warning(*id, what)),
    );
    warnings.append(&mut rows.warnings);
    Ok(Some(Whole {
        parts,
        warnings,
        metadata,
        partial: !damage.is_empty(),
    }))
}

/// What filing every trial found beyond its rows.
#[derive(Default)]
struct Filed {
    /// The first conflict in file order, with its position.
    conflict: Option<(u64, Conflict)>,
    /// The events' own warnings, with their positions.
    warnings: Vec<(u64, String)>,
}

impl Filed {
    fn take(&mut self, filer: &mut TrialFiler) {
        if let Some(c) = filer.conflict.take()
            && self.conflict.as_ref().is_none_or(|first| c.0 < first.0)
        {
            self.conflict = Some(c);
        }
        self.warnings.append(&mut filer.warnings);
    }
}

fn topic_code(topic: Topic) -> u8 {
    match topic {
        Topic::Probe => 0,
        Topic::Controller => 1,
        Topic::Trial => 2,
    }
}

/// A spilled message's header: trial id (u32), position in file order (u64), log time (u64),
/// payload hash (u128), topic code (u8), payload length (u32), little-endian; the payload
/// follows.
const HEADER: usize = 4 + 8 + 8 + 16 + 1 + 4;

/// One spilled message, read back.
struct Spilled {
    trial_id: u32,
    seq: u64,
    log_time: u64,
    hash: u128,
    topic: u8,
    payload: Vec<u8>,
}

/// The spill file: sorted runs of a recording's messages (module docs).
struct Spill {
    file: File,
    /// The recording, and the directory the spill is in (it has no name of its own), for errors.
    path: PathBuf,
    dir: PathBuf,
    run_bytes: usize,
    /// The run being filled, its messages as they came.
    run: Vec<u8>,
    /// (trial id, position in file order, offset in `run`) of each of its messages.
    index: Vec<(u32, u64, usize)>,
    /// (offset, length) of each run written.
    runs: Vec<(u64, u64)>,
    written: u64,
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"))
}

fn u64_at(bytes: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
}

impl Spill {
    fn new(path: &Path, dir: &Path, run_bytes: usize) -> Result<Spill, Error> {
        let file = tempfile::tempfile_in(dir).map_err(|source| Error::Spill {
            path: path.to_owned(),
            dir: dir.to_owned(),
            source,
        })?;
        Ok(Spill {
            file,
            path: path.to_owned(),
            dir: dir.to_owned(),
            run_bytes,
            run: Vec::new(),
            index: Vec::new(),
            runs: Vec::new(),
            written: 0,
        })
    }

    fn error(&self, e: std::io::Error) -> Error {
        Error::Spill {
            path: self.path.clone(),
            dir: self.dir.clone(),
            source: e,
        }
    }

    fn push(
        &mut self,
        trial_id: u32,
        seq: u64,
        log_time: u64,
        hash: u128,
        topic: Topic,
        payload: &[u8],
    ) -> Result<(), Error> {
        let len = u32::try_from(payload.len()).map_err(|_| {
            self.error(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "a message of 4 GiB or more",
            ))
        })?;
        self.index.push((trial_id, seq, self.run.len()));
        self.run.extend_from_slice(&trial_id.to_le_bytes());
        self.run.extend_from_slice(&seq.to_le_bytes());
        self.run.extend_from_slice(&log_time.to_le_bytes());
        self.run.extend_from_slice(&hash.to_le_bytes());
        self.run.push(topic_code(topic));
        self.run.extend_from_slice(&len.to_le_bytes());
        self.run.extend_from_slice(payload);
        if self.run.len() >= self.run_bytes {
            self.write_run()?;
        }
        Ok(())
    }

    /// Sorts the run being filled by (trial id, file order) and writes it out.
    fn write_run(&mut self) -> Result<(), Error> {
        if self.index.is_empty() {
            return Ok(());
        }
        self.index
            .sort_unstable_by_key(|&(trial_id, seq, _)| (trial_id, seq));
        let mut out = BufWriter::with_capacity(1 << 20, &self.file);
        let run = &self.run;
        let written = self.index.iter().try_for_each(|&(_, _, at)| {
            let len = u32_at(run, at + HEADER - 4) as usize;
            out.write_all(&run[at..at + HEADER + len])
        });
        let flushed = written.and_then(|()| out.flush());
        drop(out);
        flushed.map_err(|e| self.error(e))?;
        let len = self.run.len() as u64;
        self.runs.push((self.written, len));
        self.written += len;
        self.run.clear();
        self.index.clear();
        Ok(())
    }

    /// Writes the last run; the spill is complete.
    fn finish(&mut self) -> Result<(), Error> {
        self.write_run()?;
        self.run = Vec::new();
        self.index = Vec::new();
        Ok(())
    }

    /// Hands `f` each trial's events, filed (repeats dropped), in trial-id order.
    fn each_trial(
        &self,
        decodings: &[Option<Decoding>; 3],
        mut f: impl FnMut(TrialFiler) -> Result<(), Error>,
    ) -> Result<(), Error> {
        let mut merge = Merge::new(&self.file, &self.runs).map_err(|e| self.error(e))?;
        let mut trial: Option<(TrialFiler, Seen)> = None;
        while let Some(m) = merge.next().map_err(|e| self.error(e))? {
            if trial.as_ref().map(|(t, _)| t.trial_id()) != Some(m.trial_id)
                && let Some((filer, _)) = trial.take()
            {
                f(filer)?;
            }
            let (filer, seen) =
                trial.get_or_insert_with(|| (TrialFiler::new(m.trial_id), Seen::default()));
            if !seen.insert(m.hash) {
                continue;
            }
            let body = decodings[m.topic as usize]
                .as_ref()
                .and_then(|d| d.decode(&m.payload))
                .ok_or_else(|| {
                    self.error(std::io::Error::new(
                        std::io::ErrorKind::InvalidData,
                        "a spilled message no longer decodes",
                    ))
                })?;
            filer.push(
                m.seq,
                Event {
                    log_time: m.log_time,
                    body,
                },
            );
        }
        if let Some((filer, _)) = trial {
            f(filer)?;
        }
        Ok(())
    }
}

/// One run of the spill, read back through its buffer.
struct Run {
    /// The next byte of the file to read, and the run's end.
    pos: u64,
    end: u64,
    buf: Vec<u8>,
    /// The unread bytes of `buf`.
    lo: usize,
    hi: usize,
}

impl Run {
    /// Makes `need` unread bytes available; `false` at the run's end, between messages.
    fn fill(&mut self, file: &File, need: usize) -> std::io::Result<bool> {
        if self.hi - self.lo >= need {
            return Ok(true);
        }
        self.buf.copy_within(self.lo..self.hi, 0);
        self.hi -= self.lo;
        self.lo = 0;
        if self.buf.len() < need {
            self.buf.resize(need, 0);
        }
        while self.hi < need {
            let left = self.end - self.pos;
            if left == 0 {
                return if self.hi == 0 {
                    Ok(false)
                } else {
                    Err(std::io::Error::new(
                        std::io::ErrorKind::UnexpectedEof,
                        "the spill ends inside a message",
                    ))
                };
            }
            let room = (self.buf.len() - self.hi).min(usize::try_from(left).unwrap_or(usize::MAX));
            let n = file.read_at(&mut self.buf[self.hi..self.hi + room], self.pos)?;
            if n == 0 {
                return Err(std::io::ErrorKind::UnexpectedEof.into());
            }
            self.hi += n;
            self.pos += n as u64;
        }
        Ok(true)
    }

    fn next(&mut self, file: &File) -> std::io::Result<Option<Spilled>> {
        if !self.fill(file, HEADER)? {
            return Ok(None);
        }
        let h = &self.buf[self.lo..self.lo + HEADER];
        let len = u32_at(h, HEADER - 4) as usize;
        let (trial_id, seq, log_time) = (u32_at(h, 0), u64_at(h, 4), u64_at(h, 12));
        let hash = u128::from_le_bytes(h[20..36].try_into().expect("16 bytes"));
        let topic = h[36];
        if !self.fill(file, HEADER + len)? {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        let at = self.lo + HEADER;
        let payload = self.buf[at..at + len].to_vec();
        self.lo = at + len;
        Ok(Some(Spilled {
            trial_id,
            seq,
            log_time,
            hash,
            topic,
            payload,
        }))
    }
}

/// The runs merged by (trial id, file order).
struct Merge<'f> {
    file: &'f File,
    runs: Vec<Run>,
    heads: Vec<Option<Spilled>>,
    order: BinaryHeap<Reverse<(u32, u64, usize)>>,
}

impl<'f> Merge<'f> {
    fn new(file: &'f File, runs: &[(u64, u64)]) -> std::io::Result<Merge<'f>> {
        let buf = (MERGE_BYTES / runs.len().max(1)).clamp(16 << 10, 4 << 20);
        let mut merge = Merge {
            file,
            runs: runs
                .iter()
                .map(|&(at, len)| Run {
                    pos: at,
                    end: at + len,
                    buf: vec![0; buf],
                    lo: 0,
                    hi: 0,
                })
                .collect(),
            heads: Vec::with_capacity(runs.len()),
            order: BinaryHeap::with_capacity(runs.len()),
        };
        for i in 0..merge.runs.len() {
            let head = merge.runs[i].next(file)?;
            if let Some(m) = &head {
                merge.order.push(Reverse((m.trial_id, m.seq, i)));
            }
            merge.heads.push(head);
        }
        Ok(merge)
    }

    fn next(&mut self) -> std::io::Result<Option<Spilled>> {
        let Some(Reverse((_, _, i))) = self.order.pop() else {
            return Ok(None);
        };
        let next = self.runs[i].next(self.file)?;
        if let Some(m) = &next {
            self.order.push(Reverse((m.trial_id, m.seq, i)));
        }
        Ok(std::mem::replace(&mut self.heads[i], next))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Messages spilled in many runs come back in (trial id, file order), each with its
    /// header and payload intact, a payload larger than a run's read buffer included.
    #[test]
    fn spilled_runs_merge_back_by_trial_then_file_order() {
        let dir = tempfile::tempdir().unwrap();
        let mut spill = Spill::new(Path::new("rec.mcap"), dir.path(), 1000).unwrap();
        let payload = |seq: u64| -> Vec<u8> {
            let len = if seq == 77 {
                40_000
            } else {
                (seq * 37 % 300) as usize
            };
            (0..len).map(|i| (i as u64 ^ seq) as u8).collect()
        };
        let trial_of = |seq: u64| (seq * 7919 % 13) as u32;
        let topics = [Topic::Probe, Topic::Controller, Topic::Trial];
        for seq in 0..2000u64 {
            let topic = topics[(seq % 3) as usize];
            let hash = u128::from(seq) << 64 | 5;
            spill
                .push(trial_of(seq), seq, 10 * seq, hash, topic, &payload(seq))
                .unwrap();
        }
        spill.finish().unwrap();
        assert!(spill.runs.len() > 100, "{} runs", spill.runs.len());
        let mut merge = Merge::new(&spill.file, &spill.runs).unwrap();
        let mut got = Vec::new();
        while let Some(m) = merge.next().unwrap() {
            assert_eq!(m.trial_id, trial_of(m.seq));
            assert_eq!(m.log_time, 10 * m.seq);
            assert_eq!(m.hash, u128::from(m.seq) << 64 | 5);
            assert_eq!(m.topic, (m.seq % 3) as u8);
            assert_eq!(m.payload, payload(m.seq), "payload of {}", m.seq);
            got.push((m.trial_id, m.seq));
        }
        let mut want: Vec<(u32, u64)> = (0..2000).map(|seq| (trial_of(seq), seq)).collect();
        want.sort_unstable();
        assert_eq!(got, want);
    }
}
