//! diffsol's BDF and ESDIRK34 against hybridsim's methods on the shipped
//! stiff models, same equations, events and tolerances (diffsol with the
//! analytic Jacobian-vector products of `src/models.rs`; hybridsim with its
//! symbolic Jacobians of the JSON files). Each run's counts and its event
//! times' largest difference from hybridsim's radau5 at rtol 1e-11 are
//! printed beside the groups. Run: `cargo bench -p hybridsim-peers`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridsim::options::Method;
use hybridsim::{simulate, Problem, Tolerance};
use hybridsim_models::automaton::Automaton;
use hybridsim_peers::models::{BallFloor, Buck, Robertson, VanDerPolRelay};
use hybridsim_peers::{run, Hybrid, Peer};
use std::path::Path;
use std::time::Duration;

fn bench_model<H: Hybrid>(c: &mut Criterion, file: &str, model: &H) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models").join(file);
    let s = hybridsim_io::scenario::load_typed(&hybridsim_models::automaton::scenario::AutomatonEntry, &path, &[])
        .expect("a shipped scenario");
    let a: &Automaton = &s.model;
    let mut reference = s.options.clone();
    reference.step.method = Method::Radau5;
    reference.step.rtol = Tolerance::Scalar(1e-11);
    reference.step.atol = Tolerance::Scalar(model.span().2 * 1e-3);
    reference.step.max_steps = 10_000_000;
    let ref_times: Vec<f64> = simulate(a, Problem::new(a.mode0(s.t0), s.t0, &a.init, s.t_end), &reference)
        .unwrap()
        .events
        .iter()
        .map(|e| e.t)
        .collect();
    let worst = |times: &[f64]| {
        if times.len() != ref_times.len() {
            return f64::NAN;
        }
        times
            .iter()
            .zip(&ref_times)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let mut g = c.benchmark_group(file.trim_end_matches(".json"));
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(2));
    g.sample_size(10);
    for peer in [Peer::Bdf, Peer::Esdirk34] {
        match run(model, peer) {
            Ok(r) => {
                eprintln!(
                    "{file} diffsol {peer:?}: {} rhs, {} steps, {} Jacobian/LU setups, {} events, max |dt| {:.2e}",
                    r.rhs_evals,
                    r.steps,
                    r.setups,
                    r.events.len(),
                    worst(&r.events)
                );
                g.bench_function(format!("diffsol_{peer:?}").to_lowercase(), |b| {
                    b.iter(|| black_box(run(model, peer).unwrap()))
                });
            }
            Err(e) => eprintln!("{file} diffsol {peer:?}: failed: {e}"),
        }
    }
    for method in [Method::Radau5, Method::Rodas5p, Method::Auto] {
        let mut o = s.options.clone();
        o.step.method = method;
        o.output.steps = false;
        let trace = simulate(a, Problem::new(a.mode0(s.t0), s.t0, &a.init, s.t_end), &o).unwrap();
        let times: Vec<f64> = trace.events.iter().map(|e| e.t).collect();
        eprintln!(
            "{file} hybridsim {}: {} rhs, {} steps, {} LU, {} events, max |dt| {:.2e}",
            method.name(),
            trace.stats.rhs_evals,
            trace.stats.steps_accepted,
            trace.stats.lu_decompositions,
            times.len(),
            worst(&times)
        );
        g.bench_function(format!("hybridsim_{}", method.name()), |b| {
            b.iter(|| {
                black_box(simulate(a, Problem::new(a.mode0(s.t0), s.t0, black_box(&a.init), s.t_end), &o).unwrap())
            })
        });
    }
    g.finish();
}

fn peers(c: &mut Criterion) {
    bench_model(c, "stiff-vanderpol-relay.json", &VanDerPolRelay);
    bench_model(c, "stiff-buck-converter.json", &Buck);
    bench_model(c, "stiff-robertson-dosing.json", &Robertson);
    bench_model(c, "stiff-ball-floor.json", &BallFloor);
}

criterion_group!(benches, peers);
criterion_main!(benches);
