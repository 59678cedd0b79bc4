//! The shipped exact-regulation parking scenario (3×3 grid, t_end 30) at
//! rtol 1e-8 and 1e-10: time per run, RHS evaluations, and the share of the
//! time spent in the right-hand side (the same number of flow evaluations at
//! states of the run, timed alone).
//!
//! Group `parking_methods`: DOP853 against DP5 at rtol 1e-6 to 1e-12.
//!
//! Run: `cargo bench --bench parking`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridsim::options::Method;
use hybridsim::{simulate, HybridModel, Problem, Tolerance};
use hybridsim_hlm1999::config::Validated;
use hybridsim_hlm1999::scenario::{ParkingEntry, ParkingScenario};
use hybridsim_io::scenario;
use std::path::Path;

fn load(rtol: f64) -> ParkingScenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/parking-exact.json");
    let mut s = scenario::load_typed(&ParkingEntry, &path, &[]).expect("the shipped scenario is valid");
    s.options.step.rtol = Tolerance::Scalar(rtol);
    // The scenario's per-component atol (π̄ scaled by π0) moves with rtol.
    let scale = rtol / 1e-10;
    if let Tolerance::PerComponent(v) = &mut s.options.step.atol {
        v.iter_mut().for_each(|a| *a *= scale);
    }
    s
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("parking_exact_3x3_t30");
    for rtol in [1e-8, 1e-10] {
        let s = load(rtol);
        let Validated::Grid(p) = &*s.model else {
            panic!("a grid scenario")
        };
        let trace = simulate(
            &p.model,
            Problem::new(p.mode0.clone(), s.t0, &p.y0, s.t_end),
            &s.options,
        )
        .unwrap();
        let st = trace.stats;
        eprintln!(
            "parking rtol {rtol:e}: {} RHS evaluations, {} steps ({} rejected), {} guard evaluations, {} switches",
            st.rhs_evals,
            st.steps_accepted,
            st.steps_rejected,
            st.guard_evals,
            trace.events.iter().filter(|e| e.label == Some("switch")).count()
        );
        g.bench_function(format!("run_rtol_{rtol:e}"), |b| {
            b.iter(|| {
                black_box(
                    simulate(
                        &p.model,
                        Problem::new(p.mode0.clone(), s.t0, black_box(&p.y0), s.t_end),
                        &s.options,
                    )
                    .unwrap(),
                )
            })
        });
        let states: Vec<Vec<f64>> = (0..trace.trajectory.len())
            .map(|k| trace.trajectory.y_at(k).to_vec())
            .collect();
        let mode = trace.mode_final.clone();
        let n = st.rhs_evals as usize;
        g.bench_function(format!("rhs_only_rtol_{rtol:e}"), |b| {
            let mut dy = vec![0.0; p.model.dim()];
            b.iter(|| {
                for k in 0..n {
                    let y = &states[k % states.len()];
                    p.model.flow(&mode, black_box(k as f64 * 1e-3), black_box(y), &mut dy);
                    black_box(&dy);
                }
            })
        });
    }
    g.finish();
}

/// The cost of the long horizons the paper's claims are about (λT = 3000).
fn long(c: &mut Criterion) {
    let mut g = c.benchmark_group("parking_t3000");
    g.sample_size(10);
    for file in ["parking-exact.json", "fig4-exact.json", "fig4-exact-away.json"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("models")
            .join(file);
        let mut doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        doc["t_end"] = serde_json::json!(3000.0);
        doc["output"] = serde_json::json!({"refine": 0});
        let s = scenario::parse_typed(&ParkingEntry, &path, &serde_json::to_vec(&doc).unwrap(), &[]).unwrap();
        let run = || match &*s.model {
            Validated::Grid(p) => {
                simulate(
                    &p.model,
                    Problem::new(p.mode0.clone(), s.t0, &p.y0, s.t_end),
                    &s.options,
                )
                .unwrap()
                .stats
            }
            Validated::Box(b) => {
                simulate(
                    &b.model,
                    Problem::new(b.mode0.clone(), s.t0, &b.y0, s.t_end),
                    &s.options,
                )
                .unwrap()
                .stats
            }
        };
        let st = run();
        eprintln!(
            "{file} to t = 3000: {} RHS evaluations, {} steps",
            st.rhs_evals, st.steps_accepted
        );
        g.bench_function(file.trim_end_matches(".json"), |b| b.iter(|| black_box(run())));
    }
    g.finish();
}

/// DOP853 against DP5 on the same scenario across tolerances: the
/// crossover below which the eighth-order pair wins.
fn methods(c: &mut Criterion) {
    let mut g = c.benchmark_group("parking_methods");
    for rtol in [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-12] {
        for method in [Method::Dopri5, Method::Dop853] {
            let mut s = load(rtol);
            s.options.step.method = method;
            let Validated::Grid(p) = &*s.model else {
                panic!("a grid scenario")
            };
            let trace = simulate(
                &p.model,
                Problem::new(p.mode0.clone(), s.t0, &p.y0, s.t_end),
                &s.options,
            )
            .unwrap();
            let last_switch = trace
                .events
                .iter()
                .filter(|e| e.label == Some("switch"))
                .map(|e| e.t)
                .next_back()
                .unwrap_or(f64::NAN);
            eprintln!(
                "parking {} rtol {rtol:e}: {} RHS evaluations, {} steps ({} rejected), last switch at {last_switch}",
                method.name(),
                trace.stats.rhs_evals,
                trace.stats.steps_accepted,
                trace.stats.steps_rejected
            );
            g.bench_function(format!("{}_rtol_{rtol:e}", method.name()), |b| {
                b.iter(|| {
                    black_box(
                        simulate(
                            &p.model,
                            Problem::new(p.mode0.clone(), s.t0, black_box(&p.y0), s.t_end),
                            &s.options,
                        )
                        .unwrap(),
                    )
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench, long, methods);
criterion_main!(benches);
