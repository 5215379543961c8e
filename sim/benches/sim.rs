//! Simulator benchmarks (not tests), for each shipped world: simulated probes per second on one
//! thread, and native trials per second on one thread and on every core; every world's figures
//! as a ratio to the planar world's, measured in the same run.
//!
//! `cargo bench -p sim --bench sim`

use std::hint::black_box;
use std::time::Instant;

use grasp::contact::ContactSet;
use grasp::controller::{Controller, ControllerSettings};
use grasp::policies::Native;
use grasp::trial::{ObjectFamily, TrialSpec};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim::{Simulator, WorldDoc, run_trials};

/// Probes per second (command, move, settle, measure, observe — without μ0), one thread: the
/// families in turn, or (`drawn`) the objects the world draws, its meshes among them.
fn probes_per_second(sim: &Simulator, trials: u32, drawn: bool) -> f64 {
    let mut probes = 0u64;
    let start = Instant::now();
    for index in 0..trials {
        let family = (!drawn).then(|| ObjectFamily::ALL[index as usize % 3]);
        let set = ContactSet::ALL[index as usize % 4];
        let mut scene = sim.initial_scene(TrialSpec { index, family });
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
    probes as f64 / start.elapsed().as_secs_f64()
}

/// Native trials per second (with μ0 of the final grasp) on `threads` threads.
fn trials_per_second(sim: &Simulator, trials: u32, threads: usize) -> f64 {
    let specs: Vec<TrialSpec> = (0..trials)
        .map(|index| TrialSpec {
            index,
            family: None,
        })
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    let start = Instant::now();
    black_box(pool.install(|| run_trials(sim, &specs, |_| Native::new())));
    specs.len() as f64 / start.elapsed().as_secs_f64()
}

fn main() {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut planar: Option<[f64; 3]> = None;
    // The shipped worlds, then the mesh fixture's world (2 in 5 of its objects are meshes).
    let meshes = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fixtures/worlds/meshes.json"
    );
    for name in sim::world::NAMED_WORLDS.into_iter().chain([meshes]) {
        let world = WorldDoc::load(name).expect("a shipped world");
        let name = world.name.clone();
        let sim = Simulator::new(world.settings(1, ControllerSettings::default()))
            .expect("a shipped world is valid");
        let figures = [
            probes_per_second(&sim, 600, name == "meshes-3d"),
            trials_per_second(&sim, 3000, 1),
            trials_per_second(&sim, 3000, cores),
        ];
        let base = *planar.get_or_insert(figures);
        let ratio = |i: usize| figures[i] / base[i];
        println!(
            "{name:>16}: {:>8.0} probes/s (×{:.2} of planar), one thread, without μ0",
            figures[0],
            ratio(0)
        );
        println!(
            "{name:>16}: {:>8.0} native trials/s on 1 thread (×{:.2} of planar), {:.0} on {cores} \
             (×{:.2} of planar; ×{:.2} over one thread)",
            figures[1],
            ratio(1),
            figures[2],
            ratio(2),
            figures[2] / figures[1]
        );
    }
}
