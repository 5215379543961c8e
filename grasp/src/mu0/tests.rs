use std::f64::consts::PI;

use super::*;

const TOL: Real = 1e-6;
/// Object radius / half width (metres).
const R: Real = 0.03;

fn cp(p: [Real; 3], n: [Real; 3]) -> ContactPoint {
    ContactPoint::new(Point::new(p[0], p[1], p[2]), Vector::new(n[0], n[1], n[2]))
}

fn finite(contacts: &[ContactPoint]) -> Real {
    mu0(contacts)
        .expect("solver")
        .unwrap_or_else(|| panic!("infinite mu0 for {contacts:?}"))
}

fn assert_close(got: Real, want: Real, what: &str) {
    assert!(
        (got - want).abs() <= TOL,
        "{what}: got {got}, want {want} (diff {:e})",
        (got - want).abs()
    );
}

/// The general SOCP path, whatever the number of contacts.
fn socp(contacts: &[ContactPoint]) -> Option<Real> {
    let normals = unit_normals(contacts).unwrap();
    Problem::new(contacts, &normals, LAMBDA_CAP)
        .unwrap()
        .exact(TOL, Real::INFINITY)
        .unwrap_or_else(|e| panic!("{e}: {contacts:?}"))
        .filter(|m| *m <= MU_INFINITE)
}

/// Plain bisection on the sign of the margin (w = 1), the reference for the hybrid, with the
/// three-contact limit.
fn plain_bisection(contacts: &[ContactPoint]) -> Option<Real> {
    let normals = unit_normals(contacts).unwrap();
    let problem = Problem::new(contacts, &normals, LAMBDA_CAP).unwrap();
    let ones = vec![1.0; contacts.len()];
    let feasible = |theta: Real| match problem.margin_full(theta, &ones).unwrap() {
        Margin::NoEquilibrium => false,
        Margin::Point { z, .. } => z < -zero_margin(theta),
    };
    let limit = if contacts.len() == 3 {
        three_contact_limit(contacts, &normals)
    } else {
        Real::INFINITY
    };
    if !feasible(MU_INFINITE) {
        return (limit <= MU_INFINITE).then_some(limit);
    }
    let (mut lo, mut hi) = (0.0, MU_INFINITE.min(limit));
    while hi - lo > 0.25 * TOL {
        let mid = 0.5 * (lo + hi);
        if feasible(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// How closely [`plain_bisection`] is expected to agree: its sign test has clarabel's relative
/// accuracy, which matters only for values above 1 (a score of 0 either way).
fn reference_tolerance(value: Real) -> Real {
    2.0 * TOL + 1e-5 * (value - 1.0).max(0.0)
}

/// A small deterministic RNG (SplitMix64).
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: Real, hi: Real) -> Real {
        lo + (hi - lo) * (self.next_u64() >> 11) as Real / (1u64 << 53) as Real
    }
    fn unit(&mut self) -> Vector {
        loop {
            let v = Vector::new(
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
            );
            let n = v.norm();
            if n > 0.1 && n <= 1.0 {
                return v / n;
            }
        }
    }
}

/// A random contact on a cylinder (radius R, axis z) or a box (half width R), with normal
/// noise of `noise` radians.
fn random_contact(rng: &mut Rng, cylinder: bool, noise: Real) -> ContactPoint {
    let (p, n) = if cylinder {
        let a = rng.uniform(0.0, 2.0 * PI);
        let n = Vector::new(a.cos(), a.sin(), 0.0);
        let z = rng.uniform(-0.01, 0.01);
        (R * n + Vector::new(0.0, 0.0, z), n)
    } else {
        let face = (rng.next_u64() % 4) as usize;
        let n = [Vector::x(), -Vector::x(), Vector::y(), -Vector::y()][face];
        let along = Vector::new(-n.y, n.x, 0.0) * rng.uniform(-R, R);
        (
            R * n + along + Vector::new(0.0, 0.0, rng.uniform(-0.01, 0.01)),
            n,
        )
    };
    let n = (n + noise * rng.unit()).normalize();
    ContactPoint::new(Point::from(p), n)
}

fn rotated(
    contacts: &[ContactPoint],
    rot: &crate::math::Rotation,
    shift: Vector,
) -> Vec<ContactPoint> {
    contacts
        .iter()
        .map(|c| ContactPoint::new(rot * c.position + shift, rot * c.normal))
        .collect()
}

#[test]
fn antipodal_pair_is_zero() {
    let pair = [
        cp([-R, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        cp([R, 0.0, 0.0], [1.0, 0.0, 0.0]),
    ];
    assert_close(finite(&pair), 0.0, "closed form");
    assert_close(socp(&pair).unwrap(), 0.0, "socp");
    assert_close(score(mu0(&pair).unwrap()), 1.0, "score");
}

#[test]
fn offset_pair_on_parallel_faces_is_tan_a() {
    for deg in [
        0.0, 5.0, 10.0, 20.0, 30.0, 40.0, 44.0, 44.9, 45.0, 45.1, 46.0, 60.0, 80.0,
    ] {
        let a: Real = deg * PI / 180.0;
        let d = R * a.tan();
        // Faces y = ±R, the line between the contacts at angle a to the normals.
        let pair = [
            cp([-d, -R, 0.0], [0.0, -1.0, 0.0]),
            cp([d, R, 0.0], [0.0, 1.0, 0.0]),
        ];
        assert_close(finite(&pair), a.tan(), &format!("closed form at {deg}°"));
        assert_close(socp(&pair).unwrap(), a.tan(), &format!("socp at {deg}°"));
    }
}

#[test]
fn three_contacts_120_degrees_on_a_cylinder_are_zero() {
    for phase in [0.0, 0.3, 1.0] {
        let contacts: Vec<_> = (0..3)
            .map(|i| {
                let a: Real = phase + i as Real * 2.0 * PI / 3.0;
                cp([R * a.cos(), R * a.sin(), 0.0], [a.cos(), a.sin(), 0.0])
            })
            .collect();
        assert_close(finite(&contacts), 0.0, "cylinder 120°");
    }
}

#[test]
fn antipodal_pair_plus_a_third_contact_is_zero() {
    // Not attained: the pair must squeeze ever harder.
    let cases = [
        [
            cp([-R, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            cp([R, 0.0, 0.0], [1.0, 0.0, 0.0]),
            cp([0.0, R, 0.0], [0.0, 1.0, 0.0]),
        ],
        // On a cylinder, third contact at 60° from the pair.
        [
            cp([-R, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            cp([R, 0.0, 0.0], [1.0, 0.0, 0.0]),
            cp(
                [R * 0.5, R * 0.75f64.sqrt(), 0.0],
                [0.5, 0.75f64.sqrt(), 0.0],
            ),
        ],
        // On a box, third contact off-centre on a side face.
        [
            cp([-R, 0.01, 0.0], [-1.0, 0.0, 0.0]),
            cp([R, 0.01, 0.0], [1.0, 0.0, 0.0]),
            cp([0.02, R, 0.0], [0.0, 1.0, 0.0]),
        ],
    ];
    for (i, contacts) in cases.iter().enumerate() {
        assert_close(finite(contacts), 0.0, &format!("case {i}"));
    }
}

#[test]
fn thumb_facing_two_straddling_fingers_is_zero() {
    for (x1, x2) in [(-0.015, 0.015), (-0.01, 0.02), (-0.025, 0.001)] {
        let contacts = [
            cp([0.0, -R, 0.0], [0.0, -1.0, 0.0]),
            cp([x1, R, 0.0], [0.0, 1.0, 0.0]),
            cp([x2, R, 0.0], [0.0, 1.0, 0.0]),
        ];
        assert_close(finite(&contacts), 0.0, &format!("fingers at {x1}, {x2}"));
    }
}

#[test]
fn same_face_and_single_contacts_are_infinite() {
    let same_face = [
        cp([0.0, R, 0.0], [0.0, 1.0, 0.0]),
        cp([0.02, R, 0.0], [0.0, 1.0, 0.0]),
    ];
    assert_eq!(mu0(&same_face).unwrap(), None);
    assert_eq!(socp(&same_face), None);
    let three_same = [
        cp([0.0, R, 0.0], [0.0, 1.0, 0.0]),
        cp([0.02, R, 0.0], [0.0, 1.0, 0.0]),
        cp([0.01, R, 0.01], [0.0, 1.0, 0.0]),
    ];
    assert_eq!(mu0(&three_same).unwrap(), None);
    assert_eq!(socp(&three_same), None);
    assert_eq!(mu0(&same_face[..1]).unwrap(), None);
    assert_eq!(mu0(&[]).unwrap(), None);
    assert_eq!(score(None), 0.0);
}

#[test]
fn symmetric_pair_on_an_equilateral_prism_is_tan_30() {
    // Triangle of side 6 cm, top vertex at +y; contacts on the two faces through it.
    let side = 0.06;
    let h = side * 0.75f64.sqrt();
    let top = Vector::new(0.0, 2.0 * h / 3.0, 0.0);
    let left = Vector::new(-side / 2.0, -h / 3.0, 0.0);
    let right = Vector::new(side / 2.0, -h / 3.0, 0.0);
    for s in [0.2, 0.5, 0.8] {
        let p1 = top + s * (left - top);
        let p2 = top + s * (right - top);
        let n1 = Vector::new(-(top - left).y, (top - left).x, 0.0).normalize();
        let n2 = Vector::new((top - right).y, -(top - right).x, 0.0).normalize();
        assert!(n1.dot(&p1) > 0.0 && n2.dot(&p2) > 0.0, "outward normals");
        let pair = [
            ContactPoint::new(Point::from(p1), n1),
            ContactPoint::new(Point::from(p2), n2),
        ];
        let want = (PI / 6.0).tan();
        assert_close(finite(&pair), want, "closed form");
        assert_close(socp(&pair).unwrap(), want, "socp");
    }
}

#[test]
fn inside_out_pair_is_large_and_finite() {
    // Two fingers on one face, normals tilted towards each other's side by noise.
    for deg in [0.5, 1.0, 3.0] {
        let d: Real = deg * PI / 180.0;
        let pair = [
            cp([-0.01, R, 0.0], [d.sin(), d.cos(), 0.0]),
            cp([0.01, R, 0.0], [-d.sin(), d.cos(), 0.0]),
        ];
        let want = 1.0 / d.tan();
        assert_close(finite(&pair), want, &format!("closed form at {deg}°"));
        assert_close(socp(&pair).unwrap(), want, &format!("socp at {deg}°"));
    }
    // Above the threshold: infinite.
    let d: Real = 0.01 * PI / 180.0;
    let pair = [
        cp([-0.01, R, 0.0], [d.sin(), d.cos(), 0.0]),
        cp([0.01, R, 0.0], [-d.sin(), d.cos(), 0.0]),
    ];
    assert_eq!(mu0(&pair).unwrap(), None);
}

#[test]
fn pair_facing_the_same_way_along_their_line_is_infinite() {
    let d: Real = 2.0 * PI / 180.0;
    // u·n̂ ≥ 0 on both: both normals tilt towards +x.
    let pair = [
        cp([-0.01, R, 0.0], [d.sin(), d.cos(), 0.0]),
        cp([0.01, R, 0.0], [(2.0 * d).sin(), (2.0 * d).cos(), 0.0]),
    ];
    assert_eq!(mu0(&pair).unwrap(), None);
    assert_eq!(socp(&pair), None);
    // One normal exactly perpendicular to the line: still infinite.
    let pair = [
        cp([-0.01, R, 0.0], [0.0, 1.0, 0.0]),
        cp([0.01, R, 0.0], [-d.sin(), d.cos(), 0.0]),
    ];
    assert_eq!(mu0(&pair).unwrap(), None);
}

#[test]
fn pairs_on_a_sphere_in_3d() {
    // Chord at central angle γ: μ0 = cot(γ/2).
    let mut rng = Rng(7);
    for gamma_deg in [180.0, 150.0, 120.0, 95.0] {
        let gamma: Real = gamma_deg * PI / 180.0;
        let a = rng.unit();
        let perp = a.cross(&rng.unit()).normalize();
        let b = gamma.cos() * a + gamma.sin() * perp;
        let pair = [
            ContactPoint::new(Point::from(R * a), a),
            ContactPoint::new(Point::from(R * b), b),
        ];
        let want = 1.0 / (gamma / 2.0).tan();
        assert_close(finite(&pair), want, &format!("closed form at {gamma_deg}°"));
        assert_close(socp(&pair).unwrap(), want, &format!("socp at {gamma_deg}°"));
    }
}

#[test]
fn tilted_cases_are_frame_invariant() {
    let mut rng = Rng(11);
    let a: Real = 25.0 * PI / 180.0;
    let d = R * a.tan();
    let pair = [
        cp([-d, -R, 0.0], [0.0, -1.0, 0.0]),
        cp([d, R, 0.0], [0.0, 1.0, 0.0]),
    ];
    let third = [
        cp([-R, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        cp([R, 0.0, 0.0], [1.0, 0.0, 0.0]),
        cp([0.0, R, 0.0], [0.0, 1.0, 0.0]),
    ];
    for _ in 0..5 {
        let rot = crate::math::Rotation::from_scaled_axis(rng.unit() * rng.uniform(0.0, PI));
        let shift = rng.unit() * 0.2;
        assert_close(finite(&rotated(&pair, &rot, shift)), a.tan(), "tilted pair");
        assert_close(
            socp(&rotated(&pair, &rot, shift)).unwrap(),
            a.tan(),
            "tilted pair socp",
        );
        assert_close(
            finite(&rotated(&third, &rot, shift)),
            0.0,
            "tilted antipodal + third",
        );
    }
}

#[test]
fn random_sets_agree_with_plain_bisection_and_heuristic_bounds_them() {
    let mut rng = Rng(2026);
    let heuristic = Mu0Options::default().with_method(Mu0Method::PaperHeuristic);
    let mut finite_count = 0;
    for case in 0..60 {
        let k = 2 + case % 2;
        let cylinder = case % 4 < 2;
        let noise = if case % 3 == 0 { 0.0 } else { 0.07 };
        let contacts: Vec<_> = (0..k)
            .map(|_| random_contact(&mut rng, cylinder, noise))
            .collect();
        let exact = mu0(&contacts).unwrap();
        let reference = plain_bisection(&contacts);
        match (exact, reference) {
            (Some(e), Some(r)) => {
                finite_count += 1;
                assert!(
                    (e - r).abs() <= reference_tolerance(e),
                    "case {case}: exact {e} vs bisection {r}: {contacts:?}"
                );
            }
            (None, None) => {}
            // Near the infinite threshold both are allowed to fall either side.
            (e, r) => assert!(
                e.or(r).unwrap() > 0.99 * MU_INFINITE,
                "case {case}: exact {e:?} vs bisection {r:?}: {contacts:?}"
            ),
        }
        if k == 2 {
            let s = socp(&contacts);
            match (exact, s) {
                (Some(e), Some(s)) => {
                    assert!((e - s).abs() <= TOL, "case {case}: closed {e} vs socp {s}")
                }
                (None, None) => {}
                (e, s) => panic!("case {case}: closed form {e:?} vs socp {s:?}: {contacts:?}"),
            }
        }
        if k == 3 {
            // The answer is the lesser of the capped SOCP and the unattained limits.
            let normals = unit_normals(&contacts).unwrap();
            let limit = three_contact_limit(&contacts, &normals);
            let capped = socp(&contacts).unwrap_or(Real::INFINITY);
            let e = exact.unwrap_or(Real::INFINITY);
            assert!(
                e <= limit + TOL || limit > MU_INFINITE,
                "case {case}: {e} above the limit {limit}"
            );
            assert!(
                e <= capped + reference_tolerance(capped) || capped > MU_INFINITE,
                "case {case}: {e} above the SOCP {capped}"
            );
        }
        let h = mu0_with(&contacts, &heuristic).unwrap();
        match (exact, h) {
            (Some(e), Some(h)) => {
                assert!(h >= e - TOL, "case {case}: heuristic {h} below exact {e}")
            }
            (None, Some(h)) => panic!("case {case}: heuristic {h} finite, exact infinite"),
            (_, None) => {}
        }
    }
    assert!(finite_count >= 20, "only {finite_count} finite cases");
}

#[test]
fn unattained_three_contact_limit_regression() {
    // A nearly antipodal pair (1, 2) on a cylinder and a weak third contact (0): the infimum is
    // the pair-limit, which the capped SOCP only approaches (from above) as λ₀/λ₁ → 0.
    let c = [
        cp(
            [
                -0.015293764157052133,
                0.025808928259586205,
                0.00803736552069492,
            ],
            [-0.5602026329081834, 0.8277338995267308, 0.03208740651736801],
        ),
        cp(
            [
                0.01653717325429023,
                0.025030419508222147,
                -0.00542267292993196,
            ],
            [
                0.49528831142707436,
                0.8683830497933451,
                0.024502395705845063,
            ],
        ),
        cp(
            [
                -0.01971657457279416,
                -0.02261098598282363,
                0.003036108376787616,
            ],
            [
                -0.6090823503492258,
                -0.7929499951972968,
                -0.015779594724509963,
            ],
        ),
    ];
    let normals = unit_normals(&c).unwrap();
    let limit = three_contact_limit(&c, &normals);
    let pair = two_contacts([c[1].position, c[2].position], [normals[1], normals[2]]).unwrap();
    let weak = weak_contact_friction(c[1].position, c[2].position, c[0].position, &normals[0]);
    assert_close(limit, pair.max(weak), "limit of pair (1, 2)");
    assert_close(finite(&c), limit, "mu0");
    let capped = socp(&c).unwrap();
    assert!(
        capped >= limit - TOL && capped <= limit + 1e-4,
        "capped {capped} vs limit {limit}"
    );
}

#[test]
fn mu0_does_not_depend_on_contact_order() {
    let mut rng = Rng(5);
    for _ in 0..10 {
        let c: Vec<_> = (0..3)
            .map(|_| random_contact(&mut rng, false, 0.05))
            .collect();
        let a = mu0(&c).unwrap();
        let b = mu0(&[c[2], c[0], c[1]]).unwrap();
        match (a, b) {
            (Some(a), Some(b)) => assert!((a - b).abs() <= 2.0 * TOL),
            (None, None) => {}
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn degenerate_geometry_does_not_panic() {
    // Coincident points with opposite normals: a pinch of a thin sheet.
    let pinch = [
        cp([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        cp([0.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
    ];
    assert_close(finite(&pinch), 0.0, "pinch");
    // Coincident points at 90°: tan 45° = 1.
    let corner = [
        cp([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        cp([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    ];
    assert_close(finite(&corner), (PI / 4.0).tan(), "corner");
    // Three coincident points.
    let three = [
        cp([0.01, 0.0, 0.0], [1.0, 0.0, 0.0]),
        cp([0.01, 0.0, 0.0], [-0.5, 0.75f64.sqrt(), 0.0]),
        cp([0.01, 0.0, 0.0], [-0.5, -(0.75f64.sqrt()), 0.0]),
    ];
    assert_close(finite(&three), 0.0, "three coincident");
    // Collinear contacts: a pair with a third contact on their line.
    let collinear = [
        cp([-R, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        cp([R, 0.0, 0.0], [1.0, 0.0, 0.0]),
        cp([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    ];
    assert_close(finite(&collinear), 0.0, "collinear");
    let collinear_same = [
        cp([-R, 0.0, 0.0], [1.0, 0.0, 0.0]),
        cp([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        cp([R, 0.0, 0.0], [1.0, 0.0, 0.0]),
    ];
    assert_eq!(mu0(&collinear_same).unwrap(), None);
    // Huge and tiny scales.
    let far = [
        cp([1e3 - R, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        cp([1e3 + R, 0.0, 0.0], [1.0, 0.0, 0.0]),
        cp([1e3, R, 0.0], [0.0, 1.0, 0.0]),
    ];
    assert_close(finite(&far), 0.0, "far from the origin");
    // Unnormalised normals.
    let long = [
        cp([-R, 0.0, 0.0], [-5.0, 0.0, 0.0]),
        cp([R, 0.0, 0.0], [1e-6, 0.0, 0.0]),
    ];
    assert_close(finite(&long), 0.0, "unnormalised");
}

#[test]
fn bad_input_names_the_contact() {
    let good = cp([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
    let nan = cp([0.0, 0.0, 0.0], [Real::NAN, 0.0, 0.0]);
    assert!(matches!(
        mu0(&[good, nan]),
        Err(Mu0Error::NonFiniteNormal { index: 1, .. })
    ));
    let short = cp([0.0, 0.0, 0.0], [1e-10, 0.0, 0.0]);
    assert!(matches!(
        mu0(&[good, good, short]),
        Err(Mu0Error::ShortNormal { index: 2, .. })
    ));
    let far = cp([Real::INFINITY, 0.0, 0.0], [1.0, 0.0, 0.0]);
    assert!(matches!(
        mu0(&[far, good]),
        Err(Mu0Error::NonFinitePosition { index: 0, .. })
    ));
    let e = mu0(&[good, short]).unwrap_err().to_string();
    assert!(e.contains("contact 1"), "{e}");
    let bad = Mu0Options::default().with_tolerance(0.0);
    assert!(matches!(
        mu0_with(&[good, good], &bad),
        Err(Mu0Error::BadOption {
            name: "tolerance",
            ..
        })
    ));
}

#[test]
fn heuristic_is_an_upper_bound_and_loose_on_a_known_case() {
    let heuristic = Mu0Options::default().with_method(Mu0Method::PaperHeuristic);
    let third = [
        cp([-R, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        cp([R, 0.0, 0.0], [1.0, 0.0, 0.0]),
        cp([0.0, R, 0.0], [0.0, 1.0, 0.0]),
    ];
    // The least-effort distribution squeezes at λ = 1 and needs friction 1/2 at the pair.
    let h = mu0_with(&third, &heuristic).unwrap().unwrap();
    assert!(h > 0.1, "heuristic {h}");
    assert_close(finite(&third), 0.0, "exact");
}

/// Arbitrary (not grasp-like) sets: no errors, no panics, and agreement with plain bisection.
#[test]
#[ignore = "slow stress test: cargo test --release -p grasp mu0 -- --ignored"]
fn stress_random_sets() {
    let mut rng = Rng(99);
    let mut worst: Real = 0.0;
    let mut finite_count = 0;
    for case in 0..3000 {
        let k = 2 + case % 2;
        let contacts: Vec<_> = (0..k)
            .map(|_| {
                if case % 5 == 0 {
                    ContactPoint::new(Point::from(rng.unit() * rng.uniform(0.0, 0.05)), rng.unit())
                } else {
                    let noise = rng.uniform(0.0, 0.3);
                    random_contact(&mut rng, case % 3 == 0, noise)
                }
            })
            .collect();
        let exact = mu0(&contacts).unwrap_or_else(|e| panic!("case {case}: {e}: {contacts:?}"));
        let reference = plain_bisection(&contacts);
        match (exact, reference) {
            (Some(e), Some(r)) => {
                finite_count += 1;
                // The plain sign test resolves large values only relatively.
                worst = worst.max((e - r).abs() / e.max(1.0));
                assert!(
                    (e - r).abs() <= reference_tolerance(e),
                    "case {case}: exact {e} vs bisection {r}: {contacts:?}"
                );
            }
            (None, None) => {}
            (e, r) => assert!(
                e.or(r).unwrap() > 0.99 * MU_INFINITE,
                "case {case}: exact {e:?} vs bisection {r:?}: {contacts:?}"
            ),
        }
    }
    eprintln!("{finite_count} finite, worst difference {worst:e}");
}

/// Runs `f` on a thread and fails the test when it has not returned within `secs` (a loop
/// for ever would otherwise hang the suite).
fn within<T: Send + 'static>(secs: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(std::time::Duration::from_secs(secs))
        .expect("did not return in time")
}

#[test]
fn finding_9_a_normal_of_1e155_gives_the_mu0_of_its_direction() {
    // Three fingers on a cylinder, 120° apart, and the same with huge normals.
    let plain: Vec<ContactPoint> = (0..3)
        .map(|i| {
            let a = 2.0 * PI * i as Real / 3.0 + 0.1;
            cp([R * a.cos(), R * a.sin(), 0.0], [a.cos(), a.sin(), 0.0])
        })
        .collect();
    let mut huge = plain.clone();
    huge[0].normal *= 1e155;
    huge[2].normal *= 1e300;
    let pair = vec![plain[0], cp([-R, 0.0, 0.0], [-1.0, 0.1, 0.0])];
    let mut huge_pair = pair.clone();
    huge_pair[0].normal *= 1e155;
    let (a, b, c, d) = within(60, move || {
        (mu0(&plain), mu0(&huge), mu0(&pair), mu0(&huge_pair))
    });
    let (a, b, c, d) = (a.unwrap(), b.unwrap(), c.unwrap(), d.unwrap());
    assert!((a.unwrap() - b.unwrap()).abs() <= TOL, "{a:?} vs {b:?}");
    assert!((c.unwrap() - d.unwrap()).abs() <= TOL, "{c:?} vs {d:?}");
}

#[test]
fn finding_9_degenerate_input_is_an_error_quickly() {
    // Far from the origin, three contacts need only their differences: these two press across
    // the plane of the three and cannot balance in it.
    let far = vec![
        cp([1.7e308, 0.0, 0.0], [1.0, 0.0, 0.0]),
        cp([1.7e308, 0.01, 0.0], [-1.0, 0.0, 0.0]),
        cp([1.7e308, 0.0, 0.01], [0.0, 1.0, 0.0]),
    ];
    assert_eq!(within(10, move || mu0(&far)), Ok(None));
    // Finite positions whose differences and centroid overflow: the equations are not finite.
    let far = vec![
        cp([1.7e308, 0.0, 0.0], [1.0, 0.0, 0.0]),
        cp([-1.7e308, 0.01, 0.0], [-1.0, 0.0, 0.0]),
        cp([1.7e308, 0.0, 0.01], [0.0, 1.0, 0.0]),
    ];
    let e = within(10, move || mu0(&far)).unwrap_err();
    assert!(matches!(e, Mu0Error::Degenerate { contacts: 3, .. }), "{e}");
    assert!(e.to_string().contains("degenerate"), "{e}");
    // The SVD itself: a non-finite matrix is refused, not iterated on for ever.
    let mut m = DMatrix::<Real>::identity(6, 9);
    m[(2, 3)] = Real::NAN;
    assert!(within(10, move || bounded_svd(m, false, true).is_none()));
    // Zero and non-finite normals are named.
    assert!(matches!(
        mu0(&[cp([0.0; 3], [0.0; 3]), cp([R, 0.0, 0.0], [1.0, 0.0, 0.0])]),
        Err(Mu0Error::ShortNormal { index: 0, .. })
    ));
    assert!(matches!(
        mu0(&[
            cp([0.0; 3], [1.0, 0.0, 0.0]),
            cp([R, 0.0, 0.0], [Real::INFINITY, 0.0, 0.0])
        ]),
        Err(Mu0Error::NonFiniteNormal { index: 1, .. })
    ));
}

#[test]
fn the_margin_on_the_null_space_is_the_margin_in_full_variables() {
    let mut rng = Rng(77);
    let mut compared = 0;
    for case in 0..40 {
        let contacts: Vec<_> = (0..3)
            .map(|_| random_contact(&mut rng, case % 2 == 0, 0.07))
            .collect();
        let normals = unit_normals(&contacts).unwrap();
        let problem = Problem::new(&contacts, &normals, LAMBDA_CAP).unwrap();
        let w = [1.0, 0.5, 0.25];
        let Some(mut reduced) = MarginSolver::new(&problem, 0.5, &w).unwrap() else {
            continue;
        };
        for theta in [0.05, 0.5, 2.0] {
            reduced.update(theta, &w).unwrap();
            match (
                reduced.solve(theta, &w).unwrap(),
                problem.margin_full(theta, &w).unwrap(),
            ) {
                (Margin::NoEquilibrium, Margin::NoEquilibrium) => {}
                (Margin::Point { z: a, .. }, Margin::Point { z: b, .. }) => {
                    compared += 1;
                    assert!(
                        (a - b).abs() <= 1e-6 * (1.0 + theta),
                        "case {case} at {theta}: z {a} on the null space, {b} in full"
                    );
                }
                _ => panic!("case {case} at {theta}: the two forms disagree on feasibility"),
            }
        }
    }
    assert!(compared >= 60, "only {compared} comparisons");
}

/// A 3-D grasp (tilted cylinder, fingers off the plane) on which the bisection once ran out of
/// solves with its bracket 1e-5 wide (the 3-D world's re-probes, issue 12).
#[test]
fn a_3d_grasp_of_a_tilted_cylinder_resolves() {
    let set = [
        cp(
            [
                -0.005953882913327922,
                -0.04885657182370911,
                -0.014804901078705496,
            ],
            [-0.0665795464305623, -0.9302639981423316, 0.3607991931218041],
        ),
        cp(
            [
                0.022741742816186464,
                0.041851863331872366,
                0.00019798943917962927,
            ],
            [0.4422164109996422, 0.8140366598710576, -0.3765487514632967],
        ),
        cp(
            [
                -0.037827349446113906,
                0.01034400955533874,
                0.01885421819180208,
            ],
            [
                -0.9884977970417212,
                0.08656738489782623,
                0.12400884289281988,
            ],
        ),
    ];
    let got = mu0(&set).unwrap().unwrap();
    assert_close(got, socp(&set).unwrap(), "3-D tilted cylinder");
    assert_close(
        got,
        plain_bisection(&set).unwrap(),
        "3-D tilted cylinder, plain",
    );
}

/// The SOCP bracket of three contacts as it was before the plane: the lesser of the capped
/// optimum and the unattained limits.
fn three_by_socp(contacts: &[ContactPoint]) -> Option<Real> {
    let normals = unit_normals(contacts).unwrap();
    let limit = three_contact_limit(contacts, &normals);
    let problem = Problem::new(contacts, &normals, LAMBDA_CAP).unwrap();
    let capped = match problem.exact(TOL, limit) {
        Err(Mu0Error::NoConvergence { .. }) if limit.is_finite() => problem
            .exact(TOL, Real::INFINITY)
            .unwrap()
            .map(|m| m.min(limit)),
        other => other.unwrap_or_else(|e| panic!("{e}: {contacts:?}")),
    };
    capped.filter(|m| *m <= MU_INFINITE)
}

#[test]
fn three_contacts_in_their_plane_agree_with_the_socp() {
    let mut rng = Rng(314);
    let (mut finite, mut zero, mut at_limit) = (0, 0, 0);
    for case in 0..400 {
        let contacts: Vec<_> = (0..3)
            .map(|_| match case % 4 {
                // Arbitrary points and normals, off any plane of the object.
                0 => {
                    ContactPoint::new(Point::from(rng.unit() * rng.uniform(0.0, 0.05)), rng.unit())
                }
                1 => random_contact(&mut rng, true, 0.0),
                2 => random_contact(&mut rng, false, 0.07),
                _ => random_contact(&mut rng, true, 0.3),
            })
            .collect();
        // And turned out of the horizontal, as the 3-D world's objects are.
        let rot = crate::math::Rotation::from_euler_angles(
            rng.uniform(-0.6, 0.6),
            rng.uniform(-0.6, 0.6),
            rng.uniform(0.0, 6.3),
        );
        let contacts = rotated(&contacts, &rot, Vector::new(0.1, -0.2, 0.3));
        let got = mu0(&contacts).unwrap();
        let want = three_by_socp(&contacts);
        match (got, want) {
            (Some(g), Some(w)) => {
                finite += 1;
                assert!(
                    (g - w).abs() <= reference_tolerance(g),
                    "case {case}: plane {g} vs socp {w}: {contacts:?}"
                );
                let normals = unit_normals(&contacts).unwrap();
                if g <= TOL {
                    zero += 1;
                } else if (g - three_contact_limit(&contacts, &normals)).abs() <= TOL {
                    at_limit += 1;
                }
            }
            (None, None) => {}
            (g, w) => assert!(
                g.or(w).unwrap() > 0.99 * MU_INFINITE,
                "case {case}: plane {g:?} vs socp {w:?}: {contacts:?}"
            ),
        }
    }
    // Optima inside the bracket as well as at a limit (few sets are exactly 0 off the plane).
    let inside = finite - zero - at_limit;
    assert!(
        finite >= 300 && at_limit >= 50 && inside >= 50,
        "{finite} finite, {zero} zero, {at_limit} at a limit"
    );
}
