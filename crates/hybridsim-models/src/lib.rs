//! # hybridsim-models
//!
//! The generic built-in models of hybridsim — a bouncing ball, a
//! thermostat, the appendix's linear supervisor and JSON automata (feature
//! `automaton`) — each a `hybridsim::HybridModel` with its
//! `hybridsim_io::registry::ScenarioModel` entry, and [`MODELS`], the list
//! that names them for scenario files.
//!
//! Adding a model is one file here (the model and its entry) and one line
//! in the `builtins!` list of this file (`module => entry`), which declares
//! the module and adds the entry to [`MODELS`].

#![deny(missing_docs)]

use hybridsim_io::registry::ScenarioModel;

/// Declares the built-in models, one line each — `module => entry` — which
/// declares the module and lists its entry in [`MODELS`], so the two
/// cannot drift apart.
macro_rules! builtins {
    ($($(#[$attr:meta])* $module:ident => $entry:path),* $(,)?) => {
        $($(#[$attr])* pub mod $module;)*

        /// The generic built-in models, as scenario files name them.
        pub static MODELS: &[&dyn ScenarioModel] = &[$($(#[$attr])* &$entry),*];
    };
}

builtins! {
    #[cfg(feature = "automaton")]
    automaton => automaton::scenario::AutomatonEntry,
    bouncing_ball => bouncing_ball::BouncingBallEntry,
    linear => linear::scenario::LinearEntry,
    thermostat => thermostat::ThermostatEntry,
}

pub use bouncing_ball::BouncingBall;
pub use thermostat::{Heater, Thermostat};
