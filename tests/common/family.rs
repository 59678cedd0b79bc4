//! The box supervisor with, beside it, per-candidate estimators (8) in
//! error form and their scaled signals `π̄_p = e^{λt} π_p` integrated
//! directly for a fixed set of points `p`, all driven by the box
//! supervisor's applied control: a computation of `π_p` that never uses the
//! quadratic. Integrated linearly (sound while `λt` stays well below 700).

use hybridsim::model::{Cause, Guard, HybridModel};
use hybridsim::model::{ModelError, Transition};
use hybridsim_hlm1999::config::BoxSetup;
use hybridsim_hlm1999::control::{f_p, g_p};
use hybridsim_hlm1999::plant;
use hybridsim_hlm1999::shared::{BoxMode, BoxSupervisor};

pub struct WithFamily {
    pub inner: BoxSupervisor,
    pub ps: Vec<[f64; 2]>,
}

impl WithFamily {
    /// The wrapper and its initial state: the box's, then each `e_p(0)`,
    /// then each `π̄_p(0) = π0`.
    pub fn new(b: &BoxSetup, ps: Vec<[f64; 2]>) -> (Self, Vec<f64>) {
        let mut y0 = b.y0.clone();
        for &p in &ps {
            let e = b.model.estimate(b.model.params.t0, &b.y0, p);
            y0.extend([e.ex, e.ey, e.ez]);
        }
        y0.extend(std::iter::repeat_n(b.pi0, ps.len()));
        let model = WithFamily {
            inner: b.model.clone(),
            ps,
        };
        (model, y0)
    }
    /// Dimension of the box supervisor's own state.
    pub fn base(&self) -> usize {
        self.inner.dim()
    }
    /// Index of `e_p` of point `k`.
    pub fn error(&self, k: usize) -> usize {
        self.base() + 3 * k
    }
    /// Index of `π̄_p` of point `k`.
    pub fn pi_bar(&self, k: usize) -> usize {
        self.base() + 3 * self.ps.len() + k
    }
}

impl HybridModel for WithFamily {
    type Mode = BoxMode;
    fn dim(&self) -> usize {
        self.base() + 4 * self.ps.len()
    }
    fn flow(&self, mode: &BoxMode, t: f64, y: &[f64], dy: &mut [f64]) {
        let n = self.base();
        self.inner.flow(mode, t, &y[..n], &mut dy[..n]);
        let b = plant::view(&y[..n], self.inner.circle());
        let w = self.inner.control_at(mode, t, &y[..n], &b);
        let (u, v) = (f_p(self.inner.params.p_true, w, b.q), g_p(self.inner.params.p_true, w));
        let scale = (self.inner.params.lambda * (t - self.inner.params.t0)).exp();
        for (k, &p) in self.ps.iter().enumerate() {
            let (df, dg) = (f_p(p, w, b.q) - u, g_p(p, w) - v);
            let i = self.error(k);
            let e = [y[i], y[i + 1], y[i + 2]];
            dy[i] = -e[0] + df;
            dy[i + 1] = -e[1] + dg;
            dy[i + 2] = -e[2] + b.x * dg - b.y * df;
            dy[self.pi_bar(k)] = scale * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        }
    }
    fn guards(&self, mode: &BoxMode, guards: &mut Vec<Guard>) {
        self.inner.guards(mode, guards)
    }
    fn eval_guards(&self, mode: &BoxMode, t: f64, y: &[f64], g: &mut [f64]) {
        self.inner.eval_guards(mode, t, &y[..self.base()], g)
    }
    fn time_event(&self, mode: &BoxMode, t: f64) -> Option<f64> {
        self.inner.time_event(mode, t)
    }
    fn jump(&self, mode: &BoxMode, cause: Cause<'_>, t: f64, y: &mut [f64]) -> Result<Transition<BoxMode>, ModelError> {
        let n = self.base();
        self.inner.jump(mode, cause, t, &mut y[..n])
    }
    fn max_step(&self) -> Option<f64> {
        self.inner.max_step()
    }
}
