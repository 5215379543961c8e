//! `cargo run --release -p ingest --example ingest -- OUT RECORDING…`: the library call that
//! `graspbag ingest` makes, for trying ingest before the CLI is wired.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args_os().skip(1).map(PathBuf::from);
    let out = args.next().ok_or("usage: ingest OUT RECORDING…")?;
    let recordings: Vec<PathBuf> = args.collect();
    let report = ingest::ingest(&recordings, &out, &ingest::IngestOptions::default())?;
    for w in report.warnings() {
        eprintln!("warning: {w}");
    }
    println!(
        "added {} source(s), skipped {}; rows added: probes {}, segments {}, trials {}",
        report.added.len(),
        report.skipped.len(),
        report.rows_added.probes,
        report.rows_added.segments,
        report.rows_added.trials
    );
    Ok(())
}
