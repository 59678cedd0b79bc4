//! A thermostat with hysteresis: two modes with exponential flows and
//! closed-form switching times.

use hybridsim::model::{Cause, Guard, HybridModel, ModelError, Transition};
use hybridsim::simulator::Problem;
use hybridsim_io::registry::{self, FieldError, FieldErrors, LoadContext};
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The heater's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Heater {
    /// Heating: `T' = a (T_heater − T)`, off when `T ≥ high`.
    On,
    /// Cooling: `T' = −a (T − T_ambient)`, on when `T ≤ low`.
    Off,
}

/// State `y = (T)`. Requires `ambient < low < high < heater` and `rate > 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct Thermostat {
    /// Rate `a > 0` of both exponential flows.
    pub rate: f64,
    /// Temperature approached while off.
    pub ambient: f64,
    /// Temperature approached while on.
    pub heater: f64,
    /// Lower switching threshold.
    pub low: f64,
    /// Upper switching threshold.
    pub high: f64,
}

impl HybridModel for Thermostat {
    type Mode = Heater;

    fn dim(&self) -> usize {
        1
    }

    fn flow(&self, mode: &Heater, _t: f64, y: &[f64], dy: &mut [f64]) {
        let target = match mode {
            Heater::On => self.heater,
            Heater::Off => self.ambient,
        };
        dy[0] = self.rate * (target - y[0]);
    }

    fn guards(&self, mode: &Heater, guards: &mut Vec<Guard>) {
        guards.push(Guard::jump_set(match mode {
            Heater::On => "too_warm",
            Heater::Off => "too_cold",
        }));
    }

    fn eval_guards(&self, mode: &Heater, _t: f64, y: &[f64], g: &mut [f64]) {
        g[0] = match mode {
            Heater::On => y[0] - self.high,
            Heater::Off => self.low - y[0],
        };
    }

    fn jump(
        &self,
        mode: &Heater,
        _cause: Cause<'_>,
        _t: f64,
        _y: &mut [f64],
    ) -> Result<Transition<Heater>, ModelError> {
        Ok(Transition::to(match mode {
            Heater::On => Heater::Off,
            Heater::Off => Heater::On,
        }))
    }
}

impl Thermostat {
    /// Time for the flow of `mode` to take the temperature from `from` to
    /// `to`: `ln((target − from)/(target − to)) / a`.
    pub fn travel_time(&self, mode: Heater, from: f64, to: f64) -> f64 {
        let target = match mode {
            Heater::On => self.heater,
            Heater::Off => self.ambient,
        };
        ((target - from) / (target - to)).ln() / self.rate
    }

    /// Closed-form switching times from `(T0, mode0)` at `t = 0`, for `T0`
    /// strictly between the thresholds.
    pub fn switching_times(&self, t0_temp: f64, mode0: Heater, n: usize) -> Vec<f64> {
        let mut out = Vec::with_capacity(n);
        let (mut t, mut temp, mut mode) = (0.0, t0_temp, mode0);
        for _ in 0..n {
            let (to, next) = match mode {
                Heater::On => (self.high, Heater::Off),
                Heater::Off => (self.low, Heater::On),
            };
            t += self.travel_time(mode, temp, to);
            out.push(t);
            temp = to;
            mode = next;
        }
        out
    }
}

/// `"model": "thermostat"`: fields `rate`, `ambient`, `heater`, `low`,
/// `high`, `x0 = [T]`, `initial_mode` (`"on"` or `"off"`).
pub struct ThermostatEntry;

#[derive(Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Fields {
    rate: f64,
    ambient: f64,
    heater: f64,
    low: f64,
    high: f64,
    x0: Vec<f64>,
    initial_mode: Heater,
}

/// A thermostat with its initial state and mode.
#[derive(Debug, Clone, PartialEq)]
pub struct ThermostatSetup {
    /// The model.
    pub model: Thermostat,
    /// `[T]` at `t0`.
    pub x0: Vec<f64>,
    /// The mode at `t0`.
    pub mode0: Heater,
}

impl registry::TypedModel for ThermostatEntry {
    type Loaded = ThermostatSetup;

    fn name(&self) -> &'static str {
        "thermostat"
    }

    fn load_typed(&self, fields: Value, _ctx: &LoadContext) -> Result<ThermostatSetup, FieldErrors> {
        let f: Fields = registry::parse_fields(fields)?;
        registry::check_state(&f.x0, 1, "[temperature]")?;
        registry::check(
            f.rate.is_finite() && f.rate > 0.0,
            "rate",
            "a finite number > 0",
            f.rate,
        )?;
        let ordered = [f.ambient, f.low, f.high, f.heater].iter().all(|v| v.is_finite())
            && f.ambient < f.low
            && f.low < f.high
            && f.high < f.heater;
        if !ordered {
            return Err(FieldError::new(
                "low",
                format!(
                    "the temperatures must satisfy ambient < low < high < heater, found {} < {} < {} < {}",
                    f.ambient, f.low, f.high, f.heater
                ),
            )
            .into());
        }
        let model = Thermostat {
            rate: f.rate,
            ambient: f.ambient,
            heater: f.heater,
            low: f.low,
            high: f.high,
        };
        Ok(ThermostatSetup {
            model,
            x0: f.x0,
            mode0: f.initial_mode,
        })
    }
    fn fields_schema(&self) -> Option<Value> {
        Some(hybridsim_io::schema::fields_schema::<Fields>())
    }
}

impl registry::Setup for ThermostatSetup {
    type Model = Thermostat;

    fn model(&self) -> &Thermostat {
        &self.model
    }

    fn problem(&self, t0: f64, t_end: f64) -> Problem<Heater> {
        Problem::new(self.mode0, t0, &self.x0, t_end)
    }

    fn state_names(&self) -> Vec<String> {
        vec!["temperature".into()]
    }
}
