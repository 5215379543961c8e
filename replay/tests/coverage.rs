//! Issue 13's coverage study: do replay's three estimates — re-probing, weighted importance
//! sampling (IS) and doubly robust (DR) — cover the online truth, in a world that matches the
//! log's and in worlds that do not?
//!
//! 20 policies (learned online from 50, 100, 400 and 1600 trials with three seeds each, the four
//! single controllers, native, and three bad ones: explore itself, one that never terminates and
//! one that keeps at convergence, which explore never does) are replayed against 600 `explore`
//! trials recorded in four worlds — the default one, and three that differ from what the
//! recording says: twice the tactile noise, objects 15% larger than their descriptions, fingers
//! that reach 20° farther each way. The truth is each policy run online on the same 600 objects
//! in the world that made the log. The figure is the fraction above 0.8 and its 95% interval.
//!
//! It prints the table the README quotes and checks: under the matched world every estimate
//! covers the truth for at least 90% of the policies; under each mismatch IS or DR covers it for
//! at least 80%; calibration flags every mismatched replay and no matched one; and IS and DR
//! say they are biased for the policy that keeps at convergence.
//!
//! `cargo test --release -p replay --test coverage -- --nocapture` (about two minutes on two
//! cores).

use std::collections::BTreeMap;
use std::path::PathBuf;

use grasp::contact::ContactSet;
use grasp::policies::{Always, Behaviour, Explore, Native};
use grasp::stats::GOOD_SCORE;
use grasp::trial::{Action, Environment, Observation, Outcome, Policy, TrialContext, TrialSpec};
use learn::policy::LearnedPolicy;
use learn::study::{StudySettings, run_study};
use replay::{ReplayOptions, ReplayPolicy};
use serde_json::Value;
use sim::{SimSettings, Simulator, run_trials};

const TRIALS: u32 = 600;
const LOG_SEED: u64 = 303;

/// Switches to the next controller at every convergence and never terminates (ends at the probe
/// limit): a bad policy whose path leaves the log early.
#[derive(Debug, Clone, Copy)]
struct Restless;

impl Policy for Restless {
    fn begin_trial(&mut self, _context: &TrialContext) -> ContactSet {
        ContactSet::ALL[0]
    }
    fn act(&mut self, observation: &Observation) -> Action {
        if observation.converged {
            let i = observation.contact_set.index();
            Action::Switch(ContactSet::ALL[(i + 1) % ContactSet::ALL.len()])
        } else {
            Action::Keep
        }
    }
    fn end_trial(&mut self, _outcome: &Outcome) {}
}

impl ReplayPolicy for Restless {
    fn random_first(&self) -> bool {
        false
    }
}

/// Keeps its first controller to the probe limit, converged or not: explore never keeps at a
/// converged probe, so no logged trial can stand for it — IS and DR must say so.
#[derive(Debug, Clone, Copy)]
struct Stubborn;

impl Policy for Stubborn {
    fn begin_trial(&mut self, _context: &TrialContext) -> ContactSet {
        ContactSet::ALL[3]
    }
    fn act(&mut self, _observation: &Observation) -> Action {
        Action::Keep
    }
    fn end_trial(&mut self, _outcome: &Outcome) {}
}

impl ReplayPolicy for Stubborn {
    fn random_first(&self) -> bool {
        false
    }
}

fn specs() -> Vec<TrialSpec> {
    (0..TRIALS)
        .map(|index| TrialSpec {
            index,
            family: None,
        })
        .collect()
}

/// A world the log is made in, and how its recordings misdescribe it.
struct World {
    name: &'static str,
    settings: SimSettings,
    /// The recorded objects' dimensions are divided by this (their descriptions are nominal).
    described_shrink: f64,
}

fn worlds() -> Vec<World> {
    let matched = SimSettings::default().with_seed(LOG_SEED);
    let mut noisy = matched.clone();
    noisy.noise.position_sigma *= 2.0;
    noisy.noise.normal_sigma_deg *= 2.0;
    let mut larger = matched.clone();
    let o = &mut larger.simulator.objects;
    for range in [&mut o.cube_edge, &mut o.cylinder_radius, &mut o.prism_side] {
        range[0] *= 1.15;
        range[1] *= 1.15;
    }
    let mut reach = matched.clone();
    for f in reach.hand.fingers.iter_mut() {
        f.arc_deg[0] -= 20.0;
        f.arc_deg[1] += 20.0;
    }
    vec![
        World {
            name: "matched",
            settings: matched,
            described_shrink: 1.0,
        },
        World {
            name: "noise x2",
            settings: noisy,
            described_shrink: 1.0,
        },
        World {
            name: "objects +15%",
            settings: larger,
            described_shrink: 1.15,
        },
        World {
            name: "reach +20deg",
            settings: reach,
            described_shrink: 1.0,
        },
    ]
}

/// One estimate against the truth.
#[derive(Debug, Clone, Copy)]
struct Scored {
    value: f64,
    ci: (f64, f64),
    ess: f64,
    unsupported: bool,
}

impl Scored {
    fn of(v: &Value) -> Scored {
        let ci = &v["frac_above_0.8_ci"];
        Scored {
            value: v["frac_above_0.8"].as_f64().unwrap_or(f64::NAN),
            ci: (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap()),
            ess: v["ess"]
                .as_f64()
                .unwrap_or(v["trials"].as_f64().unwrap_or(0.0)),
            unsupported: v["unsupported"].as_u64().is_some_and(|n| n > 0),
        }
    }
    fn covers(&self, truth: f64) -> bool {
        self.ci.0 <= truth && truth <= self.ci.1
    }
}

struct Row {
    world: &'static str,
    policy: String,
    truth: f64,
    estimates: [Scored; 3],
    flagged: bool,
}

fn evaluate<P: ReplayPolicy + 'static>(
    name: &str,
    policy: &P,
    world: &World,
    log: &PathBuf,
) -> Row {
    let sim = Simulator::new(world.settings.clone()).unwrap();
    let online = run_trials(&sim, &specs(), |_| policy.clone());
    let truth = online
        .iter()
        .filter(|r| r.outcome.score > GOOD_SCORE)
        .count() as f64
        / online.len() as f64;
    let options = ReplayOptions::default();
    let run = replay::replay(policy, std::slice::from_ref(log), &options, &|_| {}).unwrap();
    let summary = run.summary(&options).to_json();
    Row {
        world: world.name,
        policy: name.to_owned(),
        truth,
        estimates: [
            Scored::of(&summary["policy"]),
            Scored::of(&summary["is"]),
            Scored::of(&summary["dr"]),
        ],
        flagged: summary["calibration"]["mismatch"].as_bool().unwrap(),
    }
}

fn learned(trials: u32, seed: u64) -> LearnedPolicy {
    let settings = StudySettings {
        trials,
        eval_trials: 1,
        seed,
        mu0: SimSettings::default().simulator.mu0,
        ..StudySettings::default()
    };
    let env = |s| -> Box<dyn Environment> {
        Box::new(Simulator::new(SimSettings::default().with_seed(s)).unwrap())
    };
    LearnedPolicy::new(&run_study(&env, &settings).policy)
}

#[test]
fn replay_estimates_cover_the_online_truth() {
    let dir = tempfile::tempdir().unwrap();
    let mut learned_policies = Vec::new();
    for trials in [50, 100, 400, 1600] {
        for seed in [1, 2, 3] {
            learned_policies.push((format!("learned {trials} s{seed}"), learned(trials, seed)));
        }
    }
    let described = SimSettings::default().with_seed(LOG_SEED);
    let mut metadata = described.to_metadata_record();
    metadata.insert(
        "behaviour".to_owned(),
        serde_json::to_string(&Behaviour::explore()).unwrap(),
    );
    let mut rows = Vec::new();
    for world in worlds() {
        let sim = Simulator::new(world.settings.clone()).unwrap();
        let mut records = run_trials(&sim, &specs(), |_| Explore::new());
        for r in &mut records {
            for v in r.object.dimensions.iter_mut() {
                *v /= world.described_shrink;
            }
        }
        let log = dir.path().join(world.name.replace([' ', '%', '+'], "_"));
        sim::record::record_session(&log, &records, metadata.clone()).unwrap();
        for (name, p) in &learned_policies {
            rows.push(evaluate(name, p, &world, &log));
        }
        for c in ContactSet::ALL {
            rows.push(evaluate(&format!("always {c}"), &Always(c), &world, &log));
        }
        rows.push(evaluate("native", &Native, &world, &log));
        rows.push(evaluate("explore", &Explore::new(), &world, &log));
        rows.push(evaluate("restless", &Restless, &world, &log));
        rows.push(evaluate("stubborn", &Stubborn, &world, &log));
    }

    let show = |s: &Scored| {
        format!(
            "{:5.1}% [{:5.1}, {:5.1}]{}",
            100.0 * s.value,
            100.0 * s.ci.0,
            100.0 * s.ci.1,
            if s.unsupported { "!" } else { " " }
        )
    };
    println!(
        "{:<13} {:<18} {:>6}  {:<22} {:<22} {:>6} {:<22} {:>6} flagged",
        "world", "policy", "truth", "re-probe", "IS", "ess", "DR", "ess"
    );
    for r in &rows {
        println!(
            "{:<13} {:<18} {:5.1}%  {:<22} {:<22} {:6.1} {:<22} {:6.1} {}",
            r.world,
            r.policy,
            100.0 * r.truth,
            show(&r.estimates[0]),
            show(&r.estimates[1]),
            r.estimates[1].ess,
            show(&r.estimates[2]),
            r.estimates[2].ess,
            r.flagged
        );
    }
    // Coverage, error and width per world and estimator (IS and DR over the policies inside
    // the behaviour's support).
    let mut coverage: BTreeMap<(&str, usize), f64> = BTreeMap::new();
    println!(
        "\n{:<13} {:<9} {:>9} {:>10} {:>10} {:>8}",
        "world", "estimate", "coverage", "mean |err|", "mean width", "policies"
    );
    for world in worlds() {
        for (e, name) in ["re-probe", "IS", "DR"].iter().enumerate() {
            let of: Vec<&Row> = rows
                .iter()
                .filter(|r| r.world == world.name && !(e > 0 && r.estimates[e].unsupported))
                .collect();
            let n = of.len() as f64;
            let covered = of.iter().filter(|r| r.estimates[e].covers(r.truth)).count() as f64;
            let error = of
                .iter()
                .map(|r| (r.estimates[e].value - r.truth).abs())
                .filter(|x| x.is_finite())
                .sum::<f64>()
                / n;
            let width = of
                .iter()
                .map(|r| r.estimates[e].ci.1 - r.estimates[e].ci.0)
                .sum::<f64>()
                / n;
            println!(
                "{:<13} {:<9} {:>8.0}% {:>9.1}pt {:>9.1}pt {:>8}",
                world.name,
                name,
                100.0 * covered / n,
                100.0 * error,
                100.0 * width,
                of.len()
            );
            coverage.insert((world.name, e), covered / n);
        }
    }

    for world in worlds() {
        let of: Vec<&Row> = rows.iter().filter(|r| r.world == world.name).collect();
        assert!(of.len() >= 20, "{}", of.len());
        if world.name == "matched" {
            for e in 0..3 {
                assert!(coverage[&(world.name, e)] >= 0.9, "matched, estimate {e}");
            }
            assert!(
                of.iter().all(|r| !r.flagged),
                "a matched replay was flagged"
            );
        } else {
            assert!(
                coverage[&(world.name, 1)].max(coverage[&(world.name, 2)]) >= 0.8,
                "{}: neither IS nor DR covers 80%",
                world.name
            );
            assert!(
                of.iter().all(|r| r.flagged),
                "{}: a mismatched replay was not flagged",
                world.name
            );
        }
        let stubborn = of.iter().find(|r| r.policy == "stubborn").unwrap();
        assert!(stubborn.estimates[1].unsupported && stubborn.estimates[2].unsupported);
    }
}
