//! `"model": "linear-supervisor"`: the appendix's supervisor for linear
//! plants (fields in [`super::LinearFields`]), with its switch count, last
//! switch time and `|x(t_end)|` in the report.

use super::{LinearFields, LinearMode, LinearSupervisor};
use hybridsim::simulator::Problem;
use hybridsim::trace::Trace;
use hybridsim_io::registry::{self, FieldErrors, LoadContext, ModelReport, RunRequest, TypedModel};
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

impl TypedModel for LinearEntry {
    type Loaded = LinearSetup;

    fn name(&self) -> &'static str {
        "linear-supervisor"
    }

    fn load_typed(&self, fields: Value, _ctx: &LoadContext) -> Result<LinearSetup, FieldErrors> {
        let f: LinearFields = registry::parse_fields(fields)?;
        let (model, y0, mode0) = f.validate()?;
        Ok(LinearSetup { model, y0, mode0 })
    }
    fn fields_schema(&self) -> Option<Value> {
        Some(hybridsim_io::schema::fields_schema::<LinearFields>())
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

impl registry::Setup for LinearSetup {
    type Model = LinearSupervisor;

    fn model(&self) -> &LinearSupervisor {
        &self.model
    }

    fn problem(&self, t0: f64, t_end: f64) -> Problem<LinearMode> {
        Problem::new(self.mode0.clone(), t0, &self.y0, t_end)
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

    fn report(&self, trace: &Trace<LinearMode>, _request: &RunRequest<'_>) -> ModelReport {
        let x = &trace.y_final[..self.model.n()];
        ModelReport {
            fields: registry::to_fields(&Switches {
                switches: trace.events.len(),
                last_switch_t: trace.events.last().map(|e| e.t),
            }),
            final_fields: registry::to_fields(&Final {
                norm_x: x.iter().map(|v| v * v).sum::<f64>().sqrt(),
            }),
            ..Default::default()
        }
    }
}
