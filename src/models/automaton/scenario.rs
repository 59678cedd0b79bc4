//! `"model": "automaton"`: a hybrid automaton written in the scenario file
//! (fields in [`super::spec::AutomatonFields`]).

use super::spec::AutomatonFields;
use super::Automaton;
use crate::engine::options::SimOptions;
use crate::engine::simulator::SetupError;
use crate::engine::sink::{Discard, Sink};
use crate::models::registry::{self, FieldErrors, LoadContext, LoadedModel, ModelRun, ScenarioModel};
use serde_json::Value;

/// The registry entry.
pub struct Entry;

impl ScenarioModel for Entry {
    fn name(&self) -> &'static str {
        "automaton"
    }

    fn load(&self, fields: Value, ctx: &LoadContext) -> Result<Box<dyn LoadedModel>, FieldErrors> {
        let automaton = registry::parse_fields_then(fields, |f: AutomatonFields| f.validate(ctx))?;
        Ok(Box::new(automaton))
    }
}

impl LoadedModel for Automaton {
    fn dim(&self) -> usize {
        self.variables.len()
    }

    fn state_names(&self) -> Vec<String> {
        self.variables.clone()
    }

    fn unused_fields(&self) -> Vec<registry::FieldError> {
        self.unused.clone()
    }

    fn run(&self, t0: f64, t_end: f64, options: &SimOptions) -> Result<ModelRun, SetupError> {
        self.run_streaming(t0, t_end, options, &mut Discard::default())
    }

    fn run_streaming(
        &self,
        t0: f64,
        t_end: f64,
        options: &SimOptions,
        stream: &mut dyn Sink<Value>,
    ) -> Result<ModelRun, SetupError> {
        let trace = registry::run_erased_streaming(self, self.mode0(t0), t0, &self.init, t_end, options, stream)?;
        Ok(ModelRun {
            report: super::report::report(self, &trace),
            trace,
        })
    }
}
