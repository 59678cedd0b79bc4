//! The JSON form of an automaton and its validation. Every error names the
//! place (`modes[1].flow.v`, `edges[0].guard`, …) and, for expressions, the
//! position in the expression; the loader never panics.

use super::expr::{is_identifier, is_reserved, Expr, Names, Slot};
use super::{Automaton, Edge, Mode, Timing};
use crate::engine::model::{Direction, Guard, GuardKind};
use serde::Deserialize;
use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::Arc;

/// The identifiers in an expression's text (for messages about names).
fn names_in(text: &str) -> impl Iterator<Item = &str> {
    text.split(|c: char| !(c.is_alphanumeric() || c == '_'))
        .filter(|w| w.chars().next().is_some_and(|c| c.is_alphabetic() || c == '_'))
}

/// The fields of a `"model": "automaton"` scenario.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AutomatonFields {
    /// Continuous variables, in state order.
    pub variables: Vec<VariableSpec>,
    /// Named constants usable in every expression.
    #[serde(default)]
    pub parameters: BTreeMap<String, f64>,
    /// The modes.
    pub modes: Vec<ModeSpec>,
    /// The edges.
    #[serde(default)]
    pub edges: Vec<EdgeSpec>,
    /// Name of the initial mode.
    pub initial_mode: String,
}

/// A variable and its initial value.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariableSpec {
    /// Its name.
    pub name: String,
    /// Its value at `t0`.
    pub init: f64,
}

/// A mode: its name and one flow expression per variable.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeSpec {
    /// Its name.
    pub name: String,
    /// `{variable: expression}` for `d variable / dt`.
    pub flow: BTreeMap<String, String>,
}

/// How a guard triggers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KindName {
    /// Jump set `g ≥ 0`.
    JumpSet,
    /// Crossing from `g < 0` to `g > 0`.
    Rising,
    /// Crossing from `g > 0` to `g < 0`.
    Falling,
    /// Either crossing.
    Either,
}

/// An edge: a guard with its kind, or a time event; and resets.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeSpec {
    /// A name for the event log (default `from->to`).
    #[serde(default)]
    pub name: Option<String>,
    /// Source mode.
    pub from: String,
    /// Target mode.
    pub to: String,
    /// The guard expression `g(t, y)`.
    #[serde(default)]
    pub guard: Option<String>,
    /// How the guard triggers (default `jump_set`).
    #[serde(default)]
    pub kind: Option<KindName>,
    /// A time event this long after entry into `from` (parameters only).
    #[serde(default)]
    pub after: Option<String>,
    /// A periodic time event with this period from entry (parameters only).
    #[serde(default)]
    pub every: Option<String>,
    /// `{variable: expression}` assignments, all evaluated on `y(t⁻)`.
    #[serde(default)]
    pub reset: BTreeMap<String, String>,
    /// Higher fires first when several edges are enabled at once (default 0).
    #[serde(default)]
    pub priority: i64,
    /// Ends the run right after this edge is taken (outcome `stopped`).
    #[serde(default)]
    pub terminal: bool,
    /// The guard's own zero band (default: `events.guard_atol`).
    #[serde(default)]
    pub guard_atol: Option<f64>,
}

pub use crate::models::registry::{did_you_mean, FieldError, FieldErrors, LoadContext};

struct Scope<'a> {
    variables: &'a HashMap<&'a str, usize>,
    parameters: &'a BTreeMap<String, f64>,
    allow_state: bool,
    /// Every parameter and variable some expression reads, for the check
    /// that nothing in the file is a silent no-op.
    read: &'a RefCell<BTreeSet<String>>,
}

impl Names for Scope<'_> {
    fn resolve(&self, name: &str) -> Option<Slot> {
        if name == "t" {
            return self.allow_state.then_some(Slot::Time);
        }
        if let Some(&v) = self.parameters.get(name) {
            self.read.borrow_mut().insert(name.to_string());
            return Some(Slot::Const(v));
        }
        if self.allow_state {
            let slot = self.variables.get(name).map(|&i| Slot::State(i));
            if slot.is_some() {
                self.read.borrow_mut().insert(name.to_string());
            }
            slot
        } else {
            None
        }
    }

    fn suggest(&self, name: &str) -> String {
        let parameters = self.parameters.keys().map(String::as_str);
        if self.allow_state {
            did_you_mean(name, parameters.chain(self.variables.keys().copied()))
        } else {
            did_you_mean(name, parameters)
        }
    }
}

fn compile(text: &str, scope: &Scope<'_>, field: String) -> Result<Expr, FieldError> {
    Expr::compile(text, scope).map_err(|e| FieldError::new(field, format!("{e} in `{text}`")))
}

fn check_name(name: &str, field: String, what: &str) -> Result<(), FieldError> {
    if !is_identifier(name) {
        return Err(FieldError::new(
            field,
            format!("{what} `{name}` is not a name (letters, digits and _, not starting with a digit)"),
        ));
    }
    if is_reserved(name) {
        return Err(FieldError::new(
            field,
            format!("{what} `{name}` is reserved: it means the time, a function or a constant in expressions"),
        ));
    }
    Ok(())
}

impl AutomatonFields {
    /// Validates and compiles the automaton.
    /// Every error is reported, up to [`crate::models::registry::MAX_ERRORS`], each at its field.
    pub fn validate(self, ctx: &LoadContext) -> Result<Automaton, FieldErrors> {
        let max_events = crate::engine::options::default_max_jumps(self.variables.len()) as f64;
        let mut errors = FieldErrors::collect();
        if self.variables.is_empty() {
            errors.push(FieldError::new("variables", "must hold at least one variable"));
        }
        let mut variables: HashMap<&str, usize> = HashMap::new();
        for (i, v) in self.variables.iter().enumerate() {
            errors.keep(check_name(&v.name, format!("variables[{i}].name"), "variable"));
            if variables.insert(v.name.as_str(), i).is_some() {
                errors.push(FieldError::new(
                    format!("variables[{i}].name"),
                    format!("duplicate variable `{}`", v.name),
                ));
            }
            if !v.init.is_finite() {
                errors.push(FieldError::new(
                    format!("variables[{i}].init"),
                    format!("must be finite, found {}", v.init),
                ));
            }
        }
        for (name, value) in &self.parameters {
            errors.keep(check_name(name, format!("parameters.{name}"), "parameter"));
            if variables.contains_key(name.as_str()) {
                errors.push(FieldError::new(
                    format!("parameters.{name}"),
                    format!("`{name}` is both a variable and a parameter"),
                ));
            }
            if !value.is_finite() {
                errors.push(FieldError::new(
                    format!("parameters.{name}"),
                    format!("must be finite, found {value}"),
                ));
            }
        }
        let read = RefCell::new(BTreeSet::new());
        let scope = Scope {
            variables: &variables,
            parameters: &self.parameters,
            allow_state: true,
            read: &read,
        };
        let constants = Scope {
            variables: &variables,
            parameters: &self.parameters,
            allow_state: false,
            read: &read,
        };
        if self.modes.is_empty() {
            errors.push(FieldError::new("modes", "must hold at least one mode"));
        }
        let mut mode_index: HashMap<&str, usize> = HashMap::new();
        let mut modes = Vec::with_capacity(self.modes.len());
        for (m, spec) in self.modes.iter().enumerate() {
            if spec.name.is_empty() {
                errors.push(FieldError::new(format!("modes[{m}].name"), "must not be empty"));
            }
            if mode_index.insert(spec.name.as_str(), m).is_some() {
                errors.push(FieldError::new(
                    format!("modes[{m}].name"),
                    format!("duplicate mode `{}`", spec.name),
                ));
            }
            for var in spec.flow.keys() {
                if !variables.contains_key(var.as_str()) {
                    let hint = did_you_mean(var, variables.keys().copied());
                    errors.push(FieldError::new(
                        format!("modes[{m}].flow.{var}"),
                        format!("unknown variable `{var}` in mode `{}`{hint}", spec.name),
                    ));
                }
            }
            let mut flow = Vec::with_capacity(self.variables.len());
            for v in &self.variables {
                let Some(text) = spec.flow.get(&v.name) else {
                    errors.push(FieldError::new(
                        format!("modes[{m}].flow"),
                        format!("mode `{}` has no flow for variable `{}`", spec.name, v.name),
                    ));
                    continue;
                };
                if let Some(ex) = errors.keep(compile(text, &scope, format!("modes[{m}].flow.{}", v.name))) {
                    flow.push(ex);
                }
            }
            modes.push(Mode {
                name: Arc::from(spec.name.as_str()),
                jacobian: std::sync::OnceLock::new(),
                flow,
                guarded: Vec::new(),
                guards: Vec::new(),
                timed: Vec::new(),
            });
        }
        let mut edges = Vec::with_capacity(self.edges.len());
        for (k, spec) in self.edges.iter().enumerate() {
            let field = |f: &str| format!("edges[{k}].{f}");
            let unknown_mode = |f: &str, name: &str| {
                let hint = did_you_mean(name, mode_index.keys().copied());
                FieldError::new(field(f), format!("unknown mode `{name}`{hint}"))
            };
            let from = mode_index.get(spec.from.as_str()).copied();
            let to = mode_index.get(spec.to.as_str()).copied();
            if from.is_none() {
                errors.push(unknown_mode("from", &spec.from));
            }
            if to.is_none() {
                errors.push(unknown_mode("to", &spec.to));
            }
            // Names label edges in the event log and the report. A name may
            // be given to several edges (one transition from several modes);
            // a default name shared by two edges gets its index.
            let default_name = |k: usize| {
                let s = &self.edges[k];
                format!("{}->{}", s.from, s.to)
            };
            let name = match &spec.name {
                Some(n) => n.clone(),
                None => {
                    let plain = default_name(k);
                    let shared = (0..self.edges.len()).any(|o| {
                        o != k
                            && (self.edges[o].name.as_deref() == Some(plain.as_str())
                                || (self.edges[o].name.is_none() && default_name(o) == plain))
                    });
                    if shared {
                        format!("{plain} (edges[{k}])")
                    } else {
                        plain
                    }
                }
            };

            // One trigger: a guard, a timer (`after` or `every`), or a
            // guarded timer (`after` and a jump-set `guard`: Stateflow's
            // `after(d) && cond`).
            match (spec.guard.is_some(), spec.after.is_some(), spec.every.is_some()) {
                (_, true, true) => {
                    errors.push(FieldError::new(field("every"), "give `after` or `every`, not both"));
                    continue;
                }
                (true, false, true) => {
                    errors.push(FieldError::new(
                        field("every"),
                        "`every` cannot be combined with a `guard` (`after` can)",
                    ));
                    continue;
                }
                (false, false, false) => {
                    errors.push(FieldError::new(
                        field("guard"),
                        "each edge needs a `guard`, an `after` or an `every` (or a `guard` with an `after`)",
                    ));
                    continue;
                }
                _ => {}
            }
            if spec.kind.is_some() && spec.guard.is_none() {
                {
                    errors.push(FieldError::new(
                        field("kind"),
                        "`kind` applies only to an edge with a `guard`",
                    ));
                    continue;
                }
            }
            if spec.guard_atol.is_some() && spec.guard.is_none() {
                {
                    errors.push(FieldError::new(
                        field("guard_atol"),
                        "`guard_atol` applies only to an edge with a `guard`",
                    ));
                    continue;
                }
            }
            if let Some(a) = spec.guard_atol {
                if !(a.is_finite() && a >= 0.0) {
                    {
                        errors.push(FieldError::new(
                            field("guard_atol"),
                            format!("must be a finite number ≥ 0, found {a}"),
                        ));
                        continue;
                    }
                }
            }
            let guard = match &spec.guard {
                Some(text) => {
                    let kind = match spec.kind.unwrap_or(KindName::JumpSet) {
                        KindName::JumpSet => GuardKind::JumpSet,
                        KindName::Rising => GuardKind::Crossing(Direction::Rising),
                        KindName::Falling => GuardKind::Crossing(Direction::Falling),
                        KindName::Either => GuardKind::Crossing(Direction::Either),
                    };
                    if spec.after.is_some() && kind != GuardKind::JumpSet {
                        {
                            errors.push(FieldError::new(
                                field("kind"),
                                "a guard combined with `after` is a condition: its kind must be `jump_set`",
                            ));
                            continue;
                        }
                    }
                    match errors.keep(compile(text, &scope, field("guard"))) {
                        Some(ex) => Some((ex, kind)),
                        None => continue,
                    }
                }
                None => None,
            };
            let constant = |text: &str, f: &str, allow_zero: bool| -> Result<f64, FieldError> {
                if let Some(var) = names_in(text).find(|n| variables.contains_key(n)) {
                    return Err(FieldError::new(
                        field(f),
                        format!("`{f}` takes parameters only, and `{var}` is a variable: the instant must be known on entry into the mode"),
                    ));
                }
                let ex = compile(text, &constants, field(f))?;
                let v = ex.eval(0.0, &[]);
                let ok = v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0));
                if ok && v > 0.0 && v < ctx.min_delay() {
                    Err(FieldError::new(
                        field(f),
                        format!(
                            "{v:e} is below the shortest delay this run can tell apart, {:e} (1000 × the event-time resolution 100·ε·|t| at |t| = {})",
                            ctx.min_delay(),
                            ctx.t0.abs().max(ctx.t_end.abs())
                        ),
                    ))
                } else if ok && f == "every" && (ctx.t_end - ctx.t0) / v > max_events {
                    Err(FieldError::new(
                        field(f),
                        format!(
                            "a period of {v:e} makes about {:.2e} events over the run, more than the limit of {max_events} (events.max_jumps; default: what fits in 2 GB)",
                            (ctx.t_end - ctx.t0) / v
                        ),
                    ))
                } else if ok {
                    Ok(v)
                } else {
                    let bound = if allow_zero { "≥ 0" } else { "> 0" };
                    Err(FieldError::new(
                        field(f),
                        format!("must evaluate to a finite number {bound}, found {v} from `{text}`"),
                    ))
                }
            };
            let timing = match (&spec.after, &spec.every) {
                (Some(a), _) => match errors.keep(constant(a, "after", true)) {
                    Some(v) => Some(Timing::After(v)),
                    None => continue,
                },
                (_, Some(e)) => match errors.keep(constant(e, "every", false)) {
                    Some(v) => Some(Timing::Every(v)),
                    None => continue,
                },
                _ => None,
            };
            let mut reset = Vec::with_capacity(spec.reset.len());
            for (var, text) in &spec.reset {
                let Some(&i) = variables.get(var.as_str()) else {
                    let hint = did_you_mean(var, variables.keys().copied());
                    errors.push(FieldError::new(
                        format!("edges[{k}].reset.{var}"),
                        format!("reset of an unknown variable `{var}`{hint}"),
                    ));
                    continue;
                };
                if let Some(ex) = errors.keep(compile(text, &scope, format!("edges[{k}].reset.{var}"))) {
                    reset.push((i, ex));
                }
            }
            let (Some(from), Some(to)) = (from, to) else { continue };
            if let Some((_, kind)) = &guard {
                modes[from].guarded.push(k);
                modes[from].guards.push(Guard {
                    name: name.clone().into(),
                    kind: *kind,
                    atol: spec.guard_atol,
                    // The interval search needs no time scale.
                    time_scale: None,
                });
            } else {
                modes[from].timed.push(k);
            }
            edges.push(Edge {
                name,
                from,
                to,
                guard,
                timing,
                reset,
                priority: spec.priority,
                terminal: spec.terminal,
            });
        }
        let initial = mode_index.get(self.initial_mode.as_str()).copied();
        if initial.is_none() {
            let hint = did_you_mean(&self.initial_mode, mode_index.keys().copied());
            errors.push(FieldError::new(
                "initial_mode",
                format!("unknown mode `{}`{hint}", self.initial_mode),
            ));
        }
        errors.check()?;
        let unused = self.unused(&read.into_inner());
        let initial = initial.unwrap_or(0);
        Ok(Automaton {
            unused,
            variables: self.variables.iter().map(|v| v.name.clone()).collect(),
            init: self.variables.iter().map(|v| v.init).collect(),
            modes,
            edges,
            initial,
        })
    }
}

impl AutomatonFields {
    /// The fields that change nothing: parameters that no expression reads,
    /// and variables that no flow or reset changes and no expression reads
    /// (each a constant column). `read` holds the names expressions read.
    fn unused(&self, read: &BTreeSet<String>) -> Vec<FieldError> {
        let mut unused = Vec::new();
        for name in self.parameters.keys() {
            if !read.contains(name) {
                let hint = did_you_mean(name, read.iter().map(String::as_str));
                unused.push(FieldError::new(
                    format!("parameters.{name}"),
                    format!("no expression reads parameter `{name}`{hint}"),
                ));
            }
        }
        for (i, v) in self.variables.iter().enumerate() {
            let zero_flow = |m: &ModeSpec| {
                m.flow
                    .get(&v.name)
                    .is_none_or(|text| text.trim().parse::<f64>() == Ok(0.0))
            };
            let reset = self.edges.iter().any(|e| e.reset.contains_key(&v.name));
            if !read.contains(&v.name) && !reset && self.modes.iter().all(zero_flow) {
                unused.push(FieldError::new(
                    format!("variables[{i}]"),
                    format!(
                        "variable `{}` never changes (its flow is 0 in every mode and no edge resets it) and no expression reads it",
                        v.name
                    ),
                ));
            }
        }
        unused
    }
}
