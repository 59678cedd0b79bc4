//! A differential test that hunts for missed and invented events: random
//! automata (fixed seeds) whose flows have closed forms and whose guards are
//! random polynomials and trigonometric expressions in `t` and the state.
//! Every crossing of each guard along the closed form is found by dense
//! brute-force sampling plus bisection, and the engine must report the same
//! events (each within a tolerance of its time, none extra, none missing),
//! on every method, from t0 = 0 and from t0 = 1e9.
//!
//! The edges are self-loops without resets, so the state follows its closed
//! form through every jump, and every guard keeps watching. A crossing whose
//! guard only grazes the band (an extremum within `AMBIGUOUS` of zero, or a
//! slope below `MIN_SLOPE` at the zero, where the integration error could
//! decide either way) makes its guard ambiguous: such guards are drawn
//! again, and their number is reported.

use crate::common;

use common::SplitMix;
use hybridsim::options::Method;
use hybridsim::{simulate, Outcome, Problem, Stop};
use hybridsim_models::automaton::Automaton;
use serde_json::{json, Value};
use std::path::Path;

/// Horizon of each run (in `s = t − t0`).
const T: f64 = 12.0;
/// Brute-force samples per unit of time.
const SAMPLES_PER_UNIT: f64 = 4000.0;
/// A guard whose extremum lies this close to zero, or whose slope at a
/// zero is below `MIN_SLOPE`, is ambiguous and drawn again.
const AMBIGUOUS: f64 = 1e-5;
const MIN_SLOPE: f64 = 1e-2;
/// Two zeros of one guard closer than this are ambiguous too.
const MIN_GAP: f64 = 1e-3;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Family {
    Constant,
    Linear,
    Exponential,
    Harmonic,
}

const FAMILIES: [Family; 4] = [Family::Constant, Family::Linear, Family::Exponential, Family::Harmonic];

/// The flow of `x, y` and its closed form.
#[derive(Clone, Debug)]
struct Flow {
    family: Family,
    p: [f64; 3],
    x0: f64,
    y0: f64,
}

impl Flow {
    fn draw(family: Family, r: &mut SplitMix) -> Flow {
        let p = match family {
            // Rates of zero included: nothing but the guards limits the steps.
            Family::Constant => [
                r.uniform(-1.0, 1.0) * (r.uniform(0.0, 1.0) > 0.3) as u8 as f64,
                r.uniform(-1.0, 1.0),
                0.0,
            ],
            Family::Linear => [r.uniform(-0.3, 0.3), r.uniform(-1.0, 1.0), r.uniform(-1.0, 1.0)],
            Family::Exponential => [r.uniform(0.05, 0.5), r.uniform(0.0, 0.15), 0.0],
            Family::Harmonic => [r.uniform(0.3, 2.0), 0.0, 0.0],
        };
        Flow {
            family,
            p,
            x0: r.uniform(-1.0, 1.0),
            y0: r.uniform(-1.0, 1.0),
        }
    }

    /// The flow's expressions, in `s = t − t0`.
    fn text(&self) -> (String, String) {
        let [a, b, c] = self.p;
        match self.family {
            Family::Constant => (format!("{a:?}"), format!("{b:?}")),
            Family::Linear => (format!("{a:?}*(t - t0) + ({b:?})"), format!("{c:?}")),
            Family::Exponential => (format!("({:?})*x", -a), format!("{b:?}*y")),
            Family::Harmonic => (format!("{a:?}*y"), format!("({:?})*x", -a)),
        }
    }

    /// `(x, y)` at `s`.
    fn at(&self, s: f64) -> (f64, f64) {
        let [a, b, c] = self.p;
        match self.family {
            Family::Constant => (self.x0 + a * s, self.y0 + b * s),
            Family::Linear => (self.x0 + b * s + 0.5 * a * s * s, self.y0 + c * s),
            Family::Exponential => (self.x0 * (-a * s).exp(), self.y0 * (b * s).exp()),
            Family::Harmonic => {
                let (sn, cs) = (a * s).sin_cos();
                (self.x0 * cs + self.y0 * sn, -self.x0 * sn + self.y0 * cs)
            }
        }
    }
}

/// A guard: a quadratic polynomial in `(s, x, y)`, or a sinusoid in `s` or
/// in `x` plus a linear part.
#[derive(Clone, Debug)]
enum GuardSpec {
    Poly([f64; 10]),
    TrigTime {
        amp: f64,
        w: f64,
        phase: f64,
        lin: [f64; 3],
    },
    TrigState {
        amp: f64,
        w: f64,
        lin: [f64; 3],
    },
}

const MONOMIALS: [(u32, u32, u32); 10] = [
    (0, 0, 0),
    (1, 0, 0),
    (0, 1, 0),
    (0, 0, 1),
    (2, 0, 0),
    (0, 2, 0),
    (0, 0, 2),
    (1, 1, 0),
    (1, 0, 1),
    (0, 1, 1),
];

impl GuardSpec {
    fn draw(r: &mut SplitMix) -> GuardSpec {
        match (r.uniform(0.0, 3.0)) as u32 {
            0 => {
                let mut c = [0.0; 10];
                for (k, ck) in c.iter_mut().enumerate() {
                    // Sparse: about half the monomials, the s terms small so
                    // that the guard keeps changing sign on the horizon.
                    if k == 0 || r.uniform(0.0, 1.0) < 0.5 {
                        let scale = match MONOMIALS[k].0 {
                            0 => 1.0,
                            1 => 0.3,
                            _ => 0.03,
                        };
                        *ck = r.uniform(-1.0, 1.0) * scale;
                    }
                }
                GuardSpec::Poly(c)
            }
            1 => GuardSpec::TrigTime {
                amp: r.uniform(0.2, 1.0),
                w: r.uniform(0.5, 6.0),
                phase: r.uniform(0.0, std::f64::consts::TAU),
                lin: [r.uniform(-0.3, 0.3), r.uniform(-0.5, 0.5), r.uniform(-0.5, 0.5)],
            },
            _ => GuardSpec::TrigState {
                amp: r.uniform(0.2, 1.0),
                w: r.uniform(1.0, 8.0),
                lin: [r.uniform(-0.5, 0.5), r.uniform(-0.5, 0.5), r.uniform(-0.5, 0.5)],
            },
        }
    }

    /// The expression, every product parenthesized (so that it reads the
    /// same under any precedence of unary minus).
    fn text(&self) -> String {
        let var = ["(t - t0)", "x", "y"];
        match self {
            GuardSpec::Poly(c) => {
                let mut terms = Vec::new();
                for (k, &(i, j, l)) in MONOMIALS.iter().enumerate() {
                    if c[k] == 0.0 && k != 0 {
                        continue;
                    }
                    let mut t = format!("({:?})", c[k]);
                    for (v, e) in [(0, i), (1, j), (2, l)] {
                        for _ in 0..e {
                            t.push_str(&format!("*{}", var[v]));
                        }
                    }
                    terms.push(t);
                }
                terms.join(" + ")
            }
            GuardSpec::TrigTime { amp, w, phase, lin } => format!(
                "({amp:?})*sin(({w:?})*(t - t0) + ({phase:?})) + ({:?}) + ({:?})*x + ({:?})*y",
                lin[0], lin[1], lin[2]
            ),
            GuardSpec::TrigState { amp, w, lin } => format!(
                "({amp:?})*cos(({w:?})*x) + ({:?}) + ({:?})*y + ({:?})*(t - t0)",
                lin[0], lin[1], lin[2]
            ),
        }
    }

    fn eval(&self, s: f64, x: f64, y: f64) -> f64 {
        match self {
            GuardSpec::Poly(c) => MONOMIALS
                .iter()
                .zip(c)
                .map(|(&(i, j, l), ck)| ck * s.powi(i as i32) * x.powi(j as i32) * y.powi(l as i32))
                .sum(),
            GuardSpec::TrigTime { amp, w, phase, lin } => {
                amp * (w * s + phase).sin() + lin[0] + lin[1] * x + lin[2] * y
            }
            GuardSpec::TrigState { amp, w, lin } => amp * (w * x).cos() + lin[0] + lin[1] * y + lin[2] * s,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Dir {
    Rising,
    Falling,
    Either,
}

impl Dir {
    fn name(self) -> &'static str {
        match self {
            Dir::Rising => "rising",
            Dir::Falling => "falling",
            Dir::Either => "either",
        }
    }

    fn fires(self, from_low: bool) -> bool {
        match self {
            Dir::Rising => from_low,
            Dir::Falling => !from_low,
            Dir::Either => true,
        }
    }
}

/// The crossings of `g` along `flow` on `(0, T]` as the engine defines them
/// (a side changes when `g` leaves the band `±atol` on the other side; an
/// event is that change in the guard's direction, at the zero before it),
/// or `None` if the guard is ambiguous.
fn reference_crossings(flow: &Flow, g: &GuardSpec, dir: Dir, atol: f64) -> Option<Vec<f64>> {
    let n = (T * SAMPLES_PER_UNIT) as usize;
    let at = |s: f64| {
        let (x, y) = flow.at(s);
        g.eval(s, x, y)
    };
    let g0 = at(0.0);
    if g0.abs() < AMBIGUOUS {
        return None;
    }
    let mut low = g0 < 0.0;
    let mut events = Vec::new();
    let mut zeros: Vec<f64> = Vec::new();
    let (mut s_prev, mut g_prev) = (0.0, g0);
    let mut g_prev2 = f64::NAN;
    for k in 1..=n {
        let s = T * k as f64 / n as f64;
        let gk = at(s);
        if !gk.is_finite() || gk.abs() > 1e6 {
            return None;
        }
        // An extremum between the last three samples close to zero: ambiguous.
        if g_prev2.is_finite() && (g_prev - g_prev2) * (gk - g_prev) <= 0.0 && g_prev.abs() < AMBIGUOUS {
            return None;
        }
        if (g_prev < 0.0) != (gk < 0.0) {
            // Bisection on the closed form.
            let (mut a, mut b) = (s_prev, s);
            for _ in 0..100 {
                let m = 0.5 * (a + b);
                if (at(m) < 0.0) == (g_prev < 0.0) {
                    a = m;
                } else {
                    b = m;
                }
            }
            let z = 0.5 * (a + b);
            let slope = (at(z + 1e-7) - at(z - 1e-7)) / 2e-7;
            if slope.abs() < MIN_SLOPE || zeros.last().is_some_and(|&p| z - p < MIN_GAP) {
                return None;
            }
            zeros.push(z);
        }
        let beyond = if low { gk > atol } else { gk < -atol };
        if beyond {
            if dir.fires(low) {
                events.push(*zeros.last()?);
            }
            low = !low;
        }
        g_prev2 = g_prev;
        (s_prev, g_prev) = (s, gk);
    }
    // A guard that ends near zero is ambiguous at the horizon.
    if g_prev.abs() < AMBIGUOUS || zeros.last().is_some_and(|&z| T - z < MIN_GAP) {
        return None;
    }
    Some(events)
}

struct Case {
    family: Family,
    doc: Value,
    /// (guard name, time in s).
    want: Vec<(String, f64)>,
}

/// The automaton of seed `seed` with its reference events, and the number
/// of ambiguous guards drawn again on the way.
fn case(seed: u64, t0: f64, redrawn: &mut usize) -> Case {
    let mut r = SplitMix(seed);
    let family = FAMILIES[(seed % 4) as usize];
    let flow = Flow::draw(family, &mut r);
    let n_guards = 1 + (r.uniform(0.0, 3.0) as usize);
    let atol = 1e-9;
    let mut edges = Vec::new();
    let mut want = Vec::new();
    for k in 0..n_guards {
        let (g, dir, crossings) = loop {
            let g = GuardSpec::draw(&mut r);
            let dir = [Dir::Rising, Dir::Falling, Dir::Either][r.uniform(0.0, 3.0) as usize % 3];
            match reference_crossings(&flow, &g, dir, atol) {
                Some(c) => break (g, dir, c),
                None => *redrawn += 1,
            }
        };
        let name = format!("g{k}");
        edges.push(json!({"name": name, "from": "a", "to": "a", "guard": g.text(), "kind": dir.name()}));
        want.extend(crossings.into_iter().map(|s| (name.clone(), s)));
    }
    want.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    let (fx, fy) = flow.text();
    let doc = json!({
        "model": "automaton",
        "variables": [{"name": "x", "init": flow.x0}, {"name": "y", "init": flow.y0}],
        "parameters": {"t0": t0},
        "modes": [{"name": "a", "flow": {"x": fx, "y": fy}}],
        "edges": edges,
        "initial_mode": "a",
        "t0": t0,
        "t_end": t0 + T,
        "solver": {"rtol": 1e-10, "atol": 1e-12},
        "events": {"guard_atol": atol, "max_jumps": 100000}
    });
    Case { family, doc, want }
}

/// Runs `cases` automata from `t0` on every method; returns the events
/// checked per family.
fn hunt(cases: u64, t0: f64, seed0: u64) -> [usize; 4] {
    let mut checked = [0usize; 4];
    let mut redrawn = 0;
    let mut failures = Vec::new();
    for seed in seed0..seed0 + cases {
        let c = case(seed, t0, &mut redrawn);
        let s = hybridsim_io::scenario::parse_typed(
            &hybridsim_models::automaton::scenario::AutomatonEntry,
            Path::new("differential.json"),
            &serde_json::to_vec(&c.doc).unwrap(),
            &[],
        )
        .unwrap_or_else(|e| panic!("seed {seed}: {e:?}\n{}", c.doc));
        let a: &Automaton = &s.model;
        for method in Method::ALL {
            let mut o = s.options.clone();
            o.step.method = method;
            let trace = simulate(a, Problem::new(a.mode0(t0), t0, &a.init, t0 + T), &o).unwrap();
            let got: Vec<(String, f64)> = trace
                .events
                .iter()
                .map(|e| (e.label.unwrap_or_default().to_string(), e.t - t0))
                .collect();
            // The global error of the flow (≤ 1e-8 here) over the guard's
            // slope (≥ 1e-2), and the resolution at t0.
            let tol = 1e-6 + 4.0 * hybridsim::root::TIME_RESOLUTION * (t0 + T);
            let ok = matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. }))
                && got.len() == c.want.len()
                && sorted(&got)
                    .iter()
                    .zip(&c.want)
                    .all(|(g, w)| g.0 == w.0 && (g.1 - w.1).abs() <= tol);
            if !ok {
                failures.push(format!(
                    "seed {seed} ({:?}, {method:?}, t0 = {t0}): {:?}\n  engine    {:?}\n  reference {:?}\n  {}",
                    c.family,
                    trace.outcome,
                    sorted(&got),
                    c.want,
                    c.doc
                ));
            } else {
                checked[c.family as usize] += c.want.len();
            }
        }
    }
    eprintln!(
        "t0 = {t0}: {cases} automata × {} methods; events checked per family (constant, linear, exponential, harmonic): {checked:?}; ambiguous guards drawn again: {redrawn}",
        Method::ALL.len()
    );
    assert!(
        failures.is_empty(),
        "{} runs disagree:\n{}",
        failures.len(),
        failures.join("\n")
    );
    checked
}

fn sorted(events: &[(String, f64)]) -> Vec<(String, f64)> {
    let mut v = events.to_vec();
    v.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    v
}

#[test]
fn random_automata_report_every_crossing_of_their_closed_forms_from_t0_0() {
    let checked = hunt(240, 0.0, 1);
    assert!(checked.iter().all(|&n| n > 50), "{checked:?}");
}

#[test]
fn random_automata_report_every_crossing_of_their_closed_forms_from_t0_1e9() {
    let checked = hunt(80, 1e9, 10_001);
    assert!(checked.iter().all(|&n| n > 10), "{checked:?}");
}
