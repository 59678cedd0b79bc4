//! Never miss an event, never invent one: each failure of issue 21 as a
//! regression test against a closed form, on every integration method where
//! the case is about locating events on a flow.

use crate::common;

use common::{options, Closures};
use hybridsim::model::{Direction, Guard};
use hybridsim::options::Method;
use hybridsim::root::TIME_RESOLUTION;
use hybridsim::{simulate, Outcome, Problem, SimError, SimOptions, Stop, Trace};
use hybridsim_io::scenario::parse;
use hybridsim_models::automaton::{Automaton, AutomatonMode};
use serde_json::{json, Value};
use std::path::Path;

/// The automaton of `doc`, run with `method` from its `t0`.
fn run(method: Method, doc: Value) -> Trace<AutomatonMode> {
    let s = hybridsim_io::scenario::parse_typed(
        &hybridsim_models::automaton::scenario::AutomatonEntry,
        Path::new("test.json"),
        &serde_json::to_vec(&doc).unwrap(),
        &[],
    )
    .unwrap();
    let a: &Automaton = &s.model;
    let mut o = s.options.clone();
    o.step.method = method;
    simulate(a, Problem::new(a.mode0(s.t0), s.t0, &a.init, s.t_end), &o).unwrap()
}

/// One variable `x` with `x' = 1` from `x0`, self-loops of the given edges.
fn line(x0: f64, parameters: Value, edges: Value, t_end: f64) -> Value {
    json!({
        "model": "automaton",
        "variables": [{"name": "x", "init": x0}],
        "parameters": parameters,
        "modes": [{"name": "a", "flow": {"x": "1"}}],
        "edges": edges,
        "initial_mode": "a",
        "t_end": t_end
    })
}

fn times<M>(trace: &Trace<M>) -> Vec<f64> {
    trace.events.iter().map(|e| e.t).collect()
}

fn labels<M>(trace: &Trace<M>) -> Vec<String> {
    trace
        .events
        .iter()
        .map(|e| e.label.unwrap_or_default().to_string())
        .collect()
}

/// Asserts that `got` are the `want` times, each within `k` resolutions.
fn assert_times(got: &[f64], want: &[f64], k: f64) {
    assert_eq!(got.len(), want.len(), "events at {got:?}, expected {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= k * TIME_RESOLUTION * w.abs().max(1.0),
            "event at {g}, expected {w} (all: {got:?})"
        );
    }
}

on_every_method!(a_second_crossing_just_after_the_first_still_fires);
fn a_second_crossing_just_after_the_first_still_fires(method: Method) {
    // 1e-11 is about 450 resolutions at t = 1: two events, in order. Before,
    // the second guard, inside its band at the restart after the first
    // jump, took the side it moves to and never fired.
    let c = 1.0 + 1e-11;
    let trace = run(
        method,
        line(
            0.0,
            json!({"c": c}),
            json!([
                {"name": "one", "from": "a", "to": "a", "guard": "x - 1", "kind": "rising"},
                {"name": "two", "from": "a", "to": "a", "guard": "x - c", "kind": "rising"}
            ]),
            3.0,
        ),
    );
    assert_times(&times(&trace), &[1.0, c], 4.0);
    assert_eq!(labels(&trace), ["one", "two"]);
}

#[test]
fn two_crossings_within_the_resolution_are_one_event_naming_both() {
    // A Rust model acts on every guard of a jump's cause: one event.
    let c = 1.0 + 4.0 * f64::EPSILON;
    let model = Closures::new(1, |_, _, _, dy| dy[0] = 1.0).guards(
        vec![
            Guard::crossing("one", Direction::Rising),
            Guard::crossing("two", Direction::Rising),
        ],
        move |_, _, y, g| {
            g[0] = y[0] - 1.0;
            g[1] = y[0] - c;
        },
    );
    let trace = simulate(&model, Problem::new(0, 0.0, &[0.0], 3.0), &options(1e-9, 1e-12)).unwrap();
    assert_eq!(trace.events.len(), 1, "{:?}", times(&trace));
    assert_eq!(trace.events.get(0).unwrap().guards, ["one", "two"]);
    // Sides persist for a Rust model too: 1e-11 apart, two events.
    let c2 = 1.0 + 1e-11;
    let model = Closures::new(1, |_, _, _, dy| dy[0] = 1.0).guards(
        vec![
            Guard::crossing("one", Direction::Rising),
            Guard::crossing("two", Direction::Rising),
        ],
        move |_, _, y, g| {
            g[0] = y[0] - 1.0;
            g[1] = y[0] - c2;
        },
    );
    let trace = simulate(&model, Problem::new(0, 0.0, &[0.0], 3.0), &options(1e-9, 1e-12)).unwrap();
    assert_times(&times(&trace), &[1.0, c2], 4.0);
}

on_every_method!(a_narrow_gaussian_bump_between_samples_is_found);
fn a_narrow_gaussian_bump_between_samples_is_found(method: Method) {
    // exp(−((x − c)/w)²) − 1/2 on x = t crosses at c ∓ w·√ln 2; the bump is
    // 1e-3 wide in steps of several units, and every sample sees −1/2. The
    // interval enclosure of the step cannot exclude the bump, the search
    // halves down to it. Before: no event.
    let (c, w) = (5.3, 1e-3);
    let trace = run(
        method,
        line(
            0.0,
            json!({"c": c, "w": w}),
            json!([{"name": "bump", "from": "a", "to": "a",
                    "guard": "exp(0 - ((x - c)/w)^2) - 0.5", "kind": "either"}]),
            10.0,
        ),
    );
    let d = w * 2f64.ln().sqrt();
    // The slope at the crossings is √ln2/w ≈ 833 per unit of t: the guard's
    // rounding adds a few resolutions.
    assert_times(&times(&trace), &[c - d, c + d], 8.0);
}

on_every_method!(a_narrow_quadratic_double_crossing_is_found_with_loose_tolerances);
fn a_narrow_quadratic_double_crossing_is_found_with_loose_tolerances(method: Method) {
    let (c, w) = (5.3, 1e-3);
    let mut doc = line(
        0.0,
        json!({"c": c, "w": w}),
        json!([{"name": "bump", "from": "a", "to": "a", "guard": "w^2 - (x - c)^2", "kind": "either"}]),
        10.0,
    );
    doc["solver"] = json!({"rtol": 1e-2, "atol": 1e-9});
    let trace = run(method, doc);
    assert_times(&times(&trace), &[c - w, c + w], 8.0);
}

on_every_method!(a_guard_that_reads_t_is_not_undersampled_on_a_trivial_flow);
fn a_guard_that_reads_t_is_not_undersampled_on_a_trivial_flow(method: Method) {
    // y' = 0: nothing limits the steps but the guard. Before: 3 of 8.
    let doc = json!({
        "model": "automaton",
        "variables": [{"name": "y", "init": 0.0}],
        "modes": [{"name": "a", "flow": {"y": "0"}}],
        "edges": [{"name": "s", "from": "a", "to": "a", "guard": "sin(t) - 0.5", "kind": "rising"}],
        "initial_mode": "a",
        "t_end": 50.0
    });
    let trace = run(method, doc);
    let want: Vec<f64> = (0..8)
        .map(|k| std::f64::consts::FRAC_PI_6 + 2.0 * std::f64::consts::PI * k as f64)
        .collect();
    assert_times(&times(&trace), &want, 4.0);
}

#[test]
fn a_rust_guard_with_a_time_scale_is_not_undersampled() {
    // sin t rises above 0.99 for 2·acos(0.99) ≈ 0.28 s in each period of
    // 2π: a narrow excursion that steps of a flow at rest would step over.
    let level: f64 = 0.99;
    let width = 2.0 * level.acos();
    let model = |scale: Option<f64>| {
        let guard = Guard::crossing("s", Direction::Rising);
        let guard = match scale {
            Some(tau) => guard.with_time_scale(tau),
            None => guard,
        };
        Closures::new(1, |_, _, _, dy| dy[0] = 0.0)
            .guards(vec![guard], move |_, t, _, g| g[0] = t.sin() - level)
            .jump(|m, _, _, _| m)
    };
    let want: Vec<f64> = (0..8)
        .map(|k| level.asin() + 2.0 * std::f64::consts::PI * k as f64)
        .collect();
    let o = options(1e-9, 1e-12);
    // The excursion's width: no step can hold a crossing and come back unseen.
    let trace = simulate(&model(Some(width)), Problem::new(0, 0.0, &[0.0], 50.0), &o).unwrap();
    assert_times(&times(&trace), &want, 4.0);
    // Without it, sampling is all a model without enclosures gets (the
    // README says so): fewer crossings.
    let trace = simulate(&model(None), Problem::new(0, 0.0, &[0.0], 50.0), &o).unwrap();
    assert!(trace.events.len() < want.len(), "{:?}", times(&trace));
}

/// A Rust model whose time events come `interval(k)` after the k-th jump.
fn timer(interval: fn(u32) -> f64) -> Closures {
    Closures::new(1, |_, _, _, dy| dy[0] = 0.0).time(move |k, t| Some(t + interval(k)))
}

#[test]
fn harmonic_intervals_are_not_zeno() {
    // Intervals 1/(k+1): their sum diverges. Before: `zeno` at t = 15.09
    // after 2·10⁶ jumps (with the default options) — here with
    // zeno_shrink = 1e-3 it stopped after a thousand.
    let mut o: SimOptions = options(1e-9, 1e-12);
    o.events.zeno_shrink = 1e-3;
    o.events.max_jumps = Some(50_000);
    let trace = simulate(
        &timer(|k| 1.0 / (k as f64 + 1.0)),
        Problem::new(0, 0.0, &[0.0], 1e3),
        &o,
    )
    .unwrap();
    assert!(
        matches!(
            trace.outcome,
            Outcome::Error {
                error: SimError::JumpLimit { .. },
                ..
            }
        ),
        "{:?}",
        trace.outcome
    );
    // Nor are intervals that shrink like 1/√k... (also divergent).
    let trace = simulate(
        &timer(|k| 1.0 / (k as f64 + 1.0).sqrt()),
        Problem::new(0, 0.0, &[0.0], 1e5),
        &o,
    )
    .unwrap();
    assert!(
        !matches!(trace.outcome, Outcome::Stop(Stop::Zeno { .. })),
        "{:?}",
        trace.outcome
    );
}

#[test]
fn geometric_intervals_are_zeno_at_their_accumulation_time() {
    for r in [0.5f64, 0.9, 0.99] {
        let d0 = 1.0;
        let interval = move |k: u32| d0 * r.powi(k as i32);
        // fn pointers cannot capture: one model per ratio.
        let model = Closures::new(1, |_, _, _, dy| dy[0] = 0.0).time(move |k, t| Some(t + interval(k)));
        let mut o = options(1e-9, 1e-12);
        o.events.max_jumps = Some(1_000_000);
        let trace = simulate(&model, Problem::new(0, 0.0, &[0.0], 1e3), &o).unwrap();
        let Outcome::Stop(Stop::Zeno { t_accumulation, .. }) = trace.outcome else {
            panic!("ratio {r}: {:?}", trace.outcome)
        };
        // The jump times are sums of the intervals, each rounded to the
        // resolution ε_t = 100·ε·t*; the estimate t_k + Δ_k·r̂/(1 − r̂)
        // takes r̂ from the last two intervals, whose error 2ε_t/Δ_k
        // moves it by Δ_k·(2ε_t/Δ_k)/(1 − r)² = 2ε_t/(1 − r)²; with k
        // roundings in t_k, and a factor 2 for safety.
        let t_star = d0 / (1.0 - r);
        let jumps = trace.events.len() as f64;
        let eps_t = TIME_RESOLUTION * t_star;
        let tol = 2.0 * (2.0 * eps_t / (1.0 - r).powi(2) + jumps * f64::EPSILON * t_star);
        assert!(
            (t_accumulation - t_star).abs() <= tol,
            "ratio {r}: accumulation {t_accumulation}, exact {t_star}, tolerance {tol}"
        );
    }
}

#[test]
fn the_ball_with_restitution_0_95_is_zeno_at_its_accumulation_time() {
    let (g, e, h0) = (9.81, 0.95, 10.0);
    let model = Closures::new(2, move |_, _, y, dy| {
        dy[0] = y[1];
        dy[1] = -g;
    })
    .guards(vec![Guard::jump_set("floor")], |_, _, y, g| g[0] = (-y[0]).min(-y[1]))
    .jump(move |m, _, _, y| {
        y[1] *= -e;
        m
    });
    let trace = simulate(&model, Problem::new(0, 0.0, &[h0, 0.0], 100.0), &options(1e-10, 1e-12)).unwrap();
    let Outcome::Stop(Stop::Zeno { t_accumulation, .. }) = trace.outcome else {
        panic!("{:?}", trace.outcome)
    };
    // t1·(1 + e)/(1 − e), t1 = √(2h0/g). The impact times carry the
    // integration's error: DP5 integrates the parabola exactly, so they are
    // located to the resolution, and the estimate errs as for the
    // geometric timer above.
    let t1 = (2.0 * h0 / g).sqrt();
    let t_star = t1 * (1.0 + e) / (1.0 - e);
    let eps_t = TIME_RESOLUTION * t_star;
    let tol = 2.0 * (2.0 * eps_t / (1.0 - e).powi(2)) + 1e-9 * t_star;
    assert!(
        (t_accumulation - t_star).abs() <= tol,
        "accumulation {t_accumulation}, exact {t_star}"
    );
}

/// The five trigger kinds, each due at t = 1 on `x' = 1` from 0 (from mode
/// `start`, to mode `to`), as a JSON edge with `priority`.
fn trigger(kind: &str, to: &str, priority: i64) -> Value {
    let mut e = match kind {
        "crossing" => json!({"guard": "x - 1", "kind": "rising"}),
        "jump_set" => json!({"guard": "x - 1", "kind": "jump_set"}),
        "after" => json!({"after": "1"}),
        "every" => json!({"every": "1"}),
        "guarded_timer" => json!({"after": "1", "guard": "x - 0.5", "kind": "jump_set"}),
        _ => unreachable!(),
    };
    e["name"] = json!(kind);
    e["from"] = json!("start");
    e["to"] = json!(to);
    e["priority"] = json!(priority);
    e
}

#[test]
fn priorities_and_ties_decide_between_every_pair_of_trigger_kinds() {
    let kinds = ["crossing", "jump_set", "after", "every", "guarded_timer"];
    for a in kinds {
        for b in kinds {
            if a == b {
                continue;
            }
            // (priority of a, priority of b, the edge expected first).
            for (pa, pb, first) in [(2, 1, a), (1, 2, b), (1, 1, a)] {
                let doc = json!({
                    "model": "automaton",
                    "variables": [{"name": "x", "init": 0.0}],
                    "modes": [
                        {"name": "start", "flow": {"x": "1"}},
                        {"name": "A", "flow": {"x": "1"}},
                        {"name": "B", "flow": {"x": "1"}}
                    ],
                    "edges": [trigger(a, "A", pa), trigger(b, "B", pb)],
                    "initial_mode": "start",
                    "t_end": 2.0
                });
                let trace = run(Method::Dopri5, doc);
                assert!(!trace.events.is_empty(), "{a} vs {b}: no event");
                let e = &trace.events.get(0).unwrap();
                assert!(
                    (e.t - 1.0).abs() <= 4.0 * TIME_RESOLUTION,
                    "{a} (p{pa}) vs {b} (p{pb}): first event at {}",
                    e.t
                );
                assert_eq!(e.label, Some(first), "{a} (p{pa}) vs {b} (p{pb}), {a} listed first");
            }
        }
    }
}

#[test]
fn a_crossing_that_loses_its_instant_to_a_self_loop_fires_next() {
    // An `every` tick of higher priority and a crossing at the same instant,
    // both self-loops that leave x alone: the tick first, then the crossing,
    // at the same instant. Before: the crossing never fired.
    let doc = line(
        0.0,
        json!({}),
        json!([
            {"name": "tick", "from": "a", "to": "a", "every": "0.5", "priority": 2},
            {"name": "cross", "from": "a", "to": "a", "guard": "x - 1", "kind": "rising", "priority": 1}
        ]),
        1.2,
    );
    let trace = run(Method::Dopri5, doc);
    assert_eq!(labels(&trace), ["tick", "tick", "cross"]);
    assert_times(&times(&trace), &[0.5, 1.0, 1.0], 4.0);
    // The other way round: the crossing wins and re-enters the mode, which
    // restarts the period (the tick is due again at 1.5).
    let doc = line(
        0.0,
        json!({}),
        json!([
            {"name": "tick", "from": "a", "to": "a", "every": "0.5", "priority": 1},
            {"name": "cross", "from": "a", "to": "a", "guard": "x - 1", "kind": "rising", "priority": 2}
        ]),
        1.7,
    );
    let trace = run(Method::Dopri5, doc);
    assert_eq!(labels(&trace), ["tick", "cross", "tick"]);
    assert_times(&times(&trace), &[0.5, 1.0, 1.5], 4.0);
}

on_every_method!(an_event_is_located_at_the_zero_not_where_a_step_ends_in_the_band);
fn an_event_is_located_at_the_zero_not_where_a_step_ends_in_the_band(method: Method) {
    // Band 0.01 and steps of 0.2501: before, events at 1, 2.0004, 3.0008, …
    let mut doc = line(
        0.0,
        json!({}),
        json!([{"name": "c", "from": "a", "to": "a", "guard": "x - 1", "kind": "rising",
                "guard_atol": 0.01, "reset": {"x": "0"}}]),
        4.5,
    );
    doc["solver"] = json!({"h_max": 0.2501});
    let trace = run(method, doc);
    assert_times(&times(&trace), &[1.0, 2.0, 3.0, 4.0], 8.0);
}

#[test]
fn far_out_on_the_time_axis_events_are_neither_invented_nor_repeated() {
    for t0 in [1e6, 1e9, 1e12] {
        // sin(0.7 (t − t0)) rising: zero at t0 itself (on its surface, no
        // event), then at t0 + 2πk/0.7. Before, at 1e9: three identical
        // events at t0 + 2.2e-5, two at t0 + 8.98, then `chattering`.
        let doc = json!({
            "model": "automaton",
            "variables": [{"name": "y", "init": 0.0}],
            "parameters": {"t0": t0},
            "modes": [{"name": "a", "flow": {"y": "0"}}],
            "edges": [{"name": "s", "from": "a", "to": "a", "guard": "sin(0.7*(t - t0))", "kind": "rising"}],
            "initial_mode": "a",
            "t0": t0,
            "t_end": t0 + 50.0
        });
        for method in Method::ALL {
            let trace = run(method, doc.clone());
            assert!(
                matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })),
                "{:?}",
                trace.outcome
            );
            let want: Vec<f64> = (1..=5)
                .map(|k| t0 + 2.0 * std::f64::consts::PI * k as f64 / 0.7)
                .collect();
            assert_times(&times(&trace), &want, 4.0);
        }
        // A tick every 0.125 with a zero flow. Before, at 1e9: "step size
        // 1e-6 underflows the time axis" at t0.
        let doc = json!({
            "model": "automaton",
            "variables": [{"name": "y", "init": 0.0}],
            "modes": [{"name": "a", "flow": {"y": "0"}}],
            "edges": [{"name": "tick", "from": "a", "to": "a", "every": "0.125"}],
            "initial_mode": "a",
            "t0": t0,
            "t_end": t0 + 2.0
        });
        if t0 >= 1e12 {
            // 0.125 is below a thousand resolutions there (0.022): the file
            // is refused, naming the field.
            let e = parse(
                hybridsim_cli::registry(),
                Path::new("tick.json"),
                &serde_json::to_vec(&doc).unwrap(),
            )
            .unwrap_err();
            assert_eq!(e.field.as_deref(), Some("edges[0].every"));
            continue;
        }
        let trace = run(Method::Dopri5, doc);
        assert!(
            matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })),
            "{t0}: {:?}",
            trace.outcome
        );
        let want: Vec<f64> = (1..=16).map(|k| t0 + 0.125 * k as f64).collect();
        assert_times(&times(&trace), &want, 1.0);
    }
}

#[test]
fn a_guard_slot_left_unwritten_inside_a_step_stops_the_run() {
    // The model writes its guard only while x < 0.5: before, the stale value
    // of the last evaluation was read on, with no error.
    let model = Closures::new(1, |_, _, _, dy| dy[0] = 1.0).guards(
        vec![Guard::crossing("late", Direction::Rising)],
        |_, _, y, g| {
            if y[0] < 0.5 {
                g[0] = y[0] - 2.0;
            }
        },
    );
    let trace = simulate(&model, Problem::new(0, 0.0, &[0.0], 3.0), &options(1e-9, 1e-12)).unwrap();
    match &trace.outcome {
        Outcome::Error {
            error: SimError::GuardNotWritten { guard, t, .. },
            ..
        } => {
            assert_eq!(guard, "late");
            assert!(*t >= 0.5, "{t}");
        }
        other => panic!("{other:?}"),
    }
}

/// A ball whose reset leaves the height where the event found it (as an
/// FMU's does: `v := −r v` only), with a zero band narrower than what
/// location resolves at that speed and no guard enclosures (so steps are
/// sampled, as for an FMU): the guard starts each flight just past its band
/// on the side it leaves, and each later impact must still fire, though
/// the ball's short flights go up and come back between two samples.
/// Impacts at `t1 + 2 t1 (r + … + r^k)`, `t1 = √(2/g)`.
#[test]
fn a_crossing_left_past_its_band_by_the_reset_still_fires_when_it_comes_back() {
    use hybridsim::model::{Cause, HybridModel, ModelError, Transition};
    struct Ball {
        g: f64,
        r: f64,
    }
    impl HybridModel for Ball {
        type Mode = ();
        fn dim(&self) -> usize {
            2
        }
        fn flow(&self, _: &(), _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[1];
            dy[1] = -self.g;
        }
        fn guards(&self, _: &(), guards: &mut Vec<Guard>) {
            guards.push(Guard::crossing("h", Direction::Either));
        }
        fn eval_guards(&self, _: &(), _t: f64, y: &[f64], g: &mut [f64]) {
            g[0] = y[0];
        }
        fn jump(&self, _: &(), _: Cause<'_>, _t: f64, y: &mut [f64]) -> Result<Transition<()>, ModelError> {
            if y[0] <= 0.0 && y[1] < 0.0 {
                y[1] *= -self.r;
            }
            Ok(Transition::to(()))
        }
    }
    // The impacts accumulate at t1 (1 + r)/(1 − r) = 0.8385: the first
    // eight, up to 0.8384, are checked (the run goes on to t_end, where it
    // may stop on Zeno behaviour or chattering near the accumulation).
    let (g, r, t_end) = (9.81_f64, 0.3_f64, 1.5);
    let t1 = (2.0 / g).sqrt();
    let mut want = vec![t1];
    let mut flight = 2.0 * t1 * r;
    while want.len() < 8 {
        want.push(want[want.len() - 1] + flight);
        flight *= r;
    }
    for method in [Method::Dopri5, Method::Dop853] {
        let mut o = options(1e-10, 1e-14);
        o.step.method = method;
        let trace = simulate(&Ball { g, r }, Problem::new((), 0.0, &[1.0, 0.0], t_end), &o).unwrap();
        let got = times(&trace);
        assert!(
            got.len() >= want.len(),
            "{method:?}: impacts at {got:?}, expected {want:?} first"
        );
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).abs() < 1e-9, "{method:?}: impact at {a}, expected {b}");
        }
        // No impact is lost: the ball never falls through the floor.
        assert!(
            trace.y_final[0] > -1e-9,
            "{method:?}: the ball ends at h = {}",
            trace.y_final[0]
        );
    }
}

/// Ten harmonic oscillators `x_k'' = −ω_k² x_k`; the guard `x_0 − 0.5`
/// (rising) reads component 0 only, and says so when `listed`.
struct Oscillators {
    listed: bool,
}

impl hybridsim::HybridModel for Oscillators {
    type Mode = ();
    fn dim(&self) -> usize {
        20
    }
    fn flow(&self, _: &(), _: f64, y: &[f64], dy: &mut [f64]) {
        for k in 0..10 {
            let w = 1.0 + k as f64;
            dy[2 * k] = y[2 * k + 1];
            dy[2 * k + 1] = -w * w * y[2 * k];
        }
    }
    fn guards(&self, _: &(), guards: &mut Vec<Guard>) {
        guards.push(Guard::crossing("x0", Direction::Rising));
    }
    fn eval_guards(&self, _: &(), _: f64, y: &[f64], g: &mut [f64]) {
        g[0] = y[0] - 0.5;
    }
    fn eval_guards_interval(
        &self,
        _: &(),
        _: hybridsim::interval::Interval,
        y: &[hybridsim::interval::Interval],
        g: &mut [hybridsim::interval::Interval],
    ) -> bool {
        g[0] = y[0] - hybridsim::interval::Interval::point(0.5);
        true
    }
    fn guard_components(&self, _: &(), components: &mut Vec<usize>) -> bool {
        if self.listed {
            components.push(0);
        }
        self.listed
    }
    fn jump(
        &self,
        _: &(),
        _: hybridsim::Cause<'_>,
        _: f64,
        _: &mut [f64],
    ) -> Result<hybridsim::Transition<()>, hybridsim::ModelError> {
        Ok(hybridsim::Transition::to(()))
    }
}

#[test]
fn enclosing_only_the_components_guards_read_finds_the_same_events() {
    // x_0 = sin t crosses 0.5 rising at π/6 + 2πk.
    let mut y0 = vec![0.0; 20];
    for k in 0..10 {
        y0[2 * k + 1] = 1.0 + k as f64;
    }
    let o = options(1e-10, 1e-12);
    let run = |listed| simulate(&Oscillators { listed }, Problem::new((), 0.0, &y0, 40.0), &o).unwrap();
    let (some, all) = (run(true), run(false));
    let want: Vec<f64> = (0..7)
        .map(|k| std::f64::consts::FRAC_PI_6 + 2.0 * std::f64::consts::PI * k as f64)
        .collect();
    assert_times(&times(&some), &want, 4.0);
    assert_eq!(some.events.times(), all.events.times(), "the same events, bit for bit");
    assert_eq!(
        some.stats.guard_enclosures, all.stats.guard_enclosures,
        "the same search"
    );
    assert!(some.stats.guard_enclosures > 0, "the interval search ran");
}
