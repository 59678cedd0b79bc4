//! Today's representations of the supervisor before MODEL.md section 8 was
//! applied, kept verbatim as independent references: the grid with the
//! scaled signals `π̄_p = e^{λ(t − t_e)} π_p` and periodic common rescaling,
//! and the box in the six-coefficient form. Tests compare the new
//! representations against them over short horizons, where both are sound.
#![allow(dead_code)]

use super::law::{self, boxmin, brockett, candidate, Brockett, Coefficients, Estimate};
use hybridsim::model::{Cause, Guard, HybridModel};
use hybridsim::model::{ModelError, Transition};
use hybridsim_hlm1999::control::Regulation;
use serde::Serialize;

/// The reference grid's mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SupervisorMode {
    pub sigma: [f64; 2],
    pub index: usize,
    pub s: u8,
    pub deadline: Option<f64>,
    #[serde(skip)]
    pub epoch: u32,
}

/// The reference box's mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoxMode {
    pub sigma: [f64; 2],
    pub s: u8,
    pub deadline: Option<f64>,
    #[serde(skip)]
    pub epoch: u32,
}

pub use hybridsim_hlm1999::EstimatorInit;

/// How the shared estimator starts.
#[derive(Debug, Clone, PartialEq)]
pub enum SharedInit {
    Plant,
    Zero,
    Explicit([f64; 8]),
}

mod logic {
    use hybridsim::model::{Cause, Guard};
    pub fn guards(s: u8, guards: &mut Vec<Guard>) {
        guards.clear();
        if s == 1 {
            guards.push(Guard::jump_set("hysteresis"));
        }
    }
    pub fn next_time_event(deadline: Option<f64>, epoch: u32, period: f64) -> Option<f64> {
        let rescale = (epoch + 1) as f64 * period;
        Some(deadline.map_or(rescale, |d| d.min(rescale)))
    }
    pub fn is_dwell_end(deadline: Option<f64>, t: f64) -> bool {
        deadline.is_some_and(|d| d <= t)
    }
    pub fn rescale(values: &mut [f64], lambda: f64, period: f64) {
        let factor = (-lambda * period).exp();
        values.iter_mut().for_each(|v| *v *= factor);
    }
    pub fn label(from_s: u8, to_s: u8, cause: Cause<'_>) -> Option<hybridsim::Name> {
        Some(hybridsim::Name::from(match cause {
            Cause::Guards(_) => "switch",
            Cause::TimeEvent if from_s == 0 && to_s == 1 => "dwell_end",
            Cause::TimeEvent => "rescale",
        }))
    }
}

/// The supervisor on a finite grid `P = P1 × P2`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaledGrid {
    /// Candidates in grid order (`p1` major).
    pub candidates: Vec<[f64; 2]>,
    /// The true parameters `p*` (known to the plant, not to the supervisor).
    pub p_true: [f64; 2],
    /// Forgetting rate `0 < λ < 2` of the performance signals.
    pub lambda: f64,
    /// Hysteresis constant `h > 0`.
    pub h: f64,
    /// Dwell time `δ > 0` while `s = 0`.
    pub delta: f64,
    /// Exact or practical regulation.
    pub law: Regulation,
}

/// Index of the first state of estimator `k`.
#[inline]
fn est(k: usize) -> usize {
    3 + 3 * k
}

impl ScaledGrid {
    /// The grid `p1s × p2s` in lexicographic order, `p1` major.
    pub fn grid(p1s: &[f64], p2s: &[f64]) -> Vec<[f64; 2]> {
        p1s.iter().flat_map(|&a| p2s.iter().map(move |&b| [a, b])).collect()
    }

    /// Number of candidates.
    pub fn n(&self) -> usize {
        self.candidates.len()
    }

    /// Index of the first performance signal.
    #[inline]
    pub fn perf(&self, k: usize) -> usize {
        3 + 3 * self.n() + k
    }

    /// Time between common rescalings of `π̄` (`e^{300}` stays far from overflow).
    pub fn rescale_period(&self) -> f64 {
        300.0 / self.lambda
    }

    /// Estimator `k` (`x_p = x_i + e_p`) with its error, from the state `y`.
    #[inline]
    pub fn estimate(&self, y: &[f64], k: usize) -> Estimate {
        self.estimate_at(y, k, &brockett(y[0], y[1], y[2]))
    }

    /// [`Self::estimate`] with the plant's coordinates `b` already computed.
    #[inline]
    pub fn estimate_at(&self, y: &[f64], k: usize, b: &Brockett) -> Estimate {
        let i = est(k);
        let (ex, ey, ez) = (y[i], y[i + 1], y[i + 2]);
        Estimate {
            x: b.x + ex,
            y: b.y + ey,
            z: b.z + ez,
            ex,
            ey,
            ez,
        }
    }

    /// The applied control `w = ρ_σ` in `mode` at `y`.
    pub fn control(&self, mode: &SupervisorMode, y: &[f64]) -> [f64; 2] {
        self.control_at(mode, y, &brockett(y[0], y[1], y[2]))
    }

    /// [`Self::control`] with the plant's coordinates `b` already computed.
    #[inline]
    pub fn control_at(&self, mode: &SupervisorMode, y: &[f64], b: &Brockett) -> [f64; 2] {
        let e = self.estimate_at(y, mode.index, b);
        candidate(self.law, self.candidates[mode.index], &e, b.q, mode.s == 1)
    }

    /// `argmin_p π̄_p`, ties to the lowest index.
    pub fn argmin(&self, y: &[f64]) -> usize {
        let mut best = 0;
        for k in 1..self.n() {
            if y[self.perf(k)] < y[self.perf(best)] {
                best = k;
            }
        }
        best
    }

    /// The hysteresis guard `π̄_σ − (1 + h)·min_p π̄_p`.
    pub fn hysteresis(&self, index: usize, y: &[f64]) -> f64 {
        let min = y[self.perf(self.argmin(y))];
        y[self.perf(index)] - (1.0 + self.h) * min
    }

    /// The mode selected at a switching instant `t`: `σ := argmin π` and `s`
    /// by rule 2 (`r_σ ≠ 0 → s = 1`, else `s = 0` until `t + δ`).
    pub fn select(&self, t: f64, y: &[f64], epoch: u32) -> SupervisorMode {
        let index = self.argmin(y);
        let r = self.estimate(y, index).r();
        let (s, deadline) = if r != 0.0 { (1, None) } else { (0, Some(t + self.delta)) };
        SupervisorMode {
            sigma: self.candidates[index],
            index,
            s,
            deadline,
            epoch,
        }
    }

    /// The initial state from the plant pose, the estimators' start and
    /// `π_p(0) = pi0` for every candidate.
    pub fn initial_state(&self, x_u: [f64; 3], init: &EstimatorInit, pi0: f64) -> Vec<f64> {
        let mut y = vec![0.0; self.dim()];
        y[..3].copy_from_slice(&x_u);
        let b = brockett(x_u[0], x_u[1], x_u[2]);
        for k in 0..self.n() {
            let x_p = match init {
                EstimatorInit::Plant => [b.x, b.y, b.z],
                EstimatorInit::Zero => [0.0; 3],
                EstimatorInit::Explicit(v) => v[k],
            };
            let e = [x_p[0] - b.x, x_p[1] - b.y, x_p[2] - b.z];
            y[est(k)..est(k) + 3].copy_from_slice(&e);
            let i = self.perf(k);
            y[i] = pi0;
        }
        y
    }

    /// The true `π_p` from the stored `π̄_p` at time `t` in `mode`'s epoch.
    pub fn pi(&self, mode_epoch: u32, t: f64, pi_bar: f64) -> f64 {
        pi_bar * (-self.lambda * (t - mode_epoch as f64 * self.rescale_period())).exp()
    }
}

impl HybridModel for ScaledGrid {
    type Mode = SupervisorMode;

    fn dim(&self) -> usize {
        3 + 4 * self.n()
    }

    fn flow(&self, mode: &SupervisorMode, t: f64, y: &[f64], dy: &mut [f64]) {
        let b = brockett(y[0], y[1], y[2]);
        let w = self.control_at(mode, y, &b);
        // Plant (1) with the true parameters.
        dy[0] = self.p_true[0] * w[0] * b.cos;
        dy[1] = self.p_true[0] * w[0] * b.sin;
        dy[2] = self.p_true[1] * w[1];
        // Multi-estimator (8) in error form: ė_p = ẋ_p − ẋ_i with
        // ẋ_i = (u, v, x v − y u), u = f_{p*}, v = g_{p*} (4).
        let u = law::f_p(self.p_true, w, b.q);
        let v = law::g_p(self.p_true, w);
        // Performance signals (18) in scaled form.
        let scale = (self.lambda * (t - mode.epoch as f64 * self.rescale_period())).exp();
        let n = self.n();
        for (k, &p) in self.candidates.iter().enumerate() {
            let df = law::f_p(p, w, b.q) - u;
            let dg = law::g_p(p, w) - v;
            let i = est(k);
            let (ex, ey, ez) = (y[i], y[i + 1], y[i + 2]);
            dy[i] = -ex + df;
            dy[i + 1] = -ey + dg;
            dy[i + 2] = -ez + b.x * dg - b.y * df;
            dy[3 + 3 * n + k] = scale * (ex * ex + ey * ey + ez * ez);
        }
    }

    fn guards(&self, mode: &SupervisorMode, guards: &mut Vec<Guard>) {
        logic::guards(mode.s, guards)
    }

    fn eval_guards(&self, mode: &SupervisorMode, _t: f64, y: &[f64], g: &mut [f64]) {
        if mode.s == 1 {
            g[0] = self.hysteresis(mode.index, y);
        }
    }

    fn time_event(&self, mode: &SupervisorMode, _t: f64) -> Option<f64> {
        logic::next_time_event(mode.deadline, mode.epoch, self.rescale_period())
    }

    fn jump(
        &self,
        mode: &SupervisorMode,
        cause: Cause<'_>,
        t: f64,
        y: &mut [f64],
    ) -> Result<Transition<SupervisorMode>, ModelError> {
        let to = match cause {
            Cause::Guards(_) => self.select(t, y, mode.epoch),
            Cause::TimeEvent if logic::is_dwell_end(mode.deadline, t) => SupervisorMode {
                s: 1,
                deadline: None,
                ..mode.clone()
            },
            Cause::TimeEvent => {
                let first = self.perf(0);
                logic::rescale(&mut y[first..first + self.n()], self.lambda, self.rescale_period());
                SupervisorMode {
                    epoch: mode.epoch + 1,
                    ..mode.clone()
                }
            }
        };
        Ok(Transition {
            label: logic::label(mode.s, to.s, cause),
            to,
            terminal: None,
        })
    }
}

/// First index of the shared estimator and of the coefficients.
pub const EST: usize = 3;
/// First index of `Π̄`.
pub const PI: usize = 11;

/// The supervisor on a box `P = [a1, b1] × [a2, b2]`.
#[derive(Debug, Clone, PartialEq)]
pub struct CoefficientBox {
    /// `[[a1, b1], [a2, b2]]`.
    pub bounds: [[f64; 2]; 2],
    /// The true parameters `p*`.
    pub p_true: [f64; 2],
    /// `0 < λ < 2`.
    pub lambda: f64,
    /// `h > 0`.
    pub h: f64,
    /// `δ > 0`.
    pub delta: f64,
    /// Exact or practical regulation.
    pub law: Regulation,
}

/// The affine error coefficients read from a state.
#[derive(Debug, Clone, Copy)]
struct Affine {
    a: [f64; 3],
    b: [f64; 2],
    c: [f64; 3],
}

impl Affine {
    fn of(y: &[f64]) -> Self {
        Affine {
            a: [y[3], y[4], y[5]],
            b: [y[6], y[7]],
            c: [y[8], y[9], y[10]],
        }
    }
    /// `e_p = (x̃_p, ỹ_p, z̃_p)`.
    fn error(&self, p: [f64; 2]) -> [f64; 3] {
        [
            self.a[0] + self.a[1] * p[0] + self.a[2] * p[1],
            self.b[0] + self.b[1] * p[1],
            self.c[0] + self.c[1] * p[0] + self.c[2] * p[1],
        ]
    }
}

impl CoefficientBox {
    /// Time between common rescalings of `Π̄`.
    pub fn rescale_period(&self) -> f64 {
        300.0 / self.lambda
    }

    /// The `Π̄` coefficients in `y`.
    pub fn coefficients(y: &[f64]) -> Coefficients {
        [y[PI], y[PI + 1], y[PI + 2], y[PI + 3], y[PI + 4], y[PI + 5]]
    }

    /// `π̄_p` from the coefficients in `y`.
    pub fn pi_bar(&self, y: &[f64], p: [f64; 2]) -> f64 {
        boxmin::value(&Self::coefficients(y), p)
    }

    /// `argmin_{p ∈ P} π̄_p` and the minimum.
    pub fn argmin(&self, y: &[f64]) -> ([f64; 2], f64) {
        boxmin::minimize(&Self::coefficients(y), self.bounds)
    }

    /// The hysteresis guard `π̄_σ − (1 + h)·min_P π̄`.
    pub fn hysteresis(&self, sigma: [f64; 2], y: &[f64]) -> f64 {
        self.pi_bar(y, sigma) - (1.0 + self.h) * self.argmin(y).1
    }

    /// The estimate `x_p = x_i + e_p` for any `p`, from the shared states.
    pub fn estimate_at(&self, y: &[f64], p: [f64; 2], b: &Brockett) -> Estimate {
        let [ex, ey, ez] = Affine::of(y).error(p);
        Estimate {
            x: b.x + ex,
            y: b.y + ey,
            z: b.z + ez,
            ex,
            ey,
            ez,
        }
    }

    /// [`Self::estimate_at`] computing the plant's coordinates.
    pub fn estimate(&self, y: &[f64], p: [f64; 2]) -> Estimate {
        self.estimate_at(y, p, &brockett(y[0], y[1], y[2]))
    }

    /// The applied control `w = ρ_σ`.
    pub fn control_at(&self, mode: &BoxMode, y: &[f64], b: &Brockett) -> [f64; 2] {
        let e = self.estimate_at(y, mode.sigma, b);
        candidate(self.law, mode.sigma, &e, b.q, mode.s == 1)
    }

    /// The mode selected at a switching instant `t` (rule 2).
    pub fn select(&self, t: f64, y: &[f64], epoch: u32) -> BoxMode {
        let (sigma, _) = self.argmin(y);
        let r = self.estimate(y, sigma).r();
        let (s, deadline) = if r != 0.0 { (1, None) } else { (0, Some(t + self.delta)) };
        BoxMode {
            sigma,
            s,
            deadline,
            epoch,
        }
    }

    /// The initial state.
    pub fn initial_state(&self, x_u: [f64; 3], init: &SharedInit, pi0: f64) -> Vec<f64> {
        let b = brockett(x_u[0], x_u[1], x_u[2]);
        let hat = match init {
            SharedInit::Plant => [b.x, 0.0, 0.0, b.y, 0.0, b.z, 0.0, 0.0],
            SharedInit::Zero => [0.0; 8],
            SharedInit::Explicit(v) => *v,
        };
        let mut y = vec![0.0; 17];
        y[..3].copy_from_slice(&x_u);
        // [x̂1 − x, x̂2, x̂3, ŷ1 − y, ŷ2, ẑ1 − z, ẑ2, ẑ3]
        let stored = [
            hat[0] - b.x,
            hat[1],
            hat[2],
            hat[3] - b.y,
            hat[4],
            hat[5] - b.z,
            hat[6],
            hat[7],
        ];
        y[EST..EST + 8].copy_from_slice(&stored);
        y[PI] = pi0;
        y
    }

    /// `π_p` from `π̄_p` in the epoch of `epoch` at time `t`.
    pub fn pi(&self, epoch: u32, t: f64, pi_bar: f64) -> f64 {
        pi_bar * (-self.lambda * (t - epoch as f64 * self.rescale_period())).exp()
    }
}

impl HybridModel for CoefficientBox {
    type Mode = BoxMode;

    fn dim(&self) -> usize {
        17
    }

    fn flow(&self, mode: &BoxMode, t: f64, y: &[f64], dy: &mut [f64]) {
        let b = brockett(y[0], y[1], y[2]);
        let w = self.control_at(mode, y, &b);
        dy[0] = self.p_true[0] * w[0] * b.cos;
        dy[1] = self.p_true[0] * w[0] * b.sin;
        dy[2] = self.p_true[1] * w[1];
        let u = law::f_p(self.p_true, w, b.q);
        let v = law::g_p(self.p_true, w);
        let (x, yy, q) = (b.x, b.y, b.q);
        // (30), with x̂1, ŷ1, ẑ1 replaced by their differences from x, y, z.
        dy[3] = -y[3] - u;
        dy[4] = -y[4] + w[0];
        dy[5] = -y[5] - w[1] * q;
        dy[6] = -y[6] - v;
        dy[7] = -y[7] + w[1];
        dy[8] = -y[8] - (x * v - yy * u);
        dy[9] = -y[9] - yy * w[0];
        dy[10] = -y[10] + x * w[1] + yy * w[1] * q;
        // Π̄_m' = e^{λ(t − t_e)} K_m.
        let f = Affine::of(y);
        let ([a0, a1, a2], [b0, b2], [c0, c1, c2]) = (f.a, f.b, f.c);
        let scale = (self.lambda * (t - mode.epoch as f64 * self.rescale_period())).exp();
        dy[PI] = scale * (a0 * a0 + b0 * b0 + c0 * c0);
        dy[PI + 1] = scale * 2.0 * (a0 * a1 + c0 * c1);
        dy[PI + 2] = scale * 2.0 * (a0 * a2 + b0 * b2 + c0 * c2);
        dy[PI + 3] = scale * (a1 * a1 + c1 * c1);
        dy[PI + 4] = scale * 2.0 * (a1 * a2 + c1 * c2);
        dy[PI + 5] = scale * (a2 * a2 + b2 * b2 + c2 * c2);
    }

    fn guards(&self, mode: &BoxMode, guards: &mut Vec<Guard>) {
        logic::guards(mode.s, guards)
    }

    fn eval_guards(&self, mode: &BoxMode, _t: f64, y: &[f64], g: &mut [f64]) {
        if mode.s == 1 {
            g[0] = self.hysteresis(mode.sigma, y);
        }
    }

    fn time_event(&self, mode: &BoxMode, _t: f64) -> Option<f64> {
        logic::next_time_event(mode.deadline, mode.epoch, self.rescale_period())
    }

    fn jump(&self, mode: &BoxMode, cause: Cause<'_>, t: f64, y: &mut [f64]) -> Result<Transition<BoxMode>, ModelError> {
        let to = match cause {
            Cause::Guards(_) => self.select(t, y, mode.epoch),
            Cause::TimeEvent if logic::is_dwell_end(mode.deadline, t) => BoxMode {
                s: 1,
                deadline: None,
                ..mode.clone()
            },
            Cause::TimeEvent => {
                logic::rescale(&mut y[PI..PI + 6], self.lambda, self.rescale_period());
                BoxMode {
                    epoch: mode.epoch + 1,
                    ..mode.clone()
                }
            }
        };
        Ok(Transition {
            label: logic::label(mode.s, to.s, cause),
            to,
            terminal: None,
        })
    }
}
