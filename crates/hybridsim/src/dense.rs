//! Dense output of one accepted step: Hairer's continuous extensions,
//! fourth order for Dormand–Prince 5(4) (`dopri5.f`, `CONTD5`) and seventh
//! order for DOP853 (`dop853.f`, `CONTD8`), valid on `[t0, t0 + h]`.
//!
//! Every method's interpolant has one shape: with `θ = (t − t0)/h` and
//! `θ' = 1 − θ`, `y(θ) = c0 + θ(c1 + θ'(c2 + θ(c3 + θ'(c4 + …))))`, the
//! factors alternating, with five coefficient vectors for DP5 and eight for
//! DOP853; the implicit methods' polynomials (Radau IIA's cubic collocation
//! polynomial, Rodas5P's quartic) are written in the five-vector form
//! exactly, so that the locator reads all of them through one type.

use crate::interval::Interval;
use crate::tableau::D;

/// Most coefficient vectors (DOP853's eight).
const MAX_COEFFICIENTS: usize = 8;

/// `BERNSTEIN[n][j][k] = C(j, k)/C(n, k)`: the power basis to the Bernstein
/// basis of degree `n ≤ 8` on `[0, 1]`.
const BERNSTEIN: [[[f64; MAX_COEFFICIENTS + 1]; MAX_COEFFICIENTS + 1]; MAX_COEFFICIENTS + 1] = bernstein_table();

const fn binomial(n: usize, k: usize) -> f64 {
    let mut c = 1.0;
    let mut i = 0;
    while i < k {
        c = c * (n - i) as f64 / (i + 1) as f64;
        i += 1;
    }
    c
}

const fn bernstein_table() -> [[[f64; MAX_COEFFICIENTS + 1]; MAX_COEFFICIENTS + 1]; MAX_COEFFICIENTS + 1] {
    let mut t = [[[0.0; MAX_COEFFICIENTS + 1]; MAX_COEFFICIENTS + 1]; MAX_COEFFICIENTS + 1];
    let mut n = 0;
    while n <= MAX_COEFFICIENTS {
        let mut j = 0;
        while j <= n {
            let mut k = 0;
            while k <= j {
                t[n][j][k] = binomial(j, k) / binomial(n, k);
                k += 1;
            }
            j += 1;
        }
        n += 1;
    }
    t
}

/// The interpolant of one step. Built by the stepper, read by the event
/// locator and the output grid; it never calls the right-hand side.
#[derive(Debug, Clone, Default)]
pub struct DenseOutput {
    t0: f64,
    t1: f64,
    h: f64,
    /// Coefficient vectors `c0..c_{m−1}` (`m = len`): `c0 = y0`, `c1 = y1 − y0`.
    r: [Vec<f64>; MAX_COEFFICIENTS],
    /// How many of `r` the method uses (5 or 8).
    len: usize,
    /// Order of the interpolant.
    order: u32,
    y1: Vec<f64>,
}

impl DenseOutput {
    /// An empty interpolant for states of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        DenseOutput {
            t0: 0.0,
            t1: 0.0,
            h: 0.0,
            r: std::array::from_fn(|_| vec![0.0; dim]),
            len: 5,
            order: 4,
            y1: vec![0.0; dim],
        }
    }

    /// Fills the coefficients from a Dormand–Prince 5(4) step
    /// `t0 → t1 = t0 + h` with states `y0`, `y1` and stage derivatives
    /// `k[0..7]` (`k[6] = f(t1, y1)`): `c2 = h·k1 − c1`,
    /// `c3 = c1 − h·k7 − c2`, `c4 = h·Σ d_s k_s`.
    pub(crate) fn build(&mut self, t0: f64, t1: f64, y0: &[f64], y1: &[f64], k: [&[f64]; 7]) {
        let h = t1 - t0;
        self.set_step(t0, t1, 5, 4);
        let n = y0.len();
        let [r1, r2, r3, r4, r5, ..] = &mut self.r;
        let (r1, r2, r3, r4, r5) = (&mut r1[..n], &mut r2[..n], &mut r3[..n], &mut r4[..n], &mut r5[..n]);
        let (y0, y1, k) = (&y0[..n], &y1[..n], k.map(|kj| &kj[..n]));
        for i in 0..n {
            let dy = y1[i] - y0[i];
            let bspl = h * k[0][i] - dy;
            r1[i] = y0[i];
            r2[i] = dy;
            r3[i] = bspl;
            r4[i] = dy - h * k[6][i] - bspl;
            r5[i] = h
                * (D[0] * k[0][i] + D[2] * k[2][i] + D[3] * k[3][i] + D[4] * k[4][i] + D[5] * k[5][i] + D[6] * k[6][i]);
        }
        self.y1.copy_from_slice(y1);
    }

    /// Fills the coefficients from a DOP853 step (`dop853.f`) with states
    /// `(y0, y1)` and derivatives `(f0, f1)` at its ends: `c1 = Δy`,
    /// `c2 = h·f0 − Δy`, `c3 = 2Δy − h(f1 + f0)`, and `c4..c7` from
    /// `tail(r, i)`, which gives `h·Σ_s D[r][s] k_s` for component `i`.
    pub(crate) fn build8(
        &mut self,
        (t0, t1): (f64, f64),
        (y0, y1): (&[f64], &[f64]),
        (f0, f1): (&[f64], &[f64]),
        tail: impl Fn(usize, usize) -> f64,
    ) {
        let h = t1 - t0;
        self.set_step(t0, t1, 8, 7);
        let n = y0.len();
        for i in 0..n {
            let dy = y1[i] - y0[i];
            self.r[0][i] = y0[i];
            self.r[1][i] = dy;
            self.r[2][i] = h * f0[i] - dy;
            self.r[3][i] = 2.0 * dy - h * (f1[i] + f0[i]);
            for r in 0..4 {
                self.r[4 + r][i] = tail(r, i);
            }
        }
        self.y1.copy_from_slice(y1);
    }

    /// Fills the five-vector form from a step `t0 → t1` with states `y0`,
    /// `y1` and, for each component `i`, `tail(i) = [c2, c3, c4]`: the
    /// interpolant `y0 + θ·(y1 − y0) + θθ'·(c2 + θ·(c3 + θ'·c4))` of order
    /// `order`. Any polynomial of degree ≤ 4 through `y0` and `y1` has this
    /// form.
    pub(crate) fn build_quartic(
        &mut self,
        (t0, t1): (f64, f64),
        (y0, y1): (&[f64], &[f64]),
        order: u32,
        mut tail: impl FnMut(usize) -> [f64; 3],
    ) {
        self.set_step(t0, t1, 5, order);
        for i in 0..y0.len() {
            let [c2, c3, c4] = tail(i);
            self.r[0][i] = y0[i];
            self.r[1][i] = y1[i] - y0[i];
            self.r[2][i] = c2;
            self.r[3][i] = c3;
            self.r[4][i] = c4;
        }
        self.y1.copy_from_slice(y1);
    }

    /// A copy holding only the coefficient vectors the method uses (for
    /// keeping every step's interpolant).
    pub fn snapshot(&self) -> DenseOutput {
        DenseOutput {
            t0: self.t0,
            t1: self.t1,
            h: self.h,
            r: std::array::from_fn(|j| if j < self.len { self.r[j].clone() } else { Vec::new() }),
            len: self.len,
            order: self.order,
            y1: self.y1.clone(),
        }
    }

    fn set_step(&mut self, t0: f64, t1: f64, len: usize, order: u32) {
        self.t0 = t0;
        self.t1 = t1;
        self.h = t1 - t0;
        self.len = len;
        self.order = order;
    }

    /// The state's dimension.
    pub fn dim(&self) -> usize {
        self.y1.len()
    }

    /// Start of the step.
    pub fn t_start(&self) -> f64 {
        self.t0
    }

    /// End of the step.
    pub fn t_end(&self) -> f64 {
        self.t1
    }

    /// Order of the interpolant (4 for DP5 and Rodas5P, 7 for DOP853, 3
    /// for Radau IIA's collocation polynomial).
    pub fn order(&self) -> u32 {
        self.order
    }

    /// Writes `y(t)` into `out`. At `t_end` it returns the step's solution
    /// exactly, at `t_start` its start value exactly.
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        if t == self.t1 {
            out.copy_from_slice(&self.y1);
            return;
        }
        let theta = (t - self.t0) / self.h;
        let theta1 = 1.0 - theta;
        let n = out.len();
        // Slices of one length let the loops run without bounds checks (and
        // vectorize): the locator evaluates the whole state at every sample.
        if self.len == 8 {
            let r: [&[f64]; 8] = std::array::from_fn(|j| &self.r[j][..n]);
            for i in 0..n {
                let tail = r[4][i] + theta * (r[5][i] + theta1 * (r[6][i] + theta * r[7][i]));
                out[i] = r[0][i] + theta * (r[1][i] + theta1 * (r[2][i] + theta * (r[3][i] + theta1 * tail)));
            }
        } else {
            let [r1, r2, r3, r4, r5, ..] = &self.r;
            let (r1, r2, r3, r4, r5) = (&r1[..n], &r2[..n], &r3[..n], &r4[..n], &r5[..n]);
            for i in 0..n {
                out[i] = r1[i] + theta * (r2[i] + theta1 * (r3[i] + theta * (r4[i] + theta1 * r5[i])));
            }
        }
    }

    /// Writes into `out` an enclosure of each component of the interpolant
    /// over `[t_lo, t_hi]` (inside the step): the range of its Bernstein
    /// coefficients on that piece, which contains the polynomial's range
    /// (the convex-hull property), widened for rounding. With `slope`, also
    /// an enclosure of its time derivative there: the range of the
    /// derivative's Bernstein coefficients `n·(b_{j+1} − b_j)`, over the
    /// piece's length.
    ///
    /// The polynomial is re-expanded in `s ∈ [0, 1]`,
    /// `θ = θ_lo + (θ_hi − θ_lo)·s`, by the same nested form as
    /// [`DenseOutput::eval`] (each factor `θ` or `1 − θ` is linear in `s`,
    /// with coefficients of magnitude summing to at most 1); the rounding of
    /// that expansion and of the conversion is bounded by `8·(n + 2)²·ε`
    /// times the sum of the coefficients' magnitudes, with `n` the degree,
    /// since every intermediate is such a sum of products of factors in
    /// `[0, 1]`.
    pub fn enclose(&self, t_lo: f64, t_hi: f64, out: &mut [Interval], slope: Option<&mut [Interval]>) {
        self.enclose_at(t_lo, t_hi, 0..out.len(), out, slope)
    }

    /// [`DenseOutput::enclose`] of the components `components` only (the
    /// others of `out` and `slope` are left as they are): what the guards
    /// of a mode read, when the model says which those are.
    pub fn enclose_components(
        &self,
        t_lo: f64,
        t_hi: f64,
        components: &[usize],
        out: &mut [Interval],
        slope: Option<&mut [Interval]>,
    ) {
        self.enclose_at(t_lo, t_hi, components.iter().copied(), out, slope)
    }

    fn enclose_at(
        &self,
        t_lo: f64,
        t_hi: f64,
        components: impl Iterator<Item = usize>,
        out: &mut [Interval],
        mut slope: Option<&mut [Interval]>,
    ) {
        const DEG_MAX: usize = MAX_COEFFICIENTS;
        let th_lo = (t_lo - self.t0) / self.h;
        let th_hi = if t_hi == self.t1 {
            1.0
        } else {
            (t_hi - self.t0) / self.h
        };
        let d = th_hi - th_lo;
        // θ = a0 + a1 s and θ' = b0 + b1 s.
        let (a0, a1) = (th_lo, d);
        let (b0, b1) = (1.0 - th_lo, -d);
        let m = self.len;
        for i in components {
            let Some(o) = out.get_mut(i) else { continue };
            let mut p = [0.0f64; DEG_MAX + 1];
            let mut deg = 0usize;
            p[0] = self.r[m - 1][i];
            let mut magnitude = p[0].abs();
            for k in (0..m - 1).rev() {
                let (f0, f1) = if k % 2 == 0 { (a0, a1) } else { (b0, b1) };
                // p ← (f0 + f1·s)·p + c_k, each new coefficient from the old
                // ones alone (no chain through memory).
                let mut q = [0.0f64; DEG_MAX + 1];
                q[0] = f0 * p[0];
                for j in 1..=deg + 1 {
                    q[j] = f0 * p[j] + f1 * p[j - 1];
                }
                deg += 1;
                let c = self.r[k][i];
                q[0] += c;
                magnitude += c.abs();
                p = q;
            }
            // Bernstein coefficients b_j = Σ_{k ≤ j} C(j,k)/C(n,k)·p_k.
            let n = deg;
            let w = &BERNSTEIN[n];
            let mut b = [0.0f64; DEG_MAX + 1];
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for (j, bj) in b.iter_mut().enumerate().take(n + 1) {
                let mut sum = 0.0;
                for k in 0..=j {
                    sum += w[j][k] * p[k];
                }
                *bj = sum;
                lo = lo.min(sum);
                hi = hi.max(sum);
            }
            let slack = 8.0 * ((n + 2) * (n + 2)) as f64 * f64::EPSILON * magnitude;
            *o = Interval::new(lo - slack, hi + slack);
            if let Some(dy) = slope.as_deref_mut() {
                let (mut dlo, mut dhi) = (f64::INFINITY, f64::NEG_INFINITY);
                for j in 0..n {
                    let v = n as f64 * (b[j + 1] - b[j]);
                    dlo = dlo.min(v);
                    dhi = dhi.max(v);
                }
                if n == 0 {
                    (dlo, dhi) = (0.0, 0.0);
                }
                let dslack = 2.0 * n as f64 * slack * (1.0 + 4.0 * f64::EPSILON);
                // dy/dt = (dp/ds)/(h·d).
                let scale = Interval::point(self.h) * Interval::point(d);
                if let Some(dy) = dy.get_mut(i) {
                    *dy = Interval::new(dlo - dslack, dhi + dslack) / scale;
                }
            }
        }
    }

    /// A wider, cheaper enclosure than [`DenseOutput::enclose`]: the nested
    /// form `c0 + θ(c1 + θ'(c2 + …))` evaluated in interval arithmetic with
    /// `θ` and `θ' = 1 − θ` the piece's intervals (exact for a linear
    /// interpolant, wider by the curvature terms otherwise).
    pub fn enclose_coarse(&self, t_lo: f64, t_hi: f64, out: &mut [Interval]) {
        self.enclose_coarse_at(t_lo, t_hi, 0..out.len(), out)
    }

    /// [`DenseOutput::enclose_coarse`] of the components `components` only.
    pub fn enclose_coarse_components(&self, t_lo: f64, t_hi: f64, components: &[usize], out: &mut [Interval]) {
        self.enclose_coarse_at(t_lo, t_hi, components.iter().copied(), out)
    }

    fn enclose_coarse_at(&self, t_lo: f64, t_hi: f64, components: impl Iterator<Item = usize>, out: &mut [Interval]) {
        let th_lo = ((t_lo - self.t0) / self.h).clamp(0.0, 1.0);
        let th_hi = if t_hi == self.t1 {
            1.0
        } else {
            ((t_hi - self.t0) / self.h).clamp(0.0, 1.0)
        };
        // The rounding of θ itself: one ulp each way.
        let theta = Interval::new(th_lo.next_down().max(0.0), th_hi.next_up().min(1.0));
        let theta1 = Interval::new(1.0 - theta.hi, 1.0 - theta.lo);
        let theta1 = Interval::new(theta1.lo.next_down().max(0.0), theta1.hi.next_up().min(1.0));
        let m = self.len;
        for i in components {
            let Some(o) = out.get_mut(i) else { continue };
            // Both factors lie in [0, 1]: the product of [f_lo, f_hi] and
            // [lo, hi] is spanned by f_lo·lo, f_hi·lo, f_lo·hi, f_hi·hi, of
            // which the signs pick two. Plain arithmetic, with one bound on
            // its rounding at the end: each of the m steps rounds a sum of
            // magnitude at most Σ|c_k| twice.
            let c = self.r[m - 1][i];
            let (mut lo, mut hi) = (c, c);
            let mut magnitude = c.abs();
            for k in (0..m - 1).rev() {
                let f = if k % 2 == 0 { theta } else { theta1 };
                let ck = self.r[k][i];
                magnitude += ck.abs();
                let lo_f = if lo < 0.0 { f.hi * lo } else { f.lo * lo };
                let hi_f = if hi > 0.0 { f.hi * hi } else { f.lo * hi };
                lo = ck + lo_f;
                hi = ck + hi_f;
            }
            let slack = 4.0 * m as f64 * f64::EPSILON * magnitude;
            *o = Interval::new(lo - slack, hi + slack);
        }
    }

    /// `y_i(t)` for one component.
    pub fn eval_component(&self, t: f64, i: usize) -> f64 {
        if t == self.t1 {
            return self.y1[i];
        }
        let theta = (t - self.t0) / self.h;
        let theta1 = 1.0 - theta;
        let r = &self.r;
        let tail = if self.len == 8 {
            r[4][i] + theta * (r[5][i] + theta1 * (r[6][i] + theta * r[7][i]))
        } else {
            r[4][i]
        };
        r[0][i] + theta * (r[1][i] + theta1 * (r[2][i] + theta * (r[3][i] + theta1 * tail)))
    }
}
