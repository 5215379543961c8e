//! The simulator standing in for the hand behind the run time's public API (issue 11): a loop
//! written against `runtime::trial::Runtime` as a robot program would write it — begin, then
//! measure, step, move the fingers by the commands, until the step says the trial ended — runs
//! 600 trials whose outcomes equal `Environment::run_trial`'s (what `graspbag simulate` records)
//! for the same seed, bit for bit, for native, explore and a learned policy.

use grasp::trial::{Environment, TrialSpec};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use runtime::trial::{Runtime, RuntimePolicy};
use sim::{SimSettings, Simulator, Stream, stream_seed};

#[test]
fn six_hundred_trials_behind_the_runtime_api_score_as_simulate_does() {
    let learned =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/replay/policy.json");
    let learned = runtime::policy::PolicyFile::read(&learned).unwrap();
    let seed = 31;
    let simulator = Simulator::new(SimSettings::default().with_seed(seed)).unwrap();
    for (name, policy) in [
        ("native", RuntimePolicy::by_name("native").unwrap()),
        ("explore", RuntimePolicy::by_name("explore").unwrap()),
        ("learned", RuntimePolicy::from_file(&learned)),
    ] {
        let mut reference = policy.clone();
        let mut hand = Runtime::with_settings(policy, simulator.settings().controller);
        let mut above = 0;
        for i in 0..600 {
            let spec = TrialSpec {
                index: i,
                family: None,
            };
            let expected = simulator.run_trial(spec, &mut reference).outcome;

            let mut scene = simulator.initial_scene(spec);
            let mut noise = ChaCha8Rng::seed_from_u64(stream_seed(seed, i, Stream::Noise));
            let context = simulator.trial_context(i);
            hand.begin(i, context.seed, None);
            let set = loop {
                let contacts = simulator.measure(&scene, &mut noise);
                let out = hand.step(&contacts).unwrap();
                if out.end.is_some() {
                    break out.observation.contact_set;
                }
                simulator.apply(&mut scene, &out.commands);
            };
            let outcome = hand.finish(Some(simulator.score(&scene, set))).unwrap();
            assert_eq!(outcome.end_reason, expected.end_reason, "{name} trial {i}");
            assert_eq!(outcome.n_probes, expected.n_probes, "{name} trial {i}");
            assert_eq!(
                outcome.score.to_bits(),
                expected.score.to_bits(),
                "{name} trial {i}"
            );
            above += usize::from(outcome.score > 0.8);
        }
        assert!(above > 200, "{name}: {above} of 600 above 0.8");
    }
}
