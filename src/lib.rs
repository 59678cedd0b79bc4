//! # hybridsim
//!
//! Simulation of hybrid systems — continuous flows, guards, jumps and timers
//! — that finds every switching instant to the resolution of the time axis.
//!
//! The crate is in three layers, each a module:
//! - [`engine`]: the model traits, the Dormand–Prince stepper with dense
//!   output, the event locator and the hybrid simulator, and the trace it
//!   returns. It imports no model and no file format; its public API is
//!   re-exported here.
//! - [`models`]: the built-in models (bouncing ball, thermostat, the parking
//!   supervisor, the appendix's linear supervisor, JSON automata) and the
//!   [`models::registry`] that names them for scenario files.
//! - [`io`]: scenario files, run reports, figures and the Fig. 4 command.
//!
//! The model that the parking supervisor implements is written up in
//! `book/src/model.md` of the repository.
//!
//! ## Writing a model
//!
//! A ball that bounces off the floor `height = 0` with restitution 0.5:
//!
//! ```
//! use hybridsim::engine::model::{Cause, Guard, HybridModel};
//! use hybridsim::{simulate, Outcome, SimOptions};
//!
//! struct Ball;
//!
//! impl HybridModel for Ball {
//!     type Mode = u8; // one mode; any `Clone + PartialEq + Debug + Serialize`
//!     fn dim(&self) -> usize { 2 }
//!     fn flow(&self, _m: &u8, _t: f64, y: &[f64], dy: &mut [f64]) {
//!         dy[0] = y[1];   // height' = velocity
//!         dy[1] = -9.81;  // velocity' = −g
//!     }
//!     fn guards(&self, _m: &u8, guards: &mut Vec<Guard>) {
//!         guards.push(Guard::jump_set("floor")); // fires while g ≥ 0
//!     }
//!     fn eval_guards(&self, _m: &u8, _t: f64, y: &[f64], g: &mut [f64]) {
//!         g[0] = (-y[0]).min(-y[1]); // height ≤ 0 and falling
//!     }
//!     fn jump(&self, m: &u8, _c: Cause<'_>, _t: f64, y: &mut [f64]) -> u8 {
//!         y[1] = -0.5 * y[1];
//!         *m
//!     }
//! }
//!
//! let trace = simulate(&Ball, 0, 0.0, &[1.0, 0.0], 2.0, &SimOptions::default()).unwrap();
//! let t1 = (2.0_f64 / 9.81).sqrt(); // first impact, in closed form
//! assert!((trace.events[0].t - t1).abs() < 1e-9);
//! // The impacts accumulate at t1·(1 + e)/(1 − e) = 3·t1 < 2: Zeno behaviour.
//! match trace.outcome {
//!     Outcome::Zeno { t_accumulation, .. } => assert!((t_accumulation - 3.0 * t1).abs() < 1e-3),
//!     other => panic!("expected Zeno, got {other:?}"),
//! }
//! ```

#![deny(missing_docs)]

pub mod engine;
pub mod io;
pub mod models;

/// The README's examples, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

/// The book's chapter on writing a model in Rust, compiled and run as
/// doctests.
#[cfg(doctest)]
#[doc = include_str!("../book/src/writing-a-model.md")]
pub struct WritingAModelDoctests;

/// The guide to adding a model, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../book/src/adding-a-model.md")]
pub struct AddingAModelDoctests;

pub use engine::model::{Cause, Direction, Guard, GuardKind, HybridModel};
pub use engine::options::{EventOptions, OutputOptions, SimOptions, StepControl, Tolerance};
pub use engine::simulator::{simulate, simulate_keeping, simulate_with, SetupError};
pub use engine::trace::{EventKind, EventRecord, Outcome, SimError, Stats, Trace, Trajectory};
