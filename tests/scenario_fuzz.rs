//! The scenario loader never panics, whatever it is given.

use hybridsim::io::report::run_scenario;
use hybridsim::io::scenario::parse;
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
        let _ = parse(Path::new("random.json"), &bytes);
    }

    #[test]
    fn random_field_values_never_panic(
        field in prop::sample::select(vec!["model", "gravity", "restitution", "x0", "t_end", "t0", "solver", "events", "output", "rate", "low"]),
        value in any_json(),
    ) {
        let mut doc = json!({"model": "bouncing-ball", "gravity": 9.81, "restitution": 0.8, "x0": [1.0, 0.0], "t_end": 1.0});
        doc[field] = value;
        let bytes = serde_json::to_vec(&doc).unwrap();
        if let Ok(scenario) = parse(Path::new("mutated.json"), &bytes) {
            // Whatever validates must also run without panicking.
            let _ = run_scenario(&scenario);
        }
    }
}
