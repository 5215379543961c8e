//! One handler per verb, `<verb>::run(&<Verb>Args)`; each is a thin call into a library crate.

use anyhow::Context as _;
use std::io;
use std::path::{Path, PathBuf};

use crate::cli::Command;

mod categorize;
mod conform;
mod drive;
mod experiment;
mod export;
mod fit;
mod ingest;
mod inspect;
mod learn;
mod quality;
mod replay;
mod simulate;
mod world;

/// What a verb that did not fail reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything ran and every check held.
    Success,
    /// A check failed (`replay --require`, `conform`): exit 1.
    CheckFailed,
}

/// Runs one verb.
pub fn run(command: &Command) -> anyhow::Result<Outcome> {
    match command {
        Command::Experiment(args) => experiment::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Inspect(args) => inspect::run(args),
        Command::Ingest(args) => ingest::run(args),
        Command::Export(args) => export::run(args),
        Command::Fit(args) => fit::run(args),
        Command::Learn(args) => learn::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Quality(args) => quality::run(args),
        Command::Conform(args) => conform::run(args),
        Command::Drive(args) => drive::run(args),
        Command::Categorize(args) => categorize::run(args),
        Command::World(command) => world::run(command),
    }
}

/// A progress display for a library's [`::learn::Progress`] reports: a spinner with what is
/// counted, how many (of how many, when known) and the time elapsed, on stderr and only when
/// stderr is a terminal (indicatif hides it otherwise), cleared when dropped.
pub struct ProgressLine(indicatif::ProgressBar);

impl ProgressLine {
    /// A new display, ticking on its own so that it shows life between reports.
    pub fn new() -> ProgressLine {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} {msg} {elapsed}")
                .expect("a valid template"),
        );
        bar.enable_steady_tick(std::time::Duration::from_millis(250));
        ProgressLine(bar)
    }

    /// Shows `p`.
    pub fn report(&self, p: ::learn::Progress) {
        if self.0.is_hidden() {
            return;
        }
        self.0.set_message(match p.total {
            Some(total) => format!("{}: {}/{total}", p.what, p.done),
            None => format!("{}: {}", p.what, p.done),
        });
    }
}

impl Drop for ProgressLine {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}

/// The error as one line, its causes after it separated by ": " (what `{:#}` prints), each
/// cause once: a cause whose text the line already holds (an error whose message includes its
/// source, as serde_json's and io's wrappers often do) is not repeated.
pub fn message(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.is_empty() {
            line = text;
        } else if !text.is_empty() && !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}

/// True when the error is a write to a closed pipe (`graspbag inspect … | head`): success.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        let io_kind = c.downcast_ref::<io::Error>().map(io::Error::kind);
        // serde_json's writer errors hide the io::Error from `source()`.
        let json_kind = c
            .downcast_ref::<serde_json::Error>()
            .and_then(serde_json::Error::io_error_kind);
        io_kind.or(json_kind) == Some(io::ErrorKind::BrokenPipe)
    })
}

/// `path` made absolute with every link resolved, as far as it exists: its longest existing
/// ancestor canonicalised, the rest appended (an output often does not exist yet).
fn resolved(path: &Path) -> Option<PathBuf> {
    let absolute = std::path::absolute(path).ok()?;
    let mut rest = Vec::new();
    let mut at = absolute.as_path();
    loop {
        if let Ok(base) = at.canonicalize() {
            return Some(rest.iter().rev().fold(base, |p, name| p.join(name)));
        }
        rest.push(at.file_name()?.to_owned());
        at = at.parent()?;
    }
}

/// `inputs` and, for each that is a dataset, the recordings its manifest names: what replay
/// reads, and where learn's re-probing looks for mesh files, so what an `--out` must not
/// replace.
/// A dataset that cannot be opened adds nothing here; the verb reports it.
pub fn with_dataset_sources(inputs: &[&Path]) -> Vec<PathBuf> {
    let mut all: Vec<PathBuf> = inputs.iter().map(|p| p.to_path_buf()).collect();
    for input in inputs.iter().filter(|p| p.is_dir()) {
        if let Ok(Some(dataset)) = schemas::dataset::Dataset::open_if_any(input) {
            all.extend(
                dataset
                    .manifest()
                    .sources
                    .iter()
                    .map(|s| dataset.source_path(s))
                    .map(|p| p.canonicalize().unwrap_or(p)),
            );
        }
    }
    all
}

/// Writes a part of a sharded stage (`fit --part`, `learn --part`), atomically: JSON in one zstd
/// frame (docs/design.md §5 Shards).
pub fn write_part<T: serde::Serialize>(part: &T, path: &Path) -> anyhow::Result<()> {
    let mut encoder = zstd::Encoder::new(Vec::new(), 3)?;
    serde_json::to_writer(&mut encoder, part)?;
    let bytes = encoder.finish()?;
    schemas::atomic::write(path, &bytes).with_context(|| format!("writing {}", path.display()))
}

/// A part decompresses to at most this many times its size (ours compress about 17-fold), so
/// that a hostile one cannot make a merge allocate without bound.
pub const PART_MAX_EXPANSION: u64 = 256;

/// Reads a part that [`write_part`] wrote; the error names the file and what is wrong.
pub fn read_part<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    use std::io::Read as _;
    let not_a_part = || format!("{}: not a part written by --part", path.display());
    let file = std::fs::File::open(path).with_context(|| format!("reading {}", path.display()))?;
    let size = file.metadata().map(|m| m.len()).unwrap_or(0);
    let limit = size
        .saturating_mul(PART_MAX_EXPANSION)
        .saturating_add(1 << 20);
    let decoder = zstd::Decoder::new(file).with_context(not_a_part)?;
    let mut text = std::io::BufReader::new(decoder).take(limit.saturating_add(1));
    let part = serde_json::from_reader(&mut text);
    if text.limit() == 0 {
        anyhow::bail!(
            "{}: not a part written by --part: it decompresses to more than {PART_MAX_EXPANSION} \
             times its size",
            path.display()
        );
    }
    part.with_context(not_a_part)
}

/// [`refuse_out_over_inputs`] for an output file, which must also be one that
/// [`schemas::atomic::AtomicFile`] may replace (absent, a regular file, a link to one): checked
/// before the work, not only when its result is written.
pub fn refuse_out_file(out: &Path, inputs: &[&Path]) -> anyhow::Result<()> {
    schemas::atomic::file_destination(out)
        .map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    refuse_out_over_inputs(out, inputs)
}

/// A file's (device, inode): the same for every link to it.
#[cfg(unix)]
fn file_id(meta: &std::fs::Metadata) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    Some((meta.dev(), meta.ino()))
}

#[cfg(not(unix))]
fn file_id(_: &std::fs::Metadata) -> Option<(u64, u64)> {
    None
}

/// Refuses an `--out` that would overwrite one of the command's inputs (issue 17.2): the same
/// file (after resolving links, or another hard link to it), or a path inside an input
/// directory (a dataset, a rosbag2 directory). Inputs that do not exist are left to the verb to
/// report.
pub fn refuse_out_over_inputs(out: &Path, inputs: &[&Path]) -> anyhow::Result<()> {
    let Some(out_resolved) = resolved(out) else {
        return Ok(());
    };
    let out_id = std::fs::metadata(out).ok().and_then(|m| file_id(&m));
    for input in inputs {
        let Ok(meta) = std::fs::metadata(input) else {
            continue;
        };
        let Ok(input_resolved) = input.canonicalize() else {
            continue;
        };
        let same = (out_id.is_some() && out_id == file_id(&meta)) || out_resolved == input_resolved;
        let inside = meta.is_dir() && out_resolved.starts_with(&input_resolved);
        if same || inside {
            let relation = if same { "is" } else { "is inside" };
            anyhow::bail!(
                "--out {} {relation} the input {}: an output never overwrites an input",
                out.display(),
                input.display()
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(clippy::disallowed_methods)] // test set-up
    fn finding_2_an_out_over_an_input_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("D");
        std::fs::create_dir(&d).unwrap();
        std::fs::write(d.join("probes.parquet"), "").unwrap();
        let models = dir.path().join("m.json");
        std::fs::write(&models, "{}").unwrap();
        let link = dir.path().join("link.json");
        std::os::unix::fs::symlink(&models, &link).unwrap();
        let hard = dir.path().join("hard.json");
        std::fs::hard_link(&models, &hard).unwrap();
        let inputs = [d.as_path(), models.as_path()];
        let refused = |out: &Path| {
            refuse_out_over_inputs(out, &inputs)
                .unwrap_err()
                .to_string()
        };
        let e = refused(&d.join("probes.parquet"));
        assert!(e.contains("is inside the input"), "{e}");
        assert!(refused(&d.join("manifest.json")).contains("is inside"));
        assert!(refused(&d.join("new/deeper.json")).contains("is inside"));
        assert!(refused(&d.join("../D/x.json")).contains("is inside"));
        assert!(refused(&d).contains("is the input"));
        assert!(refused(&models).contains("is the input"));
        assert!(refused(&link).contains("is the input"));
        assert!(refused(&hard).contains("is the input"));
        for fine in ["policy.json", "D2/x.json"] {
            refuse_out_over_inputs(&dir.path().join(fine), &inputs).unwrap();
        }
        // Relative paths resolve like absolute ones.
        let cwd = std::env::current_dir().unwrap();
        let rel = pathdiff(&d.join("probes.parquet"), &cwd);
        assert!(refuse_out_over_inputs(&rel, &inputs).is_err());
    }

    /// `to` relative to `from`, through `..` (test helper).
    fn pathdiff(to: &Path, from: &Path) -> PathBuf {
        let ups = from.components().count() - 1;
        let mut p: PathBuf = std::iter::repeat_n("..", ups).collect();
        p.push(to.strip_prefix("/").unwrap());
        p
    }

    /// Issue 17.18: "nope.json: No such file or directory (os error 2): No such file or
    /// directory (os error 2)" — an error whose message includes its source, printed with the
    /// chain, said the source twice. Each cause prints once; distinct causes all print.
    #[test]
    fn finding_18_each_cause_prints_once() {
        let read = ::learn::policy::PolicyFile::read(std::path::Path::new("/nonexistent/p.json"))
            .unwrap_err();
        let e = anyhow::Error::new(read).context("--policy p.json");
        let line = message(&e);
        assert_eq!(line.matches("os error 2").count(), 1, "{line}");
        assert!(
            line.starts_with("--policy p.json: /nonexistent/p.json: "),
            "{line}"
        );

        let json = ::learn::policy::PolicyFile::from_json("{").unwrap_err();
        let line = message(&anyhow::Error::new(json));
        assert_eq!(line.matches("line 1").count(), 1, "{line}");

        let io = std::io::Error::other("disk on fire");
        let e = anyhow::Error::new(io)
            .context("writing x")
            .context("running y");
        assert_eq!(message(&e), "running y: writing x: disk on fire");
    }
}
