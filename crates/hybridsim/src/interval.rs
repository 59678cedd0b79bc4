//! Interval arithmetic with outward rounding, for proofs that a guard keeps
//! its sign over a step ([`crate::locator`]).
//!
//! An [`Interval`] `[lo, hi]` encloses every real value an expression can
//! take for arguments in its argument intervals. Each operation rounds its
//! bounds outward by one ulp (`f64::next_down`/`next_up`): IEEE arithmetic
//! rounds to nearest, so the exact bound lies within half an ulp of the
//! computed one and one step outward contains it. The library's elementary
//! functions (`sin`, `exp`, …) are not correctly rounded but are within a
//! few ulps on every platform Rust supports; they are widened by
//! [`LIBM_ULPS`] ulps. A crate such as `inari` would round by switching the
//! FPU's rounding mode, which is exact to the ulp but needs its C
//! dependency (CRlibm/MPFR) and nightly features on some targets; what the
//! locator needs is a valid enclosure, not the tightest one, and one ulp
//! outward costs nothing against the subdivision it serves.
//!
//! An empty or undefined result (`ln` of a negative interval, a division by
//! an interval that contains 0) is the whole line `[−∞, ∞]`: it proves
//! nothing, which is always safe.

/// Extra ulps by which the results of library functions are widened.
pub const LIBM_ULPS: u32 = 4;

/// A closed interval `[lo, hi]` of reals (`lo ≤ hi`; infinite bounds allowed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

fn down(x: f64) -> f64 {
    if x.is_finite() {
        x.next_down()
    } else {
        x
    }
}

fn up(x: f64) -> f64 {
    if x.is_finite() {
        x.next_up()
    } else {
        x
    }
}

fn down_n(mut x: f64, n: u32) -> f64 {
    for _ in 0..n {
        x = down(x);
    }
    x
}

fn up_n(mut x: f64, n: u32) -> f64 {
    for _ in 0..n {
        x = up(x);
    }
    x
}

impl Interval {
    /// The whole real line: an enclosure that proves nothing.
    pub const ENTIRE: Interval = Interval {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };

    /// The point `[x, x]` (a value known exactly, such as a parameter).
    pub fn point(x: f64) -> Self {
        Interval { lo: x, hi: x }
    }

    /// `[lo, hi]`; the whole line if the bounds are NaN or out of order.
    pub fn new(lo: f64, hi: f64) -> Self {
        if lo <= hi {
            Interval { lo, hi }
        } else {
            Interval::ENTIRE
        }
    }

    /// The interval around `x`, computed with rounding, that contains the
    /// exact real value `x` approximates to within one rounding.
    pub fn around(x: f64) -> Self {
        Interval::new(down(x), up(x))
    }

    /// Whether `x` lies in it.
    pub fn contains(self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    fn rounded(lo: f64, hi: f64) -> Self {
        Interval::new(down(lo), up(hi))
    }

    fn libm(lo: f64, hi: f64) -> Self {
        Interval::new(down_n(lo, LIBM_ULPS), up_n(hi, LIBM_ULPS))
    }

    /// `|self|`.
    pub fn abs(self) -> Self {
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            -self
        } else {
            Interval::new(0.0, (-self.lo).max(self.hi))
        }
    }

    /// `min(self, o)`.
    pub fn min(self, o: Self) -> Self {
        Interval::new(self.lo.min(o.lo), self.hi.min(o.hi))
    }

    /// `max(self, o)`.
    pub fn max(self, o: Self) -> Self {
        Interval::new(self.lo.max(o.lo), self.hi.max(o.hi))
    }

    /// A monotone non-decreasing function `f` (exact where `exact`, else a
    /// library function widened by [`LIBM_ULPS`]) on its domain `[a, b]`.
    fn increasing(self, f: impl Fn(f64) -> f64, domain: (f64, f64), exact: bool) -> Self {
        if self.lo < domain.0 || self.hi > domain.1 {
            return Interval::ENTIRE;
        }
        let (lo, hi) = (f(self.lo), f(self.hi));
        if exact {
            Interval::new(lo, hi)
        } else {
            Interval::libm(lo, hi)
        }
    }

    /// `self^n` for an integer `n` (by repeated multiplication's bounds).
    fn powi(self, n: i32) -> Self {
        if n == 0 {
            return Interval::point(1.0);
        }
        if n < 0 {
            return Interval::point(1.0) / self.powi(-n);
        }
        let a = self.abs();
        // Widened by n ulps: powi multiplies n times at most.
        let (lo_a, hi_a) = (down_n(a.lo.powi(n), n as u32), up_n(a.hi.powi(n), n as u32));
        if n % 2 == 0 {
            Interval::new(lo_a.max(0.0), hi_a)
        } else {
            // Odd powers are increasing.
            let lo = self.lo.powi(n);
            let hi = self.hi.powi(n);
            Interval::new(down_n(lo, n as u32), up_n(hi, n as u32))
        }
    }

    /// `self ^ o` as `powf`: integer exponents of any base, otherwise
    /// `exp(o · ln(self))` for a positive base.
    pub fn pow(self, o: Self) -> Self {
        if o.lo == o.hi && o.lo.fract() == 0.0 && o.lo.abs() <= 64.0 {
            return self.powi(o.lo as i32);
        }
        if self.lo == 0.0 && self.hi == 0.0 && o.lo > 0.0 {
            return Interval::point(0.0);
        }
        if self.lo <= 0.0 {
            return Interval::ENTIRE;
        }
        (self.ln() * o).exp()
    }

    /// `eˣ`.
    pub fn exp(self) -> Self {
        let r = self.increasing(f64::exp, (f64::NEG_INFINITY, f64::INFINITY), false);
        Interval::new(r.lo.max(0.0), r.hi)
    }

    /// Natural logarithm.
    pub fn ln(self) -> Self {
        self.increasing(f64::ln, (0.0, f64::INFINITY), false)
    }

    /// `√x`.
    pub fn sqrt(self) -> Self {
        // IEEE square roots are correctly rounded.
        let r = self.increasing(f64::sqrt, (0.0, f64::INFINITY), true);
        Interval::rounded(r.lo, r.hi).max(Interval::point(0.0))
    }

    /// `sin` over the interval: the values at its ends, and ±1 where it
    /// contains a crest or a trough.
    pub fn sin(self) -> Self {
        periodic(self, f64::sin, std::f64::consts::FRAC_PI_2)
    }

    /// `cos` over the interval.
    pub fn cos(self) -> Self {
        periodic(self, f64::cos, 0.0)
    }

    /// Applies the function named `name` (one of the expression language's
    /// functions) to the interval arguments; the whole line for an unknown
    /// name.
    pub fn apply(name: &str, a: Self, b: Option<Self>) -> Self {
        let inf = f64::INFINITY;
        match (name, b) {
            ("abs", None) => a.abs(),
            ("signum", None) => a.increasing(f64::signum, (-inf, inf), true),
            ("sin", None) => a.sin(),
            ("cos", None) => a.cos(),
            ("tan", None) => {
                // Increasing between poles: the interval must lie inside
                // one branch (−π/2, π/2) + kπ.
                let k = (a.lo / std::f64::consts::PI + 0.5).floor();
                let k_hi = (a.hi / std::f64::consts::PI + 0.5).floor();
                if k != k_hi || !a.lo.is_finite() || !a.hi.is_finite() || (a.hi - a.lo) >= 3.0 {
                    return Interval::ENTIRE;
                }
                let r = Interval::libm(a.lo.tan(), a.hi.tan());
                if r.lo > r.hi {
                    Interval::ENTIRE
                } else {
                    r
                }
            }
            ("asin", None) => a.increasing(f64::asin, (-1.0, 1.0), false),
            ("acos", None) => -a.increasing(|x| (-x).acos(), (-1.0, 1.0), false),
            ("atan", None) => a.increasing(f64::atan, (-inf, inf), false),
            ("sinh", None) => a.increasing(f64::sinh, (-inf, inf), false),
            ("cosh", None) => {
                let m = a.abs();
                let r = m.increasing(f64::cosh, (0.0, inf), false);
                Interval::new(r.lo.max(1.0), r.hi)
            }
            ("tanh", None) => a.increasing(f64::tanh, (-inf, inf), false),
            ("asinh", None) => a.increasing(f64::asinh, (-inf, inf), false),
            ("acosh", None) => a.increasing(f64::acosh, (1.0, inf), false),
            ("atanh", None) => a.increasing(f64::atanh, (-1.0, 1.0), false),
            ("floor", None) => a.increasing(f64::floor, (-inf, inf), true),
            ("ceil", None) => a.increasing(f64::ceil, (-inf, inf), true),
            ("round", None) => a.increasing(f64::round, (-inf, inf), true),
            ("trunc", None) => a.increasing(f64::trunc, (-inf, inf), true),
            ("fract", None) => {
                // x − trunc(x): continuous and increasing between integers.
                if a.lo.trunc() == a.hi.trunc() && a.lo.is_finite() && a.hi.is_finite() && a.lo * a.hi >= 0.0 {
                    Interval::rounded(a.lo.fract(), a.hi.fract())
                } else {
                    Interval::new(-1.0, 1.0)
                }
            }
            ("exp", None) => a.exp(),
            ("sqrt", None) => a.sqrt(),
            ("cbrt", None) => a.increasing(f64::cbrt, (-inf, inf), false),
            ("ln" | "log", None) => a.ln(),
            ("log2", None) => a.increasing(f64::log2, (0.0, inf), false),
            ("log10", None) => a.increasing(f64::log10, (0.0, inf), false),
            ("min", Some(b)) => a.min(b),
            ("max", Some(b)) => a.max(b),
            ("atan2", Some(_)) => Interval::libm(-std::f64::consts::PI, std::f64::consts::PI),
            _ => Interval::ENTIRE,
        }
    }
}

/// `f` (sin or cos) over `x`: `f` has a crest at `phase + 2kπ` and a trough
/// at `phase + π + 2kπ`; between them it is monotone.
fn periodic(x: Interval, f: fn(f64) -> f64, phase: f64) -> Interval {
    use std::f64::consts::PI;
    if !(x.lo.is_finite() && x.hi.is_finite()) || x.hi - x.lo >= 2.0 * PI {
        return Interval::new(-1.0, 1.0);
    }
    let (a, b) = (f(x.lo), f(x.hi));
    let mut lo = a.min(b);
    let mut hi = a.max(b);
    // Crests and troughs are found on a slightly widened interval, since
    // `phase + kπ` is itself rounded: a spurious extremum only loosens the
    // bound.
    let slack = 4.0 * f64::EPSILON * x.lo.abs().max(x.hi.abs()).max(1.0);
    let k_lo = ((x.lo - slack - phase) / PI).ceil();
    let k_hi = ((x.hi + slack - phase) / PI).floor();
    if k_lo <= k_hi {
        // At least one extremum: k even is a crest, odd a trough.
        let both = k_hi - k_lo >= 1.0;
        let even = k_lo.rem_euclid(2.0) == 0.0;
        let has_crest = both || even;
        let has_trough = both || !even;
        if has_crest {
            hi = 1.0;
        }
        if has_trough {
            lo = -1.0;
        }
    }
    let r = Interval::libm(lo, hi);
    Interval::new(r.lo.max(-1.0), r.hi.min(1.0))
}

impl std::ops::Add for Interval {
    type Output = Interval;

    fn add(self, o: Interval) -> Interval {
        Interval::rounded(self.lo + o.lo, self.hi + o.hi)
    }
}

impl std::ops::Sub for Interval {
    type Output = Interval;

    fn sub(self, o: Interval) -> Interval {
        Interval::rounded(self.lo - o.hi, self.hi - o.lo)
    }
}

impl std::ops::Mul for Interval {
    type Output = Interval;

    fn mul(self, o: Interval) -> Interval {
        let p = [self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi];
        // 0·∞ is NaN: an unbounded factor times one containing 0 proves nothing.
        if p.iter().any(|v| v.is_nan()) {
            return Interval::ENTIRE;
        }
        let lo = p.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Interval::rounded(lo, hi)
    }
}

impl std::ops::Div for Interval {
    type Output = Interval;

    fn div(self, o: Interval) -> Interval {
        if o.lo <= 0.0 && o.hi >= 0.0 {
            return Interval::ENTIRE;
        }
        let q = [self.lo / o.lo, self.lo / o.hi, self.hi / o.lo, self.hi / o.hi];
        if q.iter().any(|v| v.is_nan()) {
            return Interval::ENTIRE;
        }
        let lo = q.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Interval::rounded(lo, hi)
    }
}

impl std::ops::Neg for Interval {
    type Output = Interval;

    fn neg(self) -> Interval {
        Interval::new(-self.hi, -self.lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encloses(i: Interval, x: f64) -> bool {
        i.lo <= x && x <= i.hi
    }

    #[test]
    fn sin_and_cos_enclose_sampled_values_on_many_intervals() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            let c = (rnd() - 0.5) * 200.0;
            let w = rnd() * 4.0;
            let x = Interval::new(c, c + w);
            let (s, co) = (x.sin(), x.cos());
            for k in 0..=50 {
                let t = (c + w * k as f64 / 50.0).min(x.hi);
                assert!(encloses(s, t.sin()), "sin over {x:?} = {s:?} misses sin({t})");
                assert!(encloses(co, t.cos()), "cos over {x:?} = {co:?} misses cos({t})");
            }
        }
    }

    #[test]
    fn arithmetic_encloses_its_point_values() {
        let a = Interval::new(-1.5, 2.0);
        let b = Interval::new(0.25, 3.0);
        for &x in &[-1.5, -0.3, 0.0, 1.1, 2.0] {
            for &y in &[0.25, 1.0, 2.9, 3.0] {
                assert!(encloses(a + b, x + y));
                assert!(encloses(a - b, x - y));
                assert!(encloses(a * b, x * y));
                assert!(encloses(a / b, x / y));
                assert!(encloses(a.pow(Interval::point(2.0)), x * x));
                assert!(encloses(a.pow(Interval::point(3.0)), x * x * x));
                assert!(encloses(b.pow(Interval::point(0.5)), y.sqrt()));
                assert!(encloses(Interval::apply("exp", a, None), x.exp()));
            }
        }
        assert_eq!(a / Interval::new(-1.0, 1.0), Interval::ENTIRE);
        assert_eq!(Interval::new(-1.0, 1.0).ln(), Interval::ENTIRE);
        // x² of an interval across 0 starts at 0, not at (−1.5)·2.
        assert_eq!(a.pow(Interval::point(2.0)).lo, 0.0);
    }
}
