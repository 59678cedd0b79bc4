//! Expressions of JSON automata: checked with positions, parsed by this
//! crate's parser ([`super::ast`]) and by `exmex`, and evaluated at points
//! by their compiled bytecode ([`super::bytecode`]: no allocation, the
//! parameters folded in). exmex forms the symbolic derivatives of the
//! implicit methods' Jacobians, which are compiled in turn; its own
//! evaluation ([`Expr::eval_exmex`]) is the reference the tests hold the
//! bytecode to.

use super::ast::{self, IntervalOp, Op, Program};
use super::bytecode::Code;
use super::tables::Table;
use exmex::prelude::*;
use hybridsim::interval::Interval;
use std::collections::HashMap;
use std::fmt;
use std::sync::{Arc, Mutex, OnceLock};

/// Distinct names (and named numbers) one expression evaluates without
/// allocating; more are allowed and allocate on each evaluation.
pub const MAX_NAMES: usize = 32;

/// Most operands (numbers and names) in one expression, checked before
/// exmex parses it.
pub const MAX_OPERANDS: usize = 10_000;

/// Most operands of an expression that is differentiated symbolically for
/// the implicit methods' Jacobian. exmex differentiates recursively, in time
/// that grows faster than linearly (10 000 operands take minutes) and with
/// a stack frame per level (a 100-term sum overflows a 2 MB thread stack),
/// so a longer flow is differentiated by finite differences instead.
pub const MAX_DIFFERENTIATED_OPERANDS: usize = 64;

/// Deepest nesting of parentheses in one expression.
pub const MAX_DEPTH: usize = 256;

/// Longest expression text, in bytes (a bound on the work before the
/// operand count is known).
pub const MAX_LENGTH: usize = 1_000_000;

/// Functions that exmex knows, written `f(x)` (or `f(x, y)`).
const FUNCTIONS: &[&str] = &[
    "abs", "signum", "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh",
    "floor", "round", "ceil", "trunc", "fract", "exp", "sqrt", "cbrt", "ln", "log2", "log10", "log", "atan2", "min",
    "max",
];

/// The functions of two arguments; the others take one.
const BINARY: &[&str] = &["atan2", "min", "max"];

/// Constants that exmex knows.
const CONSTANTS: &[&str] = &["PI", "π", "E", "e", "TAU", "τ"];

/// Whether `name` cannot name a variable or parameter (it means a function
/// or a constant in expressions, or the time `t`).
pub fn is_reserved(name: &str) -> bool {
    name == "t" || FUNCTIONS.contains(&name) || CONSTANTS.contains(&name) || name.starts_with("__")
}

/// Expressions with more numbers than this have their numbers passed to
/// exmex as named constants (`__k0`, `__k1`, …): exmex parses numeric
/// literals in time quadratic in their count (8 000 of them: 236 ms, against
/// 10 ms for as many names).
const INLINE_LITERALS: usize = 64;

/// Whether `name` is an identifier `[A-Za-z_][A-Za-z0-9_]*`.
pub fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Where a name's value comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Slot {
    /// Component `i` of the state.
    State(usize),
    /// A parameter's value.
    Const(f64),
    /// The time `t`.
    Time,
}

/// Resolves names: state variables and parameters.
pub trait Names {
    /// The slot of `name`, if it is a variable or parameter (or `t`).
    fn resolve(&self, name: &str) -> Option<Slot>;

    /// A "did you mean" hint for the unknown `name` (default: none).
    fn suggest(&self, name: &str) -> String {
        let _ = name;
        String::new()
    }

    /// The lookup table called `name`, if there is one (called as a
    /// function of one argument).
    fn table(&self, name: &str) -> Option<Arc<Table>> {
        let _ = name;
        None
    }

    /// The names of the tables (for suggestions).
    fn table_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// The input named `name`, if there is one (a table of `t`, read as a
    /// name).
    fn input(&self, name: &str) -> Option<Arc<Table>> {
        let _ = name;
        None
    }
}

/// An expression that cannot be used, with the character position (from 0)
/// where the problem is, when known.
#[derive(Debug, Clone, PartialEq)]
pub struct ExprError {
    /// What is wrong.
    pub message: String,
    /// Character position in the expression.
    pub position: Option<usize>,
}

impl fmt::Display for ExprError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.position {
            Some(p) => write!(f, "{} at position {p}", self.message),
            None => write!(f, "{}", self.message),
        }
    }
}

impl std::error::Error for ExprError {}

/// A compiled expression.
#[derive(Clone)]
pub struct Expr {
    text: String,
    /// exmex's compiled form; `None` for an expression that reads a table
    /// or an input, which is evaluated from [`Expr::interval`]'s program
    /// at points ([`ast::eval_point`]).
    ex: Option<FlatEx<f64>>,
    slots: Vec<Slot>,
    /// Numbers and names in the text.
    operands: usize,
    /// The same expression as a postfix program over intervals.
    interval: Arc<Vec<IntervalOp>>,
    /// How it is evaluated at points.
    point: Point,
}

/// How an expression is evaluated at a point: a constant, a variable or
/// the time read directly (no call), else its bytecode, else (should the
/// bytecode not compile) exmex or the postfix program.
#[derive(Clone, Debug)]
enum Point {
    Const(f64),
    State(usize),
    Time,
    Code(Arc<Code>),
    Interpreted,
}

impl Point {
    fn of(code: Option<Code>) -> Point {
        match code {
            None => Point::Interpreted,
            Some(code) => match (code.constant(), code.variable()) {
                (Some(x), _) => Point::Const(x),
                (_, Some(Some(i))) => Point::State(i),
                (_, Some(None)) => Point::Time,
                _ => Point::Code(Arc::new(code)),
            },
        }
    }
}

impl fmt::Debug for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Expr({:?})", self.text)
    }
}

impl PartialEq for Expr {
    fn eq(&self, other: &Self) -> bool {
        self.text == other.text && self.slots == other.slots
    }
}

/// Checks the characters, the parentheses and every name of `text`, with
/// positions, before exmex parses it (whose errors carry no position), and
/// returns the text for exmex: numbers in scientific notation (`1e-3`,
/// `2E+2`) written out in decimal, since exmex reads `1e-3` as `1·e − 3`.
fn lex_check(text: &str, names: &dyn Names) -> Result<(String, Vec<f64>, usize), ExprError> {
    let chars: Vec<char> = text.chars().collect();
    // Open parentheses: position, the function called (if any), commas seen.
    let mut depth: Vec<(usize, Option<String>, usize)> = Vec::new();
    let mut pending_call: Option<String> = None;
    let mut i = 0;
    let err = |message: String, position: usize| {
        Err(ExprError {
            message,
            position: Some(position),
        })
    };
    if chars.iter().all(|c| c.is_whitespace()) {
        return Err(ExprError {
            message: "empty expression".into(),
            position: Some(0),
        });
    }
    let mut out = String::with_capacity(text.len());
    let mut literals: Vec<f64> = Vec::new();
    // What came last, for the grammar checks: an operand (number, name or
    // closing parenthesis) or not (start, operator, opening parenthesis,
    // comma).
    let mut after_operand = false;
    let numbers = text
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '.' || c == '_'))
        .filter(|w| w.starts_with(|c: char| c.is_ascii_digit() || c == '.'))
        .count();
    let name_literals = numbers > INLINE_LITERALS;
    let mut operands = 0usize;
    let mut operand = |position: usize| {
        operands += 1;
        if operands > MAX_OPERANDS {
            Err(ExprError {
                message: format!("has more than {MAX_OPERANDS} numbers and names"),
                position: Some(position),
            })
        } else {
            Ok(())
        }
    };
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            out.push(c);
            i += 1;
        } else if "+-*/^,".contains(c) {
            if c == ',' {
                match depth.last_mut() {
                    Some((_, Some(_), commas)) => *commas += 1,
                    _ => return err("`,` outside the arguments of a function".into(), i),
                }
            }
            let unary = c == '+' || c == '-';
            if !after_operand && !unary {
                return err(format!("`{c}` needs an operand before it"), i);
            }
            after_operand = false;
            out.push(c);
            i += 1;
        } else if c == '(' {
            if after_operand {
                return err("an operator is missing before `(`".into(), i);
            }
            if depth.len() >= MAX_DEPTH {
                return err(format!("nested more than {MAX_DEPTH} parentheses deep"), i);
            }
            depth.push((i, pending_call.take(), 0));
            out.push(c);
            i += 1;
        } else if c == ')' {
            let Some((_, call, commas)) = depth.pop() else {
                return err("unmatched `)`".into(), i);
            };
            if let Some(name) = call {
                let arity = if BINARY.contains(&name.as_str()) && names.table(&name).is_none() {
                    2
                } else {
                    1
                };
                if commas + 1 != arity {
                    return err(
                        format!(
                            "`{name}` takes {arity} argument{}, found {}",
                            if arity == 1 { "" } else { "s" },
                            commas + 1
                        ),
                        i,
                    );
                }
            }
            if !after_operand {
                return err("an operand is missing before `)`".into(), i);
            }
            after_operand = true;
            out.push(c);
            i += 1;
        } else if c.is_ascii_digit() || c == '.' {
            // A number, with an optional exponent such as 1e-3.
            let start = i;
            operand(start)?;
            if after_operand {
                return err("an operator is missing before this number".into(), start);
            }
            after_operand = true;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            let mut scientific = false;
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    i = j;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                    scientific = true;
                }
            }
            let literal: String = chars[start..i].iter().collect();
            let Ok(value) = literal.parse::<f64>() else {
                return err(format!("`{literal}` is not a number"), start);
            };
            if !value.is_finite() {
                return err(format!("`{literal}` is out of the double range"), start);
            }
            if name_literals {
                let k = literals
                    .iter()
                    .position(|v| v.to_bits() == value.to_bits())
                    .unwrap_or_else(|| {
                        literals.push(value);
                        literals.len() - 1
                    });
                out.push_str(&format!("__k{k}"));
            } else if scientific {
                // Display writes the shortest decimal that reads back to the
                // same double, without an exponent.
                out.push_str(&format!("{value}"));
            } else {
                out.push_str(&literal);
            }
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            operand(start)?;
            if after_operand {
                return err("an operator is missing before this name".into(), start);
            }
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            let word: String = chars[start..i].iter().collect();
            out.push_str(&word);
            let mut j = i;
            while j < chars.len() && chars[j].is_whitespace() {
                j += 1;
            }
            let called = j < chars.len() && chars[j] == '(';
            // A function name is followed by its parenthesis; any other name
            // is an operand.
            after_operand = !called;
            if called {
                pending_call = Some(word.clone());
                if !FUNCTIONS.contains(&word.as_str()) && names.table(&word).is_none() {
                    let tables = names.table_names();
                    let known = FUNCTIONS.iter().copied().chain(tables.iter().map(String::as_str));
                    let hint = hybridsim_io::registry::did_you_mean(&word, known);
                    return err(format!("unknown function `{word}`{hint}"), start);
                }
            } else if !CONSTANTS.contains(&word.as_str())
                && names.resolve(&word).is_none()
                && names.input(&word).is_none()
            {
                let hint = names.suggest(&word);
                return err(format!("unknown variable or parameter `{word}`{hint}"), start);
            }
        } else {
            return err(format!("unexpected character `{c}`"), i);
        }
    }
    if let Some(&(open, _, _)) = depth.last() {
        return err("unclosed `(`".into(), open);
    }
    if !after_operand {
        return err("an operand is missing at the end".into(), chars.len());
    }
    Ok((out, literals, operands))
}

/// The derivatives exmex has formed in this process, by expression text and
/// variable index: exmex takes about 0.5 ms per partial derivative even of a
/// short flow, so a sweep or a Python session that loads the same automaton
/// many times differentiates each flow once. (A cache of a pure function:
/// the derivative depends on the text alone, and the slots that give its
/// variables their values stay with each loaded expression.) A failure is
/// kept too, as its message.
type Derivatives = Mutex<HashMap<(String, usize), Result<FlatEx<f64>, String>>>;

fn derivatives() -> &'static Derivatives {
    static CACHE: OnceLock<Derivatives> = OnceLock::new();
    CACHE.get_or_init(Derivatives::default)
}

fn not_differentiable(reason: &str) -> ExprError {
    ExprError {
        message: format!("cannot be differentiated: {reason}"),
        position: None,
    }
}

/// `∂ex/∂(variable var)` if this process has formed it already.
fn known_derivative(ex: &FlatEx<f64>, var: usize) -> Option<Result<FlatEx<f64>, ExprError>> {
    let key = (ex.unparse().to_string(), var);
    let cache = derivatives().lock().ok()?;
    cache.get(&key).map(|d| d.clone().map_err(|e| not_differentiable(&e)))
}

/// `∂ex/∂(variable var)`, formed by exmex (and kept) unless known.
fn derivative(ex: &FlatEx<f64>, var: usize) -> Result<FlatEx<f64>, ExprError> {
    if let Some(d) = known_derivative(ex, var) {
        return d;
    }
    let d = ex.clone().partial(var).map_err(|e| e.to_string());
    if let Ok(mut c) = derivatives().lock() {
        c.insert((ex.unparse().to_string(), var), d.clone());
    }
    d.map_err(|e| not_differentiable(&e))
}

impl Expr {
    /// Checks and compiles `text`, resolving its names with `names`.
    pub fn compile(text: &str, names: &dyn Names) -> Result<Expr, ExprError> {
        if text.len() > MAX_LENGTH {
            return Err(ExprError {
                message: format!("is {} characters long, at most {MAX_LENGTH} are supported", text.len()),
                position: Some(MAX_LENGTH),
            });
        }
        let (normalized, literals, operands) = lex_check(text, names)?;
        // exmex reads `-a^b` as `(−a)^b` and `a^b^c` as `(a^b)^c`: the text
        // it parses is this crate's own parse written back with the
        // parentheses that fix both (see `ast`).
        let program = ast::parse(&normalized).map_err(|message| ExprError {
            message: format!("cannot parse: {message}"),
            position: None,
        })?;
        let interval = resolve_interval(&program, &literals, names);
        if interval.iter().any(|op| matches!(op, IntervalOp::Table(_))) {
            // Tables and inputs are no functions exmex knows: evaluated
            // natively, differentiated by finite differences.
            return Ok(Self::without_exmex(text, interval, operands));
        }
        // exmex fails on some texts this crate's checks and parser accept
        // (a call of two arguments inside another's second argument,
        // `min(x, min(x, x) + x)`): such an expression is evaluated by its
        // bytecode all the same, and differentiated by finite differences.
        let Ok(ex) = exmex::parse::<f64>(&program.exmex_text()) else {
            return Ok(Self::without_exmex(text, interval, operands));
        };
        let vars = ex.var_names();
        let mut slots = Vec::with_capacity(vars.len());
        for v in vars {
            if let Some(k) = v.strip_prefix("__k").and_then(|k| k.parse::<usize>().ok()) {
                if let Some(&value) = literals.get(k) {
                    slots.push(Slot::Const(value));
                    continue;
                }
            }
            let slot = names.resolve(v).ok_or_else(|| ExprError {
                message: format!("unknown variable or parameter `{v}`{}", names.suggest(v)),
                position: text.find(v.as_str()),
            })?;
            slots.push(slot);
        }
        Ok(Expr {
            text: text.to_string(),
            ex: Some(ex),
            slots,
            operands,
            point: Point::of(Code::compile(&interval)),
            interval: Arc::new(interval),
        })
    }

    /// An expression that exmex does not take: evaluated by its bytecode
    /// (by the postfix program should that fail to compile), differentiated
    /// by finite differences.
    fn without_exmex(text: &str, interval: Vec<IntervalOp>, operands: usize) -> Expr {
        let slots = interval
            .iter()
            .filter_map(|op| match op {
                IntervalOp::State(i) => Some(Slot::State(*i)),
                IntervalOp::Time => Some(Slot::Time),
                _ => None,
            })
            .collect();
        Expr {
            text: text.to_string(),
            ex: None,
            slots,
            operands,
            point: Point::of(Code::compile(&interval)),
            interval: Arc::new(interval),
        }
    }

    /// An enclosure of the expression's values for `t` and the state
    /// anywhere in the intervals `t` and `y` ([`hybridsim::interval`]),
    /// computed on the scratch stack `stack`.
    pub fn eval_interval(&self, t: Interval, y: &[Interval], stack: &mut Vec<Interval>) -> Interval {
        ast::eval_interval(&self.interval, t, y, stack)
    }

    /// [`Expr::eval_interval`] with the enclosure of its time derivative,
    /// `dy` enclosing `dy/dt` on the same piece.
    pub fn eval_interval_slope(
        &self,
        t: Interval,
        y: &[Interval],
        dy: &[Interval],
        stack: &mut Vec<ast::Dual>,
    ) -> ast::Dual {
        ast::eval_interval_slope(&self.interval, t, y, dy, stack)
    }

    /// [`Expr::eval`] of an expression that reads a table or an input: out
    /// of line, so that exmex's path stays as small as it was.
    #[inline(never)]
    fn eval_native(&self, t: f64, y: &[f64]) -> f64 {
        thread_local! {
            static STACK: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        STACK.with(|stack| ast::eval_point(&self.interval, t, y, &mut stack.borrow_mut()))
    }

    /// The value at `(t, y)` from the postfix program that the interval
    /// screen reads, by this crate's own evaluator: how an expression that
    /// reads a table or an input is evaluated ([`Expr::eval`] does so for
    /// them); for the others it must agree with exmex, which tests check.
    pub fn eval_postfix(&self, t: f64, y: &[f64]) -> f64 {
        ast::eval_point(&self.interval, t, y, &mut Vec::new())
    }

    /// Appends the state components that the expression's interval
    /// evaluation reads.
    pub fn states_read(&self, out: &mut Vec<usize>) {
        out.extend(self.interval.iter().filter_map(|op| match op {
            IntervalOp::State(i) => Some(*i),
            _ => None,
        }));
    }

    /// The source text.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Its resolved postfix program (what the bytecode and the interval
    /// screen are compiled from).
    pub(crate) fn program(&self) -> &[IntervalOp] {
        &self.interval
    }

    /// Whether it reads the time `t`.
    pub fn reads_time(&self) -> bool {
        self.slots.iter().any(|s| matches!(s, Slot::Time))
    }

    /// Whether it reads a state variable.
    pub fn reads_state(&self) -> bool {
        self.slots.iter().any(|s| matches!(s, Slot::State(_)))
    }

    /// `∂/∂y_component` of the expression, formed symbolically (exmex's
    /// differentiation, once per process): `Ok(None)` when the expression
    /// does not read that component (the derivative is zero), `Err` when
    /// exmex cannot differentiate one of its operators (`abs`, `signum`,
    /// `min`, `max`, `floor`, …: the flow is not differentiable everywhere,
    /// and the methods use finite differences instead).
    pub fn partial(&self, component: usize) -> Result<Option<Expr>, ExprError> {
        self.partial_by(component, |ex, var| Some(derivative(ex, var)))
            .unwrap_or_else(|| Err(not_differentiable("no derivative")))
    }

    /// [`Expr::partial`] if it needs no differentiation by exmex (the
    /// derivative is zero, known in this process, or refused by the
    /// operand cap); `None` otherwise.
    pub fn known_partial(&self, component: usize) -> Option<Result<Option<Expr>, ExprError>> {
        self.partial_by(component, known_derivative)
    }

    fn partial_by(
        &self,
        component: usize,
        derivative: impl Fn(&FlatEx<f64>, usize) -> Option<Result<FlatEx<f64>, ExprError>>,
    ) -> Option<Result<Option<Expr>, ExprError>> {
        let Some(var) = self.slots.iter().position(|s| *s == Slot::State(component)) else {
            return Some(Ok(None));
        };
        if self.operands > MAX_DIFFERENTIATED_OPERANDS {
            return Some(Err(ExprError {
                message: format!(
                    "has {} operands, more than the {MAX_DIFFERENTIATED_OPERANDS} differentiated symbolically",
                    self.operands
                ),
                position: None,
            }));
        }
        let Some(own) = &self.ex else {
            return Some(Err(not_differentiable("it reads a lookup table or an input, or exmex does not parse it")));
        };
        let ex = match derivative(own, var)? {
            Ok(ex) => ex,
            Err(e) => return Some(Err(e)),
        };
        // exmex keeps the variable list of the original expression, so the
        // derivative reads the same slots.
        if ex.var_names().len() != self.slots.len() {
            return Some(Err(not_differentiable("its derivative reads other variables")));
        }
        let point = Point::of(compile_derivative(&ex, &self.slots));
        Some(Ok(Some(Expr {
            text: format!("d({})/d#{component}", self.text),
            ex: Some(ex),
            slots: self.slots.clone(),
            operands: self.operands,
            // A derivative is evaluated at points only.
            interval: Arc::new(vec![IntervalOp::Value(Interval::ENTIRE)]),
            point,
        })))
    }

    /// The value at `(t, y)`, from the bytecode (from exmex where there is
    /// none); NaN where it is undefined (the engine then stops with a
    /// non-finite error naming the place).
    #[inline]
    pub fn eval(&self, t: f64, y: &[f64]) -> f64 {
        match &self.point {
            Point::Const(x) => *x,
            Point::State(i) => y.get(*i).copied().unwrap_or(f64::NAN),
            Point::Time => t,
            Point::Code(code) => code.eval(t, y),
            Point::Interpreted => self.eval_exmex(t, y),
        }
    }

    /// Whether it is evaluated from bytecode (or is a constant or a
    /// variable read directly).
    pub fn is_compiled(&self) -> bool {
        !matches!(self.point, Point::Interpreted)
    }

    /// The value at `(t, y)` by exmex's evaluator (by this crate's stack
    /// machine for an expression that reads a table or an input): the
    /// reference for the bytecode.
    pub fn eval_exmex(&self, t: f64, y: &[f64]) -> f64 {
        let Some(ex) = &self.ex else {
            return self.eval_native(t, y);
        };
        let value = |s: &Slot| match *s {
            Slot::State(i) => y[i],
            Slot::Const(v) => v,
            Slot::Time => t,
        };
        if self.slots.len() <= MAX_NAMES {
            let mut buf = [0.0; MAX_NAMES];
            for (b, s) in buf.iter_mut().zip(&self.slots) {
                *b = value(s);
            }
            ex.eval(&buf[..self.slots.len()]).unwrap_or(f64::NAN)
        } else {
            // More names than the stack buffer holds: one allocation per
            // evaluation.
            let buf: Vec<f64> = self.slots.iter().map(value).collect();
            ex.eval(&buf).unwrap_or(f64::NAN)
        }
    }
}

/// The bytecode of a derivative that exmex formed: its text (exmex writes
/// it back with every operation in parentheses) parsed by this crate's
/// parser, its variables — those of the original expression, in exmex's
/// order — read from `slots`. `None` if exmex wrote something the parser
/// does not read; the derivative is then evaluated by exmex.
fn compile_derivative(ex: &FlatEx<f64>, slots: &[Slot]) -> Option<Code> {
    let names = ex.var_names();
    let text = ex.unparse().to_string();
    // exmex writes variables in braces ({x}) where a name could be misread.
    let text = text.replace(['{', '}'], "");
    let program = ast::parse(&text).ok()?;
    let mut ops = Vec::with_capacity(program.ops.len());
    for op in &program.ops {
        ops.push(match op {
            Op::Number(x) => IntervalOp::Value(Interval::point(*x)),
            Op::Name(n) => {
                if let Some(v) = constant(n) {
                    IntervalOp::Value(Interval::around(v))
                } else {
                    match slots.get(names.iter().position(|v| v == n)?)? {
                        Slot::State(i) => IntervalOp::State(*i),
                        Slot::Const(v) => IntervalOp::Value(Interval::point(*v)),
                        Slot::Time => IntervalOp::Time,
                    }
                }
            }
            Op::Neg => IntervalOp::Neg,
            Op::Binary(c) => IntervalOp::Binary(*c),
            Op::Call(name, arity) => IntervalOp::Call(FUNCTIONS.iter().copied().find(|f| f == name)?, *arity),
        });
    }
    let code = Code::compile(&ops)?;
    // exmex's text is not this crate's grammar by contract: the compiled
    // derivative is kept only if it agrees with exmex's own evaluation at
    // a few points (else exmex evaluates it).
    let probe = |k: usize| {
        let vals: Vec<f64> = (0..slots.len()).map(|i| 0.3 + 0.7 * ((i * 7 + k * 3) % 11) as f64 / 11.0).collect();
        let state_len = slots
            .iter()
            .filter_map(|s| if let Slot::State(i) = s { Some(i + 1) } else { None })
            .max()
            .unwrap_or(0);
        let mut y = vec![0.0; state_len];
        let mut t = 0.0;
        let mut buf = Vec::with_capacity(slots.len());
        for (s, v) in slots.iter().zip(&vals) {
            buf.push(match *s {
                Slot::State(i) => {
                    y[i] = *v;
                    *v
                }
                Slot::Const(c) => c,
                Slot::Time => {
                    t = *v;
                    *v
                }
            });
        }
        (ex.eval(&buf).unwrap_or(f64::NAN), code.eval(t, &y))
    };
    let agree = (0..3).all(|k| {
        let (a, b) = probe(k);
        (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
    });
    agree.then_some(code)
}

/// The value of one of exmex's named constants.
fn constant(name: &str) -> Option<f64> {
    use std::f64::consts::{E, PI, TAU};
    match name {
        "PI" | "π" => Some(PI),
        "E" | "e" => Some(E),
        "TAU" | "τ" => Some(TAU),
        _ => None,
    }
}

/// `program` with its names resolved for interval evaluation: state
/// components and `t` read their intervals, parameters and numbers are
/// points, the irrational constants the interval around their rounded
/// value; a name that does not resolve (none does, after `lex_check`)
/// proves nothing.
fn resolve_interval(program: &Program, literals: &[f64], names: &dyn Names) -> Vec<IntervalOp> {
    let mut ops = Vec::with_capacity(program.ops.len());
    for op in &program.ops {
        let resolved = match op {
            Op::Number(x) => IntervalOp::Value(Interval::point(*x)),
            Op::Name(n) => {
                if let Some(v) = constant(n) {
                    ops.push(IntervalOp::Value(Interval::around(v)));
                    continue;
                }
                if let Some(k) = n.strip_prefix("__k").and_then(|k| k.parse::<usize>().ok()) {
                    if let Some(&v) = literals.get(k) {
                        ops.push(IntervalOp::Value(Interval::point(v)));
                        continue;
                    }
                }
                match names.resolve(n) {
                    Some(Slot::State(i)) => IntervalOp::State(i),
                    Some(Slot::Const(v)) => IntervalOp::Value(Interval::point(v)),
                    Some(Slot::Time) => IntervalOp::Time,
                    // An input: its table applied to `t`.
                    None => match names.input(n) {
                        Some(table) => {
                            ops.push(IntervalOp::Time);
                            IntervalOp::Table(table)
                        }
                        None => IntervalOp::Value(Interval::ENTIRE),
                    },
                }
            }
            Op::Neg => IntervalOp::Neg,
            Op::Binary(c) => IntervalOp::Binary(*c),
            Op::Call(name, arity) => match names.table(name) {
                Some(table) => IntervalOp::Table(table),
                None => IntervalOp::Call(
                    FUNCTIONS.iter().copied().find(|f| f == name).unwrap_or("unknown"),
                    *arity,
                ),
            },
        };
        ops.push(resolved);
    }
    ops
}
