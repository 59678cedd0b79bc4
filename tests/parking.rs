//! The paper's claims about the supervisor, each as its own test, to
//! tolerances the integrator reaches.

use crate::common;

use common::{parking, run_parking, SplitMix};
use hybridsim::{Outcome, Stop, Trace};
use hybridsim_hlm1999::control::{brockett, candidate, f_p, g_p, Estimate};
use hybridsim_hlm1999::{Form, GridSupervisor, SupervisorMode};
use serde_json::json;

fn solver(rtol: f64, atol: f64) -> serde_json::Value {
    json!({"rtol": rtol, "atol": atol})
}

/// Indices of the switch events.
fn switches(trace: &Trace<SupervisorMode>) -> Vec<usize> {
    (0..trace.events.len())
        .filter(|&k| trace.events.get(k).unwrap().label == Some("switch"))
        .collect()
}

fn norm3(v: &[f64]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The plant (1) and the multi-estimator (8) in the paper's own coordinates
/// `x_p`, for one fixed mode: an independent computation of what the engine
/// integrates in error coordinates.
struct PaperCoordinates<'a> {
    model: &'a GridSupervisor,
    mode: SupervisorMode,
}

impl ode_solvers::System<f64, ode_solvers::DVector<f64>> for PaperCoordinates<'_> {
    fn system(&self, _t: f64, y: &ode_solvers::DVector<f64>, dy: &mut ode_solvers::DVector<f64>) {
        let m = self.model;
        let b = brockett(y[0], y[1], y[2]);
        let i = 3 + 3 * self.mode.index;
        let e = Estimate {
            x: y[i],
            y: y[i + 1],
            z: y[i + 2],
            ex: y[i] - b.x,
            ey: y[i + 1] - b.y,
            ez: y[i + 2] - b.z,
        };
        let w = candidate(m.params.law, m.candidates[self.mode.index], &e, b.q, self.mode.s == 1);
        let (sin, cos) = y[2].sin_cos();
        dy[0] = m.params.p_true[0] * w[0] * cos;
        dy[1] = m.params.p_true[0] * w[0] * sin;
        dy[2] = m.params.p_true[1] * w[1];
        for (k, &p) in m.candidates.iter().enumerate() {
            let (f, g) = (f_p(p, w, b.q), g_p(p, w));
            let i = 3 + 3 * k;
            dy[i] = -(y[i] - b.x) + f;
            dy[i + 1] = -(y[i + 1] - b.y) + g;
            dy[i + 2] = -(y[i + 2] - b.z) + b.x * g - b.y * f;
        }
    }
}

/// `(t, state)`.
type Sample = (f64, Vec<f64>);

/// Integrates the paper's coordinates with `ode_solvers` along the hybrid
/// run's schedule of modes; returns `(t, [x_u, x_p...])` samples every
/// `dx` within each interval, and the states at the event times.
fn paper_coordinates_run(
    model: &GridSupervisor,
    mode0: &SupervisorMode,
    trace: &Trace<SupervisorMode>,
    x_p0: Vec<f64>,
    t_end: f64,
) -> (Vec<Sample>, Vec<Vec<f64>>) {
    let mut samples = Vec::new();
    let mut at_events = Vec::new();
    let mut y = ode_solvers::DVector::from_vec(x_p0);
    let mut t = 0.0;
    let mut mode = mode0.clone();
    let mut stops: Vec<(f64, Option<SupervisorMode>)> =
        trace.events.iter().map(|e| (e.t, Some(e.to.clone()))).collect();
    stops.push((t_end, None));
    for (t_next, next_mode) in stops {
        if t_next > t {
            let sys = PaperCoordinates {
                model,
                mode: mode.clone(),
            };
            let mut solver = ode_solvers::Dopri5::new(sys, t, t_next, t_next - t, y.clone(), 1e-11, 1e-13);
            // Step ends only: the Dense output of ode_solvers 0.6 is not what is checked here.
            solver.set_output(ode_solvers::OutputType::Sparse);
            solver.integrate().unwrap();
            for (ts, ys) in solver.x_out().iter().zip(solver.y_out()) {
                samples.push((*ts, ys.as_slice().to_vec()));
            }
            y = solver.y_out().last().unwrap().clone();
            t = t_next;
        }
        if let Some(m) = next_mode {
            at_events.push(y.as_slice().to_vec());
            mode = m;
        }
    }
    (samples, at_events)
}

fn paper_start(model: &GridSupervisor, y0: &[f64]) -> Vec<f64> {
    // x_p = x_i + e_p from the engine's initial state.
    let mut v = y0[..3].to_vec();
    for k in 0..model.n() {
        let e = model.estimate(Form::Linear, model.params.t0, y0, k);
        v.extend([e.x, e.y, e.z]);
    }
    v
}

#[test]
fn identity_10_true_estimator_error_decays_as_e_to_minus_t() {
    // Estimators at 0, so e_{p*}(0) = −x_i(0) ≠ 0. The check runs in the
    // paper's coordinates, where e_{p*} = x_{p*} − x_i is a difference of two
    // integrated states; over five time constants it stays far above their
    // resolution (|x_i| = O(1)), so a relative test is meaningful.
    let t_end = 5.0;
    let s = parking(
        "parking-exact.json",
        json!({"t_end": t_end, "solver": solver(1e-11, 1e-13)}),
    );
    let (p, trace) = run_parking(&s);
    assert!(!switches(&trace).is_empty(), "σ should switch in this run");
    let star = p
        .model
        .candidates
        .iter()
        .position(|&c| c == p.model.params.p_true)
        .unwrap();
    let (samples, _) = paper_coordinates_run(&p.model, &p.mode0, &trace, paper_start(&p.model, &p.y0), t_end);
    let error = |y: &[f64]| {
        let b = brockett(y[0], y[1], y[2]);
        let i = 3 + 3 * star;
        [y[i] - b.x, y[i + 1] - b.y, y[i + 2] - b.z]
    };
    let e0 = error(&samples[0].1);
    assert!(norm3(&e0) > 0.1);
    let mut worst: f64 = 0.0;
    for (t, y) in &samples {
        let e = error(y);
        let decay = (-t).exp();
        let diff = [e[0] - e0[0] * decay, e[1] - e0[1] * decay, e[2] - e0[2] * decay];
        worst = worst.max(norm3(&diff) / (norm3(&e0) * decay));
    }
    assert!(samples.len() > 100);
    assert!(worst <= 1e-8, "largest relative deviation from e^(-t) e(0): {worst:e}");
}

#[test]
fn error_coordinates_agree_with_the_paper_coordinates_at_every_event() {
    let t_end = 10.0;
    let s = parking(
        "parking-exact.json",
        json!({"t_end": t_end, "solver": solver(1e-11, 1e-13)}),
    );
    let (p, trace) = run_parking(&s);
    let (_, at_events) = paper_coordinates_run(&p.model, &p.mode0, &trace, paper_start(&p.model, &p.y0), t_end);
    assert!(at_events.len() >= 4);
    for (e, paper) in trace.events.iter().zip(&at_events) {
        let b = brockett(paper[0], paper[1], paper[2]);
        for k in 0..p.model.n() {
            let engine = p.model.estimate(e.from.form, e.t, e.y_minus, k);
            let i = 3 + 3 * k;
            let d = [
                engine.ex - (paper[i] - b.x),
                engine.ey - (paper[i + 1] - b.y),
                engine.ez - (paper[i + 2] - b.z),
            ];
            assert!(
                norm3(&d) < 1e-8,
                "candidate {k} at t = {}: differ by {:e}",
                e.t,
                norm3(&d)
            );
        }
    }
}

#[test]
fn scaled_performance_signals_never_decrease() {
    // π̄_p = e^{λt} π_p is nondecreasing: in both forms, across the change.
    let s = parking("parking-exact.json", json!({"t_end": 60.0}));
    let (p, trace) = run_parking(&s);
    let tr = &trace.trajectory;
    assert!(trace.events.iter().any(|e| e.to.form == Form::Log));
    for k in 0..p.model.n() {
        for m in 1..tr.len() {
            let form = |m: usize| trace.mode_at(&p.mode0, tr.j[m]).form;
            let a = p.model.ln_pi_bar(form(m - 1), tr.y_at(m - 1), k);
            let b = p.model.ln_pi_bar(form(m), tr.y_at(m), k);
            // The change of variables itself may round ln π̄ by an ulp.
            assert!(
                b >= a - 4.0 * f64::EPSILON * a.abs(),
                "ln π̄ of candidate {k} fell from {a} to {b} at t = {}",
                tr.t[m]
            );
        }
    }
}

#[test]
fn every_located_switch_has_a_zero_guard_at_its_left_limit() {
    let s = parking("parking-exact.json", json!({}));
    let (p, trace) = run_parking(&s);
    let mut checked = 0;
    for k in switches(&trace) {
        let e = &trace.events.get(k).unwrap();
        // A switch at the instant s became 1 is a level check, not a crossing.
        if k > 0 && trace.events.get(k - 1).unwrap().t == e.t {
            continue;
        }
        let min = e.y_minus[p.model.perf(p.model.argmin(e.y_minus))];
        let before = p.model.hysteresis(e.from.form, e.from.index, e.y_minus);
        assert!(before >= 0.0, "the jump set must hold at the event time");
        // Relative to π: the guard is ln π_σ − ln((1 + h) min π) in log form.
        let relative = match e.from.form {
            Form::Linear => before / min,
            Form::Log => before,
        };
        assert!(relative <= 1e-9, "guard {before:e} at the left limit, π min {min:e}");
        let after = p.model.hysteresis(e.to.form, e.to.index, e.y_plus);
        assert!(after < 0.0, "guard {after:e} right after the switch");
        checked += 1;
    }
    assert!(checked >= 3, "only {checked} located switches");
}

#[test]
fn no_chattering_for_20_random_initial_conditions() {
    let mut rng = SplitMix(7);
    for case in 0..20 {
        let (x0, init) = rng.grid_start();
        let s = parking(
            "parking-exact.json",
            json!({"x0": x0, "estimator_init": init, "t_end": 20.0}),
        );
        let (_, trace) = run_parking(&s);
        assert!(
            matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })),
            "case {case}: {:?}",
            trace.outcome
        );
        let times: Vec<f64> = switches(&trace)
            .iter()
            .map(|&k| trace.events.get(k).unwrap().t)
            .collect();
        for w in times.windows(2) {
            assert!(w[1] > w[0], "case {case}: two switches at t = {}", w[0]);
        }
    }
}

#[test]
fn zero_initial_performance_with_estimators_at_the_plant_is_chattering_at_t0() {
    let s = parking("parking-exact.json", json!({"pi0": 0.0, "estimator_init": "plant"}));
    let (_, trace) = run_parking(&s);
    match trace.outcome {
        Outcome::Stop(Stop::Chattering { t, ref guards, .. }) => {
            assert_eq!(t, 0.0);
            assert_eq!(guards, &vec!["hysteresis".to_string()]);
        }
        ref other => panic!("expected chattering at t = 0, got {other:?}"),
    }
}

/// Samples after the last event, with `s = 1` there.
fn tail(trace: &Trace<SupervisorMode>) -> Vec<usize> {
    let t_last = trace.events.last().map_or(0.0, |e| e.t);
    let j_last = trace.j_final;
    assert_eq!(trace.mode_final.s, 1);
    (0..trace.trajectory.len())
        .filter(|&k| trace.trajectory.t[k] >= t_last && trace.trajectory.j[k] == j_last)
        .collect()
}

/// Largest relative deviation of `r_σ` after the last event from the closed
/// form `r(t) = closed(r(T), t − T)`, T the first sample of the tail.
fn tail_deviation(model: &GridSupervisor, trace: &Trace<SupervisorMode>, closed: impl Fn(f64, f64) -> f64) -> f64 {
    let sigma = trace.mode_final.index;
    let tr = &trace.trajectory;
    let idx = tail(trace);
    let form = trace.mode_final.form;
    let r = |k: usize| model.estimate(form, tr.t[k], tr.y_at(k), sigma).r();
    let (t_0, r_0) = (tr.t[idx[0]], r(idx[0]));
    idx.iter()
        .map(|&k| {
            let want = closed(r_0, tr.t[k] - t_0);
            (r(k) - want).abs() / want
        })
        .fold(0.0, f64::max)
}

#[test]
fn theorem_1_switching_stops_and_r_sigma_follows_equation_23() {
    let t_end = 100.0;
    let s = parking("parking-exact.json", json!({"t_end": t_end}));
    let (p, trace) = run_parking(&s);
    let sw = switches(&trace);
    let t_last = trace.events.get(*sw.last().unwrap()).unwrap().t;
    assert!(t_last < 0.2 * t_end, "last switch at {t_last}");
    let worst = tail_deviation(&p.model, &trace, |r_0, dt| r_0 / (r_0 * dt + 1.0));
    assert!(worst <= 1e-7, "r_σ deviates from (23) by {worst:e}");
}

#[test]
fn theorem_1_the_state_converges_to_zero() {
    let s = parking("parking-exact.json", json!({"t_end": 100.0}));
    let (_, trace) = run_parking(&s);
    let tr = &trace.trajectory;
    let at = |t: f64| {
        let k = tr.t.iter().position(|&s| s >= t).unwrap();
        norm3(tr.y_at(k))
    };
    let checkpoints = [10.0, 20.0, 40.0, 70.0, 100.0];
    let norms: Vec<f64> = checkpoints.iter().map(|&t| at(t)).collect();
    for w in norms.windows(2) {
        assert!(w[1] < w[0], "|x_u| at the checkpoints {checkpoints:?}: {norms:?}");
    }
    assert!(norms[4] < 0.02, "|x_u(100)| = {}", norms[4]);
}

#[test]
fn theorem_5_practical_regulation_r_sigma_follows_equation_28() {
    let s = parking("parking-practical.json", json!({"t_end": 40.0}));
    let (p, trace) = run_parking(&s);
    let r_star = 0.1;
    let worst = tail_deviation(&p.model, &trace, |r_0, dt| r_star + (r_0 - r_star) * (-dt).exp());
    assert!(worst <= 1e-7, "r_σ deviates from (28) by {worst:e}");
}

#[test]
fn theorem_5_plant_reaches_the_circle_r_star_with_z_to_zero() {
    let s = parking("parking-practical.json", json!({"t_end": 40.0}));
    let (_, trace) = run_parking(&s);
    let y = &trace.y_final;
    let b = brockett(y[0], y[1], y[2]);
    let r = b.x.hypot(b.y);
    assert!((r - 0.1).abs() < 1e-6, "r(t_end) = {r}");
    assert!(b.z.abs() < 1e-6, "z(t_end) = {}", b.z);
}

#[test]
fn dwell_timer_on_the_z_axis_sets_s_at_exactly_delta() {
    let s = parking("parking-z-axis.json", json!({}));
    let (p, trace) = run_parking(&s);
    assert_eq!(p.mode0.s, 0, "r_σ(0) = 0 on the z-axis with estimators at the plant");
    assert_eq!(p.mode0.deadline, Some(p.model.params.delta));
    let first = &trace.events.get(0).unwrap();
    assert_eq!(first.label, Some("dwell_end"));
    assert_eq!(first.t, p.model.params.delta);
    assert_eq!(first.from.sigma, first.to.sigma);
    assert_eq!((first.from.s, first.to.s), (0, 1));
}

/// (kind, σ, s) of one event.
type Step = (String, [f64; 2], u8);

/// (kind, σ, s) of every event and the event times.
fn sequence(trace: &Trace<SupervisorMode>) -> (Vec<Step>, Vec<f64>) {
    let seq = trace
        .events
        .iter()
        .map(|e| (e.label.unwrap_or_default().to_string(), e.to.sigma, e.to.s))
        .collect();
    (seq, trace.events.iter().map(|e| e.t).collect())
}

fn assert_robust(file: &str, edits: serde_json::Value) {
    let run = |rtol: f64| {
        let mut e = edits.clone();
        e["solver"] = solver(rtol, rtol * 1e-2);
        sequence(&run_parking(&parking(file, e)).1)
    };
    let (seq8, t8) = run(1e-8);
    let (seq10, t10) = run(1e-10);
    let (seq12, t12) = run(1e-12);
    assert_eq!(seq8, seq12, "rtol 1e-8 vs 1e-12");
    assert_eq!(seq10, seq12, "rtol 1e-10 vs 1e-12");
    for (k, ((a, b), c)) in t8.iter().zip(&t10).zip(&t12).enumerate() {
        assert!((a - c).abs() < 1e-5 && (b - c).abs() < 1e-5, "event {k}: {a}, {b}, {c}");
    }
}

#[test]
fn switch_sequence_is_robust_to_the_tolerance_exact() {
    assert_robust("parking-exact.json", json!({}));
}

#[test]
fn switch_sequence_is_robust_to_the_tolerance_practical() {
    assert_robust("parking-practical.json", json!({}));
}

#[test]
fn switch_sequence_is_robust_to_the_tolerance_z_axis() {
    assert_robust("parking-z-axis.json", json!({}));
}

#[test]
fn switch_sequence_is_robust_to_the_tolerance_with_estimators_off_the_plant() {
    let mut rng = SplitMix(11);
    for _ in 0..3 {
        let (x0, init) = rng.grid_start();
        assert_robust("parking-exact.json", json!({"x0": x0, "estimator_init": init}));
    }
}

/// Events of a grid scenario with `edits`, by `method` at `rtol` (the
/// scenario's atol scaled with it, as in the benches).
fn events_by(file: &str, edits: &serde_json::Value, method: &str, rtol: f64) -> (Vec<Step>, Vec<f64>) {
    let atol = match parking(file, json!({})).options.step.atol {
        hybridsim::Tolerance::PerComponent(v) => json!(v.iter().map(|a| a * rtol / 1e-10).collect::<Vec<_>>()),
        hybridsim::Tolerance::Scalar(a) => json!(a * rtol / 1e-10),
        _ => unreachable!("a tolerance is scalar or per component"),
    };
    let mut e = edits.clone();
    e["solver"] = json!({"method": method, "rtol": rtol, "atol": atol});
    sequence(&run_parking(&parking(file, e)).1)
}

/// The two pairs are independent integrators of one model: at rtol 1e-10
/// DOP853 gives the same events as DP5, at times within 1e-9, on each
/// shipped grid scenario.
#[test]
fn dop853_and_dopri5_give_the_same_switches_on_the_shipped_scenarios() {
    for file in ["parking-exact.json", "parking-practical.json", "parking-z-axis.json"] {
        let (seq5, t5) = events_by(file, &json!({}), "dopri5", 1e-10);
        let (seq8, t8) = events_by(file, &json!({}), "dop853", 1e-10);
        assert_eq!(seq5, seq8, "{file}: the event sequences differ");
        for (k, (a, b)) in t5.iter().zip(&t8).enumerate() {
            assert!((a - b).abs() < 1e-9, "{file}, event {k}: {a} (dopri5) vs {b} (dop853)");
        }
    }
}

/// With estimators away from the plant some switches are less well
/// conditioned: both pairs at rtol 1e-10 give the event sequence of DOP853
/// at rtol 1e-13, at times within 1e-8 of it (DP5's errors measured up to
/// 7e-10, DOP853's up to 2.2e-9: at one rtol the eighth-order pair is the
/// less conservative).
#[test]
fn dop853_and_dopri5_agree_with_a_tight_reference_off_the_plant() {
    let mut rng = SplitMix(29);
    for _ in 0..3 {
        let (x0, init) = rng.grid_start();
        let edits = json!({"x0": x0, "estimator_init": init});
        let (seq_ref, t_ref) = events_by("parking-exact.json", &edits, "dop853", 1e-13);
        for method in ["dopri5", "dop853"] {
            let (seq, t) = events_by("parking-exact.json", &edits, method, 1e-10);
            assert_eq!(seq, seq_ref, "{method}: the event sequence differs");
            for (k, (a, b)) in t.iter().zip(&t_ref).enumerate() {
                assert!((a - b).abs() < 1e-8, "{method}, event {k}: {a} vs {b}");
            }
        }
    }
}

#[test]
fn a_grid_started_from_the_shared_estimator_of_a_box_starts_each_candidate_at_identity_31() {
    // The 8 shared states of fig4-exact-away.json, given to a 3×3 grid.
    let v = [0.5, 0.2, -0.1, 0.3, 0.1, -0.4, 0.2, 0.1];
    let shared = parking("parking-exact.json", json!({"estimator_init": v}));
    let (setup, from_shared) = run_parking(&shared);
    // By hand, (31) at each candidate: x_p = x̂1 + p1 x̂2 + p2 x̂3,
    // y_p = ŷ1 + p2 ŷ2, z_p = ẑ1 + p1 ẑ2 + p2 ẑ3.
    let explicit: Vec<[f64; 3]> = setup
        .model
        .candidates
        .iter()
        .map(|p| {
            [
                v[0] + p[0] * v[1] + p[1] * v[2],
                v[3] + p[1] * v[4],
                v[5] + p[0] * v[6] + p[1] * v[7],
            ]
        })
        .collect();
    let by_hand = parking("parking-exact.json", json!({"estimator_init": explicit}));
    let (_, from_list) = run_parking(&by_hand);
    assert!(from_shared.events.len() >= 3, "{} events", from_shared.events.len());
    assert_eq!(from_shared.events.len(), from_list.events.len());
    for (a, b) in from_shared.events.iter().zip(&from_list.events) {
        assert_eq!((a.t, &a.to), (b.t, &b.to));
    }
    assert_eq!(from_shared.y_final, from_list.y_final);
}
