//! `graspbag export RECORDING --topic T --out FILE.parquet`: any one topic of a recording as a
//! Parquet table ([`ingest::export_topic`]); one line on stdout says what was written.

use std::io::Write;

use crate::cli::ExportArgs;

use super::Outcome;

/// Runs the verb.
pub fn run(args: &ExportArgs) -> anyhow::Result<Outcome> {
    super::refuse_out_file(&args.out, &[args.recording.as_path()])?;
    let report = ingest::export_topic(&args.recording, &args.topic, &args.out)?;
    writeln!(
        std::io::stdout().lock(),
        "wrote {}: {} messages of {} ({})",
        report.out.display(),
        report.rows,
        args.topic,
        report.type_name
    )?;
    Ok(Outcome::Success)
}
