//! The Dormand–Prince stepper: one accepted step per call of either pair,
//! 5(4) (`dopri5.f`) or 8(5,3) (`dop853.f`), PI step-size control, FSAL,
//! lazily built dense output, and a restart after events. It knows nothing
//! of guards.
//!
//! Why not `ode_solvers::Dopri5`/`Dop853`: they integrate a whole interval
//! and expose no step-level API (their `solout` sees only step ends, and a
//! stale state in Dense mode), and with `DVector` they allocate in every
//! stage. The loop here works on slices and never allocates after
//! construction. `ode_solvers` still supplies the PI controller
//! (`controller::Controller`, Hairer's constants for each pair) and serves
//! as the independent check in tests and benches.

use crate::engine::dense::DenseOutput;
use crate::engine::norm::{initial_step, weighted_rms};
use crate::engine::options::{Method, OptionsError, StepControl};
use crate::engine::tableau::dop853;
use crate::engine::tableau::{A, C, E, ERROR_ORDER, STAGES};
use ode_solvers::controller::Controller;
use serde::Serialize;
use thiserror::Error;

/// Counters of the stepper.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct StepStats {
    /// Right-hand-side evaluations.
    pub rhs_evals: u64,
    /// Accepted steps.
    pub steps_accepted: u64,
    /// Rejected steps (error test failed or non-finite values).
    pub steps_rejected: u64,
}

/// Why the stepper cannot go on.
#[derive(Debug, Clone, PartialEq, Error, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum StepError {
    /// The step size fell below the resolution of the time axis.
    #[error("step size {h:e} underflows the time axis at t = {t}")]
    StepSizeTooSmall {
        /// Time reached.
        t: f64,
        /// The rejected step size.
        h: f64,
    },
    /// The right-hand side returned a non-finite value.
    #[error("non-finite derivative of component {component} at t = {t}")]
    NonFiniteDerivative {
        /// Time reached.
        t: f64,
        /// Index of the offending component.
        component: usize,
    },
    /// The state became non-finite.
    #[error("non-finite state component {component} at t = {t}")]
    NonFiniteState {
        /// Time reached.
        t: f64,
        /// Index of the offending component.
        component: usize,
    },
    /// The step limit was reached.
    #[error("step limit of {steps} steps reached at t = {t}")]
    StepLimit {
        /// Time reached.
        t: f64,
        /// Steps attempted.
        steps: u64,
    },
}

/// One accepted step `t_old → t_new`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Start of the step.
    pub t_old: f64,
    /// End of the step (equal to the requested stop time when clipped to it).
    pub t_new: f64,
}

/// A Dormand–Prince stepper ([`Method`]) with dense output, for states of
/// a fixed dimension.
pub struct Stepper {
    method: Method,
    /// Index of the stage at the new solution (the next step's stage 0).
    last: usize,
    dim: usize,
    rtol: Vec<f64>,
    atol: Vec<f64>,
    h_max: f64,
    h0: Option<f64>,
    max_steps: u64,
    controller: Controller<f64>,
    t: f64,
    y: Vec<f64>,
    /// Stage derivatives; `k[0] = f(t, y)` at the current point (FSAL).
    /// After an accepted step, `k[last]` is `f` at its start.
    k: Vec<Vec<f64>>,
    y_stage: Vec<f64>,
    /// After an accepted step: the state at the start of that step.
    y_prev: Vec<f64>,
    /// Proposed next step size; `None` until the first estimate.
    h: Option<f64>,
    dense: DenseOutput,
    dense_valid: bool,
    /// Whether `k[0]` is the derivative at the current point.
    fsal_valid: bool,
    last_step: Option<Step>,
    steps_attempted: u64,
    stats: StepStats,
}

impl Stepper {
    /// A stepper of `control.method` for states of dimension `dim`; `span`
    /// is the length of the run, the default `h_max`.
    pub fn new(dim: usize, control: &StepControl, span: f64) -> Result<Self, OptionsError> {
        control.validate(dim)?;
        let h_max = control
            .h_max
            .unwrap_or(f64::INFINITY)
            .min(span.abs().max(f64::MIN_POSITIVE));
        let method = control.method;
        let (controller, last, stages) = match method {
            // Hairer's constants: β = 0.04, α = 1/5 − 0.75·β, step ratio in
            // [0.2, 10], safety 0.9.
            Method::Dopri5 => (
                Controller::new(0.2 - 0.75 * 0.04, 0.04, 10.0, 0.2, h_max, 0.9, 1.0),
                STAGES - 1,
                STAGES,
            ),
            // dop853.f: α = 1/8, β = 0, step ratio in [0.333, 6], safety 0.9.
            Method::Dop853 => (
                Controller::new(1.0 / 8.0, 0.0, 6.0, 0.333, h_max, 0.9, 1.0),
                dop853::STAGES - 1,
                dop853::STAGES_DENSE,
            ),
        };
        Ok(Stepper {
            method,
            last,
            dim,
            rtol: control.rtol.expand(dim),
            atol: control.atol.expand(dim),
            h_max,
            h0: control.h0,
            max_steps: control.max_steps,
            controller,
            t: 0.0,
            y: vec![0.0; dim],
            k: (0..stages).map(|_| vec![0.0; dim]).collect(),
            y_stage: vec![0.0; dim],
            y_prev: vec![0.0; dim],
            h: None,
            dense: DenseOutput::new(dim),
            dense_valid: false,
            fsal_valid: false,
            last_step: None,
            steps_attempted: 0,
            stats: StepStats::default(),
        })
    }

    /// (Re)starts at `(t, y)`: [`Stepper::set_point`] then [`Stepper::resume`].
    pub fn restart<F>(&mut self, rhs: &mut F, t: f64, y: &[f64]) -> Result<(), StepError>
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        self.set_point(t, y);
        self.resume(rhs)
    }

    /// Moves to `(t, y)` without evaluating anything; the next step (or
    /// [`Stepper::resume`]) evaluates the derivative there.
    pub fn set_point(&mut self, t: f64, y: &[f64]) {
        self.t = t;
        self.y.copy_from_slice(y);
        self.forget_step();
    }

    /// The current state, for a jump to change in place; the next step (or
    /// [`Stepper::resume`]) re-evaluates the derivative. (The stepper is the
    /// one owner of the state: the simulator reads and resets it here.)
    pub fn y_mut(&mut self) -> &mut [f64] {
        self.forget_step();
        &mut self.y
    }

    /// Moves the current point back to `t` inside the last accepted step,
    /// on its dense output (at a located event); the next step (or
    /// [`Stepper::resume`]) re-evaluates the derivative.
    pub fn truncate<F>(&mut self, rhs: &mut F, t: f64)
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        if self.dense(rhs).is_some() {
            self.dense.eval(t, &mut self.y);
            self.t = t;
        }
        self.forget_step();
    }

    fn forget_step(&mut self) {
        self.dense_valid = false;
        self.last_step = None;
        self.fsal_valid = false;
    }

    /// Resumes at the current point: recomputes the derivative there (the
    /// FSAL value is stale after a jump) and keeps the proposed step size,
    /// so that a restart after an event does not begin with a tiny step. The
    /// first start estimates the step size (or takes `h0`).
    pub fn resume<F>(&mut self, rhs: &mut F) -> Result<(), StepError>
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        let t = self.t;
        if let Some(component) = first_non_finite(&self.y) {
            return Err(StepError::NonFiniteState { t, component });
        }
        rhs(t, &self.y, &mut self.k[0]);
        self.stats.rhs_evals += 1;
        if let Some(component) = first_non_finite(&self.k[0]) {
            return Err(StepError::NonFiniteDerivative { t, component });
        }
        if self.h.is_none() {
            let h = match self.h0 {
                Some(h0) => h0.min(self.h_max),
                None => {
                    let order = self.method_order();
                    let (k1, rest) = self.k.split_at_mut(1);
                    self.stats.rhs_evals += 1;
                    initial_step(
                        rhs,
                        t,
                        &self.y,
                        &k1[0],
                        &mut self.y_stage,
                        &mut rest[0],
                        &self.rtol,
                        &self.atol,
                        order,
                        self.h_max,
                    )
                }
            };
            self.h = Some(h);
        }
        self.dense_valid = false;
        self.last_step = None;
        self.fsal_valid = true;
        Ok(())
    }

    /// The Runge–Kutta pair.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The order Hairer's initial-step estimate assumes (`HINIT`'s `IORD`).
    fn method_order(&self) -> u32 {
        match self.method {
            Method::Dopri5 => ERROR_ORDER + 1,
            Method::Dop853 => dop853::ORDER,
        }
    }

    /// Current time.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Current state.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// Derivative at the current point.
    pub fn dy(&self) -> &[f64] {
        &self.k[0]
    }

    /// Proposed size of the next step.
    pub fn h(&self) -> Option<f64> {
        self.h
    }

    /// Caps the proposed size of the next step at `h` (> 0).
    pub fn limit_step(&mut self, h: f64) {
        if h > 0.0 {
            self.h = Some(self.h.map_or(h, |p| p.min(h)));
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> StepStats {
        self.stats
    }

    /// Takes one accepted step from the current time toward `t_stop`
    /// (`t_stop > t`), never past it; when the step is clipped to `t_stop` the
    /// new time equals `t_stop` bit for bit. Rejected attempts are retried
    /// inside. `restart` or `resume` must have been called first.
    pub fn step<F>(&mut self, rhs: &mut F, t_stop: f64) -> Result<Step, StepError>
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        if !self.fsal_valid {
            self.resume(rhs)?;
        }
        let mut h_prop = self.h.unwrap_or(1e-6).min(self.h_max);
        loop {
            let t = self.t;
            // The time axis at t resolves no finer (t_stop plays no part: a
            // far horizon must not forbid the steps near t0).
            let h_min = 16.0 * f64::EPSILON * t.abs();
            if h_prop < h_min || h_prop == 0.0 {
                return Err(StepError::StepSizeTooSmall { t, h: h_prop });
            }
            if self.steps_attempted >= self.max_steps {
                return Err(StepError::StepLimit {
                    t,
                    steps: self.steps_attempted,
                });
            }
            self.steps_attempted += 1;
            // Hairer's rule: stretch by up to 1 % rather than leave a sliver.
            let clipped = t + 1.01 * h_prop >= t_stop;
            let h = if clipped { t_stop - t } else { h_prop };
            let t_new = if clipped { t_stop } else { t + h };
            let err = self.attempt(rhs, t, h, t_new);
            if !err.is_finite() {
                // A non-finite stage is a property of the model there (a
                // square root of a negative number, a logarithm past its
                // domain), not of the step size: stop at once and say where,
                // rather than shrink the step until a limit hides the cause.
                if let Some(e) = self.non_finite_stage(t, h, t_new) {
                    return Err(e);
                }
            }
            let mut h_new = h;
            if err.is_finite() && self.controller.accept(err, h, &mut h_new) {
                if let Some(component) = first_non_finite(&self.y_stage) {
                    return Err(StepError::NonFiniteState { t: t_new, component });
                }
                self.stats.steps_accepted += 1;
                // y_stage holds y_new; keep the old state for the dense output.
                std::mem::swap(&mut self.y_prev, &mut self.y);
                std::mem::swap(&mut self.y, &mut self.y_stage);
                // FSAL: the last stage is the derivative at the new point.
                self.k.swap(0, self.last);
                self.t = t_new;
                // A step shortened to hit t_stop says nothing against the
                // longer step proposed before it: keep that proposal.
                let next = if clipped { h_new.max(h_prop) } else { h_new };
                self.h = Some(next.min(self.h_max));
                self.dense_valid = false;
                let step = Step { t_old: t, t_new };
                self.last_step = Some(step);
                return Ok(step);
            }
            self.stats.steps_rejected += 1;
            if !err.is_finite() {
                // Finite stages with an overflowing error norm: shrink hard.
                h_new = 0.1 * h;
            }
            h_prop = h_new;
            self.h = Some(h_new);
        }
    }

    /// The first non-finite stage derivative (at its stage time) or new
    /// state of the trial step `t → t_new` just attempted.
    fn non_finite_stage(&self, t: f64, h: f64, t_new: f64) -> Option<StepError> {
        for (s, k) in self.k.iter().enumerate().take(self.last + 1).skip(1) {
            if let Some(component) = first_non_finite(k) {
                let c = match self.method {
                    Method::Dopri5 => C[s],
                    Method::Dop853 => dop853::C[s],
                };
                let t_s = if s == self.last { t_new } else { t + c * h };
                return Some(StepError::NonFiniteDerivative { t: t_s, component });
            }
        }
        first_non_finite(&self.y_stage).map(|component| StepError::NonFiniteState { t: t_new, component })
    }

    /// Computes the stages after the first for a step of size `h` and
    /// returns the error norm; the new solution is left in `y_stage`.
    fn attempt<F>(&mut self, rhs: &mut F, t: f64, h: f64, t_new: f64) -> f64
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        match self.method {
            Method::Dopri5 => self.attempt5(rhs, t, h, t_new),
            Method::Dop853 => self.attempt8(rhs, t, h, t_new),
        }
    }

    /// Dormand–Prince 5(4): stages 2..7, the error `h·Σ e_s k_s`.
    #[allow(clippy::needless_range_loop)] // stage and component indices mirror the tableau
    fn attempt5<F>(&mut self, rhs: &mut F, t: f64, h: f64, t_new: f64) -> f64
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        // Each stage sum is one fused pass over the components with the
        // stage's coefficients fixed at compile time (the tableau's zeros
        // drop out), rather than one sweep per term.
        for s in 1..STAGES {
            let (done, todo) = self.k.split_at_mut(s);
            let (y, out) = (&self.y[..self.dim], &mut self.y_stage[..self.dim]);
            let k = |j: usize| &done[j][..];
            match s {
                1 => combine(y, h, [A[1][0]], [k(0)], out),
                2 => combine(y, h, [A[2][0], A[2][1]], [k(0), k(1)], out),
                3 => combine(y, h, [A[3][0], A[3][1], A[3][2]], [k(0), k(1), k(2)], out),
                4 => combine(
                    y,
                    h,
                    [A[4][0], A[4][1], A[4][2], A[4][3]],
                    [k(0), k(1), k(2), k(3)],
                    out,
                ),
                5 => combine(
                    y,
                    h,
                    [A[5][0], A[5][1], A[5][2], A[5][3], A[5][4]],
                    [k(0), k(1), k(2), k(3), k(4)],
                    out,
                ),
                // A[6][1] = 0.
                _ => combine(
                    y,
                    h,
                    [A[6][0], A[6][2], A[6][3], A[6][4], A[6][5]],
                    [k(0), k(2), k(3), k(4), k(5)],
                    out,
                ),
            }
            let ts = if s == STAGES - 1 { t_new } else { t + C[s] * h };
            rhs(ts, &self.y_stage, &mut todo[0]);
        }
        self.stats.rhs_evals += (STAGES - 1) as u64;
        // Error estimate h·Σ e_s k_s into y_prev (free until acceptance); E[1] = 0.
        let k = &self.k;
        let err = &mut self.y_prev[..self.dim];
        for i in 0..self.dim {
            err[i] = h
                * (E[0] * k[0][i] + E[2] * k[2][i] + E[3] * k[3][i] + E[4] * k[4][i] + E[5] * k[5][i] + E[6] * k[6][i]);
        }
        weighted_rms(&self.y_prev, &self.y, &self.y_stage, &self.rtol, &self.atol)
    }

    /// The states on the end tangents of the last accepted step
    /// `t0 → t1 = t0 + h`, a third of the step in from each end:
    /// `y0 + (h/3)·f(t0, y0)` at `t0 + h/3` into `near` and
    /// `y1 − (h/3)·f(t1, y1)` at `t1 − h/3` into `far`; returns those two
    /// times and the end state `y1`. A scalar function of `(t, y)` evaluated
    /// there and at the ends gives, to first order, the Bézier control
    /// points of its cubic Hermite interpolant on the step (exactly, for a
    /// guard linear in `(t, y)` along a flow that is a cubic in t). The
    /// event locator screens guards with them before it reads the dense
    /// output. `None` before the first step and right after a restart.
    pub fn end_tangents(&self, near: &mut [f64], far: &mut [f64]) -> Option<(f64, f64, &[f64])> {
        let step = self.last_step?;
        let third = (step.t_new - step.t_old) / 3.0;
        let n = self.dim;
        // After the swaps: k[last] is f(t0, y0), k[0] is f(t1, y1).
        let (y0, f0) = (&self.y_prev[..n], &self.k[self.last][..n]);
        let (y1, f1) = (&self.y[..n], &self.k[0][..n]);
        let (near, far) = (&mut near[..n], &mut far[..n]);
        for i in 0..n {
            near[i] = y0[i] + third * f0[i];
            far[i] = y1[i] - third * f1[i];
        }
        Some((step.t_old + third, step.t_new - third, y1))
    }

    /// The interpolant of the last accepted step, built on first use (steps
    /// whose dense output nobody reads cost nothing extra; for DOP853 the
    /// first use evaluates its three extra stages with `rhs`, which must be
    /// the flow of that step). `None` before the first step and right
    /// after a restart.
    pub fn dense<F>(&mut self, rhs: &mut F) -> Option<&DenseOutput>
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        let step = self.last_step?;
        if !self.dense_valid {
            match self.method {
                Method::Dopri5 => {
                    // After the swaps: k[STAGES-1] is the old k1, k[0] the new f.
                    let k = &self.k;
                    self.dense.build(
                        step.t_old,
                        step.t_new,
                        &self.y_prev,
                        &self.y,
                        [&k[STAGES - 1], &k[1], &k[2], &k[3], &k[4], &k[5], &k[0]],
                    );
                }
                Method::Dop853 => self.build_dense8(rhs, step),
            }
            self.dense_valid = true;
        }
        Some(&self.dense)
    }
}

impl Stepper {
    /// DOP853: stages 2..13 (the 13th at the new solution) and Hairer's
    /// error norm, which blends the fifth- and third-order estimates `e5`,
    /// `e3` (weighted by `atol + rtol·max(|y|, |y_new|)`):
    /// `|h|·‖e5‖² / sqrt((‖e5‖² + 0.01·‖e3‖²)·n)`.
    fn attempt8<F>(&mut self, rhs: &mut F, t: f64, h: f64, t_new: f64) -> f64
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        use dop853::{A, C, E3, E5};
        let n = self.dim;
        // One fused pass per stage with its row of coefficients fixed at
        // compile time, as for DP5.
        macro_rules! stage {
            ($($s:literal)*) => {$({
                let (done, todo) = self.k.split_at_mut($s);
                let a: [f64; $s] = std::array::from_fn(|j| A[$s][j]);
                let k: [&[f64]; $s] = std::array::from_fn(|j| &done[j][..]);
                combine(&self.y[..n], h, a, k, &mut self.y_stage[..n]);
                let ts = if $s == 12 { t_new } else { t + C[$s] * h };
                rhs(ts, &self.y_stage, &mut todo[0]);
            })*};
        }
        stage!(1 2 3 4 5 6 7 8 9 10 11 12);
        self.stats.rhs_evals += 12;
        let k: [&[f64]; 12] = std::array::from_fn(|s| &self.k[s][..n]);
        let (y, y_new, rtol, atol) = (&self.y[..n], &self.y_stage[..n], &self.rtol[..n], &self.atol[..n]);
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
        if sum5 == 0.0 && sum3 == 0.0 {
            return 0.0;
        }
        h.abs() * sum5 / ((sum5 + 0.01 * sum3) * n.max(1) as f64).sqrt()
    }

    /// DOP853's dense output of `step`: its three extra stages, then the
    /// seventh-order coefficients.
    #[allow(clippy::needless_range_loop)] // stage and component indices mirror the tableau
    fn build_dense8<F>(&mut self, rhs: &mut F, step: Step)
    where
        F: FnMut(f64, &[f64], &mut [f64]),
    {
        use dop853::{A, C, D, STAGES_DENSE};
        let h = step.t_new - step.t_old;
        let (n, last) = (self.dim, self.last);
        // Stage j of the step: after the FSAL swap stage 0 is in k[last] and
        // stage `last` (f at the new point) in k[0].
        let stage = |j: usize| {
            if j == 0 {
                last
            } else if j == last {
                0
            } else {
                j
            }
        };
        for s in last + 1..STAGES_DENSE {
            let (done, todo) = self.k.split_at_mut(s);
            for i in 0..n {
                let mut acc = 0.0;
                for (j, a) in A[s].iter().enumerate().take(s) {
                    acc += a * done[stage(j)][i];
                }
                self.y_stage[i] = self.y_prev[i] + h * acc;
            }
            rhs(step.t_old + C[s] * h, &self.y_stage, &mut todo[0]);
        }
        self.stats.rhs_evals += (STAGES_DENSE - last - 1) as u64;
        let k = &self.k;
        let tail = |r: usize, i: usize| {
            let mut acc = 0.0;
            for (s, d) in D[r].iter().enumerate() {
                acc += d * k[stage(s)][i];
            }
            h * acc
        };
        self.dense.build8(
            (step.t_old, step.t_new),
            (&self.y_prev, &self.y),
            (&k[last], &k[0]),
            tail,
        );
    }
}

/// `out = y + h·Σ_j a_j k_j` in one pass./// `out = y + h·Σ_j a_j k_j` in one pass.
#[inline(always)]
fn combine<const S: usize>(y: &[f64], h: f64, a: [f64; S], k: [&[f64]; S], out: &mut [f64]) {
    let n = out.len();
    let (y, k) = (&y[..n], k.map(|kj| &kj[..n]));
    for i in 0..n {
        let mut acc = 0.0;
        for j in 0..S {
            acc += a[j] * k[j][i];
        }
        out[i] = y[i] + h * acc;
    }
}

fn first_non_finite(v: &[f64]) -> Option<usize> {
    v.iter().position(|x| !x.is_finite())
}
