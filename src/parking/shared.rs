//! The state-shared supervisor for a box of candidates (Section 5; MODEL.md
//! section 7): one shared estimator of 8 states (30) replaces the family, the
//! performance signal is a convex quadratic in `p` with 6 coefficients, and
//! `σ` is a point of the box found by exact minimization.
//!
//! State layout (17): `[x1, x2, θ, a0, a1, a2, b0, b2, c0, c1, c2,
//! Π̄0, Π̄1, Π̄2, Π̄11, Π̄12, Π̄22]` with `a0 = x̂1 − x`, `a1 = x̂2`, `a2 = x̂3`,
//! `b0 = ŷ1 − y`, `b2 = ŷ2`, `c0 = ẑ1 − z`, `c1 = ẑ2`, `c2 = ẑ3`, so that the
//! errors are affine in `p`: `x̃_p = a0 + a1 p1 + a2 p2`, `ỹ_p = b0 + b2 p2`,
//! `z̃_p = c0 + c1 p1 + c2 p2`. Storing `x̂1 − x` rather than `x̂1` keeps the
//! error of `p*` free of the cancellation described in the module above;
//! `Π̄_m = e^{λ(t − t_e)} Π_m` as there.

use super::boxmin::{self, Coefficients};
use super::control::{self, brockett, candidate, Brockett, Estimate, Regulation};
use super::{logic, SupervisorState};
use crate::model::{Cause, Guard, HybridModel};
use serde::Serialize;
use std::borrow::Cow;

/// The box supervisor's discrete state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoxMode {
    /// The selected candidate `σ`, a point of the box.
    pub sigma: [f64; 2],
    /// `s = 1`: regulate; `s = 0`: escape until the deadline.
    pub s: u8,
    /// The end of the dwell interval while `s = 0`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deadline: Option<f64>,
    /// Number of common rescalings of `Π̄` so far.
    #[serde(skip)]
    pub epoch: u32,
}

impl SupervisorState for BoxMode {
    fn sigma(&self) -> [f64; 2] {
        self.sigma
    }
    fn s(&self) -> u8 {
        self.s
    }
}

/// How the shared estimator starts.
#[derive(Debug, Clone, PartialEq)]
pub enum SharedInit {
    /// `x̂1 = x`, `ŷ1 = y`, `ẑ1 = z`, the rest 0: every `x_p` at the plant.
    Plant,
    /// All 8 shared states 0.
    Zero,
    /// `[x̂1, x̂2, x̂3, ŷ1, ŷ2, ẑ1, ẑ2, ẑ3]`.
    Explicit([f64; 8]),
}

/// First index of the shared estimator and of the coefficients.
pub const EST: usize = 3;
/// First index of `Π̄`.
pub const PI: usize = 11;

/// The supervisor on a box `P = [a1, b1] × [a2, b2]`.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxSupervisor {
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

impl BoxSupervisor {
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

impl HybridModel for BoxSupervisor {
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
        let u = control::f_p(self.p_true, w, b.q);
        let v = control::g_p(self.p_true, w);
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

    fn jump(&self, mode: &BoxMode, cause: Cause<'_>, t: f64, y: &mut [f64]) -> BoxMode {
        match cause {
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
        }
    }

    fn label(&self, from: &BoxMode, to: &BoxMode, cause: Cause<'_>, _t: f64) -> Option<Cow<'static, str>> {
        logic::label(from.s, to.s, cause)
    }
}
