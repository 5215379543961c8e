//! MCAP records parsed with their length fields checked first: [`parse_record`] is the one way
//! the reader parses a record (clippy.toml forbids calling `mcap::parse_record` directly).
//!
//! `mcap::parse_record` (through binrw) reserves a string's declared length before reading it,
//! so a 47-byte file whose metadata record claims a 4 GiB name would allocate 4 GiB (found by
//! fuzzing, `fuzz/regressions/mcap_to_tables/`). Every string, byte array and map of the record
//! types the reader parses is walked here, by the layouts of the MCAP specification, and a length
//! that runs past its record is refused: a length field is a claim, not an allocation.

use std::fmt;

use mcap::McapError;
use mcap::records::{Record, op};

/// Why a record did not parse.
#[derive(Debug)]
pub(super) enum RecordError {
    /// A string, byte array or map that runs past the record (what, and where).
    Length(String),
    /// What mcap's parser says.
    Mcap(McapError),
}

impl fmt::Display for RecordError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RecordError::Length(detail) => f.write_str(detail),
            RecordError::Mcap(e) => e.fmt(f),
        }
    }
}

/// `mcap::parse_record` of the record body `body` of `opcode`, once its length fields are known
/// to lie within it.
pub(super) fn parse_record(opcode: u8, body: &[u8]) -> Result<Record<'_>, RecordError> {
    check_lengths(opcode, body).map_err(RecordError::Length)?;
    #[allow(clippy::disallowed_methods)] // the one call, after the check
    mcap::parse_record(opcode, body).map_err(RecordError::Mcap)
}

/// The records of an uncompressed chunk, `records`, each within it: mcap's reader subtracts a
/// record's length from what is left of the chunk unchecked (an overflow panic with overflow
/// checks on, found by fuzzing: fuzz/regressions/mcap_to_tables/chunk-record-longer-than-chunk).
pub(super) fn check_record_framing(records: &[u8]) -> Result<(), String> {
    let mut at = 0usize;
    while at < records.len() {
        let left = records.len() - at;
        let mut fields = Fields {
            body: &records[at..],
            at: 1,
        };
        fields.prefixed(8, "record").map_err(|detail| {
            format!("the record at byte {at} of the chunk's records runs past them: {detail}")
        })?;
        debug_assert!(fields.at <= left);
        at += fields.at;
    }
    Ok(())
}

/// Walks the record body `body` of `opcode`; `Err` names the field whose length runs past the
/// record. Opcodes without variable-length fields (and unknown ones) pass.
fn check_lengths(opcode: u8, body: &[u8]) -> Result<(), String> {
    let mut c = Fields { body, at: 0 };
    match opcode {
        op::HEADER => {
            c.string("profile")?;
            c.string("library")?;
        }
        op::SCHEMA => {
            c.fixed(2, "id")?;
            c.string("name")?;
            c.string("encoding")?;
            c.string("data")?;
        }
        op::CHANNEL => {
            c.fixed(4, "id and schema id")?;
            c.string("topic")?;
            c.string("message encoding")?;
            c.string_map("metadata")?;
        }
        op::CHUNK => {
            c.fixed(28, "times, uncompressed size and CRC")?;
            c.string("compression")?;
            c.bytes_u64("records")?;
        }
        op::MESSAGE_INDEX => {
            c.fixed(2, "channel id")?;
            c.string("records")?;
        }
        op::CHUNK_INDEX => {
            c.fixed(32, "times, chunk offset and length")?;
            c.string("message index offsets")?;
            c.fixed(8, "message index length")?;
            c.string("compression")?;
        }
        op::ATTACHMENT => {
            c.fixed(16, "times")?;
            c.string("name")?;
            c.string("media type")?;
            c.bytes_u64("data")?;
        }
        op::ATTACHMENT_INDEX => {
            c.fixed(40, "offset, length, times and size")?;
            c.string("name")?;
            c.string("media type")?;
        }
        op::STATISTICS => {
            c.fixed(42, "counts and times")?;
            c.string("channel message counts")?;
        }
        op::METADATA => {
            c.string("name")?;
            c.string_map("metadata")?;
        }
        op::METADATA_INDEX => {
            c.fixed(16, "offset and length")?;
            c.string("name")?;
        }
        _ => {}
    }
    Ok(())
}

/// A cursor over a record body's fields.
struct Fields<'a> {
    body: &'a [u8],
    at: usize,
}

impl Fields<'_> {
    fn left(&self) -> usize {
        self.body.len() - self.at
    }

    fn fixed(&mut self, n: usize, what: &str) -> Result<(), String> {
        if n > self.left() {
            return Err(format!(
                "{what}: {n} bytes at byte {} of a {}-byte record",
                self.at,
                self.body.len()
            ));
        }
        self.at += n;
        Ok(())
    }

    /// A length prefix of `width` bytes, then that many bytes.
    fn prefixed(&mut self, width: usize, what: &str) -> Result<(), String> {
        let at = self.at;
        self.fixed(width, what)?;
        let mut le = [0u8; 8];
        le[..width].copy_from_slice(&self.body[at..at + width]);
        let len = u64::from_le_bytes(le);
        if len > self.left() as u64 {
            return Err(format!(
                "{what} claims {len} bytes at byte {at}, and the record has {} left",
                self.left()
            ));
        }
        self.at += len as usize;
        Ok(())
    }

    /// A u32 length, then that many bytes: a string, a byte array, a map or an array.
    fn string(&mut self, what: &str) -> Result<(), String> {
        self.prefixed(4, what)
    }

    /// A u64 length, then that many bytes.
    fn bytes_u64(&mut self, what: &str) -> Result<(), String> {
        self.prefixed(8, what)
    }

    /// A map<string, string>: its byte length, then keys and values, each within it.
    fn string_map(&mut self, what: &str) -> Result<(), String> {
        let start = self.at;
        self.string(what)?;
        let mut entries = Fields {
            body: &self.body[start + 4..self.at],
            at: 0,
        };
        while entries.left() > 0 {
            entries.string(what)?;
            entries.string(what)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend(s.as_bytes());
        v
    }

    fn metadata(name_len: u32, map: &[u8]) -> Vec<u8> {
        let mut v = name_len.to_le_bytes().to_vec();
        v.extend(b"graspbag");
        v.extend((map.len() as u32).to_le_bytes());
        v.extend(map);
        v
    }

    #[test]
    fn whole_records_pass() {
        let map = [string("hand"), string("{}")].concat();
        assert_eq!(check_lengths(op::METADATA, &metadata(8, &map)), Ok(()));
        let mut schema = vec![1, 0];
        schema.extend(string("pkg/msg/T"));
        schema.extend(string("ros2msg"));
        schema.extend(string("uint8 x\n"));
        assert_eq!(check_lengths(op::SCHEMA, &schema), Ok(()));
        assert_eq!(check_lengths(op::MESSAGE, &[0; 3]), Ok(()));
    }

    /// The fuzzer's first find: a name length of 0xFFFFFFF0 in a 47-byte file.
    #[test]
    fn a_length_past_the_record_is_refused() {
        let err = check_lengths(op::METADATA, &metadata(0xFFFF_FFF0, &[])).unwrap_err();
        assert!(err.starts_with("name claims 4294967280 bytes"), "{err}");
        // A string inside the map, past the map's own length.
        let map = [string("hand"), 0x8000_0000u32.to_le_bytes().to_vec()].concat();
        let err = check_lengths(op::METADATA, &metadata(8, &map)).unwrap_err();
        assert!(err.contains("metadata claims 2147483648"), "{err}");
        // A map longer than the record.
        let mut record = metadata(8, &[]);
        let n = record.len();
        record[n - 4..].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(check_lengths(op::METADATA, &record).is_err());
        // A chunk's records claiming 2^63 bytes; a record shorter than its fixed fields.
        let mut chunk = vec![0; 28];
        chunk.extend(string("zstd"));
        chunk.extend((1u64 << 63).to_le_bytes());
        assert!(check_lengths(op::CHUNK, &chunk).is_err());
        assert!(check_lengths(op::CHANNEL, &[0; 3]).is_err());
    }

    #[test]
    fn chunk_records_lie_within_the_chunk() {
        let record = |len: u64, body: usize| {
            let mut r = vec![op::MESSAGE];
            r.extend(len.to_le_bytes());
            r.extend(vec![0u8; body]);
            r
        };
        assert_eq!(check_record_framing(&[]), Ok(()));
        assert_eq!(
            check_record_framing(&[record(3, 3), record(0, 0)].concat()),
            Ok(())
        );
        // One byte past, a length of 2^63, a prefix cut short.
        assert!(check_record_framing(&record(4, 3)).is_err());
        assert!(check_record_framing(&[record(0, 0), record(1 << 63, 0)].concat()).is_err());
        let err = check_record_framing(&[record(0, 0), vec![op::MESSAGE, 1]].concat()).unwrap_err();
        assert!(err.starts_with("the record at byte 9 "), "{err}");
    }
}
