//! The JSON bouncing ball against the Rust one, same settings, until 50
//! impacts: the slowdown of expression evaluation and RHS evaluations per
//! second. Run: `cargo bench --bench automaton`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridsim::{simulate, Problem};
use hybridsim_models::automaton::Automaton;
use hybridsim_models::bouncing_ball::BallMode;
use hybridsim_models::BouncingBall;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/automaton-bouncing-ball.json");
    let s = hybridsim_io::scenario::load_typed(&hybridsim_models::automaton::scenario::AutomatonEntry, &path, &[])
        .expect("the shipped automaton is valid");
    let a: &Automaton = &s.model;
    let ball = BouncingBall {
        gravity: 9.81,
        restitution: 0.8,
    };
    let impacts = ball.impact_times(10.0, 0.0, 51);
    let t_end = 0.5 * (impacts[49] + impacts[50]);
    let mut opts = s.options.clone();
    opts.output.refine = 0;
    let json_trace = simulate(a, Problem::new(a.mode0(0.0), 0.0, &a.init, t_end), &opts).unwrap();
    let rust_trace = simulate(&ball, Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], t_end), &opts).unwrap();
    assert_eq!(json_trace.events.len(), 50);
    assert_eq!(json_trace.stats.rhs_evals, rust_trace.stats.rhs_evals, "the same steps");
    eprintln!(
        "ball50: {} RHS evaluations and {} guard evaluations in both",
        json_trace.stats.rhs_evals, json_trace.stats.guard_evals
    );
    let mut g = c.benchmark_group("ball50");
    g.bench_function("rust", |b| {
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
    g.bench_function("json", |b| {
        b.iter(|| black_box(simulate(a, Problem::new(a.mode0(0.0), 0.0, black_box(&a.init), t_end), &opts).unwrap()))
    });
    // The flow alone, to count RHS evaluations per second.
    let mode = a.mode0(0.0);
    g.bench_function("json_flow_1000", |b| {
        let mut dy = [0.0; 2];
        b.iter(|| {
            for k in 0..1000 {
                hybridsim::HybridModel::flow(a, &mode, 0.0, black_box(&[10.0 - k as f64 * 1e-3, -1.0]), &mut dy);
                black_box(&dy);
            }
        })
    });
    g.finish();
}

/// A Kepler orbit (eccentricity 0.6), counting revolutions at the rising
/// crossings of `y = 0`: the two velocity flows share `(x^2 + y^2)^1.5`.
struct Orbit;

impl hybridsim::HybridModel for Orbit {
    type Mode = ();
    fn dim(&self) -> usize {
        4
    }
    fn flow(&self, _: &(), _: f64, y: &[f64], dy: &mut [f64]) {
        let d = (y[0] * y[0] + y[1] * y[1]).powf(1.5);
        dy[0] = y[2];
        dy[1] = y[3];
        dy[2] = -y[0] / d;
        dy[3] = -y[1] / d;
    }
    fn guards(&self, _: &(), guards: &mut Vec<hybridsim::model::Guard>) {
        guards.push(hybridsim::model::Guard::crossing(
            "revolution",
            hybridsim::model::Direction::Rising,
        ));
    }
    fn eval_guards(&self, _: &(), _: f64, y: &[f64], g: &mut [f64]) {
        g[0] = y[1];
    }
    fn jump(
        &self,
        _: &(),
        _: hybridsim::model::Cause<'_>,
        _: f64,
        _: &mut [f64],
    ) -> Result<hybridsim::model::Transition<()>, hybridsim::model::ModelError> {
        Ok(hybridsim::model::Transition::to(()))
    }
}

/// The orbit in JSON against the same model in Rust, and against itself
/// with its shared subexpressions evaluated in each flow (`shared: None`).
fn orbit(c: &mut Criterion) {
    // Energy 2 − 1/0.4 = −1/2: semi-major axis 1, period 2π; 16 revolutions.
    let text = r#"{
      "model": "automaton",
      "variables": [{"name": "x", "init": 0.4}, {"name": "y", "init": 0.0},
                    {"name": "vx", "init": 0.0}, {"name": "vy", "init": 2.0}],
      "modes": [{"name": "orbit", "flow": {"x": "vx", "y": "vy",
                 "vx": "-x / (x^2 + y^2)^1.5", "vy": "-y / (x^2 + y^2)^1.5"}}],
      "edges": [{"name": "revolution", "from": "orbit", "to": "orbit", "guard": "y", "kind": "rising"}],
      "initial_mode": "orbit",
      "t_end": 100.0,
      "solver": {"rtol": 1e-10, "atol": 1e-12},
      "output": {"refine": 0}
    }"#;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/orbit.json");
    let s = hybridsim_io::scenario::parse_typed(
        &hybridsim_models::automaton::scenario::AutomatonEntry,
        &path,
        text.as_bytes(),
        &[],
    )
    .expect("the orbit is valid");
    let a: &Automaton = &s.model;
    assert!(a.modes[0].shared.is_some(), "the velocity flows share a subexpression");
    let mut alone = a.clone();
    alone.modes.iter_mut().for_each(|m| m.shared = None);
    let (opts, t_end) = (s.options.clone(), s.t_end);
    let y0 = [0.4, 0.0, 0.0, 2.0];
    let json = simulate(a, Problem::new(a.mode0(0.0), 0.0, &y0, t_end), &opts).unwrap();
    let rust = simulate(&Orbit, Problem::new((), 0.0, &y0, t_end), &opts).unwrap();
    assert_eq!(json.stats.rhs_evals, rust.stats.rhs_evals, "the same steps");
    assert_eq!(json.events.times(), rust.events.times(), "the same revolutions");
    eprintln!(
        "orbit: {} revolutions, {} RHS evaluations in both",
        json.events.len(),
        json.stats.rhs_evals
    );
    let mut g = c.benchmark_group("orbit");
    g.bench_function("rust", |b| {
        b.iter(|| black_box(simulate(&Orbit, Problem::new((), 0.0, black_box(&y0), t_end), &opts).unwrap()))
    });
    g.bench_function("json", |b| {
        b.iter(|| black_box(simulate(a, Problem::new(a.mode0(0.0), 0.0, black_box(&y0), t_end), &opts).unwrap()))
    });
    g.bench_function("json_unshared", |b| {
        b.iter(|| {
            black_box(
                simulate(
                    &alone,
                    Problem::new(alone.mode0(0.0), 0.0, black_box(&y0), t_end),
                    &opts,
                )
                .unwrap(),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench, orbit);
criterion_main!(benches);
