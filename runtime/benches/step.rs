//! The cost of one run-time step, against a 1 kHz control loop's 1 ms budget (issue 11): p50
//! and p99 of `Runtime::step` for each policy kind, in a closed loop with a stand-in hand, and
//! beside it, measured in the same run, the controller alone (`Controller::observe` +
//! `Controller::command`, what every kind pays) as the baseline. `cargo bench --bench step`.

use std::time::Instant;

use grasp::controller::{Controller, ControllerSettings};
use runtime::trial::Runtime;

#[path = "../tests/common/hand.rs"]
mod hand;
use hand::{Hand, policies};

const TRIALS: u32 = 4000;

fn percentiles(mut ns: Vec<u64>) -> (f64, f64, usize) {
    ns.sort_unstable();
    let at = |q: f64| ns[((ns.len() - 1) as f64 * q).round() as usize] as f64 / 1000.0;
    (at(0.5), at(0.99), ns.len())
}

fn main() {
    let mut times = Vec::with_capacity(200_000);
    // The baseline: the controller alone, on the same stand-in hand.
    for trial in 0..TRIALS {
        let mut hand = Hand::new(u64::from(trial));
        let mut controller = Controller::new(
            grasp::contact::ContactSet::ALL[trial as usize % 4],
            ControllerSettings::default(),
        );
        for _ in 0..20 {
            let contacts = hand.measure();
            let t = Instant::now();
            let report = controller.observe(&contacts);
            let command = controller.command(&contacts);
            times.push(t.elapsed().as_nanos() as u64);
            std::hint::black_box(report);
            hand.apply(&command);
        }
    }
    let (base50, base99, n) = percentiles(std::mem::take(&mut times));
    println!("step of one probe (µs; the budget of a 1 kHz loop is 1000 µs)");
    println!(
        "{:<12} {:>8} {:>8} {:>10} {:>14}",
        "policy", "p50", "p99", "steps", "p99/baseline"
    );
    println!(
        "{:<12} {base50:>8.2} {base99:>8.2} {n:>10} {:>14}",
        "controller", "1.00"
    );
    for (name, policy) in policies() {
        let mut runtime = Runtime::new(policy);
        for trial in 0..TRIALS {
            let mut hand = Hand::new(u64::from(trial));
            runtime.begin(trial, u64::from(trial) * 7919, None);
            loop {
                let contacts = hand.measure();
                let t = Instant::now();
                let out = runtime.step(&contacts).expect("a running trial");
                times.push(t.elapsed().as_nanos() as u64);
                if out.end.is_some() {
                    break;
                }
                hand.apply(&out.commands);
            }
            runtime.finish(None).expect("ended");
        }
        let (p50, p99, n) = percentiles(std::mem::take(&mut times));
        println!(
            "{name:<12} {p50:>8.2} {p99:>8.2} {n:>10} {:>14.2}",
            p99 / base99
        );
    }
}
