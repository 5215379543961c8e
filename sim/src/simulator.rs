//! The simulator: seeded trial streams, the probing supervisor and the trial loop of docs/design.md
//! §2a.

use grasp::contact::{Contact, ContactPoint, ContactSet, Finger};
use grasp::controller::{Controller, Displacement};
use grasp::log::legal;
use grasp::math::{Real, Vector};
use grasp::trial::{
    Action, EndReason, Environment, MAX_PROBES, ObjectFamily, Observation, Outcome, Policy, Step,
    TrialContext, TrialRecord, TrialSpec,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::error::SimError;
use crate::object::Object;
use crate::settings::SimSettings;

/// The independent random streams of one trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// The object's family, when the trial spec leaves it open.
    Family = 1,
    /// The object's dimensions and pose, and the initial fingertip directions.
    Object = 2,
    /// Tactile noise and the supervisor's settled loads.
    Noise = 3,
    /// The policy's seed ([`TrialContext::seed`]).
    Policy = 4,
    /// The noise of re-probed continuations (mixed with the probe and the action).
    Reprobe = 5,
}

fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The seed of stream `stream` of trial `trial` of the stream seeded `seed`: a hash of the
/// three, so that each trial's draws are a pure function of (seed, trial), independent of the
/// order in which trials run and of the thread that runs them.
pub fn stream_seed(seed: u64, trial: u32, stream: Stream) -> u64 {
    splitmix(splitmix(splitmix(seed) ^ u64::from(trial)) ^ stream as u64)
}

/// The state of the world during a trial: the object and each fingertip's direction (radians,
/// polar angle about the grasp centre in the hand's working plane).
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The object.
    pub object: Object,
    /// The fingertip directions of T, 1, 2.
    pub angles: [Real; 3],
}

/// The kinematic simulator of a Stanford/JPL-like hand probing upright objects.
///
/// See the crate docs for the world it simulates.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulator {
    settings: SimSettings,
}

impl Simulator {
    /// A simulator with validated settings.
    pub fn new(settings: SimSettings) -> Result<Simulator, SimError> {
        settings.validate()?;
        Ok(Simulator { settings })
    }

    /// A simulator from the four JSON objects of a `graspbag` metadata record.
    pub fn from_json_objects(
        objects: &std::collections::BTreeMap<String, serde_json::Value>,
    ) -> Result<Simulator, SimError> {
        Simulator::new(SimSettings::from_json_objects(objects)?)
    }

    /// A simulator from an MCAP `graspbag` metadata record (values are JSON text).
    pub fn from_metadata_record(
        record: &std::collections::BTreeMap<String, String>,
    ) -> Result<Simulator, SimError> {
        Simulator::new(SimSettings::from_metadata_record(record)?)
    }

    /// The settings (write them as the recording's metadata record).
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    /// The seed of the trial stream.
    pub fn seed(&self) -> u64 {
        self.settings.simulator.seed
    }

    /// The context handed to the policy in trial `index`.
    pub fn trial_context(&self, index: u32) -> TrialContext {
        TrialContext {
            trial_id: index,
            seed: stream_seed(self.seed(), index, Stream::Policy),
        }
    }

    /// The family of trial `spec`: the spec's, or drawn uniformly from the trial's family stream.
    pub fn family(&self, spec: TrialSpec) -> ObjectFamily {
        spec.family.unwrap_or_else(|| {
            let mut rng =
                ChaCha8Rng::seed_from_u64(stream_seed(self.seed(), spec.index, Stream::Family));
            ObjectFamily::ALL[rng.random_range(0..ObjectFamily::ALL.len())]
        })
    }

    /// The object and initial fingertip directions of trial `spec`: a pure function of the seed,
    /// the index and the family.
    pub fn initial_scene(&self, spec: TrialSpec) -> Scene {
        let family = self.family(spec);
        let mut rng =
            ChaCha8Rng::seed_from_u64(stream_seed(self.seed(), spec.index, Stream::Object));
        let world = &self.settings.simulator;
        let hand = &self.settings.hand;
        let object = Object::sample(
            family,
            &world.objects,
            world.corner_rounding,
            hand.plane_z,
            &mut rng,
        );
        let fraction = hand.initial_arc_fraction.clamp(0.0, 1.0);
        let mut angles = hand.fingers.map(|ws| {
            let (centre, half) = ws.centre_half_width();
            let u: Real = rng.random_range(-1.0..1.0);
            centre + u * half * fraction
        });
        hand.limit_spread(&mut angles, [false; 3]);
        Scene { object, angles }
    }

    /// The true (noise-free) contact of `finger` in `scene`: position and outward normal.
    pub fn true_contact(&self, scene: &Scene, finger: Finger) -> ContactPoint {
        let (p, n) = scene
            .object
            .surface_at_angle(scene.angles[finger.index()], self.settings.hand.plane_z);
        ContactPoint::new(p, n)
    }

    /// One settled measurement of every finger: the supervisor's load, and the Brock-like
    /// noise on position and normal (see [`crate::settings::NoiseSettings`]).
    pub fn measure(&self, scene: &Scene, rng: &mut ChaCha8Rng) -> Vec<Contact> {
        let noise = &self.settings.noise;
        let sigma_n = noise.normal_sigma_deg.to_radians();
        Finger::ALL
            .iter()
            .map(|&finger| {
                let truth = self.true_contact(scene, finger);
                let mut g = || rng.sample::<Real, _>(StandardNormal);
                let position = truth.position + Vector::new(g(), g(), g()) * noise.position_sigma;
                let [t1, t2] = grasp::controller::tangent_basis(&truth.normal);
                let normal = (truth.normal + (t1 * g() + t2 * g()) * sigma_n).normalize();
                let [lo, hi] = noise.load_range;
                let normal_force = if hi > lo {
                    rng.random_range(lo..=hi)
                } else {
                    lo
                };
                Contact {
                    finger,
                    in_contact: true,
                    position,
                    normal,
                    normal_force,
                }
            })
            .collect()
    }

    /// Moves the commanded fingertips: each slides from its true position by the horizontal
    /// part of its displacement, its direction is clamped into its workspace (and the spread of
    /// fingers 1 and 2 limited), and it settles on the surface there. Fingers without a command
    /// stay put.
    pub fn apply(&self, scene: &mut Scene, command: &[Displacement]) {
        let mut moved = [false; 3];
        for d in command {
            moved[d.finger.index()] = true;
            let truth = self.true_contact(scene, d.finger);
            let target = truth.position + d.displacement;
            let phi = if target.x.hypot(target.y) > 1e-9
                && d.displacement.iter().all(|v| v.is_finite())
            {
                target.y.atan2(target.x)
            } else {
                scene.angles[d.finger.index()]
            };
            scene.angles[d.finger.index()] = self.settings.hand.workspace(d.finger).clamp(phi);
        }
        self.settings.hand.limit_spread(&mut scene.angles, moved);
    }

    /// μ0 and score of the true, noise-free contacts of `set` in `scene` (the final grasp):
    /// `(None, 0)` when μ0 is infinite, `(None, NaN)` when the solver failed.
    pub fn score(&self, scene: &Scene, set: ContactSet) -> (Option<Real>, Real) {
        let points: Vec<ContactPoint> = set
            .fingers()
            .iter()
            .map(|&f| self.true_contact(scene, f))
            .collect();
        match grasp::mu0::mu0(&points) {
            Ok(mu0) => (mu0, grasp::mu0::score(mu0)),
            Err(_) => (None, Real::NAN),
        }
    }

    /// Runs a trial from `scene` under `policy` (docs/design.md §2a), starting at probe `first_probe` with `controller` (a fresh one or one whose memory was
    /// rebuilt) and the latest measurement `latest` (None at a trial's start), appending to
    /// `steps`. Returns the outcome; the caller calls `end_trial`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run_from(
        &self,
        scene: &mut Scene,
        mut controller: Controller,
        first_probe: u32,
        mut latest: Option<Vec<Contact>>,
        noise: &mut ChaCha8Rng,
        policy: &mut dyn Policy,
        steps: &mut Vec<Step>,
        trial_id: u32,
    ) -> Outcome {
        let mut end_reason = EndReason::ProbeLimit;
        let mut probes = first_probe;
        for k in first_probe..MAX_PROBES {
            if let Some(latest) = &latest {
                let command = controller.command(latest);
                self.apply(scene, &command);
            }
            let contacts = self.measure(scene, noise);
            let report = controller.observe(&contacts);
            let set = controller.contact_set();
            let observation = Observation {
                probe_index: k,
                contact_set: set,
                epsilon: report.epsilon,
                epsilon_dot: report.epsilon_dot,
                converged: report.converged,
            };
            probes = k + 1;
            let action = if k + 1 == MAX_PROBES {
                None
            } else {
                // An illegal Terminate (not at a converged probe) is taken as Keep, and
                // recorded as what happened.
                Some(legal(policy.act(&observation), &observation))
            };
            steps.push(Step {
                contacts: contacts.clone(),
                observation,
                action,
            });
            match action {
                None => {
                    if report.converged {
                        end_reason = EndReason::Terminated;
                    }
                    break;
                }
                Some(Action::Terminate) => {
                    end_reason = EndReason::Terminated;
                    break;
                }
                Some(Action::Switch(next)) => {
                    controller = Controller::new(next, self.settings.controller);
                }
                Some(Action::Keep) => {}
            }
            latest = Some(contacts);
        }
        let set = steps
            .last()
            .map_or(controller.contact_set(), |s| s.observation.contact_set);
        let (mu0, score) = self.score(scene, set);
        Outcome {
            trial_id,
            end_reason,
            mu0,
            score,
            n_probes: probes,
        }
    }
}

impl Environment for Simulator {
    fn run_trial(&self, spec: TrialSpec, policy: &mut dyn Policy) -> TrialRecord {
        let mut scene = self.initial_scene(spec);
        let context = self.trial_context(spec.index);
        let first = policy.begin_trial(&context);
        let mut noise =
            ChaCha8Rng::seed_from_u64(stream_seed(self.seed(), spec.index, Stream::Noise));
        let mut steps = Vec::with_capacity(MAX_PROBES as usize);
        let controller = Controller::new(first, self.settings.controller);
        let outcome = self.run_from(
            &mut scene, controller, 0, None, &mut noise, policy, &mut steps, spec.index,
        );
        policy.end_trial(&outcome);
        TrialRecord {
            trial_id: spec.index,
            family: Some(scene.object.family),
            object: scene.object.info(),
            steps,
            outcome,
        }
    }
}
