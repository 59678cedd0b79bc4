//! The stepper: one accepted step per call of any [`crate::method`],
//! with the state, the derivative at both ends of the step, lazily built
//! dense output, the step limits, and a restart after events. It knows
//! nothing of guards, and nothing of which method it runs.
//!
//! Why not `ode_solvers::Dopri5`/`Dop853`: they integrate a whole interval
//! and expose no step-level API (their `solout` sees only step ends, and a
//! stale state in Dense mode), and with `DVector` they allocate in every
//! stage. The loop here works on slices and never allocates after
//! construction (the implicit methods' factorizations excepted).
//! `ode_solvers` serves as the independent check in tests and benches (its
//! PI controller is ported in `method/controller.rs`).

use crate::dense::DenseOutput;
use crate::method::{AcceptedStep, Attempt, Counted, Rejection, StepMethod, System, TrialOut, TrialPoint};
use crate::norm::initial_step;
use crate::options::{Method, OptionsError, StepControl};

pub use crate::step::{StepError, StepStats};

/// The span `t_old → t_new` of one accepted step (a [`crate::Step`] of a
/// simulation is a flow step, a jump instant or the stop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSpan {
    /// Start of the step.
    pub t_old: f64,
    /// End of the step (equal to the requested stop time when clipped to it).
    pub t_new: f64,
}

/// A stepper of one [`Method`] with dense output, for states of a fixed
/// dimension.
pub struct Stepper {
    method: Method,
    scheme: Box<dyn StepMethod>,
    dim: usize,
    rtol: Vec<f64>,
    atol: Vec<f64>,
    h_max: f64,
    /// A further bound on the step of the current flow (a mode's guards'
    /// time scales); infinite when none.
    h_cap: f64,
    h0: Option<f64>,
    max_steps: u64,
    t: f64,
    /// The state and `f(t, y)` at the current point.
    y: Vec<f64>,
    f: Vec<f64>,
    /// After an accepted step: the state and derivative at its start.
    y_prev: Vec<f64>,
    f_prev: Vec<f64>,
    /// A trial step's result (and scratch for the initial-step estimate).
    y_new: Vec<f64>,
    f_new: Vec<f64>,
    /// Proposed next step size; `None` until the first estimate.
    h: Option<f64>,
    dense: DenseOutput,
    dense_valid: bool,
    /// Whether `f` is the derivative at the current point.
    fsal_valid: bool,
    last_step: Option<StepSpan>,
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
        let v = || vec![0.0; dim];
        Ok(Stepper {
            method: control.method,
            scheme: control.method.build(dim, control, h_max),
            dim,
            rtol: control.rtol.expand(dim),
            atol: control.atol.expand(dim),
            h_max,
            h_cap: f64::INFINITY,
            h0: control.h0,
            max_steps: control.max_steps,
            t: 0.0,
            y: v(),
            f: v(),
            y_prev: v(),
            f_prev: v(),
            y_new: v(),
            f_new: v(),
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
    pub fn restart<S: System + ?Sized>(&mut self, sys: &mut S, t: f64, y: &[f64]) -> Result<(), StepError> {
        self.set_point(t, y);
        self.resume(sys)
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
    pub fn truncate<S: System + ?Sized>(&mut self, sys: &mut S, t: f64) {
        if self.dense(sys).is_some() {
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
    /// FSAL value is stale after a jump), makes the method forget the old
    /// flow (an implicit method's Jacobian and factorizations), and keeps
    /// the proposed step size, so that a restart after an event does not
    /// begin with a tiny step. The first start estimates the step size (or
    /// takes `h0`).
    pub fn resume<S: System + ?Sized>(&mut self, sys: &mut S) -> Result<(), StepError> {
        let t = self.t;
        if let Some(component) = first_non_finite(&self.y) {
            return Err(StepError::NonFiniteState { t, component });
        }
        sys.rhs(t, &self.y, &mut self.f);
        self.stats.rhs_evals += 1;
        if let Some(component) = first_non_finite(&self.f) {
            return Err(StepError::NonFiniteDerivative { t, component });
        }
        self.scheme.reset();
        let estimate = match (self.h, self.h0) {
            (None, Some(h0)) => Some(h0.min(self.h_max())),
            (None, None) => Some(f64::INFINITY),
            (Some(_), _) if self.scheme.estimate_step_at_restart() => Some(f64::INFINITY),
            (Some(_), _) => None,
        };
        if let Some(given) = estimate {
            let h = if given.is_finite() {
                given
            } else {
                self.stats.rhs_evals += 1;
                let h_max = self.h_max();
                initial_step(
                    &mut |t: f64, y: &[f64], dy: &mut [f64]| sys.rhs(t, y, dy),
                    t,
                    &self.y,
                    &self.f,
                    &mut self.y_new,
                    &mut self.f_new,
                    &self.rtol,
                    &self.atol,
                    self.scheme.order(),
                    h_max,
                )
            };
            // At a restart, the smaller of the kept size and the estimate.
            self.h = Some(self.h.map_or(h, |kept| kept.min(h)));
        }
        self.dense_valid = false;
        self.last_step = None;
        self.fsal_valid = true;
        Ok(())
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.method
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
        &self.f
    }

    /// Proposed size of the next step.
    pub fn h(&self) -> Option<f64> {
        self.h
    }

    /// The longest step allowed now: the options' `h_max` and the current
    /// flow's cap.
    fn h_max(&self) -> f64 {
        self.h_max.min(self.h_cap)
    }

    /// Bounds every step of the current flow by `h` (`None`: no bound
    /// beyond `h_max`), until the next call.
    pub fn cap_steps(&mut self, h: Option<f64>) {
        self.h_cap = h.filter(|h| *h > 0.0).unwrap_or(f64::INFINITY);
        if let Some(p) = self.h {
            self.h = Some(p.min(self.h_max()));
        }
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
    pub fn step<S: System + ?Sized>(&mut self, sys: &mut S, t_stop: f64) -> Result<StepSpan, StepError> {
        if !self.fsal_valid {
            self.resume(sys)?;
        }
        let mut h_prop = self
            .h
            .unwrap_or_else(|| 1e-6f64.max(1024.0 * f64::EPSILON * self.t.abs()))
            .min(self.h_max());
        let mut why = Rejection::ErrorTest;
        let mut sys = Counted {
            inner: sys,
            rhs_evals: 0,
        };
        let result = loop {
            let t = self.t;
            // The time axis at t resolves no finer (t_stop plays no part: a
            // far horizon must not forbid the steps near t0).
            let h_min = 16.0 * f64::EPSILON * t.abs();
            if h_prop < h_min || h_prop == 0.0 {
                break Err(underflow(why, t, h_prop));
            }
            if self.steps_attempted >= self.max_steps {
                break Err(StepError::StepLimit {
                    t,
                    steps: self.steps_attempted,
                });
            }
            self.steps_attempted += 1;
            // Hairer's rule: stretch by up to 1 % rather than leave a sliver.
            let clipped = t + 1.01 * h_prop >= t_stop;
            let h = if clipped { t_stop - t } else { h_prop };
            let t_new = if clipped { t_stop } else { t + h };
            let point = TrialPoint {
                t,
                h,
                t_new,
                y: &self.y,
                f: &self.f,
                rtol: &self.rtol,
                atol: &self.atol,
            };
            let out = TrialOut {
                y_new: &mut self.y_new,
                f_new: &mut self.f_new,
            };
            let attempt = match self.scheme.attempt(&mut sys, &point, out, &mut self.stats) {
                Ok(a) => a,
                Err(e) => break Err(e),
            };
            match attempt {
                Attempt::Accepted { h_next, fsal } => {
                    if let Some(component) = first_non_finite(&self.y_new) {
                        break Err(StepError::NonFiniteState { t: t_new, component });
                    }
                    if !fsal {
                        sys.rhs(t_new, &self.y_new, &mut self.f_new);
                        if let Some(component) = first_non_finite(&self.f_new) {
                            break Err(StepError::NonFiniteDerivative { t: t_new, component });
                        }
                    }
                    self.stats.steps_accepted += 1;
                    std::mem::swap(&mut self.y_prev, &mut self.y);
                    std::mem::swap(&mut self.y, &mut self.y_new);
                    std::mem::swap(&mut self.f_prev, &mut self.f);
                    std::mem::swap(&mut self.f, &mut self.f_new);
                    self.t = t_new;
                    // A step shortened to hit t_stop says nothing against the
                    // longer step proposed before it: keep that proposal.
                    let next = if clipped { h_next.max(h_prop) } else { h_next };
                    self.h = Some(next.min(self.h_max()));
                    self.dense_valid = false;
                    let step = StepSpan { t_old: t, t_new };
                    self.last_step = Some(step);
                    break Ok(step);
                }
                Attempt::Rejected { h_next, why: w } => {
                    self.stats.steps_rejected += 1;
                    why = w;
                    h_prop = h_next;
                    self.h = Some(h_next);
                }
            }
        };
        self.stats.rhs_evals += sys.rhs_evals;
        result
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
        let (y0, f0) = (&self.y_prev[..n], &self.f_prev[..n]);
        let (y1, f1) = (&self.y[..n], &self.f[..n]);
        let (near, far) = (&mut near[..n], &mut far[..n]);
        for i in 0..n {
            near[i] = y0[i] + third * f0[i];
            far[i] = y1[i] - third * f1[i];
        }
        Some((step.t_old + third, step.t_new - third, y1))
    }

    /// The interpolant of the last accepted step, built on first use (steps
    /// whose dense output nobody reads cost nothing extra; for DOP853 the
    /// first use evaluates its three extra stages with `sys`, which must be
    /// the flow of that step). `None` before the first step and right
    /// after a restart.
    pub fn dense<S: System + ?Sized>(&mut self, sys: &mut S) -> Option<&DenseOutput> {
        let step = self.last_step?;
        if !self.dense_valid {
            let mut sys = Counted {
                inner: sys,
                rhs_evals: 0,
            };
            let accepted = AcceptedStep {
                t0: step.t_old,
                t1: step.t_new,
                y0: &self.y_prev,
                y1: &self.y,
                f0: &self.f_prev,
                f1: &self.f,
            };
            self.scheme.dense(&mut sys, &accepted, &mut self.dense);
            self.stats.rhs_evals += sys.rhs_evals;
            self.dense_valid = true;
        }
        Some(&self.dense)
    }
}

/// The error for a step size that underflowed after rejections of kind `why`.
fn underflow(why: Rejection, t: f64, h: f64) -> StepError {
    match why {
        Rejection::ErrorTest => StepError::StepSizeTooSmall { t, h },
        Rejection::Newton => StepError::NewtonFailure { t, h },
        Rejection::Singular => StepError::SingularMatrix { t, h },
        Rejection::NonFinite { component, t } => StepError::NonFiniteDerivative { t, component },
    }
}

fn first_non_finite(v: &[f64]) -> Option<usize> {
    v.iter().position(|x| !x.is_finite())
}
