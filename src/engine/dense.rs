//! Dense output of one accepted Dormand–Prince step: Hairer's fourth-order
//! continuous extension (`dopri5.f`, `CONTD5`), valid on `[t0, t0 + h]`.

use crate::engine::tableau::D;

/// The interpolant of one step. Built by the stepper, read by the event
/// locator and the output grid; it never calls the right-hand side.
#[derive(Debug, Clone, Default)]
pub struct DenseOutput {
    t0: f64,
    t1: f64,
    h: f64,
    /// `r1 = y0`, `r2 = y1 − y0`, `r3 = h·k1 − r2`, `r4 = r2 − h·k7 − r3`,
    /// `r5 = h·Σ d_s k_s`; `y(θ) = r1 + θ(r2 + (1−θ)(r3 + θ(r4 + (1−θ) r5)))`.
    r: [Vec<f64>; 5],
    y1: Vec<f64>,
}

impl DenseOutput {
    /// An empty interpolant for states of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        DenseOutput {
            t0: 0.0,
            t1: 0.0,
            h: 0.0,
            r: std::array::from_fn(|_| vec![0.0; dim]),
            y1: vec![0.0; dim],
        }
    }

    /// Fills the coefficients from a step `t0 → t1 = t0 + h` with states
    /// `y0`, `y1` and stage derivatives `k[0..7]` (`k[6] = f(t1, y1)`).
    pub(crate) fn build(&mut self, t0: f64, t1: f64, y0: &[f64], y1: &[f64], k: [&[f64]; 7]) {
        let h = t1 - t0;
        self.t0 = t0;
        self.t1 = t1;
        self.h = h;
        let n = y0.len();
        let [r1, r2, r3, r4, r5] = &mut self.r;
        let (r1, r2, r3, r4, r5) = (&mut r1[..n], &mut r2[..n], &mut r3[..n], &mut r4[..n], &mut r5[..n]);
        let (y0, y1, k) = (&y0[..n], &y1[..n], k.map(|kj| &kj[..n]));
        for i in 0..n {
            let dy = y1[i] - y0[i];
            let bspl = h * k[0][i] - dy;
            r1[i] = y0[i];
            r2[i] = dy;
            r3[i] = bspl;
            r4[i] = dy - h * k[6][i] - bspl;
            r5[i] = h
                * (D[0] * k[0][i] + D[2] * k[2][i] + D[3] * k[3][i] + D[4] * k[4][i] + D[5] * k[5][i] + D[6] * k[6][i]);
        }
        self.y1.copy_from_slice(y1);
    }

    /// Start of the step.
    pub fn t_start(&self) -> f64 {
        self.t0
    }

    /// End of the step.
    pub fn t_end(&self) -> f64 {
        self.t1
    }

    /// Writes `y(t)` into `out`. At `t_end` it returns the step's solution
    /// exactly, at `t_start` its start value exactly.
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        if t == self.t1 {
            out.copy_from_slice(&self.y1);
            return;
        }
        let theta = (t - self.t0) / self.h;
        let theta1 = 1.0 - theta;
        let n = out.len();
        // Slices of one length let the loop run without bounds checks (and
        // vectorize): the locator evaluates the whole state at every sample.
        let [r1, r2, r3, r4, r5] = &self.r;
        let (r1, r2, r3, r4, r5) = (&r1[..n], &r2[..n], &r3[..n], &r4[..n], &r5[..n]);
        for i in 0..n {
            out[i] = r1[i] + theta * (r2[i] + theta1 * (r3[i] + theta * (r4[i] + theta1 * r5[i])));
        }
    }

    /// `y_i(t)` for one component.
    pub fn eval_component(&self, t: f64, i: usize) -> f64 {
        if t == self.t1 {
            return self.y1[i];
        }
        let theta = (t - self.t0) / self.h;
        let theta1 = 1.0 - theta;
        let [r1, r2, r3, r4, r5] = &self.r;
        r1[i] + theta * (r2[i] + theta1 * (r3[i] + theta * (r4[i] + theta1 * r5[i])))
    }
}
