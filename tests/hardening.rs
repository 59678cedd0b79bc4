//! Hardening against bad input (issue 11): numbers that overflow where a
//! model derives its state or gains are errors at the user's field.

use hybridsim::io::scenario::parse;
use serde_json::{json, Value};
use std::path::Path;

fn shipped(file: &str) -> (std::path::PathBuf, Value) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(file);
    let doc = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    (path, doc)
}

/// The first error of `doc` as `(field, message)`.
fn first_error(path: &Path, doc: &Value) -> (String, String) {
    let e = parse(path, &serde_json::to_vec(doc).unwrap()).unwrap_err();
    (e.field.clone().unwrap_or_default(), e.kind.to_string())
}

#[test]
fn a_parking_pose_that_overflows_is_an_error_at_x0() {
    // Before: "initial state component 5 is not finite", an internal index.
    for file in ["parking-exact.json", "fig4-exact.json"] {
        let (path, mut doc) = shipped(file);
        doc["x0"] = json!([1e300, 1e300, 1e300]);
        let (field, message) = first_error(&path, &doc);
        assert_eq!(field, "x0", "{file}: {message}");
        assert!(message.contains("overflow"), "{message}");
    }
}

#[test]
fn linear_gains_that_overflow_are_an_error_naming_the_candidate() {
    // Before: A + K C became NaN, passed the Hurwitz test (NaN >= 0 is
    // false), and the run failed with exit 4.
    let (path, mut doc) = shipped("linear-supervisor.json");
    let c = doc["candidates"][1].as_object_mut().unwrap();
    c.remove("observer_poles");
    c.insert("K".into(), json!([[1e308], [1e308]]));
    let name = c["name"].as_str().unwrap().to_string();
    let (field, message) = first_error(&path, &doc);
    assert_eq!(field, "candidates[1].K", "{message}");
    assert!(message.contains(&format!("candidate `{name}`")), "{message}");
    assert!(message.contains("not finite"), "{message}");
}
