//! The root finder of event location: narrows a bracket of one guard's
//! change of side on a step's interpolant.
//!
//! Contract (after SUNDIALS' `cvRcheck3`, whose `trout` is the endpoint of
//! the final bracketing interval, of size at most `ttol`):
//! - input: `probe(t)`, which evaluates the guard on the interpolant at `t`
//!   and says on which side it is; a bracket `near < far` with `near` on the
//!   old side and `far` on the target side; a width `tol > 0`; an iteration
//!   limit for the secant phase;
//! - output: a final bracket `[near, far]` of width at most `tol` (or no
//!   wider than two adjacent floats) with `near` on the old side and `far`
//!   on the target side, so that `far` is a point where the guard has
//!   already changed side — the event time. With it come the number of
//!   probes (evaluations of the interpolant) and of iterations.
//!
//! Method, in three phases on one bracket tracked here (each probe narrows
//! it, so the contract holds whatever the interpolant does between the
//! ends):
//! 1. the Illinois variant of regula falsi from the `roots` crate, stopped
//!    as soon as its iterates stagnate — two successive probes on one side
//!    within `tol` of each other: the root is found to `tol` but a secant
//!    method closes the bracket only from one side;
//! 2. a straddle of the crate's estimate (SUNDIALS `cvRcheck3` pegs its
//!    guess the same way): probes half a width past the estimate and a
//!    width before it, which close the bracket around a simple root;
//! 3. bisection of what is left, if anything (Illinois can stall when one
//!    end's |g| is tiny next to the other's).

use std::cell::Cell;

/// The relative resolution of event times: two times within
/// `TIME_RESOLUTION·|t|` of each other are one instant, and event brackets
/// are refined to that width. It depends on `|t|` alone — not on the step
/// size, which for a flow the error estimate never limits (a polynomial)
/// can grow with the horizon and would make event times depend on `t_end`.
pub const TIME_RESOLUTION: f64 = 100.0 * f64::EPSILON;

/// The width to which event brackets on a step `t_a → t_b` are refined:
/// `TIME_RESOLUTION·max(|t_a|, |t_b|)` (bisection stops at adjacent floats
/// where that is narrower than they are).
pub fn time_tolerance(t_a: f64, t_b: f64) -> f64 {
    TIME_RESOLUTION * t_a.abs().max(t_b.abs())
}

/// What a probe found at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    /// Whether the guard is on the target side there.
    pub on_target: bool,
    /// `|g|` there, the secant's weight.
    pub magnitude: f64,
}

/// A refined bracket.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refined {
    /// The last point found on the old side.
    pub near: f64,
    /// The first point found on the target side: the event time.
    pub far: f64,
    /// Probes made (evaluations of the interpolant).
    pub evaluations: u64,
    /// Iterations: secant steps taken by the root finder plus bisections.
    pub iterations: u64,
}

/// Narrows `[near.0, far.0]` (each end with its `|g|`) to a bracket of width
/// at most `tol`, as the module's contract says. `probe` errors (for
/// example a non-finite guard value) stop the search and are returned.
pub fn refine<E>(
    mut probe: impl FnMut(f64) -> Result<Probe, E>,
    near: (f64, f64),
    far: (f64, f64),
    tol: f64,
    max_iterations: usize,
) -> Result<Refined, E> {
    let near_t = Cell::new(near.0);
    let far_t = Cell::new(far.0);
    // φ > 0 exactly on the target side, |φ| = |g| (never 0, so that the
    // secant is defined and the side is never ambiguous).
    let near_phi = Cell::new(-near.1.abs().max(f64::MIN_POSITIVE));
    let far_phi = Cell::new(far.1.abs().max(f64::MIN_POSITIVE));
    let evaluations = Cell::new(0u64);
    let failure: Cell<Option<E>> = Cell::new(None);
    // The last probe and its side, and whether the iterates stagnate.
    let last: Cell<Option<(f64, bool)>> = Cell::new(None);
    let stalled = Cell::new(false);
    let mut phi = |t: f64| -> f64 {
        // Outside the tracked bracket the answer is known: no probe.
        if t <= near_t.get() {
            return near_phi.get();
        }
        if t >= far_t.get() {
            return far_phi.get();
        }
        evaluations.set(evaluations.get() + 1);
        match probe(t) {
            Ok(p) => {
                if let Some((t_last, side_last)) = last.replace(Some((t, p.on_target))) {
                    if side_last == p.on_target && (t - t_last).abs() <= tol {
                        stalled.set(true);
                    }
                }
                let m = p.magnitude.abs().max(f64::MIN_POSITIVE);
                if p.on_target {
                    far_t.set(t);
                    far_phi.set(m);
                    m
                } else {
                    near_t.set(t);
                    near_phi.set(-m);
                    -m
                }
            }
            Err(e) => {
                failure.set(Some(e));
                // Collapse the bracket so that the root finder stops.
                near_t.set(t);
                far_t.set(t);
                f64::MIN_POSITIVE
            }
        }
    };
    let open = |near_t: &Cell<f64>, far_t: &Cell<f64>| far_t.get() - near_t.get() > tol;
    let mut iterations = 0u64;
    // A guard exactly at zero at the near end crosses right there: try one
    // tolerance past it first (a secant from a zero value stalls).
    if near.1 == 0.0 && open(&near_t, &far_t) {
        phi(near_t.get() + tol);
        iterations += 1;
    }
    if open(&near_t, &far_t) {
        let mut width = BracketWidth {
            near: &near_t,
            far: &far_t,
            stalled: &stalled,
            tol,
            max_iterations,
            iterations: 0,
        };
        let (a, b) = (near_t.get(), far_t.get());
        let estimate = roots::find_root_regula_falsi(a, b, &mut phi, &mut width);
        iterations += width.iterations as u64;
        // Phase 2: straddle the estimate (an iteration limit leaves none; a
        // failed probe has closed the bracket).
        if let Ok(x) = estimate {
            for t in [x + 0.5 * tol, x - 0.5 * tol] {
                if open(&near_t, &far_t) {
                    phi(t.clamp(near_t.get(), far_t.get()));
                    iterations += 1;
                }
            }
        }
    }
    while open(&near_t, &far_t) {
        let mid = 0.5 * (near_t.get() + far_t.get());
        if mid <= near_t.get() || mid >= far_t.get() {
            break; // adjacent floats
        }
        phi(mid);
        iterations += 1;
    }
    if let Some(e) = failure.take() {
        return Err(e);
    }
    Ok(Refined {
        near: near_t.get(),
        far: far_t.get(),
        evaluations: evaluations.get(),
        iterations,
    })
}

/// Stops the root finder when the tracked bracket is narrow enough or its
/// iterates stagnate, and counts its iterations.
struct BracketWidth<'a> {
    near: &'a Cell<f64>,
    far: &'a Cell<f64>,
    stalled: &'a Cell<bool>,
    tol: f64,
    max_iterations: usize,
    iterations: usize,
}

impl roots::Convergency<f64> for BracketWidth<'_> {
    fn is_root_found(&mut self, _y: f64) -> bool {
        false
    }
    fn is_converged(&mut self, _x1: f64, _x2: f64) -> bool {
        self.stalled.get() || self.far.get() - self.near.get() <= self.tol
    }
    fn is_iteration_limit_reached(&mut self, iter: usize) -> bool {
        self.iterations = iter;
        iter >= self.max_iterations
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::convert::Infallible;

    /// Refines the rising crossing of `g` on `[a, b]`; checks the contract
    /// against `g` itself and returns the result.
    fn rising(g: impl Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> Refined {
        let probe = |t: f64| -> Result<Probe, Infallible> {
            let v = g(t);
            Ok(Probe {
                on_target: v >= 0.0,
                magnitude: v.abs(),
            })
        };
        let r = match refine(probe, (a, g(a)), (b, g(b)), tol, 50) {
            Ok(r) => r,
            Err(never) => match never {},
        };
        assert!(r.far - r.near <= tol, "width {} > {tol}", r.far - r.near);
        assert!(g(r.near) < 0.0, "near end {} not on the old side", r.near);
        assert!(g(r.far) >= 0.0, "far end {} not on the target side", r.far);
        assert!(a <= r.near && r.far <= b);
        r
    }

    #[test]
    fn linear_guard_is_found_in_few_iterations() {
        let c = 0.3;
        let r = rising(|t| t - c, 0.0, 1.0, 1e-14);
        assert!((r.far - c).abs() <= 1e-14);
        // Regula falsi on a line lands on the root at once; the bracket then
        // closes within a few probes.
        assert!(r.evaluations <= 6, "{} evaluations", r.evaluations);
    }

    #[test]
    fn steep_guard_needs_no_more_than_bisection() {
        let c = 0.61803398875;
        let r = rising(|t| (1e6 * (t - c)).tanh(), 0.0, 1.0, 1e-13);
        assert!((r.far - c).abs() <= 1e-13);
        // Bisection alone needs log2(1/1e-13) ≈ 44 halvings.
        assert!(r.evaluations <= 60, "{} evaluations", r.evaluations);
    }

    #[test]
    fn flat_then_steep_guard_stalls_regula_falsi_but_bisection_finishes() {
        // |g| tiny on the left, large on the right: plain regula falsi creeps.
        let c = 0.9;
        let g = |t: f64| if t < c { -1e-12 * (c - t) } else { 1e6 * (t - c) };
        let r = rising(g, 0.0, 1.0, 1e-12);
        assert!(r.near < c && r.far >= c);
        // The bracket closes to the tolerance, within bisection's budget
        // (log2(1/1e-12) ≈ 40 halvings) and a few secant steps: regula falsi
        // alone would creep from the left for thousands.
        assert!(r.far - r.near <= 1e-12, "{} .. {}", r.near, r.far);
        assert!(r.evaluations <= 60, "{} evaluations", r.evaluations);
    }

    #[test]
    fn double_root_with_a_sign_change_is_bracketed() {
        // g = (t − c)|t − c|: zero slope at the root, a sign change through it.
        let c = 0.4;
        let r = rising(|t| (t - c) * (t - c).abs(), 0.0, 1.0, 1e-14);
        assert!((r.far - c).abs() <= 1e-14);
    }

    #[test]
    fn several_roots_in_the_bracket_give_one_of_them() {
        // Three simple roots; any one is a valid bracketed change of side.
        let roots = [0.2, 0.5, 0.8];
        let g = |t: f64| (t - roots[0]) * (t - roots[1]) * (t - roots[2]);
        let r = rising(g, 0.0, 1.0, 1e-14);
        assert!(roots.iter().any(|c| (r.far - c).abs() <= 1e-14), "far = {}", r.far);
    }

    #[test]
    fn zero_at_the_near_end_crosses_there() {
        // The crossing guard sits at 0 at the near end (it is on the old
        // side by its last side) and rises right after.
        let tol = 1e-14;
        let probe = |t: f64| -> Result<Probe, Infallible> {
            Ok(Probe {
                on_target: t > 0.0,
                magnitude: t,
            })
        };
        let Ok(r) = refine(probe, (0.0, 0.0), (1.0, 1.0), tol, 50);
        assert!(r.far <= tol && r.far > 0.0);
    }

    #[test]
    fn a_failing_probe_stops_the_search_with_its_error() {
        let probe = |t: f64| {
            if t > 0.25 {
                Err(t)
            } else {
                Ok(Probe {
                    on_target: false,
                    magnitude: 1.0,
                })
            }
        };
        let e = refine(probe, (0.0, 1.0), (1.0, 1.0), 1e-12, 50).unwrap_err();
        assert!(e > 0.25);
    }

    #[test]
    fn evaluations_and_iterations_are_counted_apart() {
        let mut calls = 0u64;
        let probe = |t: f64| -> Result<Probe, Infallible> {
            calls += 1;
            Ok(Probe {
                on_target: t >= 0.7,
                magnitude: (t - 0.7).abs(),
            })
        };
        let Ok(r) = refine(probe, (0.0, 0.7), (1.0, 0.3), 1e-14, 50);
        assert_eq!(r.evaluations, calls);
        assert!(r.iterations >= 1);
    }
}
