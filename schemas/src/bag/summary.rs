//! Planning from a file's summary section: its chunk indexes say where every chunk is, which
//! channels it holds and its log-time range, so no chunk is read at open; its statistics give
//! the message counts.

use std::collections::{BTreeSet, HashSet};

use mcap::records::{ChunkIndex, MetadataIndex, Record, SchemaHeader, Statistics, op};

use super::chunk::{COMPRESSIONS, unsupported};
use super::file::FileState;
use super::layout::{FOOTER_AND_MAGIC, MAX_RECORD_BYTES, PREFIX, split_prefix};
use super::lengths::parse_record;
use super::plan::{FilePlan, MetadataRecord, Plan, PlanKind};
use super::{Problem, ProblemKind};
use crate::error::Error;

/// Why a summary was not used.
pub(super) enum SummaryError {
    /// The recording cannot be read at all: reading the file failed, or a chunk index names a
    /// compression this reader does not have.
    Fatal(Error),
    /// The summary is damaged (what is wrong): the file is scanned instead.
    Bad(String),
}

/// The records of a summary section that the plan needs.
#[derive(Default)]
struct Summary {
    schemas: Vec<(SchemaHeader, Vec<u8>)>,
    channels: Vec<mcap::records::Channel>,
    chunk_indexes: Vec<ChunkIndex>,
    metadata_indexes: Vec<MetadataIndex>,
    stats: Option<Statistics>,
}

/// Plans a file from the summary section that starts at `summary_start` and ends at the
/// footer. `Ok(None)`: the summary is whole but cannot plan the file alone, which is then
/// scanned (see [`Summary::plans_alone`]).
pub(super) fn plan_from_summary(
    fs: &mut FileState,
    summary_start: u64,
    max_chunk: u64,
) -> Result<Option<FilePlan>, SummaryError> {
    let summary = read_summary(fs, summary_start, max_chunk)?;
    let Some(time_range) = summary.plans_alone() else {
        return Ok(None);
    };
    // A compression this reader lacks refuses the file now, before any chunk is read.
    if let Some(ci) = summary
        .chunk_indexes
        .iter()
        .find(|ci| !COMPRESSIONS.contains(&ci.compression.as_str()))
    {
        let offset = ci.chunk_start_offset;
        return Err(SummaryError::Fatal(unsupported(
            fs,
            offset,
            ci.compression.clone(),
        )));
    }
    for (header, data) in summary.schemas {
        fs.add_schema(header.id, header.name, header.encoding, &data);
    }
    for c in summary.channels {
        fs.add_channel(c);
    }
    let mut problems = Vec::new();
    let plans = plan_chunks(
        fs,
        &summary.chunk_indexes,
        summary_start,
        max_chunk,
        &mut problems,
    );
    let metadata = read_indexed_metadata(fs, &summary.metadata_indexes, &mut problems)?;
    let counts = summary.stats.map(|st| st.channel_message_counts);
    Ok(Some(FilePlan {
        plans,
        problems,
        metadata,
        counts: counts.unwrap_or_default().into_iter().collect(),
        time_range,
    }))
}

impl Summary {
    /// Whether the summary alone can plan the file, and if so the log-time range of its
    /// messages (`Some(None)`: it has none).
    ///
    /// Most of a summary is optional (the conformance suite's variants leave out every part in
    /// turn), so it plans alone only when its Statistics record is there and everything agrees
    /// with it: a chunk index per chunk, and chunks for the messages; a Channel record for each
    /// channel, with its Schema record (the repeats of both are optional: without them the
    /// definitions are only in the data section); a metadata index per Metadata record; the
    /// per-channel counts adding up to the message count and naming the channels that the
    /// chunk indexes' message indexes name (when there are any); the message time range equal to
    /// the one the chunk indexes give (some writers' statistics leave out a message at log time
    /// 0), a chunk of definitions only (times 0, no message index) left out. Otherwise the file
    /// is scanned, which finds all of it.
    fn plans_alone(&self) -> Option<Option<(u64, u64)>> {
        let stats = self.stats.as_ref()?;
        let channels: HashSet<u16> = self.channels.iter().map(|c| c.id).collect();
        let schemas: HashSet<u16> = self.schemas.iter().map(|(h, _)| h.id).collect();
        let chunk_count = usize::try_from(stats.chunk_count).ok()?;
        // Checked: the counts are the file's claims (a sum past u64::MAX is a disagreement).
        let counted = stats
            .channel_message_counts
            .values()
            .try_fold(0u64, |sum, &n| sum.checked_add(n));
        let indexed: BTreeSet<u16> = self
            .chunk_indexes
            .iter()
            .flat_map(|ci| ci.message_index_offsets.keys().copied())
            .collect();
        let with_messages: BTreeSet<u16> = stats
            .channel_message_counts
            .iter()
            .filter(|&(_, &n)| n > 0)
            .map(|(&id, _)| id)
            .collect();
        let complete = self.chunk_indexes.len() == chunk_count
            && (stats.message_count == 0 || !self.chunk_indexes.is_empty())
            && counted == Some(stats.message_count)
            && channels.len() >= usize::try_from(stats.channel_count).ok()?
            && with_messages.iter().all(|id| channels.contains(id))
            && indexed.iter().all(|id| channels.contains(id))
            && self
                .channels
                .iter()
                .all(|c| c.schema_id == 0 || schemas.contains(&c.schema_id))
            && schemas.len() >= usize::from(stats.schema_count)
            && self.metadata_indexes.len() >= usize::try_from(stats.metadata_count).ok()?
            && (indexed.is_empty() || indexed == with_messages);
        if !complete {
            return None;
        }
        if stats.message_count == 0 {
            return Some(None);
        }
        // A chunk of definitions only (no message index, times 0) holds no message.
        let with_times = || {
            self.chunk_indexes.iter().filter(|ci| {
                !ci.message_index_offsets.is_empty()
                    || (ci.message_start_time, ci.message_end_time) != (0, 0)
            })
        };
        let start = with_times().map(|ci| ci.message_start_time).min()?;
        let end = with_times().map(|ci| ci.message_end_time).max()?;
        let agree = (start, end) == (stats.message_start_time, stats.message_end_time);
        agree.then_some(Some((start, end)))
    }
}

/// Reads the summary section, checks its CRC, and parses the records the plan needs, record by
/// record with bounded lengths.
fn read_summary(
    fs: &mut FileState,
    summary_start: u64,
    max_chunk: u64,
) -> Result<Summary, SummaryError> {
    let summary_end = fs.size - FOOTER_AND_MAGIC;
    let summary_len = summary_end - summary_start;
    let limit = max_chunk.max(MAX_RECORD_BYTES);
    if summary_len > limit {
        return Err(SummaryError::Bad(format!(
            "summary section of {summary_len} bytes is larger than {limit}"
        )));
    }
    // Read through the footer's summary_offset_start: the summary CRC covers those bytes too.
    let crc_len = summary_len + PREFIX + 16;
    let mut buf = fs
        .read_vec(summary_start, crc_len + 4)
        .map_err(SummaryError::Fatal)?;
    let saved = u32::from_le_bytes([
        buf[crc_len as usize],
        buf[crc_len as usize + 1],
        buf[crc_len as usize + 2],
        buf[crc_len as usize + 3],
    ]);
    if saved != 0 {
        let got = crc32fast::hash(&buf[..crc_len as usize]);
        if got != saved {
            return Err(SummaryError::Bad(format!(
                "summary CRC mismatch: expected {saved:08x}, got {got:08x}"
            )));
        }
    }
    buf.truncate(summary_len as usize);
    let mut summary = Summary::default();
    let mut pos = 0usize;
    while pos < buf.len() {
        let at = summary_start + pos as u64;
        if buf.len() - pos < PREFIX as usize {
            return Err(SummaryError::Bad(format!("record at byte {at} cut short")));
        }
        let (opcode, len) = split_prefix(&buf[pos..pos + PREFIX as usize]);
        let start = pos + PREFIX as usize;
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| start.checked_add(l))
            .filter(|&e| e <= buf.len())
            .ok_or_else(|| {
                SummaryError::Bad(format!(
                    "record at byte {at} (opcode {opcode:#04x}) claims {len} bytes, beyond the summary"
                ))
            })?;
        if matches!(
            opcode,
            op::SCHEMA | op::CHANNEL | op::CHUNK_INDEX | op::STATISTICS | op::METADATA_INDEX
        ) {
            let record = parse_record(opcode, &buf[start..end]).map_err(|e| {
                SummaryError::Bad(format!("record at byte {at} (opcode {opcode:#04x}): {e}"))
            })?;
            match record {
                Record::Schema { header, data } => {
                    summary.schemas.push((header, data.into_owned()))
                }
                Record::Channel(c) => summary.channels.push(c),
                Record::ChunkIndex(ci) => summary.chunk_indexes.push(ci),
                Record::Statistics(st) => summary.stats = Some(st),
                Record::MetadataIndex(mi) => summary.metadata_indexes.push(mi),
                _ => {}
            }
        }
        pos = end;
    }
    Ok(summary)
}

/// A plan per chunk index that points inside the data section at a chunk within the size cap;
/// the others are problems.
fn plan_chunks(
    fs: &FileState,
    chunk_indexes: &[ChunkIndex],
    summary_start: u64,
    max_chunk: u64,
    problems: &mut Vec<Problem>,
) -> Vec<Plan> {
    let mut plans = Vec::new();
    for ci in chunk_indexes {
        let range = Some((ci.message_start_time, ci.message_end_time));
        let fits = ci.chunk_start_offset >= 8
            && ci.chunk_length >= PREFIX
            && ci
                .chunk_start_offset
                .checked_add(ci.chunk_length)
                .is_some_and(|e| e <= summary_start);
        if !fits {
            problems.push(fs.problem(
                ci.chunk_start_offset,
                range,
                ProblemKind::BadIndex {
                    detail: format!(
                        "chunk of {} bytes at {} lies outside the data section",
                        ci.chunk_length, ci.chunk_start_offset
                    ),
                },
            ));
            continue;
        }
        if ci.chunk_length > max_chunk.saturating_add(1024) || ci.uncompressed_size > max_chunk {
            problems.push(fs.problem(
                ci.chunk_start_offset,
                range,
                ProblemKind::ChunkTooLarge {
                    size: ci.chunk_length.max(ci.uncompressed_size),
                    limit: max_chunk,
                },
            ));
            continue;
        }
        plans.push(Plan {
            file: fs.index,
            offset: ci.chunk_start_offset,
            len: ci.chunk_length,
            kind: PlanKind::Chunk,
            start: ci.message_start_time,
            end: ci.message_end_time,
            channels: if ci.message_index_offsets.is_empty() {
                None
            } else {
                Some(ci.message_index_offsets.keys().copied().collect())
            },
        });
    }
    plans
}

/// The Metadata records the metadata indexes point at; an index that points outside the file
/// or at another record, and a record that does not parse, are problems.
fn read_indexed_metadata(
    fs: &mut FileState,
    metadata_indexes: &[MetadataIndex],
    problems: &mut Vec<Problem>,
) -> Result<Vec<MetadataRecord>, SummaryError> {
    let mut metadata = Vec::new();
    for mi in metadata_indexes {
        let fits = mi.offset >= 8
            && mi.length >= PREFIX
            && mi.length <= MAX_RECORD_BYTES
            && mi
                .offset
                .checked_add(mi.length)
                .is_some_and(|e| e <= fs.size);
        let bad = |detail: String| ProblemKind::BadIndex { detail };
        if !fits {
            problems.push(fs.problem(
                mi.offset,
                None,
                bad(format!(
                    "metadata index {:?} points outside the file",
                    mi.name
                )),
            ));
            continue;
        }
        let buf = fs
            .read_vec(mi.offset, mi.length)
            .map_err(SummaryError::Fatal)?;
        let (opcode, len) = split_prefix(&buf);
        if opcode != op::METADATA || len != mi.length - PREFIX {
            problems.push(fs.problem(
                mi.offset,
                None,
                bad(format!(
                    "metadata index {:?} points at another record",
                    mi.name
                )),
            ));
            continue;
        }
        match parse_record(op::METADATA, &buf[PREFIX as usize..]) {
            Ok(Record::Metadata(m)) => metadata.push((m.name, m.metadata)),
            Ok(_) => {}
            Err(e) => problems.push(fs.bad_record(mi.offset, op::METADATA, e.to_string())),
        }
    }
    Ok(metadata)
}
