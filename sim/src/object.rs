//! The objects: cylinders, cubes (boxes with independently drawn edges) and triangular prisms,
//! with rounded vertical edges, posed upright relative to the hand.
//!
//! # Frames (docs/design.md §2)
//!
//! - cylinder: origin at its centre, z along its axis; dimensions [radius, height];
//! - cube: origin at its centre, axes along its edges; dimensions [x, y, z];
//! - prism: the triangle (sides a, b, c) in the x-y plane with its centroid at the origin, side
//!   a parallel to x and the opposite vertex at +y, z along the extrusion; dimensions
//!   [a, b, c, height].
//!
//! Objects stand upright: the object's z is the hand's z (vertical); the pose is a translation
//! and a rotation about the vertical. The fingers work in the horizontal plane z = `plane_z`
//! of the hand frame, so the surface they touch is the object's cross-section there: a circle,
//! a rectangle or a triangle, each the Minkowski sum of an inner convex polygon and a disc of
//! radius r. For a cylinder the inner polygon is its axis point and r its radius; for cubes and
//! prisms r is the corner rounding (the vertical edges are rounded with radius r, the flat faces
//! stay exactly where the drawn dimensions put them).

use grasp::math::{Point, Pose, Real, Rotation, Vector};
use grasp::trial::{ObjectFamily, ObjectInfo};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// The most an object may be tilted from upright (radians) and still be simulated as upright:
/// 1°, where the section of a cylinder stretches by 0.015% and its axis, 5 cm above or below the
/// working plane, moves by 0.9 mm, within a recording's position noise. A re-probe of a recording
/// whose object is tilted more is refused by name (docs/decisions.md §5a).
pub const MAX_TILT: Real = std::f64::consts::PI / 180.0;

/// The angle (radians) between the z axis of an object posed `pose` and the hand's vertical:
/// NaN for a non-finite pose.
pub fn tilt(pose: &Pose) -> Real {
    let z = pose.rotation * Vector::z();
    z.z.clamp(-1.0, 1.0).acos()
}

/// A 2-D vector in the horizontal plane.
pub type Planar = nalgebra::Vector2<Real>;

/// The size distributions of the objects (metres). Every range [lo, hi] is sampled uniformly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObjectDistributions {
    /// Cylinder radius.
    pub cylinder_radius: [Real; 2],
    /// Cylinder height.
    pub cylinder_height: [Real; 2],
    /// Each cube edge, drawn independently.
    pub cube_edge: [Real; 2],
    /// The prism's nominal side s; each side is s·(1 + u), u uniform in ±`prism_side_spread`.
    pub prism_side: [Real; 2],
    /// Relative spread of the prism sides around the nominal (0.1: within ±10% of equilateral).
    pub prism_side_spread: Real,
    /// Prism height (extrusion).
    pub prism_height: [Real; 2],
    /// The object's horizontal offset from the grasp centre: uniform in a disc of this radius.
    pub position_jitter: Real,
}

impl Default for ObjectDistributions {
    fn default() -> Self {
        ObjectDistributions {
            cylinder_radius: [0.025, 0.045],
            cylinder_height: [0.08, 0.15],
            cube_edge: [0.05, 0.08],
            prism_side: [0.07, 0.10],
            prism_side_spread: 0.1,
            prism_height: [0.08, 0.15],
            position_jitter: 0.004,
        }
    }
}

fn uniform(rng: &mut impl Rng, range: [Real; 2]) -> Real {
    if range[1] > range[0] {
        rng.random_range(range[0]..range[1])
    } else {
        range[0]
    }
}

/// The horizontal cross-section of an object in its own frame: the Minkowski sum of a convex
/// polygon (counter-clockwise; a single point for a cylinder) and a disc of radius `radius`.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// The inner polygon's vertices (object frame, metres), counter-clockwise.
    pub inner: Vec<Planar>,
    /// The disc radius (metres), at least 1e-6 (a "sharp" corner is rounded by a micrometre so
    /// that every boundary point has one outward normal).
    pub radius: Real,
}

impl Section {
    /// The point of the inner polygon closest to `q`.
    pub fn closest_inner(&self, q: Planar) -> Planar {
        let n = self.inner.len();
        if n == 1 {
            return self.inner[0];
        }
        if n >= 3 {
            let inside = (0..n).all(|i| {
                let a = self.inner[i];
                let b = self.inner[(i + 1) % n];
                let e = b - a;
                e.x * (q - a).y - e.y * (q - a).x >= 0.0
            });
            if inside {
                return q;
            }
        }
        let mut best = self.inner[0];
        let mut best_d = Real::INFINITY;
        for i in 0..n {
            let a = self.inner[i];
            let b = self.inner[(i + 1) % n];
            let e = b - a;
            let t = ((q - a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
            let p = a + e * t;
            let d = (q - p).norm_squared();
            if d < best_d {
                best_d = d;
                best = p;
            }
        }
        best
    }

    /// Distance from `q` to the inner polygon (the section is {q : distance ≤ radius}).
    pub fn distance_inner(&self, q: Planar) -> Real {
        (q - self.closest_inner(q)).norm()
    }

    /// The outward unit normal at boundary point `p` (or the normal of the boundary point
    /// nearest to `p`, for `p` outside the inner polygon).
    pub fn normal_at(&self, p: Planar) -> Planar {
        let d = p - self.closest_inner(p);
        let len = d.norm();
        if len > 0.0 { d / len } else { Planar::x() }
    }

    /// The boundary point on the ray from `origin` (inside the section) along unit `dir`.
    ///
    /// In closed form: the section is the union of the discs at the inner polygon's vertices and
    /// the rectangles that sweep its edges out by the radius, so the ray leaves it where it
    /// leaves the last of them.
    pub fn ray_cast(&self, origin: Planar, dir: Planar) -> Planar {
        let r = self.radius;
        let n = self.inner.len();
        let mut exit: Real = 0.0;
        for v in &self.inner {
            let m = origin - v;
            let b = m.dot(&dir);
            let disc = b * b - (m.norm_squared() - r * r);
            if disc >= 0.0 {
                exit = exit.max(-b + disc.sqrt());
            }
        }
        let edges = match n {
            0 | 1 => 0,
            2 => 1,
            _ => n,
        };
        for i in 0..edges {
            let a = self.inner[i];
            let e = self.inner[(i + 1) % n] - a;
            let length = e.norm();
            if length < 1e-15 {
                continue;
            }
            let along = e / length;
            let across = Planar::new(along.y, -along.x);
            let m = origin - a;
            let mut span = (Real::NEG_INFINITY, Real::INFINITY);
            for (axis, lo, hi) in [(along, 0.0, length), (across, -r, r)] {
                let (p, v) = (m.dot(&axis), dir.dot(&axis));
                if v.abs() < 1e-300 {
                    if p < lo || p > hi {
                        span = (1.0, 0.0);
                    }
                    continue;
                }
                let (t0, t1) = ((lo - p) / v, (hi - p) / v);
                span = (span.0.max(t0.min(t1)), span.1.min(t0.max(t1)));
            }
            if span.0 <= span.1 {
                exit = exit.max(span.1);
            }
        }
        origin + dir * exit
    }

    /// The boundary point nearest to `q`.
    pub fn project(&self, q: Planar) -> Planar {
        let c = self.closest_inner(q);
        let d = q - c;
        if d.norm() > 1e-12 && self.distance_inner(q) > 0.0 {
            return c + d.normalize() * self.radius;
        }
        // q inside the inner polygon: the nearest boundary point lies straight out of the
        // nearest edge.
        let n = self.inner.len();
        let mut best = (Real::INFINITY, q);
        for i in 0..n {
            let a = self.inner[i];
            let b = self.inner[(i + 1) % n];
            let e = b - a;
            if e.norm() < 1e-15 {
                continue;
            }
            let outward = Planar::new(e.y, -e.x).normalize();
            let depth = (a - q).dot(&outward);
            if depth < best.0 {
                best = (depth, q + outward * (depth + self.radius));
            }
        }
        best.1
    }

    /// The inradius of the section (largest disc inside), about.
    pub fn inradius(&self) -> Real {
        let n = self.inner.len();
        if n < 3 {
            return self.radius;
        }
        let c: Planar = self.inner.iter().sum::<Planar>() / n as Real;
        let mut r = Real::INFINITY;
        for i in 0..n {
            let a = self.inner[i];
            let b = self.inner[(i + 1) % n];
            let e = b - a;
            let outward = Planar::new(e.y, -e.x).normalize();
            r = r.min((a - c).dot(&outward));
        }
        r + self.radius
    }
}

/// A simulated object: its family and dimensions, its pose in the hand frame, and its
/// cross-section.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// The family.
    pub family: ObjectFamily,
    /// Dimensions as in ObjectDescription (metres).
    pub dimensions: Vec<Real>,
    /// The object frame in the hand frame: a translation and a rotation about z.
    pub pose: Pose,
    /// The corner rounding (metres) it was built with.
    pub corner_rounding: Real,
    /// The cross-section in the object frame.
    pub section: Section,
}

/// The triangle with sides a, b, c in the frame of docs/design.md §2: centroid at the origin, side a
/// parallel to x, the opposite vertex at +y; vertices counter-clockwise.
pub fn prism_triangle(a: Real, b: Real, c: Real) -> [Planar; 3] {
    // B = (0, 0), C = (a, 0): side a; A opposite it, |AB| = c, |AC| = b.
    let ax = (a * a + c * c - b * b) / (2.0 * a);
    let ay = (c * c - ax * ax).max(0.0).sqrt();
    let (pa, pb, pc) = (Planar::new(ax, ay), Planar::zeros(), Planar::new(a, 0.0));
    let g = (pa + pb + pc) / 3.0;
    [pb - g, pc - g, pa - g]
}

impl Object {
    /// The object of `family` with `dimensions` at `pose`, its vertical edges rounded by
    /// `corner_rounding` (clamped to half the section's inradius). `None` when the dimensions
    /// do not describe such an object.
    pub fn new(
        family: ObjectFamily,
        dimensions: Vec<Real>,
        pose: Pose,
        corner_rounding: Real,
    ) -> Option<Object> {
        if dimensions.iter().any(|d| !d.is_finite() || *d <= 0.0) {
            return None;
        }
        let rounding = corner_rounding.max(0.0);
        let section = match family {
            ObjectFamily::Cylinder => {
                let [radius, _height] = dimensions[..] else {
                    return None;
                };
                Section {
                    inner: vec![Planar::zeros()],
                    radius,
                }
            }
            ObjectFamily::Cube => {
                let [x, y, _z] = dimensions[..] else {
                    return None;
                };
                let r = rounding.min(0.25 * x.min(y)).max(1e-6);
                let (hx, hy) = (0.5 * x - r, 0.5 * y - r);
                Section {
                    inner: vec![
                        Planar::new(-hx, -hy),
                        Planar::new(hx, -hy),
                        Planar::new(hx, hy),
                        Planar::new(-hx, hy),
                    ],
                    radius: r,
                }
            }
            ObjectFamily::Prism => {
                let [a, b, c, _h] = dimensions[..] else {
                    return None;
                };
                if a + b <= c || b + c <= a || a + c <= b {
                    return None;
                }
                let tri = prism_triangle(a, b, c);
                // incentre and inradius; shrink towards the incentre by r
                let (la, lb, lc) = (a, b, c); // opposite vertices A = tri[2], B = tri[0], C = tri[1]
                let incentre = (tri[2] * la + tri[0] * lb + tri[1] * lc) / (la + lb + lc);
                let s = 0.5 * (a + b + c);
                let area = (s * (s - a) * (s - b) * (s - c)).sqrt();
                let inradius = area / s;
                let r = rounding.min(0.5 * inradius).max(1e-6);
                let k = (inradius - r) / inradius;
                Section {
                    inner: tri.iter().map(|v| incentre + (v - incentre) * k).collect(),
                    radius: r,
                }
            }
        };
        Some(Object {
            family,
            dimensions,
            pose,
            corner_rounding: rounding,
            section,
        })
    }

    /// Draws an object of `family` from `dist`, upright, rotated uniformly about the vertical,
    /// offset horizontally within `dist.position_jitter` of the grasp centre, its centre at a
    /// height within a quarter of its height of the hand's plane `plane_z`.
    pub fn sample(
        family: ObjectFamily,
        dist: &ObjectDistributions,
        corner_rounding: Real,
        plane_z: Real,
        rng: &mut impl Rng,
    ) -> Object {
        let dimensions = match family {
            ObjectFamily::Cylinder => vec![
                uniform(rng, dist.cylinder_radius),
                uniform(rng, dist.cylinder_height),
            ],
            ObjectFamily::Cube => (0..3).map(|_| uniform(rng, dist.cube_edge)).collect(),
            ObjectFamily::Prism => {
                let s = uniform(rng, dist.prism_side);
                let spread = dist.prism_side_spread.abs();
                let mut d: Vec<Real> = (0..3)
                    .map(|_| s * (1.0 + uniform(rng, [-spread, spread])))
                    .collect();
                d.push(uniform(rng, dist.prism_height));
                d
            }
        };
        let height = *dimensions.last().expect("dimensions");
        let yaw = rng.random_range(0.0..std::f64::consts::TAU);
        let rho = dist.position_jitter * rng.random::<Real>().sqrt();
        let theta = rng.random_range(0.0..std::f64::consts::TAU);
        let z = plane_z + uniform(rng, [-0.25 * height, 0.25 * height]);
        let pose = Pose::from_parts(
            nalgebra::Translation3::new(rho * theta.cos(), rho * theta.sin(), z),
            Rotation::from_axis_angle(&Vector::z_axis(), yaw),
        );
        Object::new(family, dimensions, pose, corner_rounding)
            .expect("sampled dimensions are valid")
    }

    /// The object from a recording's description (for re-probing); `None` when the label is
    /// not a simulator family or the dimensions do not fit it.
    pub fn from_info(info: &ObjectInfo, corner_rounding: Real) -> Option<Object> {
        let family = ObjectFamily::from_label(&info.label)?;
        Object::new(family, info.dimensions.clone(), info.pose, corner_rounding)
    }

    /// The description a recording carries.
    pub fn info(&self) -> ObjectInfo {
        ObjectInfo {
            label: self.family.label().to_owned(),
            dimensions: self.dimensions.clone(),
            pose: self.pose,
            mesh_uri: String::new(),
        }
    }

    fn to_object_plane(&self, p: Planar) -> Planar {
        let local =
            self.pose
                .inverse_transform_point(&Point::new(p.x, p.y, self.pose.translation.z));
        Planar::new(local.x, local.y)
    }

    fn to_hand(&self, q: Planar, z: Real) -> Point {
        let local_z = z - self.pose.translation.z;
        self.pose.transform_point(&Point::new(q.x, q.y, local_z))
    }

    fn to_hand_dir(&self, n: Planar) -> Vector {
        self.pose.transform_vector(&Vector::new(n.x, n.y, 0.0))
    }

    /// The surface point (hand frame) on the ray from the hand's grasp centre (0, 0, plane_z)
    /// at polar angle `phi` (radians, about +z from +x) in the plane z = `plane_z`, and the
    /// outward unit normal there.
    pub fn surface_at_angle(&self, phi: Real, plane_z: Real) -> (Point, Vector) {
        let origin = self.to_object_plane(Planar::zeros());
        let dir_hand = Vector::new(phi.cos(), phi.sin(), 0.0);
        let dir = self.pose.inverse_transform_vector(&dir_hand);
        let q = self
            .section
            .ray_cast(origin, Planar::new(dir.x, dir.y).normalize());
        (
            self.to_hand(q, plane_z),
            self.to_hand_dir(self.section.normal_at(q)),
        )
    }

    /// The surface point of the plane z = `plane_z` nearest to `p` (hand frame), and its
    /// outward normal.
    pub fn project(&self, p: &Point, plane_z: Real) -> (Point, Vector) {
        let q = self
            .section
            .project(self.to_object_plane(Planar::new(p.x, p.y)));
        (
            self.to_hand(q, plane_z),
            self.to_hand_dir(self.section.normal_at(q)),
        )
    }

    /// Whether the grasp centre lies inside the section (then every polar angle meets the
    /// surface exactly once).
    pub fn contains_grasp_centre(&self) -> bool {
        let origin = self.to_object_plane(Planar::zeros());
        self.section.distance_inner(origin) < self.section.radius
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn prism_frame_is_the_design_frame() {
        let tri = prism_triangle(0.06, 0.055, 0.065);
        let g: Planar = tri.iter().sum::<Planar>() / 3.0;
        assert!(g.norm() < 1e-12);
        // side a (B→C) parallel to x, length a; opposite vertex above it
        assert!((tri[1] - tri[0]).y.abs() < 1e-12);
        assert!(((tri[1] - tri[0]).x - 0.06).abs() < 1e-12);
        assert!(tri[2].y > 0.0);
        assert!(((tri[2] - tri[1]).norm() - 0.055).abs() < 1e-12);
        assert!(((tri[2] - tri[0]).norm() - 0.065).abs() < 1e-12);
    }

    #[test]
    fn faces_stay_where_the_dimensions_put_them() {
        let cube = Object::new(
            ObjectFamily::Cube,
            vec![0.06, 0.05, 0.07],
            Pose::identity(),
            0.004,
        )
        .unwrap();
        let (p, n) = cube.surface_at_angle(0.0, 0.0);
        assert!((p.x - 0.03).abs() < 1e-9 && (n - Vector::x()).norm() < 1e-9);
        let (p, n) = cube.surface_at_angle(std::f64::consts::FRAC_PI_2, 0.0);
        assert!((p.y - 0.025).abs() < 1e-9 && (n - Vector::y()).norm() < 1e-9);
        // a rounded corner: normal along the diagonal of the rounding circle
        let (_, n) = cube.surface_at_angle(0.0_f64.atan2(1.0) + (0.025f64).atan2(0.03), 0.0);
        assert!(n.x > 0.1 && n.y > 0.1);
        let prism = Object::new(
            ObjectFamily::Prism,
            vec![0.06, 0.06, 0.06, 0.1],
            Pose::identity(),
            0.002,
        )
        .unwrap();
        // side a at the bottom: y = −inradius of the equilateral triangle
        let (p, n) = prism.surface_at_angle(-std::f64::consts::FRAC_PI_2, 0.0);
        assert!((p.y + 0.06 / (2.0 * 3f64.sqrt())).abs() < 1e-9);
        assert!((n + Vector::y()).norm() < 1e-9);
    }

    #[test]
    fn surface_points_lie_on_the_surface_and_normals_point_out() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let dist = ObjectDistributions::default();
        for family in ObjectFamily::ALL {
            for _ in 0..20 {
                let obj = Object::sample(family, &dist, 0.003, 0.0, &mut rng);
                assert!(obj.contains_grasp_centre());
                for k in 0..36 {
                    let phi = k as f64 * 10f64.to_radians();
                    let (p, n) = obj.surface_at_angle(phi, 0.0);
                    assert!(p.z.abs() < 1e-12 && n.z.abs() < 1e-12);
                    let q = obj.to_object_plane(Planar::new(p.x, p.y));
                    let d = obj.section.distance_inner(q);
                    assert!((d - obj.section.radius).abs() < 1e-9);
                    // the ray direction and the outward normal agree in sign
                    assert!(n.dot(&Vector::new(phi.cos(), phi.sin(), 0.0)) > 0.0);
                    let (pp, nn) = obj.project(&(p + n * 0.002), 0.0);
                    assert!((pp - p).norm() < 1e-6 && (nn - n).norm() < 1e-6);
                    let (pp, _) = obj.project(&(p - n * 0.001), 0.0);
                    assert!((pp - p).norm() < 1e-6, "{family:?} {pp} {p}");
                }
            }
        }
    }

    /// The ray cast by bisection on the distance to the inner polygon: the reference.
    fn ray_cast_by_bisection(section: &Section, origin: Planar, dir: Planar) -> Planar {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if section.distance_inner(origin + dir * mid) <= section.radius {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        origin + dir * lo
    }

    #[test]
    fn the_closed_form_ray_cast_is_the_bisection() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let dist = ObjectDistributions::default();
        let mut sections: Vec<Section> = ObjectFamily::ALL
            .iter()
            .flat_map(|&family| {
                (0..10)
                    .map(|_| Object::sample(family, &dist, 0.003, 0.0, &mut rng).section)
                    .collect::<Vec<_>>()
            })
            .collect();
        // A segment (a degenerate polygon) and sharp corners.
        sections.push(Section {
            inner: vec![Planar::new(-0.02, 0.0), Planar::new(0.02, 0.0)],
            radius: 0.01,
        });
        sections.push(Section {
            inner: vec![
                Planar::new(-0.03, -0.02),
                Planar::new(0.03, -0.02),
                Planar::new(0.0, 0.03),
            ],
            radius: 1e-6,
        });
        for section in &sections {
            for k in 0..72 {
                let phi = k as f64 * 5f64.to_radians() + 0.013;
                let dir = Planar::new(phi.cos(), phi.sin());
                for origin in [
                    Planar::zeros(),
                    Planar::new(0.004, -0.003),
                    Planar::new(-0.002, 0.005),
                ] {
                    let exact = section.ray_cast(origin, dir);
                    let reference = ray_cast_by_bisection(section, origin, dir);
                    assert!(
                        (exact - reference).norm() < 1e-12,
                        "{section:?} from {origin} along {dir}: {exact} vs {reference}"
                    );
                }
            }
        }
    }

    #[test]
    fn info_round_trips() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let obj = Object::sample(
            ObjectFamily::Prism,
            &ObjectDistributions::default(),
            0.003,
            0.0,
            &mut rng,
        );
        let back = Object::from_info(&obj.info(), 0.003).unwrap();
        assert_eq!(back, obj);
    }
}
