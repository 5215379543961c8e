//! `graspbag conform RECORDING…`: does each recording follow docs/design.md §2 and §2a
//! ([`ingest::conform`])? A table (one line per violation listed, then the count of each kind)
//! or `--json` (§7); exit 1 when any violation is found.

use std::collections::BTreeMap;
use std::io::Write;

use ingest::conform::{ConformOptions, ConformReport, Kind, conform};
use schemas::topics::Topics;
use serde_json::json;

use super::Outcome;
use crate::cli::ConformArgs;

/// Runs the verb.
pub fn run(args: &ConformArgs) -> anyhow::Result<Outcome> {
    let options = ConformOptions {
        topics: Topics::from(&args.topics),
        delta: args.delta,
        listed_per_kind: args.max_per_kind,
    };
    let mut reports = Vec::with_capacity(args.recordings.len());
    // ingest's errors name the file (and where).
    for path in &args.recordings {
        reports.push(conform(path, &options)?);
    }
    let mut counts: BTreeMap<Kind, u64> = BTreeMap::new();
    for r in &reports {
        for (&k, &n) in &r.counts {
            *counts.entry(k).or_insert(0) += n;
        }
    }
    let total: u64 = counts.values().sum();
    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut out, &to_json(&reports, &counts, total))?;
        writeln!(out)?;
    } else {
        write_table(&mut out, &reports, &counts, total)?;
    }
    Ok(if total == 0 {
        Outcome::Success
    } else {
        Outcome::CheckFailed
    })
}

fn counts_json(counts: &BTreeMap<Kind, u64>) -> serde_json::Value {
    counts
        .iter()
        .map(|(k, n)| (k.name().to_owned(), json!(n)))
        .collect::<serde_json::Map<_, _>>()
        .into()
}

fn to_json(
    reports: &[ConformReport],
    counts: &BTreeMap<Kind, u64>,
    total: u64,
) -> serde_json::Value {
    let recordings: Vec<serde_json::Value> = reports
        .iter()
        .map(|r| {
            json!({
                "path": r.path.display().to_string(),
                "trials": r.trials,
                "probes": r.probes,
                "delta": r.delta,
                "delta_source": r.delta_source,
                "ell": r.ell,
                "violations": r.total(),
                "counts": counts_json(&r.counts),
                "listed": r.violations.iter().map(|v| json!({
                    "kind": v.kind.name(),
                    "trial_id": v.trial_id,
                    "probe_index": v.probe_index,
                    "expected": v.expected,
                    "found": v.found,
                })).collect::<Vec<_>>(),
                "unlisted": r.unlisted(),
                "notes": r.notes,
            })
        })
        .collect();
    json!({
        "conforms": total == 0,
        "violations": total,
        "counts": counts_json(counts),
        "recordings": recordings,
    })
}

fn write_table(
    out: &mut impl Write,
    reports: &[ConformReport],
    counts: &BTreeMap<Kind, u64>,
    total: u64,
) -> std::io::Result<()> {
    for r in reports {
        let path = r.path.display();
        writeln!(
            out,
            "{path}: {} trials, {} probes, δ = {} ({}), {} violations",
            r.trials,
            r.probes,
            r.delta,
            r.delta_source,
            r.total()
        )?;
        for note in &r.notes {
            writeln!(out, "  note: {note}")?;
        }
        for v in &r.violations {
            let trial = v.trial_id.map_or("-".to_owned(), |t| t.to_string());
            let probe = v.probe_index.map_or("-".to_owned(), |p| p.to_string());
            writeln!(
                out,
                "  {path}  trial {trial:>5}  probe {probe:>3}  {:<25}  expected {}; found {}",
                v.kind.name(),
                v.expected,
                v.found
            )?;
        }
        for (k, n) in &r.counts {
            let listed = r.violations.iter().filter(|v| v.kind == *k).count() as u64;
            if *n > listed {
                writeln!(out, "  … and {} more {}", n - listed, k.name())?;
            }
        }
    }
    let recordings = match reports.len() {
        1 => "1 recording".to_owned(),
        n => format!("{n} recordings"),
    };
    if total == 0 {
        writeln!(out, "conforms: no violations in {recordings}")?;
    } else {
        writeln!(out, "{total} violations in {recordings}:")?;
        for (k, n) in counts {
            writeln!(out, "  {:<25}  {n:>8}  {}", k.name(), k.what())?;
        }
    }
    Ok(())
}
