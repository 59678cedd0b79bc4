//! Integration methods as types. Each implements [`StepMethod`]: one trial
//! step with its own error estimate and step-size proposal, and the dense
//! output of an accepted step. The [`crate::stepper::Stepper`] owns
//! the state and the loop around them (step limits, clipping to a stop time,
//! the derivative at the new point, counters); the event locator reads any
//! method's dense output through [`crate::dense::DenseOutput`]. No
//! other layer knows which method runs: [`crate::options::Method`]
//! names them in option files and [`Method::build`](crate::options::Method::build)
//! is the one table from names to types (SciPy's `METHODS`).
//!
//! Explicit: [`Dopri5`], [`Dop853`]. Implicit (for stiff flows, with
//! Jacobians from the model or by finite differences): [`Radau5`],
//! [`Rodas5p`]. [`Auto`] switches between DP5 and Radau IIA as the flow
//! turns stiff and back.

mod auto;
mod controller;
mod dop853;
mod dopri5;
pub mod jacobian;
mod radau5;
mod rodas5p;

pub use auto::Auto;
pub use dop853::Dop853;
pub use dopri5::Dopri5;
pub use radau5::Radau5;
pub use rodas5p::Rodas5p;

use crate::dense::DenseOutput;
use crate::step::{StepError, StepStats};
use nalgebra::DMatrix;

/// The continuous system a method integrates: the flow `f(t, y)` and,
/// optionally, its Jacobian `∂f/∂y`.
pub trait System {
    /// Writes `f(t, y)` into `dy`.
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]);

    /// Writes `∂f/∂y` at `(t, y)` into `jac` (entry `(i, j)` is
    /// `∂f_i/∂y_j`; the matrix arrives zeroed) and returns true, or returns
    /// false when the system has no analytic Jacobian (the implicit methods
    /// then use finite differences). Default: false.
    fn jacobian(&mut self, t: f64, y: &[f64], jac: &mut DMatrix<f64>) -> bool {
        let _ = (t, y, jac);
        false
    }

    /// Whether `f` does not depend on `t` (Rosenbrock methods then skip
    /// `∂f/∂t`, one evaluation per step). Default: false.
    fn autonomous(&self) -> bool {
        false
    }
}

impl<F: FnMut(f64, &[f64], &mut [f64])> System for F {
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        self(t, y, dy)
    }
}

/// A system whose right-hand-side evaluations are counted (the engine counts
/// around the model; methods never count their own evaluations).
pub(crate) struct Counted<'a, S: System + ?Sized> {
    pub inner: &'a mut S,
    pub rhs_evals: u64,
}

impl<S: System + ?Sized> System for Counted<'_, S> {
    #[inline]
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.rhs_evals += 1;
        self.inner.rhs(t, y, dy)
    }

    fn jacobian(&mut self, t: f64, y: &[f64], jac: &mut DMatrix<f64>) -> bool {
        self.inner.jacobian(t, y, jac)
    }

    fn autonomous(&self) -> bool {
        self.inner.autonomous()
    }
}

/// The point a trial step starts from and the step tried.
pub struct TrialPoint<'a> {
    /// Start time.
    pub t: f64,
    /// Step size (`t_new − t`, up to rounding).
    pub h: f64,
    /// End time, exactly the stop time when the step is clipped to it.
    pub t_new: f64,
    /// State at `t`.
    pub y: &'a [f64],
    /// `f(t, y)`.
    pub f: &'a [f64],
    /// Relative tolerances, one per component.
    pub rtol: &'a [f64],
    /// Absolute tolerances, one per component.
    pub atol: &'a [f64],
}

/// Where a trial step writes its result.
pub struct TrialOut<'a> {
    /// The new state.
    pub y_new: &'a mut [f64],
    /// `f(t_new, y_new)`, for methods whose last stage is it (FSAL).
    pub f_new: &'a mut [f64],
}

/// One accepted step, as its dense output sees it.
pub struct AcceptedStep<'a> {
    /// Start and end time.
    pub t0: f64,
    /// End time.
    pub t1: f64,
    /// States at the ends.
    pub y0: &'a [f64],
    /// State at `t1`.
    pub y1: &'a [f64],
    /// Derivatives at the ends.
    pub f0: &'a [f64],
    /// `f(t1, y1)`.
    pub f1: &'a [f64],
}

/// Why a trial step was rejected; it decides the error when the step size
/// underflows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rejection {
    /// The local error test failed.
    ErrorTest,
    /// Newton's iteration diverged or converged too slowly.
    Newton,
    /// The iteration matrix was singular.
    Singular,
    /// A stage derivative was not finite (component, stage time); an
    /// implicit method retries smaller, as its stage may have overshot.
    NonFinite {
        /// Index of the component.
        component: usize,
        /// Time of the stage.
        t: f64,
    },
}

/// The result of one trial step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Attempt {
    /// Accepted; the next step size the method proposes, and whether
    /// `f_new` already holds `f(t_new, y_new)`.
    Accepted {
        /// Proposed next step size.
        h_next: f64,
        /// `f_new` was written.
        fsal: bool,
    },
    /// Rejected; the step size to retry with.
    Rejected {
        /// Step size for the retry.
        h_next: f64,
        /// Why.
        why: Rejection,
    },
}

/// An integration method: one trial step at a time, its error estimate and
/// step-size proposal, and the dense output of the accepted step. The
/// method may keep state between steps (a Jacobian, its factorization, the
/// controller's memory); [`StepMethod::reset`] drops it when the flow
/// restarts after a jump.
pub trait StepMethod: Send {
    /// The name used in option files and statistics.
    fn name(&self) -> &'static str;

    /// The order Hairer's initial-step estimate assumes.
    fn order(&self) -> u32;

    /// Tries the step `p.t → p.t_new`. Right-hand-side evaluations go
    /// through `sys` (counted by the caller); the method counts Jacobians,
    /// factorizations and Newton iterations in `stats`.
    fn attempt(
        &mut self,
        sys: &mut dyn System,
        p: &TrialPoint<'_>,
        out: TrialOut<'_>,
        stats: &mut StepStats,
    ) -> Result<Attempt, StepError>;

    /// Fills `dense` with the interpolant of the step just accepted
    /// (called at most once per accepted step, before the next attempt; an
    /// explicit method may evaluate extra stages with `sys`).
    fn dense(&mut self, sys: &mut dyn System, step: &AcceptedStep<'_>, dense: &mut DenseOutput);

    /// Whether a restart (after a jump) should also take Hairer's
    /// initial-step estimate for the new flow, and start with the smaller of
    /// it and the step size kept from before the jump. Implicit methods say
    /// yes: a jump that starts a fast transient (a dose, a switch) would
    /// otherwise cost a cascade of rejected steps down from the old size.
    /// Default: no (the explicit methods keep the old size, which their
    /// error estimate corrects in one rejection).
    fn estimate_step_at_restart(&self) -> bool {
        false
    }

    /// Forgets everything tied to the flow before a restart (after a jump,
    /// the state or the flow itself changed): Jacobians, factorizations,
    /// extrapolations, step-size history. Default: nothing to forget.
    fn reset(&mut self) {}
}

/// `out = y + h·Σ_j a_j k_j` in one pass, with the coefficients fixed at
/// compile time (the tableau's zeros drop out).
#[inline(always)]
pub(crate) fn combine<const S: usize>(y: &[f64], h: f64, a: [f64; S], k: [&[f64]; S], out: &mut [f64]) {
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

/// The verdict on an explicit trial step `p` whose error norm is `err`: a
/// non-finite stage (`stages` gives each interior stage's time and
/// derivative) is a property of the model there — a square root of a
/// negative number — not of the step size, so the run stops saying where;
/// finite stages with an overflowing norm shrink the step tenfold; otherwise
/// the PI controller decides.
pub(crate) fn explicit_verdict<'a>(
    err: f64,
    p: &TrialPoint<'_>,
    out: &TrialOut<'_>,
    mut stages: impl Iterator<Item = (f64, &'a [f64])>,
    controller: &mut controller::PiController,
) -> Result<Attempt, StepError> {
    if !err.is_finite() {
        if let Some((t, component)) = stages.find_map(|(t, k)| first_non_finite(k).map(|c| (t, c))) {
            return Err(StepError::NonFiniteDerivative { t, component });
        }
        if let Some(component) = first_non_finite(out.f_new) {
            return Err(StepError::NonFiniteDerivative { t: p.t_new, component });
        }
        if let Some(component) = first_non_finite(out.y_new) {
            return Err(StepError::NonFiniteState { t: p.t_new, component });
        }
        return Ok(Attempt::Rejected {
            h_next: 0.1 * p.h,
            why: Rejection::ErrorTest,
        });
    }
    let mut h_new = p.h;
    if controller.accept(err, p.h, &mut h_new) {
        Ok(Attempt::Accepted {
            h_next: h_new,
            fsal: true,
        })
    } else {
        Ok(Attempt::Rejected {
            h_next: h_new,
            why: Rejection::ErrorTest,
        })
    }
}

/// The first non-finite entry.
pub(crate) fn first_non_finite(v: &[f64]) -> Option<usize> {
    v.iter().position(|x| !x.is_finite())
}

/// The weighted RMS norm of `e` with the scale `atol + rtol·|y|`.
pub(crate) fn rms_scaled(e: &[f64], scale: &[f64]) -> f64 {
    let mut sum = 0.0;
    for (e, s) in e.iter().zip(scale) {
        let q = e / s;
        sum += q * q;
    }
    (sum / e.len().max(1) as f64).sqrt()
}
