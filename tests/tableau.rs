//! Invariants of the Dormand–Prince tableau.
#![allow(clippy::needless_range_loop)] // index loops mirror the formulas

use hybridsim::tableau::{A, B, B_HAT, C, D, E, STAGES};

const EXACT: f64 = 1e-14;

fn row_sum(s: usize) -> f64 {
    A[s].iter().sum()
}

/// `(A·v)_i`.
fn a_times(v: &[f64; STAGES]) -> [f64; STAGES] {
    std::array::from_fn(|i| (0..STAGES).map(|j| A[i][j] * v[j]).sum())
}

fn dot(w: &[f64; STAGES], v: &[f64; STAGES]) -> f64 {
    w.iter().zip(v).map(|(a, b)| a * b).sum()
}

fn pow(p: i32) -> [f64; STAGES] {
    std::array::from_fn(|i| C[i].powi(p))
}

fn mul(a: &[f64; STAGES], b: &[f64; STAGES]) -> [f64; STAGES] {
    std::array::from_fn(|i| a[i] * b[i])
}

#[test]
fn rows_sum_to_nodes() {
    for s in 0..STAGES {
        assert!(
            (row_sum(s) - C[s]).abs() < EXACT,
            "row {s}: {} vs c = {}",
            row_sum(s),
            C[s]
        );
    }
}

#[test]
fn matrix_is_strictly_lower_triangular() {
    for (s, row) in A.iter().enumerate() {
        assert!(row[s..].iter().all(|&a| a == 0.0), "row {s}");
    }
}

#[test]
fn last_stage_is_the_solution_fsal() {
    assert_eq!(A[STAGES - 1], B);
    assert_eq!(B[STAGES - 1], 0.0);
}

#[test]
fn error_weights_are_b_minus_b_hat() {
    for s in 0..STAGES {
        assert!((E[s] - (B[s] - B_HAT[s])).abs() < EXACT, "stage {s}");
    }
}

/// The 17 order conditions of the trees up to order 5: (weights·Φ(tree), 1/γ(tree)).
fn order_conditions(w: &[f64; STAGES]) -> Vec<(&'static str, f64, f64)> {
    let one = [1.0; STAGES];
    let c = pow(1);
    let c2 = pow(2);
    let c3 = pow(3);
    let ac = a_times(&c);
    let ac2 = a_times(&c2);
    let aac = a_times(&ac);
    vec![
        ("b·1", dot(w, &one), 1.0),
        ("b·c", dot(w, &c), 1.0 / 2.0),
        ("b·c²", dot(w, &c2), 1.0 / 3.0),
        ("b·Ac", dot(w, &ac), 1.0 / 6.0),
        ("b·c³", dot(w, &c3), 1.0 / 4.0),
        ("b·(c∘Ac)", dot(w, &mul(&c, &ac)), 1.0 / 8.0),
        ("b·Ac²", dot(w, &ac2), 1.0 / 12.0),
        ("b·AAc", dot(w, &aac), 1.0 / 24.0),
        ("b·c⁴", dot(w, &pow(4)), 1.0 / 5.0),
        ("b·(c²∘Ac)", dot(w, &mul(&c2, &ac)), 1.0 / 10.0),
        ("b·(Ac)²", dot(w, &mul(&ac, &ac)), 1.0 / 20.0),
        ("b·(c∘Ac²)", dot(w, &mul(&c, &ac2)), 1.0 / 15.0),
        ("b·(c∘AAc)", dot(w, &mul(&c, &aac)), 1.0 / 30.0),
        ("b·Ac³", dot(w, &a_times(&c3)), 1.0 / 20.0),
        ("b·A(c∘Ac)", dot(w, &a_times(&mul(&c, &ac))), 1.0 / 40.0),
        ("b·AAc²", dot(w, &a_times(&ac2)), 1.0 / 60.0),
        ("b·AAAc", dot(w, &a_times(&aac)), 1.0 / 120.0),
    ]
}

#[test]
fn solution_weights_satisfy_all_order_conditions_up_to_5() {
    for (name, got, want) in order_conditions(&B) {
        assert!((got - want).abs() < EXACT, "{name}: {got} vs {want}");
    }
}

#[test]
fn embedded_weights_have_order_4_but_not_5() {
    let conditions = order_conditions(&B_HAT);
    for (name, got, want) in &conditions[..8] {
        assert!((got - want).abs() < EXACT, "{name}: {got} vs {want}");
    }
    let worst = conditions[8..]
        .iter()
        .map(|(_, g, w)| (g - w).abs())
        .fold(0.0, f64::max);
    assert!(worst > 1e-6, "the embedded method should not be of order 5");
}

#[test]
fn dense_weights_sum_to_zero() {
    // y(θ) = y0 + θ(...) makes D enter with a factor θ²(1−θ)², so D only
    // has to be consistent: Σ d_s = 0 keeps the interpolant exact for y' = const.
    let sum: f64 = D.iter().sum();
    assert!(sum.abs() < 1e-12, "Σd = {sum}");
}
