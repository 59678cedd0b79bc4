//! The supervisor at long horizons (`book/src/model.md` section 8): the paper's
//! claims are about t → ∞, so they are checked to λT = 3000, against the
//! previous representations at short horizons, across tolerances, and
//! against an independent integration that does not use the box quadratic.

use crate::common;

use common::family::WithFamily;
use common::reference::{self, CoefficientBox, ScaledGrid};
use common::{box_scenario, parking, run_parking, SplitMix};
use hybridsim::model::{Cause, HybridModel};
use hybridsim::{simulate, Outcome, Problem, Stop, Tolerance, Trace};
use hybridsim_hlm1999::boxlog::Offset;
use hybridsim_hlm1999::config::Validated;
use hybridsim_hlm1999::control::brockett;
use hybridsim_hlm1999::shared::Representation;
use hybridsim_hlm1999::{EstimatorInit, Form, SupervisorMode};
use serde_json::{json, Value};

/// `(t, σ)` of every switch.
fn switch_list<M: hybridsim_hlm1999::SupervisorState>(trace: &Trace<M>) -> Vec<(f64, [f64; 2])> {
    trace
        .events
        .iter()
        .filter(|e| e.label == Some("switch"))
        .map(|e| (e.t, e.to.sigma()))
        .collect()
}

fn summary<M: std::fmt::Debug>(o: &Outcome<M>) -> (&'static str, String) {
    let message = match o {
        Outcome::Stop(Stop::Completed { t }) => format!("t = {t}"),
        Outcome::Stop(Stop::Terminal { .. }) => format!("{o:?}"),
        other => other.to_string(),
    };
    (o.status(), message)
}

/// Runs a shipped parking file (grid or box) with `edits`: the switches,
/// the outcome's status and message, the final state.
/// What a run gives the tests: switches, `(status, message)`, final state.
type RunResult = (Vec<(f64, [f64; 2])>, (&'static str, String), Vec<f64>);

fn run_any(file: &str, edits: Value) -> RunResult {
    let s = parking(file, edits);
    match &*s.model {
        Validated::Grid(p) => {
            let trace = simulate(
                &p.model,
                Problem::new(p.mode0.clone(), s.t0, &p.y0, s.t_end),
                &s.options,
            )
            .unwrap();
            (switch_list(&trace), summary(&trace.outcome), trace.y_final.clone())
        }
        Validated::Box(b) => {
            let trace = simulate(
                &b.model,
                Problem::new(b.mode0.clone(), s.t0, &b.y0, s.t_end),
                &s.options,
            )
            .unwrap();
            (switch_list(&trace), summary(&trace.outcome), trace.y_final.clone())
        }
    }
}

/// The shipped scenario to `t_end = 3000/λ` completes and makes the switches
/// it makes to `t_end = 30`, in the same order at the same times (plus
/// whatever switches come later).
fn completes_at_long_horizon(file: &str) {
    let s = parking(file, json!({}));
    let lambda = match &*s.model {
        Validated::Grid(p) => p.model.params.lambda,
        Validated::Box(b) => b.model.params.lambda,
    };
    let (short, o_short, _) = run_any(file, json!({"t_end": 30.0}));
    let (long, o_long, _) = run_any(file, json!({"t_end": 3000.0 / lambda}));
    assert_eq!(o_short.0, "completed", "{o_short:?}");
    assert_eq!(o_long.0, "completed", "{file} to λT = 3000: {o_long:?}");
    let early: Vec<_> = long.iter().filter(|(t, _)| *t <= 30.0).cloned().collect();
    assert_eq!(early.len(), short.len(), "{file}: {short:?} vs {early:?}");
    for ((ta, sa), (tb, sb)) in short.iter().zip(&early) {
        assert_eq!(sa, sb, "{file}: σ sequence");
        assert!((ta - tb).abs() <= 1e-9, "{file}: switch at {ta} vs {tb}");
    }
}

#[test]
fn parking_exact_completes_to_lambda_t_3000() {
    completes_at_long_horizon("parking-exact.json");
}

#[test]
fn parking_practical_completes_to_lambda_t_3000() {
    completes_at_long_horizon("parking-practical.json");
}

#[test]
fn parking_z_axis_completes_to_lambda_t_3000() {
    completes_at_long_horizon("parking-z-axis.json");
}

#[test]
fn fig4_exact_completes_to_lambda_t_3000() {
    completes_at_long_horizon("fig4-exact.json");
}

#[test]
fn fig4_practical_completes_to_lambda_t_3000() {
    completes_at_long_horizon("fig4-practical.json");
}

#[test]
fn fig4_exact_with_estimators_away_completes_to_lambda_t_3000() {
    completes_at_long_horizon("fig4-exact-away.json");
}

fn norm3(v: &[f64]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

#[test]
fn grid_20_random_starts_stop_switching_by_t_30_and_decay_like_1_over_t_to_3000() {
    let mut rng = SplitMix(11);
    for case in 0..20 {
        let (x0, init) = rng.grid_start();
        let s = parking(
            "parking-exact.json",
            json!({"x0": x0, "estimator_init": init, "t_end": 3000.0}),
        );
        let (p, trace) = run_parking(&s);
        assert!(
            matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })),
            "case {case}: {:?}",
            trace.outcome
        );
        let late: Vec<_> = switch_list(&trace).into_iter().filter(|(t, _)| *t > 30.0).collect();
        assert!(late.is_empty(), "case {case}: switches after t = 30: {late:?}");
        assert_eq!(trace.mode_final.sigma, p.model.params.p_true, "case {case}: final σ");
        // t·|x_u(t)| at the checkpoints: bounded above and below, i.e. |x_u| ~ 1/t.
        let tr = &trace.trajectory;
        let at = |t: f64| {
            let k = tr.t.partition_point(|&s| s < t).min(tr.len() - 1);
            tr.t[k] * norm3(tr.y_at(k))
        };
        let marks: Vec<f64> = [300.0, 1000.0, 3000.0].iter().map(|&t| at(t)).collect();
        for w in marks.windows(2) {
            let ratio = w[1] / w[0];
            assert!(
                (0.5..=2.0).contains(&ratio),
                "case {case}: t·|x_u| at 300, 1000, 3000: {marks:?}"
            );
        }
    }
}

/// The switch lists agree in order and σ, with times within `tol`.
fn same_switches(a: &[(f64, [f64; 2])], b: &[(f64, [f64; 2])], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: {a:?} vs {b:?}");
    for ((ta, sa), (tb, sb)) in a.iter().zip(b) {
        let close = (0..2).all(|i| (sa[i] - sb[i]).abs() <= 1e-6 * sa[i].abs().max(1.0));
        assert!(close, "{what}: σ {sa:?} vs {sb:?}");
        assert!((ta - tb).abs() <= tol, "{what}: switch at {ta} vs {tb}");
    }
}

/// The same switches at rtol 1e-8, 1e-10 and 1e-12: times within 1e-6
/// between 1e-10 and 1e-12, within `time_tol_1e8` at 1e-8 (see the box test).
fn tolerance_robust(file: &str, edits: Value, t_end: f64, time_tol_1e8: f64) {
    let runs: Vec<_> = [(1e-8, 1e-10), (1e-10, 1e-12), (1e-12, 1e-14)]
        .iter()
        .map(|&(rtol, atol)| {
            let mut e = edits.clone();
            e["t_end"] = json!(t_end);
            e["solver"] = json!({"rtol": rtol, "atol": atol});
            let (sw, outcome, _) = run_any(file, e);
            assert_eq!(outcome.0, "completed", "rtol {rtol}: {outcome:?}");
            sw
        })
        .collect();
    assert!(!runs[1].is_empty());
    same_switches(&runs[0], &runs[1], time_tol_1e8, "rtol 1e-8 vs 1e-10");
    same_switches(&runs[2], &runs[1], 1e-6, "rtol 1e-12 vs 1e-10");
}

#[test]
fn grid_switch_sequence_is_the_same_at_rtol_1e8_1e10_1e12_to_t_3000() {
    tolerance_robust("parking-exact.json", json!({}), 3000.0, 1e-6);
}

#[test]
fn grid_practical_switch_sequence_is_the_same_at_three_tolerances_to_t_3000() {
    tolerance_robust("parking-practical.json", json!({}), 3000.0, 1e-6);
}

#[test]
fn box_switch_sequence_is_the_same_at_rtol_1e8_1e10_1e12_to_t_300() {
    // The sequence (order and σ) is the same at all three tolerances; times
    // agree within 1e-6 between rtol 1e-10 and 1e-12. At rtol 1e-8 the late
    // switches move by more (1.7e-6 at t = 40.26, 2.1e-5 at t = 65.53): they
    // are ill-conditioned in time, because there Q ≪ m and the guard
    // ln(1 + Q/m) − ln(1 + h) rises with slope ≲ hλ = 0.05, so the ~1e-7
    // error in ln π that rtol 1e-8 leaves is magnified 20× and more. No time
    // bound is asserted at rtol 1e-8.
    tolerance_robust("fig4-exact-away.json", json!({}), 300.0, f64::INFINITY);
}

#[test]
fn box_practical_switch_sequence_is_the_same_at_three_tolerances_to_t_300() {
    tolerance_robust("fig4-practical-away.json", json!({}), 300.0, 1e-6);
}

/// Per-component tolerances of the previous representation: `atol·π0` on
/// its scaled signals, as its loader set them.
fn scaled_atol(dim: usize, atol: f64, pi0: f64, perf: impl Iterator<Item = usize>) -> Tolerance {
    let mut per = vec![atol; dim];
    for i in perf {
        per[i] = atol * pi0;
    }
    Tolerance::PerComponent(per)
}

#[test]
fn log_form_and_the_previous_scaled_form_agree_on_the_grid_to_t_30() {
    let s = parking("parking-exact.json", json!({"t_end": 30.0}));
    let (p, trace) = run_parking(&s);
    let m = &p.model;
    let old = ScaledGrid {
        candidates: m.candidates.clone(),
        p_true: m.params.p_true,
        lambda: m.params.lambda,
        h: m.params.h,
        delta: m.params.delta,
        law: m.params.law,
    };
    let y0 = old.initial_state([-1.0, 2.0, 1.0], &EstimatorInit::Zero, p.pi0);
    let mode0 = old.select(0.0, &y0, 0);
    // σ(0) has r_σ = 0 exactly in the previous form too: s = 0.
    assert_eq!(mode0.s, 0);
    let mut options = s.options.clone();
    options.step.atol = scaled_atol(old.dim(), 1e-12, p.pi0, (0..old.n()).map(|k| old.perf(k)));
    let old_trace = simulate(&old, Problem::new(mode0, 0.0, &y0, 30.0), &options).unwrap();
    assert!(matches!(old_trace.outcome, Outcome::Stop(Stop::Completed { .. })));
    let old_switches: Vec<_> = old_trace
        .events
        .iter()
        .filter(|e| e.label == Some("switch"))
        .map(|e| (e.t, e.to.sigma))
        .collect();
    assert!(old_switches.len() >= 4);
    same_switches(&switch_list(&trace), &old_switches, 1e-9, "log vs scaled form");
}

#[test]
fn minimum_form_and_the_previous_coefficient_form_agree_on_the_box_to_t_12() {
    let (s, b) = box_scenario("fig4-exact-away.json", json!({"t_end": 12.0}));
    let trace = simulate(&b.model, Problem::new(b.mode0.clone(), 0.0, &b.y0, 12.0), &s.options).unwrap();
    assert!(trace
        .events
        .iter()
        .any(|e| e.to.representation == Representation::Minimum));
    let m = &b.model;
    let old = CoefficientBox {
        bounds: m.bounds,
        p_true: m.params.p_true,
        lambda: m.params.lambda,
        h: m.params.h,
        delta: m.params.delta,
        law: m.params.law,
    };
    // The shared estimator's start as the file gives it.
    let doc: Value = serde_json::from_slice(&std::fs::read(&s.file).unwrap()).unwrap();
    let init: Vec<f64> = serde_json::from_value(doc["estimator_init"].clone()).unwrap();
    let y0 = old.initial_state(
        [-1.0, 2.0, 1.0],
        &reference::SharedInit::Explicit(init.try_into().unwrap()),
        b.pi0,
    );
    let mode0 = old.select(0.0, &y0, 0);
    let mut options = s.options.clone();
    options.step.atol = scaled_atol(17, 1e-12, b.pi0, 11..17);
    let old_trace = simulate(&old, Problem::new(mode0, 0.0, &y0, 12.0), &options).unwrap();
    assert!(
        matches!(old_trace.outcome, Outcome::Stop(Stop::Completed { .. })),
        "{:?}",
        old_trace.outcome
    );
    let old_switches: Vec<_> = old_trace
        .events
        .iter()
        .filter(|e| e.label == Some("switch"))
        .map(|e| (e.t, e.to.sigma))
        .collect();
    assert!(old_switches.len() >= 3, "{old_switches:?}");
    same_switches(&switch_list(&trace), &old_switches, 1e-9, "minimum vs coefficient form");
}

#[test]
fn box_hysteresis_agrees_with_an_integration_that_does_not_use_the_quadratic_to_t_100() {
    // Exact law, estimators away from the plant: σ keeps switching, with
    // σ − p* down to ~1e-20 by t = 100. The direct signals are integrated
    // from t0 with the errors unscaled, which is sound to λt ≈ 100 (beyond,
    // their own decayed errors are what the model's representation exists
    // to avoid).
    let t_end = 100.0;
    let (s, b) = box_scenario("fig4-exact-away.json", json!({"t_end": t_end}));
    let first = simulate(&b.model, Problem::new(b.mode0.clone(), 0.0, &b.y0, t_end), &s.options).unwrap();
    let mut ps: Vec<[f64; 2]> = vec![b.mode0.sigma];
    ps.extend(switch_list(&first).iter().map(|(_, s)| *s));
    // The σ values near p* are p* to the last float; add points off it.
    ps.extend([[0.3, 0.4], [1.7, 2.6], [1.0, 1.0]]);
    let (model, y0) = WithFamily::new(&b, ps);
    // The added states are left out of the error norm (tolerances that never
    // bind) and the model's own tolerances scaled by sqrt(n/N), so that the
    // RMS norm, and with it the step sequence, is that of the first run up
    // to rounding.
    let mut options = s.options.clone();
    let (base, added) = (model.base(), model.dim() - model.base());
    let c = (base as f64 / model.dim() as f64).sqrt();
    let per = |own: f64, free: f64| {
        let mut v = vec![own * c; base];
        v.extend(std::iter::repeat_n(free, added));
        Tolerance::PerComponent(v)
    };
    options.step.rtol = per(1e-10, 1e6);
    options.step.atol = per(1e-12, 1e6);
    let trace = simulate(&model, Problem::new(b.mode0.clone(), 0.0, &y0, t_end), &options).unwrap();
    assert!(
        matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })),
        "{:?}",
        trace.outcome
    );
    // Only a check that the two runs correspond (the late switches move by
    // ~3e-9 with the rounding of the norm); the assertions are below.
    same_switches(
        &switch_list(&trace),
        &switch_list(&first),
        1e-7,
        "with the direct signals added",
    );
    let nearest = |sigma: [f64; 2]| {
        model
            .ps
            .iter()
            .position(|p| (p[0] - sigma[0]).abs() <= 1e-9 && (p[1] - sigma[1]).abs() <= 1e-9)
            .unwrap()
    };
    let n = model.base();
    let h = b.model.params.h.ln_1p();
    // At every switch before λt = 100: ln(π_σ(t⁻)/π_σnew(t⁻)) = ln(1 + h), in
    // the direct signals, for switches whose σ are distinct floats.
    let mut checked = 0;
    for e in trace.events.iter().filter(|e| e.label == Some("switch")) {
        let (k_from, k_to) = (nearest(e.from.sigma), nearest(e.to.sigma));
        let direct = (e.y_minus[model.pi_bar(k_from)] / e.y_minus[model.pi_bar(k_to)]).ln();
        let off = e.from.offset.minus(&e.to.offset);
        // Only where σ as floats still resolves the offset of the switch.
        if off.0 > -30.0 && k_from != k_to {
            assert!(
                (direct - h).abs() <= 1e-8,
                "switch at t = {}: ln(π_σ/π_σ') = {direct}, ln(1+h) = {h}",
                e.t
            );
            checked += 1;
        }
    }
    assert!(checked >= 5, "only {checked} switches checked");
    // At every sample: ln π_p from the representation equals the direct one
    // at the fixed points.
    let tr = &trace.trajectory;
    let mode0 = b.mode0.clone();
    let mut worst: f64 = 0.0;
    for m in 0..tr.len() {
        let mode = trace.mode_at(&mode0, tr.j[m]);
        let y = tr.y_at(m);
        for (k, p) in model.ps.iter().enumerate().skip(model.ps.len() - 3) {
            let o = Offset::from_vec([p[0] - b.model.params.p_true[0], p[1] - b.model.params.p_true[1]]);
            let rep = b.model.ln_pi_bar(mode.representation, tr.t[m], &y[..n], &o);
            worst = worst.max((rep - y[model.pi_bar(k)].ln()).abs());
        }
    }
    assert!(worst <= 1e-8, "|ln π̄ (representation) − ln π̄ (direct)| up to {worst:e}");
}

#[test]
fn a_switch_that_leaves_the_hysteresis_test_holding_is_a_precision_error_not_chattering() {
    let s = parking("parking-exact.json", json!({}));
    let (p, trace) = run_parking(&s);
    let e = trace.events.iter().find(|e| e.label == Some("switch")).unwrap();
    // A corrupted switch: σ set to a candidate other than the argmin.
    let wrong = (0..p.model.n())
        .find(|&k| k != e.to.index && p.model.hysteresis(e.to.form, k, e.y_plus) >= 0.0)
        .expect("some candidate satisfies the hysteresis test");
    let to = SupervisorMode {
        sigma: p.model.candidates[wrong],
        index: wrong,
        ..e.to.clone()
    };
    let err = p
        .model
        .check_switch(&to, Cause::Guards(&[0]), e.t, e.y_plus)
        .unwrap_err();
    assert!(err.message.contains("lost precision"), "{err}");
    // The real switch passes the check.
    assert!(p.model.check_switch(e.to, Cause::Guards(&[0]), e.t, e.y_plus).is_ok());
    assert_eq!(e.to.form, Form::Linear);
}

#[test]
fn theorem_1_to_t_3000_switching_stops_on_p_star_and_r_sigma_follows_equation_23() {
    let s = parking("parking-exact.json", json!({"t_end": 3000.0}));
    let (p, trace) = run_parking(&s);
    assert!(matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })));
    let sw = switch_list(&trace);
    assert!(sw.last().unwrap().0 < 30.0);
    assert_eq!(trace.mode_final.sigma, p.model.params.p_true);
    // (23): r(t) = r(T)/(r(T)(t − T) + 1) from T = 100 on.
    let tr = &trace.trajectory;
    let form = trace.mode_final.form;
    let r = |k: usize| p.model.estimate(form, tr.t[k], tr.y_at(k), trace.mode_final.index).r();
    let k0 = tr.t.partition_point(|&t| t < 100.0);
    let (t_0, r_0) = (tr.t[k0], r(k0));
    let worst = (k0..tr.len())
        .map(|k| {
            let want = r_0 / (r_0 * (tr.t[k] - t_0) + 1.0);
            (r(k) - want).abs() / want
        })
        .fold(0.0, f64::max);
    assert!(worst <= 1e-6, "r_σ deviates from (23) by {worst:e} over [100, 3000]");
}

#[test]
fn theorem_5_to_t_3000_r_converges_to_r_star_and_z_to_zero() {
    let s = parking("parking-practical.json", json!({"t_end": 3000.0}));
    let (p, trace) = run_parking(&s);
    assert!(matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })));
    assert!(switch_list(&trace).last().unwrap().0 < 30.0);
    let c = p.model.circle().unwrap();
    let y = &trace.y_final;
    // (28): r_σ' = −r_σ + r*, and the plant follows: D = R − r* and z decay
    // with the loop, not to a rounding floor (1e-17): by t = 3000 they have
    // left the double range.
    assert!(
        y[c.index].abs() < 1e-300 && y[c.index + 1].abs() < 1e-300,
        "D, z = {:?}",
        &y[c.index..]
    );
    // The plant pose, integrated on its own, agrees with the circle state
    // to the integration tolerance.
    let b = brockett(y[0], y[1], y[2]);
    let from_pose = b.x.hypot(b.y) - c.r_star;
    assert!(
        (from_pose - y[c.index]).abs() < 1e-9,
        "R − r* from the pose {from_pose:e}"
    );
}

#[test]
fn identity_10_holds_in_the_log_form_to_t_3000() {
    // e_{p*}(t) = e^{−t} e_{p*}(0): in log form ê_{p*} = e_{p*}/sqrt(π_{p*}),
    // so ln|ê_{p*}| + (v_{p*} − λt)/2 = −t + ln|e_{p*}(0)| while it is normal.
    let s = parking("parking-exact.json", json!({"t_end": 3000.0}));
    let (p, trace) = run_parking(&s);
    let star = p
        .model
        .candidates
        .iter()
        .position(|&c| c == p.model.params.p_true)
        .unwrap();
    let e0 = norm3(&p.model.error(Form::Linear, 0.0, &p.y0, star));
    let tr = &trace.trajectory;
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    for k in 0..tr.len() {
        if tr.t[k] < 3.0 {
            continue;
        }
        let e = p.model.error(Form::Log, tr.t[k], tr.y_at(k), star);
        // Scaled, so that the squares of components near 1e-200 do not underflow.
        let n = e[0].hypot(e[1]).hypot(e[2]);
        if n < 1e-290 {
            break;
        }
        worst = worst.max((n.ln() - (e0.ln() - tr.t[k])).abs());
        checked += 1;
    }
    assert!(checked > 1000);
    assert!(worst <= 1e-6, "ln|e_p*| off e^(−t) e(0) by {worst:e}");
}

/// `(t, log10 |σ − p*|)` at every switch of a box run of fig4-exact-away.json
/// to `t_end`, with λ = `lambda`, at `rtol` (atol 100 times smaller).
fn box_switch_offsets(lambda: f64, t_end: f64, rtol: f64) -> Vec<(f64, f64)> {
    let (s, b) = box_scenario(
        "fig4-exact-away.json",
        json!({"lambda": lambda, "t_end": t_end, "output": {"steps": false},
               "solver": {"rtol": rtol, "atol": rtol / 100.0, "max_steps": 20_000_000}}),
    );
    let trace = simulate(
        &b.model,
        Problem::new(b.mode0.clone(), s.t0, &b.y0, s.t_end),
        &s.options,
    )
    .unwrap();
    assert_eq!(trace.outcome.status(), "completed", "λ = {lambda}: {:?}", trace.outcome);
    trace
        .events
        .iter()
        .filter(|e| e.label == Some("switch"))
        .filter_map(|e| e.to.offset.log10_norm().map(|l| (e.t, l)))
        .collect()
}

#[test]
fn box_exact_switching_never_stops_its_times_grow_by_the_factor_2_min_1_lambda_over_lambda() {
    // book/src/model.md, "Switching over a box never stops": after a switch at
    // t_k, |σ − p*| = |p̂(t_k) − p*| ~ e^{−μ t_k} with μ = min(1, λ), while
    // min π ~ e^{−λt}; the hysteresis test next holds when
    // e^{λt − 2μ t_k} reaches a slowly varying level, so t_{k+1}/t_k → 2μ/λ
    // (> 1 for λ < 2: infinitely many switches, none accumulating).
    for (lambda, mu) in [(0.5, 0.5), (1.0, 1.0), (1.5, 1.0)] {
        let sw = box_switch_offsets(lambda, 3000.0, 1e-10);
        let late: Vec<_> = sw.iter().filter(|(t, _)| *t > 100.0).collect();
        assert!(late.len() >= 4, "λ = {lambda}: switches after t = 100: {late:?}");
        assert!(
            late.last().unwrap().0 > 1000.0,
            "λ = {lambda}: switching stopped: {late:?}"
        );
        let n = late.len();
        let ratio = late[n - 1].0 / late[n - 2].0;
        let predicted = 2.0 * mu / lambda;
        // The law holds up to an O(ln t_k / t_k) term (the slowly varying
        // level): about 1 to 2 % at t_k ≈ 1000, below the 3 % allowed.
        assert!(
            (ratio / predicted - 1.0).abs() < 0.03,
            "λ = {lambda}: t_(k+1)/t_k = {ratio}, predicted {predicted}: {late:?}"
        );
        // |σ − p*| decays at the rate μ between the last two switches.
        let rate = -(late[n - 1].1 - late[n - 2].1) * std::f64::consts::LN_10 / (late[n - 1].0 - late[n - 2].0);
        assert!(
            (rate / mu - 1.0).abs() < 0.02,
            "λ = {lambda}: rate {rate}, predicted {mu}"
        );
    }
    // Not an artefact of the tolerance: the same switches at rtol 1e-12.
    let a = box_switch_offsets(1.0, 3000.0, 1e-10);
    let b = box_switch_offsets(1.0, 3000.0, 1e-12);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x.0 - y.0).abs() <= 1e-3 * x.0.max(1.0), "{x:?} vs {y:?}");
    }
}
