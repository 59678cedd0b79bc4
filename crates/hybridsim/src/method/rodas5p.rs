//! Rodas5P (Steinebach 2023, as in OrdinaryDiffEq.jl): a stiffly accurate
//! Rosenbrock method of order 5 — one Jacobian and one LU factorization per
//! step, eight linear solves, no Newton iteration — with an embedded order-4
//! error estimate and its own order-4 dense output. At moderate tolerances
//! it is usually cheaper than Radau IIA.

// Stage, component and coefficient indices mirror the formulas.
#![allow(clippy::needless_range_loop)]

use super::jacobian;
use super::{first_non_finite, AcceptedStep, Attempt, Rejection, StepMethod, System, TrialOut, TrialPoint};
use crate::dense::DenseOutput;
use crate::step::{StepError, StepStats};
use crate::tableau::rodas5p::{A, C, CM, D, GAMMA, H, ORDER, STAGES};
use nalgebra::{DMatrix, DVector, Dyn, LU};

/// Bounds of the step-size factor, and the safety factor.
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 6.0;
const SAFETY: f64 = 0.9;
/// Consecutive singular matrices before the run stops.
const MAX_SINGULAR: u32 = 5;

/// The Rodas5P Rosenbrock method, for stiff flows.
pub struct Rodas5p {
    jac: DMatrix<f64>,
    /// The point `(t, y)` the Jacobian and `∂f/∂t` belong to: a rejected
    /// step retries from the same point and reuses them.
    jac_at: Option<f64>,
    dfdt: Vec<f64>,
    lu: Option<LU<f64, Dyn, Dyn>>,
    lu_h: f64,
    k: [Vec<f64>; STAGES],
    u: Vec<f64>,
    du: Vec<f64>,
    scale: Vec<f64>,
    work: Vec<f64>,
    rhs: DVector<f64>,
    /// The dense output's coefficient vectors of the last accepted step.
    q: [Vec<f64>; 3],
    /// The last step was rejected: no growth on the retry.
    rejected: bool,
    /// The last accepted step's size and error (for the predictive factor).
    accepted: Option<(f64, f64)>,
    singular_in_row: u32,
}

impl Rodas5p {
    /// A Rodas5P method for states of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        let v = || vec![0.0; dim];
        Rodas5p {
            jac: DMatrix::zeros(dim, dim),
            jac_at: None,
            dfdt: v(),
            lu: None,
            lu_h: f64::NAN,
            k: std::array::from_fn(|_| v()),
            u: v(),
            du: v(),
            scale: v(),
            work: v(),
            rhs: DVector::zeros(dim),
            q: [v(), v(), v()],
            rejected: false,
            accepted: None,
            singular_in_row: 0,
        }
    }
}

impl StepMethod for Rodas5p {
    fn name(&self) -> &'static str {
        "rodas5p"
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
        let (t, h, n) = (p.t, p.h, p.y.len());
        if self.jac_at != Some(t) {
            for i in 0..n {
                self.scale[i] = p.atol[i] + p.rtol[i] * p.y[i].abs();
            }
            jacobian::evaluate(
                sys,
                t,
                p.y,
                p.f,
                &self.scale,
                h,
                &mut self.jac,
                &mut self.work,
                &mut self.du,
                stats,
            )?;
            if sys.autonomous() {
                self.dfdt.fill(0.0);
            } else {
                jacobian::time_derivative(sys, t, p.y, p.f, h, &mut self.dfdt, stats);
            }
            self.jac_at = Some(t);
            self.lu = None;
        }
        if self.lu.is_none() || self.lu_h != h {
            let d = 1.0 / (h * GAMMA);
            let w = DMatrix::from_fn(n, n, |i, j| if i == j { d } else { 0.0 } - self.jac[(i, j)]);
            let lu = LU::new(w);
            stats.lu_decompositions += 1;
            if !lu.is_invertible() {
                self.lu = None;
                self.singular_in_row += 1;
                if self.singular_in_row >= MAX_SINGULAR {
                    return Err(StepError::SingularMatrix { t, h });
                }
                return Ok(Attempt::Rejected {
                    h_next: 0.5 * h,
                    why: Rejection::Singular,
                });
            }
            self.singular_in_row = 0;
            self.lu = Some(lu);
            self.lu_h = h;
        }
        let Some(lu) = &self.lu else {
            return Ok(Attempt::Rejected {
                h_next: 0.5 * h,
                why: Rejection::Singular,
            });
        };
        for s in 0..STAGES {
            // The stage's argument u and its derivative du.
            let ts = t + C[s] * h;
            if s == 0 {
                self.du.copy_from_slice(p.f);
            } else {
                if s <= 5 {
                    let a = &A[s - 1];
                    for i in 0..n {
                        let mut acc = p.y[i];
                        for (j, aj) in a.iter().enumerate().take(s) {
                            acc += aj * self.k[j][i];
                        }
                        self.u[i] = acc;
                    }
                } else {
                    for i in 0..n {
                        self.u[i] += self.k[s - 1][i];
                    }
                }
                sys.rhs(ts, &self.u, &mut self.du);
                if let Some(component) = first_non_finite(&self.du) {
                    // The stage may have overshot into where the model is
                    // undefined: retry smaller (the stepper reports it if
                    // the step size underflows).
                    return Ok(Attempt::Rejected {
                        h_next: 0.25 * h,
                        why: Rejection::NonFinite { component, t: ts },
                    });
                }
            }
            let c = if s == 0 { &[][..] } else { &CM[s - 1][..s] };
            for i in 0..n {
                let mut acc = self.du[i] + h * D[s] * self.dfdt[i];
                for (j, cj) in c.iter().enumerate() {
                    acc += cj / h * self.k[j][i];
                }
                self.rhs[i] = acc;
            }
            lu.solve_mut(&mut self.rhs);
            self.k[s].copy_from_slice(self.rhs.as_slice());
        }
        // y_new = u_8 + k_8; k_8 is the error estimate.
        let last = &self.k[STAGES - 1];
        for i in 0..n {
            out.y_new[i] = self.u[i] + last[i];
            self.scale[i] = p.atol[i] + p.rtol[i] * p.y[i].abs().max(out.y_new[i].abs());
        }
        let err = super::rms_scaled(last, &self.scale);
        if !err.is_finite() {
            if let Some(component) = first_non_finite(out.y_new) {
                return Ok(Attempt::Rejected {
                    h_next: 0.25 * h,
                    why: Rejection::NonFinite { component, t: p.t_new },
                });
            }
        }
        let err = if err.is_finite() { err } else { f64::INFINITY };
        let factor = if err == 0.0 {
            MAX_FACTOR
        } else {
            (SAFETY * err.powf(-1.0 / ORDER as f64)).clamp(MIN_FACTOR, MAX_FACTOR)
        };
        if err > 1.0 {
            self.rejected = true;
            return Ok(Attempt::Rejected {
                h_next: h * factor.min(1.0),
                why: Rejection::ErrorTest,
            });
        }
        // Gustafsson's predictive factor (Hairer's RODAS, `PRED`): after a
        // step whose error grew, grow less, so that the next step is not
        // rejected.
        let factor = match self.accepted {
            Some((h_acc, err_acc)) if err > 0.0 => {
                let predictive = (SAFETY * (h / h_acc) * (err_acc / (err * err)).powf(1.0 / ORDER as f64))
                    .clamp(MIN_FACTOR, MAX_FACTOR);
                factor.min(predictive)
            }
            _ => factor,
        };
        self.accepted = Some((h, err.max(1e-2)));
        let factor = if self.rejected { factor.min(1.0) } else { factor };
        self.rejected = false;
        for (r, q) in self.q.iter_mut().enumerate() {
            for i in 0..n {
                let mut acc = 0.0;
                for (s, hs) in H[r].iter().enumerate() {
                    acc += hs * self.k[s][i];
                }
                q[i] = acc;
            }
        }
        Ok(Attempt::Accepted {
            h_next: h * factor,
            fsal: false,
        })
    }

    /// `θ'·y0 + θ·(y1 + θ'·(q0 + θ·(q1 + θ·q2)))` in the five-vector form:
    /// `c2 = q0`, `c3 = q1 + q2`, `c4 = −q2`.
    fn dense(&mut self, _sys: &mut dyn System, s: &AcceptedStep<'_>, dense: &mut DenseOutput) {
        let q = &self.q;
        dense.build_quartic((s.t0, s.t1), (s.y0, s.y1), 4, |i| {
            [q[0][i], q[1][i] + q[2][i], -q[2][i]]
        });
    }

    fn estimate_step_at_restart(&self) -> bool {
        true
    }

    fn reset(&mut self) {
        self.jac_at = None;
        self.lu = None;
        self.rejected = false;
        self.accepted = None;
        self.singular_in_row = 0;
    }
}
