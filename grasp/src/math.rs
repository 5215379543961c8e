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

/// Below this (or above `f64::MAX`) the plain `norm()` of a vector may have lost precision to
/// underflow or overflowed in its squares; [`length`] and [`unit`] scale first there.
const PLAIN_NORM_MIN: Real = 1e-150;

/// The plain norm when it is exact to rounding (the ordinary case: then [`length`] and [`unit`]
/// give the same bits as `norm()` and `v / v.norm()`).
fn plain_norm(v: &Vector) -> Option<Real> {
    let n = v.norm();
    (n.is_finite() && n >= PLAIN_NORM_MIN).then_some(n)
}

/// The Euclidean length of `v` without overflow or underflow in the squares: when the plain norm
/// would over- or underflow, the coordinates are scaled by the largest magnitude first, as `hypot`
/// does, so a vector of finite coordinates of any size gets its true length (`+inf` only when
/// that length itself exceeds `f64::MAX`). NaN when a coordinate is NaN, `+inf` when one is
/// infinite.
pub fn length(v: &Vector) -> Real {
    if !v.iter().all(|x| x.is_finite()) {
        return v.iter().map(|x| x.abs()).sum();
    }
    if let Some(n) = plain_norm(v) {
        return n;
    }
    let largest = v.amax();
    if largest == 0.0 {
        return 0.0;
    }
    largest * (v / largest).norm()
}

/// The unit vector along `v`, computed robustly (scaled by the largest coordinate magnitude
/// first when the plain norm would over- or underflow, see [`length`]), or `None` when `v` is
/// zero or has a non-finite coordinate.
///
/// ```
/// use grasp::math::{Vector, unit};
/// let huge = unit(&Vector::new(1e155, 0.0, 0.0)).unwrap();
/// assert_eq!(huge, Vector::x());
/// assert!(unit(&Vector::zeros()).is_none());
/// assert!(unit(&Vector::new(f64::NAN, 1.0, 0.0)).is_none());
/// ```
pub fn unit(v: &Vector) -> Option<Vector> {
    if !v.iter().all(|x| x.is_finite()) {
        return None;
    }
    if let Some(n) = plain_norm(v) {
        return Some(v / n);
    }
    let largest = v.amax();
    if largest == 0.0 {
        return None;
    }
    let scaled = v / largest;
    Some(scaled / scaled.norm())
}

/// `v` itself when its plain norm is exact (so `v / v.norm()` is safe: the ordinary case, bits
/// unchanged), else the unit vector along it; `None` when `v` is zero or not finite. Measured
/// normals pass through this once, where they enter ([`crate::contact::enlisted_points`]).
pub fn well_scaled(v: &Vector) -> Option<Vector> {
    if v.iter().all(|x| x.is_finite()) && plain_norm(v).is_some() {
        return Some(*v);
    }
    unit(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn length_and_unit_survive_huge_and_tiny_coordinates() {
        for scale in [1e-200, 1e-9, 1.0, 1e155, 1e300] {
            let v = Vector::new(3.0, -4.0, 0.0) * scale;
            let rel = (length(&v) / (5.0 * scale) - 1.0).abs();
            assert!(rel < 1e-14, "scale {scale}: {}", length(&v));
            let u = unit(&v).unwrap();
            assert!(
                (u - Vector::new(0.6, -0.8, 0.0)).norm() < 1e-14,
                "scale {scale}: {u}"
            );
            let w = well_scaled(&v).unwrap();
            assert!((w / w.norm() - u).norm() < 1e-14, "scale {scale}: {w}");
        }
        assert_eq!(length(&Vector::zeros()), 0.0);
        assert_eq!(
            length(&Vector::new(Real::INFINITY, 0.0, 0.0)),
            Real::INFINITY
        );
        assert!(length(&Vector::new(Real::NAN, 0.0, 0.0)).is_nan());
        assert!(unit(&Vector::new(Real::INFINITY, 0.0, 0.0)).is_none());
        assert!(well_scaled(&Vector::zeros()).is_none());
        // The ordinary case keeps its bits.
        let v = Vector::new(0.3, -0.4, 1.2);
        assert_eq!(well_scaled(&v), Some(v));
        assert_eq!(unit(&v), Some(v / v.norm()));
    }
}
