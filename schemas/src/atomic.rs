//! The atomic writers of outputs: [`AtomicFile`], the one writer of a single output file, and
//! [`AtomicDir`], of an output directory written whole (`experiment --out`, `simulate --out`).
//!
//! A file is written into a uniquely named temporary file in the destination's directory,
//! synced, and renamed into place by [`AtomicFile::commit`]; an `AtomicFile` dropped without a
//! commit removes its temporary file, so a failed or interrupted write leaves the destination as
//! it was (docs/design.md §7: never a partial output).
//!
//! What a destination may be (issue 17.1): absent, a regular file (replaced), or a symbolic link
//! to a regular file — written through: the temporary file goes beside the link's resolved
//! target and the rename replaces the target; the link stays. Anything else is refused before a
//! byte is written, with an error saying what it is: a directory, a FIFO, a character device
//! (`/dev/null`), a socket, a symbolic link to one of these, or a dangling symbolic link. Nothing
//! is ever renamed over a file that is not a regular one (checked again just before the rename).
//!
//! Temporary names are `.<name>.tmp-<pid>-<unique>`, beside the destination. A process killed
//! while writing leaves one behind; the next writer of the same destination removes those whose
//! process is gone ([`remove_stale_temporaries`]: only this pattern, only for that name, only when
//! `/proc` says the process is not running).
//!
//! ```
//! use std::io::Write;
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("policy.json");
//! let mut out = schemas::atomic::AtomicFile::create(&path).unwrap();
//! out.file().write_all(b"{}").unwrap();
//! assert!(!path.exists(), "nothing is there before the commit");
//! out.commit().unwrap();
//! assert_eq!(std::fs::read(&path).unwrap(), b"{}");
//! ```

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::input::kind_of;

fn refused(what: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, what)
}

/// The file an output at `path` replaces: `path` itself when it is absent or a regular file,
/// the resolved target of a symbolic link to a regular file; an error for anything else.
pub fn file_destination(path: &Path) -> io::Result<PathBuf> {
    let meta = match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(path.to_owned()),
        other => other?,
    };
    let file_type = meta.file_type();
    if file_type.is_file() {
        return Ok(path.to_owned());
    }
    if !file_type.is_symlink() {
        return Err(refused(format!(
            "{}, not a regular file: an output never replaces one",
            kind_of(&file_type)
        )));
    }
    match std::fs::metadata(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            let target = std::fs::read_link(path)?;
            Err(refused(format!(
                "a dangling symbolic link (to {}, which does not exist): an output is written \
                 through a link only to a regular file",
                target.display()
            )))
        }
        Err(e) => Err(e),
        Ok(target) if target.is_file() => std::fs::canonicalize(path),
        Ok(target) => Err(refused(format!(
            "a symbolic link to {}, not to a regular file: an output never replaces one",
            kind_of(&target.file_type())
        ))),
    }
}

fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

fn file_name_of(path: &Path) -> io::Result<String> {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "not a file name"))
}

/// The prefix of every temporary name of an output named `name`, before its unique part.
fn temporary_prefix(name: &str) -> String {
    format!(".{name}.tmp-{}-", std::process::id())
}

static UNIQUE: AtomicU64 = AtomicU64::new(0);

/// A fresh temporary name beside `dest`: `.<name>.tmp-<pid>-<n>`, unique within the process
/// (the pid makes it unique across running processes).
pub fn temporary_name(dest: &Path) -> io::Result<PathBuf> {
    let name = file_name_of(dest)?;
    let n = UNIQUE.fetch_add(1, Ordering::Relaxed);
    Ok(dest.with_file_name(format!("{}{n}", temporary_prefix(&name))))
}

/// Whether process `pid` is running, by `/proc`; `true` when that cannot be told (no procfs).
fn process_running(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.join("self").exists() || proc.join(pid.to_string()).exists()
}

/// The pid of a temporary name `.<name>.tmp-<pid>-<unique>`, and the `<name>`.
fn parse_temporary(entry: &str) -> Option<(&str, u32)> {
    let inner = entry.strip_prefix('.')?;
    let at = inner.rfind(".tmp-")?;
    let (name, rest) = (&inner[..at], &inner[at + ".tmp-".len()..]);
    let (pid, unique) = rest.split_once('-')?;
    if name.is_empty() || unique.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((name, pid.parse().ok()?))
}

/// Whether the file name `entry` is a temporary name of this module's pattern whose process is
/// not running: what a killed writer left.
pub fn is_stale_temporary(entry: &str) -> bool {
    parse_temporary(entry)
        .is_some_and(|(_, pid)| pid != std::process::id() && !process_running(pid))
}

/// Removes the temporary files and directories that writers of `dest` left when they were
/// killed: entries beside it named `.<name>.tmp-<pid>-…` whose process is not running. Nothing
/// else is touched; failures are ignored (it is tidying, not a precondition). Returns how many
/// were removed.
pub fn remove_stale_temporaries(dest: &Path) -> usize {
    let Ok(name) = file_name_of(dest) else {
        return 0;
    };
    let Ok(entries) = std::fs::read_dir(parent_of(dest)) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let entry_name = entry.file_name();
        let Some(entry_name) = entry_name.to_str() else {
            continue;
        };
        let ours = parse_temporary(entry_name).is_some_and(|(n, _)| n == name);
        if !ours || !is_stale_temporary(entry_name) {
            continue;
        }
        let path = entry.path();
        let gone = match entry.file_type() {
            Ok(t) if t.is_dir() => std::fs::remove_dir_all(&path),
            Ok(_) => std::fs::remove_file(&path),
            Err(e) => Err(e),
        };
        removed += usize::from(gone.is_ok());
    }
    removed
}

fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// An output file being written; it appears at its path only on [`AtomicFile::commit`].
#[derive(Debug)]
pub struct AtomicFile {
    tmp: tempfile::NamedTempFile,
    /// The file the rename replaces ([`file_destination`]).
    dest: PathBuf,
}

impl AtomicFile {
    /// Starts writing `path`: a temporary file beside its destination (unique per call, so that
    /// two writers of one path, in one process or two, never share it). Refuses a destination
    /// that is not absent, a regular file or a link to one (see the [module docs](self)).
    pub fn create(path: &Path) -> io::Result<AtomicFile> {
        file_name_of(path)?;
        let dest = file_destination(path)?;
        remove_stale_temporaries(&dest);
        let tmp = tempfile::Builder::new()
            .prefix(&temporary_prefix(&file_name_of(&dest)?))
            .suffix("")
            .tempfile_in(parent_of(&dest))?;
        Ok(AtomicFile { tmp, dest })
    }

    /// The temporary file, to write into.
    pub fn file(&mut self) -> &mut File {
        self.tmp.as_file_mut()
    }

    /// Another handle on the temporary file (for a writer that takes its file by value).
    pub fn reopen(&self) -> io::Result<File> {
        self.tmp.reopen()
    }

    /// Syncs the temporary file and renames it over the destination, unless the destination
    /// has meanwhile become something other than a regular file.
    pub fn commit(self) -> io::Result<()> {
        self.tmp.as_file().sync_all()?;
        match std::fs::symlink_metadata(&self.dest) {
            Ok(m) if !m.file_type().is_file() => {
                return Err(refused(format!(
                    "{} appeared while the output was written: an output never replaces one",
                    kind_of(&m.file_type())
                )));
            }
            Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(e),
            _ => {}
        }
        let dir = parent_of(&self.dest).to_owned();
        self.tmp.persist(&self.dest).map_err(|e| e.error)?;
        sync_dir(&dir);
        Ok(())
    }
}

/// Writes `bytes` to `path` atomically ([`AtomicFile`]).
pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut out = AtomicFile::create(path)?;
    out.file().write_all(bytes)?;
    out.commit()
}

/// An output directory being written whole: everything goes into a temporary directory beside
/// the destination ([`AtomicDir::path`]), switched into place in one step by
/// [`AtomicDir::commit`]; dropped uncommitted, it is removed and the destination is as it was
/// (issue 17.8).
///
/// The destination is absent (the switch is a rename), or a directory, or a symbolic link to one
/// (resolved: the target is switched, the link stays), which the switch replaces whole — on
/// Linux by exchanging the two in one `renameat2(RENAME_EXCHANGE)`, then removing the old one.
/// What an existing destination may hold is the caller's to check before it starts.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let out = dir.path().join("experiment");
/// std::fs::create_dir(&out).unwrap();
/// schemas::atomic::write(&out.join("old.json"), b"old").unwrap();
/// let new = schemas::atomic::AtomicDir::create(&out).unwrap();
/// schemas::atomic::write(&new.path().join("summary.json"), b"{}").unwrap();
/// assert!(out.join("old.json").exists(), "the old directory until the commit");
/// new.commit().unwrap();
/// assert!(out.join("summary.json").exists() && !out.join("old.json").exists());
/// assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "nothing else is left");
/// ```
#[derive(Debug)]
pub struct AtomicDir {
    tmp: PathBuf,
    dest: PathBuf,
    committed: bool,
}

impl AtomicDir {
    /// Starts writing the directory `path` (whose parent must exist): removes what killed
    /// writers of it left ([`remove_stale_temporaries`]) and creates the temporary directory.
    pub fn create(path: &Path) -> io::Result<AtomicDir> {
        // `.` or `..` has no name of its own: the directory it names has.
        let named;
        let path = if path.file_name().is_none() {
            named = std::fs::canonicalize(path)?;
            named.as_path()
        } else {
            path
        };
        file_name_of(path)?;
        let dest = match std::fs::symlink_metadata(path) {
            Err(e) if e.kind() == io::ErrorKind::NotFound => path.to_owned(),
            Err(e) => return Err(e),
            Ok(m) if m.is_dir() => path.to_owned(),
            Ok(m) if m.file_type().is_symlink() => match std::fs::metadata(path) {
                Ok(t) if t.is_dir() => std::fs::canonicalize(path)?,
                Ok(t) => {
                    return Err(refused(format!(
                        "a symbolic link to {}, not to a directory",
                        kind_of(&t.file_type())
                    )));
                }
                Err(e) if e.kind() == io::ErrorKind::NotFound => {
                    return Err(refused(format!(
                        "a dangling symbolic link (to {}, which does not exist)",
                        std::fs::read_link(path)?.display()
                    )));
                }
                Err(e) => return Err(e),
            },
            Ok(m) => {
                return Err(refused(format!(
                    "{}, not a directory",
                    kind_of(&m.file_type())
                )));
            }
        };
        remove_stale_temporaries(&dest);
        let tmp = temporary_name(&dest)?;
        std::fs::create_dir(&tmp)?;
        Ok(AtomicDir {
            tmp,
            dest,
            committed: false,
        })
    }

    /// The temporary directory, to write into.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// The directory it replaces (a link resolved).
    pub fn destination(&self) -> &Path {
        &self.dest
    }

    /// Switches the written directory into place in one step and removes the one it replaced
    /// (a failure to remove that is ignored: it has a temporary name, and the next writer of the
    /// destination removes it).
    pub fn commit(mut self) -> io::Result<()> {
        sync_dir(&self.tmp);
        let parent = parent_of(&self.dest).to_owned();
        let replaced = match std::fs::symlink_metadata(&self.dest) {
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                std::fs::rename(&self.tmp, &self.dest)?;
                false
            }
            Err(e) => return Err(e),
            Ok(m) if m.is_dir() => {
                exchange(&self.tmp, &self.dest)?;
                true
            }
            Ok(m) => {
                return Err(refused(format!(
                    "{} appeared while the output was written, not a directory",
                    kind_of(&m.file_type())
                )));
            }
        };
        self.committed = true;
        sync_dir(&parent);
        if replaced {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
        Ok(())
    }
}

/// Exchanges the directories `a` and `b` in one step.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> io::Result<()> {
    use rustix::fs::{CWD, RenameFlags, renameat_with};
    renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE).map_err(io::Error::from)
}

/// Elsewhere, in two renames: `b` aside to a temporary name, then `a` to `b`; `a` then names
/// the old `b`, as after an exchange.
#[cfg(not(target_os = "linux"))]
fn exchange(a: &Path, b: &Path) -> io::Result<()> {
    let aside = temporary_name(b)?;
    std::fs::rename(b, &aside)?;
    if let Err(e) = std::fs::rename(a, b) {
        let _ = std::fs::rename(&aside, b);
        return Err(e);
    }
    std::fs::rename(&aside, a)
}

impl Drop for AtomicDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    fn mkfifo(path: &Path) {
        let made = std::process::Command::new("mkfifo")
            .arg(path)
            .status()
            .unwrap();
        assert!(made.success());
    }

    #[test]
    fn an_uncommitted_file_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.parquet");
        std::fs::File::create(&path)
            .unwrap()
            .write_all(b"old")
            .unwrap();
        let mut out = AtomicFile::create(&path).unwrap();
        out.file().write_all(b"half").unwrap();
        drop(out);
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn two_writers_of_one_path_do_not_share_a_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("policy.json");
        let mut a = AtomicFile::create(&path).unwrap();
        let mut b = AtomicFile::create(&path).unwrap();
        a.file().write_all(b"a").unwrap();
        b.file().write_all(b"b").unwrap();
        a.commit().unwrap();
        b.commit().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"b");
    }

    #[test]
    fn finding_1_non_regular_destinations_are_refused_and_links_written_through() {
        let dir = tempfile::tempdir().unwrap();
        // A FIFO: refused by kind, left a FIFO.
        let fifo = dir.path().join("fifo.json");
        mkfifo(&fifo);
        let e = write(&fifo, b"x").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
        assert!(
            e.to_string().starts_with("a FIFO, not a regular file"),
            "{e}"
        );
        assert!(kind_of(&std::fs::symlink_metadata(&fifo).unwrap().file_type()) == "a FIFO");
        // A directory.
        let e = write(dir.path(), b"x").unwrap_err();
        assert!(e.to_string().starts_with("a directory"), "{e}");
        // /dev/null is only checked for refusal: nothing is written to it.
        let e = AtomicFile::create(Path::new("/dev/null")).unwrap_err();
        assert!(e.to_string().starts_with("a character device"), "{e}");
        // A link to a device, and a dangling link.
        let to_null = dir.path().join("null.json");
        std::os::unix::fs::symlink("/dev/null", &to_null).unwrap();
        let e = write(&to_null, b"x").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("a symbolic link to a character device"),
            "{e}"
        );
        let dangling = dir.path().join("dangling.json");
        std::os::unix::fs::symlink(dir.path().join("absent"), &dangling).unwrap();
        let e = write(&dangling, b"x").unwrap_err();
        assert!(e.to_string().starts_with("a dangling symbolic link"), "{e}");
        assert!(!e.to_string().contains("exists:"), "{e}");
        // A link to a regular file elsewhere: the target is replaced, the link stays.
        let other = tempfile::tempdir().unwrap();
        let target = other.path().join("real.json");
        write(&target, b"old").unwrap();
        let link = dir.path().join("link.json");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        write(&link, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert_eq!(names(other.path()), ["real.json"]);
        assert_eq!(
            names(dir.path()),
            ["dangling.json", "fifo.json", "link.json", "null.json"]
        );
    }

    #[test]
    fn finding_8_stale_temporaries_of_dead_processes_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("policy.json");
        // pid 4194304 is above Linux's largest (pid_max ≤ 2^22): never a running process.
        let stale_file = dir.path().join(".policy.json.tmp-4194304-abc");
        let stale_dir = dir.path().join(".policy.json.tmp-4194304-7");
        std::fs::File::create(&stale_file).unwrap();
        std::fs::create_dir(&stale_dir).unwrap();
        std::fs::File::create(stale_dir.join("x")).unwrap();
        // Not ours: another name, a running process (ours), no pid.
        let keep = [
            ".models.json.tmp-4194304-1".to_owned(),
            format!(".policy.json.tmp-{}-1", std::process::id()),
            ".policy.json.tmp-x-1".to_owned(),
            ".policy.json.tmp-1".to_owned(),
        ];
        for k in &keep {
            std::fs::File::create(dir.path().join(k)).unwrap();
        }
        write(&path, b"{}").unwrap();
        let mut expected: Vec<String> = keep.to_vec();
        expected.push("policy.json".to_owned());
        expected.sort();
        assert_eq!(names(dir.path()), expected);
    }

    #[test]
    fn finding_8_a_directory_is_replaced_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("experiment");
        std::fs::create_dir(&out).unwrap();
        write(&out.join("summary.json"), b"old").unwrap();
        write(&out.join("policy.json"), b"old").unwrap();
        // Interrupted after one of two files: nothing changes, nothing is left.
        let half = AtomicDir::create(&out).unwrap();
        write(&half.path().join("summary.json"), b"new").unwrap();
        drop(half);
        assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), b"old");
        assert_eq!(names(dir.path()), ["experiment"]);
        // Committed: both new at once, the old directory removed.
        let whole = AtomicDir::create(&out).unwrap();
        write(&whole.path().join("summary.json"), b"new").unwrap();
        write(&whole.path().join("policy.json"), b"new").unwrap();
        whole.commit().unwrap();
        assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), b"new");
        assert_eq!(std::fs::read(out.join("policy.json")).unwrap(), b"new");
        assert_eq!(names(dir.path()), ["experiment"]);
        // Absent: a plain rename. Through a link to a directory: the target is replaced.
        let fresh = dir.path().join("fresh");
        let new = AtomicDir::create(&fresh).unwrap();
        write(&new.path().join("a"), b"1").unwrap();
        new.commit().unwrap();
        assert_eq!(names(&fresh), ["a"]);
        let link = dir.path().join("link");
        std::os::unix::fs::symlink(&fresh, &link).unwrap();
        let new = AtomicDir::create(&link).unwrap();
        write(&new.path().join("b"), b"2").unwrap();
        new.commit().unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(names(&fresh), ["b"]);
        // A file is no directory.
        let e = AtomicDir::create(&out.join("summary.json")).unwrap_err();
        assert!(e.to_string().starts_with("a regular file"), "{e}");
    }
}
