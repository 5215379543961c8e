//! Writes the mesh fixtures (fixtures/README.md "meshes/"): a bottle as binary STL in
//! millimetres, and a cross-shaped bar as Wavefront OBJ in metres. Both are closed, wound
//! outwards, not convex, and contain their origin, where the world puts the grasp centre.
//!
//! ```sh
//! cargo run --release -p sim --example fixture_meshes -- fixtures/meshes
//! ```

use std::fmt::Write as _;
use std::path::Path;

/// The bottle's profile, (height, radius) in millimetres from the bottom up: a body, a
/// shoulder and a neck (the shoulder's foot is where it is not convex).
const PROFILE: [(f32, f32); 6] = [
    (-60.0, 30.0),
    (-58.0, 32.0),
    (18.0, 32.0),
    (36.0, 14.0),
    (60.0, 14.0),
    (62.0, 12.0),
];

/// Segments around the bottle's axis.
const SEGMENTS: usize = 32;

fn bottle() -> Vec<stl_io::Triangle> {
    let ring = |(z, r): (f32, f32), k: usize| {
        let a = std::f32::consts::TAU * k as f32 / SEGMENTS as f32;
        [r * a.cos(), r * a.sin(), z]
    };
    let mut triangles = Vec::new();
    let mut push = |v: [[f32; 3]; 3]| {
        let e1 = [v[1][0] - v[0][0], v[1][1] - v[0][1], v[1][2] - v[0][2]];
        let e2 = [v[2][0] - v[0][0], v[2][1] - v[0][1], v[2][2] - v[0][2]];
        let n = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        triangles.push(stl_io::Triangle {
            normal: stl_io::Normal::new(n.map(|c| c / len)),
            vertices: v.map(stl_io::Vertex::new),
        });
    };
    for k in 0..SEGMENTS {
        let k1 = (k + 1) % SEGMENTS;
        for w in PROFILE.windows(2) {
            let (a0, a1, b0, b1) = (ring(w[0], k), ring(w[0], k1), ring(w[1], k), ring(w[1], k1));
            push([a0, a1, b1]);
            push([a0, b1, b0]);
        }
        let (bottom, top) = (PROFILE[0], PROFILE[PROFILE.len() - 1]);
        push([[0.0, 0.0, bottom.0], ring(bottom, k1), ring(bottom, k)]);
        push([[0.0, 0.0, top.0], ring(top, k), ring(top, k1)]);
    }
    triangles
}

/// A bar whose section is a plus sign (arms 30 mm from the axis, 11 mm half-wide), 100 mm
/// tall, as OBJ text in metres.
fn cross() -> String {
    let (arm, half, h) = (0.030, 0.011, 0.050);
    // The section's twelve corners, counter-clockwise.
    let section = [
        (arm, -half),
        (arm, half),
        (half, half),
        (half, arm),
        (-half, arm),
        (-half, half),
        (-arm, half),
        (-arm, -half),
        (-half, -half),
        (-half, -arm),
        (half, -arm),
        (half, -half),
    ];
    let n = section.len();
    let mut obj = String::from(
        "# graspbag fixture: a cross-section bar (sim/examples/fixture_meshes.rs)\no cross\n",
    );
    for z in [-h, h] {
        for (x, y) in section {
            writeln!(obj, "v {x:.4} {y:.4} {z:.4}").unwrap();
        }
    }
    // Centres of the caps.
    writeln!(obj, "v 0 0 {:.4}\nv 0 0 {h:.4}", -h).unwrap();
    let (bottom, top) = (2 * n + 1, 2 * n + 2);
    for i in 0..n {
        let j = (i + 1) % n;
        let (a, b, c, d) = (i + 1, j + 1, j + 1 + n, i + 1 + n);
        writeln!(obj, "f {a} {b} {c}\nf {a} {c} {d}").unwrap();
        writeln!(obj, "f {bottom} {b} {a}\nf {top} {d} {c}").unwrap();
    }
    obj
}

fn main() {
    let dir = std::env::args().nth(1).expect("usage: fixture_meshes DIR");
    let dir = Path::new(&dir);
    std::fs::create_dir_all(dir).expect("the folder");
    let mut stl = Vec::new();
    stl_io::write_stl(&mut stl, bottle().iter()).expect("STL bytes");
    schemas::atomic::write(&dir.join("bottle.stl"), &stl).expect("bottle.stl");
    schemas::atomic::write(&dir.join("cross.obj"), cross().as_bytes()).expect("cross.obj");
}
