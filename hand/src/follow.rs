//! A hand's joint targets over a trial, for a run time on the hand (drive, the C and Python
//! bindings): the hand described by a file, and the joints each target is reached from.

use std::path::Path;

use grasp::contact::{Contact, Finger};
use grasp::controller::Displacement;
use grasp::math::Real;

use crate::description::HandDescription;
use crate::error::HandError;
use crate::kinematics::Hand;
use crate::targets::JointTarget;

/// The largest hand description or world document read (bytes).
pub const MAX_DESCRIPTION_BYTES: u64 = 1 << 20;

impl HandDescription {
    /// The hand described by the JSON file at `path`: a world document (docs/world.md), whose
    /// `spatial.reach.chains.hand` it takes, or that `hand` object alone; its URDF read
    /// relative to the file's folder.
    pub fn load(path: &Path) -> Result<HandDescription, HandError> {
        let text = input::read_to_string_capped(path, MAX_DESCRIPTION_BYTES).map_err(|source| {
            HandError::Io {
                path: path.to_owned(),
                source,
            }
        })?;
        let bad = |what: String| HandError::invalid(format!("{}: {what}", path.display()));
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
        let hand = match value.get("spatial") {
            Some(spatial) => spatial
                .pointer("/reach/chains/hand")
                .ok_or_else(|| bad("the world has no hand of kinematic chains".to_owned()))?,
            None => &value,
        };
        let description: HandDescription =
            serde_json::from_value(hand.clone()).map_err(|e| bad(e.to_string()))?;
        description.resolve(path.parent().unwrap_or(Path::new(".")))
    }
}

/// Joint targets over the trials of a hand: each finger's targets are reached from its joints,
/// as the hand reports them ([`Follower::report`]) or else as last targeted (the hand taken to
/// follow its targets); a trial's first targets are placed from the middle of the ranges.
#[derive(Debug, Clone)]
pub struct Follower {
    hand: Hand,
    joints: Option<[Vec<Real>; 3]>,
}

impl Follower {
    /// A follower of `hand`, before any trial.
    pub fn new(hand: Hand) -> Follower {
        Follower { hand, joints: None }
    }

    /// The hand.
    pub fn hand(&self) -> &Hand {
        &self.hand
    }

    /// A new trial: its first targets are placed without a configuration.
    pub fn begin(&mut self) {
        self.joints = None;
    }

    /// The hand's measured joints (T, 1, 2, each palm first): the next targets are reached from
    /// them. Refused when a finger's count is not its chain's.
    pub fn report(&mut self, joints: [Vec<Real>; 3]) -> Result<(), HandError> {
        for finger in Finger::ALL {
            let (got, want) = (joints[finger.index()].len(), self.hand.joints(finger).len());
            if got != want {
                return Err(HandError::invalid(format!(
                    "finger {} reports {got} joints; its chain has {want}",
                    crate::finger_key(finger)
                )));
            }
        }
        self.joints = Some(joints);
        Ok(())
    }

    /// The joint targets of a probe's `commands`, from its measured `contacts`
    /// ([`Hand::joint_targets`]); the fingers are then taken to be at their targets.
    pub fn targets(&mut self, contacts: &[Contact], commands: &[Displacement]) -> Vec<JointTarget> {
        let targets = self
            .hand
            .joint_targets(contacts, commands, self.joints.as_ref());
        let hand = &self.hand;
        let joints = self
            .joints
            .get_or_insert_with(|| Finger::ALL.map(|f| hand.rest(f)));
        for t in &targets {
            joints[t.finger.index()].clone_from(&t.joints);
        }
        targets
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp::math::Vector;

    #[test]
    fn a_world_document_or_its_hand_object_describe_the_hand() {
        let dir = tempfile::tempdir().unwrap();
        let urdf = dir.path().join("h.urdf");
        #[allow(clippy::disallowed_methods)] // test set-up
        std::fs::write(&urdf, crate::STANFORD_JPL_URDF).unwrap();
        let mut hand = serde_json::to_value(crate::stanford_jpl()).unwrap();
        hand.as_object_mut().unwrap().remove("urdf_xml");
        hand["urdf"] = "h.urdf".into();
        let world = serde_json::json!({"graspbag_world": 1,
            "spatial": {"reach": {"chains": {"hand": hand.clone()}}}});
        for (name, doc) in [("hand.json", hand), ("world.json", world)] {
            let path = dir.path().join(name);
            #[allow(clippy::disallowed_methods)] // test set-up
            std::fs::write(&path, doc.to_string()).unwrap();
            let got = HandDescription::load(&path).unwrap();
            assert_eq!(got, crate::stanford_jpl(), "{name}");
        }
        let planar = dir.path().join("planar.json");
        #[allow(clippy::disallowed_methods)] // test set-up
        std::fs::write(&planar, r#"{"spatial": {"reach": "arcs"}}"#).unwrap();
        let e = HandDescription::load(&planar).unwrap_err().to_string();
        assert!(e.contains("no hand of kinematic chains"), "{e}");
        assert!(HandDescription::load(&dir.path().join("none.json")).is_err());
    }

    #[test]
    fn targets_follow_on_from_the_last_ones_or_the_reported_joints() {
        let hand = Hand::new(&crate::stanford_jpl()).unwrap();
        let mut follower = Follower::new(hand.clone());
        let rest = hand.rest(Finger::T);
        let tip = hand.fingertip(Finger::T, &rest);
        let contact = Contact {
            finger: Finger::T,
            in_contact: true,
            position: tip - Vector::x() * hand.fingertip_radius(),
            normal: Vector::x(),
            normal_force: 0.07,
        };
        let step = Displacement {
            finger: Finger::T,
            displacement: Vector::new(0.0, 0.002, 0.0),
        };
        let first = follower.targets(&[contact], &[step]);
        assert_eq!(first.len(), 1);
        assert!(!first[0].clamped);
        let moved = hand.fingertip(Finger::T, &first[0].joints);
        assert!((moved - (tip + step.displacement)).norm() < 1e-5);
        // The next target is reached from the first one: the same command again from the same
        // contact lands at the same place, from where the finger now is.
        let again = follower.targets(&[contact], &[step]);
        assert!((hand.fingertip(Finger::T, &again[0].joints) - moved).norm() < 1e-5);
        assert!(
            follower
                .report([vec![0.0; 2], rest.clone(), rest.clone()])
                .is_err()
        );
        follower.report([rest.clone(), rest.clone(), rest]).unwrap();
        follower.begin();
        assert_eq!(follower.targets(&[], &[step]), Vec::new());
    }
}
