//! `"model": "parking"`: the supervisor of Hespanha, Liberzon and Morse, over
//! a grid of candidates or a box with state sharing (fields in
//! [`ParkingFields`]). Its report adds the initial selection as the first
//! event, the switch count, the last switch time, `x_u` and `σ` at the end,
//! the candidate set, `p*` and the warnings of the setup.

use super::config::{BoxSetup, ParkingFields, ParkingSetup, Validated};
use super::figures::{box_charts, charts, switch_times};
use super::shared::BoxMode;
use super::SupervisorState;
use hybridsim::options::SimOptions;
use hybridsim::simulator::SetupError;
use hybridsim::sink::{Discard, Sink};
use hybridsim::trace::Trace;
use hybridsim_io::registry::{self, FieldErrors, LoadContext, LoadedModel, ModelReport, ModelRun, ScenarioModel};
use serde::Serialize;
use serde_json::Value;

/// The registry entry.
pub struct ParkingEntry;

impl ScenarioModel for ParkingEntry {
    fn name(&self) -> &'static str {
        "parking"
    }

    fn load(&self, fields: Value, ctx: &LoadContext) -> Result<Box<dyn LoadedModel>, FieldErrors> {
        let f: ParkingFields = registry::parse_fields(fields)?;
        Ok(match f.validate(ctx)? {
            Validated::Grid(g) => Box::new(g),
            Validated::Box(b) => Box::new(b),
        })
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

impl LoadedModel for ParkingSetup {
    fn dim(&self) -> usize {
        self.y0.len()
    }

    fn state_names(&self) -> Vec<String> {
        let n = self.model.n();
        // Linear form, then (after `change_of_variables`) log form.
        let errors = (0..n).flat_map(|k| ["x", "y", "z"].map(move |c| format!("e{c}|e{c}hat_p{k}")));
        let signals = (0..n).map(|k| format!("pibar|v_p{k}"));
        names(errors.chain(signals), self.model.circle().is_some())
    }

    fn run(&self, t0: f64, t_end: f64, options: &SimOptions) -> Result<ModelRun, SetupError> {
        self.run_grid(t0, t_end, options, true, &mut Discard::default())
    }

    fn run_without_figures(&self, t0: f64, t_end: f64, options: &SimOptions) -> Result<ModelRun, SetupError> {
        self.run_grid(t0, t_end, options, false, &mut Discard::default())
    }

    fn run_streaming(
        &self,
        t0: f64,
        t_end: f64,
        options: &SimOptions,
        stream: &mut dyn Sink<Value>,
    ) -> Result<ModelRun, SetupError> {
        self.run_grid(t0, t_end, options, true, stream)
    }
}

impl LoadedModel for BoxSetup {
    fn dim(&self) -> usize {
        self.y0.len()
    }

    fn state_names(&self) -> Vec<String> {
        names(SHARED.iter().map(|s| s.to_string()), self.model.circle().is_some())
    }

    fn run(&self, t0: f64, t_end: f64, options: &SimOptions) -> Result<ModelRun, SetupError> {
        self.erased(t0, t_end, options, true, &mut Discard::default())
    }

    fn run_streaming(
        &self,
        t0: f64,
        t_end: f64,
        options: &SimOptions,
        stream: &mut dyn Sink<Value>,
    ) -> Result<ModelRun, SetupError> {
        self.erased(t0, t_end, options, true, stream)
    }

    fn run_without_figures(&self, t0: f64, t_end: f64, options: &SimOptions) -> Result<ModelRun, SetupError> {
        self.erased(t0, t_end, options, false, &mut Discard::default())
    }
}

impl BoxSetup {
    /// Runs the box supervisor; its figures only when `figures`. Returns the
    /// model's report and the typed trace.
    fn run_box(
        &self,
        t0: f64,
        t_end: f64,
        options: &SimOptions,
        figures: bool,
        stream: &mut dyn Sink<Value>,
    ) -> Result<(ModelReport, Trace<BoxMode>), SetupError> {
        let trace =
            registry::simulate_streaming(&self.model, self.mode0.clone(), t0, &self.y0, t_end, options, stream)?;
        let mut report = supervisor_report(
            &self.mode0,
            &trace,
            CandidateSet::Box(self.model.bounds),
            self.model.params.p_true,
            &self.warnings,
        );
        if figures {
            report.charts = box_charts(&self.model, &self.mode0, &trace, t0);
        }
        Ok((report, trace))
    }

    /// [`BoxSetup::run_box`] with the modes as JSON, for the report.
    fn erased(
        &self,
        t0: f64,
        t_end: f64,
        options: &SimOptions,
        figures: bool,
        stream: &mut dyn Sink<Value>,
    ) -> Result<ModelRun, SetupError> {
        let (report, trace) = self.run_box(t0, t_end, options, figures, stream)?;
        Ok(ModelRun {
            trace: registry::erase_modes(trace),
            report,
        })
    }
}

impl ParkingSetup {
    /// Runs the grid supervisor; its figures only when `figures`.
    fn run_grid(
        &self,
        t0: f64,
        t_end: f64,
        options: &SimOptions,
        figures: bool,
        stream: &mut dyn Sink<Value>,
    ) -> Result<ModelRun, SetupError> {
        let trace =
            registry::simulate_streaming(&self.model, self.mode0.clone(), t0, &self.y0, t_end, options, stream)?;
        let mut report = supervisor_report(
            &self.mode0,
            &trace,
            CandidateSet::Candidates(self.model.candidates.clone()),
            self.model.params.p_true,
            &self.warnings,
        );
        if figures {
            report.charts = charts(&self.model, &self.mode0, &trace, t0);
        }
        Ok(ModelRun {
            trace: registry::erase_modes(trace),
            report,
        })
    }
}

/// Runs a box setup with its figures, with every sample also handed to
/// `stream`; returns the run for the report and the typed trace.
pub fn run_box(
    setup: &BoxSetup,
    t0: f64,
    t_end: f64,
    options: &SimOptions,
    stream: &mut dyn Sink<Value>,
) -> Result<(ModelRun, Trace<BoxMode>), SetupError> {
    let (report, trace) = setup.run_box(t0, t_end, options, true, stream)?;
    // `fig4` keeps the typed trace as well.
    let run = ModelRun {
        trace: registry::erase_modes(trace.clone()),
        report,
    };
    Ok((run, trace))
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
