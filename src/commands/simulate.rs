//! `graspbag simulate`: record sessions from the kinematic simulator (docs/design.md §7).
//!
//! Trials 0 … N−1 of the seed's stream, run in parallel, written as rosbag2 directories
//! `DIR/<policy>-s<S>-0000`, `-0001`, … of `--trials-per-session` trials each.
//!
//! `--policy` is `native`, `explore` (also spelled `builtin:native`, `builtin:explore`), or a
//! policy.json file, run by [`learn::policy::LearnedPolicy`] (one clone per trial) and named by
//! the file's stem — prefixed `file-` when the stem is a built-in's name or begins with one and
//! `-`, so that a session named `native-…` or `explore-…` always comes from the built-in. A bare
//! `native` or `explore` that is also a file in the working directory is an error asking for
//! `builtin:NAME` or `./NAME`. Its
//! fallbacks — states its Q-table lacks — are counted ([`learn::policy::FallbackCounter`]) and
//! reported (`fallbacks` in `--json`).
//! When the file states controller settings (δ, ℓ, gains, curvature prior) other than the
//! simulator's defaults, the simulator runs the policy's, records them in the metadata record,
//! and says so on stderr: a policy is evaluated with the controllers it was learned with.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, bail};
use grasp::controller::ControllerSettings;
use grasp::policies::{Explore, Native};
use grasp::stats::TrialsSummary;
use grasp::trial::{Policy, TrialSpec};
use indicatif::{ProgressBar, ProgressStyle};
use learn::policy::{FallbackCounter, LearnedPolicy, PolicyFile};
use serde::Serialize;
use sim::{SimSettings, Simulator, WorldDoc};

use super::Outcome;
use crate::cli::SimulateArgs;

/// The behaviour that runs the trials.
enum Behaviour {
    Native,
    Explore,
    Learned(Box<Learned>),
}

/// A policy file: its stem names the sessions; the fallbacks of every trial add up in
/// `fallbacks`.
struct Learned {
    stem: String,
    /// The sha256 of the file's bytes.
    sha256: String,
    file: PolicyFile,
    policy: LearnedPolicy,
    fallbacks: FallbackCounter,
}

/// The built-in behaviours, by name.
const BUILTINS: [&str; 2] = ["native", "explore"];
/// The spelling that names a built-in whatever files exist: `builtin:native`.
const BUILTIN_PREFIX: &str = "builtin:";

/// The session-name stem of a policy file with file stem `stem`: the stem itself, unless it is a
/// built-in's name or begins with one followed by `-`; then `file-<stem>`. So a session named
/// `native-…` or `explore-…` always comes from the built-in.
fn file_session_stem(stem: &str) -> String {
    let like_builtin = BUILTINS
        .iter()
        .any(|b| stem == *b || stem.starts_with(&format!("{b}-")));
    if like_builtin {
        format!("file-{stem}")
    } else {
        stem.to_owned()
    }
}

impl Behaviour {
    fn builtin(name: &str) -> Option<Behaviour> {
        match name {
            "native" => Some(Behaviour::Native),
            "explore" => Some(Behaviour::Explore),
            _ => None,
        }
    }

    /// `native`, `explore`, `builtin:NAME`, or a policy file. A bare built-in name that is also
    /// a file (or directory) in the working directory is ambiguous: an error that asks for
    /// `builtin:NAME` or `./NAME`.
    fn parse(policy: &str) -> anyhow::Result<Behaviour> {
        if let Some(name) = policy.strip_prefix(BUILTIN_PREFIX) {
            return Behaviour::builtin(name).with_context(|| {
                format!(
                    "--policy {policy}: no built-in policy {name:?} (the built-ins are {})",
                    BUILTINS.join(" and ")
                )
            });
        }
        if let Some(b) = Behaviour::builtin(policy) {
            if Path::new(policy).symlink_metadata().is_ok() {
                bail!(
                    "--policy {policy}: names both the built-in policy and ./{policy} in the \
                     working directory; write --policy {BUILTIN_PREFIX}{policy} for the built-in, \
                     or --policy ./{policy} for the file"
                );
            }
            return Ok(b);
        }
        let path = Path::new(policy);
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .filter(|s| !s.is_empty())
            .map(|s| file_session_stem(&s))
            .with_context(|| format!("--policy {policy}: not a file name"))?;
        let file = PolicyFile::read(path).with_context(|| format!("--policy {policy}"))?;
        let bytes = std::fs::read(path).with_context(|| format!("--policy {policy}"))?;
        let learned = LearnedPolicy::new(&file);
        Ok(Behaviour::Learned(Box::new(Learned {
            stem,
            sha256: learn::sha256_hex(&bytes),
            file,
            policy: learned,
            fallbacks: FallbackCounter::new(),
        })))
    }

    fn name(&self) -> &str {
        match self {
            Behaviour::Native => "native",
            Behaviour::Explore => "explore",
            Behaviour::Learned(l) => &l.stem,
        }
    }

    /// What the metadata record's `behaviour` key says of it.
    fn description(&self) -> grasp::policies::Behaviour {
        match self {
            Behaviour::Native => grasp::policies::Behaviour::Native,
            Behaviour::Explore => grasp::policies::Behaviour::explore(),
            Behaviour::Learned(l) => grasp::policies::Behaviour::File {
                name: l.stem.clone(),
                sha256: l.sha256.clone(),
            },
        }
    }

    fn make(&self) -> Box<dyn Policy + '_> {
        match self {
            Behaviour::Native => Box::new(Native::new()),
            Behaviour::Explore => Box::new(Explore::new()),
            Behaviour::Learned(l) => Box::new(l.fallbacks.policy(&l.policy)),
        }
    }

    /// The fallbacks counted so far (`None` for the built-in behaviours, which have none).
    fn fallbacks(&self) -> Option<u64> {
        match self {
            Behaviour::Learned(l) => Some(l.fallbacks.fallbacks().total()),
            _ => None,
        }
    }

    /// The simulator settings for seed `seed`: the defaults, with the policy file's controller
    /// settings when it states them. The second value is true when those differ from the
    /// defaults.
    fn settings(&self, world: &WorldDoc, seed: u64) -> (SimSettings, bool) {
        let mut settings = world.settings(seed, ControllerSettings::default());
        let mut changed = false;
        if let Behaviour::Learned(l) = self
            && let Some(controller) = l.file.controller
            && controller != settings.controller
        {
            settings.controller = controller;
            changed = true;
        }
        (settings, changed)
    }
}

/// `simulate --json`: the trials' summary, and the fallbacks of a policy file.
#[derive(Serialize)]
struct Summary<'a> {
    #[serde(flatten)]
    trials: &'a TrialsSummary,
    /// Total fallbacks over all trials; present for a policy file only.
    #[serde(skip_serializing_if = "Option::is_none")]
    fallbacks: Option<u64>,
}

/// `DIR` must be absent or an empty directory (the temporary files of a killed run do not
/// count: they go with it); its parent is created. The sessions are written into a temporary
/// directory beside it, switched into place whole at the end ([`schemas::atomic::AtomicDir`]):
/// an interrupted run leaves DIR as it was, and what it wrote is removed by the next writer of
/// DIR (issue 17.8).
fn prepare_out(out: &Path) -> anyhow::Result<schemas::atomic::AtomicDir> {
    if std::fs::symlink_metadata(out).is_ok() {
        let entries = std::fs::read_dir(out)
            .with_context(|| format!("--out {}: not a readable directory", out.display()))?;
        for entry in entries {
            let name = entry
                .with_context(|| format!("--out {}: not a readable directory", out.display()))?
                .file_name();
            if !schemas::atomic::is_stale_temporary(&name.to_string_lossy()) {
                bail!(
                    "--out {}: the directory is not empty (it holds {})",
                    out.display(),
                    name.to_string_lossy()
                );
            }
        }
    }
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    schemas::atomic::AtomicDir::create(out).with_context(|| format!("--out {}", out.display()))
}

/// The session directory name of session `k`.
fn session_name(policy: &str, seed: u64, k: u32) -> String {
    format!("{policy}-s{seed}-{k:04}")
}

/// Runs the verb.
pub fn run(args: &SimulateArgs) -> anyhow::Result<Outcome> {
    let SimulateArgs {
        trials,
        ref policy,
        seed,
        trials_per_session,
        ref out,
        ref world,
        json,
    } = *args;
    let behaviour = Behaviour::parse(policy)?;
    // A recording's mesh_uris are relative to it (docs/world.md): the sessions are folders of
    // `out`, all at one depth.
    let session_folder = sim::mesh::absolute(out).join(session_name(behaviour.name(), seed, 0));
    let world_doc = WorldDoc::load(world)
        .context("--world")?
        .with_meshes_relative_to(&session_folder);
    if let Behaviour::Learned(_) = behaviour {
        super::refuse_out_over_inputs(out, &[Path::new(policy)])?;
    }
    let (settings, controller_changed) = behaviour.settings(&world_doc, seed);
    if controller_changed {
        eprintln!(
            "note: --policy {policy} assumes controller settings other than the simulator's \
             defaults; simulating with the policy's: {}",
            serde_json::to_string(&settings.controller)?
        );
    }
    let written = prepare_out(out)?;
    let simulator = Simulator::in_folder(settings, &session_folder)
        .and_then(|simulator| simulator.check_meshes().map(|()| simulator))
        .with_context(|| format!("building the simulator (--policy {policy})"))?;
    let mut metadata = simulator.settings().to_metadata_record();
    metadata.insert(
        "behaviour".to_owned(),
        serde_json::to_string(&behaviour.description())?,
    );

    let bar = ProgressBar::new(u64::from(trials));
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} trials {elapsed}")
            .expect("a valid template"),
    );
    // Each trial's object label (as an index into `labels`) and score: the summary needs no
    // more, and nothing is sized by the requested count (issue 17.11).
    let mut labels: Vec<String> = Vec::new();
    let mut scores: Vec<(usize, f64)> = Vec::new();
    let mut session = 0;
    let mut start = 0;
    while start < trials {
        let end = start.saturating_add(trials_per_session).min(trials);
        let specs: Vec<TrialSpec> = (start..end)
            .map(|index| TrialSpec {
                index,
                family: None,
            })
            .collect();
        let batch = sim::run_trials(&simulator, &specs, |_| behaviour.make());
        let name = session_name(behaviour.name(), seed, session);
        sim::record::record_session(&written.path().join(&name), &batch, metadata.clone())
            .with_context(|| format!("recording {}", out.join(&name).display()))?;
        bar.inc(batch.len() as u64);
        for record in &batch {
            let label = &record.object.label;
            let index = match labels.iter().position(|l| l == label) {
                Some(i) => i,
                None => {
                    labels.push(label.clone());
                    labels.len() - 1
                }
            };
            scores.push((index, record.outcome.score));
        }
        session += 1;
        start = end;
    }
    written
        .commit()
        .with_context(|| format!("--out {}: switching the sessions into place", out.display()))?;
    bar.finish_and_clear();

    let summary =
        TrialsSummary::of_scores(scores.iter().map(|&(i, score)| (labels[i].as_str(), score)));
    let fallbacks = behaviour.fallbacks();
    let mut stdout = std::io::stdout().lock();
    if json {
        let summary = Summary {
            trials: &summary,
            fallbacks,
        };
        serde_json::to_writer_pretty(&mut stdout, &summary)?;
        writeln!(stdout)?;
    } else {
        writeln!(
            stdout,
            "{trials} trials in {session} sessions under {}",
            out.display()
        )?;
        writeln!(
            stdout,
            "{:<10} {:>7} {:>14} {:>17} {:>10}",
            "family", "trials", "above 0.8", "95% CI (wilson)", "mean"
        )?;
        let rows = summary
            .per_family
            .iter()
            .map(|(k, v)| (k.as_str(), v))
            .chain([("all", &summary.overall)]);
        for (label, s) in rows {
            writeln!(
                stdout,
                "{label:<10} {:>7} {:>13.1}% {:>7.1}–{:>5.1}% {:>10.3}",
                s.trials,
                100.0 * s.frac_above,
                100.0 * s.frac_above_ci.0,
                100.0 * s.frac_above_ci.1,
                s.mean_score
            )?;
        }
        if let Some(n) = fallbacks {
            writeln!(
                stdout,
                "fallbacks (states the policy's Q-table lacks: kept at a q change, terminated at convergence): {n}"
            )?;
        }
    }
    Ok(Outcome::Success)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sessions_are_named_by_policy_seed_and_index() {
        assert_eq!(session_name("native", 3, 0), "native-s3-0000");
        assert_eq!(session_name("policy", 0, 12), "policy-s0-0012");
    }

    #[test]
    fn finding_16_policy_files_are_never_named_like_a_builtin() {
        assert_eq!(file_session_stem("policy"), "policy");
        assert_eq!(file_session_stem("explore"), "file-explore");
        assert_eq!(file_session_stem("native"), "file-native");
        assert_eq!(file_session_stem("native-s1"), "file-native-s1");
        assert_eq!(file_session_stem("explorer"), "explorer");
        assert!(matches!(
            Behaviour::parse("builtin:native"),
            Ok(Behaviour::Native)
        ));
        assert!(matches!(
            Behaviour::parse("builtin:explore"),
            Ok(Behaviour::Explore)
        ));
        let e = Behaviour::parse("builtin:nope").err().unwrap().to_string();
        assert!(e.contains("native and explore"), "{e}");
    }

    #[test]
    #[allow(clippy::disallowed_methods)] // test set-up
    fn a_non_empty_out_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("x"), "").unwrap();
        assert!(prepare_out(dir.path()).is_err());
        assert!(prepare_out(&dir.path().join("fresh")).is_ok());
    }

    #[test]
    #[allow(clippy::disallowed_methods)] // test set-up
    fn finding_8_a_killed_runs_temporaries_do_not_make_out_non_empty_and_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("S");
        std::fs::create_dir(&out).unwrap();
        // What a killed run of the old layout left inside DIR, and of the new one beside it
        // (pid 4194304 is never a running process on Linux).
        let inside = out.join(".native-s0-0000.tmp-4194304-0");
        std::fs::create_dir(&inside).unwrap();
        std::fs::write(inside.join("native-s0-0000_0.mcap"), "").unwrap();
        let beside = dir.path().join(".S.tmp-4194304-3");
        std::fs::create_dir(&beside).unwrap();
        std::fs::write(beside.join("x"), "").unwrap();
        let written = prepare_out(&out).unwrap();
        assert!(
            !beside.exists(),
            "a killed run's directory beside DIR is removed"
        );
        std::fs::create_dir(written.path().join("native-s0-0000")).unwrap();
        written.commit().unwrap();
        let names = |d: &Path| {
            let mut v: Vec<String> = std::fs::read_dir(d)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        };
        assert_eq!(names(&out), ["native-s0-0000"]);
        assert_eq!(names(dir.path()), ["S"]);
        // A hidden file of another kind still counts.
        let other = dir.path().join("T");
        std::fs::create_dir(&other).unwrap();
        std::fs::write(other.join(".notes"), "").unwrap();
        let e = prepare_out(&other).unwrap_err().to_string();
        assert!(e.contains("not empty"), "{e}");
    }
}
