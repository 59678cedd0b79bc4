//! The sweep machinery's own cost per run: one run of a sweep plan (the
//! varied document parsed and checked, the run, its report and record)
//! against the bare `simulate` of the same scenario, on the 3×3 exact
//! parking scenario at rtol 1e-8.
//!
//! Run: `cargo bench --bench sweep`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridsim::{simulate, Problem};
use hybridsim_hlm1999::config::Validated;
use hybridsim_hlm1999::scenario::ParkingEntry;
use hybridsim_io::sweep;
use serde_json::json;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = json!({
        "base": dir.join("models/parking-exact.json"),
        "vary": [{"path": "solver", "values": [{"rtol": 1e-8, "atol": 1e-10}]}],
    });
    let plan = sweep::plan(hybridsim_cli::registry(), &dir.join("benches/sweep.json"), doc).expect("a valid sweep");
    let mut base = plan.base.clone();
    base["solver"] = json!({"rtol": 1e-8, "atol": 1e-10});
    let scenario =
        hybridsim_io::scenario::parse_typed(&ParkingEntry, &plan.base_file, &serde_json::to_vec(&base).unwrap(), &[])
            .unwrap();
    let Validated::Grid(p) = &*scenario.model else {
        panic!("a grid scenario")
    };
    let mut g = c.benchmark_group("sweep_overhead_3x3_rtol_1e-8");
    g.bench_function("simulate", |b| {
        b.iter(|| {
            black_box(
                simulate(
                    &p.model,
                    Problem::new(p.mode0.clone(), scenario.t0, &p.y0, scenario.t_end),
                    &scenario.options,
                )
                .unwrap(),
            )
        })
    });
    g.bench_function("sweep_run_one", |b| b.iter(|| black_box(plan.run_one(black_box(0)))));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
