//! The linear supervisor of the appendix (MODEL.md section 9).

use hybridsim::{simulate, Outcome, Problem, Stop, Trace};
use hybridsim_io::scenario::parse;
use hybridsim_models::linear::scenario::LinearSetup;
use hybridsim_models::linear::{place, spectral_abscissa, LinearSupervisor};
use nalgebra::{DMatrix, DVector};
use serde_json::{json, Value};
use std::path::Path;

fn doc() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/linear-supervisor.json");
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn run(d: &Value) -> (LinearSupervisor, Trace<hybridsim_models::linear::LinearMode>) {
    let s = hybridsim_io::scenario::parse_typed(
        &hybridsim_models::linear::scenario::LinearEntry,
        Path::new("linear.json"),
        &serde_json::to_vec(d).unwrap(),
        &[],
    )
    .unwrap();
    let l: &LinearSetup = &s.model;
    let trace = simulate(&l.model, Problem::new(l.mode0.clone(), 0.0, &l.y0, s.t_end), &s.options).unwrap();
    (l.model.clone(), trace)
}

#[test]
fn switching_stops_in_finite_time_and_the_state_goes_to_zero() {
    let d = doc();
    let (model, trace) = run(&d);
    assert!(matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })));
    assert!(!trace.events.is_empty());
    let last = trace.events.last().unwrap().t;
    assert!(last < 10.0, "last switch at {last} of 30");
    assert_eq!(trace.mode_final.index, model.p_true, "σ settles on p*");
    let n = model.n();
    let norm = trace.y_final[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(norm < 1e-6, "|x(30)| = {norm}");
}

#[test]
fn observer_error_of_the_true_candidate_is_the_matrix_exponential() {
    let mut d = doc();
    d["solver"] = json!({"rtol": 1e-12, "atol": 1e-14});
    let (model, trace) = run(&d);
    let n = model.n();
    let star = &model.candidates[model.p_true];
    let i = model.obs(model.p_true);
    let tr = &trace.trajectory;
    let error = |k: usize| {
        let y = tr.y_at(k);
        DVector::from_iterator(n, (0..n).map(|j| y[i + j] - y[j]))
    };
    let e0 = error(0);
    let mut worst: f64 = 0.0;
    for k in 0..tr.len() {
        let want = (&star.observer * tr.t[k]).exp() * &e0;
        // The error is a difference of two integrated states: compare while it
        // is well above their resolution, rtol·|x|.
        if want.norm() < 1e-3 * e0.norm() {
            break;
        }
        worst = worst.max((error(k) - &want).norm() / want.norm());
    }
    assert!(worst <= 1e-8, "relative deviation {worst:e}");
}

#[test]
fn pole_placement_gives_the_requested_poles() {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 2.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 0.5]);
    let f = place(&a, &b, &[-1.0, -2.0]).unwrap();
    let closed = &a + &b * &f;
    let mut eig: Vec<f64> = closed.complex_eigenvalues().iter().map(|z| z.re).collect();
    eig.sort_by(f64::total_cmp);
    assert!((eig[0] + 2.0).abs() < 1e-12 && (eig[1] + 1.0).abs() < 1e-12, "{eig:?}");
    assert!(spectral_abscissa(&closed) < 0.0);
}

#[test]
fn hurwitz_check_rejects_an_unstable_observer_naming_the_candidate() {
    let mut d = doc();
    let c = d["candidates"][2].as_object_mut().unwrap();
    c.remove("observer_poles");
    c.insert("K".into(), json!([[1.0], [0.0]]));
    let e = parse(
        hybridsim_cli::registry(),
        Path::new("linear.json"),
        &serde_json::to_vec(&d).unwrap(),
    )
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("candidates[2].K"));
    assert!(
        e.kind
            .to_string()
            .contains("candidate `a0.5_b2`: A + K C is not Hurwitz"),
        "{}",
        e.kind.to_string()
    );
}

#[test]
fn hurwitz_check_rejects_an_unstable_controller_naming_the_candidate() {
    let mut d = doc();
    let c = d["candidates"][0].as_object_mut().unwrap();
    c.remove("controller_poles");
    c.insert("F".into(), json!([[0.0, 0.0]]));
    let e = parse(
        hybridsim_cli::registry(),
        Path::new("linear.json"),
        &serde_json::to_vec(&d).unwrap(),
    )
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("candidates[0].F"));
    assert!(
        e.kind.to_string().contains("candidate `a1_b1`: A + B F is not Hurwitz"),
        "{}",
        e.kind.to_string()
    );
}

#[test]
fn unknown_true_candidate_is_bad_input() {
    let mut d = doc();
    d["p_true"] = json!("nobody");
    let e = parse(
        hybridsim_cli::registry(),
        Path::new("linear.json"),
        &serde_json::to_vec(&d).unwrap(),
    )
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("p_true"));
}

#[test]
fn every_error_of_a_linear_file_is_reported() {
    let mut d = doc();
    d["h"] = serde_json::json!(-1.0);
    d["candidates"][0]["A"] = serde_json::json!([[1.0]]);
    d["candidates"][2]["observer_poles"] = serde_json::json!([1.0, 2.0]);
    let e = parse(
        hybridsim_cli::registry(),
        Path::new("linear.json"),
        &serde_json::to_vec(&d).unwrap(),
    )
    .unwrap_err();
    let fields: Vec<&str> = e.errors().map(|(f, _)| f.unwrap_or_default()).collect();
    assert_eq!(fields, ["h", "candidates[0].A", "candidates[2].K"], "{e}");
}
