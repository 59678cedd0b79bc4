//! Event location and event iteration, each case against a closed form.

use crate::common;

use common::{options, Closures};
use hybridsim::model::{Cause, Direction, Guard};
use hybridsim::trace::SampleKind;
use hybridsim::{simulate, EventKind, Outcome, Problem, SimError, Stop};
use std::f64::consts::PI;

fn event_times<M>(trace: &hybridsim::Trace<M>) -> Vec<f64> {
    trace.events.iter().map(|e| e.t).collect()
}

fn assert_times(got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "event times {got:?}, expected {want:?}");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tol,
            "event {k}: {g} vs {w} (|Δ| = {:e})",
            (g - w).abs()
        );
    }
}

fn decay() -> Closures {
    Closures::new(1, |_, _, y, dy| dy[0] = -y[0])
}

#[test]
fn exponential_decay_crosses_one_half_at_ln_2() {
    let model = decay()
        .guards(vec![Guard::crossing("half", Direction::Falling)], |_, _, y, g| {
            g[0] = y[0] - 0.5
        })
        .jump(|m, _, _, _| m);
    let trace = simulate(&model, Problem::new(0, 0.0, &[1.0], 2.0), &options(1e-10, 1e-12)).unwrap();
    assert_times(&event_times(&trace), &[2f64.ln()], 1e-9);
}

#[test]
fn exponential_decay_enters_a_jump_set_at_ln_2() {
    let model = decay().guards(vec![Guard::jump_set("below_half")], |m, _, y, g| {
        // Mode 1 has left the set for good.
        g[0] = if m == 0 { 0.5 - y[0] } else { -1.0 }
    });
    let trace = simulate(&model, Problem::new(0, 0.0, &[1.0], 2.0), &options(1e-10, 1e-12)).unwrap();
    assert_times(&event_times(&trace), &[2f64.ln()], 1e-9);
    // The reported time is the far side of the bracket: the guard holds there.
    assert!(0.5 - trace.events.get(0).unwrap().y_minus[0] >= 0.0);
}

/// y = cos t from (1, 0): zeros at π/2 (falling), 3π/2 (rising), 5π/2 (falling).
fn oscillator(direction: Direction) -> Closures {
    Closures::new(2, |_, _, y, dy| {
        dy[0] = y[1];
        dy[1] = -y[0];
    })
    .guards(vec![Guard::crossing("zero", direction)], |_, _, y, g| g[0] = y[0])
    .jump(|m, _, _, _| m)
}

#[test]
fn oscillator_rising_crossings_only() {
    let trace = simulate(
        &oscillator(Direction::Rising),
        Problem::new(0, 0.0, &[1.0, 0.0], 10.0),
        &options(1e-10, 1e-12),
    )
    .unwrap();
    assert_times(&event_times(&trace), &[1.5 * PI], 1e-8);
}

#[test]
fn oscillator_falling_crossings_only() {
    let trace = simulate(
        &oscillator(Direction::Falling),
        Problem::new(0, 0.0, &[1.0, 0.0], 10.0),
        &options(1e-10, 1e-12),
    )
    .unwrap();
    assert_times(&event_times(&trace), &[0.5 * PI, 2.5 * PI], 1e-8);
}

#[test]
fn oscillator_crossings_in_either_direction() {
    let trace = simulate(
        &oscillator(Direction::Either),
        Problem::new(0, 0.0, &[1.0, 0.0], 10.0),
        &options(1e-10, 1e-12),
    )
    .unwrap();
    assert_times(&event_times(&trace), &[0.5 * PI, 1.5 * PI, 2.5 * PI], 1e-8);
}

#[test]
fn two_crossings_of_one_guard_inside_one_step_are_both_found() {
    // y = t: the guard 1e-4 − (y − 1)² is positive only on (0.99, 1.01),
    // while the linear flow lets the step size grow to the whole span.
    let model = Closures::new(1, |_, _, _, dy| dy[0] = 1.0)
        .guards(vec![Guard::crossing("bump", Direction::Either)], |_, _, y, g| {
            g[0] = 1e-4 - (y[0] - 1.0).powi(2)
        })
        .jump(|m, _, _, _| m);
    let trace = simulate(&model, Problem::new(0, 0.0, &[0.0], 3.0), &options(1e-8, 1e-10)).unwrap();
    assert_times(&event_times(&trace), &[0.99, 1.01], 1e-9);
    // The steps are far longer than the 0.02 between the crossings.
    let t = &trace.trajectory.t;
    let longest = t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    assert!(longest > 0.5, "longest step {longest}");
}

/// y' = 1 with steps of exactly 0.25, so y is exact on the step ends.
fn ramp_with_exact_steps() -> hybridsim::SimOptions {
    let mut o = options(1e-8, 1e-10);
    o.step.h0 = Some(0.25);
    o.step.h_max = Some(0.25);
    o
}

// The guards below read t, which is exact on the step ends 0.25·k.

#[test]
fn crossing_root_on_a_step_end_is_found_once() {
    let model = Closures::new(1, |_, _, _, dy| dy[0] = 1.0)
        .guards(vec![Guard::crossing("one", Direction::Rising)], |_, t, _, g| {
            g[0] = t - 1.0
        })
        .jump(|m, _, _, _| m);
    let trace = simulate(&model, Problem::new(0, 0.0, &[0.0], 2.0), &ramp_with_exact_steps()).unwrap();
    assert!(trace.trajectory.t.contains(&1.0), "a step must end on the root");
    assert_times(&event_times(&trace), &[1.0], 1e-12);
}

#[test]
fn jump_set_root_on_a_step_end_fires_exactly_there() {
    let model = Closures::new(1, |_, _, _, dy| dy[0] = 1.0)
        .guards(vec![Guard::jump_set("next")], |m, t, _, g| g[0] = t - (m + 1) as f64)
        .jump(|m, _, _, _| m + 1);
    let trace = simulate(&model, Problem::new(0, 0.0, &[0.0], 2.5), &ramp_with_exact_steps()).unwrap();
    assert_eq!(event_times(&trace), vec![1.0, 2.0]);
}

#[test]
fn crossing_guard_zero_at_t0_fires_nothing_there() {
    // y = sin t: the guard starts at zero and rises.
    let trace = simulate(
        &oscillator(Direction::Either),
        Problem::new(0, 0.0, &[0.0, 1.0], 10.0),
        &options(1e-10, 1e-12),
    )
    .unwrap();
    assert_times(&event_times(&trace), &[PI, 2.0 * PI, 3.0 * PI], 1e-8);
}

#[test]
fn crossing_guard_zero_right_after_a_jump_fires_nothing() {
    // y' = 1 from −1: the rising crossing of y = 0 at t = 1 resets y := 0,
    // so right after the jump the guard is exactly zero and then rises.
    let model = Closures::new(1, |_, _, _, dy| dy[0] = 1.0)
        .guards(vec![Guard::crossing("zero", Direction::Rising)], |_, _, y, g| {
            g[0] = y[0]
        })
        .jump(|m, _, _, y| {
            y[0] = 0.0;
            m + 1
        });
    let trace = simulate(&model, Problem::new(0, 0.0, &[-1.0], 3.0), &options(1e-10, 1e-12)).unwrap();
    assert_times(&event_times(&trace), &[1.0], 1e-9);
    assert!(matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })));
}

#[test]
fn jump_set_that_holds_at_t0_fires_at_t0() {
    let model = Closures::new(1, |_, _, _, dy| dy[0] = 0.1)
        .guards(vec![Guard::jump_set("high")], |_, _, y, g| g[0] = y[0] - 0.5)
        .jump(|m, _, _, y| {
            y[0] = 0.0;
            m + 1
        });
    let trace = simulate(&model, Problem::new(0, 0.0, &[1.0], 3.0), &options(1e-10, 1e-12)).unwrap();
    assert_eq!(event_times(&trace), vec![0.0]);
    assert_eq!(trace.events.get(0).unwrap().j, 0);
    assert_eq!(trace.events.get(0).unwrap().y_plus, vec![0.0]);
}

#[test]
fn two_guards_crossing_at_one_instant_make_one_simultaneous_event() {
    let model = decay()
        .guards(
            vec![
                Guard::crossing("a", Direction::Falling),
                Guard::crossing("b", Direction::Falling),
            ],
            |_, _, y, g| {
                g[0] = y[0] - 0.5;
                g[1] = 2.0 * y[0] - 1.0;
            },
        )
        .jump(|m, cause, _, _| {
            assert_eq!(cause, Cause::Guards(&[0, 1]));
            m
        });
    let trace = simulate(&model, Problem::new(0, 0.0, &[1.0], 2.0), &options(1e-10, 1e-12)).unwrap();
    assert_eq!(trace.events.len(), 1);
    assert_eq!(
        trace.events.get(0).unwrap().guards,
        vec!["a".to_string(), "b".to_string()]
    );
    assert!((trace.events.get(0).unwrap().t - 2f64.ln()).abs() < 1e-9);
}

#[test]
fn jump_set_that_still_holds_after_its_jump_stops_with_chattering() {
    let model = Closures::new(1, |_, _, _, dy| dy[0] = 1.0)
        .guards(vec![Guard::jump_set("stuck")], |_, _, y, g| g[0] = y[0] - 1.0)
        .jump(|m, _, _, _| m);
    let mut o = options(1e-10, 1e-12);
    o.events.max_jumps_per_instant = 7;
    let trace = simulate(&model, Problem::new(0, 0.0, &[0.0], 3.0), &o).unwrap();
    match &trace.outcome {
        Outcome::Stop(Stop::Chattering { t, jumps, guards, .. }) => {
            assert!((t - 1.0).abs() < 1e-9, "at t = {t}");
            assert_eq!(*jumps, 7);
            assert_eq!(guards, &vec!["stuck".to_string()]);
        }
        other => panic!("expected chattering, got {other:?}"),
    }
    assert_eq!(trace.events.len(), 7);
    assert!(trace.events.iter().all(|e| e.t == trace.events.get(0).unwrap().t));
    let js: Vec<u64> = trace.events.iter().map(|e| e.j).collect();
    assert_eq!(js, (0..7).collect::<Vec<u64>>());
}

#[test]
fn time_event_is_hit_exactly_and_the_next_step_is_not_tiny() {
    let model = decay().time(|m, _| (m == 0).then_some(0.5));
    let trace = simulate(&model, Problem::new(0, 0.0, &[1.0], 3.0), &options(1e-8, 1e-10)).unwrap();
    assert_eq!(trace.events.len(), 1);
    assert_eq!(trace.events.get(0).unwrap().t, 0.5);
    assert_eq!(trace.events.get(0).unwrap().kind, EventKind::Time);
    let tr = &trace.trajectory;
    let steps: Vec<f64> = (0..tr.len())
        .filter(|&k| tr.kind[k] == SampleKind::Step)
        .map(|k| tr.t[k])
        .collect();
    let before: Vec<f64> = steps.iter().copied().filter(|&t| t < 0.5).collect();
    let h_before = before[before.len() - 1] - before[before.len() - 2];
    let first_after = steps.iter().copied().find(|&t| t > 0.5).unwrap();
    let h_after = first_after - 0.5;
    assert!(
        h_after >= 0.5 * h_before,
        "step after the event {h_after}, before {h_before}"
    );
}

#[test]
fn state_event_comes_before_a_time_event_at_the_same_instant() {
    let model = Closures::new(1, |_, _, _, dy| dy[0] = 1.0)
        .guards(vec![Guard::jump_set("one")], |m, t, _, g| {
            g[0] = if m == 0 { t - 1.0 } else { -1.0 }
        })
        .time(|m, _| (m <= 1).then_some(1.0));
    let trace = simulate(&model, Problem::new(0, 0.0, &[0.0], 2.0), &ramp_with_exact_steps()).unwrap();
    let kinds: Vec<(f64, EventKind)> = trace.events.iter().map(|e| (e.t, e.kind)).collect();
    assert_eq!(kinds, vec![(1.0, EventKind::Guard), (1.0, EventKind::Time)]);
}

#[test]
fn non_finite_guard_stops_with_an_error_naming_it() {
    let model = decay()
        .guards(vec![Guard::crossing("log", Direction::Either)], |_, t, _, g| {
            g[0] = (1.0 - t).ln()
        })
        .jump(|m, _, _, _| m);
    let trace = simulate(&model, Problem::new(0, 0.0, &[1.0], 3.0), &options(1e-8, 1e-10)).unwrap();
    match &trace.outcome {
        Outcome::Error {
            error: SimError::NonFiniteGuard { guard, t, .. },
            ..
        } => {
            assert_eq!(guard, "log");
            assert!(*t > 1.0 && *t <= 3.0);
        }
        other => panic!("expected a non-finite guard error, got {other:?}"),
    }
}

#[test]
fn non_finite_reset_stops_with_an_error_naming_the_component() {
    let model = decay().time(|m, _| (m == 0).then_some(0.5)).jump(|m, _, _, y| {
        y[0] = f64::INFINITY;
        m + 1
    });
    let trace = simulate(&model, Problem::new(0, 0.0, &[1.0], 3.0), &options(1e-8, 1e-10)).unwrap();
    match &trace.outcome {
        Outcome::Error {
            error: SimError::NonFiniteReset { t, component },
            ..
        } => {
            assert_eq!((*t, *component), (0.5, 0));
        }
        other => panic!("expected a non-finite reset error, got {other:?}"),
    }
}

/// A model that asks for a jump at the end of a step
/// (`HybridModel::step_completed`, as an FMU's `CompletedIntegratorStep`
/// does): the jump is made at once, at that step's end, as a time event.
#[test]
fn a_jump_asked_for_at_the_end_of_a_step_is_made_there() {
    use hybridsim::model::{Cause, HybridModel, ModelError, Transition};
    use std::cell::Cell;
    struct Asks {
        asked_at: Cell<Option<f64>>,
    }
    impl HybridModel for Asks {
        type Mode = u8;
        fn dim(&self) -> usize {
            1
        }
        fn flow(&self, _: &u8, _t: f64, _y: &[f64], dy: &mut [f64]) {
            dy[0] = 1.0;
        }
        fn eval_guards(&self, _: &u8, _t: f64, _y: &[f64], _g: &mut [f64]) {}
        fn step_completed(&self, mode: &u8, t: f64, _y: &[f64]) -> bool {
            // Once, at the first step end past t = 0.5.
            let ask = *mode == 0 && t >= 0.5 && self.asked_at.get().is_none();
            if ask {
                self.asked_at.set(Some(t));
            }
            ask
        }
        fn jump(&self, _: &u8, cause: Cause<'_>, _t: f64, y: &mut [f64]) -> Result<Transition<u8>, ModelError> {
            assert_eq!(cause, Cause::TimeEvent);
            y[0] = 0.0;
            Ok(Transition::to(1))
        }
    }
    let model = Asks {
        asked_at: Cell::new(None),
    };
    let mut o = hybridsim::SimOptions::default();
    o.step.h_max = Some(0.1);
    let trace = simulate(&model, Problem::new(0, 0.0, &[0.0], 1.0), &o).unwrap();
    let asked = model.asked_at.get().expect("asked once");
    assert!((0.5..0.6 + 1e-12).contains(&asked), "asked at {asked}");
    assert_eq!(trace.events.len(), 1);
    assert_eq!(trace.events.get(0).unwrap().t, asked, "made at the step's end");
    assert_eq!(trace.events.get(0).unwrap().kind, EventKind::Time);
    // x restarts from 0 there: x(1) = 1 − t_jump.
    assert!((trace.y_final[0] - (1.0 - asked)).abs() < 1e-12);
    assert!(trace.outcome.is_completed());
}
