//! `graspbag experiment`: the paper's study in the simulator (docs/design.md §5, §7).
//!
//! Writes DIR/summary.json and DIR/policy.json and prints the headline table.

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use grasp::stats::ScoreSummary;
use grasp::trial::Environment;
use learn::study::{StudySettings, StudySummary, run_study};
use sim::{SimSettings, Simulator};

use super::Outcome;
use crate::cli::ExperimentArgs;

/// The study's world: the default simulator with seed `s`.
fn simulator(seed: u64) -> Box<dyn Environment> {
    Box::new(
        Simulator::new(SimSettings::default().with_seed(seed))
            .expect("the default simulator settings are valid"),
    )
}

/// Runs the verb.
pub fn run(args: &ExperimentArgs) -> anyhow::Result<Outcome> {
    let out = args.out.as_path();
    anyhow::ensure!(args.eval_trials > 0, "--eval-trials must be at least 1");
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let settings = StudySettings {
        trials: args.trials,
        model_trials: args.model_trials,
        eval_trials: args.eval_trials,
        seed: args.seed,
        ..StudySettings::default()
    };
    let result = run_study(&simulator, &settings);
    let summary = result.summary();
    let summary_json = serde_json::to_string_pretty(&summary)?;
    learn::write_atomic(&out.join("summary.json"), summary_json.as_bytes())?;
    crate::figures::write_all(&result, out)?;
    let controller = SimSettings::default().controller;
    let policy = result.policy.clone().with_controller(controller);
    policy.write(&out.join("policy.json"))?;

    let mut stdout = std::io::stdout().lock();
    if args.json {
        writeln!(stdout, "{summary_json}")?;
    } else {
        write_headline(&mut stdout, &summary, out)?;
    }
    Ok(Outcome::Success)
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
    writeln!(
        out,
        "fraction of grasps scoring above 0.8 (95% Wilson interval)"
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
    writeln!(
        out,
        "wall time {:.1} s; wrote summary.json, policy.json, learning_curves.png, histograms.png and phase_portraits.png in {}",
        s.wall_s,
        dir.display()
    )
}
