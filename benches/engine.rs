//! Cost of the engine, reported as ratios in the README:
//! - a smooth 39-state system: the engine without guards against the RHS
//!   evaluations alone, the bare stepper loop, and `ode_solvers::Dopri5`
//!   with `DVector` and `SVector`; then with 10 guards that never fire;
//! - the bouncing ball until 50 impacts.
//!
//! Run: `cargo bench --bench engine`. The counts (RHS evaluations, steps,
//! guard evaluations) are printed once before the timings.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridsim::model::{Cause, Direction, Guard, HybridModel};
use hybridsim::model::{ModelError, Transition};
use hybridsim_models::bouncing_ball::BallMode;
use hybridsim_models::BouncingBall;
#[path = "../tests/common/problems.rs"]
#[allow(dead_code)] // shared with the tests, which use the rest
mod problems;
use hybridsim::options::Method;
use hybridsim::stepper::Stepper;
use hybridsim::{simulate, Problem, SimOptions, StepControl, Tolerance};
use problems::{Flow, Ode, Single, SmoothRing};

const T_END: f64 = 10.0;
const TOL: f64 = 1e-9;
const N: usize = SmoothRing::DIM;

fn options() -> SimOptions {
    SimOptions {
        step: StepControl {
            rtol: Tolerance::Scalar(TOL),
            atol: Tolerance::Scalar(TOL),
            ..StepControl::default()
        },
        output: hybridsim::OutputOptions {
            steps: false,
            ..hybridsim::OutputOptions::default()
        },
        ..SimOptions::default()
    }
}

/// The ring with 10 crossing guards `y_i − 100` that never fire.
struct Guarded;

impl HybridModel for Guarded {
    type Mode = Flow;
    fn dim(&self) -> usize {
        N
    }
    fn flow(&self, _: &Flow, t: f64, y: &[f64], dy: &mut [f64]) {
        SmoothRing.rhs(t, y, dy)
    }
    fn guards(&self, _: &Flow, guards: &mut Vec<Guard>) {
        guards.clear();
        guards.extend((0..10).map(|i| Guard::crossing(format!("y{i}"), Direction::Either)));
    }
    fn eval_guards(&self, _: &Flow, _: f64, y: &[f64], g: &mut [f64]) {
        for (i, gi) in g.iter_mut().enumerate() {
            *gi = y[4 * i] - 100.0;
        }
    }
    fn jump(&self, m: &Flow, _: Cause<'_>, _: f64, _: &mut [f64]) -> Result<Transition<Flow>, ModelError> {
        Ok(Transition::to(*m))
    }
}

fn stepper_loop(y0: &[f64], method: Method) -> Vec<f64> {
    let mut c = options().step;
    c.method = method;
    let mut s = Stepper::new(N, &c, T_END).unwrap();
    let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| SmoothRing.rhs(t, y, dy);
    s.restart(&mut rhs, 0.0, y0).unwrap();
    while s.t() < T_END {
        s.step(&mut rhs, T_END).unwrap();
    }
    s.y().to_vec()
}

struct RingD;
impl ode_solvers::System<f64, ode_solvers::DVector<f64>> for RingD {
    fn system(&self, t: f64, y: &ode_solvers::DVector<f64>, dy: &mut ode_solvers::DVector<f64>) {
        SmoothRing.rhs(t, y.as_slice(), dy.as_mut_slice());
    }
}

struct RingS;
impl ode_solvers::System<f64, ode_solvers::SVector<f64, N>> for RingS {
    fn system(&self, t: f64, y: &ode_solvers::SVector<f64, N>, dy: &mut ode_solvers::SVector<f64, N>) {
        SmoothRing.rhs(t, y.as_slice(), dy.as_mut_slice());
    }
}

/// `n` evaluations of the ring's RHS at varying points: the cost of the
/// right-hand side alone, against which the engine's efficiency is given.
fn rhs_only(y0: &[f64], n: u64) {
    let mut dy = vec![0.0; N];
    let mut y = y0.to_vec();
    for k in 0..n {
        y[0] = k as f64 * 1e-9;
        SmoothRing.rhs(black_box(k as f64 * 1e-3), black_box(&y), &mut dy);
        black_box(&dy);
    }
}

/// The ring with DOP853: its RHS evaluations alone, the bare stepper loop
/// and the engine, for the efficiency of the eighth-order pair.
fn smooth853(c: &mut Criterion) {
    let y0 = SmoothRing::y0();
    let mut opts = options();
    opts.step.method = Method::Dop853;
    let run = simulate(&Single(SmoothRing), Problem::new(Flow::Flow, 0.0, &y0, T_END), &opts).unwrap();
    let rhs_evals = run.stats.rhs_evals;
    eprintln!(
        "smooth39 dop853: {} RHS evaluations, {} steps ({} rejected)",
        rhs_evals, run.stats.steps_accepted, run.stats.steps_rejected
    );
    let mut g = c.benchmark_group("smooth39_dop853");
    g.bench_function("rhs_only", |b| b.iter(|| rhs_only(&y0, rhs_evals)));
    g.bench_function("stepper_loop", |b| {
        b.iter(|| black_box(stepper_loop(black_box(&y0), Method::Dop853)))
    });
    g.bench_function("engine_no_guards", |b| {
        b.iter(|| {
            black_box(
                simulate(
                    &Single(SmoothRing),
                    Problem::new(Flow::Flow, 0.0, black_box(&y0), T_END),
                    &opts,
                )
                .unwrap(),
            )
        })
    });
    g.finish();
}

fn smooth(c: &mut Criterion) {
    let y0 = SmoothRing::y0();
    let opts = options();
    let plain = simulate(&Single(SmoothRing), Problem::new(Flow::Flow, 0.0, &y0, T_END), &opts).unwrap();
    let guarded = simulate(&Guarded, Problem::new(Flow::Flow, 0.0, &y0, T_END), &opts).unwrap();
    let mut od = ode_solvers::Dopri5::new(
        RingD,
        0.0,
        T_END,
        T_END,
        ode_solvers::DVector::from_vec(y0.clone()),
        TOL,
        TOL,
    );
    let od_stats = od.integrate().unwrap();
    let rhs_evals = plain.stats.rhs_evals;
    eprintln!(
        "smooth39: engine {} RHS evaluations, {} steps ({} rejected); with 10 guards {} guard evaluations; \
         ode_solvers {} RHS evaluations, {} steps",
        rhs_evals,
        plain.stats.steps_accepted,
        plain.stats.steps_rejected,
        guarded.stats.guard_evals,
        od_stats.num_eval,
        od_stats.accepted_steps
    );

    let mut g = c.benchmark_group("smooth39");
    g.bench_function("rhs_only", |b| b.iter(|| rhs_only(&y0, rhs_evals)));
    g.bench_function("stepper_loop", |b| {
        b.iter(|| black_box(stepper_loop(black_box(&y0), Method::Dopri5)))
    });
    g.bench_function("engine_no_guards", |b| {
        b.iter(|| {
            black_box(
                simulate(
                    &Single(SmoothRing),
                    Problem::new(Flow::Flow, 0.0, black_box(&y0), T_END),
                    &opts,
                )
                .unwrap(),
            )
        })
    });
    g.bench_function("engine_10_guards", |b| {
        b.iter(|| black_box(simulate(&Guarded, Problem::new(Flow::Flow, 0.0, black_box(&y0), T_END), &opts).unwrap()))
    });
    g.bench_function("ode_solvers_dvector", |b| {
        b.iter(|| {
            let y = ode_solvers::DVector::from_vec(black_box(y0.clone()));
            let mut s = ode_solvers::Dopri5::new(RingD, 0.0, T_END, T_END, y, TOL, TOL);
            black_box(s.integrate().unwrap())
        })
    });
    g.bench_function("ode_solvers_svector", |b| {
        b.iter(|| {
            let y = ode_solvers::SVector::<f64, N>::from_column_slice(black_box(&y0));
            let mut s = ode_solvers::Dopri5::new(RingS, 0.0, T_END, T_END, y, TOL, TOL);
            black_box(s.integrate().unwrap())
        })
    });
    g.finish();
}

fn ball(c: &mut Criterion) {
    let ball = BouncingBall {
        gravity: 9.81,
        restitution: 0.8,
    };
    let impacts = ball.impact_times(10.0, 0.0, 51);
    // Stop halfway between the 50th and the 51st impact.
    let t_end = 0.5 * (impacts[49] + impacts[50]);
    let mut opts = SimOptions::default();
    opts.step.rtol = Tolerance::Scalar(1e-10);
    opts.step.atol = Tolerance::Scalar(1e-12);
    let trace = simulate(&ball, Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], t_end), &opts).unwrap();
    assert_eq!(trace.events.len(), 50);
    let s = trace.stats;
    eprintln!(
        "ball50: {} RHS evaluations ({:.1} per impact), {} guard evaluations ({:.1} per impact), {} root iterations, {} steps",
        s.rhs_evals,
        s.rhs_evals as f64 / 50.0,
        s.guard_evals,
        s.guard_evals as f64 / 50.0,
        s.root_iterations,
        s.steps_accepted
    );
    c.bench_function("bouncing_ball_50_impacts", |b| {
        b.iter(|| {
            black_box(
                simulate(
                    &ball,
                    Problem::new(BallMode::Flight, 0.0, black_box(&[10.0, 0.0]), t_end),
                    &opts,
                )
                .unwrap(),
            )
        })
    });
}

criterion_group!(benches, smooth, smooth853, ball);
criterion_main!(benches);
