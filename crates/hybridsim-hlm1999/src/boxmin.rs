//! Exact minimization of a convex quadratic over a box (`book/src/model.md` section 7):
//! `π(p) = Π0 + Π1 p1 + Π2 p2 + Π11 p1² + Π12 p1 p2 + Π22 p2²` on
//! `[a1, b1] × [a2, b2]`.
//!
//! A convex quadratic attains its minimum over a box either at an interior
//! stationary point or on the boundary. The stationary point solves the 2×2
//! system `H p = −g` (nalgebra's LU); each edge is a 1-D quadratic minimized
//! in closed form and clamped, which covers the corners. Every feasible
//! candidate is evaluated and the lowest value wins, so an inaccurate
//! stationary point of a nearly singular Hessian costs nothing: on a flat
//! valley the boundary attains the same minimum. Ties go to the
//! lexicographically smallest point (`p1`, then `p2`), so a constant
//! quadratic (all `Π` but `Π0` zero, as at `t = 0`) gives the corner
//! `(a1, a2)`.

use nalgebra::{Matrix2, Vector2};

/// The six coefficients `[Π0, Π1, Π2, Π11, Π12, Π22]`.
pub type Coefficients = [f64; 6];

/// `π(p)`.
#[inline]
pub fn value(c: &Coefficients, p: [f64; 2]) -> f64 {
    let [c0, c1, c2, c11, c12, c22] = *c;
    c0 + c1 * p[0] + c2 * p[1] + c11 * p[0] * p[0] + c12 * p[0] * p[1] + c22 * p[1] * p[1]
}

/// Minimizer of `α u² + β u` on `[lo, hi]` for `α ≥ 0` (convex).
#[inline]
fn min_1d(alpha: f64, beta: f64, lo: f64, hi: f64) -> f64 {
    if alpha > 0.0 {
        (-beta / (2.0 * alpha)).clamp(lo, hi)
    } else if beta > 0.0 {
        lo
    } else if beta < 0.0 {
        hi
    } else {
        lo
    }
}

/// The minimizer over the box `bounds = [[a1, b1], [a2, b2]]` and the
/// minimum value.
pub fn minimize(c: &Coefficients, bounds: [[f64; 2]; 2]) -> ([f64; 2], f64) {
    let [_, c1, c2, c11, c12, c22] = *c;
    let [[a1, b1], [a2, b2]] = bounds;
    let mut best = ([a1, a2], value(c, [a1, a2]));
    let mut consider = |p: [f64; 2]| {
        let v = value(c, p);
        let better = v < best.1 || (v == best.1 && (p[0], p[1]) < (best.0[0], best.0[1]));
        if better && v.is_finite() {
            best = (p, v);
        }
    };
    // Edges p1 = const: π = Π22 p2² + (Π2 + Π12 p1) p2 + const.
    for p1 in [a1, b1] {
        consider([p1, min_1d(c22, c2 + c12 * p1, a2, b2)]);
    }
    // Edges p2 = const: π = Π11 p1² + (Π1 + Π12 p2) p1 + const.
    for p2 in [a2, b2] {
        consider([min_1d(c11, c1 + c12 * p2, a1, b1), p2]);
    }
    for p in [[a1, a2], [a1, b2], [b1, a2], [b1, b2]] {
        consider(p);
    }
    // Interior stationary point, when the Hessian is invertible.
    let h = Matrix2::new(2.0 * c11, c12, c12, 2.0 * c22);
    if let Some(s) = h.lu().solve(&Vector2::new(-c1, -c2)) {
        let p = [s[0], s[1]];
        if p[0].is_finite() && p[1].is_finite() && p[0] > a1 && p[0] < b1 && p[1] > a2 && p[1] < b2 {
            consider(p);
        }
    }
    best
}
