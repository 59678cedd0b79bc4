//! The implicit methods (`radau5`, `rodas5p`) and `auto` on stiff problems
//! with closed-form solutions: accuracy in the solver's own norm, stiff
//! stability (few steps where an explicit method needs many), the dense
//! output, Jacobians from the model against finite differences, events
//! located on every method, and typed failures.

use hybridsim::model::{Cause, Direction, Guard, HybridModel};
use hybridsim::model::{ModelError, Transition};
use hybridsim::norm::weighted_rms;
use hybridsim::options::Method;
use hybridsim::stepper::Stepper;
use hybridsim::trace::{Outcome, SimError, Stop};
use hybridsim::{simulate, Problem, SimOptions, StepControl, Tolerance};
use nalgebra::DMatrix;

fn control(method: Method, tol: f64) -> StepControl {
    StepControl {
        method,
        rtol: Tolerance::Scalar(tol),
        atol: Tolerance::Scalar(tol),
        ..StepControl::default()
    }
}

/// Prothero–Robinson: `y' = λ(y − φ(t)) + φ'(t)` with `φ = sin`, whose
/// solution from `y(0) = y0` is `sin t + y0·e^{λt}`; with λ = −10⁵ it is
/// as stiff as it gets while the solution stays smooth.
const LAMBDA: f64 = -1e5;

fn prothero(t: f64, y: &[f64], dy: &mut [f64]) {
    dy[0] = LAMBDA * (y[0] - t.sin()) + t.cos();
}

fn prothero_exact(y0: f64, t: f64) -> f64 {
    t.sin() + y0 * (LAMBDA * t).exp()
}

/// Integrates Prothero–Robinson to `t_end`; the final state and the stats.
fn integrate(method: Method, tol: f64, t_end: f64) -> (f64, hybridsim::stepper::StepStats) {
    let mut s = Stepper::new(1, &control(method, tol), t_end).unwrap();
    let mut rhs = prothero;
    s.restart(&mut rhs, 0.0, &[1.0]).unwrap();
    while s.t() < t_end {
        s.step(&mut rhs, t_end).unwrap();
    }
    assert_eq!(s.t(), t_end);
    (s.y()[0], s.stats())
}

fn weighted_error(y: f64, exact: f64, tol: f64) -> f64 {
    weighted_rms(&[y - exact], &[exact], &[exact], &[tol], &[tol])
}

fn check_accuracy(method: Method, tol: f64) {
    let (y, stats) = integrate(method, tol, 10.0);
    let e = weighted_error(y, prothero_exact(1.0, 10.0), tol);
    // The same bound the explicit methods meet on non-stiff problems.
    assert!(e < 20.0, "{}: weighted global error {e} at tol {tol:e}", method.name());
    // A stiffly stable method follows sin t with steps set by accuracy, not
    // by |λ|: DP5 would need about 10·10⁵/3.3 ≈ 3·10⁵ steps.
    assert!(
        stats.steps_accepted < 3000,
        "{}: {} steps at tol {tol:e}",
        method.name(),
        stats.steps_accepted
    );
}

#[test]
fn radau5_is_accurate_and_stiffly_stable_at_1e_6() {
    check_accuracy(Method::Radau5, 1e-6);
}

#[test]
fn radau5_is_accurate_and_stiffly_stable_at_1e_10() {
    check_accuracy(Method::Radau5, 1e-10);
}

#[test]
fn rodas5p_is_accurate_and_stiffly_stable_at_1e_6() {
    check_accuracy(Method::Rodas5p, 1e-6);
}

#[test]
fn rodas5p_is_accurate_and_stiffly_stable_at_1e_10() {
    check_accuracy(Method::Rodas5p, 1e-10);
}

#[test]
fn auto_is_accurate_and_switches_to_radau5_on_a_stiff_flow() {
    check_accuracy(Method::Auto, 1e-6);
    let (_, stats) = integrate(Method::Auto, 1e-6, 10.0);
    // DP5 takes the initial transient (where accuracy limits every
    // method), then meets its stability limit and hands over to Radau.
    assert!(stats.method_switches >= 1, "{stats:?}");
    assert!(stats.implicit_steps >= 1, "{stats:?}");
}

#[test]
fn implicit_error_shrinks_with_the_tolerance() {
    for method in [Method::Radau5, Method::Rodas5p] {
        let exact = prothero_exact(1.0, 10.0);
        let (loose, _) = integrate(method, 1e-5, 10.0);
        let (tight, _) = integrate(method, 1e-9, 10.0);
        assert!(
            (tight - exact).abs() < 0.01 * (loose - exact).abs().max(1e-14),
            "{}: error {:e} at 1e-9 against {:e} at 1e-5",
            method.name(),
            tight - exact,
            loose - exact
        );
    }
}

/// Convergence order of the methods themselves on fixed steps: halving h
/// on a smooth nonlinear, non-autonomous problem (which also exercises
/// Rodas5P's `∂f/∂t` terms) divides the error by about 2^5. (On linear
/// constant-coefficient problems Rodas5P's stability function is accurate
/// beyond order 5, so they would not test its order.)
fn fixed_step_error(method: Method, steps: u32) -> f64 {
    let t_end = 1.0;
    let h = t_end / steps as f64;
    let c = StepControl {
        method,
        // Loose enough that no step is rejected, and h fixed by h0 = h_max.
        rtol: Tolerance::Scalar(1.0),
        atol: Tolerance::Scalar(1.0),
        h0: Some(h),
        h_max: Some(h),
        ..StepControl::default()
    };
    let mut s = Stepper::new(1, &c, t_end).unwrap();
    // y' = −cos(t)·y², y(0) = 1: y = 1/(1 + sin t).
    let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| dy[0] = -t.cos() * y[0] * y[0];
    s.restart(&mut rhs, 0.0, &[1.0]).unwrap();
    while s.t() < t_end {
        s.step(&mut rhs, t_end).unwrap();
    }
    assert_eq!(s.stats().steps_rejected, 0);
    (s.y()[0] - 1.0 / (1.0 + t_end.sin())).abs()
}

#[test]
fn radau5_has_order_5() {
    let ratio = fixed_step_error(Method::Radau5, 10) / fixed_step_error(Method::Radau5, 20);
    assert!((ratio.log2() - 5.0).abs() < 0.6, "observed order {}", ratio.log2());
}

#[test]
fn rodas5p_has_order_5() {
    let ratio = fixed_step_error(Method::Rodas5p, 10) / fixed_step_error(Method::Rodas5p, 20);
    assert!((ratio.log2() - 5.0).abs() < 0.6, "observed order {}", ratio.log2());
}

/// The dense output of the implicit methods returns the step's values at
/// its ends and follows the solution inside it to its order.
fn check_dense(method: Method) {
    let c = control(method, 1e-8);
    let mut s = Stepper::new(2, &c, 3.0).unwrap();
    let mut rhs = |_t: f64, y: &[f64], dy: &mut [f64]| {
        dy[0] = y[1];
        dy[1] = -y[0];
    };
    s.restart(&mut rhs, 0.0, &[1.0, 0.0]).unwrap();
    let mut worst: f64 = 0.0;
    let mut start = vec![1.0, 0.0];
    while s.t() < 3.0 {
        let step = s.step(&mut rhs, 3.0).unwrap();
        let end = s.y().to_vec();
        let dense = s.dense(&mut rhs).unwrap();
        let mut y = [0.0; 2];
        dense.eval(step.t_new, &mut y);
        assert_eq!(y.to_vec(), end, "{}: dense output at the step end", method.name());
        dense.eval(step.t_old, &mut y);
        for i in 0..2 {
            assert!(
                (y[i] - start[i]).abs() <= 1e-14,
                "{}: dense output at the step start",
                method.name()
            );
        }
        for k in 1..10 {
            let t = step.t_old + (step.t_new - step.t_old) * k as f64 / 10.0;
            dense.eval(t, &mut y);
            worst = worst.max((y[0] - t.cos()).abs()).max((y[1] + t.sin()).abs());
        }
        start = end;
    }
    // Radau's cubic is of order 3 and Rodas5P's quartic of order 4, on
    // steps sized for 1e-8: their error inside the step stays below 1e-5.
    assert!(worst < 1e-5, "{}: dense output error {worst:e}", method.name());
}

#[test]
fn radau5_dense_output_matches_the_steps_and_the_solution() {
    check_dense(Method::Radau5);
}

#[test]
fn rodas5p_dense_output_matches_the_steps_and_the_solution() {
    check_dense(Method::Rodas5p);
}

/// A linear stiff system with a model Jacobian: `x' = −x + y`,
/// `y' = −1000·y` (eigenvalues −1 and −1000) with a rising guard
/// `x − level` and an optional analytic Jacobian. Exact:
/// `y = y0 e^{−1000t}`, `x = (x0 + y0/999) e^{−t} − y0/999 e^{−1000t}`.
struct Linear {
    analytic: bool,
    level: f64,
    jac_nan: bool,
}

impl HybridModel for Linear {
    type Mode = u8;
    fn dim(&self) -> usize {
        2
    }
    fn flow(&self, _: &u8, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = -y[0] + y[1];
        dy[1] = -1000.0 * y[1];
    }
    fn jacobian(&self, _: &u8, _t: f64, _y: &[f64], jac: &mut DMatrix<f64>) -> bool {
        if !self.analytic {
            return false;
        }
        jac[(0, 0)] = -1.0;
        jac[(0, 1)] = 1.0;
        jac[(1, 1)] = if self.jac_nan { f64::NAN } else { -1000.0 };
        true
    }
    fn guards(&self, _: &u8, guards: &mut Vec<Guard>) {
        guards.push(Guard::crossing("x falls to level", Direction::Falling));
    }
    fn eval_guards(&self, _: &u8, _t: f64, y: &[f64], g: &mut [f64]) {
        g[0] = y[0] - self.level;
    }
    fn jump(&self, m: &u8, _: Cause<'_>, _t: f64, y: &mut [f64]) -> Result<Transition<u8>, ModelError> {
        // Back up: x restarts at 1, so the crossing repeats every ln(…).
        y[0] = 1.0;
        Ok(Transition::to(m + 1))
    }
}

fn linear_x(x0: f64, y0: f64, t: f64) -> f64 {
    (x0 + y0 / 999.0) * (-t).exp() - y0 / 999.0 * (-1000.0 * t).exp()
}

fn linear_options(method: Method) -> SimOptions {
    SimOptions {
        step: control(method, 1e-10),
        ..SimOptions::default()
    }
}

#[test]
fn events_are_located_on_every_method() {
    // From (1, 1): x first falls to 0.5 at the root of linear_x = 0.5; after
    // the jump (x = 1, y ≈ 0) it falls again after ln 2 exactly (y ≈ e^{−1000 t1}
    // is below 1e-300 there).
    let t1 = {
        let (mut a, mut b) = (0.0, 2.0);
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if linear_x(1.0, 1.0, m) > 0.5 {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    };
    let model = Linear {
        analytic: true,
        level: 0.5,
        jac_nan: false,
    };
    for method in Method::ALL {
        let trace = simulate(&model, Problem::new(0, 0.0, &[1.0, 1.0], 2.5), &linear_options(method)).unwrap();
        assert!(
            matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })),
            "{}: {:?}",
            method.name(),
            trace.outcome
        );
        let times: Vec<f64> = trace.events.iter().map(|e| e.t).collect();
        let expected = [t1, t1 + std::f64::consts::LN_2, t1 + 2.0 * std::f64::consts::LN_2];
        assert_eq!(times.len(), 3, "{}: events at {times:?}", method.name());
        for (t, e) in times.iter().zip(expected) {
            assert!((t - e).abs() < 1e-8, "{}: event at {t}, expected {e}", method.name());
        }
    }
}

#[test]
fn a_model_jacobian_replaces_the_finite_differences() {
    let run = |analytic: bool| {
        let model = Linear {
            analytic,
            level: 0.5,
            jac_nan: false,
        };
        simulate(
            &model,
            Problem::new(0, 0.0, &[1.0, 1.0], 2.5),
            &linear_options(Method::Radau5),
        )
        .unwrap()
    };
    let (exact, fd) = (run(true), run(false));
    assert_eq!(exact.stats.jac_rhs_evals, 0);
    assert!(exact.stats.jac_evals > 0);
    assert!(fd.stats.jac_rhs_evals >= 2 * fd.stats.jac_evals, "{:?}", fd.stats);
    // Two Jacobians of one linear flow: the same events to the resolution.
    for (a, b) in exact.events.iter().zip(&fd.events) {
        assert!((a.t - b.t).abs() < 1e-9, "{} vs {}", a.t, b.t);
    }
    assert_eq!(exact.events.len(), fd.events.len());
}

#[test]
fn a_non_finite_jacobian_entry_stops_the_run_naming_it() {
    let model = Linear {
        analytic: true,
        level: 0.5,
        jac_nan: true,
    };
    for method in [Method::Radau5, Method::Rodas5p] {
        let trace = simulate(&model, Problem::new(0, 0.0, &[1.0, 1.0], 2.5), &linear_options(method)).unwrap();
        match &trace.outcome {
            Outcome::Error {
                error: SimError::NonFiniteJacobian {
                    t, entry, method: m, ..
                },
                ..
            } => {
                assert_eq!(*t, 0.0);
                assert_eq!(entry, "∂(component 1')/∂(component 1)");
                assert_eq!(*m, method.name());
            }
            other => panic!("{}: {other:?}", method.name()),
        }
    }
}

/// `y' = −1` for `y > 0` and `+1` otherwise, from `y = 0` at t = 1: the
/// implicit stage equations have no solution for any step size (the flow
/// points at a surface it cannot reach from either side), so Newton fails
/// down to the smallest step the time axis resolves, and the run must stop
/// with a typed error rather than loop.
struct NoImplicitSolution;

impl HybridModel for NoImplicitSolution {
    type Mode = u8;
    fn dim(&self) -> usize {
        1
    }
    fn flow(&self, _: &u8, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = if y[0] > 0.0 { -1.0 } else { 1.0 };
    }
    fn eval_guards(&self, _: &u8, _: f64, _: &[f64], _: &mut [f64]) {}
    fn jump(&self, m: &u8, _: Cause<'_>, _t: f64, _y: &mut [f64]) -> Result<Transition<u8>, ModelError> {
        Ok(Transition::to(*m))
    }
}

#[test]
fn newton_failure_is_a_typed_error_naming_the_method() {
    let o = SimOptions {
        step: control(Method::Radau5, 1e-8),
        ..SimOptions::default()
    };
    let trace = simulate(&NoImplicitSolution, Problem::new(0, 1.0, &[0.0], 2.0), &o).unwrap();
    match &trace.outcome {
        Outcome::Error {
            error: SimError::Implicit { method, singular, .. },
            ..
        } => {
            assert_eq!(*method, "radau5");
            assert!(!singular);
        }
        other => panic!("{other:?}"),
    }
}

/// A JSON automaton `x' = −(x + x + … + x)/k` with `k` terms, run with
/// Radau IIA: the statistics say whether its Jacobian was symbolic (no
/// flow evaluations for it) or by differences.
fn long_flow_jacobian_rhs_evals(k: usize) -> u64 {
    let flow = format!("-({}) / {k}", vec!["x"; k].join(" + "));
    let doc = serde_json::json!({
        "model": "automaton", "variables": [{"name": "x", "init": 1.0}],
        "modes": [{"name": "a", "flow": {"x": flow}}],
        "edges": [], "initial_mode": "a", "t_end": 1.0,
        "solver": {"method": "radau5"}
    });
    let s = hybridsim_io::scenario::parse_typed(
        &hybridsim_models::automaton::scenario::AutomatonEntry,
        std::path::Path::new("long.json"),
        &serde_json::to_vec(&doc).unwrap(),
        &[],
    )
    .unwrap();
    let a: &hybridsim_models::automaton::Automaton = &s.model;
    let trace = simulate(a, Problem::new(a.mode0(0.0), 0.0, &a.init, s.t_end), &s.options).unwrap();
    // x = e^{−t} either way.
    assert!((trace.y_final[0] - (-1.0f64).exp()).abs() < 1e-6);
    trace.stats.jac_rhs_evals
}

#[test]
fn flows_up_to_the_cap_are_differentiated_symbolically() {
    // 63 terms and the divisor: 64 operands, the cap, loaded on a test
    // thread (2 MB of stack; the differentiation has a thread of its own).
    assert_eq!(long_flow_jacobian_rhs_evals(63), 0);
}

#[test]
fn longer_flows_fall_back_to_finite_differences() {
    assert!(long_flow_jacobian_rhs_evals(1000) > 0);
}
