//! The Dormand–Prince 5(4) tableau as data (SciPy `rk.py` style), with the
//! coefficients of Hairer's fourth-order continuous extension (`dopri5.f`).
//!
//! Stage `s` is `k_s = f(t + C[s]·h, y + h·Σ_{j<s} A[s][j]·k_j)`. The seventh
//! stage is evaluated at the new solution (`A[6] = B`), so its derivative is
//! the first stage of the next step (FSAL).
//!
//! The eighth-order pair of `dop853.f` is in [`dop853`], Radau IIA in
//! [`radau5`] and the Rosenbrock method Rodas5P in [`rodas5p`].

pub mod dop853;
pub mod radau5;
pub mod rodas5p;

/// Number of stages.
pub const STAGES: usize = 7;

/// Nodes `c_s`.
pub const C: [f64; STAGES] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];

/// Runge–Kutta matrix `a_sj` (strictly lower triangular).
pub const A: [[f64; STAGES]; STAGES] = [
    [0.0; STAGES],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
        0.0,
    ],
];

/// Fifth-order solution weights `b_s` (the propagated solution).
pub const B: [f64; STAGES] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];

/// Embedded fourth-order weights `b̂_s`.
pub const B_HAT: [f64; STAGES] = [
    5179.0 / 57600.0,
    0.0,
    7571.0 / 16695.0,
    393.0 / 640.0,
    -92097.0 / 339200.0,
    187.0 / 2100.0,
    1.0 / 40.0,
];

/// Error weights `e_s = b_s − b̂_s`, as in `dopri5.f` (exact rationals there).
pub const E: [f64; STAGES] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// Weights `d_s` of the fifth dense-output coefficient (Hairer's `d1..d7`).
pub const D: [f64; STAGES] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// Order of the propagated solution.
pub const ORDER: u32 = 5;
/// Order of the embedded error estimator; the step-size exponent uses it.
pub const ERROR_ORDER: u32 = 4;
