//! Plain CDR as ROS 2 puts it on the wire (`message_encoding` `cdr`).
//!
//! A payload starts with a 4-byte encapsulation header: two bytes naming the representation
//! (`00 00` CDR_BE, `00 01` CDR_LE) and two option bytes, which are ignored. The body follows.
//! Every primitive is aligned to its own size (float64, int64 and uint64 to 8) relative to the
//! start of the body, i.e. the byte after the header. Strings are a uint32 length that counts
//! the NUL terminator, then the bytes and the NUL; sequences are a uint32 element count, then the
//! elements; fixed arrays are their elements; bool is one byte, 0 or 1. A payload may end with
//! up to 3 padding bytes after the last field. Other representations (XCDR2, parameter lists)
//! are refused with [`DecodeError::UnsupportedEncapsulation`], which names them; a payload that
//! is a zstd or LZ4 frame (a message compressed on its own) with [`DecodeError::Compressed`].
//!
//! Untrusted bytes never cause a panic or an allocation beyond what they hold: every length is
//! checked against the bytes that remain before anything is reserved for it.
//!
//! Offsets in errors count from the first byte of the payload, the encapsulation header
//! included, so they can be read off a hex dump of the MCAP message data.

use thiserror::Error;

/// Size of the encapsulation header that starts every CDR payload.
pub const HEADER_LEN: usize = 4;

/// Trailing padding accepted after the last field of a payload (docs/design.md §2).
pub const MAX_TRAILING_PADDING: usize = 3;

/// Byte order of a plain CDR payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Endianness {
    /// `CDR_LE` (`00 01`): what ROS 2 on x86 and ARM writes. The default.
    #[default]
    Little,
    /// `CDR_BE` (`00 00`).
    Big,
}

impl Endianness {
    /// The two representation-identifier bytes of the encapsulation header.
    pub fn header(self) -> [u8; HEADER_LEN] {
        match self {
            Endianness::Little => [0x00, 0x01, 0x00, 0x00],
            Endianness::Big => [0x00, 0x00, 0x00, 0x00],
        }
    }

    /// Reads the encapsulation header of `payload`: the byte order of plain CDR, or an error
    /// that names the representation when it is not plain CDR.
    pub fn from_header(payload: &[u8]) -> Result<Self, DecodeError> {
        if payload.len() < HEADER_LEN {
            return Err(DecodeError::Truncated {
                offset: 0,
                what: "encapsulation header",
                expected: HEADER_LEN,
                got: payload.len(),
            });
        }
        if let Some(compression) = compression_of(payload) {
            return Err(DecodeError::Compressed { compression });
        }
        let id = u16::from_be_bytes([payload[0], payload[1]]);
        match id {
            0x0000 => Ok(Endianness::Big),
            0x0001 => Ok(Endianness::Little),
            other => Err(DecodeError::UnsupportedEncapsulation {
                kind: encapsulation_name(other),
                id: other,
            }),
        }
    }
}

/// The name of an RTPS/DDS-XTypes encapsulation identifier (`"XCDR2_LE"`, `"PL_CDR_BE"`, …);
/// `None` for an identifier that is none of them.
pub fn encapsulation_name(id: u16) -> Option<&'static str> {
    Some(match id {
        0x0000 => "CDR_BE",
        0x0001 => "CDR_LE",
        0x0002 => "PL_CDR_BE",
        0x0003 => "PL_CDR_LE",
        0x0004 => "XML",
        0x0006 => "XCDR2_BE (RTPS 2.3 id)",
        0x0007 => "XCDR2_LE (RTPS 2.3 id)",
        0x0008 => "D_XCDR2_BE (delimited, RTPS 2.3 id)",
        0x0009 => "D_XCDR2_LE (delimited, RTPS 2.3 id)",
        0x000a => "PL_XCDR2_BE (parameter list, RTPS 2.3 id)",
        0x000b => "PL_XCDR2_LE (parameter list, RTPS 2.3 id)",
        0x0010 => "XCDR2_BE",
        0x0011 => "XCDR2_LE",
        0x0012 => "PL_XCDR2_BE (parameter list)",
        0x0013 => "PL_XCDR2_LE (parameter list)",
        0x0014 => "D_XCDR2_BE (delimited)",
        0x0015 => "D_XCDR2_LE (delimited)",
        _ => return None,
    })
}

/// The compression whose frame `payload` is, by its magic number: `"zstd"` (`28 b5 2f fd`) or
/// `"lz4"` (an LZ4 frame, `04 22 4d 18`). A CDR payload never starts so (its first byte is 0),
/// so such a payload is a message compressed on its own, as rosbag2 and rosbags write with
/// `--compression-mode message`.
pub fn compression_of(payload: &[u8]) -> Option<&'static str> {
    match payload.get(..4)? {
        [0x28, 0xb5, 0x2f, 0xfd] => Some("zstd"),
        [0x04, 0x22, 0x4d, 0x18] => Some("lz4"),
        _ => None,
    }
}

fn describe_encapsulation(kind: &Option<&'static str>, id: u16) -> String {
    match kind {
        Some(kind) => format!("unsupported CDR encapsulation {kind} (0x{id:04x})"),
        None => format!("unknown CDR encapsulation identifier 0x{id:04x}"),
    }
}

/// Why a CDR payload did not decode. Offsets count from the first byte of the payload, the
/// 4-byte encapsulation header included.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// Fewer bytes remain than the next item needs.
    #[error("truncated at byte {offset}: {what} needs {expected} bytes, {got} remain")]
    Truncated {
        /// Where the item starts.
        offset: usize,
        /// What was being read (`"float64"`, `"string length"`, …).
        what: &'static str,
        /// Bytes the item needs.
        expected: usize,
        /// Bytes that remain.
        got: usize,
    },
    /// A string or sequence length that the remaining bytes cannot hold; nothing was allocated.
    #[error("at byte {offset}: {what} {len} needs at least {expected} bytes, only {got} remain")]
    LengthExceedsData {
        /// Where the length field starts.
        offset: usize,
        /// `"string length"`, `"sequence length"` or `"fixed array length"`.
        what: &'static str,
        /// The length read.
        len: u64,
        /// The least number of bytes that many elements take.
        expected: u64,
        /// Bytes that remain after the length field.
        got: usize,
    },
    /// A bounded string or sequence (`string<=N`, `T[<=N]`) longer than its bound.
    #[error("at byte {offset}: {what} {got} exceeds the schema's bound of {expected}")]
    BoundExceeded {
        /// Where the length field starts.
        offset: usize,
        /// `"string length"` or `"sequence length"`.
        what: &'static str,
        /// The bound.
        expected: u64,
        /// The length read.
        got: u64,
    },
    /// The payload is not plain CDR.
    #[error(
        "{}: only plain CDR (CDR_LE 00 01, CDR_BE 00 00) is read",
        describe_encapsulation(kind, *id)
    )]
    UnsupportedEncapsulation {
        /// The representation's name, e.g. `"XCDR2_LE"`; `None` for an identifier that names
        /// no representation.
        kind: Option<&'static str>,
        /// The representation identifier.
        id: u16,
    },
    /// The payload is a compressed frame ([`compression_of`]), not CDR: the recording was
    /// written with per-message compression.
    #[error(
        "the payload is a {compression} frame, not CDR: the message was compressed on its own \
         (rosbag2 compression mode `message`), which is not read"
    )]
    Compressed {
        /// `"zstd"` or `"lz4"`.
        compression: &'static str,
    },
    /// A bool byte that is neither 0 nor 1.
    #[error("at byte {offset}: bool must be 0 or 1, got {got}")]
    InvalidBool {
        /// Where the byte is.
        offset: usize,
        /// Its value.
        got: u8,
    },
    /// A string whose last byte (the terminator) is not NUL.
    #[error("at byte {offset}: string is not NUL-terminated (last byte {got:#04x})")]
    MissingNul {
        /// Where the string's length field starts.
        offset: usize,
        /// The byte found where the NUL belongs.
        got: u8,
    },
    /// A string that is not UTF-8.
    #[error("at byte {offset}: string is not valid UTF-8")]
    InvalidUtf8 {
        /// Where the string's length field starts.
        offset: usize,
    },
    /// More bytes after the last field than the 3 of padding that are allowed.
    #[error("at byte {offset}: {got} bytes left after the last field, expected at most {expected}")]
    TrailingBytes {
        /// Where the unread bytes start.
        offset: usize,
        /// [`MAX_TRAILING_PADDING`].
        expected: usize,
        /// Bytes left over.
        got: usize,
    },
    /// A decoded message lacks a field that the Rust type needs, or has it with another type.
    /// (A [`crate::msgs::TypedDecoder`] finds this when it is built; decoding reports it only
    /// for values built by hand.)
    #[error("{type_name}: field `{field}` should be {expected}, got {got}")]
    FieldMismatch {
        /// The message type, e.g. `graspbag_msgs/msg/Contact`.
        type_name: String,
        /// The field's name.
        field: String,
        /// What the Rust type needs.
        expected: String,
        /// What the message holds (`"nothing"` when the field is missing).
        got: String,
    },
    /// An error inside a field, with the field's path from the message root
    /// (`contacts[2].position.x`).
    #[error("in field `{path}`: {source}")]
    InField {
        /// Dotted path with indices.
        path: String,
        /// The error.
        source: Box<DecodeError>,
    },
}

impl DecodeError {
    /// The byte offset of the error within the payload, when it has one.
    pub fn offset(&self) -> Option<usize> {
        match self {
            DecodeError::Truncated { offset, .. }
            | DecodeError::LengthExceedsData { offset, .. }
            | DecodeError::BoundExceeded { offset, .. }
            | DecodeError::InvalidBool { offset, .. }
            | DecodeError::MissingNul { offset, .. }
            | DecodeError::InvalidUtf8 { offset }
            | DecodeError::TrailingBytes { offset, .. } => Some(*offset),
            DecodeError::UnsupportedEncapsulation { .. } | DecodeError::Compressed { .. } => {
                Some(0)
            }
            DecodeError::FieldMismatch { .. } => None,
            DecodeError::InField { source, .. } => source.offset(),
        }
    }

    /// Prefixes the field path of this error with `segment` (a field name or `[i]`).
    pub(crate) fn in_field(self, segment: &str) -> DecodeError {
        match self {
            DecodeError::InField { path, source } => DecodeError::InField {
                path: join_field_path(segment, &path),
                source,
            },
            other => DecodeError::InField {
                path: segment.to_string(),
                source: Box::new(other),
            },
        }
    }
}

/// A cursor over a CDR payload: reads aligned primitives, strings and lengths.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
    endianness: Endianness,
}

macro_rules! read_prim {
    ($(#[$doc:meta] $name:ident -> $ty:ty, $what:literal;)*) => {$(
        #[$doc]
        #[inline]
        pub fn $name(&mut self) -> Result<$ty, DecodeError> {
            const N: usize = std::mem::size_of::<$ty>();
            let bytes: [u8; N] = self.take_aligned::<N>($what)?;
            Ok(match self.endianness {
                Endianness::Little => <$ty>::from_le_bytes(bytes),
                Endianness::Big => <$ty>::from_be_bytes(bytes),
            })
        }
    )*};
}

impl<'a> CdrReader<'a> {
    /// Starts reading `payload`: checks its encapsulation header and positions the cursor at the
    /// start of the body.
    pub fn new(payload: &'a [u8]) -> Result<Self, DecodeError> {
        let endianness = Endianness::from_header(payload)?;
        Ok(CdrReader {
            data: payload,
            pos: HEADER_LEN,
            endianness,
        })
    }

    /// The payload's byte order.
    pub fn endianness(&self) -> Endianness {
        self.endianness
    }

    /// The current offset from the start of the payload (header included).
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    /// Skips the padding that aligns the cursor to `align` bytes relative to the body start.
    /// Padding past the end of the payload is left for the next read to report.
    #[inline]
    fn align(&mut self, align: usize) {
        let body = self.pos - HEADER_LEN;
        let pad = (align - body % align) % align;
        self.pos = (self.pos + pad).min(self.data.len());
    }

    #[inline]
    fn take_aligned<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], DecodeError> {
        let start = self.pos;
        let body = start - HEADER_LEN;
        let pad = (N - body % N) % N;
        let begin = start + pad;
        match self.data.get(begin..begin + N) {
            Some(slice) => {
                self.pos = begin + N;
                let mut out = [0u8; N];
                out.copy_from_slice(slice);
                Ok(out)
            }
            None => Err(DecodeError::Truncated {
                offset: begin.min(self.data.len()),
                what,
                expected: N,
                got: self.data.len().saturating_sub(begin),
            }),
        }
    }

    read_prim! {
        /// Reads an `int8`.
        read_i8 -> i8, "int8";
        /// Reads a `uint8`, `byte` or `char`.
        read_u8 -> u8, "uint8";
        /// Reads an `int16`.
        read_i16 -> i16, "int16";
        /// Reads a `uint16`.
        read_u16 -> u16, "uint16";
        /// Reads an `int32`.
        read_i32 -> i32, "int32";
        /// Reads a `uint32`.
        read_u32 -> u32, "uint32";
        /// Reads an `int64` (8-byte aligned).
        read_i64 -> i64, "int64";
        /// Reads a `uint64` (8-byte aligned).
        read_u64 -> u64, "uint64";
        /// Reads a `float32`.
        read_f32 -> f32, "float32";
        /// Reads a `float64` (8-byte aligned).
        read_f64 -> f64, "float64";
    }

    /// Reads a `bool`: one byte, 0 or 1.
    #[inline]
    pub fn read_bool(&mut self) -> Result<bool, DecodeError> {
        let offset = self.pos;
        match self.read_u8()? {
            0 => Ok(false),
            1 => Ok(true),
            got => Err(DecodeError::InvalidBool { offset, got }),
        }
    }

    /// Reads a sequence's element count and checks that `min_elem_size` bytes per element fit
    /// in what remains, before the caller allocates anything for them.
    pub fn read_seq_len(
        &mut self,
        min_elem_size: usize,
        bound: Option<usize>,
    ) -> Result<usize, DecodeError> {
        self.align(4);
        let offset = self.pos;
        let len = self.read_u32()?;
        if let Some(bound) = bound
            && len as usize > bound
        {
            return Err(DecodeError::BoundExceeded {
                offset,
                what: "sequence length",
                expected: bound as u64,
                got: len as u64,
            });
        }
        self.check_fits(offset, "sequence length", len as u64, min_elem_size)?;
        Ok(len as usize)
    }

    /// Checks that `count` elements of at least `min_elem_size` bytes each fit in what remains.
    pub fn check_fits(
        &self,
        offset: usize,
        what: &'static str,
        count: u64,
        min_elem_size: usize,
    ) -> Result<(), DecodeError> {
        let need = count.saturating_mul(min_elem_size.max(1) as u64);
        if need > self.remaining() as u64 {
            return Err(DecodeError::LengthExceedsData {
                offset,
                what,
                len: count,
                expected: need,
                got: self.remaining(),
            });
        }
        Ok(())
    }

    /// Reads a `string` (or `string<=bound`): uint32 length counting the NUL, bytes, NUL.
    /// A length of 0 is read as the empty string, as some writers emit it.
    pub fn read_string(&mut self, bound: Option<usize>) -> Result<String, DecodeError> {
        self.read_str(bound).map(str::to_owned)
    }

    /// Reads a string without copying it.
    pub fn read_str(&mut self, bound: Option<usize>) -> Result<&'a str, DecodeError> {
        self.align(4);
        let offset = self.pos;
        let len = self.read_u32()? as usize;
        if len == 0 {
            return Ok("");
        }
        if len > self.remaining() {
            return Err(DecodeError::LengthExceedsData {
                offset,
                what: "string length",
                len: len as u64,
                expected: len as u64,
                got: self.remaining(),
            });
        }
        if let Some(bound) = bound
            && len - 1 > bound
        {
            return Err(DecodeError::BoundExceeded {
                offset,
                what: "string length",
                expected: bound as u64,
                got: (len - 1) as u64,
            });
        }
        let bytes = &self.data[self.pos..self.pos + len];
        let (text, nul) = bytes.split_at(len - 1);
        if nul[0] != 0 {
            return Err(DecodeError::MissingNul {
                offset,
                got: nul[0],
            });
        }
        let text = std::str::from_utf8(text).map_err(|_| DecodeError::InvalidUtf8 { offset })?;
        self.pos += len;
        Ok(text)
    }

    /// Reads a `wstring` (or `wstring<=bound`): uint32 count of UTF-16 code units, then the
    /// units, 2 bytes each, without terminator (as Fast-DDS and Cyclone DDS write it for ROS 2).
    pub fn read_wstring(&mut self, bound: Option<usize>) -> Result<String, DecodeError> {
        self.align(4);
        let offset = self.pos;
        let len = self.read_u32()? as u64;
        if let Some(bound) = bound
            && len > bound as u64
        {
            return Err(DecodeError::BoundExceeded {
                offset,
                what: "wstring length",
                expected: bound as u64,
                got: len,
            });
        }
        self.check_fits(offset, "wstring length", len, 2)?;
        let mut units = Vec::with_capacity(len as usize);
        for _ in 0..len {
            units.push(self.read_u16()?);
        }
        String::from_utf16(&units).map_err(|_| DecodeError::InvalidUtf8 { offset })
    }

    /// Reads `n` raw bytes (a `uint8[]`/`byte[]` body) without copying.
    pub fn read_bytes(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(DecodeError::Truncated {
                offset: self.pos,
                what: "byte array",
                expected: n,
                got: self.remaining(),
            });
        }
        let out = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }

    /// Checks that at most [`MAX_TRAILING_PADDING`] bytes are left: call after the last field.
    pub fn finish(&self) -> Result<(), DecodeError> {
        let left = self.remaining();
        if left > MAX_TRAILING_PADDING {
            return Err(DecodeError::TrailingBytes {
                offset: self.pos,
                expected: MAX_TRAILING_PADDING,
                got: left,
            });
        }
        Ok(())
    }
}

/// Builds a CDR payload: the encapsulation header, then aligned fields.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
    endianness: Endianness,
}

macro_rules! write_prim {
    ($(#[$doc:meta] $name:ident($ty:ty);)*) => {$(
        #[$doc]
        #[inline]
        pub fn $name(&mut self, v: $ty) {
            const N: usize = std::mem::size_of::<$ty>();
            self.align(N);
            match self.endianness {
                Endianness::Little => self.buf.extend_from_slice(&v.to_le_bytes()),
                Endianness::Big => self.buf.extend_from_slice(&v.to_be_bytes()),
            }
        }
    )*};
}

impl CdrWriter {
    /// Starts a payload in the given byte order (writes the encapsulation header).
    pub fn new(endianness: Endianness) -> Self {
        let mut buf = Vec::with_capacity(64);
        buf.extend_from_slice(&endianness.header());
        CdrWriter { buf, endianness }
    }

    /// The byte order being written.
    pub fn endianness(&self) -> Endianness {
        self.endianness
    }

    #[inline]
    fn align(&mut self, align: usize) {
        let body = self.buf.len() - HEADER_LEN;
        let pad = (align - body % align) % align;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    write_prim! {
        /// Writes an `int8`.
        write_i8(i8);
        /// Writes a `uint8`, `byte` or `char`.
        write_u8(u8);
        /// Writes an `int16`.
        write_i16(i16);
        /// Writes a `uint16`.
        write_u16(u16);
        /// Writes an `int32`.
        write_i32(i32);
        /// Writes a `uint32`.
        write_u32(u32);
        /// Writes an `int64` (8-byte aligned).
        write_i64(i64);
        /// Writes a `uint64` (8-byte aligned).
        write_u64(u64);
        /// Writes a `float32`.
        write_f32(f32);
        /// Writes a `float64` (8-byte aligned).
        write_f64(f64);
    }

    /// Writes a `bool` as one byte.
    #[inline]
    pub fn write_bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// Writes a `string`: uint32 length counting the NUL, the bytes, the NUL.
    ///
    /// # Panics
    /// If the string is 4 GiB or longer, which CDR cannot express.
    pub fn write_string(&mut self, s: &str) {
        let len = u32::try_from(s.len() + 1).expect("CDR strings are shorter than 4 GiB");
        self.write_u32(len);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// Writes a sequence's element count.
    ///
    /// # Panics
    /// If `len` does not fit in a uint32.
    pub fn write_seq_len(&mut self, len: usize) {
        self.write_u32(u32::try_from(len).expect("CDR sequences hold fewer than 2^32 elements"));
    }

    /// Writes raw bytes (the body of a `uint8[]`).
    pub fn write_bytes(&mut self, b: &[u8]) {
        self.buf.extend_from_slice(b);
    }

    /// The finished payload. No trailing padding is added (readers accept up to 3 bytes of it,
    /// and ROS 2's own writers vary).
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// `prefix` and `rest` joined into one field path as errors print them: `a.b`, `a[3]`,
/// `a[3].b`; either may be empty.
pub(crate) fn join_field_path(prefix: &str, rest: &str) -> String {
    match (prefix.is_empty(), rest.is_empty() || rest.starts_with('[')) {
        (true, _) => rest.to_string(),
        (false, true) => format!("{prefix}{rest}"),
        (false, false) => format!("{prefix}.{rest}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_paths_join_as_errors_print_them() {
        assert_eq!(join_field_path("", "a"), "a");
        assert_eq!(join_field_path("a", ""), "a");
        assert_eq!(join_field_path("a", "b"), "a.b");
        assert_eq!(join_field_path("a", "[3]"), "a[3]");
        assert_eq!(join_field_path("a", "[3].b"), "a[3].b");
        assert_eq!(join_field_path("", "[3]"), "[3]");
    }

    #[test]
    fn float64_after_uint8_is_aligned_to_8_relative_to_the_body() {
        let mut w = CdrWriter::new(Endianness::Little);
        w.write_u8(7);
        w.write_f64(1.5);
        let bytes = w.finish();
        let mut expected = vec![0x00, 0x01, 0x00, 0x00, 7, 0, 0, 0, 0, 0, 0, 0];
        expected.extend_from_slice(&1.5f64.to_le_bytes());
        assert_eq!(bytes, expected);

        let mut r = CdrReader::new(&bytes).unwrap();
        assert_eq!(r.read_u8().unwrap(), 7);
        assert_eq!(r.read_f64().unwrap(), 1.5);
        r.finish().unwrap();
    }

    #[test]
    fn big_endian_layout() {
        let mut w = CdrWriter::new(Endianness::Big);
        w.write_bool(true);
        w.write_u32(0x0102_0304);
        w.write_string("hi");
        w.write_i16(-2);
        let bytes = w.finish();
        assert_eq!(
            bytes,
            vec![
                0x00, 0x00, 0x00, 0x00, // CDR_BE
                1, 0, 0, 0, // bool + pad to 4
                1, 2, 3, 4, // u32
                0, 0, 0, 3, b'h', b'i', 0, // string length 3 incl. NUL
                0, // pad to 2
                0xff, 0xfe, // i16 -2
            ]
        );
        let mut r = CdrReader::new(&bytes).unwrap();
        assert_eq!(r.endianness(), Endianness::Big);
        assert!(r.read_bool().unwrap());
        assert_eq!(r.read_u32().unwrap(), 0x0102_0304);
        assert_eq!(r.read_str(None).unwrap(), "hi");
        assert_eq!(r.read_i16().unwrap(), -2);
        r.finish().unwrap();
    }

    #[test]
    fn other_encapsulations_are_refused_by_name() {
        let e = CdrReader::new(&[0x00, 0x07, 0, 0, 1, 2, 3, 4]).unwrap_err();
        assert!(matches!(
            e,
            DecodeError::UnsupportedEncapsulation { id: 7, .. }
        ));
        assert!(e.to_string().contains("XCDR2"), "{e}");
        let e = CdrReader::new(&[0x00, 0x03, 0, 0]).unwrap_err();
        assert!(e.to_string().contains("PL_CDR_LE"), "{e}");
        let e = CdrReader::new(&[0x00, 0x11, 0, 0]).unwrap_err();
        assert!(e.to_string().contains("XCDR2_LE"), "{e}");
    }

    /// Was "unsupported CDR encapsulation unknown encapsulation (0x28b5)".
    #[test]
    fn an_unknown_encapsulation_is_worded_once() {
        let e = CdrReader::new(&[0x12, 0x34, 0, 0]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown CDR encapsulation identifier 0x1234: only plain CDR (CDR_LE 00 01, CDR_BE \
             00 00) is read"
        );
    }

    /// A rosbags `--compress-mode message` payload read as CDR gave "unknown encapsulation
    /// (0x28b5)".
    #[test]
    fn a_zstd_compressed_payload_is_named_as_such() {
        let zstd = [0x28, 0xb5, 0x2f, 0xfd, 0x20, 0x08, 0x41, 0x00];
        let e = CdrReader::new(&zstd).unwrap_err();
        assert_eq!(
            e,
            DecodeError::Compressed {
                compression: "zstd"
            }
        );
        assert!(e.to_string().contains("zstd frame, not CDR"), "{e}");
        assert_eq!(compression_of(&[0x04, 0x22, 0x4d, 0x18, 0]), Some("lz4"));
        assert_eq!(compression_of(&Endianness::Little.header()), None);
        assert_eq!(compression_of(&[0x28, 0xb5]), None);
    }

    #[test]
    fn short_header_is_an_error() {
        let e = CdrReader::new(&[0x00]).unwrap_err();
        assert!(matches!(e, DecodeError::Truncated { got: 1, .. }));
    }

    #[test]
    fn string_length_of_2_pow_31_is_an_error_not_an_allocation() {
        let mut bytes = vec![0x00, 0x01, 0, 0];
        bytes.extend_from_slice(&(1u32 << 31).to_le_bytes());
        bytes.extend_from_slice(b"abc\0");
        let mut r = CdrReader::new(&bytes).unwrap();
        let e = r.read_string(None).unwrap_err();
        assert_eq!(
            e,
            DecodeError::LengthExceedsData {
                offset: 4,
                what: "string length",
                len: 1 << 31,
                expected: 1 << 31,
                got: 4
            }
        );
    }

    #[test]
    fn sequence_length_of_2_pow_31_is_an_error() {
        let mut bytes = vec![0x00, 0x01, 0, 0];
        bytes.extend_from_slice(&(1u32 << 31).to_le_bytes());
        let mut r = CdrReader::new(&bytes).unwrap();
        let e = r.read_seq_len(8, None).unwrap_err();
        assert!(matches!(e, DecodeError::LengthExceedsData { len, .. } if len == 1 << 31));
        assert_eq!(e.offset(), Some(4));
    }

    #[test]
    fn truncated_reads_name_offset_expected_and_got() {
        let bytes = [0x00, 0x01, 0, 0, 1, 2, 3];
        let mut r = CdrReader::new(&bytes).unwrap();
        let e = r.read_f64().unwrap_err();
        assert_eq!(
            e,
            DecodeError::Truncated {
                offset: 4,
                what: "float64",
                expected: 8,
                got: 3
            }
        );
    }

    #[test]
    fn bad_bool_and_missing_nul() {
        let mut r = CdrReader::new(&[0, 1, 0, 0, 2]).unwrap();
        assert_eq!(
            r.read_bool().unwrap_err(),
            DecodeError::InvalidBool { offset: 4, got: 2 }
        );
        let mut r = CdrReader::new(&[0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b']).unwrap();
        assert!(matches!(
            r.read_str(None).unwrap_err(),
            DecodeError::MissingNul {
                offset: 4,
                got: b'b'
            }
        ));
    }

    #[test]
    fn trailing_padding_up_to_3_bytes() {
        let r = CdrReader::new(&[0, 1, 0, 0, 0, 0, 0]).unwrap();
        r.finish().unwrap();
        let r = CdrReader::new(&[0, 1, 0, 0, 0, 0, 0, 0]).unwrap();
        assert!(matches!(
            r.finish().unwrap_err(),
            DecodeError::TrailingBytes { got: 4, .. }
        ));
    }

    #[test]
    fn empty_string_with_zero_length_is_accepted() {
        let mut r = CdrReader::new(&[0, 1, 0, 0, 0, 0, 0, 0]).unwrap();
        assert_eq!(r.read_str(None).unwrap(), "");
    }

    #[test]
    fn bounded_string_over_its_bound() {
        let mut w = CdrWriter::new(Endianness::Little);
        w.write_string("hello");
        let bytes = w.finish();
        let mut r = CdrReader::new(&bytes).unwrap();
        assert!(matches!(
            r.read_str(Some(3)).unwrap_err(),
            DecodeError::BoundExceeded {
                expected: 3,
                got: 5,
                ..
            }
        ));
    }

    #[test]
    fn field_paths_nest() {
        let e = DecodeError::InvalidBool { offset: 9, got: 3 }
            .in_field("in_contact")
            .in_field("[2]")
            .in_field("contacts");
        assert_eq!(
            e.to_string(),
            "in field `contacts[2].in_contact`: at byte 9: bool must be 0 or 1, got 3"
        );
        assert_eq!(e.offset(), Some(9));
    }
}
