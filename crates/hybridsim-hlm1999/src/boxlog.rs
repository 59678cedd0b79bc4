//! The box supervisor's performance signal in minimum form, in logarithms
//! (`book/src/model.md` section 8): with `d = p − p*`,
//!
//! `π̄_p = m̄ + (d − δ)ᵀ H̄ (d − δ)`,
//!
//! `m̄ = e^{λ(t−t0)} m` the scaled unconstrained minimum, `δ = p̂ − p*` the
//! offset of the unconstrained minimizer from the anchor, `H̄` the scaled
//! Hessian. They are stored as `μ̄ = ln m̄`, `δ = e^ℓ u` ([`Offset`]) and
//! `H̄ = e^s N`, so that nothing underflows or overflows however long the run
//! and no large numbers are subtracted: `ln π̄_p = logaddexp(μ̄, ln Q̄)` with
//! `Q̄ = (d − δ)ᵀ H̄ (d − δ) ≥ 0` formed from the difference of two offsets
//! in a common log scale.

use serde::Serialize;

/// A point of the parameter plane as an offset from the anchor `p*`,
/// `e^l · u`, so that offsets far below one ulp of `p*` (the box's `σ − p*`
/// and `p̂ − p*` decay like `e^{−λt}`) keep every digit. `u = 0` is the
/// anchor itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Offset {
    /// Log scale `l`.
    pub l: f64,
    /// Direction and magnitude `u` (of norm 1 when built by [`Offset::from_vec`];
    /// any norm is exact).
    pub u: [f64; 2],
}

impl Offset {
    /// The anchor: offset zero.
    pub const ZERO: Offset = Offset { l: 0.0, u: [0.0, 0.0] };

    /// The offset of the plain vector `d`.
    pub fn from_vec(d: [f64; 2]) -> Offset {
        let n = d[0].hypot(d[1]);
        if n > 0.0 && n.is_finite() {
            Offset {
                l: n.ln(),
                u: [d[0] / n, d[1] / n],
            }
        } else {
            Offset::ZERO
        }
    }

    /// Whether this is the anchor.
    pub fn is_zero(&self) -> bool {
        self.u == [0.0, 0.0]
    }

    /// The offset as a plain vector (it underflows to 0 below ~1e-308).
    pub fn value(&self) -> [f64; 2] {
        let scale = self.l.exp();
        [self.u[0] * scale, self.u[1] * scale]
    }

    /// `log10 |offset|`; `None` for the anchor.
    pub fn log10_norm(&self) -> Option<f64> {
        (!self.is_zero()).then(|| (self.l + self.u[0].hypot(self.u[1]).ln()) / std::f64::consts::LN_10)
    }

    /// The unit direction; `None` for the anchor.
    pub fn direction(&self) -> Option<[f64; 2]> {
        let n = self.u[0].hypot(self.u[1]);
        (n > 0.0).then(|| [self.u[0] / n, self.u[1] / n])
    }

    /// `self − other` as `(κ, v)` with `self − other = e^κ v`, in the larger
    /// of the two scales, so that the difference of two tiny offsets keeps
    /// its relative precision.
    pub fn minus(&self, other: &Offset) -> (f64, [f64; 2]) {
        let k = match (self.is_zero(), other.is_zero()) {
            (true, true) => return (0.0, [0.0, 0.0]),
            (true, false) => other.l,
            (false, true) => self.l,
            (false, false) => self.l.max(other.l),
        };
        let (a, b) = ((self.l - k).exp(), (other.l - k).exp());
        (k, [self.u[0] * a - other.u[0] * b, self.u[1] * a - other.u[1] * b])
    }
}

/// How events report an offset: `log10 |σ − p*|` and its direction.
#[derive(Serialize)]
struct OffsetReport {
    log10_norm: Option<f64>,
    direction: Option<[f64; 2]>,
}

impl Serialize for Offset {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        OffsetReport {
            log10_norm: self.log10_norm(),
            direction: self.direction(),
        }
        .serialize(s)
    }
}

/// `ln(e^a + e^b)` without overflow; `−∞` terms allowed.
#[inline]
pub fn logaddexp(a: f64, b: f64) -> f64 {
    if a == f64::NEG_INFINITY {
        return b;
    }
    if b == f64::NEG_INFINITY {
        return a;
    }
    let (hi, lo) = if a >= b { (a, b) } else { (b, a) };
    hi + (lo - hi).exp().ln_1p()
}

/// The minimum form read from the state: `μ̄`, `δ = e^ℓ u`, `H̄ = e^s N`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinimumForm {
    /// `μ̄ = ln m̄`.
    pub mu: f64,
    /// `δ = p̂ − p*`.
    pub delta: Offset,
    /// `s = ln` of the scale of `H̄`.
    pub s: f64,
    /// `N = e^{−s} H̄` as `[N11, N12, N22]`.
    pub n: [f64; 3],
}

impl MinimumForm {
    /// `dᵀ N d ≥ 0` by completing the square.
    #[inline]
    pub fn quadratic(&self, d: [f64; 2]) -> f64 {
        let [n11, n12, n22] = self.n;
        if n22 > 0.0 {
            let det = (n11 * n22 - n12 * n12).max(0.0);
            let w = d[1] + n12 * d[0] / n22;
            n22 * w * w + det / n22 * d[0] * d[0]
        } else {
            (n11 * d[0] * d[0]).max(0.0)
        }
    }

    /// `ln π̄` at the point `p* + o`.
    pub fn ln_pi_bar(&self, o: &Offset) -> f64 {
        let (k, v) = o.minus(&self.delta);
        let q = self.quadratic(v);
        if q > 0.0 {
            logaddexp(self.mu, self.s + 2.0 * k + q.ln())
        } else {
            self.mu
        }
    }

    /// The minimizer over the box `bounds` (as its offset from `p_true` and
    /// as floats) and `ln min_P π̄`. The unconstrained minimizer `p̂` wins
    /// when it lies in the box; else the best edge, whose value is `m̄` plus
    /// `e^s` times a sum of non-negative terms (for the edge `p1 = c`, with
    /// `D = p − p̂`: `(det N / N22) D1² + N22 (D2 − D2*)²`, `D2*` the
    /// minimizer along the edge before clamping). Ties go to the
    /// lexicographically smallest point.
    pub fn minimize(&self, p_true: [f64; 2], bounds: [[f64; 2]; 2]) -> (Offset, [f64; 2], f64) {
        let delta = self.delta.value();
        let p_hat = [p_true[0] + delta[0], p_true[1] + delta[1]];
        let inside = (0..2).all(|i| p_hat[i] >= bounds[i][0] && p_hat[i] <= bounds[i][1]);
        if inside {
            return (self.delta, p_hat, self.mu);
        }
        let [n11, n12, n22] = self.n;
        let det = (n11 * n22 - n12 * n12).max(0.0);
        let mut best: Option<(f64, [f64; 2])> = None;
        // Edge `p_i = c`: `i` fixed, `o` the other coordinate.
        for (i, o) in [(0usize, 1usize), (1, 0)] {
            let (nii, noo) = if i == 0 { (n11, n22) } else { (n22, n11) };
            for c in bounds[i] {
                let di = c - p_hat[i];
                let (lo, hi) = (bounds[o][0] - p_hat[o], bounds[o][1] - p_hat[o]);
                let d_star = if noo > 0.0 { -n12 * di / noo } else { 0.0 };
                let d_o = d_star.clamp(lo, hi);
                let value = if noo > 0.0 {
                    det / noo * di * di + noo * (d_o - d_star) * (d_o - d_star)
                } else {
                    nii * di * di
                };
                let mut point = [0.0; 2];
                point[i] = c;
                point[o] = if d_o == lo {
                    bounds[o][0]
                } else if d_o == hi {
                    bounds[o][1]
                } else {
                    p_hat[o] + d_o
                };
                let better = match best {
                    None => true,
                    Some((v, p)) => value < v || (value == v && (point[0], point[1]) < (p[0], p[1])),
                };
                if better {
                    best = Some((value, point));
                }
            }
        }
        let (q, point) = best.unwrap_or((0.0, p_hat));
        let offset = Offset::from_vec([point[0] - p_true[0], point[1] - p_true[1]]);
        let ln_min = if q > 0.0 {
            logaddexp(self.mu, self.s + q.ln())
        } else {
            self.mu
        };
        (offset, point, ln_min)
    }
}
