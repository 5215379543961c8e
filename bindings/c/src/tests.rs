//! C-style misuse through the exported functions: each returns its documented status and
//! leaves a message for `gb_last_error`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ptr::{null, null_mut};

use super::*;

/// The system allocator, counting this thread's allocations (the test threads run at once).
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

// SAFETY: the system allocator's calls, passed through.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract, passed on.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: the caller's contract, passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

fn last_error() -> String {
    // SAFETY: gb_last_error returns a valid NUL-terminated string.
    unsafe { CStr::from_ptr(gb_last_error()) }
        .to_str()
        .unwrap()
        .to_owned()
}

/// `status`, after checking that the last error on this thread contains `needle`.
#[track_caller]
fn failed(status: GbStatus, expected: GbStatus, needle: &str) {
    assert_eq!(status, expected, "message: {}", last_error());
    let message = last_error();
    assert!(message.contains(needle), "{message:?} lacks {needle:?}");
}

fn new(policy: &CStr) -> *mut GbRuntime {
    let mut hand = null_mut();
    // SAFETY: valid pointers.
    let status = unsafe { gb_runtime_new(policy.as_ptr(), &mut hand) };
    assert_eq!(status, GbStatus::Ok, "{}", last_error());
    hand
}

/// A probe of three fingers in contact on a circle of 30 mm (T at −80°, 1 at 70°, 2 at 115°).
fn probe() -> [GbContact; 3] {
    let contact = |finger: GbFinger, degrees: f64| {
        let (s, c) = degrees.to_radians().sin_cos();
        GbContact {
            finger: finger as u32,
            in_contact: true,
            position: [0.03 * c, 0.03 * s, 0.0],
            normal: [c, s, 0.0],
            normal_force: 0.07,
        }
    };
    [
        contact(GbFinger::T, -80.0),
        contact(GbFinger::F1, 70.0),
        contact(GbFinger::F2, 115.0),
    ]
}

#[test]
fn begin_and_step_allocate_nothing_for_every_policy_kind() {
    let learned = CString::new(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../fixtures/replay/policy.json"
        )
        .as_bytes(),
    )
    .unwrap();
    for policy in [c"native", c"explore", c"always:T1", learned.as_c_str()] {
        let made = allocations();
        let hand = new(policy);
        assert!(
            allocations() > made,
            "the counter counts (making a run time allocates)"
        );
        let mut begun = GbBegun::default();
        let mut step = GbStep::default();
        let mut ended = GbEvent::default();
        for trial in 0..3 {
            let before = allocations();
            // SAFETY: valid pointers.
            unsafe {
                assert_eq!(
                    gb_runtime_begin(hand, trial, 5, 0, &mut begun),
                    GbStatus::Ok
                );
                for k in 0..GB_MAX_PROBES {
                    // The hand creeps along the surface: ε changes, converges, or not.
                    let mut contacts = probe();
                    for (i, c) in contacts.iter_mut().enumerate() {
                        let a = 0.3 * f64::from(i as u32 + 1) / f64::from(k + 1);
                        c.position[0] += 1e-3 * a.cos();
                        c.normal = [c.normal[0] + 0.05 * a.sin(), c.normal[1], 0.0];
                    }
                    assert_eq!(
                        gb_runtime_step(hand, contacts.as_ptr(), 3, &mut step),
                        GbStatus::Ok
                    );
                    if step.end_reason != GbEndReason::None {
                        break;
                    }
                }
            }
            assert_eq!(
                allocations(),
                before,
                "{policy:?} trial {trial}: begin and step allocated"
            );
            // SAFETY: valid pointers.
            assert_eq!(unsafe { gb_runtime_finish(hand, &mut ended) }, GbStatus::Ok);
        }
        // SAFETY: a live handle.
        unsafe { gb_runtime_free(hand) };
    }
}

#[test]
fn null_pointers_are_refused_by_name() {
    let mut hand = null_mut();
    let mut begun = GbBegun::default();
    let mut step = GbStep::default();
    let mut ended = GbEvent::default();
    let mut fallbacks = 0;
    let contacts = probe();
    // SAFETY: NULL or valid pointers, as the functions allow.
    unsafe {
        failed(
            gb_runtime_new(null(), &mut hand),
            GbStatus::ErrorNull,
            "policy is NULL",
        );
        assert!(hand.is_null());
        failed(
            gb_runtime_new(c"native".as_ptr(), null_mut()),
            GbStatus::ErrorNull,
            "out is NULL",
        );
        failed(
            gb_runtime_begin(null_mut(), 0, 0, 0, &mut begun),
            GbStatus::ErrorNull,
            "runtime is NULL",
        );
        failed(
            gb_runtime_step(null_mut(), contacts.as_ptr(), 3, &mut step),
            GbStatus::ErrorNull,
            "runtime is NULL",
        );
        failed(
            gb_runtime_finish(null_mut(), &mut ended),
            GbStatus::ErrorNull,
            "runtime is NULL",
        );
        failed(
            gb_runtime_fallbacks(null(), &mut fallbacks),
            GbStatus::ErrorNull,
            "runtime is NULL",
        );
        let hand = new(c"native");
        failed(
            gb_runtime_begin(hand, 0, 0, 0, null_mut()),
            GbStatus::ErrorNull,
            "out is NULL",
        );
        assert_eq!(gb_runtime_begin(hand, 0, 0, 0, &mut begun), GbStatus::Ok);
        failed(
            gb_runtime_step(hand, null(), 3, &mut step),
            GbStatus::ErrorNull,
            "contacts is NULL",
        );
        failed(
            gb_runtime_step(hand, contacts.as_ptr(), 3, null_mut()),
            GbStatus::ErrorNull,
            "out is NULL",
        );
        // A misaligned pointer is refused too, not read.
        let misaligned = contacts.as_ptr().cast::<u8>().add(1).cast::<GbContact>();
        failed(
            gb_runtime_step(hand, misaligned, 3, &mut step),
            GbStatus::ErrorNull,
            "contacts is misaligned",
        );
        gb_runtime_free(hand);
        gb_runtime_free(null_mut());
    }
}

#[test]
fn calls_out_of_order_are_refused() {
    let hand = new(c"always:T12");
    let contacts = probe();
    let mut begun = GbBegun::default();
    let mut step = GbStep::default();
    let mut ended = GbEvent::default();
    // SAFETY: valid pointers.
    unsafe {
        failed(
            gb_runtime_step(hand, contacts.as_ptr(), 3, &mut step),
            GbStatus::ErrorNoTrial,
            "no trial has begun",
        );
        failed(
            gb_runtime_finish(hand, &mut ended),
            GbStatus::ErrorNoTrial,
            "no trial has begun",
        );
        assert_eq!(gb_runtime_begin(hand, 4, 9, 0, &mut begun), GbStatus::Ok);
        assert_eq!(begun.trial_id, 4);
        assert_eq!(begun.contact_set, GbContactSet::T12);
        assert_eq!(begun.n_events, 2);
        failed(
            gb_runtime_finish(hand, &mut ended),
            GbStatus::ErrorTrialNotEnded,
            "trial 4 has not ended (its next probe is 0)",
        );
        // The same contacts every probe: ε̇ = 0 from the second on, so π_T12 converges there
        // and "always" terminates.
        let mut probes = 0;
        loop {
            assert_eq!(
                gb_runtime_step(hand, contacts.as_ptr(), 3, &mut step),
                GbStatus::Ok
            );
            assert_eq!(step.probe_index, probes);
            probes += 1;
            if step.end_reason != GbEndReason::None {
                break;
            }
            assert!(probes < GB_MAX_PROBES);
        }
        assert_eq!(step.end_reason, GbEndReason::Terminated);
        assert_eq!(step.action, GbAction::Terminate);
        assert_eq!(step.n_commands, 0);
        assert_eq!(step.events[0].kind, GbEventKind::Converged);
        failed(
            gb_runtime_step(hand, contacts.as_ptr(), 3, &mut step),
            GbStatus::ErrorTrialEnded,
            "trial 4 ended at probe 1",
        );
        assert_eq!(gb_runtime_finish(hand, &mut ended), GbStatus::Ok);
        assert_eq!(ended.kind, GbEventKind::Ended);
        assert_eq!((ended.trial_id, ended.probe_index), (4, 1));
        assert_eq!(ended.end_reason, GbEndReason::Terminated);
        assert!(ended.mu0.is_finite() && ended.score.is_finite());
        failed(
            gb_runtime_step(hand, contacts.as_ptr(), 3, &mut step),
            GbStatus::ErrorNoTrial,
            "no trial has begun",
        );
        gb_runtime_free(hand);
    }
}

#[test]
fn contacts_that_are_not_one_per_finger_are_refused() {
    let hand = new(c"explore");
    let mut begun = GbBegun::default();
    let mut step = GbStep::default();
    // SAFETY: valid pointers (for 3 contacts where n_contacts is 3).
    unsafe {
        assert_eq!(gb_runtime_begin(hand, 0, 1, 0, &mut begun), GbStatus::Ok);
        let mut twice = probe();
        twice[2].finger = GbFinger::F1 as u32;
        failed(
            gb_runtime_step(hand, twice.as_ptr(), 3, &mut step),
            GbStatus::ErrorContacts,
            "contacts[2]: finger 1 is listed twice",
        );
        let mut unknown = probe();
        unknown[0].finger = 7;
        failed(
            gb_runtime_step(hand, unknown.as_ptr(), 3, &mut step),
            GbStatus::ErrorContacts,
            "contacts[0].finger is 7: not a finger",
        );
        let contacts = probe();
        for n in [0, 2, 4, usize::MAX] {
            failed(
                gb_runtime_step(hand, contacts.as_ptr(), n, &mut step),
                GbStatus::ErrorContacts,
                &format!("n_contacts is {n}:"),
            );
        }
        // Refused probes are not taken: the next good one is probe 0, in any finger order.
        let mut reordered = probe();
        reordered.reverse();
        assert_eq!(
            gb_runtime_step(hand, reordered.as_ptr(), 3, &mut step),
            GbStatus::Ok
        );
        assert_eq!(step.probe_index, 0);
        assert!(step.epsilon.is_finite() && step.epsilon_dot.is_nan());
        gb_runtime_free(hand);
    }
}

#[test]
fn bad_arguments_and_policies_are_refused() {
    let hand = new(c"native");
    let mut begun = GbBegun::default();
    let mut other = null_mut();
    // SAFETY: valid pointers.
    unsafe {
        failed(
            gb_runtime_begin(hand, 0, 1, 5, &mut begun),
            GbStatus::ErrorArgument,
            "first_controller is 5: not a GbContactSet",
        );
        assert_eq!(
            gb_runtime_begin(hand, 0, 1, GbContactSet::F12 as u32, &mut begun),
            GbStatus::Ok
        );
        assert_eq!(begun.contact_set, GbContactSet::F12);
        gb_runtime_free(hand);
        failed(
            gb_runtime_new(c"always:T3".as_ptr(), &mut other),
            GbStatus::ErrorPolicy,
            "always:T3: no such built-in policy",
        );
        failed(
            gb_runtime_new(c"/nonexistent/policy.json".as_ptr(), &mut other),
            GbStatus::ErrorPolicy,
            "/nonexistent/policy.json",
        );
        failed(
            gb_runtime_new(c"\xff".as_ptr(), &mut other),
            GbStatus::ErrorArgument,
            "not UTF-8",
        );
        assert!(other.is_null());
    }
}

#[test]
fn a_panic_is_a_status_not_an_abort() {
    let status = guarded(|| panic!("on purpose"));
    failed(status, GbStatus::ErrorPanic, "panicked (on purpose)");
}

#[test]
fn names_are_the_messages_and_null_out_of_range() {
    let name = |p: *const c_char| {
        // SAFETY: a static NUL-terminated string.
        (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_str().unwrap())
    };
    let sets: Vec<_> = (0..6).map(|v| name(gb_contact_set_name(v))).collect();
    assert_eq!(
        sets,
        [None, Some("T1"), Some("T2"), Some("12"), Some("T12"), None]
    );
    assert_eq!(name(gb_end_reason_name(2)), Some("probe_limit"));
    assert_eq!(name(gb_end_reason_name(0)), None);
    assert_eq!(name(gb_event_name(3)), Some("ENDED"));
    assert_eq!(name(gb_event_name(4)), None);
    assert_eq!(name(gb_action_name(2)), Some("switch"));
    assert_eq!(name(gb_action_name(9)), None);
}
