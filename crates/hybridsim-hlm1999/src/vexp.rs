//! `e^x` of several arguments at once, for the supervisor's per-candidate
//! factors `e^{(λ(t−t0) − v_p)/2}` (one per candidate per right-hand side).
//!
//! `f64::exp` (glibc's) is called once per value and cannot be vectorized.
//! [`exp_in_place`] evaluates a branch-free polynomial exponential on four
//! lanes at a time with AVX2 and FMA where the processor has them (detected
//! at run time, so the binary still runs on any x86-64), and falls back to
//! `f64::exp` value by value elsewhere.
//!
//! The algorithm is SLEEF's `xexp` (the 1-ulp variant): `x = n ln 2 + s`
//! with `n = round(x / ln 2)` and `ln 2` split in two parts so that `s` is
//! exact, `e^s` by a degree-12 polynomial on `|s| ≤ ln 2 / 2` evaluated by
//! Estrin's scheme with fused multiply-adds, and `2^n` applied as two exact
//! powers of two (so that subnormal results are formed correctly), all in
//! floating point and 64-bit integer lanes that AVX2 has. Overflow gives `∞`,
//! underflow `0`, NaN stays NaN. The tests hold it to within 1 ulp of
//! `f64::exp` over the whole range and check the edge values.

// SLEEF's constants, written as it publishes them (more digits than a
// double holds; each rounds to the double SLEEF uses).
#![allow(clippy::excessive_precision)]

/// Above this `e^x` overflows (`ln(f64::MAX)`).
const OVERFLOW: f64 = 709.782_712_893_384;
/// Below this `e^x` is below half the smallest subnormal.
const UNDERFLOW: f64 = -745.2;

/// `1 / ln 2`.
const R_LN2: f64 = std::f64::consts::LOG2_E;
/// `ln 2` split so that `n · L2U` is exact for the `n` that occur.
const L2U: f64 = 0.693_147_180_559_662_956_511_601_805_686_950_683_593_75;
const L2L: f64 = 0.282_352_905_630_315_771_225_884_481_750_134_360_255_254_120_68e-12;

/// SLEEF's coefficients of `e^s − 1 − s` divided by `s²`, highest first.
const POLY: [f64; 11] = [
    2.088_606_211_072_836_875_363_41e-9,
    2.511_129_308_928_765_186_106_61e-8,
    2.755_739_112_349_004_718_933_38e-7,
    2.755_723_629_119_288_276_294_23e-6,
    2.480_158_715_923_547_299_879_1e-5,
    0.000_198_412_698_960_509_205_564_975,
    0.001_388_888_888_897_744_922_079_62,
    0.008_333_333_333_316_527_216_649_84,
    0.041_666_666_666_666_504_759_142_2,
    0.166_666_666_666_666_851_703_837,
    0.5,
];

/// Replaces each `x` by `e^x`.
#[inline]
pub fn exp_in_place(x: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the processor has the two features the function is
            // compiled for (checked just above).
            unsafe { exp_avx2_fma(x) };
            return;
        }
    }
    x.iter_mut().for_each(|v| *v = v.exp());
}

/// The lanes' loop, compiled with AVX2 and FMA so that LLVM vectorizes it
/// and `mul_add` is one instruction.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn exp_avx2_fma(x: &mut [f64]) {
    // A plain loop over an inlined, branch-free kernel: LLVM's loop
    // vectorizer makes it four lanes wide (a closure or `array::map` here
    // was not inlined, and `mul_add` became a call).
    for v in x.iter_mut() {
        *v = exp_kernel(*v);
    }
}

/// One lane, branch-free (the selects become blends).
#[inline(always)]
fn exp_kernel(d: f64) -> f64 {
    // Clamped so that the integer conversion below is defined; the
    // out-of-range cases are selected at the end.
    let dc = d.clamp(UNDERFLOW - 1.0, OVERFLOW + 1.0);
    let q = (dc * R_LN2).round_ties_even();
    let s = q.mul_add(-L2U, dc);
    let s = q.mul_add(-L2L, s);
    // The polynomial by Estrin's scheme (depth 4 rather than Horner's 10:
    // the latency of one lane, not the number of operations, bounds a
    // short batch).
    let c = |k: usize| POLY[10 - k];
    let s2 = s * s;
    let s4 = s2 * s2;
    let s8 = s4 * s4;
    let p01 = c(1).mul_add(s, c(0));
    let p23 = c(3).mul_add(s, c(2));
    let p45 = c(5).mul_add(s, c(4));
    let p67 = c(7).mul_add(s, c(6));
    let p89 = c(9).mul_add(s, c(8));
    let p03 = p23.mul_add(s2, p01);
    let p47 = p67.mul_add(s2, p45);
    let p8a = c(10).mul_add(s2, p89);
    let p07 = p47.mul_add(s4, p03);
    let u = p8a.mul_add(s8, p07);
    let u = (s * s).mul_add(u, s) + 1.0;
    // 2^q as 2^q1 · 2^(q − q1), each exact, with q1 = ⌊q/2⌋ formed in
    // floating point: AVX2 has no conversion from doubles to 64-bit
    // integers, and a scalar one per lane would undo the vectorization.
    let q1 = (q * 0.5).floor();
    let r = u * pow2(q1) * pow2(q - q1);
    let r = if d > OVERFLOW { f64::INFINITY } else { r };
    let r = if d < UNDERFLOW { 0.0 } else { r };
    if d.is_nan() {
        d
    } else {
        r
    }
}

/// `2^k` for an integer-valued `k` in `[−1022, 1023]`: adding `2^52` puts
/// `k + 1023` in the low bits of the sum, which then become the exponent.
#[inline(always)]
fn pow2(k: f64) -> f64 {
    const TWO_52: f64 = 4_503_599_627_370_496.0;
    let biased = ((k + 1023.0) + TWO_52).to_bits() - TWO_52.to_bits();
    f64::from_bits(biased << 52)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place (of the larger), for finite
    /// positive values.
    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        let scale = a.abs().max(b.abs());
        // The spacing of doubles at `scale`; at least the subnormal step.
        let ulp = (f64::from_bits(scale.to_bits() + 1) - scale).max(f64::from_bits(1));
        (a - b).abs() / ulp
    }

    fn check(xs: &[f64]) -> f64 {
        let mut got = xs.to_vec();
        exp_in_place(&mut got);
        let mut worst: f64 = 0.0;
        for (&x, &g) in xs.iter().zip(&got) {
            let want = x.exp();
            assert!(
                (g.is_nan() && want.is_nan()) || g == want || ulps(g, want) <= 1.0,
                "exp({x:e}) = {g:e}, f64::exp gives {want:e} ({} ulps)",
                ulps(g, want)
            );
            if want.is_finite() && g.is_finite() {
                worst = worst.max(ulps(g, want));
            }
        }
        worst
    }

    #[test]
    fn within_one_ulp_of_f64_exp_over_the_whole_range() {
        // A deterministic sweep of the range where e^x is finite and
        // nonzero, with irrational spacing, plus small arguments.
        let mut xs = Vec::new();
        let (lo, hi) = (-745.0, 709.7);
        let n = 200_003;
        for k in 0..n {
            xs.push(lo + (hi - lo) * ((k as f64 * 0.618_033_988_749_894_9) % 1.0));
        }
        for k in 0..20_000 {
            xs.push((k as f64 - 10_000.0) * 1e-4 * std::f64::consts::SQRT_2);
        }
        let worst = check(&xs);
        assert!(worst <= 1.0, "worst {worst} ulps");
    }

    #[test]
    fn edge_values() {
        let xs = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e-300,
            -1e-300,
            709.78,
            709.79,
            710.0,
            1e300,
            f64::INFINITY,
            -708.0,
            -740.0,
            -745.1,
            -745.2,
            -746.0,
            -1e300,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        check(&xs);
        let mut got = xs.to_vec();
        exp_in_place(&mut got);
        assert_eq!(got[0], 1.0);
        assert_eq!(got[1], 1.0);
        assert_eq!(got[8], f64::INFINITY);
        assert_eq!(got[9], f64::INFINITY);
        assert_eq!(got[10], f64::INFINITY);
        assert!(
            got[12] > 0.0 && got[12] < f64::MIN_POSITIVE,
            "subnormal e^-740 = {:e}",
            got[12]
        );
        assert_eq!(got[15], 0.0);
        assert_eq!(got[16], 0.0);
        assert_eq!(got[17], 0.0);
        assert!(got[18].is_nan());
    }

    #[test]
    fn every_length_gives_the_same_values_as_one_at_a_time() {
        // The lanes and the remainder take the same kernel.
        let xs: Vec<f64> = (0..11).map(|k| -3.0 + 0.77 * k as f64).collect();
        for len in 0..=xs.len() {
            let mut all = xs[..len].to_vec();
            exp_in_place(&mut all);
            for (k, &x) in xs[..len].iter().enumerate() {
                let mut one = [x];
                exp_in_place(&mut one);
                assert_eq!(all[k].to_bits(), one[0].to_bits(), "length {len}, k {k}");
            }
        }
    }
}
