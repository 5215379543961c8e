//! One file of a recording while it is planned and read: its handle, size, and the schemas and
//! channels it defines.

use std::collections::HashMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;
use std::sync::Arc;

use super::{ChannelInfo, Problem, ProblemKind};
use crate::error::Error;

/// A schema as the reader keeps it: name, encoding, text (empty when not UTF-8).
#[derive(Debug, Clone, Default)]
pub(super) struct SchemaInfo {
    pub(super) name: String,
    pub(super) encoding: String,
    pub(super) text: String,
}

pub(super) struct FileState {
    pub(super) path: Arc<Path>,
    pub(super) file: File,
    pub(super) size: u64,
    pub(super) schemas: HashMap<u16, SchemaInfo>,
    pub(super) channels: HashMap<u16, Arc<ChannelInfo>>,
    /// Its index in [`BagInfo::files`](super::BagInfo::files).
    pub(super) index: usize,
}

impl FileState {
    pub(super) fn open(path: &Path, index: usize) -> Result<Self, Error> {
        let file = crate::input::open_regular(path).map_err(|e| Error::io(path, e))?;
        let size = file.metadata().map_err(|e| Error::io(path, e))?.len();
        Ok(FileState {
            path: Arc::from(path),
            file,
            size,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            index,
        })
    }

    pub(super) fn problem(
        &self,
        offset: u64,
        time_range: Option<(u64, u64)>,
        kind: ProblemKind,
    ) -> Problem {
        Problem {
            file: self.path.to_path_buf(),
            offset,
            time_range,
            kind,
        }
    }

    /// A [`ProblemKind::BadRecord`] at `offset`: a record of `opcode` that could not be used.
    pub(super) fn bad_record(&self, offset: u64, opcode: u8, detail: String) -> Problem {
        self.problem(offset, None, ProblemKind::BadRecord { opcode, detail })
    }

    pub(super) fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), Error> {
        self.file
            .seek(SeekFrom::Start(offset))
            .and_then(|_| self.file.read_exact(buf))
            .map_err(|e| Error::io(&*self.path, e))
    }

    /// Reads up to `buf.len()` bytes from `offset`, fewer only at the end of the file.
    pub(super) fn read_up_to(&mut self, offset: u64, buf: &mut [u8]) -> Result<usize, Error> {
        self.file
            .seek(SeekFrom::Start(offset))
            .map_err(|e| Error::io(&*self.path, e))?;
        let mut n = 0;
        while n < buf.len() {
            match self.file.read(&mut buf[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(Error::io(&*self.path, e)),
            }
        }
        Ok(n)
    }

    pub(super) fn read_vec(&mut self, offset: u64, len: u64) -> Result<Vec<u8>, Error> {
        // Callers bound `len` by the bytes left in the file and a size cap.
        let len = usize::try_from(len).map_err(|_| Error::Io {
            path: self.path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, "length overflow"),
        })?;
        let mut buf = vec![0u8; len];
        self.read_at(offset, &mut buf)?;
        Ok(buf)
    }

    /// Defines schema `id` (the first definition of an id wins).
    pub(super) fn add_schema(&mut self, id: u16, name: String, encoding: String, data: &[u8]) {
        self.schemas.entry(id).or_insert_with(|| SchemaInfo {
            name,
            encoding,
            text: String::from_utf8(data.to_vec()).unwrap_or_default(),
        });
    }

    /// Defines a channel (the first definition of an id wins), with its schema as defined so
    /// far.
    pub(super) fn add_channel(&mut self, ch: mcap::records::Channel) {
        if self.channels.contains_key(&ch.id) {
            return;
        }
        let schema = self.schemas.get(&ch.schema_id).cloned().unwrap_or_default();
        self.channels.insert(
            ch.id,
            Arc::new(ChannelInfo {
                topic: ch.topic,
                type_name: schema.name,
                schema_encoding: schema.encoding,
                schema_text: schema.text,
                schema_id: ch.schema_id,
                channel_id: ch.id,
                message_encoding: ch.message_encoding,
                metadata: ch.metadata,
                file_index: self.index,
            }),
        );
    }
}
