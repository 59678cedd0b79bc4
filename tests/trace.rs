//! What the trace records: output grid, both limits of every jump, and
//! statistics.

use crate::common;

use common::{options, ROOM};
use hybridsim::model::{ModelError, Transition};
use hybridsim::trace::SampleKind;
use hybridsim::{simulate, Outcome, Problem, Stop, Trace};
use hybridsim_models::bouncing_ball::BallMode;
use hybridsim_models::{BouncingBall, Heater};

fn with_grid(dt: f64) -> hybridsim::SimOptions {
    let mut o = options(1e-9, 1e-11);
    o.output.dt = Some(dt);
    o
}

fn samples_of<M>(trace: &Trace<M>, kind: SampleKind) -> Vec<usize> {
    (0..trace.trajectory.len())
        .filter(|&k| trace.trajectory.kind[k] == kind)
        .collect()
}

#[test]
fn every_jump_appears_in_the_trajectory_with_both_limits() {
    let trace = simulate(&ROOM, Problem::new(Heater::On, 0.0, &[20.0], 10.0), &with_grid(0.1)).unwrap();
    let tr = &trace.trajectory;
    let pre = samples_of(&trace, SampleKind::PreJump);
    let post = samples_of(&trace, SampleKind::PostJump);
    assert_eq!(pre.len(), trace.events.len());
    assert_eq!(post.len(), trace.events.len());
    for (k, e) in trace.events.iter().enumerate() {
        assert_eq!((tr.t[pre[k]], tr.j[pre[k]]), (e.t, e.j));
        assert_eq!((tr.t[post[k]], tr.j[post[k]]), (e.t, e.j + 1));
        assert_eq!(tr.y_at(pre[k]), e.y_minus);
        assert_eq!(tr.y_at(post[k]), e.y_plus);
        assert_eq!(post[k], pre[k] + 1, "the two limits are adjacent");
    }
}

#[test]
fn output_grid_is_evenly_spaced_and_interleaved_in_time_order() {
    let trace = simulate(&ROOM, Problem::new(Heater::On, 0.0, &[20.0], 10.0), &with_grid(0.1)).unwrap();
    let tr = &trace.trajectory;
    let grid = samples_of(&trace, SampleKind::Grid);
    assert_eq!(grid.len(), 100, "grid points 0.1..=10");
    for (k, &i) in grid.iter().enumerate() {
        let want = 0.1 * (k + 1) as f64;
        assert!((tr.t[i] - want).abs() < 1e-12, "grid point {k} at {}", tr.t[i]);
    }
    assert_eq!(tr.t[*grid.last().unwrap()], 10.0);
    assert!(tr.t.windows(2).all(|w| w[0] <= w[1]), "samples out of time order");
}

#[test]
fn grid_values_agree_with_the_closed_form() {
    // In the first heating phase T(t) = 30 − 10 e^{−t/2}, until T = 22.
    let trace = simulate(&ROOM, Problem::new(Heater::On, 0.0, &[20.0], 0.4), &with_grid(0.05)).unwrap();
    let tr = &trace.trajectory;
    for i in samples_of(&trace, SampleKind::Grid) {
        let want = 30.0 - 10.0 * (-0.5 * tr.t[i]).exp();
        assert!(
            (tr.y_at(i)[0] - want).abs() < 1e-7,
            "T({}) = {} vs {want}",
            tr.t[i],
            tr.y_at(i)[0]
        );
    }
}

#[test]
fn no_grid_point_past_the_end_of_a_run_that_stopped_early() {
    let ball = BouncingBall {
        gravity: 9.81,
        restitution: 0.8,
    };
    let trace = simulate(
        &ball,
        Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 20.0),
        &with_grid(0.01),
    )
    .unwrap();
    assert!(matches!(trace.outcome, Outcome::Stop(Stop::Zeno { .. })));
    let last = trace.trajectory.t.iter().copied().fold(f64::MIN, f64::max);
    assert!(
        last <= trace.t_final,
        "sample at {last} after the end {}",
        trace.t_final
    );
    let grid = samples_of(&trace, SampleKind::Grid);
    assert!(grid.len() > 1000);
}

#[test]
fn step_samples_can_be_switched_off() {
    let mut o = with_grid(0.5);
    o.output.steps = false;
    let trace = simulate(&ROOM, Problem::new(Heater::On, 0.0, &[20.0], 5.0), &o).unwrap();
    assert!(samples_of(&trace, SampleKind::Step).is_empty());
    assert_eq!(samples_of(&trace, SampleKind::Grid).len(), 10);
}

#[test]
fn statistics_are_counted_by_the_engine() {
    use std::cell::Cell;
    // A model that counts its own RHS calls, to check the engine's count.
    struct Counting(Cell<u64>);
    impl hybridsim::HybridModel for Counting {
        type Mode = u8;
        fn dim(&self) -> usize {
            1
        }
        fn flow(&self, _: &u8, _: f64, y: &[f64], dy: &mut [f64]) {
            self.0.set(self.0.get() + 1);
            dy[0] = -y[0];
        }
        fn eval_guards(&self, _: &u8, _: f64, _: &[f64], _: &mut [f64]) {}
        fn jump(&self, m: &u8, _: hybridsim::Cause<'_>, _: f64, _: &mut [f64]) -> Result<Transition<u8>, ModelError> {
            Ok(Transition::to(*m))
        }
    }
    let model = Counting(Cell::new(0));
    let trace = simulate(&model, Problem::new(0, 0.0, &[1.0], 5.0), &options(1e-8, 1e-10)).unwrap();
    assert_eq!(trace.stats.rhs_evals, model.0.get());
    let st = trace.stats;
    assert!(st.rhs_evals >= 6 * (st.steps_accepted + st.steps_rejected));
    assert_eq!(trace.stats.jumps, 0);
}

#[test]
fn refine_points_lie_inside_steps_and_follow_the_closed_form() {
    let mut o = options(1e-9, 1e-11);
    o.output.refine = 3;
    let trace = simulate(&ROOM, Problem::new(Heater::On, 0.0, &[20.0], 0.4), &o).unwrap();
    let tr = &trace.trajectory;
    let refine = samples_of(&trace, SampleKind::Refine);
    let steps = samples_of(&trace, SampleKind::Step);
    assert_eq!(refine.len(), 3 * steps.len());
    assert!(
        tr.t.windows(2).all(|w| w[0] < w[1]),
        "samples must be strictly increasing in t here"
    );
    for i in refine {
        let want = 30.0 - 10.0 * (-0.5 * tr.t[i]).exp();
        assert!((tr.y_at(i)[0] - want).abs() < 1e-7);
    }
}
