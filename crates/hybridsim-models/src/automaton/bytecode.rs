//! Expressions compiled once, at load time, to code that evaluates without
//! allocation: how a JSON automaton's flows, guards, resets and Jacobian
//! entries are evaluated at points.
//!
//! The compiler walks the postfix program of [`super::ast`] with a symbolic
//! stack. An operand that is known at load time — a number, a parameter, a
//! constant such as `π` — stays a constant, and an operation on constants
//! only is done at once (constant folding: `-g`, `2 * k / m` cost nothing
//! per evaluation). Each remaining operation becomes a closure specialized
//! to the kinds of its operands (`c·y[i]`, `y[i] − y[j]`, `f(node)`, …), so
//! that evaluating an expression is a few direct calls with no dispatch on
//! operand kinds (closure compilation; an expression of ten operations
//! costs a few nanoseconds). An expression nested deeper than
//! [`MAX_TREE_DEPTH`] (a chain of hundreds of right-nested powers, say)
//! would recurse as deep: it is compiled instead to register instructions,
//! the value at stack depth `d` in register `d`, run by a loop.
//!
//! The arithmetic is the same `f64` arithmetic as exmex's, operation for
//! operation, except `x^2`, evaluated as `x·x` (the correctly rounded
//! square; `pow` may differ from it in the last bit). Tests check the two
//! agree on random expressions and points.

use super::ast::IntervalOp;
use super::tables::Table;
use std::sync::Arc;

/// Deepest expression tree compiled to closures; deeper ones use the
/// register instructions (no recursion at evaluation).
pub const MAX_TREE_DEPTH: usize = 64;

/// A compiled expression.
#[derive(Clone)]
pub struct Code(Form);

#[derive(Clone)]
enum Form {
    Tree(Tree),
    Registers(Registers),
}

impl std::fmt::Debug for Code {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0 {
            Form::Tree(t) => write!(f, "Code::Tree({t:?})"),
            Form::Registers(r) => write!(f, "Code::Registers({} instructions)", r.instrs.len()),
        }
    }
}

/// An evaluator of one operation, its operands bound in.
type Node = Arc<dyn Fn(f64, &[f64]) -> f64 + Send + Sync>;

/// A value of the closure compiler: known, read directly, or computed.
#[derive(Clone)]
enum Tree {
    Const(f64),
    State(usize),
    Time,
    Node(Node),
}

impl std::fmt::Debug for Tree {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Tree::Const(x) => write!(f, "{x}"),
            Tree::State(i) => write!(f, "y[{i}]"),
            Tree::Time => write!(f, "t"),
            Tree::Node(_) => write!(f, "node"),
        }
    }
}

#[inline(always)]
fn at(y: &[f64], i: usize) -> f64 {
    y.get(i).copied().unwrap_or(f64::NAN)
}

impl Tree {
    /// The tree as a node (a leaf becomes a closure reading it).
    fn node(self) -> Node {
        match self {
            Tree::Const(x) => Arc::new(move |_, _| x),
            Tree::State(i) => Arc::new(move |_, y| at(y, i)),
            Tree::Time => Arc::new(|t, _| t),
            Tree::Node(n) => n,
        }
    }

    fn unary(self, f: impl Fn(f64) -> f64 + Send + Sync + Copy + 'static) -> Tree {
        match self {
            Tree::Const(x) => Tree::Const(f(x)),
            Tree::State(i) => Tree::Node(Arc::new(move |_, y| f(at(y, i)))),
            a => {
                let a = a.node();
                Tree::Node(Arc::new(move |t, y| f(a(t, y))))
            }
        }
    }

    fn binary(self, b: Tree, f: impl Fn(f64, f64) -> f64 + Send + Sync + Copy + 'static) -> Tree {
        use Tree::{Const, Node as N, State};
        Tree::Node(match (self, b) {
            (Const(x), Const(z)) => return Const(f(x, z)),
            (Const(x), State(j)) => Arc::new(move |_, y| f(x, at(y, j))),
            (State(i), Const(z)) => Arc::new(move |_, y| f(at(y, i), z)),
            (State(i), State(j)) => Arc::new(move |_, y| f(at(y, i), at(y, j))),
            (Const(x), N(q)) => Arc::new(move |t, y| f(x, q(t, y))),
            (N(p), Const(z)) => Arc::new(move |t, y| f(p(t, y), z)),
            (State(i), N(q)) => Arc::new(move |t, y| f(at(y, i), q(t, y))),
            (N(p), State(j)) => Arc::new(move |t, y| f(p(t, y), at(y, j))),
            (a, b) => {
                let (p, q) = (a.node(), b.node());
                Arc::new(move |t, y| f(p(t, y), q(t, y)))
            }
        })
    }

    fn compile(ops: &[IntervalOp]) -> Option<Tree> {
        // Each entry with the depth of its tree.
        let mut stack: Vec<(Tree, usize)> = Vec::new();
        for op in ops {
            let entry = match op {
                IntervalOp::Value(v) => (
                    Tree::Const(if v.lo == v.hi { v.lo } else { 0.5 * v.lo + 0.5 * v.hi }),
                    0,
                ),
                IntervalOp::State(i) => (Tree::State(*i), 0),
                IntervalOp::Time => (Tree::Time, 0),
                IntervalOp::Neg => {
                    let (a, d) = stack.pop()?;
                    (a.unary(|x| -x), d + 1)
                }
                IntervalOp::Binary(c) => {
                    let (b, db) = stack.pop()?;
                    let (a, da) = stack.pop()?;
                    let tree = match c {
                        '+' => a.binary(b, |x, z| x + z),
                        '-' => a.binary(b, |x, z| x - z),
                        '*' => a.binary(b, |x, z| x * z),
                        '/' => a.binary(b, |x, z| x / z),
                        // x^2 as x·x (the correctly rounded square).
                        '^' if matches!(b, Tree::Const(z) if z == 2.0) && !matches!(a, Tree::Const(_)) => {
                            a.unary(|x| x * x)
                        }
                        '^' => a.binary(b, f64::powf),
                        _ => return None,
                    };
                    (tree, da.max(db) + 1)
                }
                IntervalOp::Call(name, 2) => {
                    let f = binary(name)?;
                    let (b, db) = stack.pop()?;
                    let (a, da) = stack.pop()?;
                    (a.binary(b, f), da.max(db) + 1)
                }
                IntervalOp::Call(name, _) => {
                    let f = unary(name)?;
                    let (a, d) = stack.pop()?;
                    (a.unary(f), d + 1)
                }
                IntervalOp::Table(table) => {
                    let (a, d) = stack.pop()?;
                    let table = table.clone();
                    let a = a.node();
                    (Tree::Node(Arc::new(move |t, y| table.eval(a(t, y)))), d + 1)
                }
            };
            if entry.1 > MAX_TREE_DEPTH {
                return None;
            }
            stack.push(entry);
        }
        let (tree, _) = stack.pop()?;
        stack.is_empty().then_some(tree)
    }
}

impl Code {
    /// Compiles a resolved postfix program; `None` if it is malformed (an
    /// operator without its operands, an unknown function), which the
    /// loader's checks rule out.
    pub fn compile(ops: &[IntervalOp]) -> Option<Code> {
        match Tree::compile(ops) {
            Some(tree) => Some(Code(Form::Tree(tree))),
            None => Registers::compile(ops).map(|r| Code(Form::Registers(r))),
        }
    }

    /// The value if it is known at load time (the expression reads no
    /// state and no time).
    pub fn constant(&self) -> Option<f64> {
        match &self.0 {
            Form::Tree(Tree::Const(x)) => Some(*x),
            Form::Registers(r) if r.instrs.is_empty() => match r.result {
                Operand::Const(x) => Some(x),
                _ => None,
            },
            _ => None,
        }
    }

    /// `Some(Some(i))` if it reads state component `i` and does nothing
    /// else, `Some(None)` if it reads the time and does nothing else.
    pub fn variable(&self) -> Option<Option<usize>> {
        match &self.0 {
            Form::Tree(Tree::State(i)) => Some(Some(*i)),
            Form::Tree(Tree::Time) => Some(None),
            _ => None,
        }
    }

    /// The value at `(t, y)`. A state component the state does not have
    /// reads as NaN (the loader resolves only components that exist).
    #[inline]
    pub fn eval(&self, t: f64, y: &[f64]) -> f64 {
        match &self.0 {
            Form::Tree(Tree::Node(n)) => n(t, y),
            Form::Tree(Tree::Const(x)) => *x,
            Form::Tree(Tree::State(i)) => at(y, *i),
            Form::Tree(Tree::Time) => t,
            Form::Registers(r) => r.eval(t, y),
        }
    }
}

/// Registers held on the machine stack; a deeper expression (rare: a
/// right-nested chain of hundreds of operations) uses a thread's buffer.
const STACK_REGISTERS: usize = 16;

/// Where an operand's value comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Operand {
    /// A value known at load time.
    Const(f64),
    /// Component `i` of the state.
    State(u32),
    /// The time.
    Time,
    /// Register `r`.
    Reg(u32),
}

/// A binary operation.
#[derive(Debug, Clone, Copy, PartialEq)]
enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

impl BinOp {
    #[inline(always)]
    fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            BinOp::Add => a + b,
            BinOp::Sub => a - b,
            BinOp::Mul => a * b,
            BinOp::Div => a / b,
            BinOp::Pow => a.powf(b),
        }
    }
}

/// One instruction: the result goes to register `dst`.
#[derive(Debug, Clone)]
enum Instr {
    Neg { dst: u32, a: Operand },
    Bin { op: BinOp, dst: u32, a: Operand, b: Operand },
    Call1 { f: fn(f64) -> f64, dst: u32, a: Operand },
    Call2 { f: fn(f64, f64) -> f64, dst: u32, a: Operand, b: Operand },
    Table { table: Arc<Table>, dst: u32, a: Operand },
}

/// An expression compiled to register instructions.
#[derive(Debug, Clone)]
struct Registers {
    instrs: Vec<Instr>,
    result: Operand,
    registers: usize,
}

/// The function of one argument called `name` (the one list of them: the
/// postfix evaluator of [`super::ast`] calls these too).
pub fn unary(name: &str) -> Option<fn(f64) -> f64> {
    Some(match name {
        "abs" => f64::abs,
        "signum" => f64::signum,
        "sin" => f64::sin,
        "cos" => f64::cos,
        "tan" => f64::tan,
        "asin" => f64::asin,
        "acos" => f64::acos,
        "atan" => f64::atan,
        "sinh" => f64::sinh,
        "cosh" => f64::cosh,
        "tanh" => f64::tanh,
        "asinh" => f64::asinh,
        "acosh" => f64::acosh,
        "atanh" => f64::atanh,
        "floor" => f64::floor,
        "round" => f64::round,
        "ceil" => f64::ceil,
        "trunc" => f64::trunc,
        "fract" => f64::fract,
        "exp" => f64::exp,
        "sqrt" => f64::sqrt,
        "cbrt" => f64::cbrt,
        "ln" | "log" => f64::ln,
        "log2" => f64::log2,
        "log10" => f64::log10,
        _ => return None,
    })
}

/// The function of two arguments called `name`.
pub fn binary(name: &str) -> Option<fn(f64, f64) -> f64> {
    Some(match name {
        "atan2" => f64::atan2,
        "min" => f64::min,
        "max" => f64::max,
        _ => return None,
    })
}

impl Registers {
    fn compile(ops: &[IntervalOp]) -> Option<Registers> {
        let mut stack: Vec<Operand> = Vec::new();
        let mut instrs = Vec::new();
        let mut registers = 0usize;
        for op in ops {
            // The result of an operation goes to the register of the stack
            // slot it takes.
            let operand = match op {
                IntervalOp::Value(v) => Operand::Const(if v.lo == v.hi { v.lo } else { 0.5 * v.lo + 0.5 * v.hi }),
                IntervalOp::State(i) => Operand::State(u32::try_from(*i).ok()?),
                IntervalOp::Time => Operand::Time,
                IntervalOp::Neg => {
                    let a = stack.pop()?;
                    match a {
                        Operand::Const(x) => Operand::Const(-x),
                        _ => {
                            let dst = stack.len() as u32;
                            instrs.push(Instr::Neg { dst, a });
                            Operand::Reg(dst)
                        }
                    }
                }
                IntervalOp::Binary(c) => {
                    let b = stack.pop()?;
                    let a = stack.pop()?;
                    let op = match c {
                        '+' => BinOp::Add,
                        '-' => BinOp::Sub,
                        '*' => BinOp::Mul,
                        '/' => BinOp::Div,
                        '^' => BinOp::Pow,
                        _ => return None,
                    };
                    match (a, b) {
                        (Operand::Const(x), Operand::Const(y)) => Operand::Const(op.apply(x, y)),
                        _ => {
                            let dst = stack.len() as u32;
                            // x^2 as x·x (the correctly rounded square).
                            let (op, b) = if op == BinOp::Pow && b == Operand::Const(2.0) {
                                (BinOp::Mul, a)
                            } else {
                                (op, b)
                            };
                            instrs.push(Instr::Bin { op, dst, a, b });
                            Operand::Reg(dst)
                        }
                    }
                }
                IntervalOp::Call(name, 2) => {
                    let f = binary(name)?;
                    let b = stack.pop()?;
                    let a = stack.pop()?;
                    match (a, b) {
                        (Operand::Const(x), Operand::Const(y)) => Operand::Const(f(x, y)),
                        _ => {
                            let dst = stack.len() as u32;
                            instrs.push(Instr::Call2 { f, dst, a, b });
                            Operand::Reg(dst)
                        }
                    }
                }
                IntervalOp::Call(name, _) => {
                    let f = unary(name)?;
                    let a = stack.pop()?;
                    match a {
                        Operand::Const(x) => Operand::Const(f(x)),
                        _ => {
                            let dst = stack.len() as u32;
                            instrs.push(Instr::Call1 { f, dst, a });
                            Operand::Reg(dst)
                        }
                    }
                }
                IntervalOp::Table(table) => {
                    let a = stack.pop()?;
                    let dst = stack.len() as u32;
                    instrs.push(Instr::Table {
                        table: table.clone(),
                        dst,
                        a,
                    });
                    Operand::Reg(dst)
                }
            };
            if let Operand::Reg(r) = operand {
                registers = registers.max(r as usize + 1);
            }
            stack.push(operand);
        }
        let result = stack.pop()?;
        if !stack.is_empty() {
            return None;
        }
        Some(Registers {
            instrs,
            result,
            registers,
        })
    }

    #[inline]
    fn eval(&self, t: f64, y: &[f64]) -> f64 {
        if self.instrs.is_empty() {
            return read(self.result, t, y, &[]);
        }
        if self.registers <= STACK_REGISTERS {
            let mut regs = [0.0; STACK_REGISTERS];
            self.run(t, y, &mut regs)
        } else {
            self.eval_deep(t, y)
        }
    }

    #[inline(never)]
    fn eval_deep(&self, t: f64, y: &[f64]) -> f64 {
        thread_local! {
            static REGS: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        REGS.with(|regs| {
            // A table's evaluation never reenters an expression, so the
            // buffer is free here.
            let Ok(mut regs) = regs.try_borrow_mut() else {
                return self.run(t, y, &mut vec![0.0; self.registers]);
            };
            if regs.len() < self.registers {
                regs.resize(self.registers, 0.0);
            }
            self.run(t, y, &mut regs)
        })
    }

    #[inline(always)]
    fn run(&self, t: f64, y: &[f64], regs: &mut [f64]) -> f64 {
        for instr in &self.instrs {
            let (dst, v) = match instr {
                Instr::Neg { dst, a } => (*dst, -read(*a, t, y, regs)),
                Instr::Bin { op, dst, a, b } => (*dst, op.apply(read(*a, t, y, regs), read(*b, t, y, regs))),
                Instr::Call1 { f, dst, a } => (*dst, f(read(*a, t, y, regs))),
                Instr::Call2 { f, dst, a, b } => (*dst, f(read(*a, t, y, regs), read(*b, t, y, regs))),
                Instr::Table { table, dst, a } => (*dst, table.eval(read(*a, t, y, regs))),
            };
            if let Some(r) = regs.get_mut(dst as usize) {
                *r = v;
            }
        }
        read(self.result, t, y, regs)
    }
}

#[inline(always)]
fn read(o: Operand, t: f64, y: &[f64], regs: &[f64]) -> f64 {
    match o {
        Operand::Const(x) => x,
        Operand::State(i) => y.get(i as usize).copied().unwrap_or(f64::NAN),
        Operand::Time => t,
        Operand::Reg(r) => regs.get(r as usize).copied().unwrap_or(f64::NAN),
    }
}
