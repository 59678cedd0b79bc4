//! Events per second: the relay `x' = ±1` switching at `x = ±1` (10⁵
//! jumps), written in Rust and as a JSON automaton, with samples kept
//! nowhere (`output.in_memory: false`), so that what is timed is the
//! engine's per-event work: locating the crossing, the jump, the event
//! record, the restart. The RHS costs nanoseconds; the ratio against
//! `rhs_only` (the same number of flow evaluations alone) is the engine's
//! overhead. Run: `cargo bench --bench events`; events per second are
//! `100 000 / time`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridsim::model::{Cause, Direction, Guard, HybridModel, ModelError, Transition};
use hybridsim::{simulate, OutputOptions, Problem, SimOptions};
use hybridsim_models::automaton::Automaton;
use std::path::Path;

const EVENTS: u64 = 100_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Relay {
    Up,
    Down,
}

/// The relay in Rust: one crossing guard per mode, `x − 1` rising in `Up`,
/// `−1 − x` rising in `Down`.
struct RustRelay;

impl HybridModel for RustRelay {
    type Mode = Relay;
    fn dim(&self) -> usize {
        1
    }
    fn flow(&self, m: &Relay, _: f64, _: &[f64], dy: &mut [f64]) {
        dy[0] = if *m == Relay::Up { 1.0 } else { -1.0 };
    }
    fn guards(&self, m: &Relay, guards: &mut Vec<Guard>) {
        guards.clear();
        guards.push(Guard::crossing(
            if *m == Relay::Up { "top" } else { "bottom" },
            Direction::Rising,
        ));
    }
    fn eval_guards(&self, m: &Relay, _: f64, y: &[f64], g: &mut [f64]) {
        g[0] = if *m == Relay::Up { y[0] - 1.0 } else { -1.0 - y[0] };
    }
    fn jump(&self, m: &Relay, _: Cause<'_>, _: f64, _: &mut [f64]) -> Result<Transition<Relay>, ModelError> {
        Ok(Transition::to(if *m == Relay::Up { Relay::Down } else { Relay::Up }))
    }
}

const RELAY_JSON: &str = r#"{
  "model": "automaton",
  "variables": [{"name": "x", "init": 0.0}],
  "modes": [{"name": "up", "flow": {"x": "1"}}, {"name": "down", "flow": {"x": "-1"}}],
  "edges": [
    {"name": "top", "from": "up", "to": "down", "guard": "x - 1", "kind": "rising"},
    {"name": "bottom", "from": "down", "to": "up", "guard": "-1 - x", "kind": "rising"}
  ],
  "initial_mode": "up",
  "t_end": 200001.0,
  "output": {"in_memory": false}
}"#;

fn bench(c: &mut Criterion) {
    // Jumps at t = 1, 3, 5, …: 10⁵ of them before t = 2·10⁵ + 1.
    let t_end = 2.0 * EVENTS as f64 + 1.0;
    let opts = SimOptions {
        output: OutputOptions {
            in_memory: false,
            ..OutputOptions::default()
        },
        ..SimOptions::default()
    };
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/relay.json");
    let s = hybridsim_io::scenario::parse_typed(
        &hybridsim_models::automaton::scenario::AutomatonEntry,
        &path,
        RELAY_JSON.as_bytes(),
        &[],
    )
    .expect("the relay automaton is valid");
    let a: &Automaton = &s.model;
    let rust = simulate(&RustRelay, Problem::new(Relay::Up, 0.0, &[0.0], t_end), &opts).unwrap();
    let json = simulate(a, Problem::new(a.mode0(0.0), 0.0, &a.init, t_end), &s.options).unwrap();
    for trace in [&rust.stats, &json.stats] {
        assert_eq!(trace.jumps, EVENTS);
    }
    assert_eq!(rust.stats.rhs_evals, json.stats.rhs_evals, "the same steps");
    let rhs_evals = rust.stats.rhs_evals;
    eprintln!(
        "relay: {EVENTS} events, {rhs_evals} RHS evaluations ({:.1} per event), {} steps, {} guard evaluations",
        rhs_evals as f64 / EVENTS as f64,
        rust.stats.steps_accepted,
        rust.stats.guard_evals
    );
    let mut g = c.benchmark_group("relay_1e5_events");
    g.sample_size(10);
    g.bench_function("rhs_only", |b| {
        b.iter(|| {
            let mut dy = [0.0];
            for k in 0..rhs_evals {
                let m = if k & 1 == 0 { Relay::Up } else { Relay::Down };
                RustRelay.flow(black_box(&m), 0.0, black_box(&[0.5]), &mut dy);
                black_box(&dy);
            }
        })
    });
    g.bench_function("rust", |b| {
        b.iter(|| black_box(simulate(&RustRelay, Problem::new(Relay::Up, 0.0, &[0.0], t_end), &opts).unwrap()))
    });
    g.bench_function("json", |b| {
        b.iter(|| black_box(simulate(a, Problem::new(a.mode0(0.0), 0.0, &a.init, t_end), &s.options).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
