//! A mode's flows compiled together, with the subexpressions they have in
//! common evaluated once per right-hand side (common-subexpression
//! elimination across the flows of a mode).
//!
//! `r = sqrt(x^2 + y^2)` written in the flows of both `x` and `y` of an
//! orbit, or `sin(theta)` in several flows of a pendulum, is computed once.
//! The flows' postfix programs are merged into one graph in which equal
//! subtrees are one node (hash-consing: an operation on the same operands
//! is the same node). A node that reads the state or the time and is used
//! twice or more becomes a *shared* value: it is computed first, into a
//! scratch copy of the state extended by one slot per shared value, and the
//! flows (and later shared values) read that slot as if it were a state
//! component. Each value is formed by the same operations on the same
//! operands as when each flow is evaluated alone, so the flows' values are
//! bit for bit the same (tests check it).

use super::ast::IntervalOp;
use super::bytecode::Code;
use super::expr::Expr;
use std::cell::RefCell;
use std::collections::HashMap;

/// A mode's flows with their shared values.
#[derive(Clone)]
pub struct SharedFlows {
    /// Number of state components: shared value `k` is read as component
    /// `dim + k`.
    dim: usize,
    shared: Vec<Code>,
    flows: Vec<Code>,
}

impl std::fmt::Debug for SharedFlows {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SharedFlows({} flows, {} shared values)", self.flows.len(), self.shared.len())
    }
}

/// Built from the flows, which the comparison of modes compares: two
/// modes with equal flows have equal shared flows.
impl PartialEq for SharedFlows {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// What identifies a node: its operation and its operands' nodes.
#[derive(Clone, PartialEq, Eq, Hash)]
enum Key {
    Value(u64, u64),
    State(usize),
    Time,
    Neg(usize),
    Binary(char, usize, usize),
    Call(&'static str, Vec<usize>),
    /// A table by its address, applied to a node.
    Table(usize, usize),
}

struct Node {
    op: IntervalOp,
    operands: Vec<usize>,
    /// Whether its value depends on the state or the time.
    varies: bool,
}

impl SharedFlows {
    /// The flows `flows` (one per state component, of a state of `dim`
    /// components) compiled together; `None` if they share no
    /// subexpression, or if one does not compile (each flow is then
    /// evaluated alone).
    pub fn build(flows: &[Expr], dim: usize) -> Option<SharedFlows> {
        let mut nodes: Vec<Node> = Vec::new();
        let mut index: HashMap<Key, usize> = HashMap::new();
        let mut roots = Vec::with_capacity(flows.len());
        for flow in flows {
            let mut stack: Vec<usize> = Vec::new();
            for op in flow.program() {
                let arity = match op {
                    IntervalOp::Value(_) | IntervalOp::State(_) | IntervalOp::Time => 0,
                    IntervalOp::Neg | IntervalOp::Table(_) => 1,
                    IntervalOp::Binary(_) => 2,
                    IntervalOp::Call(_, n) => *n,
                };
                let operands = stack.split_off(stack.len().checked_sub(arity)?);
                let key = match op {
                    IntervalOp::Value(v) => Key::Value(v.lo.to_bits(), v.hi.to_bits()),
                    IntervalOp::State(i) => Key::State(*i),
                    IntervalOp::Time => Key::Time,
                    IntervalOp::Neg => Key::Neg(operands[0]),
                    IntervalOp::Binary(c) => Key::Binary(*c, operands[0], operands[1]),
                    IntervalOp::Call(name, _) => Key::Call(name, operands.clone()),
                    IntervalOp::Table(t) => Key::Table(std::sync::Arc::as_ptr(t) as usize, operands[0]),
                };
                let id = *index.entry(key).or_insert_with(|| {
                    let varies = matches!(op, IntervalOp::State(_) | IntervalOp::Time)
                        || operands.iter().any(|&o| nodes[o].varies);
                    nodes.push(Node {
                        op: op.clone(),
                        operands,
                        varies,
                    });
                    nodes.len() - 1
                });
                stack.push(id);
            }
            if stack.len() != 1 {
                return None;
            }
            roots.push(stack[0]);
        }
        // Uses of each node: as an operand of another node, or as a flow.
        let mut uses = vec![0usize; nodes.len()];
        for node in &nodes {
            for &o in &node.operands {
                uses[o] += 1;
            }
        }
        for &r in &roots {
            uses[r] += 1;
        }
        // Nodes are numbered after their operands, so shared values in node
        // order are computed after the shared values they read.
        let mut slot = vec![None; nodes.len()];
        let mut order = Vec::new();
        for (id, node) in nodes.iter().enumerate() {
            if uses[id] >= 2 && node.varies && !node.operands.is_empty() {
                slot[id] = Some(dim + order.len());
                order.push(id);
            }
        }
        if order.is_empty() {
            return None;
        }
        let compile = |id: usize, own: bool| {
            let mut ops = Vec::new();
            emit(&nodes, &slot, id, own, &mut ops);
            Code::compile(&ops)
        };
        let shared = order.iter().map(|&id| compile(id, true)).collect::<Option<Vec<_>>>()?;
        // A flow that is itself a shared value (`sin(x)` as one flow and
        // inside another) reads its slot rather than computing it again.
        let flows = roots.iter().map(|&id| compile(id, false)).collect::<Option<Vec<_>>>()?;
        Some(SharedFlows { dim, shared, flows })
    }

    /// Number of shared values.
    pub fn shared_values(&self) -> usize {
        self.shared.len()
    }

    /// Writes the flows at `(t, y)` into `dy` (as many as both have).
    pub fn eval(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        thread_local! {
            static EXTENDED: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
        }
        EXTENDED.with(|cell| match cell.try_borrow_mut() {
            Ok(mut ext) => self.eval_in(t, y, dy, &mut ext),
            // Only a flow evaluated from inside a flow would get here.
            Err(_) => self.eval_in(t, y, dy, &mut Vec::new()),
        });
    }

    fn eval_in(&self, t: f64, y: &[f64], dy: &mut [f64], ext: &mut Vec<f64>) {
        ext.clear();
        ext.extend_from_slice(&y[..y.len().min(self.dim)]);
        // A component the state lacks reads as NaN, as it would alone.
        ext.resize(self.dim, f64::NAN);
        for code in &self.shared {
            let v = code.eval(t, ext);
            ext.push(v);
        }
        for (d, code) in dy.iter_mut().zip(&self.flows) {
            *d = code.eval(t, ext);
        }
    }
}

/// The postfix program of node `id`, with every shared node other than
/// `id` itself (when `own`) read from its slot.
fn emit(nodes: &[Node], slot: &[Option<usize>], id: usize, own: bool, ops: &mut Vec<IntervalOp>) {
    if let (Some(s), false) = (slot[id], own) {
        ops.push(IntervalOp::State(s));
        return;
    }
    for &o in &nodes[id].operands {
        emit(nodes, slot, o, false, ops);
    }
    ops.push(nodes[id].op.clone());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::automaton::expr::{Names, Slot};

    struct Xy;
    impl Names for Xy {
        fn resolve(&self, name: &str) -> Option<Slot> {
            match name {
                "x" => Some(Slot::State(0)),
                "y" => Some(Slot::State(1)),
                "t" => Some(Slot::Time),
                _ => None,
            }
        }
    }

    fn flows(texts: &[&str]) -> Vec<Expr> {
        texts.iter().map(|t| Expr::compile(t, &Xy).expect("compiles")).collect()
    }

    #[test]
    fn a_subexpression_in_two_flows_is_shared_and_the_values_are_unchanged() {
        let flows = flows(&["sqrt(x^2 + y^2) * x", "-sqrt(x^2 + y^2) * y + sin(x)"]);
        let shared = SharedFlows::build(&flows, 2).expect("one shared value");
        assert_eq!(shared.shared_values(), 1, "sqrt(x^2 + y^2)");
        for k in 0..50 {
            let y = [0.3 * k as f64 - 7.0, 1.0 / (k as f64 + 0.5)];
            let mut dy = [0.0; 2];
            shared.eval(0.0, &y, &mut dy);
            for (d, flow) in dy.iter().zip(&flows) {
                assert_eq!(d.to_bits(), flow.eval(0.0, &y).to_bits());
            }
        }
    }

    #[test]
    fn a_flow_that_is_itself_a_shared_value_reads_it() {
        let flows = flows(&["sin(x)", "sin(x) * y"]);
        let shared = SharedFlows::build(&flows, 2).expect("sin(x) is shared");
        assert_eq!(shared.shared_values(), 1);
        let y = [0.7, -1.3];
        let mut dy = [0.0; 2];
        shared.eval(0.0, &y, &mut dy);
        for (d, flow) in dy.iter().zip(&flows) {
            assert_eq!(d.to_bits(), flow.eval(0.0, &y).to_bits());
        }
    }

    #[test]
    fn flows_with_nothing_in_common_are_left_alone() {
        // `x` twice is a variable, `2 * 3` a constant: nothing to share.
        assert!(SharedFlows::build(&flows(&["x * 2 * 3", "-y + 2 * 3 + x"]), 2).is_none());
    }
}
