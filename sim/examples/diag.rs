//! Diagnostics for tuning: per trial of one family and controller, the object's yaw, the score, the end reason and the final measured fingertip directions.
//!
//! `cargo run --release -p sim --example diag -- FAMILY SET [TRIALS] [SETTINGS.json]`

use grasp::contact::ContactSet;
use grasp::policies::Always;
use grasp::trial::{ObjectFamily, TrialSpec};
use sim::{SimSettings, Simulator, run_trials};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let family = ObjectFamily::from_label(&args[1]).expect("family");
    let set: ContactSet = args[2].parse().expect("set");
    let trials: u32 = args.get(3).map_or(100, |a| a.parse().expect("TRIALS"));
    let settings: SimSettings = match args.get(4) {
        Some(path) => serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap(),
        None => SimSettings::default(),
    }
    .with_seed(1);
    let sim = Simulator::new(settings).unwrap();
    let specs: Vec<TrialSpec> = (0..trials)
        .map(|index| TrialSpec {
            index,
            family: Some(family),
        })
        .collect();
    let mut rows: Vec<(f64, String)> = run_trials(&sim, &specs, |_| Always(set))
        .into_iter()
        .map(|r| {
            let yaw = r.object.pose.rotation.euler_angles().2.to_degrees().rem_euclid(360.0);
            let last = r.steps.last().unwrap();
            let angles: Vec<String> = last
                .contacts
                .iter()
                .map(|c| format!("{:7.1}", c.position.y.atan2(c.position.x).to_degrees()))
                .collect();
            let normals: Vec<String> = last
                .contacts
                .iter()
                .map(|c| format!("{:7.1}", c.normal.y.atan2(c.normal.x).to_degrees()))
                .collect();
            (
                yaw,
                format!(
                    "yaw {yaw:6.1} dims {:?} score {:.3} {:?} probes {:2} eps {:.3} dirs {} normals {}",
                    r.object.dimensions.iter().map(|d| (d * 1000.0).round()).collect::<Vec<_>>(),
                    r.outcome.score,
                    r.outcome.end_reason,
                    r.outcome.n_probes,
                    last.observation.epsilon,
                    angles.join(" "),
                    normals.join(" ")
                ),
            )
        })
        .collect();
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, line) in rows {
        println!("{line}");
    }
}
