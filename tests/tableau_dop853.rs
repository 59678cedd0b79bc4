//! The DOP853 tableau against the Runge–Kutta order conditions, tree by
//! tree: all 200 rooted trees of order ≤ 8 for the solution, ≤ 7 for the
//! continuous extension at several θ, ≤ 5 and ≤ 3 for the two error
//! estimates; and some order-9 tree fails (the order is 8, not more).

use hybridsim::tableau::dop853::{A, B, C, D, E3, E5, STAGES, STAGES_DENSE};

/// A rooted tree by its order and its children (indices into the list).
struct Tree {
    order: usize,
    children: Vec<usize>,
}

/// All rooted trees of order ≤ `max`, lower orders first (each tree's
/// children are non-increasing indices, so each tree appears once).
fn trees(max: usize) -> Vec<Tree> {
    let mut all = vec![Tree {
        order: 1,
        children: vec![],
    }];
    for n in 2..=max {
        let known = all.len();
        let mut forests = Vec::new();
        forests_of(&all, n - 1, known - 1, &mut Vec::new(), &mut forests);
        all.extend(forests.into_iter().map(|children| Tree { order: n, children }));
    }
    all
}

/// Multisets of trees (indices ≤ `max_idx`, non-increasing) of total order `m`.
fn forests_of(all: &[Tree], m: usize, max_idx: usize, prefix: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
    if m == 0 {
        out.push(prefix.clone());
        return;
    }
    for idx in (0..=max_idx).rev() {
        if all[idx].order <= m {
            prefix.push(idx);
            forests_of(all, m - all[idx].order, idx, prefix, out);
            prefix.pop();
        }
    }
}

/// `γ(t)` and the stage vector `Φ_i(t)` (the elementary weight without
/// the outer `b`), over the first `n` stages.
fn weights(all: &[Tree], n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut gamma = Vec::new();
    let mut phi: Vec<Vec<f64>> = Vec::new();
    for t in all {
        let mut g = t.order as f64;
        let mut v = vec![1.0; n];
        for &c in &t.children {
            g *= gamma[c];
            for i in 0..n {
                let a_phi: f64 = (0..n).map(|j| A[i][j] * phi[c][j]).sum();
                v[i] *= a_phi;
            }
        }
        gamma.push(g);
        phi.push(v);
    }
    (gamma, phi)
}

fn dot(w: &[f64], v: &[f64]) -> f64 {
    w.iter().zip(v).map(|(a, b)| a * b).sum()
}

/// The residuals `|Σ w_i Φ_i(t) − target(t)|` are all below `tol` for
/// trees of order ≤ `order`.
fn check(all: &[Tree], phi: &[Vec<f64>], w: &[f64], order: usize, target: impl Fn(usize) -> f64, tol: f64, what: &str) {
    for (k, t) in all.iter().enumerate().filter(|(_, t)| t.order <= order) {
        let r = dot(w, &phi[k][..w.len()]) - target(k);
        assert!(r.abs() < tol, "{what}: tree {k} of order {} misses by {r:e}", t.order);
    }
}

#[test]
fn there_are_200_trees_of_order_at_most_8() {
    let counts: Vec<usize> = (1..=8)
        .map(|n| trees(8).iter().filter(|t| t.order == n).count())
        .collect();
    assert_eq!(counts, [1, 1, 2, 4, 9, 20, 48, 115]);
}

#[test]
fn rows_sum_to_nodes_and_the_last_step_stage_is_the_solution() {
    for s in 0..STAGES_DENSE {
        let sum: f64 = A[s].iter().sum();
        assert!((sum - C[s]).abs() < 1e-13, "row {s}: {sum} vs {}", C[s]);
        assert!(A[s][s..].iter().all(|&a| a == 0.0), "row {s} is not strictly lower");
    }
    assert_eq!(&A[STAGES - 1][..12], &B[..]);
    assert_eq!(C[STAGES - 1], 1.0);
}

#[test]
fn the_solution_has_order_8_exactly() {
    let all = trees(9);
    let (gamma, phi) = weights(&all, 12);
    check(&all, &phi, &B, 8, |k| 1.0 / gamma[k], 1e-12, "b");
    let worst_9 = all
        .iter()
        .enumerate()
        .filter(|(_, t)| t.order == 9)
        .map(|(k, _)| (dot(&B, &phi[k]) - 1.0 / gamma[k]).abs())
        .fold(0.0, f64::max);
    assert!(worst_9 > 1e-7, "all order-9 conditions hold to {worst_9:e}?");
}

#[test]
fn the_error_estimates_vanish_to_their_orders() {
    let all = trees(5);
    let (_, phi) = weights(&all, 12);
    check(&all, &phi, &E5, 5, |_| 0.0, 1e-12, "e5");
    check(&all, &phi, &E3, 3, |_| 0.0, 1e-12, "e3");
}

/// The stage weights of the continuous extension at θ:
/// `y(θ) = y0 + h·Σ_s b_s(θ) k_s` from `F0 = Δy`, `F1 = h k0 − Δy`,
/// `F2 = 2Δy − h(k12 + k0)`, `F3.. = h·D k`, and the alternating factors.
fn dense_weights(theta: f64) -> Vec<f64> {
    let n = STAGES_DENSE;
    let dy: Vec<f64> = (0..n).map(|s| if s < 12 { B[s] } else { 0.0 }).collect();
    let unit = |j: usize| -> Vec<f64> { (0..n).map(|s| if s == j { 1.0 } else { 0.0 }).collect() };
    let f: Vec<Vec<f64>> = vec![
        dy.clone(),
        (0..n).map(|s| unit(0)[s] - dy[s]).collect(),
        (0..n).map(|s| 2.0 * dy[s] - unit(12)[s] - unit(0)[s]).collect(),
        D[0].to_vec(),
        D[1].to_vec(),
        D[2].to_vec(),
        D[3].to_vec(),
    ];
    // y = y0 + θ(F0 + θ'(F1 + θ(F2 + θ'(F3 + θ(F4 + θ'(F5 + θ F6)))))).
    let t1 = 1.0 - theta;
    let factors = [theta, t1, theta, t1, theta, t1, theta];
    let mut m = 1.0;
    let mut w = vec![0.0; n];
    for (r, fr) in f.iter().enumerate() {
        m *= factors[r];
        for s in 0..n {
            w[s] += m * fr[s];
        }
    }
    w
}

#[test]
fn the_continuous_extension_has_order_7() {
    let all = trees(7);
    let (gamma, phi) = weights(&all, STAGES_DENSE);
    for theta in [0.1, 0.3, 0.5, 0.77, 1.0] {
        let w = dense_weights(theta);
        let target = |k: usize| theta.powi(all[k].order as i32) / gamma[k];
        check(&all, &phi, &w, 7, target, 1e-11, &format!("dense at θ = {theta}"));
    }
}
