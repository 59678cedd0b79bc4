//! `"model": "linear-supervisor"`: the appendix's supervisor for linear
//! plants (fields in [`super::LinearFields`]), with its switch count, last
//! switch time and `|x(t_end)|` in the report.

use super::{LinearFields, LinearMode, LinearSupervisor};
use hybridsim::options::SimOptions;
use hybridsim::simulator::SetupError;
use hybridsim::sink::{Discard, Sink};
use hybridsim_io::registry::{self, FieldErrors, LoadContext, LoadedModel, ModelReport, ModelRun, ScenarioModel};
use serde::Serialize;
use serde_json::Value;

/// The registry entry.
pub struct LinearEntry;

/// The supervisor with its initial state and mode.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSetup {
    /// The model.
    pub model: LinearSupervisor,
    /// The initial state: plant, observers, `π`.
    pub y0: Vec<f64>,
    /// The initial mode.
    pub mode0: LinearMode,
}

impl ScenarioModel for LinearEntry {
    fn name(&self) -> &'static str {
        "linear-supervisor"
    }

    fn load(&self, fields: Value, _ctx: &LoadContext) -> Result<Box<dyn LoadedModel>, FieldErrors> {
        let f: LinearFields = registry::parse_fields(fields)?;
        let (model, y0, mode0) = f.validate()?;
        Ok(Box::new(LinearSetup { model, y0, mode0 }))
    }
}

/// The summary's additions.
#[derive(Serialize)]
struct Switches {
    switches: usize,
    last_switch_t: Option<f64>,
}

/// The additions to the summary's `final`.
#[derive(Serialize)]
struct Final {
    norm_x: f64,
}

impl LoadedModel for LinearSetup {
    fn dim(&self) -> usize {
        self.y0.len()
    }

    fn state_names(&self) -> Vec<String> {
        let n = self.model.n();
        let mut names: Vec<String> = (0..n).map(|i| format!("x{i}")).collect();
        for c in &self.model.candidates {
            names.extend((0..n).map(|i| format!("xhat_{}_{i}", c.name)));
        }
        names.extend(self.model.candidates.iter().map(|c| format!("pi_{}", c.name)));
        names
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
        let trace =
            registry::simulate_streaming(&self.model, self.mode0.clone(), t0, &self.y0, t_end, options, stream)?;
        let x = &trace.y_final[..self.model.n()];
        let report = ModelReport {
            fields: registry::to_fields(&Switches {
                switches: trace.events.len(),
                last_switch_t: trace.events.last().map(|e| e.t),
            }),
            final_fields: registry::to_fields(&Final {
                norm_x: x.iter().map(|v| v * v).sum::<f64>().sqrt(),
            }),
            ..Default::default()
        };
        Ok(ModelRun {
            trace: registry::erase_modes(trace),
            report,
        })
    }
}
