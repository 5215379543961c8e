//! The 3-D world's objects (docs/world.md): the simulator's families as solids in any pose, and
//! triangle meshes, with the geometric queries of `parry3d` on them.
//!
//! A solid of a family is the planar world's object swept in 3-D, so that the planar world is
//! its section: a cylinder of the object's radius and height; a box or a triangular prism
//! whose *inner* shape (the planar section's inner polygon, extruded to the height less the
//! rounding) is rounded by the section's radius, which rounds every edge by the planar world's
//! corner rounding and leaves the faces where the drawn dimensions put them. Between its caps'
//! roundings, a solid's horizontal section through an upright object is exactly the planar
//! object's section.
//!
//! A fingertip touches a solid where a ray coming from outside towards the grasp centre first
//! meets it ([`Solid::surface_towards`]): for a convex solid that contains the centre, the one
//! boundary point in that direction; for a mesh that is not convex, the outermost surface a
//! fingertip approaching the centre meets.

use grasp::math::{Point, Pose, Real, Rotation, Vector};
use grasp::trial::ObjectFamily;
use parry3d_f64::math::Vector as PVector;
use parry3d_f64::query::{PointQuery, Ray, RayCast};
use parry3d_f64::shape::{ConvexPolyhedron, Cuboid, Cylinder, RoundShape, TriMesh, TriMeshFlags};

use crate::object::Object;

/// The shape in its own (parry) frame.
#[derive(Clone)]
enum Shape {
    /// Parry's cylinders stand along their y axis: the solid's frame turns the object's z onto it.
    /// Parry's shape answers [`Solid::contains`], [`cast_cylinder`] the ray casts.
    Cylinder(Cylinder),
    /// A box: parry's shape (for [`Solid::contains`]) and the same solid in closed form (for
    /// ray casts).
    Box(RoundShape<Cuboid>, RoundedPrism),
    /// A triangular prism, the same way.
    Prism(RoundShape<ConvexPolyhedron>, RoundedPrism),
    Mesh(TriMesh),
}

/// A convex polygon (counter-clockwise in the frame's xy plane) extruded over
/// [-half_height, half_height] in z and rounded by `radius`: a box or a triangular prism of
/// the families, parry's `RoundShape`s of them, with a ray cast in closed form. The rounded
/// solid's boundary lies on the inner shape's faces pushed out by the radius, on cylinders about
/// its edges and on spheres about its vertices, and all of them lie in the solid: a ray from
/// outside first meets it at the first of their hits. Parry casts a ray on a round shape by
/// iterations of GJK; this is exact to rounding, and several times cheaper.
#[derive(Debug, Clone)]
struct RoundedPrism {
    polygon: Vec<Vector>,
    half_height: Real,
    radius: Real,
}

/// The first entry (ray parameter) of the ray `origin + t·direction` (unit direction) into the
/// ball of `radius` about `centre`, with its outward normal.
fn ray_sphere(
    origin: &Vector,
    direction: &Vector,
    centre: &Vector,
    radius: Real,
) -> Option<(Real, Vector)> {
    let m = origin - centre;
    let b = m.dot(direction);
    let c = m.norm_squared() - radius * radius;
    let disc = b * b - c;
    if disc < 0.0 || b > 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    let normal = (m + direction * t).try_normalize(0.0)?;
    Some((t, normal))
}

/// The first entry of the ray into the cylinder of `radius` about the segment from `a` along
/// the unit `axis` for `length`, on its round side, with its outward normal.
fn ray_cylinder(
    origin: &Vector,
    direction: &Vector,
    a: &Vector,
    axis: &Vector,
    length: Real,
    radius: Real,
) -> Option<(Real, Vector)> {
    let m = origin - a;
    let m_across = m - axis * m.dot(axis);
    let d_across = direction - axis * direction.dot(axis);
    let qa = d_across.norm_squared();
    if qa < 1e-18 {
        return None; // along the axis: the caps are other surfaces' (faces, spheres)
    }
    let qb = m_across.dot(&d_across);
    let qc = m_across.norm_squared() - radius * radius;
    let disc = qb * qb - qa * qc;
    if disc < 0.0 || qb > 0.0 {
        return None;
    }
    // The smaller root, without the cancellation of -b - sqrt(disc) when b is small: c / q.
    let q = -qb + disc.sqrt();
    let t = if qc > 0.0 {
        qc / q
    } else {
        (-qb - disc.sqrt()) / qa
    };
    let along = (m + direction * t).dot(axis);
    if !(0.0..=length).contains(&along) {
        return None;
    }
    let normal = (m_across + d_across * t).try_normalize(0.0)?;
    Some((t, normal))
}

/// The first hit of the ray `origin + t·direction` (unit direction, origin outside) within
/// `max` on the cylinder of `radius` about the y axis over [-half_height, half_height], with its
/// outward normal: its round side or a cap, in closed form (parry's cast is iterative).
fn cast_cylinder(
    origin: &Vector,
    direction: &Vector,
    half_height: Real,
    radius: Real,
    max: Real,
) -> Option<(Real, Vector)> {
    let side = ray_cylinder(
        origin,
        direction,
        &Vector::new(0.0, -half_height, 0.0),
        &Vector::y(),
        2.0 * half_height,
        radius,
    );
    let cap = |normal: Vector| {
        let towards = normal.dot(direction);
        if towards >= 0.0 {
            return None;
        }
        let t = (half_height - normal.dot(origin)) / towards;
        let x = origin + direction * t;
        (x.x * x.x + x.z * x.z <= radius * radius).then_some((t, normal))
    };
    [side, cap(Vector::y()), cap(-Vector::y())]
        .into_iter()
        .flatten()
        .filter(|&(t, _)| (0.0..=max).contains(&t))
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

impl RoundedPrism {
    /// The first hit of the ray `origin + t·direction` (unit direction, origin outside the
    /// solid) with the solid, no farther than `max`, and the outward unit normal there.
    fn cast(&self, origin: &Vector, direction: &Vector, max: Real) -> Option<(Real, Vector)> {
        let (h, r) = (self.half_height, self.radius);
        let n = self.polygon.len();
        let mut best: Option<(Real, Vector)> = None;
        let mut consider = |hit: Option<(Real, Vector)>| {
            if let Some((t, normal)) = hit
                && t >= 0.0
                && t <= max
                && best.is_none_or(|(b, _)| t < b)
            {
                best = Some((t, normal));
            }
        };
        // A face pushed out along its outward `normal` by r: the plane normal·x = offset + r,
        // met from outside where the point, taken back by r, lies on the face (`on_face`).
        let face = |normal: Vector, offset: Real, on_face: &dyn Fn(&Vector) -> bool| {
            let towards = normal.dot(direction);
            if towards >= 0.0 {
                return None;
            }
            let t = (offset + r - normal.dot(origin)) / towards;
            let x = origin + direction * t;
            on_face(&(x - normal * r)).then_some((t, normal))
        };
        let inside_polygon = |x: &Vector| {
            (0..n).all(|i| {
                let a = self.polygon[i];
                let e = self.polygon[(i + 1) % n] - a;
                e.x * (x.y - a.y) - e.y * (x.x - a.x) >= 0.0
            })
        };
        consider(face(Vector::z(), h, &inside_polygon));
        consider(face(-Vector::z(), h, &inside_polygon));
        for i in 0..n {
            let a = self.polygon[i];
            let edge = self.polygon[(i + 1) % n] - a;
            let length = edge.norm();
            if length <= 0.0 {
                continue;
            }
            let along = edge / length;
            let outward = Vector::new(along.y, -along.x, 0.0);
            consider(face(outward, outward.dot(&a), &|x: &Vector| {
                let s = (x - a).dot(&along);
                (0.0..=length).contains(&s) && x.z.abs() <= h
            }));
            if r > 0.0 {
                for z in [-h, h] {
                    let start = Vector::new(a.x, a.y, z);
                    consider(ray_cylinder(origin, direction, &start, &along, length, r));
                    consider(ray_sphere(origin, direction, &start, r));
                }
                if h > 0.0 {
                    let bottom = Vector::new(a.x, a.y, -h);
                    consider(ray_cylinder(
                        origin,
                        direction,
                        &bottom,
                        &Vector::z(),
                        2.0 * h,
                        r,
                    ));
                }
            }
        }
        best
    }
}

impl std::fmt::Debug for Shape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Shape::Cylinder(_) => "Cylinder",
            Shape::Box(..) => "Box",
            Shape::Prism(..) => "Prism",
            Shape::Mesh(_) => "Mesh",
        })
    }
}

/// A solid object posed in the hand frame.
#[derive(Debug, Clone)]
pub struct Solid {
    shape: Shape,
    /// The shape's frame in the hand frame (the object's pose, and for a cylinder the turn of
    /// its axis onto parry's y).
    frame: Pose,
    /// A radius about the frame's origin that encloses the shape.
    bound: Real,
}

fn to_parry(v: &Vector) -> PVector {
    PVector::new(v.x, v.y, v.z)
}

fn from_parry(v: PVector) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

impl Solid {
    /// The solid of a simulator object (its family, dimensions, pose and rounding), posed as
    /// the object is: tilted or lying on a side as its pose says.
    pub fn of_object(object: &Object) -> Solid {
        let section = &object.section;
        let r = section.radius;
        let height = *object.dimensions.last().expect("an object has dimensions");
        let half = 0.5 * height;
        let (shape, turn) = match object.family {
            ObjectFamily::Cylinder => (
                Shape::Cylinder(Cylinder::new(half, r)),
                Rotation::from_axis_angle(&Vector::x_axis(), std::f64::consts::FRAC_PI_2),
            ),
            ObjectFamily::Cube => {
                let hx = section.inner.iter().map(|v| v.x.abs()).fold(0.0, Real::max);
                let hy = section.inner.iter().map(|v| v.y.abs()).fold(0.0, Real::max);
                let hz = (half - r).max(0.0);
                let exact = RoundedPrism {
                    polygon: [(hx, -hy), (hx, hy), (-hx, hy), (-hx, -hy)]
                        .map(|(x, y)| Vector::new(x, y, 0.0))
                        .to_vec(),
                    half_height: hz,
                    radius: r,
                };
                (
                    Shape::Box(
                        RoundShape {
                            inner_shape: Cuboid::new(PVector::new(hx, hy, hz)),
                            border_radius: r,
                        },
                        exact,
                    ),
                    Rotation::identity(),
                )
            }
            ObjectFamily::Prism => {
                let hz = (half - r).max(1e-9);
                let points: Vec<PVector> = section
                    .inner
                    .iter()
                    .flat_map(|v| [PVector::new(v.x, v.y, -hz), PVector::new(v.x, v.y, hz)])
                    .collect();
                let hull = ConvexPolyhedron::from_convex_hull(&points)
                    .expect("a prism's six points have a hull");
                let exact = RoundedPrism {
                    polygon: section
                        .inner
                        .iter()
                        .map(|v| Vector::new(v.x, v.y, 0.0))
                        .collect(),
                    half_height: hz,
                    radius: r,
                };
                (
                    Shape::Prism(
                        RoundShape {
                            inner_shape: hull,
                            border_radius: r,
                        },
                        exact,
                    ),
                    Rotation::identity(),
                )
            }
        };
        let reach = section.inner.iter().map(|v| v.norm()).fold(0.0, Real::max) + r;
        Solid {
            shape,
            frame: object.pose * Pose::from_parts(nalgebra::Translation3::identity(), turn),
            bound: reach.hypot(half) * 1.01 + 1e-6,
        }
    }

    /// The solid of a triangle mesh (vertices in the object's frame, in the mesh file's units
    /// times `scale`, per axis) posed at `pose`. Triangles may wind either way, as long as they
    /// all wind the same way: a mesh whose signed volume is negative is turned inside out.
    /// `None` when parry cannot build it (no triangle, an index out of range, a vertex or scale
    /// that is not finite, or a degenerate mesh).
    pub fn mesh(mesh: &crate::mesh::MeshData, scale: [Real; 3], pose: Pose) -> Option<Solid> {
        let finite = |v: &[Real]| v.iter().all(|c| c.is_finite());
        if mesh.triangles.is_empty()
            || !finite(&scale)
            || mesh.vertices.iter().any(|v| !finite(v.coords.as_slice()))
        {
            return None;
        }
        let n = mesh.vertices.len() as u64;
        if mesh.triangles.iter().flatten().any(|&i| u64::from(i) >= n) {
            return None;
        }
        let vertices: Vec<Vector> = mesh
            .vertices
            .iter()
            .map(|v| Vector::new(v.x * scale[0], v.y * scale[1], v.z * scale[2]))
            .collect();
        let volume: Real = mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| vertices[i as usize]);
                a.dot(&b.cross(&c))
            })
            .sum();
        let triangles = if volume < 0.0 {
            mesh.triangles.iter().map(|&[a, b, c]| [a, c, b]).collect()
        } else {
            mesh.triangles.clone()
        };
        let bound = vertices.iter().map(Vector::norm).fold(0.0, Real::max);
        let flags = TriMeshFlags::MERGE_DUPLICATE_VERTICES
            | TriMeshFlags::DELETE_DEGENERATE_TRIANGLES
            | TriMeshFlags::ORIENTED;
        let mesh =
            TriMesh::with_flags(vertices.iter().map(to_parry).collect(), triangles, flags).ok()?;
        Some(Solid {
            shape: Shape::Mesh(mesh),
            frame: pose,
            bound: bound * 1.01 + 1e-6,
        })
    }

    /// The first hit of the ray `origin + t·direction` (shape frame, unit direction, origin
    /// outside) within `max`, and the outward normal there.
    fn ray_local(&self, origin: &Vector, direction: &Vector, max: Real) -> Option<(Real, Vector)> {
        let ray = || Ray::new(to_parry(origin), to_parry(direction));
        let hit = match &self.shape {
            Shape::Box(_, exact) | Shape::Prism(_, exact) => {
                return exact.cast(origin, direction, max);
            }
            Shape::Cylinder(s) => {
                return cast_cylinder(origin, direction, s.half_height, s.radius, max);
            }
            Shape::Mesh(s) => s.cast_local_ray_and_get_normal(&ray(), max, true),
        }?;
        Some((hit.time_of_impact, from_parry(hit.normal)))
    }

    /// Where a fingertip coming from outside along `-direction`, towards `centre` (hand frame),
    /// first touches the solid, and the outward unit normal there; `None` when that ray misses
    /// it (or the direction is not a direction).
    pub fn surface_towards(&self, centre: &Point, direction: &Vector) -> Option<(Point, Vector)> {
        let u = direction.try_normalize(1e-12)?;
        let c = self.frame.inverse_transform_point(centre);
        let u_local = self.frame.inverse_transform_vector(&u);
        // Start outside the bounding sphere, on the far side of the centre's projection.
        let start_distance = c.coords.norm() + self.bound + 1e-3;
        let origin = c + u_local * start_distance;
        let (t, normal) = self.ray_local(&origin.coords, &-u_local, 2.0 * start_distance)?;
        let hit = origin - u_local * t;
        let n = normal.try_normalize(1e-12)?;
        Some((
            self.frame.transform_point(&hit),
            self.frame.transform_vector(&n),
        ))
    }

    /// Whether `point` (hand frame) lies inside the solid.
    pub fn contains(&self, point: &Point) -> bool {
        let p = to_parry(&self.frame.inverse_transform_point(point).coords);
        match &self.shape {
            Shape::Cylinder(s) => s.contains_local_point(p),
            Shape::Box(s, _) => s.contains_local_point(p),
            Shape::Prism(s, _) => s.contains_local_point(p),
            Shape::Mesh(s) => s.contains_local_point(p),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    use crate::object::ObjectDistributions;
    use parry3d_f64::query::RayIntersection;
    use rand::SeedableRng;

    /// An upright solid's horizontal rays through the grasp centre meet it where the planar
    /// world's closed form does, with the same normal.
    #[test]
    fn an_upright_solid_is_its_planar_section_between_its_caps() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let dist = ObjectDistributions::default();
        for family in ObjectFamily::ALL {
            for _ in 0..30 {
                let object = Object::sample(family, &dist, 0.001, 0.0, &mut rng);
                let solid = Solid::of_object(&object);
                assert!(solid.contains(&Point::origin()));
                for k in 0..72 {
                    let phi = (k as Real * 5.0 + 0.3).to_radians();
                    let (p, n) = object.surface_at_angle(phi, 0.0);
                    let u = Vector::new(phi.cos(), phi.sin(), 0.0);
                    let (q, m) = solid.surface_towards(&Point::origin(), &u).unwrap();
                    assert!(
                        (p - q).norm() < 1e-8,
                        "{family:?} {phi}: {:?} vs {:?}",
                        p.coords.as_slice(),
                        q.coords.as_slice()
                    );
                    assert!(
                        (n - m).norm() < 1e-3,
                        "{family:?} {phi}: {:?} vs {:?}",
                        n.as_slice(),
                        m.as_slice()
                    );
                }
            }
        }
    }

    /// The closed-form ray casts of the families meet each solid exactly where its surface is
    /// (on the boundary, with the boundary's normal there, and outside just before), and where
    /// parry's iterative cast on the same shape meets it (within parry's tolerance).
    #[test]
    fn the_families_are_met_exactly_where_parry_meets_them() {
        use rand::Rng;
        type Cast<'a> = Box<dyn Fn(&Ray, Real) -> Option<RayIntersection> + 'a>;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let dist = ObjectDistributions::default();
        let mut hits = BTreeMap::<ObjectFamily, [usize; 4]>::new();
        let mut grazes = 0;
        for family in ObjectFamily::ALL {
            for round in 0..40 {
                // Rounded by a micrometre up to the largest rounding, upright and tilted.
                let rounding = [0.001, 1e-6, 0.004, 0.0][round % 4];
                let mut object = Object::sample(family, &dist, rounding, 0.0, &mut rng);
                let axis = nalgebra::Unit::new_normalize(Vector::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ));
                object.pose = Pose::from_parts(
                    nalgebra::Translation3::new(0.003, -0.002, 0.001),
                    Rotation::from_axis_angle(&axis, rng.random_range(0.0..1.5)),
                );
                let solid = Solid::of_object(&object);
                let section = &object.section;
                let (parry, outside): (Cast, Outside) = match &solid.shape {
                    Shape::Cylinder(c) => (
                        Box::new(|ray, max| c.cast_local_ray_and_get_normal(ray, max, true)),
                        Box::new(|x: &Vector| {
                            let radial = x.x.hypot(x.z) - c.radius;
                            let axial = x.y.abs() - c.half_height;
                            if radial > axial {
                                (radial, Vector::new(x.x, 0.0, x.z).normalize())
                            } else {
                                (axial, Vector::y() * x.y.signum())
                            }
                        }),
                    ),
                    Shape::Box(p, e) => (
                        Box::new(|ray, max| p.cast_local_ray_and_get_normal(ray, max, true)),
                        rounded(section, e),
                    ),
                    Shape::Prism(p, e) => (
                        Box::new(|ray, max| p.cast_local_ray_and_get_normal(ray, max, true)),
                        rounded(section, e),
                    ),
                    _ => panic!("{family:?} is a family's solid"),
                };
                let tally = hits.entry(family).or_default();
                for k in 0..200 {
                    let u = Vector::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    )
                    .normalize();
                    // Inside the solid, or out of it (where some rays miss).
                    let spread = if k % 2 == 0 { 0.01 } else { 0.06 };
                    let centre = Point::new(
                        rng.random_range(-spread..spread),
                        rng.random_range(-spread..spread),
                        rng.random_range(-spread..spread),
                    );
                    let c = solid.frame.inverse_transform_point(&centre).coords;
                    let u_local = solid.frame.inverse_transform_vector(&u);
                    let start = c.norm() + solid.bound + 1e-3;
                    let origin = c + u_local * start;
                    let ours = solid.ray_local(&origin, &-u_local, 2.0 * start);
                    let ray = Ray::new(to_parry(&origin), to_parry(&-u_local));
                    let theirs = parry(&ray, 2.0 * start);
                    let what = format!("{family:?} round {round} ray {k}");
                    match (ours, theirs) {
                        (Some((t, normal)), Some(hit)) => {
                            tally[0] += 1;
                            let x = origin - u_local * t;
                            let (d, expected) = outside(&x);
                            assert!(d.abs() < 1e-12, "{what}: {d} off the surface");
                            assert!((normal.norm() - 1.0).abs() < 1e-12, "{what}");
                            if section.radius > 1e-5 || family == ObjectFamily::Cylinder {
                                assert!((expected - normal).norm() < 1e-9, "{what}");
                            }
                            let before = origin - u_local * (t - 1e-9);
                            assert!(outside(&before).0 > 0.0, "{what}: inside before the hit");
                            // Parry's GJK stops within its tolerance: up to about 1e-5 m
                            // inside near a vertex, where this cast meets the sphere exactly.
                            assert!(
                                (t - hit.time_of_impact).abs() < 5e-5,
                                "{what}: {t} against parry's {}",
                                hit.time_of_impact
                            );
                            if (from_parry(hit.normal) - normal).norm() < 1e-3 {
                                tally[1] += 1;
                            }
                            if (t - hit.time_of_impact).abs() < 1e-7 {
                                tally[3] += 1;
                            }
                        }
                        (None, None) => tally[2] += 1,
                        (ours, theirs) => {
                            // A ray that grazes the solid within parry's tolerance, which one
                            // cast calls a hit and the other a miss: how near it passes.
                            let steps = 100_000;
                            let nearest = (0..=steps)
                                .map(|i| {
                                    let t = 2.0 * start * i as Real / steps as Real;
                                    outside(&(origin - u_local * t)).0.abs()
                                })
                                .fold(Real::INFINITY, Real::min);
                            assert!(
                                nearest < 2e-5,
                                "{what}: ours {ours:?}, parry's {theirs:?}, {nearest} from it"
                            );
                            grazes += 1;
                        }
                    }
                }
            }
        }
        // Most rays hit, some miss, a few graze; parry's hits and normals agree but for those
        // near an edge or vertex where its iterations stop short.
        assert!(grazes < 10, "{grazes} rays graze a solid");
        for (family, [hit, normal_agrees, missed, hit_agrees]) in hits {
            assert!(
                hit > 3_000
                    && missed > 600
                    && normal_agrees * 100 > hit * 95
                    && hit_agrees * 100 > hit * 95,
                "{family:?}: {hit} hits ({normal_agrees} normals and {hit_agrees} hits as \
                 parry's), {missed} misses"
            );
        }
    }

    /// How far a point (shape frame) is outside a solid (0 on its boundary, negative inside),
    /// and the outward normal of the boundary nearest it.
    type Outside<'a> = Box<dyn Fn(&Vector) -> (Real, Vector) + 'a>;

    /// [`Outside`] of a rounded prism.
    fn rounded<'a>(section: &'a crate::object::Section, exact: &'a RoundedPrism) -> Outside<'a> {
        let (h, r) = (exact.half_height, exact.radius);
        Box::new(move |x: &Vector| {
            let q = section.closest_inner(crate::object::Planar::new(x.x, x.y));
            let near = Vector::new(q.x, q.y, x.z.clamp(-h, h));
            let d = (x - near).norm();
            (d - r, (x - near) / d)
        })
    }

    #[test]
    fn a_tilted_cylinder_is_met_on_its_tilted_surface() {
        use grasp::math::Pose;
        let upright = Object::new(
            ObjectFamily::Cylinder,
            vec![0.03, 0.12],
            Pose::identity(),
            0.001,
        )
        .unwrap();
        let tilt = Rotation::from_axis_angle(&Vector::y_axis(), 30f64.to_radians());
        let tilted = Object {
            pose: Pose::from_parts(nalgebra::Translation3::identity(), tilt),
            ..upright
        };
        let solid = Solid::of_object(&tilted);
        // Along +y the axis does not lean: the radius; along +x the section is an ellipse
        // whose half-axis is r / cos 30°.
        let (p, _) = solid
            .surface_towards(&Point::origin(), &Vector::y())
            .unwrap();
        assert!((p.y - 0.03).abs() < 1e-7);
        let (p, n) = solid
            .surface_towards(&Point::origin(), &Vector::x())
            .unwrap();
        assert!((p.x - 0.03 / 30f64.to_radians().cos()).abs() < 1e-7);
        assert!((n - tilt * Vector::x()).norm() < 1e-6);
        // Straight down, the ray leaves the leaning side at r / sin 30° (the caps are farther).
        let (p, n) = solid
            .surface_towards(&Point::origin(), &-Vector::z())
            .unwrap();
        assert!((p.z + 0.06).abs() < 1e-7 && (n - tilt * Vector::x()).norm() < 1e-6);
    }

    #[test]
    fn a_mesh_is_met_where_its_faces_are_whichever_way_it_winds() {
        use crate::mesh::MeshData;
        // A tetrahedron around the origin, wound outwards, then inwards, in millimetres.
        let vertices = vec![
            Point::new(50.0, 0.0, -20.0),
            Point::new(-30.0, 40.0, -20.0),
            Point::new(-30.0, -40.0, -20.0),
            Point::new(0.0, 0.0, 50.0),
        ];
        let outwards = vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]];
        let inwards = outwards.iter().map(|&[a, b, c]| [a, c, b]).collect();
        for triangles in [outwards, inwards] {
            let mesh = MeshData {
                vertices: vertices.clone(),
                triangles,
            };
            let solid = Solid::mesh(&mesh, [0.001; 3], Pose::identity()).unwrap();
            let (p, n) = solid
                .surface_towards(&Point::origin(), &-Vector::z())
                .unwrap();
            assert!((p.z + 0.02).abs() < 1e-9 && (n + Vector::z()).norm() < 1e-9);
            assert!(solid.contains(&Point::origin()));
            assert!(!solid.contains(&Point::new(0.0, 0.0, 0.06)));
        }
        let bad = |vertices: Vec<Point>, triangles: Vec<[u32; 3]>| {
            Solid::mesh(
                &MeshData {
                    vertices,
                    triangles,
                },
                [1.0; 3],
                Pose::identity(),
            )
        };
        assert!(bad(vec![Point::origin()], vec![[0, 1, 2]]).is_none());
        assert!(bad(Vec::new(), Vec::new()).is_none());
    }
}
