//! The parking scenario's own fields (those besides the common ones of
//! [`hybridsim_io::scenario`]), validated into a ready-to-run supervisor.

use super::control::{brockett, Regulation};
use super::shared::{BoxMode, BoxSupervisor, SharedInit};
use super::{EstimatorInit, GridSupervisor, Parameters, SupervisorMode};
use serde::Deserialize;

/// The fields of a `"model": "parking"` scenario.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ParkingFields {
    /// `"exact"` (12) or `"practical"` (25).
    pub regulation: RegulationName,
    /// The radius `r*` of practical regulation.
    #[serde(default)]
    pub r_star: Option<f64>,
    /// The candidate set.
    pub candidates: Candidates,
    /// The true parameters `p*`.
    pub p_true: Vec<f64>,
    /// `0 < λ < 2`.
    pub lambda: f64,
    /// `h > 0`.
    pub h: f64,
    /// `δ > 0`.
    pub delta: f64,
    /// `π_p(0) ≥ 0` for every candidate.
    pub pi0: f64,
    /// The plant's initial pose `[x1, x2, θ]`.
    pub x0: Vec<f64>,
    /// `"plant"`, `"zero"` or one `[x_p, y_p, z_p]` per candidate.
    pub estimator_init: EstimatorInitField,
}

/// The regulation's name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RegulationName {
    /// Exact regulation.
    Exact,
    /// Practical regulation.
    Practical,
}

/// The candidate set as written.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Candidates {
    /// `{"grid": [[p1 values], [p2 values]]}`.
    Grid([Vec<f64>; 2]),
    /// `{"box": [[a1, b1], [a2, b2]]}`: state sharing (Section 5).
    Box([[f64; 2]; 2]),
}

/// The estimators' start as written.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum EstimatorInitField {
    /// `"plant"` or `"zero"`.
    Named(String),
    /// One `[x_p, y_p, z_p]` per candidate (grid).
    Explicit(Vec<[f64; 3]>),
    /// The 8 shared states `[x̂1, x̂2, x̂3, ŷ1, ŷ2, ẑ1, ẑ2, ẑ3]` (box; for a
    /// grid, each candidate's estimator starts at the box's value at it).
    Shared([f64; 8]),
}

/// A validated parking setup: grid or box.
#[derive(Debug, Clone, PartialEq)]
pub enum Validated {
    /// A finite grid of candidates.
    Grid(ParkingSetup),
    /// A box with state sharing.
    Box(BoxSetup),
}

/// A validated box setup.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxSetup {
    /// The model.
    pub model: BoxSupervisor,
    /// The initial continuous state.
    pub y0: Vec<f64>,
    /// The initial mode: `σ := argmin π(0)` (the corner `(a1, a2)`, since
    /// `π` is constant at `t0`), `s` by rule 2.
    pub mode0: BoxMode,
    /// `π_p(0)`.
    pub pi0: f64,
    /// Warnings for the summary.
    pub warnings: Vec<String>,
}

/// A validated parking setup.
#[derive(Debug, Clone, PartialEq)]
pub struct ParkingSetup {
    /// The model.
    pub model: GridSupervisor,
    /// The initial continuous state.
    pub y0: Vec<f64>,
    /// The initial mode: `σ := argmin π(0)`, `s` by rule 2.
    pub mode0: SupervisorMode,
    /// `π_p(0)`.
    pub pi0: f64,
    /// Warnings for the summary (the theorems' hypotheses that fail).
    pub warnings: Vec<String>,
}

pub use hybridsim_io::registry::{check_state_size, FieldError, FieldErrors, LoadContext};

fn bad(field: &str, message: String) -> FieldError {
    FieldError::new(field, message)
}

fn finite_positive(field: &str, v: f64) -> Result<(), FieldError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(field, format!("must be a finite number > 0, found {v}")))
    }
}

impl ParkingFields {
    /// Validates the fields into a supervisor starting at `t0`. The checks
    /// of independent fields are all made, and all their errors reported.
    pub fn validate(self, ctx: &LoadContext) -> Result<Validated, FieldErrors> {
        let t0 = ctx.t0;
        let mut errors = FieldErrors::collect();
        if !(self.lambda > 0.0 && self.lambda < 2.0) {
            errors.push(bad(
                "lambda",
                format!("must satisfy 0 < lambda < 2, found {}", self.lambda),
            ));
        }
        errors.keep(finite_positive("h", self.h));
        errors.keep(finite_positive("delta", self.delta));
        if self.delta > 0.0 && self.delta < ctx.min_delay() {
            errors.push(bad(
                "delta",
                format!(
                    "{:e} is below the shortest delay this run can tell apart, {:e} (1000 × the event-time resolution at |t| = {})",
                    self.delta,
                    ctx.min_delay(),
                    ctx.t0.abs().max(ctx.t_end.abs())
                ),
            ));
        }
        if !(self.pi0.is_finite() && self.pi0 >= 0.0) {
            errors.push(bad("pi0", format!("must be a finite number ≥ 0, found {}", self.pi0)));
        }
        let law = match (self.regulation, self.r_star) {
            (RegulationName::Exact, None) => Regulation::Exact,
            (RegulationName::Exact, Some(_)) => {
                errors.push(bad("r_star", "applies only to \"regulation\": \"practical\"".into()));
                Regulation::Exact
            }
            (RegulationName::Practical, Some(r)) => {
                errors.keep(finite_positive("r_star", r));
                Regulation::Practical { r_star: r }
            }
            (RegulationName::Practical, None) => {
                errors.push(bad(
                    "r_star",
                    "missing; practical regulation needs the radius r* > 0".into(),
                ));
                Regulation::Exact
            }
        };
        if self.p_true.len() != 2 {
            errors.push(bad(
                "p_true",
                format!("must be [p1*, p2*], found {} values", self.p_true.len()),
            ));
        }
        for (i, &v) in self.p_true.iter().enumerate() {
            errors.keep(finite_positive(&format!("p_true[{i}]"), v));
        }
        if self.x0.len() != 3 {
            errors.push(bad(
                "x0",
                format!("must be [x1, x2, theta], found {} values", self.x0.len()),
            ));
        }
        if let Some(i) = self.x0.iter().position(|v| !v.is_finite()) {
            errors.push(bad(
                &format!("x0[{i}]"),
                format!("must be finite, found {}", self.x0[i]),
            ));
        }
        if self.x0.len() == 3 && self.x0.iter().all(|v| v.is_finite()) {
            // The supervisor works in Brockett coordinates and squares them.
            let b = brockett(self.x0[0], self.x0[1], self.x0[2]);
            if ![b.x, b.y, b.z].iter().all(|v| (v * v).is_finite()) {
                errors.push(bad(
                    "x0",
                    format!(
                        "too large: the Brockett coordinates of this pose ({:e}, {:e}, {:e}) overflow when squared",
                        b.x, b.y, b.z
                    ),
                ));
            }
        }
        match &self.candidates {
            Candidates::Grid([p1s, p2s]) => {
                for (name, values) in [("candidates.grid[0]", p1s), ("candidates.grid[1]", p2s)] {
                    if values.is_empty() {
                        errors.push(bad(name, "must hold at least one value".into()));
                    }
                    for (i, &v) in values.iter().enumerate() {
                        errors.keep(finite_positive(&format!("{name}[{i}]"), v));
                    }
                }
                // Estimated before anything is allocated (3 plant, 3 + 1
                // per candidate, 2 for the circle).
                let n = p1s.len().saturating_mul(p2s.len());
                errors.keep(check_state_size(
                    "candidates.grid",
                    n.saturating_mul(4).saturating_add(5),
                ));
            }
            Candidates::Box(bounds) => {
                for (i, [lo, hi]) in bounds.iter().enumerate() {
                    errors.keep(finite_positive(&format!("candidates.box[{i}][0]"), *lo));
                    if !(hi.is_finite() && hi > lo) {
                        errors.push(bad(
                            &format!("candidates.box[{i}][1]"),
                            format!("must be a finite number greater than {lo}, found {hi}"),
                        ));
                    }
                }
            }
        }
        errors.check()?;
        let p_true = [self.p_true[0], self.p_true[1]];
        let x_u = [self.x0[0], self.x0[1], self.x0[2]];
        let mut warnings = Vec::new();
        if self.pi0 == 0.0 {
            warnings.push("pi0 = 0: the hypothesis π_p(0) > 0 of Theorems 1 and 5 fails (expect chattering)".into());
        }
        let pi0 = self.pi0;
        let params = Parameters {
            p_true,
            lambda: self.lambda,
            h: self.h,
            delta: self.delta,
            law,
            t0,
            pi0,
        };
        match self.candidates {
            Candidates::Grid([p1s, p2s]) => {
                let candidates = GridSupervisor::grid(&p1s, &p2s);
                let init = grid_init(self.estimator_init, &candidates)?;
                if !candidates.contains(&p_true) {
                    warnings.push(format!(
                        "p_true = ({}, {}) is not a candidate of the grid: the hypothesis p* ∈ P of Theorems 1 and 5 fails",
                        p_true[0], p_true[1]
                    ));
                }
                let model = GridSupervisor { candidates, params };
                let y0 = model.initial_state(x_u, &init, pi0);
                finite_start(&y0)?;
                let mode0 = model.initial_mode(x_u, &init, &y0);
                Ok(Validated::Grid(ParkingSetup {
                    model,
                    y0,
                    mode0,
                    pi0,
                    warnings,
                }))
            }
            Candidates::Box(bounds) => {
                let init = match self.estimator_init {
                    EstimatorInitField::Named(s) if s == "plant" => SharedInit::Plant,
                    EstimatorInitField::Named(s) if s == "zero" => SharedInit::Zero,
                    EstimatorInitField::Shared(v) if v.iter().all(|c| c.is_finite()) => SharedInit::Explicit(v),
                    _ => return Err(FieldErrors::from(bad(
                        "estimator_init",
                        "expected \"plant\", \"zero\" or the 8 finite shared states [x̂1, x̂2, x̂3, ŷ1, ŷ2, ẑ1, ẑ2, ẑ3]"
                            .into(),
                    ))),
                };
                if !(0..2).all(|i| p_true[i] >= bounds[i][0] && p_true[i] <= bounds[i][1]) {
                    warnings.push(format!(
                        "p_true = ({}, {}) lies outside the box: the hypothesis p* ∈ P fails",
                        p_true[0], p_true[1]
                    ));
                }
                let (model, y0) = BoxSupervisor::new(bounds, params, x_u, &init);
                finite_start(&y0)?;
                let mode0 = model.mode0(&y0);
                Ok(Validated::Box(BoxSetup {
                    model,
                    y0,
                    mode0,
                    pi0,
                    warnings,
                }))
            }
        }
    }
}

/// The initial state is built from `x0` (Brockett coordinates, estimator
/// errors): a pose so large that it overflows there is an error at `x0`,
/// not at an internal component.
fn finite_start(y0: &[f64]) -> Result<(), FieldError> {
    if y0.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(bad(
            "x0",
            "too large: the initial state derived from this pose (Brockett coordinates, estimator errors) overflows"
                .into(),
        ))
    }
}

/// The grid estimators' start.
fn grid_init(field: EstimatorInitField, candidates: &[[f64; 2]]) -> Result<EstimatorInit, FieldError> {
    let n = candidates.len();
    match field {
        EstimatorInitField::Named(s) if s == "plant" => Ok(EstimatorInit::Plant),
        EstimatorInitField::Named(s) if s == "zero" => Ok(EstimatorInit::Zero),
        EstimatorInitField::Named(s) => Err(bad(
            "estimator_init",
            format!("unknown value \"{s}\"; expected \"plant\", \"zero\" or one [x_p, y_p, z_p] per candidate"),
        )),
        EstimatorInitField::Explicit(v) => {
            if v.len() != n {
                return Err(bad(
                    "estimator_init",
                    format!("must hold one [x_p, y_p, z_p] per candidate ({n}), found {}", v.len()),
                ));
            }
            if let Some(k) = v.iter().position(|e| e.iter().any(|c| !c.is_finite())) {
                return Err(bad(&format!("estimator_init[{k}]"), "must be finite".into()));
            }
            Ok(EstimatorInit::Explicit(v))
        }
        // The 8 shared states of a box: each candidate's estimator starts
        // where the box's would put it, (31): x_p = x̂1 + p1 x̂2 + p2 x̂3,
        // y_p = ŷ1 + p2 ŷ2, z_p = ẑ1 + p1 ẑ2 + p2 ẑ3. The grid then runs the
        // box's system restricted to its points.
        EstimatorInitField::Shared(v) => {
            if let Some(k) = v.iter().position(|c| !c.is_finite()) {
                return Err(bad(&format!("estimator_init[{k}]"), "must be finite".into()));
            }
            Ok(EstimatorInit::Explicit(
                candidates
                    .iter()
                    .map(|&[p1, p2]| {
                        [
                            v[0] + p1 * v[1] + p2 * v[2],
                            v[3] + p2 * v[4],
                            v[5] + p1 * v[6] + p2 * v[7],
                        ]
                    })
                    .collect(),
            ))
        }
    }
}
