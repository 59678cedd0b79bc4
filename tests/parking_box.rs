//! State sharing over a box of candidates (Section 5) and the paper's
//! observations on Fig. 4, each as its own test.

use crate::common;

use common::family::WithFamily;
use common::{box_scenario, SplitMix};
use hybridsim::{simulate, Outcome, Problem, Stop, Trace};
use hybridsim_hlm1999::boxlog::Offset;
use hybridsim_hlm1999::boxmin::{minimize, value, Coefficients};
use hybridsim_hlm1999::neighbourhood_entry;
use hybridsim_hlm1999::shared::{BoxMode, Representation};
use proptest::prelude::*;
use serde_json::json;

const BOX: [[f64; 2]; 2] = [[0.1, 2.0], [0.1, 3.0]];

/// The minimum over a 2001 × 2001 grid of the box.
fn brute_force(c: &Coefficients, bounds: [[f64; 2]; 2]) -> f64 {
    let n = 2000;
    let mut best = f64::INFINITY;
    for i in 0..=n {
        let p1 = bounds[0][0] + (bounds[0][1] - bounds[0][0]) * i as f64 / n as f64;
        for j in 0..=n {
            let p2 = bounds[1][0] + (bounds[1][1] - bounds[1][0]) * j as f64 / n as f64;
            best = best.min(value(c, [p1, p2]));
        }
    }
    best
}

/// Coefficients of `c + Σ_k w_k (α_k + β_k p1 + γ_k p2)²`: convex by construction.
fn convex(terms: &[(f64, f64, f64, f64)], c: f64) -> Coefficients {
    let mut q = [c, 0.0, 0.0, 0.0, 0.0, 0.0];
    for &(w, a, b, g) in terms {
        q[0] += w * a * a;
        q[1] += w * 2.0 * a * b;
        q[2] += w * 2.0 * a * g;
        q[3] += w * b * b;
        q[4] += w * 2.0 * b * g;
        q[5] += w * g * g;
    }
    q
}

fn assert_minimizer(c: &Coefficients) -> [f64; 2] {
    let (p, v) = minimize(c, BOX);
    assert!(
        p[0] >= BOX[0][0] && p[0] <= BOX[0][1] && p[1] >= BOX[1][0] && p[1] <= BOX[1][1],
        "{p:?} outside"
    );
    assert_eq!(v, value(c, p));
    let grid = brute_force(c, BOX);
    assert!(v <= grid + 1e-12, "exact {v} > grid {grid}");
    p
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 24,
        rng_seed: proptest::test_runner::RngSeed::Fixed(5),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn minimizer_beats_a_2001_by_2001_grid(
        terms in prop::collection::vec((0.0..2.0f64, -3.0..3.0f64, -2.0..2.0f64, -2.0..2.0f64), 1..4),
        c in 0.0..1.0f64,
    ) {
        assert_minimizer(&convex(&terms, c));
    }
}

#[test]
fn minimizer_finds_an_interior_minimum() {
    // (p1 − 1)² + (p2 − 1.5)² + 0.3 (p1 − p2)²
    let c = convex(
        &[(1.0, -1.0, 1.0, 0.0), (1.0, -1.5, 0.0, 1.0), (0.3, 0.0, 1.0, -1.0)],
        0.01,
    );
    let p = assert_minimizer(&c);
    assert!(
        p[0] > 0.1 && p[0] < 2.0 && p[1] > 0.1 && p[1] < 3.0,
        "{p:?} should be interior"
    );
}

#[test]
fn minimizer_finds_a_minimum_on_an_edge() {
    // Centre at p2 = 4, outside above the box; p1 free in the interior.
    let c = convex(&[(1.0, -1.0, 1.0, 0.0), (1.0, -4.0, 0.0, 1.0)], 0.0);
    let p = assert_minimizer(&c);
    assert_eq!(p[1], 3.0);
    assert!((p[0] - 1.0).abs() < 1e-12);
}

#[test]
fn minimizer_finds_a_minimum_at_a_corner() {
    let c = convex(&[(1.0, 5.0, 1.0, 0.0), (1.0, 5.0, 0.0, 1.0)], 0.0);
    assert_eq!(assert_minimizer(&c), [0.1, 0.1]);
}

#[test]
fn minimizer_handles_a_singular_hessian() {
    // (p1 + p2 − 2)²: a valley of minimizers along a line.
    let c = convex(&[(1.0, -2.0, 1.0, 1.0)], 0.5);
    let p = assert_minimizer(&c);
    assert!((p[0] + p[1] - 2.0).abs() < 1e-12, "{p:?}");
    // A linear function: a corner.
    assert_eq!(minimize(&[1.0, 2.0, -1.0, 0.0, 0.0, 0.0], BOX).0, [0.1, 3.0]);
}

#[test]
fn minimizer_ties_go_to_the_corner_a1_a2() {
    assert_eq!(minimize(&[0.01, 0.0, 0.0, 0.0, 0.0, 0.0], BOX).0, [0.1, 0.1]);
}

fn with_family_run(t_end: f64) -> (WithFamily, BoxMode, Trace<BoxMode>) {
    let (s, b) = box_scenario(
        "fig4-exact.json",
        json!({"estimator_init": "zero", "t_end": t_end, "solver": {"rtol": 1e-11, "atol": 1e-13}}),
    );
    let ps: Vec<[f64; 2]> = [0.3, 1.0, 1.7]
        .iter()
        .flat_map(|&a| [0.4, 1.2, 2.6].map(|c| [a, c]))
        .collect();
    let (model, y0) = WithFamily::new(&b, ps);
    let trace = simulate(&model, Problem::new(b.mode0.clone(), 0.0, &y0, t_end), &s.options).unwrap();
    assert!(matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })));
    assert!(trace.events.iter().any(|e| e.label == Some("switch")));
    assert!(
        trace
            .events
            .iter()
            .any(|e| e.to.representation == Representation::Minimum),
        "the run should cover both representations"
    );
    (model, b.mode0, trace)
}

#[test]
fn state_sharing_equals_the_family_of_estimators() {
    let (model, _, trace) = with_family_run(20.0);
    let tr = &trace.trajectory;
    let n = model.base();
    let mut worst: f64 = 0.0;
    for m in 0..tr.len() {
        let y = tr.y_at(m);
        for (k, &p) in model.ps.iter().enumerate() {
            let shared = model.inner.estimate(tr.t[m], &y[..n], p);
            let i = model.error(k);
            let d = [
                (shared.ex - y[i]).abs(),
                (shared.ey - y[i + 1]).abs(),
                (shared.ez - y[i + 2]).abs(),
            ];
            worst = worst.max(d[0].max(d[1]).max(d[2]));
        }
    }
    assert!(worst <= 1e-9, "shared and per-candidate errors differ by {worst:e}");
}

#[test]
fn pi_from_the_quadratic_equals_pi_integrated_directly_in_both_representations() {
    let (model, mode0, trace) = with_family_run(20.0);
    let tr = &trace.trajectory;
    let n = model.base();
    let mut worst = [0.0f64; 2];
    for m in 0..tr.len() {
        let y = tr.y_at(m);
        let mode = trace.mode_at(&mode0, tr.j[m]);
        let r = mode.representation;
        for (k, &p) in model.ps.iter().enumerate() {
            let o = Offset::from_vec([p[0] - model.inner.params.p_true[0], p[1] - model.inner.params.p_true[1]]);
            let quadratic = model.inner.ln_pi_bar(r, tr.t[m], &y[..n], &o);
            let direct = y[model.pi_bar(k)].ln();
            let w = &mut worst[usize::from(r == Representation::Minimum)];
            *w = w.max((quadratic - direct).abs());
        }
    }
    assert!(
        worst[0] <= 1e-9 && worst[1] <= 1e-9,
        "|ln π̄ − ln π̄ direct| ≤ {worst:?} (coefficients, minimum)"
    );
}

#[test]
fn every_switch_of_a_box_run_has_a_zero_guard_at_its_left_limit() {
    let (s, b) = box_scenario("fig4-exact.json", json!({"estimator_init": "zero"}));
    let trace = simulate(&b.model, Problem::new(b.mode0.clone(), 0.0, &b.y0, s.t_end), &s.options).unwrap();
    let mut checked = 0;
    for (k, e) in trace.events.iter().enumerate() {
        if e.label != Some("switch") || (k > 0 && trace.events.get(k - 1).unwrap().t == e.t) {
            continue;
        }
        let (_, _, ln_min) = b.model.argmin(e.from.representation, e.t, e.y_minus);
        let g = b.model.hysteresis(e.from, e.t, e.y_minus);
        // Relative to π: the guard is linear in π̄ in coefficient form.
        let relative = match e.from.representation {
            Representation::Coefficients => g / ln_min.exp(),
            Representation::Minimum => g,
        };
        assert!(
            g >= 0.0 && relative <= 1e-9,
            "guard {g:e} at the left limit of the switch at t = {}",
            e.t
        );
        assert!(b.model.hysteresis(e.to, e.t, e.y_plus) < 0.0);
        checked += 1;
    }
    assert!(checked >= 3, "only {checked} located switches");
}

fn norm3(v: &[f64]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

#[test]
fn fig4_exact_law_drives_the_state_toward_zero() {
    let (s, b) = box_scenario("fig4-exact.json", json!({}));
    let trace = simulate(&b.model, Problem::new(b.mode0.clone(), 0.0, &b.y0, s.t_end), &s.options).unwrap();
    let tr = &trace.trajectory;
    // The envelope of |x_u| over successive windows decreases.
    let windows = [(0.0, 5.0), (5.0, 10.0), (10.0, 20.0), (20.0, 30.0), (30.0, 40.0)];
    let peaks: Vec<f64> = windows
        .iter()
        .map(|&(a, z)| {
            (0..tr.len())
                .filter(|&k| tr.t[k] >= a && tr.t[k] <= z)
                .map(|k| norm3(tr.y_at(k)))
                .fold(0.0, f64::max)
        })
        .collect();
    for w in peaks.windows(2) {
        assert!(w[1] < w[0], "peaks of |x_u| per window: {peaks:?}");
    }
    assert!(norm3(&trace.y_final) < 0.06, "|x_u(t_end)| = {}", norm3(&trace.y_final));
}

/// Entry times for good into r ≤ 2 r* of the exact and practical laws.
fn entry_times(edits: serde_json::Value) -> (f64, f64) {
    let run = |file: &str| {
        let (s, b) = box_scenario(file, edits.clone());
        let trace = simulate(&b.model, Problem::new(b.mode0.clone(), 0.0, &b.y0, s.t_end), &s.options).unwrap();
        neighbourhood_entry(&trace.trajectory, 0.2).1.unwrap_or(f64::INFINITY)
    };
    (run("fig4-exact.json"), run("fig4-practical.json"))
}

#[test]
fn fig4_practical_law_reaches_the_neighbourhood_sooner_shipped() {
    let (exact, practical) = entry_times(json!({}));
    println!("shipped Fig. 4 pose: r ≤ 2 r* for good from t = {exact} (exact), {practical} (practical)");
    assert!(practical < exact, "exact {exact}, practical {practical}");
}

#[test]
fn fig4_practical_law_reaches_the_neighbourhood_sooner_for_10_random_poses() {
    let mut rng = SplitMix(4);
    for case in 0..10 {
        let x0 = [rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0), rng.uniform(-3.0, 3.0)];
        let (exact, practical) = entry_times(json!({"x0": x0}));
        println!("pose {case} {x0:.3?}: r ≤ 2 r* for good from t = {exact:.3} (exact), {practical:.3} (practical)");
        assert!(
            practical < exact,
            "pose {case} {x0:?}: exact {exact}, practical {practical}"
        );
    }
}
