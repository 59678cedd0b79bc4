//! # hybridsim
//!
//! Simulation of hybrid systems — continuous flows, guards, jumps and timers
//! — that finds every switching instant to the resolution of the time axis.
//!
//! This crate is the engine alone: everything needed to simulate a hybrid
//! model, and nothing that knows a particular model, a file format or a
//! process. Scenario files, reports and sweeps are `hybridsim-io`; the
//! built-in models `hybridsim-models`; the 1999 parking supervisor
//! `hybridsim-hlm1999`; the command `hybridsim-cli`.
//!
//! Layers, each in its own module:
//! [`tableau`] (the methods' coefficients as data) → [`method`] (each
//! integration method a type: one trial step, its error estimate and
//! step-size control, its dense output) → [`stepper`] (one accepted step of
//! any method) → [`dense`] (the step's interpolant) → [`locator`] (guard
//! events on an interpolant, refined by [`root`]) → [`simulator`] (modes,
//! guards, jumps, time events, event iteration, Zeno and chattering
//! detection) → [`sink`] (where samples go: kept, decimated, streamed or
//! dropped) and [`trace`] (events, statistics, outcome). Models
//! reach the engine only through the traits in [`model`]; [`options`] holds
//! the settings and [`norm`] the error norm.
//!
//! Dependencies: nalgebra (the implicit methods' linear algebra), `roots`
//! (the bracketing root finder's regula falsi, the user's choice) and
//! `thiserror` (derives only: no run-time code). serde is the optional
//! feature `serde`: with it, options deserialize and traces, events and
//! outcomes serialize.
//!
//! ## Writing a model
//!
//! A ball that bounces off the floor `height = 0` with restitution 0.5:
//!
//! ```
//! use hybridsim::model::{Cause, Guard, HybridModel, ModelError, Transition};
//! use hybridsim::{simulate, Outcome, Stop, Problem, SimOptions};
//!
//! struct Ball;
//!
//! impl HybridModel for Ball {
//!     type Mode = u8; // one mode; any `Clone + PartialEq + Debug`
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
//!     fn jump(&self, m: &u8, _c: Cause<'_>, _t: f64, y: &mut [f64]) -> Result<Transition<u8>, ModelError> {
//!         y[1] = -0.5 * y[1];
//!         Ok(Transition::to(*m))
//!     }
//! }
//!
//! let trace = simulate(&Ball, Problem::new(0, 0.0, &[1.0, 0.0], 2.0), &SimOptions::default()).unwrap();
//! let t1 = (2.0_f64 / 9.81).sqrt(); // first impact, in closed form
//! assert!((trace.events.times()[0] - t1).abs() < 1e-9);
//! // The impacts accumulate at t1·(1 + e)/(1 − e) = 3·t1 < 2: Zeno behaviour.
//! match trace.outcome {
//!     Outcome::Stop(Stop::Zeno { t_accumulation, .. }) => assert!((t_accumulation - 3.0 * t1).abs() < 1e-3),
//!     other => panic!("expected Zeno, got {other:?}"),
//! }
//! ```

#![deny(missing_docs)]

pub mod dense;
pub mod event_log;
pub mod interval;
pub mod locator;
pub mod method;
pub mod model;
pub mod name;
pub mod norm;
pub mod options;
pub mod root;
pub mod simulator;
pub mod sink;
pub mod step;
pub mod stepper;
pub mod tableau;
pub mod trace;

/// The README's examples, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;

/// The book's chapter on writing a model in Rust, compiled and run as
/// doctests.
#[cfg(doctest)]
#[doc = include_str!("../../../book/src/writing-a-model.md")]
pub struct WritingAModelDoctests;

pub use event_log::{Event, EventLog, GuardNames};
pub use model::{Cause, Direction, Guard, GuardKind, HybridModel, ModelError, Transition};
pub use name::Name;
pub use options::{EventOptions, OutputOptions, SimOptions, StepControl, Tolerance};
pub use simulator::{simulate, Problem, SetupError, Simulation, Step};
pub use trace::{EventKind, Outcome, OutputError, SimError, Stats, Stop, Trace, Trajectory};
