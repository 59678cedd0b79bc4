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

criterion_group!(benches, bench);
criterion_main!(benches);
