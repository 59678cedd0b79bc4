//! `"model": "automaton"`: a hybrid automaton written in the scenario file
//! (fields in [`super::spec::AutomatonFields`]).

use super::spec::AutomatonFields;
use super::Automaton;
use hybridsim::options::SimOptions;
use hybridsim::simulator::SetupError;
use hybridsim::sink::{Discard, Sink};
use hybridsim::trace::{SampleKind, Trace, Trajectory};
use hybridsim_io::registry::{self, FieldErrors, JsonMode, LoadContext, LoadedModel, ModelRun, ScenarioModel};
use serde_json::Value;
use std::collections::HashMap;

/// The registry entry.
pub struct AutomatonEntry;

impl ScenarioModel for AutomatonEntry {
    fn name(&self) -> &'static str {
        "automaton"
    }

    fn load(&self, fields: Value, ctx: &LoadContext) -> Result<Box<dyn LoadedModel>, FieldErrors> {
        let automaton = registry::parse_fields_then(fields, |f: AutomatonFields| f.validate(ctx))?;
        Ok(Box::new(automaton))
    }
}

impl Automaton {
    /// The index of the mode serialized as `mode` (its name).
    fn mode_named(&self, names: &HashMap<&str, usize>, mode: &Value) -> usize {
        mode.as_str().and_then(|n| names.get(n).copied()).unwrap_or(0)
    }

    fn mode_names(&self) -> HashMap<&str, usize> {
        self.modes.iter().enumerate().map(|(i, m)| (&*m.name, i)).collect()
    }

    /// Writes the outputs of mode `m` at `(t, y)` into `out`.
    pub fn eval_outputs(&self, m: usize, t: f64, y: &[f64], out: &mut [f64]) {
        for (o, ex) in out.iter_mut().zip(&self.modes[m].outputs) {
            *o = ex.eval(t, y);
        }
    }

    /// The kept trajectory with the outputs appended to each sample.
    fn with_outputs(&self, trace: &Trace<JsonMode>) -> Trajectory {
        let tr = &trace.trajectory;
        let n = self.variables.len();
        let dim = n + self.outputs.len();
        let names = self.mode_names();
        let mode0 = trace.events.first().map_or(&trace.mode_final, |e| &e.from);
        let mut out = Trajectory::new(dim);
        let mut row = vec![0.0; dim];
        let mut current: Option<(u64, usize)> = None;
        for k in 0..tr.len() {
            let j = tr.j[k];
            let m = match current {
                Some((cj, m)) if cj == j => m,
                _ => {
                    let m = self.mode_named(&names, hybridsim::trace::mode_at::<JsonMode>(&trace.events, mode0, j));
                    current = Some((j, m));
                    m
                }
            };
            let y = tr.y_at(k);
            row[..n].copy_from_slice(y);
            self.eval_outputs(m, tr.t[k], y, &mut row[n..]);
            out.push(tr.t[k], j, tr.kind[k], &row);
        }
        out
    }
}

/// A stream that receives each sample with the outputs of the mode in
/// force appended.
struct WithOutputs<'a> {
    automaton: &'a Automaton,
    names: HashMap<&'a str, usize>,
    mode: usize,
    row: Vec<f64>,
    inner: &'a mut dyn Sink<Value>,
}

impl Sink<Value> for WithOutputs<'_> {
    fn sample(&mut self, t: f64, j: u64, kind: SampleKind, y: &[f64]) -> std::io::Result<()> {
        let n = y.len();
        self.row[..n].copy_from_slice(y);
        self.automaton.eval_outputs(self.mode, t, y, &mut self.row[n..]);
        self.inner.sample(t, j, kind, &self.row)
    }
    fn mode(&mut self, j: u64, mode: &Value) -> std::io::Result<()> {
        self.mode = self.automaton.mode_named(&self.names, mode);
        self.inner.mode(j, mode)
    }
    fn finish(&mut self) -> std::io::Result<()> {
        self.inner.finish()
    }
    fn held(&self) -> u64 {
        self.inner.held()
    }
}

impl LoadedModel for Automaton {
    fn dim(&self) -> usize {
        self.variables.len()
    }

    fn state_names(&self) -> Vec<String> {
        self.variables.clone()
    }

    fn output_names(&self) -> Vec<String> {
        self.outputs.clone()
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
        let (mode0, y0) = (self.mode0(t0), &self.init);
        let trace = if self.outputs.is_empty() {
            registry::run_erased_streaming(self, mode0, t0, y0, t_end, options, stream)?
        } else {
            let mut with = WithOutputs {
                automaton: self,
                names: self.mode_names(),
                mode: self.initial,
                row: vec![0.0; self.variables.len() + self.outputs.len()],
                inner: stream,
            };
            let mut trace = registry::run_erased_streaming(self, mode0, t0, y0, t_end, options, &mut with)?;
            trace.trajectory = self.with_outputs(&trace);
            trace
        };
        Ok(ModelRun {
            report: super::report::report(self, &trace),
            trace,
        })
    }
}
