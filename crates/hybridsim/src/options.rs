//! Option structs with documented defaults, validated once when a run starts.
//!
//! Notation: `rtol` and `atol` are the relative and absolute tolerances of the
//! local error test `‖err_i / (atol_i + rtol_i·max(|y_i|, |y_new_i|))‖_rms ≤ 1`;
//! `h` is a step size, `h_max` its upper bound, `h0` the first step.

use crate::method::{self, StepMethod};
use thiserror::Error;

/// A tolerance given once for all components or once per component.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[cfg_attr(feature = "serde", serde(untagged))]
#[non_exhaustive]
pub enum Tolerance {
    /// The same value for every component.
    Scalar(f64),
    /// One value per state component.
    PerComponent(Vec<f64>),
}

impl Tolerance {
    /// The tolerance of component `i` (callers have validated the length).
    #[inline]
    pub fn get(&self, i: usize) -> f64 {
        match self {
            Tolerance::Scalar(v) => *v,
            Tolerance::PerComponent(v) => v[i],
        }
    }

    /// The largest value (the scalar itself; NaN for an empty list).
    pub fn max(&self) -> f64 {
        match self {
            Tolerance::Scalar(v) => *v,
            Tolerance::PerComponent(v) => v.iter().copied().fold(f64::NAN, f64::max),
        }
    }

    /// Expands to one value per component.
    pub fn expand(&self, dim: usize) -> Vec<f64> {
        (0..dim).map(|i| self.get(i)).collect()
    }

    fn validate(&self, name: &'static str, dim: usize, allow_zero: bool) -> Result<(), OptionsError> {
        let values: &[f64] = match self {
            Tolerance::Scalar(v) => std::slice::from_ref(v),
            Tolerance::PerComponent(v) => {
                if v.len() != dim {
                    return Err(OptionsError::ToleranceLength {
                        field: name,
                        expected: dim,
                        found: v.len(),
                    });
                }
                v
            }
        };
        for &v in values {
            let ok = v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0));
            if !ok {
                return Err(OptionsError::Invalid {
                    field: name,
                    expected: if allow_zero {
                        "a finite number ≥ 0"
                    } else {
                        "a finite number > 0"
                    },
                    value: v,
                });
            }
        }
        Ok(())
    }
}

/// The integration method, by name (`"method"` in option files). Each
/// name is a type of [`crate::method`]; [`Method::build`] is the one
/// place that maps one to the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
#[non_exhaustive]
pub enum Method {
    /// Dormand–Prince 5(4), 7 stages (6 per step with FSAL), with Hairer's
    /// fourth-order dense output (`dopri5.f`). The default.
    #[default]
    Dopri5,
    /// Dormand–Prince 8(5,3), 12 stages per step, with the seventh-order
    /// dense output of `dop853.f` (3 more stages, only for steps whose
    /// dense output is read). Fewer steps at tight tolerances.
    Dop853,
    /// Radau IIA of order 5 (`radau5.f`), implicit, for stiff flows: Newton
    /// iterations with the Jacobian from the model or finite differences,
    /// the collocation polynomial as dense output.
    Radau5,
    /// Rodas5P, a Rosenbrock method of order 5 for stiff flows: one
    /// Jacobian and one LU per step, no Newton iteration; cheaper than
    /// Radau IIA at moderate tolerances.
    Rodas5p,
    /// DP5 while the flow is not stiff, Radau IIA while it is, switching
    /// between steps (Hairer's stiffness test).
    Auto,
}

impl Method {
    /// Every method, in the order of the documentation.
    pub const ALL: [Method; 5] = [
        Method::Dopri5,
        Method::Dop853,
        Method::Radau5,
        Method::Rodas5p,
        Method::Auto,
    ];

    /// The name used in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            Method::Dopri5 => "dopri5",
            Method::Dop853 => "dop853",
            Method::Radau5 => "radau5",
            Method::Rodas5p => "rodas5p",
            Method::Auto => "auto",
        }
    }

    /// Whether the method solves linear systems with the flow's Jacobian
    /// (for all of its steps or, for `auto`, for some).
    pub fn is_implicit(self) -> bool {
        matches!(self, Method::Radau5 | Method::Rodas5p | Method::Auto)
    }

    /// The method's type, for states of dimension `dim` under `control`
    /// (whose `h_max` has been resolved to `h_max`).
    pub fn build(self, dim: usize, control: &StepControl, h_max: f64) -> Box<dyn StepMethod> {
        // Radau's Newton tolerance follows the tightest relative tolerance.
        let rtol = (0..dim).map(|i| control.rtol.get(i)).fold(f64::INFINITY, f64::min);
        // (A state of dimension 0 has no Newton iteration to tune.)
        let rtol = if rtol.is_finite() { rtol } else { 1.0 };
        match self {
            Method::Dopri5 => Box::new(method::Dopri5::new(dim, h_max)),
            Method::Dop853 => Box::new(method::Dop853::new(dim, h_max)),
            Method::Radau5 => Box::new(method::Radau5::new(dim, rtol)),
            Method::Rodas5p => Box::new(method::Rodas5p::new(dim)),
            Method::Auto => Box::new(method::Auto::new(dim, h_max, rtol)),
        }
    }
}

/// Step-size control of the stepper.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct StepControl {
    /// The integration method (default `dopri5`).
    pub method: Method,
    /// Relative tolerance (default 1e-8).
    pub rtol: Tolerance,
    /// Absolute tolerance (default 1e-10).
    pub atol: Tolerance,
    /// Largest step size (default: unbounded, i.e. the length of the run).
    pub h_max: Option<f64>,
    /// First step size (default: Hairer's automatic estimate).
    pub h0: Option<f64>,
    /// Largest number of attempted steps in one run (default 1 000 000).
    pub max_steps: u64,
}

impl Default for StepControl {
    fn default() -> Self {
        StepControl {
            method: Method::Dopri5,
            rtol: Tolerance::Scalar(1e-8),
            atol: Tolerance::Scalar(1e-10),
            h_max: None,
            h0: None,
            max_steps: 1_000_000,
        }
    }
}

impl StepControl {
    /// Checks every field against the state dimension `dim`.
    pub fn validate(&self, dim: usize) -> Result<(), OptionsError> {
        self.rtol.validate("rtol", dim, false)?;
        self.atol.validate("atol", dim, true)?;
        // A zero rtol with a zero atol would make the error weights vanish.
        for i in 0..dim {
            if self.rtol.get(i) < 100.0 * f64::EPSILON {
                return Err(OptionsError::Invalid {
                    field: "rtol",
                    expected: "a value ≥ 100·machine epsilon (2.2e-14)",
                    value: self.rtol.get(i),
                });
            }
        }
        positive_opt("h_max", self.h_max)?;
        positive_opt("h0", self.h0)?;
        if self.max_steps == 0 {
            return Err(OptionsError::Invalid {
                field: "max_steps",
                expected: "at least 1",
                value: 0.0,
            });
        }
        Ok(())
    }
}

/// Event detection, event iteration and Zeno detection.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct EventOptions {
    /// Points per step at which guards are sampled on the dense output, the
    /// step end included (default 3). A parabola through consecutive samples
    /// also flags a pair of crossings hidden between two samples.
    pub interp_points: usize,
    /// Jumps allowed at one instant before the run stops with `Chattering`
    /// (default 100).
    pub max_jumps_per_instant: u64,
    /// Largest number of jumps in one run (default: as many as fit in
    /// [`MEMORY_BUDGET`] bytes of event log for the model's state).
    pub max_jumps: Option<u64>,
    /// Zeno test: the run stops when the intervals between jump instants have
    /// decreased monotonically by at least this factor overall (default 1e-6)…
    pub zeno_shrink: f64,
    /// …over at least this many consecutive intervals (default 5).
    pub zeno_min_intervals: usize,
    /// Iteration limit of the root refinement of one guard (default 200).
    pub max_root_iterations: usize,
    /// The zero band of crossing guards: values with `|g| ≤ guard_atol`
    /// count as zero and keep their side (default: the solver's largest
    /// `atol`, the noise level of a state near zero; a guard at rest on its
    /// surface takes a side only outside
    /// [`crate::locator::REST_BAND`] times the band, since the dense
    /// output of a state at rest overshoots by tens of times `atol` inside a
    /// step across a kink of the flow). Events are located at the zero of
    /// `g`. A guard in other units sets its own band (`Guard::with_atol`,
    /// `guard_atol` on a JSON edge). The band must stay below the smallest
    /// excursion that matters: a ball's last bounces before the Zeno test
    /// stops it rise less than 1e-11 m from 10 m.
    pub guard_atol: Option<f64>,
}

impl Default for EventOptions {
    fn default() -> Self {
        EventOptions {
            interp_points: 3,
            max_jumps_per_instant: 100,
            max_jumps: None,
            zeno_shrink: 1e-6,
            zeno_min_intervals: 5,
            max_root_iterations: 200,
            guard_atol: None,
        }
    }
}

impl EventOptions {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), OptionsError> {
        if self.interp_points == 0 || self.interp_points > 1000 {
            return Err(OptionsError::Invalid {
                field: "interp_points",
                expected: "an integer from 1 to 1000",
                value: self.interp_points as f64,
            });
        }
        if self.max_jumps_per_instant == 0 {
            return Err(OptionsError::Invalid {
                field: "max_jumps_per_instant",
                expected: "at least 1",
                value: 0.0,
            });
        }
        if !(self.zeno_shrink > 0.0 && self.zeno_shrink < 1.0) {
            return Err(OptionsError::Invalid {
                field: "zeno_shrink",
                expected: "a number in (0, 1)",
                value: self.zeno_shrink,
            });
        }
        if self.zeno_min_intervals < 2 {
            return Err(OptionsError::Invalid {
                field: "zeno_min_intervals",
                expected: "at least 2",
                value: self.zeno_min_intervals as f64,
            });
        }
        if let Some(a) = self.guard_atol {
            if !(a.is_finite() && a >= 0.0) {
                return Err(OptionsError::Invalid {
                    field: "guard_atol",
                    expected: "a finite number ≥ 0",
                    value: a,
                });
            }
        }
        if self.max_root_iterations < 10 {
            return Err(OptionsError::Invalid {
                field: "max_root_iterations",
                expected: "at least 10",
                value: self.max_root_iterations as f64,
            });
        }
        Ok(())
    }
}

/// What the trace records.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct OutputOptions {
    /// Record a sample at every accepted step (default true).
    pub steps: bool,
    /// Spacing of a fixed output grid `t0 + k·dt`, sampled from the dense
    /// output without extra right-hand-side evaluations (default: none).
    pub dt: Option<f64>,
    /// Interior points per step from the dense output, evenly spaced, for
    /// smooth plots of long steps (MATLAB's `Refine`; default 0).
    pub refine: usize,
    /// Most samples the trajectory may hold (default: as many as fit in
    /// [`MEMORY_BUDGET`] bytes for the model's state; checked while the run
    /// records, so that `refine` with many steps stops with an error instead
    /// of exhausting memory).
    pub max_samples: Option<u64>,
    /// Times at which the dense output is sampled (kind `grid`), ascending,
    /// within the run (default: none). Like SciPy's `t_eval`.
    pub t_eval: Vec<f64>,
    /// Whether events record the states `y(t⁻)` and `y(t⁺)` (default
    /// `all`; `none` for large states, whose events then cost a few bytes).
    pub event_states: EventStates,
    /// Keep the samples in the returned trace's trajectory (default true).
    /// `false`: they go only to the sink of [`crate::Simulation::with_sink`] (with
    /// `--out`, to `trajectory.csv` as the run goes), so that a run of any
    /// length needs memory only for its events; figures drawn from samples
    /// are then left out.
    pub in_memory: bool,
    /// Keep every step's interpolant, so that the trace answers
    /// [`crate::Trace::at`] anywhere in the run (default false; costs
    /// `8·(5 or 8)·dim` bytes per step).
    pub dense: bool,
}

/// Which states an event records.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
#[non_exhaustive]
pub enum EventStates {
    /// `y(t⁻)` and `y(t⁺)`.
    #[default]
    All,
    /// Neither.
    None,
    /// These components of both, in this order (scenario files name them:
    /// `"event_states": ["x1", "theta"]`).
    Components(Vec<usize>),
}

/// The memory a run may fill with recorded samples and events by default,
/// in bytes: samples (`8·(dim + 2)` bytes each) and events (`16·dim + 256`)
/// beyond it stop the run with an error rather than exhaust the machine.
pub const MEMORY_BUDGET: f64 = 2e9;

/// The default sample limit for a state of dimension `dim`.
pub fn default_max_samples(dim: usize) -> u64 {
    (MEMORY_BUDGET / (8.0 * (dim as f64 + 2.0))) as u64
}

/// The default jump limit for a state of dimension `dim`.
pub fn default_max_jumps(dim: usize) -> u64 {
    (MEMORY_BUDGET / (16.0 * dim as f64 + 256.0)) as u64
}

impl Default for OutputOptions {
    fn default() -> Self {
        OutputOptions {
            steps: true,
            dt: None,
            refine: 0,
            max_samples: None,
            t_eval: Vec::new(),
            event_states: EventStates::All,
            in_memory: true,
            dense: false,
        }
    }
}

/// Most grid points one run may ask for (a guard against a `dt` that would
/// exhaust memory).
pub const MAX_GRID_POINTS: f64 = 1e7;

impl OutputOptions {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), OptionsError> {
        positive_opt("dt", self.dt)?;
        if self.refine > 100 {
            return Err(OptionsError::Invalid {
                field: "refine",
                expected: "an integer from 0 to 100",
                value: self.refine as f64,
            });
        }
        for (k, &t) in self.t_eval.iter().enumerate() {
            if !t.is_finite() || (k > 0 && t <= self.t_eval[k - 1]) {
                return Err(OptionsError::Invalid {
                    field: "t_eval",
                    expected: "finite times in increasing order",
                    value: t,
                });
            }
        }
        Ok(())
    }

    /// Checks that the grid over the run `[t0, t_end]` stays within
    /// [`MAX_GRID_POINTS`] and that `t_eval` lies in it.
    pub fn validate_span(&self, t0: f64, t_end: f64) -> Result<(), OptionsError> {
        let span = t_end - t0;
        if let Some(&t) = self.t_eval.iter().find(|&&t| t < t0 || t > t_end) {
            return Err(OptionsError::Invalid {
                field: "t_eval",
                expected: "times within the run [t0, t_end]",
                value: t,
            });
        }
        if self.t_eval.len() as f64 > MAX_GRID_POINTS {
            return Err(OptionsError::Invalid {
                field: "t_eval",
                expected: "at most 10 000 000 times",
                value: self.t_eval.len() as f64,
            });
        }
        match self.dt {
            Some(dt) if span / dt > MAX_GRID_POINTS => Err(OptionsError::Invalid {
                field: "dt",
                expected: "large enough for at most 10 000 000 grid points over the run",
                value: dt,
            }),
            _ => Ok(()),
        }
    }
}

/// All options of one simulation run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimOptions {
    /// Step-size control.
    pub step: StepControl,
    /// Events.
    pub events: EventOptions,
    /// Recording.
    pub output: OutputOptions,
}

impl SimOptions {
    /// Checks every field against the state dimension `dim`.
    pub fn validate(&self, dim: usize) -> Result<(), OptionsError> {
        self.step.validate(dim)?;
        self.events.validate()?;
        self.output.validate()?;
        // Event states name components of this state: one it does not have
        // is an error, never a state silently left out.
        if let EventStates::Components(idx) = &self.output.event_states {
            if let Some(&i) = idx.iter().find(|&&i| i >= dim) {
                return Err(OptionsError::Invalid {
                    field: "event_states",
                    expected: "indices of the state's components (below its dimension)",
                    value: i as f64,
                });
            }
        }
        Ok(())
    }
}

fn positive_opt(field: &'static str, v: Option<f64>) -> Result<(), OptionsError> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(OptionsError::Invalid {
            field,
            expected: "a finite number > 0",
            value: x,
        }),
        _ => Ok(()),
    }
}

/// An option value outside its domain.
#[derive(Debug, Clone, PartialEq, Error)]
// Exhaustive: the scenario loader names the field of every variant.
pub enum OptionsError {
    /// A field with a value outside its domain.
    #[error("`{field}` must be {expected}, found {value}")]
    Invalid {
        /// The field's name.
        field: &'static str,
        /// What was expected.
        expected: &'static str,
        /// What was found.
        value: f64,
    },
    /// A per-component tolerance of the wrong length.
    #[error("`{field}` must have one value per state component ({expected}), found {found}")]
    ToleranceLength {
        /// The field's name.
        field: &'static str,
        /// The state dimension.
        expected: usize,
        /// The length given.
        found: usize,
    },
}
