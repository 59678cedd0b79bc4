//! The expression language reads as mathematics (and Python) writes it:
//! a table of precedence and associativity cases, each evaluated by the
//! automaton's compiler and by Python on the same string (`^` written `**`),
//! and required to agree.

use hybridsim_models::automaton::expr::{Expr, Names, Slot};
use std::process::Command;

struct Vars;

impl Names for Vars {
    fn resolve(&self, name: &str) -> Option<Slot> {
        match name {
            "x" => Some(Slot::State(0)),
            "y" => Some(Slot::State(1)),
            "a" => Some(Slot::Const(1.5)),
            "b" => Some(Slot::Const(-0.75)),
            "t" => Some(Slot::Time),
            _ => None,
        }
    }
}

const X: f64 = 0.7;
const Y: f64 = -1.3;
const T: f64 = 2.25;

const CASES: &[&str] = &[
    "-2^2",
    "-x^2",
    "-(x)^2",
    "(-x)^2",
    "2^3^2",
    "x^y^2",
    "2^-1",
    "2^-x^2",
    "-2^-2",
    "- -x",
    "+x^2",
    "8-4-2",
    "8/4/2",
    "x-y-a",
    "x/y/a",
    "x - y + a",
    "x + y - a",
    "x * y / a",
    "x / y * a",
    "1 + 2*3^2",
    "2*-3",
    "x*-y^2",
    "-x*y",
    "-x^2*y",
    "a^2^0.5",
    "exp(-((x - a)/b)^2)",
    "exp(-t^2)",
    "-a*x^2 + b*x - 1",
    "sin(-x)^2",
    "-sin(x)^2",
    "2^(1/2)^2",
    "x^-2",
    "(x - y)^3 - -y^3",
    "1e-3*x^2",
    "-1.5e2^0.5",
];

/// Python's value of `text` with x, y, a, b, t bound.
fn python_values(cases: &[&str]) -> Vec<f64> {
    let mut program = String::from("from math import *\nx, y, a, b, t = ");
    program.push_str(&format!("{X:?}, {Y:?}, 1.5, -0.75, {T:?}\n"));
    for c in cases {
        let py = c.replace('^', "**").replace("ln(", "log(");
        program.push_str(&format!("print(repr(float({py})))\n"));
    }
    let out = Command::new("python3")
        .arg("-c")
        .arg(&program)
        .output()
        .expect("python3 is needed for this test (.ci/run installs it)");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| l.parse().unwrap())
        .collect()
}

#[test]
fn precedence_and_associativity_agree_with_python() {
    let want = python_values(CASES);
    for (c, w) in CASES.iter().zip(want) {
        let e = Expr::compile(c, &Vars).unwrap_or_else(|e| panic!("{c}: {e}"));
        let got = e.eval(T, &[X, Y]);
        // Same tree, same operations: equal up to the last bits of libm.
        assert!(
            (got - w).abs() <= 4.0 * f64::EPSILON * w.abs(),
            "{c}: hybridsim {got}, Python {w}"
        );
    }
}

#[test]
fn interval_values_enclose_point_values_on_the_same_table() {
    use hybridsim::interval::Interval;
    let mut stack = Vec::new();
    for c in CASES {
        let e = Expr::compile(c, &Vars).unwrap();
        let boxes = [Interval::new(X - 0.01, X + 0.01), Interval::new(Y - 0.01, Y + 0.01)];
        let enclosure = e.eval_interval(Interval::new(T - 0.01, T + 0.01), &boxes, &mut stack);
        for k in 0..=10 {
            let s = k as f64 / 10.0;
            let (x, y, t) = (X - 0.01 + 0.02 * s, Y + 0.01 - 0.02 * s, T - 0.01 + 0.02 * s);
            let v = e.eval(t.min(T + 0.01), &[x.min(X + 0.01), y.max(Y - 0.01)]);
            assert!(enclosure.contains(v), "{c}: {v} outside {enclosure:?}");
        }
    }
}

#[test]
fn the_postfix_evaluator_of_tables_agrees_with_exmex_on_every_function() {
    let functions = [
        "abs(y)",
        "signum(y)",
        "signum(x - x)",
        "sin(x)",
        "cos(x)",
        "tan(x)",
        "asin(x)",
        "acos(x)",
        "atan(y)",
        "sinh(y)",
        "cosh(y)",
        "tanh(y)",
        "asinh(y)",
        "acosh(a)",
        "atanh(x)",
        "floor(y)",
        "round(y)",
        "ceil(y)",
        "trunc(y)",
        "fract(y)",
        "exp(y)",
        "sqrt(a)",
        "cbrt(y)",
        "ln(a)",
        "log(a)",
        "log2(a)",
        "log10(a)",
        "atan2(x, y)",
        "min(x, y)",
        "max(x, y)",
        "PI * x",
        "E^x",
        "TAU + t",
        "π - τ",
    ];
    for c in CASES.iter().chain(&functions) {
        let e = Expr::compile(c, &Vars).unwrap();
        for (t, x, y) in [(T, X, Y), (0.5, -0.3, 2.5), (-1.0, 0.9, -0.2)] {
            let a = e.eval_exmex(t, &[x, y]);
            for (b, by) in [
                (e.eval_postfix(t, &[x, y]), "postfix"),
                (e.eval(t, &[x, y]), "bytecode"),
            ] {
                assert!(
                    a.to_bits() == b.to_bits()
                        || (a - b).abs() <= 4.0 * f64::EPSILON * a.abs()
                        || (a.is_nan() && b.is_nan()),
                    "{c} at t = {t}, x = {x}, y = {y}: exmex {a}, {by} {b}"
                );
            }
            assert!(e.is_compiled(), "{c} is compiled to bytecode");
        }
    }
}

mod bytecode_against_exmex {
    //! The bytecode and exmex evaluate random expressions and their
    //! symbolic derivatives to the same values: two independent
    //! evaluators of one parse.
    use super::Vars;
    use hybridsim_models::automaton::expr::Expr;
    use proptest::prelude::*;

    pub(super) fn expression() -> impl Strategy<Value = String> {
        let leaf = prop_oneof![
            Just("x".to_string()),
            Just("y".to_string()),
            Just("a".to_string()),
            Just("b".to_string()),
            Just("t".to_string()),
            (-20i32..20).prop_map(|k| format!("{}", k as f64 / 4.0)),
        ];
        leaf.prop_recursive(5, 40, 3, |inner| {
            prop_oneof![
                (
                    inner.clone(),
                    inner.clone(),
                    prop::sample::select(vec!["+", "-", "*", "/"])
                )
                    .prop_map(|(l, r, op)| format!("({l}) {op} ({r})")),
                (inner.clone(), 0u32..4).prop_map(|(l, k)| format!("({l})^{k}")),
                inner.clone().prop_map(|l| format!("-({l})")),
                (
                    inner.clone(),
                    prop::sample::select(vec!["sin", "cos", "atan", "tanh", "abs"])
                )
                    .prop_map(|(l, f)| format!("{f}({l})")),
                inner.clone().prop_map(|l| format!("exp(-({l})^2)")),
                inner.clone().prop_map(|l| format!("sqrt(abs({l}))")),
                (inner.clone(), inner, prop::sample::select(vec!["min", "max", "atan2"]))
                    .prop_map(|(l, r, f)| format!("{f}({l}, {r})")),
            ]
        })
    }

    fn agree(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 400,
            rng_seed: proptest::test_runner::RngSeed::Fixed(20_261_224),
            ..ProptestConfig::default()
        })]

        #[test]
        fn values_and_derivatives_agree(text in expression(), x in -3.0f64..3.0, y in -3.0f64..3.0, t in -2.0f64..2.0) {
            let e = Expr::compile(&text, &Vars).unwrap();
            prop_assert!(e.is_compiled());
            let (a, b) = (e.eval_exmex(t, &[x, y]), e.eval(t, &[x, y]));
            prop_assert!(agree(a, b), "{text} at ({t}, {x}, {y}): exmex {a}, bytecode {b}");
            for component in 0..2 {
                // exmex refuses some operators (abs, min, max): then there
                // is nothing to compare.
                if let Ok(Some(d)) = e.partial(component) {
                    let (a, b) = (d.eval_exmex(t, &[x, y]), d.eval(t, &[x, y]));
                    prop_assert!(agree(a, b), "d({text})/d#{component} at ({t}, {x}, {y}): exmex {a}, bytecode {b}");
                }
            }
        }
    }

    #[test]
    fn a_call_inside_the_second_argument_of_another_is_read() {
        // exmex's parser rejects this text; the bytecode evaluates it.
        let e = Expr::compile("min(x, min(x, y) + x)", &Vars).unwrap();
        let (x, y) = (0.5, -2.0);
        assert_eq!(e.eval(0.0, &[x, y]), x.min(x.min(y) + x));
    }

    #[test]
    fn expressions_nested_deeper_than_the_closure_trees_agree_too() {
        // 200 levels: run as register instructions, not recursive closures.
        let mut text = "x".to_string();
        for k in 0..200 {
            text = format!("{}*y + ({text})", k % 7);
        }
        let e = Expr::compile(&text, &Vars).unwrap();
        let (t, x, y) = (0.3, 0.7, -0.45);
        let (a, b) = (e.eval_exmex(t, &[x, y]), e.eval(t, &[x, y]));
        assert!(agree(a, b), "exmex {a}, bytecode {b}");
    }

    #[test]
    fn derivatives_of_smooth_flows_are_compiled() {
        for text in [
            "x^2 * y",
            "-a * x + b * y",
            "sin(x) * exp(-y)",
            "x / (1 + y^2)",
            "atan(x * t)",
        ] {
            let e = Expr::compile(text, &Vars).unwrap();
            for component in 0..2 {
                let Some(d) = e.partial(component).unwrap() else {
                    continue; // it does not read that component
                };
                assert!(d.is_compiled(), "d({text})/d#{component} is evaluated by exmex");
            }
        }
    }
}

mod shared_flows {
    //! A mode's flows evaluated together, their common subexpressions
    //! computed once, give bit for bit the values of each flow evaluated
    //! alone: random flows built from a few random pieces, so that pieces
    //! recur within and across flows.
    use super::bytecode_against_exmex::expression;
    use super::Vars;
    use hybridsim_models::automaton::expr::Expr;
    use hybridsim_models::automaton::shared::SharedFlows;
    use proptest::prelude::*;

    fn flows() -> impl Strategy<Value = Vec<String>> {
        prop::collection::vec(expression(), 1..4).prop_flat_map(|pieces| {
            let n = pieces.len();
            let term = (0..n, prop::sample::select(vec!["+", "*", "-"]), 0..n).prop_map(move |(i, op, j)| (i, op, j));
            let pieces = pieces.clone();
            prop::collection::vec(prop::collection::vec(term, 1..4), 2).prop_map(move |flows| {
                flows
                    .into_iter()
                    .map(|terms| {
                        terms
                            .into_iter()
                            .map(|(i, op, j)| format!("(({}) {op} sin({}))", pieces[i], pieces[j]))
                            .collect::<Vec<_>>()
                            .join(" + ")
                    })
                    .collect()
            })
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 300,
            rng_seed: proptest::test_runner::RngSeed::Fixed(20_261_224),
            ..ProptestConfig::default()
        })]

        #[test]
        fn shared_values_change_no_bit(texts in flows(), x in -3.0f64..3.0, y in -3.0f64..3.0, t in -2.0f64..2.0) {
            let flows: Vec<Expr> = texts.iter().map(|s| Expr::compile(s, &Vars).unwrap()).collect();
            let Some(shared) = SharedFlows::build(&flows, 2) else {
                // Only flows whose repeated pieces are constants share nothing.
                return Ok(());
            };
            prop_assert!(shared.shared_values() >= 1);
            let mut dy = [0.0; 2];
            shared.eval(t, &[x, y], &mut dy);
            for (k, flow) in flows.iter().enumerate() {
                let alone = flow.eval(t, &[x, y]);
                prop_assert!(
                    dy[k].to_bits() == alone.to_bits() || (dy[k].is_nan() && alone.is_nan()),
                    "{} at ({t}, {x}, {y}): shared {}, alone {alone}", texts[k], dy[k]
                );
            }
        }
    }
}
