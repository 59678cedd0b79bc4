//! The state-shared supervisor for a box of candidates (Section 5;
//! `book/src/model.md` sections 7 and 8): one shared estimator replaces the
//! family, the performance signal is a convex quadratic in `p`, and `σ` is a
//! point of the box found by exact minimization.
//!
//! The estimation errors are affine in `p` and anchored at `p*`, the one
//! point whose error is known exactly: `e_p = ε + J (p − p*)` with
//! `ε = e_{p*} = e^{−(t−t0)} ε0` in closed form (identity (10)) and `J` the
//! 3×2 regressor `[[a1, a2], [0, b2], [c1, c2]]` of the shared states of
//! (30) (`a1 = x̂2`, `a2 = x̂3`, `b2 = ŷ2`, `c1 = ẑ2`, `c2 = ẑ3`). The
//! scaled signal `π̄_p = e^{λ(t−t0)} π_p` is a quadratic in `d = p − p*`,
//! held in one of two exact representations ([`Representation`]):
//!
//! - **coefficients** from `t0`: `π̄ = Ā + b̄ᵀ d + dᵀ H̄ d` with `Ā` in
//!   closed form, `b̄' = 2 e^{(λ−1)(t−t0)} Jᵀ ε0`, `H̄' = e^{λ(t−t0)} JᵀJ`.
//!   `H̄(t0) = 0` is singular, so the minimum form cannot start there; the
//!   coefficient form is sound while `λ(t − t0)` is small;
//! - **minimum form** ([`super::boxlog`]) from the instant `H̄` is well
//!   conditioned (`det H̄ ≥ 1e-4 · tr(H̄)²`, a jump set located like any
//!   guard), reached by an exact change of variables
//!   (`δ = −H̄⁻¹ b̄ / 2`, `m̄ = Ā + b̄ᵀ δ / 2`):
//!   `μ̄' = e^{λ(t−t0) − μ̄} |ε + J δ|²`, `δ' = −H⁻¹ Jᵀ (ε + J δ)`,
//!   `H̄' = e^{λ(t−t0)} JᵀJ`, each in its log-scaled form.
//!
//! State layout (16, then `[D, z]` under practical regulation,
//! [`super::plant`]): `[x1, x2, θ, a1, a2, b2, c1, c2, S0..S7]` with
//! `S = [b̄1, b̄2, H̄11, H̄12, H̄22, 0, 0, 0]` in coefficient form and
//! `S = [μ̄, ℓ + λτ, u1, u2, s − λτ, N11, N12, N22]` in minimum form
//! (`δ = e^ℓ u`, `H̄ = e^s N`, `τ = t − t0`).
//!
//! `σ` is carried in the mode as an exact offset from the anchor
//! ([`Offset`]), so that switching decisions stay right after `σ − p*` falls
//! below one ulp of `p*`; `σ` as floats drives the candidate control.

use super::boxlog::{MinimumForm, Offset};
use super::boxmin;
use super::control::{brockett, candidate_rho, Brockett, Estimate};
use super::plant::{self, Circle};
use super::{logic, Parameters, SupervisorState};
use hybridsim::model::{Cause, Guard, HybridModel, ModelError, Transition};
use serde::Serialize;

/// Which exact representation of `π̄` a mode uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Representation {
    /// `Ā + b̄ᵀ d + dᵀ H̄ d`, from `t0` until `H̄` is well conditioned.
    Coefficients,
    /// `μ̄`, `δ = e^ℓ u`, `H̄ = e^s N`.
    Minimum,
}

/// The box supervisor's discrete state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoxMode {
    /// The selected candidate `σ`, a point of the box, as floats (what the
    /// candidate control uses).
    pub sigma: [f64; 2],
    /// `σ − p*` exactly, reported as `log10 |σ − p*|` and its direction.
    pub offset: Offset,
    /// `s = 1`: regulate; `s = 0`: escape until the deadline.
    pub s: u8,
    /// The end of the dwell interval while `s = 0`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deadline: Option<f64>,
    /// The representation of `π̄` in force.
    pub representation: Representation,
}

impl SupervisorState for BoxMode {
    fn sigma(&self) -> [f64; 2] {
        self.sigma
    }
    fn s(&self) -> u8 {
        self.s
    }
}

/// How the shared estimator starts.
#[derive(Debug, Clone, PartialEq)]
pub enum SharedInit {
    /// `x̂1 = x`, `ŷ1 = y`, `ẑ1 = z`, the rest 0: every `x_p` at the plant.
    Plant,
    /// All 8 shared states 0.
    Zero,
    /// `[x̂1, x̂2, x̂3, ŷ1, ŷ2, ẑ1, ẑ2, ẑ3]`.
    Explicit([f64; 8]),
}

/// First index of the regressor `J` (`a1, a2, b2, c1, c2`).
pub const J: usize = 3;
/// First index of the representation's slots `S0..S7`.
pub const S: usize = 8;
/// `det H̄ ≥ CONDITIONED · tr(H̄)²` (condition number ≲ 1e4) switches to
/// the minimum form, once `t − t0 ≥` [`logic::SETTLED`].
pub const CONDITIONED: f64 = 1e-4;

/// The supervisor on a box `P = [a1, b1] × [a2, b2]`.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxSupervisor {
    /// `[[a1, b1], [a2, b2]]`.
    pub bounds: [[f64; 2]; 2],
    /// `p*`, the design constants and the start.
    pub params: Parameters,
    /// `ε0 = e_{p*}(t0)`.
    pub eps0: [f64; 3],
}

/// The regressor `J` read from a state.
#[derive(Debug, Clone, Copy)]
struct Regressor {
    a1: f64,
    a2: f64,
    b2: f64,
    c1: f64,
    c2: f64,
}

impl Regressor {
    fn of(y: &[f64]) -> Self {
        let f = plant::flush_subnormal;
        Regressor {
            a1: f(y[J]),
            a2: f(y[J + 1]),
            b2: f(y[J + 2]),
            c1: f(y[J + 3]),
            c2: f(y[J + 4]),
        }
    }
    /// `J d`.
    fn apply(&self, d: [f64; 2]) -> [f64; 3] {
        [
            self.a1 * d[0] + self.a2 * d[1],
            self.b2 * d[1],
            self.c1 * d[0] + self.c2 * d[1],
        ]
    }
    /// `Jᵀ v`.
    fn transpose_apply(&self, v: [f64; 3]) -> [f64; 2] {
        [
            self.a1 * v[0] + self.c1 * v[2],
            self.a2 * v[0] + self.b2 * v[1] + self.c2 * v[2],
        ]
    }
    /// `JᵀJ` as `[K11, K12, K22]`.
    fn gram(&self) -> [f64; 3] {
        [
            self.a1 * self.a1 + self.c1 * self.c1,
            self.a1 * self.a2 + self.c1 * self.c2,
            self.a2 * self.a2 + self.b2 * self.b2 + self.c2 * self.c2,
        ]
    }
    /// `(ln max |J_ik|, J / max |J_ik|)`; `(0, 0)` for `J = 0`.
    fn normalized(&self) -> (f64, Regressor) {
        let m = [self.a1, self.a2, self.b2, self.c1, self.c2]
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        if m > 0.0 && m.is_finite() {
            // Divided, not multiplied by 1/m, which overflows for a subnormal m.
            (
                m.ln(),
                Regressor {
                    a1: self.a1 / m,
                    a2: self.a2 / m,
                    b2: self.b2 / m,
                    c1: self.c1 / m,
                    c2: self.c2 / m,
                },
            )
        } else {
            (
                0.0,
                Regressor {
                    a1: 0.0,
                    a2: 0.0,
                    b2: 0.0,
                    c1: 0.0,
                    c2: 0.0,
                },
            )
        }
    }
}

/// The coefficient form read from a state: `[Ā, b̄1, b̄2, H̄11, H̄12, H̄22]`.
type CoefficientForm = [f64; 6];

impl BoxSupervisor {
    /// A box supervisor starting at `params.t0` from the plant pose `x_u`
    /// and the shared estimator's start, with its initial state.
    pub fn new(bounds: [[f64; 2]; 2], params: Parameters, x_u: [f64; 3], init: &SharedInit) -> (Self, Vec<f64>) {
        let p_true = params.p_true;
        let b = brockett(x_u[0], x_u[1], x_u[2]);
        let hat = match init {
            SharedInit::Plant => [b.x, 0.0, 0.0, b.y, 0.0, b.z, 0.0, 0.0],
            SharedInit::Zero => [0.0; 8],
            SharedInit::Explicit(v) => *v,
        };
        // e_{p*}(t0) from (31): x_p = x̂1 + p1 x̂2 + p2 x̂3, …
        let eps0 = [
            (hat[0] - b.x) + hat[1] * p_true[0] + hat[2] * p_true[1],
            (hat[3] - b.y) + hat[4] * p_true[1],
            (hat[5] - b.z) + hat[6] * p_true[0] + hat[7] * p_true[1],
        ];
        let model = BoxSupervisor { bounds, params, eps0 };
        let mut y = vec![0.0; model.dim()];
        y[..3].copy_from_slice(&x_u);
        y[J..J + 5].copy_from_slice(&[hat[1], hat[2], hat[4], hat[6], hat[7]]);
        if let Some(c) = model.circle() {
            y[c.index..c.index + 2].copy_from_slice(&c.initial(x_u));
        }
        (model, y)
    }

    /// The circle coordinates under practical regulation.
    #[inline]
    pub fn circle(&self) -> Option<Circle> {
        Circle::for_law(self.params.law, S + 8)
    }

    /// `ε = e_{p*}(t) = e^{−(t−t0)} ε0`.
    #[inline]
    pub fn eps(&self, t: f64) -> [f64; 3] {
        let decay = (-(t - self.params.t0)).exp();
        self.eps0.map(|c| c * decay)
    }

    /// `Ā(t) = π0 + |ε0|² (1 − e^{−(2−λ)(t−t0)})/(2 − λ)`.
    fn a_bar(&self, t: f64) -> f64 {
        let k = 2.0 - self.params.lambda;
        let e2: f64 = self.eps0.iter().map(|c| c * c).sum();
        self.params.pi0 + e2 * (-(-k * (t - self.params.t0)).exp_m1()) / k
    }

    fn coefficient_form(&self, t: f64, y: &[f64]) -> CoefficientForm {
        [self.a_bar(t), y[S], y[S + 1], y[S + 2], y[S + 3], y[S + 4]]
    }

    /// The coefficient form as the six `boxmin` coefficients in `d`.
    fn boxmin_coefficients(c: &CoefficientForm) -> boxmin::Coefficients {
        [c[0], c[1], c[2], c[3], 2.0 * c[4], c[5]]
    }

    /// The minimum form in `y` at `t` (valid in [`Representation::Minimum`]).
    /// The state holds `ℓ + λ(t − t0)` and `s − λ(t − t0)` (`ln` of `δ`
    /// relative to `e^{−λ(t−t0)}`, `ln` of the unscaled `H`), which stay
    /// O(1)–O(10) under exact regulation where `ℓ` and `s` themselves grow
    /// like `∓λt`: an error `rtol·|y|` would otherwise grow with the horizon.
    pub fn minimum_form(&self, t: f64, y: &[f64]) -> MinimumForm {
        let lt = self.params.lambda * (t - self.params.t0);
        MinimumForm {
            mu: y[S],
            delta: Offset {
                l: y[S + 1] - lt,
                u: [y[S + 2], y[S + 3]],
            },
            s: y[S + 4] + lt,
            n: [y[S + 5], y[S + 6], y[S + 7]],
        }
    }

    /// `π̄` at the point `p* + o`, in coefficient form.
    fn coefficient_pi_bar(&self, t: f64, y: &[f64], o: &Offset) -> f64 {
        boxmin::value(&Self::boxmin_coefficients(&self.coefficient_form(t, y)), o.value())
    }

    /// The box minimizer (offset, floats) and `min_P π̄`, in coefficient form.
    fn coefficient_argmin(&self, t: f64, y: &[f64]) -> (Offset, [f64; 2], f64) {
        let c = Self::boxmin_coefficients(&self.coefficient_form(t, y));
        let shifted = [0, 1].map(|i| self.bounds[i].map(|v| v - self.params.p_true[i]));
        let (d, min) = boxmin::minimize(&c, shifted);
        // A coordinate clamped to a bound is that bound exactly.
        let sigma = [0, 1].map(|i| {
            if d[i] == shifted[i][0] {
                self.bounds[i][0]
            } else if d[i] == shifted[i][1] {
                self.bounds[i][1]
            } else {
                self.params.p_true[i] + d[i]
            }
        });
        (Offset::from_vec(d), sigma, min)
    }

    /// `ln π̄` at the point `p* + o`, in representation `r`.
    pub fn ln_pi_bar(&self, r: Representation, t: f64, y: &[f64], o: &Offset) -> f64 {
        match r {
            Representation::Coefficients => self.coefficient_pi_bar(t, y, o).ln(),
            Representation::Minimum => self.minimum_form(t, y).ln_pi_bar(o),
        }
    }

    /// `ln π_p(t)` at the point `p* + o`.
    pub fn ln_pi(&self, r: Representation, t: f64, y: &[f64], o: &Offset) -> f64 {
        self.ln_pi_bar(r, t, y, o) - self.params.lambda * (t - self.params.t0)
    }

    /// `argmin_{p ∈ P} π_p` as its offset from `p*` and as floats, and
    /// `ln min_P π̄`.
    pub fn argmin(&self, r: Representation, t: f64, y: &[f64]) -> (Offset, [f64; 2], f64) {
        match r {
            Representation::Coefficients => {
                let (offset, sigma, min) = self.coefficient_argmin(t, y);
                (offset, sigma, min.ln())
            }
            Representation::Minimum => self.minimum_form(t, y).minimize(self.params.p_true, self.bounds),
        }
    }

    /// The hysteresis guard of `mode` at `(t, y)`: in coefficient form
    /// `π̄_σ − (1 + h) min_P π̄` (so that `π0 = 0` keeps its chattering at
    /// `t0`), in minimum form `ln π̄_σ − ln(1 + h) − ln min_P π̄`.
    pub fn hysteresis(&self, mode: &BoxMode, t: f64, y: &[f64]) -> f64 {
        match mode.representation {
            Representation::Coefficients => {
                self.coefficient_pi_bar(t, y, &mode.offset) - (1.0 + self.params.h) * self.coefficient_argmin(t, y).2
            }
            Representation::Minimum => {
                let f = self.minimum_form(t, y);
                f.ln_pi_bar(&mode.offset) - self.params.h.ln_1p() - f.minimize(self.params.p_true, self.bounds).2
            }
        }
    }

    /// The jump set of the change to minimum form: `t − t0 ≥ logic::SETTLED` and
    /// `det H̄ − CONDITIONED · tr(H̄)² − ν ≥ 0` (`ν` the smallest normal
    /// float, so that `H̄ = 0` is outside it), as one continuous function.
    fn conditioning(&self, t: f64, y: &[f64]) -> f64 {
        let (h11, h12, h22) = (y[S + 2], y[S + 3], y[S + 4]);
        let tr = h11 + h22;
        let conditioned = h11 * h22 - h12 * h12 - CONDITIONED * tr * tr - f64::MIN_POSITIVE;
        (t - self.params.t0 - logic::SETTLED).min(conditioned)
    }

    /// The estimate `x_p = x_i + e_p` at `p* + o`.
    pub fn estimate_offset(&self, t: f64, y: &[f64], o: &Offset, b: &Brockett) -> Estimate {
        let eps = self.eps(t);
        let jd = Regressor::of(y).apply(o.value());
        let (ex, ey, ez) = (eps[0] + jd[0], eps[1] + jd[1], eps[2] + jd[2]);
        Estimate {
            x: b.x + ex,
            y: b.y + ey,
            z: b.z + ez,
            ex,
            ey,
            ez,
        }
    }

    /// The estimate at the point `p` (floats).
    pub fn estimate(&self, t: f64, y: &[f64], p: [f64; 2]) -> Estimate {
        let o = Offset::from_vec([p[0] - self.params.p_true[0], p[1] - self.params.p_true[1]]);
        self.estimate_offset(t, y, &o, &plant::view(y, self.circle()))
    }

    /// The applied control `w = ρ_σ`.
    pub fn control_at(&self, mode: &BoxMode, t: f64, y: &[f64], b: &Brockett) -> [f64; 2] {
        let e = self.estimate_offset(t, y, &mode.offset, b);
        let rho = plant::rho(&e, b, y, self.circle());
        candidate_rho(self.params.law, mode.sigma, &e, b.q, mode.s == 1, rho)
    }

    /// The mode selected at a switching instant `t` (rule 2), in
    /// representation `r`.
    pub fn select(&self, r: Representation, t: f64, y: &[f64]) -> BoxMode {
        let (offset, sigma, _) = self.argmin(r, t, y);
        let e = self.estimate_offset(t, y, &offset, &plant::view(y, self.circle()));
        let (s, deadline) = logic::regulation_flag(e.r(), t, self.params.delta);
        BoxMode {
            sigma,
            offset,
            s,
            deadline,
            representation: r,
        }
    }

    /// The initial mode at `t0` (`σ := argmin π(t0)`: the corner `(a1, a2)`
    /// by the tie rule, since `π` is constant there).
    pub fn mode0(&self, y0: &[f64]) -> BoxMode {
        self.select(Representation::Coefficients, self.params.t0, y0)
    }

    /// The exact change from coefficient to minimum form at `t`.
    fn to_minimum_form(&self, t: f64, y: &mut [f64]) {
        let [a, b1, b2, h11, h12, h22] = self.coefficient_form(t, y);
        let det = h11 * h22 - h12 * h12;
        // δ = −H̄⁻¹ b̄ / 2, m̄ = Ā + b̄ᵀ δ / 2.
        let delta = [
            -(h22 * b1 - h12 * b2) / (2.0 * det),
            -(h11 * b2 - h12 * b1) / (2.0 * det),
        ];
        let m = a + 0.5 * (b1 * delta[0] + b2 * delta[1]);
        let d = Offset::from_vec(delta);
        let tr = h11 + h22;
        let lt = self.params.lambda * (t - self.params.t0);
        y[S..S + 8].copy_from_slice(&[
            m.ln(),
            d.l + lt,
            d.u[0],
            d.u[1],
            tr.ln() - lt,
            h11 / tr,
            h12 / tr,
            h22 / tr,
        ]);
    }

    /// Indices of the hysteresis and conditioning guards in `mode`'s list
    /// (with `π0 = 0` the coefficient form is kept: `ln m̄` would be `−∞`).
    fn guard_indices(&self, mode: &BoxMode) -> (Option<usize>, Option<usize>) {
        let hysteresis = (mode.s == 1).then_some(0);
        let conditioning = (mode.representation == Representation::Coefficients && self.params.pi0 > 0.0)
            .then_some(usize::from(mode.s == 1));
        (hysteresis, conditioning)
    }
}

impl HybridModel for BoxSupervisor {
    type Mode = BoxMode;

    fn dim(&self) -> usize {
        S + 8 + self.circle().map_or(0, |_| Circle::STATES)
    }

    fn flow(&self, mode: &BoxMode, t: f64, y: &[f64], dy: &mut [f64]) {
        let circle = self.circle();
        let b = plant::view(y, circle);
        let w = self.control_at(mode, t, y, &b);
        let [u, v] = plant::flow(self.params.p_true, w, &b, dy);
        let (x, yy, q) = (b.x, b.y, b.q);
        // (30) for x̂2, x̂3, ŷ2, ẑ2, ẑ3.
        dy[J] = -y[J] + w[0];
        dy[J + 1] = -y[J + 1] - w[1] * q;
        dy[J + 2] = -y[J + 2] + w[1];
        dy[J + 3] = -y[J + 3] - yy * w[0];
        dy[J + 4] = -y[J + 4] + x * w[1] + yy * w[1] * q;
        let jac = Regressor::of(y);
        let tau = t - self.params.t0;
        let lt = self.params.lambda * tau;
        match mode.representation {
            Representation::Coefficients => {
                let jt = jac.transpose_apply(self.eps0);
                let fb = 2.0 * ((self.params.lambda - 1.0) * tau).exp();
                let [k11, k12, k22] = jac.gram();
                let fh = lt.exp();
                dy[S..S + 8].copy_from_slice(&[fb * jt[0], fb * jt[1], fh * k11, fh * k12, fh * k22, 0.0, 0.0, 0.0]);
            }
            Representation::Minimum => {
                let f = self.minimum_form(t, y);
                let (jl, jn) = jac.normalized();
                let eta = lt - f.s;
                // ε + J δ = e^{−τ} ε0 + e^{jl + ℓ} Ĵ u = e^κ r.
                let ju = jn.apply(f.delta.u);
                let has_eps = self.eps0 != [0.0; 3];
                let has_ju = ju != [0.0; 3];
                let kappa = match (has_eps, has_ju) {
                    (true, true) => (-tau).max(jl + f.delta.l),
                    (true, false) => -tau,
                    (false, true) => jl + f.delta.l,
                    (false, false) => 0.0,
                };
                let (ce, cj) = ((-tau - kappa).exp(), (jl + f.delta.l - kappa).exp());
                let r = [0, 1, 2]
                    .map(|i| (if has_eps { self.eps0[i] * ce } else { 0.0 }) + if has_ju { ju[i] * cj } else { 0.0 });
                let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
                let dmu = if r2 > 0.0 {
                    (lt - f.mu + 2.0 * kappa).exp() * r2
                } else {
                    0.0
                };
                // G = e^{−ℓ} δ' = −e^{η + jl + κ − ℓ} N⁻¹ Ĵᵀ r.
                let [n11, n12, n22] = f.n;
                let det = n11 * n22 - n12 * n12;
                let jr = jn.transpose_apply(r);
                let g = if r2 > 0.0 {
                    let c = (eta + jl + kappa - f.delta.l).exp() / det;
                    [-c * (n22 * jr[0] - n12 * jr[1]), -c * (n11 * jr[1] - n12 * jr[0])]
                } else {
                    [0.0, 0.0]
                };
                let u = f.delta.u;
                let uu = u[0] * u[0] + u[1] * u[1];
                let dl = if uu > 0.0 {
                    (u[0] * g[0] + u[1] * g[1]) / uu
                } else {
                    0.0
                };
                // H̄' = e^{λτ} JᵀJ = e^{s} e^{η + 2 jl} ĴᵀĴ.
                let [k11, k12, k22] = jn.gram();
                // J = 0 (underflowed) adds nothing, however large e^η.
                let c = if k11 + k22 > 0.0 { (eta + 2.0 * jl).exp() } else { 0.0 };
                let ds = c * (k11 + k22) / (n11 + n22);
                dy[S..S + 8].copy_from_slice(&[
                    dmu,
                    dl + self.params.lambda,
                    g[0] - dl * u[0],
                    g[1] - dl * u[1],
                    ds - self.params.lambda,
                    c * k11 - ds * n11,
                    c * k12 - ds * n12,
                    c * k22 - ds * n22,
                ]);
            }
        }
        if let Some(c) = circle {
            c.flow(&b, u, v, dy);
        }
    }

    fn guards(&self, mode: &BoxMode, guards: &mut Vec<Guard>) {
        let (hysteresis, conditioning) = self.guard_indices(mode);
        if hysteresis.is_some() {
            guards.push(Guard::jump_set("hysteresis"));
        }
        if conditioning.is_some() {
            guards.push(Guard::jump_set("conditioned"));
        }
    }

    fn eval_guards(&self, mode: &BoxMode, t: f64, y: &[f64], g: &mut [f64]) {
        let (hysteresis, conditioning) = self.guard_indices(mode);
        if let Some(i) = hysteresis {
            g[i] = self.hysteresis(mode, t, y);
        }
        if let Some(i) = conditioning {
            g[i] = self.conditioning(t, y);
        }
    }

    fn time_event(&self, mode: &BoxMode, _t: f64) -> Option<f64> {
        mode.deadline
    }

    fn jump(&self, mode: &BoxMode, cause: Cause<'_>, t: f64, y: &mut [f64]) -> Result<Transition<BoxMode>, ModelError> {
        let (hysteresis, conditioning) = self.guard_indices(mode);
        let switched = matches!(cause, Cause::Guards(f) if hysteresis.is_some_and(|i| f.contains(&i)));
        let to = match cause {
            Cause::Guards(fired) => {
                let mut to = mode.clone();
                if conditioning.is_some_and(|i| fired.contains(&i)) {
                    self.to_minimum_form(t, y);
                    to.representation = Representation::Minimum;
                }
                if switched {
                    to = self.select(to.representation, t, y);
                }
                to
            }
            // Rule 3: the end of the dwell; σ is kept.
            Cause::TimeEvent => BoxMode {
                s: 1,
                deadline: None,
                ..mode.clone()
            },
        };
        // With π0 > 0 a switch can never leave the hysteresis test holding.
        if self.params.pi0 > 0.0 && switched && to.s == 1 && self.hysteresis(&to, t, y) >= 0.0 {
            return Err(ModelError::new(logic::lost_precision(
                t,
                self.ln_pi_bar(to.representation, t, y, &to.offset),
                self.argmin(to.representation, t, y).2,
                self.params.h.ln_1p(),
            )));
        }
        let label = match cause {
            Cause::Guards(_) if !switched => {
                debug_assert_ne!(mode.representation, to.representation);
                Some("change_of_variables".into())
            }
            _ => logic::label(mode.s, to.s, cause),
        };
        Ok(Transition {
            to,
            label,
            terminal: None,
        })
    }

    fn max_step(&self) -> Option<f64> {
        Some(logic::MAX_STEP)
    }
}
