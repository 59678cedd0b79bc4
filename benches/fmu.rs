//! The cost of running a model as an FMU (FMI 2.0 and 3.0 Model Exchange,
//! the test FMUs of tests/fmu built by scripts/build_test_fmus.py) against
//! the same equations as a JSON automaton, both through the scenario
//! layer (one FMU instance per run, as in a sweep): a bouncing ball with
//! about 20 impacts. Run: `cargo bench --bench fmu`; the ratio of the two
//! is the FMI calls' overhead (three C calls per right-hand side and per
//! guard evaluation, against interpreted expressions).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridsim_io::scenario::Scenario;
use serde_json::json;
use std::path::Path;

fn load(doc: serde_json::Value) -> Scenario {
    hybridsim_io::scenario::parse(
        hybridsim_cli::registry(),
        Path::new("bench.json"),
        doc.to_string().as_bytes(),
    )
    .expect("a valid scenario")
}

fn bench(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("hybridsim-bench-fmus-{}", std::process::id()));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/build_test_fmus.py");
    let built = std::process::Command::new("python3")
        .arg(script)
        .arg(&dir)
        .output()
        .expect("python3 runs");
    assert!(built.status.success(), "{}", String::from_utf8_lossy(&built.stderr));
    let common =
        json!({"t_end": 12.0, "solver": {"rtol": 1e-8, "atol": 1e-10}, "output": {"steps": false, "in_memory": false}});
    let with = |mut doc: serde_json::Value| {
        for (k, v) in common.as_object().unwrap() {
            doc[k] = v.clone();
        }
        load(doc)
    };
    let automaton = with(json!({
        "model": "automaton",
        "variables": [{"name": "h", "init": 10.0}, {"name": "v", "init": 0.0}],
        "parameters": {"g": 9.81, "r": 0.8},
        "modes": [{"name": "flight", "flow": {"h": "v", "v": "-g"}}],
        "edges": [{"name": "impact", "from": "flight", "to": "flight", "guard": "h", "kind": "falling",
                   "reset": {"v": "-r * v"}}],
        "initial_mode": "flight"
    }));
    let fmu = |version: u8| {
        with(
            json!({"model": "fmu", "fmu": dir.join(format!("ball-fmi{version}.fmu")),
                    "parameters": {"e": 0.8}, "start": {"h": 10.0}}),
        )
    };
    let (fmi2, fmi3) = (fmu(2), fmu(3));
    let a = automaton.run_without_figures().unwrap();
    let f = fmi2.run_without_figures().unwrap();
    assert_eq!(a.trace.events.len(), f.trace.events.len(), "the same impacts");
    eprintln!(
        "ball, 12 s: {} impacts; RHS evaluations: automaton {}, FMU {}",
        a.trace.events.len(),
        a.trace.stats.rhs_evals,
        f.trace.stats.rhs_evals
    );
    let mut g = c.benchmark_group("fmu_ball");
    g.bench_function("json_automaton", |b| {
        b.iter(|| black_box(automaton.run_without_figures().unwrap()))
    });
    g.bench_function("fmi2", |b| b.iter(|| black_box(fmi2.run_without_figures().unwrap())));
    g.bench_function("fmi3", |b| b.iter(|| black_box(fmi3.run_without_figures().unwrap())));
    // Loading included: the archive unpacked, the binary opened, the
    // description parsed, then the run (what `hybridsim.run` does).
    let doc = json!({"model": "fmu", "fmu": dir.join("ball-fmi2.fmu"), "parameters": {"e": 0.8}, "start": {"h": 10.0},
                     "t_end": 12.0, "solver": {"rtol": 1e-8, "atol": 1e-10}, "output": {"steps": false, "in_memory": false}});
    g.bench_function("fmi2_load_and_run", |b| {
        b.iter(|| black_box(load(doc.clone()).run_without_figures().unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
