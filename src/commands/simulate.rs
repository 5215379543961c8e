//! `graspbag simulate`: record sessions from the kinematic simulator (DESIGN.md §7).
//!
//! Trials 0 … N−1 of the seed's stream, run in parallel, written as rosbag2 directories
//! `DIR/<policy>-s<S>-0000`, `-0001`, … of `--trials-per-session` trials each.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, bail};
use grasp::policies::{Explore, Native};
use grasp::stats::TrialsSummary;
use grasp::trial::{Policy, TrialRecord, TrialSpec};
use indicatif::{ProgressBar, ProgressStyle};
use sim::{SimSettings, Simulator};

use super::Outcome;

/// The behaviour that runs the trials.
enum Behaviour {
    Native,
    Explore,
}

impl Behaviour {
    fn parse(policy: &str) -> anyhow::Result<Behaviour> {
        match policy {
            "native" => Ok(Behaviour::Native),
            "explore" => Ok(Behaviour::Explore),
            file => bail!(
                "--policy {file}: learned policy files are not supported by `simulate` yet (use native or explore)"
            ),
        }
    }

    fn name(&self) -> &'static str {
        match self {
            Behaviour::Native => "native",
            Behaviour::Explore => "explore",
        }
    }

    fn make(&self) -> Box<dyn Policy> {
        match self {
            Behaviour::Native => Box::new(Native::new()),
            Behaviour::Explore => Box::new(Explore::new()),
        }
    }
}

/// A `Box<dyn Policy>` as a `Policy` (the runner takes a concrete type).
struct Boxed(Box<dyn Policy>);

impl Policy for Boxed {
    fn begin_trial(&mut self, context: &grasp::trial::TrialContext) -> grasp::contact::ContactSet {
        self.0.begin_trial(context)
    }
    fn act(&mut self, observation: &grasp::trial::Observation) -> grasp::trial::Action {
        self.0.act(observation)
    }
    fn end_trial(&mut self, outcome: &grasp::trial::Outcome) {
        self.0.end_trial(outcome)
    }
}

/// `DIR` must be absent or an empty directory; it exists afterwards.
fn prepare_out(out: &Path) -> anyhow::Result<()> {
    if out.exists() {
        let mut entries = std::fs::read_dir(out)
            .with_context(|| format!("--out {}: not a readable directory", out.display()))?;
        if entries.next().is_some() {
            bail!("--out {}: the directory is not empty", out.display());
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))
}

/// The session directory name of session `k`.
fn session_name(policy: &str, seed: u64, k: u32) -> String {
    format!("{policy}-s{seed}-{k:04}")
}

/// Runs the verb.
pub fn run(
    trials: u32,
    policy: &str,
    seed: u64,
    trials_per_session: u32,
    out: &Path,
    json: bool,
) -> anyhow::Result<Outcome> {
    if trials_per_session == 0 {
        bail!("--trials-per-session must be at least 1");
    }
    let behaviour = Behaviour::parse(policy)?;
    prepare_out(out)?;
    let simulator =
        Simulator::new(SimSettings::default().with_seed(seed)).context("building the simulator")?;
    let metadata = simulator.settings().to_metadata_record();

    let bar = ProgressBar::new(u64::from(trials));
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} trials {elapsed}")
            .expect("a valid template"),
    );
    let mut records: Vec<TrialRecord> = Vec::with_capacity(trials as usize);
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
        let batch = sim::run_trials(&simulator, &specs, |_| Boxed(behaviour.make()));
        let dir = out.join(session_name(behaviour.name(), seed, session));
        sim::record::record_session(&dir, &batch, metadata.clone())
            .with_context(|| format!("recording {}", dir.display()))?;
        bar.inc(batch.len() as u64);
        records.extend(batch);
        session += 1;
        start = end;
    }
    bar.finish_and_clear();

    let summary = TrialsSummary::of(&records);
    let mut stdout = std::io::stdout().lock();
    if json {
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
    fn a_non_empty_out_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("x"), "").unwrap();
        assert!(prepare_out(dir.path()).is_err());
        assert!(prepare_out(&dir.path().join("fresh")).is_ok());
    }
}
