//! The JSON form of an automaton and its validation. Every error names the
//! place (`modes[1].flow.v`, `edges[0].guard`, …) and, for expressions, the
//! position in the expression; the loader never panics.

use super::expr::{is_identifier, is_reserved, Expr, Names, Slot};
use super::shared::SharedFlows;
use super::tables::{Interpolation, Table};
use super::{Automaton, Edge, Mode, Timing};
use hybridsim::model::{Direction, Guard, GuardKind};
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
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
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
    /// Named outputs `{name: expression}`, in every mode unless a mode
    /// defines its own.
    #[serde(default)]
    pub outputs: BTreeMap<String, String>,
    /// Lookup tables, called in expressions as functions: `valve(h)`.
    #[serde(default)]
    pub tables: BTreeMap<String, TableSpec>,
    /// Inputs: tables of the time, read in expressions as names; their
    /// breakpoints are time events.
    #[serde(default)]
    pub inputs: BTreeMap<String, InputSpec>,
}

/// How a table interpolates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum InterpolationName {
    /// Straight lines between breakpoints.
    #[default]
    Linear,
    /// Each value held up to the next breakpoint.
    Hold,
}

impl From<InterpolationName> for Interpolation {
    fn from(i: InterpolationName) -> Self {
        match i {
            InterpolationName::Linear => Interpolation::Linear,
            InterpolationName::Hold => Interpolation::Hold,
        }
    }
}

/// A lookup table: breakpoints `x` (strictly increasing) and values `y`.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Breakpoints.
    pub x: Vec<f64>,
    /// Values.
    pub y: Vec<f64>,
    /// `linear` (default) or `hold`.
    #[serde(default)]
    pub interpolation: InterpolationName,
}

/// An input: inline (`t` and `value`) or a column of a CSV file (`csv`,
/// `column`; the file's first column is the time).
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    /// Times (inline).
    #[serde(default)]
    pub t: Option<Vec<f64>>,
    /// Values (inline).
    #[serde(default)]
    pub value: Option<Vec<f64>>,
    /// A CSV file with a header line, relative to the scenario file.
    #[serde(default)]
    pub csv: Option<String>,
    /// The CSV column (default: the second, when the file has two).
    #[serde(default)]
    pub column: Option<String>,
    /// `linear` (default) or `hold`.
    #[serde(default)]
    pub interpolation: InterpolationName,
}

/// A variable and its initial value.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct VariableSpec {
    /// Its name.
    pub name: String,
    /// Its value at `t0`.
    pub init: f64,
}

/// A mode: its name and one flow expression per variable.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ModeSpec {
    /// Its name.
    pub name: String,
    /// `{variable: expression}` for `d variable / dt`.
    pub flow: BTreeMap<String, String>,
    /// This mode's definitions of outputs (over the global ones).
    #[serde(default)]
    pub outputs: BTreeMap<String, String>,
}

/// How a guard triggers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, schemars::JsonSchema)]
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
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EdgeSpec {
    /// A name for the event log (default `from->to`).
    #[serde(default)]
    pub name: Option<String>,
    /// Source mode; `*`: every mode (but the target, for a guarded edge),
    /// and then `after`/`every` are global clocks counting from `t0`.
    pub from: String,
    /// Target mode; `*`: stay in the mode left (only the resets apply).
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

pub use hybridsim_io::registry::{did_you_mean, FieldError, FieldErrors, LoadContext};

struct Scope<'a> {
    variables: &'a HashMap<&'a str, usize>,
    parameters: &'a BTreeMap<String, f64>,
    allow_state: bool,
    /// Every parameter and variable some expression reads, for the check
    /// that nothing in the file is a silent no-op.
    read: &'a RefCell<BTreeSet<String>>,
    /// The outputs' names, and whether this expression may read them (an
    /// output's own definition may not: it reads the state).
    outputs: &'a BTreeSet<String>,
    allow_outputs: bool,
    tables: &'a BTreeMap<String, Arc<Table>>,
    inputs: &'a BTreeMap<String, Arc<Table>>,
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
        if self.allow_outputs && self.outputs.contains(name) {
            // Checked as written; compiled with its definition in place.
            return Some(Slot::Const(0.0));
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

    fn table(&self, name: &str) -> Option<Arc<Table>> {
        let t = self.tables.get(name).cloned();
        if t.is_some() {
            self.read.borrow_mut().insert(name.to_string());
        }
        t
    }

    fn table_names(&self) -> Vec<String> {
        self.tables.keys().cloned().collect()
    }

    fn input(&self, name: &str) -> Option<Arc<Table>> {
        let t = self.allow_state.then(|| self.inputs.get(name).cloned()).flatten();
        if t.is_some() {
            self.read.borrow_mut().insert(name.to_string());
        }
        t
    }

    fn suggest(&self, name: &str) -> String {
        if self.inputs.contains_key(name) && !self.allow_state {
            return "; inputs depend on the time, and this takes parameters only".into();
        }
        if self.outputs.contains(name) {
            return if self.allow_state {
                "; outputs cannot read other outputs".into()
            } else {
                "; outputs depend on the state, and this takes parameters only".into()
            };
        }
        let parameters = self.parameters.keys().map(String::as_str);
        let tables = self.tables.keys().map(String::as_str);
        if self.allow_state {
            let more = self
                .variables
                .keys()
                .copied()
                .chain(self.inputs.keys().map(String::as_str));
            let outputs = self.outputs.iter().map(String::as_str).filter(|_| self.allow_outputs);
            did_you_mean(name, parameters.chain(tables).chain(more).chain(outputs))
        } else {
            did_you_mean(name, parameters.chain(tables))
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
    /// Every error is reported, up to [`hybridsim_io::registry::MAX_ERRORS`], each at its field.
    pub fn validate(self, ctx: &LoadContext) -> Result<Automaton, FieldErrors> {
        let max_events = hybridsim::options::default_max_jumps(self.variables.len()) as f64;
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
        let output_names: BTreeSet<String> = self
            .outputs
            .keys()
            .chain(self.modes.iter().flat_map(|m| m.outputs.keys()))
            .cloned()
            .collect();
        for name in &output_names {
            let field = if self.outputs.contains_key(name) {
                format!("outputs.{name}")
            } else {
                let m = self
                    .modes
                    .iter()
                    .position(|m| m.outputs.contains_key(name))
                    .unwrap_or(0);
                format!("modes[{m}].outputs.{name}")
            };
            errors.keep(check_name(name, field.clone(), "output"));
            if variables.contains_key(name.as_str()) || self.parameters.contains_key(name) {
                errors.push(FieldError::new(
                    field,
                    format!("`{name}` is already a variable or a parameter"),
                ));
            }
        }
        let (tables, inputs) = self.tables_and_inputs(ctx, &variables, &output_names, &mut errors);
        // Expressions of the model, which may read outputs; outputs'
        // definitions, which may not; and constants (parameters only).
        let with_outputs = Scope {
            variables: &variables,
            parameters: &self.parameters,
            allow_state: true,
            read: &read,
            outputs: &output_names,
            allow_outputs: true,
            tables: &tables,
            inputs: &inputs,
        };
        let scope = Scope {
            allow_outputs: false,
            ..with_outputs
        };
        let constants = Scope {
            allow_state: false,
            ..scope
        };
        // An expression in mode `m`: checked as written (positions and
        // names), then compiled with the mode's outputs written out.
        let compile_in = |text: &str, m: usize, field: String| -> Result<Expr, FieldError> {
            let checked = compile(text, &with_outputs, field.clone())?;
            if !names_in(text).any(|n| output_names.contains(n)) {
                return Ok(checked);
            }
            let def = |name: &str| {
                self.modes[m]
                    .outputs
                    .get(name)
                    .or_else(|| self.outputs.get(name))
                    .map(String::as_str)
            };
            compile(&super::outputs::inline(text, &def), &scope, field)
        };
        for (name, text) in &self.outputs {
            errors.keep(compile(text, &scope, format!("outputs.{name}")));
        }
        if self.modes.is_empty() {
            errors.push(FieldError::new("modes", "must hold at least one mode"));
        }
        let mut mode_index: HashMap<&str, usize> = HashMap::new();
        let mut modes = Vec::with_capacity(self.modes.len());
        for (m, spec) in self.modes.iter().enumerate() {
            if spec.name.is_empty() || spec.name == "*" {
                errors.push(FieldError::new(
                    format!("modes[{m}].name"),
                    "must not be empty or `*` (which edges use for every mode)",
                ));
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
                if let Some(ex) = errors.keep(compile_in(text, m, format!("modes[{m}].flow.{}", v.name))) {
                    flow.push(ex);
                }
            }
            let mut outputs = Vec::with_capacity(output_names.len());
            for name in &output_names {
                let own = spec.outputs.get(name);
                let Some(text) = own.or_else(|| self.outputs.get(name)) else {
                    errors.push(FieldError::new(
                        format!("modes[{m}].outputs"),
                        format!(
                            "mode `{}` has no definition of output `{name}` (give one here, or one for every mode in `outputs`)",
                            spec.name
                        ),
                    ));
                    continue;
                };
                let field = if own.is_some() {
                    format!("modes[{m}].outputs.{name}")
                } else {
                    format!("outputs.{name}")
                };
                // The global definitions were checked once, above.
                let compiled = if own.is_some() {
                    errors.keep(compile(text, &scope, field))
                } else {
                    Expr::compile(text, &scope).ok()
                };
                if let Some(ex) = compiled {
                    outputs.push(ex);
                }
            }
            modes.push(Mode {
                name: Arc::from(spec.name.as_str()),
                jacobian: std::sync::OnceLock::new(),
                shared: SharedFlows::build(&flow, self.variables.len()),
                flow,
                guarded: Vec::new(),
                guards: Vec::new(),
                timed: Vec::new(),
                outputs,
            });
        }
        let mut edges = Vec::with_capacity(self.edges.len());
        let mut clocks = 0usize;
        let mut written = Vec::with_capacity(self.edges.len());
        for (k, spec) in self.edges.iter().enumerate() {
            let field = |f: &str| format!("edges[{k}].{f}");
            let unknown_mode = |f: &str, name: &str| {
                let hint = did_you_mean(name, mode_index.keys().copied());
                FieldError::new(field(f), format!("unknown mode `{name}`{hint}"))
            };
            let (any_from, any_to) = (spec.from == "*", spec.to == "*");
            let from = mode_index.get(spec.from.as_str()).copied();
            let to = mode_index.get(spec.to.as_str()).copied();
            if from.is_none() && !any_from {
                errors.push(unknown_mode("from", &spec.from));
            }
            if to.is_none() && !any_to {
                errors.push(unknown_mode("to", &spec.to));
            }
            // The modes this edge leaves: one, or every mode (a guarded
            // edge from `*` not its own target, where it would fire again).
            let sources: Vec<usize> = match from {
                Some(f) => vec![f],
                None if any_from => (0..self.modes.len())
                    .filter(|&m| spec.guard.is_none() || any_to || Some(m) != to)
                    .collect(),
                None => Vec::new(),
            };
            let first_source = sources.first().copied().unwrap_or(0);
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
                    match errors.keep(compile_in(text, first_source, field("guard"))) {
                        Some(ex) => Some((text, kind, ex)),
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
                if errors
                    .keep(compile_in(text, first_source, format!("edges[{k}].reset.{var}")))
                    .is_some()
                {
                    reset.push((i, text));
                }
            }
            written.push([name.clone(), spec.from.clone(), spec.to.clone()]);
            if (from.is_none() && !any_from) || (to.is_none() && !any_to) {
                continue;
            }
            // A timer on an edge from `*` is a global clock.
            let clock = (any_from && timing.is_some()).then(|| {
                clocks += 1;
                clocks - 1
            });
            for &f in &sources {
                // Each mode's own copy reads that mode's outputs; the first
                // compiled without error above, the others read the same
                // names.
                let mode_field = |at: String| format!("{at} (in mode `{}`)", self.modes[f].name);
                let guard = match &guard {
                    Some((_, kind, ex)) if f == first_source => Some((ex.clone(), *kind)),
                    Some((text, kind, _)) => match errors.keep(compile_in(text, f, mode_field(field("guard")))) {
                        Some(ex) => Some((ex, *kind)),
                        None => continue,
                    },
                    None => None,
                };
                let mut compiled_reset = Vec::with_capacity(reset.len());
                for (i, text) in &reset {
                    let at = mode_field(format!("edges[{k}].reset.{}", self.variables[*i].name));
                    if let Some(ex) = errors.keep(compile_in(text, f, at)) {
                        compiled_reset.push((*i, ex));
                    }
                }
                let reset = compiled_reset;
                let index = edges.len();
                // One shared text for the guard, the edge and the event
                // log's label: copies of it never allocate.
                let name = hybridsim::Name::from(name.clone());
                if let Some((_, kind)) = &guard {
                    modes[f].guarded.push(index);
                    modes[f].guards.push(Guard {
                        name: name.clone(),
                        kind: *kind,
                        atol: spec.guard_atol,
                        // The interval search needs no time scale.
                        time_scale: None,
                    });
                } else {
                    modes[f].timed.push(index);
                }
                edges.push(Edge {
                    name: name.clone(),
                    from: f,
                    to: to.unwrap_or(f),
                    guard,
                    timing,
                    reset,
                    priority: spec.priority,
                    terminal: spec.terminal,
                    clock,
                    stay: any_to,
                    spec: k,
                });
            }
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
        let read = read.into_inner();
        let unused = self.unused(&read);
        // The breakpoints of the inputs read are the run's time events.
        let mut breaks: Vec<f64> = inputs
            .iter()
            .filter(|(name, _)| read.contains(name.as_str()))
            .flat_map(|(_, t)| t.breakpoints().iter().copied())
            .collect();
        breaks.sort_by(f64::total_cmp);
        breaks.dedup();
        let initial = initial.unwrap_or(0);
        Ok(Automaton {
            unused,
            variables: self.variables.iter().map(|v| v.name.clone()).collect(),
            init: self.variables.iter().map(|v| v.init).collect(),
            modes,
            edges,
            initial,
            clocks,
            outputs: output_names.into_iter().collect(),
            written,
            breaks,
        })
    }
}

impl AutomatonFields {
    /// The tables and the inputs, read and checked (names, points, CSV
    /// files); errors go to `errors`.
    fn tables_and_inputs(
        &self,
        ctx: &LoadContext,
        variables: &HashMap<&str, usize>,
        outputs: &BTreeSet<String>,
        errors: &mut FieldErrors,
    ) -> (BTreeMap<String, Arc<Table>>, BTreeMap<String, Arc<Table>>) {
        let taken =
            |name: &str| variables.contains_key(name) || self.parameters.contains_key(name) || outputs.contains(name);
        let mut tables = BTreeMap::new();
        for (name, spec) in &self.tables {
            let field = format!("tables.{name}");
            errors.keep(check_name(name, field.clone(), "table"));
            if taken(name) {
                errors.push(FieldError::new(
                    &*field,
                    format!("`{name}` is already a variable, parameter or output"),
                ));
            }
            let table = Table::new(name, spec.x.clone(), spec.y.clone(), spec.interpolation.into(), false)
                .map_err(|m| FieldError::new(&*field, format!("table `{name}` {m}")));
            if let Some(t) = errors.keep(table) {
                tables.insert(name.clone(), Arc::new(t));
            }
        }
        let mut inputs = BTreeMap::new();
        for (name, spec) in &self.inputs {
            let field = format!("inputs.{name}");
            errors.keep(check_name(name, field.clone(), "input"));
            if taken(name) || self.tables.contains_key(name) {
                errors.push(FieldError::new(
                    &*field,
                    format!("`{name}` is already a variable, parameter, output or table"),
                ));
            }
            let points = match (&spec.t, &spec.value, &spec.csv) {
                (Some(t), Some(v), None) => Ok((t.clone(), v.clone())),
                (None, None, Some(file)) => super::tables::read_csv_column(ctx.dir, file, spec.column.as_deref())
                    .map_err(|m| FieldError::new(format!("{field}.csv"), m)),
                _ => Err(FieldError::new(
                    &*field,
                    "give `t` and `value` (inline), or `csv` (a file whose first column is the time) with an optional `column`",
                )),
            };
            let Some((t, v)) = errors.keep(points) else { continue };
            let table = Table::new(name, t, v, spec.interpolation.into(), true)
                .map_err(|m| FieldError::new(&*field, format!("input `{name}` {m}")));
            if let Some(t) = errors.keep(table) {
                inputs.insert(name.clone(), Arc::new(t));
            }
        }
        (tables, inputs)
    }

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
        let tables = self.tables.keys().map(|n| ("tables", n));
        for (section, name) in tables.chain(self.inputs.keys().map(|n| ("inputs", n))) {
            if !read.contains(name) {
                unused.push(FieldError::new(
                    format!("{section}.{name}"),
                    format!("no expression reads `{name}`"),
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
