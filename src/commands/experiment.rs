//! `graspbag experiment`: the paper's study in the simulator (docs/design.md §5, §7).
//!
//! Writes DIR/summary.json, DIR/policy.json and the three figures, and prints the headline
//! table. DIR is written whole: the files go into a temporary directory beside it, switched into
//! place in one step ([`schemas::atomic::AtomicDir`]), so that a killed run leaves the old DIR
//! as it was, never new files beside old ones (issue 17.8). An existing DIR may hold only what
//! experiment writes (it is replaced whole).

use std::io::Write;
use std::path::Path;

use anyhow::bail;

use anyhow::Context;
use grasp::controller::ControllerSettings;
use grasp::mu0::Mu0Method;
use grasp::stats::ScoreSummary;
use grasp::trial::Environment;
use learn::model::FitSettings;
use learn::study::{Categories, StudySettings, StudySummary, run_study};
use sim::{SimSettings, Simulator, WorldDoc};

use super::Outcome;
use crate::cli::ExperimentArgs;

/// The study's world: `doc`'s simulator with seed `seed`, scoring grasps by `mu0`.
fn world(doc: &WorldDoc, seed: u64, mu0: Mu0Method) -> SimSettings {
    let mut settings = doc.settings(seed, ControllerSettings::default());
    settings.simulator.mu0 = mu0;
    settings
}

/// Runs the verb.
pub fn run(args: &ExperimentArgs) -> anyhow::Result<Outcome> {
    let out = args.out.as_path();
    check_replaceable(out)?;
    let doc = WorldDoc::load(&args.world).context("--world")?;
    Simulator::new(world(&doc, args.seed, args.mu0.method()))
        .with_context(|| format!("--world {}", args.world))?;
    let settings = StudySettings {
        trials: args.trials,
        model_trials: args.model_trials,
        eval_trials: args.eval_trials,
        seed: args.seed,
        mu0: args.mu0.method(),
        fit: FitSettings::default().with_regressor(args.regressor.regressor()),
        ..StudySettings::default()
    };
    let simulator = |seed| -> Box<dyn Environment> {
        Box::new(
            Simulator::new(world(&doc, seed, settings.mu0))
                .expect("the world was built with another seed above"),
        )
    };
    let result = run_study(&simulator, &settings);
    let summary = result.summary();
    let summary_json = serde_json::to_string_pretty(&summary)?;
    let world = world(&doc, args.seed, settings.mu0);
    let mut policy = result.policy.clone().with_controller(world.controller);
    policy.provenance.world = world.to_json_objects();
    policy.provenance.world.remove("controller"); // the policy's own `controller`
    write_whole(out, |dir| {
        learn::write_atomic(&dir.join("summary.json"), summary_json.as_bytes())?;
        crate::figures::write_all(&result, dir)?;
        learn::write_policy(&policy, &dir.join("policy.json"))?;
        Ok(())
    })?;

    let mut stdout = std::io::stdout().lock();
    if args.json {
        writeln!(stdout, "{summary_json}")?;
    } else {
        write_headline(&mut stdout, &summary, out)?;
    }
    Ok(Outcome::Success)
}

/// The files experiment writes into DIR.
const FILES: [&str; 7] = [
    "summary.json",
    "policy.json",
    "learning_curves.png",
    "histograms.png",
    "phase_portraits.png",
    "transition_graphs.png",
    "categories.png",
];

/// Whether an entry of an existing DIR is experiment's: one of [`FILES`], or a temporary file
/// of one of them (a killed run's).
fn is_ours(name: &str) -> bool {
    FILES
        .iter()
        .any(|f| name == *f || name.starts_with(&format!(".{f}.")))
}

/// DIR may be absent, or a directory holding only what experiment writes (the switch replaces
/// it whole, so anything else in it would be lost): checked before the study runs.
fn check_replaceable(out: &Path) -> anyhow::Result<()> {
    if std::fs::symlink_metadata(out).is_err() {
        return Ok(());
    }
    let entries = std::fs::read_dir(out)
        .with_context(|| format!("--out {}: not a directory", out.display()))?;
    for entry in entries {
        let name = entry
            .with_context(|| format!("--out {}: not a readable directory", out.display()))?
            .file_name();
        let name = name.to_string_lossy();
        if !is_ours(&name) && !schemas::atomic::is_stale_temporary(&name) {
            bail!(
                "--out {}: holds {name}, which experiment does not write; the directory is \
                 replaced whole, so give a new directory or one of experiment's",
                out.display()
            );
        }
    }
    Ok(())
}

/// Writes DIR whole: `write` fills a temporary directory beside it, which then replaces DIR in
/// one step; if `write` fails, DIR is as it was and the temporary directory is removed.
fn write_whole(out: &Path, write: impl FnOnce(&Path) -> anyhow::Result<()>) -> anyhow::Result<()> {
    check_replaceable(out)?;
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    let dir = schemas::atomic::AtomicDir::create(out)
        .with_context(|| format!("--out {}", out.display()))?;
    write(dir.path())?;
    dir.commit().with_context(|| {
        format!(
            "--out {}: switching the new files into place",
            out.display()
        )
    })
}

fn pct(s: &ScoreSummary) -> String {
    format!(
        "{:5.1}% [{:4.1}, {:4.1}]",
        100.0 * s.frac_above,
        100.0 * s.frac_above_ci.0,
        100.0 * s.frac_above_ci.1
    )
}

fn write_headline(out: &mut impl Write, s: &StudySummary, dir: &Path) -> std::io::Result<()> {
    writeln!(
        out,
        "graspbag experiment: seed {}, {} models from {} segments ({} after merging), {} learning trials, {} shared evaluation objects",
        s.seed, s.models.before, s.models.segments, s.models.after, s.trials, s.eval_trials
    )?;
    writeln!(
        out,
        "states visited {}, fallbacks {}",
        s.states_visited, s.fallbacks
    )?;
    writeln!(out)?;
    let scored = match s.mu0 {
        "heuristic" => ", scores 1 − μ0 by the paper's heuristic μ0 (an upper bound)",
        _ => "",
    };
    writeln!(
        out,
        "fraction of grasps scoring above 0.8 (95% Wilson interval){scored}"
    )?;
    let families: Vec<&String> = s.per_family.keys().collect();
    write!(out, "{:<22} {:>22}", "policy", "all")?;
    for f in &families {
        write!(out, " {:>22}", f)?;
    }
    writeln!(out, " {:>6}", "mean")?;
    let best = format!(
        "best single ({})",
        s.best_single.controller.as_deref().unwrap_or("?")
    );
    let rows = [
        ("native", "native", &s.native),
        ("learned", "learned", &s.learned),
        (best.as_str(), "best_single", &s.best_single),
        ("oracle", "oracle", &s.oracle),
    ];
    for (name, key, p) in rows {
        write!(out, "{name:<22} {:>22}", pct(&p.summary))?;
        for f in &families {
            write!(out, " {:>22}", pct(&s.per_family[*f][key]))?;
        }
        writeln!(out, " {:>6.3}", p.summary.mean_score)?;
    }
    writeln!(out)?;
    writeln!(
        out,
        "learned vs native: {:+.1} points, McNemar exact p = {:.2e} ({} objects only learned got above 0.8, {} only native)",
        100.0 * s.learned_vs_native.difference,
        s.learned_vs_native.p_value,
        s.learned_vs_native.learned_only,
        s.learned_vs_native.native_only
    )?;
    for (policy, c) in &s.categories {
        match c {
            Categories::Report(r) => {
                write!(out, "haptic categories from {policy} grasps:")?;
                for p in &r.pooled {
                    write!(
                        out,
                        " {} → {:.1}% [{:.1}, {:.1}],",
                        p.k,
                        100.0 * p.accuracy,
                        100.0 * p.accuracy_ci.0,
                        100.0 * p.accuracy_ci.1
                    )?;
                }
                let chance = r.pooled.first().map_or(f64::NAN, |p| p.chance);
                writeln!(out, " chance {:.1}%", 100.0 * chance)?;
            }
            Categories::Unavailable { unavailable } => {
                writeln!(
                    out,
                    "haptic categories from {policy} grasps: none ({unavailable})"
                )?;
            }
        }
    }
    writeln!(
        out,
        "wall time {:.1} s; wrote {} in {}",
        s.wall_s,
        FILES.join(", "),
        dir.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    /// Issue 17.8, by fault injection: a run that fails (or is killed) after writing some of
    /// its files leaves the old DIR byte for byte, and nothing beside it; a run that completes
    /// replaces all five files at once.
    #[test]
    fn finding_8_experiment_out_is_replaced_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("experiment");
        let write = |dir: &Path, text: &str, fail_after: Option<usize>| -> anyhow::Result<()> {
            for (k, f) in FILES.iter().enumerate() {
                if fail_after == Some(k) {
                    bail!("injected fault after {k} files");
                }
                schemas::atomic::write(&dir.join(f), text.as_bytes())?;
            }
            Ok(())
        };
        write_whole(&out, |d| write(d, "old", None)).unwrap();
        for k in 0..FILES.len() {
            let e = write_whole(&out, |d| write(d, "new", Some(k))).unwrap_err();
            assert!(e.to_string().contains("injected"), "{e}");
            for f in FILES {
                assert_eq!(std::fs::read(out.join(f)).unwrap(), b"old", "{f} after {k}");
            }
            assert_eq!(names(dir.path()), ["experiment"]);
        }
        write_whole(&out, |d| write(d, "new", None)).unwrap();
        for f in FILES {
            assert_eq!(std::fs::read(out.join(f)).unwrap(), b"new");
        }
        assert_eq!(names(&out), {
            let mut v: Vec<String> = FILES.iter().map(|f| f.to_string()).collect();
            v.sort();
            v
        });
        assert_eq!(names(dir.path()), ["experiment"]);
        // A directory holding anything else is refused before the study runs.
        schemas::atomic::write(&out.join("notes.txt"), b"mine").unwrap();
        let e = check_replaceable(&out).unwrap_err().to_string();
        assert!(e.contains("notes.txt"), "{e}");
    }
}
