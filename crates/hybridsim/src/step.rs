//! What one step reports, shared by the methods and the stepper (so that
//! neither imports the other for it): its counters and its errors.

use thiserror::Error;

/// Counters of the stepper and its method.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct StepStats {
    /// Right-hand-side evaluations, those of finite-difference Jacobians
    /// included.
    pub rhs_evals: u64,
    /// Accepted steps.
    pub steps_accepted: u64,
    /// Rejected steps (error test, Newton failure, singular matrix).
    pub steps_rejected: u64,
    /// Jacobian evaluations (analytic or by finite differences).
    pub jac_evals: u64,
    /// The right-hand-side evaluations spent on finite-difference Jacobians
    /// and on `∂f/∂t` (part of `rhs_evals`).
    pub jac_rhs_evals: u64,
    /// LU factorizations (Radau IIA counts its real and its complex one).
    pub lu_decompositions: u64,
    /// Newton iterations (Radau IIA).
    pub newton_iterations: u64,
    /// Steps whose Newton iteration did not converge.
    pub newton_failures: u64,
    /// Accepted steps taken by the implicit method of `auto`.
    pub implicit_steps: u64,
    /// Switches of `auto` between its methods.
    pub method_switches: u64,
}

/// Why the stepper cannot go on.
#[derive(Debug, Clone, PartialEq, Error)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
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
    /// Newton's iteration of an implicit method failed even at the smallest
    /// step the time axis resolves.
    #[error("Newton iteration does not converge at t = {t} even with step size {h:e}")]
    NewtonFailure {
        /// Time reached.
        t: f64,
        /// The last step size tried.
        h: f64,
    },
    /// The iteration matrix `I/(hγ) − J` stayed singular as the step shrank.
    #[error("singular iteration matrix at t = {t} (step size {h:e})")]
    SingularMatrix {
        /// Time reached.
        t: f64,
        /// The last step size tried.
        h: f64,
    },
    /// An entry of the Jacobian is not finite.
    #[error("non-finite Jacobian entry ∂f{row}/∂y{col} at t = {t}")]
    NonFiniteJacobian {
        /// Time.
        t: f64,
        /// Row (the derivative's component).
        row: usize,
        /// Column (the state component it is differentiated by).
        col: usize,
    },
}
