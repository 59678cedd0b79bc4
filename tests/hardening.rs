//! Hardening against bad input (issue 11): numbers that overflow where a
//! model derives its state or gains are errors at the user's field.

use hybridsim_io::scenario::parse;
use serde_json::{json, Value};
use std::path::Path;

fn shipped(file: &str) -> (std::path::PathBuf, Value) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(file);
    let doc = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    (path, doc)
}

/// The first error of `doc` as `(field, message)`.
fn first_error(path: &Path, doc: &Value) -> (String, String) {
    let e = parse(hybridsim_cli::registry(), path, &serde_json::to_vec(doc).unwrap()).unwrap_err();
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

/// The bouncing ball of models/bouncing-ball.json to `t_end`: its impact
/// times and outcome.
fn ball_to(t_end: f64) -> (Vec<f64>, hybridsim::Outcome<hybridsim_models::bouncing_ball::BallMode>) {
    let model = hybridsim_models::BouncingBall {
        gravity: 9.81,
        restitution: 0.8,
    };
    let mut opts = hybridsim::SimOptions::default();
    opts.step.rtol = hybridsim::Tolerance::Scalar(1e-10);
    opts.step.atol = hybridsim::Tolerance::Scalar(1e-12);
    let trace = hybridsim::simulate(
        &model,
        hybridsim::Problem::new(
            hybridsim_models::bouncing_ball::BallMode::Flight,
            0.0,
            &[10.0, 0.0],
            t_end,
        ),
        &opts,
    )
    .unwrap();
    (trace.events.iter().map(|e| e.t).collect(), trace.outcome)
}

/// Impact k of the ball from 10 m with e = 0.8, in closed form.
fn impact(k: usize) -> f64 {
    let (e, t1) = (0.8f64, (2.0f64 * 10.0 / 9.81).sqrt());
    t1 + 2.0 * e * t1 * (1.0 - e.powi(k as i32)) / (1.0 - e)
}

fn assert_horizon_free(t_end: f64) {
    let (times, outcome) = ball_to(t_end);
    let hybridsim::Outcome::Stop(hybridsim::Stop::Zeno { t_accumulation, .. }) = outcome else {
        panic!("t_end {t_end:e}: expected Zeno, got {outcome:?}")
    };
    // t1 (1 + e)/(1 − e) = 9 t1.
    assert!(
        (t_accumulation - 9.0 * impact(0)).abs() < 1e-3,
        "t_end {t_end:e}: {t_accumulation}"
    );
    assert_eq!(times.len(), 63, "t_end {t_end:e}");
    for (k, t) in times.iter().enumerate() {
        assert!(
            (t - impact(k)).abs() < 1e-9,
            "t_end {t_end:e}: impact {k} at {t}, closed form {}",
            impact(k)
        );
    }
}

#[test]
fn the_ball_is_the_same_whatever_the_horizon() {
    // Before: 63 impacts at t_end = 20 and 1e6 (errors 7e-12 and 1.5e-6),
    // 134 and `chattering` at 1e10 (errors 1.2e-2), and "step size 1.0e-3
    // underflows the time axis at t = 0" at 1e300.
    for t_end in [20.0, 1e6, 1e10, 1e300] {
        assert_horizon_free(t_end);
    }
}

proptest::proptest! {
    // A fixed seed keeps CI reproducible.
    #![proptest_config(proptest::prelude::ProptestConfig {
        cases: 16,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20_261_213),
        failure_persistence: None,
        ..proptest::prelude::ProptestConfig::default()
    })]
    #[test]
    fn the_ball_is_the_same_for_random_horizons(log10_t_end in 1.2f64..300.0) {
        assert_horizon_free(10f64.powf(log10_t_end));
    }
}

/// Runs a one-mode automaton with the given flows from 0 for one time unit.
fn flows_to_one(flows: Value) -> Vec<f64> {
    let names: Vec<String> = flows.as_object().unwrap().keys().cloned().collect();
    let doc = json!({
        "model": "automaton",
        "variables": names.iter().map(|n| json!({"name": n, "init": 0.0})).collect::<Vec<_>>(),
        "modes": [{"name": "a", "flow": flows}],
        "initial_mode": "a", "t_end": 1.0, "solver": {"rtol": 1e-12, "atol": 1e-14}
    });
    let s = parse(
        hybridsim_cli::registry(),
        Path::new("flows.json"),
        &serde_json::to_vec(&doc).unwrap(),
    )
    .unwrap();
    let report = hybridsim_io::report::run_scenario(&s).unwrap();
    report.summary.final_point.x
}

#[test]
fn scientific_notation_parses_and_e_alone_is_euler() {
    // Before: "cannot parse: we have 1 ops and 3 node…" (exmex read 1e-3 as
    // 1·e − 3).
    let x = flows_to_one(json!({"a": "1e-3", "b": "1E3", "c": "1.5e-3", "d": "2e+2", "f": "e", "g": "2*e-1"}));
    // BTreeMap order: a, b, c, d, f, g; constant flows integrate exactly.
    let want = [
        1e-3,
        1e3,
        1.5e-3,
        2e2,
        std::f64::consts::E,
        2.0 * std::f64::consts::E - 1.0,
    ];
    for (got, want) in x.iter().zip(want) {
        assert!((got - want).abs() <= 1e-12 * want.abs(), "{got} vs {want}");
    }
}

/// The error message of an automaton whose one flow is `text`.
fn flow_error(text: &str) -> String {
    let doc = json!({
        "model": "automaton", "variables": [{"name": "x", "init": 0.0}],
        "modes": [{"name": "a", "flow": {"x": text}}],
        "initial_mode": "a", "t_end": 1.0
    });
    parse(
        hybridsim_cli::registry(),
        Path::new("big.json"),
        &serde_json::to_vec(&doc).unwrap(),
    )
    .unwrap_err()
    .to_string()
}

#[test]
fn oversized_expressions_are_rejected_before_parsing() {
    // Before: 1e5 operands ran past 60 s; sin(sin(…)) 1e5 deep took 14.6 s.
    let many = vec!["x"; 10_001].join(" + ");
    assert!(flow_error(&many).contains("more than 10000 numbers and names"));
    let deep = "sin(".repeat(100_000) + "x" + &")".repeat(100_000);
    assert!(flow_error(&deep).contains("nested more than 256 parentheses deep"));
    // 1e5 distinct names are rejected at the first unknown one, by the lexer.
    let names: Vec<String> = (0..100_000).map(|i| format!("n{i}")).collect();
    assert!(flow_error(&names.join(" + ")).contains("unknown variable or parameter `n0`"));
}

#[test]
fn ten_thousand_operands_parse() {
    // At the cap: 1e4 operands compile and evaluate (x' = 10000·x from 0
    // stays 0; with names exmex parses in linear time, measured in the
    // closing note).
    let x = flows_to_one(json!({"x": vec!["x"; 10_000].join(" + ")}));
    assert_eq!(x, vec![0.0]);
}

/// The error of the bytes `text`, as "field: message".
fn error_of_text(text: &str) -> String {
    let e = parse(hybridsim_cli::registry(), Path::new("strict.json"), text.as_bytes()).unwrap_err();
    format!("{}: {}", e.field.clone().unwrap_or_default(), e.kind)
}

#[test]
fn duplicate_keys_are_errors_at_any_depth() {
    // Before: the last value won — this ran the ball.
    let e = error_of_text(
        r#"{"model": "rocket", "gravity": 9.81, "restitution": 0.8, "x0": [10, 0], "t_end": 5, "model": "bouncing-ball"}"#,
    );
    assert!(e.contains("duplicate key `model`"), "{e}");
    let e = error_of_text(
        r#"{"model": "bouncing-ball", "gravity": 9.81, "restitution": 0.8, "x0": [10, 0], "t_end": 5, "solver": {"rtol": 1e-9, "rtol": 1e-3}}"#,
    );
    assert!(e.starts_with("solver: ") && e.contains("duplicate key `rtol`"), "{e}");
}

#[test]
fn structs_are_read_only_from_objects() {
    // Before: "solver": [1] was read positionally as rtol = 1.
    let e = error_of_text(
        r#"{"model": "bouncing-ball", "gravity": 9.81, "restitution": 0.8, "x0": [10, 0], "t_end": 5, "solver": [1]}"#,
    );
    assert!(e.starts_with("solver: ") && e.contains("expected an object"), "{e}");
    // An automaton's variables written as arrays.
    let e = error_of_text(
        r#"{"model": "automaton", "variables": [["x", 0.0]], "modes": [{"name": "a", "flow": {"x": "1"}}], "initial_mode": "a", "t_end": 1}"#,
    );
    assert!(
        e.starts_with("variables[0]: ") && e.contains("expected an object"),
        "{e}"
    );
}

#[test]
fn resource_blow_ups_are_errors_before_the_work() {
    // Before: a 1e4 × 1e4 grid aborted allocating 3.2 GB (exit 134);
    // delta = 1e-300 ran 11 s to 1.9 GB; every = 1e-300 ran 24 s to 4.1 GB;
    // every = 1e-9 ran 21 s to 4.2 GB.
    let (path, mut doc) = shipped("parking-exact.json");
    let axis: Vec<f64> = (0..10_000).map(|i| 1.0 + 1e-4 * i as f64).collect();
    doc["candidates"] = json!({"grid": [axis.clone(), axis]});
    let (field, message) = first_error(&path, &doc);
    assert_eq!(field, "candidates.grid");
    assert!(
        message.contains("400000005 components") && message.contains("GB"),
        "{message}"
    );
    let (path, mut doc) = shipped("parking-exact.json");
    doc["delta"] = json!(1e-300);
    let (field, message) = first_error(&path, &doc);
    assert_eq!(field, "delta", "{message}");
    assert!(message.contains("shortest delay"), "{message}");
    let every = |p: f64| {
        json!({
            "model": "automaton", "variables": [{"name": "x", "init": 0.0}], "parameters": {"p": p},
            "modes": [{"name": "a", "flow": {"x": "1"}}],
            "edges": [{"from": "a", "to": "a", "every": "p"}],
            "initial_mode": "a", "t_end": 10.0
        })
    };
    let (field, message) = first_error(Path::new("every.json"), &every(1e-300));
    assert_eq!(field, "edges[0].every");
    assert!(message.contains("shortest delay"), "{message}");
    let (_, message) = first_error(Path::new("every.json"), &every(1e-9));
    assert!(message.contains("1.00e10 events"), "{message}");
}

#[test]
fn the_sample_limit_stops_a_run_with_an_error() {
    // At run time, for what cannot be counted before: here a limit of 100.
    let doc = json!({
        "model": "thermostat", "rate": 0.5, "ambient": 10.0, "heater": 30.0, "low": 18.0, "high": 22.0,
        "x0": [20.0], "initial_mode": "on", "t_end": 20.0, "output": {"refine": 20, "max_samples": 100}
    });
    let s = parse(
        hybridsim_cli::registry(),
        Path::new("limit.json"),
        &serde_json::to_vec(&doc).unwrap(),
    )
    .unwrap();
    let report = hybridsim_io::report::run_scenario(&s).unwrap();
    let hybridsim::Outcome::Error { error, .. } = &report.summary.outcome else {
        panic!("expected an error, got {:?}", report.summary.outcome)
    };
    assert!(matches!(error, hybridsim::SimError::SampleLimit { .. }), "{error:?}");
    assert!(report.summary.stats.steps_accepted < 20);
}

#[test]
fn every_malformed_expression_error_has_a_position() {
    // Before: exmex's "cannot parse: …" with no position for these.
    for (text, position) in [
        ("1 +", 3),
        ("* 2", 0),
        ("2 3", 2),
        ("sin()", 4),
        ("(x)(x)", 3),
        ("x y", 2),
        ("min(x,)", 6),
    ] {
        let e = flow_error(text);
        assert!(e.contains(&format!("at position {position}")), "{text}: {e}");
    }
}

#[test]
fn ten_thousand_numbers_parse_and_evaluate() {
    // Numbers are passed to exmex as named constants beyond 64 of them
    // (exmex parses literals in quadratic time): the sum of 1e4 halves.
    let x = flows_to_one(json!({"x": vec!["0.5"; 10_000].join(" + ")}));
    assert!((x[0] - 5000.0).abs() < 1e-9, "{}", x[0]);
    // Distinct values, scientific notation among them.
    let terms: Vec<String> = (0..200).map(|i| format!("{i}e-3")).collect();
    let x = flows_to_one(json!({"x": terms.join(" + ")}));
    let want: f64 = (0..200).map(|i| i as f64 * 1e-3).sum();
    assert!((x[0] - want).abs() < 1e-9, "{} vs {want}", x[0]);
}

#[test]
fn numbers_in_scenario_files_are_read_as_the_nearest_f64() {
    // Decimals that a fast, inexact parser reads one ulp off; each is the
    // shortest form of its f64 (as Python's repr and ryu write them).
    let decimals = [
        "0.21398940829796986",
        "1.588855203878302",
        "2.9999999999999996",
        "0.1",
        "1e-300",
    ];
    for d in decimals {
        let text = format!(
            r#"{{"model": "bouncing-ball", "gravity": 9.81, "restitution": 0.8, "x0": [{d}, 0.0], "t_end": 1.0}}"#
        );
        let s = hybridsim_io::scenario::parse_typed(
            &hybridsim_models::bouncing_ball::BouncingBallEntry,
            std::path::Path::new("<test>"),
            text.as_bytes(),
            &[],
        )
        .unwrap();
        let setup: &hybridsim_models::bouncing_ball::BallSetup = &s.model;
        assert_eq!(setup.x0[0], d.parse::<f64>().unwrap(), "{d}");
    }
}
