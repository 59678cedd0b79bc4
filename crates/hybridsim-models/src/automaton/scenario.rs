//! `"model": "automaton"`: a hybrid automaton written in the scenario file
//! (fields in [`super::spec::AutomatonFields`]).

use super::spec::AutomatonFields;
use super::{Automaton, AutomatonMode};
use hybridsim::simulator::Problem;
use hybridsim::trace::Trace;
use hybridsim_io::registry::{self, FieldErrors, LoadContext, ModelReport, RunRequest, TypedModel};
use serde_json::Value;

/// The registry entry.
pub struct AutomatonEntry;

impl TypedModel for AutomatonEntry {
    type Loaded = Automaton;

    fn name(&self) -> &'static str {
        "automaton"
    }

    fn load_typed(&self, fields: Value, ctx: &LoadContext) -> Result<Automaton, FieldErrors> {
        registry::parse_fields_then(fields, |f: AutomatonFields| f.validate(ctx))
    }
    fn fields_schema(&self) -> Option<Value> {
        Some(hybridsim_io::schema::fields_schema::<AutomatonFields>())
    }
}

impl Automaton {
    /// Writes the outputs of mode `m` at `(t, y)` into `out`.
    pub fn eval_outputs(&self, m: usize, t: f64, y: &[f64], out: &mut [f64]) {
        for (o, ex) in out.iter_mut().zip(&self.modes[m].outputs) {
            *o = ex.eval(t, y);
        }
    }
}

impl registry::Setup for Automaton {
    type Model = Automaton;

    fn model(&self) -> &Automaton {
        self
    }

    fn problem(&self, t0: f64, t_end: f64) -> Problem<AutomatonMode> {
        Problem::new(self.mode0(t0), t0, &self.init, t_end)
    }

    fn state_names(&self) -> Vec<String> {
        self.variables.clone()
    }

    fn output_names(&self) -> Vec<String> {
        self.outputs.clone()
    }

    fn outputs(&self, mode: &AutomatonMode, t: f64, y: &[f64], out: &mut [f64]) {
        self.eval_outputs(mode.index, t, y, out);
    }

    fn unused_fields(&self) -> Vec<registry::FieldError> {
        self.unused.clone()
    }

    fn report(&self, trace: &Trace<AutomatonMode>, _request: &RunRequest<'_>) -> ModelReport {
        super::report::report(self, trace)
    }
}
