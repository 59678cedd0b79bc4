//! Dormand–Prince 8(5,3) (`dop853.f`): 12 stages per step, the 13th at the
//! new point (FSAL), Hairer's blended error norm and his seventh-order dense
//! output (three more stages, evaluated only for steps whose dense output is
//! read).

// Stage, component and coefficient indices mirror the formulas.
#![allow(clippy::needless_range_loop)]

use super::controller::PiController;
use super::{combine, explicit_verdict, AcceptedStep, Attempt, StepMethod, System, TrialOut, TrialPoint};
use crate::dense::DenseOutput;
use crate::step::{StepError, StepStats};
use crate::tableau::dop853::{A, C, D, E3, E5, ORDER, STAGES, STAGES_DENSE};

/// Index of the stage at the new solution.
const LAST: usize = STAGES - 1;

/// DOP853 with its dense output; Hairer's PI controller (a port of `ode_solvers`') with
/// `dop853.f`'s constants (α = 1/8, β = 0, step ratio in [0.333, 6],
/// safety 0.9).
pub struct Dop853 {
    /// Stages 1..11 and the dense stages 13..15 (`k[0]` and `k[12]` are
    /// unused: the stepper holds `f` at both ends).
    k: Vec<Vec<f64>>,
    y_stage: Vec<f64>,
    controller: PiController,
}

impl Dop853 {
    /// A DOP853 method for states of dimension `dim`, with steps of at most `h_max`.
    pub fn new(dim: usize, h_max: f64) -> Self {
        Dop853 {
            k: (0..STAGES_DENSE)
                .map(|s| {
                    if s == 0 || s == LAST {
                        Vec::new()
                    } else {
                        vec![0.0; dim]
                    }
                })
                .collect(),
            y_stage: vec![0.0; dim],
            controller: PiController::new(1.0 / 8.0, 0.0, 6.0, 0.333, h_max, 0.9),
        }
    }
}

/// Stage `j` of a step whose ends have the derivatives `f0`, `f1`.
#[inline(always)]
fn stage<'a>(k: &'a [Vec<f64>], f0: &'a [f64], f1: &'a [f64], j: usize) -> &'a [f64] {
    match j {
        0 => f0,
        LAST => f1,
        _ => &k[j],
    }
}

impl StepMethod for Dop853 {
    fn name(&self) -> &'static str {
        "dop853"
    }

    fn order(&self) -> u32 {
        ORDER
    }

    /// Stages 2..13 and Hairer's error norm, which blends the fifth- and
    /// third-order estimates `e5`, `e3` (weighted by
    /// `atol + rtol·max(|y|, |y_new|)`): `|h|·‖e5‖² / sqrt((‖e5‖² + 0.01·‖e3‖²)·n)`.
    fn attempt(
        &mut self,
        sys: &mut dyn System,
        p: &TrialPoint<'_>,
        out: TrialOut<'_>,
        _stats: &mut StepStats,
    ) -> Result<Attempt, StepError> {
        let (t, h, n) = (p.t, p.h, p.y.len());
        let (y, f0) = (&p.y[..n], &p.f[..n]);
        // One fused pass per stage with its row of coefficients fixed at
        // compile time, as for DP5.
        macro_rules! stage {
            ($($s:literal)*) => {$({
                let (done, todo) = self.k.split_at_mut($s);
                let a: [f64; $s] = std::array::from_fn(|j| A[$s][j]);
                let k: [&[f64]; $s] = std::array::from_fn(|j| if j == 0 { f0 } else { &done[j][..] });
                if $s == LAST {
                    combine(y, h, a, k, &mut out.y_new[..n]);
                    sys.rhs(p.t_new, out.y_new, out.f_new);
                } else {
                    combine(y, h, a, k, &mut self.y_stage[..n]);
                    sys.rhs(t + C[$s] * h, &self.y_stage, &mut todo[0]);
                }
            })*};
        }
        stage!(1 2 3 4 5 6 7 8 9 10 11 12);
        let k: [&[f64]; 12] = std::array::from_fn(|s| if s == 0 { f0 } else { &self.k[s][..n] });
        let (y_new, rtol, atol) = (&out.y_new[..n], &p.rtol[..n], &p.atol[..n]);
        let (mut sum5, mut sum3) = (0.0, 0.0);
        for i in 0..n {
            let (mut e5, mut e3) = (0.0, 0.0);
            for s in 0..12 {
                e5 += E5[s] * k[s][i];
                e3 += E3[s] * k[s][i];
            }
            let sc = atol[i] + rtol[i] * y[i].abs().max(y_new[i].abs());
            sum5 += (e5 / sc) * (e5 / sc);
            sum3 += (e3 / sc) * (e3 / sc);
        }
        let err = if sum5 == 0.0 && sum3 == 0.0 {
            0.0
        } else {
            h.abs() * sum5 / ((sum5 + 0.01 * sum3) * n.max(1) as f64).sqrt()
        };
        let stages = (1..LAST).map(|s| (t + C[s] * h, &self.k[s][..]));
        explicit_verdict(err, p, &out, stages, &mut self.controller)
    }

    /// The three extra stages, then the seventh-order coefficients.
    #[allow(clippy::needless_range_loop)] // stage and component indices mirror the tableau
    fn dense(&mut self, sys: &mut dyn System, st: &AcceptedStep<'_>, dense: &mut DenseOutput) {
        let h = st.t1 - st.t0;
        let n = st.y0.len();
        for s in LAST + 1..STAGES_DENSE {
            let (done, todo) = self.k.split_at_mut(s);
            for i in 0..n {
                let mut acc = 0.0;
                for (j, a) in A[s].iter().enumerate().take(s) {
                    acc += a * stage(done, st.f0, st.f1, j)[i];
                }
                self.y_stage[i] = st.y0[i] + h * acc;
            }
            sys.rhs(st.t0 + C[s] * h, &self.y_stage, &mut todo[0]);
        }
        let k = &self.k;
        let tail = |r: usize, i: usize| {
            let mut acc = 0.0;
            for (s, d) in D[r].iter().enumerate() {
                acc += d * stage(k, st.f0, st.f1, s)[i];
            }
            h * acc
        };
        dense.build8((st.t0, st.t1), (st.y0, st.y1), (st.f0, st.f1), tail);
    }
}
