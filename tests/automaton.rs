//! Hybrid automata written in JSON: agreement with the Rust built-ins,
//! validation errors with their messages, a loader that never panics, and
//! the documented outcomes of the shipped automata.

use hybridsim::{simulate, Outcome, Problem, Stop};
use hybridsim_io::report::run_scenario;
use hybridsim_io::scenario::{parse, Scenario};
use hybridsim_models::automaton::scenario::AutomatonEntry;
use hybridsim_models::automaton::Automaton;
use proptest::prelude::*;
use serde_json::{json, Value};
use std::path::Path;

fn shipped(file: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(file);
    hybridsim_io::scenario::load(hybridsim_cli::registry(), &path).unwrap()
}

fn shipped_automaton(file: &str) -> Scenario<Automaton> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(file);
    hybridsim_io::scenario::load_typed(&AutomatonEntry, &path, &[]).unwrap()
}

fn event_times(s: &Scenario) -> (Vec<f64>, String) {
    let r = run_scenario(s).unwrap();
    let times = r.summary.events.entries().map(|e| e.t).collect();
    (times, r.status().to_string())
}

fn assert_same_times(json_file: &str, rust_file: &str) {
    let (a, status_a) = event_times(&shipped(json_file));
    let (b, status_b) = event_times(&shipped(rust_file));
    assert_eq!(status_a, status_b);
    assert_eq!(a.len(), b.len());
    // The automaton's guards have interval enclosures and are located by
    // the interval search, the Rust model's by sampling: each locates every
    // event to the resolution 100·ε·|t|, so two event times may differ by
    // two resolutions, and the restarts carry that on to later events.
    let mut bound = 0.0;
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        bound += 2.0 * hybridsim::root::TIME_RESOLUTION * x.abs();
        assert!((x - y).abs() <= 2.0 * bound, "event {k}: {x} (JSON) vs {y} (Rust)");
    }
}

#[test]
fn json_bouncing_ball_matches_the_rust_model() {
    assert_same_times("automaton-bouncing-ball.json", "bouncing-ball.json");
}

#[test]
fn json_thermostat_matches_the_rust_model() {
    assert_same_times("automaton-thermostat.json", "thermostat.json");
}

fn base() -> Value {
    json!({
        "model": "automaton",
        "variables": [{"name": "h", "init": 1.0}, {"name": "v", "init": 0.0}],
        "parameters": {"g": 9.81},
        "modes": [{"name": "fly", "flow": {"h": "v", "v": "-g"}}],
        "edges": [{"from": "fly", "to": "fly", "guard": "-h", "reset": {"v": "-0.5 * v"}}],
        "initial_mode": "fly",
        "t_end": 1.0
    })
}

/// The validation error of `doc`, as "field: message".
fn error_of(doc: Value) -> String {
    let e = parse(
        hybridsim_cli::registry(),
        Path::new("automaton.json"),
        &serde_json::to_vec(&doc).unwrap(),
    )
    .unwrap_err();
    format!("{}: {}", e.field.unwrap_or_default(), e.kind)
}

#[test]
fn base_document_is_valid() {
    let s = parse(
        hybridsim_cli::registry(),
        Path::new("a.json"),
        &serde_json::to_vec(&base()).unwrap(),
    )
    .unwrap();
    assert_eq!(s.model_name, "automaton");
}

#[test]
fn unknown_variable_is_named_with_its_position() {
    let mut d = base();
    d["modes"][0]["flow"]["v"] = json!("-g + w");
    let e = error_of(d);
    assert!(
        e.starts_with("modes[0].flow.v: unknown variable or parameter `w` at position 5"),
        "{e}"
    );
}

#[test]
fn unknown_parameter_in_a_guard_is_named_with_its_position() {
    let mut d = base();
    d["edges"][0]["guard"] = json!("floor_level - h");
    let e = error_of(d);
    assert!(
        e.starts_with("edges[0].guard: unknown variable or parameter `floor_level` at position 0"),
        "{e}"
    );
}

#[test]
fn parse_error_is_named_with_its_position() {
    let mut d = base();
    d["modes"][0]["flow"]["h"] = json!("(v + 1");
    let e = error_of(d);
    assert!(e.starts_with("modes[0].flow.h: unclosed `(` at position 0"), "{e}");
    let mut d = base();
    d["modes"][0]["flow"]["h"] = json!("v $ 2");
    assert!(error_of(d).contains("unexpected character `$` at position 2"));
}

#[test]
fn unknown_function_is_named_with_its_position() {
    let mut d = base();
    d["modes"][0]["flow"]["h"] = json!("2 * sinh2(v)");
    assert!(error_of(d).contains("unknown function `sinh2`; did you mean `sinh`? at position 4"));
}

#[test]
fn edge_to_an_unknown_mode_is_named() {
    let mut d = base();
    d["edges"][0]["to"] = json!("ground");
    let e = error_of(d);
    assert!(e.starts_with("edges[0].to: unknown mode `ground`"), "{e}");
}

#[test]
fn variable_without_a_flow_is_named() {
    let mut d = base();
    d["modes"][0]["flow"].as_object_mut().unwrap().remove("v");
    let e = error_of(d);
    assert!(
        e.starts_with("modes[0].flow: mode `fly` has no flow for variable `v`"),
        "{e}"
    );
}

#[test]
fn duplicate_variable_is_named() {
    let mut d = base();
    d["variables"][1]["name"] = json!("h");
    assert!(error_of(d).starts_with("variables[1].name: duplicate variable `h`"));
}

#[test]
fn duplicate_mode_is_named() {
    let mut d = base();
    d["modes"] = json!([{"name": "fly", "flow": {"h": "v", "v": "-g"}}, {"name": "fly", "flow": {"h": "0", "v": "0"}}]);
    assert!(error_of(d).starts_with("modes[1].name: duplicate mode `fly`"));
}

#[test]
fn variable_and_parameter_with_one_name_is_an_error() {
    let mut d = base();
    d["parameters"]["h"] = json!(2.0);
    assert!(error_of(d).starts_with("parameters.h: `h` is both a variable and a parameter"));
}

#[test]
fn reserved_names_are_rejected() {
    // `e` is Euler's number in expressions: as a parameter it would be read wrongly.
    let mut d = base();
    d["parameters"]["e"] = json!(0.8);
    assert!(error_of(d).contains("parameter `e` is reserved"));
    let mut d = base();
    d["variables"][0]["name"] = json!("t");
    assert!(error_of(d).contains("variable `t` is reserved"));
}

#[test]
fn edge_without_a_trigger_is_an_error() {
    let mut d = base();
    d["edges"][0].as_object_mut().unwrap().remove("guard");
    assert!(error_of(d).starts_with("edges[0].guard: each edge needs a `guard`, an `after` or an `every`"));
}

#[test]
fn time_event_must_be_a_constant_after_zero_or_more_every_more_than_zero() {
    let mut d = base();
    d["edges"][0] = json!({"from": "fly", "to": "fly", "after": "h"});
    let e = error_of(d);
    assert!(
        e.contains("`after` takes parameters only, and `h` is a variable"),
        "state is not allowed in `after`: {e}"
    );
    let mut d = base();
    d["edges"][0] = json!({"from": "fly", "to": "fly", "every": "-g"});
    assert!(error_of(d).starts_with("edges[0].every: must evaluate to a finite number > 0"));
    let mut d = base();
    d["edges"][0] = json!({"from": "fly", "to": "fly", "after": "-g"});
    assert!(error_of(d).starts_with("edges[0].after: must evaluate to a finite number ≥ 0"));
    let mut d = base();
    d["edges"][0] = json!({"from": "fly", "to": "fly", "every": "0"});
    assert!(error_of(d).starts_with("edges[0].every: must evaluate to a finite number > 0"));
}

#[test]
fn unknown_initial_mode_is_named() {
    let mut d = base();
    d["initial_mode"] = json!("ground");
    assert!(error_of(d).starts_with("initial_mode: unknown mode `ground`"));
}

#[test]
fn every_timer_fires_at_exact_multiples_and_after_once() {
    let d = json!({
        "model": "automaton",
        "variables": [{"name": "n", "init": 0.0}],
        "modes": [{"name": "tick", "flow": {"n": "0"}}, {"name": "done", "flow": {"n": "0"}}],
        "edges": [
            {"name": "count", "from": "tick", "to": "tick", "every": "0.1", "reset": {"n": "n + 1"}},
            {"name": "stop", "from": "tick", "to": "done", "after": "0.55", "priority": 1}
        ],
        "initial_mode": "tick",
        "t_end": 1.0
    });
    let s = hybridsim_io::scenario::parse_typed(
        &hybridsim_models::automaton::scenario::AutomatonEntry,
        Path::new("timer.json"),
        &serde_json::to_vec(&d).unwrap(),
        &[],
    )
    .unwrap();
    let a = &*s.model;
    let trace = simulate(a, Problem::new(a.mode0(0.0), 0.0, &a.init, 1.0), &s.options).unwrap();
    let times: Vec<f64> = trace.events.iter().map(|e| e.t).collect();
    let want: Vec<f64> = (1..=5).map(|k| k as f64 * 0.1).chain([0.55]).collect();
    assert_eq!(times, want);
    assert_eq!(trace.y_final[0], 5.0);
}

fn any_expression() -> impl Strategy<Value = String> {
    "[hvgt0-9 .+*/^()\\-,a-z]{0,16}"
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 1500,
        rng_seed: proptest::test_runner::RngSeed::Fixed(55),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_expressions_never_panic_the_loader(flow in any_expression(), guard in any_expression(), reset in any_expression()) {
        let mut d = base();
        d["modes"][0]["flow"]["v"] = json!(flow);
        d["edges"][0]["guard"] = json!(guard);
        d["edges"][0]["reset"]["v"] = json!(reset);
        if let Ok(s) = parse(hybridsim_cli::registry(), Path::new("random.json"), &serde_json::to_vec(&d).unwrap()) {
            let _ = run_scenario(&s);
        }
    }

    #[test]
    fn random_documents_never_panic_the_loader(
        field in prop::sample::select(vec!["variables", "parameters", "modes", "edges", "initial_mode"]),
        value in prop_oneof![
            Just(json!(null)), Just(json!([])), Just(json!({})), Just(json!("fly")),
            Just(json!([{"name": "x"}])), Just(json!([{"name": "fly", "flow": {}}])),
            Just(json!([{"from": "fly", "to": "fly"}])), Just(json!({"g": "nine"})),
            any::<f64>().prop_map(|v| json!(v)),
        ],
    ) {
        let mut d = base();
        d[field] = value;
        let _ = parse(hybridsim_cli::registry(), Path::new("random.json"), &serde_json::to_vec(&d).unwrap());
    }
}

#[test]
fn shipped_two_tank_is_zeno_at_the_closed_form_time() {
    let s = shipped("automaton-two-tank.json");
    let r = run_scenario(&s).unwrap();
    let Outcome::Stop(Stop::Zeno {
        t_accumulation: t_acc, ..
    }) = r.summary.outcome
    else {
        panic!("expected Zeno, got {:?}", r.summary.outcome)
    };
    // (x1(0) + x2(0) − r1 − r2)/(v1 + v2 − w) = 2/0.25.
    assert!((t_acc - 8.0).abs() < 1e-3, "t_accumulation = {t_acc}");
}

#[test]
fn shipped_lotka_volterra_nominal_orbit_passes_the_circle_tangentially() {
    let s = shipped_automaton("automaton-lotka-volterra.json");
    let a = &*s.model;
    // Samples every 1e-4 so that the sampled closest approach is within
    // ~1e-9 of the trajectory's.
    let mut options = s.options.clone();
    options.output.dt = Some(1e-4);
    let trace = simulate(a, Problem::new(a.mode0(0.0), 0.0, &a.init, s.t_end), &options).unwrap();
    assert!(matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })));
    assert!(
        trace.events.is_empty(),
        "no crossing: {:?}",
        trace.events.iter().map(|e| e.t).collect::<Vec<_>>()
    );
    let tr = &trace.trajectory;
    let closest = (0..tr.len())
        .map(|k| (tr.y_at(k)[0] - 1.0).hypot(tr.y_at(k)[1] - 1.0))
        .fold(f64::INFINITY, f64::min);
    // The orbit's closest approach to (1, 1) from its first integral
    // V = x − ln x + 3 (y − ln y), independently of the integration: along
    // each ray from the minimum (1, 1) of the convex V, the distance r(φ)
    // where V reaches V(1.3, 1); the orbit's closest approach is min r(φ).
    let v = |x: f64, y: f64| x - x.ln() + 3.0 * (y - y.ln());
    let v0 = v(1.3, 1.0);
    let r_of = |phi: f64| {
        let (mut lo, mut hi) = (0.0_f64, 0.5_f64);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if v(1.0 + mid * phi.cos(), 1.0 + mid * phi.sin()) < v0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    // A fine scan, then golden-section refinement around its best angle.
    let n = 3600;
    let scan = |k: usize| r_of(k as f64 * std::f64::consts::TAU / n as f64);
    let best = (0..n).min_by(|&i, &j| scan(i).total_cmp(&scan(j))).unwrap();
    let step = std::f64::consts::TAU / n as f64;
    let (mut a_phi, mut b_phi) = ((best as f64 - 1.0) * step, (best as f64 + 1.0) * step);
    let golden = 0.5 * (5.0_f64.sqrt() - 1.0);
    for _ in 0..100 {
        let c = b_phi - golden * (b_phi - a_phi);
        let d = a_phi + golden * (b_phi - a_phi);
        if r_of(c) < r_of(d) {
            b_phi = d;
        } else {
            a_phi = c;
        }
    }
    let exact = r_of(0.5 * (a_phi + b_phi));
    // The true orbit stays outside the circle (no event is right) ...
    assert!(exact > 0.15, "closest approach of the true orbit {exact}");
    // ... and the computed one comes as close as it does.
    assert!(
        (closest - exact).abs() < 1e-6,
        "closest approach {closest}, from the first integral {exact}"
    );
    assert_eq!(trace.y_final[2], 0.0);
}

#[test]
fn lotka_volterra_from_the_edge_of_the_initial_box_crosses_the_circle() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/automaton-lotka-volterra.json");
    let mut d: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    d["variables"][0]["init"] = json!(1.292);
    let s = hybridsim_io::scenario::parse_typed(
        &hybridsim_models::automaton::scenario::AutomatonEntry,
        &path,
        &serde_json::to_vec(&d).unwrap(),
        &[],
    )
    .unwrap();
    let a = &*s.model;
    let trace = simulate(a, Problem::new(a.mode0(0.0), 0.0, &a.init, s.t_end), &s.options).unwrap();
    let names: Vec<&str> = trace.events.iter().map(|e| e.label.unwrap()).collect();
    assert_eq!(names, ["enter", "leave"]);
    for e in &trace.events {
        let d = (e.y_minus[0] - 1.0).hypot(e.y_minus[1] - 1.0);
        assert!((d - 0.15).abs() < 1e-9, "crossing at distance {d}");
    }
    // The clock measured the time inside.
    let inside = trace.events.get(1).unwrap().t - trace.events.get(0).unwrap().t;
    assert!((trace.y_final[2] - inside).abs() < 1e-9);
}

#[test]
fn shipped_spacecraft_closes_in_then_aborts_at_120() {
    let s = shipped_automaton("automaton-spacecraft.json");
    let a = &*s.model;
    let trace = simulate(a, Problem::new(a.mode0(0.0), 0.0, &a.init, s.t_end), &s.options).unwrap();
    assert!(matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })));
    let names: Vec<&str> = trace.events.iter().map(|e| e.label.unwrap()).collect();
    assert_eq!(names, ["close_in", "abort"]);
    assert!((trace.events.get(0).unwrap().y_minus[0] + 100.0).abs() < 1e-9);
    assert!((trace.events.get(1).unwrap().t - 120.0).abs() < 1e-9);
}

#[test]
fn shipped_json_ball_and_thermostat_reach_their_documented_outcomes() {
    // The ball (h0 = 10, e = 0.8): the intervals between impacts n and n + 1
    // are 2 e^n v0/g, geometric with ratio e. The Zeno test (defaults:
    // shrink 1e-6 over at least 5 intervals) stops at the first impact n
    // whose interval from impact n − 1 is within 1e-6 of the first one,
    // e^{n−2} ≤ 1e-6, before recording it: n − 1 impacts are in the log.
    let defaults = hybridsim::EventOptions::default();
    let e: f64 = 0.8;
    let n_detect = (defaults.zeno_shrink.ln() / e.ln()).ceil() as usize + 2;
    assert!(n_detect - 2 >= defaults.zeno_min_intervals);
    let (ball, status) = event_times(&shipped("automaton-bouncing-ball.json"));
    assert_eq!((status.as_str(), ball.len()), ("zeno", n_detect - 1));
    let g = 9.81;
    let v0 = (2.0 * g * 10.0_f64).sqrt();
    let t1 = v0 / g;
    for (k, &t) in ball.iter().enumerate() {
        // t_k = t1 + Σ_{i=1}^{k} 2 e^i v0/g, in closed form.
        let t_k = t1 + 2.0 * v0 / g * e * (1.0 - e.powi(k as i32)) / (1.0 - e);
        assert!((t - t_k).abs() < 1e-6, "impact {k} at {t}, closed form {t_k}");
    }
    // The thermostat (rate 0.5, 10/30, thresholds 18/22, from T = 20 on):
    // heating to 22 takes ln(10/8)/0.5, then each leg (cooling 22 → 18
    // toward 10, heating 18 → 22 toward 30) takes ln(12/8)/0.5.
    let (room, status) = event_times(&shipped("automaton-thermostat.json"));
    let first = (10.0_f64 / 8.0).ln() / 0.5;
    let leg = (12.0_f64 / 8.0).ln() / 0.5;
    let switches = ((20.0 - first) / leg).floor() as usize + 1;
    assert_eq!((status.as_str(), room.len()), ("completed", switches));
    for (k, &t) in room.iter().enumerate() {
        let t_k = first + k as f64 * leg;
        assert!((t - t_k).abs() < 1e-6, "switch {k} at {t}, closed form {t_k}");
    }
}
