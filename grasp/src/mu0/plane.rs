//! μ0 of three contacts at points in general position, solved in the plane of the points.
//!
//! Forces at three non-collinear points that balance lie in the plane P through the points: the
//! moment about the line through two of them is the third force's alone, so that force meets
//! the line, and it passes through its own point, off the line. In P, a force f at contact i
//! presses with λᵢ = f·wᵢ (wᵢ the inward unit normal, which need not lie in P) and has
//! ‖tᵢ‖/λᵢ = tan ∠(f, wᵢ), a function of f's direction alone. So the friction cone of θ cuts P in
//! a wedge about mᵢ, the part of wᵢ in P, of half-angle δᵢ with cos δᵢ = cos(atan θ)/‖mᵢ‖: empty
//! below θ = |wᵢ·ẑ|/‖mᵢ‖ (ẑ ⊥ P), the least friction contact i can ever do with.
//!
//! The balanced force systems in P are a 3-dimensional space: c₁₂ s₁₂ + c₂₃ s₂₃ + c₃₁ s₃₁, where
//! s_jk pushes contacts j and k apart along their line (fⱼ = pⱼ − pₖ, fₖ = pₖ − pⱼ). Each force
//! depends on two of the three coefficients, and each wedge is two half-spaces through the origin
//! of c. So the cones of θ admit a force distribution exactly when the polyhedral cone
//! {c : Gc ≥ 0} of six rows (and λᵢ ≥ 0) is more than {0}. That cone is pointed, so it is more
//! than {0} exactly when one of its candidate extreme rays, the intersection of two rows' planes,
//! satisfies every row. A ray on which a contact's force vanishes (its coefficients' axis) is the
//! unattained limit of the module docs: the other two squeeze ever harder while it presses with
//! a vanishing share, which its wedge allows once θ is at its least. So the test is the closure
//! of the definition's set, whose least θ is the infimum.
//!
//! Feasibility grows with θ; μ0 is found by bisection on atan θ from the largest of the three
//! least frictions, to a thousandth of the tolerance. No solver, no cap on the normal forces.

use crate::math::{Point, Real, Vector};

/// Triangles thinner than this (twice the area over the square of the longest side; 0.87 for an
/// equilateral one) are left to the second-order-cone program.
const THIN: Real = 1e-6;
/// A candidate ray satisfies a unit row when row·ray ≥ −SLACK (both unit vectors).
const SLACK: Real = 1e-12;

/// Which coefficients (c₁₂, c₂₃, c₃₁) the force at each contact depends on, and the one it does
/// not (its force vanishes along that axis).
const USES: [[usize; 2]; 3] = [[0, 2], [0, 1], [1, 2]];
const IDLE: [usize; 3] = [1, 2, 0];

/// One contact in P: its force is `c[USES[i][0]] u + c[USES[i][1]] v`; `m` is the unit direction
/// of the inward normal's part in P and `m_len` that part's length.
struct InPlane {
    u: [Real; 2],
    v: [Real; 2],
    m: [Real; 2],
    m_len: Real,
}

/// The three contacts in their plane.
pub(super) struct Plane {
    contacts: [InPlane; 3],
    /// Rows λᵢ ≥ 0 (unit).
    presses: [[Real; 3]; 3],
    /// The least θ each contact can do with.
    least: [Real; 3],
}

impl Plane {
    /// The contacts at `r` with inward unit normals `w`; `None` when the points are (nearly)
    /// collinear, or so far apart that their differences are not finite.
    pub(super) fn new(r: [Point; 3], w: [Vector; 3]) -> Option<Plane> {
        let (a, b, c) = (r[1] - r[0], r[2] - r[0], r[2] - r[1]);
        let longest = a.norm().max(b.norm()).max(c.norm());
        if !(longest.is_finite() && longest > 0.0) {
            return None;
        }
        let (a, b) = (a / longest, b / longest);
        let normal = a.cross(&b);
        if normal.norm() <= THIN {
            return None;
        }
        let ez = normal.normalize();
        let ex = a.normalize();
        let ey = ez.cross(&ex);
        let p = [
            [0.0, 0.0],
            [a.dot(&ex), a.dot(&ey)],
            [b.dot(&ex), b.dot(&ey)],
        ];
        let diff = |i: usize, j: usize| [p[i][0] - p[j][0], p[i][1] - p[j][1]];
        // f₀ = c₁₂(p₀ − p₁) + c₃₁(p₀ − p₂), f₁ = c₁₂(p₁ − p₀) + c₂₃(p₁ − p₂),
        // f₂ = c₂₃(p₂ − p₁) + c₃₁(p₂ − p₀).
        let uv = [
            (diff(0, 1), diff(0, 2)),
            (diff(1, 0), diff(1, 2)),
            (diff(2, 1), diff(2, 0)),
        ];
        let contacts: [InPlane; 3] = std::array::from_fn(|i| {
            let m = [w[i].dot(&ex), w[i].dot(&ey)];
            let m_len = m[0].hypot(m[1]);
            let m = if m_len > 0.0 {
                [m[0] / m_len, m[1] / m_len]
            } else {
                [0.0, 0.0]
            };
            InPlane {
                u: uv[i].0,
                v: uv[i].1,
                m,
                m_len,
            }
        });
        let presses = std::array::from_fn(|i| contacts[i].row(i, contacts[i].m));
        let least = std::array::from_fn(|i| {
            let c = &contacts[i];
            if c.m_len > 0.0 {
                w[i].dot(&ez).abs() / c.m_len
            } else {
                Real::INFINITY
            }
        });
        Some(Plane {
            contacts,
            presses,
            least,
        })
    }

    /// μ0 within `tol / 1000`, `None` when it is above `infinite`.
    pub(super) fn mu0(&self, tol: Real, infinite: Real) -> Option<Real> {
        let lo = self.least.iter().copied().fold(0.0, Real::max);
        if lo > infinite {
            return None;
        }
        if self.feasible(lo.atan()) {
            return Some(lo);
        }
        let (mut lo, mut hi) = (lo.atan(), infinite.atan());
        if !self.feasible(hi) {
            return None;
        }
        while hi.tan() - lo.tan() > 1e-3 * tol {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if self.feasible(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi.tan())
    }

    /// Whether some force distribution fits the cones of θ = tan `angle` (or approaches them as
    /// one contact's share vanishes).
    fn feasible(&self, angle: Real) -> bool {
        let cos = angle.cos();
        let mut rows = [[0.0; 3]; 6];
        for (i, c) in self.contacts.iter().enumerate() {
            let k = (cos / c.m_len).min(1.0);
            if k.is_nan() || k < 0.0 {
                return false;
            }
            let s = (1.0 - k * k).sqrt();
            let [x, y] = c.m;
            // The wedge's edges: m turned by −δ and by +δ.
            let lower = [x * k + y * s, y * k - x * s];
            let upper = [x * k - y * s, y * k + x * s];
            // cross(lower, f) ≥ 0 and cross(f, upper) ≥ 0.
            rows[2 * i] = c.row(i, [-lower[1], lower[0]]);
            rows[2 * i + 1] = c.row(i, [upper[1], -upper[0]]);
        }
        let fits = |ray: [Real; 3]| {
            let n = norm(ray);
            if n.is_nan() || n <= 0.0 {
                return false;
            }
            let ray = ray.map(|x| x / n);
            [1.0, -1.0].iter().any(|sign| {
                rows.iter()
                    .chain(&self.presses)
                    .all(|row| sign * dot(*row, ray) >= -SLACK)
            })
        };
        // A contact's force vanishes on its idle axis.
        if IDLE.iter().any(|&j| {
            let mut axis = [0.0; 3];
            axis[j] = 1.0;
            fits(axis)
        }) {
            return true;
        }
        (0..6).any(|a| ((a / 2 + 1) * 2..6).any(|b| fits(cross(rows[a], rows[b]))))
    }
}

impl InPlane {
    /// The row in c of the functional q·fᵢ, normalised.
    fn row(&self, i: usize, q: [Real; 2]) -> [Real; 3] {
        let mut row = [0.0; 3];
        row[USES[i][0]] = q[0] * self.u[0] + q[1] * self.u[1];
        row[USES[i][1]] = q[0] * self.v[0] + q[1] * self.v[1];
        let n = norm(row);
        if n > 0.0 { row.map(|x| x / n) } else { row }
    }
}

fn dot(a: [Real; 3], b: [Real; 3]) -> Real {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [Real; 3], b: [Real; 3]) -> [Real; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [Real; 3]) -> Real {
    dot(a, a).sqrt()
}
