//! The simulator: seeded trial streams, the probing supervisor and the trial loop of docs/design.md
//! §2a.

use grasp::contact::{Contact, ContactPoint, ContactSet, Finger};
use grasp::controller::{Command, Displacement};
use grasp::math::{Real, Vector};
use grasp::trial::{
    Environment, MAX_PROBES, ObjectFamily, ObjectInfo, Outcome, Policy, Step, TrialContext,
    TrialRecord, TrialSpec,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use runtime::trial::Runtime;

use crate::error::SimError;
use crate::mesh::MeshLibrary;
use crate::object::Object;
use crate::settings::SimSettings;
use crate::solid::Solid;
use crate::spatial::{Spatial, SpatialFingers};

/// The ObjectDescription label of a mesh object.
pub const MESH_LABEL: &str = "mesh";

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
    Policy = grasp::trial::POLICY_STREAM,
    /// The noise of re-probed continuations (mixed with the probe and the action).
    Reprobe = 5,
}

/// The seed of stream `stream` of trial `trial` of the stream seeded `seed`
/// ([`grasp::trial::stream_seed`]).
pub fn stream_seed(seed: u64, trial: u32, stream: Stream) -> u64 {
    grasp::trial::stream_seed(seed, trial, stream as u64)
}

/// The state of the world during a trial: the object and its fingertips.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The object as the recording describes it.
    pub object: ObjectInfo,
    /// Its family, when it is one of the simulator's (not a mesh).
    pub family: Option<ObjectFamily>,
    /// The fingertips, on the object's geometry.
    pub fingers: Fingers,
}

/// The fingertips of a scene, with the geometry they touch.
#[derive(Debug, Clone)]
pub enum Fingers {
    /// The planar world.
    Planar {
        /// The object (its section is what the fingertips touch).
        object: Box<Object>,
        /// Each fingertip's direction (radians, polar angle about the grasp centre in the
        /// hand's working plane), T, 1, 2.
        angles: [Real; 3],
    },
    /// The 3-D world ([`crate::spatial`]).
    Spatial(Box<SpatialFingers>),
}

/// What a trial's object is drawn as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Draw {
    /// One of the simulator's families.
    Family(ObjectFamily),
    /// The 3-D world's mesh object of this index ([`crate::spatial::SpatialSettings::meshes`]).
    Mesh(usize),
}

/// The kinematic simulator of a Stanford/JPL-like hand probing upright objects.
///
/// See the crate docs for the world it simulates.
#[derive(Debug, Clone)]
pub struct Simulator {
    settings: SimSettings,
    /// The 3-D world, when the settings have one (`world`).
    spatial: Option<Spatial>,
    /// The mesh files read, and the folder relative `mesh_uri`s are resolved against.
    meshes: MeshLibrary,
}

impl PartialEq for Simulator {
    fn eq(&self, other: &Simulator) -> bool {
        self.settings == other.settings
    }
}

impl Simulator {
    /// A simulator with validated settings, ready to run trials: the world's meshes are read
    /// now ([`Simulator::check_meshes`]; their relative `mesh_uri`s cannot be resolved).
    pub fn new(settings: SimSettings) -> Result<Simulator, SimError> {
        let simulator = Simulator::build(settings, None)?;
        simulator.check_meshes()?;
        Ok(simulator)
    }

    /// A simulator with validated settings that resolves relative `mesh_uri`s against `folder`
    /// (the recording's folder: docs/world.md "Mesh objects"), for re-probing. Meshes are read
    /// when a trial needs one, so that a missing mesh refuses only the trials of that mesh:
    /// call [`Simulator::check_meshes`] before running new trials.
    pub fn in_folder(
        settings: SimSettings,
        folder: &std::path::Path,
    ) -> Result<Simulator, SimError> {
        Simulator::build(settings, Some(folder))
    }

    fn build(
        settings: SimSettings,
        folder: Option<&std::path::Path>,
    ) -> Result<Simulator, SimError> {
        settings.validate()?;
        let spatial = settings.world.as_ref().map(Spatial::new).transpose()?;
        Ok(Simulator {
            settings,
            spatial,
            meshes: MeshLibrary::new(folder),
        })
    }

    /// Reads the world's mesh objects: an error names the first that cannot be read, or does
    /// not contain its origin (which is put at the grasp centre).
    pub fn check_meshes(&self) -> Result<(), SimError> {
        let Some(spatial) = &self.spatial else {
            return Ok(());
        };
        let hand = &self.settings.hand;
        for mesh in spatial.meshes() {
            let invalid = |what: String| SimError::InvalidSettings {
                what: format!("world.meshes: {}: {what}", mesh.uri),
            };
            let solid = self
                .mesh_solid(&mesh.uri, mesh.scale, spatial.mesh_pose(hand))
                .map_err(invalid)?;
            if !solid.contains(&spatial.centre(hand)) {
                return Err(invalid(
                    "the mesh does not contain its origin, which is put at the grasp centre"
                        .to_owned(),
                ));
            }
        }
        Ok(())
    }

    /// The solid of the mesh `uri` at `scale` and `pose`, or why there is none.
    pub(crate) fn mesh_solid(
        &self,
        uri: &str,
        scale: [Real; 3],
        pose: grasp::math::Pose,
    ) -> Result<Solid, String> {
        let data = self.meshes.get(uri)?;
        Solid::mesh(&data, scale, pose)
            .ok_or_else(|| format!("{uri}: parry cannot build a triangle mesh of it"))
    }

    /// The 3-D world, when the settings have one.
    pub(crate) fn spatial(&self) -> Option<&Spatial> {
        self.spatial.as_ref()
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
        TrialContext::in_session(self.seed(), index)
    }

    /// What trial `spec` draws: the spec's family, or drawn uniformly from the trial's family
    /// stream among the families and the 3-D world's meshes.
    pub fn draw(&self, spec: TrialSpec) -> Draw {
        if let Some(family) = spec.family {
            return Draw::Family(family);
        }
        let meshes = self.spatial.as_ref().map_or(0, |s| s.meshes().len());
        let mut rng =
            ChaCha8Rng::seed_from_u64(stream_seed(self.seed(), spec.index, Stream::Family));
        let k = rng.random_range(0..ObjectFamily::ALL.len() + meshes);
        match ObjectFamily::ALL.get(k) {
            Some(&family) => Draw::Family(family),
            None => Draw::Mesh(k - ObjectFamily::ALL.len()),
        }
    }

    /// The object and initial fingertip directions of trial `spec`: a pure function of the seed,
    /// the index and what it draws.
    pub fn initial_scene(&self, spec: TrialSpec) -> Scene {
        let draw = self.draw(spec);
        let mut rng =
            ChaCha8Rng::seed_from_u64(stream_seed(self.seed(), spec.index, Stream::Object));
        let world = &self.settings.simulator;
        let hand = &self.settings.hand;
        if let Some(spatial) = &self.spatial {
            let (object, family, solid) = match draw {
                Draw::Family(family) => {
                    let object = spatial.sample_object(
                        family,
                        &world.objects,
                        world.corner_rounding,
                        hand,
                        &mut rng,
                    );
                    let solid = Solid::of_object(&object);
                    (object.info(), Some(family), solid)
                }
                Draw::Mesh(k) => {
                    let mesh = &spatial.meshes()[k];
                    let pose = spatial.sample_mesh_pose(hand, &mut rng);
                    let solid = self.mesh_solid(&mesh.uri, mesh.scale, pose).expect(
                        "the world's meshes were read before trials ran (Simulator::check_meshes)",
                    );
                    let info = ObjectInfo {
                        label: MESH_LABEL.to_owned(),
                        dimensions: crate::spatial::mesh_dimensions(mesh.scale),
                        pose,
                        mesh_uri: mesh.uri.clone(),
                    };
                    (info, None, solid)
                }
            };
            let fingers = spatial
                .place(solid, hand, &mut rng)
                .expect("a drawn object surrounds the grasp centre, so every ray meets it");
            return Scene {
                object,
                family,
                fingers: Fingers::Spatial(Box::new(fingers)),
            };
        }
        let Draw::Family(family) = draw else {
            unreachable!("the planar world has no meshes to draw")
        };
        let object = Object::sample(
            family,
            &world.objects,
            world.corner_rounding,
            hand.plane_z,
            &mut rng,
        );
        Scene {
            object: object.info(),
            family: Some(family),
            fingers: Fingers::Planar {
                object: Box::new(object),
                angles: hand.initial_angles(&mut rng),
            },
        }
    }

    /// The true (noise-free) contact of `finger` in `scene`: position and outward normal.
    pub fn true_contact(&self, scene: &Scene, finger: Finger) -> ContactPoint {
        match &scene.fingers {
            Fingers::Spatial(fingers) => fingers.contacts[finger.index()],
            Fingers::Planar { object, angles } => {
                let (p, n) =
                    object.surface_at_angle(angles[finger.index()], self.settings.hand.plane_z);
                ContactPoint::new(p, n)
            }
        }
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
        let (object, angles) = match &mut scene.fingers {
            Fingers::Planar { object, angles } => (object, angles),
            Fingers::Spatial(fingers) => {
                if let Some(spatial) = &self.spatial {
                    spatial.apply(fingers, &self.settings.hand, command);
                }
                return;
            }
        };
        let mut moved = [false; 3];
        for d in command {
            moved[d.finger.index()] = true;
            let (position, _) =
                object.surface_at_angle(angles[d.finger.index()], self.settings.hand.plane_z);
            let target = position + d.displacement;
            let phi = if target.x.hypot(target.y) > 1e-9
                && d.displacement.iter().all(|v| v.is_finite())
            {
                target.y.atan2(target.x)
            } else {
                angles[d.finger.index()]
            };
            angles[d.finger.index()] = self.settings.hand.workspace(d.finger).clamp(phi);
        }
        self.settings.hand.limit_spread(angles, moved);
    }

    /// The hand's joints in `scene`, when the world's hand is kinematic chains.
    pub fn hand_configuration(&self, scene: &Scene) -> Option<grasp::trial::HandConfiguration> {
        match (&scene.fingers, &self.spatial) {
            (Fingers::Spatial(fingers), Some(spatial)) => spatial.configuration(fingers),
            _ => None,
        }
    }

    /// μ0 (by the world's `mu0` method) and score of the true, noise-free contacts of `set` in
    /// `scene` (the final grasp):
    /// `(None, 0)` when μ0 is infinite, `(None, NaN)` when the solver failed.
    pub fn score(&self, scene: &Scene, set: ContactSet) -> (Option<Real>, Real) {
        let points: Vec<ContactPoint> = set
            .fingers()
            .iter()
            .map(|&f| self.true_contact(scene, f))
            .collect();
        let method = grasp::mu0::Mu0Options::default().with_method(self.settings.simulator.mu0);
        match grasp::mu0::mu0_with(&points, &method) {
            Ok(mu0) => (mu0, grasp::mu0::score(mu0)),
            Err(_) => (None, Real::NAN),
        }
    }

    /// Runs a trial from `scene` through `runtime` (docs/design.md §2a: the hand's run time, the
    /// simulator standing in for the hand), from its next probe on: `command` is what the
    /// controller commanded after the previous probe (`None` at a trial's start). Appends to
    /// `steps`; finishes the trial with the score of the true contacts and returns its outcome.
    pub(crate) fn run_from<P: Policy>(
        &self,
        scene: &mut Scene,
        runtime: &mut Runtime<P>,
        mut command: Option<Command>,
        noise: &mut ChaCha8Rng,
        steps: &mut Vec<Step>,
    ) -> Outcome {
        loop {
            if let Some(command) = &command {
                self.apply(scene, command);
            }
            let contacts = self.measure(scene, noise);
            let out = runtime
                .step(&contacts)
                .expect("the loop steps a running trial until it ends");
            steps.push(Step {
                contacts,
                observation: out.observation,
                action: out.action,
                hand: self.hand_configuration(scene),
            });
            if out.end.is_some() {
                break;
            }
            command = Some(out.commands);
        }
        let set = steps.last().expect("a step").observation.contact_set;
        runtime
            .finish(Some(self.score(scene, set)))
            .expect("the trial ended")
    }
}

impl Environment for Simulator {
    fn run_trial(&self, spec: TrialSpec, policy: &mut dyn Policy) -> TrialRecord {
        let mut scene = self.initial_scene(spec);
        let context = self.trial_context(spec.index);
        let mut runtime = Runtime::with_settings(policy, self.settings.controller);
        runtime.begin(context.trial_id, context.seed, None);
        let mut noise =
            ChaCha8Rng::seed_from_u64(stream_seed(self.seed(), spec.index, Stream::Noise));
        let mut steps = Vec::with_capacity(MAX_PROBES as usize);
        let outcome = self.run_from(&mut scene, &mut runtime, None, &mut noise, &mut steps);
        TrialRecord {
            trial_id: spec.index,
            family: scene.family,
            object: scene.object,
            steps,
            outcome,
        }
    }
}
