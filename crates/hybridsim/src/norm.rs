//! Numerics shared by the stepper: the weighted RMS error norm and Hairer's
//! automatic initial step (`dopri5.f`, `HINIT`).

/// `sqrt(mean((e_i / (atol_i + rtol_i·max(|y_i|, |z_i|)))²))`: the norm in
/// which a local error `e` is accepted when it is at most 1.
#[inline]
pub fn weighted_rms(e: &[f64], y: &[f64], z: &[f64], rtol: &[f64], atol: &[f64]) -> f64 {
    let mut sum = 0.0;
    for i in 0..e.len() {
        let sc = atol[i] + rtol[i] * y[i].abs().max(z[i].abs());
        let q = e[i] / sc;
        sum += q * q;
    }
    (sum / e.len().max(1) as f64).sqrt()
}

/// Hairer's estimate of a first step for a method of order `order`, from
/// `f0 = f(t0, y0)`; it makes one more right-hand-side evaluation, into
/// `f1`, with `y1` as scratch. The result is at most `h_max`.
#[allow(clippy::too_many_arguments)]
pub fn initial_step<F: FnMut(f64, &[f64], &mut [f64])>(
    rhs: &mut F,
    t0: f64,
    y0: &[f64],
    f0: &[f64],
    y1: &mut [f64],
    f1: &mut [f64],
    rtol: &[f64],
    atol: &[f64],
    order: u32,
    h_max: f64,
) -> f64 {
    // Hairer's absolute constants (1e-6) assume |t0| of order 1: far out
    // on the time axis a step must also be a thousand of its smallest steps
    // (16·ε·|t|), or it would not move t at all.
    let floor = 1024.0 * f64::EPSILON * t0.abs();
    let (mut dnf, mut dny) = (0.0, 0.0);
    for i in 0..y0.len() {
        let sk = atol[i] + rtol[i] * y0[i].abs();
        dnf += (f0[i] / sk).powi(2);
        dny += (y0[i] / sk).powi(2);
    }
    let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
        1e-6
    } else {
        (dny / dnf).sqrt() * 0.01
    };
    h = h.max(floor).min(h_max);
    for i in 0..y0.len() {
        y1[i] = y0[i] + h * f0[i];
    }
    rhs(t0 + h, y1, f1);
    let mut der2: f64 = 0.0;
    for i in 0..y0.len() {
        let sk = atol[i] + rtol[i] * y0[i].abs();
        der2 += ((f1[i] - f0[i]) / sk).powi(2);
    }
    let der2 = der2.sqrt() / h;
    let der12 = der2.abs().max(dnf.sqrt());
    let h1 = if der12 <= 1e-15 {
        (h * 1e-3).max(1e-6)
    } else {
        (0.01 / der12).powf(1.0 / order as f64)
    };
    let h = (100.0 * h).min(h1).max(floor).min(h_max);
    if h.is_finite() && h > 0.0 {
        h
    } else {
        1e-6_f64.max(floor).min(h_max)
    }
}
