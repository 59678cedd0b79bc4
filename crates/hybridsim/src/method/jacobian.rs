//! Jacobians for the implicit methods: the system's own, or forward
//! differences with SUNDIALS CVODE's increment (`cvDenseDQJac`), and the
//! time derivative `∂f/∂t` that Rosenbrock methods need for non-autonomous
//! flows.

// Stage, component and coefficient indices mirror the formulas.
#![allow(clippy::needless_range_loop)]

use super::System;
use crate::step::{StepError, StepStats};
use nalgebra::DMatrix;

/// Evaluates `J = ∂f/∂y` at `(t, y)` into `jac`, with `f = f(t, y)` given:
/// the system's analytic Jacobian if it has one, else forward differences.
/// `ewt` holds the error weights' scales `atol + rtol·|y|` and `h` the
/// current step size; `work` (length `dim`) is scratch for a perturbed
/// state and `f_work` for its derivative.
///
/// The increment of column `j` is CVODE's
/// `max(√u·|y_j|, σ₀·(atol_j + rtol_j·|y_j|))` with
/// `σ₀ = 1000·|h|·u·n·‖f‖_wrms` (`u` the unit roundoff), and 1 when
/// `‖f‖ = 0`: large enough that rounding in `f` does not dominate, small
/// relative to the solution's scale. A non-finite entry stops the run with
/// [`StepError::NonFiniteJacobian`] naming its row and column.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    sys: &mut dyn System,
    t: f64,
    y: &[f64],
    f: &[f64],
    scale: &[f64],
    h: f64,
    jac: &mut DMatrix<f64>,
    work: &mut [f64],
    f_work: &mut [f64],
    stats: &mut StepStats,
) -> Result<(), StepError> {
    let n = y.len();
    stats.jac_evals += 1;
    jac.fill(0.0);
    if !sys.jacobian(t, y, jac) {
        let u = f64::EPSILON;
        let srur = u.sqrt();
        let fnorm = super::rms_scaled(f, scale);
        let min_inc = if fnorm != 0.0 {
            1000.0 * h.abs() * u * n as f64 * fnorm
        } else {
            1.0
        };
        work.copy_from_slice(y);
        for j in 0..n {
            let yj = y[j];
            let inc = (srur * yj.abs()).max(min_inc * scale[j]);
            work[j] = yj + inc;
            // The increment actually taken, after rounding.
            let inc = work[j] - yj;
            sys.rhs(t, work, f_work);
            stats.jac_rhs_evals += 1;
            for i in 0..n {
                jac[(i, j)] = (f_work[i] - f[i]) / inc;
            }
            work[j] = yj;
        }
    }
    for j in 0..n {
        for i in 0..n {
            if !jac[(i, j)].is_finite() {
                return Err(StepError::NonFiniteJacobian { t, row: i, col: j });
            }
        }
    }
    Ok(())
}

/// `∂f/∂t` at `(t, y)` into `dt` by a forward difference over
/// `δ = √u·max(|t|, |h|)`, with `f = f(t, y)` given; `f_work` is scratch.
/// One right-hand-side evaluation, counted with the Jacobian's.
pub fn time_derivative(
    sys: &mut dyn System,
    t: f64,
    y: &[f64],
    f: &[f64],
    h: f64,
    dt: &mut [f64],
    stats: &mut StepStats,
) {
    let delta = f64::EPSILON.sqrt() * t.abs().max(h.abs()).max(f64::MIN_POSITIVE);
    let t1 = t + delta;
    let delta = t1 - t;
    sys.rhs(t1, y, dt);
    stats.jac_rhs_evals += 1;
    for (d, f) in dt.iter_mut().zip(f) {
        *d = (*d - f) / delta;
    }
}
