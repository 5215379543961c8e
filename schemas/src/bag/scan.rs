//! Planning a file without a usable summary (a recording still being written, cut short, or
//! written without one): one walk over its records, each kind planned by its own function.
//! Chunks are decompressed (channel definitions live inside them) and checked; damaged ones are
//! reported here and left out of the plan.

use std::collections::BTreeSet;

use mcap::records::{Channel, Record, SchemaHeader, op};

use super::chunk::{ChunkError, chunk_time_range, decode_chunk, unsupported};
use super::file::FileState;
use super::layout::{
    LOOSE_RUN_BYTES, MAX_RECORD_BYTES, MESSAGE_HEADER, PREFIX, parse_message, split_prefix,
};
use super::lengths::parse_record;
use super::plan::{FilePlan, Plan, PlanKind};
use super::{ProblemKind, ReadStats};
use crate::error::Error;

/// Plans a file by walking its records once from the start. A file without a footer
/// (`has_footer` false) whose data section ends whole was cut, or left unfinished, in its
/// summary: that is reported too, though no message is lost.
pub(super) fn scan_file(
    fs: &mut FileState,
    max_chunk: u64,
    has_footer: bool,
    stats: &mut ReadStats,
) -> Result<FilePlan, Error> {
    let mut scan = Scan {
        fs,
        max_chunk,
        stats,
        fp: FilePlan::default(),
        last_time: None,
        loose: None,
    };
    let mut pos = 8u64;
    while let Some(next) = scan.record(pos, has_footer)? {
        pos = next;
    }
    scan.flush();
    Ok(scan.fp)
}

/// The walk over one file.
struct Scan<'a> {
    fs: &'a mut FileState,
    max_chunk: u64,
    stats: &'a mut ReadStats,
    fp: FilePlan,
    /// The latest log time of a whole message so far.
    last_time: Option<u64>,
    /// The run of loose (unchunked) messages being gathered into one plan.
    loose: Option<Plan>,
}

/// What a chunk holds, gathered while it is decoded and used only if all of it decodes.
#[derive(Default)]
struct ChunkContents {
    channels: BTreeSet<u16>,
    schemas: Vec<(SchemaHeader, Vec<u8>)>,
    channel_records: Vec<Channel>,
    /// (channel id, log time) of each message.
    messages: Vec<(u16, u64)>,
}

impl ChunkContents {
    fn add(&mut self, opcode: u8, data: &[u8]) -> Result<(), ProblemKind> {
        match opcode {
            op::MESSAGE => {
                let (h, _) = parse_message(data)?;
                self.channels.insert(h.channel_id);
                self.messages.push((h.channel_id, h.log_time));
            }
            op::SCHEMA | op::CHANNEL => match parse_record(opcode, data) {
                Ok(Record::Schema { header, data }) => {
                    self.schemas.push((header, data.into_owned()))
                }
                Ok(Record::Channel(c)) => self.channel_records.push(c),
                Ok(_) => {}
                Err(e) => {
                    return Err(ProblemKind::BadChunk {
                        detail: format!("record of opcode {opcode:#04x}: {e}"),
                    });
                }
            },
            _ => {}
        }
        Ok(())
    }
}

impl Scan<'_> {
    /// Plans the record at `pos`: the offset of the next record, or `None` where the walk ends
    /// (the end of the data section, or of the file).
    fn record(&mut self, pos: u64, has_footer: bool) -> Result<Option<u64>, Error> {
        let left = self.fs.size - pos;
        if left == 0 {
            let range = self.after_last();
            let problem = self.fs.problem(pos, range, ProblemKind::NoFooter);
            self.fp.problems.push(problem);
            return Ok(None);
        }
        let mut prefix = [0u8; PREFIX as usize];
        let got = left.min(PREFIX) as usize;
        self.fs.read_at(pos, &mut prefix[..got])?;
        let opcode = prefix[0];
        // What the record needs after the 9-byte prefix, and what the file has left for it (a
        // prefix that is itself cut needs the whole prefix).
        let (needed, available) = if left < PREFIX {
            (PREFIX, left)
        } else {
            (split_prefix(&prefix).1, left - PREFIX)
        };
        let whole = left >= PREFIX && needed <= available;
        // The data section ends at DataEnd (or at the Footer, where DataEnd was left out):
        // every message is before it, whether or not this record is whole. When the file does
        // not end with a footer, or this record is cut, the summary was lost or never written.
        if matches!(opcode, op::DATA_END | op::FOOTER) {
            if !whole || !has_footer {
                let problem = self.fs.problem(pos, None, ProblemKind::SummaryCut);
                self.fp.problems.push(problem);
            }
            return Ok(None);
        }
        if !whole {
            self.truncated(pos, opcode, needed, available)?;
            return Ok(None);
        }
        match opcode {
            op::CHUNK => self.chunk(pos, needed)?,
            op::SCHEMA | op::CHANNEL | op::METADATA => self.definition(pos, opcode, needed)?,
            op::MESSAGE => self.message(pos, needed)?,
            _ => {}
        }
        Ok(Some(pos + PREFIX + needed))
    }

    /// The file ends inside the record at `pos`, which needs `needed` bytes after its prefix
    /// and has `available`.
    fn truncated(
        &mut self,
        pos: u64,
        opcode: u8,
        needed: u64,
        available: u64,
    ) -> Result<(), Error> {
        let mut range = self.after_last();
        if opcode == op::CHUNK && available >= 16 {
            let mut head = [0u8; 16];
            self.fs.read_at(pos + PREFIX, &mut head)?;
            // Every message lost is in this chunk, and its header gives their earliest log
            // time: what came before it is whole (a trial that ended there is not cut).
            if let Some((a, _)) = chunk_time_range(&head) {
                range = Some((a, u64::MAX));
            }
        }
        let kind = ProblemKind::Truncated { needed, available };
        let problem = self.fs.problem(pos, range, kind);
        self.fp.problems.push(problem);
        Ok(())
    }

    /// A whole chunk record of `len` bytes after its prefix: decoded, its definitions taken and
    /// its messages counted, or reported as damage.
    fn chunk(&mut self, pos: u64, len: u64) -> Result<(), Error> {
        self.flush();
        if len > self.max_chunk.saturating_add(1024) {
            let kind = ProblemKind::ChunkTooLarge {
                size: len,
                limit: self.max_chunk,
            };
            let problem = self.fs.problem(pos, None, kind);
            self.fp.problems.push(problem);
            return Ok(());
        }
        let body = self.fs.read_vec(pos + PREFIX, len)?;
        self.stats.chunks_scanned += 1;
        let mut contents = ChunkContents::default();
        match decode_chunk(&body, self.max_chunk, |opcode, _, data| {
            contents.add(opcode, data)
        }) {
            Ok(()) => self.add_chunk(pos, PREFIX + len, contents),
            Err(ChunkError::Damaged(kind)) => {
                let problem = self.fs.problem(pos, chunk_time_range(&body), kind);
                self.fp.problems.push(problem);
            }
            Err(ChunkError::Unsupported(compression)) => {
                return Err(unsupported(self.fs, pos, compression));
            }
        }
        Ok(())
    }

    /// Takes a chunk that decoded whole into the plan.
    fn add_chunk(&mut self, pos: u64, record_len: u64, contents: ChunkContents) {
        for (h, data) in contents.schemas {
            self.fs.add_schema(h.id, h.name, h.encoding, &data);
        }
        for c in contents.channel_records {
            self.fs.add_channel(c);
        }
        let (mut lo, mut hi) = (u64::MAX, 0);
        for (channel, t) in contents.messages {
            self.count(channel, t);
            lo = lo.min(t);
            hi = hi.max(t);
        }
        if lo <= hi {
            self.fp.plans.push(Plan {
                file: self.fs.index,
                offset: pos,
                len: record_len,
                kind: PlanKind::Chunk,
                start: lo,
                end: hi,
                channels: Some(contents.channels),
            });
        }
    }

    /// A Schema, Channel or Metadata record outside chunks.
    fn definition(&mut self, pos: u64, opcode: u8, len: u64) -> Result<(), Error> {
        if len > MAX_RECORD_BYTES {
            let detail = format!("{len} bytes: larger than {MAX_RECORD_BYTES}");
            let problem = self.fs.bad_record(pos, opcode, detail);
            self.fp.problems.push(problem);
            return Ok(());
        }
        let body = self.fs.read_vec(pos + PREFIX, len)?;
        match parse_record(opcode, &body) {
            Ok(Record::Schema { header, data }) => {
                self.fs
                    .add_schema(header.id, header.name, header.encoding, &data)
            }
            Ok(Record::Channel(c)) => self.fs.add_channel(c),
            Ok(Record::Metadata(m)) => self.fp.metadata.push((m.name, m.metadata)),
            Ok(_) => {}
            Err(e) => {
                let problem = self.fs.bad_record(pos, opcode, e.to_string());
                self.fp.problems.push(problem);
            }
        }
        Ok(())
    }

    /// A Message record outside chunks: counted, and added to the run of loose messages (a new
    /// run when the current one would grow past [`LOOSE_RUN_BYTES`]).
    fn message(&mut self, pos: u64, len: u64) -> Result<(), Error> {
        if len > self.max_chunk {
            self.flush();
            let detail = format!("message of {len} bytes: larger than {}", self.max_chunk);
            let problem = self.fs.bad_record(pos, op::MESSAGE, detail);
            self.fp.problems.push(problem);
            return Ok(());
        }
        let n = usize::try_from(len.min(MESSAGE_HEADER as u64)).unwrap_or(0);
        let mut head = [0u8; MESSAGE_HEADER];
        self.fs.read_at(pos + PREFIX, &mut head[..n])?;
        let h = match parse_message(&head[..n]) {
            Ok((h, _)) => h,
            Err(kind) => {
                let problem = self.fs.problem(pos, None, kind);
                self.fp.problems.push(problem);
                return Ok(());
            }
        };
        self.count(h.channel_id, h.log_time);
        let next = pos + PREFIX + len;
        let extend = self
            .loose
            .as_ref()
            .is_some_and(|p| next - p.offset <= LOOSE_RUN_BYTES);
        if !extend {
            self.flush();
        }
        let file = self.fs.index;
        let p = self.loose.get_or_insert_with(|| Plan {
            file,
            offset: pos,
            len: 0,
            kind: PlanKind::Loose,
            start: h.log_time,
            end: h.log_time,
            channels: Some(BTreeSet::new()),
        });
        p.len = next - p.offset;
        p.start = p.start.min(h.log_time);
        p.end = p.end.max(h.log_time);
        if let Some(c) = p.channels.as_mut() {
            c.insert(h.channel_id);
        }
        Ok(())
    }

    /// Counts a whole message of `channel` at log time `t`.
    fn count(&mut self, channel: u16, t: u64) {
        *self.fp.counts.entry(channel).or_default() += 1;
        self.fp.time_range = Some(match self.fp.time_range {
            None => (t, t),
            Some((a, b)) => (a.min(t), b.max(t)),
        });
        self.last_time = Some(self.last_time.map_or(t, |l| l.max(t)));
    }

    /// Ends the current run of loose messages.
    fn flush(&mut self) {
        if let Some(p) = self.loose.take() {
            self.fp.plans.push(p);
        }
    }

    /// What a cut tail may have lost was logged after the last whole message (rosbag2 and our
    /// recorder write in log-time order, and a trial's ENDED is its last message): the stretch
    /// starts just after it, so a trial that ended there is whole.
    fn after_last(&self) -> Option<(u64, u64)> {
        self.last_time.map(|t| (t.saturating_add(1), u64::MAX))
    }
}
