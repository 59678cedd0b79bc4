//! Hybrid automata written in JSON (`"model": "automaton"`): named variables
//! and parameters, modes with one flow expression per variable, edges with a
//! guard (a jump set or a crossing with a direction), resets and priorities,
//! and time events (`after` a delay from mode entry, or `every` period).
//! See the README for the format; [`spec`] validates a document into an
//! [`Automaton`], which reaches the engine through [`HybridModel`] like any
//! other model.

pub mod ast;
pub mod bytecode;
pub mod expr;
pub mod outputs;
pub mod report;
pub mod scenario;
pub mod shared;
pub mod spec;
pub mod tables;

use expr::Expr;
use shared::SharedFlows;
use hybridsim::interval::Interval;
use hybridsim::model::{Cause, Guard, GuardKind, HybridModel, ModelError, Transition};
use hybridsim::root::TIME_RESOLUTION;
use serde::{Serialize, Serializer};
use std::borrow::Cow;
use std::sync::{Arc, OnceLock};

/// When a time edge fires, measured from entry into its mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Timing {
    /// Once, this long after entry.
    After(f64),
    /// At entry + k·period, k = 1, 2, …; a self-loop taken by this event
    /// keeps counting from the original entry (no drift).
    Every(f64),
}

/// A compiled edge.
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    /// A name for logs (`edges[k]` or the document's `name`).
    pub name: hybridsim::Name,
    /// Source mode.
    pub from: usize,
    /// Target mode.
    pub to: usize,
    /// The guard expression and its kind, for a state event.
    pub guard: Option<(Expr, GuardKind)>,
    /// The timing, for a time event; with a guard, the delay after which
    /// the guard is a condition that may fire (a guarded timer).
    pub timing: Option<Timing>,
    /// Reset assignments `(variable, expression)`, evaluated on `y(t⁻)`.
    pub reset: Vec<(usize, Expr)>,
    /// Higher fires first among edges enabled at one instant.
    pub priority: i64,
    /// Taking it ends the run.
    pub terminal: bool,
    /// For a timed edge from `*`: its global clock (an index into
    /// [`Clocks::fired`]), which counts from `t0` across every
    /// change of mode instead of from entry into `from`.
    pub clock: Option<usize>,
    /// For an edge to `*`: taking it keeps the mode (no re-entry, so the
    /// mode's own timers keep counting); only its resets apply.
    pub stay: bool,
    /// The index of the document's edge this one comes from (an edge from
    /// `*` gives one per mode).
    pub spec: usize,
}

/// A compiled mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// Its name.
    pub name: Arc<str>,
    /// One flow expression per variable, in variable order.
    pub flow: Vec<Expr>,
    /// The same flows compiled together, when they have subexpressions in
    /// common (computed once per evaluation); `None` when they share none.
    pub shared: Option<SharedFlows>,
    /// The flow's Jacobian as its nonzero entries `(i, j, ∂flow_i/∂y_j)`,
    /// differentiated symbolically the first time an implicit method asks
    /// for it (explicit runs, and every run that only validates, pay
    /// nothing); `None` inside when some flow cannot be differentiated (the
    /// implicit methods then use finite differences in this mode).
    pub jacobian: OnceLock<Option<Vec<(usize, usize, Expr)>>>,
    /// Edges with a guard leaving this mode, in document order.
    pub guarded: Vec<usize>,
    /// The engine's guards for them.
    pub guards: Vec<Guard>,
    /// Edges with a timing leaving this mode.
    pub timed: Vec<usize>,
    /// The outputs' expressions in this mode, in [`Automaton::outputs`]
    /// order.
    pub outputs: Vec<Expr>,
}

/// A validated automaton.
#[derive(Debug, Clone, PartialEq)]
pub struct Automaton {
    /// The document's fields that change nothing (unused parameters, inert
    /// variables): warnings, and errors when an override sets them.
    pub unused: Vec<hybridsim_io::registry::FieldError>,
    /// Variable names, in state order.
    pub variables: Vec<String>,
    /// Initial values.
    pub init: Vec<f64>,
    /// Modes.
    pub modes: Vec<Mode>,
    /// Edges.
    pub edges: Vec<Edge>,
    /// Index of the initial mode.
    pub initial: usize,
    /// Number of global clocks (timed edges from `*`).
    pub clocks: usize,
    /// The outputs' names.
    pub outputs: Vec<String>,
    /// Each document edge's name, `from` and `to` as written (`*`
    /// included), by document index ([`Edge::spec`]).
    pub written: Vec<[String; 3]>,
    /// The breakpoints of the inputs, ascending: time events, so that no
    /// step crosses a kink or a step of an input.
    pub breaks: Vec<f64>,
}

/// The automaton's discrete state: the mode, when it was entered, and how
/// many periods of an `every` self-loop have elapsed since.
#[derive(Clone, PartialEq)]
pub struct AutomatonMode {
    /// Index of the mode.
    pub index: usize,
    /// Its name (what the event log shows).
    pub name: Arc<str>,
    /// Entry time.
    pub entered: f64,
    /// Periods elapsed for `every` self-loops.
    pub ticks: u64,
    /// The global clocks (edges from `*` with `after` or `every`); `None`
    /// for automata without one, so that their modes stay small.
    pub clocks: Option<Box<Clocks>>,
}

/// The state of an automaton's global clocks.
#[derive(Debug, Clone, PartialEq)]
pub struct Clocks {
    /// The run's start, from which they count.
    pub t0: f64,
    /// Firings of each so far.
    pub fired: Vec<u64>,
}

/// `"name"` (entered at t, k periods): what error messages show.
impl std::fmt::Debug for AutomatonMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "\"{}\" (entered at t = {}", self.name, self.entered)?;
        if self.ticks > 0 {
            write!(f, ", {} periods", self.ticks)?;
        }
        write!(f, ")")
    }
}

impl Serialize for AutomatonMode {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.name)
    }
}

/// The symbolic Jacobian of `flow` (see [`jacobian_of`]). exmex
/// differentiates recursively, with a stack frame per level of the
/// expression, so this runs on a thread of its own with a large stack
/// (whatever thread runs the model: a sweep's workers have 2 MB); if that
/// thread cannot be had, `None` (finite differences).
fn differentiate(flow: &[Expr]) -> Option<Vec<(usize, usize, Expr)>> {
    const STACK: usize = 256 << 20;
    // Known in this process (a sweep's second run): no thread needed.
    if let Some(known) = known_jacobian(flow) {
        return known;
    }
    std::thread::scope(|scope| {
        std::thread::Builder::new()
            .name("jacobian".into())
            .stack_size(STACK)
            .spawn_scoped(scope, || jacobian_of(flow))
            .ok()
            .and_then(|handle| handle.join().ok())
            .flatten()
    })
}

/// The nonzero entries of the Jacobian of `flow` (one expression per
/// variable), or `None` if one of them cannot be differentiated.
pub fn jacobian_of(flow: &[Expr]) -> Option<Vec<(usize, usize, Expr)>> {
    assemble(flow, |ex, j| Some(ex.partial(j))).flatten()
}

/// [`jacobian_of`] if every entry needs no differentiation by exmex.
fn known_jacobian(flow: &[Expr]) -> Option<Option<Vec<(usize, usize, Expr)>>> {
    assemble(flow, Expr::known_partial)
}

/// The Jacobian of `flow` from `partial(flow_i, j)`: `None` if some entry is
/// not available, `Some(None)` if some entry cannot be differentiated.
fn assemble(
    flow: &[Expr],
    partial: impl Fn(&Expr, usize) -> Option<Result<Option<Expr>, expr::ExprError>>,
) -> Option<Option<Vec<(usize, usize, Expr)>>> {
    let mut entries = Vec::new();
    for (i, ex) in flow.iter().enumerate() {
        for j in 0..flow.len() {
            match partial(ex, j)? {
                Ok(Some(d)) => entries.push((i, j, d)),
                Ok(None) => {}
                Err(_) => return Some(None),
            }
        }
    }
    Some(Some(entries))
}

impl Automaton {
    /// The initial mode, entered at `t0`.
    pub fn mode0(&self, t0: f64) -> AutomatonMode {
        AutomatonMode {
            index: self.initial,
            name: self.modes[self.initial].name.clone(),
            entered: t0,
            ticks: 0,
            clocks: (self.clocks > 0).then(|| {
                Box::new(Clocks {
                    t0,
                    fired: vec![0; self.clocks],
                })
            }),
        }
    }

    /// Mode `index` entered at `t` from `from` (global clocks carry on).
    fn enter(&self, from: &AutomatonMode, index: usize, t: f64) -> AutomatonMode {
        AutomatonMode {
            index,
            name: self.modes[index].name.clone(),
            entered: t,
            ticks: 0,
            clocks: from.clocks.clone(),
        }
    }

    /// When the timer of `edge` started counting: the entry into its mode,
    /// or `t0` for a global clock.
    fn timer_origin(&self, mode: &AutomatonMode, edge: usize) -> f64 {
        match (self.edges[edge].clock, &mode.clocks) {
            (Some(_), Some(clocks)) => clocks.t0,
            _ => mode.entered,
        }
    }

    fn instant(&self, mode: &AutomatonMode, edge: usize) -> f64 {
        let e = &self.edges[edge];
        if e.guard.is_some() {
            // A guarded timer fires through its guard, not as a time event.
            return f64::INFINITY;
        }
        // Periods so far: of the global clock, or of the mode's self-loop.
        let (origin, done) = match (e.clock, &mode.clocks) {
            (Some(c), Some(clocks)) => (clocks.t0, clocks.fired[c]),
            _ => (mode.entered, mode.ticks),
        };
        match e.timing {
            Some(Timing::After(_)) if e.clock.is_some() && done > 0 => f64::INFINITY,
            Some(Timing::After(d)) => origin + d,
            // k·p from the origin, never a sum of periods (no drift).
            Some(Timing::Every(p)) => origin + (done + 1) as f64 * p,
            None => f64::INFINITY,
        }
    }

    /// The first input breakpoint after `t`.
    fn next_break(&self, t: f64) -> Option<f64> {
        self.breaks.get(self.breaks.partition_point(|&b| b <= t)).copied()
    }

    /// The edge to take among `candidates`: highest priority, then the one
    /// listed first in the document.
    fn pick(&self, candidates: impl Iterator<Item = usize>) -> Option<usize> {
        candidates.fold(None, |best: Option<usize>, e| match best {
            Some(b)
                if (self.edges[b].priority, std::cmp::Reverse(b)) >= (self.edges[e].priority, std::cmp::Reverse(e)) =>
            {
                Some(b)
            }
            _ => Some(e),
        })
    }

    /// The edge that a jump with `cause` at `t` takes from `mode`: among
    /// every edge enabled at this instant — the guards that fired and the
    /// time edges that are due, whatever the engine's cause — the one of
    /// highest priority, ties to the one listed first.
    fn chosen(&self, mode: &AutomatonMode, cause: Cause<'_>, t: f64) -> Option<usize> {
        let m = &self.modes[mode.index];
        let fired: &[usize] = match cause {
            Cause::Guards(fired) => fired,
            Cause::TimeEvent => &[],
        };
        // Time events are hit bit for bit; a state event at the same instant
        // is located to the event-time resolution, so "due" allows for it.
        let due_by = t + TIME_RESOLUTION * t.abs();
        let timed = m.timed.iter().copied().filter(|&e| self.instant(mode, e) <= due_by);
        self.pick(fired.iter().map(|&i| m.guarded[i]).chain(timed))
    }

    /// The guards' enclosures (see [`HybridModel::eval_guards_interval`]).
    fn enclose_guards(
        &self,
        mode: &AutomatonMode,
        t: Interval,
        y: &[Interval],
        g: &mut [Interval],
        stack: &mut Vec<Interval>,
    ) {
        for (gi, &e) in g.iter_mut().zip(&self.modes[mode.index].guarded) {
            let edge = &self.edges[e];
            if let Some((ex, _)) = &edge.guard {
                let v = ex.eval_interval(t, y, stack);
                *gi = match edge.timing {
                    Some(Timing::After(d)) => {
                        let deadline = Interval::point(self.timer_origin(mode, e)) + Interval::point(d);
                        v.min(t - deadline)
                    }
                    _ => v,
                };
            }
        }
    }

    fn take(&self, mode: &AutomatonMode, edge: usize, t: f64, y: &mut [f64]) -> AutomatonMode {
        let e = &self.edges[edge];
        // All resets read y(t⁻): compute first, then assign. At most a few
        // assignments per jump; jumps are rare next to steps.
        let values: Vec<f64> = e.reset.iter().map(|(_, ex)| ex.eval(t, y)).collect();
        for ((i, _), v) in e.reset.iter().zip(values) {
            y[*i] = v;
        }
        let mut next = match e.timing {
            _ if e.stay => mode.clone(),
            Some(Timing::Every(_)) if e.to == e.from && e.clock.is_none() => AutomatonMode {
                ticks: mode.ticks + 1,
                ..mode.clone()
            },
            _ => self.enter(mode, e.to, t),
        };
        if let Some(c) = e.clock {
            if let Some(clocks) = &mut next.clocks {
                clocks.fired[c] += 1;
            }
        }
        next
    }
}

impl HybridModel for Automaton {
    type Mode = AutomatonMode;

    fn dim(&self) -> usize {
        self.variables.len()
    }

    fn flow(&self, mode: &AutomatonMode, t: f64, y: &[f64], dy: &mut [f64]) {
        let m = &self.modes[mode.index];
        if let Some(shared) = &m.shared {
            return shared.eval(t, y, dy);
        }
        for (d, ex) in dy.iter_mut().zip(&m.flow) {
            *d = ex.eval(t, y);
        }
    }

    fn jacobian(&self, mode: &AutomatonMode, t: f64, y: &[f64], jac: &mut nalgebra::DMatrix<f64>) -> bool {
        let m = &self.modes[mode.index];
        if m.flow.len() != self.variables.len() {
            return false;
        }
        let Some(entries) = m.jacobian.get_or_init(|| differentiate(&m.flow)) else {
            return false;
        };
        for (i, j, ex) in entries {
            jac[(*i, *j)] = ex.eval(t, y);
        }
        true
    }

    fn autonomous(&self, mode: &AutomatonMode) -> bool {
        !self.modes[mode.index].flow.iter().any(Expr::reads_time)
    }

    fn guards(&self, mode: &AutomatonMode, guards: &mut Vec<Guard>) {
        guards.extend_from_slice(&self.modes[mode.index].guards);
    }

    fn eval_guards(&self, mode: &AutomatonMode, t: f64, y: &[f64], g: &mut [f64]) {
        for (gi, &e) in g.iter_mut().zip(&self.modes[mode.index].guarded) {
            let edge = &self.edges[e];
            if let Some((ex, _)) = &edge.guard {
                *gi = match edge.timing {
                    // A guarded timer: the jump set {g ≥ 0 and t ≥ deadline}.
                    Some(Timing::After(d)) => ex.eval(t, y).min(t - (self.timer_origin(mode, e) + d)),
                    _ => ex.eval(t, y),
                };
            }
        }
    }

    fn guard_components(&self, mode: &AutomatonMode, components: &mut Vec<usize>) -> bool {
        for &e in &self.modes[mode.index].guarded {
            if let Some((ex, _)) = &self.edges[e].guard {
                ex.states_read(components);
            }
        }
        components.sort_unstable();
        components.dedup();
        true
    }

    fn eval_guards_interval(&self, mode: &AutomatonMode, t: Interval, y: &[Interval], g: &mut [Interval]) -> bool {
        thread_local! {
            // The evaluation stack, kept between calls: no allocation per
            // enclosure.
            static STACK: std::cell::RefCell<Vec<Interval>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        STACK.with(|stack| self.enclose_guards(mode, t, y, g, &mut stack.borrow_mut()));
        true
    }

    fn eval_guard_slopes_interval(
        &self,
        mode: &AutomatonMode,
        t: Interval,
        y: &[Interval],
        dy: &[Interval],
        g: &mut [Interval],
        dg: &mut [Interval],
    ) -> bool {
        thread_local! {
            static STACK: std::cell::RefCell<Vec<ast::Dual>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        STACK.with(|stack| {
            let stack = &mut stack.borrow_mut();
            for ((gi, dgi), &e) in g.iter_mut().zip(dg.iter_mut()).zip(&self.modes[mode.index].guarded) {
                let edge = &self.edges[e];
                if let Some((ex, _)) = &edge.guard {
                    let (v, dv) = ex.eval_interval_slope(t, y, dy, stack);
                    (*gi, *dgi) = match edge.timing {
                        Some(Timing::After(d)) => {
                            // min(g, t − deadline), whose second part has slope 1.
                            let clock = t - (Interval::point(self.timer_origin(mode, e)) + Interval::point(d));
                            let one = Interval::point(1.0);
                            if v.hi < clock.lo {
                                (v, dv)
                            } else if clock.hi < v.lo {
                                (clock, one)
                            } else {
                                (v.min(clock), Interval::new(dv.lo.min(1.0), dv.hi.max(1.0)))
                            }
                        }
                        _ => (v, dv),
                    };
                }
            }
        });
        true
    }

    fn time_event(&self, mode: &AutomatonMode, t: f64) -> Option<f64> {
        let m = &self.modes[mode.index];
        let edges = m.timed.iter().map(|&e| self.instant(mode, e));
        edges.chain(self.next_break(t)).reduce(f64::min)
    }

    fn jump(
        &self,
        mode: &AutomatonMode,
        cause: Cause<'_>,
        t: f64,
        y: &mut [f64],
    ) -> Result<Transition<AutomatonMode>, ModelError> {
        // The edge is chosen once per jump: its target, its name as the
        // label, and whether it ends the run.
        Ok(match self.chosen(mode, cause, t) {
            Some(edge) => {
                let to = Transition::to(self.take(mode, edge, t, y)).labelled(self.edges[edge].name.clone());
                if self.edges[edge].terminal {
                    to.terminal(self.edges[edge].name.clone())
                } else {
                    to
                }
            }
            // No edge: the time event of an input's breakpoint, in place.
            None if !self.breaks.is_empty() => Transition::to(mode.clone()).labelled("input"),
            // Unreachable by the engine's contract; staying put is harmless.
            None => Transition::to(mode.clone()),
        })
    }

    fn consumes(&self, mode: &AutomatonMode, cause: Cause<'_>, t: f64, guard: usize) -> bool {
        let edge = self.modes[mode.index].guarded.get(guard).copied();
        edge.is_some() && self.chosen(mode, cause, t) == edge
    }

    fn component_name(&self, i: usize) -> Option<Cow<'_, str>> {
        self.variables.get(i).map(|n| Cow::Borrowed(n.as_str()))
    }
}
