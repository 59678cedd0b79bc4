//! The explicit methods' PI step-size controller (Hairer's, as in
//! `dopri5.f` and `dop853.f`).
//!
//! A port of `ode_solvers::controller::Controller` (0.6), operation for
//! operation, so that every step size is the same bit for bit: the engine
//! crate depends on nalgebra alone, and `ode_solvers` brings serde and its
//! own integrators with it. `ode_solvers` stays the independent integrator
//! that tests and benches compare with.

/// Hairer's PI controller: the new step is `h / fac` with
/// `fac = err^α · err_old^(−β) / safety`, clamped to the step-ratio bounds;
/// after a rejection the next accepted step does not grow.
#[derive(Debug, Clone)]
pub struct PiController {
    alpha: f64,
    beta: f64,
    /// `1 / fac_min`: the largest shrink divisor.
    facc1: f64,
    /// `1 / fac_max`: the smallest divisor (largest growth).
    facc2: f64,
    /// The previous accepted error norm, at least 1e-4.
    fac_old: f64,
    h_max: f64,
    reject: bool,
    safety: f64,
}

impl PiController {
    /// A controller with exponents `alpha` and `beta`, step ratios in
    /// `[fac_min, fac_max]`, steps of at most `h_max` and safety factor
    /// `safety` (time runs forward).
    pub fn new(alpha: f64, beta: f64, fac_max: f64, fac_min: f64, h_max: f64, safety: f64) -> Self {
        PiController {
            alpha,
            beta,
            facc1: 1.0 / fac_min,
            facc2: 1.0 / fac_max,
            fac_old: 1.0e-4,
            h_max: h_max.abs(),
            reject: false,
            safety,
        }
    }

    /// Whether a step of size `h` with error norm `err` is accepted; sets
    /// `h_new` to the next step size either way.
    pub fn accept(&mut self, err: f64, h: f64, h_new: &mut f64) -> bool {
        let fac11 = err.powf(self.alpha);
        let mut fac = fac11 * self.fac_old.powf(-self.beta);
        fac = self.facc2.max(self.facc1.min(fac / self.safety));
        *h_new = h / fac;
        if err <= 1.0 {
            self.fac_old = err.max(1.0e-4);
            if h_new.abs() > self.h_max {
                *h_new = self.h_max;
            }
            if self.reject {
                *h_new = h_new.abs().min(h.abs());
            }
            self.reject = false;
            true
        } else {
            *h_new = h / self.facc1.min(fac11 / self.safety);
            self.reject = true;
            false
        }
    }
}
