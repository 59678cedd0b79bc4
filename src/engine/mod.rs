//! The engine: everything needed to simulate a hybrid model, and nothing
//! that knows a particular model or a file format.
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

pub mod dense;
pub mod interval;
pub mod locator;
pub mod method;
pub mod model;
pub mod norm;
pub mod options;
pub mod root;
pub mod simulator;
pub mod sink;
pub mod stepper;
pub mod tableau;
pub mod trace;
