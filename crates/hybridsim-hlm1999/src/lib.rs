//! # hybridsim-hlm1999
//!
//! The case study: the 1999 paper of Hespanha, Liberzon and Morse on
//! hybrid systems simulated with hybridsim — the grid and box supervisors,
//! their scenario entry ([`MODELS`]), their charts (as data), the
//! animation and the Fig. 4 runner ([`fig4`]).
//!
//! The estimator-based supervisor of Hespanha, Liberzon and Morse (1999)
//! that parks a unicycle with unknown wheel parameters, on a finite grid of
//! candidate parameters (Sections 3–4; `book/src/model.md` sections 1–6). It
//! reaches the engine only through [`HybridModel`].
//!
//! Continuous state, for `N` candidates in grid order (`p1` major):
//! `[x1, x2, θ, (ê_p: 3 per candidate), (v_p: 1 per candidate)]`, then
//! `[D, z]` under practical regulation ([`plant`]). With `π0 > 0` (the
//! theorems' hypothesis) the performance signals are integrated as
//! logarithms (`book/src/model.md` section 8):
//!
//! - `v_p = ln π̄_p = ln π_p + λ(t − t0)`, `v_p' = F(e_p) e^{λ(t−t0) − v_p}`:
//!   exact, nondecreasing, and an absolute error in `v` is a relative error
//!   in `π`, so no signal is lost below a tolerance or to underflow however
//!   long the run (no rescaling, no epochs);
//! - `ê_p = e_p / sqrt(π_p)`, the estimator error scaled so that
//!   `v_p' = |ê_p|²` exactly:
//!   `ê_p' = (−1 + (λ − |ê_p|²)/2) ê_p + φ_p / sqrt(π_p)`, with the forcing
//!   `φ_p = (f_p − u, g_p − v, x (g_p − v) − y (f_p − u))` (zero for
//!   `p = p*`). The error form keeps `e_{p*}' = −e_{p*}` stage by stage;
//!   the scaling matters at long horizons, where `e_p` decays below every
//!   absolute tolerance, steps become stability-limited and `e_p` loses its
//!   relative accuracy, which `e^{λt}` would amplify into `v_p`: in the
//!   scaled form the same absolute error enters `v_p'` unamplified.
//!
//! The log form cannot start at `t0`: `v_p' = F(e_p)/π_p` is large while
//! `π_p` grows from a small `π0` (2700 at `t0` for the shipped scenarios),
//! a fast transient of `ln π` that costs hundreds of steps. So the signals
//! start in the linear form `π̄_p = e^{λ(t−t0)} π_p` with the plain errors
//! `e_p` ([`Form::Linear`]), sound while `λ(t − t0)` is small, and change
//! exactly to the log form ([`Form::Log`]) at the time event
//! `t0 + SETTLED` (labelled `change_of_variables`).
//!
//! The hysteresis jump set is `v_σ − ln(1 + h) − min_p v_p ≥ 0` in log
//! form (`π̄_σ − (1 + h) min_p π̄_p ≥ 0` in linear form), exactly equivalent
//! to `π_σ ≥ (1 + h) min_p π_p`. With `π0 = 0` (`v = −∞`) the signals stay
//! in linear form: that case is outside the theorems, chatters at `t0` with
//! the estimators at the plant, and is sound only while `λ(t − t0) < 700`.

#![deny(missing_docs)]

pub mod animation;
pub mod boxlog;
pub mod boxmin;
pub mod config;
pub mod control;
#[cfg(feature = "fig4")]
pub mod fig4;
pub mod figures;
pub mod plant;
pub mod scenario;
pub mod shared;
pub mod vexp;

use control::{brockett, candidate_rho, Brockett, Estimate, Regulation};
use hybridsim::model::{Cause, Guard, HybridModel, ModelError, Transition};
use plant::Circle;
use serde::Serialize;

/// The 1999 paper's model as scenario files name it (`"parking"`).
pub static MODELS: &[&dyn hybridsim_io::registry::ScenarioModel] = &[&scenario::ParkingEntry];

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
    /// The form of the performance signals in force.
    pub form: Form,
}

/// How the grid's performance signals and estimator errors are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Form {
    /// `π̄_p = e^{λ(t−t0)} π_p` and the errors `e_p` themselves.
    Linear,
    /// `v_p = ln π̄_p` and the scaled errors `ê_p = e_p/sqrt(π_p)`.
    Log,
}

/// What both supervisors share: the switching logic of Section 3.4 (the
/// hysteresis jump set while `s = 1`, the dwell deadline of rule 3, `s := 1`
/// with σ kept) and the constants of their long-horizon representations.
pub mod logic {
    use hybridsim::model::Cause;
    use hybridsim::Name;

    /// The change from the starting representation of the performance
    /// signals to the one that is sound at every horizon happens at
    /// `t − t0 = SETTLED` at the earliest: two time constants of the
    /// estimators. Near `t0` the long-horizon variables move fast (`ln π`
    /// while `π` grows from `π0`, `ln H̄` while `H̄` grows from 0), while the
    /// starting forms are sound as long as `λ(t − t0)` is small (the box's
    /// coefficients cancel by `λt ≈ 40`).
    pub const SETTLED: f64 = 2.0;

    /// The longest step of either supervisor: the estimator errors decay at
    /// rate 1 (`e_{p*}' = −e_{p*}`), and `e^{λt}` amplifies them, so their
    /// decay must be reproduced after they fall below `atol`; DP5 matches
    /// `e^{−h}` to 4e-6 per step at `h = 0.5`.
    pub const MAX_STEP: f64 = 0.5;

    /// `switch` for a state event, `dwell_end` for the deadline (`s` goes
    /// from 0 to 1), `change_of_variables` for any other time event.
    pub fn label(from_s: u8, to_s: u8, cause: Cause<'_>) -> Option<Name> {
        Some(Name::from(match cause {
            Cause::Guards(_) => "switch",
            Cause::TimeEvent if from_s == 0 && to_s == 1 => "dwell_end",
            Cause::TimeEvent => "change_of_variables",
        }))
    }

    /// `s` and the deadline selected at a switching instant `t` (rule 2):
    /// `r_σ ≠ 0 → s = 1`, else `s = 0` until `t + δ`.
    pub fn regulation_flag(r_sigma: f64, t: f64, delta: f64) -> (u8, Option<f64>) {
        if r_sigma != 0.0 {
            (1, None)
        } else {
            (0, Some(t + delta))
        }
    }

    /// The error of a jump ([`crate::GridSupervisor::check_switch`]) when the
    /// hysteresis test still holds right after a switch with `π0 > 0`:
    /// impossible for the true closed loop (after a switch `π_σ = min π > 0`),
    /// so the signals have lost precision.
    pub fn lost_precision(t: f64, ln_pi_sigma: f64, ln_pi_min: f64, ln_1p_h: f64) -> String {
        format!(
            "the performance signals lost precision: right after the switch at t = {t} the hysteresis test \
             still holds (ln π̄_σ = {ln_pi_sigma}, ln min π̄ = {ln_pi_min}, ln(1 + h) = {ln_1p_h}), which the \
             true closed loop with π0 > 0 cannot do"
        )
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

/// What both supervisors, over a grid and over a box, are built from: the
/// plant's true parameters, the design constants and the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameters {
    /// The true parameters `p*` (known to the plant, not to the supervisor;
    /// the box also anchors its representation at `p*`, a change of
    /// variables its decisions never use).
    pub p_true: [f64; 2],
    /// Forgetting rate `0 < λ < 2` of the performance signals.
    pub lambda: f64,
    /// Hysteresis constant `h > 0`.
    pub h: f64,
    /// Dwell time `δ > 0` while `s = 0`.
    pub delta: f64,
    /// Exact or practical regulation.
    pub law: Regulation,
    /// The start time: `π̄_p = e^{λ(t − t0)} π_p`.
    pub t0: f64,
    /// `π_p(t0)`: with 0 the grid's signals stay in linear form.
    pub pi0: f64,
}

/// The supervisor on a finite grid `P = P1 × P2`.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSupervisor {
    /// Candidates in grid order (`p1` major).
    pub candidates: Vec<[f64; 2]>,
    /// `p*`, the design constants and the start.
    pub params: Parameters,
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

    /// Index of the performance state of candidate `k` (`v_p` or `π̄_p`).
    #[inline]
    pub fn perf(&self, k: usize) -> usize {
        3 + 3 * self.n() + k
    }

    /// The circle coordinates under practical regulation.
    #[inline]
    pub fn circle(&self) -> Option<Circle> {
        Circle::for_law(self.params.law, 3 + 4 * self.n())
    }

    /// `ln π̄_p` of candidate `k` in `form`.
    #[inline]
    pub fn ln_pi_bar(&self, form: Form, y: &[f64], k: usize) -> f64 {
        match form {
            Form::Log => y[self.perf(k)],
            Form::Linear => y[self.perf(k)].ln(),
        }
    }

    /// `ln π_p(t)` of candidate `k` in `form`.
    pub fn ln_pi(&self, form: Form, t: f64, y: &[f64], k: usize) -> f64 {
        self.ln_pi_bar(form, y, k) - self.params.lambda * (t - self.params.t0)
    }

    /// The estimation error `e_p = x_p − x_i` of candidate `k` at `t` in `form`.
    #[inline]
    pub fn error(&self, form: Form, t: f64, y: &[f64], k: usize) -> [f64; 3] {
        let i = est(k);
        let stored = [y[i], y[i + 1], y[i + 2]];
        match form {
            Form::Linear => stored,
            Form::Log => {
                // sqrt(π_p) = e^{(v_p − λ(t − t0))/2}.
                let scale = (0.5 * (y[self.perf(k)] - self.params.lambda * (t - self.params.t0))).exp();
                stored.map(|c| c * scale)
            }
        }
    }

    /// Estimator `k` (`x_p = x_i + e_p`) with its error, at `(t, y)` in `form`.
    #[inline]
    pub fn estimate(&self, form: Form, t: f64, y: &[f64], k: usize) -> Estimate {
        self.estimate_at(form, t, y, k, &plant::view(y, self.circle()))
    }

    /// [`Self::estimate`] with the plant's coordinates `b` already computed.
    #[inline]
    pub fn estimate_at(&self, form: Form, t: f64, y: &[f64], k: usize, b: &Brockett) -> Estimate {
        let [ex, ey, ez] = self.error(form, t, y, k);
        Estimate {
            x: b.x + ex,
            y: b.y + ey,
            z: b.z + ez,
            ex,
            ey,
            ez,
        }
    }

    /// The applied control `w = ρ_σ` in `mode` at `(t, y)`.
    pub fn control(&self, mode: &SupervisorMode, t: f64, y: &[f64]) -> [f64; 2] {
        self.control_at(mode, t, y, &plant::view(y, self.circle()))
    }

    /// [`Self::control`] with the plant's coordinates `b` already computed.
    #[inline]
    pub fn control_at(&self, mode: &SupervisorMode, t: f64, y: &[f64], b: &Brockett) -> [f64; 2] {
        let e = self.estimate_at(mode.form, t, y, mode.index, b);
        let rho = plant::rho(&e, b, y, self.circle());
        candidate_rho(self.params.law, self.candidates[mode.index], &e, b.q, mode.s == 1, rho)
    }

    /// `argmin_p π_p`, ties to the lowest index.
    pub fn argmin(&self, y: &[f64]) -> usize {
        // `v_p` and `π̄_p` order the candidates as `π_p` does.
        let mut best = 0;
        for k in 1..self.n() {
            if y[self.perf(k)] < y[self.perf(best)] {
                best = k;
            }
        }
        best
    }

    /// The hysteresis guard: `v_σ − ln(1 + h) − min_p v_p` (log signals) or
    /// `π̄_σ − (1 + h) min_p π̄_p` (`π0 = 0`). Both are `≥ 0` exactly when
    /// `π_σ ≥ (1 + h) min_p π_p`.
    pub fn hysteresis(&self, form: Form, index: usize, y: &[f64]) -> f64 {
        let min = y[self.perf(self.argmin(y))];
        let at = y[self.perf(index)];
        match form {
            Form::Log => at - self.params.h.ln_1p() - min,
            Form::Linear => at - (1.0 + self.params.h) * min,
        }
    }

    /// The mode selected at a switching instant `t`: `σ := argmin π` and `s`
    /// by rule 2 (`r_σ ≠ 0 → s = 1`, else `s = 0` until `t + δ`).
    pub fn select(&self, form: Form, t: f64, y: &[f64]) -> SupervisorMode {
        let index = self.argmin(y);
        let r = self.estimate(form, t, y, index).r();
        let (s, deadline) = logic::regulation_flag(r, t, self.params.delta);
        SupervisorMode {
            sigma: self.candidates[index],
            index,
            s,
            deadline,
            form,
        }
    }

    /// When the change to log form is due, if it is still to come.
    fn change_due(&self, mode: &SupervisorMode) -> Option<f64> {
        (mode.form == Form::Linear && self.params.pi0 > 0.0).then_some(self.params.t0 + logic::SETTLED)
    }

    /// The exact change from linear to log form at `t`:
    /// `v_p = ln π̄_p`, `ê_p = e_p e^{(λ(t−t0) − v_p)/2}`.
    fn to_log_form(&self, t: f64, y: &mut [f64]) {
        let lt = self.params.lambda * (t - self.params.t0);
        for k in 0..self.n() {
            let v = y[self.perf(k)].ln();
            y[self.perf(k)] = v;
            let scale = (0.5 * (lt - v)).exp();
            y[est(k)..est(k) + 3].iter_mut().for_each(|c| *c *= scale);
        }
    }

    /// `x_p(t0)` of candidate `k` as the scenario gives it, for the plant
    /// coordinates `b`.
    fn start(init: &EstimatorInit, b: &Brockett, k: usize) -> [f64; 3] {
        match init {
            EstimatorInit::Plant => [b.x, b.y, b.z],
            EstimatorInit::Zero => [0.0; 3],
            EstimatorInit::Explicit(v) => v[k],
        }
    }

    /// The initial mode at `t0`: `σ := argmin π(t0)` (the lowest index, as
    /// every `π_p(t0)` is equal) and `s` by rule 2, with `r_σ(t0)` taken
    /// from the estimators' start itself, so that an exact `r_σ = 0` is seen
    /// exactly whatever form the state is in.
    pub fn initial_mode(&self, x_u: [f64; 3], init: &EstimatorInit, y0: &[f64]) -> SupervisorMode {
        let index = self.argmin(y0);
        let x_p = Self::start(init, &brockett(x_u[0], x_u[1], x_u[2]), index);
        let (s, deadline) = logic::regulation_flag(x_p[0].hypot(x_p[1]), self.params.t0, self.params.delta);
        SupervisorMode {
            sigma: self.candidates[index],
            index,
            s,
            deadline,
            form: Form::Linear,
        }
    }

    /// The initial state at `t0` from the plant pose, the estimators' start
    /// and `π_p(t0) = pi0` for every candidate, in linear form.
    pub fn initial_state(&self, x_u: [f64; 3], init: &EstimatorInit, pi0: f64) -> Vec<f64> {
        let mut y = vec![0.0; self.dim()];
        y[..3].copy_from_slice(&x_u);
        let b = brockett(x_u[0], x_u[1], x_u[2]);
        for k in 0..self.n() {
            let x_p = Self::start(init, &b, k);
            let e = [x_p[0] - b.x, x_p[1] - b.y, x_p[2] - b.z];
            y[est(k)..est(k) + 3].copy_from_slice(&e);
            let i = self.perf(k);
            y[i] = pi0;
        }
        if let Some(c) = self.circle() {
            y[c.index..c.index + 2].copy_from_slice(&c.initial(x_u));
        }
        y
    }
}

impl GridSupervisor {
    /// The check of a jump into `to` at `t` with `y = y(t⁺)`: with `π0 > 0`
    /// a switch can never leave the hysteresis test holding, so if it does
    /// the signals have lost precision and the run cannot be trusted.
    pub fn check_switch(&self, to: &SupervisorMode, cause: Cause<'_>, t: f64, y: &[f64]) -> Result<(), ModelError> {
        let holds = to.s == 1 && self.hysteresis(to.form, to.index, y) >= 0.0;
        if self.params.pi0 > 0.0 && matches!(cause, Cause::Guards(_)) && holds {
            let min = self.argmin(y);
            return Err(ModelError::new(logic::lost_precision(
                t,
                self.ln_pi_bar(to.form, y, to.index),
                self.ln_pi_bar(to.form, y, min),
                self.params.h.ln_1p(),
            )));
        }
        Ok(())
    }
}

impl HybridModel for GridSupervisor {
    type Mode = SupervisorMode;

    fn dim(&self) -> usize {
        3 + 4 * self.n() + self.circle().map_or(0, |_| Circle::STATES)
    }

    fn flow(&self, mode: &SupervisorMode, t: f64, y: &[f64], dy: &mut [f64]) {
        let circle = self.circle();
        let b = plant::view(y, circle);
        let w = self.control_at(mode, t, y, &b);
        let [u, v] = plant::flow(self.params.p_true, w, &b, dy);
        let lt = self.params.lambda * (t - self.params.t0);
        // e^{λ(t−t0)}, used only in linear form.
        let growth = if mode.form == Form::Linear { lt.exp() } else { 0.0 };
        // e^{(λ(t−t0) − v_p)/2} = 1/sqrt(π_p) of CHUNK candidates at a time,
        // evaluated together (`vexp`), used only in log form.
        const CHUNK: usize = 16;
        let mut inv = [0.0; CHUNK];
        for (c0, chunk) in self.candidates.chunks(CHUNK).enumerate() {
            let first = c0 * CHUNK;
            if mode.form == Form::Log {
                for (j, x) in inv[..chunk.len()].iter_mut().enumerate() {
                    *x = 0.5 * (lt - y[self.perf(first + j)]);
                }
                vexp::exp_in_place(&mut inv[..chunk.len()]);
            }
            for (j, &p) in chunk.iter().enumerate() {
                let k = first + j;
                // The estimator's forcing in error form; exactly 0 for p = p*.
                let df = control::f_p(p, w, b.q) - u;
                let dg = control::g_p(p, w) - v;
                let phi = [df, dg, b.x * dg - b.y * df].map(plant::flush_subnormal);
                let i = est(k);
                let e = [y[i], y[i + 1], y[i + 2]];
                let square = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
                let perf = self.perf(k);
                match mode.form {
                    Form::Log => {
                        // 1/sqrt(π_p); skipped where the forcing is zero, so that
                        // an underflowed π_p never makes 0·∞.
                        let forcing = if phi == [0.0; 3] {
                            [0.0; 3]
                        } else if inv[j].is_finite() {
                            phi.map(|c| c * inv[j])
                        } else {
                            // π_p below e^{−1418}: the product is in range
                            // while the factor is not.
                            let ln_inv = 0.5 * (lt - y[perf]);
                            phi.map(|c| {
                                if c == 0.0 {
                                    0.0
                                } else {
                                    c.signum() * (c.abs().ln() + ln_inv).exp()
                                }
                            })
                        };
                        let decay = -1.0 + 0.5 * (self.params.lambda - square);
                        for c in 0..3 {
                            dy[i + c] = decay * e[c] + forcing[c];
                        }
                        dy[perf] = square;
                    }
                    Form::Linear => {
                        for c in 0..3 {
                            dy[i + c] = -e[c] + phi[c];
                        }
                        dy[perf] = growth * square;
                    }
                }
            }
        }
        if let Some(c) = circle {
            c.flow(&b, u, v, dy);
        }
    }

    fn guards(&self, mode: &SupervisorMode, guards: &mut Vec<Guard>) {
        if mode.s == 1 {
            guards.push(Guard::jump_set("hysteresis"));
        }
    }

    fn eval_guards(&self, mode: &SupervisorMode, _t: f64, y: &[f64], g: &mut [f64]) {
        if mode.s == 1 {
            g[0] = self.hysteresis(mode.form, mode.index, y);
        }
    }

    fn time_event(&self, mode: &SupervisorMode, _t: f64) -> Option<f64> {
        match (mode.deadline, self.change_due(mode)) {
            (Some(d), Some(c)) => Some(d.min(c)),
            (d, c) => d.or(c),
        }
    }

    fn jump(
        &self,
        mode: &SupervisorMode,
        cause: Cause<'_>,
        t: f64,
        y: &mut [f64],
    ) -> Result<Transition<SupervisorMode>, ModelError> {
        let to = match cause {
            Cause::Guards(_) => self.select(mode.form, t, y),
            Cause::TimeEvent => {
                let mut to = mode.clone();
                if self.change_due(mode).is_some_and(|c| c <= t) {
                    self.to_log_form(t, y);
                    to.form = Form::Log;
                }
                // Rule 3: the end of the dwell; σ is kept.
                if mode.deadline.is_some_and(|d| d <= t) {
                    to.s = 1;
                    to.deadline = None;
                }
                to
            }
        };
        self.check_switch(&to, cause, t, y)?;
        Ok(Transition {
            label: logic::label(mode.s, to.s, cause),
            to,
            terminal: None,
        })
    }

    fn max_step(&self) -> Option<f64> {
        Some(logic::MAX_STEP)
    }
}

/// When the plant's `r = sqrt(x² + y²)` (Brockett coordinates) first comes
/// within `radius`, and from when on it stays within it until the end of
/// the run; interpolated linearly between samples.
pub fn neighbourhood_entry(trajectory: &hybridsim::trace::Trajectory, radius: f64) -> (Option<f64>, Option<f64>) {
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
