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
    Cylinder(Cylinder),
    Box(RoundShape<Cuboid>),
    Prism(RoundShape<ConvexPolyhedron>),
    Mesh(TriMesh),
}

impl std::fmt::Debug for Shape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Shape::Cylinder(_) => "Cylinder",
            Shape::Box(_) => "Box",
            Shape::Prism(_) => "Prism",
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
                (
                    Shape::Box(RoundShape {
                        inner_shape: Cuboid::new(PVector::new(hx, hy, hz)),
                        border_radius: r,
                    }),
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
                (
                    Shape::Prism(RoundShape {
                        inner_shape: hull,
                        border_radius: r,
                    }),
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

    fn ray_local(&self, ray: &Ray, max: Real) -> Option<(Real, PVector)> {
        let hit = match &self.shape {
            Shape::Cylinder(s) => s.cast_local_ray_and_get_normal(ray, max, true),
            Shape::Box(s) => s.cast_local_ray_and_get_normal(ray, max, true),
            Shape::Prism(s) => s.cast_local_ray_and_get_normal(ray, max, true),
            Shape::Mesh(s) => s.cast_local_ray_and_get_normal(ray, max, true),
        }?;
        Some((hit.time_of_impact, hit.normal))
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
        let ray = Ray::new(to_parry(&origin.coords), to_parry(&-u_local));
        let (t, normal) = self.ray_local(&ray, 2.0 * start_distance)?;
        let hit = origin - u_local * t;
        let n = from_parry(normal).try_normalize(1e-12)?;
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
            Shape::Box(s) => s.contains_local_point(p),
            Shape::Prism(s) => s.contains_local_point(p),
            Shape::Mesh(s) => s.contains_local_point(p),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::ObjectDistributions;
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
