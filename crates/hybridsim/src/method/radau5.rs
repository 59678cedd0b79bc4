//! Radau IIA of order 5 in the manner of Hairer and Wanner's `radau5.f`
//! (and SciPy's `_ivp/radau.py`, which follows it): simplified Newton
//! iterations on the transformed stage system, one real and one complex LU
//! factorization per iteration matrix, the Jacobian kept while Newton
//! converges fast, the iteration matrix kept while the step size changes by
//! less than 20 %, the convergence rate θ deciding both, Gustafsson's
//! predictive step-size controller, and the collocation polynomial as dense
//! output (and as the Newton starting guess of the next step).

// Stage, component and coefficient indices mirror the formulas.
#![allow(clippy::needless_range_loop)]

use super::jacobian;
use super::{first_non_finite, AcceptedStep, Attempt, Rejection, StepMethod, System, TrialOut, TrialPoint};
use crate::dense::DenseOutput;
use crate::step::{StepError, StepStats};
use crate::tableau::radau5::{C, E, MU_COMPLEX_IM, MU_COMPLEX_RE, MU_REAL, ORDER, P, T, TI};
use nalgebra::{Complex, DMatrix, DVector, Dyn, LU};

/// Newton iterations per step before the step is retried smaller.
const NEWTON_MAXITER: usize = 6;
/// Bounds of the step-size factor.
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;
/// A step-size change by a factor in `[1, 1.2]` keeps the iteration matrix
/// (`radau5.f`'s `QUOT1`, `QUOT2`).
const KEEP_MATRIX: f64 = 1.2;
/// Above this convergence rate the Jacobian is re-evaluated (`THET`).
const JACOBIAN_RATE: f64 = 1e-3;
/// Consecutive singular iteration matrices before the run stops.
const MAX_SINGULAR: u32 = 5;

/// Whether the Jacobian held belongs to the point a step starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum JacState {
    /// None held (start, restart, or the last step asked for a new one).
    Missing,
    /// Evaluated at the current point.
    Current,
    /// From an earlier point; reused while Newton converges.
    Old,
}

/// The 3-stage Radau IIA method of order 5, for stiff flows.
pub struct Radau5 {
    jac: DMatrix<f64>,
    jac_state: JacState,
    /// `‖J‖∞` of the Jacobian held (an upper bound of its spectral radius).
    jac_norm: f64,
    lu_real: Option<LU<f64, Dyn, Dyn>>,
    lu_complex: Option<LU<Complex<f64>, Dyn, Dyn>>,
    /// The step size the factorizations belong to.
    lu_h: f64,
    /// Stage increments `Z_i = Y_i − y`, their transform `W = T⁻¹Z`, and
    /// the stage derivatives.
    z: [Vec<f64>; 3],
    w: [Vec<f64>; 3],
    fz: [Vec<f64>; 3],
    y_arg: Vec<f64>,
    scale: Vec<f64>,
    err: Vec<f64>,
    work: Vec<f64>,
    f_work: Vec<f64>,
    rhs_real: DVector<f64>,
    rhs_complex: DVector<Complex<f64>>,
    /// Monomial coefficients of the last accepted step's collocation
    /// polynomial (`u = y0 + Σ q_j x^{j+1}`), and that step's end and size.
    q: [Vec<f64>; 3],
    q_step: Option<(f64, f64)>,
    h_old: Option<f64>,
    err_old: Option<f64>,
    newton_tol: f64,
    /// Whether the last attempt failed the error test, and whether no step
    /// has been accepted since the (re)start: both re-estimate a large
    /// error once more (`radau5.f`'s `FIRST .OR. REJECT`).
    rejected: bool,
    first: bool,
    singular_in_row: u32,
}

/// What one Newton solve ended with.
struct Newton {
    converged: bool,
    iterations: usize,
    rate: f64,
    non_finite: Option<(usize, f64)>,
}

impl Radau5 {
    /// A Radau IIA method for states of dimension `dim` at relative
    /// tolerance `rtol` (the smallest component's; it sets Newton's
    /// tolerance `max(10·u/rtol, min(0.03, √rtol))`).
    pub fn new(dim: usize, rtol: f64) -> Self {
        let v = || vec![0.0; dim];
        Radau5 {
            jac: DMatrix::zeros(dim, dim),
            jac_state: JacState::Missing,
            jac_norm: 0.0,
            lu_real: None,
            lu_complex: None,
            lu_h: f64::NAN,
            z: [v(), v(), v()],
            w: [v(), v(), v()],
            fz: [v(), v(), v()],
            y_arg: v(),
            scale: v(),
            err: v(),
            work: v(),
            f_work: v(),
            rhs_real: DVector::zeros(dim),
            rhs_complex: DVector::zeros(dim),
            q: [v(), v(), v()],
            q_step: None,
            h_old: None,
            err_old: None,
            newton_tol: (10.0 * f64::EPSILON / rtol).max(0.03_f64.min(rtol.sqrt())),
            rejected: false,
            first: true,
            singular_in_row: 0,
        }
    }

    /// `‖J‖∞` of the Jacobian last evaluated, if one is held: `auto` reads
    /// it to tell when an explicit method would no longer be limited by
    /// stability.
    pub fn jacobian_norm(&self) -> Option<f64> {
        (self.jac_state != JacState::Missing).then_some(self.jac_norm)
    }

    fn evaluate_jacobian(
        &mut self,
        sys: &mut dyn System,
        p: &TrialPoint<'_>,
        stats: &mut StepStats,
    ) -> Result<(), StepError> {
        jacobian::evaluate(
            sys,
            p.t,
            p.y,
            p.f,
            &self.scale,
            p.h,
            &mut self.jac,
            &mut self.work,
            &mut self.f_work,
            stats,
        )?;
        self.jac_norm = self
            .jac
            .row_iter()
            .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        self.jac_state = JacState::Current;
        self.lu_real = None;
        self.lu_complex = None;
        Ok(())
    }

    /// Factorizes `μ_r/h·I − J` and `(α − iβ)/h·I − J`; false if either is
    /// singular.
    fn factorize(&mut self, h: f64, stats: &mut StepStats) -> bool {
        let n = self.jac.nrows();
        let (mr, mc) = (MU_REAL / h, Complex::new(MU_COMPLEX_RE / h, MU_COMPLEX_IM / h));
        let real = DMatrix::from_fn(n, n, |i, j| if i == j { mr } else { 0.0 } - self.jac[(i, j)]);
        let complex = DMatrix::from_fn(n, n, |i, j| {
            let d = if i == j { mc } else { Complex::new(0.0, 0.0) };
            d - Complex::new(self.jac[(i, j)], 0.0)
        });
        let (lu_r, lu_c) = (LU::new(real), LU::new(complex));
        stats.lu_decompositions += 2;
        let ok = lu_r.is_invertible() && lu_c.is_invertible();
        self.lu_real = Some(lu_r);
        self.lu_complex = Some(lu_c);
        self.lu_h = h;
        ok
    }

    /// The Newton starting guess: the last step's collocation polynomial
    /// extrapolated when this step continues it, else zero.
    fn guess(&mut self, p: &TrialPoint<'_>) {
        match self.q_step {
            Some((t_end, h_old)) if t_end == p.t => {
                for (s, &c) in C.iter().enumerate() {
                    let x = 1.0 + c * p.h / h_old;
                    let (x2, x3) = (x * x, x * x * x);
                    for i in 0..self.z[s].len() {
                        // u(x) − u(1), with u(1) the step's end (our y).
                        self.z[s][i] = self.q[0][i] * (x - 1.0) + self.q[1][i] * (x2 - 1.0) + self.q[2][i] * (x3 - 1.0);
                    }
                }
            }
            _ => self.z.iter_mut().for_each(|z| z.fill(0.0)),
        }
    }

    /// The simplified Newton iteration on the transformed system (SciPy's
    /// `solve_collocation_system`): stops when the predicted remaining
    /// error `θ/(1 − θ)·‖ΔW‖` is below the tolerance, gives up when θ ≥ 1 or
    /// convergence within the iteration limit is out of reach.
    fn newton(&mut self, sys: &mut dyn System, p: &TrialPoint<'_>, stats: &mut StepStats) -> Newton {
        let (t, h, n) = (p.t, p.h, p.y.len());
        for r in 0..3 {
            for i in 0..n {
                self.w[r][i] = TI[r][0] * self.z[0][i] + TI[r][1] * self.z[1][i] + TI[r][2] * self.z[2][i];
            }
        }
        let (mr, mcr, mci) = (MU_REAL / h, MU_COMPLEX_RE / h, MU_COMPLEX_IM / h);
        let mut dw_norm_old: Option<f64> = None;
        let mut rate = f64::NAN;
        let mut out = Newton {
            converged: false,
            iterations: 0,
            rate,
            non_finite: None,
        };
        for k in 0..NEWTON_MAXITER {
            out.iterations = k + 1;
            for s in 0..3 {
                for i in 0..n {
                    self.y_arg[i] = p.y[i] + self.z[s][i];
                }
                let ts = t + C[s] * h;
                sys.rhs(ts, &self.y_arg, &mut self.fz[s]);
                if let Some(component) = first_non_finite(&self.fz[s]) {
                    out.non_finite = Some((component, ts));
                    stats.newton_iterations += out.iterations as u64;
                    return out;
                }
            }
            let (f, w) = (&self.fz, &self.w);
            for i in 0..n {
                let tf = |r: usize| TI[r][0] * f[0][i] + TI[r][1] * f[1][i] + TI[r][2] * f[2][i];
                self.rhs_real[i] = tf(0) - mr * w[0][i];
                let re = tf(1) - (mcr * w[1][i] - mci * w[2][i]);
                let im = tf(2) - (mcr * w[2][i] + mci * w[1][i]);
                self.rhs_complex[i] = Complex::new(re, im);
            }
            let (Some(lu_r), Some(lu_c)) = (&self.lu_real, &self.lu_complex) else {
                break;
            };
            lu_r.solve_mut(&mut self.rhs_real);
            lu_c.solve_mut(&mut self.rhs_complex);
            let mut sum = 0.0;
            for i in 0..n {
                let sc = self.scale[i];
                let c = self.rhs_complex[i];
                sum += (self.rhs_real[i] / sc).powi(2) + (c.re / sc).powi(2) + (c.im / sc).powi(2);
            }
            let dw_norm = (sum / (3 * n).max(1) as f64).sqrt();
            if !dw_norm.is_finite() {
                break;
            }
            if let Some(old) = dw_norm_old {
                rate = dw_norm / old;
            }
            if rate.is_finite()
                && (rate >= 1.0 || rate.powi((NEWTON_MAXITER - k) as i32) / (1.0 - rate) * dw_norm > self.newton_tol)
            {
                break;
            }
            for i in 0..n {
                let c = self.rhs_complex[i];
                self.w[0][i] += self.rhs_real[i];
                self.w[1][i] += c.re;
                self.w[2][i] += c.im;
            }
            for s in 0..3 {
                for i in 0..n {
                    self.z[s][i] = T[s][0] * self.w[0][i] + T[s][1] * self.w[1][i] + T[s][2] * self.w[2][i];
                }
            }
            if dw_norm == 0.0 || (rate.is_finite() && rate / (1.0 - rate) * dw_norm < self.newton_tol) {
                out.converged = true;
                break;
            }
            dw_norm_old = Some(dw_norm);
        }
        out.rate = rate;
        stats.newton_iterations += out.iterations as u64;
        out
    }

    /// Gustafsson's predictive factor (Hairer & Wanner IV.8, (8.21)).
    fn predict_factor(&self, h: f64, err: f64) -> f64 {
        let multiplier = match (self.h_old, self.err_old) {
            (Some(h_old), Some(err_old)) if err != 0.0 => h / h_old * (err_old / err).powf(0.25),
            _ => 1.0,
        };
        multiplier.min(1.0) * err.powf(-0.25)
    }

    /// The error estimate `(μ_r/h·I − J)⁻¹·(f(t, y) + (E·Z)/h)` (its
    /// filtered form keeps it bounded for stiff components), in the norm of
    /// the error test.
    fn error_norm(&mut self, sys: &mut dyn System, p: &TrialPoint<'_>, y_new: &[f64], again: bool) -> f64 {
        let (h, n) = (p.h, p.y.len());
        let Some(lu_r) = &self.lu_real else {
            return f64::INFINITY;
        };
        // (E·Z)/h into err; the solve's right-hand side into rhs_real.
        for i in 0..n {
            self.err[i] = (E[0] * self.z[0][i] + E[1] * self.z[1][i] + E[2] * self.z[2][i]) / h;
            self.rhs_real[i] = p.f[i] + self.err[i];
        }
        lu_r.solve_mut(&mut self.rhs_real);
        for i in 0..n {
            self.scale[i] = p.atol[i] + p.rtol[i] * p.y[i].abs().max(y_new[i].abs());
        }
        let mut norm = scaled_norm(self.rhs_real.as_slice(), &self.scale);
        if again && norm > 1.0 {
            // One more solve from f at y + err damps the estimate of a
            // stiff component that the first solve overstates.
            for i in 0..n {
                self.y_arg[i] = p.y[i] + self.rhs_real[i];
            }
            sys.rhs(p.t, &self.y_arg, &mut self.f_work);
            for i in 0..n {
                self.rhs_real[i] = self.f_work[i] + self.err[i];
            }
            lu_r.solve_mut(&mut self.rhs_real);
            norm = scaled_norm(self.rhs_real.as_slice(), &self.scale);
        }
        if norm.is_finite() {
            norm
        } else {
            f64::INFINITY
        }
    }
}

fn scaled_norm(e: &[f64], scale: &[f64]) -> f64 {
    super::rms_scaled(e, scale)
}

impl StepMethod for Radau5 {
    fn name(&self) -> &'static str {
        "radau5"
    }

    fn order(&self) -> u32 {
        ORDER
    }

    fn attempt(
        &mut self,
        sys: &mut dyn System,
        p: &TrialPoint<'_>,
        out: TrialOut<'_>,
        stats: &mut StepStats,
    ) -> Result<Attempt, StepError> {
        let (h, n) = (p.h, p.y.len());
        for i in 0..n {
            self.scale[i] = p.atol[i] + p.rtol[i] * p.y[i].abs();
        }
        if self.jac_state == JacState::Missing {
            self.evaluate_jacobian(sys, p, stats)?;
        }
        let newton = loop {
            if self.lu_real.is_none() || self.lu_h != h {
                if !self.factorize(h, stats) {
                    self.singular_in_row += 1;
                    self.lu_real = None;
                    self.lu_complex = None;
                    if self.singular_in_row >= MAX_SINGULAR {
                        return Err(StepError::SingularMatrix { t: p.t, h });
                    }
                    return Ok(Attempt::Rejected {
                        h_next: 0.5 * h,
                        why: Rejection::Singular,
                    });
                }
                self.singular_in_row = 0;
            }
            self.guess(p);
            let newton = self.newton(sys, p, stats);
            if newton.converged || self.jac_state == JacState::Current {
                break newton;
            }
            // Slow convergence with an old Jacobian: a fresh one first.
            self.evaluate_jacobian(sys, p, stats)?;
        };
        if !newton.converged {
            stats.newton_failures += 1;
            self.lu_real = None;
            self.lu_complex = None;
            let why = match newton.non_finite {
                Some((component, t)) => Rejection::NonFinite { component, t },
                None => Rejection::Newton,
            };
            return Ok(Attempt::Rejected { h_next: 0.5 * h, why });
        }
        for i in 0..n {
            out.y_new[i] = p.y[i] + self.z[2][i];
        }
        let again = self.first || self.rejected;
        let err = self.error_norm(sys, p, out.y_new, again);
        let iterations = newton.iterations as f64;
        let m = NEWTON_MAXITER as f64;
        let safety = 0.9 * (2.0 * m + 1.0) / (2.0 * m + iterations);
        if err > 1.0 {
            let factor = self.predict_factor(h, err);
            self.rejected = true;
            return Ok(Attempt::Rejected {
                h_next: h * MIN_FACTOR.max(safety * factor),
                why: Rejection::ErrorTest,
            });
        }
        let recompute_jacobian = newton.iterations > 2 && newton.rate > JACOBIAN_RATE;
        let factor = MAX_FACTOR.min(safety * self.predict_factor(h, err));
        let h_next = if !recompute_jacobian && (1.0..=KEEP_MATRIX).contains(&factor) {
            h
        } else {
            h * factor
        };
        self.jac_state = if recompute_jacobian {
            JacState::Missing
        } else {
            JacState::Old
        };
        self.h_old = Some(h);
        // radau5.f: ERRACC = MAX(1e-2, ERR), so a tiny error does not
        // promise a huge next step.
        self.err_old = Some(err.max(1e-2));
        self.rejected = false;
        self.first = false;
        for j in 0..3 {
            for i in 0..n {
                self.q[j][i] = self.z[0][i] * P[0][j] + self.z[1][i] * P[1][j] + self.z[2][i] * P[2][j];
            }
        }
        self.q_step = Some((p.t_new, p.t_new - p.t));
        Ok(Attempt::Accepted { h_next, fsal: false })
    }

    /// The collocation polynomial `y0 + q0·x + q1·x² + q2·x³` in the
    /// five-vector form: `c2 = −(q1 + q2)`, `c3 = −q2`, `c4 = 0`.
    fn dense(&mut self, _sys: &mut dyn System, s: &AcceptedStep<'_>, dense: &mut DenseOutput) {
        let q = &self.q;
        dense.build_quartic((s.t0, s.t1), (s.y0, s.y1), 3, |i| [-(q[1][i] + q[2][i]), -q[2][i], 0.0]);
    }

    fn estimate_step_at_restart(&self) -> bool {
        true
    }

    fn reset(&mut self) {
        self.jac_state = JacState::Missing;
        self.lu_real = None;
        self.lu_complex = None;
        self.q_step = None;
        self.h_old = None;
        self.err_old = None;
        self.rejected = false;
        self.first = true;
        self.singular_in_row = 0;
    }
}
