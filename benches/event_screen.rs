//! The cost of the interval screen of JSON automata: each model run as it
//! is (guards enclosed in interval arithmetic, the search proved) and
//! wrapped so that its guards have no enclosures (the end-tangent screen
//! and sampling that Rust models without bounds get), and without guards.
//! Run: `cargo bench --bench event_screen`.
//!
//! - `narrow_bump`: `x' = 1` and a Gaussian bump 1e-3 wide every 10 units
//!   (`exp(0 − ((x − c)/w)²) − 1/2` on `fract`-periodic `x`), to t = 100:
//!   the sampled run misses every bump, the enclosed one finds all 20
//!   crossings — the price of the proof where it matters.
//! - `many_guards`: a harmonic oscillator with 20 guards `x² + y² − r_k`
//!   that never fire, to t = 100: the price of the screen where nothing
//!   happens.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridsim::model::{Cause, Guard, HybridModel};
use hybridsim::model::{ModelError, Transition};
use hybridsim::{simulate, Problem, SimOptions};
use hybridsim_models::automaton::{Automaton, AutomatonMode};
use serde_json::{json, Value};
use std::path::Path;

/// `M` with every method but `eval_guards_interval`: no enclosures.
struct Sampled<'a, M>(&'a M);

impl<M: HybridModel> HybridModel for Sampled<'_, M> {
    type Mode = M::Mode;
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn flow(&self, mode: &M::Mode, t: f64, y: &[f64], dy: &mut [f64]) {
        self.0.flow(mode, t, y, dy)
    }
    fn autonomous(&self, mode: &M::Mode) -> bool {
        self.0.autonomous(mode)
    }
    fn guards(&self, mode: &M::Mode, guards: &mut Vec<Guard>) {
        self.0.guards(mode, guards)
    }
    fn eval_guards(&self, mode: &M::Mode, t: f64, y: &[f64], g: &mut [f64]) {
        self.0.eval_guards(mode, t, y, g)
    }
    fn time_event(&self, mode: &M::Mode, t: f64) -> Option<f64> {
        self.0.time_event(mode, t)
    }
    fn jump(&self, mode: &M::Mode, cause: Cause<'_>, t: f64, y: &mut [f64]) -> Result<Transition<M::Mode>, ModelError> {
        self.0.jump(mode, cause, t, y)
    }
    fn consumes(&self, mode: &M::Mode, cause: Cause<'_>, t: f64, guard: usize) -> bool {
        self.0.consumes(mode, cause, t, guard)
    }
}

fn automaton(doc: Value) -> (Automaton, SimOptions, f64) {
    let s = hybridsim_io::scenario::parse_typed(
        &hybridsim_models::automaton::scenario::AutomatonEntry,
        Path::new("bench.json"),
        &serde_json::to_vec(&doc).unwrap(),
        &[],
    )
    .unwrap();
    let a: &Automaton = &s.model;
    (a.clone(), s.options.clone(), s.t_end)
}

fn narrow_bump() -> Value {
    json!({
        "model": "automaton",
        "variables": [{"name": "x", "init": 0.0}],
        "parameters": {"w": 1e-3},
        "modes": [{"name": "a", "flow": {"x": "1"}}],
        "edges": [{"name": "bump", "from": "a", "to": "a",
                   "guard": "exp(0 - ((10*fract(x/10) - 5.3)/w)^2) - 0.5", "kind": "either"}],
        "initial_mode": "a",
        "t_end": 100.0
    })
}

fn many_guards(guards: usize) -> Value {
    let edges: Vec<Value> = (0..guards)
        .map(|k| {
            json!({"name": format!("r{k}"), "from": "a", "to": "a",
                   "guard": format!("x^2 + y^2 - {}", 2.0 + k as f64), "kind": "either"})
        })
        .collect();
    json!({
        "model": "automaton",
        "variables": [{"name": "x", "init": 1.0}, {"name": "y", "init": 0.0}],
        "modes": [{"name": "a", "flow": {"x": "y", "y": "-x"}}],
        "edges": edges,
        "initial_mode": "a",
        "t_end": 100.0,
        "solver": {"rtol": 1e-8, "atol": 1e-10}
    })
}

fn run<M: HybridModel<Mode = AutomatonMode>>(m: &M, a: &Automaton, o: &SimOptions, t_end: f64) -> usize {
    simulate(m, Problem::new(a.mode0(0.0), 0.0, black_box(&a.init), t_end), o)
        .unwrap()
        .events
        .len()
}

fn bench(c: &mut Criterion) {
    let (bump, o, t_end) = automaton(narrow_bump());
    let found = run(&bump, &bump, &o, t_end);
    let sampled = run(&Sampled(&bump), &bump, &o, t_end);
    eprintln!("narrow_bump: {found} crossings with enclosures, {sampled} sampled (20 exist)");
    let mut g = c.benchmark_group("narrow_bump");
    g.bench_function("enclosed", |b| b.iter(|| run(&bump, &bump, &o, t_end)));
    g.bench_function("sampled", |b| b.iter(|| run(&Sampled(&bump), &bump, &o, t_end)));
    g.finish();

    let (many, o, t_end) = automaton(many_guards(20));
    let (none, _, _) = automaton(many_guards(0));
    assert_eq!(run(&many, &many, &o, t_end), 0);
    let mut g = c.benchmark_group("many_guards_20");
    g.bench_function("enclosed", |b| b.iter(|| run(&many, &many, &o, t_end)));
    g.bench_function("sampled", |b| b.iter(|| run(&Sampled(&many), &many, &o, t_end)));
    g.bench_function("no_guards", |b| b.iter(|| run(&none, &none, &o, t_end)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
