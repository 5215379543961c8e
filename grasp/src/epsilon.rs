//! The squared wrench residual ε of docs/design.md §3 (docs/paper.md eq. 1), its gradient and ε̇.
//!
//! Each enlisted contact applies the unit inward force fᵢ = −nᵢ/‖nᵢ‖ at its measured position
//! rᵢ. Torques are taken about the centroid r̄ of the enlisted contacts and divided by the hand's
//! characteristic length ℓ:
//!
//! ```text
//! ρ = Σᵢ [ fᵢ ; (rᵢ − r̄) × fᵢ / ℓ ]        ε = ρᵀρ
//! ```
//!
//! ```
//! use grasp::contact::ContactPoint;
//! use grasp::epsilon::{epsilon, ELL};
//! use grasp::math::{Point, Vector};
//! // An antipodal pair: the forces cancel and their line passes through both contacts.
//! let pair = [
//!     ContactPoint::new(Point::new(-0.03, 0.0, 0.0), -Vector::x()),
//!     ContactPoint::new(Point::new(0.03, 0.0, 0.0), Vector::x()),
//! ];
//! assert!(epsilon(&pair, ELL).abs() < 1e-12);
//! ```

use crate::contact::{Contact, ContactPoint, ContactSet, enlisted_points};
use crate::math::{Point, Real, Vector, Wrench, unit};

/// The hand's characteristic length ℓ (metres) that scales torques into ε.
pub const ELL: Real = 0.05;

/// The unit inward force of a contact: −n/‖n‖, normalised robustly ([`unit`]: a normal of
/// 1e155 is the direction it points in, not zero); zero for a zero or non-finite normal, which
/// the callers exclude.
fn inward_force(c: &ContactPoint) -> Vector {
    -unit(&c.normal).unwrap_or_else(Vector::zeros)
}

/// The centroid r̄ of the contact positions.
fn centroid(contacts: &[ContactPoint]) -> Point {
    let sum = contacts
        .iter()
        .fold(Vector::zeros(), |acc, c| acc + c.position.coords);
    Point::from(sum / contacts.len() as Real)
}

/// The wrench residual ρ (force in newtons of unit contacts; torque divided by `ell`).
///
/// The caller guarantees finite positions and normals of nonzero length ([`enlisted_points`]
/// does); an empty slice gives the zero wrench.
pub fn wrench_residual(contacts: &[ContactPoint], ell: Real) -> Wrench {
    if contacts.is_empty() {
        return Wrench::zeros();
    }
    let r_bar = centroid(contacts);
    let mut rho = Wrench::zeros();
    for c in contacts {
        let f = inward_force(c);
        let tau = (c.position - r_bar).cross(&f) / ell;
        rho += Wrench::new(f.x, f.y, f.z, tau.x, tau.y, tau.z);
    }
    rho
}

/// ε = ρᵀρ of a set of contact points.
pub fn epsilon(contacts: &[ContactPoint], ell: Real) -> Real {
    wrench_residual(contacts, ell).norm_squared()
}

/// ε of the fingers of `set` in a probe's contacts; NaN when an enlisted finger is missing, not
/// in contact, or has a non-finite position or normal, or a normal shorter than 1e-9.
pub fn epsilon_of(contacts: &[Contact], set: ContactSet, ell: Real) -> Real {
    enlisted_points(contacts, set).map_or(Real::NAN, |pts| epsilon(&pts, ell))
}

/// ∂ε/∂rⱼ for every contact j, holding the normals fixed.
///
/// With ρ_τ the torque part of ρ, F = Σ fᵢ and n contacts, moving rⱼ by dr changes ρ_τ by
/// dr × (fⱼ − F/n)/ℓ (the centroid moves too), so ∂ε/∂rⱼ = 2 (fⱼ − F/n) × ρ_τ / ℓ.
/// A controller on a curved surface adds the change of the normal with position to this
/// (see [`epsilon_gradient_normals`]).
pub fn epsilon_gradient_positions(contacts: &[ContactPoint], ell: Real) -> Vec<Vector> {
    let rho = wrench_residual(contacts, ell);
    let tau = Vector::new(rho[3], rho[4], rho[5]);
    let total_force = Vector::new(rho[0], rho[1], rho[2]);
    let n = contacts.len() as Real;
    contacts
        .iter()
        .map(|c| 2.0 * (inward_force(c) - total_force / n).cross(&tau) / ell)
        .collect()
}

/// ∂ε/∂fⱼ for every contact j, where fⱼ = −n̂ⱼ is the unit inward force: how ε changes with the
/// direction of each contact's force. ρ is linear in fⱼ: ∂ρ_F/∂fⱼ = I and
/// ∂ρ_τ/∂fⱼ · df = (rⱼ − r̄) × df / ℓ, so ∂ε/∂fⱼ = 2 (ρ_F + ρ_τ × (rⱼ − r̄) / ℓ).
/// The chain rule through the surface's normal field (dn̂/dr) is the controller's business.
pub fn epsilon_gradient_normals(contacts: &[ContactPoint], ell: Real) -> Vec<Vector> {
    let rho = wrench_residual(contacts, ell);
    let force = Vector::new(rho[0], rho[1], rho[2]);
    let tau = Vector::new(rho[3], rho[4], rho[5]);
    if contacts.is_empty() {
        return Vec::new();
    }
    let r_bar = centroid(contacts);
    contacts
        .iter()
        .map(|c| 2.0 * (force + tau.cross(&(c.position - r_bar)) / ell))
        .collect()
}

/// ε̇ₖ = εₖ − εₖ₋₁, the change per probe within one segment: NaN at a segment's first probe
/// (`previous` is `None`) and across a gap in probe_index (the caller passes `None` then too).
pub fn epsilon_dot(previous: Option<Real>, current: Real) -> Real {
    previous.map_or(Real::NAN, |p| current - p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::Finger;

    fn cp(p: [f64; 3], n: [f64; 3]) -> ContactPoint {
        ContactPoint::new(Point::new(p[0], p[1], p[2]), Vector::new(n[0], n[1], n[2]))
    }

    #[test]
    fn offset_pair_leaves_a_torque() {
        // Two contacts on parallel faces x = ±0.03 offset by 0.02 along y: forces cancel, the
        // couple is 0.02 N·m about z (per unit force), divided by ℓ.
        let pair = [
            cp([-0.03, -0.01, 0.0], [-1.0, 0.0, 0.0]),
            cp([0.03, 0.01, 0.0], [1.0, 0.0, 0.0]),
        ];
        let rho = wrench_residual(&pair, ELL);
        assert!(rho.fixed_rows::<3>(0).norm() < 1e-12);
        assert!((rho[5].abs() - 0.02 / ELL).abs() < 1e-12);
        assert!((epsilon(&pair, ELL) - (0.02 / ELL).powi(2)).abs() < 1e-12);
    }

    #[test]
    fn normal_length_does_not_matter() {
        let a = [
            cp([-0.03, -0.01, 0.0], [-1.0, 0.2, 0.0]),
            cp([0.03, 0.01, 0.0], [1.0, 0.0, 0.0]),
        ];
        let b = [
            cp([-0.03, -0.01, 0.0], [-5.0, 1.0, 0.0]),
            cp([0.03, 0.01, 0.0], [0.5, 0.0, 0.0]),
        ];
        assert!((epsilon(&a, ELL) - epsilon(&b, ELL)).abs() < 1e-12);
    }

    fn numeric_gradient(contacts: &[ContactPoint], j: usize, along_normal: bool) -> Vector {
        let h = 1e-7;
        let mut g = Vector::zeros();
        for k in 0..3 {
            let mut plus = contacts.to_vec();
            let mut minus = contacts.to_vec();
            if along_normal {
                // perturb the inward force −n̂ (normals are unit here)
                plus[j].normal[k] -= h;
                minus[j].normal[k] += h;
            } else {
                plus[j].position[k] += h;
                minus[j].position[k] -= h;
            }
            g[k] = (epsilon_raw(&plus) - epsilon_raw(&minus)) / (2.0 * h);
        }
        g
    }

    // ε with f = −n exactly (no normalisation), so the normal perturbation is a force perturbation.
    fn epsilon_raw(contacts: &[ContactPoint]) -> f64 {
        let r_bar = centroid(contacts);
        let mut rho = Wrench::zeros();
        for c in contacts {
            let f = -c.normal;
            let tau = (c.position - r_bar).cross(&f) / ELL;
            rho += Wrench::new(f.x, f.y, f.z, tau.x, tau.y, tau.z);
        }
        rho.norm_squared()
    }

    #[test]
    fn gradients_match_finite_differences() {
        let n1 = Vector::new(-1.0, 0.3, 0.1).normalize();
        let n2 = Vector::new(0.8, 0.5, -0.2).normalize();
        let n3 = Vector::new(0.1, -1.0, 0.05).normalize();
        let contacts = [
            ContactPoint::new(Point::new(-0.03, 0.01, 0.002), n1),
            ContactPoint::new(Point::new(0.028, 0.012, -0.004), n2),
            ContactPoint::new(Point::new(0.001, -0.035, 0.003), n3),
        ];
        let gp = epsilon_gradient_positions(&contacts, ELL);
        let gn = epsilon_gradient_normals(&contacts, ELL);
        for j in 0..3 {
            let np = numeric_gradient(&contacts, j, false);
            let nn = numeric_gradient(&contacts, j, true);
            assert!(
                (gp[j] - np).norm() < 1e-4 * (1.0 + np.norm()),
                "position grad {j}: {} vs {}",
                gp[j],
                np
            );
            assert!(
                (gn[j] - nn).norm() < 1e-4 * (1.0 + nn.norm()),
                "force grad {j}: {} vs {}",
                gn[j],
                nn
            );
        }
    }

    #[test]
    fn epsilon_of_is_nan_when_a_finger_is_off() {
        let c = |finger, n: Vector| Contact {
            finger,
            in_contact: true,
            position: Point::origin(),
            normal: n,
            normal_force: 0.07,
        };
        let good = [c(Finger::T, Vector::x()), c(Finger::F1, -Vector::x())];
        assert!(epsilon_of(&good, ContactSet::T1, ELL).is_finite());
        assert!(epsilon_of(&good, ContactSet::T2, ELL).is_nan());
        let tiny = [
            c(Finger::T, Vector::x() * 1e-10),
            c(Finger::F1, -Vector::x()),
        ];
        assert!(epsilon_of(&tiny, ContactSet::T1, ELL).is_nan());
        let inf = [
            c(Finger::T, Vector::new(Real::INFINITY, 0.0, 0.0)),
            c(Finger::F1, -Vector::x()),
        ];
        assert!(epsilon_of(&inf, ContactSet::T1, ELL).is_nan());
    }

    #[test]
    fn finding_9_a_huge_normal_gives_the_epsilon_of_its_direction() {
        let plain_set = [
            cp([-0.03, -0.01, 0.0], [-1.0, 0.2, 0.0]),
            cp([0.03, 0.01, 0.0], [1.0, 0.0, 0.0]),
            cp([0.0, 0.03, 0.01], [0.0, 1.0, 0.1]),
        ];
        let mut huge = plain_set;
        huge[1].normal *= 1e155;
        huge[2].normal *= 1e300;
        let (a, b) = (epsilon(&plain_set, ELL), epsilon(&huge, ELL));
        assert!(a > 0.1 && (a - b).abs() < 1e-12 * a, "{a} vs {b}");
        let c = |finger, n: Vector| Contact {
            finger,
            in_contact: true,
            position: Point::new(0.01 * finger.index() as f64, 0.0, 0.0),
            normal: n,
            normal_force: 0.07,
        };
        let probe = [
            c(Finger::T, Vector::new(1e155, 0.0, 0.0)),
            c(Finger::F1, Vector::new(0.0, 1.0, 0.0)),
        ];
        let plain = [c(Finger::T, Vector::x()), probe[1]];
        assert_eq!(
            epsilon_of(&probe, ContactSet::T1, ELL),
            epsilon_of(&plain, ContactSet::T1, ELL)
        );
        assert!(
            epsilon_of(&probe, ContactSet::T1, ELL) > 1.0,
            "not a perfect grasp"
        );
    }

    #[test]
    fn epsilon_dot_is_nan_at_a_segment_start() {
        assert!(epsilon_dot(None, 1.0).is_nan());
        assert_eq!(epsilon_dot(Some(3.0), 1.0), -2.0);
    }
}
