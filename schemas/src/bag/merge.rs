//! The merge: the plans of every file of a recording (all files of a split bag) loaded as the
//! log time reaches them, and their messages handed out in log-time order.
//!
//! A plan is loaded when its first log time is at or before the earliest message still queued,
//! so memory holds only the chunks whose log-time ranges overlap the message being yielded.
//! Ties keep load order: file by file, chunk by chunk.

use mcap::records::op;

use super::chunk::{ChunkError, chunk_time_range, decode_chunk};
use super::file::FileState;
use super::layout::{MessageHeader, PREFIX, parse_message, split_prefix};
use super::plan::{Plan, PlanKind};
use super::{BagMessage, BagReader, Event, MESSAGE_ENCODING, ProblemKind};
use crate::cdr::compression_of;
use crate::error::Error;

/// A message read from a plan, before its channel is looked up: header, payload, the offset of
/// its record (or chunk) in the file, and of its record in the chunk.
type RawMessage = (MessageHeader, Vec<u8>, u64, Option<u64>);

impl BagReader {
    /// Reads a plan's messages of the wanted channels into a queue of their own (nothing when
    /// the plan holds none of them).
    fn load(&mut self, plan: Plan) -> Result<(), Error> {
        let wanted = &self.wanted[plan.file];
        if let (Some(wanted), Some(present)) = (wanted, &plan.channels)
            && !present.iter().any(|c| wanted.contains(c))
        {
            self.stats.chunks_skipped += 1;
            return Ok(());
        }
        let keep = |channel_id: u16| wanted.as_ref().is_none_or(|w| w.contains(&channel_id));
        let fs = &mut self.files[plan.file];
        let mut out: Vec<RawMessage> = Vec::new();
        match plan.kind {
            PlanKind::Chunk => {
                let mut prefix = [0u8; PREFIX as usize];
                fs.read_at(plan.offset, &mut prefix)?;
                let (opcode, len) = split_prefix(&prefix);
                if opcode != op::CHUNK || len.checked_add(PREFIX) != Some(plan.len) {
                    self.problems.push_back(fs.problem(
                        plan.offset,
                        Some((plan.start, plan.end)),
                        ProblemKind::BadIndex {
                            detail: format!(
                                "chunk index points at a record of opcode {opcode:#04x} and length {len}"
                            ),
                        },
                    ));
                    return Ok(());
                }
                let body = fs.read_vec(plan.offset + PREFIX, len)?;
                self.stats.bytes_read += plan.len;
                self.stats.chunks_decompressed += 1;
                let res = decode_chunk(&body, self.max_chunk, |opcode, off, data| {
                    if opcode == op::MESSAGE {
                        let (header, payload) = parse_message(data)?;
                        if keep(header.channel_id) {
                            out.push((header, payload.to_vec(), plan.offset, Some(off)));
                        }
                    }
                    Ok(())
                });
                match res {
                    Ok(()) => {}
                    Err(ChunkError::Damaged(kind)) => {
                        let range = chunk_time_range(&body).unwrap_or((plan.start, plan.end));
                        self.problems
                            .push_back(fs.problem(plan.offset, Some(range), kind));
                        return Ok(());
                    }
                    // Open refused every file whose chunk indexes name a compression this
                    // reader lacks, and every scanned chunk that has one: this chunk's header
                    // contradicts its index.
                    Err(ChunkError::Unsupported(compression)) => {
                        let kind = ProblemKind::BadChunk {
                            detail: format!(
                                "compression {compression:?}, where its chunk index names one \
                                 this reader has"
                            ),
                        };
                        self.problems.push_back(fs.problem(
                            plan.offset,
                            Some((plan.start, plan.end)),
                            kind,
                        ));
                        return Ok(());
                    }
                }
            }
            PlanKind::Loose => {
                let buf = fs.read_vec(plan.offset, plan.len)?;
                self.stats.bytes_read += plan.len;
                let mut pos = 0usize;
                while buf.len() - pos >= PREFIX as usize {
                    let (opcode, len) = split_prefix(&buf[pos..pos + PREFIX as usize]);
                    let start = pos + PREFIX as usize;
                    let Some(end) = usize::try_from(len)
                        .ok()
                        .and_then(|l| start.checked_add(l))
                        .filter(|&e| e <= buf.len())
                    else {
                        break;
                    };
                    if opcode == op::MESSAGE {
                        let at = plan.offset + pos as u64;
                        match parse_message(&buf[start..end]) {
                            Ok((header, payload)) => {
                                if keep(header.channel_id) {
                                    out.push((header, payload.to_vec(), at, None));
                                }
                            }
                            Err(kind) => self.problems.push_back(fs.problem(at, None, kind)),
                        }
                    }
                    pos = end;
                }
            }
        }
        self.enqueue(plan.file, out)
    }

    /// Gives each message its channel (a message on a channel the file never defines is
    /// reported once per channel and dropped) and queues them in log-time order. A message of a
    /// `cdr` channel that is a compressed frame refuses the recording
    /// ([`Error::MessageCompressed`]): it is not damage, and none of its messages would decode.
    fn enqueue(&mut self, file: usize, out: Vec<RawMessage>) -> Result<(), Error> {
        let fs: &FileState = &self.files[file];
        let mut queue = Vec::with_capacity(out.len());
        for (header, data, offset, offset_in_chunk) in out {
            let Some(channel) = fs.channels.get(&header.channel_id) else {
                if self.unknown_reported.insert((file, header.channel_id)) {
                    self.problems.push_back(fs.problem(
                        offset,
                        None,
                        ProblemKind::UnknownChannel {
                            channel_id: header.channel_id,
                        },
                    ));
                }
                continue;
            };
            if channel.message_encoding == MESSAGE_ENCODING
                && let Some(compression) = compression_of(&data)
            {
                return Err(Error::MessageCompressed {
                    path: fs.path.to_path_buf(),
                    offset,
                    topic: channel.topic.clone(),
                    compression,
                });
            }
            queue.push(BagMessage {
                channel: channel.clone(),
                log_time: header.log_time,
                publish_time: header.publish_time,
                sequence: header.sequence,
                data,
                file: fs.path.clone(),
                offset,
                offset_in_chunk,
            });
        }
        // Stable, and linear when the chunk is already in order (the usual case).
        queue.sort_by_key(|m| m.log_time);
        if !queue.is_empty() {
            self.queues.push(queue.into());
        }
        Ok(())
    }

    /// The queue whose next message comes first (ties: the chunk loaded first), and its time.
    fn earliest(&self) -> Option<(usize, u64)> {
        let mut best: Option<(usize, u64)> = None;
        for (i, q) in self.queues.iter().enumerate() {
            if let Some(m) = q.front()
                && best.is_none_or(|(_, t)| m.log_time < t)
            {
                best = Some((i, m.log_time));
            }
        }
        best
    }
}

impl Iterator for BagReader {
    type Item = Result<Event, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(p) = self.problems.pop_front() {
                return Some(Ok(Event::Problem(p)));
            }
            if self.done {
                return None;
            }
            if let Some(plan) = self.plans.get(self.next_plan) {
                let due = match self.earliest() {
                    None => true,
                    Some((_, t)) => plan.start <= t,
                };
                if due {
                    let plan = plan.clone();
                    self.next_plan += 1;
                    if let Err(e) = self.load(plan) {
                        self.done = true;
                        self.queues.clear();
                        return Some(Err(e));
                    }
                    continue;
                }
            }
            match self.earliest() {
                Some((i, _)) => {
                    let queue = &mut self.queues[i];
                    let message = queue.pop_front();
                    if queue.is_empty() {
                        self.queues.remove(i);
                    }
                    if let Some(m) = message {
                        return Some(Ok(Event::Message(m)));
                    }
                }
                None => self.done = true,
            }
        }
    }
}
