//! The Dormand–Prince stepper on its own: accuracy against analytic
//! solutions, agreement with `ode_solvers::Dopri5`, the dense output, and
//! exact stop times.

use crate::common;
use common::problems::{Analytic, ExponentialDecay, HarmonicOscillator, Ode, SmoothRing};
use hybridsim::norm::weighted_rms;
use hybridsim::stepper::Stepper;
use hybridsim::{StepControl, Tolerance};

fn control(rtol: f64, atol: f64) -> StepControl {
    StepControl {
        rtol: Tolerance::Scalar(rtol),
        atol: Tolerance::Scalar(atol),
        ..StepControl::default()
    }
}

/// Integrates `ode` from `y0` at 0 to `t_end`; returns the final state and
/// the number of accepted steps.
fn integrate<O: Ode>(ode: &O, y0: &[f64], t_end: f64, c: &StepControl) -> (Vec<f64>, u64) {
    let mut s = Stepper::new(ode.dim(), c, t_end).unwrap();
    let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| ode.rhs(t, y, dy);
    s.restart(&mut rhs, 0.0, y0).unwrap();
    while s.t() < t_end {
        s.step(&mut rhs, t_end).unwrap();
    }
    assert_eq!(s.t(), t_end, "the last step must land on t_end exactly");
    (s.y().to_vec(), s.stats().steps_accepted)
}

/// Global error at `t_end` in the solver's own weighted norm.
fn global_error<O: Analytic>(ode: &O, y0: &[f64], t_end: f64, tol: f64) -> f64 {
    let c = control(tol, tol);
    let (y, _) = integrate(ode, y0, t_end, &c);
    let exact = ode.exact(y0, t_end);
    let e: Vec<f64> = y.iter().zip(&exact).map(|(a, b)| a - b).collect();
    let n = y.len();
    weighted_rms(&e, &exact, &exact, &vec![tol; n], &vec![tol; n])
}

// A non-stiff integrator with local error control keeps the global error
// within a modest multiple of the tolerance over a few time constants; and
// the error must shrink as the tolerance does.
const GLOBAL_FACTOR: f64 = 20.0;

#[test]
fn exponential_decay_is_accurate_at_rtol_1e_6() {
    let e = global_error(&ExponentialDecay { lambda: 1.0 }, &[1.0], 5.0, 1e-6);
    assert!(e < GLOBAL_FACTOR, "weighted global error {e}");
}

#[test]
fn exponential_decay_is_accurate_at_rtol_1e_9() {
    let e = global_error(&ExponentialDecay { lambda: 1.0 }, &[1.0], 5.0, 1e-9);
    assert!(e < GLOBAL_FACTOR, "weighted global error {e}");
}

#[test]
fn exponential_decay_is_accurate_at_rtol_1e_12() {
    let e = global_error(&ExponentialDecay { lambda: 1.0 }, &[1.0], 5.0, 1e-12);
    assert!(e < GLOBAL_FACTOR, "weighted global error {e}");
}

#[test]
fn harmonic_oscillator_is_accurate_at_rtol_1e_6() {
    let e = global_error(&HarmonicOscillator { omega: 2.0 }, &[1.0, 0.0], 10.0, 1e-6);
    assert!(e < GLOBAL_FACTOR, "weighted global error {e}");
}

#[test]
fn harmonic_oscillator_is_accurate_at_rtol_1e_9() {
    let e = global_error(&HarmonicOscillator { omega: 2.0 }, &[1.0, 0.0], 10.0, 1e-9);
    assert!(e < GLOBAL_FACTOR, "weighted global error {e}");
}

#[test]
fn harmonic_oscillator_is_accurate_at_rtol_1e_12() {
    let e = global_error(&HarmonicOscillator { omega: 2.0 }, &[1.0, 0.0], 10.0, 1e-12);
    assert!(e < GLOBAL_FACTOR, "weighted global error {e}");
}

/// `(ln h, ln err)` of the global error at t = 10 on the oscillator with
/// constant steps h = T/N (h0 = h_max = h; a tolerance of 1 accepts every
/// step), for each N, with the pair `base` (a control of tolerance 1): the
/// error is C·h^p and the log-log slope against h the order p.
fn fixed_step_errors(base: StepControl, ns: &[u32]) -> Vec<(f64, f64)> {
    let ode = HarmonicOscillator { omega: 2.0 };
    let t_end = 10.0;
    let ex = ode.exact(&[1.0, 0.0], t_end);
    ns.iter()
        .map(|&n| {
            let h = t_end / n as f64;
            let c = StepControl {
                h0: Some(h),
                h_max: Some(h),
                ..base.clone()
            };
            let (y, steps) = integrate(&ode, &[1.0, 0.0], t_end, &c);
            assert!(steps.abs_diff(n as u64) <= 1, "{steps} steps for N = {n}");
            let err = (y[0] - ex[0]).hypot(y[1] - ex[1]);
            (h.ln(), err.ln())
        })
        .collect()
}

/// Least-squares slope of `ln y` against `ln x`.
fn slope(points: &[(f64, f64)]) -> f64 {
    let m = points.len() as f64;
    let (sx, sy) = points.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (sx / m, sy / m);
    let num: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let den: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    num / den
}

#[test]
fn global_error_has_observed_order_five() {
    let points = fixed_step_errors(control(1.0, 1.0), &[80, 160, 320, 640]);
    let slope = slope(&points);
    assert!((slope - 5.0).abs() < 0.3, "observed order {slope}, points {points:?}");
}

/// Integrates with `ode_solvers::Dopri5` on nalgebra vectors.
fn ode_solvers_final<const N: usize, O: Ode>(ode: &O, y0: &[f64], t_end: f64, tol: f64) -> Vec<f64> {
    struct Sys<'a, O>(&'a O);
    impl<const N: usize, O: Ode> ode_solvers::System<f64, ode_solvers::SVector<f64, N>> for Sys<'_, O> {
        fn system(&self, t: f64, y: &ode_solvers::SVector<f64, N>, dy: &mut ode_solvers::SVector<f64, N>) {
            self.0.rhs(t, y.as_slice(), dy.as_mut_slice());
        }
    }
    let y = ode_solvers::SVector::<f64, N>::from_column_slice(y0);
    let mut solver = ode_solvers::Dopri5::new(Sys(ode), 0.0, t_end, t_end, y, tol, tol);
    solver.set_output(ode_solvers::OutputType::Sparse);
    solver.integrate().unwrap();
    assert_eq!(*solver.x_out().last().unwrap(), t_end);
    solver.y_out().last().unwrap().as_slice().to_vec()
}

fn assert_agree(ours: &[f64], theirs: &[f64], tol: f64) {
    let e: Vec<f64> = ours.iter().zip(theirs).map(|(a, b)| a - b).collect();
    let n = ours.len();
    let d = weighted_rms(&e, ours, theirs, &vec![tol; n], &vec![tol; n]);
    assert!(d < 1.0, "the two integrators differ by {d} in the weighted norm");
}

#[test]
fn agrees_with_ode_solvers_on_the_harmonic_oscillator() {
    let ode = HarmonicOscillator { omega: 2.0 };
    let tol = 1e-9;
    let (ours, _) = integrate(&ode, &[1.0, 0.0], 10.0, &control(tol, tol));
    let theirs = ode_solvers_final::<2, _>(&ode, &[1.0, 0.0], 10.0, tol);
    assert_agree(&ours, &theirs, tol);
}

#[test]
fn agrees_with_ode_solvers_on_exponential_decay() {
    let ode = ExponentialDecay { lambda: 1.5 };
    let tol = 1e-9;
    let (ours, _) = integrate(&ode, &[2.0], 4.0, &control(tol, tol));
    let theirs = ode_solvers_final::<1, _>(&ode, &[2.0], 4.0, tol);
    assert_agree(&ours, &theirs, tol);
}

#[test]
fn agrees_with_ode_solvers_on_the_39_state_ring() {
    let ode = SmoothRing;
    let tol = 1e-9;
    let y0 = SmoothRing::y0();
    let (ours, _) = integrate(&ode, &y0, 10.0, &control(tol, tol));
    let theirs = ode_solvers_final::<39, _>(&ode, &y0, 10.0, tol);
    assert_agree(&ours, &theirs, tol);
}

#[test]
fn dense_output_equals_the_step_values_at_both_ends_of_every_step() {
    let ode = HarmonicOscillator { omega: 3.0 };
    let c = control(1e-8, 1e-8);
    let mut s = Stepper::new(2, &c, 10.0).unwrap();
    let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| ode.rhs(t, y, dy);
    s.restart(&mut rhs, 0.0, &[1.0, 0.5]).unwrap();
    let mut y_start = s.y().to_vec();
    let mut out = [0.0; 2];
    let mut steps = 0;
    while s.t() < 10.0 {
        let step = s.step(&mut rhs, 10.0).unwrap();
        let y_end = s.y().to_vec();
        let dense = s.dense(&mut rhs).unwrap();
        dense.eval(step.t_old, &mut out);
        assert_eq!(out.to_vec(), y_start, "start of step {steps}");
        dense.eval(step.t_new, &mut out);
        assert_eq!(out.to_vec(), y_end, "end of step {steps}");
        y_start = y_end;
        steps += 1;
    }
    assert!(steps > 20);
}

#[test]
fn dense_output_is_accurate_inside_steps() {
    let ode = HarmonicOscillator { omega: 1.0 };
    let tol = 1e-10;
    let c = control(tol, tol);
    let y0 = [1.0, 0.0];
    let mut s = Stepper::new(2, &c, 10.0).unwrap();
    let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| ode.rhs(t, y, dy);
    s.restart(&mut rhs, 0.0, &y0).unwrap();
    let mut out = [0.0; 2];
    let mut worst: f64 = 0.0;
    while s.t() < 10.0 {
        let step = s.step(&mut rhs, 10.0).unwrap();
        let dense = s.dense(&mut rhs).unwrap();
        for k in 1..10 {
            let t = step.t_old + (step.t_new - step.t_old) * k as f64 / 10.0;
            dense.eval(t, &mut out);
            let ex = ode.exact(&y0, t);
            let e = [out[0] - ex[0], out[1] - ex[1]];
            worst = worst.max(weighted_rms(&e, &out, &ex, &[tol; 2], &[tol; 2]));
        }
    }
    assert!(worst < GLOBAL_FACTOR, "dense output error {worst} in the weighted norm");
}

#[test]
fn steps_never_pass_the_stop_time_and_land_on_it() {
    let ode = ExponentialDecay { lambda: 1.0 };
    let c = control(1e-6, 1e-9);
    let mut s = Stepper::new(1, &c, 10.0).unwrap();
    let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| ode.rhs(t, y, dy);
    s.restart(&mut rhs, 0.0, &[1.0]).unwrap();
    let stops = [0.1, 0.30000000000000004, 1.0 / 3.0, 2.5, 7.0];
    for &stop in &stops {
        while s.t() < stop {
            let step = s.step(&mut rhs, stop).unwrap();
            assert!(step.t_new <= stop);
        }
        assert_eq!(s.t(), stop);
    }
}

#[test]
fn non_finite_derivative_is_an_error_naming_the_component() {
    let c = control(1e-6, 1e-9);
    let mut s = Stepper::new(2, &c, 10.0).unwrap();
    // Component 1 of the right-hand side is undefined past t = 0.5.
    let mut rhs = |t: f64, _y: &[f64], dy: &mut [f64]| {
        dy[0] = 1.0;
        dy[1] = if t > 0.5 { f64::NAN } else { 1.0 };
    };
    s.restart(&mut rhs, 0.0, &[0.0, 0.0]).unwrap();
    let err = loop {
        match s.step(&mut rhs, 2.0) {
            Ok(_) => continue,
            Err(e) => break e,
        }
    };
    match err {
        hybridsim::stepper::StepError::NonFiniteDerivative { t, component } => {
            // At once: at the stage of the first trial step that reached
            // past 0.5, without shrinking the step toward it first.
            assert_eq!(component, 1);
            let (t_last, h) = (s.t(), s.h().unwrap());
            assert!(
                t_last <= 0.5 && t > 0.5 && t <= t_last + h,
                "stopped at t = {t} from {t_last} with h = {h}"
            );
            assert_eq!(s.stats().steps_rejected, 0, "no step was shrunk to find it");
        }
        other => panic!("expected a non-finite derivative, got {other}"),
    }
}

// ---- DOP853 -------------------------------------------------------------

fn control853(rtol: f64, atol: f64) -> StepControl {
    StepControl {
        method: hybridsim::options::Method::Dop853,
        ..control(rtol, atol)
    }
}

#[test]
fn dop853_global_error_has_observed_order_eight() {
    // Coarse enough that C·h^8 stays far above rounding.
    let points = fixed_step_errors(control853(1.0, 1.0), &[20, 28, 40, 56]);
    let p = slope(&points);
    assert!((p - 8.0).abs() < 0.3, "observed order {p}, points {points:?}");
}

#[test]
fn dop853_dense_output_has_observed_order_seven() {
    // One step of size h from the exact state: the interpolant's error
    // inside the step is C·h^8 (a continuous extension of order 7), far
    // above the step's own error at θ = 1, which is C'·h^9.
    let ode = HarmonicOscillator { omega: 1.0 };
    let y0 = [1.0, 0.3];
    let points: Vec<(f64, f64)> = [0.8, 0.56, 0.4, 0.28]
        .iter()
        .map(|&h: &f64| {
            let c = StepControl {
                h0: Some(h),
                h_max: Some(h),
                ..control853(1.0, 1.0)
            };
            let mut s = Stepper::new(2, &c, h).unwrap();
            let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| ode.rhs(t, y, dy);
            s.restart(&mut rhs, 0.0, &y0).unwrap();
            let step = s.step(&mut rhs, h).unwrap();
            assert_eq!(step.t_new, h);
            let dense = s.dense(&mut rhs).unwrap();
            assert_eq!(dense.order(), 7);
            let mut out = [0.0; 2];
            let mut worst: f64 = 0.0;
            for k in 1..20 {
                let t = h * k as f64 / 20.0;
                dense.eval(t, &mut out);
                let ex = ode.exact(&y0, t);
                worst = worst.max((out[0] - ex[0]).hypot(out[1] - ex[1]));
            }
            (h.ln(), worst.ln())
        })
        .collect();
    let p = slope(&points);
    assert!(
        (p - 8.0).abs() < 0.4,
        "local dense error slope {p} (order + 1 = 8), points {points:?}"
    );
}

#[test]
fn dop853_dense_output_equals_the_step_values_at_both_ends() {
    let ode = HarmonicOscillator { omega: 3.0 };
    let mut s = Stepper::new(2, &control853(1e-10, 1e-10), 10.0).unwrap();
    let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| ode.rhs(t, y, dy);
    s.restart(&mut rhs, 0.0, &[1.0, 0.5]).unwrap();
    let mut y_start = s.y().to_vec();
    let mut out = [0.0; 2];
    while s.t() < 10.0 {
        let step = s.step(&mut rhs, 10.0).unwrap();
        let y_end = s.y().to_vec();
        let dense = s.dense(&mut rhs).unwrap();
        dense.eval(step.t_old, &mut out);
        assert_eq!(out.to_vec(), y_start);
        dense.eval(step.t_new, &mut out);
        assert_eq!(out.to_vec(), y_end);
        y_start = y_end;
    }
}

#[test]
fn dop853_agrees_with_ode_solvers_dop853_on_the_harmonic_oscillator() {
    struct Osc;
    impl ode_solvers::System<f64, ode_solvers::SVector<f64, 2>> for Osc {
        fn system(&self, t: f64, y: &ode_solvers::SVector<f64, 2>, dy: &mut ode_solvers::SVector<f64, 2>) {
            HarmonicOscillator { omega: 2.0 }.rhs(t, y.as_slice(), dy.as_mut_slice());
        }
    }
    for tol in [1e-6, 1e-8, 1e-10, 1e-12] {
        let y0 = ode_solvers::SVector::<f64, 2>::new(1.0, 0.0);
        let mut solver = ode_solvers::Dop853::new(Osc, 0.0, 10.0, 10.0, y0, tol, tol);
        // (Its Dense output mode returned wrong states in ode_solvers 0.6.2.)
        solver.set_output(ode_solvers::OutputType::Sparse);
        let stats = solver.integrate().unwrap();
        let theirs = solver.y_out().last().unwrap().as_slice().to_vec();
        let (ours, steps) = integrate(
            &HarmonicOscillator { omega: 2.0 },
            &[1.0, 0.0],
            10.0,
            &control853(tol, tol),
        );
        assert_agree(&ours, &theirs, tol);
        // The same pair and controller: the same steps, give or take one.
        assert!(
            steps.abs_diff(stats.accepted_steps as u64) <= 1,
            "tol {tol}: {steps} steps against {}",
            stats.accepted_steps
        );
    }
}

#[test]
fn dop853_agrees_with_dopri5_on_the_39_state_ring() {
    // Two independent pairs: DOP853 at 1e-10 against DP5 at 1e-13.
    let y0 = SmoothRing::y0();
    let tol = 1e-10;
    let (reference, _) = integrate(&SmoothRing, &y0, 10.0, &control(1e-13, 1e-13));
    let (ours, _) = integrate(&SmoothRing, &y0, 10.0, &control853(tol, tol));
    assert_agree(&ours, &reference, tol);
}

#[test]
fn dop853_takes_fewer_rhs_evaluations_than_dopri5_at_tight_tolerances() {
    let ode = HarmonicOscillator { omega: 2.0 };
    let count = |c: &StepControl| {
        let mut s = Stepper::new(2, c, 50.0).unwrap();
        let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| ode.rhs(t, y, dy);
        s.restart(&mut rhs, 0.0, &[1.0, 0.0]).unwrap();
        while s.t() < 50.0 {
            s.step(&mut rhs, 50.0).unwrap();
        }
        let ex = ode.exact(&[1.0, 0.0], 50.0);
        let err = (s.y()[0] - ex[0]).hypot(s.y()[1] - ex[1]);
        (s.stats().rhs_evals, err)
    };
    let (n5, e5) = count(&control(1e-12, 1e-12));
    let (n8, e8) = count(&control853(1e-12, 1e-12));
    assert!(e8 < 1e-9 && e5 < 1e-9, "errors {e5:e} (dopri5), {e8:e} (dop853)");
    assert!(2 * n8 < n5, "{n8} RHS evaluations (dop853) against {n5} (dopri5)");
}
