//! # graspbag-runtime-c — the run time behind a C ABI
//!
//! Section numbers (§N) are those of docs/design.md. The trial loop of [`runtime::trial::Runtime`]
//! (§2a: begin, one step per probe, finish) for C and C++ — an rclcpp node, a hand's driver — as
//! the library `graspbag_runtime` (`libgraspbag_runtime.so` / `.a`) with the header
//! `include/graspbag_runtime.h`, generated from this file by cbindgen (`tests/header.rs` fails
//! when the committed header differs; bindings/c/README.md says how to update it and how to link).
//!
//! The C API, prefix `gb_`:
//!
//! - [`gb_runtime_new`] makes a run time for a policy — a built-in by name (`native`, `explore`,
//!   `always:T1` … `always:T12`) or the path of a policy.json, whose controller settings it takes
//!   (the controllers' defaults when it states none) — and [`gb_runtime_free`] frees it.
//! - [`gb_runtime_begin`] begins a trial: `seed` is the **session** seed (`graspbag simulate
//!   --seed`), from which the trial's seed is derived as the simulator derives it
//!   ([`grasp::trial::TrialContext::in_session`]), so a seeded first controller chooses on the
//!   hand what it chose in simulation; a first controller may be imposed.
//! - [`gb_runtime_step`] takes one probe — a contact for each finger T, 1, 2 — and returns ε,
//!   ε̇ (NaN when undefined), convergence, the action, the contact set for the next probe, the
//!   fingertip displacements to command and the §2a events to publish; when it says the trial
//!   ended, [`gb_runtime_finish`] returns the event ENDED with μ0 and score of the measured final
//!   grasp.
//! - [`gb_hand_new`] makes a hand of kinematic chains from a world document (or its `hand`
//!   object), and [`gb_hand_joint_targets`] turns a step's commands into joint positions, each
//!   marked clamped when out of reach ([`gb_hand_begin`], [`gb_hand_report`],
//!   [`gb_hand_n_joints`], [`gb_hand_free`]). These allocate (inverse kinematics).
//! - Every call returns a [`GbStatus`]; on failure [`gb_last_error`] gives the message (kept per
//!   thread). Nothing panics across the boundary: a NULL pointer, a bad length, a finger listed
//!   twice or a call out of order is a status, and a panic inside is caught
//!   ([`GbStatus::ErrorPanic`]).
//!
//! `gb_runtime_begin` and `gb_runtime_step` allocate nothing on success, as the run time's
//! `begin` and `step` do not (a failure allocates its message).
//!
//! ```
//! use graspbag_runtime::*;
//! let mut hand: *mut GbRuntime = std::ptr::null_mut();
//! let mut begun = GbBegun::default();
//! unsafe {
//!     assert_eq!(gb_runtime_new(c"always:T12".as_ptr(), &mut hand), GbStatus::Ok);
//!     assert_eq!(gb_runtime_begin(hand, 0, 1, 0, &mut begun), GbStatus::Ok);
//!     gb_runtime_free(hand);
//! }
//! assert_eq!(begun.contact_set, GbContactSet::T12);
//! assert_eq!(begun.events[0].kind, GbEventKind::Started);
//! assert_eq!(begun.events[1].kind, GbEventKind::Activated);
//! ```

#![deny(missing_docs)]
// What this crate is for: exported symbols (`#[unsafe(no_mangle)]`) and the raw pointers C
// passes. Every pointer is checked for NULL and alignment before it is read or written.
#![allow(unsafe_code)]

use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};

use grasp::contact::{Contact, ContactSet, Finger};
use grasp::math::{Point, Vector};
use grasp::trial::{Action, EndReason, TrialContext};
use runtime::trial::{Event, Runtime, RuntimePolicy, StepError};

/// The number of fingers, and so of contacts in a probe (T, 1, 2).
pub const GB_FINGERS: usize = 3;
/// The most fingertip displacements one step commands (one per enlisted finger).
pub const GB_MAX_COMMANDS: usize = 3;
/// The most events one begin or step returns.
pub const GB_MAX_EVENTS: usize = 2;
/// The most probes a trial takes (§2a); after probe `GB_MAX_PROBES - 1` it ends.
pub const GB_MAX_PROBES: u32 = 50;
const _: () = assert!(GB_MAX_PROBES == grasp::trial::MAX_PROBES);
const _: () = assert!(std::mem::size_of::<GbFinger>() == std::mem::size_of::<u32>());
/// The most joints a finger of a `GbHand` has.
pub const GB_MAX_FINGER_JOINTS: usize = 8;

/// What a call did: `GB_STATUS_OK`, or why it did nothing (then `gb_last_error()` says more).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GbStatus {
    /// Done.
    Ok = 0,
    /// A pointer argument was NULL or misaligned.
    ErrorNull = 1,
    /// An argument is out of range (a first controller that is no `GbContactSet`, a policy
    /// string that is not UTF-8).
    ErrorArgument = 2,
    /// The contacts of a probe are not one valid contact for each finger T, 1, 2.
    ErrorContacts = 3,
    /// The policy is neither a built-in nor a readable policy file.
    ErrorPolicy = 4,
    /// No trial has begun (or the last one was finished): call `gb_runtime_begin`.
    ErrorNoTrial = 5,
    /// The trial ended at an earlier step: call `gb_runtime_finish`, then begin the next.
    ErrorTrialEnded = 6,
    /// `gb_runtime_finish` before the trial ended: it takes probes until a step ends it.
    ErrorTrialNotEnded = 7,
    /// A bug: the run time panicked (the panic was caught). Free the handle.
    ErrorPanic = 8,
    /// The hand is not described by the file given to `gb_hand_new` (the message says why), or
    /// the joints reported to `gb_hand_report` are not its chains'.
    ErrorHand = 9,
}

/// A finger of the hand; the values are `graspbag_msgs/Contact.finger` (FINGER_T = 0, …).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GbFinger {
    /// The thumb T.
    T = 0,
    /// Finger 1.
    F1 = 1,
    /// Finger 2.
    F2 = 2,
}

/// A contact set: the fingers a controller enlists; `GB_CONTACT_SET_NONE` where none applies
/// (and, as a first controller, "the policy chooses").
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GbContactSet {
    /// No contact set.
    None = 0,
    /// π_T1: thumb and finger 1.
    T1 = 1,
    /// π_T2: thumb and finger 2.
    T2 = 2,
    /// π_12: fingers 1 and 2.
    F12 = 3,
    /// π_T12: all three.
    T12 = 4,
}

/// The policy's action after a probe.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GbAction {
    /// None asked: the trial's last probe (`GB_MAX_PROBES - 1`).
    None = 0,
    /// The active controller goes on.
    Keep = 1,
    /// The controller of `GbStep.contact_set` is active from the next probe on.
    Switch = 2,
    /// The trial ends with the current grasp (only at a converged probe; an illegal terminate
    /// is taken as keep, §2a).
    Terminate = 3,
}

/// How a trial ended; `GB_END_REASON_NONE` while it runs.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GbEndReason {
    /// It has not ended.
    None = 0,
    /// The policy terminated at a converged probe, or the controller converged at the last.
    Terminated = 1,
    /// The last probe was reached without convergence.
    ProbeLimit = 2,
    /// Given up (the run time never ends a trial so; here for the messages' end reasons).
    Aborted = 3,
}

/// An event of the recording protocol (§2a) for the recorder to publish: STARTED and ENDED on
/// the TrialEvent topic, ACTIVATED and CONVERGED on the ControllerEvent topic.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GbEventKind {
    /// TrialEvent STARTED (the recorder adds the object).
    Started = 0,
    /// ControllerEvent ACTIVATED: `contact_set` is active from `probe_index` on.
    Activated = 1,
    /// ControllerEvent CONVERGED: |ε̇| < δ at `probe_index`.
    Converged = 2,
    /// TrialEvent ENDED, with `end_reason`, `mu0` and `score`.
    Ended = 3,
}

/// One finger's measured contact at a probe (graspbag_msgs/Contact), hand frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GbContact {
    /// Which finger: a `GbFinger` value (0, 1, 2).
    pub finger: u32,
    /// Whether the fingertip touches the object.
    pub in_contact: bool,
    /// The fingertip's position x, y, z (metres), in contact or not.
    pub position: [f64; 3],
    /// The unit outward surface normal x, y, z at the contact; zeros when not in contact.
    pub normal: [f64; 3],
    /// The normal load (newtons).
    pub normal_force: f64,
}

/// A fingertip displacement to command for the next probe.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GbCommand {
    /// Which finger.
    pub finger: GbFinger,
    /// The displacement dx, dy, dz (metres, hand frame).
    pub displacement: [f64; 3],
}

/// An event to publish (`GbEventKind`); the fields that do not apply to its kind are
/// `GB_CONTACT_SET_NONE`, `GB_END_REASON_NONE` and NaN.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GbEvent {
    /// STARTED, ACTIVATED, CONVERGED or ENDED.
    pub kind: GbEventKind,
    /// The trial.
    pub trial_id: u32,
    /// The probe it names (0 for STARTED, the trial's last probe for ENDED).
    pub probe_index: u32,
    /// ACTIVATED, CONVERGED: the controller's contact set.
    pub contact_set: GbContactSet,
    /// ENDED: how the trial ended.
    pub end_reason: GbEndReason,
    /// ENDED: μ0 of the final grasp's measured contacts; INFINITY when no μ stabilises it, NaN
    /// when it could not be computed (an enlisted contact undefined, the solver failed).
    pub mu0: f64,
    /// ENDED: max(0, 1 − μ0); 0 when μ0 is infinite, NaN when μ0 is NaN.
    pub score: f64,
}

/// What `gb_runtime_begin` returns.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GbBegun {
    /// The trial.
    pub trial_id: u32,
    /// The first controller, active from probe 0.
    pub contact_set: GbContactSet,
    /// The number of events: 2.
    pub n_events: u32,
    /// STARTED, then ACTIVATED at probe 0.
    pub events: [GbEvent; GB_MAX_EVENTS],
}

/// What `gb_runtime_step` returns for one probe.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GbStep {
    /// The trial.
    pub trial_id: u32,
    /// The probe (0-based).
    pub probe_index: u32,
    /// The controller active at the probe (whose ε this is).
    pub active_set: GbContactSet,
    /// ε of the active set's contacts (dimensionless); NaN when an enlisted contact is undefined.
    pub epsilon: f64,
    /// ε̇ = ε − ε of the controller's previous probe; NaN at its first probe or when undefined.
    pub epsilon_dot: f64,
    /// Whether |ε̇| < δ at the probe.
    pub converged: bool,
    /// The action taken after the probe; `GB_ACTION_NONE` after the last probe.
    pub action: GbAction,
    /// The contact set active after the action: the next probe's controller.
    pub contact_set: GbContactSet,
    /// The number of `commands`: one per enlisted finger of `contact_set`; 0 when the trial
    /// ended or an enlisted contact is undefined.
    pub n_commands: u32,
    /// The fingertip displacements to command for the next probe, in the set's finger order.
    pub commands: [GbCommand; GB_MAX_COMMANDS],
    /// The number of `events` (0, 1 or 2).
    pub n_events: u32,
    /// CONVERGED at this probe, then ACTIVATED at the next probe after a switch.
    pub events: [GbEvent; GB_MAX_EVENTS],
    /// How the trial ended at this probe, or `GB_END_REASON_NONE` while it goes on: when it
    /// ended, call `gb_runtime_finish` for the event ENDED.
    pub end_reason: GbEndReason,
}

/// The run time of one hand: one trial at a time under one policy. Opaque; made by
/// `gb_runtime_new`, freed by `gb_runtime_free`; use it from one thread at a time.
#[derive(Debug)]
pub struct GbRuntime {
    runtime: Runtime,
    /// The trial begun last (for the controller events' `trial_id`).
    trial_id: u32,
}

impl GbEvent {
    const NONE: GbEvent = GbEvent {
        kind: GbEventKind::Started,
        trial_id: 0,
        probe_index: 0,
        contact_set: GbContactSet::None,
        end_reason: GbEndReason::None,
        mu0: f64::NAN,
        score: f64::NAN,
    };

    fn of(event: &Event, trial_id: u32) -> GbEvent {
        let none = GbEvent {
            trial_id,
            ..GbEvent::NONE
        };
        match *event {
            Event::Started { trial_id } => GbEvent { trial_id, ..none },
            Event::Activated {
                probe_index,
                contact_set,
            } => GbEvent {
                kind: GbEventKind::Activated,
                probe_index,
                contact_set: contact_set.into(),
                ..none
            },
            Event::Converged {
                probe_index,
                contact_set,
            } => GbEvent {
                kind: GbEventKind::Converged,
                probe_index,
                contact_set: contact_set.into(),
                ..none
            },
            Event::Ended {
                trial_id,
                probe_index,
                end_reason,
                mu0,
                score,
            } => GbEvent {
                kind: GbEventKind::Ended,
                trial_id,
                probe_index,
                end_reason: end_reason.into(),
                // As the recorder writes it (sim::record): None with a number score is
                // infinite, with a NaN score not computed.
                mu0: match mu0 {
                    Some(m) => m,
                    None if score.is_nan() => f64::NAN,
                    None => f64::INFINITY,
                },
                score,
                ..none
            },
        }
    }
}

/// Zeros, `GB_CONTACT_SET_NONE` and no events: a place for `gb_runtime_begin` to write into.
impl Default for GbBegun {
    fn default() -> GbBegun {
        GbBegun {
            trial_id: 0,
            contact_set: GbContactSet::None,
            n_events: 0,
            events: [GbEvent::NONE; GB_MAX_EVENTS],
        }
    }
}

/// Zeros, NaN and no commands or events: a place for `gb_runtime_step` to write into.
impl Default for GbStep {
    fn default() -> GbStep {
        GbStep {
            trial_id: 0,
            probe_index: 0,
            active_set: GbContactSet::None,
            epsilon: f64::NAN,
            epsilon_dot: f64::NAN,
            converged: false,
            action: GbAction::None,
            contact_set: GbContactSet::None,
            n_commands: 0,
            commands: [GbCommand {
                finger: GbFinger::T,
                displacement: [0.0; 3],
            }; GB_MAX_COMMANDS],
            n_events: 0,
            events: [GbEvent::NONE; GB_MAX_EVENTS],
            end_reason: GbEndReason::None,
        }
    }
}

/// `GB_EVENT_KIND_STARTED`, no trial, NaN μ0 and score: a place for `gb_runtime_finish`.
impl Default for GbEvent {
    fn default() -> GbEvent {
        GbEvent::NONE
    }
}

impl From<ContactSet> for GbContactSet {
    fn from(set: ContactSet) -> GbContactSet {
        match set {
            ContactSet::T1 => GbContactSet::T1,
            ContactSet::T2 => GbContactSet::T2,
            ContactSet::F12 => GbContactSet::F12,
            ContactSet::T12 => GbContactSet::T12,
        }
    }
}

impl From<Finger> for GbFinger {
    fn from(finger: Finger) -> GbFinger {
        match finger {
            Finger::T => GbFinger::T,
            Finger::F1 => GbFinger::F1,
            Finger::F2 => GbFinger::F2,
        }
    }
}

impl From<EndReason> for GbEndReason {
    fn from(end: EndReason) -> GbEndReason {
        match end {
            EndReason::Terminated => GbEndReason::Terminated,
            EndReason::ProbeLimit => GbEndReason::ProbeLimit,
            EndReason::Aborted => GbEndReason::Aborted,
        }
    }
}

/// The contact set of value `value` of a `GbContactSet` (`None` for `GB_CONTACT_SET_NONE`), or
/// `Err` when it is none of them.
fn contact_set_of(value: u32) -> Result<Option<ContactSet>, ()> {
    match value {
        0 => Ok(None),
        1 => Ok(Some(ContactSet::T1)),
        2 => Ok(Some(ContactSet::T2)),
        3 => Ok(Some(ContactSet::F12)),
        4 => Ok(Some(ContactSet::T12)),
        _ => Err(()),
    }
}

/// Why a call did nothing: its status and message.
struct Failure {
    status: GbStatus,
    message: String,
}

fn fail(status: GbStatus, message: impl Into<String>) -> Failure {
    Failure {
        status,
        message: message.into(),
    }
}

impl From<StepError> for Failure {
    fn from(e: StepError) -> Failure {
        let status = match e {
            StepError::NoTrial => GbStatus::ErrorNoTrial,
            StepError::Ended { .. } => GbStatus::ErrorTrialEnded,
            StepError::NotEnded { .. } => GbStatus::ErrorTrialNotEnded,
        };
        fail(status, e.to_string())
    }
}

thread_local! {
    /// The message of the last call on this thread that failed.
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_last_error(message: &str) {
    let message = CString::new(message.replace('\0', "\\0")).unwrap_or_default();
    LAST_ERROR.with(|last| *last.borrow_mut() = message);
}

/// Runs `call` (the body of a `gb_` function) with panics caught: its status, its message kept
/// for `gb_last_error` when it failed.
fn guarded(call: impl FnOnce() -> Result<(), Failure>) -> GbStatus {
    let failure = match catch_unwind(AssertUnwindSafe(call)) {
        Ok(Ok(())) => return GbStatus::Ok,
        Ok(Err(failure)) => failure,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            fail(
                GbStatus::ErrorPanic,
                format!("internal error: the run time panicked ({what}); free the handle"),
            )
        }
    };
    set_last_error(&failure.message);
    failure.status
}

/// `pointer` as a reference, when it is neither NULL nor misaligned; else a failure naming
/// `what`.
///
/// # Safety
/// A pointer that is neither must point to a valid `T` for the call's duration.
unsafe fn valid<'a, T>(pointer: *const T, what: &str) -> Result<&'a T, Failure> {
    if pointer.is_null() || !pointer.is_aligned() {
        let why = if pointer.is_null() {
            "NULL"
        } else {
            "misaligned"
        };
        return Err(fail(GbStatus::ErrorNull, format!("{what} is {why}")));
    }
    // SAFETY: not NULL, aligned, and valid by the caller's contract.
    Ok(unsafe { &*pointer })
}

/// [`valid`] for a pointer written through.
///
/// # Safety
/// As [`valid`], for a `T` the call may write.
unsafe fn valid_mut<'a, T>(pointer: *mut T, what: &str) -> Result<&'a mut T, Failure> {
    // SAFETY: as valid's.
    unsafe { valid(pointer, what)? };
    // SAFETY: not NULL, aligned, and valid and writable by the caller's contract.
    Ok(unsafe { &mut *pointer })
}

/// The run time for `policy`: a built-in by name, else a policy file (its controller settings,
/// the defaults when it states none).
fn runtime_for(policy: &CStr) -> Result<Runtime, Failure> {
    let Ok(name) = policy.to_str() else {
        return Err(fail(
            GbStatus::ErrorArgument,
            format!("policy {policy:?}: not UTF-8"),
        ));
    };
    Runtime::load(name).map_err(|e| {
        fail(
            GbStatus::ErrorPolicy,
            format!(
                "policy {name:?} is not a built-in (native, explore, always:T1 … always:T12) \
                 nor a policy file: {e}"
            ),
        )
    })
}

/// One probe's contacts from C: one for each finger, in any order, held inline.
fn contacts_of(contacts: &[GbContact; GB_FINGERS]) -> Result<[Contact; GB_FINGERS], Failure> {
    let bad = |message: String| fail(GbStatus::ErrorContacts, message);
    let mut out = [Contact {
        finger: Finger::T,
        in_contact: false,
        position: Point::origin(),
        normal: Vector::zeros(),
        normal_force: 0.0,
    }; GB_FINGERS];
    let mut seen = [false; GB_FINGERS];
    for (i, (c, out)) in contacts.iter().zip(&mut out).enumerate() {
        let finger = u8::try_from(c.finger)
            .ok()
            .and_then(Finger::from_id)
            .ok_or_else(|| {
                bad(format!(
                    "contacts[{i}].finger is {}: not a finger (GB_FINGER_T = 0, GB_FINGER_F1 = 1, \
                     GB_FINGER_F2 = 2)",
                    c.finger
                ))
            })?;
        if std::mem::replace(&mut seen[finger.index()], true) {
            return Err(bad(format!(
                "contacts[{i}]: finger {} is listed twice (a probe has one contact for each \
                 finger T, 1, 2)",
                runtime::wire::finger_name(finger)
            )));
        }
        let [x, y, z] = c.position;
        let [nx, ny, nz] = c.normal;
        *out = Contact {
            finger,
            in_contact: c.in_contact,
            position: Point::new(x, y, z),
            normal: Vector::new(nx, ny, nz),
            normal_force: c.normal_force,
        };
    }
    Ok(out)
}

/// Makes a run time for `policy` and stores it in `*out` (NULL there on failure); free it with
/// `gb_runtime_free`.
///
/// `policy` is a NUL-terminated UTF-8 string: a built-in policy by name — "native" (one
/// controller at random, to convergence), "explore" (the exploration policy), "always:T1",
/// "always:T2", "always:12", "always:T12" — or the path of a policy.json, run greedily in its
/// Q-table with its fallbacks counted, with the controller settings it states (the
/// controllers' defaults when it states none; a built-in runs with the defaults).
///
/// Returns `GB_STATUS_OK`; `GB_STATUS_ERROR_NULL` when `policy` or `out` is NULL;
/// `GB_STATUS_ERROR_ARGUMENT` when `policy` is not UTF-8; `GB_STATUS_ERROR_POLICY` when it is
/// neither a built-in nor a readable, valid policy file (the message names the file and what is
/// wrong).
///
/// # Safety
/// `policy` is NULL or a NUL-terminated string; `out` is NULL or points to a writable
/// `GbRuntime *`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_runtime_new(
    policy: *const c_char,
    out: *mut *mut GbRuntime,
) -> GbStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let out = unsafe { valid_mut(out, "out")? };
        *out = std::ptr::null_mut();
        // SAFETY: not NULL (valid checks), NUL-terminated by the caller's contract.
        let policy = unsafe { CStr::from_ptr(valid(policy, "policy")?) };
        let runtime = runtime_for(policy)?;
        *out = Box::into_raw(Box::new(GbRuntime {
            runtime,
            trial_id: 0,
        }));
        Ok(())
    })
}

/// Frees a run time made by `gb_runtime_new` (a trial still running is abandoned). NULL is
/// ignored.
///
/// # Safety
/// `runtime` is NULL or a handle from `gb_runtime_new` not freed yet; it is not used after.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_runtime_free(runtime: *mut GbRuntime) {
    guarded(|| {
        if !runtime.is_null() {
            // SAFETY: made by Box::into_raw in gb_runtime_new, freed once (caller's contract).
            drop(unsafe { Box::from_raw(runtime) });
        }
        Ok(())
    });
}

/// Begins trial `trial_id` and writes its first controller and events into `*out`: STARTED,
/// then ACTIVATED at probe 0 (publish both). A trial still running is abandoned.
///
/// `seed` is the session's seed (as `graspbag simulate --seed`): the trial's seed is derived
/// from it and `trial_id` as the simulator derives it, so a policy whose first controller is
/// random ("native", a policy file's "random") chooses what it chose in simulation.
/// `first_controller` is a `GbContactSet`: `GB_CONTACT_SET_NONE` lets the policy choose; any
/// other imposes that controller (an operator, a test).
///
/// Returns `GB_STATUS_OK`; `GB_STATUS_ERROR_NULL` when `runtime` or `out` is NULL;
/// `GB_STATUS_ERROR_ARGUMENT` when `first_controller` is no `GbContactSet`. Allocates nothing on
/// success.
///
/// # Safety
/// `runtime` is NULL or a live handle; `out` is NULL or points to a writable `GbBegun`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_runtime_begin(
    runtime: *mut GbRuntime,
    trial_id: u32,
    seed: u64,
    first_controller: u32,
    out: *mut GbBegun,
) -> GbStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let hand = unsafe { valid_mut(runtime, "runtime")? };
        // SAFETY: the caller's contract.
        let out = unsafe { valid_mut(out, "out")? };
        let first = contact_set_of(first_controller).map_err(|()| {
            fail(
                GbStatus::ErrorArgument,
                format!(
                    "first_controller is {first_controller}: not a GbContactSet \
                     (GB_CONTACT_SET_NONE = 0 lets the policy choose; T1 = 1, T2 = 2, F12 = 3, \
                     T12 = 4)"
                ),
            )
        })?;
        let context = TrialContext::in_session(seed, trial_id);
        let begun = hand.runtime.begin(trial_id, context.seed, first);
        hand.trial_id = trial_id;
        let mut events = [GbEvent::NONE; GB_MAX_EVENTS];
        for (slot, event) in events.iter_mut().zip(begun.events.iter()) {
            *slot = GbEvent::of(event, trial_id);
        }
        *out = GbBegun {
            trial_id,
            contact_set: begun.contact_set.into(),
            n_events: begun.events.len() as u32,
            events,
        };
        Ok(())
    })
}

/// Takes the running trial's next probe — `contacts`, `n_contacts` = 3 measured contacts, one
/// for each finger T, 1, 2 in any order (a finger out of contact has `in_contact` false) — and
/// writes into `*out` what the hand does next: ε, ε̇ and convergence of the active controller,
/// the policy's action, the contact set for the next probe, the fingertip displacements to
/// command, and the events to publish (CONVERGED at this probe, ACTIVATED at the next after a
/// switch). When `out->end_reason` is not `GB_END_REASON_NONE` the trial ended at this probe:
/// call `gb_runtime_finish`.
///
/// Returns `GB_STATUS_OK`; `GB_STATUS_ERROR_NULL` when a pointer is NULL;
/// `GB_STATUS_ERROR_CONTACTS` when `n_contacts` is not 3, a finger is no `GbFinger` or is listed
/// twice; `GB_STATUS_ERROR_NO_TRIAL` before `gb_runtime_begin` (or after `gb_runtime_finish`);
/// `GB_STATUS_ERROR_TRIAL_ENDED` after the step that ended the trial. Allocates nothing on
/// success.
///
/// # Safety
/// `runtime` is NULL or a live handle; `contacts` is NULL or points to `n_contacts` readable
/// `GbContact`s when `n_contacts` is 3 (it is not read otherwise); `out` is NULL or points to
/// a writable `GbStep`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_runtime_step(
    runtime: *mut GbRuntime,
    contacts: *const GbContact,
    n_contacts: usize,
    out: *mut GbStep,
) -> GbStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let hand = unsafe { valid_mut(runtime, "runtime")? };
        // SAFETY: the caller's contract.
        let out = unsafe { valid_mut(out, "out")? };
        if n_contacts != GB_FINGERS {
            return Err(fail(
                GbStatus::ErrorContacts,
                format!(
                    "n_contacts is {n_contacts}: a probe has one contact for each finger T, 1, 2 \
                     (in any order)"
                ),
            ));
        }
        // SAFETY: the caller's contract: `contacts` points to n_contacts = 3 readable contacts.
        let contacts = unsafe { valid(contacts.cast::<[GbContact; GB_FINGERS]>(), "contacts")? };
        let contacts = contacts_of(contacts)?;
        let step = hand.runtime.step(&contacts)?;
        let trial_id = hand.trial_id;
        let mut commands = GbStep::default().commands;
        for (slot, command) in commands.iter_mut().zip(step.commands.iter()) {
            let d = command.displacement;
            *slot = GbCommand {
                finger: command.finger.into(),
                displacement: [d.x, d.y, d.z],
            };
        }
        let mut events = [GbEvent::NONE; GB_MAX_EVENTS];
        for (slot, event) in events.iter_mut().zip(step.events.iter()) {
            *slot = GbEvent::of(event, trial_id);
        }
        let observation = step.observation;
        *out = GbStep {
            trial_id,
            probe_index: observation.probe_index,
            active_set: observation.contact_set.into(),
            epsilon: observation.epsilon,
            epsilon_dot: observation.epsilon_dot,
            converged: observation.converged,
            action: match step.action {
                None => GbAction::None,
                Some(Action::Keep) => GbAction::Keep,
                Some(Action::Switch(_)) => GbAction::Switch,
                Some(Action::Terminate) => GbAction::Terminate,
            },
            contact_set: step.contact_set.into(),
            n_commands: step.commands.len() as u32,
            commands,
            n_events: step.events.len() as u32,
            events,
            end_reason: step.end.map_or(GbEndReason::None, GbEndReason::from),
        };
        Ok(())
    })
}

/// Finishes the trial after the step that ended it: writes the event ENDED into `*out` (publish
/// it) — the end reason, the last probe, μ0 and score of the measured contacts of the active
/// set at the last probe — and tells the policy the outcome. The next call is
/// `gb_runtime_begin`. May allocate (μ0 is a conic program, solved once per trial).
///
/// Returns `GB_STATUS_OK`; `GB_STATUS_ERROR_NULL` when a pointer is NULL;
/// `GB_STATUS_ERROR_NO_TRIAL` when no trial has begun; `GB_STATUS_ERROR_TRIAL_NOT_ENDED` while
/// the trial still takes probes.
///
/// # Safety
/// `runtime` is NULL or a live handle; `out` is NULL or points to a writable `GbEvent`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_runtime_finish(runtime: *mut GbRuntime, out: *mut GbEvent) -> GbStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let hand = unsafe { valid_mut(runtime, "runtime")? };
        // SAFETY: the caller's contract.
        let out = unsafe { valid_mut(out, "out")? };
        let outcome = hand.runtime.finish(None)?;
        *out = GbEvent::of(&Runtime::<RuntimePolicy>::ended(&outcome), outcome.trial_id);
        Ok(())
    })
}

/// Writes into `*out` the number of fallbacks a policy file's policy has taken since the run
/// time was made (decisions at states its Q-table lacks); 0 for a built-in.
///
/// Returns `GB_STATUS_OK`, or `GB_STATUS_ERROR_NULL` when a pointer is NULL.
///
/// # Safety
/// `runtime` is NULL or a live handle; `out` is NULL or points to a writable `uint64_t`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_runtime_fallbacks(
    runtime: *const GbRuntime,
    out: *mut u64,
) -> GbStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let hand = unsafe { valid(runtime, "runtime")? };
        // SAFETY: the caller's contract.
        let out = unsafe { valid_mut(out, "out")? };
        *out = hand.runtime.policy().fallbacks().total();
        Ok(())
    })
}

/// The message of the last call on this thread that failed ("" when none has): what went
/// wrong, naming the argument, the file or the trial. The string belongs to the library and
/// stays valid until the next failing call on this thread; copy it to keep it.
#[unsafe(no_mangle)]
pub extern "C" fn gb_last_error() -> *const c_char {
    LAST_ERROR.with(|last| last.borrow().as_ptr())
}

/// The name of a `GbContactSet` as the messages write it ("T1", "T2", "12", "T12"), or NULL for
/// `GB_CONTACT_SET_NONE` and any other value. A static string.
#[unsafe(no_mangle)]
pub extern "C" fn gb_contact_set_name(contact_set: u32) -> *const c_char {
    match contact_set_of(contact_set) {
        Ok(Some(set)) => match set {
            ContactSet::T1 => c"T1",
            ContactSet::T2 => c"T2",
            ContactSet::F12 => c"12",
            ContactSet::T12 => c"T12",
        }
        .as_ptr(),
        _ => std::ptr::null(),
    }
}

/// The name of a `GbEndReason` as TrialEvent.end_reason writes it ("terminated",
/// "probe_limit", "aborted"), or NULL for `GB_END_REASON_NONE` and any other value. A static
/// string.
#[unsafe(no_mangle)]
pub extern "C" fn gb_end_reason_name(end_reason: u32) -> *const c_char {
    match end_reason {
        1 => c"terminated".as_ptr(),
        2 => c"probe_limit".as_ptr(),
        3 => c"aborted".as_ptr(),
        _ => std::ptr::null(),
    }
}

/// The name of a `GbEventKind` as the messages write it ("STARTED", "ACTIVATED", "CONVERGED",
/// "ENDED"), or NULL for any other value. A static string.
#[unsafe(no_mangle)]
pub extern "C" fn gb_event_name(kind: u32) -> *const c_char {
    match kind {
        0 => c"STARTED".as_ptr(),
        1 => c"ACTIVATED".as_ptr(),
        2 => c"CONVERGED".as_ptr(),
        3 => c"ENDED".as_ptr(),
        _ => std::ptr::null(),
    }
}

/// The name of a `GbAction` ("none", "keep", "switch", "terminate"), or NULL for any other
/// value. A static string.
#[unsafe(no_mangle)]
pub extern "C" fn gb_action_name(action: u32) -> *const c_char {
    match action {
        0 => c"none".as_ptr(),
        1 => c"keep".as_ptr(),
        2 => c"switch".as_ptr(),
        3 => c"terminate".as_ptr(),
        _ => std::ptr::null(),
    }
}

/// A hand of kinematic chains, turning the run time's commanded fingertip displacements into
/// joint targets (docs/world.md "Joint targets"). Opaque; made by `gb_hand_new`, freed by
/// `gb_hand_free`; use it from one thread at a time.
#[derive(Debug)]
pub struct GbHand {
    follower: hand::Follower,
}

/// One finger's joint target, from `gb_hand_joint_targets`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GbJointTarget {
    /// Which finger.
    pub finger: GbFinger,
    /// The number of `joints`: the finger's chain's.
    pub n_joints: u32,
    /// The joint positions (radians; metres for a prismatic joint), palm first, within their
    /// limits.
    pub joints: [f64; GB_MAX_FINGER_JOINTS],
    /// Whether the commanded fingertip was out of the finger's reach: `joints` are then the
    /// nearest configuration it reaches.
    pub clamped: bool,
    /// How far (metres) the fingertip at `joints` stays from the commanded one.
    pub error: f64,
}

/// The joint targets of one step's commands, from `gb_hand_joint_targets`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GbJointTargets {
    /// The number of `targets`: one per command whose finger's contact is finite.
    pub n_targets: u32,
    /// In the step's command order.
    pub targets: [GbJointTarget; GB_MAX_COMMANDS],
}

impl Default for GbJointTargets {
    fn default() -> GbJointTargets {
        GbJointTargets {
            n_targets: 0,
            targets: [GbJointTarget {
                finger: GbFinger::T,
                n_joints: 0,
                joints: [f64::NAN; GB_MAX_FINGER_JOINTS],
                clamped: false,
                error: f64::NAN,
            }; GB_MAX_COMMANDS],
        }
    }
}

/// Makes the hand described by the JSON file at `description` — a world document
/// (docs/world.md) with a hand of kinematic chains, or its `hand` object alone, the URDF read
/// relative to the file — and stores it in `*out` (NULL there on failure); free it with
/// `gb_hand_free`.
///
/// Returns `GB_STATUS_OK`; `GB_STATUS_ERROR_NULL` when a pointer is NULL;
/// `GB_STATUS_ERROR_ARGUMENT` when `description` is not UTF-8; `GB_STATUS_ERROR_HAND` when the
/// file does not describe a hand, or a finger has more than `GB_MAX_FINGER_JOINTS` joints.
///
/// # Safety
/// `description` is NULL or a NUL-terminated string; `out` is NULL or points to a writable
/// `GbHand *`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_hand_new(
    description: *const c_char,
    out: *mut *mut GbHand,
) -> GbStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let out = unsafe { valid_mut(out, "out")? };
        *out = std::ptr::null_mut();
        // SAFETY: not NULL (valid checks), NUL-terminated by the caller's contract.
        let description = unsafe { CStr::from_ptr(valid(description, "description")?) };
        let path = description.to_str().map_err(|_| {
            fail(
                GbStatus::ErrorArgument,
                format!("description {description:?}: not UTF-8"),
            )
        })?;
        let hand_error = |e: hand::HandError| fail(GbStatus::ErrorHand, e.to_string());
        let hand = hand::HandDescription::load(std::path::Path::new(path))
            .and_then(|d| hand::Hand::new(&d))
            .map_err(hand_error)?;
        for finger in Finger::ALL {
            let n = hand.joints(finger).len();
            if n > GB_MAX_FINGER_JOINTS {
                return Err(fail(
                    GbStatus::ErrorHand,
                    format!(
                        "{path}: finger {} has {n} joints (a GbHand takes at most \
                         {GB_MAX_FINGER_JOINTS})",
                        runtime::wire::finger_name(finger)
                    ),
                ));
            }
        }
        *out = Box::into_raw(Box::new(GbHand {
            follower: hand::Follower::new(hand),
        }));
        Ok(())
    })
}

/// Frees a hand made by `gb_hand_new`. NULL is ignored.
///
/// # Safety
/// `hand` is NULL or a handle from `gb_hand_new` not freed yet; it is not used after.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_hand_free(hand: *mut GbHand) {
    if !hand.is_null() {
        // SAFETY: made by Box::into_raw in gb_hand_new, not freed yet (the caller's contract).
        drop(unsafe { Box::from_raw(hand) });
    }
}

/// The number of joints of `finger` (a `GbFinger` value) in `hand`, or 0 when either is not
/// one; `gb_hand_joint_name` names them.
///
/// # Safety
/// `hand` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_hand_n_joints(hand: *const GbHand, finger: u32) -> u32 {
    // SAFETY: the caller's contract.
    let Ok(hand) = (unsafe { valid(hand, "hand") }) else {
        return 0;
    };
    u8::try_from(finger)
        .ok()
        .and_then(Finger::from_id)
        .map_or(0, |f| hand.follower.hand().joints(f).len() as u32)
}

/// A new trial: its first targets are placed from the middle of the joint ranges, later ones
/// reached from the last targets (or the joints last reported).
///
/// # Safety
/// `hand` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_hand_begin(hand: *mut GbHand) -> GbStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        unsafe { valid_mut(hand, "hand")? }.follower.begin();
        Ok(())
    })
}

/// Reports the hand's measured joints: `n_joints` positions, finger T's then 1's then 2's, each
/// palm first (`gb_hand_n_joints` of each). The next targets are reached from them.
///
/// Returns `GB_STATUS_OK`; `GB_STATUS_ERROR_NULL` when a pointer is NULL;
/// `GB_STATUS_ERROR_HAND` when `n_joints` is not the hand's number of joints.
///
/// # Safety
/// `hand` is NULL or a live handle; `joints` is NULL or points to `n_joints` readable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_hand_report(
    hand: *mut GbHand,
    joints: *const f64,
    n_joints: usize,
) -> GbStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let hand = unsafe { valid_mut(hand, "hand")? };
        let counts = Finger::ALL.map(|f| hand.follower.hand().joints(f).len());
        let total: usize = counts.iter().sum();
        if n_joints != total {
            return Err(fail(
                GbStatus::ErrorHand,
                format!(
                    "n_joints is {n_joints}: the hand has {total} joints ({counts:?} by finger)"
                ),
            ));
        }
        // SAFETY: not NULL (valid checks), n_joints readable doubles by the caller's contract.
        let all = unsafe { std::slice::from_raw_parts(valid(joints, "joints")?, n_joints) };
        let mut rest = all;
        let per_finger = counts.map(|n| {
            let (mine, after) = rest.split_at(n);
            rest = after;
            mine.to_vec()
        });
        hand.follower
            .report(per_finger)
            .map_err(|e| fail(GbStatus::ErrorHand, e.to_string()))
    })
}

/// The joint targets of `step`'s commands (from `gb_runtime_step`), from the same probe's
/// `contacts` (3, one per finger, as given to `gb_runtime_step`): for each command, the joints
/// that put the finger's fingertip at its measured contact, out by the fingertip radius along
/// the normal, plus the displacement, reached from the finger's last targets; marked clamped
/// when out of reach. A command whose finger's contact is not finite gets no target. The
/// fingers are then taken to be at their targets. Allocates (inverse kinematics).
///
/// Returns `GB_STATUS_OK`; `GB_STATUS_ERROR_NULL` when a pointer is NULL;
/// `GB_STATUS_ERROR_CONTACTS` when the contacts are not one for each finger T, 1, 2;
/// `GB_STATUS_ERROR_ARGUMENT` when `step->n_commands` is more than `GB_MAX_COMMANDS`.
///
/// # Safety
/// `hand` is NULL or a live handle; `contacts` is NULL or points to `n_contacts` readable
/// `GbContact`s when `n_contacts` is 3; `step` is NULL or points to a readable `GbStep`; `out`
/// is NULL or points to a writable `GbJointTargets`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn gb_hand_joint_targets(
    hand: *mut GbHand,
    contacts: *const GbContact,
    n_contacts: usize,
    step: *const GbStep,
    out: *mut GbJointTargets,
) -> GbStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let hand = unsafe { valid_mut(hand, "hand")? };
        // SAFETY: the caller's contract.
        let step = unsafe { valid(step, "step")? };
        // SAFETY: the caller's contract.
        let out = unsafe { valid_mut(out, "out")? };
        if n_contacts != GB_FINGERS {
            return Err(fail(
                GbStatus::ErrorContacts,
                format!("n_contacts is {n_contacts}: a probe has one contact for each finger"),
            ));
        }
        // SAFETY: the caller's contract: `contacts` points to n_contacts = 3 readable contacts.
        let contacts = unsafe { valid(contacts.cast::<[GbContact; GB_FINGERS]>(), "contacts")? };
        let contacts = contacts_of(contacts)?;
        let n = step.n_commands as usize;
        let commands = step.commands.get(..n).ok_or_else(|| {
            fail(
                GbStatus::ErrorArgument,
                format!("step->n_commands is {n}: at most {GB_MAX_COMMANDS}"),
            )
        })?;
        let commands = commands
            .iter()
            .enumerate()
            .map(|(i, c)| {
                // SAFETY: GbFinger is repr(C), a C int: read as one, so that a value C wrote is
                // checked rather than assumed to be a GbFinger.
                let raw = unsafe { std::ptr::addr_of!(c.finger).cast::<u32>().read() };
                let finger = u8::try_from(raw)
                    .ok()
                    .and_then(Finger::from_id)
                    .ok_or_else(|| {
                        fail(
                            GbStatus::ErrorArgument,
                            format!("step->commands[{i}].finger is {raw}: not a finger"),
                        )
                    })?;
                Ok(grasp::controller::Displacement {
                    finger,
                    displacement: Vector::from(c.displacement),
                })
            })
            .collect::<Result<Vec<_>, Failure>>()?;
        let mut targets = GbJointTargets::default();
        let found = hand.follower.targets(&contacts, &commands);
        for (slot, t) in targets.targets.iter_mut().zip(&found) {
            let mut joints = [f64::NAN; GB_MAX_FINGER_JOINTS];
            joints[..t.joints.len()].copy_from_slice(&t.joints);
            *slot = GbJointTarget {
                finger: t.finger.into(),
                n_joints: t.joints.len() as u32,
                joints,
                clamped: t.clamped,
                error: t.error,
            };
        }
        targets.n_targets = found.len() as u32;
        *out = targets;
        Ok(())
    })
}

#[cfg(test)]
mod tests;
