//! Expressions compiled once, at load time, to a register bytecode that
//! evaluates without allocation: how a JSON automaton's flows, guards,
//! resets and Jacobian entries are evaluated at points.
//!
//! The compiler walks the postfix program of [`super::ast`] with a symbolic
//! stack. An operand that is known at load time — a number, a parameter, a
//! constant such as `π` — stays a constant, and an operation on constants
//! only is done at once (constant folding: `-g`, `2 * k / m` cost nothing
//! per evaluation). The other operations become instructions whose
//! operands are constants, state components, the time or registers; the
//! value at stack depth `d` lives in register `d`, so an expression needs
//! as many registers as its stack is deep (a few, even for a long sum) and
//! they fit on the machine stack.
//!
//! The arithmetic is the same `f64` arithmetic as exmex's, operation for
//! operation, except `x^2`, evaluated as `x·x`: both are the correctly
//! rounded square (glibc's `pow` is correctly rounded). Tests check the
//! two agree on random expressions and points.

use super::ast::IntervalOp;
use super::tables::Table;
use std::sync::Arc;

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

/// A compiled expression.
#[derive(Debug, Clone)]
pub struct Code {
    instrs: Vec<Instr>,
    result: Operand,
    registers: usize,
}

/// The function of one argument called `name`.
fn unary(name: &str) -> Option<fn(f64) -> f64> {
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
fn binary(name: &str) -> Option<fn(f64, f64) -> f64> {
    Some(match name {
        "atan2" => f64::atan2,
        "min" => f64::min,
        "max" => f64::max,
        _ => return None,
    })
}

impl Code {
    /// Compiles a resolved postfix program; `None` if it is malformed (an
    /// operator without its operands, an unknown function), which the
    /// loader's checks rule out.
    pub fn compile(ops: &[IntervalOp]) -> Option<Code> {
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
                            // x^2 as x·x (the same correctly rounded value).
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
        Some(Code {
            instrs,
            result,
            registers,
        })
    }

    /// The value if it is known at load time (the expression reads no
    /// state and no time).
    pub fn constant(&self) -> Option<f64> {
        match self.result {
            Operand::Const(x) if self.instrs.is_empty() => Some(x),
            _ => None,
        }
    }

    /// `Some(Some(i))` if it reads state component `i` and does nothing
    /// else, `Some(None)` if it reads the time and does nothing else.
    pub fn variable(&self) -> Option<Option<usize>> {
        match self.result {
            _ if !self.instrs.is_empty() => None,
            Operand::State(i) => Some(Some(i as usize)),
            Operand::Time => Some(None),
            _ => None,
        }
    }

    /// Instructions executed per evaluation (0 for a constant or a
    /// variable read directly).
    pub fn len(&self) -> usize {
        self.instrs.len()
    }

    /// Whether it executes no instruction.
    pub fn is_empty(&self) -> bool {
        self.instrs.is_empty()
    }

    /// The value at `(t, y)`. A state component the state does not have
    /// reads as NaN (the loader resolves only components that exist).
    #[inline]
    pub fn eval(&self, t: f64, y: &[f64]) -> f64 {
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
