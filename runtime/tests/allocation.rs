//! After a trial starts, a step of the run time allocates nothing (issue 11), for every policy
//! kind: a counting global allocator (allocation-counter) counts the allocations this thread
//! makes inside `begin` and `step`, over whole trials in a closed loop with a stand-in hand.

use runtime::trial::Runtime;

mod common;
use common::hand::{Hand, policies};

/// Allocations made by `f` on this thread.
fn allocations<T>(f: impl FnOnce() -> T) -> (T, u64) {
    let mut out = None;
    let info = allocation_counter::measure(|| out = Some(f()));
    (out.expect("it ran"), info.count_total)
}

#[test]
fn the_counter_counts() {
    let (v, n) = allocations(|| vec![1u8; 10]);
    assert_eq!((v.len(), n), (10, 1));
}

#[test]
fn begin_and_step_allocate_nothing_for_any_policy() {
    for (name, policy) in policies() {
        let mut runtime = Runtime::new(policy);
        let (mut steps, mut switches, mut probes) = (0u64, 0u64, 0u64);
        for trial in 0..200u32 {
            let mut hand = Hand::new(u64::from(trial));
            let (_, n) = allocations(|| runtime.begin(trial, u64::from(trial) * 7919, None));
            assert_eq!(n, 0, "{name}: begin allocated");
            loop {
                let contacts = hand.measure();
                let (out, n) = allocations(|| runtime.step(&contacts).unwrap());
                assert_eq!(
                    n, 0,
                    "{name}: trial {trial} probe {probes} allocated {n} times"
                );
                probes += 1;
                steps += 1;
                if matches!(out.action, Some(grasp::trial::Action::Switch(_))) {
                    switches += 1;
                }
                if out.end.is_some() {
                    break;
                }
                hand.apply(&out.commands);
            }
            runtime.finish(None).unwrap();
        }
        // The trials exercised the policy: many probes, and switches where the policy switches.
        assert!(steps > 400, "{name}: {steps} steps");
        if name == "explore" || name == "learned" {
            assert!(switches > 0, "{name} never switched");
        }
    }
}
