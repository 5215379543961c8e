//! # sim — kinematic simulation of a Stanford/JPL-like 3-finger hand
//!
//! Section numbers (§N) in this crate's docs are those of docs/design.md; "the paper" is
//! docs/paper.md.
//!
//! Objects (cylinders, cubes, triangular prisms), a hand whose fingers T, 1, 2 reach bounded
//! workspaces, Brock-like tactile noise, the probing supervisor, the trial runner and the
//! recorder ([`record`]) (docs/design.md §5a, docs/paper.md §5.1). [`Simulator`] implements
//! [`grasp::trial::Environment`].
//!
//! # The world
//!
//! Two worlds, both described by a world document ([`WorldDoc`], docs/world.md): the planar
//! world below (`planar`), and the 3-D world ([`spatial`], [`Solid`]): objects as solids in any
//! pose, fingertips sliding on their surface within the reach of a hand's kinematic chains
//! (`stanford-jpl-3d`, the study's default). The planar world is the 3-D one held to the plane
//! (`planar-3d`, tested against it).
//!
//! - **A planar first world** (docs/design.md §5a): objects stand upright and the fingertips work in
//!   the horizontal plane z = `hand.plane_z` through the object, so every contact normal is
//!   horizontal and μ0 reduces exactly to the planar problem. Contacts, normals, noise and the
//!   controllers stay 3-D (measured normals tilt out of the plane, and the controllers may
//!   command vertical motion, which the planar fingers do not make).
//! - **The hand** ([`settings::HandSettings`]): the thumb T opposes fingers 1 and 2. Each
//!   fingertip reaches an arc of polar directions about the grasp centre (the hand-frame origin);
//!   its contact is where the ray from the centre in its direction meets the object's surface.
//!   The default arcs: T [−150°, −30°], 1 [0°, 85°], 2 [95°, 180°] (fingers 1 and 2 side by
//!   side facing the thumb, their arcs disjoint so they never collide); each fingertip starts
//!   in the central 30% of its arc (the hand's pre-shape). Every direction of every arc meets
//!   the object (the grasp centre lies inside every object), so the hand starts "next to the
//!   object" with every finger on its surface.
//!
//!   Fingers 1 and 2 stand side by side on the palm: their spread (from 1's direction to 2's)
//!   is limited to 150° (`hand.max_finger_spread_deg`), so they cannot splay into opposition.
//!
//!   Why these numbers: a triangular prism whose vertex points at the thumb can only be grasped
//!   without friction by three fingers if finger 1 or 2 reaches about 0° or 180° (onto a lower
//!   face); with narrower arcs (1 [15°, 85°], 2 [95°, 165°]) π_T12 on prisms stayed near
//!   65–70%. Arcs that wide alone let π_12 reach antipodal pairs on cylinders (π_12 ~100% there,
//!   native ~69%); the spread limit takes that away again — one finger may reach far, not both —
//!   which gives the prototype's structure of docs/design.md §5a: cylinders good with every
//!   controller but π_12, cubes best with the thumb pairs and π_T12 about half the time, prisms
//!   good only with π_T12, natives near 58%. `tests/world.rs` holds the world to it.
//! - **Objects** ([`Object`]): sizes from [`ObjectDistributions`], drawn uniformly
//!   (defaults: cylinder radius 25–45 mm; cube edges each 50–80 mm independently; prism nominal
//!   side 70–100 mm, each side within ±10% of it; heights 80–150 mm); a uniform rotation about
//!   the vertical; a horizontal offset within 4 mm of the grasp centre; the vertical edges of
//!   cubes and prisms rounded with radius `simulator.corner_rounding` (default 1 mm: sharper
//!   corners make the two-finger grasps of prisms hopeless, rounder ones make π_T12 good on
//!   cubes).
//! - **Probing**: one probe = the active controller commands tangential displacements of its
//!   fingertips from the latest measurement; each slides (its direction clamped into its arc)
//!   and settles on the surface; the supervisor settles the load in [0.05, 0.1] N; every finger,
//!   enlisted or not, is measured with Brock-like noise ([`NoiseSettings`]: 1 mm per
//!   axis on position, 4° per tangent axis on the normal). The loads are recorded; the
//!   simulation is kinematic (the object does not move).
//! - **Trials** (docs/design.md §2a): probe 0 measures the initial contacts; after every probe but
//!   the 50th the policy acts. A switch after probe k starts a new segment at probe k + 1 (a new
//!   controller with empty memory, whose first command uses the probe-k measurement); a
//!   `Switch` to the active set restarts it the same way. `Terminate` is only legal at a
//!   converged probe: an illegal one is taken, and recorded, as `Keep`. The trial ends
//!   "terminated" (a Terminate, or convergence at the 50th probe) or "probe_limit". The final
//!   grasp — the active set's contacts at the last probe — is scored with μ0 of the *true*
//!   contacts.
//! - **Seeds**: trial i draws its family (when not given), its object and initial fingertip
//!   directions, its noise, and its policy seed from four independent ChaCha8 streams seeded by
//!   a hash of (seed, i, stream) ([`simulator::stream_seed`]): the same seed gives the same
//!   object and initial contacts for trial i under any policy, on any thread.
//!
//! # Recording a trial (docs/design.md §2a) from a [`grasp::trial::TrialRecord`]
//!
//! STARTED with `record.object`; ACTIVATED(`steps[0].observation.contact_set`) at 0; a
//! TactileProbe per step (`steps[k].contacts`, every finger); CONVERGED at k where
//! `steps[k].observation.converged`; ACTIVATED(`steps[k + 1].observation.contact_set`) at k + 1
//! wherever `steps[k].action` is `Some(Switch(_))`; ENDED with `outcome` (μ0 `None` and score 0
//! is infinite μ0 → +inf; score NaN means the solver failed → μ0 NaN). The metadata record is
//! [`settings::SimSettings::to_metadata_record`].
//!
//! ```
//! use grasp::policies::Native;
//! use grasp::trial::{Environment, ObjectFamily, TrialSpec};
//! use sim::{SimSettings, Simulator};
//! let sim = Simulator::new(SimSettings::default().with_seed(1)).unwrap();
//! let spec = TrialSpec { index: 0, family: Some(ObjectFamily::Cylinder) };
//! let record = sim.run_trial(spec, &mut Native::new());
//! assert_eq!(record.object.label, "cylinder");
//! assert!(record.steps.len() <= 50 && record.outcome.score >= 0.0);
//! ```

#![deny(missing_docs)]

mod error;
pub mod hardness;
pub mod mesh;
mod object;
pub mod record;
mod reprobe;
mod runner;
mod settings;
mod simulator;
mod solid;
pub mod spatial;
pub mod world;

pub use error::SimError;
pub use object::{Object, ObjectDistributions};
pub use runner::run_trials;
pub use settings::{
    FingerWorkspace, HandSettings, NoiseSettings, SimSettings, WORLD_KEY, WorldSettings,
};
pub use simulator::{Draw, Fingers, MESH_LABEL, Scene, Simulator, Stream, stream_seed};
pub use solid::Solid;
pub use world::WorldDoc;

static_assertions::assert_impl_all!(Simulator: Send, Sync);
