//! The plant as the supervisor sees it, with the two quantities that
//! practical regulation needs to more digits than the plant's own
//! coordinates hold (`book/src/model.md` section 8, "practical regulation near the
//! circle").
//!
//! Under practical regulation the state converges to the circle `R = r*`,
//! `z = 0` (`R = sqrt(x² + y²)` in Brockett coordinates). Formed from the
//! plant state `(x1, x2, θ)`, both `R − r*` and `z = 2q − θx` are differences
//! of O(r*) numbers: they stall at a rounding floor (~1e-17) instead of
//! decaying with the loop, the control `k_σ` inherits the floor, and `e^{λt}`
//! amplifies it in the performance signals. So the model carries
//! `D = R − r*` and `z` as two more states, integrated by their exact flows
//! `D' = (x u + y v)/R` and `z' = x v − y u` (from `x' = u`, `y' = v`), and
//! forms `ρ_σ = r_σ − r*` as `D + (2(x x̃ + y ỹ) + x̃² + ỹ²)/(r_σ + R)`,
//! with no subtraction of O(r*) numbers. The plant state `(x1, x2, θ)` is
//! integrated as before and stays the reported pose.

use super::control::{self, brockett, Brockett, Estimate, Regulation};

/// Where the circle coordinates `[D, z]` sit in the state, if they exist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Index of `D = R − r*`; `z` follows it.
    pub index: usize,
    /// The radius `r*`.
    pub r_star: f64,
}

impl Circle {
    /// The number of states it adds: `D` and `z`.
    pub const STATES: usize = 2;

    /// The circle coordinates of a model with `dim_without` other states,
    /// under `law`: present only for practical regulation.
    pub fn for_law(law: Regulation, dim_without: usize) -> Option<Circle> {
        match law {
            Regulation::Exact => None,
            Regulation::Practical { r_star } => Some(Circle {
                index: dim_without,
                r_star,
            }),
        }
    }

    /// `[D, z]` at the plant pose `x_u`.
    pub fn initial(&self, x_u: [f64; 3]) -> [f64; 2] {
        let b = brockett(x_u[0], x_u[1], x_u[2]);
        [b.x.hypot(b.y) - self.r_star, b.z]
    }

    /// Writes `D'` and `z'` for the Brockett velocities `u = x'`, `v = y'`.
    #[inline]
    pub fn flow(&self, b: &Brockett, u: f64, v: f64, dy: &mut [f64]) {
        let r = control::radius(b.x, b.y);
        // |D'| ≤ |(u, v)|: bounded at R = 0, where D has a kink.
        dy[self.index] = if r > 0.0 { (b.x * u + b.y * v) / r } else { 0.0 };
        dy[self.index + 1] = b.x * v - b.y * u;
    }
}

/// The plant (1) with the true parameters `p*` under the wheel speeds `w`,
/// into `dy[0..3]`; returns the Brockett velocities (4) `[u, v] = [f_{p*},
/// g_{p*}]` that drive the estimators' forcing and the circle's states.
#[inline]
pub fn flow(p_true: [f64; 2], w: [f64; 2], b: &Brockett, dy: &mut [f64]) -> [f64; 2] {
    dy[0] = p_true[0] * w[0] * b.cos;
    dy[1] = p_true[0] * w[0] * b.sin;
    dy[2] = p_true[1] * w[1];
    [control::f_p(p_true, w, b.q), control::g_p(p_true, w)]
}

/// The plant's Brockett coordinates at `y`, with `z` taken from the circle
/// state when there is one.
#[inline]
pub fn view(y: &[f64], circle: Option<Circle>) -> Brockett {
    let mut b = brockett(y[0], y[1], y[2]);
    if let Some(c) = circle {
        b.z = y[c.index + 1];
    }
    b
}

/// `ρ = r_p − r*` for the estimate `e`: from the circle state `D` without
/// cancellation when there is one; `r_p − r*` otherwise (exact regulation
/// ignores it).
#[inline]
pub fn rho(e: &Estimate, b: &Brockett, y: &[f64], circle: Option<Circle>) -> f64 {
    match circle {
        None => 0.0,
        Some(c) => {
            let r_plant = control::radius(b.x, b.y);
            let r_p = e.r();
            if r_plant + r_p == 0.0 {
                return -c.r_star;
            }
            // r_p − R = (r_p² − R²)/(r_p + R), with r_p² − R² expanded.
            let diff = (2.0 * (b.x * e.ex + b.y * e.ey) + e.ex * e.ex + e.ey * e.ey) / (r_p + r_plant);
            y[c.index] + diff
        }
    }
}

/// `x`, or 0 when `x` is subnormal. The loop's decaying signals (`w`, the
/// estimator errors, the box's regressor) leave the normal range of doubles
/// under practical regulation (they decay like `e^{−t}`); below it they have
/// lost their relative precision and sit at a rounding floor (~1e-320)
/// instead of decaying, and the supervisor amplifies them by up to
/// `e^{λt/2}`. Flushed to zero, they contribute what their true values do:
/// nothing measurable.
#[inline]
pub fn flush_subnormal(x: f64) -> f64 {
    if x.abs() < f64::MIN_POSITIVE {
        0.0
    } else {
        x
    }
}
