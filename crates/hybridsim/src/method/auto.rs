//! `auto`: DP5 while the flow is not stiff, Radau IIA while it is. The
//! switch happens only between accepted steps, so each step's dense output
//! is the one of the method that took it and event location does not notice.
//!
//! To stiff: Hairer's test in `dopri5.f` — `h·|λ|` estimated from the last
//! two stages above 3.25 (DP5's stability boundary) in 15 accepted steps
//! without 6 in a row below it. Back: when Radau's accepted steps stay, for
//! 15 steps in a row, below the step at which DP5 would be stable,
//! `3.3/‖J‖∞` (`‖J‖∞` bounds the spectral radius from above, so the test
//! never switches back while DP5 would be limited by stability).

use super::{AcceptedStep, Attempt, Dopri5, Radau5, StepMethod, System, TrialOut, TrialPoint};
use crate::dense::DenseOutput;
use crate::step::{StepError, StepStats};

/// DP5's stability boundary on the negative real axis, roughly.
const STABILITY_LIMIT: f64 = 3.3;
/// `dopri5.f`'s `h·|λ|` above which a step counts as stiff.
const STIFF_RATIO: f64 = 3.25;
/// Stiff steps that make the flow stiff, non-stiff ones in a row that
/// clear the count (`dopri5.f`: 15 and 6).
const STIFF_STEPS: u32 = 15;
const CLEAR_STEPS: u32 = 6;
/// Radau steps in a row within DP5's stability that make the flow non-stiff.
const NONSTIFF_STEPS: u32 = 15;

/// DP5 and Radau IIA, switching as the flow's stiffness changes.
pub struct Auto {
    explicit: Dopri5,
    implicit: Radau5,
    /// Which method takes the next step.
    stiff: bool,
    /// Which method took the last accepted step (its dense output).
    last_stiff: bool,
    stiff_hits: u32,
    clear_run: u32,
    nonstiff_run: u32,
}

impl Auto {
    /// `auto` for states of dimension `dim`, steps of at most `h_max`, and
    /// Radau's Newton tolerance from `rtol`.
    pub fn new(dim: usize, h_max: f64, rtol: f64) -> Self {
        Auto {
            explicit: Dopri5::new(dim, h_max),
            implicit: Radau5::new(dim, rtol),
            stiff: false,
            last_stiff: false,
            stiff_hits: 0,
            clear_run: 0,
            nonstiff_run: 0,
        }
    }
}

impl StepMethod for Auto {
    fn name(&self) -> &'static str {
        "auto"
    }

    fn order(&self) -> u32 {
        self.explicit.order()
    }

    fn attempt(
        &mut self,
        sys: &mut dyn System,
        p: &TrialPoint<'_>,
        out: TrialOut<'_>,
        stats: &mut StepStats,
    ) -> Result<Attempt, StepError> {
        if !self.stiff {
            let reborrowed = TrialOut {
                y_new: &mut *out.y_new,
                f_new: &mut *out.f_new,
            };
            let attempt = self.explicit.attempt(sys, p, reborrowed, stats)?;
            if let Attempt::Accepted { .. } = attempt {
                self.last_stiff = false;
                if self.explicit.stiffness(p.h, out.y_new, out.f_new) > STIFF_RATIO {
                    self.clear_run = 0;
                    self.stiff_hits += 1;
                    if self.stiff_hits >= STIFF_STEPS {
                        self.stiff = true;
                        self.stiff_hits = 0;
                        self.implicit.reset();
                        stats.method_switches += 1;
                    }
                } else {
                    self.clear_run += 1;
                    if self.clear_run >= CLEAR_STEPS {
                        self.stiff_hits = 0;
                    }
                }
            }
            return Ok(attempt);
        }
        let attempt = self.implicit.attempt(sys, p, out, stats)?;
        if let Attempt::Accepted { h_next, .. } = attempt {
            self.last_stiff = true;
            stats.implicit_steps += 1;
            let explicit_stable = self
                .implicit
                .jacobian_norm()
                .map_or(f64::INFINITY, |norm| STABILITY_LIMIT / norm.max(f64::MIN_POSITIVE));
            if p.h.abs() < explicit_stable {
                self.nonstiff_run += 1;
                if self.nonstiff_run >= NONSTIFF_STEPS {
                    self.stiff = false;
                    self.nonstiff_run = 0;
                    stats.method_switches += 1;
                    // DP5 needs f at the new point, which the stepper
                    // evaluates for Radau anyway; its step proposal is Radau's.
                    return Ok(Attempt::Accepted { h_next, fsal: false });
                }
            } else {
                self.nonstiff_run = 0;
            }
        }
        Ok(attempt)
    }

    fn dense(&mut self, sys: &mut dyn System, step: &AcceptedStep<'_>, dense: &mut DenseOutput) {
        if self.last_stiff {
            self.implicit.dense(sys, step, dense)
        } else {
            self.explicit.dense(sys, step, dense)
        }
    }

    fn estimate_step_at_restart(&self) -> bool {
        self.stiff
    }

    fn reset(&mut self) {
        self.explicit.reset();
        self.implicit.reset();
    }
}
