//! `"model": "parking"`: the supervisor of Hespanha, Liberzon and Morse, over
//! a grid of candidates or a box with state sharing (fields in
//! [`ParkingFields`]). Its report adds the initial selection as the first
//! event, the switch count, the last switch time, `x_u` and `σ` at the end,
//! the candidate set, `p*` and the warnings of the setup.

use super::config::{BoxSetup, ParkingFields, ParkingSetup, Validated};
use super::figures::{box_charts, charts, switch_times};
use super::shared::BoxMode;
use super::shared::BoxSupervisor;
use super::SupervisorState;
use super::{GridSupervisor, SupervisorMode};
use hybridsim::simulator::{Problem, SetupError};
use hybridsim::sink::Sink;
use hybridsim::trace::Trace;
use hybridsim_io::registry::{
    self, FieldError, FieldErrors, LoadContext, LoadedModel, ModelReport, ModelRun, RunRequest, Setup, TypedModel,
};
use serde::Serialize;
use serde_json::Value;

/// The registry entry.
pub struct ParkingEntry;

/// A scenario of the 1999 supervisor, loaded typed
/// ([`hybridsim_io::scenario::parse_typed`] with [`ParkingEntry`]): its
/// model is the grid or the box setup, without a downcast.
pub type ParkingScenario = hybridsim_io::scenario::Scenario<Validated>;

impl TypedModel for ParkingEntry {
    type Loaded = Validated;

    fn name(&self) -> &'static str {
        "parking"
    }

    fn load_typed(&self, fields: Value, ctx: &LoadContext) -> Result<Validated, FieldErrors> {
        let f: ParkingFields = registry::parse_fields(fields)?;
        f.validate(ctx)
    }
    fn fields_schema(&self) -> Option<Value> {
        Some(hybridsim_io::schema::fields_schema::<ParkingFields>())
    }
}

/// The two supervisors behind one entry: each is a [`Setup`] run by the
/// generic adapter; this only picks the one the file chose.
impl LoadedModel for Validated {
    fn dim(&self) -> usize {
        match self {
            Validated::Grid(g) => LoadedModel::dim(g),
            Validated::Box(b) => LoadedModel::dim(b),
        }
    }
    fn state_names(&self) -> Vec<String> {
        match self {
            Validated::Grid(g) => LoadedModel::state_names(g),
            Validated::Box(b) => LoadedModel::state_names(b),
        }
    }
    fn output_names(&self) -> Vec<String> {
        match self {
            Validated::Grid(g) => LoadedModel::output_names(g),
            Validated::Box(b) => LoadedModel::output_names(b),
        }
    }
    fn unused_fields(&self) -> Vec<FieldError> {
        match self {
            Validated::Grid(g) => LoadedModel::unused_fields(g),
            Validated::Box(b) => LoadedModel::unused_fields(b),
        }
    }
    fn run(&self, request: &RunRequest<'_>, stream: &mut dyn Sink<Value>) -> Result<ModelRun, SetupError> {
        match self {
            Validated::Grid(g) => g.run(request, stream),
            Validated::Box(b) => b.run(request, stream),
        }
    }
}

/// The plant's state names; `R − r*` and `z` follow under practical
/// regulation.
const PLANT: [&str; 3] = ["x1", "x2", "theta"];
const CIRCLE: [&str; 2] = ["R_minus_r_star", "z"];

/// The box's shared state: S0..S7 hold the coefficient form, then (after
/// the event `change_of_variables`) the minimum form.
const SHARED: [&str; 13] = [
    "xhat2",
    "xhat3",
    "yhat2",
    "zhat2",
    "zhat3",
    "bbar1|mubar",
    "bbar2|ell_plus_lambda_tau",
    "Hbar11|u1",
    "Hbar12|u2",
    "Hbar22|s_minus_lambda_tau",
    "0|N11",
    "0|N12",
    "0|N22",
];

fn names(middle: impl IntoIterator<Item = String>, circle: bool) -> Vec<String> {
    let mut out: Vec<String> = PLANT.iter().map(|s| s.to_string()).collect();
    out.extend(middle);
    if circle {
        out.extend(CIRCLE.iter().map(|s| s.to_string()));
    }
    out
}

impl Setup for ParkingSetup {
    type Model = GridSupervisor;

    fn model(&self) -> &GridSupervisor {
        &self.model
    }

    fn problem(&self, t0: f64, t_end: f64) -> Problem<SupervisorMode> {
        Problem::new(self.mode0.clone(), t0, &self.y0, t_end)
    }

    fn state_names(&self) -> Vec<String> {
        let n = self.model.n();
        // Linear form, then (after `change_of_variables`) log form.
        let errors = (0..n).flat_map(|k| ["x", "y", "z"].map(move |c| format!("e{c}|e{c}hat_p{k}")));
        let signals = (0..n).map(|k| format!("pibar|v_p{k}"));
        names(errors.chain(signals), self.model.circle().is_some())
    }

    fn report(&self, trace: &Trace<SupervisorMode>, request: &RunRequest<'_>) -> ModelReport {
        let mut report = supervisor_report(
            &self.mode0,
            trace,
            CandidateSet::Candidates(self.model.candidates.clone()),
            self.model.params.p_true,
            &self.warnings,
        );
        if request.charts {
            report.charts = charts(&self.model, &self.mode0, trace, request.t0);
        }
        report
    }
}

impl Setup for BoxSetup {
    type Model = BoxSupervisor;

    fn model(&self) -> &BoxSupervisor {
        &self.model
    }

    fn problem(&self, t0: f64, t_end: f64) -> Problem<BoxMode> {
        Problem::new(self.mode0.clone(), t0, &self.y0, t_end)
    }

    fn state_names(&self) -> Vec<String> {
        names(SHARED.iter().map(|s| s.to_string()), self.model.circle().is_some())
    }

    fn report(&self, trace: &Trace<BoxMode>, request: &RunRequest<'_>) -> ModelReport {
        let mut report = supervisor_report(
            &self.mode0,
            trace,
            CandidateSet::Box(self.model.bounds),
            self.model.params.p_true,
            &self.warnings,
        );
        if request.charts {
            report.charts = box_charts(&self.model, &self.mode0, trace, request.t0);
        }
        report
    }
}

/// The candidate set as the summary gives it.
#[derive(Serialize)]
#[serde(rename_all = "snake_case")]
enum CandidateSet {
    /// A grid: its points.
    Candidates(Vec<[f64; 2]>),
    /// A box `[[a1, b1], [a2, b2]]`.
    Box([[f64; 2]; 2]),
}

/// The summary's additions.
#[derive(Serialize)]
struct Summary<'a> {
    switches: usize,
    last_switch_t: Option<f64>,
    #[serde(flatten)]
    candidate_set: CandidateSet,
    p_true: [f64; 2],
    warnings: &'a [String],
}

/// The additions to the summary's `final`.
#[derive(Serialize)]
struct Final {
    x_u: [f64; 3],
    norm_x_u: f64,
    sigma: [f64; 2],
}

fn supervisor_report<M: Serialize + SupervisorState>(
    mode0: &M,
    trace: &Trace<M>,
    candidate_set: CandidateSet,
    p_true: [f64; 2],
    warnings: &[String],
) -> ModelReport {
    let switches = switch_times(trace);
    let y = &trace.y_final;
    let x_u = [y[0], y[1], y[2]];
    let norm = x_u.iter().map(|v| v * v).sum::<f64>().sqrt();
    let sigma = trace.mode_final.sigma();
    let last = switches.last().map_or("none".to_string(), |t| format!("t = {t}"));
    let mut human = vec![format!(
        "  parking: {} switches, last {last}; final σ = ({}, {}); |x_u(t_end)| = {norm:.3e}",
        switches.len(),
        sigma[0],
        sigma[1],
    )];
    human.extend(warnings.iter().map(|w| format!("  warning: {w}")));
    ModelReport {
        initial: serde_json::to_value(mode0).ok(),
        fields: registry::to_fields(&Summary {
            switches: switches.len(),
            last_switch_t: switches.last().copied(),
            candidate_set,
            p_true,
            warnings,
        }),
        final_fields: registry::to_fields(&Final {
            x_u,
            norm_x_u: norm,
            sigma,
        }),
        charts: Vec::new(),
        human,
    }
}
