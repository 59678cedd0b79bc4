//! The four shipped stiff models, with the parameters of their files.

use crate::Hybrid;

const MU: f64 = 1000.0;

/// `models/stiff-vanderpol-relay.json`: modes 0 = right, 1 = left. Its
/// guard `x` fires falling in mode 0 and rising in mode 1, written here as
/// two guards with one direction each.
pub struct VanDerPolRelay;

impl Hybrid for VanDerPolRelay {
    fn dim(&self) -> usize {
        2
    }
    fn guards(&self) -> usize {
        2
    }
    fn start(&self) -> (Vec<f64>, usize) {
        (vec![2.0, 0.0], 0)
    }
    fn span(&self) -> (f64, f64, f64) {
        (3000.0, 1e-6, 1e-8)
    }
    fn flow(&self, _m: usize, _t: f64, x: &[f64], dy: &mut [f64]) {
        dy[0] = x[1];
        dy[1] = MU * (1.0 - x[0] * x[0]) * x[1] - x[0];
    }
    fn jac_v(&self, _m: usize, _t: f64, x: &[f64], v: &[f64], y: &mut [f64]) {
        y[0] = v[1];
        y[1] = (-2.0 * MU * x[0] * x[1] - 1.0) * v[0] + MU * (1.0 - x[0] * x[0]) * v[1];
    }
    fn eval_guards(&self, m: usize, _t: f64, x: &[f64], g: &mut [f64]) {
        // Guard 0: to_left (falling, mode 0); guard 1: to_right (rising, mode 1).
        g[0] = if m == 0 { x[0] } else { 1.0 };
        g[1] = if m == 1 { x[0] } else { -1.0 };
    }
    fn direction(&self, i: usize) -> f64 {
        if i == 0 {
            -1.0
        } else {
            1.0
        }
    }
    fn jump(&self, m: usize, _i: usize, _x: &mut [f64]) -> usize {
        1 - m
    }
    fn timer(&self, _m: usize, _entered: f64, _ticks: u64) -> Option<f64> {
        None
    }
    fn tick(&self, m: usize, _x: &mut [f64]) -> (usize, bool) {
        (m, false)
    }
}

/// `models/stiff-buck-converter.json`: modes 0 = on, 1 = off, 2 = dcm;
/// state (iL, vC, c).
pub struct Buck;

const VIN: f64 = 12.0;
const L: f64 = 20e-6;
const C: f64 = 100e-6;
const R: f64 = 10.0;
const RON: f64 = 1e-5;
const ROFF: f64 = 1e5;
const PERIOD: f64 = 1e-4;
const DUTY: f64 = 0.4;

fn resistances(m: usize) -> (f64, f64) {
    match m {
        0 => (RON, ROFF),
        1 => (ROFF, RON),
        _ => (ROFF, ROFF),
    }
}

impl Hybrid for Buck {
    fn dim(&self) -> usize {
        3
    }
    fn guards(&self) -> usize {
        3
    }
    fn start(&self) -> (Vec<f64>, usize) {
        (vec![0.0, 0.0, 0.0], 0)
    }
    fn span(&self) -> (f64, f64, f64) {
        (0.02, 1e-6, 1e-9)
    }
    fn flow(&self, m: usize, _t: f64, x: &[f64], dy: &mut [f64]) {
        let (rs, rd) = resistances(m);
        let va = (VIN / rs - x[0]) / (1.0 / rs + 1.0 / rd);
        dy[0] = (va - x[1]) / L;
        dy[1] = (x[0] - x[1] / R) / C;
        dy[2] = 1.0;
    }
    fn jac_v(&self, m: usize, _t: f64, _x: &[f64], v: &[f64], y: &mut [f64]) {
        let (rs, rd) = resistances(m);
        let k = 1.0 / (1.0 / rs + 1.0 / rd);
        y[0] = (-k * v[0] - v[1]) / L;
        y[1] = (v[0] - v[1] / R) / C;
        y[2] = 0.0;
    }
    fn eval_guards(&self, m: usize, _t: f64, x: &[f64], g: &mut [f64]) {
        // 0: switch_off (on, rising); 1: diode_off (off, falling);
        // 2: switch_on (off or dcm, rising).
        g[0] = if m == 0 { x[2] - DUTY * PERIOD } else { -1.0 };
        g[1] = if m == 1 { x[0] } else { 1.0 };
        g[2] = if m != 0 { x[2] - PERIOD } else { -1.0 };
    }
    fn direction(&self, i: usize) -> f64 {
        if i == 1 {
            -1.0
        } else {
            1.0
        }
    }
    fn jump(&self, _m: usize, i: usize, x: &mut [f64]) -> usize {
        match i {
            0 => 1,
            1 => 2,
            _ => {
                x[2] = 0.0;
                0
            }
        }
    }
    fn timer(&self, _m: usize, _entered: f64, _ticks: u64) -> Option<f64> {
        None
    }
    fn tick(&self, m: usize, _x: &mut [f64]) -> (usize, bool) {
        (m, false)
    }
}

/// `models/stiff-robertson-dosing.json`: modes 0 = dosing, 1 = closed.
pub struct Robertson;

impl Hybrid for Robertson {
    fn dim(&self) -> usize {
        3
    }
    fn guards(&self) -> usize {
        1
    }
    fn start(&self) -> (Vec<f64>, usize) {
        (vec![1.0, 0.0, 0.0], 0)
    }
    fn span(&self) -> (f64, f64, f64) {
        (400.0, 1e-6, 1e-10)
    }
    fn flow(&self, _m: usize, _t: f64, x: &[f64], dy: &mut [f64]) {
        let (a, b, c) = (x[0], x[1], x[2]);
        dy[0] = -0.04 * a + 1e4 * b * c;
        dy[1] = 0.04 * a - 1e4 * b * c - 3e7 * b * b;
        dy[2] = 3e7 * b * b;
    }
    fn jac_v(&self, _m: usize, _t: f64, x: &[f64], v: &[f64], y: &mut [f64]) {
        let (b, c) = (x[1], x[2]);
        y[0] = -0.04 * v[0] + 1e4 * c * v[1] + 1e4 * b * v[2];
        y[1] = 0.04 * v[0] - (1e4 * c + 6e7 * b) * v[1] - 1e4 * b * v[2];
        y[2] = 6e7 * b * v[1];
    }
    fn eval_guards(&self, m: usize, _t: f64, x: &[f64], g: &mut [f64]) {
        g[0] = if m == 0 { x[2] - 0.9 } else { -1.0 };
    }
    fn direction(&self, _i: usize) -> f64 {
        1.0
    }
    fn jump(&self, _m: usize, _i: usize, _x: &mut [f64]) -> usize {
        1
    }
    fn timer(&self, m: usize, entered: f64, ticks: u64) -> Option<f64> {
        (m == 0).then(|| entered + (ticks + 1) as f64 * 20.0)
    }
    fn tick(&self, m: usize, x: &mut [f64]) -> (usize, bool) {
        x[0] += 0.2;
        (m, true)
    }
}

/// `models/stiff-ball-floor.json`: modes 0 = air, 1 = contact.
pub struct BallFloor;

const G: f64 = 9.81;
const K: f64 = 1e7;
const DAMPING: f64 = 1e5;

impl Hybrid for BallFloor {
    fn dim(&self) -> usize {
        2
    }
    fn guards(&self) -> usize {
        2
    }
    fn start(&self) -> (Vec<f64>, usize) {
        (vec![1.0, 0.0], 0)
    }
    fn span(&self) -> (f64, f64, f64) {
        (10.0, 1e-6, 1e-9)
    }
    fn flow(&self, m: usize, _t: f64, x: &[f64], dy: &mut [f64]) {
        dy[0] = x[1];
        dy[1] = if m == 0 { -G } else { -G - K * x[0] - DAMPING * x[1] };
    }
    fn jac_v(&self, m: usize, _t: f64, _x: &[f64], v: &[f64], y: &mut [f64]) {
        y[0] = v[1];
        y[1] = if m == 0 { 0.0 } else { -K * v[0] - DAMPING * v[1] };
    }
    fn eval_guards(&self, m: usize, _t: f64, x: &[f64], g: &mut [f64]) {
        // 0: impact (air, falling); 1: lift_off (contact, falling).
        g[0] = if m == 0 { x[0] } else { 1.0 };
        g[1] = if m == 1 { -K * x[0] - DAMPING * x[1] } else { 1.0 };
    }
    fn direction(&self, _i: usize) -> f64 {
        -1.0
    }
    fn jump(&self, m: usize, _i: usize, _x: &mut [f64]) -> usize {
        1 - m
    }
    fn timer(&self, m: usize, entered: f64, _ticks: u64) -> Option<f64> {
        (m == 1).then_some(entered + 0.5)
    }
    fn tick(&self, _m: usize, x: &mut [f64]) -> (usize, bool) {
        x[1] = 4.0;
        (0, false)
    }
}
