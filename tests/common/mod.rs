//! A model assembled from closures, so that each test states its own flow,
//! guards and jumps in a few lines — through the public traits only.
#![allow(dead_code)]

use hybridsim::model::{Cause, Guard, HybridModel};
use hybridsim::model::{ModelError, Transition};

/// One test per integration method for the case `fn $case(method: Method)`:
/// the event guarantees hold whichever method takes the steps. (Used with
/// `#[macro_use] mod common;`.)
#[macro_export]
macro_rules! on_every_method {
    ($case:ident) => {
        mod $case {
            use hybridsim::options::Method;
            #[test]
            fn dopri5() {
                super::$case(Method::Dopri5)
            }
            #[test]
            fn dop853() {
                super::$case(Method::Dop853)
            }
            #[test]
            fn radau5() {
                super::$case(Method::Radau5)
            }
            #[test]
            fn rodas5p() {
                super::$case(Method::Rodas5p)
            }
            #[test]
            fn auto() {
                super::$case(Method::Auto)
            }
        }
    };
}

pub mod family;
pub mod law;
pub mod problems;
pub mod reference;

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
    fn jump(&self, mode: &u32, cause: Cause<'_>, t: f64, y: &mut [f64]) -> Result<Transition<u32>, ModelError> {
        Ok(Transition::to((self.jump)(*mode, cause, t, y)))
    }
}

/// Options with scalar tolerances.
pub fn options(rtol: f64, atol: f64) -> hybridsim::SimOptions {
    let mut o = hybridsim::SimOptions::default();
    o.step.rtol = hybridsim::Tolerance::Scalar(rtol);
    o.step.atol = hybridsim::Tolerance::Scalar(atol);
    o
}

/// SplitMix64: a small, fixed-seed generator for reproducible random cases.
pub struct SplitMix(pub u64);

impl SplitMix {
    /// A random start of the 3×3 grid scenario: a pose in
    /// [−2, 2] × [−2, 2] × [−3, 3] and each estimator in [−1, 1]³.
    pub fn grid_start(&mut self) -> ([f64; 3], Vec<[f64; 3]>) {
        let x0 = [
            self.uniform(-2.0, 2.0),
            self.uniform(-2.0, 2.0),
            self.uniform(-3.0, 3.0),
        ];
        let init = (0..9)
            .map(|_| {
                [
                    self.uniform(-1.0, 1.0),
                    self.uniform(-1.0, 1.0),
                    self.uniform(-1.0, 1.0),
                ]
            })
            .collect();
        (x0, init)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A parking scenario from a shipped file with some fields replaced.
pub fn parking(file: &str, edits: serde_json::Value) -> hybridsim_hlm1999::scenario::ParkingScenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join(file);
    let mut doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    if let serde_json::Value::Object(map) = edits {
        for (k, v) in map {
            doc[k] = v;
        }
    }
    hybridsim_io::scenario::parse_typed(
        &hybridsim_hlm1999::scenario::ParkingEntry,
        &path,
        &serde_json::to_vec(&doc).unwrap(),
        &[],
    )
    .unwrap()
}

/// Runs a parking scenario; returns the setup and the trace.
pub fn run_parking(
    s: &hybridsim_hlm1999::scenario::ParkingScenario,
) -> (
    hybridsim_hlm1999::config::ParkingSetup,
    hybridsim::Trace<hybridsim_hlm1999::SupervisorMode>,
) {
    let hybridsim_hlm1999::config::Validated::Grid(p) = &*s.model else {
        panic!("a grid parking scenario")
    };
    let trace = hybridsim::simulate(
        &p.model,
        hybridsim::Problem::new(p.mode0.clone(), s.t0, &p.y0, s.t_end),
        &s.options,
    )
    .unwrap();
    (p.clone(), trace)
}

/// A box scenario from a shipped file with some fields replaced.
pub fn box_scenario(
    file: &str,
    edits: serde_json::Value,
) -> (
    hybridsim_hlm1999::scenario::ParkingScenario,
    hybridsim_hlm1999::config::BoxSetup,
) {
    let s = parking(file, edits);
    let hybridsim_hlm1999::config::Validated::Box(b) = &*s.model else {
        panic!("a box scenario")
    };
    let b = b.clone();
    (s, b)
}

/// The thermostat of models/thermostat.json.
pub const ROOM: hybridsim_models::Thermostat = hybridsim_models::Thermostat {
    rate: 0.5,
    ambient: 10.0,
    heater: 30.0,
    low: 18.0,
    high: 22.0,
};
