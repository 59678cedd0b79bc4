//! Scenario files: JSON documents that name a built-in model, its
//! parameters, the initial state, the time span and the solver settings.
//!
//! Common fields: `"model"` (required), `"description"`, `"t0"` (default 0),
//! `"t_end"` (required), `"solver"` ([`StepControl`]), `"events"`
//! ([`EventOptions`]), `"output"` ([`OutputOptions`]). Every other field
//! belongs to the model. Unknown fields are errors.

use crate::engine::options::{EventOptions, OptionsError, OutputOptions, SimOptions, StepControl};
use crate::models::parking::config::{BoxSetup, ParkingFields, ParkingSetup, Validated};
use crate::models::{BouncingBall, Heater, Thermostat};
use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_json::{Map, Value};
use std::fmt;
use std::path::{Path, PathBuf};

/// A scenario that cannot be used, with the file and the field at fault.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    /// The file.
    pub file: PathBuf,
    /// The field, as a path such as `solver.rtol` or `x0[1]`, when known.
    pub field: Option<String>,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.field {
            Some(field) => write!(f, "{}: field `{}`: {}", self.file.display(), field, self.message),
            None => write!(f, "{}: {}", self.file.display(), self.message),
        }
    }
}

impl std::error::Error for ScenarioError {}

/// The names of the built-in models, as written in `"model"`.
pub const MODELS: &[&str] = &[
    "automaton",
    "bouncing-ball",
    "linear-supervisor",
    "parking",
    "thermostat",
];

/// A built-in model with its initial condition.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelSetup {
    /// `"bouncing-ball"`: fields `gravity`, `restitution`, `x0 = [height, velocity]`.
    BouncingBall {
        /// The model.
        model: BouncingBall,
        /// Initial state.
        x0: Vec<f64>,
    },
    /// `"thermostat"`: fields `rate`, `ambient`, `heater`, `low`, `high`,
    /// `x0 = [T]`, `initial_mode` (`"on"` or `"off"`).
    Thermostat {
        /// The model.
        model: Thermostat,
        /// Initial state.
        x0: Vec<f64>,
        /// Initial mode.
        mode0: Heater,
    },
    /// `"parking"`: the supervisor of Hespanha, Liberzon and Morse; see
    /// [`ParkingFields`].
    Parking(Box<ParkingSetup>),
    /// `"parking"` with `"candidates": {"box": ...}`: state sharing.
    ParkingBox(Box<BoxSetup>),
    /// `"automaton"`: a hybrid automaton written in the file.
    Automaton(Box<crate::models::automaton::Automaton>),
    /// `"linear-supervisor"`: the appendix's supervisor for linear plants,
    /// with its initial state and mode.
    Linear(
        Box<(
            crate::models::linear::LinearSupervisor,
            Vec<f64>,
            crate::models::linear::LinearMode,
        )>,
    ),
}

impl ModelSetup {
    /// The model's name as written in scenario files.
    pub fn name(&self) -> &'static str {
        match self {
            ModelSetup::BouncingBall { .. } => "bouncing-ball",
            ModelSetup::Thermostat { .. } => "thermostat",
            ModelSetup::Parking(_) | ModelSetup::ParkingBox(_) => "parking",
            ModelSetup::Automaton(_) => "automaton",
            ModelSetup::Linear(_) => "linear-supervisor",
        }
    }

    /// Dimension of the continuous state.
    pub fn dim(&self) -> usize {
        match self {
            ModelSetup::BouncingBall { .. } => 2,
            ModelSetup::Thermostat { .. } => 1,
            ModelSetup::Parking(p) => p.y0.len(),
            ModelSetup::ParkingBox(p) => p.y0.len(),
            ModelSetup::Automaton(a) => a.variables.len(),
            ModelSetup::Linear(l) => l.1.len(),
        }
    }

    /// Names of the state components, for CSV headers.
    pub fn state_names(&self) -> Vec<String> {
        let names: &[&str] = match self {
            ModelSetup::BouncingBall { .. } => &["height", "velocity"],
            ModelSetup::Thermostat { .. } => &["temperature"],
            ModelSetup::Parking(p) => {
                let n = p.model.n();
                let mut names: Vec<String> = ["x1", "x2", "theta"].iter().map(|s| s.to_string()).collect();
                // Linear form, then (after `change_of_variables`) log form.
                for k in 0..n {
                    names.extend(["x", "y", "z"].map(|c| format!("e{c}|e{c}hat_p{k}")));
                }
                names.extend((0..n).map(|k| format!("pibar|v_p{k}")));
                if p.model.circle().is_some() {
                    names.extend(["R_minus_r_star".to_string(), "z".to_string()]);
                }
                return names;
            }
            ModelSetup::Automaton(a) => return a.variables.clone(),
            ModelSetup::Linear(l) => {
                let (model, n) = (&l.0, l.0.n());
                let mut names: Vec<String> = (0..n).map(|i| format!("x{i}")).collect();
                for c in &model.candidates {
                    names.extend((0..n).map(|i| format!("xhat_{}_{i}", c.name)));
                }
                names.extend(model.candidates.iter().map(|c| format!("pi_{}", c.name)));
                return names;
            }
            ModelSetup::ParkingBox(p) => {
                // S0..S7 hold the coefficient form, then the minimum form
                // (the event `change_of_variables` marks the change).
                let mut names: Vec<String> = [
                    "x1",
                    "x2",
                    "theta",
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
                ]
                .iter()
                .map(|s| s.to_string())
                .collect();
                if p.model.circle().is_some() {
                    names.extend(["R_minus_r_star".to_string(), "z".to_string()]);
                }
                return names;
            }
        };
        names.iter().map(|s| s.to_string()).collect()
    }
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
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
    /// The model.
    pub setup: ModelSetup,
}

/// Reads and validates a scenario file.
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let bytes = std::fs::read(path).map_err(|e| ScenarioError {
        file: path.to_path_buf(),
        field: None,
        message: format!("cannot read the file: {e}"),
    })?;
    parse(path, &bytes)
}

/// Validates a scenario given as bytes; `file` names it in errors. Never
/// panics, whatever the bytes.
pub fn parse(file: &Path, bytes: &[u8]) -> Result<Scenario, ScenarioError> {
    let err = |field: Option<String>, message: String| ScenarioError {
        file: file.to_path_buf(),
        field,
        message,
    };
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value: Value = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let field = (path != ".").then_some(path);
        err(field, format!("not valid JSON: {}", e.into_inner()))
    })?;
    de.end().map_err(|e| err(None, format!("not valid JSON: {e}")))?;
    let Value::Object(mut map) = value else {
        return Err(err(None, "expected a JSON object at the top level".into()));
    };
    let model: String = take(&mut map, "model")
        .map_err(|(f, m)| err(Some(f), m))?
        .ok_or_else(|| {
            err(
                Some("model".into()),
                format!("missing; expected one of {}", MODELS.join(", ")),
            )
        })?;
    let description: Option<String> = located(file, take(&mut map, "description"))?;
    let t0: f64 = located(file, take(&mut map, "t0"))?.unwrap_or(0.0);
    let t_end: f64 = located(file, take(&mut map, "t_end"))?
        .ok_or_else(|| err(Some("t_end".into()), "missing; expected a number".into()))?;
    let step: StepControl = located(file, take(&mut map, "solver"))?.unwrap_or_default();
    let events: EventOptions = located(file, take(&mut map, "events"))?.unwrap_or_default();
    let output: OutputOptions = located(file, take(&mut map, "output"))?.unwrap_or_default();
    if !t0.is_finite() {
        return Err(err(Some("t0".into()), format!("must be a finite number, found {t0}")));
    }
    if !(t_end.is_finite() && t_end > t0) {
        return Err(err(
            Some("t_end".into()),
            format!("must be a finite number greater than t0 = {t0}, found {t_end}"),
        ));
    }
    let options = SimOptions { step, events, output };
    let rest = Value::Object(map);
    let setup = match model.as_str() {
        "bouncing-ball" => {
            let f: BallFields = located(file, typed(rest))?;
            check_state(&f.x0, 2, "[height, velocity]").map_err(|(fl, m)| err(Some(fl), m))?;
            check(
                f.gravity.is_finite() && f.gravity > 0.0,
                "gravity",
                "a finite number > 0",
                f.gravity,
            )
            .map_err(|(fl, m)| err(Some(fl), m))?;
            check(
                (0.0..1.0).contains(&f.restitution),
                "restitution",
                "a number in [0, 1)",
                f.restitution,
            )
            .map_err(|(fl, m)| err(Some(fl), m))?;
            ModelSetup::BouncingBall {
                model: BouncingBall {
                    gravity: f.gravity,
                    restitution: f.restitution,
                },
                x0: f.x0,
            }
        }
        "thermostat" => {
            let f: ThermostatFields = located(file, typed(rest))?;
            check_state(&f.x0, 1, "[temperature]").map_err(|(fl, m)| err(Some(fl), m))?;
            check(
                f.rate.is_finite() && f.rate > 0.0,
                "rate",
                "a finite number > 0",
                f.rate,
            )
            .map_err(|(fl, m)| err(Some(fl), m))?;
            let ordered = [f.ambient, f.low, f.high, f.heater].iter().all(|v| v.is_finite())
                && f.ambient < f.low
                && f.low < f.high
                && f.high < f.heater;
            if !ordered {
                return Err(err(
                    Some("low".into()),
                    format!(
                        "the temperatures must satisfy ambient < low < high < heater, found {} < {} < {} < {}",
                        f.ambient, f.low, f.high, f.heater
                    ),
                ));
            }
            ModelSetup::Thermostat {
                model: Thermostat {
                    rate: f.rate,
                    ambient: f.ambient,
                    heater: f.heater,
                    low: f.low,
                    high: f.high,
                },
                x0: f.x0,
                mode0: f.initial_mode,
            }
        }
        "parking" => {
            let f: ParkingFields = located(file, typed(rest))?;
            let setup = located(file, f.validate(t0))?;
            match setup {
                Validated::Grid(g) => ModelSetup::Parking(Box::new(g)),
                Validated::Box(b) => ModelSetup::ParkingBox(Box::new(b)),
            }
        }
        "linear-supervisor" => {
            let f: crate::models::linear::LinearFields = located(file, typed(rest))?;
            ModelSetup::Linear(Box::new(located(file, f.validate())?))
        }
        "automaton" => {
            let f: crate::models::automaton::spec::AutomatonFields = located(file, typed(rest))?;
            ModelSetup::Automaton(Box::new(located(file, f.validate())?))
        }
        other => {
            return Err(err(
                Some("model".into()),
                format!("unknown model `{other}`; expected one of {}", MODELS.join(", ")),
            ))
        }
    };
    let dim = setup.dim();
    let section = |name: &str, r: Result<(), OptionsError>| {
        r.map_err(|e| {
            let field = match &e {
                OptionsError::Invalid { field, .. } | OptionsError::ToleranceLength { field, .. } => *field,
            };
            err(Some(format!("{name}.{field}")), e.to_string())
        })
    };
    section("solver", options.step.validate(dim))?;
    section("events", options.events.validate())?;
    section("output", options.output.validate())?;
    section("output", options.output.validate_span(t_end - t0))?;
    Ok(Scenario {
        file: file.to_path_buf(),
        description,
        t0,
        t_end,
        options,
        setup,
    })
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BallFields {
    gravity: f64,
    restitution: f64,
    x0: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ThermostatFields {
    rate: f64,
    ambient: f64,
    heater: f64,
    low: f64,
    high: f64,
    x0: Vec<f64>,
    initial_mode: Heater,
}

fn located<T>(file: &Path, r: Result<T, (String, String)>) -> Result<T, ScenarioError> {
    r.map_err(|(field, message)| ScenarioError {
        file: file.to_path_buf(),
        field: Some(field),
        message,
    })
}

/// Removes `key` from `map` and deserializes it; errors carry the field path.
fn take<T: DeserializeOwned>(map: &mut Map<String, Value>, key: &str) -> Result<Option<T>, (String, String)> {
    let Some(v) = map.remove(key) else { return Ok(None) };
    serde_path_to_error::deserialize(v).map(Some).map_err(|e| {
        let inner = e.path().to_string();
        let path = if inner == "." {
            key.to_string()
        } else {
            format!("{key}.{inner}")
        };
        (path.replace(".[", "["), e.into_inner().to_string())
    })
}

/// Deserializes the model's own fields; errors carry the field path.
fn typed<T: DeserializeOwned>(v: Value) -> Result<T, (String, String)> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        let message = e.into_inner().to_string();
        // A missing or unknown field is named in the message itself.
        let field = if path == "." {
            field_in_message(&message).unwrap_or_else(|| ".".into())
        } else {
            path
        };
        (field.replace(".[", "["), message)
    })
}

fn field_in_message(message: &str) -> Option<String> {
    let start = message.find('`')? + 1;
    let len = message[start..].find('`')?;
    Some(message[start..start + len].to_string())
}

fn check(ok: bool, field: &str, expected: &str, value: f64) -> Result<(), (String, String)> {
    if ok {
        Ok(())
    } else {
        Err((field.to_string(), format!("must be {expected}, found {value}")))
    }
}

fn check_state(x0: &[f64], dim: usize, layout: &str) -> Result<(), (String, String)> {
    if x0.len() != dim {
        return Err((
            "x0".into(),
            format!("must have {dim} components {layout}, found {}", x0.len()),
        ));
    }
    if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
        return Err((format!("x0[{i}]"), format!("must be finite, found {}", x0[i])));
    }
    Ok(())
}
