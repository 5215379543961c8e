//! Simulator benchmarks (not tests): simulated probes per second, and trials per second with
//! rayon on every core against one thread.
//!
//! `cargo bench -p sim --bench sim`

use std::hint::black_box;
use std::time::Instant;

use grasp::contact::ContactSet;
use grasp::controller::Controller;
use grasp::policies::Native;
use grasp::trial::{ObjectFamily, TrialSpec};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim::{SimSettings, Simulator, run_trials};

fn main() {
    let sim = Simulator::new(SimSettings::default().with_seed(1)).expect("settings");

    // Probes: command, move, settle, measure, observe — without μ0.
    let mut probes = 0u64;
    let start = Instant::now();
    for index in 0..600 {
        let family = ObjectFamily::ALL[index as usize % 3];
        let set = ContactSet::ALL[index as usize % 4];
        let mut scene = sim.initial_scene(TrialSpec {
            index,
            family: Some(family),
        });
        let mut rng = ChaCha8Rng::seed_from_u64(u64::from(index));
        let mut controller = Controller::new(set, sim.settings().controller);
        let mut latest = sim.measure(&scene, &mut rng);
        controller.observe(&latest);
        for _ in 1..50 {
            let command = controller.command(&latest);
            sim.apply(&mut scene, &command);
            latest = sim.measure(&scene, &mut rng);
            black_box(controller.observe(&latest));
            probes += 1;
        }
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "probes: {probes} in {secs:.3} s = {:.0} probes/s (one thread, without μ0)",
        probes as f64 / secs
    );

    // Whole native trials (with μ0 of the final grasp), one thread against all cores.
    let specs: Vec<TrialSpec> = (0..3000)
        .map(|index| TrialSpec {
            index,
            family: None,
        })
        .collect();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut one = 0.0;
    for threads in [1, cores] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        let start = Instant::now();
        let records = pool.install(|| run_trials(&sim, &specs, |_| Native::new()));
        let secs = start.elapsed().as_secs_f64();
        let probes: u64 = records.iter().map(|r| u64::from(r.outcome.n_probes)).sum();
        let rate = specs.len() as f64 / secs;
        if threads == 1 {
            one = rate;
        }
        println!(
            "native trials on {threads} thread(s): {} in {secs:.3} s = {rate:.0} trials/s ({:.0} probes/s incl. μ0){}",
            specs.len(),
            probes as f64 / secs,
            if threads > 1 {
                format!(", ×{:.2} over one thread", rate / one)
            } else {
                String::new()
            }
        );
    }
}
