//! The walk against recordings the simulator made: observations as the live trial saw them,
//! self-replay that reproduces every decision and score bit for bit (explore, native and a
//! learned policy), recordings that cannot be re-probed, datasets, and the per-trial rows.

use std::path::{Path, PathBuf};

use grasp::contact::ContactSet;
use grasp::log::LoggedTrial;
use grasp::policies::{Always, Explore, Native};
use grasp::trial::{TrialRecord, TrialSpec};
use learn::policy::{LearnedPolicy, PolicyFile};
use replay::ReplayPolicy;
use replay::{ReplayOptions, Source, TrialResult};
use schemas::bag::{RecordOptions, Recorder};
use sim::record::record_session;
use sim::{SimSettings, Simulator};

fn fixture_policy() -> PolicyFile {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/replay/policy.json");
    PolicyFile::read(&path).expect("fixtures/replay/policy.json")
}

fn simulate<P: grasp::trial::Policy>(
    seed: u64,
    n: u32,
    settings: SimSettings,
    make: impl Fn() -> P + Sync,
) -> (Simulator, Vec<TrialRecord>) {
    let sim = Simulator::new(settings.with_seed(seed)).unwrap();
    let specs: Vec<TrialSpec> = (0..n)
        .map(|index| TrialSpec {
            index,
            family: None,
        })
        .collect();
    let records = sim::run_trials(&sim, &specs, |_| make());
    (sim, records)
}

fn record(dir: &Path, name: &str, sim: &Simulator, records: &[TrialRecord]) -> PathBuf {
    let bag = dir.join(name);
    record_session(&bag, records, sim.settings().to_metadata_record()).unwrap();
    bag
}

/// A recording of `records` without a `graspbag` metadata record (a robot's log, say).
fn record_without_world(dir: &Path, name: &str, records: &[TrialRecord]) -> PathBuf {
    let bag = dir.join(name);
    let mut rec = Recorder::create_bag(&bag, RecordOptions::default()).unwrap();
    let channels = schemas::topics::Topics::default()
        .add_channels(&mut rec)
        .unwrap();
    sim::record::write_trials(&mut rec, channels, records).unwrap();
    rec.finish().unwrap();
    bag
}

fn run<P: ReplayPolicy>(policy: &P, inputs: &[PathBuf], options: &ReplayOptions) -> replay::Replay {
    replay::replay(policy, inputs, options, &|_| {}).unwrap()
}

/// Every result agrees with the log throughout and scores what the record scored, bit for bit.
fn assert_self_replay(results: &[TrialResult], records: &[TrialRecord]) {
    assert_eq!(results.len(), records.len());
    for (r, rec) in results.iter().zip(records) {
        assert_eq!(r.trial_id, rec.trial_id);
        assert_eq!(r.source, Source::Log, "trial {}: {r:?}", r.trial_id);
        assert_eq!(r.disagreement, None, "trial {}", r.trial_id);
        let expected = 1 + (rec.steps.len() as u64).min(49);
        assert_eq!(r.decisions.agreed, expected, "trial {}", r.trial_id);
        assert_eq!(r.decisions.total(), expected);
        let p = r.policy.expect("evaluable");
        assert_eq!(
            p.score.to_bits(),
            rec.outcome.score.to_bits(),
            "trial {}",
            r.trial_id
        );
        assert_eq!(p.end_reason, rec.outcome.end_reason);
        assert_eq!(p.n_probes, rec.outcome.n_probes);
    }
}

#[test]
fn observations_rebuilt_from_the_log_are_what_the_live_trial_saw() {
    let (sim, records) = simulate(21, 40, SimSettings::default(), Explore::new);
    let ell = sim.settings().controller.ell;
    let mut probes = 0;
    for rec in &records {
        let log = LoggedTrial::from_record(rec);
        let obs: Vec<_> = (0..rec.steps.len() as u32)
            .map(|k| log.observation(k, ell).unwrap())
            .collect();
        assert_eq!(obs.len(), rec.steps.len());
        for (o, step) in obs.iter().zip(&rec.steps) {
            let live = step.observation;
            assert_eq!(o.probe_index, live.probe_index);
            assert_eq!(o.contact_set, live.contact_set);
            assert_eq!(o.epsilon.to_bits(), live.epsilon.to_bits());
            assert_eq!(o.epsilon_dot.to_bits(), live.epsilon_dot.to_bits());
            assert_eq!(o.converged, live.converged);
            probes += 1;
        }
        // The re-prober rebuilds the same ones.
        let steps = log.steps_to(rec.steps.len() as u32 - 1, ell).unwrap();
        for (o, s) in obs.iter().zip(&steps) {
            assert_eq!(o.epsilon.to_bits(), s.observation.epsilon.to_bits());
            assert_eq!(o.epsilon_dot.to_bits(), s.observation.epsilon_dot.to_bits());
            assert_eq!(o.converged, s.observation.converged);
        }
    }
    assert!(probes > 400, "{probes}");
}

#[test]
fn self_replay_reproduces_every_decision_and_score() {
    let dir = tempfile::tempdir().unwrap();
    let options = ReplayOptions::default();

    // explore and native draw from their RNGs at every decision: agreement needs the trial
    // seeds of the recording's simulator.
    let (sim, records) = simulate(31, 80, SimSettings::default(), Explore::new);
    let bag = record(dir.path(), "explore-s31-0000", &sim, &records);
    let got = run(&Explore::new(), &[bag], &options);
    assert_self_replay(&got.results, &records);
    let summary = got.summary(&options);
    assert_eq!(summary.decisions.agreed, 1.0);
    assert_eq!(summary.policy, summary.logged);

    let (sim, records) = simulate(32, 60, SimSettings::default(), Native::new);
    let bag = record(dir.path(), "native-s32-0000", &sim, &records);
    assert_self_replay(&run(&Native::new(), &[bag], &options).results, &records);

    // A learned policy with its own controller settings (here δ = 0.02): simulate runs them,
    // and replay must observe and compare with the same ones.
    let file = fixture_policy();
    let controller = file.controller.unwrap_or_default().with_delta(0.02);
    let policy = LearnedPolicy::new(&file);
    let settings = SimSettings {
        controller,
        ..SimSettings::default()
    };
    let (sim, records) = simulate(33, 120, settings, || policy.clone());
    let bag = record(dir.path(), "policy-s33-0000", &sim, &records);
    let options = options.with_controller(controller);
    let got = run(&policy, std::slice::from_ref(&bag), &options);
    assert_self_replay(&got.results, &records);
    let fallbacks: u64 = got.results.iter().map(|r| r.fallbacks).sum();
    let mut live = policy.clone();
    let live_fallbacks: u64 = records
        .iter()
        .map(|rec| {
            // Count the live run's fallbacks by running the trial again (deterministic).
            live.reset_counts();
            let again = grasp::trial::Environment::run_trial(
                &sim,
                TrialSpec {
                    index: rec.trial_id,
                    family: None,
                },
                &mut live,
            );
            assert_eq!(again.outcome.score.to_bits(), rec.outcome.score.to_bits());
            live.fallbacks().total()
        })
        .sum();
    assert_eq!(fallbacks, live_fallbacks);
    assert!(got.notes.is_empty(), "{:?}", got.notes);

    // Replayed with other controller settings (the defaults, δ = 0.01), the report says so.
    let other = run(&policy, &[bag], &ReplayOptions::default());
    assert!(
        other
            .notes
            .iter()
            .any(|n| n.contains("δ = 0.02") && n.contains("the policy assumes δ = 0.01")),
        "{:?}",
        other.notes
    );
}

#[test]
fn a_first_controller_that_differs_is_reprobed_from_probe_0() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, records) = simulate(41, 60, SimSettings::default(), Explore::new);
    let bag = record(dir.path(), "explore-s41-0000", &sim, &records);
    let got = run(&Always(ContactSet::T12), &[bag], &ReplayOptions::default());
    let mut differing = 0;
    for (r, rec) in got.results.iter().zip(&records) {
        let logged_first = rec.steps[0].observation.contact_set;
        assert!(r.policy_score().is_some(), "{r:?}");
        if logged_first != ContactSet::T12 {
            differing += 1;
            let d = r.disagreement.unwrap();
            assert_eq!(d.after_probe, None);
            assert_eq!(r.source, Source::Reprobe);
            assert_eq!(r.decisions.agreed, 0);
            // The first controller, then one decision per probe but the 50th.
            let p = r.policy.unwrap();
            assert_eq!(r.decisions.reprobed, 1 + u64::from(p.n_probes.min(49)));
        } else {
            assert!(r.decisions.agreed >= 1, "{r:?}");
        }
    }
    assert!(differing > 30, "{differing}");
}

#[test]
fn without_a_world_or_an_object_a_trial_is_not_evaluable_from_its_first_disagreement() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, mut records) = simulate(51, 40, SimSettings::default(), Explore::new);
    // The object of trial 0 is unknown.
    records[0].object.label = String::new();
    let with_world = record(dir.path(), "explore-s51-0000", &sim, &records);
    let without = record_without_world(dir.path(), "robot-0000", &records);
    let policy = Always(ContactSet::T12);
    let options = ReplayOptions::default();

    let got = run(&policy, &[without], &options);
    assert!(
        got.notes
            .iter()
            .any(|n| n.contains("no graspbag metadata record")),
        "{:?}",
        got.notes
    );
    for (r, rec) in got.results.iter().zip(&records) {
        let log_decisions = 1 + (rec.steps.len() as u64).min(49);
        assert_eq!(r.decisions.total(), log_decisions);
        match r.source {
            Source::Log => assert_eq!(r.decisions.agreed, log_decisions),
            Source::NotEvaluable => {
                assert!(r.disagreement.is_some());
                assert_eq!(r.decisions.reprobed, 0);
                assert!(r.decisions.not_evaluable >= 1);
                assert!(r.policy.is_none());
                assert!(
                    r.reason
                        .as_ref()
                        .unwrap()
                        .to_string()
                        .contains("metadata record")
                );
            }
            Source::Reprobe => panic!("re-probed without a world: {r:?}"),
        }
    }
    let summary = got.summary(&options);
    assert!(summary.decisions.not_evaluable > 0.5);
    assert!(summary.trials.evaluable < summary.trials.total);

    let got = run(&policy, &[with_world], &options);
    let first = &got.results[0];
    assert_eq!(first.label, "");
    if first.disagreement.is_some() {
        assert_eq!(first.source, Source::NotEvaluable);
        assert!(
            first
                .reason
                .as_ref()
                .unwrap()
                .to_string()
                .contains("unknown"),
            "{first:?}"
        );
    }
    assert!(got.results[1..].iter().all(|r| r.policy_score().is_some()));
    let summary = got.summary(&options);
    assert!(summary.per_family.contains_key(""));
}

#[test]
fn a_dataset_stands_for_its_recordings() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, records) = simulate(61, 30, SimSettings::default(), Explore::new);
    let a = record(dir.path(), "explore-s61-0000", &sim, &records[..15]);
    let b = record(dir.path(), "explore-s61-0001", &sim, &records[15..]);
    let dataset = dir.path().join("dataset");
    ingest::ingest(
        &[a.clone(), b.clone()],
        &dataset,
        &ingest::IngestOptions::default(),
    )
    .unwrap();
    let policy = LearnedPolicy::new(&fixture_policy());
    let options = ReplayOptions::default();
    let direct = run(&policy, &[a.clone(), b.clone()], &options);
    let via = run(&policy, std::slice::from_ref(&dataset), &options);
    assert_eq!(direct.results, via.results);
    // Named twice, a recording is replayed once.
    let twice = run(&policy, &[dataset.clone(), a.clone()], &options);
    assert_eq!(twice.results.len(), 30);

    // A source that moved is an error naming it.
    std::fs::rename(&b, dir.path().join("moved")).unwrap();
    let e = replay::replay(&policy, &[dataset], &options, &|_| {}).unwrap_err();
    assert!(e.to_string().contains("explore-s61-0001"), "{e}");
}

#[test]
fn the_per_trial_rows_are_written_as_parquet() {
    use arrow_array::Array;
    use arrow_array::cast::AsArray;
    use arrow_array::types::{Float64Type, Int32Type, UInt32Type};

    let dir = tempfile::tempdir().unwrap();
    let (sim, records) = simulate(71, 25, SimSettings::default(), Explore::new);
    let bag = record(dir.path(), "explore-s71-0000", &sim, &records);
    let policy = LearnedPolicy::new(&fixture_policy());
    let got = run(&policy, &[bag], &ReplayOptions::default());
    let out = dir.path().join("rows.parquet");
    replay::table::write(&out, &got.results).unwrap();
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!names.iter().any(|n| n.contains(".tmp")), "{names:?}");

    let file = std::fs::File::open(&out).unwrap();
    let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
        .unwrap()
        .build()
        .unwrap();
    let batches: Vec<_> = reader.map(Result::unwrap).collect();
    assert_eq!(batches.len(), 1);
    let batch = &batches[0];
    assert_eq!(batch.schema().as_ref(), &replay::table::schema());
    assert_eq!(batch.num_rows(), 25);
    let ids = batch
        .column_by_name("trial_id")
        .unwrap()
        .as_primitive::<UInt32Type>();
    let scores = batch
        .column_by_name("policy_score")
        .unwrap()
        .as_primitive::<Float64Type>();
    let first = batch
        .column_by_name("first_disagreement")
        .unwrap()
        .as_primitive::<Int32Type>();
    let source = batch.column_by_name("source").unwrap().as_string::<i32>();
    for (i, r) in got.results.iter().enumerate() {
        assert_eq!(ids.value(i), r.trial_id);
        assert_eq!(
            scores.value(i).to_bits(),
            r.policy_score().unwrap().to_bits()
        );
        assert_eq!(source.value(i), r.source.as_str());
        match r.disagreement {
            None => assert!(first.is_null(i)),
            Some(d) => assert_eq!(first.value(i), d.after_probe.map_or(-1, |k| k as i32)),
        }
    }
}

/// The 3-D world's recordings (tilted objects, a hand of kinematic chains): self-replay is the
/// log's bit for bit, and another policy's differing decisions are re-probed in the world the
/// recording's metadata record carries, never refused.
#[test]
fn tilted_objects_in_the_3d_world_are_re_probed_and_self_replay_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    let world = sim::WorldDoc::stanford_jpl_3d();
    let settings = world.settings(0, grasp::controller::ControllerSettings::default());
    let (sim, records) = simulate(51, 40, settings, Native::new);
    let tilted = records
        .iter()
        .filter(|r| sim::spatial::tilt(&r.object.pose) > 5f64.to_radians())
        .count();
    assert!(tilted > 20, "{tilted} of 40 tilted more than 5°");
    let bag = record(dir.path(), "native-s51-0000", &sim, &records);
    let options = ReplayOptions::default();
    assert_self_replay(
        &run(&Native::new(), std::slice::from_ref(&bag), &options).results,
        &records,
    );
    let got = run(&Always(ContactSet::T12), &[bag], &options);
    let mut reprobed = 0;
    for (r, rec) in got.results.iter().zip(&records) {
        assert_ne!(
            r.source,
            Source::NotEvaluable,
            "trial {}: {r:?}",
            rec.trial_id
        );
        reprobed += usize::from(r.source == Source::Reprobe);
    }
    assert!(reprobed > 20, "{reprobed} of 40 re-probed");
}

/// The mesh objects shipped in fixtures/meshes (a bottle as binary STL in millimetres, a cross
/// as OBJ), in the recording fixtures/replay/meshes made of them: self-replay is the log's bit
/// for bit, another policy's decisions are re-probed on the meshes the recording's `mesh_uri`s
/// name relative to it, and the recording moved without its meshes has exactly its mesh
/// trials refused, by name.
#[test]
fn mesh_objects_are_re_probed_from_beside_the_recording_and_self_replay_is_exact() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let world = sim::WorldDoc::load(root.join("fixtures/worlds/meshes.json").to_str().unwrap())
        .expect("fixtures/worlds/meshes.json");
    let settings = world.settings(0, grasp::controller::ControllerSettings::default());
    let (_, records) = simulate(5, 40, settings, Native::new);
    let is_mesh = |r: &TrialRecord| r.object.label == sim::MESH_LABEL;
    let meshes: std::collections::BTreeSet<&str> = records
        .iter()
        .filter(|r| is_mesh(r))
        .map(|r| r.object.mesh_uri.as_str())
        .collect();
    assert_eq!(meshes.len(), 2, "{meshes:?}");
    let bag = root.join("fixtures/replay/meshes/native-s5-0000");
    let options = ReplayOptions::default();
    assert_self_replay(
        &run(&Native::new(), std::slice::from_ref(&bag), &options).results,
        &records,
    );
    let got = run(
        &Always(ContactSet::T12),
        std::slice::from_ref(&bag),
        &options,
    );
    let mut reprobed = 0;
    for (r, rec) in got.results.iter().zip(&records) {
        assert_ne!(
            r.source,
            Source::NotEvaluable,
            "trial {}: {r:?}",
            rec.trial_id
        );
        reprobed += usize::from(r.source == Source::Reprobe && is_mesh(rec));
    }
    assert!(reprobed > 10, "{reprobed} mesh trials re-probed");

    let dir = tempfile::tempdir().unwrap();
    let moved = dir.path().join("native-s5-0000");
    std::fs::create_dir(&moved).unwrap();
    for entry in std::fs::read_dir(&bag).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), moved.join(entry.file_name())).unwrap();
    }
    let got = run(&Always(ContactSet::T12), &[moved], &options);
    for (r, rec) in got.results.iter().zip(&records) {
        let refused = r.reason.as_ref().map(|why| why.name());
        if is_mesh(rec) && r.source != Source::Log {
            assert_eq!(refused.as_deref(), Some("reprobe_unknown_mesh"), "{r:?}");
        } else {
            assert_eq!(refused, None, "trial {}: {r:?}", rec.trial_id);
        }
    }
}
