//! The hand built from its description: one serial chain per finger, from the palm to the
//! fingertip's centre, read from the URDF by `k`; forward kinematics, and inverse kinematics of
//! the fingertip's position within the joint limits, as pure functions of the joint positions
//! (the same floating-point operations as `k`'s, without its locked nodes: a test holds them
//! to `k` bit for bit).

use std::collections::{BTreeMap, BTreeSet};

use grasp::contact::Finger;
use grasp::math::{Point, Pose, Real, Rotation, UnitVector, Vector};

use crate::description::{Frame, HandDescription, finger_key};
use crate::error::HandError;

/// The most joints a URDF may have: a hand has tens.
pub const MAX_JOINTS: usize = 1024;

/// A fingertip position within this distance (metres) of its target has reached it.
pub const IK_TOLERANCE: Real = 1e-6;

/// The most iterations of the inverse kinematics.
pub const IK_ITERATIONS: usize = 100;

/// Iterations without progress after which a descent stops.
const IK_STALL: usize = 4;

/// The longest fingertip move (metres) one iteration aims at.
const IK_STEP: Real = 0.01;

/// The damping of the damped least-squares step (metres).
const IK_DAMPING: Real = 1e-3;

/// One movable joint of a finger's chain.
#[derive(Debug, Clone, PartialEq)]
pub struct JointInfo {
    /// The URDF joint name.
    pub name: String,
    /// [lower, upper] (radians, or metres for a prismatic joint).
    pub limits: [Real; 2],
}

/// Where inverse kinematics put a fingertip.
#[derive(Debug, Clone, PartialEq)]
pub struct Reach {
    /// The joint positions (within the limits).
    pub joints: Vec<Real>,
    /// The fingertip's centre there (hand frame).
    pub tip: Point,
    /// Its distance from the target (metres).
    pub error: Real,
}

impl Reach {
    /// Whether the fingertip reached its target (within [`IK_TOLERANCE`]): when not, the
    /// finger was clamped at the nearest configuration its limits allow.
    pub fn reached(&self) -> bool {
        self.error <= IK_TOLERANCE
    }
}

/// How one joint of a chain moves (`k`'s joint types, as `k` builds them from a URDF).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    Fixed,
    /// A revolute or continuous joint: a turn about its unit axis (its own frame).
    Revolute(UnitVector),
    /// A prismatic joint: a slide along its unit axis (its own frame).
    Prismatic(UnitVector),
}

/// One joint of a finger's chain: its origin in its parent link's frame and how it moves.
#[derive(Debug, Clone, PartialEq)]
struct Link {
    origin: Pose,
    motion: Motion,
}

impl Link {
    /// The joint's transform at position `q` (`k`'s `local_transform`, the same operations).
    fn transform(&self, q: Real) -> Pose {
        let motion = match self.motion {
            Motion::Fixed => Pose::identity(),
            Motion::Revolute(axis) => Pose::from_parts(
                nalgebra::Translation3::new(0.0, 0.0, 0.0),
                Rotation::from_axis_angle(&axis, q),
            ),
            Motion::Prismatic(axis) => Pose::from_parts(
                nalgebra::Translation3::from(axis.into_inner() * q),
                Rotation::identity(),
            ),
        };
        self.origin * motion
    }
}

/// One finger's chain: its joints from the URDF's root link to the fingertip's centre, as `k`
/// reads them, computed without `k`'s shared, locked nodes (pure functions of the joint
/// positions, so a hand is shared between threads freely).
#[derive(Debug, Clone)]
struct FingerChain {
    links: Vec<Link>,
    joints: Vec<JointInfo>,
    tip_link: String,
}

/// A movable joint's frame (palm frame) and how it moves: a column of the Jacobian.
type JointFrame = (Pose, Motion);

/// The position rows of a chain's Jacobian (palm frame) at the movable joints' `frames` and the
/// fingertip `tip`, as columns (`k::jacobian`'s operations): a turn moves the tip across its
/// axis, a slide along it.
fn jacobian(frames: &[JointFrame], tip: &Point) -> Vec<Vector> {
    frames
        .iter()
        .map(|(frame, motion)| match motion {
            Motion::Revolute(axis) => {
                (frame.rotation * axis).cross(&(tip.coords - frame.translation.vector))
            }
            Motion::Prismatic(axis) => (frame.rotation * axis).into_inner(),
            Motion::Fixed => Vector::zeros(),
        })
        .collect()
}

impl FingerChain {
    /// The fingertip's pose (palm frame) with the movable joints at `q` (already clamped),
    /// and into `frames` each movable joint's frame: the fold of `k`'s `end_transform`, whose
    /// prefixes are `k`'s world transforms.
    fn forward(&self, q: &[Real], mut frames: Option<&mut Vec<JointFrame>>) -> Pose {
        if let Some(f) = frames.as_deref_mut() {
            f.clear();
        }
        let mut pose = Pose::identity();
        let mut movable = 0;
        for link in &self.links {
            let position = match link.motion {
                Motion::Fixed => 0.0,
                _ => {
                    let p = q.get(movable).copied().unwrap_or(0.0);
                    movable += 1;
                    p
                }
            };
            pose *= link.transform(position);
            if link.motion != Motion::Fixed
                && let Some(f) = frames.as_deref_mut()
            {
                f.push((pose, link.motion));
            }
        }
        pose
    }

    fn clamp(&self, joints: &[Real]) -> Vec<Real> {
        self.joints
            .iter()
            .enumerate()
            .map(|(i, j)| {
                let q = joints.get(i).copied().unwrap_or(0.0);
                let q = if q.is_finite() {
                    q
                } else {
                    0.5 * (j.limits[0] + j.limits[1])
                };
                q.clamp(j.limits[0], j.limits[1])
            })
            .collect()
    }
}

/// A hand of three finger chains (T, 1, 2), each from the palm to its fingertip's centre.
///
/// Its computations are pure: a hand is shared between threads without contention.
#[derive(Debug, Clone)]
pub struct Hand {
    description: HandDescription,
    palm: Pose,
    fingers: [FingerChain; 3],
}

static_assertions::assert_impl_all!(Hand: Send, Sync);

/// The pose of a URDF-style frame.
pub fn frame_pose(frame: &Frame) -> Pose {
    let [x, y, z] = frame.xyz;
    let [roll, pitch, yaw] = frame.rpy;
    Pose::from_parts(
        nalgebra::Translation3::new(x, y, z),
        Rotation::from_euler_angles(roll, pitch, yaw),
    )
}

fn from_k(iso: &k::Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion().coords;
    Pose::from_parts(
        nalgebra::Translation3::new(t[0], t[1], t[2]),
        Rotation::new_unchecked(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2])),
    )
}

fn finite(values: &[Real]) -> bool {
    values.iter().all(|v| v.is_finite())
}

/// Checks what `k` assumes of a URDF (and would panic or silently freeze a joint on): one root
/// link, a tree of known links, finite origins and axes, ordered limits on revolute and
/// prismatic joints, only joint types a finger can have, mimics of known joints.
fn check_tree(robot: &urdf_rs::Robot) -> Result<String, HandError> {
    use urdf_rs::JointType;
    if robot.joints.len() > MAX_JOINTS {
        return Err(HandError::invalid(format!(
            "{} joints (at most {MAX_JOINTS})",
            robot.joints.len()
        )));
    }
    let links: BTreeSet<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
    if links.len() != robot.links.len() {
        return Err(HandError::invalid("two links share a name"));
    }
    let names: BTreeSet<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
    if names.len() != robot.joints.len() {
        return Err(HandError::invalid("two joints share a name"));
    }
    let mut parent_of: BTreeMap<&str, &str> = BTreeMap::new();
    for j in &robot.joints {
        let name = &j.name;
        for link in [&j.parent.link, &j.child.link] {
            if !links.contains(link.as_str()) {
                return Err(HandError::invalid(format!(
                    "joint {name:?} names link {link:?}, which the URDF does not have"
                )));
            }
        }
        if parent_of
            .insert(j.child.link.as_str(), j.parent.link.as_str())
            .is_some()
        {
            return Err(HandError::invalid(format!(
                "link {:?} is the child of two joints",
                j.child.link
            )));
        }
        if !finite(&j.origin.xyz[..]) || !finite(&j.origin.rpy[..]) {
            return Err(HandError::invalid(format!(
                "joint {name:?} has a non-finite origin"
            )));
        }
        match j.joint_type {
            JointType::Fixed | JointType::Continuous => {}
            JointType::Revolute | JointType::Prismatic => {
                let (lo, hi) = (j.limit.lower, j.limit.upper);
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(HandError::invalid(format!(
                        "joint {name:?} has limits [{lo}, {hi}]: a revolute or prismatic joint \
                         needs lower < upper"
                    )));
                }
            }
            ref other => {
                return Err(HandError::invalid(format!(
                    "joint {name:?} is {other:?}: a finger's joints are revolute, continuous, \
                     prismatic or fixed"
                )));
            }
        }
        if j.joint_type != JointType::Fixed {
            let a = &j.axis.xyz[..];
            if !finite(a) || a.iter().map(|v| v * v).sum::<Real>().sqrt() < 1e-9 {
                return Err(HandError::invalid(format!("joint {name:?} has no axis")));
            }
        }
        if let Some(mimic) = &j.mimic
            && !names.contains(mimic.joint.as_str())
        {
            return Err(HandError::invalid(format!(
                "joint {name:?} mimics {:?}, which the URDF does not have",
                mimic.joint
            )));
        }
    }
    let roots: Vec<&str> = links
        .iter()
        .copied()
        .filter(|l| !parent_of.contains_key(l))
        .collect();
    let [root] = roots[..] else {
        return Err(HandError::invalid(format!(
            "a hand's URDF has one root link, this one has {}",
            roots.len()
        )));
    };
    // Every link reaches the root (no cycle): walk up at most as many steps as there are links.
    for &start in &links {
        let mut link = start;
        let mut steps = 0;
        while let Some(&up) = parent_of.get(link) {
            link = up;
            steps += 1;
            if steps > links.len() {
                return Err(HandError::invalid(format!(
                    "link {start:?} is on a cycle of joints"
                )));
            }
        }
    }
    Ok(root.to_owned())
}

impl Hand {
    /// The hand of a resolved description (its chains as `urdf_xml`,
    /// [`HandDescription::resolve`]).
    pub fn new(description: &HandDescription) -> Result<Hand, HandError> {
        let xml = description.urdf_xml.as_deref().ok_or_else(|| {
            HandError::invalid("the hand is not resolved: it has no urdf_xml (resolve it first)")
        })?;
        let r = description.fingertip_radius;
        if !(r.is_finite() && r >= 0.0) {
            return Err(HandError::invalid(format!(
                "fingertip_radius {r} is not a length"
            )));
        }
        if !finite(&description.palm.xyz) || !finite(&description.palm.rpy) {
            return Err(HandError::invalid("the palm frame is not finite"));
        }
        let robot = urdf_rs::read_from_string(xml).map_err(|e| HandError::Urdf {
            what: e.to_string(),
        })?;
        let root = check_tree(&robot)?;
        let chain = k::Chain::<f64>::from(&robot);
        let finger = |finger: Finger| -> Result<FingerChain, HandError> {
            let key = finger_key(finger);
            let tip = description.tips.get(&finger).ok_or_else(|| {
                HandError::invalid(format!("no tip link is named for finger {key}"))
            })?;
            if *tip == root {
                return Err(HandError::invalid(format!(
                    "finger {key}'s tip {tip:?} is the root link"
                )));
            }
            let node = chain.find_link(tip).ok_or_else(|| {
                HandError::invalid(format!(
                    "finger {key}'s tip link {tip:?} is not in the URDF"
                ))
            })?;
            let serial = k::SerialChain::from_end(node);
            let joints: Vec<JointInfo> = serial
                .iter_joints()
                .map(|j| JointInfo {
                    name: j.name.clone(),
                    limits: j
                        .limits
                        .as_ref()
                        .map_or([-std::f64::consts::PI, std::f64::consts::PI], |r| {
                            [r.min, r.max]
                        }),
                })
                .collect();
            if joints.is_empty() {
                return Err(HandError::invalid(format!(
                    "finger {key} has no movable joint between the palm and {tip:?}"
                )));
            }
            let links = serial
                .iter()
                .map(|node| {
                    let joint = node.joint();
                    let axis = |a: &k::nalgebra::Unit<k::Vector3<f64>>| {
                        UnitVector::new_unchecked(Vector::new(a[0], a[1], a[2]))
                    };
                    Link {
                        origin: from_k(joint.origin()),
                        motion: match &joint.joint_type {
                            k::JointType::Fixed => Motion::Fixed,
                            k::JointType::Rotational { axis: a } => Motion::Revolute(axis(a)),
                            k::JointType::Linear { axis: a } => Motion::Prismatic(axis(a)),
                        },
                    }
                })
                .collect();
            Ok(FingerChain {
                links,
                joints,
                tip_link: tip.clone(),
            })
        };
        let fingers = [finger(Finger::T)?, finger(Finger::F1)?, finger(Finger::F2)?];
        let tips: BTreeSet<&str> = fingers.iter().map(|f| f.tip_link.as_str()).collect();
        if tips.len() != 3 {
            return Err(HandError::invalid("two fingers share a tip link"));
        }
        Ok(Hand {
            description: description.clone(),
            palm: frame_pose(&description.palm),
            fingers,
        })
    }

    /// The (resolved) description it was built from.
    pub fn description(&self) -> &HandDescription {
        &self.description
    }

    /// The fingertip radius (metres).
    pub fn fingertip_radius(&self) -> Real {
        self.description.fingertip_radius
    }

    /// The fingertip's centre when it touches at `contact`: the fingertip radius out along the
    /// outward normal.
    pub fn fingertip_centre(&self, contact: &grasp::contact::ContactPoint) -> Point {
        contact.position + contact.normal * self.fingertip_radius()
    }

    /// The movable joints of `finger`, palm first.
    pub fn joints(&self, finger: Finger) -> &[JointInfo] {
        &self.fingers[finger.index()].joints
    }

    /// The middle of every joint's range: where inverse kinematics starts without a hint.
    pub fn rest(&self, finger: Finger) -> Vec<Real> {
        self.joints(finger)
            .iter()
            .map(|j| 0.5 * (j.limits[0] + j.limits[1]))
            .collect()
    }

    /// The fingertip's centre (hand frame) with `finger`'s joints at `joints` (clamped into
    /// their limits).
    pub fn fingertip(&self, finger: Finger, joints: &[Real]) -> Point {
        let chain = &self.fingers[finger.index()];
        let end = chain.forward(&chain.clamp(joints), None);
        self.palm * Point::from(end.translation.vector)
    }

    /// The fingertip centres (hand frame) over a grid of `per_joint` evenly spaced positions of
    /// each joint within its limits (`per_joint`^joints points, at most 10⁶): a sample of the
    /// finger's workspace.
    pub fn sample_tips(&self, finger: Finger, per_joint: usize) -> Vec<Point> {
        let joints = self.joints(finger);
        let per = per_joint.max(2);
        let count = (per as u64).saturating_pow(joints.len() as u32);
        if count > 1_000_000 {
            return Vec::new();
        }
        (0..count)
            .map(|k| {
                let q: Vec<Real> = joints
                    .iter()
                    .enumerate()
                    .map(|(i, j)| {
                        let level = (k / (per as u64).pow(i as u32)) % per as u64;
                        j.limits[0]
                            + (j.limits[1] - j.limits[0]) * level as Real / (per - 1) as Real
                    })
                    .collect();
                self.fingertip(finger, &q)
            })
            .collect()
    }

    /// Inverse kinematics of `finger`'s fingertip centre towards `target` (hand frame) as the
    /// finger moves there from `start` (clamped into the limits): damped least squares on the
    /// position, each step clamped into the joint limits and aiming at most 10 mm along the
    /// error. A target out of reach ends where the finger stops against its limits
    /// ([`Reach::reached`] false): the clamp of a commanded move.
    pub fn reach(&self, finger: Finger, target: &Point, start: &[Real]) -> Reach {
        self.descend(finger, target, start)
    }

    /// Inverse kinematics of `finger`'s fingertip centre towards `target` with no configuration
    /// to start from (placing a finger): [`Hand::reach`] from `hint`, then, while that does not
    /// reach it, from the middle of the ranges and from every point of the grid that puts each
    /// joint at a sixth, a half or five sixths of its range (the clamps make local minima: a
    /// finger leaning out abducts the other way from one curled in). Out of reach, the nearest
    /// configuration found, the first of equals.
    pub fn place(&self, finger: Finger, target: &Point, hint: &[Real]) -> Reach {
        let mut best = self.descend(finger, target, hint);
        let joints = self.joints(finger);
        // 3^n starts: a hand's fingers have a few joints; a longer chain keeps the first six.
        let n = joints.len().min(6) as u32;
        let level = |j: &JointInfo, l: u32| {
            j.limits[0] + [1.0 / 6.0, 0.5, 5.0 / 6.0][l as usize] * (j.limits[1] - j.limits[0])
        };
        let grid = (0..3u32.pow(n)).map(|point| {
            joints
                .iter()
                .enumerate()
                .map(|(i, j)| {
                    let l = if (i as u32) < n {
                        point / 3u32.pow(i as u32) % 3
                    } else {
                        1
                    };
                    level(j, l)
                })
                .collect::<Vec<_>>()
        });
        for start in std::iter::once(self.rest(finger)).chain(grid) {
            if best.reached() {
                break;
            }
            let reach = self.descend(finger, target, &start);
            if reach.error < best.error {
                best = reach;
            }
        }
        best
    }

    /// One damped least-squares descent from `start` ([`Hand::reach`], [`Hand::place`]).
    fn descend(&self, finger: Finger, target: &Point, start: &[Real]) -> Reach {
        let chain = &self.fingers[finger.index()];
        let mut q = chain.clamp(start);
        let target_palm = self.palm.inverse_transform_point(target);
        // Each movable joint's frame at the configuration last computed: the Jacobian's columns.
        let mut frames: Vec<JointFrame> = Vec::with_capacity(q.len());
        let forward = |q: &[Real], frames: &mut Vec<JointFrame>| {
            let tip = Point::from(chain.forward(q, Some(frames)).translation.vector);
            let error = (target_palm - tip).norm();
            (
                tip,
                if error.is_finite() {
                    error
                } else {
                    Real::INFINITY
                },
            )
        };
        // The best configuration seen; the descent stops when it stalls (IK_STALL steps
        // without a nanometre's progress: against the limits, or out of reach).
        let mut best = (q.clone(), Point::origin(), Real::INFINITY);
        let mut stalled = 0;
        for _ in 0..IK_ITERATIONS {
            let (tip, error) = forward(&q, &mut frames);
            if error < best.2 - 1e-9 {
                best = (q.clone(), tip, error);
                stalled = 0;
            } else {
                stalled += 1;
                if stalled >= IK_STALL {
                    break;
                }
            }
            if error <= IK_TOLERANCE || error.is_infinite() {
                break;
            }
            let e: Vector = target_palm - tip;
            let columns = jacobian(&frames, &tip);
            let jjt = columns.iter().fold(
                nalgebra::Matrix3::<Real>::identity() * (IK_DAMPING * IK_DAMPING),
                |m, j| m + j * j.transpose(),
            );
            let Some(inv) = jjt.try_inverse() else {
                break;
            };
            // A trust region: a step aims at most IK_STEP along the error, so that a far target
            // is approached, not jumped at (the linearisation holds over millimetres).
            let e = if error > IK_STEP {
                e * (IK_STEP / error)
            } else {
                e
            };
            // dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e, the damped least-squares step.
            let w = inv * e;
            let stepped: Vec<Real> = q.iter().zip(&columns).map(|(a, j)| a + j.dot(&w)).collect();
            q = chain.clamp(&stepped);
        }
        let (tip, error) = forward(&q, &mut frames);
        if error < best.2 {
            best = (q, tip, error);
        }
        let (joints, tip, error) = best;
        Reach {
            joints,
            tip: self.palm * tip,
            error,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Stanford/JPL-like hand with F1's proximal joint a slide (prismatic), so that every
    /// kind of joint is in a chain.
    fn hand_with_a_slide() -> (Hand, k::Chain<f64>) {
        let mut description = crate::stanford_jpl();
        let xml = crate::STANFORD_JPL_URDF.replace(
            r#"<joint name="f1_proximal" type="revolute">"#,
            r#"<joint name="f1_proximal" type="prismatic">"#,
        );
        assert_ne!(xml, crate::STANFORD_JPL_URDF);
        description.urdf_xml = Some(xml.clone());
        let robot = urdf_rs::read_from_string(&xml).unwrap();
        (
            Hand::new(&description).unwrap(),
            k::Chain::<f64>::from(&robot),
        )
    }

    #[test]
    fn the_chains_compute_what_k_computes_bit_for_bit() {
        let (hand, chain) = hand_with_a_slide();
        let mut kinds = BTreeSet::new();
        for finger in Finger::ALL {
            let ours = &hand.fingers[finger.index()];
            let serial = k::SerialChain::from_end(chain.find_link(&ours.tip_link).unwrap());
            for link in &ours.links {
                kinds.insert(match link.motion {
                    Motion::Fixed => 0,
                    Motion::Revolute(_) => 1,
                    Motion::Prismatic(_) => 2,
                });
            }
            for step in 0..50u32 {
                let q: Vec<Real> = ours
                    .joints
                    .iter()
                    .enumerate()
                    .map(|(i, j)| {
                        let t = ((step * 7 + i as u32 * 3) % 11) as Real / 10.0;
                        j.limits[0] + t * (j.limits[1] - j.limits[0])
                    })
                    .collect();
                serial.set_joint_positions_unchecked(&q);
                let mut frames = Vec::new();
                let end = ours.forward(&q, Some(&mut frames));
                assert_eq!(end, from_k(&serial.end_transform()), "{finger:?} {q:?}");
                let tip = Point::from(end.translation.vector);
                let theirs = k::jacobian(&serial);
                let columns = jacobian(&frames, &tip);
                assert_eq!(columns.len(), theirs.ncols());
                for (c, column) in columns.iter().enumerate() {
                    let expected = Vector::new(theirs[(0, c)], theirs[(1, c)], theirs[(2, c)]);
                    assert_eq!(*column, expected, "{finger:?} column {c} at {q:?}");
                }
            }
        }
        assert_eq!(
            kinds.len(),
            3,
            "fixed, revolute and prismatic joints are all tested"
        );
    }
}
