//! # input — bounded reading of input files
//!
//! The text inputs (policy.json, models.json, a rosbag2 directory's metadata.yaml, a world
//! document, a URDF, `quality`'s contact set) and mesh files, and the one test of what a path
//! is. Std only, so that the run time and the hand's bindings use it too.
//!
//! An input must be a regular file (or a symbolic link to one): a FIFO would block on open, a
//! character device such as `/dev/zero` would never end, a directory is no text. It is refused
//! by its kind before it is opened, and checked again on the open handle. Its bytes are counted
//! as they are read ([`Read::take`]), so that a file whose metadata understates it, or a stream
//! (`quality -`), cannot grow past the cap: the cap is never a check of `metadata().len()`
//! alone (issue 17.10).
//!
//! Errors are [`io::Error`]s whose text says what is wrong without the path (each crate's error
//! names the path): [`io::ErrorKind::InvalidInput`] for a file that is not a regular one,
//! [`io::ErrorKind::FileTooLarge`] past the cap, [`io::ErrorKind::InvalidData`] for text that
//! is not UTF-8.
//!
//! ```
//! use std::io::Write;
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("policy.json");
//! std::fs::File::create(&path).unwrap().write_all(b"{}").unwrap();
//! assert_eq!(input::read_to_string_capped(&path, 16).unwrap(), "{}");
//! let e = input::read_to_string_capped(&path, 1).unwrap_err();
//! assert_eq!(e.kind(), std::io::ErrorKind::FileTooLarge);
//! let e = input::read_to_string_capped(dir.path(), 16).unwrap_err();
//! assert_eq!(e.to_string(), "a directory, not a regular file");
//! ```

use std::fs::{File, FileType};
use std::io::{self, Read};
use std::path::Path;

/// What a file type is, in words: "a regular file", "a directory", "a symbolic link", "a FIFO",
/// "a character device", "a block device", "a socket".
pub fn kind_of(file_type: &FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if file_type.is_fifo() {
            return "a FIFO";
        }
        if file_type.is_char_device() {
            return "a character device";
        }
        if file_type.is_block_device() {
            return "a block device";
        }
        if file_type.is_socket() {
            return "a socket";
        }
    }
    if file_type.is_file() {
        "a regular file"
    } else if file_type.is_dir() {
        "a directory"
    } else if file_type.is_symlink() {
        "a symbolic link"
    } else {
        "not a regular file"
    }
}

/// The error for a path that is `kind` where a regular file was wanted.
pub fn not_regular(kind: &str) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidInput,
        format!("{kind}, not a regular file"),
    )
}

/// Ok when `path` is a regular file or a symbolic link to one; else the error says what it is
/// (its open would block, or its reading never end). Not-found and permission errors are the
/// system's.
pub fn require_regular(path: &Path) -> io::Result<()> {
    let file_type = std::fs::metadata(path)?.file_type();
    if file_type.is_file() {
        Ok(())
    } else {
        Err(not_regular(kind_of(&file_type)))
    }
}

/// Opens `path` for reading if it is a regular file ([`require_regular`]), checked again on the
/// open handle (it may have been replaced in between).
pub fn open_regular(path: &Path) -> io::Result<File> {
    require_regular(path)?;
    let file = File::open(path)?;
    let file_type = file.metadata()?.file_type();
    if !file_type.is_file() {
        return Err(not_regular(kind_of(&file_type)));
    }
    Ok(file)
}

fn too_large(cap: u64, len: Option<u64>) -> io::Error {
    let what = match len {
        Some(len) => format!("{len} bytes: more than the {cap} bytes allowed"),
        None => format!("more than the {cap} bytes allowed"),
    };
    io::Error::new(io::ErrorKind::FileTooLarge, what)
}

/// Reads `reader` to its end, failing as soon as more than `cap` bytes come (at most `cap` + 1
/// bytes are read and held).
pub fn read_bytes_capped(reader: impl Read, cap: u64) -> io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    reader.take(cap.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(too_large(cap, None));
    }
    Ok(bytes)
}

/// Reads `reader` to its end as UTF-8 text of at most `cap` bytes ([`read_bytes_capped`]).
pub fn read_capped(reader: impl Read, cap: u64) -> io::Result<String> {
    String::from_utf8(read_bytes_capped(reader, cap)?)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "not UTF-8 text"))
}

/// Reads the regular file `path` ([`open_regular`]) of at most `cap` bytes: its stated size is
/// checked first, then the bytes as they are read ([`read_bytes_capped`]).
pub fn read_file_capped(path: &Path, cap: u64) -> io::Result<Vec<u8>> {
    let file = open_regular(path)?;
    let len = file.metadata()?.len();
    if len > cap {
        return Err(too_large(cap, Some(len)));
    }
    read_bytes_capped(file, cap)
}

/// Reads the regular file `path` as UTF-8 text of at most `cap` bytes ([`read_file_capped`]).
pub fn read_to_string_capped(path: &Path, cap: u64) -> io::Result<String> {
    String::from_utf8(read_file_capped(path, cap)?)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "not UTF-8 text"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn finding_10_special_files_are_refused_by_kind_and_streams_are_capped() {
        let dir = tempfile::tempdir().unwrap();
        // A FIFO would block on open; it is refused before that.
        let fifo = dir.path().join("policy.json");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        let e = read_to_string_capped(&fifo, 1 << 20).unwrap_err();
        assert_eq!(e.to_string(), "a FIFO, not a regular file");
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
        // /dev/zero never ends and states a size of 0.
        let e = read_to_string_capped(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert_eq!(e.to_string(), "a character device, not a regular file");
        // A symbolic link to a regular file is read through; to a device, refused.
        let file = dir.path().join("models.json");
        std::fs::File::create(&file)
            .unwrap()
            .write_all(b"[1]")
            .unwrap();
        let link = dir.path().join("link.json");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        assert_eq!(read_to_string_capped(&link, 3).unwrap(), "[1]");
        let to_zero = dir.path().join("zero.json");
        std::os::unix::fs::symlink("/dev/zero", &to_zero).unwrap();
        assert!(read_to_string_capped(&to_zero, 3).is_err());
        // Bytes are counted as they are read, whatever the metadata said.
        let e = read_capped(std::fs::File::open("/dev/zero").unwrap(), 1000).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::FileTooLarge);
        assert_eq!(e.to_string(), "more than the 1000 bytes allowed");
        let e = read_to_string_capped(&file, 2).unwrap_err();
        assert_eq!(e.to_string(), "3 bytes: more than the 2 bytes allowed");
        assert_eq!(read_capped(&b"abc"[..], 3).unwrap(), "abc");
        let e = read_capped(&[0xff_u8][..], 3).unwrap_err();
        assert_eq!(e.to_string(), "not UTF-8 text");
    }
}
