//! `graspbag inspect RECORDING [--json]`: duration, topics, trials and problems.

use std::io::Write;

use schemas::inspect::{InspectReport, inspect};
use schemas::topics::Topics;

use super::Outcome;
use crate::cli::InspectArgs;

/// Runs the verb.
pub fn run(args: &InspectArgs) -> anyhow::Result<Outcome> {
    let report = inspect(&args.recording, &Topics::from(&args.topics))?;
    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut out, &report)?;
        writeln!(out)?;
    } else {
        write_table(&mut out, &report)?;
    }
    Ok(Outcome::Success)
}

fn write_table(out: &mut impl Write, r: &InspectReport) -> std::io::Result<()> {
    writeln!(out, "recording  {}", r.path)?;
    writeln!(out, "duration   {:.3} s", r.duration_ns as f64 * 1e-9)?;
    writeln!(out)?;
    let width = r
        .topics
        .iter()
        .map(|t| t.name.len())
        .max()
        .unwrap_or(5)
        .max(5);
    let type_width = r
        .topics
        .iter()
        .map(|t| t.type_name.len())
        .max()
        .unwrap_or(4)
        .max(4);
    writeln!(
        out,
        "{:<width$}  {:<type_width$}  {:<8}  {:>8}",
        "topic", "type", "encoding", "messages"
    )?;
    for t in &r.topics {
        writeln!(
            out,
            "{:<width$}  {:<type_width$}  {:<8}  {:>8}",
            t.name, t.type_name, t.encoding, t.count
        )?;
    }
    writeln!(out)?;
    let labels: Vec<String> = r
        .trials
        .labels
        .iter()
        .map(|(label, n)| format!("{}: {n}", grasp::trial::label_for_people(label)))
        .collect();
    if labels.is_empty() {
        writeln!(out, "trials     {}", r.trials.count)?;
    } else {
        writeln!(out, "trials     {} ({})", r.trials.count, labels.join(", "))?;
    }
    if r.problems.is_empty() {
        writeln!(out, "problems   none")?;
    } else {
        writeln!(out, "problems   {}", r.problems.len())?;
        for p in &r.problems {
            writeln!(out, "  - {p}")?;
        }
    }
    Ok(())
}
