//! How models meet scenario files: the traits a model implements to be
//! named in `"model"` ([`ScenarioModel`], [`LoadedModel`]), the
//! [`Registry`] of the models a program offers, and the adapters that run a
//! typed model and serialize its modes for the report.
//!
//! This is the one place with `dyn`: a scenario names its model in
//! `"model"`, [`Registry::find`] looks the name up, and the entry parses
//! the model's own fields into a [`LoadedModel`] that can run, name its
//! states and add its own summary fields and charts. The engine underneath
//! stays generic over [`hybridsim::HybridModel`].
//!
//! Adding a model is one new file (the model, its [`TypedModel`] entry and
//! its [`Setup`]) and its line in a model crate's list of models
//! (`hybridsim_models`' `builtins!`: `module => entry`).

use crate::figures::Chart;
use hybridsim::model::HybridModel;
use hybridsim::options::SimOptions;
use hybridsim::simulator::{Problem, SetupError, Simulation};
use hybridsim::sink::Sink;
use hybridsim::trace::{SampleKind, Trace, Trajectory};
use serde::Serialize;
use serde_json::{Map, Value};
use std::fmt;

/// A model field with a bad value: where it is and what was expected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// The field, as a path such as `candidates.box[0][1]` or `x0[2]`.
    pub field: String,
    /// What is wrong and what was expected.
    pub message: String,
}

impl FieldError {
    /// An error at `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        FieldError {
            field: field.into(),
            message: message.into(),
        }
    }
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for FieldError {}

/// At most this many errors of one scenario file are reported.
pub const MAX_ERRORS: usize = 20;

/// Every error found in a model's fields (at least one), in file order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldErrors(pub Vec<FieldError>);

impl FieldErrors {
    /// The first error.
    pub fn first(&self) -> &FieldError {
        &self.0[0]
    }

    /// An empty collection, for a validation that goes on after an error.
    pub fn collect() -> Self {
        FieldErrors(Vec::new())
    }

    /// Records `e`.
    pub fn push(&mut self, e: FieldError) {
        self.0.push(e);
    }

    /// The value of `r`, or `None` with its error recorded.
    pub fn keep<T>(&mut self, r: Result<T, FieldError>) -> Option<T> {
        r.map_err(|e| self.0.push(e)).ok()
    }

    /// `Ok(())` if nothing was recorded, else the first [`MAX_ERRORS`]
    /// errors.
    pub fn check(mut self) -> Result<(), FieldErrors> {
        if self.0.is_empty() {
            Ok(())
        } else {
            self.0.truncate(MAX_ERRORS);
            Err(self)
        }
    }
}

impl From<FieldError> for FieldErrors {
    fn from(e: FieldError) -> Self {
        FieldErrors(vec![e])
    }
}

impl fmt::Display for FieldErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, e) in self.0.iter().enumerate() {
            if k > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for FieldErrors {}

pub use crate::strict::did_you_mean;

/// What the common fields of a scenario tell a model while it loads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadContext<'a> {
    /// The start time `t0`.
    pub t0: f64,
    /// The end time `t_end`.
    pub t_end: f64,
    /// The directory of the scenario file, against which the files it
    /// names (an input's CSV) are read; `None`: the working directory.
    pub dir: Option<&'a std::path::Path>,
}

impl LoadContext<'_> {
    /// The shortest delay or period a model may ask for: a thousand times
    /// the event-time resolution at the run's largest `|t|`, so that its
    /// instants stay distinct.
    pub fn min_delay(&self) -> f64 {
        1e3 * hybridsim::root::TIME_RESOLUTION * self.t0.abs().max(self.t_end.abs())
    }
}

/// The memory a model's state may take in the integrator, in bytes (about
/// twenty state vectors: stages, dense output, scratch).
pub const STATE_BUDGET: f64 = 4e9;

/// Checks that a state of `dim` components fits [`STATE_BUDGET`]; the error
/// at `field` gives the estimate.
pub fn check_state_size(field: &str, dim: usize) -> Result<(), FieldError> {
    let bytes = 20.0 * 8.0 * dim as f64;
    if bytes > STATE_BUDGET {
        return Err(FieldError::new(
            field,
            format!(
                "makes a state of {dim} components: about {:.1} GB for the integrator alone, more than the {:.0} GB allowed",
                bytes / 1e9,
                STATE_BUDGET / 1e9
            ),
        ));
    }
    Ok(())
}

/// A model as scenario files name it: an entry of a [`Registry`].
pub trait ScenarioModel: Sync {
    /// The name written in `"model"`.
    fn name(&self) -> &'static str;

    /// Parses the model's own fields (the scenario's object without the
    /// common fields) into a model ready to run. Errors name the field.
    fn load(&self, fields: Value, ctx: &LoadContext) -> Result<Box<dyn LoadedModel>, FieldErrors>;

    /// A JSON Schema of the model's own fields (an object schema, as the
    /// schema module's `fields_schema` derives from the fields' serde type),
    /// for the scenario schema that `hybridsim schema` prints; `None` leaves
    /// them undescribed.
    fn fields_schema(&self) -> Option<Value> {
        None
    }
}

/// A [`ScenarioModel`] whose loaded model has a type of its own: every one
/// is a `ScenarioModel` (boxing what it loads), and
/// [`crate::scenario::parse_typed`] loads a scenario with it as that type,
/// so that a caller that needs the setup's fields (the Fig. 4 runner,
/// tests) has them without a downcast.
pub trait TypedModel: Sync {
    /// What it loads.
    type Loaded: LoadedModel + 'static;

    /// The name written in `"model"`.
    fn name(&self) -> &'static str;

    /// As [`ScenarioModel::load`], typed.
    fn load_typed(&self, fields: Value, ctx: &LoadContext) -> Result<Self::Loaded, FieldErrors>;

    /// As [`ScenarioModel::fields_schema`].
    fn fields_schema(&self) -> Option<Value> {
        None
    }
}

impl<E: TypedModel> ScenarioModel for E {
    fn name(&self) -> &'static str {
        TypedModel::name(self)
    }
    fn load(&self, fields: Value, ctx: &LoadContext) -> Result<Box<dyn LoadedModel>, FieldErrors> {
        Ok(Box::new(self.load_typed(fields, ctx)?))
    }
    fn fields_schema(&self) -> Option<Value> {
        TypedModel::fields_schema(self)
    }
}

/// What a scenario asks of a run: its time span, its options, and whether
/// the model's charts are wanted (sweeps draw none per run).
#[derive(Debug, Clone, Copy)]
pub struct RunRequest<'a> {
    /// The start time.
    pub t0: f64,
    /// The end time.
    pub t_end: f64,
    /// The solver, event and output options.
    pub options: &'a SimOptions,
    /// Whether the report should hold the model's charts.
    pub charts: bool,
}

/// A model with its parameters and initial condition, ready to run: what a
/// scenario holds. Every [`Setup`] is one; a model implements it by hand
/// only if it is not a single [`HybridModel`] run.
pub trait LoadedModel: fmt::Debug + Send + Sync {
    /// The dimension of the continuous state.
    fn dim(&self) -> usize;

    /// The names of the state components, for the CSV header.
    fn state_names(&self) -> Vec<String>;

    /// The names of the model's outputs: signals computed from the state
    /// (an automaton's `outputs`) that follow the state components in the
    /// trajectory's samples, the CSV and the figures.
    fn output_names(&self) -> Vec<String>;

    /// The trajectory's columns: the state components, then the outputs.
    fn column_names(&self) -> Vec<String> {
        let mut names = self.state_names();
        names.extend(self.output_names());
        names
    }

    /// The model's fields whose values change nothing (a parameter that no
    /// expression reads, say), each at its field path. The scenario reports
    /// them as warnings (`--strict`: errors), and an override that sets one
    /// is an error: it would change nothing.
    fn unused_fields(&self) -> Vec<FieldError>;

    /// Simulates as `request` asks, handing every sample (outputs
    /// appended) to `stream` as the run goes, with the modes as JSON (the
    /// command line streams `trajectory.csv` this way).
    fn run(&self, request: &RunRequest<'_>, stream: &mut dyn Sink<Value>) -> Result<ModelRun, SetupError>;
}

/// The mode type of a setup's model.
pub type ModeOf<S> = <<S as Setup>::Model as HybridModel>::Mode;

/// A model's setup, typed: the model, its initial value problem, the names
/// of its columns, its outputs and its part of the report. Each built-in
/// model implements this; the one generic [`LoadedModel`] impl below runs
/// it, so no model repeats the run, the streaming or the serialization of
/// its modes.
pub trait Setup: fmt::Debug + Send + Sync {
    /// The hybrid model; its modes are serialized into the event log.
    type Model: HybridModel<Mode: Serialize>;

    /// The model.
    fn model(&self) -> &Self::Model;

    /// The initial value problem from `t0` to `t_end`.
    fn problem(&self, t0: f64, t_end: f64) -> Problem<ModeOf<Self>>;

    /// The names of the state components.
    fn state_names(&self) -> Vec<String>;

    /// The names of the outputs (see [`Setup::outputs`]). Default: none.
    fn output_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Writes the outputs in `mode` at `(t, y)` into `out` (one per
    /// [`Setup::output_names`]). Default: none.
    fn outputs(&self, _mode: &ModeOf<Self>, _t: f64, _y: &[f64], _out: &mut [f64]) {}

    /// See [`LoadedModel::unused_fields`]. Default: none.
    fn unused_fields(&self) -> Vec<FieldError> {
        Vec::new()
    }

    /// The model's additions to the report, from the typed trace (whose
    /// trajectory holds the outputs). Default: none.
    fn report(&self, _trace: &Trace<ModeOf<Self>>, _request: &RunRequest<'_>) -> ModelReport {
        ModelReport::default()
    }
}

impl<S: Setup> LoadedModel for S {
    fn dim(&self) -> usize {
        self.model().dim()
    }
    fn state_names(&self) -> Vec<String> {
        Setup::state_names(self)
    }
    fn output_names(&self) -> Vec<String> {
        Setup::output_names(self)
    }
    fn unused_fields(&self) -> Vec<FieldError> {
        Setup::unused_fields(self)
    }
    fn run(&self, request: &RunRequest<'_>, stream: &mut dyn Sink<Value>) -> Result<ModelRun, SetupError> {
        let (trace, report) = run_typed(self, request, stream)?;
        Ok(ModelRun {
            trace: erase_modes(trace),
            report,
        })
    }
}

/// Runs `setup` as `request` asks, every sample (outputs appended) also
/// handed to `stream` with its modes as JSON; returns the typed trace
/// (outputs appended to its trajectory's samples) and the model's report.
/// What [`LoadedModel::run`] does before serializing the modes, for callers
/// that want the typed trace (the Fig. 4 runner).
pub fn run_typed<S: Setup + ?Sized>(
    setup: &S,
    request: &RunRequest<'_>,
    stream: &mut dyn Sink<Value>,
) -> Result<(Trace<ModeOf<S>>, ModelReport), SetupError> {
    let model = setup.model();
    let problem = setup.problem(request.t0, request.t_end);
    let outputs = Setup::output_names(setup).len();
    let mut json = ModesAsJson(stream);
    let trace = if outputs == 0 {
        Simulation::new(model, problem, request.options)?
            .with_sink(&mut json)
            .finish()
    } else {
        // The outputs of each sample are computed as the run makes it (the
        // kept trajectory too), in the mode then in force: a model whose
        // outputs depend on more than (mode, t, y) — an FMU's internal
        // state — gives them as they were.
        let mut with = WithOutputs {
            setup,
            mode: problem.mode0.clone(),
            row: vec![0.0; model.dim() + outputs],
            kept: request
                .options
                .output
                .in_memory
                .then(|| Trajectory::new(model.dim() + outputs)),
            inner: &mut json,
        };
        let mut trace = Simulation::new(model, problem, request.options)?
            .with_sink(&mut with)
            .finish();
        trace.trajectory = with.kept.take().unwrap_or_else(|| Trajectory::new(0));
        trace
    };
    let report = setup.report(&trace, request);
    Ok((trace, report))
}

/// A stream that receives each sample with the outputs of the mode in
/// force appended.
struct WithOutputs<'a, S: Setup + ?Sized> {
    setup: &'a S,
    mode: ModeOf<S>,
    row: Vec<f64>,
    /// The samples with their outputs, when the run keeps them.
    kept: Option<Trajectory>,
    inner: &'a mut dyn Sink<ModeOf<S>>,
}

impl<S: Setup + ?Sized> Sink<ModeOf<S>> for WithOutputs<'_, S> {
    fn sample(&mut self, t: f64, j: u64, kind: SampleKind, y: &[f64]) -> std::io::Result<()> {
        let n = y.len();
        self.row[..n].copy_from_slice(y);
        self.setup.outputs(&self.mode, t, y, &mut self.row[n..]);
        if let Some(kept) = &mut self.kept {
            kept.push(t, j, kind, &self.row);
        }
        self.inner.sample(t, j, kind, &self.row)
    }
    fn mode(&mut self, j: u64, mode: &ModeOf<S>) -> std::io::Result<()> {
        self.mode = mode.clone();
        self.inner.mode(j, mode)
    }
    fn finish(&mut self) -> std::io::Result<()> {
        self.inner.finish()
    }
    fn held(&self) -> u64 {
        self.inner.held()
    }
}

/// A mode serialized to JSON once and shared: the events that leave and
/// enter the same mode hold one copy of it (a run of 10⁵ jumps between two
/// modes holds two).
pub type JsonMode = std::sync::Arc<Value>;

/// A finished run: the trace, with modes as JSON, and the model's additions
/// to the report.
#[derive(Debug, Clone)]
pub struct ModelRun {
    /// The trace; each mode serialized once.
    pub trace: Trace<JsonMode>,
    /// What the model adds to the report.
    pub report: ModelReport,
}

/// A model's own part of a report.
#[derive(Debug, Clone, Default)]
pub struct ModelReport {
    /// The initial mode, reported as a first event of kind `initial` (for
    /// models whose initial mode is a decision, like the supervisor's).
    pub initial: Option<Value>,
    /// Fields added to the top level of the summary.
    pub fields: Map<String, Value>,
    /// Fields added to the summary's `final` object.
    pub final_fields: Map<String, Value>,
    /// Figures by file stem; when empty the report draws every state
    /// component against `t`.
    pub charts: Vec<(String, Chart)>,
    /// Lines for the human summary.
    pub human: Vec<String>,
}

/// The models a program offers, as scenario files name them: the table
/// that [`crate::scenario::load`] looks `"model"` up in. A program builds
/// one from the model crates' lists (`hybridsim_models::MODELS`, say) and
/// its own entries.
#[derive(Clone, Default)]
pub struct Registry {
    models: Vec<&'static dyn ScenarioModel>,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Registry::default()
    }

    /// This registry with `models` added after its own.
    pub fn with(mut self, models: &[&'static dyn ScenarioModel]) -> Self {
        self.models.extend_from_slice(models);
        self
    }

    /// The entry named `name`.
    pub fn find(&self, name: &str) -> Option<&'static dyn ScenarioModel> {
        self.models.iter().copied().find(|m| m.name() == name)
    }

    /// The names of the models, in table order.
    pub fn names(&self) -> Vec<&'static str> {
        self.models.iter().map(|m| m.name()).collect()
    }
}

impl fmt::Debug for Registry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_tuple("Registry").field(&self.names()).finish()
    }
}

/// A `Sink<Value>` seen as a `Sink<M>`: each mode is serialized once, when
/// it comes into force.
struct ModesAsJson<'a>(&'a mut dyn Sink<Value>);

impl<M: Serialize> Sink<M> for ModesAsJson<'_> {
    fn sample(&mut self, t: f64, j: u64, kind: SampleKind, y: &[f64]) -> std::io::Result<()> {
        self.0.sample(t, j, kind, y)
    }
    fn mode(&mut self, j: u64, mode: &M) -> std::io::Result<()> {
        // A mode that cannot be serialized stops the run with an output
        // error naming why, rather than writing `null` for it.
        let json = serde_json::to_value(mode)
            .map_err(|e| std::io::Error::other(format!("the mode cannot be serialized: {e}")))?;
        self.0.mode(j, &json)
    }
    fn finish(&mut self) -> std::io::Result<()> {
        self.0.finish()
    }
    // Holds nothing of its own: `output.max_samples` counts the kept trajectory.
}

/// Hands a finished trace's samples and modes to `sink`, as a run would.
pub fn replay(trace: &Trace<JsonMode>, sink: &mut dyn Sink<Value>) -> std::io::Result<()> {
    let tr = &trace.trajectory;
    let mode0 = trace.events.first().map_or(&trace.mode_final, |e| e.from);
    let mut j_mode = None;
    for k in 0..tr.len() {
        let j = tr.j[k];
        if j_mode != Some(j) {
            j_mode = Some(j);
            sink.mode(j, hybridsim::trace::mode_at::<JsonMode>(&trace.events, mode0, j))?;
        }
        sink.sample(tr.t[k], j, tr.kind[k], tr.y_at(k))?;
    }
    sink.finish()
}

/// The trace with every mode serialized to JSON. A mode that cannot be
/// serialized (a model's `Serialize` that fails) makes the run's outcome an
/// output error saying so; its place holds `null`.
pub fn erase_modes<M: Serialize + PartialEq>(trace: Trace<M>) -> Trace<JsonMode> {
    // Modes come in sequence (`map_modes` goes from the log's end: each
    // event's `to`, then its `from`, which is the previous event's `to`): a
    // mode equal to the last one shares its JSON.
    let mut last: Option<(M, JsonMode)> = None;
    let mut failure: Option<serde_json::Error> = None;
    let mut trace = trace.map_modes(|m| match &last {
        Some((prev, json)) if *prev == m => json.clone(),
        _ => {
            let value = serde_json::to_value(&m).unwrap_or_else(|e| {
                failure.get_or_insert(e);
                Value::Null
            });
            let json = JsonMode::new(value);
            last = Some((m, json.clone()));
            json
        }
    });
    if let Some(error) = failure {
        let t = trace.t_final;
        trace.outcome = hybridsim::trace::Outcome::output_error(t, std::io::Error::other(ModeNotSerializable(error)));
    }
    trace
}

/// A mode that `serde_json` cannot represent (a map with non-string keys,
/// a float key): the run's output fails with it.
#[derive(Debug, thiserror::Error)]
#[error("a mode cannot be serialized: {0}")]
struct ModeNotSerializable(#[source] serde_json::Error);

/// A typed summary part as a JSON object (empty if it is not one).
pub fn to_fields<T: Serialize>(value: &T) -> Map<String, Value> {
    match serde_json::to_value(value) {
        Ok(Value::Object(map)) => map,
        _ => Map::new(),
    }
}

/// Deserializes the model's own fields; every schema error (an unknown or
/// misspelt key, a wrong type, a missing field) is reported, each at its
/// field path.
pub fn parse_fields<T: serde::de::DeserializeOwned>(fields: Value) -> Result<T, FieldErrors> {
    parse_fields_then(fields, Ok)
}

/// Deserializes the model's own fields and validates them with `validate`,
/// reporting the schema's errors and the model's together: when the schema
/// errors could be recovered from (a misspelt key read as the name it is
/// close to), `validate` still runs on the recovered fields and its errors
/// join them, so that one pass names every mistake of a file.
pub fn parse_fields_then<T: serde::de::DeserializeOwned, R>(
    fields: Value,
    validate: impl FnOnce(T) -> Result<R, FieldErrors>,
) -> Result<R, FieldErrors> {
    let (parsed, schema) = crate::strict::deserialize_recovering::<T>(fields, MAX_ERRORS);
    let mut errors = FieldErrors(schema.into_iter().map(|(f, m)| FieldError::new(f, m)).collect());
    if let Some(parsed) = parsed {
        match validate(parsed) {
            Ok(r) if errors.0.is_empty() => return Ok(r),
            Ok(_) => {}
            Err(FieldErrors(more)) => errors.0.extend(more),
        }
    }
    errors.check()?;
    // Unreachable: no value and no error. Reported rather than assumed.
    Err(FieldError::new(".", "cannot be read").into())
}

/// `Ok` if `ok`, else "must be `expected`, found `value`" at `field`.
pub fn check(ok: bool, field: &str, expected: &str, value: f64) -> Result<(), FieldError> {
    if ok {
        Ok(())
    } else {
        Err(FieldError::new(field, format!("must be {expected}, found {value}")))
    }
}

/// Checks an initial state `x0` of `dim` finite components laid out as
/// `layout`.
pub fn check_state(x0: &[f64], dim: usize, layout: &str) -> Result<(), FieldError> {
    if x0.len() != dim {
        return Err(FieldError::new(
            "x0",
            format!("must have {dim} components {layout}, found {}", x0.len()),
        ));
    }
    if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
        return Err(FieldError::new(
            format!("x0[{i}]"),
            format!("must be finite, found {}", x0[i]),
        ));
    }
    Ok(())
}
