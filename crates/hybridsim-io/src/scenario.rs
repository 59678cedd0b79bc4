//! Scenario files: JSON documents that name a built-in model, its
//! parameters, the initial state, the time span and the solver settings.
//!
//! Common fields: `"model"` (required), `"description"`, `"t0"` (default 0),
//! `"t_end"` (required), `"solver"` ([`StepControl`]), `"events"`
//! ([`EventOptions`]), `"output"` ([`OutputOptions`]). Every other field
//! belongs to the model, which the [`registry`] looks up by name and which
//! parses them itself. Unknown fields are errors.

use crate::overrides::{self, Override};
use crate::registry::{
    self, FieldError, FieldErrors, LoadContext, LoadedModel, ModelRun, Registry, RunRequest, TypedModel,
};
use crate::strict;
use hybridsim::options::{EventOptions, OptionsError, OutputOptions, SimOptions, StepControl};
use hybridsim::simulator::SetupError;
use hybridsim::sink::Discard;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A scenario that cannot be used, with the file and the field at fault.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    /// The file.
    pub file: PathBuf,
    /// The field, as a path such as `solver.rtol` or `x0[1]`, when known.
    pub field: Option<String>,
    /// What is wrong.
    pub kind: ScenarioErrorKind,
    /// The file's other errors, each with its field, in file order (at most
    /// [`registry::MAX_ERRORS`] in all).
    pub more: Vec<(Option<String>, ScenarioErrorKind)>,
}

/// What is wrong with a scenario.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioErrorKind {
    /// The file cannot be read.
    #[error("cannot read the file: {0}")]
    Unreadable(String),
    /// The bytes are not one JSON document.
    #[error("not valid JSON: {0}")]
    Syntax(String),
    /// The document is not a JSON object.
    #[error("expected a JSON object at the top level")]
    NotAnObject,
    /// A required field is missing.
    #[error("missing; expected {expected}")]
    Missing {
        /// What the field should hold.
        expected: String,
    },
    /// `"model"` names no built-in model.
    #[error(
        "unknown model `{found}`{}; expected one of {}",
        registry::did_you_mean(found, known.iter().copied()),
        known.join(", ")
    )]
    UnknownModel {
        /// The name given.
        found: String,
        /// The names of the registry's models.
        known: Vec<&'static str>,
    },
    /// A field has the wrong type or a value out of its domain.
    #[error("{0}")]
    Invalid(String),
    /// A solver, event or output option is out of its domain.
    #[error(transparent)]
    Options(Box<OptionsError>),
    /// The model cannot start from the state given.
    #[error(transparent)]
    Setup(Box<SetupError>),
}

impl ScenarioError {
    /// An error in `file`, at `field` when known.
    pub fn new(file: &Path, field: Option<String>, kind: ScenarioErrorKind) -> Self {
        ScenarioError {
            file: file.to_path_buf(),
            field,
            kind,
            more: Vec::new(),
        }
    }

    /// The errors `all` (at least one) of `file` as one error.
    fn all(file: &Path, mut all: Vec<(Option<String>, ScenarioErrorKind)>) -> Self {
        all.truncate(registry::MAX_ERRORS);
        let mut rest = all.split_off(1);
        let (field, kind) = all.pop().unwrap_or((None, ScenarioErrorKind::NotAnObject));
        rest.shrink_to_fit();
        ScenarioError {
            file: file.to_path_buf(),
            field,
            kind,
            more: rest,
        }
    }

    /// Every error: `(field, kind)`, the first one first.
    pub fn errors(&self) -> impl Iterator<Item = (Option<&str>, &ScenarioErrorKind)> {
        std::iter::once((self.field.as_deref(), &self.kind)).chain(self.more.iter().map(|(f, k)| (f.as_deref(), k)))
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, (field, kind)) in self.errors().enumerate() {
            if k > 0 {
                writeln!(f)?;
            }
            match field {
                Some(field) => write!(f, "{}: field `{}`: {}", self.file.display(), field, kind)?,
                None => write!(f, "{}: {}", self.file.display(), kind)?,
            }
        }
        Ok(())
    }
}

impl std::error::Error for ScenarioError {}

/// A validated scenario. Its model is `dyn LoadedModel` when loaded through
/// a [`Registry`], or the entry's own type when loaded with
/// [`parse_typed`] (so that a caller that needs the setup's fields has
/// them without a downcast).
#[derive(Debug)]
pub struct Scenario<L: ?Sized = dyn LoadedModel> {
    /// Where it came from.
    pub file: PathBuf,
    /// Free text.
    pub description: Option<String>,
    /// Start time.
    pub t0: f64,
    /// End time.
    pub t_end: f64,
    /// Solver, event and output options.
    pub options: SimOptions,
    /// The model's name, as written in `"model"`.
    pub model_name: &'static str,
    /// The model, loaded by its registry entry.
    pub model: Arc<L>,
    /// `output.components`: the state components the trajectory CSV keeps,
    /// by index (default: all).
    pub components: Option<Vec<usize>>,
    /// What the file holds that changes nothing (an unused parameter):
    /// reported in the summary; [`Scenario::strict`] makes them errors.
    pub warnings: Vec<FieldError>,
}

impl<L: ?Sized> Clone for Scenario<L> {
    fn clone(&self) -> Self {
        Scenario {
            file: self.file.clone(),
            description: self.description.clone(),
            t0: self.t0,
            t_end: self.t_end,
            options: self.options.clone(),
            model_name: self.model_name,
            model: self.model.clone(),
            components: self.components.clone(),
            warnings: self.warnings.clone(),
        }
    }
}

impl<L: LoadedModel + 'static> Scenario<L> {
    /// The same scenario with its model seen as `dyn LoadedModel`, as the
    /// report takes it.
    pub fn erase(self) -> Scenario {
        Scenario {
            file: self.file,
            description: self.description,
            t0: self.t0,
            t_end: self.t_end,
            options: self.options,
            model_name: self.model_name,
            model: self.model,
            components: self.components,
            warnings: self.warnings,
        }
    }
}

impl<L: LoadedModel + ?Sized> Scenario<L> {
    /// The scenario if it has no warnings, else its warnings as errors
    /// (`--strict`).
    pub fn strict(self) -> Result<Self, ScenarioError> {
        if self.warnings.is_empty() {
            return Ok(self);
        }
        let all = self
            .warnings
            .iter()
            .map(|w| {
                (
                    Some(w.field.clone()),
                    ScenarioErrorKind::Invalid(format!("{} (--strict)", w.message)),
                )
            })
            .collect();
        Err(ScenarioError::all(&self.file, all))
    }

    /// What the scenario asks of a run; the model's charts if `charts`.
    pub fn request(&self, charts: bool) -> RunRequest<'_> {
        RunRequest {
            t0: self.t0,
            t_end: self.t_end,
            options: &self.options,
            charts,
        }
    }

    /// Simulates the scenario, with the model's charts.
    pub fn run(&self) -> Result<ModelRun, SetupError> {
        self.model.run(&self.request(true), &mut Discard::default())
    }

    /// Simulates the scenario without building the model's charts.
    pub fn run_without_figures(&self) -> Result<ModelRun, SetupError> {
        self.model.run(&self.request(false), &mut Discard::default())
    }
}

/// Reads and validates a scenario file whose model is one of `registry`'s.
pub fn load(registry: &Registry, path: &Path) -> Result<Scenario, ScenarioError> {
    load_with(registry, path, &[])
}

/// Reads a scenario file (`-`: standard input) and validates it with
/// `--set` overrides applied.
pub fn load_with(registry: &Registry, path: &Path, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
    let (file, bytes) = read(path)?;
    parse_with(registry, &file, &bytes, overrides)
}

/// Validates a scenario given as bytes; `file` names it in errors. Never
/// panics, whatever the bytes.
pub fn parse(registry: &Registry, file: &Path, bytes: &[u8]) -> Result<Scenario, ScenarioError> {
    parse_with(registry, file, bytes, &[])
}

/// As [`parse`], with `--set` overrides applied to the document first
/// ([`crate::overrides`]); an override that cannot apply is an error
/// naming its path.
pub fn parse_with(
    registry: &Registry,
    file: &Path,
    bytes: &[u8],
    overrides: &[Override],
) -> Result<Scenario, ScenarioError> {
    parse_core(file, bytes, overrides, registry.names(), |name, fields, ctx| {
        registry
            .find(name)
            .map(|entry| (entry.name(), entry.load(fields, ctx).map(Arc::from)))
    })
}

/// As [`parse_with`], with the one model `entry` (whose name the file's
/// `"model"` must give): the scenario's model is the entry's own type.
pub fn parse_typed<E: TypedModel>(
    entry: &E,
    file: &Path,
    bytes: &[u8],
    overrides: &[Override],
) -> Result<Scenario<E::Loaded>, ScenarioError> {
    parse_core(file, bytes, overrides, vec![entry.name()], |name, fields, ctx| {
        (name == entry.name()).then(|| (entry.name(), entry.load_typed(fields, ctx).map(Arc::new)))
    })
}

/// As [`parse_typed`], from a file (`-`: standard input).
pub fn load_typed<E: TypedModel>(
    entry: &E,
    path: &Path,
    overrides: &[Override],
) -> Result<Scenario<E::Loaded>, ScenarioError> {
    let (file, bytes) = read(path)?;
    parse_typed(entry, &file, &bytes, overrides)
}

/// The file's bytes and the name errors give it.
fn read(path: &Path) -> Result<(PathBuf, Vec<u8>), ScenarioError> {
    let unreadable = |e: std::io::Error| ScenarioError::new(path, None, ScenarioErrorKind::Unreadable(e.to_string()));
    if path == Path::new("-") {
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut std::io::stdin().lock(), &mut bytes).map_err(unreadable)?;
        return Ok((PathBuf::from("<stdin>"), bytes));
    }
    Ok((path.to_path_buf(), std::fs::read(path).map_err(unreadable)?))
}

/// A model loaded by name: its entry's name and the model, or its field
/// errors; `None` if no entry has the name.
type Loaded<L> = Option<(&'static str, Result<Arc<L>, FieldErrors>)>;

/// The loader for any model source: the common fields, then `load` for the
/// model's own (`known` names the models `load` knows, for errors).
fn parse_core<L: LoadedModel + ?Sized>(
    file: &Path,
    bytes: &[u8],
    overrides: &[Override],
    known: Vec<&'static str>,
    load: impl FnOnce(&str, Value, &LoadContext) -> Loaded<L>,
) -> Result<Scenario<L>, ScenarioError> {
    let err = |field: Option<String>, kind: ScenarioErrorKind| ScenarioError::new(file, field, kind);
    let mut value = strict::parse(bytes).map_err(|(field, message)| err(field, ScenarioErrorKind::Syntax(message)))?;
    for o in overrides {
        overrides::apply(&mut value, o).map_err(|m| err(Some(o.path.clone()), ScenarioErrorKind::Invalid(m)))?;
    }
    let Value::Object(mut map) = value else {
        return Err(err(None, ScenarioErrorKind::NotAnObject));
    };

    // Every error is collected, so that one run of the loader names them all.
    let mut errors: Vec<(Option<String>, ScenarioErrorKind)> = Vec::new();
    let field_error =
        |e: FieldError, errors: &mut Vec<_>| errors.push((Some(e.field), ScenarioErrorKind::Invalid(e.message)));
    macro_rules! keep {
        ($r:expr) => {
            match $r {
                Ok(v) => v,
                Err(all) => {
                    for e in all {
                        field_error(e, &mut errors);
                    }
                    None
                }
            }
        };
    }
    let name: Option<String> = keep!(take(&mut map, "model"));
    let description: Option<String> = keep!(take(&mut map, "description"));
    let t0: f64 = keep!(take(&mut map, "t0")).unwrap_or(0.0);
    let t_end: Option<f64> = keep!(take(&mut map, "t_end"));
    let step: StepControl = keep!(take(&mut map, "solver")).unwrap_or_default();
    let events: EventOptions = keep!(take(&mut map, "events")).unwrap_or_default();
    // `output.components` names states, which only the model knows: taken
    // out here, resolved once the model is loaded.
    let (components, event_names): (Option<Vec<String>>, Option<Vec<String>>) = match map.get_mut("output") {
        Some(Value::Object(o)) => {
            let prefix = |all: Vec<FieldError>| {
                all.into_iter()
                    .map(|e| FieldError::new(format!("output.{}", e.field), e.message))
                    .collect::<Vec<_>>()
            };
            let components = keep!(take(o, "components").map_err(prefix));
            // `event_states` as a list of names; "all" and "none" stay.
            let names = if matches!(o.get("event_states"), Some(Value::Array(_))) {
                keep!(take(o, "event_states").map_err(prefix))
            } else {
                None
            };
            (components, names)
        }
        _ => (None, None),
    };
    let output: OutputOptions = keep!(take(&mut map, "output")).unwrap_or_default();
    if !t0.is_finite() {
        field_error(
            FieldError::new("t0", format!("must be a finite number, found {t0}")),
            &mut errors,
        );
    }
    let t_end = match t_end {
        None => {
            errors.push((
                Some("t_end".into()),
                ScenarioErrorKind::Missing {
                    expected: "a number".into(),
                },
            ));
            t0 + 1.0
        }
        Some(t_end) if !(t_end.is_finite() && t_end > t0) => {
            field_error(
                FieldError::new(
                    "t_end",
                    format!("must be a finite number greater than t0 = {t0}, found {t_end}"),
                ),
                &mut errors,
            );
            t0 + 1.0
        }
        Some(t_end) => t_end,
    };
    let options = SimOptions { step, events, output };
    let ctx = LoadContext {
        t0,
        t_end,
        dir: file.parent(),
    };
    let model: Option<(&'static str, Arc<L>)> = match &name {
        None => {
            errors.push((
                Some("model".into()),
                ScenarioErrorKind::Missing {
                    expected: format!("one of {}", known.join(", ")),
                },
            ));
            None
        }
        Some(name) => match load(name, Value::Object(map), &ctx) {
            None => {
                errors.push((
                    Some("model".into()),
                    ScenarioErrorKind::UnknownModel {
                        found: name.clone(),
                        known,
                    },
                ));
                None
            }
            Some((entry_name, Ok(model))) => Some((entry_name, model)),
            Some((_, Err(FieldErrors(all)))) => {
                for e in all {
                    field_error(e, &mut errors);
                }
                None
            }
        },
    };
    let mut selected = None;
    let mut options = options;
    let mut warnings = Vec::new();
    if let Some((_, model)) = &model {
        // An override that sets a field the model never reads would change
        // nothing: a misspelt `--set parameters.Qpp`, or a sweep that varies
        // nothing, is an error at the override's path.
        for w in model.unused_fields() {
            match overrides.iter().find(|o| o.touches(&w.field)) {
                Some(o) => errors.push((
                    Some(o.path.clone()),
                    ScenarioErrorKind::Invalid(format!("setting it changes nothing: {}", w.message)),
                )),
                None => warnings.push(w),
            }
        }
    }
    if let Some((_, model)) = &model {
        // The trajectory's columns are the states and the outputs; an
        // event keeps states only.
        if let Some(wanted) = &components {
            let names = model.column_names();
            selected = Some(resolve_states(
                &names,
                wanted,
                "output.components",
                "column",
                &mut errors,
            ));
        }
        if let Some(wanted) = &event_names {
            let idx = resolve_states(
                &model.state_names(),
                wanted,
                "output.event_states",
                "state",
                &mut errors,
            );
            options.output.event_states = hybridsim::options::EventStates::Components(idx);
        }
    }
    if let Some((_, model)) = &model {
        let dim = model.dim();
        let sections = [
            ("solver", options.step.validate(dim)),
            ("events", options.events.validate()),
            ("output", options.output.validate()),
            ("output", options.output.validate_span(t0, t_end)),
        ];
        for (name, r) in sections {
            if let Err(e) = r {
                let field = match &e {
                    OptionsError::Invalid { field, .. } | OptionsError::ToleranceLength { field, .. } => *field,
                };
                errors.push((Some(format!("{name}.{field}")), ScenarioErrorKind::Options(Box::new(e))));
            }
        }
    }
    match model {
        Some((model_name, model)) if errors.is_empty() => Ok(Scenario {
            file: file.to_path_buf(),
            description,
            t0,
            t_end,
            options,
            model_name,
            model,
            components: selected,
            warnings,
        }),
        _ => Err(ScenarioError::all(file, errors)),
    }
}

/// The indices of the states named `wanted` among `names`; an unknown name
/// is an error at `field[k]` with a suggestion.
fn resolve_states(
    names: &[String],
    wanted: &[String],
    field: &str,
    what: &str,
    errors: &mut Vec<(Option<String>, ScenarioErrorKind)>,
) -> Vec<usize> {
    let mut idx = Vec::with_capacity(wanted.len());
    for (k, w) in wanted.iter().enumerate() {
        match names.iter().position(|n| n == w) {
            Some(i) => idx.push(i),
            None => errors.push((
                Some(format!("{field}[{k}]")),
                ScenarioErrorKind::Invalid(format!(
                    "no {what} is named `{w}`{}; the {what}s are {}",
                    registry::did_you_mean(w, names.iter().map(String::as_str)),
                    names.iter().take(12).cloned().collect::<Vec<_>>().join(", ")
                )),
            )),
        }
    }
    idx
}

/// Removes `key` from `map` and deserializes it; every error carries its
/// field path (see [`strict::deserialize_recovering`]).
fn take<T: DeserializeOwned>(map: &mut Map<String, Value>, key: &str) -> Result<Option<T>, Vec<FieldError>> {
    let Some(v) = map.remove(key) else { return Ok(None) };
    let (value, errors) = strict::deserialize_recovering::<T>(v, registry::MAX_ERRORS);
    if errors.is_empty() {
        return Ok(value);
    }
    Err(errors
        .into_iter()
        .map(|(path, message)| {
            let field = if path == "." {
                key.to_string()
            } else {
                format!("{key}.{path}")
            };
            FieldError::new(field.replace(".[", "["), message)
        })
        .collect())
}
