//! μ0: the least friction coefficient that lets a contact set hold an object in equilibrium
//! (docs/design.md §3, docs/paper.md §5.2.2), and the grasp score 1 − μ0.
//!
//! # Definition
//!
//! For contacts at positions rᵢ (metres, any common frame) with outward surface normals nᵢ and
//! n̂ᵢ = nᵢ/‖nᵢ‖,
//!
//! ```text
//! μ0 = inf { μ ≥ 0 : there are forces fᵢ = λᵢ(−n̂ᵢ) + tᵢ with tᵢ ⊥ n̂ᵢ, λᵢ ≥ 1, ‖tᵢ‖ ≤ μλᵢ,
//!                    Σ fᵢ = 0 and Σ rᵢ × fᵢ = 0 }
//! ```
//!
//! Every contact pushes (λᵢ ≥ 1 in units of the least normal load) and the friction cones are
//! true circular cones, not pyramids. μ0 need not be attained: an antipodal pair plus a third
//! contact needs ever less friction as the pair squeezes harder, so μ0 = 0 there although no
//! force distribution achieves it.
//!
//! # Method
//!
//! * Fewer than two contacts, or all outward normals equal: infinite.
//! * Two contacts: closed form. Force and torque balance of two forces leave only f₁ = −f₂ along
//!   the line u between them, so the pair needs (u·n̂₁)(u·n̂₂) < 0 (either squeezing, or the
//!   "inside-out" branch u·n̂₁ > 0 > u·n̂₂ pushing apart), and then μ0 = maxᵢ tan ∠(±u, −n̂ᵢ),
//!   attained. (Coincident points: f₁ may take any direction, μ0 = tan(φ/2) with φ the angle
//!   between −n̂₁ and n̂₂.) The tests check this against the second-order-cone program below.
//! * Three contacts at points in general position: exactly, in the plane of the points, without
//!   a solver (`grasp/src/mu0/plane.rs`). Balanced forces at three non-collinear points lie in
//!   their plane, where each friction cone is a wedge and the balanced force systems a
//!   3-dimensional space; whether the cones of θ admit one is whether a polyhedral cone of six
//!   rows is more than {0}, decided exactly by its candidate extreme rays, and μ0 is found by
//!   bisection on that test to a thousandth of the tolerance. The unattained limits below are
//!   rays of that cone, so no cap is needed. The tests hold it to the second-order-cone program
//!   below (with the limits) on arbitrary, grasp-like and tilted sets. It is what design.md §3
//!   allows as "an exact method shown to be better": exact to 1e-9 rather than 1e-6, and about
//!   twenty times faster.
//! * Three contacts at (nearly) collinear points, or with a cap Λ other than [`LAMBDA_CAP`], and
//!   four or more contacts: μ0 is the minimum of the quasi-convex max-ratio maxᵢ ‖tᵢ‖/λᵢ over
//!   the convex set {1 ≤ λᵢ ≤ Λ, equilibrium}, found with clarabel. Each step solves, for a
//!   trial value θ and weights 0 < wᵢ ≤ 1, the margin problem
//!   `min z  s.t.  ‖tᵢ‖ ≤ θλᵢ + z·wᵢ, 1/Λ ≤ λᵢ ≤ 1, equilibrium` (a second-order-cone program
//!   in λ, t and z; the margin grows with the forces' scale, so the largest normal force sits at
//!   the cap, normalised to 1 to keep the numbers of order 1). It always has a solution when any
//!   equilibrium exists, and brackets the optimum from both sides: the maximum ratio of its
//!   minimiser is an upper bound (a genuine force distribution, re-balanced exactly before the
//!   ratio is taken), and z* ≥ 0 (to clarabel's accuracy, 1e-8·(1 + θ)) proves that no force
//!   distribution fits the cones of θ, a lower bound. Trial values come from a generalized
//!   Dinkelbach iteration (θ just below the best ratio found, weights the best point's normal
//!   forces), which converges superlinearly and on grasp-like sets closes the bracket in two to
//!   five solves, guarded by bisection of the bracket whenever a step stalls or converges only
//!   linearly. This is the contract's bisection on second-order-cone feasibility, with far fewer
//!   solves than halving [0, 1e3] down to 1e-6 (about thirty). The margin problem is posed on
//!   the null space of the equilibrium equations (x = N c, so the variables are c and z and there
//!   are no equality rows), and one clarabel solver serves every solve of a contact set, its
//!   constraint matrix overwritten for each (θ, w); where clarabel stops short of its tolerances
//!   on that form, the step is solved again in the full variables (λ, t, z) with the equilibrium
//!   as equality rows. Both forms are the same problem; the tests hold one to the other.
//!
//! * Where the infimum is not attained it is approached as the ratio of the largest to the
//!   smallest normal force grows without bound. With three contacts that can only happen one way:
//!   a pair (i, j) squeezes ever harder while the third contact l keeps a unit load. The pair's
//!   unbounded forces can cancel every wrench without a moment about their line, so the value
//!   approached is max(μ0 of the pair, tan of the angle between −n̂_l and the plane through r_l
//!   and the pair's line), computed in closed form for the three pairs. μ0 is the least of
//!   these limits and the optimum over force distributions of bounded spread, and the bracket
//!   starts from that limit (an antipodal pair plus a third contact is answered without a
//!   solve).
//!
//! The normal forces of the SOCPs are capped at Λ = [`LAMBDA_CAP`] (1e6, in units of the least
//! one) so that every subproblem is bounded. With four or more contacts the unattained limits are
//! not enumerated: the cap then approaches them from above, to within about (tangential load of
//! the weak contacts)/Λ, below 1e-6 for unit loads. The hand of docs/design.md has three fingers.
//!
//! # Tolerance and the infinite threshold
//!
//! The answer is within [`TOLERANCE`] (1e-6, absolute) of μ0 — the two-contact closed form to
//! rounding, the SOCP bracket to 1e-6 plus clarabel's relative accuracy (about 1e-8·μ0, which
//! matters only far above 1, where the score is 0 anyway). A μ0 above [`MU_INFINITE`] (1e3)
//! is reported as infinite (`Ok(None)`): no physical finger has a friction coefficient of a
//! thousand, the grasp scores 0 either way, and the threshold keeps the numbers that reach the
//! solver bounded (the friction cones stay within 89.94° of their axes).
//!
//! The paper's own heuristic — minimise Σ‖tᵢ‖ + λᵢ without a friction limit, then take
//! maxᵢ ‖tᵢ‖/λᵢ — is available as [`Mu0Method::PaperHeuristic`]; it is an upper bound on μ0,
//! never the default.
//!
//! ```
//! use grasp::contact::ContactPoint;
//! use grasp::math::{Point, Vector};
//! use grasp::mu0::{mu0, score};
//!
//! // A cylinder of radius 3 cm, three fingers 120° apart, normals through the axis.
//! let contacts: Vec<ContactPoint> = (0..3)
//!     .map(|i| {
//!         let a = i as f64 * 2.0 * std::f64::consts::PI / 3.0;
//!         let n = Vector::new(a.cos(), a.sin(), 0.0);
//!         ContactPoint::new(Point::from(0.03 * n), n)
//!     })
//!     .collect();
//! let m = mu0(&contacts).unwrap().expect("finite");
//! assert!(m < 1e-6);
//! assert!(score(Some(m)) > 1.0 - 1e-6);
//!
//! // Two fingers on one face of a box: no friction will do.
//! let same_face = [
//!     ContactPoint::new(Point::new(0.0, 0.03, 0.0), Vector::y()),
//!     ContactPoint::new(Point::new(0.01, 0.03, 0.0), Vector::y()),
//! ];
//! assert_eq!(mu0(&same_face).unwrap(), None);
//! assert_eq!(score(None), 0.0);
//! ```

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

use crate::contact::ContactPoint;
use crate::math::{Point, Real, Vector};

mod plane;
use plane::Plane;

/// Absolute tolerance of μ0 (docs/design.md §3).
pub const TOLERANCE: Real = 1e-6;
/// μ0 above this is infinite (docs/design.md §3).
pub const MU_INFINITE: Real = 1e3;
/// Default cap Λ on the normal forces λᵢ (in units of the least normal force).
pub const LAMBDA_CAP: Real = 1e6;
/// Normals shorter than this are refused (docs/design.md §3).
pub const MIN_NORMAL: Real = 1e-9;

/// Points closer than this (metres) count as coincident in the two-contact closed form.
const COINCIDENT: Real = 1e-12;
/// Most margin solves one μ0 may take before it reports the bracket as a solver failure.
const MAX_SOLVES: usize = 80;
/// Most implicit-shift iterations an SVD of the equilibrium equations may take (a 6 × 3k matrix
/// converges in a few dozen; nalgebra's own default is to iterate for ever, and on non-finite
/// input it never converges).
const MAX_SVD_ITERATIONS: usize = 10_000;

/// The SVD of `m`, bounded: `None` when `m` is not finite or the iteration does not converge.
fn bounded_svd(
    m: DMatrix<Real>,
    u: bool,
    v: bool,
) -> Option<nalgebra::linalg::SVD<Real, nalgebra::Dyn, nalgebra::Dyn>> {
    if !m.iter().all(|x| x.is_finite()) {
        return None;
    }
    // nalgebra's `svd` uses 5 ε as its convergence tolerance: the same, so that the answers are
    // bit for bit those of the unbounded SVD whenever it converges.
    m.try_svd(u, v, 5.0 * Real::EPSILON, MAX_SVD_ITERATIONS)
}
/// A margin z* above −zero_margin(θ) counts as none: clarabel's accuracy on the margin problem,
/// whose data are of order 1 and θ.
fn zero_margin(theta: Real) -> Real {
    1e-8 * (1.0 + theta)
}

/// How [`mu0_with`] computes μ0. In JSON (a simulator's settings): `"exact"` or `"heuristic"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Mu0Method {
    /// The infimum of docs/design.md §3 to the tolerance: closed form for two contacts, exact in
    /// their plane for three in general position, bracketed second-order-cone feasibility
    /// (Dinkelbach steps guarded by bisection) otherwise.
    #[default]
    #[serde(rename = "exact")]
    Bisection,
    /// The paper's heuristic: the force distribution minimising Σ‖tᵢ‖ + λᵢ without a friction
    /// limit, then maxᵢ ‖tᵢ‖/λᵢ. An upper bound on μ0, often a loose one.
    #[serde(rename = "heuristic")]
    PaperHeuristic,
}

impl Mu0Method {
    /// `"exact"` or `"heuristic"`, as in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Mu0Method::Bisection => "exact",
            Mu0Method::PaperHeuristic => "heuristic",
        }
    }
}

/// Options of [`mu0_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mu0Options {
    /// Absolute tolerance of the answer (default [`TOLERANCE`]); at least 1e-9.
    pub tolerance: Real,
    /// The method (default [`Mu0Method::Bisection`]).
    pub method: Mu0Method,
    /// The cap Λ on normal forces λᵢ ≤ Λ (default [`LAMBDA_CAP`]); at least 1. With the
    /// default, three contacts in general position get the uncapped infimum (computed in their
    /// plane); any other cap sends them to the capped second-order-cone program.
    pub lambda_cap: Real,
}

impl Default for Mu0Options {
    fn default() -> Self {
        Mu0Options {
            tolerance: TOLERANCE,
            method: Mu0Method::Bisection,
            lambda_cap: LAMBDA_CAP,
        }
    }
}

impl Mu0Options {
    /// With another tolerance.
    pub fn with_tolerance(mut self, tolerance: Real) -> Self {
        self.tolerance = tolerance;
        self
    }

    /// With another method.
    pub fn with_method(mut self, method: Mu0Method) -> Self {
        self.method = method;
        self
    }

    /// With another cap on the normal forces.
    pub fn with_lambda_cap(mut self, lambda_cap: Real) -> Self {
        self.lambda_cap = lambda_cap;
        self
    }
}

/// Why μ0 could not be computed. "Infinite" is not an error: it is `Ok(None)`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Mu0Error {
    /// A contact position has a NaN or infinite coordinate.
    #[error("contact {index}: non-finite position {position:?}")]
    NonFinitePosition {
        /// Index of the contact in the slice.
        index: usize,
        /// The position as given.
        position: [Real; 3],
    },
    /// A contact normal has a NaN or infinite coordinate.
    #[error("contact {index}: non-finite normal {normal:?}")]
    NonFiniteNormal {
        /// Index of the contact in the slice.
        index: usize,
        /// The normal as given.
        normal: [Real; 3],
    },
    /// A contact normal is shorter than [`MIN_NORMAL`].
    #[error("contact {index}: normal of length {length:e} is shorter than 1e-9")]
    ShortNormal {
        /// Index of the contact in the slice.
        index: usize,
        /// Its length.
        length: Real,
    },
    /// An option is out of range.
    #[error("mu0 option {name} = {value} is out of range (expected {expected})")]
    BadOption {
        /// The option's field name.
        name: &'static str,
        /// Its value.
        value: Real,
        /// What it must be.
        expected: &'static str,
    },
    /// clarabel refused the problem.
    #[error("clarabel rejected the mu0 problem of {contacts} contacts: {message}")]
    SolverSetup {
        /// Number of contacts.
        contacts: usize,
        /// clarabel's message.
        message: String,
    },
    /// clarabel ended without a usable answer.
    #[error("clarabel ended with {status:?} at trial mu {theta} ({contacts} contacts)")]
    Solver {
        /// Number of contacts.
        contacts: usize,
        /// The trial friction coefficient of the failing solve.
        theta: Real,
        /// clarabel's status.
        status: SolverStatus,
    },
    /// The equilibrium equations of the contact set could not be decomposed: they are not finite
    /// (positions so large that their differences overflow), or the SVD did not converge within
    /// its iteration budget.
    #[error("mu0 of {contacts} contacts: the equilibrium equations are degenerate ({what})")]
    Degenerate {
        /// Number of contacts.
        contacts: usize,
        /// What went wrong.
        what: &'static str,
    },
    /// The bracket did not close within the solve budget.
    #[error(
        "mu0 of {contacts} contacts not resolved after {solves} solves: bracket [{lower}, {upper}]"
    )]
    NoConvergence {
        /// Number of contacts.
        contacts: usize,
        /// Solves made.
        solves: usize,
        /// The best lower bound.
        lower: Real,
        /// The best upper bound.
        upper: Real,
    },
}

/// μ0 of a contact set with the default options: `Ok(None)` when it is infinite (no μ ≤ 1e3
/// lets the contacts hold the object), `Err` when the input is bad or the solver failed.
///
/// Positions in metres, normals outward (any nonzero length). The answer does not depend on the
/// frame or on the order of the contacts.
pub fn mu0(contacts: &[ContactPoint]) -> Result<Option<Real>, Mu0Error> {
    mu0_with(contacts, &Mu0Options::default())
}

/// The grasp score max(0, 1 − μ0); 0 for an infinite μ0. The reward of docs/design.md §5.
pub fn score(mu0: Option<Real>) -> Real {
    mu0.map_or(0.0, |m| (1.0 - m).max(0.0))
}

/// μ0 of a contact set with explicit options (see [`mu0`]).
pub fn mu0_with(contacts: &[ContactPoint], opts: &Mu0Options) -> Result<Option<Real>, Mu0Error> {
    check_options(opts)?;
    let normals = unit_normals(contacts)?;
    if contacts.len() < 2 || all_equal(&normals) {
        return Ok(None);
    }
    if opts.method == Mu0Method::Bisection
        && contacts.len() == 3
        && opts.lambda_cap == LAMBDA_CAP
        && let Some(plane) = Plane::new(
            [
                contacts[0].position,
                contacts[1].position,
                contacts[2].position,
            ],
            [-normals[0], -normals[1], -normals[2]],
        )
    {
        return Ok(plane.mu0(opts.tolerance, MU_INFINITE));
    }
    let problem = Problem::new(contacts, &normals, opts.lambda_cap)?;
    let value = match opts.method {
        Mu0Method::PaperHeuristic => problem.heuristic()?,
        Mu0Method::Bisection if contacts.len() == 2 => two_contacts(
            [contacts[0].position, contacts[1].position],
            [normals[0], normals[1]],
        ),
        Mu0Method::Bisection => {
            let limit = if contacts.len() == 3 {
                three_contact_limit(contacts, &normals)
            } else {
                Real::INFINITY
            };
            match problem.exact(opts.tolerance, limit) {
                // Started at a three-contact limit just above the optimum, the steps can stall
                // within a few tolerances of it (seen on 3-D grasps): the search from the top
                // brackets the capped optimum, and the limit still bounds the answer.
                Err(Mu0Error::NoConvergence { .. }) if limit.is_finite() => problem
                    .exact(opts.tolerance, Real::INFINITY)?
                    .map(|m| m.min(limit)),
                other => other?,
            }
        }
    };
    Ok(value.filter(|m| *m <= MU_INFINITE))
}

fn check_options(opts: &Mu0Options) -> Result<(), Mu0Error> {
    if !(opts.tolerance >= 1e-9 && opts.tolerance.is_finite()) {
        return Err(Mu0Error::BadOption {
            name: "tolerance",
            value: opts.tolerance,
            expected: "finite and at least 1e-9",
        });
    }
    if !(opts.lambda_cap >= 1.0 && opts.lambda_cap.is_finite()) {
        return Err(Mu0Error::BadOption {
            name: "lambda_cap",
            value: opts.lambda_cap,
            expected: "finite and at least 1",
        });
    }
    Ok(())
}

/// The normalised normals, or the error naming the first bad contact.
fn unit_normals(contacts: &[ContactPoint]) -> Result<Vec<Vector>, Mu0Error> {
    contacts
        .iter()
        .enumerate()
        .map(|(index, c)| {
            if !c.position.iter().all(|v| v.is_finite()) {
                return Err(Mu0Error::NonFinitePosition {
                    index,
                    position: [c.position.x, c.position.y, c.position.z],
                });
            }
            if !c.normal.iter().all(|v| v.is_finite()) {
                return Err(Mu0Error::NonFiniteNormal {
                    index,
                    normal: [c.normal.x, c.normal.y, c.normal.z],
                });
            }
            // Robustly: a normal of 1e155 has a length (not +inf) and a direction (not zero).
            let length = crate::math::length(&c.normal);
            if length < MIN_NORMAL {
                return Err(Mu0Error::ShortNormal { index, length });
            }
            crate::math::unit(&c.normal).ok_or(Mu0Error::ShortNormal { index, length })
        })
        .collect()
}

/// All outward normals equal: every force presses the same way and nothing balances it.
fn all_equal(normals: &[Vector]) -> bool {
    normals.iter().all(|n| n.dot(&normals[0]) > 1.0 - 1e-15)
}

/// tan of the angle between a force direction `f` (unit) and the inward normal `inward` (unit),
/// infinite when the force does not press into the surface.
fn tan_angle(f: &Vector, inward: &Vector) -> Real {
    let c = f.dot(inward);
    if c <= 0.0 {
        return Real::INFINITY;
    }
    let s = f.cross(inward).norm();
    s / c
}

/// The closed form for two contacts (see the module docs).
fn two_contacts(r: [Point; 2], n: [Vector; 2]) -> Option<Real> {
    let d = r[1] - r[0];
    let dist = d.norm();
    let mu = if dist <= COINCIDENT {
        // f₁ = −f₂ in any direction v: the best v bisects −n̂₁ and n̂₂.
        let a = -n[0];
        let b = n[1];
        let v = a + b;
        if v.norm() < 1e-15 {
            return None;
        }
        let v = v.normalize();
        tan_angle(&v, &a).max(tan_angle(&v, &b))
    } else {
        let u = d / dist;
        let (c1, c2) = (u.dot(&n[0]), u.dot(&n[1]));
        if c1 * c2 >= 0.0 {
            return None;
        }
        // f₁ = αu presses into contact 1 when α u·n̂₁ < 0.
        let f1 = if c1 < 0.0 { u } else { -u };
        tan_angle(&f1, &(-n[0])).max(tan_angle(&(-f1), &(-n[1])))
    };
    mu.is_finite().then_some(mu)
}

/// The least friction that three contacts approach as a pair (i, j) squeezes ever harder and
/// the third, l, presses with a vanishing share of the load: the unattained part of the
/// infimum (see the module docs). Infinite when no pair opposes.
fn three_contact_limit(contacts: &[ContactPoint], normals: &[Vector]) -> Real {
    let r: Vec<Point> = contacts.iter().map(|c| c.position).collect();
    [(0, 1, 2), (0, 2, 1), (1, 2, 0)]
        .iter()
        .map(|&(i, j, l)| {
            let pair = two_contacts([r[i], r[j]], [normals[i], normals[j]]);
            pair.map_or(Real::INFINITY, |m| {
                m.max(weak_contact_friction(r[i], r[j], r[l], &normals[l]))
            })
        })
        .fold(Real::INFINITY, Real::min)
}

/// The least friction with which a weak contact at `rl` (outward normal `nl`) can be balanced by
/// a pair at `ri`, `rj` pressing with unbounded forces. Every wrench with no moment about the
/// pair's line is theirs to cancel, so the weak contact's force must lie in the plane through
/// its position and that line (through the pair's point, when the pair coincides).
fn weak_contact_friction(ri: Point, rj: Point, rl: Point, nl: &Vector) -> Real {
    let inward = -nl;
    let d = rj - ri;
    let p = rl - ri;
    if d.norm() <= COINCIDENT {
        if p.norm() <= COINCIDENT {
            return 0.0;
        }
        let v = p.normalize();
        return tan_angle(&v, &inward).min(tan_angle(&(-v), &inward));
    }
    let m = p.cross(&d.normalize());
    if m.norm() <= COINCIDENT {
        return 0.0;
    }
    let sin = nl.dot(&m.normalize()).abs().min(1.0);
    let cos = (1.0 - sin * sin).sqrt();
    if cos <= 0.0 {
        Real::INFINITY
    } else {
        sin / cos
    }
}

/// A tangent basis (e₁, e₂) of the plane ⊥ n (n unit).
fn tangent_basis(n: &Vector) -> (Vector, Vector) {
    let a = if n.x.abs() <= n.y.abs() && n.x.abs() <= n.z.abs() {
        Vector::x()
    } else if n.y.abs() <= n.z.abs() {
        Vector::y()
    } else {
        Vector::z()
    };
    let e1 = n.cross(&a).normalize();
    let e2 = n.cross(&e1);
    (e1, e2)
}

/// One force distribution: normal forces λᵢ and tangential components tᵢ (tangent basis).
#[derive(Debug, Clone)]
struct Forces {
    lambda: Vec<Real>,
    t: Vec<[Real; 2]>,
}

impl Forces {
    /// maxᵢ ‖tᵢ‖/λᵢ.
    fn ratio(&self) -> Real {
        self.lambda
            .iter()
            .zip(&self.t)
            .map(|(l, t)| {
                if *l > 0.0 {
                    t[0].hypot(t[1]) / l
                } else {
                    Real::INFINITY
                }
            })
            .fold(0.0, Real::max)
    }
}

/// What one margin solve found.
enum Margin {
    /// No force distribution balances, whatever the friction.
    NoEquilibrium,
    /// The optimal margin z* and the minimiser's forces, re-balanced exactly; `exact` is false
    /// when clarabel stopped short of its tolerances (z is then only indicative).
    Point {
        z: Real,
        forces: Forces,
        exact: bool,
    },
}

/// What one clarabel solve found.
enum Outcome {
    /// The primal solution; `exact` when clarabel reached its tolerances.
    Solved { x: Vec<Real>, exact: bool },
    /// Primal infeasible.
    Infeasible,
}

/// The contact set, prepared for the SOCPs: variables per contact i are (λᵢ, tᵢ₁, tᵢ₂) in
/// columns 3i, 3i+1, 3i+2.
struct Problem {
    k: usize,
    /// Orthonormal rows spanning the equilibrium equations (torques about the centroid, scaled by
    /// the largest distance from it): redundant rows of collinear or coincident contacts removed.
    eq: DMatrix<Real>,
    /// Orthonormal columns spanning the null space of the equilibrium equations (3k × d): every
    /// force distribution in equilibrium is `null · c` for one c ∈ Rᵈ.
    null: DMatrix<Real>,
    /// The full 6 × 3k wrench matrix (same scaling), for re-balancing.
    wrench: DMatrix<Real>,
    cap: Real,
}

impl Problem {
    fn new(contacts: &[ContactPoint], normals: &[Vector], cap: Real) -> Result<Problem, Mu0Error> {
        let k = contacts.len();
        let centroid = contacts
            .iter()
            .fold(Vector::zeros(), |acc, c| acc + c.position.coords)
            / k as Real;
        let offsets: Vec<Vector> = contacts
            .iter()
            .map(|c| c.position.coords - centroid)
            .collect();
        let scale = offsets.iter().map(|p| p.norm()).fold(0.0, Real::max);
        let scale = if scale > 1e-12 { scale } else { 1.0 };
        let mut wrench = DMatrix::zeros(6, 3 * k);
        for (i, (p, n)) in offsets.iter().zip(normals).enumerate() {
            let p = p / scale;
            let (e1, e2) = tangent_basis(n);
            for (j, f) in [-n, e1, e2].iter().enumerate() {
                let tau = p.cross(f);
                let col = [f.x, f.y, f.z, tau.x, tau.y, tau.z];
                for (row, v) in col.iter().enumerate() {
                    wrench[(row, 3 * i + j)] = *v;
                }
            }
        }
        let degenerate = |what| Mu0Error::Degenerate { contacts: k, what };
        if !wrench.iter().all(|x| x.is_finite()) {
            return Err(degenerate("not finite"));
        }
        // Padded with zero rows to a square matrix, the SVD yields every right singular vector:
        // those of the nonzero singular values span the equilibrium equations, the rest their
        // null space, the force distributions in equilibrium.
        let padded = wrench.clone().resize_vertically(6.max(3 * k), 0.0);
        let svd = bounded_svd(padded, false, true)
            .ok_or_else(|| degenerate("the SVD did not converge"))?;
        let v_t = svd
            .v_t
            .ok_or_else(|| degenerate("no right singular vectors"))?;
        let s_max = svd.singular_values.max();
        let (keep, free): (Vec<usize>, Vec<usize>) =
            (0..svd.singular_values.len()).partition(|&j| svd.singular_values[j] > 1e-10 * s_max);
        let rows = |picked: &[usize]| {
            let mut m = DMatrix::zeros(picked.len(), 3 * k);
            for (row, &j) in picked.iter().enumerate() {
                m.set_row(row, &v_t.row(j));
            }
            m
        };
        let eq = rows(&keep);
        let null = rows(&free).transpose();
        Ok(Problem {
            k,
            eq,
            null,
            wrench,
            cap,
        })
    }

    /// Triplets of the equilibrium rows (zero cone, first).
    fn push_equilibrium(&self, a: &mut Triplets) {
        for row in 0..self.eq.nrows() {
            for col in 0..3 * self.k {
                let v = self.eq[(row, col)];
                if v != 0.0 {
                    a.push(row, col, v);
                }
            }
        }
    }

    /// Triplets and right-hand sides of `lo` ≤ λᵢ ≤ `hi` (nonnegative cone), from row `first`.
    fn push_bounds(&self, a: &mut Triplets, b: &mut Vec<Real>, first: usize, lo: Real, hi: Real) {
        for i in 0..self.k {
            a.push(first + 2 * i, 3 * i, -1.0);
            b.push(-lo);
            a.push(first + 2 * i + 1, 3 * i, 1.0);
            b.push(hi);
        }
    }

    /// The margin problem at θ with weights w in the full variables (λ, t, z) with the
    /// equilibrium as equality rows: the reference the tests hold [`MarginSolver`] to.
    fn margin_full(&self, theta: Real, w: &[Real]) -> Result<Margin, Mu0Error> {
        let k = self.k;
        let n = 3 * k + 1;
        let z = 3 * k;
        let r = self.eq.nrows();
        let mut a = Triplets::default();
        let mut b = vec![0.0; r];
        self.push_equilibrium(&mut a);
        // The margin grows with the scale of the forces, so the largest normal force sits at the
        // cap: normalise it to 1 (the same problem as 1 ≤ λᵢ ≤ Λ, with numbers of order 1).
        self.push_bounds(&mut a, &mut b, r, 1.0 / self.cap, 1.0);
        let soc = r + 2 * k;
        for (i, wi) in w.iter().enumerate() {
            let row = soc + 3 * i;
            a.push(row, 3 * i, -theta);
            a.push(row, z, -wi);
            a.push(row + 1, 3 * i + 1, -1.0);
            a.push(row + 2, 3 * i + 2, -1.0);
            b.extend([0.0, 0.0, 0.0]);
        }
        let cones = cones(r, k);
        let mut q = vec![0.0; n];
        q[z] = 1.0;
        match self.solve(n, &q, a, &b, &cones, theta)? {
            Outcome::Infeasible => Ok(Margin::NoEquilibrium),
            Outcome::Solved { x, exact } => Ok(Margin::Point {
                z: x[z],
                forces: self.rebalance(&x),
                exact,
            }),
        }
    }

    /// The paper's heuristic: minimise Σ sᵢ + λᵢ with ‖tᵢ‖ ≤ sᵢ, then maxᵢ ‖tᵢ‖/λᵢ.
    fn heuristic(&self) -> Result<Option<Real>, Mu0Error> {
        let k = self.k;
        let n = 4 * k;
        let r = self.eq.nrows();
        let mut a = Triplets::default();
        let mut b = vec![0.0; r];
        self.push_equilibrium(&mut a);
        self.push_bounds(&mut a, &mut b, r, 1.0, self.cap);
        let soc = r + 2 * k;
        for i in 0..k {
            let row = soc + 3 * i;
            a.push(row, 3 * k + i, -1.0);
            a.push(row + 1, 3 * i + 1, -1.0);
            a.push(row + 2, 3 * i + 2, -1.0);
            b.extend([0.0, 0.0, 0.0]);
        }
        let cones = cones(r, k);
        let mut q = vec![1.0; n];
        for i in 0..k {
            q[3 * i + 1] = 0.0;
            q[3 * i + 2] = 0.0;
        }
        match self.solve(n, &q, a, &b, &cones, Real::INFINITY)? {
            Outcome::Infeasible => Ok(None),
            Outcome::Solved { x, .. } => Ok(Some(self.rebalance(&x[..3 * k]).ratio())),
        }
    }

    /// Solve with clarabel.
    fn solve(
        &self,
        n: usize,
        q: &[Real],
        a: Triplets,
        b: &[Real],
        cones: &[SupportedConeT<Real>],
        theta: Real,
    ) -> Result<Outcome, Mu0Error> {
        let m = b.len();
        let p = CscMatrix::zeros((n, n));
        let a = CscMatrix::new_from_triplets(m, n, a.rows, a.cols, a.vals);
        let settings = DefaultSettings {
            verbose: false,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&p, q, &a, b, cones, settings).map_err(|e| {
            Mu0Error::SolverSetup {
                contacts: self.k,
                message: e.to_string(),
            }
        })?;
        solver.solve();
        outcome(&solver, self.k, theta)
    }

    /// The solver's forces, corrected to exact equilibrium by the least change weighted by each
    /// contact's normal force (so that weak contacts keep their ratio), then scaled so that the
    /// least normal force is at least 1.
    fn rebalance(&self, x: &[Real]) -> Forces {
        let k = self.k;
        let x = DVector::from_column_slice(&x[..3 * k]);
        let residual = &self.wrench * &x;
        // δ = D Wᵀ y with D = diag(λᵢ²), (W D Wᵀ) y = −residual.
        let d =
            DVector::from_iterator(3 * k, (0..3 * k).map(|j| x[3 * (j / 3)].max(1e-12).powi(2)));
        let wd = DMatrix::from_fn(6, 3 * k, |r, c| self.wrench[(r, c)] * d[c]);
        let gram = &wd * self.wrench.transpose();
        let y = bounded_svd(gram, true, true)
            .and_then(|svd| svd.solve(&(-&residual), 1e-14 * d.max()).ok())
            .unwrap_or_else(|| DVector::zeros(6));
        let x = x + wd.transpose() * y;
        let lambda: Vec<Real> = (0..k).map(|i| x[3 * i]).collect();
        let least = lambda.iter().copied().fold(Real::INFINITY, Real::min);
        let s = if least > 0.0 && least < 1.0 {
            1.0 / least
        } else {
            1.0
        };
        Forces {
            lambda: lambda.iter().map(|l| l * s).collect(),
            t: (0..k)
                .map(|i| [x[3 * i + 1] * s, x[3 * i + 2] * s])
                .collect(),
        }
    }

    /// The exact μ0, bracketed to `tol`: the capped SOCP's optimum, or `limit` (a value the
    /// infimum approaches without attaining it) when that is lower.
    fn exact(&self, tol: Real, limit: Real) -> Result<Option<Real>, Mu0Error> {
        let k = self.k;
        if limit <= tol {
            return Ok(Some(limit));
        }
        let start = limit.min(MU_INFINITE);
        let ones = vec![1.0; k];
        let Some(mut margin) = MarginSolver::new(self, start, &ones)? else {
            return Ok(None);
        };
        let (z, mut best) = match margin.solve(start, &ones)? {
            Margin::NoEquilibrium => return Ok(None),
            Margin::Point { z, forces, .. } => (z, forces),
        };
        let mut upper = best.ratio();
        if z >= -zero_margin(start) || upper > start {
            // No force distribution of bounded spread does better than `start`.
            return Ok((start < MU_INFINITE).then_some(start));
        }
        let mut lower: Real = 0.0;
        let mut solves = 1;
        let mut bisect = false;
        let mut last_drop = Real::INFINITY;
        while upper > tol && upper - lower > tol {
            if solves >= MAX_SOLVES {
                return Err(Mu0Error::NoConvergence {
                    contacts: k,
                    solves,
                    lower,
                    upper,
                });
            }
            let theta = if bisect {
                0.5 * (lower + upper)
            } else {
                (upper - 0.5 * tol).max(lower)
            };
            let top = best.lambda.iter().copied().fold(0.0, Real::max);
            let w: Vec<Real> = best
                .lambda
                .iter()
                .map(|l| (l / top).max(1.0 / self.cap))
                .collect();
            margin.update(theta, &w)?;
            let (z, forces, exact) = match margin.solve(theta, &w)? {
                Margin::NoEquilibrium => {
                    return Err(Mu0Error::Solver {
                        contacts: k,
                        theta,
                        status: SolverStatus::PrimalInfeasible,
                    });
                }
                Margin::Point { z, forces, exact } => (z, forces, exact),
            };
            solves += 1;
            let (was_upper, was_lower) = (upper, lower);
            let ratio = forces.ratio();
            if ratio < upper {
                upper = ratio;
                best = forces;
            }
            if exact && z >= -zero_margin(theta) && ratio >= theta {
                // No force distribution keeps every contact inside the cones of θ.
                lower = lower.max(theta);
            }
            // Dinkelbach steps converge superlinearly near the optimum: halve the bracket next
            // when one stalls, or gains more than half of what the step before it gained.
            let drop = was_upper - upper;
            let stalled = drop <= 0.0 && lower <= was_lower;
            if bisect {
                bisect = false;
            } else {
                bisect = stalled || drop > 0.5 * last_drop;
                last_drop = drop;
            }
        }
        Ok(Some(upper))
    }
}

/// What clarabel's last solve found.
fn outcome(
    solver: &DefaultSolver<Real>,
    contacts: usize,
    theta: Real,
) -> Result<Outcome, Mu0Error> {
    let x = solver.solution.x.clone();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(Outcome::Solved { x, exact: true }),
        // Near the boundary the margin problem is degenerate; the last iterate is still a
        // force distribution whose ratio can be checked.
        SolverStatus::InsufficientProgress | SolverStatus::MaxIterations
            if x.iter().all(|v| v.is_finite()) =>
        {
            Ok(Outcome::Solved { x, exact: false })
        }
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Ok(Outcome::Infeasible)
        }
        status => Err(Mu0Error::Solver {
            contacts,
            theta,
            status,
        }),
    }
}

/// The margin problem of the module docs over the force distributions in equilibrium,
/// `x = null · c`: variables (c, z), no equality rows. One clarabel solver is set up per contact
/// set and its data overwritten for each (θ, w), keeping its factorisation's structure.
struct MarginSolver<'p> {
    problem: &'p Problem,
    solver: DefaultSolver<Real>,
}

impl<'p> MarginSolver<'p> {
    /// The solver at θ with weights w; `None` when only the zero force distribution is in
    /// equilibrium (no contact set of fewer than three contacts in general position reaches here).
    fn new(problem: &'p Problem, theta: Real, w: &[Real]) -> Result<Option<Self>, Mu0Error> {
        let (k, d) = (problem.k, problem.null.ncols());
        if d == 0 {
            return Ok(None);
        }
        let setup = |message: String| Mu0Error::SolverSetup {
            contacts: k,
            message,
        };
        // Rows: 2k bounds 1/Λ ≤ λᵢ ≤ 1 (the largest normal force at the cap, normalised to 1, as
        // in the module docs), then per contact the cone (θλᵢ + wᵢz, tᵢ).
        let m = 5 * k;
        let mut b = Vec::with_capacity(m);
        for _ in 0..k {
            b.extend([-1.0 / problem.cap, 1.0]);
        }
        b.extend(std::iter::repeat_n(0.0, 3 * k));
        let mut cones = vec![SupportedConeT::NonnegativeConeT(2 * k)];
        cones.extend((0..k).map(|_| SupportedConeT::SecondOrderConeT(3)));
        let mut q = vec![0.0; d + 1];
        q[d] = 1.0;
        let p = CscMatrix::zeros((d + 1, d + 1));
        let a = Self::matrix(problem, theta, w);
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            // Refinement buys accuracy the termination test does not need here (it checks
            // the residuals themselves): a fifth of the time (benches/mu0.rs).
            iterative_refinement_enable: false,
            ..DefaultSettings::default()
        };
        let solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
            .map_err(|e| setup(e.to_string()))?;
        Ok(Some(MarginSolver { problem, solver }))
    }

    /// The constraint matrix at (θ, w), column by column: its pattern does not depend on them.
    fn matrix(problem: &Problem, theta: Real, w: &[Real]) -> CscMatrix<Real> {
        let (k, d) = (problem.k, problem.null.ncols());
        let m = 5 * k;
        let mut colptr = Vec::with_capacity(d + 2);
        let mut rowval = Vec::with_capacity(m * d + k);
        let mut nzval = Vec::with_capacity(m * d + k);
        colptr.push(0);
        for j in 0..d {
            let column = problem.null.column(j);
            for i in 0..k {
                rowval.extend([2 * i, 2 * i + 1]);
                nzval.extend([-column[3 * i], column[3 * i]]);
            }
            for i in 0..k {
                let row = 2 * k + 3 * i;
                rowval.extend([row, row + 1, row + 2]);
                nzval.extend([
                    -theta * column[3 * i],
                    -column[3 * i + 1],
                    -column[3 * i + 2],
                ]);
            }
            colptr.push(rowval.len());
        }
        for (i, wi) in w.iter().enumerate() {
            rowval.push(2 * k + 3 * i);
            nzval.push(-wi);
        }
        colptr.push(rowval.len());
        CscMatrix::new(m, d + 1, colptr, rowval, nzval)
    }

    /// Overwrite θ and w.
    fn update(&mut self, theta: Real, w: &[Real]) -> Result<(), Mu0Error> {
        let a = Self::matrix(self.problem, theta, w);
        self.solver.update_A(&a).map_err(|e| Mu0Error::SolverSetup {
            contacts: self.problem.k,
            message: e.to_string(),
        })
    }

    /// Solve at the θ and w last set. Where clarabel stops short of its tolerances on the
    /// reduced problem (near-degenerate sets: coplanar faces without noise), the full problem is
    /// solved instead.
    fn solve(&mut self, theta: Real, w: &[Real]) -> Result<Margin, Mu0Error> {
        self.solver.solve();
        let problem = self.problem;
        match outcome(&self.solver, problem.k, theta)? {
            Outcome::Infeasible => Ok(Margin::NoEquilibrium),
            Outcome::Solved { exact: false, .. } => problem.margin_full(theta, w),
            Outcome::Solved { x, exact } => {
                let d = problem.null.ncols();
                let forces = &problem.null * DVector::from_column_slice(&x[..d]);
                Ok(Margin::Point {
                    z: x[d],
                    forces: problem.rebalance(forces.as_slice()),
                    exact,
                })
            }
        }
    }
}

/// Sparse matrix entries in triplet form.
#[derive(Default)]
struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<Real>,
}

impl Triplets {
    fn push(&mut self, row: usize, col: usize, val: Real) {
        self.rows.push(row);
        self.cols.push(col);
        self.vals.push(val);
    }
}

/// The cones of both programs: `r` equilibrium rows (zero cone), the `2k` bounds on the λᵢ
/// (non-negative cone), then one second-order cone of 3 rows per contact.
fn cones(r: usize, k: usize) -> Vec<SupportedConeT<Real>> {
    let mut cones = vec![
        SupportedConeT::ZeroConeT(r),
        SupportedConeT::NonnegativeConeT(2 * k),
    ];
    cones.extend((0..k).map(|_| SupportedConeT::SecondOrderConeT(3)));
    cones
}

#[cfg(test)]
mod tests;
