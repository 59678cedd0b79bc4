//! The steppable driver against the one-call run: stepping a simulation by
//! hand gives the same jumps, at the same instants bit for bit, the same
//! outcome and the same final state as `simulate`, and its steps tile the
//! time axis (each starts where the last ended).

use crate::common;

use hybridsim::{simulate, Outcome, Problem, SimOptions, Simulation, Step, Stop};
use hybridsim_models::bouncing_ball::BallMode;
use hybridsim_models::{BouncingBall, Heater};

/// Steps `sim` to its stop; returns the instants of the jumps it reported,
/// how many flow steps it made, and the outcome.
fn step_through<M: hybridsim::HybridModel>(mut sim: Simulation<'_, M>) -> (Vec<f64>, usize, Outcome<M::Mode>) {
    let mut jumps = Vec::new();
    let mut flows = 0;
    let mut t = sim.t();
    loop {
        match sim.step() {
            Step::Flow { t_old, t_new } => {
                assert_eq!(t_old, t, "a flow step starts where the last step ended");
                assert!(t_new > t_old, "a flow step moves forward");
                t = t_new;
                flows += 1;
            }
            Step::Jump { t_old, t: at, events } => {
                assert_eq!(t_old, t, "the flow to a jump starts where the last step ended");
                assert!(at >= t_old);
                assert!(!events.is_empty(), "a jump step reports its events");
                for e in events {
                    assert_eq!(e.t, at, "every event of the instant is at it");
                    jumps.push(e.t);
                }
                t = at;
            }
            Step::Stop(outcome) => return (jumps, flows, outcome.clone()),
        }
        assert_eq!(sim.t(), t, "the simulation's time is the last step's end");
    }
}

#[test]
fn stepping_the_ball_by_hand_is_the_one_call_run() {
    let ball = BouncingBall {
        gravity: 9.81,
        restitution: 0.7,
    };
    let options = SimOptions::default();
    // The impacts accumulate at t1·(1 + e)/(1 − e) ≈ 5.7 < 8: a Zeno stop.
    let problem = || Problem::new(BallMode::Flight, 0.0, &[5.0, 0.0], 8.0);
    let trace = simulate(&ball, problem(), &options).unwrap();
    let (jumps, flows, outcome) = step_through(Simulation::new(&ball, problem(), &options).unwrap());
    let expected: Vec<f64> = trace.events.iter().map(|e| e.t).collect();
    assert!(expected.len() > 5, "{} impacts", expected.len());
    assert_eq!(jumps, expected);
    assert_eq!(outcome, trace.outcome);
    assert!(matches!(outcome, Outcome::Stop(Stop::Zeno { .. })), "{outcome:?}");
    assert!(flows > 0);
    // And the impacts are the closed form's.
    for (t, exact) in jumps.iter().zip(ball.impact_times(5.0, 0.0, jumps.len())) {
        assert!((t - exact).abs() < 1e-8, "impact at {t}, closed form {exact}");
    }
}

#[test]
fn a_stepped_run_ends_where_the_one_call_run_ends() {
    let options = SimOptions::default();
    let problem = || Problem::new(Heater::On, 0.0, &[19.0], 30.0);
    let trace = simulate(&common::ROOM, problem(), &options).unwrap();
    let mut sim = Simulation::new(&common::ROOM, problem(), &options).unwrap();
    // A few steps by hand, then the rest in one go: the same run.
    for _ in 0..3 {
        assert!(!matches!(sim.step(), Step::Stop(_)));
    }
    let rest = sim.finish();
    assert_eq!(rest.t_final, trace.t_final);
    assert_eq!(rest.y_final, trace.y_final);
    assert_eq!(rest.mode_final, trace.mode_final);
    assert_eq!(
        rest.events.iter().map(|e| e.t).collect::<Vec<_>>(),
        trace.events.iter().map(|e| e.t).collect::<Vec<_>>()
    );
    assert_eq!(rest.trajectory.t, trace.trajectory.t);
    // The stop is reported again on every later call.
    let mut sim = Simulation::new(&common::ROOM, problem(), &options).unwrap();
    while !matches!(sim.step(), Step::Stop(_)) {}
    assert!(matches!(sim.step(), Step::Stop(Outcome::Stop(Stop::Completed { .. }))));
}

#[test]
fn a_terminal_jump_is_reported_as_a_jump_before_the_stop() {
    let doc = serde_json::json!({
        "model": "automaton",
        "variables": [{"name": "x", "init": 0.0}],
        "modes": [{"name": "a", "flow": {"x": "1"}}],
        "edges": [{"name": "end", "from": "a", "to": "a", "guard": "x - 1.5", "kind": "rising", "terminal": true}],
        "initial_mode": "a",
        "t_end": 5.0
    });
    let s = hybridsim_io::scenario::parse_typed(
        &hybridsim_models::automaton::scenario::AutomatonEntry,
        std::path::Path::new("terminal.json"),
        doc.to_string().as_bytes(),
        &[],
    )
    .unwrap();
    let a = &*s.model;
    let mut sim = Simulation::new(a, Problem::new(a.mode0(0.0), 0.0, &a.init, s.t_end), &s.options).unwrap();
    let mut jumps = Vec::new();
    let outcome = loop {
        match sim.step() {
            Step::Jump { t, events, .. } => {
                assert_eq!(events.len(), 1);
                assert_eq!(events.get(0).unwrap().label, Some("end"));
                jumps.push(t);
            }
            Step::Flow { .. } => {}
            Step::Stop(outcome) => break outcome.clone(),
        }
    };
    // x = t crosses 1.5 at t = 1.5: one jump, then the stop it causes.
    assert_eq!(jumps.len(), 1);
    assert!((jumps[0] - 1.5).abs() < 1e-12, "{}", jumps[0]);
    let Outcome::Stop(Stop::Terminal { t, by }) = outcome else {
        panic!("expected a terminal stop, got {outcome:?}")
    };
    assert_eq!((t, by.as_str()), (jumps[0], "end"));
}
