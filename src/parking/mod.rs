//! The estimator-based supervisor of Hespanha, Liberzon and Morse (1999)
//! that parks a unicycle with unknown wheel parameters, on a finite grid of
//! candidate parameters (Sections 3–4; MODEL.md sections 1–6). It reaches
//! the engine only through [`HybridModel`].
//!
//! Continuous state, for `N` candidates in grid order (`p1` major):
//! `[x1, x2, θ, (x̃_p, ỹ_p, z̃_p) for each p, π̄_p for each p]`, dimension
//! `3 + 4N`. Each estimator is stored as its error `e_p = x_p − x_i`, a
//! linear change of variables of (8) (`x_p = x_i + e_p` is what the
//! supervisor sees): then `ė_{p*} = −e_{p*}` holds stage by stage, while the
//! difference of two O(1) states would carry their O(h²) stage mismatch into
//! `F(e_p)`, where `e^{λt}` amplifies it — measured: step sizes shrinking
//! exponentially, 16 000 steps to t = 60 instead of 1 100. The performance signals are integrated in the scale-free form
//! `π̄_p = e^{λ(t − t_e)} π_p` (MODEL.md section 8), where the epoch `t_e`
//! advances by a common rescaling every `300/λ` time units so that `π̄`
//! never overflows; a common factor leaves every switching decision
//! unchanged. The discrete mode is `(σ, s)` with the dwell deadline while
//! `s = 0`.

pub mod animation;
pub mod boxmin;
pub mod config;
pub mod control;
pub mod figures;
pub mod shared;

use crate::model::{Cause, Guard, HybridModel};
use control::{brockett, candidate, Brockett, Estimate, Regulation};
use serde::Serialize;
use std::borrow::Cow;

/// The supervisor's discrete state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SupervisorMode {
    /// The selected candidate `σ = (p1, p2)`.
    pub sigma: [f64; 2],
    /// Its index in grid order.
    pub index: usize,
    /// `s = 1`: regulate; `s = 0`: escape until the deadline.
    pub s: u8,
    /// The end of the dwell interval while `s = 0`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deadline: Option<f64>,
    /// Number of common rescalings of `π̄` so far.
    #[serde(skip)]
    pub epoch: u32,
}

/// The switching logic both supervisors share (Section 3.4): the hysteresis
/// jump set exists while `s = 1`; the next time event is the dwell deadline
/// or the next common rescaling of the performance signals; a time event at
/// the deadline is rule 3 (`s := 1`, σ kept), otherwise a rescaling.
pub mod logic {
    use crate::model::{Cause, Guard};
    use std::borrow::Cow;

    /// The guards of a mode with flag `s`.
    pub fn guards(s: u8, guards: &mut Vec<Guard>) {
        guards.clear();
        if s == 1 {
            guards.push(Guard::jump_set("hysteresis"));
        }
    }

    /// The next time event: the deadline or the rescaling after `epoch`.
    pub fn next_time_event(deadline: Option<f64>, epoch: u32, period: f64) -> Option<f64> {
        let rescale = (epoch + 1) as f64 * period;
        Some(deadline.map_or(rescale, |d| d.min(rescale)))
    }

    /// Whether a time event at `t` is the end of the dwell (else a rescaling).
    pub fn is_dwell_end(deadline: Option<f64>, t: f64) -> bool {
        deadline.is_some_and(|d| d <= t)
    }

    /// Multiplies the scaled performance states by `e^{−λ·period}`.
    pub fn rescale(values: &mut [f64], lambda: f64, period: f64) {
        let factor = (-lambda * period).exp();
        values.iter_mut().for_each(|v| *v *= factor);
    }

    /// `switch`, `dwell_end` or `rescale`.
    pub fn label(from_s: u8, to_s: u8, cause: Cause<'_>) -> Option<Cow<'static, str>> {
        Some(Cow::Borrowed(match cause {
            Cause::Guards(_) => "switch",
            Cause::TimeEvent if from_s == 0 && to_s == 1 => "dwell_end",
            Cause::TimeEvent => "rescale",
        }))
    }
}

/// What reports and figures need of a supervisor's mode.
pub trait SupervisorState {
    /// The selected candidate `σ`.
    fn sigma(&self) -> [f64; 2];
    /// The regulation flag `s`.
    fn s(&self) -> u8;
}

impl SupervisorState for SupervisorMode {
    fn sigma(&self) -> [f64; 2] {
        self.sigma
    }
    fn s(&self) -> u8 {
        self.s
    }
}

/// How the estimators start.
#[derive(Debug, Clone, PartialEq)]
pub enum EstimatorInit {
    /// Every estimator at the plant's `(x, y, z)`: `e_p(0) = 0`.
    Plant,
    /// Every estimator at 0.
    Zero,
    /// One `[x_p, y_p, z_p]` per candidate, in grid order.
    Explicit(Vec<[f64; 3]>),
}

/// The supervisor on a finite grid `P = P1 × P2`.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSupervisor {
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

impl GridSupervisor {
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

impl HybridModel for GridSupervisor {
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
        let u = control::f_p(self.p_true, w, b.q);
        let v = control::g_p(self.p_true, w);
        // Performance signals (18) in scaled form.
        let scale = (self.lambda * (t - mode.epoch as f64 * self.rescale_period())).exp();
        let n = self.n();
        for (k, &p) in self.candidates.iter().enumerate() {
            let df = control::f_p(p, w, b.q) - u;
            let dg = control::g_p(p, w) - v;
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

    fn jump(&self, mode: &SupervisorMode, cause: Cause<'_>, t: f64, y: &mut [f64]) -> SupervisorMode {
        match cause {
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
        }
    }

    fn label(
        &self,
        from: &SupervisorMode,
        to: &SupervisorMode,
        cause: Cause<'_>,
        _t: f64,
    ) -> Option<Cow<'static, str>> {
        logic::label(from.s, to.s, cause)
    }
}

/// When the plant's `r = sqrt(x² + y²)` (Brockett coordinates) first comes
/// within `radius`, and from when on it stays within it until the end of
/// the run; interpolated linearly between samples.
pub fn neighbourhood_entry(trajectory: &crate::trace::Trajectory, radius: f64) -> (Option<f64>, Option<f64>) {
    let r = |k: usize| {
        let y = trajectory.y_at(k);
        let b = brockett(y[0], y[1], y[2]);
        b.x.hypot(b.y)
    };
    let n = trajectory.len();
    let crossing = |k: usize| {
        // r(k − 1) > radius ≥ r(k): interpolate.
        let (r0, r1) = (r(k - 1), r(k));
        let (t0, t1) = (trajectory.t[k - 1], trajectory.t[k]);
        if r0 == r1 {
            t1
        } else {
            t0 + (t1 - t0) * (r0 - radius) / (r0 - r1)
        }
    };
    if n == 0 {
        return (None, None);
    }
    let first = if r(0) <= radius {
        Some(trajectory.t[0])
    } else {
        (1..n).find(|&k| r(k) <= radius).map(crossing)
    };
    let permanent = match (0..n).rev().find(|&k| r(k) > radius) {
        None => Some(trajectory.t[0]),
        Some(k) if k + 1 < n => Some(crossing(k + 1)),
        Some(_) => None,
    };
    (first, permanent)
}
