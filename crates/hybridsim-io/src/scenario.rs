//! Scenario files: JSON documents that name a built-in model, its
//! parameters, the initial state, the time span and the solver settings.
//!
//! Common fields: `"model"` (required), `"description"`, `"t0"` (default 0),
//! `"t_end"` (required), `"solver"` ([`StepControl`]), `"events"`
//! ([`EventOptions`]), `"output"` ([`OutputOptions`]). Every other field
//! belongs to the model, which the [`registry`] looks up by name and which
//! parses them itself. Unknown fields are errors.

use crate::overrides::{self, Override};
use crate::registry::{self, FieldError, FieldErrors, LoadContext, LoadedModel, ModelRun, Registry};
use crate::strict;
use hybridsim::options::{EventOptions, OptionsError, OutputOptions, SimOptions, StepControl};
use hybridsim::simulator::SetupError;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value};
use std::any::Any;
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

/// A validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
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
    pub model: Arc<dyn LoadedModel>,
    /// `output.components`: the state components the trajectory CSV keeps,
    /// by index (default: all).
    pub components: Option<Vec<usize>>,
    /// What the file holds that changes nothing (an unused parameter):
    /// reported in the summary; [`Scenario::strict`] makes them errors.
    pub warnings: Vec<FieldError>,
}

impl Scenario {
    /// The loaded model as its concrete type (the type its registry entry
    /// loads), if it is `T`.
    pub fn setup<T: Any>(&self) -> Option<&T> {
        let any: &dyn Any = &*self.model;
        any.downcast_ref::<T>()
    }

    /// The scenario if it has no warnings, else its warnings as errors
    /// (`--strict`).
    pub fn strict(self) -> Result<Scenario, ScenarioError> {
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

    /// Simulates the scenario.
    pub fn run(&self) -> Result<ModelRun, SetupError> {
        self.model.run(self.t0, self.t_end, &self.options)
    }

    /// Simulates the scenario without building the model's figures.
    pub fn run_without_figures(&self) -> Result<ModelRun, SetupError> {
        self.model.run_without_figures(self.t0, self.t_end, &self.options)
    }
}

/// Reads and validates a scenario file whose model is one of `registry`'s.
pub fn load(registry: &Registry, path: &Path) -> Result<Scenario, ScenarioError> {
    load_with(registry, path, &[])
}

/// Reads a scenario file (`-`: standard input) and validates it with
/// `--set` overrides applied.
pub fn load_with(registry: &Registry, path: &Path, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
    if path == Path::new("-") {
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut std::io::stdin().lock(), &mut bytes)
            .map_err(|e| ScenarioError::new(path, None, ScenarioErrorKind::Unreadable(e.to_string())))?;
        return parse_with(registry, Path::new("<stdin>"), &bytes, overrides);
    }
    let bytes = std::fs::read(path)
        .map_err(|e| ScenarioError::new(path, None, ScenarioErrorKind::Unreadable(e.to_string())))?;
    parse_with(registry, path, &bytes, overrides)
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
    let err = |field: Option<String>, kind: ScenarioErrorKind| ScenarioError::new(file, field, kind);
    let mut value = strict::parse(bytes).map_err(|(field, message)| err(field, ScenarioErrorKind::Syntax(message)))?;
    for o in overrides {
        overrides::apply(&mut value, o).map_err(|m| err(Some(o.path.clone()), ScenarioErrorKind::Invalid(m)))?;
    }
    let Value::Object(mut map) = value else {
        return Err(err(None, ScenarioErrorKind::NotAnObject));
    };
    let known = || registry.names().join(", ");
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
    let entry = match &name {
        None => {
            errors.push((
                Some("model".into()),
                ScenarioErrorKind::Missing {
                    expected: format!("one of {}", known()),
                },
            ));
            None
        }
        Some(name) => {
            let entry = registry.find(name);
            if entry.is_none() {
                errors.push((
                    Some("model".into()),
                    ScenarioErrorKind::UnknownModel {
                        found: name.clone(),
                        known: registry.names(),
                    },
                ));
            }
            entry
        }
    };
    let model = entry.and_then(|entry| {
        match entry.load(
            Value::Object(map),
            &LoadContext {
                t0,
                t_end,
                dir: file.parent(),
            },
        ) {
            Ok(model) => Some((entry, model)),
            Err(FieldErrors(all)) => {
                for e in all {
                    field_error(e, &mut errors);
                }
                None
            }
        }
    });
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
        Some((entry, model)) if errors.is_empty() => Ok(Scenario {
            file: file.to_path_buf(),
            description,
            t0,
            t_end,
            options,
            model_name: entry.name(),
            model: Arc::from(model),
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
