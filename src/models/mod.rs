//! Built-in models, used by the tests, the benches and the command line.

pub mod bouncing_ball;
pub mod thermostat;

pub use bouncing_ball::BouncingBall;
pub use thermostat::{Heater, Thermostat};
