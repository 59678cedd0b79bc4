//! The unicycle's coordinates, the candidate controls and the exact
//! minimization over a box, written again from MODEL.md (sections 2, 4 and
//! 7) for the reference models of `reference.rs`: none of the library's
//! control code is used, so that a test of the library against the
//! reference compares two computations. (The library's `Regulation` is only
//! the law's parameters.)
#![allow(dead_code)]

use hybridsim_hlm1999::control::Regulation;

/// Brockett coordinates (2) and `q`, with `sin θ`, `cos θ` for the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Brockett {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub q: f64,
    pub sin: f64,
    pub cos: f64,
}

/// `q = x1 sin θ − x2 cos θ`, `x = x1 cos θ + x2 sin θ`, `y = θ`, `z = 2q − θx`.
pub fn brockett(x1: f64, x2: f64, theta: f64) -> Brockett {
    let (sin, cos) = (theta.sin(), theta.cos());
    let q = x1 * sin - x2 * cos;
    let x = x1 * cos + x2 * sin;
    Brockett {
        x,
        y: theta,
        z: 2.0 * q - theta * x,
        q,
        sin,
        cos,
    }
}

/// An estimator `x_p = (x_p, y_p, z_p)` and its error `e_p = x_p − x_i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub ex: f64,
    pub ey: f64,
    pub ez: f64,
}

impl Estimate {
    /// `r_p = sqrt(x_p² + y_p²)` of (11).
    pub fn r(&self) -> f64 {
        (self.x * self.x + self.y * self.y).sqrt()
    }
}

/// (3): `f_p = p1 w1 − p2 w2 q`.
pub fn f_p(p: [f64; 2], w: [f64; 2], q: f64) -> f64 {
    p[0] * w[0] - p[1] * w[1] * q
}

/// (3): `g_p = p2 w2`.
pub fn g_p(p: [f64; 2], w: [f64; 2]) -> f64 {
    p[1] * w[1]
}

/// The candidate law (14)/(26): `h_p` (12) or `k_p` (25) when `s = 1` and
/// `r_p ≠ 0`, else the escape control `h̄_p` (13), each as MODEL.md writes
/// it (in the polar angle `ψ_p` of the estimator).
pub fn candidate(law: Regulation, p: [f64; 2], e: &Estimate, q: f64, s_on: bool) -> [f64; 2] {
    let r = e.r();
    if !s_on || r == 0.0 {
        return [(1.0 + q) / p[0], 1.0 / p[1]];
    }
    let (cos_psi, sin_psi) = (e.x / r, e.y / r);
    match law {
        Regulation::Exact => {
            let omega = e.ey - e.y * r - e.z * cos_psi;
            [(q * omega + e.ex - e.x * r + e.z * sin_psi) / p[0], omega / p[1]]
        }
        Regulation::Practical { r_star } => {
            let t = -e.y + r_star * sin_psi - e.z * cos_psi / r_star + e.ey;
            let f = -e.x + r_star * cos_psi + e.z * sin_psi / r_star + e.ex;
            [(q * t + f) / p[0], t / p[1]]
        }
    }
}

/// The six coefficients `[Π0, Π1, Π2, Π11, Π12, Π22]` of section 7.
pub type Coefficients = [f64; 6];

/// The quadratic `π(p)` and its exact minimum over a box.
pub mod boxmin {
    use super::Coefficients;

    /// `π(p) = Π0 + Π1 p1 + Π2 p2 + Π11 p1² + Π12 p1 p2 + Π22 p2²`.
    pub fn value(c: &Coefficients, p: [f64; 2]) -> f64 {
        c[0] + p[0] * (c[1] + c[3] * p[0] + c[4] * p[1]) + p[1] * (c[2] + c[5] * p[1])
    }

    /// Section 7: the stationary point if it lies in the box, else the best
    /// of the four edges (each a 1-D quadratic) and the corners; ties to
    /// the smallest `(p1, p2)`. The stationary point by Cramer's rule.
    pub fn minimize(c: &Coefficients, [[a1, b1], [a2, b2]]: [[f64; 2]; 2]) -> ([f64; 2], f64) {
        let mut points = vec![[a1, a2], [a1, b2], [b1, a2], [b1, b2]];
        // On an edge p1 = k: Π22 p2² + (Π2 + Π12 k) p2, minimized and clamped.
        let edge = |quad: f64, lin: f64, lo: f64, hi: f64| {
            if quad > 0.0 {
                (-lin / (2.0 * quad)).clamp(lo, hi)
            } else if lin < 0.0 {
                hi
            } else {
                lo
            }
        };
        for k in [a1, b1] {
            points.push([k, edge(c[5], c[2] + c[4] * k, a2, b2)]);
        }
        for k in [a2, b2] {
            points.push([edge(c[3], c[1] + c[4] * k, a1, b1), k]);
        }
        // ∂π/∂p = 0: [2Π11 Π12; Π12 2Π22] p = −[Π1; Π2].
        let det = 4.0 * c[3] * c[5] - c[4] * c[4];
        if det != 0.0 {
            let p1 = (-c[1] * 2.0 * c[5] + c[2] * c[4]) / det;
            let p2 = (-c[2] * 2.0 * c[3] + c[1] * c[4]) / det;
            if p1 > a1 && p1 < b1 && p2 > a2 && p2 < b2 {
                points.push([p1, p2]);
            }
        }
        let mut best = ([a1, a2], value(c, [a1, a2]));
        for p in points {
            let v = value(c, p);
            if v.is_finite() && (v < best.1 || (v == best.1 && (p[0], p[1]) < (best.0[0], best.0[1]))) {
                best = (p, v);
            }
        }
        best
    }
}
