//! Prints the per-family × per-controller table of the fraction of grasps scoring above 0.8 and
//! the mean score, the native baseline, the best single controller and the per-family oracle.
//!
//! ```text
//! cargo run --release -p sim --example table -- [TRIALS_PER_CELL=300] [SEED=1] [WORLD=planar] [CONTROLLER.json]
//! ```
//!
//! WORLD is a world's name (`planar`, `planar-3d`, `stanford-jpl-3d`) or a world document
//! (docs/world.md); CONTROLLER.json holds any part of the controller settings (the metadata
//! record's `controller`), missing fields taking their defaults.

use grasp::controller::ControllerSettings;
use sim::hardness::HardnessTable;
use sim::{Simulator, WorldDoc};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let trials: u32 = args.get(1).map_or(300, |a| a.parse().expect("TRIALS"));
    let seed: u64 = args.get(2).map_or(1, |a| a.parse().expect("SEED"));
    let world = WorldDoc::load(args.get(3).map_or("planar", String::as_str))
        .unwrap_or_else(|e| panic!("{e}"));
    let controller: ControllerSettings = match args.get(4) {
        Some(path) => {
            let text = std::fs::read_to_string(path).expect("read CONTROLLER.json");
            serde_json::from_str(&text).expect("parse CONTROLLER.json")
        }
        None => ControllerSettings::default(),
    };
    let sim = Simulator::new(world.settings(seed, controller)).expect("valid settings");
    let start = std::time::Instant::now();
    let table = HardnessTable::compute(&sim, trials);
    println!("world {}, seed {seed}", world.name);
    print!("{table}");
    println!("({:.1} s)", start.elapsed().as_secs_f64());
}
