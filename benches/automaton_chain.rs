//! A 100-state automaton against the same model in Rust: a chain of 100
//! rooms, each exchanging heat with its neighbours and losing it to the
//! outside, heated at one end by a thermostat (on at `T₀ ≤ low`, off at
//! `T₀ ≥ high`). The flows are 100 expressions of about ten operands; the
//! ratio is the cost of the JSON automaton's compiled expressions (and of
//! its guard enclosures, which the Rust model gives too) against native
//! code, on the same steps. Run: `cargo bench --bench automaton_chain`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridsim::interval::Interval;
use hybridsim::model::{Cause, Direction, Guard, HybridModel, ModelError, Transition};
use hybridsim::{simulate, Problem};
use hybridsim_models::automaton::Automaton;
use serde_json::json;
use std::path::Path;

const ROOMS: usize = 100;
const K: f64 = 0.8;
const LOSS: f64 = 0.05;
const Q: f64 = 40.0;
const T_OUT: f64 = 5.0;
const LOW: f64 = 19.0;
const HIGH: f64 = 21.0;
const T_END: f64 = 60.0;

struct Chain;

impl HybridModel for Chain {
    type Mode = bool;
    fn dim(&self) -> usize {
        ROOMS
    }
    fn flow(&self, on: &bool, _: f64, y: &[f64], dy: &mut [f64]) {
        for i in 0..ROOMS {
            let left = if i > 0 { y[i - 1] } else { y[i] };
            let right = if i + 1 < ROOMS { y[i + 1] } else { y[i] };
            dy[i] = K * (left - 2.0 * y[i] + right) - LOSS * (y[i] - T_OUT);
        }
        if *on {
            dy[0] += Q;
        }
    }
    fn guards(&self, on: &bool, guards: &mut Vec<Guard>) {
        guards.push(Guard::crossing(if *on { "off" } else { "on" }, Direction::Rising));
    }
    fn eval_guards(&self, on: &bool, _: f64, y: &[f64], g: &mut [f64]) {
        g[0] = if *on { y[0] - HIGH } else { LOW - y[0] };
    }
    fn eval_guards_interval(&self, on: &bool, _: Interval, y: &[Interval], g: &mut [Interval]) -> bool {
        g[0] = if *on {
            y[0] - Interval::point(HIGH)
        } else {
            Interval::point(LOW) - y[0]
        };
        true
    }
    fn guard_components(&self, _: &bool, components: &mut Vec<usize>) -> bool {
        components.push(0);
        true
    }
    fn jump(&self, on: &bool, _: Cause<'_>, _: f64, _: &mut [f64]) -> Result<Transition<bool>, ModelError> {
        Ok(Transition::to(!*on))
    }
}

/// The same model as a JSON automaton.
fn chain_json() -> serde_json::Value {
    let name = |i: usize| format!("T{i}");
    let flow = |heated: bool| {
        let mut m = serde_json::Map::new();
        for i in 0..ROOMS {
            let left = name(if i > 0 { i - 1 } else { i });
            let right = name(if i + 1 < ROOMS { i + 1 } else { i });
            let me = name(i);
            let mut e = format!("k * ({left} - 2 * {me} + {right}) - loss * ({me} - T_out)");
            if heated && i == 0 {
                e.push_str(" + q");
            }
            m.insert(me, json!(e));
        }
        serde_json::Value::Object(m)
    };
    json!({
        "model": "automaton",
        "variables": (0..ROOMS).map(|i| json!({"name": name(i), "init": 15.0})).collect::<Vec<_>>(),
        "parameters": {"k": K, "loss": LOSS, "q": Q, "T_out": T_OUT, "low": LOW, "high": HIGH},
        "modes": [{"name": "heating", "flow": flow(true)}, {"name": "idle", "flow": flow(false)}],
        "edges": [
            {"name": "off", "from": "heating", "to": "idle", "guard": "T0 - high", "kind": "rising"},
            {"name": "on", "from": "idle", "to": "heating", "guard": "low - T0", "kind": "rising"}
        ],
        "initial_mode": "heating",
        "t_end": T_END,
        "solver": {"rtol": 1e-8, "atol": 1e-10}
    })
}

fn bench(c: &mut Criterion) {
    let text = serde_json::to_vec(&chain_json()).unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/chain.json");
    let s = hybridsim_io::scenario::parse_typed(
        &hybridsim_models::automaton::scenario::AutomatonEntry,
        &path,
        &text,
        &[],
    )
    .expect("the chain automaton is valid");
    let a: &Automaton = &s.model;
    let mut opts = s.options.clone();
    opts.output.steps = false;
    let y0 = vec![15.0; ROOMS];
    let json_trace = simulate(a, Problem::new(a.mode0(0.0), 0.0, &a.init, T_END), &opts).unwrap();
    let rust_trace = simulate(&Chain, Problem::new(true, 0.0, &y0, T_END), &opts).unwrap();
    assert!(json_trace.events.len() >= 4, "the thermostat switches");
    assert_eq!(json_trace.events.times(), rust_trace.events.times(), "the same events");
    assert_eq!(json_trace.stats.rhs_evals, rust_trace.stats.rhs_evals, "the same steps");
    eprintln!(
        "chain100: {} events, {} RHS evaluations, {} guard evaluations in both",
        json_trace.events.len(),
        json_trace.stats.rhs_evals,
        json_trace.stats.guard_evals
    );
    let mut g = c.benchmark_group("chain100");
    g.bench_function("rust", |b| {
        b.iter(|| black_box(simulate(&Chain, Problem::new(true, 0.0, black_box(&y0), T_END), &opts).unwrap()))
    });
    g.bench_function("json", |b| {
        b.iter(|| black_box(simulate(a, Problem::new(a.mode0(0.0), 0.0, black_box(&a.init), T_END), &opts).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
