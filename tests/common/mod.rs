//! A model assembled from closures, so that each test states its own flow,
//! guards and jumps in a few lines — through the public traits only.
#![allow(dead_code)]

use hybridsim::model::{Cause, Guard, HybridModel};

type FlowFn = Box<dyn Fn(u32, f64, &[f64], &mut [f64])>;
type GuardFn = Box<dyn Fn(u32, f64, &[f64], &mut [f64])>;
type JumpFn = Box<dyn Fn(u32, Cause<'_>, f64, &mut [f64]) -> u32>;
type TimeFn = Box<dyn Fn(u32, f64) -> Option<f64>>;

/// Modes are numbered; the guards are the same in every mode.
pub struct Closures {
    pub dim: usize,
    pub flow: FlowFn,
    pub guards: Vec<Guard>,
    pub eval: GuardFn,
    pub jump: JumpFn,
    pub time: TimeFn,
}

impl Closures {
    pub fn new(dim: usize, flow: impl Fn(u32, f64, &[f64], &mut [f64]) + 'static) -> Self {
        Closures {
            dim,
            flow: Box::new(flow),
            guards: Vec::new(),
            eval: Box::new(|_, _, _, _| {}),
            jump: Box::new(|m, _, _, _| m + 1),
            time: Box::new(|_, _| None),
        }
    }

    pub fn guards(mut self, guards: Vec<Guard>, eval: impl Fn(u32, f64, &[f64], &mut [f64]) + 'static) -> Self {
        self.guards = guards;
        self.eval = Box::new(eval);
        self
    }

    pub fn jump(mut self, jump: impl Fn(u32, Cause<'_>, f64, &mut [f64]) -> u32 + 'static) -> Self {
        self.jump = Box::new(jump);
        self
    }

    pub fn time(mut self, time: impl Fn(u32, f64) -> Option<f64> + 'static) -> Self {
        self.time = Box::new(time);
        self
    }
}

impl HybridModel for Closures {
    type Mode = u32;
    fn dim(&self) -> usize {
        self.dim
    }
    fn flow(&self, mode: &u32, t: f64, y: &[f64], dy: &mut [f64]) {
        (self.flow)(*mode, t, y, dy)
    }
    fn guards(&self, _mode: &u32, guards: &mut Vec<Guard>) {
        guards.clone_from(&self.guards);
    }
    fn eval_guards(&self, mode: &u32, t: f64, y: &[f64], g: &mut [f64]) {
        (self.eval)(*mode, t, y, g)
    }
    fn time_event(&self, mode: &u32, t: f64) -> Option<f64> {
        (self.time)(*mode, t)
    }
    fn jump(&self, mode: &u32, cause: Cause<'_>, t: f64, y: &mut [f64]) -> u32 {
        (self.jump)(*mode, cause, t, y)
    }
}

/// Options with scalar tolerances.
pub fn options(rtol: f64, atol: f64) -> hybridsim::SimOptions {
    let mut o = hybridsim::SimOptions::default();
    o.step.rtol = hybridsim::Tolerance::Scalar(rtol);
    o.step.atol = hybridsim::Tolerance::Scalar(atol);
    o
}
