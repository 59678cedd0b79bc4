//! Event semantics without traps: each failure mode of issue 10 as a
//! regression test against a closed form; the cases about locating events
//! on a flow run on every integration method.

use crate::common;

use common::{options, Closures};
use hybridsim::model::{Cause, Direction, Guard, HybridModel};
use hybridsim::model::{ModelError, Transition};
use hybridsim::options::Method;
use hybridsim::{simulate, Outcome, Problem, SimError, SimOptions, Stop, Trace};
use hybridsim_io::scenario::parse;
use hybridsim_models::automaton::Automaton;
use proptest::prelude::*;
use serde_json::{json, Value};
use std::path::Path;

const G: f64 = 9.81;

/// `options(rtol, atol)` with `method`.
fn options_for(method: Method, rtol: f64, atol: f64) -> SimOptions {
    let mut o = options(rtol, atol);
    o.step.method = method;
    o
}

/// A ball from `h0` at rest with restitution `e`, its floor a guard of
/// `kind` on the height alone (`either`) or the usual jump set
/// `min(−h, −v) ≥ 0`; the reset changes only the velocity.
fn ball(e: f64, either: bool) -> Closures {
    let guard = if either {
        Guard::crossing("floor", Direction::Either)
    } else {
        Guard::jump_set("floor")
    };
    Closures::new(2, |_, _, y, dy| {
        dy[0] = y[1];
        dy[1] = -G;
    })
    .guards(vec![guard], move |_, _, y, g| {
        g[0] = if either { y[0] } else { (-y[0]).min(-y[1]) };
    })
    .jump(move |m, _, _, y| {
        y[1] *= -e;
        m
    })
}

/// Impact `k` (from 0) of the ball from `h0` at rest: `t1 + 2 e t1 (1 − eᵏ)/(1 − e)`.
fn impact(h0: f64, e: f64, k: usize) -> f64 {
    let t1 = (2.0 * h0 / G).sqrt();
    t1 + 2.0 * e * t1 * (1.0 - e.powi(k as i32)) / (1.0 - e)
}

on_every_method!(either_ball_does_not_refire_after_its_jump);
fn either_ball_does_not_refire_after_its_jump(method: Method) {
    let (h0, e) = (10.0, 0.5);
    let trace = simulate(
        &ball(e, true),
        Problem::new(0, 0.0, &[h0, 0.0], 5.0),
        &options_for(method, 1e-10, 1e-12),
    )
    .unwrap();
    // Before: 43 impacts within 3e-12 s of the first, the ball 15.9 m below
    // the floor at the end, `completed`.
    let Outcome::Stop(Stop::Zeno { t_accumulation, .. }) = trace.outcome else {
        panic!("expected Zeno, got {:?}", trace.outcome)
    };
    let t_acc = impact(h0, e, 0) * (1.0 + e) / (1.0 - e);
    assert!(
        (t_accumulation - t_acc).abs() < 1e-3,
        "accumulation {t_accumulation} vs {t_acc}"
    );
    for (k, ev) in trace.events.iter().enumerate() {
        assert!(
            (ev.t - impact(h0, e, k)).abs() < 1e-8,
            "impact {k} at {} vs {}",
            ev.t,
            impact(h0, e, k)
        );
    }
    let lowest = (0..trace.trajectory.len())
        .map(|k| trace.trajectory.y_at(k)[0])
        .fold(f64::INFINITY, f64::min);
    assert!(lowest >= -1e-9, "the ball went down to {lowest}");
}

#[test]
fn both_balls_bounce_at_the_closed_form_times_with_dop853() {
    let (h0, e) = (10.0, 0.5);
    let mut opts = options(1e-10, 1e-12);
    opts.step.method = hybridsim::options::Method::Dop853;
    for either in [true, false] {
        let trace = simulate(&ball(e, either), Problem::new(0, 0.0, &[h0, 0.0], 5.0), &opts).unwrap();
        assert!(
            matches!(trace.outcome, Outcome::Stop(Stop::Zeno { .. })),
            "{:?}",
            trace.outcome
        );
        assert!(trace.events.len() > 20, "{} impacts", trace.events.len());
        for (k, ev) in trace.events.iter().enumerate() {
            let exact = impact(h0, e, k);
            assert!((ev.t - exact).abs() < 1e-8, "impact {k} at {} vs {exact}", ev.t);
        }
    }
}

/// The either-crossing ball and the jump-set ball from `h0` with
/// restitution `e` bounce at the same times, up to 0.9 of the accumulation.
fn same_bounces(e: f64, h0: f64) -> Result<(), String> {
    let opts = options(1e-10, 1e-12);
    let t_end = 0.9 * impact(h0, e, 0) * (1.0 + e) / (1.0 - e);
    let a = simulate(&ball(e, true), Problem::new(0, 0.0, &[h0, 0.0], t_end), &opts).unwrap();
    let b = simulate(&ball(e, false), Problem::new(0, 0.0, &[h0, 0.0], t_end), &opts).unwrap();
    if a.events.len() != b.events.len() {
        return Err(format!(
            "e {e}, h0 {h0}: {} against {} impacts",
            a.events.len(),
            b.events.len()
        ));
    }
    for (x, y) in a.events.iter().zip(&b.events) {
        if (x.t - y.t).abs() >= 1e-9 {
            return Err(format!("e {e}, h0 {h0}: {} vs {}", x.t, y.t));
        }
    }
    Ok(())
}

#[test]
fn either_ball_regressions_found_by_the_property_test() {
    // Two cases the property below once failed on: after an impact located
    // 1e-13 s past the floor, the guard's residual exceeded the value test
    // for "on the surface" and the bounce read as a second crossing. A guard
    // that just fired is now on its surface by definition.
    for (e, h0) in [(0.870402482137436, 0.5), (0.7248150927529166, 18.784943962300616)] {
        same_bounces(e, h0).unwrap();
    }
}

proptest! {
    // A fixed seed keeps CI reproducible; PROPTEST_RNG_SEED overrides it.
    #![proptest_config(ProptestConfig {
        cases: 64,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20_261_213),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]
    #[test]
    fn either_ball_and_jump_set_ball_bounce_at_the_same_times(e in 0.3f64..0.9, h0 in 0.5f64..20.0) {
        prop_assert!(same_bounces(e, h0).is_ok(), "{:?}", same_bounces(e, h0));
    }
}

on_every_method!(a_reset_that_lands_exactly_on_the_surface_does_not_refire);
fn a_reset_that_lands_exactly_on_the_surface_does_not_refire(method: Method) {
    // The reset puts the ball exactly at h = 0 (and flips v): the guard is 0
    // there, and moves up.
    let e = 0.8;
    let model = ball(e, true).jump(move |m, _, _, y| {
        y[0] = 0.0;
        y[1] *= -e;
        m
    });
    let trace = simulate(
        &model,
        Problem::new(0, 0.0, &[1.0, 0.0], 3.0),
        &options_for(method, 1e-10, 1e-12),
    )
    .unwrap();
    assert!(!trace.events.is_empty());
    for (k, ev) in trace.events.iter().enumerate() {
        assert!((ev.t - impact(1.0, e, k)).abs() < 1e-8, "impact {k} at {}", ev.t);
    }
}

on_every_method!(a_mode_flip_that_leaves_the_state_on_the_surface_does_not_refire);
fn a_mode_flip_that_leaves_the_state_on_the_surface_does_not_refire(method: Method) {
    // x' = ±1 by mode, one either guard x² − 1 in both: flips at x = ±1, at
    // t = 1, 3, 5, … — each new mode starts on the surface moving inward.
    let model = Closures::new(1, |m, _, _, dy| dy[0] = if m % 2 == 0 { 1.0 } else { -1.0 })
        .guards(vec![Guard::crossing("wall", Direction::Either)], |_, _, y, g| {
            g[0] = y[0] * y[0] - 1.0
        })
        .jump(|m, _, _, _| m + 1);
    let trace = simulate(
        &model,
        Problem::new(0, 0.0, &[0.0], 10.0),
        &options_for(method, 1e-10, 1e-12),
    )
    .unwrap();
    let times: Vec<f64> = trace.events.iter().map(|e| e.t).collect();
    assert_eq!(times.len(), 5, "{times:?}");
    for (k, t) in times.iter().enumerate() {
        assert!((t - (1.0 + 2.0 * k as f64)).abs() < 1e-9, "flip {k} at {t}");
    }
}

on_every_method!(a_cascade_of_jumps_within_the_time_resolution_is_one_instant);
fn a_cascade_of_jumps_within_the_time_resolution_is_one_instant(method: Method) {
    // Mode m's jump set is t ≥ 1 + 5e-15·m: each jump enables the next one
    // 5e-15 later, below the resolution 100·ε·(|t| + |h|) ≈ 2.2e-14. Before,
    // the count restarted once the cascade crept past 100·ε·|t| of its first
    // jump, and it ran on silently.
    let model = Closures::new(1, |_, _, _, dy| dy[0] = 1.0)
        .guards(vec![Guard::jump_set("next")], |m, t, _, g| {
            g[0] = t - (1.0 + 5e-15 * m as f64)
        })
        .jump(|m, _, _, _| m + 1);
    let mut o = options_for(method, 1e-10, 1e-12);
    o.events.max_jumps_per_instant = 50;
    let trace = simulate(&model, Problem::new(0, 0.0, &[0.0], 2.0), &o).unwrap();
    assert!(
        matches!(
            trace.outcome,
            Outcome::Stop(Stop::Chattering { .. }) | Outcome::Error { .. }
        ),
        "a cascade within the resolution must stop: {:?} after {} jumps",
        trace.outcome,
        trace.events.len()
    );
    assert!(trace.events.len() <= 51, "{} jumps", trace.events.len());
}

/// A scenario from a JSON document.
fn automaton(doc: Value) -> (Automaton, SimOptions, f64) {
    let s = hybridsim_io::scenario::parse_typed(
        &hybridsim_models::automaton::scenario::AutomatonEntry,
        Path::new("test.json"),
        &serde_json::to_vec(&doc).unwrap(),
        &[],
    )
    .unwrap();
    let a: &Automaton = &s.model;
    (a.clone(), s.options.clone(), s.t_end)
}

fn run_automaton(doc: Value) -> Trace<hybridsim_models::automaton::AutomatonMode> {
    run_automaton_with(Method::Dopri5, doc)
}

fn run_automaton_with(method: Method, doc: Value) -> Trace<hybridsim_models::automaton::AutomatonMode> {
    let (a, mut o, t_end) = automaton(doc);
    o.step.method = method;
    simulate(&a, Problem::new(a.mode0(0.0), 0.0, &a.init, t_end), &o).unwrap()
}

fn labels<M>(trace: &Trace<M>) -> Vec<String> {
    trace
        .events
        .iter()
        .map(|e| e.label.unwrap_or_default().to_string())
        .collect()
}

on_every_method!(two_crossings_inside_one_long_step_are_found);
fn two_crossings_inside_one_long_step_are_found(method: Method) {
    // sin(x) − 0.999 on x = t with h_max = 2: each bump above 0.999 lasts
    // 0.089 against samples 0.67 apart; the sample parabola peaks at
    // −0.0017. Before: 0 of 6 crossings (2 of 6 here, from the last bump).
    let trace = run_automaton_with(
        method,
        json!({
            "model": "automaton", "variables": [{"name": "x", "init": 0.0}],
            "modes": [{"name": "a", "flow": {"x": "1"}}],
            "edges": [{"name": "bump", "from": "a", "to": "a", "guard": "sin(x) - 0.999", "kind": "either"}],
            "initial_mode": "a", "t_end": 19.0, "solver": {"h_max": 2.0}
        }),
    );
    let a = 0.999f64.asin();
    let mut want: Vec<f64> = (0..3)
        .flat_map(|k| {
            let base = 2.0 * std::f64::consts::PI * k as f64;
            [base + a, base + std::f64::consts::PI - a]
        })
        .collect();
    want.sort_by(f64::total_cmp);
    let got: Vec<f64> = trace.events.iter().map(|e| e.t).collect();
    assert_eq!(got.len(), 6, "{got:?}");
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() < 1e-7, "{g} vs {w}");
    }
    let longest = trace.trajectory.t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    assert!(longest > 1.5, "the steps must be long: {longest}");
}

on_every_method!(a_state_at_rest_does_not_fire_on_interpolation_noise);
fn a_state_at_rest_does_not_fire_on_interpolation_noise(method: Method) {
    // x = 0 until t = 1, then x = (t − 1)²((t − 1)/3 − 1): negative on (1, 4),
    // back through 0 upward at t = 4. From 0 to negative is no crossing (the
    // side is first set there); the one crossing is at t = 4. Before: a
    // spurious event at t ≈ 1 from a dense-output overshoot of 5e-11.
    for rtol in [1e-6, 1e-8, 1e-10] {
        let trace = run_automaton_with(
            method,
            json!({
                "model": "automaton", "variables": [{"name": "x", "init": 0.0}],
                "modes": [{"name": "a", "flow": {"x": "max(0, t - 1) * (t - 3)"}}],
                "edges": [{"name": "zero", "from": "a", "to": "a", "guard": "x", "kind": "either"}],
                "initial_mode": "a", "t_end": 5.0, "solver": {"rtol": rtol, "atol": rtol * 1e-2}
            }),
        );
        let got: Vec<f64> = trace.events.iter().map(|e| e.t).collect();
        assert_eq!(got.len(), 1, "rtol {rtol}: {got:?}");
        assert!((got[0] - 4.0).abs() < 1e-6, "rtol {rtol}: {}", got[0]);
    }
}

/// Two edges out of mode `a` with the given priorities, the first listed
/// first; returns the name of the edge taken.
fn winner(first: Value, second: Value) -> String {
    let trace = run_automaton(json!({
        "model": "automaton", "variables": [{"name": "x", "init": 0.0}],
        "modes": [{"name": "a", "flow": {"x": "1"}}, {"name": "one", "flow": {"x": "0"}}, {"name": "two", "flow": {"x": "0"}}],
        "edges": [first, second],
        "initial_mode": "a", "t_end": 2.0
    }));
    labels(&trace).first().cloned().unwrap_or_default()
}

fn edge(name: &str, to: &str, trigger: Value, priority: i64) -> Value {
    let mut e = json!({"name": name, "from": "a", "to": to, "priority": priority});
    for (k, v) in trigger.as_object().unwrap() {
        e[k] = v.clone();
    }
    e
}

#[test]
fn one_priority_rule_for_every_pair_of_triggers_at_one_instant() {
    // The triggers, all enabled at t = 1 to within the event-time
    // resolution: the timer is due at 1 exactly; the jump set t − 1 ≥ 0
    // holds from 1 on; the crossing passes zero one ulp before 1 (with no
    // zero band, so that it has crossed by the time the step ends at the
    // timer's instant: a crossing exactly at zero there has not crossed yet).
    let crossing = json!({"guard": "t - 0.9999999999999999", "kind": "rising", "guard_atol": 0});
    let jump_set = json!({"guard": "t - 1"});
    let timer = json!({"after": "1"});
    let pairs = [
        ("crossing", &crossing, "timer", &timer),
        ("jump_set", &jump_set, "timer", &timer),
        ("crossing", &crossing, "jump_set", &jump_set),
    ];
    for (na, a, nb, b) in pairs {
        // The higher priority wins, whichever is listed first …
        assert_eq!(
            winner(edge(na, "one", a.clone(), 1), edge(nb, "two", b.clone(), 0)),
            na,
            "{na} over {nb}"
        );
        assert_eq!(
            winner(edge(na, "one", a.clone(), 0), edge(nb, "two", b.clone(), 1)),
            nb,
            "{nb} over {na}"
        );
        // … and a tie goes to the one listed first.
        assert_eq!(
            winner(edge(na, "one", a.clone(), 0), edge(nb, "two", b.clone(), 0)),
            na,
            "tie {na} {nb}"
        );
        assert_eq!(
            winner(edge(nb, "one", b.clone(), 0), edge(na, "two", a.clone(), 0)),
            nb,
            "tie {nb} {na}"
        );
    }
    // A jump set that holds at entry against a timer due at entry (after 0).
    let at_entry = json!({"guard": "1 - x"});
    let now = json!({"after": "0"});
    assert_eq!(
        winner(
            edge("holds", "one", at_entry.clone(), 0),
            edge("now", "two", now.clone(), 1)
        ),
        "now"
    );
    assert_eq!(
        winner(edge("holds", "one", at_entry, 1), edge("now", "two", now, 0)),
        "holds"
    );
}

#[test]
fn terminal_edge_stops_the_run_after_its_jump() {
    let trace = run_automaton(json!({
        "model": "automaton", "variables": [{"name": "x", "init": 0.0}],
        "modes": [{"name": "a", "flow": {"x": "2"}}],
        "edges": [{"name": "done", "from": "a", "to": "a", "guard": "x - 3", "terminal": true, "reset": {"x": "0"}}],
        "initial_mode": "a", "t_end": 10.0
    }));
    let Outcome::Stop(Stop::Terminal { t, by, .. }) = &trace.outcome else {
        panic!("expected stopped, got {:?}", trace.outcome)
    };
    assert_eq!(by, "done");
    assert!((t - 1.5).abs() < 1e-9, "stopped at {t}");
    assert_eq!(trace.events.len(), 1);
    assert_eq!(trace.y_final, vec![0.0], "the jump is made before the run stops");
}

#[test]
fn guarded_timer_fires_at_the_first_instant_after_the_deadline_where_the_guard_holds() {
    let timer = |guard: &str| {
        run_automaton(json!({
            "model": "automaton", "variables": [{"name": "x", "init": 0.0}],
            "modes": [{"name": "a", "flow": {"x": "1"}}, {"name": "b", "flow": {"x": "0"}}],
            "edges": [{"name": "late", "from": "a", "to": "b", "after": "1", "guard": guard}],
            "initial_mode": "a", "t_end": 5.0
        }))
    };
    // The guard holds from t = 0.5 on: the edge waits for the deadline.
    let t = timer("x - 0.5").events.get(0).unwrap().t;
    assert!((t - 1.0).abs() < 1e-12, "{t}");
    // The guard holds from t = 2 on: the edge waits for the guard.
    let t = timer("x - 2").events.get(0).unwrap().t;
    assert!((t - 2.0).abs() < 1e-9, "{t}");
    // after: 0 fires on entry.
    let trace = run_automaton(json!({
        "model": "automaton", "variables": [{"name": "x", "init": 0.0}],
        "modes": [{"name": "a", "flow": {"x": "1"}}, {"name": "b", "flow": {"x": "0"}}],
        "edges": [{"name": "now", "from": "a", "to": "b", "after": "0"}],
        "initial_mode": "a", "t_end": 1.0
    }));
    assert_eq!(trace.events.len(), 1);
    assert_eq!(trace.events.get(0).unwrap().t, 0.0);
}

#[test]
fn non_finite_flow_stops_at_once_naming_the_variable_and_the_mode() {
    // T' = −sqrt(T − 19) from 20: T reaches 19 at t = 2, where trial steps
    // overshoot below it. Before: the steps were shrunk until a limit and
    // nothing mentioned NaN.
    let trace = run_automaton(json!({
        "model": "automaton", "variables": [{"name": "T", "init": 20.0}],
        "modes": [{"name": "cool", "flow": {"T": "-sqrt(T - 19)"}}],
        "initial_mode": "cool", "t_end": 5.0
    }));
    let Outcome::Error {
        error:
            SimError::NonFinite {
                t,
                variable,
                mode,
                what,
                ..
            },
        ..
    } = &trace.outcome
    else {
        panic!("expected a non-finite error, got {:?}", trace.outcome)
    };
    assert_eq!((variable.as_str(), *what), ("T", "derivative"));
    assert!(mode.contains("cool"), "{mode}");
    assert!(
        (t - 2.0).abs() < 0.1,
        "at t = {t}, T(t) = 19 + (1 − t/2)² reaches 19 at 2"
    );
    assert!(trace.stats.steps_accepted + trace.stats.steps_rejected < 100);
}

#[test]
fn every_error_of_a_file_is_reported_with_suggestions() {
    let doc = json!({
        "model": "automaton", "variables": [{"name": "temp", "init": 20.0}],
        "modes": [{"name": "heat", "flow": {"temp": "tmp + 1"}}, {"name": "cool", "flow": {"temp": "2 * tempp"}}],
        "edges": [{"from": "heat", "to": "coll", "guard": "temp - 1"}, {"from": "heat", "to": "cool", "after": "temp"}],
        "initial_mode": "haet", "t_end": 5.0
    });
    let e = parse(
        hybridsim_cli::registry(),
        Path::new("many.json"),
        &serde_json::to_vec(&doc).unwrap(),
    )
    .unwrap_err();
    let all: Vec<(String, String)> = e
        .errors()
        .map(|(f, k)| (f.unwrap_or_default().to_string(), k.to_string()))
        .collect();
    let fields: Vec<&str> = all.iter().map(|(f, _)| f.as_str()).collect();
    assert_eq!(
        fields,
        [
            "modes[0].flow.temp",
            "modes[1].flow.temp",
            "edges[0].to",
            "edges[1].after",
            "initial_mode"
        ],
        "{all:?}"
    );
    assert!(all[0].1.contains("did you mean `temp`?"), "{}", all[0].1);
    assert!(all[2].1.contains("did you mean `cool`?"), "{}", all[2].1);
    assert!(all[3].1.contains("takes parameters only"), "{}", all[3].1);
    assert!(all[4].1.contains("did you mean `heat`?"), "{}", all[4].1);
}

/// A model with a guard and no `eval_guards`, whose `guards` does not clear
/// the list either.
struct Forgetful;

impl HybridModel for Forgetful {
    type Mode = u8;
    fn dim(&self) -> usize {
        1
    }
    fn flow(&self, _: &u8, _: f64, _: &[f64], dy: &mut [f64]) {
        dy[0] = 1.0;
    }
    fn guards(&self, _: &u8, guards: &mut Vec<Guard>) {
        guards.push(Guard::jump_set("forgotten"));
    }
    fn eval_guards(&self, _: &u8, _: f64, _: &[f64], _: &mut [f64]) {}
    fn jump(&self, m: &u8, _: Cause<'_>, _: f64, _: &mut [f64]) -> Result<Transition<u8>, ModelError> {
        Ok(Transition::to(*m))
    }
}

#[test]
fn a_model_that_forgets_eval_guards_is_told_so() {
    let trace = simulate(&Forgetful, Problem::new(0, 0.0, &[0.0], 1.0), &SimOptions::default()).unwrap();
    let Outcome::Error {
        error: SimError::GuardNotWritten { guard, .. },
        ..
    } = &trace.outcome
    else {
        panic!("expected GuardNotWritten, got {:?}", trace.outcome)
    };
    assert_eq!(guard, "forgotten");
}

/// Pushes its guard without clearing the list first, and re-enters its
/// mode at every tick.
struct Pusher;

impl HybridModel for Pusher {
    type Mode = u32;
    fn dim(&self) -> usize {
        1
    }
    fn flow(&self, _: &u32, _: f64, _: &[f64], dy: &mut [f64]) {
        dy[0] = 1.0;
    }
    fn guards(&self, _: &u32, guards: &mut Vec<Guard>) {
        guards.push(Guard::crossing("tick", Direction::Rising));
    }
    fn eval_guards(&self, m: &u32, _: f64, y: &[f64], g: &mut [f64]) {
        assert_eq!(g.len(), 1, "one slot per guard");
        g[0] = y[0] - (m + 1) as f64 * 0.1;
    }
    fn jump(&self, m: &u32, cause: Cause<'_>, _: f64, _: &mut [f64]) -> Result<Transition<u32>, ModelError> {
        assert_eq!(cause, Cause::Guards(&[0]));
        Ok(Transition::to(m + 1))
    }
}

#[test]
fn the_engine_clears_the_guard_list_itself() {
    // Entering the mode 30 times must not list the guard 30 times.
    let trace = simulate(&Pusher, Problem::new(0, 0.0, &[0.0], 3.05), &options(1e-10, 1e-12)).unwrap();
    assert_eq!(trace.events.len(), 30);
    for (k, e) in trace.events.iter().enumerate() {
        assert!((e.t - 0.1 * (k + 1) as f64).abs() < 1e-9);
    }
}

#[test]
fn every_error_of_a_parking_file_is_reported() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/parking-exact.json");
    let mut doc: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    doc["lambda"] = json!(3.0);
    doc["h"] = json!(-1.0);
    doc["x0"] = json!([1.0, 2.0]);
    doc["t_end"] = json!(-5.0);
    let e = parse(hybridsim_cli::registry(), &path, &serde_json::to_vec(&doc).unwrap()).unwrap_err();
    let fields: Vec<&str> = e.errors().map(|(f, _)| f.unwrap_or_default()).collect();
    assert_eq!(fields, ["t_end", "lambda", "h", "x0"]);
}

/// A cubic guard on one step `[0, h]`, given by its Bézier control values
/// `b` (so that its interior may dip anywhere between its ends).
struct Cubic {
    b: [f64; 4],
    h: f64,
}

impl Cubic {
    fn g(&self, t: f64) -> f64 {
        let (u, v) = (t / self.h, 1.0 - t / self.h);
        let b = self.b;
        v * v * v * b[0] + 3.0 * u * v * v * b[1] + 3.0 * u * u * v * b[2] + u * u * u * b[3]
    }
    fn dg(&self, t: f64) -> f64 {
        let (u, v) = (t / self.h, 1.0 - t / self.h);
        let b = self.b;
        3.0 * (v * v * (b[1] - b[0]) + 2.0 * u * v * (b[2] - b[1]) + u * u * (b[3] - b[2])) / self.h
    }
}

impl hybridsim::locator::GuardEval for &Cubic {
    fn eval(&mut self, t: f64, g: &mut [f64]) {
        g[0] = self.g(t);
    }
    // What the simulator gives for a guard linear in the state along a flow
    // that is a cubic in t: values on the end tangents a third of the way in.
    fn tangent_controls(&mut self, rows: &mut [f64]) -> bool {
        let third = self.h / 3.0;
        rows[0] = self.g(0.0) + third * self.dg(0.0);
        rows[1] = self.g(self.h) - third * self.dg(self.h);
        rows[2] = self.g(self.h);
        true
    }
}

/// Searches one step of the cubic with a crossing guard of either
/// direction; returns whether the tangent screen alone passed the step
/// (three guard evaluations and no event) and whether an event was found.
fn screen_cubic(cubic: &Cubic) -> (bool, bool) {
    use hybridsim::locator::{GuardSet, Locator, Search, Side};
    use hybridsim::model::GuardKind;
    let g0 = cubic.g(0.0);
    let mut set = GuardSet {
        kinds: vec![GuardKind::Crossing(Direction::Either)],
        atol: vec![0.0],
        value: vec![g0],
        side: vec![if g0 > 0.0 { Side::High } else { Side::Low }],
    };
    let mut locator = Locator::new(3, 100);
    let found = locator.search(&mut set, 0.0, cubic.h, cubic).unwrap();
    let screened = locator.stats().guard_evals == 3 && found == Search::None;
    (screened, found != Search::None)
}

/// The tangent screen's values are the Bézier control points of a cubic
/// guard, whose curve lies in their range: a step it passes without sampling
/// holds no zero of the guard (checked on a fine grid), over 20 000 cubics
/// whose interior control values stray up to twice the start's distance
/// from zero (a screen that read only the ends would pass dips to zero).
#[test]
fn the_tangent_screen_never_passes_a_step_where_a_cubic_guard_has_a_zero() {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut passed = 0;
    for _ in 0..20_000 {
        let b0 = (if uniform() < 0.5 { -1.0 } else { 1.0 }) * 10f64.powf(4.0 * uniform() - 2.0);
        let spread = 2.0 * b0.abs() * uniform();
        let mut b = [b0; 4];
        for bk in &mut b[1..] {
            *bk += spread * (2.0 * uniform() - 1.0);
        }
        let cubic = Cubic {
            b,
            h: 10f64.powf(2.0 * uniform() - 1.0),
        };
        let (screened, _) = screen_cubic(&cubic);
        if screened {
            passed += 1;
            for k in 0..=2000 {
                let t = cubic.h * k as f64 / 2000.0;
                assert!(
                    b0.signum() * cubic.g(t) > 0.0,
                    "{b:?}: g({t}) = {} passed the screen",
                    cubic.g(t)
                );
            }
        }
    }
    // The screen is used at all: small spreads pass.
    assert!(passed > 1000, "only {passed} of 20000 steps passed the screen");
}

#[test]
fn the_tangent_screen_passes_a_guard_far_from_its_boundary() {
    // g near −100 with a variation of about 1 over the step: no sampling.
    let (screened, fired) = screen_cubic(&Cubic {
        b: [-100.0, -99.5, -100.5, -99.0],
        h: 1.0,
    });
    assert!(screened && !fired);
    // Near its boundary the same shape is sampled, and the crossing found.
    let (screened, fired) = screen_cubic(&Cubic {
        b: [-0.5, 0.5, 0.5, -0.5],
        h: 1.0,
    });
    assert!(!screened && fired);
}
