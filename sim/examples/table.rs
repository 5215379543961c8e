//! Prints the per-family × per-controller table of the fraction of grasps scoring above 0.8 and
//! the mean score, the native baseline, the best single controller and the per-family oracle.
//!
//! ```text
//! cargo run --release -p sim --example table -- [TRIALS_PER_CELL=300] [SEED=1] [SETTINGS.json]
//! ```
//!
//! SETTINGS.json holds any part of the four metadata objects ({"hand": {...}, ...}); missing
//! fields take their defaults.

use sim::hardness::HardnessTable;
use sim::{SimSettings, Simulator};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let trials: u32 = args.get(1).map_or(300, |a| a.parse().expect("TRIALS"));
    let seed: u64 = args.get(2).map_or(1, |a| a.parse().expect("SEED"));
    let settings: SimSettings = match args.get(3) {
        Some(path) => {
            let text = std::fs::read_to_string(path).expect("read SETTINGS.json");
            serde_json::from_str(&text).expect("parse SETTINGS.json")
        }
        None => SimSettings::default(),
    }
    .with_seed(seed);
    let sim = Simulator::new(settings).expect("valid settings");
    let start = std::time::Instant::now();
    let table = HardnessTable::compute(&sim, trials);
    println!("seed {seed}");
    print!("{table}");
    println!("({:.1} s)", start.elapsed().as_secs_f64());
}
