//! Planning: what to read of each file, and in which order. A file with a usable summary is
//! planned from its chunk indexes ([`super::summary`]); one without is scanned once
//! ([`super::scan`]). Either way the plan is a list of [`Plan`]s (a chunk, or a run of records
//! outside chunks) with their log-time ranges, which the reader loads as the merge reaches
//! them ([`super::merge`]).

use std::collections::{BTreeMap, BTreeSet, HashMap};

use mcap::MAGIC;
use mcap::records::op;

use super::file::FileState;
use super::layout::FOOTER_AND_MAGIC;
use super::scan::scan_file;
use super::summary::{SummaryError, plan_from_summary};
use super::{Problem, ProblemKind, ReadStats};
use crate::error::Error;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum PlanKind {
    Chunk,
    /// A run of records outside chunks, `len` bytes from `offset`.
    Loose,
}

/// One piece of a file to read: a chunk, or a run of records outside chunks.
#[derive(Debug, Clone)]
pub(super) struct Plan {
    /// Index of the file in the recording.
    pub(super) file: usize,
    pub(super) offset: u64,
    /// Total bytes from `offset` (the whole record for a chunk).
    pub(super) len: u64,
    pub(super) kind: PlanKind,
    /// Log-time range of its messages.
    pub(super) start: u64,
    pub(super) end: u64,
    /// Channels present, when known.
    pub(super) channels: Option<BTreeSet<u16>>,
}

/// A Metadata record: its name and its key-value map.
pub(super) type MetadataRecord = (String, BTreeMap<String, String>);

/// Everything one file contributes to the plan.
#[derive(Default)]
pub(super) struct FilePlan {
    pub(super) plans: Vec<Plan>,
    pub(super) problems: Vec<Problem>,
    pub(super) metadata: Vec<MetadataRecord>,
    /// Messages per channel id.
    pub(super) counts: HashMap<u16, u64>,
    pub(super) time_range: Option<(u64, u64)>,
}

/// Reads the footer; `Some(summary_start)` when the file ends with a footer and the end magic.
fn read_footer(fs: &mut FileState) -> Result<Option<u64>, Error> {
    if fs.size < 8 + FOOTER_AND_MAGIC {
        return Ok(None);
    }
    let mut buf = [0u8; FOOTER_AND_MAGIC as usize];
    fs.read_at(fs.size - FOOTER_AND_MAGIC, &mut buf)?;
    if buf[FOOTER_AND_MAGIC as usize - 8..] != *MAGIC || buf[0] != op::FOOTER {
        return Ok(None);
    }
    let mut s = [0u8; 8];
    s.copy_from_slice(&buf[9..17]);
    Ok(Some(u64::from_le_bytes(s)))
}

/// Checks the magic, then plans the file from its summary when that is usable, else by
/// scanning it.
pub(super) fn plan_file(
    fs: &mut FileState,
    max_chunk: u64,
    stats: &mut ReadStats,
) -> Result<FilePlan, Error> {
    let mut magic = [0u8; 8];
    let got = fs.read_up_to(0, &mut magic)?;
    if got < 8 || magic != *MAGIC {
        return Err(Error::BadMagic {
            path: fs.path.to_path_buf(),
            offset: 0,
            got: magic[..got].to_vec(),
        });
    }

    let mut problems = Vec::new();
    let footer = read_footer(fs)?;
    if let Some(summary_start) = footer
        && summary_start != 0
    {
        if summary_start < 8 || summary_start > fs.size - FOOTER_AND_MAGIC {
            problems.push(fs.problem(
                fs.size - FOOTER_AND_MAGIC,
                None,
                ProblemKind::BadSummary {
                    detail: format!("footer's summary start {summary_start} is outside the file"),
                },
            ));
        } else {
            match plan_from_summary(fs, summary_start, max_chunk) {
                Ok(Some(mut fp)) => {
                    problems.append(&mut fp.problems);
                    fp.problems = problems;
                    return Ok(fp);
                }
                // A whole summary that cannot plan the file alone: scan.
                Ok(None) => {}
                Err(SummaryError::Fatal(e)) => return Err(e),
                Err(SummaryError::Bad(detail)) => problems.push(fs.problem(
                    summary_start,
                    None,
                    ProblemKind::BadSummary { detail },
                )),
            }
        }
    }
    let mut fp = scan_file(fs, max_chunk, footer.is_some(), stats)?;
    problems.append(&mut fp.problems);
    fp.problems = problems;
    Ok(fp)
}
