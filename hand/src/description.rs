//! The hand's description (the `hand` object of a world document, docs/world.md): a URDF file,
//! its text, or the chains' parts inline, with the fingertip links, their radius and the palm's
//! pose in the hand frame.
//!
//! A description names its chains in one of three ways; [`HandDescription::resolve`] turns each
//! into the one a recording carries, `urdf_xml` (the URDF text itself), so that a re-prober
//! rebuilds the same hand without the file:
//! - `urdf`: a path, relative to the world document's folder;
//! - `urdf_xml`: the URDF text;
//! - `inline`: for each finger, its base frame on the palm and its joints (axis, limits, and the
//!   link from each joint to the next or, after the last, to the fingertip's centre), from which
//!   the URDF text is written.

use std::collections::BTreeMap;
use std::path::Path;

use grasp::contact::Finger;
use grasp::math::Real;
use serde::{Deserialize, Serialize};

use crate::error::HandError;

/// The largest URDF file read (bytes): a hand's chains take a few kilobytes.
pub const MAX_URDF_BYTES: u64 = 4 << 20;

/// A rigid frame: a translation (metres) and roll-pitch-yaw angles (radians, URDF's convention:
/// fixed axes x, then y, then z).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Frame {
    /// Translation.
    pub xyz: [Real; 3],
    /// Roll, pitch, yaw.
    pub rpy: [Real; 3],
}

/// One joint of an inline finger: a revolute joint about `axis`, within `limits_deg`, followed
/// by the rigid `link` to the next joint (or, after the last joint, to the fingertip's centre).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InlineJoint {
    /// The joint's name (default `<finger>_joint<i>`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The rotation axis in the joint's frame (normalised by URDF readers).
    pub axis: [Real; 3],
    /// [lower, upper] in degrees.
    pub limits_deg: [Real; 2],
    /// The translation from this joint to the next (metres, in this joint's frame).
    pub link: [Real; 3],
}

/// One inline finger: its base frame on the palm and its joints from the palm outwards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InlineFinger {
    /// The first joint's frame in the palm frame.
    pub base: Frame,
    /// The joints, palm first.
    pub joints: Vec<InlineJoint>,
}

/// The hand: its chains and fingertips.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandDescription {
    /// A human-readable name.
    #[serde(default)]
    pub model: String,
    /// A URDF file, relative to the world document's folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub urdf: Option<String>,
    /// The URDF text (what a recording carries).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub urdf_xml: Option<String>,
    /// The chains' parts, keyed `T`, `F1`, `F2`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inline: Option<BTreeMap<Finger, InlineFinger>>,
    /// The link at each fingertip's centre, keyed `T`, `F1`, `F2` (with `urdf` or `urdf_xml`;
    /// inline fingers name theirs `<finger>_tip`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub tips: BTreeMap<Finger, String>,
    /// The fingertip's radius (metres): a contact's fingertip centre lies this far out along
    /// the surface normal.
    pub fingertip_radius: Real,
    /// The URDF root link's frame (the palm) in the hand frame (the frame of the recording's
    /// contacts).
    #[serde(default)]
    pub palm: Frame,
}

impl HandDescription {
    /// The description with its chains as URDF text (`urdf_xml`), read from `urdf` (relative to
    /// `base_dir`) or written from `inline`; exactly one of the three must be given.
    pub fn resolve(&self, base_dir: &Path) -> Result<HandDescription, HandError> {
        let given = [
            self.urdf.is_some(),
            self.urdf_xml.is_some(),
            self.inline.is_some(),
        ];
        if given.iter().filter(|g| **g).count() != 1 {
            return Err(HandError::invalid(
                "a hand names its chains by exactly one of urdf, urdf_xml and inline",
            ));
        }
        let mut resolved = self.clone();
        if let Some(file) = &self.urdf {
            let path = base_dir.join(file);
            resolved.urdf_xml = Some(read_urdf(&path)?);
            resolved.urdf = None;
        } else if let Some(inline) = &self.inline {
            if !self.tips.is_empty() {
                return Err(HandError::invalid(
                    "inline fingers name their own tips (<finger>_tip): give no tips",
                ));
            }
            resolved.urdf_xml = Some(inline_urdf(&self.model, inline)?);
            resolved.tips = Finger::ALL
                .iter()
                .map(|&f| (f, format!("{}_tip", finger_prefix(f))))
                .collect();
            resolved.inline = None;
        }
        Ok(resolved)
    }
}

/// The prefix of an inline finger's links and joints: `t`, `f1`, `f2`.
pub fn finger_prefix(finger: Finger) -> &'static str {
    match finger {
        Finger::T => "t",
        Finger::F1 => "f1",
        Finger::F2 => "f2",
    }
}

/// The URDF at `path`: a regular file of at most [`MAX_URDF_BYTES`]
/// ([`input::read_to_string_capped`]).
fn read_urdf(path: &Path) -> Result<String, HandError> {
    input::read_to_string_capped(path, MAX_URDF_BYTES).map_err(|source| match source.kind() {
        std::io::ErrorKind::FileTooLarge => HandError::TooLarge {
            path: path.to_owned(),
            limit: MAX_URDF_BYTES,
        },
        _ => HandError::Io {
            path: path.to_owned(),
            source,
        },
    })
}

/// The URDF text of inline fingers: a root link `palm`; for finger f, links `f_link0`…,
/// revolute joints as given, and a fixed joint to `f_tip` at the last link's end.
fn inline_urdf(model: &str, fingers: &BTreeMap<Finger, InlineFinger>) -> Result<String, HandError> {
    use urdf_rs::{Axis, Joint, JointLimit, JointType, LinkName, Pose, Robot, Vec3};
    let mut robot = Robot {
        name: if model.is_empty() {
            "inline_hand"
        } else {
            model
        }
        .to_owned(),
        links: vec![bare_link("palm".to_owned())],
        joints: Vec::new(),
        materials: Vec::new(),
    };
    for finger in Finger::ALL {
        let spec = fingers.get(&finger).ok_or_else(|| {
            HandError::invalid(format!("inline hand has no finger {}", finger_key(finger)))
        })?;
        if spec.joints.is_empty() {
            return Err(HandError::invalid(format!(
                "inline finger {} has no joints",
                finger_key(finger)
            )));
        }
        let prefix = finger_prefix(finger);
        let mut parent = "palm".to_owned();
        let mut origin = Pose {
            xyz: Vec3(spec.base.xyz),
            rpy: Vec3(spec.base.rpy),
        };
        for (i, joint) in spec.joints.iter().enumerate() {
            let child = format!("{prefix}_link{i}");
            let [lower, upper] = joint.limits_deg;
            robot.links.push(bare_link(child.clone()));
            robot.joints.push(Joint {
                name: joint
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("{prefix}_joint{i}")),
                joint_type: JointType::Revolute,
                origin: origin.clone(),
                parent: LinkName { link: parent },
                child: LinkName {
                    link: child.clone(),
                },
                axis: Axis {
                    xyz: Vec3(joint.axis),
                },
                limit: JointLimit {
                    lower: lower.to_radians(),
                    upper: upper.to_radians(),
                    effort: 1.0,
                    velocity: 1.0,
                },
                calibration: None,
                dynamics: None,
                mimic: None,
                safety_controller: None,
            });
            parent = child;
            origin = Pose {
                xyz: Vec3(joint.link),
                rpy: Vec3([0.0; 3]),
            };
        }
        let tip = format!("{prefix}_tip");
        robot.links.push(bare_link(tip.clone()));
        robot.joints.push(Joint {
            name: format!("{prefix}_tip_joint"),
            joint_type: JointType::Fixed,
            origin,
            parent: LinkName { link: parent },
            child: LinkName { link: tip },
            axis: Axis::default(),
            limit: JointLimit::default(),
            calibration: None,
            dynamics: None,
            mimic: None,
            safety_controller: None,
        });
    }
    urdf_rs::write_to_string(&robot).map_err(|e| HandError::invalid(format!("inline hand: {e}")))
}

fn bare_link(name: String) -> urdf_rs::Link {
    urdf_rs::Link {
        name,
        inertial: urdf_rs::Inertial::default(),
        visual: Vec::new(),
        collision: Vec::new(),
    }
}

/// `T`, `F1`, `F2`: the keys of fingers in a world document.
pub fn finger_key(finger: Finger) -> &'static str {
    match finger {
        Finger::T => "T",
        Finger::F1 => "F1",
        Finger::F2 => "F2",
    }
}
