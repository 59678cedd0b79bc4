//! The shipped stiff models (`models/stiff-*.json`), each against a
//! reference that does not come from the method under test: a closed form
//! where one exists (the ball's landings and kicks, the converter's PWM
//! instants, the reactor's doses and its conserved mass), else two
//! independent integrations at rtol 1e-11 (Radau IIA and Rodas5P) that
//! agree with each other.

use hybridsim::options::Method;
use hybridsim::{simulate, Outcome, Problem, Stop, Tolerance, Trace};
use hybridsim_io::scenario::Scenario;
use hybridsim_models::automaton::{Automaton, AutomatonMode};
use std::path::Path;

const STIFF: [Method; 3] = [Method::Radau5, Method::Rodas5p, Method::Auto];

fn shipped(file: &str) -> Scenario<Automaton> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(file);
    hybridsim_io::scenario::load_typed(&hybridsim_models::automaton::scenario::AutomatonEntry, &path, &[]).unwrap()
}

/// Runs a shipped scenario with `method`, optionally at `tol` (rtol = tol,
/// atol = tol·atol_scale).
fn run(file: &str, method: Method, tol: Option<(f64, f64)>) -> Trace<AutomatonMode> {
    let s = shipped(file);
    let a = &*s.model;
    let mut options = s.options.clone();
    options.step.method = method;
    if let Some((rtol, atol)) = tol {
        options.step.rtol = Tolerance::Scalar(rtol);
        options.step.atol = Tolerance::Scalar(atol);
    }
    options.step.max_steps = 2_000_000;
    let trace = simulate(a, Problem::new(a.mode0(s.t0), s.t0, &a.init, s.t_end), &options).unwrap();
    assert!(
        matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })),
        "{file} with {}: {:?}",
        method.name(),
        trace.outcome
    );
    trace
}

fn events(trace: &Trace<AutomatonMode>) -> Vec<(f64, String)> {
    trace
        .events
        .iter()
        .map(|e| (e.t, e.label.unwrap_or("").to_string()))
        .collect()
}

// ---------------------------------------------------------------- the ball

/// The ball's events in closed form: free flight `h = h0 + v0 t − g t²/2`
/// to its landing, then the linear contact `h'' + c h' + k h = −g` (two
/// real roots) for `hold`, then the kick `v := v_kick`.
fn ball_reference(t_end: f64) -> Vec<(f64, String)> {
    let (g, k, c, v_kick, hold) = (9.81_f64, 1e7_f64, 1e5_f64, 4.0_f64, 0.5_f64);
    let disc = (c * c - 4.0 * k).sqrt();
    let (l1, l2) = ((-c + disc) / 2.0, (-c - disc) / 2.0);
    let h_eq = -g / k;
    let (mut t, mut h, mut v) = (0.0_f64, 1.0_f64, 0.0_f64);
    let mut out = Vec::new();
    loop {
        // Flight: the later root of h + v s − g s²/2 = 0.
        let s = (v + (v * v + 2.0 * g * h).sqrt()) / g;
        t += s;
        if t > t_end {
            return out;
        }
        let v_land = v - g * s;
        out.push((t, "impact".to_string()));
        // Contact from h = 0, v = v_land: h = h_eq + A e^{l1 s} + B e^{l2 s}.
        let a = (v_land + l2 * h_eq) / (l1 - l2);
        let b = -h_eq - a;
        // The floor's force −k h − c v stays compressive: no lift-off.
        for i in 0..=1000 {
            let s = hold * i as f64 / 1000.0;
            let (hs, vs) = (
                h_eq + a * (l1 * s).exp() + b * (l2 * s).exp(),
                a * l1 * (l1 * s).exp() + b * l2 * (l2 * s).exp(),
            );
            assert!(-k * hs - c * vs > 0.0, "the reference ball would lift off at {s}");
        }
        t += hold;
        if t > t_end {
            return out;
        }
        h = h_eq + a * (l1 * hold).exp() + b * (l2 * hold).exp();
        v = v_kick;
        out.push((t, "kick".to_string()));
    }
}

fn check_ball(method: Method) {
    // At rtol 1e-10 the global error in h stays below ~2e-9 (20 times the
    // tolerance on a unit scale); at landing |v| ≥ 4 m/s, so each landing
    // is off by < 5e-10 s, and the kicks add their landings' errors over
    // the 15 events: 1e-8 s.
    let trace = run("stiff-ball-floor.json", method, Some((1e-10, 1e-12)));
    let got = events(&trace);
    let want = ball_reference(10.0);
    assert_eq!(got.len(), want.len(), "{}: {got:?}", method.name());
    for ((t, label), (te, le)) in got.iter().zip(&want) {
        assert_eq!(label, le);
        assert!(
            (t - te).abs() < 1e-8,
            "{}: {label} at {t}, closed form {te}",
            method.name()
        );
    }
}

#[test]
fn ball_on_a_stiff_floor_matches_its_closed_form_with_radau5() {
    check_ball(Method::Radau5);
}

#[test]
fn ball_on_a_stiff_floor_matches_its_closed_form_with_rodas5p() {
    check_ball(Method::Rodas5p);
}

#[test]
fn ball_on_a_stiff_floor_matches_its_closed_form_with_auto() {
    check_ball(Method::Auto);
}

#[test]
fn ball_on_a_stiff_floor_at_the_shipped_tolerance() {
    // rtol 1e-6, atol 1e-9: the same sequence, each time within
    // 20·1e-6 m / 4 m/s per landing, over 15 events: 1e-4 s.
    for method in STIFF {
        let trace = run("stiff-ball-floor.json", method, None);
        let (got, want) = (events(&trace), ball_reference(10.0));
        assert_eq!(got.len(), want.len(), "{}", method.name());
        for ((t, _), (te, _)) in got.iter().zip(&want) {
            assert!((t - te).abs() < 1e-4, "{}: {t} vs {te}", method.name());
        }
    }
}

// ------------------------------------------------------------ the converter

#[test]
fn buck_converter_switches_at_the_pwm_instants() {
    let (period, duty) = (1e-4_f64, 0.4_f64);
    for method in STIFF {
        let trace = run("stiff-buck-converter.json", method, None);
        let ev = events(&trace);
        let mut ons = 0;
        let mut offs = 0;
        for (t, label) in &ev {
            // The clock restarts at each located switch-on, to the event
            // resolution (100·ε·t ≈ 4e-16 s): after 200 periods the PWM
            // instants drift by < 1e-13 s.
            match label.as_str() {
                "switch_on" | "switch_on_dcm" => {
                    ons += 1;
                    let k = (t / period).round();
                    assert!((t - k * period).abs() < 1e-12, "{}: switch-on at {t}", method.name());
                }
                "switch_off" => {
                    offs += 1;
                    let k = (t / period - duty).round();
                    assert!(
                        (t - (k + duty) * period).abs() < 1e-12,
                        "{}: switch-off at {t}",
                        method.name()
                    );
                }
                _ => {}
            }
        }
        // 200 periods: 200 switch-offs, 199 switch-ons (the 200th is t_end).
        assert_eq!((ons, offs), (199, 200), "{}", method.name());
        // Discontinuous conduction: the diode opens once in every period.
        let diode = ev.iter().filter(|(_, l)| l == "diode_off").count();
        assert_eq!(diode, 200, "{}", method.name());
    }
}

#[test]
fn buck_converter_diode_instants_agree_with_the_reference() {
    let reference = events(&run("stiff-buck-converter.json", Method::Radau5, Some((1e-11, 1e-14))));
    let check = events(&run("stiff-buck-converter.json", Method::Rodas5p, Some((1e-11, 1e-14))));
    assert_eq!(reference.len(), check.len());
    for ((a, la), (b, lb)) in reference.iter().zip(&check) {
        assert_eq!(la, lb);
        assert!((a - b).abs() < 1e-10, "reference {la}: {a} vs {b}");
    }
    for method in STIFF {
        let ev = events(&run("stiff-buck-converter.json", method, None));
        assert_eq!(ev.len(), reference.len(), "{}", method.name());
        // At rtol 1e-6 the inductor current (a few A peak, falling at
        // vC/L ≈ 5e5 A/s) is off by ~1e-6 A, which moves its zero by
        // ~1e-12 s; the bound, 1e-8 s (1e-4 of a period), leaves room for
        // the error carried from period to period.
        let worst = ev
            .iter()
            .zip(&reference)
            .map(|((a, _), (b, _))| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-8, "{}: worst event-time error {worst:e}", method.name());
    }
}

#[test]
fn buck_converter_balances_the_capacitor_charge() {
    // C·vC' = iL − vC/R in every mode, so over any interval
    // ∫ (iL − vC/R) dt = C·(vC(t2) − vC(t1)) exactly: checked over the last
    // two periods on a fine grid of the dense output (trapezoids of 1e-8 s,
    // whose error at the kinks of iL is far below the 1e-3 allowed).
    let (c, r, period, t_end) = (100e-6_f64, 10.0_f64, 1e-4_f64, 0.02_f64);
    let s = shipped("stiff-buck-converter.json");
    let a = &*s.model;
    let mut options = s.options.clone();
    options.step.rtol = Tolerance::Scalar(1e-9);
    options.step.atol = Tolerance::Scalar(1e-12);
    options.output.steps = false;
    let n = 20_000;
    options.output.t_eval = (0..=n)
        .map(|k| t_end - 2.0 * period + 2.0 * period * k as f64 / n as f64)
        .collect();
    let trace = simulate(a, Problem::new(a.mode0(s.t0), s.t0, &a.init, s.t_end), &options).unwrap();
    let tr = &trace.trajectory;
    let grid: Vec<usize> = (0..tr.len())
        .filter(|&k| tr.kind[k] == hybridsim::trace::SampleKind::Grid)
        .collect();
    assert_eq!(grid.len(), n + 1);
    let (mut charge, mut current) = (0.0, 0.0);
    for w in grid.windows(2) {
        let (p, q) = (tr.y_at(w[0]), tr.y_at(w[1]));
        let dt = tr.t[w[1]] - tr.t[w[0]];
        charge += 0.5 * ((p[0] - p[1] / r) + (q[0] - q[1] / r)) * dt;
        current += 0.5 * (p[0].abs() + q[0].abs()) * dt;
    }
    let dv = tr.y_at(grid[n])[1] - tr.y_at(grid[0])[1];
    assert!(
        (charge - c * dv).abs() < 1e-3 * current,
        "charge {charge:e} against C·ΔvC = {:e} (∫|iL| = {current:e})",
        c * dv
    );
    // And the converter has settled: vC repeats after one period to 1e-3.
    let v_mid = tr.y_at(grid[n / 2])[1];
    assert!((tr.y_at(grid[n])[1] - v_mid).abs() < 1e-3 * v_mid);
}

// -------------------------------------------------------------- the reactor

#[test]
fn robertson_conserves_mass_and_doses_on_time() {
    for method in STIFF {
        let trace = run("stiff-robertson-dosing.json", method, None);
        let ev = events(&trace);
        let dose_events: Vec<_> = trace.events.iter().filter(|e| e.label == Some("dose")).collect();
        let doses: Vec<f64> = dose_events.iter().map(|e| e.t).collect();
        // Time events are hit bit for bit: k·20.
        for (k, t) in doses.iter().enumerate() {
            assert_eq!(*t, 20.0 * (k + 1) as f64, "{}", method.name());
        }
        let threshold: Vec<f64> = ev.iter().filter(|(_, l)| l == "threshold").map(|(t, _)| *t).collect();
        assert_eq!(threshold.len(), 1, "{}", method.name());
        assert!(
            doses.iter().all(|&t| t < threshold[0]),
            "{}: doses after the threshold",
            method.name()
        );
        // a + b + c = 1 + 0.2·(doses so far) at every sample: the reactions
        // conserve it exactly and every method here preserves linear
        // invariants up to rounding.
        let tr = &trace.trajectory;
        for k in 0..tr.len() {
            // Doses before this sample in hybrid time (t, j).
            let given = dose_events.iter().filter(|e| tr.j[k] > e.j).count();
            let y = tr.y_at(k);
            let mass = y[0] + y[1] + y[2];
            let expected = 1.0 + 0.2 * given as f64;
            assert!(
                (mass - expected).abs() < 1e-10 * expected,
                "{}: mass {mass} at t = {} (expected {expected})",
                method.name(),
                tr.t[k]
            );
        }
    }
}

#[test]
fn robertson_threshold_agrees_with_the_reference() {
    let threshold = |trace: &Trace<AutomatonMode>| {
        trace
            .events
            .iter()
            .find(|e| e.label == Some("threshold"))
            .map(|e| e.t)
            .unwrap()
    };
    let a = threshold(&run(
        "stiff-robertson-dosing.json",
        Method::Radau5,
        Some((1e-11, 1e-15)),
    ));
    let b = threshold(&run(
        "stiff-robertson-dosing.json",
        Method::Rodas5p,
        Some((1e-11, 1e-15)),
    ));
    assert!((a - b).abs() < 1e-7 * a, "reference {a} vs {b}");
    for method in STIFF {
        let t = threshold(&run("stiff-robertson-dosing.json", method, None));
        // rtol 1e-6 on c, which rises at dc/dt ≈ 1e-3 near 0.9: 1e-6·0.9/1e-3 ≈ 1e-3 s.
        assert!(
            (t - a).abs() < 1e-2,
            "{}: threshold at {t}, reference {a}",
            method.name()
        );
    }
}

// ---------------------------------------------------------- Van der Pol

#[test]
fn van_der_pol_relay_flips_agree_with_the_reference() {
    let flips = |trace: &Trace<AutomatonMode>| trace.events.iter().map(|e| e.t).collect::<Vec<f64>>();
    let a = flips(&run("stiff-vanderpol-relay.json", Method::Radau5, Some((1e-11, 1e-13))));
    let b = flips(&run(
        "stiff-vanderpol-relay.json",
        Method::Rodas5p,
        Some((1e-11, 1e-13)),
    ));
    assert_eq!(a.len(), 3, "{a:?}");
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-6, "reference flips {x} vs {y}");
    }
    for method in STIFF {
        let f = flips(&run("stiff-vanderpol-relay.json", method, None));
        assert_eq!(f.len(), 3, "{}: {f:?}", method.name());
        // rtol 1e-6 of a phase of 807 s per half period.
        for (x, y) in f.iter().zip(&a) {
            assert!(
                (x - y).abs() < 1e-6 * 807.0 * 3.0,
                "{}: flip at {x}, reference {y}",
                method.name()
            );
        }
    }
}
