//! Chunk decoding: a chunk record's body decompressed, its CRC checked, and its records handed
//! out one by one, with every allocation bounded.

use mcap::McapError;
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::ProblemKind;
use super::file::FileState;
use super::layout::PREFIX;
use super::lengths::{RecordError, check_record_framing, parse_record};
use crate::error::Error;

/// The chunk compressions this reader decodes: none, and the codecs of the workspace's mcap
/// features (`zstd`, `lz4`).
pub(super) const COMPRESSIONS: [&str; 3] = ["", "zstd", "lz4"];

/// Why a chunk was not decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum ChunkError {
    /// The chunk is damaged: reported, and skipped.
    Damaged(ProblemKind),
    /// Its compression is not one of [`COMPRESSIONS`]: the file is refused.
    Unsupported(String),
}

impl From<ProblemKind> for ChunkError {
    fn from(kind: ProblemKind) -> Self {
        ChunkError::Damaged(kind)
    }
}

/// The refusal of a chunk at `offset` of `fs` compressed with `compression`, a codec this
/// reader does not have.
pub(super) fn unsupported(fs: &FileState, offset: u64, compression: String) -> Error {
    Error::UnsupportedCompression {
        path: fs.path.to_path_buf(),
        offset,
        compression,
    }
}

/// The message time range in a chunk record body's header, if the header is readable.
pub(super) fn chunk_time_range(body: &[u8]) -> Option<(u64, u64)> {
    if body.len() < 16 {
        return None;
    }
    let mut a = [0u8; 8];
    let mut b = [0u8; 8];
    a.copy_from_slice(&body[0..8]);
    b.copy_from_slice(&body[8..16]);
    Some((u64::from_le_bytes(a), u64::from_le_bytes(b)))
}

fn chunk_problem(e: McapError) -> ProblemKind {
    match e {
        McapError::BadChunkCrc { saved, calculated } => ProblemKind::ChunkCrc {
            expected: saved,
            got: calculated,
        },
        other => ProblemKind::BadChunk {
            detail: other.to_string(),
        },
    }
}

/// Decompresses a chunk record body (after opcode and length), checks its CRC before anything
/// is yielded, and calls `on_record(opcode, offset in the chunk, record body)` for each record
/// inside. Allocation is bounded by the chunk's declared uncompressed size, itself capped by
/// `max`. A compression this reader does not have is [`ChunkError::Unsupported`], before
/// anything else is looked at.
pub(super) fn decode_chunk(
    body: &[u8],
    max: u64,
    mut on_record: impl FnMut(u8, u64, &[u8]) -> Result<(), ProblemKind>,
) -> Result<(), ChunkError> {
    let (header, records) = match parse_record(op::CHUNK, body) {
        Ok(Record::Chunk { header, data }) => (header, data),
        Ok(_) => {
            return Err(ProblemKind::BadChunk {
                detail: "not a chunk".to_string(),
            }
            .into());
        }
        Err(RecordError::Mcap(e)) => return Err(chunk_problem(e).into()),
        Err(RecordError::Length(detail)) => return Err(ProblemKind::BadChunk { detail }.into()),
    };
    if !COMPRESSIONS.contains(&header.compression.as_str()) {
        return Err(ChunkError::Unsupported(header.compression));
    }
    if header.uncompressed_size > max {
        return Err(ProblemKind::ChunkTooLarge {
            size: header.uncompressed_size,
            limit: max,
        }
        .into());
    }
    if header.compression.is_empty() {
        check_record_framing(&records).map_err(|detail| ProblemKind::BadChunk { detail })?;
    }
    let compressed_len = records.len() as u64;
    let limit = header
        .uncompressed_size
        .max(compressed_len)
        .saturating_add(64)
        .min(max.saturating_add(64));
    let limit = usize::try_from(limit).unwrap_or(usize::MAX);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(limit),
    );
    let mut prefix = [0u8; PREFIX as usize];
    prefix[0] = op::CHUNK;
    prefix[1..].copy_from_slice(&(body.len() as u64).to_le_bytes());
    let mut fed = 0usize;
    let total = PREFIX as usize + body.len();
    let mut offset_in_chunk = 0u64;
    while let Some(event) = reader.next_event() {
        match event.map_err(chunk_problem)? {
            LinearReadEvent::ReadRequest(n) => {
                let k = n.min(total - fed);
                let dst = reader.insert(k);
                let mut w = 0;
                while w < k {
                    let at = fed + w;
                    let (src, start) = if at < PREFIX as usize {
                        (&prefix[..], at)
                    } else {
                        (body, at - PREFIX as usize)
                    };
                    let m = (k - w).min(src.len() - start);
                    dst[w..w + m].copy_from_slice(&src[start..start + m]);
                    w += m;
                }
                fed += k;
                reader.notify_read(k);
            }
            LinearReadEvent::Record { opcode, data } => {
                let len = data.len() as u64;
                on_record(opcode, offset_in_chunk, data)?;
                offset_in_chunk += PREFIX + len;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
pub(super) fn decode_chunk_for_test(body: &[u8], max: u64) -> Result<usize, ChunkError> {
    let mut n = 0;
    decode_chunk(body, max, |_, _, _| {
        n += 1;
        Ok(())
    })?;
    Ok(n)
}
