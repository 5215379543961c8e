//! Replay's cost (not a test): replaying a learned policy against recorded `explore` trials,
//! against running the same policy online on the same objects in the simulator, and against the
//! replay without the off-policy estimates and residuals (what replay was before issue 13's
//! IS/DR), in the same process, alternating, on one thread and on every core. Replay reads and decodes the recording,
//! follows the log, and re-probes from each trial's first disagreement; online runs every probe.
//!
//! `cargo bench -p replay --bench replay`

use std::path::{Path, PathBuf};
use std::time::Instant;

use grasp::policies::{Behaviour, Explore};
use grasp::trial::TrialSpec;
use learn::policy::{LearnedPolicy, PolicyFile};
use replay::ReplayOptions;
use sim::record::record_session;
use sim::{SimSettings, Simulator, run_trials};

const TRIALS: u32 = 600;
const ROUNDS: usize = 3;

fn main() {
    let sim = Simulator::new(SimSettings::default().with_seed(101)).expect("settings");
    let specs: Vec<TrialSpec> = (0..TRIALS)
        .map(|index| TrialSpec {
            index,
            family: None,
        })
        .collect();
    let dir = tempfile::tempdir().expect("temp dir");
    let session = dir.path().join("explore-s101-0000");
    let logged = run_trials(&sim, &specs, |_| Explore::new());
    let mut metadata = sim.settings().to_metadata_record();
    metadata.insert(
        "behaviour".to_owned(),
        serde_json::to_string(&Behaviour::explore()).expect("json"),
    );
    let summary = record_session(&session, &logged, metadata).expect("recording");
    let bytes: u64 = summary
        .files
        .iter()
        .map(|f| std::fs::metadata(f).map_or(0, |m| m.len()))
        .sum();
    println!(
        "{TRIALS} explore trials recorded: {} messages, {:.1} MB",
        summary.message_count,
        bytes as f64 / 1e6
    );

    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/replay/policy.json");
    let policy = LearnedPolicy::new(&PolicyFile::read(&file).expect("fixture policy"));
    let options = ReplayOptions::default();
    let without = ReplayOptions::default().with_off_policy(false);
    let replicated = ReplayOptions::default().with_replicates(4);
    let inputs: Vec<PathBuf> = vec![session];

    let start = Instant::now();
    let recording =
        replay::input::read_recording(&inputs[0], &options.topics, None).expect("reading");
    println!(
        "reading the recording alone (decode, assemble {} trials): {:.3} s",
        recording.trials.len(),
        start.elapsed().as_secs_f64()
    );

    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    for threads in [1, cores] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        let (mut online, mut replayed, mut summarised) = (Vec::new(), Vec::new(), Vec::new());
        let (mut walked, mut quadruple, mut extra) = (Vec::new(), Vec::new(), 0u64);
        for _ in 0..ROUNDS {
            let start = Instant::now();
            let records = pool.install(|| run_trials(&sim, &specs, |_| policy.clone()));
            online.push(start.elapsed().as_secs_f64());
            assert_eq!(records.len(), specs.len());

            let start = Instant::now();
            let plain = pool
                .install(|| replay::replay(&policy, &inputs, &without, &|_| {}))
                .expect("replay");
            walked.push(start.elapsed().as_secs_f64());
            assert_eq!(plain.results.len(), specs.len());

            let start = Instant::now();
            let run = pool
                .install(|| replay::replay(&policy, &inputs, &options, &|_| {}))
                .expect("replay");
            replayed.push(start.elapsed().as_secs_f64());
            assert_eq!(run.results.len(), specs.len());
            let start = Instant::now();
            let four = pool
                .install(|| replay::replay(&policy, &inputs, &replicated, &|_| {}))
                .expect("replay");
            quadruple.push(start.elapsed().as_secs_f64());
            std::hint::black_box(four);
            extra = run
                .results
                .iter()
                .filter_map(|r| r.off_policy.as_ref().ok())
                .map(|t| u64::from(t.reprobes))
                .sum();

            let start = Instant::now();
            let s = pool.install(|| run.summary(&options));
            summarised.push(start.elapsed().as_secs_f64());
            std::hint::black_box(s);
        }
        let best = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let (o, r, s) = (best(&online), best(&replayed), best(&summarised));
        let (w, q) = (best(&walked), best(&quadruple));
        println!(
            "{threads} thread(s), best of {ROUNDS}: online {:.0} trials/s ({o:.3} s), replay {:.0} \
             trials/s ({r:.3} s; ×{:.2} the online time, ×{:.2} the replay without IS/DR and \
             residuals: {w:.3} s, {extra} extra re-probes for DR; with 4 replicates per V̂ \
             {q:.3} s, ×{:.2}), summary {s:.3} s",
            f64::from(TRIALS) / o,
            f64::from(TRIALS) / r,
            r / o,
            r / w,
            q / w,
        );
    }
}
