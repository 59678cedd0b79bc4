//! The shipped stiff models (`models/stiff-*.json`) with each stiff method
//! at the scenario's tolerances, and `auto` against `dopri5` on the shipped
//! non-stiff automata (its overhead where no stiffness appears). Each run's
//! counters are printed beside the groups. Run: `cargo bench --bench stiff`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridsim::options::Method;
use hybridsim::{simulate, Problem, SimOptions};
use hybridsim_io::scenario::Scenario;
use hybridsim_models::automaton::Automaton;
use std::path::Path;
use std::time::Duration;

fn load(file: &str) -> Scenario<Automaton> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(file);
    hybridsim_io::scenario::load_typed(&hybridsim_models::automaton::scenario::AutomatonEntry, &path, &[])
        .expect("a shipped scenario is valid")
}

fn options(s: &Scenario<Automaton>, method: Method) -> SimOptions {
    let mut o = s.options.clone();
    o.step.method = method;
    o.output.steps = false;
    o
}

fn bench_file(c: &mut Criterion, file: &str, methods: &[Method]) {
    let s = load(file);
    let a: &Automaton = &s.model;
    let mut g = c.benchmark_group(file.trim_end_matches(".json"));
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(2));
    g.sample_size(20);
    for &method in methods {
        let o = options(&s, method);
        let trace = simulate(a, Problem::new(a.mode0(s.t0), s.t0, &a.init, s.t_end), &o).unwrap();
        let st = trace.stats;
        eprintln!(
            "{file} {}: {:?}; {} rhs, {} jac ({} rhs for them), {} LU, {} Newton, {} steps ({} rejected, {} implicit), {} events",
            method.name(),
            trace.outcome.status(),
            st.rhs_evals,
            st.jac_evals,
            st.jac_rhs_evals,
            st.lu_decompositions,
            st.newton_iterations,
            st.steps_accepted,
            st.steps_rejected,
            st.implicit_steps,
            trace.events.len()
        );
        g.bench_function(method.name(), |b| {
            b.iter(|| {
                black_box(simulate(a, Problem::new(a.mode0(s.t0), s.t0, black_box(&a.init), s.t_end), &o).unwrap())
            })
        });
    }
    g.finish();
}

fn stiff(c: &mut Criterion) {
    let methods = [Method::Radau5, Method::Rodas5p, Method::Auto];
    for file in [
        "stiff-vanderpol-relay.json",
        "stiff-buck-converter.json",
        "stiff-robertson-dosing.json",
        "stiff-ball-floor.json",
    ] {
        bench_file(c, file, &methods);
    }
}

fn non_stiff(c: &mut Criterion) {
    let methods = [Method::Dopri5, Method::Auto];
    for file in [
        "automaton-thermostat.json",
        "automaton-bouncing-ball.json",
        "automaton-lotka-volterra.json",
        "automaton-two-tank.json",
        "automaton-spacecraft.json",
    ] {
        bench_file(c, file, &methods);
    }
}

criterion_group!(benches, stiff, non_stiff);
criterion_main!(benches);
