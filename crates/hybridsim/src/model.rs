//! The model interface: the only way a model, built in or a user's, reaches
//! the engine.
//!
//! A hybrid model has a continuous state `y ∈ ℝⁿ` and a discrete mode. In
//! each mode the state flows by `dy/dt = flow(mode, t, y)`; guards `g(t, y)`
//! watch for jumps; time events fire at instants known in advance; a jump
//! maps `(mode, y(t⁻))` to `(mode⁺, y(t⁺))`. Hybrid time `(t, j)` counts jumps
//! in `j`.

use crate::interval::Interval;
pub use crate::name::Name;
use std::fmt::Debug;

/// Which changes of sign of a crossing guard are events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum Direction {
    /// From `g < 0` to `g > 0`.
    Rising,
    /// From `g > 0` to `g < 0`.
    Falling,
    /// Either.
    Either,
}

/// How a guard value `g(t, y)` triggers a jump.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum GuardKind {
    /// A jump set `{g ≥ 0}`: enabled while it holds. Checked as a level at
    /// the start, after every jump and after every time event (so a set that
    /// still holds after its jump fires again at the same instant); during
    /// flow, located as the first time `g` enters it.
    JumpSet,
    /// An edge-triggered crossing of `g = 0`. The domain test looks at the
    /// side of the boundary `g` is on (`g < −atol` or `g > atol`, with the
    /// guard's zero band `atol`); a value within the band keeps the side
    /// last seen, so a guard that touches zero without crossing fires
    /// nothing. At the start of each flow segment (at `t0` and after every
    /// jump) a guard on its surface — within the band, or as close to zero
    /// as event location can resolve, as a guard that just fired is — takes
    /// the side it moves to, so it cannot fire again on its own rounding
    /// residue.
    Crossing(Direction),
}

/// One guard of a mode.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Guard {
    /// A name for event logs and error messages.
    pub name: Name,
    /// How it triggers.
    pub kind: GuardKind,
    /// The zero band of a crossing: values with `|g| ≤ atol` count as zero.
    /// `None`: the run's `events.guard_atol`.
    pub atol: Option<f64>,
    /// For a model without guard enclosures
    /// ([`HybridModel::eval_guards_interval`]): the shortest time in which
    /// the guard can cross zero and come back (half the period of
    /// `sin(ω t)`, say). Steps in its mode are no longer than this, so that
    /// sampling sees a guard that reads `t` along a flow the error estimate
    /// does not limit. `None`: no bound.
    pub time_scale: Option<f64>,
}

impl Guard {
    /// A jump set `{g ≥ 0}`.
    pub fn jump_set(name: impl Into<Name>) -> Self {
        Guard {
            name: name.into(),
            kind: GuardKind::JumpSet,
            atol: None,
            time_scale: None,
        }
    }

    /// A crossing of `g = 0` in direction `direction`.
    pub fn crossing(name: impl Into<Name>, direction: Direction) -> Self {
        Guard {
            name: name.into(),
            kind: GuardKind::Crossing(direction),
            atol: None,
            time_scale: None,
        }
    }

    /// The same guard with a time scale `τ > 0` ([`Guard::time_scale`]).
    pub fn with_time_scale(mut self, tau: f64) -> Self {
        self.time_scale = Some(tau);
        self
    }

    /// The same guard with its own zero band `atol ≥ 0` (for a guard in
    /// units other than the state's).
    pub fn with_atol(mut self, atol: f64) -> Self {
        self.atol = Some(atol);
        self
    }
}

/// What caused a jump.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
// Deliberately exhaustive: every model's `jump` must handle every cause, so
// a new cause is a breaking change rather than a silent default.
pub enum Cause<'a> {
    /// Guards of the current mode, by index into its guard list, ascending.
    /// All of them changed domain at the same instant (or, for jump sets,
    /// hold there).
    Guards(&'a [usize]),
    /// The mode's time event.
    TimeEvent,
}

/// What a jump does: the mode it enters, its label in the event log, and
/// whether it ends the run. [`HybridModel::jump`] returns one.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition<Mode> {
    /// The mode entered.
    pub to: Mode,
    /// A model-level label (such as `"switch"`), shown in the event log
    /// beside the engine's kind.
    pub label: Option<Name>,
    /// `Some(name)`: the run stops right after this jump with
    /// [`crate::trace::Stop::Terminal`] naming `name` (SciPy's
    /// `terminal=True`, DifferentialEquations.jl's `terminate!`).
    pub terminal: Option<Name>,
}

impl<Mode> Transition<Mode> {
    /// A jump into `mode`, unlabelled, that does not end the run.
    pub fn to(mode: Mode) -> Self {
        Transition {
            to: mode,
            label: None,
            terminal: None,
        }
    }

    /// The same jump labelled `label` in the event log.
    pub fn labelled(mut self, label: impl Into<Name>) -> Self {
        self.label = Some(label.into());
        self
    }

    /// The same jump, ending the run right after it; `name` says which.
    pub fn terminal(mut self, name: impl Into<Name>) -> Self {
        self.terminal = Some(name.into());
        self
    }
}

/// A jump the model cannot make: its state can no longer be trusted (lost
/// precision, an invariant broken). The run stops with
/// [`crate::trace::SimError::Model`] saying why, instead of going on to a
/// misleading outcome.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[error("{message}")]
pub struct ModelError {
    /// What went wrong, for a person.
    pub message: String,
}

impl ModelError {
    /// An error saying `message`.
    pub fn new(message: impl Into<String>) -> Self {
        ModelError {
            message: message.into(),
        }
    }
}

/// A hybrid model. Implement it to run your own system on the engine; see
/// the crate documentation for a complete example.
pub trait HybridModel {
    /// The discrete mode. It may carry data (an index, a point, a deadline);
    /// the I/O layer serializes it into event logs (`hybridsim-io` asks for
    /// `serde::Serialize` there; the engine does not).
    type Mode: Clone + PartialEq + Debug;

    /// Dimension of the continuous state.
    fn dim(&self) -> usize;

    /// Writes `dy/dt` in `mode` at `(t, y)` into `dy` (length `dim`). Called
    /// many times per step: it should not allocate.
    fn flow(&self, mode: &Self::Mode, t: f64, y: &[f64], dy: &mut [f64]);

    /// Writes the Jacobian `∂f/∂y` of the flow of `mode` at `(t, y)` into
    /// `jac` (entry `(i, j)` is `∂f_i/∂y_j`; the matrix arrives zeroed, of
    /// size `dim × dim`) and returns true. The implicit methods (`radau5`,
    /// `rodas5p`, `auto` while stiff) use it; a model that returns false
    /// (the default) gets forward differences, at `dim` more flow
    /// evaluations per Jacobian.
    fn jacobian(&self, mode: &Self::Mode, t: f64, y: &[f64], jac: &mut nalgebra::DMatrix<f64>) -> bool {
        let _ = (mode, t, y, jac);
        false
    }

    /// Whether the flow of `mode` does not depend on `t`: Rosenbrock methods
    /// then skip the difference quotient of `∂f/∂t`. Default: false (always
    /// correct, one flow evaluation per step dearer).
    fn autonomous(&self, mode: &Self::Mode) -> bool {
        let _ = mode;
        false
    }

    /// Pushes the guards of `mode` onto `guards`, which the engine has
    /// cleared. Called once each time a mode is entered. Default: no guards.
    fn guards(&self, mode: &Self::Mode, guards: &mut Vec<Guard>) {
        let _ = (mode, guards);
    }

    /// Writes the value of each guard of `mode` at `(t, y)` into `g`, in the
    /// order of [`HybridModel::guards`]; every slot must be written.
    /// Required, so that a model cannot declare guards and forget to
    /// evaluate them (a model without guards writes an empty body: `g` is
    /// empty). A slot left unwritten still stops the run with
    /// [`crate::trace::SimError::GuardNotWritten`] naming the guard.
    fn eval_guards(&self, mode: &Self::Mode, t: f64, y: &[f64], g: &mut [f64]);

    /// Writes into `g` an enclosure of each guard of `mode` for `t`
    /// anywhere in the interval `t` and the state anywhere in the box `y`
    /// (interval arithmetic, [`crate::interval`], rounded outward),
    /// and returns true. A model that does gets the locator's proof that a
    /// step holds no crossing of its interpolant, or a search that finds
    /// every one down to the event-time resolution — two crossings in one
    /// step included, and guards that read `t` however long the step.
    /// Default: false (the locator screens each step from its end tangents
    /// and samples it; see the README for what each guarantees).
    fn eval_guards_interval(&self, mode: &Self::Mode, t: Interval, y: &[Interval], g: &mut [Interval]) -> bool {
        let _ = (mode, t, y, g);
        false
    }

    /// As [`HybridModel::eval_guards_interval`], with `dy` an enclosure of
    /// `dy/dt` over the same piece: writes also into `dg` an enclosure of
    /// each guard's time derivative along it (forward differentiation in
    /// interval arithmetic) and returns true. The locator takes a piece on
    /// which a guard's derivative excludes 0 as monotone, and decides it
    /// from the values at its ends instead of halving it further — what
    /// keeps the search near a zero to a few pieces. Default: false.
    fn eval_guard_slopes_interval(
        &self,
        mode: &Self::Mode,
        t: Interval,
        y: &[Interval],
        dy: &[Interval],
        g: &mut [Interval],
        dg: &mut [Interval],
    ) -> bool {
        let _ = (mode, t, y, dy, g, dg);
        false
    }

    /// The state components that the interval enclosures of `mode`'s
    /// guards read ([`HybridModel::eval_guards_interval`] and
    /// [`HybridModel::eval_guard_slopes_interval`]), written into
    /// `components`; true if it wrote them. The locator then encloses the
    /// interpolant of those components only (the others are the whole
    /// line): for a model with many states and guards that read a few, the
    /// enclosures are most of the search's cost. Default: false (all
    /// components are enclosed).
    fn guard_components(&self, mode: &Self::Mode, components: &mut Vec<usize>) -> bool {
        let _ = (mode, components);
        false
    }

    /// The instant of the next time event of `mode`, asked each time a mode
    /// is entered at time `t` and after each time event. An instant `≤ t`
    /// fires at once. Default: none.
    fn time_event(&self, mode: &Self::Mode, t: f64) -> Option<f64> {
        let _ = (mode, t);
        None
    }

    /// Called after each accepted step of the flow with its end `(t, y)`
    /// (the event instant, when a guard cut the step short): true asks for a
    /// jump at `t` now, made with [`Cause::TimeEvent`]. For a model that
    /// must hear of every step — an FMU's `CompletedIntegratorStep`, which
    /// may ask for an event or for the end of the run. Default: false.
    fn step_completed(&self, mode: &Self::Mode, t: f64, y: &[f64]) -> bool {
        let _ = (mode, t, y);
        false
    }

    /// The jump: given the mode, its cause, `t` and `y = y(t⁻)`, overwrites
    /// `y` with `y(t⁺)` if it changes and returns the [`Transition`] (the
    /// new mode, its label, whether it ends the run), or a [`ModelError`]
    /// if the model cannot go on.
    fn jump(
        &self,
        mode: &Self::Mode,
        cause: Cause<'_>,
        t: f64,
        y: &mut [f64],
    ) -> Result<Transition<Self::Mode>, ModelError>;

    /// Whether the jump that `cause` makes from `mode` at `t` acts on
    /// `guard`, one of the cause's guards. A model that takes one of several
    /// simultaneous transitions (a JSON automaton takes the edge of highest
    /// priority) says no for the others: a crossing that loses this way
    /// fires next, at the same instant, if the new mode still has it and the
    /// jump left its value unchanged. Default: every guard of the cause.
    fn consumes(&self, mode: &Self::Mode, cause: Cause<'_>, t: f64, guard: usize) -> bool {
        let _ = (mode, cause, t, guard);
        true
    }

    /// The longest step the flow may take, whatever the error estimate
    /// allows; the engine uses the smaller of this and the user's `h_max`.
    /// A model needs it when components that decay below their absolute
    /// tolerance still matter through a large factor: the error estimate
    /// then stops constraining them, steps grow to the stability limit, and
    /// an explicit method reproduces their decay rate badly (DP5 at
    /// `h λ = −3` decays by 0.56 per step where `e^{−3}` is 0.05). Default:
    /// none.
    fn max_step(&self) -> Option<f64> {
        None
    }

    /// The name of state component `i`, for error messages. Default: none
    /// (messages say "component i").
    fn component_name(&self, i: usize) -> Option<std::borrow::Cow<'_, str>> {
        let _ = i;
        None
    }
}
