//! `graspbag ingest RECORDING… --out DATASET`: recordings → Parquet tables (docs/design.md §4).
//!
//! A summary goes to stdout; each source's warnings go to stderr.

use std::io::Write;

use ingest::IngestOptions;
use schemas::topics::Topics;

use super::Outcome;
use crate::cli::IngestArgs;

/// Runs the verb.
pub fn run(args: &IngestArgs) -> anyhow::Result<Outcome> {
    let recordings: Vec<&std::path::Path> = args.recordings.iter().map(|p| p.as_path()).collect();
    super::refuse_out_over_inputs(&args.out, &recordings)?;
    let topics = Topics::from(&args.topics);
    let options = IngestOptions::default()
        .with_topics(topics)
        .with_strict(args.strict);
    let report = ingest::ingest(&args.recordings, &args.out, &options)?;
    for w in report.warnings() {
        eprintln!("graspbag: warning: {w}");
    }
    let mut stdout = std::io::stdout().lock();
    for path in &report.recovered {
        writeln!(
            stdout,
            "removed  {} (left by an interrupted ingest)",
            path.display()
        )?;
    }
    for s in &report.added {
        let partial = if s.entry.partial { " (partial)" } else { "" };
        writeln!(
            stdout,
            "added    {} as session {}{partial}",
            s.given.display(),
            s.entry.session
        )?;
    }
    for s in &report.skipped {
        writeln!(stdout, "skipped  {} (already in the dataset)", s.display())?;
    }
    let (a, n) = (&report.rows_added, &report.row_counts);
    writeln!(
        stdout,
        "{}: probes {} (+{}), segments {} (+{}), trials {} (+{})",
        report.out.display(),
        n.probes,
        a.probes,
        n.segments,
        a.segments,
        n.trials,
        a.trials
    )?;
    Ok(Outcome::Success)
}
