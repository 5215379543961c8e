//! μ0 solves per second for random 2- and 3-contact sets on cylinders and boxes, the exact
//! method against the paper's heuristic, measured in one run.
//!
//! ```text
//! cargo bench -p grasp --bench mu0
//! ```

use std::f64::consts::PI;
use std::hint::black_box;
use std::time::Instant;

use grasp::contact::ContactPoint;
use grasp::math::{Point, Real, Vector};
use grasp::mu0::{Mu0Method, Mu0Options, mu0_with};

/// Object radius / half width (metres).
const R: Real = 0.03;
/// Normal noise (radians), about a Brock sensor's.
const NOISE: Real = 0.05;
/// Sets per kind.
const SETS: usize = 400;

/// SplitMix64: deterministic and dependency-free.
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
    fn gauss(&mut self) -> Real {
        let u = self.uniform(1e-12, 1.0);
        let v = self.uniform(0.0, 2.0 * PI);
        (-2.0 * u.ln()).sqrt() * v.cos()
    }
    fn noisy(&mut self, n: Vector) -> Vector {
        (n + NOISE * Vector::new(self.gauss(), self.gauss(), self.gauss())).normalize()
    }
}

/// A contact on a cylinder (radius R, axis z) at angle `a` (radians).
fn on_cylinder(rng: &mut Rng, a: Real) -> ContactPoint {
    let n = Vector::new(a.cos(), a.sin(), 0.0);
    let p = R * n + Vector::new(0.0, 0.0, rng.uniform(-0.01, 0.01));
    ContactPoint::new(Point::from(p), rng.noisy(n))
}

/// A contact on the face of a box (half width R) whose outward normal is at angle `a`, offset
/// `s` along the face.
fn on_box(rng: &mut Rng, a: Real, s: Real) -> ContactPoint {
    let n = Vector::new(a.cos(), a.sin(), 0.0);
    let along = Vector::new(-n.y, n.x, 0.0);
    let p = R * n + s * along + Vector::new(0.0, 0.0, rng.uniform(-0.01, 0.01));
    ContactPoint::new(Point::from(p), rng.noisy(n))
}

/// Grasp-like sets: the thumb roughly opposite the fingers, as the hand of docs/design.md places them.
fn sets(k: usize, seed: u64) -> Vec<Vec<ContactPoint>> {
    let mut rng = Rng(seed);
    (0..SETS)
        .map(|i| {
            let cylinder = i % 2 == 0;
            let thumb = PI + rng.uniform(-0.6, 0.6);
            let fingers: Vec<Real> = (1..k).map(|_| rng.uniform(-0.8, 0.8)).collect();
            let mut set = Vec::with_capacity(k);
            if cylinder {
                set.push(on_cylinder(&mut rng, thumb));
                set.extend(fingers.iter().map(|&a| on_cylinder(&mut rng, a)));
            } else {
                let s = R * rng.uniform(-0.8, 0.8);
                set.push(on_box(&mut rng, PI, s));
                for _ in &fingers {
                    let face = if rng.uniform(0.0, 1.0) < 0.8 {
                        0.0
                    } else {
                        PI / 2.0
                    };
                    let s = R * rng.uniform(-0.9, 0.9);
                    set.push(on_box(&mut rng, face, s));
                }
            }
            set
        })
        .collect()
}

/// Solves per second of two option sets on the same sets, timed in alternating rounds so that
/// both see the same machine load (the ratio is the figure to trust on a shared machine).
fn measure(sets: &[Vec<ContactPoint>], a: &Mu0Options, b: &Mu0Options) -> (Real, Real) {
    let round = |opts: &Mu0Options| {
        let start = Instant::now();
        for s in sets {
            black_box(mu0_with(black_box(s), opts).expect("mu0"));
        }
        start.elapsed().as_secs_f64()
    };
    round(a);
    round(b);
    let (mut ta, mut tb, mut rounds) = (0.0, 0.0, 0usize);
    while ta + tb < 3.0 || rounds < 3 {
        ta += round(a);
        tb += round(b);
        rounds += 1;
    }
    let n = (rounds * sets.len()) as Real;
    (n / ta, n / tb)
}

fn main() {
    let exact = Mu0Options::default();
    let heuristic = Mu0Options::default().with_method(Mu0Method::PaperHeuristic);
    println!(
        "mu0 solves per second, {SETS} random grasp-like sets per kind (half cylinder r = 3 cm, half box), normal noise {NOISE} rad"
    );
    println!(
        "{:<10} {:>16} {:>16} {:>10} {:>14}",
        "contacts", "exact /s", "heuristic /s", "exact/heur", "finite (exact)"
    );
    for (k, seed) in [(2, 1), (3, 2)] {
        let sets = sets(k, seed);
        let finite = sets
            .iter()
            .filter(|s| mu0_with(s, &exact).expect("mu0").is_some())
            .count();
        let (e, h) = measure(&sets, &exact, &heuristic);
        println!(
            "{:<10} {:>16.0} {:>16.0} {:>10.3} {:>9}/{SETS}",
            k,
            e,
            h,
            e / h,
            finite
        );
    }
}
