//! An FMU as a hybrid model: the FMI Model Exchange algorithm on the
//! engine. Flow: `SetTime`, `SetContinuousStates`, `GetDerivatives`. Each
//! event indicator is a crossing guard (either direction: an event is a
//! change of domain `z > 0 ↔ z ≤ 0`, and the engine locates it on the far
//! side, so the FMU sees the state past the crossing). `nextEventTime` is
//! the mode's time event. `CompletedIntegratorStep` after each accepted
//! step where the FMU asks for it. At every event: `EnterEventMode`, the
//! event iteration (its flags OR-ed), `EnterContinuousTimeMode`, the states
//! re-read if they changed (the engine restarts its method after every
//! jump, so a Jacobian is never reused across one).
//!
//! A call that fails during the flow (which cannot return an error) is
//! kept, its derivative written as NaN so that the run stops there, and
//! [`FmuModel::take_error`] reports it with its function and time.

use crate::description::{Description, VarType};
use crate::instance::{CallError, EventIterationError, Instance};
use hybridsim::model::{Cause, Direction, Guard, HybridModel, ModelError, Transition};
use serde::ser::SerializeMap;
use std::borrow::Cow;
use std::sync::{Arc, Mutex, MutexGuard};

/// The FMU's discrete state where it can be read (its discrete, non-
/// parameter Real/Integer/Boolean variables) and its next time event.
#[derive(Debug, Clone)]
pub struct FmuMode {
    /// The discrete variables' names (shared by every mode of the run).
    pub names: Arc<Vec<String>>,
    /// Their values.
    pub values: Vec<f64>,
    /// `nextEventTime`, if the FMU defined one.
    pub next_event_time: Option<f64>,
}

impl PartialEq for FmuMode {
    fn eq(&self, other: &Self) -> bool {
        // `to_bits`: a NaN discrete value is equal to itself.
        self.values.len() == other.values.len()
            && self
                .values
                .iter()
                .zip(&other.values)
                .all(|(a, b)| a.to_bits() == b.to_bits())
            && self.next_event_time.map(f64::to_bits) == other.next_event_time.map(f64::to_bits)
    }
}

impl serde::Serialize for FmuMode {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.values.len() + 1))?;
        for (name, value) in self.names.iter().zip(&self.values) {
            map.serialize_entry(name, value)?;
        }
        map.serialize_entry("next_event_time", &self.next_event_time)?;
        map.end()
    }
}

/// The live part: the instance and what the flow could not report.
#[derive(Debug, Default)]
struct Live {
    instance: Option<Instance>,
    /// The first call that failed, with its time.
    error: Option<(f64, CallError)>,
    /// `CompletedIntegratorStep` asked to terminate.
    terminate: bool,
}

/// An FMU as a [`HybridModel`].
#[derive(Debug)]
pub struct FmuModel {
    live: Mutex<Live>,
    dim: usize,
    indicator_names: Vec<String>,
    state_names: Vec<String>,
    discrete: Vec<(u32, VarType)>,
    discrete_names: Arc<Vec<String>>,
    needs_completed_step: bool,
    /// `providesDirectionalDerivative(s)`: the Jacobian from the FMU.
    directional: bool,
    /// The states' and derivatives' value references, for the Jacobian.
    state_vrs: Vec<u32>,
    derivative_vrs: Vec<u32>,
    /// The cap on `NewDiscreteStates` calls in one event iteration.
    pub max_iterations: u32,
}

impl FmuModel {
    /// The model of `description`, without an instance yet.
    pub fn new(description: &Description) -> Self {
        let v = &description.variables;
        let discrete: Vec<usize> = (0..v.len())
            .filter(|&k| {
                v[k].variability == "discrete"
                    && v[k].ty != VarType::Other
                    && !matches!(
                        v[k].causality.as_str(),
                        "parameter" | "calculatedParameter" | "structuralParameter"
                    )
            })
            .collect();
        FmuModel {
            live: Mutex::new(Live::default()),
            dim: description.states.len(),
            indicator_names: description.indicators.clone(),
            state_names: description.states.iter().map(|&(s, _)| v[s].name.clone()).collect(),
            discrete: discrete.iter().map(|&k| (v[k].vr, v[k].ty)).collect(),
            discrete_names: Arc::new(discrete.iter().map(|&k| v[k].name.clone()).collect()),
            needs_completed_step: description.needs_completed_step,
            directional: description.directional_derivatives,
            state_vrs: description.states.iter().map(|&(s, _)| v[s].vr).collect(),
            derivative_vrs: description.states.iter().map(|&(_, d)| v[d].vr).collect(),
            max_iterations: 100,
        }
    }

    fn live(&self) -> MutexGuard<'_, Live> {
        // A panic while the lock was held leaves the instance as it was:
        // its next call reports what the FMU says of it.
        self.live.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Installs the instance a run uses (dropping, so freeing, the last).
    pub fn install(&self, instance: Option<Instance>) {
        let mut live = self.live();
        live.instance = instance;
        live.error = None;
        live.terminate = false;
    }

    /// Runs `f` on the instance.
    pub fn with_instance<R>(&self, f: impl FnOnce(&mut Instance) -> R) -> Option<R> {
        self.live().instance.as_mut().map(f)
    }

    /// The first call that failed during the flow, with its time.
    pub fn take_error(&self) -> Option<(f64, CallError)> {
        self.live().error.take()
    }

    /// The mode as the instance's discrete state now is.
    pub fn read_mode(&self, instance: &mut Instance, next_event_time: Option<f64>) -> Result<FmuMode, CallError> {
        let mut values = Vec::with_capacity(self.discrete.len());
        for &(vr, ty) in &self.discrete {
            values.push(instance.get(vr, ty)?);
        }
        Ok(FmuMode {
            names: Arc::clone(&self.discrete_names),
            values,
            next_event_time,
        })
    }

    /// Evaluates `f` at `(t, y)`; a failure is kept (the first one) and
    /// `out` filled with NaN, which stops the run where it happened.
    fn eval_at(
        &self,
        t: f64,
        y: &[f64],
        out: &mut [f64],
        f: impl FnOnce(&mut Instance, &mut [f64]) -> Result<(), CallError>,
    ) {
        let mut live = self.live();
        let result = match live.instance.as_mut() {
            Some(instance) => instance.set_point(t, y).and_then(|()| f(instance, out)),
            None => Err(CallError {
                function: "the flow",
                status: 3,
                log: vec!["the FMU has no instance (not started)".into()],
            }),
        };
        if let Err(e) = result {
            live.error.get_or_insert((t, e));
            out.fill(f64::NAN);
        }
    }

    /// The state names (the states' variables).
    pub fn state_names(&self) -> &[String] {
        &self.state_names
    }
}

/// The error of a call at a jump (the engine's error adds the time).
fn model_error(_t: f64, e: impl std::fmt::Display) -> ModelError {
    ModelError::new(e.to_string())
}

impl HybridModel for FmuModel {
    type Mode = FmuMode;

    fn dim(&self) -> usize {
        self.dim
    }

    fn flow(&self, _mode: &FmuMode, t: f64, y: &[f64], dy: &mut [f64]) {
        self.eval_at(t, y, dy, |i, dy| i.derivatives(dy));
    }

    fn jacobian(&self, _mode: &FmuMode, t: f64, y: &[f64], jac: &mut nalgebra::DMatrix<f64>) -> bool {
        let mut live = self.live();
        let Some(instance) = live.instance.as_mut() else {
            return false;
        };
        if !self.directional || !instance.has_directional_derivative() || instance.set_point(t, y).is_err() {
            return false;
        }
        let n = self.dim;
        // Column j: the derivatives' sensitivity to state j (a unit seed).
        let seed = [1.0];
        let mut column = vec![0.0; n];
        for j in 0..n {
            let known = [self.state_vrs[j]];
            if instance
                .directional_derivative(&self.derivative_vrs, &known, &seed, &mut column)
                .is_err()
            {
                // Forward differences instead.
                return false;
            }
            for i in 0..n {
                jac[(i, j)] = column[i];
            }
        }
        true
    }

    fn guards(&self, _mode: &FmuMode, guards: &mut Vec<Guard>) {
        for name in &self.indicator_names {
            guards.push(Guard::crossing(name.clone(), Direction::Either));
        }
    }

    fn eval_guards(&self, _mode: &FmuMode, t: f64, y: &[f64], g: &mut [f64]) {
        self.eval_at(t, y, g, |i, g| i.event_indicators(g));
    }

    fn time_event(&self, mode: &FmuMode, _t: f64) -> Option<f64> {
        mode.next_event_time
    }

    fn step_completed(&self, _mode: &FmuMode, t: f64, y: &[f64]) -> bool {
        if !self.needs_completed_step {
            return false;
        }
        let mut live = self.live();
        let Some(instance) = live.instance.as_mut() else {
            return false;
        };
        match instance
            .set_point(t, y)
            .and_then(|()| instance.completed_integrator_step())
        {
            Ok((enter, terminate)) => {
                live.terminate |= terminate;
                enter || terminate
            }
            Err(e) => {
                // Reported by the jump this asks for.
                live.error.get_or_insert((t, e));
                true
            }
        }
    }

    fn jump(&self, mode: &FmuMode, cause: Cause<'_>, t: f64, y: &mut [f64]) -> Result<Transition<FmuMode>, ModelError> {
        let mut live = self.live();
        if let Some((t_error, e)) = live.error.take() {
            return Err(ModelError::new(format!("{e} (at t = {t_error})")));
        }
        if live.terminate {
            return Ok(Transition::to(mode.clone())
                .labelled("terminate")
                .terminal("terminateSimulation (CompletedIntegratorStep)"));
        }
        let max_iterations = self.max_iterations;
        let instance = live
            .instance
            .as_mut()
            .ok_or_else(|| ModelError::new("the FMU has no instance (not started)"))?;
        instance.set_point(t, y).map_err(|e| model_error(t, e))?;
        instance.enter_event_mode().map_err(|e| model_error(t, e))?;
        let result = instance.event_iteration(max_iterations).map_err(|e| match e {
            EventIterationError::Call(c) => model_error(t, c),
            other => model_error(t, other),
        })?;
        let label: Cow<'static, str> = match cause {
            Cause::Guards(_) => "state_event".into(),
            Cause::TimeEvent => "time_event".into(),
        };
        if result.terminate {
            return Ok(Transition::to(mode.clone())
                .labelled(label)
                .terminal("terminateSimulation"));
        }
        instance.enter_continuous_time_mode().map_err(|e| model_error(t, e))?;
        if result.values_changed {
            instance.states(y).map_err(|e| model_error(t, e))?;
        }
        let to = self
            .read_mode(instance, result.next_event_time)
            .map_err(|e| model_error(t, e))?;
        Ok(Transition::to(to).labelled(label))
    }

    fn component_name(&self, i: usize) -> Option<Cow<'_, str>> {
        self.state_names.get(i).map(|s| Cow::Borrowed(s.as_str()))
    }
}
