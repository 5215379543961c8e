//! Joint targets for commanded fingertip displacements: what a hand's joint controllers are
//! sent when a grasp controller commands its fingertips to move (issue 12).
//!
//! The commanded fingertip centre is the measured contact, out along its normal by the
//! fingertip radius, plus the displacement (hand frame). Inverse kinematics reaches it from the
//! finger's current joints when the hand reports them, else places the finger from the middle
//! of its ranges ([`Hand::reach`], [`Hand::place`]). A command out of reach is clamped, and the
//! target says so.

use grasp::contact::{Contact, Finger};
use grasp::controller::Displacement;
use grasp::math::Real;

use crate::kinematics::Hand;

/// The joint positions one finger is commanded to.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTarget {
    /// Which finger.
    pub finger: Finger,
    /// The joint positions, palm first (within the limits; [`Hand::joints`] names them).
    pub joints: Vec<Real>,
    /// Whether the commanded fingertip centre was out of reach: the joints are then the nearest
    /// configuration the finger reaches.
    pub clamped: bool,
    /// How far (metres) the fingertip centre at `joints` stays from the commanded one.
    pub error: Real,
}

impl JointTarget {
    /// `{"joints": […], "clamped": bool, "error": metres}`: a target as `graspbag drive --world`
    /// and the Python `Hand` answer it, under its finger's name.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({"joints": self.joints, "clamped": self.clamped, "error": self.error})
    }
}

impl Hand {
    /// The joint targets of `commands`, from the measured `contacts` of the same probe and,
    /// when the hand reports them, its current joint positions (`current`, T, 1, 2). A command
    /// whose finger has no measured contact (or a non-finite one) gets no target.
    pub fn joint_targets(
        &self,
        contacts: &[Contact],
        commands: &[Displacement],
        current: Option<&[Vec<Real>; 3]>,
    ) -> Vec<JointTarget> {
        commands
            .iter()
            .filter_map(|d| {
                let c = contacts.iter().find(|c| c.finger == d.finger)?;
                let finite = |v: &grasp::math::Vector| v.iter().all(|x| x.is_finite());
                if !(c.position.iter().all(|x| x.is_finite())
                    && finite(&c.normal)
                    && finite(&d.displacement))
                {
                    return None;
                }
                let normal = c.normal.try_normalize(1e-12).unwrap_or_default();
                let touching = grasp::contact::ContactPoint::new(c.position, normal);
                let target = self.fingertip_centre(&touching) + d.displacement;
                let reach = match current {
                    Some(joints) => self.reach(d.finger, &target, &joints[d.finger.index()]),
                    None => self.place(d.finger, &target, &self.rest(d.finger)),
                };
                Some(JointTarget {
                    finger: d.finger,
                    clamped: !reach.reached(),
                    error: reach.error,
                    joints: reach.joints,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp::math::Vector;

    fn contact(hand: &Hand, finger: Finger, joints: &[Real]) -> Contact {
        // A contact whose fingertip centre is where these joints put it, normal along +x.
        let tip = hand.fingertip(finger, joints);
        Contact {
            finger,
            in_contact: true,
            position: tip - Vector::x() * hand.fingertip_radius(),
            normal: Vector::x(),
            normal_force: 0.07,
        }
    }

    #[test]
    fn a_small_move_is_reached_and_a_far_one_clamped() {
        let hand = Hand::new(&crate::stanford_jpl()).unwrap();
        let joints = [0, 1, 2].map(|i| hand.rest(Finger::ALL[i]));
        let contacts: Vec<Contact> = Finger::ALL
            .iter()
            .map(|&f| contact(&hand, f, &joints[f.index()]))
            .collect();
        let small = Vector::new(0.002, -0.001, 0.001);
        let commands = [
            Displacement {
                finger: Finger::T,
                displacement: small,
            },
            Displacement {
                finger: Finger::F1,
                displacement: Vector::new(0.0, 0.0, -1.0),
            },
        ];
        for current in [Some(&joints), None] {
            let targets = hand.joint_targets(&contacts, &commands, current);
            assert_eq!(targets.len(), 2);
            let t = &targets[0];
            assert_eq!(t.finger, Finger::T);
            assert!(!t.clamped && t.error < 1e-6);
            let expected = hand.fingertip(Finger::T, &joints[0]) + small;
            assert!((hand.fingertip(Finger::T, &t.joints) - expected).norm() < 1e-6);
            let f = &targets[1];
            assert!(f.clamped && f.error > 0.5);
            for (q, j) in f.joints.iter().zip(hand.joints(Finger::F1)) {
                assert!(j.limits[0] <= *q && *q <= j.limits[1]);
            }
        }
        // No measured contact, or a non-finite one: no target.
        let nan = Displacement {
            finger: Finger::F2,
            displacement: Vector::new(Real::NAN, 0.0, 0.0),
        };
        let f2 = Displacement {
            finger: Finger::F2,
            displacement: small,
        };
        assert!(hand.joint_targets(&contacts[..2], &[f2], None).is_empty());
        assert_eq!(hand.joint_targets(&contacts, &[f2], None).len(), 1);
        assert!(hand.joint_targets(&contacts, &[nan], None).is_empty());
    }
}
