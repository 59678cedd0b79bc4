//! `"model": "fmu"` in scenario files: the entry that loads an FMU (its
//! archive unpacked, its description read, its binary opened, its
//! parameters and start values checked by name), and the run — one fresh
//! instance per run, initialized as the standard says, freed at its end.

use crate::archive;
use crate::description::{Description, VarType, Version};
use crate::instance::{CallError, EventIterationError, Instance};
use crate::model::{FmuMode, FmuModel};
use crate::{binding, FmuError};
use hybridsim::simulator::{Problem, SetupError};
use hybridsim::sink::Sink;
use hybridsim::trace::{Outcome, SimError};
use hybridsim::{ModelError, Tolerance};
use hybridsim_io::registry::{
    self, FieldError, FieldErrors, LoadContext, LoadedModel, ModelRun, RunRequest, Setup, TypedModel,
};
use hybridsim_io::strict::did_you_mean;
use serde::Deserialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// The value of a parameter or a start value: a number or a boolean.
#[derive(Debug, Clone, Copy, Deserialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum Setting {
    /// A number (an Integer variable takes an integral one).
    Number(f64),
    /// A boolean.
    Bool(bool),
}

impl Setting {
    fn as_f64(self) -> f64 {
        match self {
            Setting::Number(x) => x,
            Setting::Bool(b) => f64::from(u8::from(b)),
        }
    }
}

/// The fields of `"model": "fmu"`.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FmuFields {
    /// The FMU file (`.fmu`), relative to the scenario file.
    pub fmu: String,
    /// Parameters by name (causality `parameter`, variability `fixed` or
    /// `tunable`), set before initialization.
    #[serde(default)]
    pub parameters: BTreeMap<String, Setting>,
    /// Start values by name (continuous states and other variables with
    /// `initial` `exact` or `approx`), set before initialization.
    #[serde(default)]
    pub start: BTreeMap<String, Setting>,
    /// The longest event iteration (`NewDiscreteStates` calls at one
    /// event) before the run stops with an error. Default 100.
    #[serde(default)]
    pub max_event_iterations: Option<u32>,
}

/// The scenario entry `"model": "fmu"`.
#[derive(Debug, Clone, Copy)]
pub struct FmuEntry;

/// A process-wide lock for FMUs that can be instantiated only once per
/// process: their runs (in a sweep, say) take turns.
static ONCE_PER_PROCESS: Mutex<()> = Mutex::new(());

/// An FMU file unpacked and its binary opened: shared by every scenario
/// of the process that loads the same file (a sweep's runs, a loop in
/// Python), each with its own instance.
struct Opened {
    // The library is closed before its directory is removed.
    api: binding::Api,
    library: Arc<libloading::Library>,
    description: Description,
    unpacked: archive::Unpacked,
}

/// The FMUs this process has opened, by file (canonical path, length and
/// modification time, so that a rebuilt FMU is opened again), at most
/// [`CACHE_SIZE`], the oldest evicted first. Their directories are removed
/// at exit ([`remove_at_exit`]) or on eviction once no scenario holds them.
type Key = (PathBuf, u64, Option<std::time::SystemTime>);
static OPENED: Mutex<Vec<(Key, Arc<Opened>)>> = Mutex::new(Vec::new());
const CACHE_SIZE: usize = 16;

/// Removes the directories of the cached FMUs when the process exits
/// (statics are not dropped): registered once, with the C `atexit`.
extern "C" fn remove_at_exit() {
    if let Ok(cache) = OPENED.try_lock() {
        for (_, opened) in cache.iter() {
            let _ = std::fs::remove_dir_all(opened.unpacked.dir.path());
        }
    }
}

fn open(file: &std::path::Path) -> Result<Arc<Opened>, FmuError> {
    let meta = std::fs::metadata(file).map_err(|e| FmuError::Read(e.to_string()))?;
    let canonical = std::fs::canonicalize(file).map_err(|e| FmuError::Read(e.to_string()))?;
    let key: Key = (canonical, meta.len(), meta.modified().ok());
    let mut cache = OPENED.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((_, opened)) = cache.iter().find(|(k, _)| *k == key) {
        return Ok(Arc::clone(opened));
    }
    let opened = Arc::new(open_uncached(file)?);
    static REGISTERED: std::sync::Once = std::sync::Once::new();
    // SAFETY: registering a function with no preconditions.
    REGISTERED.call_once(|| unsafe {
        libc::atexit(remove_at_exit);
    });
    if cache.len() >= CACHE_SIZE {
        cache.remove(0);
    }
    cache.push((key, Arc::clone(&opened)));
    Ok(opened)
}

fn open_uncached(file: &std::path::Path) -> Result<Opened, FmuError> {
    let unpacked = archive::unpack(file)?;
    let description = crate::description::parse(&unpacked.description)?;
    let platform = archive::platform_dir(description.version)
        .ok_or_else(|| FmuError::NoBinary("this platform has no FMI name".into()))?;
    let name = archive::library_name(&description.model_identifier);
    let library_path = unpacked.dir.path().join("binaries").join(&platform).join(&name);
    if !library_path.is_file() {
        return Err(FmuError::NoBinary(format!(
            "binaries/{platform}/{name} is not in the archive"
        )));
    }
    // SAFETY: loading runs the library's initializers: an FMU's binary
    // is code the user chose to run, as when any importer loads it.
    let library = unsafe { libloading::Library::new(&library_path) }
        .map_err(|e| FmuError::NoBinary(format!("cannot load {}: {e}", library_path.display())))?;
    // SAFETY: the library is this FMU's binary of its FMI version.
    let api = unsafe { binding::Api::load(&library, description.version) }?;
    Ok(Opened {
        api,
        library: Arc::new(library),
        description,
        unpacked,
    })
}

/// A loaded FMU scenario: the opened FMU, the model, what to set.
pub struct FmuSetup {
    file: PathBuf,
    // Dropped before the opened FMU (the model may hold an instance).
    model: FmuModel,
    opened: Arc<Opened>,
    /// Variables set before initialization: (value reference, type, value).
    settings: Vec<(u32, VarType, f64)>,
    /// Output variables that are not states: their names.
    output_names: Vec<String>,
    /// Their value references, read at every sample.
    output_vrs: Vec<u32>,
    /// The initial value problem of the run in progress.
    initial: Mutex<Option<(FmuMode, Vec<f64>)>>,
}

impl std::fmt::Debug for FmuSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FmuSetup")
            .field("file", &self.file)
            .field("model", &self.opened.description.model_name)
            .finish_non_exhaustive()
    }
}

fn field_error(field: &str, e: impl std::fmt::Display) -> FieldErrors {
    FieldError::new(field, e.to_string()).into()
}

/// Checks one `parameters` or `start` entry against the description.
fn check_setting(
    d: &Description,
    section: &str,
    name: &str,
    value: Setting,
) -> Result<(u32, VarType, f64), FieldError> {
    let field = format!("{section}.{name}");
    let Some(v) = d.find(name) else {
        let hint = did_you_mean(name, d.variables.iter().map(|v| v.name.as_str()));
        return Err(FieldError::new(
            field,
            format!("the FMU has no variable `{name}`{hint}"),
        ));
    };
    let value = value.as_f64();
    if v.ty == VarType::Other {
        return Err(FieldError::new(
            field,
            format!(
                "`{name}` is a {}, which cannot be set here (Real, Integer and Boolean can)",
                v.type_name
            ),
        ));
    }
    if !value.is_finite() {
        return Err(FieldError::new(
            field,
            format!("expected a finite number, found {value}"),
        ));
    }
    if v.ty == VarType::Integer && value.fract() != 0.0 {
        return Err(FieldError::new(field, format!("`{name}` is an integer, found {value}")));
    }
    if v.ty == VarType::Boolean && value != 0.0 && value != 1.0 {
        return Err(FieldError::new(field, format!("`{name}` is a boolean, found {value}")));
    }
    if v.variability == "constant" {
        return Err(FieldError::new(
            field,
            format!("`{name}` is a constant and cannot be set"),
        ));
    }
    match section {
        "parameters" => {
            if v.causality != "parameter" {
                return Err(FieldError::new(
                    field,
                    format!(
                        "`{name}` has causality `{}`, not `parameter`{}",
                        v.causality,
                        if v.initial == "exact" || v.initial == "approx" || v.start.is_some() {
                            "; set its start value under `start`"
                        } else {
                            ""
                        }
                    ),
                ));
            }
        }
        _ => {
            if v.causality == "parameter" {
                return Err(FieldError::new(
                    field,
                    format!("`{name}` is a parameter: set it under `parameters`"),
                ));
            }
            if matches!(v.causality.as_str(), "independent" | "calculatedParameter") || v.initial == "calculated" {
                return Err(FieldError::new(
                    field,
                    format!(
                        "`{name}` is computed by the FMU (causality `{}`, initial `{}`): its start cannot be set",
                        v.causality, v.initial
                    ),
                ));
            }
        }
    }
    if let Some(min) = v.min.filter(|&m| value < m) {
        return Err(FieldError::new(
            field,
            format!("`{name}` must be at least {min}, found {value}"),
        ));
    }
    if let Some(max) = v.max.filter(|&m| value > m) {
        return Err(FieldError::new(
            field,
            format!("`{name}` must be at most {max}, found {value}"),
        ));
    }
    Ok((v.vr, v.ty, value))
}

impl FmuEntry {
    fn load_setup(&self, fields: FmuFields, ctx: &LoadContext) -> Result<FmuSetup, FieldErrors> {
        let file = match ctx.dir {
            Some(dir) => dir.join(&fields.fmu),
            None => PathBuf::from(&fields.fmu),
        };
        let bad = |e: FmuError| field_error("fmu", format!("{}: {e}", file.display()));
        if !file.is_file() {
            return Err(field_error("fmu", format!("{}: no such file", file.display())));
        }
        let opened = open(&file).map_err(bad)?;
        let description = &opened.description;
        let mut errors = FieldErrors::collect();
        let mut settings = Vec::new();
        for (section, map) in [("parameters", &fields.parameters), ("start", &fields.start)] {
            for (name, &value) in map {
                if let Some(s) = errors.keep(check_setting(description, section, name, value)) {
                    settings.push(s);
                }
            }
        }
        errors.check()?;
        let mut model = FmuModel::new(description);
        if let Some(n) = fields.max_event_iterations {
            if n == 0 {
                return Err(field_error("max_event_iterations", "expected at least 1"));
            }
            model.max_iterations = n;
        }
        let states: Vec<usize> = description.states.iter().map(|&(s, _)| s).collect();
        let (output_names, output_vrs) = description
            .variables
            .iter()
            .enumerate()
            .filter(|(k, v)| v.causality == "output" && v.ty == VarType::Real && !states.contains(k))
            .map(|(_, v)| (v.name.clone(), v.vr))
            .unzip();
        Ok(FmuSetup {
            file,
            model,
            opened: Arc::clone(&opened),
            settings,
            output_names,
            output_vrs,
            initial: Mutex::new(None),
        })
    }
}

impl TypedModel for FmuEntry {
    type Loaded = FmuRun;

    fn name(&self) -> &'static str {
        "fmu"
    }

    fn load_typed(&self, fields: Value, ctx: &LoadContext) -> Result<FmuRun, FieldErrors> {
        registry::parse_fields_then(fields, |f: FmuFields| self.load_setup(f, ctx).map(FmuRun))
    }

    fn fields_schema(&self) -> Option<Value> {
        Some(hybridsim_io::schema::fields_schema::<FmuFields>())
    }
}

/// The error of a call at initialization.
fn init_error(e: impl std::fmt::Display) -> SetupError {
    SetupError::Model(ModelError::new(format!("{e} (initialization)")))
}

impl FmuSetup {
    /// A fresh instance, initialized: parameters and start values set,
    /// initialization mode entered and left, the initial event iteration
    /// made; keeps the initial mode and state for [`Setup::problem`] and
    /// returns the states' nominal values.
    fn start(&self, request: &RunRequest<'_>) -> Result<Vec<f64>, SetupError> {
        let o = &self.opened;
        let resources = o.unpacked.dir.path().join("resources");
        let mut instance =
            Instance::new(Arc::clone(&o.library), o.api, &o.description, &resources).map_err(init_error)?;
        let fail = |e: CallError| init_error(e);
        for &(vr, ty, value) in &self.settings {
            instance.set(vr, ty, value).map_err(fail)?;
        }
        let rtol = request.options.step.rtol.max();
        instance
            .enter_initialization(rtol, request.t0, request.t_end)
            .map_err(fail)?;
        instance.exit_initialization().map_err(fail)?;
        // The instance is in event mode: the initial event iteration (where
        // a stair announces its first time event).
        let result = instance
            .event_iteration(self.model.max_iterations)
            .map_err(|e| match e {
                EventIterationError::Call(c) => init_error(c),
                other => init_error(other),
            })?;
        if result.terminate {
            return Err(init_error("the FMU asked to terminate (terminateSimulation)"));
        }
        instance.enter_continuous_time_mode().map_err(fail)?;
        let declared = o.description.indicators.len();
        if let Some(n) = instance.number_of_event_indicators() {
            let n = n.map_err(fail)?;
            if n != declared {
                return Err(init_error(format!(
                    "the FMU has {n} event indicators and its modelDescription.xml declares {declared} \
                     (array indicators are not supported)"
                )));
            }
        }
        let mut y0 = vec![0.0; self.model.dim()];
        instance.states(&mut y0).map_err(fail)?;
        let mode0 = self
            .model
            .read_mode(&mut instance, result.next_event_time)
            .map_err(fail)?;
        let mut nominals = vec![1.0; y0.len()];
        instance.nominals(&mut nominals).map_err(fail)?;
        self.model.install(Some(instance));
        *self.initial.lock().unwrap_or_else(|p| p.into_inner()) = Some((mode0, y0));
        Ok(nominals)
    }

    /// Terminates and frees the instance.
    fn stop(&self) {
        self.model.with_instance(|i| i.terminate());
        self.model.install(None);
    }
}

use hybridsim::HybridModel as _;

impl Setup for FmuSetup {
    type Model = FmuModel;

    fn model(&self) -> &FmuModel {
        &self.model
    }

    fn problem(&self, t0: f64, t_end: f64) -> Problem<FmuMode> {
        let initial = self.initial.lock().unwrap_or_else(|p| p.into_inner()).clone();
        // `start` ran before (FmuRun::run); an empty problem otherwise,
        // which the engine refuses by its dimension.
        let (mode0, y0) = initial.unwrap_or_else(|| {
            (
                FmuMode {
                    names: Arc::new(Vec::new()),
                    values: Vec::new(),
                    next_event_time: None,
                },
                Vec::new(),
            )
        });
        Problem::new(mode0, t0, &y0, t_end)
    }

    fn state_names(&self) -> Vec<String> {
        self.model.state_names().to_vec()
    }

    fn output_names(&self) -> Vec<String> {
        self.output_names.clone()
    }

    fn outputs(&self, _mode: &FmuMode, t: f64, y: &[f64], out: &mut [f64]) {
        let ok = self.model.with_instance(|i| {
            i.set_point(t, y)
                .and_then(|()| i.get_reals(&self.output_vrs, out))
                .is_ok()
        });
        if ok != Some(true) {
            out.fill(f64::NAN);
        }
    }

    fn report(&self, trace: &hybridsim::Trace<FmuMode>, _request: &RunRequest<'_>) -> registry::ModelReport {
        let mut report = registry::ModelReport::default();
        let d = &self.opened.description;
        let version = match d.version {
            Version::Fmi2 => "2.0",
            Version::Fmi3 => "3.0",
        };
        report.fields.insert(
            "fmu".into(),
            serde_json::json!({
                "file": self.file.display().to_string(),
                "model_name": d.model_name,
                "fmi_version": version,
                "states": d.states.len(),
                "event_indicators": d.indicators.len(),
            }),
        );
        report.human.push(format!(
            "  FMU: {} (FMI {version}, {} states, {} event indicators), {} events",
            d.model_name,
            d.states.len(),
            d.indicators.len(),
            trace.events.len()
        ));
        report
    }
}

/// A loaded FMU scenario, run one instance at a time.
#[derive(Debug)]
pub struct FmuRun(pub FmuSetup);

impl LoadedModel for FmuRun {
    fn dim(&self) -> usize {
        self.0.model.dim()
    }
    fn state_names(&self) -> Vec<String> {
        Setup::state_names(&self.0)
    }
    fn output_names(&self) -> Vec<String> {
        Setup::output_names(&self.0)
    }
    fn unused_fields(&self) -> Vec<FieldError> {
        Vec::new()
    }
    fn run(&self, request: &RunRequest<'_>, stream: &mut dyn Sink<Value>) -> Result<ModelRun, SetupError> {
        let _turn = self
            .0
            .opened
            .description
            .once_per_process
            .then(|| ONCE_PER_PROCESS.lock().unwrap_or_else(|p| p.into_inner()));
        let nominals = self.0.start(request)?;
        // A scalar `atol` is scaled by each state's nominal value (FMPy
        // #588): a state of nominal 1e5 gets 1e5 times the absolute
        // tolerance, as the FMU's author meant; a list is taken as given.
        let scaled;
        let request = match &request.options.step.atol {
            Tolerance::Scalar(atol) if nominals.iter().any(|&n| n != 1.0) => {
                let mut options = request.options.clone();
                options.step.atol = Tolerance::PerComponent(
                    nominals
                        .iter()
                        .map(|&n| atol * if n.is_finite() && n != 0.0 { n.abs() } else { 1.0 })
                        .collect(),
                );
                scaled = options;
                &RunRequest {
                    options: &scaled,
                    ..*request
                }
            }
            _ => request,
        };
        let run = registry::run_typed(&self.0, request, stream);
        let error = self.0.model.take_error();
        self.0.stop();
        let (mut trace, report) = run?;
        // A call that failed in the flow wrote NaN there: the FMU's error,
        // with its function and time, is the run's.
        if let (Some((t, e)), Outcome::Error { .. }) = (error, &trace.outcome) {
            trace.outcome = Outcome::error(
                t,
                SimError::Model {
                    t,
                    error: ModelError::new(e.to_string()),
                },
            );
        }
        Ok(ModelRun {
            trace: registry::erase_modes(trace),
            report,
        })
    }
}
