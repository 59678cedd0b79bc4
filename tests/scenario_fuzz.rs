//! The scenario loader never panics, whatever it is given.

use hybridsim_io::report::run_scenario;
use hybridsim_io::scenario::parse;
use proptest::prelude::*;
use serde_json::{json, Value};
use std::path::Path;

fn any_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<f64>().prop_map(|v| json!(v)),
        any::<i64>().prop_map(|v| json!(v)),
        "[a-z_\\-]{0,12}".prop_map(Value::String),
    ];
    leaf.prop_recursive(3, 24, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            prop::collection::btree_map("[a-z_0-9]{0,8}", inner, 0..4)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

proptest! {
    // A fixed seed keeps CI reproducible; PROPTEST_RNG_SEED overrides it.
    #![proptest_config(ProptestConfig {
        cases: 2000,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20_261_213),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        let _ = parse(hybridsim_cli::registry(), Path::new("random.json"), &bytes);
    }

    #[test]
    fn random_field_values_never_panic(
        field in prop::sample::select(vec!["model", "gravity", "restitution", "x0", "t_end", "t0", "solver", "events", "output", "rate", "low"]),
        value in any_json(),
    ) {
        let mut doc = json!({"model": "bouncing-ball", "gravity": 9.81, "restitution": 0.8, "x0": [1.0, 0.0], "t_end": 1.0});
        doc[field] = value;
        let bytes = serde_json::to_vec(&doc).unwrap();
        if let Ok(scenario) = parse(hybridsim_cli::registry(), Path::new("mutated.json"), &bytes) {
            // Whatever validates must also run without panicking.
            let _ = run_scenario(&scenario);
        }
    }
}

/// Every shipped scenario, as JSON.
fn shipped() -> Vec<Value> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let mut files: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    files
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .map(|p| serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap())
        .collect()
}

/// The paths of every value in `v` (object keys and array indices).
fn paths(v: &Value, prefix: Vec<Value>, out: &mut Vec<Vec<Value>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let mut p = prefix.clone();
                p.push(json!(k));
                out.push(p.clone());
                paths(x, p, out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate().take(4) {
                let mut p = prefix.clone();
                p.push(json!(i));
                out.push(p.clone());
                paths(x, p, out);
            }
        }
        _ => {}
    }
}

fn at<'a>(v: &'a mut Value, path: &[Value]) -> &'a mut Value {
    path.iter().fold(v, |v, k| match k {
        Value::String(s) => &mut v[s.as_str()],
        Value::Number(n) => &mut v[n.as_u64().unwrap() as usize],
        _ => unreachable!(),
    })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 1000,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20_261_214),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn mutated_shipped_scenarios_never_panic_and_are_judged_at_once(
        file in any::<prop::sample::Index>(),
        place in any::<prop::sample::Index>(),
        value in any_json(),
    ) {
        let docs = shipped();
        let mut doc = docs[file.index(docs.len())].clone();
        let mut all = Vec::new();
        paths(&doc, Vec::new(), &mut all);
        let path = &all[place.index(all.len())];
        *at(&mut doc, path) = value;
        let bytes = serde_json::to_vec(&doc).unwrap();
        // A hang guard, not a speed claim: validation is microseconds.
        let start = std::time::Instant::now();
        let _ = parse(hybridsim_cli::registry(), Path::new("mutated.json"), &bytes);
        prop_assert!(start.elapsed().as_secs_f64() < 1.0, "validation took {:?}", start.elapsed());
    }
}
