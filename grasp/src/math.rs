//! The vocabulary of geometry: every algorithm in graspbag speaks these names, never nalgebra's.
//!
//! All quantities are in SI units (metres, newtons) and expressed in the hand frame unless a
//! name says otherwise.

/// The scalar type.
pub type Real = f64;
/// A point in 3-D space (metres).
pub type Point = nalgebra::Point3<Real>;
/// A free vector in 3-D space.
pub type Vector = nalgebra::Vector3<Real>;
/// A unit vector.
pub type UnitVector = nalgebra::Unit<Vector>;
/// A wrench `[force; torque]` (6-vector).
pub type Wrench = nalgebra::Vector6<Real>;
/// A rigid transform (object frame in the hand frame, and the like).
pub type Pose = nalgebra::Isometry3<Real>;
/// A rotation.
pub type Rotation = nalgebra::UnitQuaternion<Real>;

/// The pose `[x, y, z, qx, qy, qz, qw]` (the layout of messages and tables). A recorder writes
/// a unit quaternion: its bits are kept (renormalising would move the object by an ulp), and
/// only one that is not unit is normalised.
pub fn pose_from_xyz_quaternion(v: [Real; 7]) -> Pose {
    let [x, y, z, qx, qy, qz, qw] = v;
    let q = nalgebra::Quaternion::new(qw, qx, qy, qz);
    let rotation = if (q.norm() - 1.0).abs() < 1e-9 {
        Rotation::new_unchecked(q)
    } else {
        Rotation::new_normalize(q)
    };
    Pose::from_parts(nalgebra::Translation3::new(x, y, z), rotation)
}
