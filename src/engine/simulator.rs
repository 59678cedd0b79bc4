//! The hybrid simulator: the driver that owns the loop
//! flow → locate → jump → event iteration → restart, and its termination
//! (`t_end`, step and jump limits, chattering, Zeno behaviour).
//!
//! At one instant the order is fixed: a located state event first; then,
//! repeatedly, every jump set that holds (all together, in guard order); then
//! a due time event; until nothing applies.

use crate::engine::locator::{GuardSet, Locator, Search};
use crate::engine::model::{Cause, Guard, HybridModel};
use crate::engine::options::{OptionsError, SimOptions};
use crate::engine::stepper::Dopri5;
use crate::engine::trace::{EventKind, EventRecord, Outcome, SampleKind, SimError, Stats, Trace, Trajectory};
use std::time::Instant;
use thiserror::Error;

/// A run that cannot start.
#[derive(Debug, Clone, PartialEq, Error)]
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
}

/// Simulates `model` from mode `mode0` and state `y0` at `t0` until `t_end`.
///
/// Bad arguments are a [`SetupError`]; everything that happens during the
/// run, failures included, is in the returned trace's [`Outcome`].
pub fn simulate<M: HybridModel>(
    model: &M,
    mode0: M::Mode,
    t0: f64,
    y0: &[f64],
    t_end: f64,
    options: &SimOptions,
) -> Result<Trace<M::Mode>, SetupError> {
    let dim = model.dim();
    options.validate(dim)?;
    if y0.len() != dim {
        return Err(SetupError::Dimension {
            expected: dim,
            found: y0.len(),
        });
    }
    if !(t0.is_finite() && t_end.is_finite() && t_end > t0) {
        return Err(SetupError::Span { t0, t_end });
    }
    options.output.validate_span(t_end - t0)?;
    if let Some(component) = y0.iter().position(|v| !v.is_finite()) {
        return Err(SetupError::NonFiniteInitialState {
            component,
            value: y0[component],
        });
    }
    let mut step = options.step.clone();
    if let Some(h) = model.max_step().filter(|h| h.is_finite() && *h > 0.0) {
        step.h_max = Some(step.h_max.map_or(h, |user| user.min(h)));
    }
    let stepper = Dopri5::new(dim, &step, t_end - t0)?;
    let run = Run {
        model,
        options,
        stepper,
        locator: Locator::new(options.events.interp_points, options.events.max_root_iterations),
        guards: Vec::new(),
        set: GuardSet::default(),
        fired: Vec::new(),
        mode: mode0,
        t0,
        t: t0,
        t_end,
        j: 0,
        y: y0.to_vec(),
        y_dense: vec![0.0; dim],
        time_event: None,
        trajectory: Trajectory::new(dim),
        events: Vec::new(),
        entry_guard_evals: 0,
        grid_k: 1,
        instant: Instant0 { t: f64::NAN, jumps: 0 },
        zeno: ZenoTracker::default(),
    };
    Ok(run.run())
}

struct Instant0 {
    t: f64,
    jumps: u64,
}

/// Intervals between successive jump instants, for the Zeno test.
#[derive(Default)]
struct ZenoTracker {
    last_instant: Option<f64>,
    last_interval: Option<f64>,
    run_first: f64,
    run_len: usize,
}

struct Run<'a, M: HybridModel> {
    model: &'a M,
    options: &'a SimOptions,
    stepper: Dopri5,
    locator: Locator,
    guards: Vec<Guard>,
    set: GuardSet,
    fired: Vec<usize>,
    mode: M::Mode,
    t0: f64,
    t: f64,
    t_end: f64,
    j: u64,
    y: Vec<f64>,
    y_dense: Vec<f64>,
    time_event: Option<f64>,
    trajectory: Trajectory,
    events: Vec<EventRecord<M::Mode>>,
    entry_guard_evals: u64,
    grid_k: u64,
    instant: Instant0,
    zeno: ZenoTracker,
}

/// Why the loop stopped before `t_end`.
enum Stop<M> {
    Outcome(Outcome<M>),
}

impl<M> From<SimError> for Stop<M> {
    fn from(e: SimError) -> Self {
        // The time is filled in by `finish`.
        Stop::Outcome(Outcome::Error {
            t: f64::NAN,
            message: e.to_string(),
            error: e,
        })
    }
}

impl<'a, M: HybridModel> Run<'a, M> {
    fn run(mut self) -> Trace<M::Mode> {
        let clock = Instant::now();
        self.trajectory.push(self.t, self.j, SampleKind::Start, &self.y);
        let outcome = match self.drive() {
            Ok(()) => Outcome::Completed { t: self.t },
            Err(Stop::Outcome(Outcome::Error { error, message, .. })) => Outcome::Error {
                t: self.t,
                error,
                message,
            },
            Err(Stop::Outcome(o)) => o,
        };
        let step_stats = self.stepper.stats();
        let loc_stats = self.locator.stats();
        let stats = Stats {
            rhs_evals: step_stats.rhs_evals,
            steps_accepted: step_stats.steps_accepted,
            steps_rejected: step_stats.steps_rejected,
            guard_evals: loc_stats.guard_evals + self.entry_guard_evals,
            root_iterations: loc_stats.root_iterations,
            jumps: self.events.len() as u64,
            wall_s: clock.elapsed().as_secs_f64(),
        };
        Trace {
            trajectory: self.trajectory,
            events: self.events,
            stats,
            outcome,
            t_final: self.t,
            j_final: self.j,
            y_final: self.y,
            mode_final: self.mode,
        }
    }

    fn drive(&mut self) -> Result<(), Stop<M::Mode>> {
        self.enter_mode()?;
        self.settle()?;
        self.restart()?;
        while self.t < self.t_end {
            let t_stop = match self.time_event {
                Some(tau) if tau < self.t_end => tau,
                _ => self.t_end,
            };
            let model = self.model;
            let mode = &self.mode;
            let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| model.flow(mode, t, y, dy);
            let step = self.stepper.step(&mut rhs, t_stop).map_err(SimError::from)?;
            let search = if self.set.is_empty() {
                Search::None
            } else {
                let dense = self.stepper.dense().expect("a step was just accepted");
                let y_dense = &mut self.y_dense;
                let eval = |t: f64, g: &mut [f64]| {
                    dense.eval(t, y_dense);
                    model.eval_guards(mode, t, y_dense, g);
                };
                match self.locator.search(&mut self.set, step.t_old, step.t_new, eval) {
                    Ok(s) => s,
                    Err(bad) => {
                        self.t = bad.t;
                        return Err(SimError::NonFiniteGuard {
                            t: bad.t,
                            guard: self.guards[bad.guard].name.to_string(),
                            value: bad.value,
                        }
                        .into());
                    }
                }
            };
            match search {
                Search::None => {
                    self.emit_samples(step.t_old, step.t_new);
                    self.t = step.t_new;
                    self.y.copy_from_slice(self.stepper.y());
                    if self.options.output.steps {
                        self.trajectory.push(self.t, self.j, SampleKind::Step, &self.y);
                    }
                    if self.time_event == Some(self.t) {
                        self.fire(None)?;
                        self.settle()?;
                        self.restart()?;
                    }
                }
                Search::Event { t: t_event } => {
                    self.emit_samples(step.t_old, t_event);
                    let dense = self.stepper.dense().expect("a step was just accepted");
                    dense.eval(t_event, &mut self.y);
                    self.t = t_event;
                    self.fired.clear();
                    self.fired.extend_from_slice(self.locator.fired());
                    let fired = std::mem::take(&mut self.fired);
                    let r = self.fire(Some(&fired));
                    self.fired = fired;
                    r?;
                    self.settle()?;
                    self.restart()?;
                }
            }
        }
        Ok(())
    }

    /// Restarts the stepper at the current point in the current mode.
    fn restart(&mut self) -> Result<(), Stop<M::Mode>> {
        let model = self.model;
        let mode = &self.mode;
        let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| model.flow(mode, t, y, dy);
        self.stepper
            .restart(&mut rhs, self.t, &self.y)
            .map_err(SimError::from)?;
        Ok(())
    }

    /// Reads the guards and the time event of the current mode at the
    /// current point.
    fn enter_mode(&mut self) -> Result<(), Stop<M::Mode>> {
        self.model.guards(&self.mode, &mut self.guards);
        self.set.kinds.clear();
        self.set.kinds.extend(self.guards.iter().map(|g| g.kind));
        self.set.value.clear();
        self.set.value.resize(self.guards.len(), 0.0);
        if !self.guards.is_empty() {
            self.model.eval_guards(&self.mode, self.t, &self.y, &mut self.set.value);
            self.entry_guard_evals += 1;
            if let Some(i) = self.set.value.iter().position(|g| !g.is_finite()) {
                return Err(SimError::NonFiniteGuard {
                    t: self.t,
                    guard: self.guards[i].name.to_string(),
                    value: self.set.value[i],
                }
                .into());
            }
        }
        self.set.start_segment();
        self.time_event = self.model.time_event(&self.mode, self.t);
        if let Some(tau) = self.time_event {
            if !tau.is_finite() {
                return Err(SimError::InvalidTimeEvent {
                    t: self.t,
                    t_event: tau,
                }
                .into());
            }
        }
        Ok(())
    }

    /// Event iteration at the current instant.
    fn settle(&mut self) -> Result<(), Stop<M::Mode>> {
        loop {
            let mut holding = std::mem::take(&mut self.fired);
            self.set.holding_jump_sets(&mut holding);
            if !holding.is_empty() {
                let r = self.fire(Some(&holding));
                self.fired = holding;
                r?;
                continue;
            }
            self.fired = holding;
            match self.time_event {
                Some(tau) if tau <= self.t => self.fire(None)?,
                _ => return Ok(()),
            }
        }
    }

    /// Applies one jump at the current point: `Some(guards)` for a state
    /// event, `None` for the time event.
    fn fire(&mut self, guards: Option<&[usize]>) -> Result<(), Stop<M::Mode>> {
        let names: Vec<String> = guards
            .unwrap_or(&[])
            .iter()
            .map(|&i| self.guards[i].name.to_string())
            .collect();
        // Chattering: count jumps at this instant before making another.
        if self.instant.t == self.t || (self.t - self.instant.t).abs() <= 100.0 * f64::EPSILON * self.t.abs() {
            if self.instant.jumps >= self.options.events.max_jumps_per_instant {
                let message = format!(
                    "chattering: {} jumps at t = {} in mode {:?}, and {} still enabled",
                    self.instant.jumps,
                    self.t,
                    self.mode,
                    if names.is_empty() {
                        "the time event".to_string()
                    } else {
                        names.join(", ")
                    },
                );
                return Err(Stop::Outcome(Outcome::Chattering {
                    t: self.t,
                    mode: self.mode.clone(),
                    guards: names,
                    jumps: self.instant.jumps,
                    message,
                }));
            }
            self.instant.jumps += 1;
        } else {
            self.instant = Instant0 { t: self.t, jumps: 1 };
            if let Some(stop) = self.zeno_check() {
                return Err(stop);
            }
        }
        if let Some(limit) = self.options.events.max_jumps {
            if self.events.len() as u64 >= limit {
                return Err(SimError::JumpLimit {
                    t: self.t,
                    jumps: limit,
                }
                .into());
            }
        }
        let cause = match guards {
            Some(g) => Cause::Guards(g),
            None => Cause::TimeEvent,
        };
        let y_minus = self.y.clone();
        let to = self.model.jump(&self.mode, cause, self.t, &mut self.y);
        if let Some(component) = self.y.iter().position(|v| !v.is_finite()) {
            return Err(SimError::NonFiniteReset { t: self.t, component }.into());
        }
        if let Err(message) = self.model.after_jump(&self.mode, &to, cause, self.t, &self.y) {
            return Err(SimError::Model { t: self.t, message }.into());
        }
        self.trajectory.push(self.t, self.j, SampleKind::PreJump, &y_minus);
        self.trajectory.push(self.t, self.j + 1, SampleKind::PostJump, &self.y);
        let label = self.model.label(&self.mode, &to, cause, self.t);
        self.events.push(EventRecord {
            t: self.t,
            j: self.j,
            kind: if guards.is_some() {
                EventKind::Guard
            } else {
                EventKind::Time
            },
            label,
            guards: names,
            from: self.mode.clone(),
            to: to.clone(),
            y_minus,
            y_plus: self.y.clone(),
        });
        self.j += 1;
        self.mode = to;
        self.enter_mode()
    }

    /// Called at each new jump instant: stops the run when the intervals
    /// between instants have shrunk monotonically by `zeno_shrink` over at
    /// least `zeno_min_intervals` intervals.
    fn zeno_check(&mut self) -> Option<Stop<M::Mode>> {
        let t = self.t;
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
        let prev = z.last_interval.replace(interval);
        let ev = &self.options.events;
        if z.run_len >= ev.zeno_min_intervals && interval <= ev.zeno_shrink * z.run_first {
            let prev = prev.unwrap_or(interval);
            let ratio = interval / prev;
            let t_accumulation = t + interval * ratio / (1.0 - ratio);
            let jumps = self.events.len() as u64;
            return Some(Stop::Outcome(Outcome::Zeno {
                t,
                t_accumulation,
                jumps,
                message: format!(
                    "Zeno behaviour: {} jump intervals shrank by {:.1e}; jumps accumulate near t = {}",
                    z.run_len,
                    interval / z.run_first,
                    t_accumulation
                ),
            }));
        }
        None
    }

    /// Emits, in time order, the output grid points in `(previous, t_upper]`
    /// and `refine` evenly spaced interior points of the used part
    /// `t_old → t_upper` of the last step, all from its dense output.
    fn emit_samples(&mut self, t_old: f64, t_upper: f64) {
        let refine = self.options.output.refine;
        if self.options.output.dt.is_none() && refine == 0 {
            return;
        }
        let Some(dense) = self.stepper.dense() else { return };
        let h = t_upper - t_old;
        let mut r = 1;
        loop {
            let t_r = (r <= refine)
                .then(|| t_old + h * (r as f64 / (refine + 1) as f64))
                .filter(|&t| t < t_upper);
            let t_g = self.options.output.dt.and_then(|dt| {
                let mut t_g = self.t0 + self.grid_k as f64 * dt;
                // A grid point that rounds just past t_end is t_end.
                if (t_g - self.t_end).abs() <= 100.0 * f64::EPSILON * self.t_end.abs() {
                    t_g = self.t_end;
                }
                (t_g <= t_upper && t_g <= self.t_end).then_some(t_g)
            });
            let (t, kind) = match (t_r, t_g) {
                (Some(a), Some(b)) if a < b => (a, SampleKind::Refine),
                (_, Some(b)) => (b, SampleKind::Grid),
                (Some(a), None) => (a, SampleKind::Refine),
                (None, None) => return,
            };
            dense.eval(t, &mut self.y_dense);
            self.trajectory.push(t, self.j, kind, &self.y_dense);
            match kind {
                SampleKind::Grid => {
                    self.grid_k += 1;
                    // A refine point at the same time is not repeated.
                    if t_r == Some(t) {
                        r += 1;
                    }
                }
                _ => r += 1,
            }
        }
    }
}
