//! The grammar of expressions, as mathematics (and Python) writes it:
//! `+ −` < `* /` < unary `−`/`+` < `^`, with `^` right-associative, so that
//! `-a^b` is `−(a^b)`, `a^b^c` is `a^(b^c)` and `2^-1` is `2^(−1)`.
//!
//! exmex binds unary minus tighter than `^` (its `-2^2` is 4) and groups
//! `^` from the left, so the text handed to it is this module's parse
//! written back with the parentheses that make exmex read the same tree
//! ([`Program::exmex_text`]). The same parse, as a postfix program, is
//! what the interval screen evaluates ([`eval_interval`], [`eval_interval_slope`]): one
//! reading of the text for the values, the derivatives and the enclosures.
//!
//! The input is text that `expr::lex_check` has accepted (numbers, names,
//! `+ - * / ^`, parentheses and commas in a valid arrangement), so the
//! parser only orders operators; both passes are iterative, with no
//! recursion however long the expression.

use hybridsim::interval::Interval;

/// One instruction of the postfix program.
#[derive(Debug, Clone, PartialEq)]
pub enum Op {
    /// A number, as written.
    Number(f64),
    /// A name: variable, parameter, constant or `t` (resolved by the caller).
    Name(String),
    /// Unary minus.
    Neg,
    /// Binary `+ - * / ^`.
    Binary(char),
    /// A function of `arity` (1 or 2) arguments.
    Call(String, usize),
}

/// An expression as a postfix program, with the token texts for writing it
/// back.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    /// The instructions.
    pub ops: Vec<Op>,
    /// The source text of each `Number`, in order (written back verbatim).
    numbers: Vec<String>,
}

/// A token of the operator stack.
#[derive(Debug, Clone)]
enum Pending {
    Open,
    Call(String, usize),
    Unary(char),
    Binary(char),
}

fn precedence(p: &Pending) -> u8 {
    match p {
        Pending::Binary('+' | '-') => 1,
        Pending::Binary('*' | '/') => 2,
        Pending::Unary(_) => 3,
        Pending::Binary('^') => 4,
        _ => 0,
    }
}

/// Parses `text` (accepted by the lexer) into a postfix program by the
/// shunting-yard algorithm. `Err` only for text the lexer would reject.
pub fn parse(text: &str) -> Result<Program, String> {
    let chars: Vec<char> = text.chars().collect();
    let mut ops = Vec::new();
    let mut numbers = Vec::new();
    let mut stack: Vec<Pending> = Vec::new();
    let mut after_operand = false;
    let mut i = 0;
    let pop_to = |stack: &mut Vec<Pending>, ops: &mut Vec<Op>, out: Pending| match out {
        Pending::Unary('-') => ops.push(Op::Neg),
        Pending::Unary(_) => {}
        Pending::Binary(c) => ops.push(Op::Binary(c)),
        Pending::Call(name, arity) => ops.push(Op::Call(name, arity)),
        Pending::Open => stack.push(Pending::Open),
    };
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit() || c == '.' {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            let literal: String = chars[start..i].iter().collect();
            let value = literal
                .parse::<f64>()
                .map_err(|_| format!("`{literal}` is not a number"))?;
            ops.push(Op::Number(value));
            numbers.push(literal);
            after_operand = true;
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            let word: String = chars[start..i].iter().collect();
            let mut j = i;
            while j < chars.len() && chars[j].is_whitespace() {
                j += 1;
            }
            if j < chars.len() && chars[j] == '(' {
                stack.push(Pending::Call(word, 1));
                stack.push(Pending::Open);
                i = j + 1;
                after_operand = false;
            } else {
                ops.push(Op::Name(word));
                after_operand = true;
            }
        } else if c == '(' {
            stack.push(Pending::Open);
            after_operand = false;
            i += 1;
        } else if c == ')' || c == ',' {
            loop {
                match stack.pop() {
                    Some(Pending::Open) => break,
                    Some(p) => pop_to(&mut stack, &mut ops, p),
                    None => return Err(format!("unmatched `{c}`")),
                }
            }
            if c == ',' {
                match stack.last_mut() {
                    Some(Pending::Call(_, arity)) => *arity += 1,
                    _ => return Err("`,` outside a call".into()),
                }
                stack.push(Pending::Open);
                after_operand = false;
            } else {
                if let Some(Pending::Call(..)) = stack.last() {
                    if let Some(call) = stack.pop() {
                        pop_to(&mut stack, &mut ops, call);
                    }
                }
                after_operand = true;
            }
            i += 1;
        } else if "+-*/^".contains(c) {
            i += 1;
            if !after_operand {
                // A prefix operator pops nothing.
                stack.push(Pending::Unary(c));
                continue;
            }
            let incoming = Pending::Binary(c);
            let p_in = precedence(&incoming);
            while let Some(top) = stack.last() {
                let p_top = precedence(top);
                let pops = matches!(top, Pending::Binary(_) | Pending::Unary(_))
                    && (p_top > p_in || (p_top == p_in && c != '^'));
                if !pops {
                    break;
                }
                if let Some(top) = stack.pop() {
                    pop_to(&mut stack, &mut ops, top);
                }
            }
            stack.push(incoming);
            after_operand = false;
        } else {
            return Err(format!("unexpected character `{c}`"));
        }
    }
    while let Some(p) = stack.pop() {
        match p {
            Pending::Open | Pending::Call(..) => return Err("unclosed `(`".into()),
            p => pop_to(&mut stack, &mut ops, p),
        }
    }
    Ok(Program { ops, numbers })
}

/// A written-back subexpression: its text and its top operator (`None` for
/// an atom: a number, a name, a call or a parenthesized group).
struct Written {
    text: String,
    top: Option<char>,
}

impl Program {
    /// The expression written for exmex with the parentheses that make it
    /// read this program's tree: every operand of an operator is an atom
    /// or parenthesized, except the left operand of a chain that exmex
    /// groups from the left as well (`a + b + c`, `a − b + c`, `a * b * c`,
    /// `a / b * c`), which keeps long sums shallow.
    pub fn exmex_text(&self) -> String {
        let mut stack: Vec<Written> = Vec::new();
        let mut numbers = self.numbers.iter();
        let atom = |w: Written| {
            if w.top.is_none() {
                w.text
            } else {
                format!("({})", w.text)
            }
        };
        for op in &self.ops {
            let w = match op {
                Op::Number(_) => Written {
                    text: numbers.next().cloned().unwrap_or_default(),
                    top: None,
                },
                Op::Name(n) => Written {
                    text: n.clone(),
                    top: None,
                },
                Op::Neg => {
                    let a = stack.pop().map(atom).unwrap_or_default();
                    Written {
                        text: format!("(-{a})"),
                        top: None,
                    }
                }
                Op::Binary(c) => {
                    let b = stack.pop().map(atom).unwrap_or_default();
                    let a = match stack.pop() {
                        Some(a) => {
                            let chain = matches!((a.top, *c), (Some(x), y) if x == y && y != '^')
                                || matches!((a.top, *c), (Some('-'), '+') | (Some('/'), '*'));
                            if chain {
                                a.text
                            } else {
                                atom(a)
                            }
                        }
                        None => String::new(),
                    };
                    Written {
                        text: format!("{a}{c}{b}"),
                        top: Some(*c),
                    }
                }
                Op::Call(name, arity) => {
                    let mut args: Vec<String> = (0..*arity).filter_map(|_| stack.pop().map(atom)).collect();
                    args.reverse();
                    Written {
                        text: format!("{name}({})", args.join(", ")),
                        top: None,
                    }
                }
            };
            stack.push(w);
        }
        stack.pop().map(|w| w.text).unwrap_or_default()
    }

    /// The value of the program by plain `f64` arithmetic, names read by
    /// `name` (for checking the parse against other evaluators).
    pub fn eval(&self, name: impl Fn(&str) -> f64) -> f64 {
        let mut stack: Vec<f64> = Vec::new();
        for op in &self.ops {
            let v = match op {
                Op::Number(x) => *x,
                Op::Name(n) => name(n),
                Op::Neg => -stack.pop().unwrap_or(f64::NAN),
                Op::Binary(c) => {
                    let b = stack.pop().unwrap_or(f64::NAN);
                    let a = stack.pop().unwrap_or(f64::NAN);
                    match c {
                        '+' => a + b,
                        '-' => a - b,
                        '*' => a * b,
                        '/' => a / b,
                        _ => a.powf(b),
                    }
                }
                Op::Call(..) => return f64::NAN,
            };
            stack.push(v);
        }
        stack.pop().unwrap_or(f64::NAN)
    }
}

/// A program whose names are resolved to intervals: what the interval
/// screen evaluates.
#[derive(Debug, Clone, PartialEq)]
pub enum IntervalOp {
    /// A known value.
    Value(Interval),
    /// Component `i` of the state.
    State(usize),
    /// The time.
    Time,
    /// Unary minus.
    Neg,
    /// Binary `+ - * / ^`.
    Binary(char),
    /// A function of one or two arguments.
    Call(&'static str, usize),
    /// A lookup table applied to the value on top of the stack (an input
    /// is one applied to `t`).
    Table(std::sync::Arc<super::tables::Table>),
}

/// The numbers a resolved program is evaluated in: intervals for the event
/// screen ([`eval_interval`]), doubles at a point ([`eval_point`]). One stack
/// machine ([`run`]) serves both.
trait Number: Copy + std::ops::Neg<Output = Self> {
    /// What a missing operand reads as: the whole line, or NaN.
    const UNKNOWN: Self;
    /// A program's constant (a point, or for `π` the interval around it).
    fn value(v: Interval) -> Self;
    /// `a c b` for `c` one of `+ - * / ^`.
    fn binary(c: char, a: Self, b: Self) -> Self;
    /// A function of one or two arguments.
    fn call(name: &str, a: Self, b: Option<Self>) -> Self;
    /// A lookup table at `a`.
    fn table(table: &super::tables::Table, a: Self) -> Self;
}

impl Number for Interval {
    const UNKNOWN: Self = Interval::ENTIRE;
    fn value(v: Interval) -> Self {
        v
    }
    fn binary(c: char, a: Self, b: Self) -> Self {
        match c {
            '+' => a + b,
            '-' => a - b,
            '*' => a * b,
            '/' => a / b,
            _ => a.pow(b),
        }
    }
    fn call(name: &str, a: Self, b: Option<Self>) -> Self {
        Interval::apply(name, a, b)
    }
    fn table(table: &super::tables::Table, a: Self) -> Self {
        table.enclose(a)
    }
}

impl Number for f64 {
    const UNKNOWN: Self = f64::NAN;
    fn value(v: Interval) -> Self {
        // A constant such as π is kept as the interval around it; its
        // midpoint is the rounded value.
        if v.lo == v.hi {
            v.lo
        } else {
            0.5 * v.lo + 0.5 * v.hi
        }
    }
    fn binary(c: char, a: Self, b: Self) -> Self {
        match c {
            '+' => a + b,
            '-' => a - b,
            '*' => a * b,
            '/' => a / b,
            _ => a.powf(b),
        }
    }
    fn call(name: &str, a: Self, b: Option<Self>) -> Self {
        call_point(name, a, b.unwrap_or(f64::NAN))
    }
    fn table(table: &super::tables::Table, a: Self) -> Self {
        table.eval(a)
    }
}

/// The stack machine of [`Number`]s over a resolved program.
fn run<N: Number>(ops: &[IntervalOp], t: N, y: &[N], stack: &mut Vec<N>) -> N {
    stack.clear();
    for op in ops {
        let v = match op {
            IntervalOp::Value(v) => N::value(*v),
            IntervalOp::State(i) => y.get(*i).copied().unwrap_or(N::UNKNOWN),
            IntervalOp::Time => t,
            IntervalOp::Neg => -stack.pop().unwrap_or(N::UNKNOWN),
            IntervalOp::Binary(c) => {
                let b = stack.pop().unwrap_or(N::UNKNOWN);
                let a = stack.pop().unwrap_or(N::UNKNOWN);
                N::binary(*c, a, b)
            }
            IntervalOp::Call(name, arity) => {
                let b = if *arity == 2 { stack.pop() } else { None };
                let a = stack.pop().unwrap_or(N::UNKNOWN);
                N::call(name, a, b)
            }
            IntervalOp::Table(table) => N::table(table, stack.pop().unwrap_or(N::UNKNOWN)),
        };
        stack.push(v);
    }
    stack.pop().unwrap_or(N::UNKNOWN)
}

/// Evaluates a resolved program over the intervals `t` and `y`, on the
/// scratch stack `stack`.
pub fn eval_interval(ops: &[IntervalOp], t: Interval, y: &[Interval], stack: &mut Vec<Interval>) -> Interval {
    run(ops, t, y, stack)
}

/// Evaluates a resolved program at the point `(t, y)` (its values are
/// points), on the scratch stack `stack`: how expressions that read tables
/// or inputs are evaluated, which exmex cannot express. The functions are
/// those of `f64`, as exmex's are.
pub fn eval_point(ops: &[IntervalOp], t: f64, y: &[f64], stack: &mut Vec<f64>) -> f64 {
    run(ops, t, y, stack)
}

/// The functions of expressions at a point (those the bytecode calls).
fn call_point(name: &str, a: f64, b: f64) -> f64 {
    match (super::bytecode::unary(name), super::bytecode::binary(name)) {
        (Some(f), _) => f(a),
        (None, Some(f)) => f(a, b),
        (None, None) => f64::NAN,
    }
}

/// A value's enclosure and the enclosure of its time derivative along the
/// flow: forward-mode differentiation over intervals.
pub type Dual = (Interval, Interval);

const ZERO: Interval = Interval { lo: 0.0, hi: 0.0 };
const ONE: Interval = Interval { lo: 1.0, hi: 1.0 };

/// Evaluates a resolved program over `t` and the box `y`, with `dy` the
/// enclosure of `dy/dt` on the same piece: the value's enclosure and its
/// time derivative's (`d/dt t = 1`). A derivative that does not exist on
/// the box (a jump of `floor`, `abs` across 0) is the whole line.
pub fn eval_interval_slope(
    ops: &[IntervalOp],
    t: Interval,
    y: &[Interval],
    dy: &[Interval],
    stack: &mut Vec<Dual>,
) -> Dual {
    stack.clear();
    for op in ops {
        let v = match op {
            IntervalOp::Value(v) => (*v, ZERO),
            IntervalOp::State(i) => (
                y.get(*i).copied().unwrap_or(Interval::ENTIRE),
                dy.get(*i).copied().unwrap_or(Interval::ENTIRE),
            ),
            IntervalOp::Time => (t, ONE),
            IntervalOp::Neg => {
                let (a, da) = stack.pop().unwrap_or((Interval::ENTIRE, Interval::ENTIRE));
                (-a, -da)
            }
            IntervalOp::Binary(c) => {
                let (b, db) = stack.pop().unwrap_or((Interval::ENTIRE, Interval::ENTIRE));
                let (a, da) = stack.pop().unwrap_or((Interval::ENTIRE, Interval::ENTIRE));
                binary_slope(*c, (a, da), (b, db))
            }
            IntervalOp::Call(name, arity) => {
                let b = if *arity == 2 { stack.pop() } else { None };
                let a = stack.pop().unwrap_or((Interval::ENTIRE, Interval::ENTIRE));
                call_slope(name, a, b)
            }
            IntervalOp::Table(table) => {
                let (a, da) = stack.pop().unwrap_or((Interval::ENTIRE, Interval::ENTIRE));
                // d/dt table(a) = table'(a)·a'; a constant argument (da = 0)
                // gives 0 even across a held jump.
                let dv = if da == ZERO { ZERO } else { table.slope(a) * da };
                (table.enclose(a), dv)
            }
        };
        stack.push(v);
    }
    stack.pop().unwrap_or((Interval::ENTIRE, Interval::ENTIRE))
}

fn binary_slope(c: char, (a, da): Dual, (b, db): Dual) -> Dual {
    match c {
        '+' => (a + b, da + db),
        '-' => (a - b, da - db),
        '*' => (a * b, da * b + a * db),
        '/' => {
            let q = a / b;
            (q, (da - q * db) / b)
        }
        _ => {
            let r = a.pow(b);
            if db == ZERO && b.lo == b.hi {
                // a^n: n·a^(n−1)·a'.
                let n = b.lo;
                (r, b * a.pow(Interval::point(n - 1.0)) * da)
            } else {
                // exp(b·ln a): r·(b'·ln a + b·a'/a).
                (r, r * (db * a.ln() + b * da / a))
            }
        }
    }
}

fn call_slope(name: &str, (a, da): Dual, b: Option<Dual>) -> Dual {
    let v = Interval::apply(name, a, b.map(|b| b.0));
    let f = |name: &str, x: Interval| Interval::apply(name, x, None);
    let dv = match (name, b) {
        ("sin", None) => f("cos", a) * da,
        ("cos", None) => -(f("sin", a) * da),
        ("tan", None) => (ONE + v * v) * da,
        ("exp", None) => v * da,
        ("ln" | "log", None) => da / a,
        ("log2", None) => da / (a * Interval::around(std::f64::consts::LN_2)),
        ("log10", None) => da / (a * Interval::around(std::f64::consts::LN_10)),
        ("sqrt", None) => da / (Interval::point(2.0) * v),
        ("cbrt", None) => da / (Interval::point(3.0) * v * v),
        ("abs", None) => {
            if a.lo > 0.0 {
                da
            } else if a.hi < 0.0 {
                -da
            } else {
                let m = da.abs();
                Interval::new(-m.hi, m.hi)
            }
        }
        ("asin", None) => da / f("sqrt", ONE - a * a),
        ("acos", None) => -(da / f("sqrt", ONE - a * a)),
        ("atan", None) => da / (ONE + a * a),
        ("sinh", None) => f("cosh", a) * da,
        ("cosh", None) => f("sinh", a) * da,
        ("tanh", None) => (ONE - v * v) * da,
        ("asinh", None) => da / f("sqrt", a * a + ONE),
        ("acosh", None) => da / f("sqrt", a * a - ONE),
        ("atanh", None) => da / (ONE - a * a),
        // Piecewise constant: a zero derivative where the value cannot jump.
        ("floor" | "ceil" | "round" | "trunc" | "signum", None) => {
            if v.lo == v.hi {
                ZERO
            } else {
                Interval::ENTIRE
            }
        }
        ("fract", None) => {
            if a.lo.trunc() == a.hi.trunc() && a.lo * a.hi >= 0.0 {
                da
            } else {
                Interval::ENTIRE
            }
        }
        ("min", Some((bb, db))) => {
            if a.hi < bb.lo {
                da
            } else if bb.hi < a.lo {
                db
            } else {
                Interval::new(da.lo.min(db.lo), da.hi.max(db.hi))
            }
        }
        ("max", Some((bb, db))) => {
            if a.lo > bb.hi {
                da
            } else if bb.lo > a.hi {
                db
            } else {
                Interval::new(da.lo.min(db.lo), da.hi.max(db.hi))
            }
        }
        // atan2(a, x): (x·a' − a·x')/(a² + x²).
        ("atan2", Some((x, dx))) => (x * da - a * dx) / (a * a + x * x),
        _ => Interval::ENTIRE,
    };
    (v, dv)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value(text: &str) -> f64 {
        parse(text).unwrap().eval(|_| f64::NAN)
    }

    #[test]
    fn precedence_and_associativity_are_those_of_mathematics() {
        assert_eq!(value("-2^2"), -4.0);
        assert_eq!(value("2^3^2"), 512.0);
        assert_eq!(value("2^-1"), 0.5);
        assert_eq!(value("8-4-2"), 2.0);
        assert_eq!(value("8/4/2"), 1.0);
        assert_eq!(value("1+2*3^2"), 19.0);
        assert_eq!(value("-(2)^2"), -4.0);
        assert_eq!(value("(-2)^2"), 4.0);
        assert_eq!(value("2*-3"), -6.0);
        assert_eq!(value("- - 2"), 2.0);
        assert_eq!(value("2^-3^2"), 2f64.powf(-9.0));
    }

    #[test]
    fn the_exmex_text_is_parenthesized_where_exmex_would_read_otherwise() {
        let w = |s: &str| parse(s).unwrap().exmex_text();
        assert_eq!(w("-2^2"), "(-(2^2))");
        assert_eq!(w("2^3^2"), "2^(3^2)");
        assert_eq!(w("a+b+c"), "a+b+c");
        assert_eq!(w("a+b-c"), "(a+b)-c");
        assert_eq!(w("a*b/c"), "(a*b)/c");
        assert_eq!(w("min(a, -b^2)"), "min(a, (-(b^2)))");
    }
}
