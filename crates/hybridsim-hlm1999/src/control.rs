//! The unicycle's coordinates and the candidate controls of the supervisor
//! (`book/src/model.md` sections 1, 2 and 4), as pure functions.
//!
//! Notation: plant `x_u = (x1, x2, θ)`, input `w = (w1, w2)`, candidate
//! `p = (p1, p2)`; Brockett coordinates `x_i = (x, y, z)` with
//! `q = x1 sin θ − x2 cos θ`; an estimator `x_p = (x_p, y_p, z_p)` with error
//! `e_p = x_p − x_i = (x̃_p, ỹ_p, z̃_p)` and polar radius `r_p`.

/// Brockett coordinates of the plant, with `q`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Brockett {
    /// `x = x1 cos θ + x2 sin θ`.
    pub x: f64,
    /// `y = θ`.
    pub y: f64,
    /// `z = 2q − θ x`.
    pub z: f64,
    /// `q = x1 sin θ − x2 cos θ`.
    pub q: f64,
    /// `sin θ`, kept for the plant's flow.
    pub sin: f64,
    /// `cos θ`.
    pub cos: f64,
}

/// Coordinates (2) of the plant state `(x1, x2, θ)`.
#[inline]
pub fn brockett(x1: f64, x2: f64, theta: f64) -> Brockett {
    let (s, c) = theta.sin_cos();
    let q = x1 * s - x2 * c;
    let x = x1 * c + x2 * s;
    Brockett {
        x,
        y: theta,
        z: 2.0 * q - theta * x,
        q,
        sin: s,
        cos: c,
    }
}

/// The inverse of (2): `(x, y, z) → (x1, x2, θ)`.
pub fn plant_from_brockett(x: f64, y: f64, z: f64) -> [f64; 3] {
    let theta = y;
    let q = 0.5 * (z + x * y);
    let (s, c) = theta.sin_cos();
    [x * c + q * s, x * s - q * c, theta]
}

/// Which regulation the candidate controls aim at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Regulation {
    /// `h_p` of (12): drive the state to zero.
    Exact,
    /// `k_p` of (25): drive `r` to the radius `r*` and `z` to zero.
    Practical {
        /// The radius `r* > 0`.
        r_star: f64,
    },
}

/// An estimator state with its error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// `x_p`.
    pub x: f64,
    /// `y_p`.
    pub y: f64,
    /// `z_p`.
    pub z: f64,
    /// `x̃_p = x_p − x`.
    pub ex: f64,
    /// `ỹ_p = y_p − y`.
    pub ey: f64,
    /// `z̃_p = z_p − z`.
    pub ez: f64,
}

impl Estimate {
    /// `r_p = sqrt(x_p² + y_p²)`.
    #[inline]
    pub fn r(&self) -> f64 {
        radius(self.x, self.y)
    }
}

/// `sqrt(x² + y²)` without overflow or underflow: `f64::hypot` (which
/// scales its arguments, and costs as much as the rest of a candidate
/// control) only where the sum of squares leaves the range in which
/// neither square can overflow or lose digits that matter.
#[inline]
pub fn radius(x: f64, y: f64) -> f64 {
    let s = x * x + y * y;
    if (1e-290..=1e290).contains(&s) {
        s.sqrt()
    } else {
        x.hypot(y)
    }
}

/// `f_p(x_u, w) = p1 w1 − p2 w2 q` of (3).
#[inline]
pub fn f_p(p: [f64; 2], w: [f64; 2], q: f64) -> f64 {
    p[0] * w[0] - p[1] * w[1] * q
}

/// `g_p(x_u, w) = p2 w2` of (3).
#[inline]
pub fn g_p(p: [f64; 2], w: [f64; 2]) -> f64 {
    p[1] * w[1]
}

/// The escape control `h̄_p` of (13): `f_p = g_p = 1`.
#[inline]
pub fn escape(p: [f64; 2], q: f64) -> [f64; 2] {
    [(1.0 + q) / p[0], 1.0 / p[1]]
}

/// The exact-regulation control `h_p` of (12); `None` when `r_p = 0`.
#[inline]
pub fn exact(p: [f64; 2], e: &Estimate, q: f64) -> Option<[f64; 2]> {
    let r = e.r();
    if r == 0.0 {
        return None;
    }
    let (cos, sin) = (e.x / r, e.y / r);
    let omega = e.ey - e.y * r - e.z * cos;
    Some([(q * omega + e.ex - e.x * r + e.z * sin) / p[0], omega / p[1]])
}

/// The practical-regulation control `k_p` of (25) with `ρ = r_p − r*`
/// formed directly; `None` when `r_p = 0`.
#[inline]
pub fn practical(p: [f64; 2], e: &Estimate, q: f64, r_star: f64) -> Option<[f64; 2]> {
    practical_rho(p, e, q, r_star, e.r() - r_star)
}

/// The practical-regulation control `k_p` of (25) with `ρ = r_p − r*`
/// supplied by the caller, so that a caller who knows `ρ` without the
/// cancellation of `r_p − r*` (see [`super::plant`]) keeps its digits:
/// `−x_p + r* cos ψ_p = −ρ cos ψ_p` and `−y_p + r* sin ψ_p = −ρ sin ψ_p`.
/// `None` when `r_p = 0`.
#[inline]
pub fn practical_rho(p: [f64; 2], e: &Estimate, q: f64, r_star: f64, rho: f64) -> Option<[f64; 2]> {
    let r = e.r();
    if r == 0.0 {
        return None;
    }
    let (cos, sin) = (e.x / r, e.y / r);
    let t = -rho * sin - e.z * cos / r_star + e.ey;
    Some([(q * t - rho * cos + e.z * sin / r_star + e.ex) / p[0], t / p[1]])
}

/// [`candidate`] with `ρ = r_p − r*` supplied for practical regulation (it
/// is ignored under exact regulation).
#[inline]
pub fn candidate_rho(law: Regulation, p: [f64; 2], e: &Estimate, q: f64, s_on: bool, rho: f64) -> [f64; 2] {
    let regulated = if s_on {
        match law {
            Regulation::Exact => exact(p, e, q),
            Regulation::Practical { r_star } => practical_rho(p, e, q, r_star, rho),
        }
    } else {
        None
    };
    regulated.unwrap_or_else(|| escape(p, q))
}

/// The candidate law `ρ_p` of (14)/(26): the regulation control when `s = 1`
/// and `r_p ≠ 0`, else the escape control.
#[inline]
pub fn candidate(law: Regulation, p: [f64; 2], e: &Estimate, q: f64, s_on: bool) -> [f64; 2] {
    let rho = match law {
        Regulation::Exact => 0.0,
        Regulation::Practical { r_star } => e.r() - r_star,
    };
    candidate_rho(law, p, e, q, s_on, rho)
}
