//! The 3-D world (docs/world.md): objects as solids in any pose, fingertips that slide on their
//! surface with two tangential degrees of freedom, within the reach of their fingers.
//!
//! A fingertip's state is its *direction* from the grasp centre: its contact is where a ray
//! from outside towards the centre along that direction first meets the solid
//! ([`Solid::surface_towards`]). A commanded displacement moves the fingertip's target to the
//! contact plus the displacement; the new direction is the target's from the centre (in the
//! horizontal plane through the centre, when the fingers are held to it). The finger then moves
//! there as far as its reach allows:
//! - **chains** (a hand of kinematic chains, [`hand::Hand`]): the fingertip's centre, the
//!   contact plus the fingertip radius along the outward normal, is reached by inverse
//!   kinematics from the finger's joints; a direction it cannot reach is cut back along the arc
//!   from the old direction to the new, by halving, to the farthest it reaches (the finger stops
//!   against its limits: the move is *clamped*); fingers 1 and 2 keep the planar hand's spread
//!   limit, which a move cannot break either;
//! - **arcs** (the planar hand's workspaces, held to the plane): the direction's azimuth is
//!   clamped into the finger's arc and the spread of fingers 1 and 2 limited, as in the planar
//!   world. This is the planar world computed by the 3-D world's geometry: the test that the
//!   two agree is in `tests/spatial.rs`.

use std::collections::BTreeMap;
use std::sync::Arc;

use grasp::contact::{ContactPoint, Finger};
use grasp::controller::Displacement;
use grasp::math::{Point, Pose, Real, Vector};
use grasp::trial::ObjectFamily;
use hand::{Hand, HandDescription};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::object::{Object, ObjectDistributions};
use crate::settings::HandSettings;
use crate::solid::Solid;

pub use crate::object::tilt;

/// The format version of a world document and of the metadata record's `world` key.
pub const WORLD_FORMAT: u32 = 1;

/// Halvings of a clamped move's arc: the clamp lands within 2⁻¹⁰ of the arc's length of the
/// farthest reachable direction.
const CLAMP_HALVINGS: u32 = 10;

/// Draws of a finger's initial direction before it is placed where its reach clamps it.
const PLACEMENT_DRAWS: u32 = 32;

/// Where a finger's initial direction is drawn (uniformly in azimuth and elevation about the
/// grasp centre, degrees; azimuth counter-clockwise from the hand's +x, elevation up from the
/// horizontal plane).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialDirections {
    /// [from, to].
    pub azimuth_deg: [Real; 2],
    /// [from, to].
    #[serde(default)]
    pub elevation_deg: [Real; 2],
}

/// How the fingers reach in the 3-D world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Reach {
    /// The planar hand's arcs (the `hand` key), fingers held to its plane.
    Arcs,
    /// A hand of kinematic chains.
    Chains {
        /// The hand (resolved: its URDF carried as text).
        hand: Box<HandDescription>,
        /// Where each finger's initial direction is drawn, keyed T, F1, F2.
        initial: BTreeMap<Finger, InitialDirections>,
        /// Whether the fingertips stay in the horizontal plane through the grasp centre (their
        /// directions keep zero elevation).
        #[serde(default)]
        held_to_plane: bool,
    },
}

/// The 3-D world's own settings: the metadata record's `world` key (docs/world.md). Sizes,
/// rounding and noise stay in `simulator` and `noise`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpatialSettings {
    /// [`WORLD_FORMAT`].
    pub graspbag_world: u32,
    /// The world's name.
    #[serde(default)]
    pub name: String,
    /// How the fingers reach.
    pub reach: Reach,
    /// The grasp centre in the hand frame (metres): the centre of the fingertips' directions.
    #[serde(default)]
    pub grasp_centre: [Real; 3],
    /// Objects are tilted from upright by an angle drawn uniformly in [from, to] (degrees)
    /// about a horizontal axis of uniform direction ([0, 0]: upright; 90: lying on a side).
    #[serde(default)]
    pub tilt_deg: [Real; 2],
    /// Mesh objects, drawn besides the three families: a trial whose family is left open draws
    /// uniformly among the families and these.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub meshes: Vec<MeshObject>,
}

/// A mesh object of a world (docs/world.md "Mesh objects"): its file, and its scale. Its frame's
/// origin is put at the grasp centre, turned uniformly about the vertical and tilted by the
/// world's tilt distribution; the mesh must contain its origin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshObject {
    /// Where the mesh is (a path, `file://` or `package://`, [`crate::mesh::resolve`]): in a
    /// world document, relative to the document; in a recording, relative to the recording.
    pub uri: String,
    /// The mesh file's units in metres, per axis (URDF's `<mesh scale>`).
    #[serde(default = "unit_scale")]
    pub scale: [Real; 3],
}

fn unit_scale() -> [Real; 3] {
    [1.0; 3]
}

/// The scale a recorded mesh object's `dimensions` give (docs/world.md): `[]` is 1, `[s]` is
/// s on every axis, `[sx, sy, sz]` per axis; `None` for any other length, or a scale that is not
/// finite and positive.
pub fn mesh_scale(dimensions: &[Real]) -> Option<[Real; 3]> {
    let scale = match *dimensions {
        [] => [1.0; 3],
        [s] => [s; 3],
        [x, y, z] => [x, y, z],
        _ => return None,
    };
    scale
        .iter()
        .all(|s| s.is_finite() && *s > 0.0)
        .then_some(scale)
}

/// The `dimensions` a mesh object of `scale` is recorded with ([`mesh_scale`]'s inverse).
pub fn mesh_dimensions(scale: [Real; 3]) -> Vec<Real> {
    match scale {
        [1.0, 1.0, 1.0] => Vec::new(),
        [x, y, z] if x == y && y == z => vec![x],
        s => s.to_vec(),
    }
}

/// The 3-D world, built: its settings and its hand.
#[derive(Debug, Clone)]
pub(crate) struct Spatial {
    settings: SpatialSettings,
    hand: Option<Arc<Hand>>,
    /// The hand's joint names, T then 1 then 2, palm first (with chains).
    joint_names: Option<Arc<[String]>>,
    centre: Point,
}

/// How a recorded contact sits against the 3-D world (for calibration's residuals).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Fit {
    /// Its offset from the surface in its direction, along the outward normal (metres).
    pub(crate) normal_offset: Real,
    /// Its height off the plane the fingers are held to (`None` when they are not held).
    pub(crate) off_plane: Option<Real>,
    /// How far its finger's fingertip stays from that surface point (metres).
    pub(crate) beyond_reach: Real,
}

/// The fingers of a 3-D scene.
#[derive(Debug, Clone)]
pub struct SpatialFingers {
    /// The object as a solid.
    pub solid: Solid,
    /// Each fingertip's direction from the grasp centre (unit), T, 1, 2.
    pub directions: [Vector; 3],
    /// Each fingertip's contact there (a direction is only taken where its ray meets the
    /// solid).
    pub contacts: [ContactPoint; 3],
    /// Each finger's joint positions (empty with arcs).
    pub joints: [Vec<Real>; 3],
    /// Whether each finger's last move (or its placement) was clamped by its reach.
    pub clamped: [bool; 3],
    /// The world's hand, shared (its computations are pure).
    hand: Option<Arc<Hand>>,
}

fn direction(azimuth: Real, elevation: Real) -> Vector {
    Vector::new(
        azimuth.cos() * elevation.cos(),
        azimuth.sin() * elevation.cos(),
        elevation.sin(),
    )
}

fn uniform(rng: &mut impl Rng, [a, b]: [Real; 2]) -> Real {
    if b > a { rng.random_range(a..b) } else { a }
}

/// Whether `finger` in direction `u` keeps fingers 1 and 2 within the planar hand's spread
/// limit (`max_finger_spread_deg`, the azimuth counter-clockwise from finger 1's direction to
/// finger 2's), the others where `directions` has them: two fingers side by side on the palm
/// cannot splay into opposition or cross.
fn within_spread(
    planar: &HandSettings,
    finger: Finger,
    u: &Vector,
    directions: &[Vector; 3],
) -> bool {
    let Some(max) = planar.max_finger_spread_deg else {
        return true;
    };
    let azimuth = |v: &Vector| v.y.atan2(v.x);
    let (f1, f2) = match finger {
        Finger::T => return true,
        Finger::F1 => (azimuth(u), azimuth(&directions[Finger::F2.index()])),
        Finger::F2 => (azimuth(&directions[Finger::F1.index()]), azimuth(u)),
    };
    (f2 - f1).rem_euclid(std::f64::consts::TAU) <= max.to_radians()
}

/// The unit vector a fraction `t` of the way from `a` to `b` along their great circle.
fn slerp(a: &Vector, b: &Vector, t: Real) -> Vector {
    let cos = a.dot(b).clamp(-1.0, 1.0);
    let angle = cos.acos();
    if angle < 1e-12 {
        return *b;
    }
    let s = angle.sin();
    if s < 1e-9 {
        // Opposite directions: any great circle; this one through the plane of a and z (or x).
        let axis = a
            .cross(&Vector::z())
            .try_normalize(1e-9)
            .unwrap_or(Vector::x());
        let r =
            nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), angle * t);
        return r * a;
    }
    (a * ((1.0 - t) * angle).sin() + b * (t * angle).sin()) / s
}

impl Spatial {
    pub(crate) fn new(settings: &SpatialSettings) -> Result<Spatial, SimError> {
        let invalid = |what: String| SimError::InvalidSettings { what };
        if settings.graspbag_world != WORLD_FORMAT {
            return Err(invalid(format!(
                "world format {} (this version reads {WORLD_FORMAT})",
                settings.graspbag_world
            )));
        }
        let [a, b] = settings.tilt_deg;
        if !(a.is_finite() && b.is_finite() && 0.0 <= a && a <= b && b <= 180.0) {
            return Err(invalid(format!(
                "world.tilt_deg {:?} is not a range in [0, 180]",
                settings.tilt_deg
            )));
        }
        if !settings.grasp_centre.iter().all(|v| v.is_finite()) {
            return Err(invalid("world.grasp_centre is not finite".to_owned()));
        }
        let hand = match &settings.reach {
            Reach::Arcs => None,
            Reach::Chains { hand, initial, .. } => {
                for finger in Finger::ALL {
                    let i = initial.get(&finger).ok_or_else(|| {
                        invalid(format!(
                            "world.reach.chains.initial has no {}",
                            hand::finger_key(finger)
                        ))
                    })?;
                    let ok = |[a, b]: [Real; 2]| a.is_finite() && b.is_finite() && a <= b;
                    if !ok(i.azimuth_deg) || !ok(i.elevation_deg) {
                        return Err(invalid(format!(
                            "world.reach.chains.initial.{}: ranges must be ordered",
                            hand::finger_key(finger)
                        )));
                    }
                }
                Some(Arc::new(
                    Hand::new(hand).map_err(|e| invalid(e.to_string()))?,
                ))
            }
        };
        let [x, y, z] = settings.grasp_centre;
        let joint_names = hand.as_deref().map(|hand: &Hand| {
            Finger::ALL
                .iter()
                .flat_map(|&f| hand.joints(f).iter().map(|j| j.name.clone()))
                .collect()
        });
        Ok(Spatial {
            settings: settings.clone(),
            hand,
            joint_names,
            centre: Point::new(x, y, z),
        })
    }

    /// The grasp centre (hand frame). With arcs it lies in the planar hand's plane.
    pub(crate) fn centre(&self, planar: &HandSettings) -> Point {
        match self.settings.reach {
            Reach::Arcs => Point::new(self.centre.x, self.centre.y, planar.plane_z),
            Reach::Chains { .. } => self.centre,
        }
    }

    fn held_to_plane(&self) -> bool {
        match &self.settings.reach {
            Reach::Arcs => true,
            Reach::Chains { held_to_plane, .. } => *held_to_plane,
        }
    }

    /// An object of `family` drawn as the planar world draws it, then tilted by the world's
    /// tilt distribution about the grasp centre.
    pub(crate) fn sample_object(
        &self,
        family: ObjectFamily,
        dist: &ObjectDistributions,
        corner_rounding: Real,
        planar: &HandSettings,
        rng: &mut impl Rng,
    ) -> Object {
        let centre = self.centre(planar);
        let mut object = Object::sample(family, dist, corner_rounding, centre.z, rng);
        object.pose = nalgebra::Translation3::new(centre.x, centre.y, 0.0) * object.pose;
        object.pose = self.tilted(centre, object.pose, rng);
        object
    }

    /// `pose` tilted about the grasp centre by the world's tilt distribution. Upright worlds
    /// draw nothing, so that their scenes are the planar world's.
    fn tilted(&self, centre: Point, pose: Pose, rng: &mut impl Rng) -> Pose {
        if self.settings.tilt_deg[1] <= 0.0 {
            return pose;
        }
        let tilt = uniform(rng, self.settings.tilt_deg.map(Real::to_radians));
        let heading = rng.random_range(0.0..std::f64::consts::TAU);
        let axis = nalgebra::Unit::new_normalize(Vector::new(heading.cos(), heading.sin(), 0.0));
        let turn = Pose::from_parts(
            nalgebra::Translation3::from(centre.coords),
            grasp::math::Rotation::from_axis_angle(&axis, tilt),
        ) * Pose::from_parts(
            nalgebra::Translation3::from(-centre.coords),
            grasp::math::Rotation::identity(),
        );
        turn * pose
    }

    /// The pose of a mesh object: its origin at the grasp centre, turned uniformly about the
    /// vertical, then tilted as the families are.
    pub(crate) fn sample_mesh_pose(&self, planar: &HandSettings, rng: &mut impl Rng) -> Pose {
        let centre = self.centre(planar);
        let yaw = rng.random_range(0.0..std::f64::consts::TAU);
        let pose = Pose::from_parts(
            nalgebra::Translation3::from(centre.coords),
            grasp::math::Rotation::from_axis_angle(&Vector::z_axis(), yaw),
        );
        self.tilted(centre, pose, rng)
    }

    /// A mesh object's pose before its turn and tilt: its origin at the grasp centre.
    pub(crate) fn mesh_pose(&self, planar: &HandSettings) -> Pose {
        Pose::from_parts(
            nalgebra::Translation3::from(self.centre(planar).coords),
            grasp::math::Rotation::identity(),
        )
    }

    /// The configuration of a hand of chains in `fingers` (`None` with arcs).
    pub(crate) fn configuration(
        &self,
        fingers: &SpatialFingers,
    ) -> Option<grasp::trial::HandConfiguration> {
        Some(grasp::trial::HandConfiguration {
            names: self.joint_names.clone()?,
            positions: fingers.joints.concat(),
            clamped: fingers.clamped,
        })
    }

    /// The world's mesh objects.
    pub(crate) fn meshes(&self) -> &[MeshObject] {
        &self.settings.meshes
    }

    /// The contact of a fingertip in direction `u`: `None` when the ray misses the solid.
    pub(crate) fn contact(
        &self,
        solid: &Solid,
        planar: &HandSettings,
        u: &Vector,
    ) -> Option<ContactPoint> {
        let (p, n) = solid.surface_towards(&self.centre(planar), u)?;
        Some(ContactPoint::new(p, n))
    }

    /// Places the fingers of a new scene on `solid`: directions drawn from `rng` (arcs: the
    /// central fraction of each arc, as the planar world; chains: the world's initial ranges,
    /// redrawn while the finger cannot reach them, then placed where the nearest of its draws
    /// clamps it). `None` when a finger's every draw misses the solid (its object does not
    /// surround the grasp centre).
    pub(crate) fn place(
        &self,
        solid: Solid,
        planar: &HandSettings,
        rng: &mut impl Rng,
    ) -> Option<SpatialFingers> {
        let mut directions = [Vector::x(); 3];
        let mut joints: [Vec<Real>; 3] = Default::default();
        let mut clamped = [false; 3];
        let own = self.hand.clone();
        match (&self.settings.reach, &own) {
            (Reach::Chains { initial, .. }, Some(hand)) => {
                for finger in Finger::ALL {
                    let range = initial[&finger];
                    let mut best: Option<(Vector, hand::Reach)> = None;
                    for _ in 0..PLACEMENT_DRAWS {
                        let az = uniform(rng, range.azimuth_deg).to_radians();
                        let el = if self.held_to_plane() {
                            0.0
                        } else {
                            uniform(rng, range.elevation_deg).to_radians()
                        };
                        let u = direction(az, el);
                        let Some(contact) = self.contact(&solid, planar, &u) else {
                            continue;
                        };
                        let tip = hand.fingertip_centre(&contact);
                        let reach = hand.place(finger, &tip, &hand.rest(finger));
                        let reached = reach.reached();
                        if best.as_ref().is_none_or(|(_, b)| reach.error < b.error) {
                            best = Some((u, reach));
                        }
                        if reached {
                            break;
                        }
                    }
                    let (u, reach) = best?;
                    let i = finger.index();
                    clamped[i] = !reach.reached();
                    directions[i] = u;
                    joints[i] = reach.joints;
                }
            }
            _ => directions = planar.initial_angles(rng).map(|a| direction(a, 0.0)),
        }
        let contacts = self.contacts(&solid, planar, &directions)?;
        Some(SpatialFingers {
            solid,
            directions,
            contacts,
            joints,
            clamped,
            hand: own,
        })
    }

    /// The contacts of fingertips in `directions`: `None` when a ray misses the solid.
    fn contacts(
        &self,
        solid: &Solid,
        planar: &HandSettings,
        directions: &[Vector; 3],
    ) -> Option<[ContactPoint; 3]> {
        let [t, f1, f2] = directions
            .each_ref()
            .map(|u| self.contact(solid, planar, u));
        Some([t?, f1?, f2?])
    }

    /// How the recorded contact `p` of `finger` sits against `solid`: `None` when its
    /// direction's ray misses.
    pub(crate) fn residual(
        &self,
        solid: &Solid,
        planar: &HandSettings,
        finger: Finger,
        p: &Point,
    ) -> Option<Fit> {
        let centre = self.centre(planar);
        let held = self.held_to_plane();
        let mut v = p - centre;
        let off_plane = held.then_some(v.z);
        if held {
            v.z = 0.0;
        }
        let contact = self.contact(solid, planar, &v.try_normalize(1e-9)?)?;
        let beyond_reach = match &self.hand {
            Some(hand) => {
                let tip = hand.fingertip_centre(&contact);
                hand.place(finger, &tip, &hand.rest(finger)).error
            }
            None => {
                let phi = v.y.atan2(v.x);
                let ws = planar.workspace(finger);
                let outside = crate::settings::wrap(phi - ws.clamp(phi)).abs();
                let q = contact.position - centre;
                outside * q.x.hypot(q.y)
            }
        };
        Some(Fit {
            normal_offset: (p - contact.position).dot(&contact.normal),
            off_plane,
            beyond_reach,
        })
    }

    /// Places the fingers of a re-probed scene where a recording measured them: each finger in
    /// the direction of its measured position from the grasp centre (or, unmeasured, the middle
    /// of its initial range or arc), within its reach (clamped as a move is, from the middle
    /// of its joint ranges). `None` when a direction's ray misses the solid (the grasp centre
    /// lies outside the object: [`Solid::contains`] says so first).
    pub(crate) fn place_at(
        &self,
        solid: Solid,
        planar: &HandSettings,
        measured: [Option<Point>; 3],
    ) -> Option<SpatialFingers> {
        let centre = self.centre(planar);
        let held = self.held_to_plane();
        let default_direction = |finger: Finger| match &self.settings.reach {
            Reach::Chains { initial, .. } => {
                let r = initial[&finger];
                direction(
                    0.5 * (r.azimuth_deg[0] + r.azimuth_deg[1]).to_radians(),
                    if held {
                        0.0
                    } else {
                        0.5 * (r.elevation_deg[0] + r.elevation_deg[1]).to_radians()
                    },
                )
            }
            Reach::Arcs => direction(planar.workspace(finger).centre_half_width().0, 0.0),
        };
        let mut directions = Finger::ALL.map(|finger| {
            measured[finger.index()]
                .and_then(|p| {
                    let mut v = p - centre;
                    if held {
                        v.z = 0.0;
                    }
                    v.try_normalize(1e-9)
                })
                .unwrap_or_else(|| default_direction(finger))
        });
        if self.hand.is_none() {
            let mut angles = planar.arc_angles(&directions);
            planar.limit_spread(&mut angles, [false; 3]);
            directions = angles.map(|a| direction(a, 0.0));
        }
        let contacts = self.contacts(&solid, planar, &directions)?;
        let mut joints: [Vec<Real>; 3] = Default::default();
        let mut clamped = [false; 3];
        let own = self.hand.clone();
        if let Some(hand) = &own {
            for finger in Finger::ALL {
                let i = finger.index();
                let tip = hand.fingertip_centre(&contacts[i]);
                let reach = hand.place(finger, &tip, &hand.rest(finger));
                clamped[i] = !reach.reached();
                joints[i] = reach.joints;
            }
        }
        Some(SpatialFingers {
            solid,
            directions,
            contacts,
            joints,
            clamped,
            hand: own,
        })
    }

    /// Moves the commanded fingertips (see the module docs). A direction is only taken where
    /// its ray meets the solid.
    pub(crate) fn apply(
        &self,
        fingers: &mut SpatialFingers,
        planar: &HandSettings,
        command: &[Displacement],
    ) {
        let centre = self.centre(planar);
        let held = self.held_to_plane();
        let aim = |fingers: &SpatialFingers, d: &Displacement| -> Option<Vector> {
            if !d.displacement.iter().all(|v| v.is_finite()) {
                return None;
            }
            let contact = fingers.contacts[d.finger.index()];
            let mut target = contact.position + d.displacement - centre;
            if held {
                target.z = 0.0;
            }
            target.try_normalize(1e-9)
        };
        let Some(hand) = fingers.hand.as_ref() else {
            // Arcs: the planar world's moves, on angles in each arc's own range.
            let mut angles = planar.arc_angles(&fingers.directions);
            let mut moved = [false; 3];
            for d in command {
                let i = d.finger.index();
                moved[i] = true;
                if let Some(u) = aim(fingers, d) {
                    angles[i] = planar.workspace(d.finger).clamp(u.y.atan2(u.x));
                }
            }
            planar.limit_spread(&mut angles, moved);
            for finger in Finger::ALL {
                let i = finger.index();
                let u = direction(angles[i], 0.0);
                if let Some(contact) = self.contact(&fingers.solid, planar, &u) {
                    fingers.directions[i] = u;
                    fingers.contacts[i] = contact;
                }
            }
            return;
        };
        for d in command {
            let i = d.finger.index();
            let Some(goal) = aim(fingers, d) else {
                continue;
            };
            // Where the finger would be in direction u, and its joints there, if it gets there
            // from `joints`.
            let others = fingers.directions;
            let attempt = |u: &Vector, joints: &[Real]| {
                if !within_spread(planar, d.finger, u, &others) {
                    return None;
                }
                let contact = self.contact(&fingers.solid, planar, u)?;
                let tip = hand.fingertip_centre(&contact);
                let reach = hand.reach(d.finger, &tip, joints);
                reach.reached().then_some((contact, reach.joints))
            };
            if let Some((contact, joints)) = attempt(&goal, &fingers.joints[i]) {
                fingers.directions[i] = goal;
                fingers.contacts[i] = contact;
                fingers.joints[i] = joints;
                fingers.clamped[i] = false;
                continue;
            }
            // Cut the move back to the farthest reachable direction on the arc towards it.
            let from = fingers.directions[i];
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..CLAMP_HALVINGS {
                let mid = 0.5 * (lo + hi);
                let u = slerp(&from, &goal, mid);
                match attempt(&u, &fingers.joints[i]) {
                    Some((contact, joints)) => {
                        lo = mid;
                        fingers.directions[i] = u;
                        fingers.contacts[i] = contact;
                        fingers.joints[i] = joints;
                    }
                    None => hi = mid,
                }
            }
            fingers.clamped[i] = true;
        }
    }
}
