//! Analytic test problems, each with its exact solution, shared by the tests
//! and the benches (diffsol style), and a single-mode wrapper that turns a
//! plain ODE into a [`HybridModel`].

use hybridsim::model::{Cause, HybridModel};
use hybridsim::model::{ModelError, Transition};
use serde::Serialize;

/// A plain ODE `y' = f(t, y)` of dimension `dim`.
pub trait Ode {
    /// Dimension.
    fn dim(&self) -> usize;
    /// Writes `f(t, y)` into `dy`.
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]);
}

/// An ODE with a known solution.
pub trait Analytic: Ode {
    /// The exact solution from `y(0) = y0` at time `t`.
    fn exact(&self, y0: &[f64], t: f64) -> Vec<f64>;
}

/// `y' = −λ y`, `y(t) = y0 e^{−λt}`.
#[derive(Debug, Clone, Copy)]
pub struct ExponentialDecay {
    /// Rate λ.
    pub lambda: f64,
}

impl Ode for ExponentialDecay {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = -self.lambda * y[0];
    }
}

impl Analytic for ExponentialDecay {
    fn exact(&self, y0: &[f64], t: f64) -> Vec<f64> {
        vec![y0[0] * (-self.lambda * t).exp()]
    }
}

/// `x' = v`, `v' = −ω² x`.
#[derive(Debug, Clone, Copy)]
pub struct HarmonicOscillator {
    /// Angular frequency ω.
    pub omega: f64,
}

impl Ode for HarmonicOscillator {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[1];
        dy[1] = -self.omega * self.omega * y[0];
    }
}

impl Analytic for HarmonicOscillator {
    fn exact(&self, y0: &[f64], t: f64) -> Vec<f64> {
        let w = self.omega;
        let (s, c) = (w * t).sin_cos();
        vec![y0[0] * c + y0[1] / w * s, -y0[0] * w * s + y0[1] * c]
    }
}

/// A smooth, nonlinear, non-stiff system of 39 states (the size of the
/// parking supervisor on a 3×3 grid) for benchmarks: a ring of damped,
/// coupled components with a periodic drive. One transcendental function per
/// component makes an evaluation cost about what the supervisor's does (its
/// flow takes square roots, sines and cosines per candidate). Its solution is
/// not known in closed form; it is compared between integrators.
#[derive(Debug, Clone, Copy, Default)]
pub struct SmoothRing;

impl SmoothRing {
    /// The state dimension.
    pub const DIM: usize = 39;

    /// A fixed initial state.
    pub fn y0() -> Vec<f64> {
        (0..Self::DIM).map(|i| ((i as f64) * 0.37).sin()).collect()
    }
}

impl Ode for SmoothRing {
    fn dim(&self) -> usize {
        Self::DIM
    }
    #[inline]
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let n = Self::DIM;
        let drive = 0.3 * t.cos();
        for i in 0..n {
            let next = y[(i + 1) % n];
            let prev = y[(i + n - 1) % n];
            dy[i] = -(1.0 + 0.02 * i as f64) * y[i] + 0.5 * (next - prev) + 0.2 * (next * prev).sin() + drive;
        }
    }
}

/// The only mode of a [`Single`] model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Flow {
    /// The one flow.
    Flow,
}

/// A plain ODE as a hybrid model with one mode and no guards.
#[derive(Debug, Clone, Copy)]
pub struct Single<O>(pub O);

impl<O: Ode> HybridModel for Single<O> {
    type Mode = Flow;
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn flow(&self, _mode: &Flow, t: f64, y: &[f64], dy: &mut [f64]) {
        self.0.rhs(t, y, dy)
    }
    fn eval_guards(&self, _: &Flow, _: f64, _: &[f64], _: &mut [f64]) {}
    fn jump(&self, mode: &Flow, _cause: Cause<'_>, _t: f64, _y: &mut [f64]) -> Result<Transition<Flow>, ModelError> {
        Ok(Transition::to(*mode))
    }
}
