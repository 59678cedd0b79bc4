//! A ball falling under gravity and bouncing with restitution `e`: the
//! classic Zeno system.

use hybridsim::model::{Cause, Guard, HybridModel, ModelError, Transition};
use hybridsim::simulator::Problem;
use hybridsim_io::registry::{self, FieldErrors, LoadContext};
use serde::Serialize;
use serde_json::Value;

/// State `y = (height, velocity)`; one mode; the jump set
/// `{height ≤ 0 and velocity ≤ 0}` written as `min(−height, −velocity) ≥ 0`;
/// the reset `velocity := −e·velocity`.
#[derive(Debug, Clone, PartialEq)]
pub struct BouncingBall {
    /// Gravitational acceleration `g > 0`.
    pub gravity: f64,
    /// Coefficient of restitution `e ∈ [0, 1)`.
    pub restitution: f64,
}

/// The ball's only mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BallMode {
    /// Free flight.
    Flight,
}

impl HybridModel for BouncingBall {
    type Mode = BallMode;

    fn dim(&self) -> usize {
        2
    }

    fn flow(&self, _mode: &BallMode, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[1];
        dy[1] = -self.gravity;
    }

    fn guards(&self, _mode: &BallMode, guards: &mut Vec<Guard>) {
        guards.push(Guard::jump_set("impact"));
    }

    fn eval_guards(&self, _mode: &BallMode, _t: f64, y: &[f64], g: &mut [f64]) {
        g[0] = (-y[0]).min(-y[1]);
    }

    fn jump(
        &self,
        mode: &BallMode,
        _cause: Cause<'_>,
        _t: f64,
        y: &mut [f64],
    ) -> Result<Transition<BallMode>, ModelError> {
        y[1] *= -self.restitution;
        Ok(Transition::to(*mode))
    }
}

impl BouncingBall {
    /// Closed-form impact times from height `h0 ≥ 0` and velocity `v0` at
    /// `t = 0`: `t_1 = (v0 + sqrt(v0² + 2 g h0)) / g`, then intervals
    /// `2 eᵏ |v_1| / g`.
    pub fn impact_times(&self, h0: f64, v0: f64, n: usize) -> Vec<f64> {
        let g = self.gravity;
        let v1 = (v0 * v0 + 2.0 * g * h0).sqrt();
        let mut t = (v0 + v1) / g;
        let mut speed = v1;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(t);
            speed *= self.restitution;
            t += 2.0 * speed / g;
        }
        out
    }

    /// Closed-form accumulation time of the impacts:
    /// `t_1 + 2 e |v_1| / (g (1 − e))`.
    pub fn accumulation_time(&self, h0: f64, v0: f64) -> f64 {
        let g = self.gravity;
        let e = self.restitution;
        let v1 = (v0 * v0 + 2.0 * g * h0).sqrt();
        (v0 + v1) / g + 2.0 * e * v1 / (g * (1.0 - e))
    }
}

/// `"model": "bouncing-ball"`: fields `gravity`, `restitution`,
/// `x0 = [height, velocity]`.
pub struct BouncingBallEntry;

#[derive(serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Fields {
    gravity: f64,
    restitution: f64,
    x0: Vec<f64>,
}

/// A ball with its initial state.
#[derive(Debug, Clone, PartialEq)]
pub struct BallSetup {
    /// The model.
    pub model: BouncingBall,
    /// `[height, velocity]` at `t0`.
    pub x0: Vec<f64>,
}

impl registry::TypedModel for BouncingBallEntry {
    type Loaded = BallSetup;

    fn name(&self) -> &'static str {
        "bouncing-ball"
    }

    fn load_typed(&self, fields: Value, _ctx: &LoadContext) -> Result<BallSetup, FieldErrors> {
        let f: Fields = registry::parse_fields(fields)?;
        registry::check_state(&f.x0, 2, "[height, velocity]")?;
        let g = f.gravity;
        registry::check(g.is_finite() && g > 0.0, "gravity", "a finite number > 0", g)?;
        let e = f.restitution;
        registry::check((0.0..1.0).contains(&e), "restitution", "a number in [0, 1)", e)?;
        let model = BouncingBall {
            gravity: g,
            restitution: e,
        };
        Ok(BallSetup { model, x0: f.x0 })
    }
    fn fields_schema(&self) -> Option<Value> {
        Some(hybridsim_io::schema::fields_schema::<Fields>())
    }
}

impl registry::Setup for BallSetup {
    type Model = BouncingBall;

    fn model(&self) -> &BouncingBall {
        &self.model
    }

    fn problem(&self, t0: f64, t_end: f64) -> Problem<BallMode> {
        Problem::new(BallMode::Flight, t0, &self.x0, t_end)
    }

    fn state_names(&self) -> Vec<String> {
        vec!["height".into(), "velocity".into()]
    }
}
