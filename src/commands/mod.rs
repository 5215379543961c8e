//! One handler per verb, `<verb>::run(&<Verb>Args)`; each is a thin call into a library crate.

use std::io;

use crate::cli::Command;

mod experiment;
mod export;
mod fit;
mod ingest;
mod inspect;
mod learn;
mod quality;
mod replay;
mod simulate;

/// What a verb that did not fail reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything ran and every check held.
    Success,
    /// A check failed (`replay --require`): exit 1.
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

#[cfg(test)]
mod tests {
    use super::*;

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
