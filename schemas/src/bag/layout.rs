//! The byte layout of MCAP records that the reader reads itself, without mcap's parser: the
//! 9-byte record prefix, the footer, the fixed header of a Message record, and the sizes the
//! reader caps.

use mcap::records::op;

use super::ProblemKind;

/// Opcode + record length.
pub(super) const PREFIX: u64 = 9;
/// Footer record (opcode, length, 20-byte body) plus the end magic.
pub(super) const FOOTER_AND_MAGIC: u64 = 9 + 20 + 8;
/// Message record header: channel id, sequence, log time, publish time.
pub(super) const MESSAGE_HEADER: usize = 2 + 4 + 8 + 8;
/// The largest non-chunk record (schema, channel, metadata, summary record) read into memory.
pub(super) const MAX_RECORD_BYTES: u64 = 64 << 20;
/// Loose (unchunked) messages are read in runs of at most this many bytes.
pub(super) const LOOSE_RUN_BYTES: u64 = 4 << 20;

/// A record prefix (at least [`PREFIX`] bytes): its opcode and length.
pub(super) fn split_prefix(b: &[u8]) -> (u8, u64) {
    let mut len = [0u8; 8];
    len.copy_from_slice(&b[1..9]);
    (b[0], u64::from_le_bytes(len))
}

/// The fixed fields of a Message record.
pub(super) struct MessageHeader {
    pub(super) channel_id: u16,
    pub(super) sequence: u32,
    pub(super) log_time: u64,
    pub(super) publish_time: u64,
}

/// A Message record body: its header and its payload.
pub(super) fn parse_message(data: &[u8]) -> Result<(MessageHeader, &[u8]), ProblemKind> {
    if data.len() < MESSAGE_HEADER {
        return Err(ProblemKind::BadRecord {
            opcode: op::MESSAGE,
            detail: format!(
                "message record of {} bytes, shorter than its {MESSAGE_HEADER}-byte header",
                data.len()
            ),
        });
    }
    let u64_at = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&data[i..i + 8]);
        u64::from_le_bytes(b)
    };
    let header = MessageHeader {
        channel_id: u16::from_le_bytes([data[0], data[1]]),
        sequence: u32::from_le_bytes([data[2], data[3], data[4], data[5]]),
        log_time: u64_at(6),
        publish_time: u64_at(14),
    };
    Ok((header, &data[MESSAGE_HEADER..]))
}
