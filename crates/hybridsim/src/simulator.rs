//! The hybrid simulator: the driver that owns the loop
//! flow → locate → jump → event iteration → restart, and its termination
//! (`t_end`, step and jump limits, chattering, Zeno behaviour).
//!
//! At one instant the order is fixed: a located state event first; then,
//! repeatedly, every jump set that holds (all together, in guard order); then
//! a due time event; until nothing applies.

use crate::event_log::{EventLog, Events};
use crate::interval::Interval;
use crate::locator::{side_of, triggers, GuardEval, GuardSet, Locator, Search, Side};
use crate::method::System;
use crate::model::Name;
use crate::model::{Cause, Guard, GuardKind, HybridModel, Transition};
use crate::options::{EventStates, OptionsError, SimOptions};
use crate::root::{time_tolerance, TIME_RESOLUTION};
use crate::sink::Sink;
use crate::stepper::StepError;
use crate::stepper::Stepper;
use crate::trace::{
    DenseSegment, EventKind, GuardReport, Outcome, SampleKind, SimError, Stats, Stop, Trace, Trajectory,
};
use std::ops::ControlFlow::{self, Break, Continue};
use std::time::Instant;
use thiserror::Error;

/// The simulator's own result: go on with a `T`, or end the run with its
/// outcome (a stop, or an error) — a value, so a normal stop is no `Err`.
type Flow<T, Mo> = ControlFlow<Outcome<Mo>, T>;

/// A run that cannot start.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SetupError {
    /// An option is out of its domain.
    #[error(transparent)]
    Options(#[from] OptionsError),
    /// The initial state has the wrong length.
    #[error("initial state has {found} components, the model has {expected}")]
    Dimension {
        /// The model's dimension.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// The time span is empty or not finite.
    #[error("t_end ({t_end}) must be finite and greater than t0 ({t0})")]
    Span {
        /// Start.
        t0: f64,
        /// End.
        t_end: f64,
    },
    /// The initial state is not finite.
    #[error("initial state component {component} is not finite ({value})")]
    NonFiniteInitialState {
        /// Index.
        component: usize,
        /// Value.
        value: f64,
    },
    /// The model cannot start (an FMU's initialization failed, say).
    #[error("the model cannot start: {0}")]
    Model(crate::model::ModelError),
}

/// An initial value problem of a hybrid model: the initial mode and state
/// at `t0`, and the end time `t_end`.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem<Mode> {
    /// The mode at `t0`.
    pub mode0: Mode,
    /// The start time.
    pub t0: f64,
    /// The state at `t0`, of the model's dimension.
    pub y0: Vec<f64>,
    /// The end time, greater than `t0`.
    pub t_end: f64,
}

impl<Mode> Problem<Mode> {
    /// From mode `mode0` and state `y0` at `t0` until `t_end`.
    pub fn new(mode0: Mode, t0: f64, y0: &[f64], t_end: f64) -> Self {
        Problem {
            mode0,
            t0,
            y0: y0.to_vec(),
            t_end,
        }
    }
}

/// Simulates `model` on `problem` to its end: [`Simulation::new`], then
/// [`Simulation::finish`]. Every sample is kept in the returned trace's
/// trajectory (none with `output.in_memory: false`).
///
/// Bad arguments are a [`SetupError`]; everything that happens during the
/// run, failures included, is in the returned trace's [`Outcome`].
pub fn simulate<M: HybridModel>(
    model: &M,
    problem: Problem<M::Mode>,
    options: &SimOptions,
) -> Result<Trace<M::Mode>, SetupError> {
    Ok(Simulation::new(model, problem, options)?.finish())
}

/// What one [`Simulation::step`] did.
#[derive(Debug)]
pub enum Step<'s, Mode> {
    /// The flow advanced from `t_old` to `t_new` with no jump.
    Flow {
        /// Where the step started.
        t_old: f64,
        /// Where it ended: the new current time.
        t_new: f64,
    },
    /// The flow reached the instant `t` (from `t_old`; equal at the start)
    /// and the model jumped there: `events` are this instant's jumps, in
    /// order.
    Jump {
        /// Where the flow segment started.
        t_old: f64,
        /// The jump instant: the new current time.
        t: f64,
        /// The jumps made at `t`.
        events: Events<'s, Mode>,
    },
    /// The run is over: `t_end` reached, a terminal jump, Zeno behaviour,
    /// chattering or an error. Every jump is reported by a `Jump` first (a
    /// terminal jump included); every later call returns the stop again.
    Stop(&'s Outcome<Mode>),
}

/// A hybrid simulation that the caller steps, in the manner of diffsol's
/// solvers: [`Simulation::new`] checks the problem and the options,
/// [`Simulation::step`] advances by one accepted flow step or one jump
/// instant, and [`Simulation::finish`] runs to the end and returns the
/// [`Trace`]. Samples go to the trace's trajectory (with
/// `output.in_memory`) and to the sink given to [`Simulation::with_sink`].
///
/// ```
/// use hybridsim::model::{Cause, Direction, Guard, HybridModel, ModelError, Transition};
/// use hybridsim::simulator::{Problem, Simulation, Step};
/// use hybridsim::{Outcome, SimOptions};
///
/// struct Ball;
/// impl HybridModel for Ball {
///     type Mode = ();
///     fn dim(&self) -> usize { 2 }
///     fn flow(&self, _: &(), _t: f64, y: &[f64], dy: &mut [f64]) {
///         dy[0] = y[1];
///         dy[1] = -9.81;
///     }
///     fn guards(&self, _: &(), guards: &mut Vec<Guard>) {
///         guards.push(Guard::crossing("impact", Direction::Falling));
///     }
///     fn eval_guards(&self, _: &(), _t: f64, y: &[f64], g: &mut [f64]) {
///         g[0] = y[0];
///     }
///     fn jump(&self, _: &(), _: Cause<'_>, _t: f64, y: &mut [f64]) -> Result<Transition<()>, ModelError> {
///         y[1] = -0.8 * y[1];
///         Ok(Transition::to(()))
///     }
/// }
///
/// let options = SimOptions::default();
/// let mut sim = Simulation::new(&Ball, Problem::new((), 0.0, &[10.0, 0.0], 4.0), &options).unwrap();
/// // Step to the first impact, at √(2·10/9.81).
/// let t1 = loop {
///     match sim.step() {
///         Step::Jump { t, .. } => break t,
///         Step::Flow { .. } => {}
///         Step::Stop(outcome) => panic!("stopped before an impact: {outcome:?}"),
///     }
/// };
/// assert!((t1 - (20.0f64 / 9.81).sqrt()).abs() < 1e-9);
/// assert!(sim.y()[1] > 0.0); // rising after the bounce
/// let trace = sim.finish();
/// assert!(trace.outcome.is_completed());
/// ```
pub struct Simulation<'a, M: HybridModel> {
    run: Run<'a, M>,
}

impl<'a, M: HybridModel> Simulation<'a, M> {
    /// A simulation of `model` on `problem`, checked: the options, the
    /// state's dimension and finiteness, the time span. Nothing runs until
    /// the first [`Simulation::step`].
    pub fn new(model: &'a M, problem: Problem<M::Mode>, options: &'a SimOptions) -> Result<Self, SetupError> {
        let dim = model.dim();
        options.validate(dim)?;
        if problem.y0.len() != dim {
            return Err(SetupError::Dimension {
                expected: dim,
                found: problem.y0.len(),
            });
        }
        if !(problem.t0.is_finite() && problem.t_end.is_finite() && problem.t_end > problem.t0) {
            return Err(SetupError::Span {
                t0: problem.t0,
                t_end: problem.t_end,
            });
        }
        let (t0, t_end) = (problem.t0, problem.t_end);
        options.output.validate_span(t0, t_end)?;
        if let Some(component) = problem.y0.iter().position(|v| !v.is_finite()) {
            return Err(SetupError::NonFiniteInitialState {
                component,
                value: problem.y0[component],
            });
        }
        let mut step = options.step.clone();
        if let Some(h) = model.max_step().filter(|h| h.is_finite() && *h > 0.0) {
            step.h_max = Some(step.h_max.map_or(h, |user| user.min(h)));
        }
        let mut stepper = Stepper::new(dim, &step, t_end - t0)?;
        stepper.set_point(t0, &problem.y0);
        let run = Run {
            model,
            options,
            stepper,
            locator: Locator::new(options.events.interp_points, options.events.max_root_iterations),
            guards: Vec::new(),
            set: GuardSet::default(),
            holding: Vec::new(),
            mode: problem.mode0,
            t0,
            t_end,
            j: 0,
            y_dense: vec![0.0; dim],
            y_near: vec![0.0; dim],
            y_box: vec![Interval::ENTIRE; dim],
            dy_box: vec![Interval::ENTIRE; dim],
            g_ahead: Vec::new(),
            fired_now: Vec::new(),
            kept: Kept::default(),
            losers: Vec::new(),
            enclosable: false,
            enclose_some: false,
            guard_components: Vec::new(),
            g_box: Vec::new(),
            segment_start: t0,
            max_samples: options
                .output
                .max_samples
                .unwrap_or_else(|| crate::options::default_max_samples(dim)),
            max_jumps: options
                .events
                .max_jumps
                .unwrap_or_else(|| crate::options::default_max_jumps(dim)),
            guard_atol: options
                .events
                .guard_atol
                .unwrap_or_else(|| step.atol.expand(dim).into_iter().fold(0.0, f64::max)),
            time_event: None,
            sink: Samples {
                kept: options.output.in_memory.then(|| Trajectory::new(dim)),
                also: None,
            },
            events: EventLog::new(match &options.output.event_states {
                EventStates::All => dim,
                EventStates::None => 0,
                EventStates::Components(idx) => idx.len(),
            }),
            y_minus: vec![0.0; dim],
            event_pair: Vec::new(),
            entry_guard_evals: 0,
            grid_k: 1,
            eval_k: 0,
            dense_segments: Vec::new(),
            instant: None,
            zeno: ZenoTracker::default(),
            pauses: 0,
            tally: Vec::new(),
            segment_tally: Vec::new(),
            segment_steps: 0,
            started: false,
            stopped: false,
            outcome: Outcome::Stop(Stop::Completed { t: t0 }),
            clock: Instant::now(),
        };
        Ok(Simulation { run })
    }

    /// Every sample is also handed to `sink` as the run goes (to stream
    /// them to a file, decimate them, keep some components: see
    /// [`crate::sink`]), before the run starts.
    pub fn with_sink(mut self, sink: &'a mut dyn Sink<M::Mode>) -> Self {
        self.run.sink.also = Some(sink);
        self
    }

    /// One accepted flow step, or the flow to a jump instant and every jump
    /// there, or the stop.
    pub fn step(&mut self) -> Step<'_, M::Mode> {
        self.run.step()
    }

    /// Runs to the end (unless stopped already) and returns the trace.
    pub fn finish(mut self) -> Trace<M::Mode> {
        while !matches!(self.run.step(), Step::Stop(_)) {}
        self.run.into_trace()
    }

    /// The current time.
    pub fn t(&self) -> f64 {
        self.run.t()
    }

    /// The current state.
    pub fn y(&self) -> &[f64] {
        self.run.stepper.y()
    }

    /// The current mode.
    pub fn mode(&self) -> &M::Mode {
        &self.run.mode
    }

    /// The jumps made so far.
    pub fn j(&self) -> u64 {
        self.run.j
    }

    /// The event log so far.
    pub fn events(&self) -> &EventLog<M::Mode> {
        &self.run.events
    }
}

/// Where a run's samples go: the trace's trajectory (`output.in_memory`)
/// and the caller's sink.
struct Samples<'a, Mo> {
    kept: Option<Trajectory>,
    also: Option<&'a mut dyn Sink<Mo>>,
}

impl<Mo> Sink<Mo> for Samples<'_, Mo> {
    fn sample(&mut self, t: f64, j: u64, kind: SampleKind, y: &[f64]) -> std::io::Result<()> {
        if let Some(kept) = &mut self.kept {
            kept.push(t, j, kind, y);
        }
        match &mut self.also {
            Some(also) => also.sample(t, j, kind, y),
            None => Ok(()),
        }
    }
    fn mode(&mut self, j: u64, mode: &Mo) -> std::io::Result<()> {
        match &mut self.also {
            Some(also) => also.mode(j, mode),
            None => Ok(()),
        }
    }
    fn event(&mut self, event: &crate::event_log::Event<'_, Mo>) -> std::io::Result<()> {
        match &mut self.also {
            Some(also) => also.event(event),
            None => Ok(()),
        }
    }
    fn finish(&mut self) -> std::io::Result<()> {
        match &mut self.also {
            Some(also) => also.finish(),
            None => Ok(()),
        }
    }
    fn held(&self) -> u64 {
        self.kept.as_ref().map_or(0, |k| k.len() as u64) + self.also.as_ref().map_or(0, |a| a.held())
    }
}

/// The current jump instant and the jumps made at it. `last` is the time of
/// the latest of them: jumps within the event-time resolution of the
/// previous one belong to the same instant, so a cascade of jumps that
/// creeps forward by rounding is still one instant.
struct JumpInstant {
    last: f64,
    jumps: u64,
}

/// The mark of a guard slot that `eval_guards` has not written: a quiet NaN
/// with a payload no arithmetic produces.
const UNWRITTEN: f64 = f64::from_bits(0x7ff8_dead_beef_0001);

/// The guards as the flow left them at a jump instant, before its first
/// jump: their list (moved here by the first mode entry of the instant, so
/// nothing is copied), values and sides.
#[derive(Default)]
struct Kept {
    /// Whether the fields hold the current instant's guards.
    active: bool,
    /// Whether the next mode entry should move the guard list here.
    take_list: bool,
    guards: Vec<Guard>,
    value: Vec<f64>,
    side: Vec<Side>,
    /// Scratch: the kept side of each guard of the new mode, if any.
    scratch: Vec<Option<Side>>,
}

impl Kept {
    /// The index of the kept guard that is guard `i` (`name`, `kind`) of
    /// the new mode, with the value it had: the same index when the mode's
    /// list is the same, as after a self-loop, else by name.
    fn find(&self, i: usize, name: &str, kind: GuardKind, value: f64) -> Option<usize> {
        if !self.active {
            return None;
        }
        let same = |k: usize| self.guards[k].name == name && self.guards[k].kind == kind;
        let k = if i < self.guards.len() && same(i) {
            i
        } else {
            (0..self.guards.len()).find(|&k| same(k))?
        };
        unchanged(self.value[k], value).then_some(k)
    }
}

/// Intervals between successive jump instants, for the Zeno test.
#[derive(Default)]
struct ZenoTracker {
    last_instant: Option<f64>,
    last_interval: Option<f64>,
    run_first: f64,
    run_len: usize,
    /// The latest `ZENO_WINDOW + 1` intervals and the instants that end
    /// them, oldest first.
    window: std::collections::VecDeque<(f64, f64)>,
}

/// Intervals over which the geometric rate of a Zeno sequence must hold.
const ZENO_WINDOW: usize = 16;

/// The largest ratio of successive intervals that counts as geometric
/// shrinking: a rate closer to 1 cannot be told from a divergent sequence
/// (the harmonic intervals `1/k` have ratios `1 − 1/k`) within any window.
const ZENO_MAX_RATIO: f64 = 0.999;

/// How far the `1 − r` of the window's ratios may spread (largest over
/// smallest): a geometric sequence's are equal up to the rounding of the
/// event times; the harmonic's at the same `r` drift by `ZENO_WINDOW·(1 − r)`.
const ZENO_RATE_SPREAD: f64 = 1.25;

/// How far, as a fraction of the time still to go, the accumulation time
/// estimated at the window's ends may differ.
const ZENO_ACCUMULATION_DRIFT: f64 = 0.1;

impl ZenoTracker {
    /// Whether the window's intervals shrink geometrically: ratios below
    /// [`ZENO_MAX_RATIO`], stable to [`ZENO_RATE_SPREAD`], with an
    /// accumulation time that holds still; if so, that time and the
    /// window's mean ratio.
    fn geometric(&self) -> Option<(f64, f64)> {
        if self.window.len() < ZENO_WINDOW + 1 {
            return None;
        }
        let (mut q_lo, mut q_hi, mut r_sum) = (f64::INFINITY, 0.0f64, 0.0);
        for k in 1..self.window.len() {
            let r = self.window[k].0 / self.window[k - 1].0;
            if !(r > 0.0 && r < ZENO_MAX_RATIO) {
                return None;
            }
            q_lo = q_lo.min(1.0 - r);
            q_hi = q_hi.max(1.0 - r);
            r_sum += r;
        }
        if q_hi > ZENO_RATE_SPREAD * q_lo {
            return None;
        }
        // t_k + Δ_k·r/(1 − r), with r from the two intervals that end at
        // t_k: at the window's second interval and at its last.
        let accumulation = |k: usize| {
            let (d, t) = self.window[k];
            let r = d / self.window[k - 1].0;
            t + d * r / (1.0 - r)
        };
        let n = self.window.len() - 1;
        let (early, late) = (accumulation(1), accumulation(n));
        let to_go = late - self.window[1].1;
        if to_go.is_nan() || to_go <= 0.0 || (late - early).abs() > ZENO_ACCUMULATION_DRIFT * to_go {
            return None;
        }
        Some((late, r_sum / n as f64))
    }
}

struct Run<'a, M: HybridModel> {
    sink: Samples<'a, M::Mode>,
    /// Whether the start (its samples, the jumps at `t0`) is done.
    started: bool,
    /// Whether the run has stopped, and its outcome then.
    stopped: bool,
    outcome: Outcome<M::Mode>,
    /// Since construction, for `stats.wall_s`.
    clock: Instant,
    model: &'a M,
    options: &'a SimOptions,
    stepper: Stepper,
    locator: Locator,
    guards: Vec<Guard>,
    set: GuardSet,
    /// Scratch: the jump sets that hold.
    holding: Vec<usize>,
    mode: M::Mode,
    t0: f64,
    t_end: f64,
    j: u64,
    /// Scratch for dense-output evaluations. The state itself has one
    /// owner, the stepper.
    y_dense: Vec<f64>,
    /// Scratch: a state on a step's start tangent.
    y_near: Vec<f64>,
    /// Scratch: guard values a small step ahead, for orienting crossings.
    g_ahead: Vec<f64>,
    /// Scratch: the interpolant's enclosure on a piece of a step, and its
    /// derivative's.
    y_box: Vec<Interval>,
    dy_box: Vec<Interval>,
    /// Whether the current mode's guards have interval enclosures.
    enclosable: bool,
    /// Whether they read only `guard_components` of the state.
    enclose_some: bool,
    guard_components: Vec<usize>,
    /// Scratch: guard enclosures.
    g_box: Vec<Interval>,
    /// The guards (name, kind) that fired at the current instant.
    fired_now: Vec<(Name, GuardKind)>,
    /// The guards of the flow that ended at the current instant, with their
    /// values and sides just before its first jump: a guard that did not
    /// fire and whose value the jumps left unchanged keeps its side.
    kept: Kept,
    /// Crossings that were part of a jump's cause but that the model's
    /// transition did not act on ([`HybridModel::consumes`]).
    losers: Vec<(Name, GuardKind)>,
    /// The zero band of crossing guards that set none of their own.
    guard_atol: f64,
    /// When the current flow segment began (`t0`, then each jump instant).
    segment_start: f64,
    /// Most samples and jumps the run may record.
    max_samples: u64,
    max_jumps: u64,
    time_event: Option<f64>,
    events: EventLog<M::Mode>,
    /// Scratch: the state before a jump, and the kept components of both
    /// states (`output.event_states` as a list).
    y_minus: Vec<f64>,
    event_pair: Vec<f64>,
    entry_guard_evals: u64,
    grid_k: u64,
    /// The next of `output.t_eval` to sample.
    eval_k: usize,
    /// The kept interpolants (`output.dense`).
    dense_segments: Vec<DenseSegment>,
    instant: Option<JumpInstant>,
    zeno: ZenoTracker,
    /// Steps moved back to a zero inside a guard's band.
    pauses: u64,
    /// Each guard's diagnostics, by name, and the slot of each guard of
    /// the current mode in it.
    tally: Vec<GuardReport>,
    /// The counters of the current mode's guards (`guards`), and its
    /// accepted steps.
    segment_tally: Vec<SegmentTally>,
    segment_steps: u64,
}

/// What one [`Run::advance`] did.
enum Advanced {
    Flow {
        t_old: f64,
        t_new: f64,
    },
    /// Jumps were made (the flow's start is the call's).
    Jumped,
    End,
}

/// One guard's diagnostics over the current flow segment.
#[derive(Debug, Clone, Copy)]
struct SegmentTally {
    nearest: f64,
    crossed_other_way: u64,
    side: Side,
}

impl<'a, M: HybridModel> Run<'a, M> {
    fn t(&self) -> f64 {
        self.stepper.t()
    }

    /// A step failure as the simulation error, with the component's name
    /// and the mode.
    fn step_failure(&self, e: StepError) -> SimError {
        let name = |component: usize| {
            self.model
                .component_name(component)
                .map_or_else(|| format!("component {component}"), |n| n.into_owned())
        };
        let method = self.stepper.method().name();
        let (t, what, component) = match e {
            StepError::NonFiniteState { t, component } => (t, "state", component),
            StepError::NonFiniteDerivative { t, component } => (t, "derivative", component),
            StepError::NonFiniteJacobian { t, row, col } => {
                return SimError::NonFiniteJacobian {
                    t,
                    entry: format!("∂({}')/∂({})", name(row), name(col)),
                    mode: format!("{:?}", self.mode),
                    method,
                }
            }
            StepError::NewtonFailure { t, h } | StepError::SingularMatrix { t, h } => {
                return SimError::Implicit {
                    t,
                    h,
                    mode: format!("{:?}", self.mode),
                    method,
                    singular: matches!(e, StepError::SingularMatrix { .. }),
                }
            }
            other => return SimError::Step(other),
        };
        let variable = name(component);
        SimError::NonFinite {
            t,
            what,
            component,
            variable,
            mode: format!("{:?}", self.mode),
        }
    }

    /// The outcome of a sink that failed to take the sample at `t`.
    fn output_failed(&self, t: f64, e: std::io::Error) -> Outcome<M::Mode> {
        Outcome::output_error(t, e)
    }

    /// The outcome of an error at the current point.
    fn fail(&self, error: SimError) -> Outcome<M::Mode> {
        Outcome::error(self.t(), error)
    }

    /// One call of [`Simulation::step`].
    fn step(&mut self) -> Step<'_, M::Mode> {
        if !self.stopped {
            let mark = self.events.len();
            let t_old = self.t();
            let advanced = if self.started {
                self.advance()
            } else {
                self.started = true;
                match self.start() {
                    Continue(()) if self.events.len() > mark => Continue(Advanced::Jumped),
                    Continue(()) => self.advance(),
                    Break(outcome) => Break(outcome),
                }
            };
            match advanced {
                Continue(Advanced::Flow { t_old, t_new }) => return Step::Flow { t_old, t_new },
                Continue(Advanced::Jumped) => {}
                Continue(Advanced::End) => self.stop(Outcome::Stop(Stop::Completed { t: self.t() })),
                Break(outcome) => self.stop(outcome),
            }
            // This call's jumps, a terminal one included, are reported
            // before the stop they may cause (the next call reports it).
            if self.events.len() > mark {
                return Step::Jump {
                    t_old,
                    t: self.t(),
                    events: self.events.iter_from(mark),
                };
            }
        }
        Step::Stop(&self.outcome)
    }

    /// The start: the initial mode and sample, `t_eval` times at `t0`, the
    /// mode's entry and the jumps at `t0`.
    fn start(&mut self) -> Flow<(), M::Mode> {
        let started = self
            .sink
            .mode(0, &self.mode)
            .and_then(|()| self.sink.sample(self.t(), self.j, SampleKind::Start, self.stepper.y()))
            .and_then(|()| {
                // `t_eval` times at t0 are the start itself.
                while self.options.output.t_eval.get(self.eval_k) == Some(&self.t0) {
                    self.eval_k += 1;
                    self.sink.sample(self.t0, 0, SampleKind::Grid, self.stepper.y())?;
                }
                Ok(())
            });
        if let Err(e) = started {
            return Break(self.output_failed(self.t(), e));
        }
        self.enter_mode()?;
        self.settle()?;
        self.resume()
    }

    /// Ends the run with `outcome`: the sink is flushed (a stream that
    /// cannot be flushed fails the run that wrote it).
    fn stop(&mut self, outcome: Outcome<M::Mode>) {
        let outcome = match (self.sink.finish(), outcome) {
            (Err(e), Outcome::Stop(Stop::Completed { .. })) => self.output_failed(self.t(), e),
            (_, o) => o,
        };
        self.outcome = outcome;
        self.stopped = true;
    }

    /// The trace of a stopped run.
    fn into_trace(mut self) -> Trace<M::Mode> {
        self.tally_fold();
        let step_stats = self.stepper.stats();
        let loc_stats = self.locator.stats();
        let stats = Stats {
            method: self.stepper.method().name(),
            rhs_evals: step_stats.rhs_evals,
            steps_accepted: step_stats.steps_accepted,
            steps_rejected: step_stats.steps_rejected,
            jac_evals: step_stats.jac_evals,
            jac_rhs_evals: step_stats.jac_rhs_evals,
            lu_decompositions: step_stats.lu_decompositions,
            newton_iterations: step_stats.newton_iterations,
            newton_failures: step_stats.newton_failures,
            implicit_steps: step_stats.implicit_steps,
            method_switches: step_stats.method_switches,
            guard_evals: loc_stats.guard_evals + self.entry_guard_evals,
            root_iterations: loc_stats.root_iterations,
            guard_enclosures: loc_stats.guard_enclosures,
            crossings_recovered: loc_stats.candidates_disproved,
            pauses: self.pauses,
            jumps: self.events.len() as u64,
            wall_s: self.clock.elapsed().as_secs_f64(),
        };
        let t = self.t();
        Trace {
            t_final: t,
            y_final: self.stepper.y().to_vec(),
            trajectory: self.sink.kept.take().unwrap_or_else(|| Trajectory::new(0)),
            dense: std::mem::take(&mut self.dense_segments),
            events: self.events,
            stats,
            outcome: self.outcome,
            j_final: self.j,
            mode_final: self.mode,
            guards: self.tally,
        }
    }

    /// One accepted step of the flow, and the jumps if it ends at an event.
    fn advance(&mut self) -> Flow<Advanced, M::Mode> {
        if self.t() >= self.t_end {
            return Continue(Advanced::End);
        }
        let t_stop = match self.time_event {
            Some(tau) if tau < self.t_end => tau,
            _ => self.t_end,
        };
        let model = self.model;
        let mode = &self.mode;
        let mut rhs = ModeFlow { model, mode };
        if self.sink.held() >= self.max_samples {
            let samples = self.sink.held();
            return Break(self.fail(SimError::SampleLimit { t: self.t(), samples }));
        }
        let step = match self.stepper.step(&mut rhs, t_stop) {
            Ok(step) => step,
            Err(e) => return Break(self.fail(self.step_failure(e))),
        };
        // The dense output is built only when guards read it.
        let search = if self.set.is_empty() {
            Ok(Search::None)
        } else {
            let eval = StepGuards {
                model,
                mode,
                stepper: &mut self.stepper,
                y: &mut self.y_dense,
                near: &mut self.y_near,
                y_box: &mut self.y_box,
                dy_box: &mut self.dy_box,
                enclosable: self.enclosable,
                components: self.enclose_some.then_some(&self.guard_components[..]),
            };
            self.locator.search(&mut self.set, step.t_old, step.t_new, eval)
        };
        match search {
            Err(bad) => {
                self.truncate_at(bad.t);
                let guard = self.guards[bad.guard].name.to_string();
                let mode = format!("{:?}", self.mode);
                Break(self.fail(if bad.value.to_bits() == UNWRITTEN.to_bits() {
                    SimError::GuardNotWritten { t: bad.t, guard, mode }
                } else {
                    SimError::NonFiniteGuard {
                        t: bad.t,
                        guard,
                        value: bad.value,
                        mode,
                    }
                }))
            }
            Ok(Search::Event { t: t_event, guards }) => {
                self.emit_samples(step.t_old, t_event)?;
                self.truncate_at(t_event);
                self.reread_guards()?;
                // The step ends at the event, whose jump follows anyway.
                self.model.step_completed(&self.mode, t_event, self.stepper.y());
                self.keep_sides();
                let fired = self.fire(Cause::Guards(&guards));
                self.locator.recycle(guards);
                fired?;
                self.settle()?;
                self.begin_segment();
                self.resume()?;
                Continue(Advanced::Jumped)
            }
            Ok(Search::Pause { t: t_pause }) => {
                // A guard entered its band past zero at t_pause: step on
                // from there, so that its event, if it leaves the band,
                // is located at that zero.
                self.pauses += 1;
                self.emit_samples(step.t_old, t_pause)?;
                self.truncate_at(t_pause);
                self.reread_guards()?;
                if self.model.step_completed(&self.mode, t_pause, self.stepper.y()) {
                    return self.jump_at_step_end();
                }
                Continue(Advanced::Flow {
                    t_old: step.t_old,
                    t_new: t_pause,
                })
            }
            Ok(_) => {
                self.tally_step();
                self.emit_samples(step.t_old, step.t_new)?;
                if self.options.output.steps {
                    let (t, j) = (step.t_new, self.j);
                    if let Err(e) = self.sink.sample(t, j, SampleKind::Step, self.stepper.y()) {
                        return Break(self.output_failed(t, e));
                    }
                }
                let asked = self.model.step_completed(&self.mode, step.t_new, self.stepper.y());
                if asked || self.time_event == Some(step.t_new) {
                    return self.jump_at_step_end();
                }
                Continue(Advanced::Flow {
                    t_old: step.t_old,
                    t_new: step.t_new,
                })
            }
        }
    }

    /// The jump at the end of a step that no guard cut short: the mode's
    /// time event, or one the model asked for
    /// ([`HybridModel::step_completed`]), made as a time event.
    fn jump_at_step_end(&mut self) -> Flow<Advanced, M::Mode> {
        self.keep_sides();
        // Crossings at this very instant take part in its choice of
        // transition, as when located with it.
        let crossing = self.crossing_now()?;
        if crossing.is_empty() {
            self.fire(Cause::TimeEvent)?;
        } else {
            self.fire(Cause::Guards(&crossing))?;
        }
        self.settle()?;
        self.begin_segment();
        self.resume()?;
        Continue(Advanced::Jumped)
    }

    /// A new flow segment starts after the jumps at this instant: the first
    /// step may not be longer than `SEGMENT_STRETCH` times the segment that
    /// just ended. This is the default step bound of hybrid runs: no first
    /// step spans much more than the time between the last two jump
    /// instants, so steps scale with the events and not with `t_end` (a flow
    /// the error estimate never limits, such as a polynomial, would
    /// otherwise grow its steps to the horizon, and the dense output of a
    /// step of length `H` loses `ε·|f|·H` to rounding). The stretch past the
    /// segment makes a periodic event fall inside the first step: a step
    /// that ended on the crossing itself would leave the guard inside its
    /// band, and the crossing would be found only by a second step, thrown
    /// away at once (twice the work per event of a relay or a PWM).
    /// Segments shorter than a thousand resolutions (jumps that follow each
    /// other within rounding, as in a cascade) set no bound: a step that
    /// short could not even be taken, and the bound of the last real segment
    /// still holds.
    fn begin_segment(&mut self) {
        const SEGMENT_STRETCH: f64 = 1.125;
        let t = self.t();
        let segment = t - self.segment_start;
        if segment > 1e3 * TIME_RESOLUTION * t.abs() {
            self.stepper.limit_step(SEGMENT_STRETCH * segment);
        }
        self.segment_start = t;
    }

    /// Restarts the stepper at the current point in the current mode, and
    /// orients the crossing guards that start on their surface.
    fn resume(&mut self) -> Flow<(), M::Mode> {
        let mut rhs = ModeFlow {
            model: self.model,
            mode: &self.mode,
        };
        if let Err(e) = self.stepper.resume(&mut rhs) {
            return Break(self.fail(self.step_failure(e)));
        }
        if self.set.any_crossing() {
            self.orient()?;
        }
        self.kept.active = false;
        self.losers.clear();
        self.fired_now.clear();
        Continue(())
    }

    /// The slopes `dg/dt` of the guards at the current point into
    /// `self.g_ahead`, by a forward difference along the flow over
    /// `δ = √ε·h` (`h` the proposed step; at least four event-time
    /// resolutions, so that `t + δ` is another time even far out on the
    /// axis): one guard evaluation.
    fn guard_slopes(&mut self) -> Flow<(), M::Mode> {
        let t = self.t();
        let h = self.stepper.h().unwrap_or(0.0).abs();
        let delta = (f64::EPSILON.sqrt() * h)
            .max(4.0 * time_tolerance(t, t))
            .max(f64::MIN_POSITIVE);
        let y = self.stepper.y();
        let dy = self.stepper.dy();
        for i in 0..y.len() {
            self.y_dense[i] = y[i] + delta * dy[i];
        }
        self.g_ahead.clear();
        self.g_ahead.resize(self.set.len(), UNWRITTEN);
        self.model
            .eval_guards(&self.mode, t + delta, &self.y_dense, &mut self.g_ahead);
        self.entry_guard_evals += 1;
        if let Some(i) = self.g_ahead.iter().position(|g| g.to_bits() == UNWRITTEN.to_bits()) {
            return Break(self.fail(SimError::GuardNotWritten {
                t: t + delta,
                guard: self.guards[i].name.to_string(),
                mode: format!("{:?}", self.mode),
            }));
        }
        for (ahead, &now) in self.g_ahead.iter_mut().zip(&self.set.value) {
            *ahead = (*ahead - now) / delta;
        }
        Continue(())
    }

    /// Sides at the start of a flow segment: a guard that did not fire at
    /// this instant and whose value its jumps left unchanged keeps the side
    /// it had when the flow reached the instant (so its own crossing, however
    /// close, still fires); the others are oriented by [`GuardSet::orient`]
    /// from their slopes.
    fn orient(&mut self) -> Flow<(), M::Mode> {
        let t = self.t();
        self.guard_slopes()?;
        let resolution = time_tolerance(t, t);
        let (guards, fired_now) = (&self.guards, &self.fired_now);
        let just_fired = |i: usize| {
            fired_now
                .iter()
                .any(|(n, k)| *n == guards[i].name && *k == guards[i].kind)
        };
        let mut kept = std::mem::take(&mut self.kept.scratch);
        kept.clear();
        kept.extend((0..self.set.len()).map(|i| {
            if just_fired(i) {
                return None;
            }
            let k = self.kept.find(i, &guards[i].name, guards[i].kind, self.set.value[i])?;
            Some(self.kept.side[k])
        }));
        self.set.orient(&self.g_ahead, resolution, just_fired);
        for (i, side) in kept.iter().enumerate() {
            if let Some(side) = *side {
                self.set.side[i] = side;
            }
        }
        self.kept.scratch = kept;
        self.kept.active = false;
        Continue(())
    }

    /// Re-reads the guard values at the current point (after a truncation
    /// inside a step), their sides following from the step's start sides
    /// by the band rule.
    fn reread_guards(&mut self) -> Flow<(), M::Mode> {
        if self.set.is_empty() {
            return Continue(());
        }
        let t = self.t();
        self.set.value.fill(UNWRITTEN);
        self.model
            .eval_guards(&self.mode, t, self.stepper.y(), &mut self.set.value);
        self.entry_guard_evals += 1;
        self.check_guard_values(t)?;
        for i in 0..self.set.len() {
            self.set.side[i] = side_of(self.set.kinds[i], self.set.value[i], self.set.side[i], self.set.atol[i]);
        }
        Continue(())
    }

    /// Stops the run if a guard value at `t` is unwritten or not finite.
    fn check_guard_values(&self, t: f64) -> Flow<(), M::Mode> {
        if let Some(i) = self.set.value.iter().position(|g| g.to_bits() == UNWRITTEN.to_bits()) {
            return Break(self.fail(SimError::GuardNotWritten {
                t,
                guard: self.guards[i].name.to_string(),
                mode: format!("{:?}", self.mode),
            }));
        }
        if let Some(i) = self.set.value.iter().position(|g| !g.is_finite()) {
            return Break(self.fail(SimError::NonFiniteGuard {
                t,
                guard: self.guards[i].name.to_string(),
                value: self.set.value[i],
                mode: format!("{:?}", self.mode),
            }));
        }
        Continue(())
    }

    /// Keeps the guards' values and sides as the flow left them, before the
    /// first jump of an instant.
    fn keep_sides(&mut self) {
        let k = &mut self.kept;
        k.active = true;
        k.take_list = true;
        k.value.clear();
        k.value.extend_from_slice(&self.set.value);
        k.side.clear();
        k.side.extend_from_slice(&self.set.side);
    }

    /// The guards whose zero is at the current instant, to within the
    /// event-time resolution, on their way to the side where they fire (a
    /// crossing, or a jump set about to hold): at a time event, they take
    /// part in the choice of transition, as if located with it.
    fn crossing_now(&mut self) -> Flow<Vec<usize>, M::Mode> {
        let n = self.set.len();
        let near = (0..n).any(|i| self.set.value[i].abs() <= self.set.atol[i]);
        if !near {
            return Continue(Vec::new());
        }
        self.guard_slopes()?;
        let t = self.t();
        let resolution = time_tolerance(t, t);
        Continue(
            (0..n)
                .filter(|&i| {
                    let (kind, g, d, side) = (self.set.kinds[i], self.set.value[i], self.g_ahead[i], self.set.side[i]);
                    let target = match side {
                        Side::Low => Side::High,
                        Side::High => Side::Low,
                        _ => return false,
                    };
                    let heading = (target == Side::High && d > 0.0) || (target == Side::Low && d < 0.0);
                    triggers(kind, side, target) && heading && g.abs() <= 2.0 * d.abs() * resolution
                })
                .collect(),
        )
    }

    /// Reads the guards and the time event of the current mode at the
    /// current point.
    fn enter_mode(&mut self) -> Flow<(), M::Mode> {
        let t = self.t();
        self.tally_fold();
        if self.kept.take_list {
            // The first entry of an instant: the flow's guard list is kept
            // (moved, not copied) for the sides that persist.
            std::mem::swap(&mut self.guards, &mut self.kept.guards);
            self.kept.take_list = false;
        }
        self.guards.clear();
        self.model.guards(&self.mode, &mut self.guards);
        self.set.kinds.clear();
        self.set.kinds.extend(self.guards.iter().map(|g| g.kind));
        self.set.atol.clear();
        let default_atol = self.guard_atol;
        self.set
            .atol
            .extend(self.guards.iter().map(|g| g.atol.unwrap_or(default_atol)));
        self.set.value.clear();
        // A NaN with its own payload marks the slots eval_guards must write.
        self.set.value.resize(self.guards.len(), UNWRITTEN);
        if !self.guards.is_empty() {
            self.model
                .eval_guards(&self.mode, t, self.stepper.y(), &mut self.set.value);
            self.entry_guard_evals += 1;
            self.check_guard_values(t)?;
        }
        self.set.start_segment();
        self.tally_mode();
        // Whether the model encloses this mode's guards: asked once, on the
        // whole line (a model that does answers true whatever the box).
        self.enclosable = !self.guards.is_empty() && {
            self.y_box.fill(Interval::ENTIRE);
            self.g_box.clear();
            self.g_box.resize(self.guards.len(), Interval::ENTIRE);
            self.model
                .eval_guards_interval(&self.mode, Interval::ENTIRE, &self.y_box, &mut self.g_box)
        };
        // The components those enclosures read (None: all); the others of
        // `y_box` and `dy_box` stay the whole line for the mode.
        self.guard_components.clear();
        let listed = self.enclosable && self.model.guard_components(&self.mode, &mut self.guard_components);
        self.guard_components.retain(|&i| i < self.y_box.len());
        self.enclose_some = listed;
        self.dy_box.fill(Interval::ENTIRE);
        let time_scale = self
            .guards
            .iter()
            .filter_map(|g| g.time_scale)
            .filter(|tau| tau.is_finite() && *tau > 0.0)
            .reduce(f64::min);
        self.stepper.cap_steps(time_scale);
        self.time_event = self.model.time_event(&self.mode, t);
        match self.time_event {
            Some(t_event) if !t_event.is_finite() => Break(self.fail(SimError::InvalidTimeEvent { t, t_event })),
            _ => Continue(()),
        }
    }

    /// Starts the diagnostics of the mode just entered: the segment's
    /// own counters, from the guards' values at entry. (Per step only these
    /// are touched; they join the run's, by name, when the mode is left.)
    fn tally_mode(&mut self) {
        self.segment_tally.clear();
        self.segment_tally.extend(
            self.set
                .value
                .iter()
                .zip(&self.set.side)
                .map(|(g, &side)| SegmentTally {
                    nearest: g.abs(),
                    crossed_other_way: 0,
                    side,
                }),
        );
        self.segment_steps = 0;
    }

    /// Adds the segment's counters to the run's diagnostics, by guard name
    /// (a new name gets a new entry): called before the mode's guard list
    /// is replaced, and at the end of the run.
    fn tally_fold(&mut self) {
        for (g, seg) in self.guards.iter().zip(&self.segment_tally) {
            let slot = match self.tally.iter().position(|r| r.name == *g.name) {
                Some(k) => k,
                None => {
                    self.tally.push(GuardReport {
                        name: g.name.to_string(),
                        kind: g.kind,
                        steps: 0,
                        crossed_other_way: 0,
                        nearest: None,
                    });
                    self.tally.len() - 1
                }
            };
            let r = &mut self.tally[slot];
            r.steps += self.segment_steps;
            r.crossed_other_way += seg.crossed_other_way;
            if seg.nearest.is_finite() {
                r.nearest = Some(r.nearest.map_or(seg.nearest, |n| n.min(seg.nearest)));
            }
        }
        self.segment_tally.clear();
    }

    /// Counts an accepted step in which no guard fired: a crossing guard
    /// that changed side the way its kind ignores crossed the other way.
    fn tally_step(&mut self) {
        self.segment_steps += 1;
        let set = &self.set;
        for (i, seg) in self.segment_tally.iter_mut().enumerate() {
            let (g, now) = (set.value[i], set.side[i]);
            seg.nearest = seg.nearest.min(g.abs());
            if now != seg.side {
                if let (Side::Low | Side::High, Side::Low | Side::High, GuardKind::Crossing(_)) =
                    (seg.side, now, set.kinds[i])
                {
                    if !triggers(set.kinds[i], seg.side, now) {
                        seg.crossed_other_way += 1;
                    }
                }
                seg.side = now;
            }
        }
    }

    /// Event iteration at the current instant.
    fn settle(&mut self) -> Flow<(), M::Mode> {
        loop {
            let pending = self.pending_losers();
            if !pending.is_empty() {
                self.fire(Cause::Guards(&pending))?;
                continue;
            }
            let mut holding = std::mem::take(&mut self.holding);
            self.set.holding_jump_sets(&mut holding);
            if !holding.is_empty() {
                let r = self.fire(Cause::Guards(&holding));
                self.holding = holding;
                r?;
                continue;
            }
            self.holding = holding;
            match self.time_event {
                Some(tau) if tau <= self.t() => self.fire(Cause::TimeEvent)?,
                _ => return Continue(()),
            }
        }
    }

    /// The crossings that lost the last jump's choice and are still guards
    /// of the current mode with the value they had before it: they fire
    /// next, at the same instant.
    fn pending_losers(&mut self) -> Vec<usize> {
        if self.losers.is_empty() {
            return Vec::new();
        }
        let losers = std::mem::take(&mut self.losers);
        (0..self.set.len())
            .filter(|&i| {
                let (name, kind) = (&self.guards[i].name, self.guards[i].kind);
                losers.iter().any(|(n, k)| n == name && *k == kind)
                    && self.kept.find(i, name, kind, self.set.value[i]).is_some()
            })
            .collect()
    }

    /// Applies one jump at the current point. Nothing here allocates: the
    /// names are shared ([`Name`]), the states go to scratch and then into
    /// the log's one buffer.
    fn fire(&mut self, cause: Cause<'_>) -> Flow<(), M::Mode> {
        let t = self.t();
        self.losers.clear();
        if let Cause::Guards(g) = cause {
            for &i in g {
                let id = (self.guards[i].name.clone(), self.guards[i].kind);
                if self.model.consumes(&self.mode, cause, t, i) {
                    self.fired_now.push(id);
                } else if matches!(id.1, GuardKind::Crossing(_)) {
                    self.losers.push(id);
                }
            }
        }
        // Chattering: count jumps at this instant before making another.
        match &mut self.instant {
            Some(instant) if (t - instant.last).abs() <= TIME_RESOLUTION * t.abs() => {
                instant.last = t;
                if instant.jumps >= self.options.events.max_jumps_per_instant {
                    let jumps = instant.jumps;
                    return Break(Outcome::Stop(Stop::Chattering {
                        t,
                        mode: self.mode.clone(),
                        mode_text: format!("{:?}", self.mode),
                        guards: self.names_of(cause),
                        jumps,
                    }));
                }
                instant.jumps += 1;
            }
            _ => {
                self.instant = Some(JumpInstant { last: t, jumps: 1 });
                if let Some(stop) = self.zeno_check() {
                    return Break(stop);
                }
            }
        }
        if self.events.len() as u64 >= self.max_jumps {
            return Break(self.fail(SimError::JumpLimit {
                t,
                jumps: self.max_jumps,
            }));
        }
        self.y_minus.copy_from_slice(self.stepper.y());
        // The sample at t⁻ goes to the sink before the jump, so that a sink
        // that evaluates the model (an FMU's outputs) sees it as it was.
        if let Err(e) = self.sink.sample(t, self.j, SampleKind::PreJump, &self.y_minus) {
            return Break(self.output_failed(t, e));
        }
        let Transition { to, label, terminal } = match self.model.jump(&self.mode, cause, t, self.stepper.y_mut()) {
            Ok(transition) => transition,
            Err(error) => return Break(self.fail(SimError::Model { t, error })),
        };
        let y_plus = self.stepper.y();
        if let Some(component) = y_plus.iter().position(|v| !v.is_finite()) {
            return Break(self.fail(SimError::NonFiniteReset { t, component }));
        }
        let written = self
            .sink
            .mode(self.j + 1, &to)
            .and_then(|()| self.sink.sample(t, self.j + 1, SampleKind::PostJump, y_plus));
        if let Err(e) = written {
            return Break(self.output_failed(t, e));
        }
        let kind = match cause {
            Cause::Guards(_) => EventKind::Guard,
            Cause::TimeEvent => EventKind::Time,
        };
        let names = match cause {
            Cause::Guards(g) => g,
            Cause::TimeEvent => &[],
        };
        let guards = names.iter().map(|&i| &self.guards[i].name);
        let (from, to_kept) = (self.mode.clone(), to.clone());
        let y_plus = self.stepper.y();
        let (kept_minus, kept_plus): (&[f64], &[f64]) = match &self.options.output.event_states {
            EventStates::All => (&self.y_minus, y_plus),
            EventStates::None => (&[], &[]),
            EventStates::Components(idx) => {
                // Kept components side by side in the scratch: y(t⁻)'s
                // first, then y(t⁺)'s (the log's width is idx.len()).
                self.event_pair.clear();
                self.event_pair.extend(idx.iter().map(|&i| self.y_minus[i]));
                self.event_pair.extend(idx.iter().map(|&i| y_plus[i]));
                self.event_pair.split_at(idx.len())
            }
        };
        self.events.push(
            t,
            self.j,
            kind,
            label.as_ref(),
            guards,
            from,
            to_kept,
            kept_minus,
            kept_plus,
        );
        if let Some(e) = self.events.last() {
            if let Err(err) = self.sink.event(&e) {
                return Break(self.output_failed(t, err));
            }
        }
        self.j += 1;
        self.mode = to;
        if let Some(by) = terminal {
            return Break(Outcome::Stop(Stop::Terminal { t, by: by.into() }));
        }
        self.enter_mode()
    }

    /// The names of the guards of `cause` (none for a time event).
    fn names_of(&self, cause: Cause<'_>) -> Vec<String> {
        match cause {
            Cause::Guards(g) => g.iter().map(|&i| self.guards[i].name.to_string()).collect(),
            Cause::TimeEvent => Vec::new(),
        }
    }

    /// Called at each new jump instant: stops the run with `zeno` when the
    /// intervals between instants have shrunk monotonically by
    /// `zeno_shrink` over at least `zeno_min_intervals` intervals, *and*
    /// geometrically over the last [`ZENO_WINDOW`] of them
    /// ([`ZenoTracker::geometric`]), so that their sum converges: a run
    /// whose intervals shrink without converging (harmonically, say) goes
    /// on to its horizon or its jump limit.
    fn zeno_check(&mut self) -> Option<Outcome<M::Mode>> {
        let t = self.t();
        let z = &mut self.zeno;
        let last_instant = z.last_instant.replace(t)?;
        let interval = t - last_instant;
        match z.last_interval {
            Some(prev) if interval < prev => z.run_len += 1,
            _ => {
                z.run_len = 1;
                z.run_first = interval;
            }
        }
        z.last_interval = Some(interval);
        z.window.push_back((interval, t));
        if z.window.len() > ZENO_WINDOW + 1 {
            z.window.pop_front();
        }
        let ev = &self.options.events;
        if z.run_len >= ev.zeno_min_intervals.max(ZENO_WINDOW + 1) && interval <= ev.zeno_shrink * z.run_first {
            let (t_accumulation, ratio) = z.geometric()?;
            let jumps = self.events.len() as u64;
            return Some(Outcome::Stop(Stop::Zeno {
                t,
                t_accumulation,
                jumps,
                intervals: z.run_len as u64,
                shrink: interval / z.run_first,
                ratio,
            }));
        }
        None
    }

    /// Moves the stepper back to `t` inside its last step (at an event).
    fn truncate_at(&mut self, t: f64) {
        let mut rhs = ModeFlow {
            model: self.model,
            mode: &self.mode,
        };
        self.stepper.truncate(&mut rhs, t);
    }

    /// Emits, in time order, the output grid points in `(previous, t_upper]`
    /// and `refine` evenly spaced interior points of the used part
    /// `t_old → t_upper` of the last step, all from its dense output.
    fn emit_samples(&mut self, t_old: f64, t_upper: f64) -> Flow<(), M::Mode> {
        let out = &self.options.output;
        let refine = out.refine;
        let eval_due = out.t_eval.get(self.eval_k).is_some_and(|&t| t <= t_upper);
        if out.dt.is_none() && refine == 0 && !eval_due && !out.dense {
            return Continue(());
        }
        let mut rhs = ModeFlow {
            model: self.model,
            mode: &self.mode,
        };
        let Some(dense) = self.stepper.dense(&mut rhs) else {
            return Continue(());
        };
        if out.dense {
            self.dense_segments.push(DenseSegment {
                j: self.j,
                t_start: t_old,
                t_end: t_upper,
                interpolant: dense.snapshot(),
            });
        }
        let h = t_upper - t_old;
        let mut r = 1;
        loop {
            let t_r = (r <= refine)
                .then(|| t_old + h * (r as f64 / (refine + 1) as f64))
                .filter(|&t| t < t_upper);
            let t_g = out.dt.and_then(|dt| {
                let mut t_g = self.t0 + self.grid_k as f64 * dt;
                // A grid point that rounds just past t_end is t_end.
                if (t_g - self.t_end).abs() <= TIME_RESOLUTION * self.t_end.abs() {
                    t_g = self.t_end;
                }
                (t_g <= t_upper && t_g <= self.t_end).then_some(t_g)
            });
            let t_e = out.t_eval.get(self.eval_k).copied().filter(|&t| t <= t_upper);
            // The earliest of the three; a time that two of them share is
            // one sample.
            let Some(t) = [t_r, t_g, t_e].into_iter().flatten().reduce(f64::min) else {
                return Continue(());
            };
            let kind = if t_g == Some(t) || t_e == Some(t) {
                SampleKind::Grid
            } else {
                SampleKind::Refine
            };
            dense.eval(t, &mut self.y_dense);
            if let Err(e) = self.sink.sample(t, self.j, kind, &self.y_dense) {
                return Break(self.output_failed(t, e));
            }
            if t_g == Some(t) {
                self.grid_k += 1;
            }
            if t_e == Some(t) {
                self.eval_k += 1;
            }
            if t_r == Some(t) {
                r += 1;
            }
        }
    }
}

/// The flow of one mode as the methods see it: the model's `flow` and,
/// where it has one, its Jacobian.
struct ModeFlow<'a, M: HybridModel> {
    model: &'a M,
    mode: &'a M::Mode,
}

impl<M: HybridModel> System for ModeFlow<'_, M> {
    #[inline]
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.model.flow(self.mode, t, y, dy)
    }

    fn jacobian(&mut self, t: f64, y: &[f64], jac: &mut nalgebra::DMatrix<f64>) -> bool {
        self.model.jacobian(self.mode, t, y, jac)
    }

    fn autonomous(&self) -> bool {
        self.model.autonomous(self.mode)
    }
}

/// Which enclosure of the interpolant [`StepGuards::enclose_with`] takes.
#[derive(Clone, Copy)]
enum Enclosure {
    /// The Bernstein hull.
    Tight,
    /// The nested form in interval arithmetic.
    Coarse,
}

impl<M: HybridModel> StepGuards<'_, M> {
    /// The guards' enclosures (and, with `dg`, their slopes') over
    /// `[t_lo, t_hi]` on the step's interpolant, enclosed as `how` says.
    fn enclose_with(
        &mut self,
        t_lo: f64,
        t_hi: f64,
        g: &mut [Interval],
        dg: Option<&mut [Interval]>,
        how: Enclosure,
    ) -> bool {
        if !self.enclosable {
            return false;
        }
        let mut rhs = ModeFlow {
            model: self.model,
            mode: self.mode,
        };
        let Some(dense) = self.stepper.dense(&mut rhs) else {
            return false;
        };
        let t = Interval::new(t_lo, t_hi);
        g.fill(Interval::ENTIRE);
        match (dg, how) {
            (Some(dg), _) => {
                self.dy_box.resize(self.y_box.len(), Interval::ENTIRE);
                match self.components {
                    Some(c) => dense.enclose_components(t_lo, t_hi, c, self.y_box, Some(self.dy_box)),
                    None => dense.enclose(t_lo, t_hi, self.y_box, Some(self.dy_box)),
                }
                dg.fill(Interval::ENTIRE);
                self.model
                    .eval_guard_slopes_interval(self.mode, t, self.y_box, self.dy_box, g, dg)
            }
            (None, how) => {
                match (how, self.components) {
                    (Enclosure::Tight, Some(c)) => dense.enclose_components(t_lo, t_hi, c, self.y_box, None),
                    (Enclosure::Tight, None) => dense.enclose(t_lo, t_hi, self.y_box, None),
                    (Enclosure::Coarse, Some(c)) => dense.enclose_coarse_components(t_lo, t_hi, c, self.y_box),
                    (Enclosure::Coarse, None) => dense.enclose_coarse(t_lo, t_hi, self.y_box),
                }
                self.model.eval_guards_interval(self.mode, t, self.y_box, g)
            }
        }
    }
}

/// The guards of one mode on the stepper's last step: sampled from its
/// dense output (built on first use), screened from its end tangents.
struct StepGuards<'a, M: HybridModel> {
    model: &'a M,
    mode: &'a M::Mode,
    stepper: &'a mut Stepper,
    /// Scratch for states; `y` also holds the end-tangent state.
    y: &'a mut Vec<f64>,
    near: &'a mut Vec<f64>,
    y_box: &'a mut Vec<Interval>,
    dy_box: &'a mut Vec<Interval>,
    /// The components the guards' enclosures read (`None`: all).
    components: Option<&'a [usize]>,
    /// Whether the mode's guards have enclosures (asked at mode entry).
    enclosable: bool,
}

impl<M: HybridModel> GuardEval for StepGuards<'_, M> {
    fn eval(&mut self, t: f64, g: &mut [f64]) {
        let mut rhs = ModeFlow {
            model: self.model,
            mode: self.mode,
        };
        // Every slot the model leaves unwritten (or all of them, without
        // an interpolant) reads as UNWRITTEN: the locator stops on it.
        g.fill(UNWRITTEN);
        if let Some(dense) = self.stepper.dense(&mut rhs) {
            dense.eval(t, self.y);
            self.model.eval_guards(self.mode, t, self.y, g);
        }
    }

    fn enclose(&mut self, t_lo: f64, t_hi: f64, g: &mut [Interval]) -> bool {
        self.enclose_with(t_lo, t_hi, g, None, Enclosure::Tight)
    }

    fn enclose_coarse(&mut self, t_lo: f64, t_hi: f64, g: &mut [Interval]) -> bool {
        self.enclose_with(t_lo, t_hi, g, None, Enclosure::Coarse)
    }

    fn enclose_slopes(&mut self, t_lo: f64, t_hi: f64, g: &mut [Interval], dg: &mut [Interval]) -> bool {
        self.enclose_with(t_lo, t_hi, g, Some(dg), Enclosure::Tight)
    }

    fn tangent_controls(&mut self, rows: &mut [f64]) -> bool {
        let ng = rows.len() / 3;
        rows.fill(UNWRITTEN);
        let Some((t_near, t_far, y1)) = self.stepper.end_tangents(self.near, self.y) else {
            return false;
        };
        let (b1, rest) = rows.split_at_mut(ng);
        let (b2, g1) = rest.split_at_mut(ng);
        self.model.eval_guards(self.mode, t_near, self.near, b1);
        self.model.eval_guards(self.mode, t_far, self.y, b2);
        let t1 = self.stepper.t();
        self.model.eval_guards(self.mode, t1, y1, g1);
        true
    }
}

/// Whether a guard's value is the one it had before a jump, to within
/// the rounding of re-evaluating the same expression on the same state.
fn unchanged(before: f64, now: f64) -> bool {
    (now - before).abs() <= 4.0 * f64::EPSILON * before.abs().max(now.abs())
}
