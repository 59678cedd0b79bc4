//! # hybridsim-models
//!
//! The generic built-in models of hybridsim — a bouncing ball, a
//! thermostat, the appendix's linear supervisor and JSON automata (feature
//! `automaton`) — each a `hybridsim::HybridModel` with its
//! `hybridsim_io::registry::ScenarioModel` entry, and [`MODELS`], the list
//! that names them for scenario files.
//!
//! Adding a model is one file here (the model and its entry) and one line
//! in [`MODELS`].

#![deny(missing_docs)]

#[cfg(feature = "automaton")]
pub mod automaton;
pub mod bouncing_ball;
pub mod linear;
pub mod thermostat;

pub use bouncing_ball::BouncingBall;
pub use thermostat::{Heater, Thermostat};

use hybridsim_io::registry::ScenarioModel;

/// The generic built-in models, as scenario files name them. One line per
/// model.
pub static MODELS: &[&dyn ScenarioModel] = &[
    #[cfg(feature = "automaton")]
    &automaton::scenario::AutomatonEntry,
    &bouncing_ball::BouncingBallEntry,
    &linear::scenario::LinearEntry,
    &thermostat::ThermostatEntry,
];
