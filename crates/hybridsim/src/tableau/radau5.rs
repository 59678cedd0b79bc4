//! The 3-stage Radau IIA method of order 5 (Hairer & Wanner, *Solving ODEs
//! II*, IV.8; `radau5.f`), in the transformed form its Newton iteration
//! uses: `A⁻¹ = T·diag(μ_r, [[α, −β], [β, α]])·T⁻¹` decouples the stage
//! system into one real and one complex linear system of dimension `n`.

#![allow(clippy::excessive_precision)] // the digits as Hairer and SciPy publish them

/// `√6`.
const S6: f64 = 2.449_489_742_783_178;

/// Nodes `c_i`: `(4 − √6)/10`, `(4 + √6)/10`, 1.
pub const C: [f64; 3] = [(4.0 - S6) / 10.0, (4.0 + S6) / 10.0, 1.0];

/// Weights of the embedded error estimate `(E·Z)/h` (`radau5.f`'s
/// `DD1..DD3`): `(−13 − 7√6)/3`, `(−13 + 7√6)/3`, `−1/3`.
pub const E: [f64; 3] = [(-13.0 - 7.0 * S6) / 3.0, (-13.0 + 7.0 * S6) / 3.0, -1.0 / 3.0];

/// The real eigenvalue of `A⁻¹`: `3 + 3^{2/3} − 3^{1/3}`.
pub const MU_REAL: f64 = 3.637_834_252_744_496;

/// The complex pair of `A⁻¹`, `α ∓ iβ`: `α = 3 + (3^{1/3} − 3^{2/3})/2`.
pub const MU_COMPLEX_RE: f64 = 2.681_082_873_627_752_3;
/// `β = (3^{5/6} + 3^{7/6})/2`; the iteration uses `α − iβ`.
pub const MU_COMPLEX_IM: f64 = -3.050_430_199_247_411;

/// `T`: the stage increments `Z = T·W`.
pub const T: [[f64; 3]; 3] = [
    [
        0.094_438_762_488_975_24,
        -0.141_255_295_020_954_21,
        0.030_029_194_105_147_42,
    ],
    [
        0.250_213_122_965_333_32,
        0.204_129_352_293_799_94,
        -0.382_942_112_757_261_92,
    ],
    [1.0, 1.0, 0.0],
];

/// `T⁻¹`: `W = T⁻¹·Z`.
pub const TI: [[f64; 3]; 3] = [
    [
        4.178_718_591_551_904_28,
        0.327_682_820_761_062_37,
        0.523_376_445_499_449_51,
    ],
    [
        -4.178_718_591_551_904_28,
        -0.327_682_820_761_062_37,
        0.476_623_554_500_550_44,
    ],
    [
        0.502_872_634_945_786_82,
        -2.571_926_949_855_605_22,
        0.596_039_204_828_224_92,
    ],
];

/// The collocation polynomial in monomial form: with `x = (t − t0)/h`,
/// `u(t) = y0 + Σ_j x^{j+1}·Σ_i Z_i·P[i][j]`.
pub const P: [[f64; 3]; 3] = [
    [
        13.0 / 3.0 + 7.0 * S6 / 3.0,
        -23.0 / 3.0 - 22.0 * S6 / 3.0,
        10.0 / 3.0 + 5.0 * S6,
    ],
    [
        13.0 / 3.0 - 7.0 * S6 / 3.0,
        -23.0 / 3.0 + 22.0 * S6 / 3.0,
        10.0 / 3.0 - 5.0 * S6,
    ],
    [1.0 / 3.0, -8.0 / 3.0, 10.0 / 3.0],
];

/// Order of the method.
pub const ORDER: u32 = 5;
/// Order of the embedded error estimate (the step-size exponent is 1/4).
pub const ERROR_ORDER: u32 = 3;
