//! Built-in models, used by the tests, the benches and the command line.

#[cfg(feature = "automaton")]
pub mod automaton;
pub mod bouncing_ball;
pub mod linear;
pub mod parking;
pub mod registry;
pub mod thermostat;

pub use bouncing_ball::BouncingBall;
pub use thermostat::{Heater, Thermostat};
