//! The identities of MODEL.md sections 2 and 4 for random states.

use hybridsim_hlm1999::control::{
    brockett, escape, exact, f_p, g_p, plant_from_brockett, practical, Estimate, Regulation,
};
use proptest::prelude::*;

const REL: f64 = 1e-10;

fn close(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= REL * (1.0 + scale)
}

fn estimate() -> impl Strategy<Value = Estimate> {
    (
        -3.0..3.0f64,
        -3.0..3.0f64,
        -3.0..3.0f64,
        -1.0..1.0f64,
        -1.0..1.0f64,
        -1.0..1.0f64,
    )
        .prop_filter("r_p ≠ 0", |(x, y, ..)| x.hypot(*y) > 1e-3)
        .prop_map(|(x, y, z, ex, ey, ez)| Estimate { x, y, z, ex, ey, ez })
}

fn candidate() -> impl Strategy<Value = [f64; 2]> {
    (0.1..3.0f64, 0.1..3.0f64).prop_map(|(a, b)| [a, b])
}

fn plant() -> impl Strategy<Value = [f64; 3]> {
    (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64).prop_map(|(a, b, c)| [a, b, c])
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 2000,
        rng_seed: proptest::test_runner::RngSeed::Fixed(1999),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn coordinates_invert(x_u in plant()) {
        let b = brockett(x_u[0], x_u[1], x_u[2]);
        let back = plant_from_brockett(b.x, b.y, b.z);
        for i in 0..3 {
            prop_assert!(close(back[i], x_u[i], x_u[i].abs()), "{back:?} vs {x_u:?}");
        }
        prop_assert!(close(b.q, 0.5 * (b.z + b.x * b.y), b.q.abs()));
    }

    #[test]
    fn plant_becomes_brocketts_integrator(x_u in plant(), p in candidate(), w1 in -2.0..2.0f64, w2 in -2.0..2.0f64) {
        // d/dt (x, y, z) along (1), by central differences, equals (u, v, x v − y u).
        let w = [w1, w2];
        let flow = |s: [f64; 3]| [p[0] * w1 * s[2].cos(), p[0] * w1 * s[2].sin(), p[1] * w2];
        let d = flow(x_u);
        let eps = 1e-6;
        let at = |sign: f64| {
            let s = [x_u[0] + sign * eps * d[0], x_u[1] + sign * eps * d[1], x_u[2] + sign * eps * d[2]];
            brockett(s[0], s[1], s[2])
        };
        let (a, b) = (at(1.0), at(-1.0));
        let here = brockett(x_u[0], x_u[1], x_u[2]);
        let (u, v) = (f_p(p, w, here.q), g_p(p, w));
        let tol = 1e-6;
        prop_assert!(((a.x - b.x) / (2.0 * eps) - u).abs() < tol);
        prop_assert!(((a.y - b.y) / (2.0 * eps) - v).abs() < tol);
        prop_assert!(((a.z - b.z) / (2.0 * eps) - (here.x * v - here.y * u)).abs() < tol);
    }

    #[test]
    fn exact_control_gives_equation_12(p in candidate(), e in estimate(), q in -3.0..3.0f64) {
        let w = exact(p, &e, q).unwrap();
        let r = e.r();
        let (cos, sin) = (e.x / r, e.y / r);
        let f = -e.x * r + e.z * sin + e.ex;
        let g = -e.y * r - e.z * cos + e.ey;
        prop_assert!(close(f_p(p, w, q), f, f.abs()), "f_p = {} vs {f}", f_p(p, w, q));
        prop_assert!(close(g_p(p, w), g, g.abs()), "g_p = {} vs {g}", g_p(p, w));
    }

    #[test]
    fn escape_control_gives_equation_13(p in candidate(), q in -3.0..3.0f64) {
        let w = escape(p, q);
        prop_assert!(close(f_p(p, w, q), 1.0, 1.0));
        prop_assert!(close(g_p(p, w), 1.0, 1.0));
    }

    #[test]
    fn practical_control_gives_equation_25(p in candidate(), e in estimate(), q in -3.0..3.0f64, r_star in 0.01..1.0f64) {
        let w = practical(p, &e, q, r_star).unwrap();
        let r = e.r();
        let (cos, sin) = (e.x / r, e.y / r);
        let f = -e.x + r_star * cos + e.z * sin / r_star + e.ex;
        let g = -e.y + r_star * sin - e.z * cos / r_star + e.ey;
        prop_assert!(close(f_p(p, w, q), f, f.abs()), "f_p = {} vs {f}", f_p(p, w, q));
        prop_assert!(close(g_p(p, w), g, g.abs()), "g_p = {} vs {g}", g_p(p, w));
    }
}

#[test]
fn regulation_controls_are_undefined_at_r_zero() {
    let e = Estimate {
        x: 0.0,
        y: 0.0,
        z: 1.0,
        ex: 0.1,
        ey: 0.2,
        ez: 0.3,
    };
    assert_eq!(exact([1.0, 1.0], &e, 0.5), None);
    assert_eq!(practical([1.0, 1.0], &e, 0.5, 0.1), None);
    // …so the candidate law falls back to the escape control.
    let w = hybridsim_hlm1999::control::candidate(Regulation::Exact, [2.0, 4.0], &e, 0.5, true);
    assert_eq!(w, escape([2.0, 4.0], 0.5));
}
