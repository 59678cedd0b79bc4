//! Dormand–Prince 5(4) (`dopri5.f`): 7 stages with FSAL, Hairer's PI
//! controller, his fourth-order dense output, and his stiffness test.

// Stage, component and coefficient indices mirror the formulas.
#![allow(clippy::needless_range_loop)]

use super::controller::PiController;
use super::{combine, explicit_verdict, AcceptedStep, Attempt, StepMethod, System, TrialOut, TrialPoint};
use crate::dense::DenseOutput;
use crate::norm::weighted_rms;
use crate::step::{StepError, StepStats};
use crate::tableau::{A, C, E, ERROR_ORDER, STAGES};

/// Dormand–Prince 5(4) with Hairer's dense output. The PI controller is
/// Hairer's (a port of `ode_solvers`'; his constants: β = 0.04, α = 1/5 − 0.75·β, step
/// ratio in [0.2, 10], safety 0.9).
pub struct Dopri5 {
    /// Stages 2..6 (`k[s − 1]` is stage `s`); stage 1 is `f(t, y)` and
    /// stage 7 is `f(t_new, y_new)`, both held by the stepper.
    k: [Vec<f64>; STAGES - 2],
    /// The argument of the last stage evaluated before the new point (stage
    /// 6), kept for the stiffness test.
    y_stage: Vec<f64>,
    err: Vec<f64>,
    controller: PiController,
}

impl Dopri5 {
    /// A DP5 method for states of dimension `dim`, with steps of at most `h_max`.
    pub fn new(dim: usize, h_max: f64) -> Self {
        Dopri5 {
            k: std::array::from_fn(|_| vec![0.0; dim]),
            y_stage: vec![0.0; dim],
            err: vec![0.0; dim],
            controller: Self::controller(h_max),
        }
    }

    fn controller(h_max: f64) -> PiController {
        PiController::new(0.2 - 0.75 * 0.04, 0.04, 10.0, 0.2, h_max, 0.9)
    }

    /// Hairer's estimate of `h·|λ|` for the step just accepted (`dopri5.f`):
    /// `h·‖f(y_new) − k6‖ / ‖y_new − y6‖` with `y6` the sixth stage's
    /// argument. Above 3.25 the step is at DP5's stability boundary.
    pub fn stiffness(&self, h: f64, y_new: &[f64], f_new: &[f64]) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        let k6 = &self.k[STAGES - 3];
        for i in 0..y_new.len() {
            num += (f_new[i] - k6[i]).powi(2);
            den += (y_new[i] - self.y_stage[i]).powi(2);
        }
        if den > 0.0 {
            h.abs() * (num / den).sqrt()
        } else {
            0.0
        }
    }
}

impl StepMethod for Dopri5 {
    fn name(&self) -> &'static str {
        "dopri5"
    }

    fn order(&self) -> u32 {
        ERROR_ORDER + 1
    }

    #[allow(clippy::needless_range_loop)] // stage and component indices mirror the tableau
    fn attempt(
        &mut self,
        sys: &mut dyn System,
        p: &TrialPoint<'_>,
        out: TrialOut<'_>,
        _stats: &mut StepStats,
    ) -> Result<Attempt, StepError> {
        let (t, h, n) = (p.t, p.h, p.y.len());
        let y = &p.y[..n];
        let f0 = &p.f[..n];
        // One fused pass per stage with its row of coefficients fixed at
        // compile time.
        for s in 1..STAGES {
            let (done, todo) = self.k.split_at_mut(s - 1);
            let k = |j: usize| if j == 0 { f0 } else { &done[j - 1][..] };
            let arg: &mut [f64] = if s == STAGES - 1 {
                &mut out.y_new[..n]
            } else {
                &mut self.y_stage[..n]
            };
            match s {
                1 => combine(y, h, [A[1][0]], [k(0)], arg),
                2 => combine(y, h, [A[2][0], A[2][1]], [k(0), k(1)], arg),
                3 => combine(y, h, [A[3][0], A[3][1], A[3][2]], [k(0), k(1), k(2)], arg),
                4 => combine(
                    y,
                    h,
                    [A[4][0], A[4][1], A[4][2], A[4][3]],
                    [k(0), k(1), k(2), k(3)],
                    arg,
                ),
                5 => combine(
                    y,
                    h,
                    [A[5][0], A[5][1], A[5][2], A[5][3], A[5][4]],
                    [k(0), k(1), k(2), k(3), k(4)],
                    arg,
                ),
                // A[6][1] = 0.
                _ => combine(
                    y,
                    h,
                    [A[6][0], A[6][2], A[6][3], A[6][4], A[6][5]],
                    [k(0), k(2), k(3), k(4), k(5)],
                    arg,
                ),
            }
            if s == STAGES - 1 {
                sys.rhs(p.t_new, out.y_new, out.f_new);
            } else {
                sys.rhs(t + C[s] * h, &self.y_stage, &mut todo[0]);
            }
        }
        // Error estimate h·Σ e_s k_s; E[1] = 0.
        let k = &self.k;
        let f7 = &out.f_new[..n];
        for i in 0..n {
            self.err[i] =
                h * (E[0] * f0[i] + E[2] * k[1][i] + E[3] * k[2][i] + E[4] * k[3][i] + E[5] * k[4][i] + E[6] * f7[i]);
        }
        let err = weighted_rms(&self.err, y, out.y_new, p.rtol, p.atol);
        let stages = (1..STAGES - 1).map(|s| (t + C[s] * h, &self.k[s - 1][..]));
        explicit_verdict(err, p, &out, stages, &mut self.controller)
    }

    fn dense(&mut self, _sys: &mut dyn System, s: &AcceptedStep<'_>, dense: &mut DenseOutput) {
        let k = &self.k;
        dense.build(s.t0, s.t1, s.y0, s.y1, [s.f0, &k[0], &k[1], &k[2], &k[3], &k[4], s.f1]);
    }
}
