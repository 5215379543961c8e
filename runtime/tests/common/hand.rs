//! A stand-in hand for the run time's tests and benchmark: three fingertips on a cylinder of
//! radius 3 cm, each at an angle, moved by the commanded displacements (the tip slides to the
//! surface point in the direction of its commanded position), measured with a little
//! deterministic noise on the normals so that ε̇ varies and the learned policy meets its
//! decision points. It allocates nothing.

use grasp::contact::{Contact, Finger};
use grasp::controller::Displacement;
use grasp::math::{Point, Vector};

pub struct Hand {
    pub angles: [f64; 3],
    state: u64,
}

impl Hand {
    pub fn new(seed: u64) -> Hand {
        let mut hand = Hand {
            angles: [0.0; 3],
            state: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
        };
        hand.angles = [
            -1.6 + 0.6 * hand.noise(),
            1.0 + 0.6 * hand.noise(),
            2.2 + 0.6 * hand.noise(),
        ];
        hand
    }

    /// Uniform in [-1, 1).
    fn noise(&mut self) -> f64 {
        self.state ^= self.state << 13;
        self.state ^= self.state >> 7;
        self.state ^= self.state << 17;
        (self.state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    pub fn measure(&mut self) -> [Contact; 3] {
        Finger::ALL.map(|finger| {
            let a = self.angles[finger.index()];
            let u = Vector::new(a.cos(), a.sin(), 0.0);
            let tilt = 0.05 * self.noise();
            Contact {
                finger,
                in_contact: true,
                position: Point::from(u * 0.03),
                normal: (u + Vector::new(-a.sin(), a.cos(), 0.0) * tilt).normalize(),
                normal_force: 0.07,
            }
        })
    }

    pub fn apply(&mut self, command: &[Displacement]) {
        for d in command {
            let a = self.angles[d.finger.index()];
            let p = Vector::new(a.cos(), a.sin(), 0.0) * 0.03 + d.displacement;
            if p.x.hypot(p.y) > 1e-9 {
                self.angles[d.finger.index()] = p.y.atan2(p.x);
            }
        }
    }
}

/// The policies the tests and the benchmark run: every kind, the learned one from the replay
/// fixture.
pub fn policies() -> Vec<(&'static str, runtime::trial::RuntimePolicy)> {
    use runtime::trial::RuntimePolicy;
    let fixture =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/replay/policy.json");
    let learned = runtime::policy::PolicyFile::read(&fixture).expect("fixtures/replay/policy.json");
    vec![
        ("native", RuntimePolicy::by_name("native").unwrap()),
        ("explore", RuntimePolicy::by_name("explore").unwrap()),
        ("always:T12", RuntimePolicy::by_name("always:T12").unwrap()),
        ("learned", RuntimePolicy::from_file(&learned)),
    ]
}
