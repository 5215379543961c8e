//! # graspbag_runtime — graspbag's runtime as a Python module
//!
//! The trial loop of `runtime::trial::Runtime` for rclpy nodes and notebooks: a policy (a
//! built-in by name or a policy.json), then per trial `begin` and one `step` per probe with
//! every finger's measured contacts. The values in and out are those of `graspbag drive`'s JSON
//! lines (`runtime::wire`), converted from the very serde types: a `step` returns the dict that
//! drive prints for the probe, a `begin` the dict of a begin line. Bad input raises
//! `ValueError` (`OSError` for a policy file that cannot be read), a call out of order
//! `RuntimeError`; nothing crashes the interpreter.
//!
//! ```python
//! import graspbag_runtime
//! hand = graspbag_runtime.Runtime("explore", seed=11)
//! begun = hand.begin(0)            # {"trial_id": 0, "first_controller": "T12", "events": [...]}
//! reply = hand.step(contacts)      # contacts: [{"finger": "T", "in_contact": True, ...}, ...]
//! reply["action"], reply["commands"], reply["events"]
//! ```
//!
//! `Hand` turns a step's commands into joint targets for a hand of kinematic chains (a world
//! document or its `hand` object), as `graspbag drive --world` does.
//!
//! The stubs are graspbag_runtime.pyi beside this crate; bindings/python/README.md tells how a
//! lab wires its hand.

use std::fmt::Display;

use grasp::contact::{Contact, ContactSet, Finger};
use grasp::controller::Displacement;
use grasp::trial::MAX_PROBES;
use pyo3::exceptions::{PyOSError, PyOverflowError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use runtime::trial::{Runtime as TrialLoop, RuntimePolicy};
use runtime::wire::{self, Begin, MAX_CONTACTS, WireContact};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Where the runtime is in its trials (the errors of a call out of order name it).
#[derive(Debug, Clone, Copy)]
enum Trial {
    /// None was begun yet.
    None,
    /// Trial `trial_id` takes probes.
    Running { trial_id: u32 },
    /// Trial `trial_id` ended at `probe_index`.
    Ended { trial_id: u32, probe_index: u32 },
}

/// A grasp policy on the hand, one trial at a time (module docs).
#[pyclass(module = "graspbag_runtime", name = "Runtime")]
struct Runtime {
    runtime: TrialLoop<RuntimePolicy>,
    policy: String,
    seed: u64,
    trial: Trial,
}

fn value_error(what: impl Display) -> PyErr {
    PyValueError::new_err(what.to_string())
}

/// A non-negative integer of type `T`: a negative or too large one is a `ValueError` (not
/// Python's `OverflowError`), anything but an integer a `TypeError` that names the argument.
struct Uint<T>(T);

impl<'a, 'py, T> FromPyObject<'a, 'py> for Uint<T>
where
    T: TryFrom<u64> + Bounded,
{
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let out_of_range = || {
            value_error(format!(
                "{} is not an integer in 0..={}",
                obj.to_owned(),
                T::MAX
            ))
        };
        let value: u64 = obj.extract().map_err(|e: PyErr| {
            if e.is_instance_of::<PyOverflowError>(obj.py()) {
                out_of_range()
            } else {
                e
            }
        })?;
        T::try_from(value).map(Uint).map_err(|_| out_of_range())
    }
}

/// The largest value of an unsigned integer type, for messages.
trait Bounded {
    const MAX: u64;
}

impl Bounded for u32 {
    const MAX: u64 = u32::MAX as u64;
}

impl Bounded for u64 {
    const MAX: u64 = u64::MAX;
}

/// `obj` as a `T`, or a `ValueError` naming the argument `what` and where in it serde gave up
/// ("contacts[1].normal: invalid length 2, expected an array of length 3").
fn from_py<T: DeserializeOwned>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<T> {
    let mut de = pythonize::Depythonizer::from_object(obj);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let at = match path.as_str() {
            "." => String::new(),
            p if p.starts_with('[') => p.to_owned(),
            p => format!(".{p}"),
        };
        value_error(format!("{what}{at}: {}", e.inner()))
    })
}

/// A probe's contacts from Python: a list of at most [`MAX_CONTACTS`] dicts of `runtime::wire`'s
/// shape.
fn contacts_of(contacts: &Bound<'_, PyAny>) -> PyResult<Vec<Contact>> {
    let n = contacts
        .len()
        .map_err(|_| value_error("contacts: expected a list of every finger's contact (dicts)"))?;
    if n > MAX_CONTACTS {
        return Err(value_error(format!(
            "contacts: {n} contacts, more than {MAX_CONTACTS}"
        )));
    }
    let wire: Vec<WireContact> = from_py(contacts, "contacts")?;
    Ok(wire.into_iter().map(Contact::from).collect())
}

/// `value` as the Python value of its JSON: dicts, lists, str, int, float, bool and None, as
/// `json.loads` of drive's line would give.
fn to_py<'py>(py: Python<'py>, value: &impl Serialize) -> PyResult<Bound<'py, PyAny>> {
    let json = serde_json::to_value(value).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    pythonize::pythonize(py, &json).map_err(PyErr::from)
}

#[pymethods]
impl Runtime {
    /// The runtime of `policy` ("native", "explore", "always:T12", "builtin:NAME", or the path
    /// of a policy.json, run with the file's controller settings); `seed` is the session seed
    /// of trials begun without one.
    #[new]
    #[pyo3(signature = (policy, seed = Uint(0)), text_signature = "(policy, seed=0)")]
    fn new(policy: &str, seed: Uint<u64>) -> PyResult<Runtime> {
        let runtime = TrialLoop::load(policy).map_err(|e| match e {
            runtime::Error::Io { .. } => PyOSError::new_err(e.to_string()),
            e => value_error(e),
        })?;
        Ok(Runtime {
            runtime,
            policy: policy.to_owned(),
            seed: seed.0,
            trial: Trial::None,
        })
    }

    /// Begins trial `trial_id` (a trial still running is abandoned): `seed` is the session's
    /// seed (default: the runtime's), `first_controller` imposes the first controller, `object`
    /// (a dict: an ObjectDescription) goes into STARTED. Returns {"trial_id",
    /// "first_controller", "events": [STARTED, ACTIVATED]}.
    #[pyo3(signature = (trial_id, seed = None, first_controller = None, object = None))]
    fn begin<'py>(
        &mut self,
        py: Python<'py>,
        trial_id: Uint<u32>,
        seed: Option<Uint<u64>>,
        first_controller: Option<&Bound<'py, PyAny>>,
        object: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let first_controller: Option<ContactSet> = first_controller
            .map(|c| from_py(c, "first_controller"))
            .transpose()?;
        let object: Option<serde_json::Value> = object.map(|o| from_py(o, "object")).transpose()?;
        let begin = Begin {
            trial_id: trial_id.0,
            object,
            seed: seed.map(|s| s.0),
            first_controller,
        };
        let reply = wire::begin(&mut self.runtime, begin, self.seed);
        self.trial = Trial::Running {
            trial_id: trial_id.0,
        };
        to_py(py, &reply)
    }

    /// The next probe of the running trial: `contacts`, every finger's measured contact, each
    /// a dict {"finger": "T"|"1"|"2", "in_contact": bool, "position": [x, y, z], "normal":
    /// [x, y, z], "normal_force": f} (metres, hand frame). Returns the dict drive prints for a
    /// probe; the probe that ends the trial carries ENDED.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        contacts: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let trial_id = match self.trial {
            Trial::Running { trial_id } => trial_id,
            Trial::None => return Err(PyRuntimeError::new_err("no trial has begun")),
            Trial::Ended {
                trial_id,
                probe_index,
            } => {
                return Err(PyRuntimeError::new_err(format!(
                    "trial {trial_id} ended at probe {probe_index}: begin the next trial"
                )));
            }
        };
        let contacts = contacts_of(contacts)?;
        let reply = wire::step(&mut self.runtime, trial_id, &contacts)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        if reply.events.iter().any(|e| e.event == "ENDED") {
            self.trial = Trial::Ended {
                trial_id,
                probe_index: reply.probe_index,
            };
        }
        to_py(py, &reply)
    }

    /// The policy's fallbacks so far (a learned policy's; 0 for the built-ins), as in every
    /// step's "fallbacks".
    #[getter]
    fn fallbacks(&self) -> u64 {
        self.runtime.policy().fallbacks().total()
    }

    /// The policy as given.
    #[getter]
    fn policy(&self) -> &str {
        &self.policy
    }

    /// The session seed of trials begun without one.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// The running trial, or None.
    #[getter]
    fn trial_id(&self) -> Option<u32> {
        match self.trial {
            Trial::Running { trial_id } => Some(trial_id),
            _ => None,
        }
    }

    /// The controller settings it runs with (δ, ℓ, gains, curvature prior), as in a policy
    /// file's "controller".
    #[getter]
    fn controller_settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, self.runtime.settings())
    }

    fn __repr__(&self) -> String {
        format!("Runtime({:?}, seed={})", self.policy, self.seed)
    }
}

/// A hand of kinematic chains: joint targets for the runtime's commanded fingertip
/// displacements (docs/world.md "Joint targets").
#[pyclass(module = "graspbag_runtime", name = "Hand")]
struct Hand {
    follower: hand::Follower,
    description: String,
}

/// A finger by its wire name ("T", "1", "2").
fn finger_named(name: &str, what: &str) -> PyResult<Finger> {
    Finger::ALL
        .into_iter()
        .find(|f| wire::finger_name(*f) == name)
        .ok_or_else(|| {
            value_error(format!(
                "{what}: {name:?} is not a finger (\"T\", \"1\", \"2\")"
            ))
        })
}

#[pymethods]
impl Hand {
    /// The hand described by the JSON file `description`: a world document with a hand of
    /// kinematic chains, or its `hand` object alone (the URDF read relative to the file).
    #[new]
    fn new(description: &str) -> PyResult<Hand> {
        let hand = hand::HandDescription::load(std::path::Path::new(description))
            .and_then(|d| hand::Hand::new(&d))
            .map_err(|e| match e {
                hand::HandError::Io { .. } => PyOSError::new_err(e.to_string()),
                e => value_error(e),
            })?;
        Ok(Hand {
            follower: hand::Follower::new(hand),
            description: description.to_owned(),
        })
    }

    /// A new trial: its first targets are placed from the middle of the joint ranges, later
    /// ones reached from the last targets (or the joints last reported).
    fn begin(&mut self) {
        self.follower.begin();
    }

    /// Reports the hand's measured joints, {"T": [...], "1": [...], "2": [...]} (radians, palm
    /// first, as `joint_names`): the next targets are reached from them.
    fn report(&mut self, joints: &Bound<'_, PyAny>) -> PyResult<()> {
        let given: std::collections::BTreeMap<String, Vec<f64>> = from_py(joints, "joints")?;
        let mut per_finger: [Option<Vec<f64>>; 3] = Default::default();
        for (name, values) in given {
            per_finger[finger_named(&name, "joints")?.index()] = Some(values);
        }
        let [Some(t), Some(f1), Some(f2)] = per_finger else {
            return Err(value_error("joints: every finger's (\"T\", \"1\", \"2\")"));
        };
        self.follower.report([t, f1, f2]).map_err(value_error)
    }

    /// The joint targets of a step's `commands` (its "commands", {finger: [dx, dy, dz]}) from
    /// the same probe's `contacts` (as given to `Runtime.step`): {finger: {"joints": [...],
    /// "clamped": bool, "error": metres}}, as `graspbag drive --world` adds to each probe's
    /// answer. A command whose finger has no finite contact gets none.
    fn joint_targets<'py>(
        &mut self,
        py: Python<'py>,
        contacts: &Bound<'py, PyAny>,
        commands: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let contacts = contacts_of(contacts)?;
        let given: std::collections::BTreeMap<String, [f64; 3]> = from_py(commands, "commands")?;
        let commands = given
            .into_iter()
            .map(|(name, d)| {
                Ok(Displacement {
                    finger: finger_named(&name, "commands")?,
                    displacement: grasp::math::Vector::from(d),
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        let targets: std::collections::BTreeMap<&str, serde_json::Value> = self
            .follower
            .targets(&contacts, &commands)
            .into_iter()
            .map(|t| (wire::finger_name(t.finger), t.to_json()))
            .collect();
        to_py(py, &targets)
    }

    /// Each finger's joint names, palm first: {"T": [...], "1": [...], "2": [...]}.
    #[getter]
    fn joint_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let hand = self.follower.hand();
        let names: std::collections::BTreeMap<&str, Vec<&str>> = Finger::ALL
            .iter()
            .map(|&f| {
                (
                    wire::finger_name(f),
                    hand.joints(f).iter().map(|j| j.name.as_str()).collect(),
                )
            })
            .collect();
        to_py(py, &names)
    }

    fn __repr__(&self) -> String {
        format!("Hand({:?})", self.description)
    }
}

/// graspbag's runtime: a grasp policy on the hand, one trial at a time (see `Runtime`), and
/// the joint targets of a hand of kinematic chains (see `Hand`).
#[pymodule]
fn graspbag_runtime(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Runtime>()?;
    m.add_class::<Hand>()?;
    m.add("TRIAL_TOPIC", wire::TRIAL_TOPIC)?;
    m.add("CONTROLLER_TOPIC", wire::CONTROLLER_TOPIC)?;
    m.add("MAX_PROBES", MAX_PROBES)?;
    m.add("MAX_CONTACTS", MAX_CONTACTS)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
