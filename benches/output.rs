//! What writing a run's outputs costs on top of the run: the 3×3 exact
//! scenario widened to a 20 × 20 grid of candidates (1 203 states, rtol 1e-8,
//! T = 30, about 600 samples, 14 MB of CSV), as
//! - `simulate_and_report`: the run and its report, nothing written;
//! - `streamed_out`: `run --out` (`report::run_into_dir`): the CSV written
//!   by its own thread while the run goes, then the JSON files and figures;
//! - `out_after_run`: the run, then the same directory written after it
//!   (`report::write_dir`), as `run --out` did before.
//!
//! Run: `cargo bench --bench output`. Report the ratios to the first.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridsim_io::report::{run_into_dir, run_scenario, write_dir};
use serde_json::json;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = dir.join("models/parking-exact.json");
    let mut doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    let axis: Vec<f64> = (0..20).map(|k| 0.5 + k as f64 / 19.0).collect();
    doc["candidates"] = json!({"grid": [axis, axis]});
    doc["solver"] = json!({"rtol": 1e-8, "atol": 1e-10});
    let scenario =
        hybridsim_io::scenario::parse(hybridsim_cli::registry(), &file, &serde_json::to_vec(&doc).unwrap()).unwrap();
    let out = std::env::temp_dir().join(format!("hybridsim-bench-output-{}", std::process::id()));
    let mut g = c.benchmark_group("output_20x20_rtol_1e-8");
    g.sample_size(10);
    g.bench_function("simulate_and_report", |b| {
        b.iter(|| black_box(run_scenario(&scenario).unwrap()))
    });
    g.bench_function("streamed_out", |b| {
        b.iter(|| {
            black_box(run_into_dir(&scenario, &out.join("streamed"), hybridsim_io::publish::Cancel::never()).unwrap())
        })
    });
    g.bench_function("out_after_run", |b| {
        b.iter(|| {
            let report = run_scenario(&scenario).unwrap();
            write_dir(&out.join("after"), &report).unwrap();
            black_box(report)
        })
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&out);
}

criterion_group!(benches, bench);
criterion_main!(benches);
