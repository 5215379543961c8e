//! Fingers, contact sets and measured contacts.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::math::{Point, Real, Vector, length, well_scaled};
use crate::mu0::MIN_NORMAL;

/// A finger of the Stanford/JPL-like hand: the thumb T opposes fingers 1 and 2.
///
/// The discriminant is the `Contact.finger` value of graspbag_msgs (FINGER_T=0, FINGER_1=1,
/// FINGER_2=2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Finger {
    /// The thumb.
    T = 0,
    /// Finger 1.
    F1 = 1,
    /// Finger 2.
    F2 = 2,
}

impl Finger {
    /// The three fingers in the order T, 1, 2.
    pub const ALL: [Finger; 3] = [Finger::T, Finger::F1, Finger::F2];

    /// The finger with message id `id`, if any.
    pub fn from_id(id: u8) -> Option<Finger> {
        match id {
            0 => Some(Finger::T),
            1 => Some(Finger::F1),
            2 => Some(Finger::F2),
            _ => None,
        }
    }

    /// The message id of the finger.
    pub fn id(self) -> u8 {
        self as u8
    }

    /// Index 0, 1, 2 (same as the id), for arrays indexed by finger.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// A contact set c ∈ 𝒞 = {(T,1), (T,2), (1,2), (T,1,2)}: the fingers a grasp controller π_c enlists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum ContactSet {
    /// π_T1: thumb and finger 1.
    #[serde(rename = "T1")]
    T1,
    /// π_T2: thumb and finger 2.
    #[serde(rename = "T2")]
    T2,
    /// π_12: fingers 1 and 2.
    #[serde(rename = "12")]
    F12,
    /// π_T12: all three fingers.
    #[serde(rename = "T12")]
    T12,
}

impl ContactSet {
    /// The control basis in the tie-breaking order of docs/design.md §5: T1, T2, 12, T12.
    pub const ALL: [ContactSet; 4] = [
        ContactSet::T1,
        ContactSet::T2,
        ContactSet::F12,
        ContactSet::T12,
    ];

    /// The three other sets of the basis, in [`ContactSet::ALL`]'s order.
    pub fn others(self) -> [ContactSet; 3] {
        let mut others = [ContactSet::T1; 3];
        let mut n = 0;
        for c in ContactSet::ALL {
            if c != self {
                others[n] = c;
                n += 1;
            }
        }
        others
    }

    /// The enlisted fingers, in the order T, 1, 2.
    pub fn fingers(self) -> &'static [Finger] {
        match self {
            ContactSet::T1 => &[Finger::T, Finger::F1],
            ContactSet::T2 => &[Finger::T, Finger::F2],
            ContactSet::F12 => &[Finger::F1, Finger::F2],
            ContactSet::T12 => &[Finger::T, Finger::F1, Finger::F2],
        }
    }

    /// Whether `finger` is enlisted.
    pub fn contains(self, finger: Finger) -> bool {
        self.fingers().contains(&finger)
    }

    /// The name used in messages and files: "T1", "T2", "12" or "T12".
    pub fn as_str(self) -> &'static str {
        match self {
            ContactSet::T1 => "T1",
            ContactSet::T2 => "T2",
            ContactSet::F12 => "12",
            ContactSet::T12 => "T12",
        }
    }

    /// Position in [`ContactSet::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for ContactSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A string that names no contact set.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown contact set {0:?} (expected \"T1\", \"T2\", \"12\" or \"T12\")")]
pub struct UnknownContactSet(pub String);

impl FromStr for ContactSet {
    type Err = UnknownContactSet;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "T1" => Ok(ContactSet::T1),
            "T2" => Ok(ContactSet::T2),
            "12" => Ok(ContactSet::F12),
            "T12" => Ok(ContactSet::T12),
            other => Err(UnknownContactSet(other.to_owned())),
        }
    }
}

/// One fingertip's tactile estimate (graspbag_msgs/Contact), hand frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    /// Which finger.
    pub finger: Finger,
    /// Whether the fingertip touches the object.
    pub in_contact: bool,
    /// The fingertip's position (metres), in contact or not.
    pub position: Point,
    /// Unit outward surface normal at the contact; zeros when not in contact.
    pub normal: Vector,
    /// Normal load (newtons).
    pub normal_force: Real,
}

impl Contact {
    /// A recorded contact (a message's, or a probes table row's) as the mechanics see it; `None`
    /// for a finger id the hand does not have.
    pub fn from_recorded(
        finger: u8,
        in_contact: bool,
        position: [Real; 3],
        normal: [Real; 3],
        normal_force: Real,
    ) -> Option<Contact> {
        Some(Contact {
            finger: Finger::from_id(finger)?,
            in_contact,
            position: Point::from(position),
            normal: Vector::from(normal),
            normal_force,
        })
    }
}

/// A point contact as the mechanics see it: a position and an outward surface normal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactPoint {
    /// Position (metres), hand frame.
    pub position: Point,
    /// Outward surface normal (need not be unit length).
    pub normal: Vector,
}

impl ContactPoint {
    /// A contact point from a position and an outward normal.
    pub fn new(position: Point, normal: Vector) -> Self {
        ContactPoint { position, normal }
    }
}

/// The contact points of the fingers of `set` in `contacts` (chosen by `Contact::finger`, not
/// list position), or `None` when an enlisted finger is missing, listed twice, not in contact, or has a
/// non-finite position or normal, or a normal shorter than 1e-9 (docs/design.md §3).
///
/// A normal's length is measured robustly ([`crate::math::length`]), and a normal whose squares
/// would overflow or underflow (a coordinate of 1e155, say) is replaced by its unit vector
/// ([`crate::math::well_scaled`]), so that every consumer of the points (ε, the controllers, μ0)
/// may divide by `normal.norm()`; an ordinary normal keeps its bits.
pub fn enlisted_points(contacts: &[Contact], set: ContactSet) -> Option<Vec<ContactPoint>> {
    enlisted(contacts, set).map(|points| points.to_vec())
}

/// [`enlisted_points`] without allocating: at most three points, in the set's finger order (the
/// form the controllers use at every probe).
pub fn enlisted(contacts: &[Contact], set: ContactSet) -> Option<Enlisted> {
    let mut points = Enlisted {
        points: [ContactPoint::new(Point::origin(), Vector::zeros()); 3],
        len: 0,
    };
    for &finger in set.fingers() {
        let mut listed = contacts.iter().filter(|c| c.finger == finger);
        let c = listed.next()?;
        // A finger listed twice is ambiguous: ε is undefined.
        if listed.next().is_some() {
            return None;
        }
        let finite =
            c.position.iter().all(|v| v.is_finite()) && c.normal.iter().all(|v| v.is_finite());
        if !(c.in_contact && finite && length(&c.normal) >= MIN_NORMAL) {
            return None;
        }
        points.points[points.len] = ContactPoint::new(c.position, well_scaled(&c.normal)?);
        points.len += 1;
    }
    Some(points)
}

/// The enlisted contact points of one probe, held inline ([`enlisted`]); a slice by deref.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Enlisted {
    points: [ContactPoint; 3],
    len: usize,
}

impl std::ops::Deref for Enlisted {
    type Target = [ContactPoint];
    fn deref(&self) -> &[ContactPoint] {
        &self.points[..self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_set_names_round_trip() {
        for set in ContactSet::ALL {
            assert_eq!(set.as_str().parse::<ContactSet>(), Ok(set));
        }
        assert!("T3".parse::<ContactSet>().is_err());
    }

    #[test]
    fn enlisted_points_choose_by_finger_not_position() {
        let c = |finger, x: f64| Contact {
            finger,
            in_contact: true,
            position: Point::new(x, 0.0, 0.0),
            normal: Vector::x(),
            normal_force: 0.07,
        };
        let contacts = [c(Finger::F2, 2.0), c(Finger::T, 0.0), c(Finger::F1, 1.0)];
        let pts = enlisted_points(&contacts, ContactSet::T2).unwrap();
        assert_eq!(pts[0].position.x, 0.0);
        assert_eq!(pts[1].position.x, 2.0);
        let mut off = contacts;
        off[0].in_contact = false;
        assert!(enlisted_points(&off, ContactSet::T2).is_none());
        assert!(enlisted_points(&off, ContactSet::T1).is_some());
    }

    #[test]
    fn finding_9_a_huge_normal_is_enlisted_as_its_direction() {
        let c = |finger, n: Vector| Contact {
            finger,
            in_contact: true,
            position: Point::new(0.0, 0.0, 0.0),
            normal: n,
            normal_force: 0.07,
        };
        let contacts = [
            c(Finger::T, Vector::new(1e155, 0.0, 0.0)),
            c(Finger::F1, -Vector::x()),
        ];
        let pts = enlisted_points(&contacts, ContactSet::T1).unwrap();
        assert_eq!(pts[0].normal, Vector::x());
        assert_eq!(
            pts[1].normal,
            -Vector::x(),
            "an ordinary normal keeps its bits"
        );
        // Tiny but not too short: 1e-8 along y, its squares far from underflow.
        let small = [
            c(Finger::T, Vector::y() * 1e-8),
            c(Finger::F1, -Vector::x()),
        ];
        assert_eq!(
            enlisted_points(&small, ContactSet::T1).unwrap()[0].normal,
            Vector::y() * 1e-8
        );
        let short = [
            c(Finger::T, Vector::y() * 1e-200),
            c(Finger::F1, -Vector::x()),
        ];
        assert!(enlisted_points(&short, ContactSet::T1).is_none());
    }
}
