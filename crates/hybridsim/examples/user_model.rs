//! A user's hybrid model in its own file, written against the engine crate
//! alone (`hybridsim`, no other crate of the workspace, not even serde): a
//! car with a two-speed gearbox and a timed throttle cut. `cargo test`
//! compiles it as an example of the engine crate, whose only dependencies
//! are nalgebra, roots and thiserror.
//!
//! Run: `cargo run --release -p hybridsim --example user_model`.
//!
//! State `y = (v)`, the speed in m/s. The mode is the gear and whether the
//! throttle is open. Flow: `v' = force(gear, throttle)/m − c·v²/m`. Guards:
//! shift up when `v` rises through 20 m/s, down when it falls through 15 m/s
//! (crossings with a direction, so touching the threshold does nothing). A
//! time event closes the throttle 40 s after the start.

use hybridsim::model::{ModelError, Transition};
use hybridsim::{simulate, Outcome, Problem, SimOptions, Stop};
use hybridsim::{Cause, Direction, Guard, HybridModel};

/// The discrete state. Any `Clone + PartialEq + Debug` type works.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Drive {
    gear: u8,
    throttle: bool,
}

struct Car {
    mass: f64,
    drag: f64,
    force: [f64; 2],
    cut_at: f64,
}

impl HybridModel for Car {
    type Mode = Drive;

    fn dim(&self) -> usize {
        1
    }

    fn flow(&self, mode: &Drive, _t: f64, y: &[f64], dy: &mut [f64]) {
        let push = if mode.throttle {
            self.force[(mode.gear - 1) as usize]
        } else {
            0.0
        };
        dy[0] = (push - self.drag * y[0] * y[0]) / self.mass;
    }

    fn guards(&self, mode: &Drive, guards: &mut Vec<Guard>) {
        if mode.gear == 1 {
            guards.push(Guard::crossing("shift_up", Direction::Rising));
        } else {
            guards.push(Guard::crossing("shift_down", Direction::Falling));
        }
    }

    fn eval_guards(&self, mode: &Drive, _t: f64, y: &[f64], g: &mut [f64]) {
        g[0] = if mode.gear == 1 { y[0] - 20.0 } else { y[0] - 15.0 };
    }

    fn time_event(&self, mode: &Drive, _t: f64) -> Option<f64> {
        mode.throttle.then_some(self.cut_at)
    }

    fn jump(&self, mode: &Drive, cause: Cause<'_>, _t: f64, _y: &mut [f64]) -> Result<Transition<Drive>, ModelError> {
        Ok(Transition::to(match cause {
            Cause::TimeEvent => Drive {
                throttle: false,
                ..*mode
            },
            Cause::Guards(_) => Drive {
                gear: 3 - mode.gear,
                ..*mode
            },
        }))
    }
}

fn main() {
    let car = Car {
        mass: 1200.0,
        drag: 0.9,
        force: [6000.0, 3500.0],
        cut_at: 40.0,
    };
    let start = Drive {
        gear: 1,
        throttle: true,
    };
    let trace = match simulate(&car, Problem::new(start, 0.0, &[0.0], 120.0), &SimOptions::default()) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("cannot simulate: {e}");
            std::process::exit(2);
        }
    };
    for e in &trace.events {
        println!(
            "t = {:>9.5} s  {:<12} v = {:6.3} m/s  {:?} -> {:?}",
            e.t,
            if e.guards.is_empty() {
                "throttle cut".to_string()
            } else {
                e.guards.join("+")
            },
            e.y_minus[0],
            e.from,
            e.to
        );
    }
    assert!(matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })));
    println!(
        "v(120 s) = {:.3} m/s after {} events",
        trace.y_final[0],
        trace.events.len()
    );
}
