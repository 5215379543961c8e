//! # hand — a robot hand described as kinematic chains
//!
//! Section numbers (§N) in this crate's docs are those of docs/design.md; the world document
//! whose `hand` object this crate reads is docs/world.md.
//!
//! A hand is three finger chains, T, 1 and 2, from the palm to each fingertip's centre, read
//! from a URDF (a file, or its text as a recording carries it) or written from parts given inline
//! ([`HandDescription`]). [`Hand`] builds one `k` serial chain per finger and answers the two
//! questions the 3-D world asks of a finger: where is the fingertip for these joint positions
//! (forward kinematics), and which joint positions, within their limits, put it at this point
//! (inverse kinematics, clamped when the point is out of reach: [`Reach::reached`]). For a
//! hand's run time it turns a controller's commanded fingertip displacements into joint
//! targets ([`Hand::joint_targets`]), over a trial with [`Follower`].
//!
//! [`stanford_jpl`] is the default 3-D hand, `hands/stanford_jpl.urdf` (where its numbers come
//! from: `hands/README.md`).
//!
//! ```
//! use grasp::contact::Finger;
//! use hand::Hand;
//! let hand = Hand::new(&hand::stanford_jpl()).unwrap();
//! let rest = hand.rest(Finger::T);
//! let tip = hand.fingertip(Finger::T, &rest);
//! // Inverse kinematics from another start finds the same fingertip.
//! let reach = hand.place(Finger::T, &tip, &[0.0, 0.0, 0.0]);
//! assert!(reach.reached() && (reach.tip - tip).norm() < 1e-6);
//! ```

#![deny(missing_docs)]

mod description;
mod error;
mod follow;
mod kinematics;
mod targets;

use std::collections::BTreeMap;

use grasp::contact::Finger;

pub use description::{
    Frame, HandDescription, InlineFinger, InlineJoint, MAX_URDF_BYTES, finger_key, finger_prefix,
};
pub use error::HandError;
pub use follow::{Follower, MAX_DESCRIPTION_BYTES};
pub use kinematics::{Hand, IK_ITERATIONS, IK_TOLERANCE, JointInfo, MAX_JOINTS, Reach, frame_pose};
pub use targets::JointTarget;

/// The default 3-D hand's URDF text.
pub const STANFORD_JPL_URDF: &str = include_str!("../hands/stanford_jpl.urdf");

/// The default 3-D hand's description, resolved (its URDF as `urdf_xml`): the palm 85 mm
/// above the hand frame's origin (where the default 3-D world puts the grasp centre), facing
/// down, fingertips of 8 mm radius.
pub fn stanford_jpl() -> HandDescription {
    HandDescription {
        model: "stanford-jpl-like 3-finger (3 joints each)".to_owned(),
        urdf: None,
        urdf_xml: Some(STANFORD_JPL_URDF.to_owned()),
        inline: None,
        tips: BTreeMap::from([
            (Finger::T, "t_tip".to_owned()),
            (Finger::F1, "f1_tip".to_owned()),
            (Finger::F2, "f2_tip".to_owned()),
        ]),
        fingertip_radius: 0.008,
        palm: Frame {
            xyz: [0.0, 0.0, 0.085],
            rpy: [0.0, 0.0, 0.0],
        },
    }
}
