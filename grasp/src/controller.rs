//! The control basis Π = {π_T1, π_T2, π_12, π_T12} (docs/paper.md §3, docs/design.md §3 and §5a).
//!
//! A grasp controller π_c descends the squared wrench residual ε of the fingers of its contact
//! set c, using only what touch tells it: the measured positions and outward normals of the
//! enlisted contacts at this probe, and its own memory of the probes it made in this segment.
//! It never sees the object.
//!
//! # The local surface model
//!
//! A planar surface model has no gradient on a cylinder: with normals through the axis the
//! torque about the centroid vanishes, so moving a contact along its tangent changes ε only
//! through the change of its normal. The controller therefore models the surface at each
//! contact as locally of **constant curvature** κ (isotropic in the tangent plane): sliding the
//! contact by a tangential displacement dr turns its outward normal by dn = κ dr, so its
//! inward force f = −n̂ changes by −κ dr.
//!
//! κ is estimated per contact from the controller's own successive probes in the segment — the
//! change of the measured normal per measured tangential displacement — regularised towards a
//! prior radius ([`ControllerSettings::curvature_prior`]) by a least-squares fit:
//!
//! ```text
//! κ = (Σ Δn·Δr_t + w κ₀) / (Σ |Δr_t|² + w)      clamped to [0, max_curvature]
//! ```
//!
//! with κ₀ = 1 / curvature_prior and w = [`ControllerSettings::curvature_prior_weight`] (m²:
//! how much squared displacement the prior is worth). At a segment's first probe κ = κ₀; on a
//! flat face κ falls towards 0 as the contact travels (a few centimetres), on a cylinder it
//! stays near 1/R. Both a fixed prior (w → ∞) and an estimate (w → 0) worked in a prototype; the
//! blend is robust to tactile noise when the moves are small (then the prior dominates).
//! Defaults: prior radius 4 cm (κ₀ = 25/m) and w = 1e-3 m² (the prior is worth about 3 cm of
//! travel). A lingering belief in curvature keeps a contact moving across a flat face towards a
//! vertex, where the normal does turn; with a weak prior (w = 2.5e-5) the thumb pairs on boxes
//! stalled more often (about 80% good grasps against 85–88%) in the simulator's tuning.
//!
//! # The step
//!
//! With s the tangential coordinates of the enlisted contacts (two per contact, an orthonormal
//! tangent basis of the measured normal), the residual ρ(s) has the Jacobian (per tangent
//! direction t̂ of contact i, F = Σ fⱼ, n contacts, r̄ the centroid)
//!
//! ```text
//! ∂ρ_F/∂sᵢ = −κᵢ t̂        ∂ρ_τ/∂sᵢ = [ t̂ × (fᵢ − F/n) − κᵢ (rᵢ − r̄) × t̂ ] / ℓ
//! ```
//!
//! and ∇ε = 2 Jᵀρ. The step is the damped Gauss–Newton (Levenberg) direction
//! s = −gain · (JᵀJ + λI)⁻¹ Jᵀρ, a positively preconditioned gradient descent on ε, scaled down
//! so that no fingertip moves more than `max_step`. Displacements are in metres, in the frame of
//! the measurements (the hand frame), tangential to the measured surface.
//!
//! # Convergence
//!
//! ε̇ₖ = εₖ − εₖ₋₁ within the segment (NaN at its first probe, and after a probe whose ε was
//! undefined); the controller declares convergence at a probe where |ε̇| < δ (default 1e-2).
//!
//! ```
//! use grasp::contact::{Contact, ContactSet, Finger};
//! use grasp::controller::{Controller, ControllerSettings};
//! use grasp::math::{Point, Vector};
//! let contact = |finger, a: f64| Contact {
//!     finger,
//!     in_contact: true,
//!     position: Point::new(0.03 * a.cos(), 0.03 * a.sin(), 0.0),
//!     normal: Vector::new(a.cos(), a.sin(), 0.0),
//!     normal_force: 0.07,
//! };
//! // Thumb and finger 1 on a cylinder of radius 3 cm, 150° apart.
//! let probe = [contact(Finger::T, -1.4), contact(Finger::F1, 1.2), contact(Finger::F2, 2.0)];
//! let mut pi = Controller::new(ContactSet::T1, ControllerSettings::default());
//! let report = pi.observe(&probe);
//! assert!(report.epsilon > 0.0 && report.epsilon_dot.is_nan() && !report.converged);
//! let command = pi.command(&probe);
//! assert_eq!(command.len(), 2); // one displacement per enlisted finger
//! ```

use serde::{Deserialize, Serialize};

use crate::contact::{Contact, ContactPoint, ContactSet, Finger, enlisted};
use crate::epsilon::{ELL, epsilon, wrench_residual};
use crate::math::{Real, Vector};

/// The settings of the control basis: they go into policy files and into the recording's
/// `graspbag` metadata record (key `controller`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerSettings {
    /// Convergence threshold δ on |ε̇| (per probe); default 1e-2 (docs/design.md §3).
    pub delta: Real,
    /// The characteristic length ℓ (metres) that scales torques into ε; default 0.05.
    pub ell: Real,
    /// Fraction of the damped Gauss–Newton step taken per probe (dimensionless, 0 < gain ≤ 1).
    pub gain: Real,
    /// Levenberg damping λ (1/m²) added to JᵀJ; keeps the step finite along directions that do
    /// not change ε (e.g. both fingers of a pair sliding together along parallel faces).
    pub damping: Real,
    /// The largest displacement of one fingertip per probe (metres).
    pub max_step: Real,
    /// Prior radius of curvature of the surface at a contact (metres); κ₀ = 1 / curvature_prior.
    pub curvature_prior: Real,
    /// Weight of the prior in the curvature estimate (m² of tangential displacement); very
    /// large means "always the prior", 0 means "only the estimate".
    pub curvature_prior_weight: Real,
    /// The largest curvature the estimate may report (1/m).
    pub max_curvature: Real,
}

impl Default for ControllerSettings {
    fn default() -> Self {
        ControllerSettings {
            delta: 1e-2,
            ell: ELL,
            gain: 0.6,
            damping: 100.0,
            max_step: 0.008,
            curvature_prior: 0.04,
            curvature_prior_weight: 1e-3,
            max_curvature: 200.0,
        }
    }
}

impl ControllerSettings {
    /// Sets δ.
    pub fn with_delta(mut self, delta: Real) -> Self {
        self.delta = delta;
        self
    }
    /// Sets the gain.
    pub fn with_gain(mut self, gain: Real) -> Self {
        self.gain = gain;
        self
    }
    /// Sets the prior radius of curvature (metres).
    pub fn with_curvature_prior(mut self, radius: Real) -> Self {
        self.curvature_prior = radius;
        self
    }
    /// Sets the prior's weight (m²).
    pub fn with_curvature_prior_weight(mut self, weight: Real) -> Self {
        self.curvature_prior_weight = weight;
        self
    }
    /// Sets the largest step (metres).
    pub fn with_max_step(mut self, max_step: Real) -> Self {
        self.max_step = max_step;
        self
    }

    /// Checks the settings, naming the first one out of range: δ, ℓ, the gain, the largest step
    /// and the prior radius must be finite and positive (the gain at most 1), the damping, the
    /// prior's weight and the largest curvature finite and non-negative. The one check of
    /// controller settings: the simulator's (`sim::SimSettings::validate`) and every policy
    /// file's (`learn::policy::PolicyFile`) go through it.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("delta", self.delta),
            ("ell", self.ell),
            ("gain", self.gain),
            ("max_step", self.max_step),
            ("curvature_prior", self.curvature_prior),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "controller.{name} = {v:e} must be finite and positive"
                ));
            }
        }
        if self.gain > 1.0 {
            return Err(format!(
                "controller.gain = {:e} must be at most 1 (a fraction of the step)",
                self.gain
            ));
        }
        let non_negative = [
            ("damping", self.damping),
            ("curvature_prior_weight", self.curvature_prior_weight),
            ("max_curvature", self.max_curvature),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "controller.{name} = {v:e} must be finite and non-negative"
                ));
            }
        }
        Ok(())
    }

    /// The prior curvature κ₀ (1/m); 0 for a non-positive or infinite prior radius.
    pub fn prior_curvature(&self) -> Real {
        if self.curvature_prior.is_finite() && self.curvature_prior > 0.0 {
            (1.0 / self.curvature_prior).min(self.max_curvature)
        } else {
            0.0
        }
    }
}

/// What the controller reports about one probe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeReport {
    /// ε of the enlisted contacts (NaN when undefined).
    pub epsilon: Real,
    /// ε̇ = ε − ε at the segment's previous probe (NaN at the segment's first probe).
    pub epsilon_dot: Real,
    /// |ε̇| < δ.
    pub converged: bool,
}

/// A commanded displacement of one enlisted fingertip (metres, hand frame, tangential to the
/// measured surface).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Displacement {
    /// Which finger.
    pub finger: Finger,
    /// The displacement.
    pub displacement: Vector,
}

/// The displacements a controller commands for one probe, one per enlisted finger in the set's
/// order (none when an enlisted contact is undefined), held inline: a slice by deref.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    displacements: [Displacement; 3],
    len: usize,
}

impl Command {
    /// No displacement.
    pub const NONE: Command = Command {
        displacements: [Displacement {
            finger: Finger::T,
            displacement: Vector::new(0.0, 0.0, 0.0),
        }; 3],
        len: 0,
    };
}

impl std::ops::Deref for Command {
    type Target = [Displacement];
    fn deref(&self) -> &[Displacement] {
        &self.displacements[..self.len]
    }
}

/// The curvature estimate of one contact (module docs) as its successive measured points
/// arrive: the sums of the least-squares fit, regularised towards the prior.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvatureEstimate {
    num: Real,
    den: Real,
    last: Option<ContactPoint>,
}

impl CurvatureEstimate {
    /// No history: the prior alone.
    pub fn new(settings: &ControllerSettings) -> Self {
        let w = settings.curvature_prior_weight.max(0.0);
        CurvatureEstimate {
            num: w * settings.prior_curvature(),
            den: w,
            last: None,
        }
    }

    /// Takes in the contact's next measured point. A pair whose normals cancel, or whose
    /// differences are not finite, is skipped.
    pub fn push(&mut self, b: ContactPoint) {
        if let Some(a) = self.last {
            let (na, nb) = (a.normal.normalize(), b.normal.normalize());
            let mid = na + nb;
            if mid.norm() >= 1e-9 {
                let mid = mid.normalize();
                let dr = b.position - a.position;
                let dr_t = dr - mid * mid.dot(&dr);
                let dn = nb - na;
                if dr_t.iter().chain(dn.iter()).all(|v| v.is_finite()) {
                    self.num += dn.dot(&dr_t);
                    self.den += dr_t.norm_squared();
                }
            }
        }
        self.last = Some(b);
    }

    /// κ (1/m), clamped to [0, max_curvature]; the prior when there is nothing to fit.
    pub fn value(&self, settings: &ControllerSettings) -> Real {
        if self.den <= 0.0 {
            return settings.prior_curvature();
        }
        (self.num / self.den).clamp(0.0, settings.max_curvature)
    }
}

/// The curvature of the surface at one contact, estimated from its successive measured
/// contacts within a segment (`history`, oldest first), regularised towards the prior
/// (module docs). Non-finite entries are skipped.
pub fn estimate_curvature(settings: &ControllerSettings, history: &[ContactPoint]) -> Real {
    let mut estimate = CurvatureEstimate::new(settings);
    for &point in history {
        estimate.push(point);
    }
    estimate.value(settings)
}

/// An orthonormal basis of the tangent plane of unit normal `n`; the first vector is horizontal
/// (ẑ × n) unless n is nearly vertical.
pub fn tangent_basis(n: &Vector) -> [Vector; 2] {
    let up = Vector::z();
    let t1 = up.cross(n);
    let t1 = if t1.norm() > 0.1 {
        t1.normalize()
    } else {
        Vector::x().cross(n).normalize()
    };
    [t1, n.cross(&t1)]
}

/// The Jacobian of the residual ρ with respect to the tangential coordinates of the contacts
/// (columns per contact: its two [`tangent_basis`] directions; columns 2n.. are zero), under the
/// constant curvature model with curvature `curvatures[i]` at contact i. At most three contacts.
pub fn residual_jacobian(contacts: &[ContactPoint], curvatures: &[Real], ell: Real) -> Jacobian {
    let n = contacts.len().min(3);
    let mut jac = Jacobian::zeros();
    if n == 0 {
        return jac;
    }
    let mut forces = [Vector::zeros(); 3];
    for (f, c) in forces.iter_mut().zip(contacts) {
        *f = -c.normal.normalize();
    }
    let total: Vector = forces[..n].iter().sum();
    let centroid = contacts[..n]
        .iter()
        .fold(Vector::zeros(), |acc, c| acc + c.position.coords)
        / n as Real;
    for (i, c) in contacts[..n].iter().enumerate() {
        let kappa = curvatures[i];
        let arm = c.position.coords - centroid;
        for (k, t) in tangent_basis(&c.normal.normalize()).iter().enumerate() {
            let d_force = -kappa * t;
            let d_torque = (t.cross(&(forces[i] - total / n as Real)) - kappa * arm.cross(t)) / ell;
            let col = 2 * i + k;
            for r in 0..3 {
                jac[(r, col)] = d_force[r];
                jac[(r + 3, col)] = d_torque[r];
            }
        }
    }
    jac
}

/// The residual's Jacobian with respect to the tangential coordinates of up to three contacts
/// (6 × 6; [`residual_jacobian`]).
pub type Jacobian = nalgebra::SMatrix<Real, 6, 6>;

/// One controller step, a pure function that allocates nothing: the tangential displacements of
/// `contacts` (at most three) that descend ε under the constant curvature model with
/// `curvatures` (1/m per contact), in the order of `contacts`. Zero displacements when ε is
/// already zero or the system is degenerate.
pub fn descent_step(
    settings: &ControllerSettings,
    contacts: &[ContactPoint],
    curvatures: &[Real],
) -> [Vector; 3] {
    let n = contacts.len().min(3);
    let zero = [Vector::zeros(); 3];
    if n == 0 {
        return zero;
    }
    let rho = wrench_residual(&contacts[..n], settings.ell);
    let jac = residual_jacobian(&contacts[..n], curvatures, settings.ell);
    // Columns 2n.. of J are zero: with the damping on the whole diagonal their coordinates
    // solve to zero, and the first 2n are those of the n-contact system.
    let mut normal = jac.transpose() * jac;
    for d in 0..6 {
        normal[(d, d)] += settings.damping.max(1e-12);
    }
    let rhs = -(jac.transpose() * rho) * settings.gain;
    let Some(chol) = normal.cholesky() else {
        return zero;
    };
    let s = chol.solve(&rhs);
    let mut steps = zero;
    for (i, c) in contacts[..n].iter().enumerate() {
        let [t1, t2] = tangent_basis(&c.normal.normalize());
        steps[i] = t1 * s[2 * i] + t2 * s[2 * i + 1];
    }
    let longest = steps.iter().map(|d| d.norm()).fold(0.0, Real::max);
    if !longest.is_finite() {
        return zero;
    }
    if longest > settings.max_step {
        let scale = settings.max_step / longest;
        for d in &mut steps {
            *d *= scale;
        }
    }
    steps
}

/// A grasp controller π_c with its memory of the probes of the current segment: the last ε and
/// each enlisted contact's curvature estimate over the trailing run of probes in which every
/// enlisted contact was defined. It allocates nothing after it is made.
///
/// Use: at each probe of its segment, [`Controller::observe`] the measured contacts (ε, ε̇,
/// convergence); before the next probe, [`Controller::command`] the displacements from the
/// latest measurement. A new segment is a new `Controller`.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    set: ContactSet,
    settings: ControllerSettings,
    probes: usize,
    curvature: [CurvatureEstimate; 3],
    last_epsilon: Option<Real>,
}

impl Controller {
    /// A controller at the start of a segment, with empty memory.
    pub fn new(set: ContactSet, settings: ControllerSettings) -> Self {
        Controller {
            set,
            settings,
            probes: 0,
            curvature: [CurvatureEstimate::new(&settings); 3],
            last_epsilon: None,
        }
    }

    /// The contact set c of π_c.
    pub fn contact_set(&self) -> ContactSet {
        self.set
    }

    /// The settings.
    pub fn settings(&self) -> &ControllerSettings {
        &self.settings
    }

    /// Probes observed in this segment.
    pub fn probes_in_segment(&self) -> usize {
        self.probes
    }

    /// Takes in one probe's measured contacts (every finger; the enlisted ones are chosen by
    /// `Contact::finger`), remembers them, and reports ε, ε̇ and convergence.
    pub fn observe(&mut self, contacts: &[Contact]) -> ProbeReport {
        let points = enlisted(contacts, self.set);
        let eps = points
            .as_deref()
            .map_or(Real::NAN, |p| epsilon(p, self.settings.ell));
        let eps_dot = match (self.last_epsilon, eps.is_finite()) {
            (Some(prev), true) => eps - prev,
            _ => Real::NAN,
        };
        self.last_epsilon = eps.is_finite().then_some(eps);
        self.probes += 1;
        match &points {
            Some(points) => {
                for (estimate, &point) in self.curvature.iter_mut().zip(points.iter()) {
                    estimate.push(point);
                }
            }
            // The trailing run of defined probes starts again.
            None => self.curvature = [CurvatureEstimate::new(&self.settings); 3],
        }
        ProbeReport {
            epsilon: eps,
            epsilon_dot: eps_dot,
            converged: eps_dot.abs() < self.settings.delta,
        }
    }

    /// The curvature estimate at each enlisted finger (1/m, in the set's finger order; entries
    /// past the set's fingers are the prior), from the trailing run of this segment's probes in
    /// which every enlisted finger was measured.
    pub fn curvatures(&self) -> [Real; 3] {
        self.curvature
            .map(|estimate| estimate.value(&self.settings))
    }

    /// The displacements the controller commands for the next probe, computed from the latest
    /// measured contacts (`latest`: every finger; at a segment's first command this is the
    /// previous segment's last probe) and the curvature it estimated from its memory. Empty
    /// when an enlisted contact is undefined (nothing to descend).
    pub fn command(&self, latest: &[Contact]) -> Command {
        let Some(points) = enlisted(latest, self.set) else {
            return Command::NONE;
        };
        let steps = descent_step(&self.settings, &points, &self.curvatures());
        let mut command = Command::NONE;
        for (&finger, displacement) in self.set.fingers().iter().zip(steps) {
            command.displacements[command.len] = Displacement {
                finger,
                displacement,
            };
            command.len += 1;
        }
        command
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finding_12_controller_settings_are_validated_by_name() {
        assert!(ControllerSettings::default().validate().is_ok());
        let d = ControllerSettings::default();
        for (bad, name) in [
            (d.with_delta(0.0), "delta"),
            (d.with_delta(Real::NAN), "delta"),
            (d.with_gain(-5.0), "gain"),
            (d.with_gain(2.0), "gain"),
            (d.with_max_step(0.0), "max_step"),
            (d.with_curvature_prior(-1.0), "curvature_prior"),
            (
                d.with_curvature_prior_weight(-1.0),
                "curvature_prior_weight",
            ),
            (ControllerSettings { ell: 0.0, ..d }, "ell"),
            (
                ControllerSettings {
                    damping: Real::INFINITY,
                    ..d
                },
                "damping",
            ),
            (
                ControllerSettings {
                    max_curvature: -1.0,
                    ..d
                },
                "max_curvature",
            ),
        ] {
            let e = bad.validate().unwrap_err();
            assert!(e.contains(&format!("controller.{name} =")), "{e}");
        }
    }
    use crate::epsilon::{epsilon_gradient_normals, epsilon_gradient_positions};
    use crate::math::Point;

    fn cp(p: [f64; 3], n: [f64; 3]) -> ContactPoint {
        ContactPoint::new(Point::new(p[0], p[1], p[2]), Vector::new(n[0], n[1], n[2]))
    }

    fn on_circle(radius: f64, angle: f64) -> ContactPoint {
        let u = Vector::new(angle.cos(), angle.sin(), 0.0);
        ContactPoint::new(Point::from(u * radius), u)
    }

    #[test]
    fn jacobian_gives_the_chain_rule_gradient() {
        let contacts = [
            cp([-0.03, 0.01, 0.002], [-1.0, 0.3, 0.1]),
            cp([0.028, 0.012, -0.004], [0.8, 0.5, -0.2]),
            cp([0.001, -0.035, 0.003], [0.1, -1.0, 0.05]),
        ];
        let kappa = [20.0, 0.0, 35.0];
        let jac = residual_jacobian(&contacts, &kappa, ELL);
        let rho = wrench_residual(&contacts, ELL);
        let grad = jac.transpose() * rho * 2.0;
        let gp = epsilon_gradient_positions(&contacts, ELL);
        let gn = epsilon_gradient_normals(&contacts, ELL);
        for (i, c) in contacts.iter().enumerate() {
            for (k, t) in tangent_basis(&c.normal.normalize()).iter().enumerate() {
                // dr = t ds, df = −κ t ds
                let expected = gp[i].dot(t) - kappa[i] * gn[i].dot(t);
                assert!(
                    (grad[2 * i + k] - expected).abs() < 1e-9 * (1.0 + expected.abs()),
                    "contact {i} dir {k}: {} vs {expected}",
                    grad[2 * i + k]
                );
            }
        }
    }

    /// Moves the contacts on a circle of radius `radius` by the step and re-projects them.
    fn move_on_circle(
        contacts: &[ContactPoint],
        steps: &[Vector],
        radius: f64,
    ) -> Vec<ContactPoint> {
        contacts
            .iter()
            .zip(steps)
            .map(|(c, d)| {
                let q = c.position + d;
                on_circle(radius, q.y.atan2(q.x))
            })
            .collect()
    }

    #[test]
    fn step_decreases_epsilon_on_a_cylinder_pair_with_a_curvature_prior() {
        let settings = ControllerSettings::default().with_curvature_prior(0.04);
        let radius = 0.03;
        let mut pair = vec![on_circle(radius, -1.5), on_circle(radius, 1.1)];
        // a planar model has no gradient here
        let flat = descent_step(&settings, &pair, &[0.0, 0.0]);
        assert!(flat.iter().all(|d| d.norm() < 1e-12));
        let mut eps = epsilon(&pair, ELL);
        let start = eps;
        for _ in 0..15 {
            let kappa = [settings.prior_curvature(); 2];
            let steps = descent_step(&settings, &pair, &kappa);
            pair = move_on_circle(&pair, &steps, radius);
            let next = epsilon(&pair, ELL);
            assert!(next <= eps + 1e-12, "ε rose from {eps} to {next}");
            eps = next;
        }
        assert!(start > 0.2 && eps < 1e-3, "ε went from {start} to {eps}");
    }

    #[test]
    fn step_decreases_epsilon_on_offset_pairs_on_parallel_faces() {
        // Faces y = ±0.03; thumb below at x = −0.012, finger above at x = 0.01.
        let settings = ControllerSettings::default();
        for kappa in [0.0, settings.prior_curvature()] {
            let mut xs = [-0.012, 0.01];
            let mut eps = Real::INFINITY;
            for _ in 0..20 {
                let pair = [
                    cp([xs[0], -0.03, 0.0], [0.0, -1.0, 0.0]),
                    cp([xs[1], 0.03, 0.0], [0.0, 1.0, 0.0]),
                ];
                let now = epsilon(&pair, ELL);
                assert!(now <= eps + 1e-12, "κ={kappa}: ε rose from {eps} to {now}");
                eps = now;
                let steps = descent_step(&settings, &pair, &[kappa, kappa]);
                // flat faces: the fingers slide along x
                xs[0] += steps[0].x;
                xs[1] += steps[1].x;
            }
            assert!(eps < 1e-4, "κ={kappa}: ε = {eps}");
        }
    }

    #[test]
    fn curvature_estimate_finds_a_cylinder_and_a_flat_face() {
        let settings = ControllerSettings::default().with_curvature_prior_weight(1e-6);
        let circle: Vec<_> = (0..6).map(|k| on_circle(0.025, 0.1 * k as f64)).collect();
        let k = estimate_curvature(&settings, &circle);
        assert!((k - 40.0).abs() < 2.0, "κ = {k}");
        let flat: Vec<_> = (0..6)
            .map(|k| cp([0.004 * k as f64, 0.03, 0.0], [0.0, 1.0, 0.0]))
            .collect();
        let k = estimate_curvature(&settings, &flat);
        assert!(k < 1.0, "κ = {k}");
        // no history: the prior
        let k = estimate_curvature(&settings, &flat[..1]);
        assert!((k - settings.prior_curvature()).abs() < 1e-12);
    }

    #[test]
    fn convergence_needs_two_probes_and_a_small_epsilon_dot() {
        let contact = |finger, p: ContactPoint| Contact {
            finger,
            in_contact: true,
            position: p.position,
            normal: p.normal,
            normal_force: 0.07,
        };
        let probe = [
            contact(Finger::T, on_circle(0.03, -1.57)),
            contact(Finger::F1, on_circle(0.03, 1.57)),
            contact(Finger::F2, on_circle(0.03, 2.0)),
        ];
        let mut pi = Controller::new(ContactSet::T1, ControllerSettings::default());
        let first = pi.observe(&probe);
        assert!(first.epsilon_dot.is_nan() && !first.converged);
        let second = pi.observe(&probe);
        assert!(second.epsilon_dot.abs() < 1e-12 && second.converged);
        let mut off = probe;
        off[1].in_contact = false;
        let third = pi.observe(&off);
        assert!(third.epsilon.is_nan() && !third.converged);
        assert!(pi.command(&off).is_empty());
        assert_eq!(pi.command(&probe).len(), 2);
    }

    #[test]
    fn settings_round_trip_through_json() {
        let s = ControllerSettings::default().with_delta(2e-2);
        let json = serde_json::to_string(&s).unwrap();
        let back: ControllerSettings = serde_json::from_str(&json).unwrap();
        assert_eq!(s, back);
        let partial: ControllerSettings = serde_json::from_str(r#"{"delta": 0.5}"#).unwrap();
        assert_eq!(partial.delta, 0.5);
        assert_eq!(partial.ell, ELL);
    }
}
