//! What a run leaves behind: samples, the event log, statistics and the
//! outcome. Everything serializes with serde (the CSV of a trajectory is
//! written by `io::csv`).

use crate::dense::DenseOutput;
use crate::step::StepError;

/// Where a trajectory sample comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum SampleKind {
    /// The initial point.
    Start,
    /// The end of an accepted step.
    Step,
    /// A point of the fixed output grid (from the dense output).
    Grid,
    /// An interior point of a step (from the dense output), for smooth plots.
    Refine,
    /// The left limit `y(t⁻)` of a jump, at hybrid time `(t, j)`.
    PreJump,
    /// The right limit `y(t⁺)` of a jump, at hybrid time `(t, j + 1)`.
    PostJump,
}

impl SampleKind {
    /// The name used in the CSV.
    pub fn as_str(self) -> &'static str {
        match self {
            SampleKind::Start => "start",
            SampleKind::Step => "step",
            SampleKind::Grid => "grid",
            SampleKind::Refine => "refine",
            SampleKind::PreJump => "pre_jump",
            SampleKind::PostJump => "post_jump",
        }
    }
}

/// Samples of a hybrid arc, stored column-wise (`y` flattened row by row) so
/// that recording does not allocate per sample.
#[derive(Debug, Clone, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Trajectory {
    /// State dimension.
    pub dim: usize,
    /// Times.
    pub t: Vec<f64>,
    /// Jump counters: the `j` of hybrid time `(t, j)`.
    pub j: Vec<u64>,
    /// Sample origins.
    pub kind: Vec<SampleKind>,
    /// States, `dim` values per sample.
    pub y: Vec<f64>,
}

impl Trajectory {
    /// An empty trajectory of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Trajectory {
            dim,
            ..Default::default()
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The state of sample `k`.
    pub fn y_at(&self, k: usize) -> &[f64] {
        &self.y[k * self.dim..(k + 1) * self.dim]
    }

    /// Appends the sample `(t, j)` of `kind` with state `y` (of `dim`
    /// components); a model that adds output columns builds its own
    /// trajectory this way.
    pub fn push(&mut self, t: f64, j: u64, kind: SampleKind, y: &[f64]) {
        self.t.push(t);
        self.j.push(j);
        self.kind.push(kind);
        self.y.extend_from_slice(y);
    }
}

pub use crate::event_log::EventKind;

/// Counters of a run, kept by the engine around the model.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[non_exhaustive]
pub struct Stats {
    /// The integration method (its name in option files).
    pub method: &'static str,
    /// Right-hand-side (flow) evaluations, those of finite-difference
    /// Jacobians included.
    pub rhs_evals: u64,
    /// Accepted steps.
    pub steps_accepted: u64,
    /// Rejected steps.
    pub steps_rejected: u64,
    /// Jacobian evaluations (the model's, or by finite differences).
    pub jac_evals: u64,
    /// Flow evaluations spent on finite-difference Jacobians and `∂f/∂t`
    /// (part of `rhs_evals`).
    pub jac_rhs_evals: u64,
    /// LU factorizations (Radau IIA: a real and a complex one per matrix).
    pub lu_decompositions: u64,
    /// Newton iterations (Radau IIA).
    pub newton_iterations: u64,
    /// Steps whose Newton iteration failed (and were retried smaller).
    pub newton_failures: u64,
    /// Accepted steps taken by `auto`'s implicit method (Radau IIA); the
    /// rest were DP5's.
    pub implicit_steps: u64,
    /// Switches of `auto` between DP5 and Radau IIA.
    pub method_switches: u64,
    /// Evaluations of a mode's guard vector (all its guards at one point).
    pub guard_evals: u64,
    /// Iterations of the root refinement.
    pub root_iterations: u64,
    /// Interval enclosures of a mode's guard vector over a step or a piece
    /// of one (models with `eval_guards_interval`).
    pub guard_enclosures: u64,
    /// Steps on which the interval search found a crossing that the samples
    /// had missed.
    pub crossings_recovered: u64,
    /// Steps moved back to a zero that a guard crossed into its band.
    pub pauses: u64,
    /// Jumps.
    pub jumps: u64,
    /// Wall-clock seconds of the run (not deterministic).
    pub wall_s: f64,
}

/// Why the run ended with an error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
#[non_exhaustive]
pub enum SimError {
    /// A state component or its derivative became non-finite: at once, in
    /// any stage of a trial step, without shrinking the step first.
    #[error("non-finite {what} of `{variable}` at t = {t} in mode {mode}")]
    NonFinite {
        /// Time (of the stage where it appeared).
        t: f64,
        /// `state` or `derivative`.
        what: &'static str,
        /// Index of the component.
        component: usize,
        /// Its name (the model's, else `component i`).
        variable: String,
        /// The mode, as the model prints it.
        mode: String,
    },
    /// The Jacobian of the flow has a non-finite entry.
    #[error("non-finite Jacobian entry {entry} at t = {t} in mode {mode} ({method})")]
    NonFiniteJacobian {
        /// Time.
        t: f64,
        /// The entry, as `∂(x')/∂(v)`: the derivative of variable `x`'s
        /// flow by variable `v`.
        entry: String,
        /// The mode, as the model prints it.
        mode: String,
        /// The method.
        method: &'static str,
    },
    /// An implicit method's iteration failed at the smallest step the time
    /// axis resolves: Newton did not converge, or the iteration matrix
    /// stayed singular.
    #[error("{method}: {} at t = {t} in mode {mode}, even with step size {h:e}", if *singular { "the iteration matrix stays singular" } else { "the Newton iteration does not converge" })]
    Implicit {
        /// Time.
        t: f64,
        /// The last step size tried.
        h: f64,
        /// The mode, as the model prints it.
        mode: String,
        /// The method.
        method: &'static str,
        /// Whether the matrix was singular (else Newton diverged).
        singular: bool,
    },
    /// A guard returned a non-finite value.
    #[error("guard `{guard}` is not finite ({value}) at t = {t} in mode {mode}")]
    NonFiniteGuard {
        /// Time.
        t: f64,
        /// Guard name.
        guard: String,
        /// The value.
        value: f64,
        /// The mode, as the model prints it.
        mode: String,
    },
    /// The model lists a guard that its `eval_guards` does not write.
    #[error("guard `{guard}` of mode {mode} was not written by eval_guards at t = {t}: a model with guards must implement eval_guards and write every guard")]
    GuardNotWritten {
        /// Time.
        t: f64,
        /// Guard name.
        guard: String,
        /// The mode, as the model prints it.
        mode: String,
    },
    /// A jump produced a non-finite state.
    #[error("the jump at t = {t} produced a non-finite state component {component}")]
    NonFiniteReset {
        /// Time.
        t: f64,
        /// Index of the component.
        component: usize,
    },
    /// The model asked for a time event at a non-finite instant.
    #[error("time event at a non-finite instant ({t_event}) requested at t = {t}")]
    InvalidTimeEvent {
        /// Current time.
        t: f64,
        /// Requested instant.
        t_event: f64,
    },
    /// The model could not make a jump: its `jump` returned a
    /// [`crate::model::ModelError`] (its invariants violated, lost
    /// precision).
    #[error("the model stopped the run at t = {t}: {error}")]
    Model {
        /// Time of the jump.
        t: f64,
        /// The model's explanation (serialized as `message`).
        #[cfg_attr(feature = "serde", serde(flatten))]
        error: crate::model::ModelError,
    },
    /// The sample limit of the run was reached.
    #[error("sample limit of {samples} samples reached at t = {t} (output.max_samples; default: what fits in 2 GB)")]
    SampleLimit {
        /// Time.
        t: f64,
        /// Samples recorded.
        samples: u64,
    },
    /// The sink could not take a sample (a stream's write failed).
    #[error("cannot write a sample at t = {t}: {error}")]
    Output {
        /// Time.
        t: f64,
        /// The sink's error (serialized as `message`, its `Display`).
        #[cfg_attr(feature = "serde", serde(rename = "message"))]
        #[source]
        error: OutputError,
    },
    /// The jump limit of the run was reached.
    #[error("jump limit of {jumps} jumps reached at t = {t}")]
    JumpLimit {
        /// Time.
        t: f64,
        /// Jumps made.
        jumps: u64,
    },
    /// The stepper failed. Serialized as the stepper's error itself (its
    /// `kind` is the document's one `kind`, such as `step_limit`): a second
    /// tag would repeat the key. Last, as serde wants untagged variants.
    #[error(transparent)]
    #[cfg_attr(feature = "serde", serde(untagged))]
    Step(#[from] StepError),
}

/// A sink's write that failed: the `std::io::Error` it returned, shared
/// (an `io::Error` is neither `Clone` nor `PartialEq`, a [`SimError`] is
/// both). Two are equal when their kinds and messages are.
#[derive(Debug, Clone, thiserror::Error)]
#[error(transparent)]
pub struct OutputError(std::sync::Arc<std::io::Error>);

impl OutputError {
    /// The `io::Error` the sink returned.
    pub fn io(&self) -> &std::io::Error {
        &self.0
    }
}

impl From<std::io::Error> for OutputError {
    fn from(error: std::io::Error) -> Self {
        OutputError(std::sync::Arc::new(error))
    }
}

impl PartialEq for OutputError {
    fn eq(&self, other: &Self) -> bool {
        self.0.kind() == other.0.kind() && self.0.to_string() == other.0.to_string()
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for OutputError {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(&self.0)
    }
}

/// How a run stopped when nothing went wrong: at `t_end`, by a terminal
/// jump, or on a property of the model that the engine detects (Zeno
/// behaviour, chattering). A value, not an error: the run's trace is whole
/// up to the stop.
#[derive(Debug, Clone, PartialEq)]
// Exhaustive: reports and exit codes match every stop, and a new one must make them decide.
pub enum Stop<M> {
    /// Reached `t_end`.
    Completed {
        /// The end time.
        t: f64,
    },
    /// A terminal jump ended the run (status `stopped`; exit code 0, like
    /// `completed`).
    Terminal {
        /// Time of the terminal jump.
        t: f64,
        /// What ended it (for an automaton, the edge's name).
        by: String,
    },
    /// Jump instants accumulate: Zeno behaviour.
    Zeno {
        /// Time of the last jump.
        t: f64,
        /// Estimated accumulation time, from the ratio of the last intervals.
        t_accumulation: f64,
        /// Jumps made.
        jumps: u64,
        /// The run of shrinking intervals that showed it, its length …
        intervals: u64,
        /// … how much the intervals shrank over it (last / first) …
        shrink: f64,
        /// … and their steady ratio lately.
        ratio: f64,
    },
    /// Too many jumps at one instant.
    Chattering {
        /// The instant.
        t: f64,
        /// Mode at that instant.
        mode: M,
        /// The mode as the model prints it (`Debug`), for the message.
        mode_text: String,
        /// Guards that kept firing (empty: the time event).
        guards: Vec<String>,
        /// Jumps made at that instant.
        jumps: u64,
    },
}

impl<M> Stop<M> {
    /// The instant of the stop.
    pub fn t(&self) -> f64 {
        match self {
            Stop::Completed { t } | Stop::Terminal { t, .. } | Stop::Zeno { t, .. } | Stop::Chattering { t, .. } => *t,
        }
    }

    /// Short status word: `completed`, `stopped`, `zeno` or `chattering`.
    pub fn status(&self) -> &'static str {
        match self {
            Stop::Completed { .. } => "completed",
            Stop::Terminal { .. } => "stopped",
            Stop::Zeno { .. } => "zeno",
            Stop::Chattering { .. } => "chattering",
        }
    }

    /// The same stop with its mode mapped by `f`.
    pub fn map_mode<N>(self, f: impl FnOnce(M) -> N) -> Stop<N> {
        match self {
            Stop::Completed { t } => Stop::Completed { t },
            Stop::Terminal { t, by } => Stop::Terminal { t, by },
            Stop::Zeno {
                t,
                t_accumulation,
                jumps,
                intervals,
                shrink,
                ratio,
            } => Stop::Zeno {
                t,
                t_accumulation,
                jumps,
                intervals,
                shrink,
                ratio,
            },
            Stop::Chattering {
                t,
                mode,
                mode_text,
                guards,
                jumps,
            } => Stop::Chattering {
                t,
                mode: f(mode),
                mode_text,
                guards,
                jumps,
            },
        }
    }
}

impl<M> std::fmt::Display for Stop<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::Completed { t } => write!(f, "completed at t = {t}"),
            Stop::Terminal { t, by } => write!(f, "stopped by the terminal jump `{by}` at t = {t}"),
            Stop::Zeno {
                t_accumulation,
                intervals,
                shrink,
                ratio,
                ..
            } => write!(
                f,
                "Zeno behaviour: {intervals} jump intervals shrank by {shrink:.1e}, lately by a steady ratio {ratio:.4}; jumps accumulate near t = {t_accumulation}"
            ),
            Stop::Chattering {
                t,
                mode_text,
                guards,
                jumps,
                ..
            } => write!(
                f,
                "chattering: {jumps} jumps at t = {t} in mode {mode_text}, and {} still enabled",
                if guards.is_empty() {
                    "the time event".to_string()
                } else {
                    guards.join(", ")
                },
            ),
        }
    }
}

/// How a run ended: a [`Stop`], or the error that ended it at `t`. Its
/// message for a person is its `Display` (and the `message` field of its
/// JSON form), formed in one place.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome<M> {
    /// The run stopped: completed, terminal, Zeno or chattering.
    Stop(Stop<M>),
    /// The run failed.
    Error {
        /// Time reached.
        t: f64,
        /// What went wrong.
        error: SimError,
    },
}

impl<M> From<Stop<M>> for Outcome<M> {
    fn from(stop: Stop<M>) -> Self {
        Outcome::Stop(stop)
    }
}

impl<M> Outcome<M> {
    /// The outcome of `error` at `t`.
    pub fn error(t: f64, error: SimError) -> Self {
        Outcome::Error { t, error }
    }

    /// The outcome of an output (a sink, a stream, a serialization) that
    /// failed at `t` with `error`.
    pub fn output_error(t: f64, error: impl Into<OutputError>) -> Self {
        Outcome::error(t, SimError::Output { t, error: error.into() })
    }

    /// The stop, if the run did not fail.
    pub fn stop(&self) -> Option<&Stop<M>> {
        match self {
            Outcome::Stop(stop) => Some(stop),
            Outcome::Error { .. } => None,
        }
    }

    /// Whether the run reached `t_end`.
    pub fn is_completed(&self) -> bool {
        matches!(self, Outcome::Stop(Stop::Completed { .. }))
    }

    /// The instant the run ended.
    pub fn t(&self) -> f64 {
        match self {
            Outcome::Stop(stop) => stop.t(),
            Outcome::Error { t, .. } => *t,
        }
    }

    /// Short status word: `completed`, `stopped`, `zeno`, `chattering` or
    /// `error`.
    pub fn status(&self) -> &'static str {
        match self {
            Outcome::Stop(stop) => stop.status(),
            Outcome::Error { .. } => "error",
        }
    }

    /// The same outcome with its mode mapped by `f`.
    pub fn map_mode<N>(self, f: impl FnOnce(M) -> N) -> Outcome<N> {
        match self {
            Outcome::Stop(stop) => Outcome::Stop(stop.map_mode(f)),
            Outcome::Error { t, error } => Outcome::Error { t, error },
        }
    }
}

impl<M> std::fmt::Display for Outcome<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Outcome::Stop(stop) => write!(f, "{stop}"),
            Outcome::Error { error, .. } => write!(f, "{error}"),
        }
    }
}

/// The JSON form: `status`, the variant's fields, and (but for
/// `completed`) `message`, the `Display`.
#[cfg(feature = "serde")]
impl<M: serde::Serialize> serde::Serialize for Outcome<M> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(None)?;
        map.serialize_entry("status", self.status())?;
        match self {
            Outcome::Stop(Stop::Completed { t }) => map.serialize_entry("t", t)?,
            Outcome::Stop(Stop::Zeno {
                t,
                t_accumulation,
                jumps,
                ..
            }) => {
                map.serialize_entry("t", t)?;
                map.serialize_entry("t_accumulation", t_accumulation)?;
                map.serialize_entry("jumps", jumps)?;
            }
            Outcome::Stop(Stop::Chattering {
                t, mode, guards, jumps, ..
            }) => {
                map.serialize_entry("t", t)?;
                map.serialize_entry("mode", mode)?;
                map.serialize_entry("guards", guards)?;
                map.serialize_entry("jumps", jumps)?;
            }
            Outcome::Stop(Stop::Terminal { t, by }) => {
                map.serialize_entry("t", t)?;
                map.serialize_entry("by", by)?;
            }
            Outcome::Error { t, error } => {
                map.serialize_entry("t", t)?;
                map.serialize_entry("error", error)?;
            }
        }
        if !self.is_completed() {
            map.serialize_entry("message", &self.to_string())?;
        }
        map.end()
    }
}

/// One step's interpolant, kept with `output.dense`: valid on
/// `[t_start, t_end]` (the part of the step the run used) at jump count `j`.
#[derive(Debug, Clone)]
pub struct DenseSegment {
    /// Jump count of the flow.
    pub j: u64,
    /// Start of the segment.
    pub t_start: f64,
    /// End of the segment (an event time, or the step's end).
    pub t_end: f64,
    /// The step's dense output.
    pub interpolant: DenseOutput,
}

/// Everything a run produced.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Trace<M> {
    /// Samples.
    pub trajectory: Trajectory,
    /// The event log, in order.
    pub events: crate::event_log::EventLog<M>,
    /// Counters.
    pub stats: Stats,
    /// How it ended.
    pub outcome: Outcome<M>,
    /// Final time.
    pub t_final: f64,
    /// Final jump counter.
    pub j_final: u64,
    /// Final state.
    pub y_final: Vec<f64>,
    /// Final mode.
    pub mode_final: M,
    /// Every step's interpolant, in order, when `output.dense` was set
    /// (else empty); read with [`Trace::at`].
    #[cfg_attr(feature = "serde", serde(skip))]
    pub dense: Vec<DenseSegment>,
    /// What each guard did over the run, by name: the diagnostics of a
    /// guard that never fires.
    pub guards: Vec<GuardReport>,
}

/// What one guard (all guards of one name, over every mode that has it)
/// did over a run, seen at the ends of the accepted steps: how close it
/// came to zero, and how often a crossing guard changed side in the
/// direction it does not watch (a falling crossing of a `rising` guard),
/// which is no event. A guard that never fires and crossed the other way
/// is most often written with the wrong sign.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct GuardReport {
    /// The guard's name.
    pub name: String,
    /// Its kind.
    pub kind: crate::model::GuardKind,
    /// Accepted steps during which it was watched.
    pub steps: u64,
    /// Changes of side that its kind ignores (always 0 for a jump set,
    /// and for `either`).
    pub crossed_other_way: u64,
    /// The smallest `|g|` at a step's end or a mode entry (`null` if it
    /// was never evaluated).
    pub nearest: Option<f64>,
}

impl<M> Trace<M> {
    /// The same trace with every mode mapped by `f` (for example to a
    /// serialized form), the rest moved as it is.
    pub fn map_modes<N>(self, mut f: impl FnMut(M) -> N) -> Trace<N> {
        let events = self.events.map_modes(&mut f);
        let outcome = self.outcome.map_mode(&mut f);
        Trace {
            trajectory: self.trajectory,
            events,
            stats: self.stats,
            outcome,
            t_final: self.t_final,
            j_final: self.j_final,
            y_final: self.y_final,
            mode_final: f(self.mode_final),
            dense: self.dense,
            guards: self.guards,
        }
    }

    /// `y(t)` from the kept interpolants (`output.dense`), the right limit
    /// `y(t⁺)` at a jump instant (after the last jump there); `None`
    /// outside the run or without dense output. See [`Trace::at_left`] and
    /// [`Trace::at_hybrid`].
    pub fn at(&self, t: f64) -> Option<Vec<f64>> {
        // The last segment that starts at or before t.
        let k = self.dense.partition_point(|s| s.t_start <= t);
        let seg = self.dense[..k].iter().rev().find(|s| t <= s.t_end)?;
        Some(eval_at(seg, t))
    }

    /// The left limit `y(t⁻)` (before the first jump at `t`); at the start
    /// of the run, `y(t0)`.
    pub fn at_left(&self, t: f64) -> Option<Vec<f64>> {
        let k = self.dense.partition_point(|s| s.t_end < t);
        let seg = self.dense.get(k).filter(|s| s.t_start <= t)?;
        Some(eval_at(seg, t))
    }

    /// `y` at hybrid time `(t, j)`: on the flow after `j` jumps.
    pub fn at_hybrid(&self, t: f64, j: u64) -> Option<Vec<f64>> {
        let k = self.dense.partition_point(|s| (s.j, s.t_end) < (j, t));
        let seg = self
            .dense
            .get(k)
            .filter(|s| s.j == j && s.t_start <= t && t <= s.t_end)?;
        Some(eval_at(seg, t))
    }

    /// The mode in force at hybrid time `(·, j)`: the mode after the last
    /// jump with a counter below `j`, or `mode0` (the mode the run started
    /// in) before the first jump. With `j = trajectory.j[k]` it is the mode
    /// of sample `k`.
    pub fn mode_at<'a>(&'a self, mode0: &'a M, j: u64) -> &'a M {
        mode_at(&self.events, mode0, j)
    }
}

fn eval_at(seg: &DenseSegment, t: f64) -> Vec<f64> {
    let mut y = vec![0.0; seg.interpolant.dim()];
    seg.interpolant.eval(t, &mut y);
    y
}

/// The mode in force at jump count `j` after the events `events` (in jump
/// order) from `mode0`: see [`Trace::mode_at`].
pub fn mode_at<'a, M>(events: &'a crate::event_log::EventLog<M>, mode0: &'a M, j: u64) -> &'a M {
    events.mode_at(mode0, j)
}
