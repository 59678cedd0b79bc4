//! One instance of an FMU, in FMI 2.0 or 3.0: its calls as safe methods
//! that return a [`CallError`] naming the function and its status when the
//! FMU does not answer `OK` (or `Warning`).

use crate::binding::{Api, Fmi2Callbacks, Fmi2EventInfo, Handle, Status};
use crate::description::{Description, VarType};
use crate::FmuError;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::sync::{Arc, Mutex};

/// A call that the FMU answered with `Discard`, `Error` or `Fatal`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{function} returned {}{}", status_name(*status), log_tail(log))]
pub struct CallError {
    /// The C function.
    pub function: &'static str,
    /// Its status.
    pub status: Status,
    /// What the FMU logged at `Warning` or worse before, latest last.
    pub log: Vec<String>,
}

fn status_name(status: Status) -> &'static str {
    match status {
        0 => "OK",
        1 => "Warning",
        2 => "Discard",
        3 => "Error",
        4 => "Fatal",
        5 => "Pending",
        _ => "an unknown status",
    }
}

fn log_tail(log: &[String]) -> String {
    match log.last() {
        Some(last) => format!(" (the FMU logged: {last})"),
        None => String::new(),
    }
}

/// What the FMU logged, through the callbacks' environment pointer.
#[derive(Debug, Default)]
struct Log {
    messages: Mutex<Vec<String>>,
}

impl Log {
    fn push(&self, status: Status, category: *const c_char, message: *const c_char) {
        if status < 1 {
            return;
        }
        // SAFETY: the FMU hands NUL-terminated strings or null.
        let text = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
            }
        };
        if let Ok(mut m) = self.messages.lock() {
            if m.len() >= 16 {
                m.remove(0);
            }
            m.push(format!(
                "[{}] {}: {}",
                status_name(status),
                text(category),
                text(message)
            ));
        }
    }
}

unsafe extern "C" fn log_fmi2(
    env: *mut c_void,
    _instance: *const c_char,
    status: Status,
    category: *const c_char,
    message: *const c_char,
) {
    if let Some(log) = unsafe { (env as *const Log).as_ref() } {
        log.push(status, category, message);
    }
}

unsafe extern "C" fn log_fmi3(env: *mut c_void, status: Status, category: *const c_char, message: *const c_char) {
    if let Some(log) = unsafe { (env as *const Log).as_ref() } {
        log.push(status, category, message);
    }
}

/// What an event iteration found, OR-ed over its iterations where the
/// standard asks for it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EventResult {
    /// `terminateSimulation`.
    pub terminate: bool,
    /// `valuesOfContinuousStatesChanged`, over all iterations.
    pub values_changed: bool,
    /// `nominalsOfContinuousStatesChanged`, over all iterations.
    pub nominals_changed: bool,
    /// `nextEventTime`, if defined by the last iteration.
    pub next_event_time: Option<f64>,
    /// `NewDiscreteStates` / `UpdateDiscreteStates` calls made.
    pub iterations: u32,
}

/// A live FMU instance.
pub struct Instance {
    api: Api,
    handle: Handle,
    log: Box<Log>,
    // Kept alive while the instance is: the FMI 2 callbacks and the strings
    // handed to instantiate.
    _callbacks: Box<Fmi2Callbacks>,
    _library: Arc<libloading::Library>,
}

// SAFETY: an FMU instance may be called from any thread, one call at a time
// (the standard's rule); the model holds it behind a Mutex.
unsafe impl Send for Instance {}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance").finish_non_exhaustive()
    }
}

impl Instance {
    /// Instantiates the FMU for Model Exchange.
    pub fn new(
        library: Arc<libloading::Library>,
        api: Api,
        description: &Description,
        resources: &std::path::Path,
    ) -> Result<Self, FmuError> {
        let log = Box::<Log>::default();
        let env = &*log as *const Log as *mut c_void;
        let callbacks = Box::new(Fmi2Callbacks {
            logger: Some(log_fmi2),
            allocate: Some(libc::calloc),
            free: Some(libc::free),
            step_finished: None,
            environment: env,
        });
        let cstr = |s: &str| CString::new(s).map_err(|_| FmuError::Description(format!("`{s}` holds a NUL byte")));
        let name = cstr("hybridsim")?;
        let token = cstr(&description.token)?;
        let handle = match api {
            Api::Fmi2(f) => {
                let uri = cstr(&file_uri(resources))?;
                // SAFETY: the arguments are valid for the call's duration;
                // the callbacks outlive the instance.
                unsafe { (f.instantiate)(name.as_ptr(), 0, token.as_ptr(), uri.as_ptr(), &*callbacks, 0, 0) }
            }
            Api::Fmi3(f) => {
                let mut path = resources.display().to_string();
                if !path.ends_with('/') {
                    path.push('/');
                }
                let path = cstr(&path)?;
                // SAFETY: as above; `env` outlives the instance.
                unsafe {
                    (f.instantiate)(
                        name.as_ptr(),
                        token.as_ptr(),
                        path.as_ptr(),
                        false,
                        false,
                        env,
                        Some(log_fmi3),
                    )
                }
            }
        };
        if handle.is_null() {
            let last = log.messages.lock().ok().and_then(|m| m.last().cloned());
            return Err(FmuError::Instantiate(last.unwrap_or_default()));
        }
        Ok(Instance {
            api,
            handle,
            log,
            _callbacks: callbacks,
            _library: library,
        })
    }

    fn check(&self, function: &'static str, status: Status) -> Result<(), CallError> {
        if status <= 1 {
            return Ok(());
        }
        let log = self.log.messages.lock().map(|m| m.clone()).unwrap_or_default();
        Err(CallError { function, status, log })
    }

    /// The setup before initialization (FMI 2 `SetupExperiment`) and the
    /// entry into and exit from initialization mode, with the tolerance and
    /// the time span.
    pub fn enter_initialization(&mut self, rtol: f64, t0: f64, t_end: f64) -> Result<(), CallError> {
        // SAFETY (every call below): a live handle of this API's version.
        match self.api {
            Api::Fmi2(f) => {
                let s = unsafe { (f.setup_experiment)(self.handle, 1, rtol, t0, 1, t_end) };
                self.check("fmi2SetupExperiment", s)?;
                let s = unsafe { (f.enter_initialization_mode)(self.handle) };
                self.check("fmi2EnterInitializationMode", s)
            }
            Api::Fmi3(f) => {
                let s = unsafe { (f.enter_initialization_mode)(self.handle, true, rtol, t0, true, t_end) };
                self.check("fmi3EnterInitializationMode", s)
            }
        }
    }

    /// `ExitInitializationMode`: the instance is then in event mode.
    pub fn exit_initialization(&mut self) -> Result<(), CallError> {
        match self.api {
            Api::Fmi2(f) => {
                let s = unsafe { (f.exit_initialization_mode)(self.handle) };
                self.check("fmi2ExitInitializationMode", s)
            }
            Api::Fmi3(f) => {
                let s = unsafe { (f.exit_initialization_mode)(self.handle) };
                self.check("fmi3ExitInitializationMode", s)
            }
        }
    }

    /// Sets one variable of type `ty` (booleans from 0/1, integers
    /// rounded).
    pub fn set(&mut self, vr: u32, ty: VarType, value: f64) -> Result<(), CallError> {
        let vrs = [vr];
        match (self.api, ty) {
            (Api::Fmi2(f), VarType::Real) => {
                let s = unsafe { (f.set_real)(self.handle, vrs.as_ptr(), 1, &value) };
                self.check("fmi2SetReal", s)
            }
            (Api::Fmi2(f), VarType::Integer) => {
                let v = value as c_int;
                let s = unsafe { (f.set_integer)(self.handle, vrs.as_ptr(), 1, &v) };
                self.check("fmi2SetInteger", s)
            }
            (Api::Fmi2(f), _) => {
                let v = c_int::from(value != 0.0);
                let s = unsafe { (f.set_boolean)(self.handle, vrs.as_ptr(), 1, &v) };
                self.check("fmi2SetBoolean", s)
            }
            (Api::Fmi3(f), VarType::Real) => {
                let s = unsafe { (f.set_float64)(self.handle, vrs.as_ptr(), 1, &value, 1) };
                self.check("fmi3SetFloat64", s)
            }
            (Api::Fmi3(f), VarType::Integer) => {
                let v = value as i32;
                let s = unsafe { (f.set_int32)(self.handle, vrs.as_ptr(), 1, &v, 1) };
                self.check("fmi3SetInt32", s)
            }
            (Api::Fmi3(f), _) => {
                let v = value != 0.0;
                let s = unsafe { (f.set_boolean)(self.handle, vrs.as_ptr(), 1, &v, 1) };
                self.check("fmi3SetBoolean", s)
            }
        }
    }

    /// Reads the Real/Float64 variables `vrs` into `out`.
    pub fn get_reals(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), CallError> {
        if vrs.is_empty() {
            return Ok(());
        }
        match self.api {
            Api::Fmi2(f) => {
                let s = unsafe { (f.get_real)(self.handle, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
                self.check("fmi2GetReal", s)
            }
            Api::Fmi3(f) => {
                let s = unsafe { (f.get_float64)(self.handle, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), out.len()) };
                self.check("fmi3GetFloat64", s)
            }
        }
    }

    /// Reads one variable of type `ty` as a number.
    pub fn get(&mut self, vr: u32, ty: VarType) -> Result<f64, CallError> {
        let vrs = [vr];
        match (self.api, ty) {
            (_, VarType::Real) => {
                let mut v = [0.0];
                self.get_reals(&vrs, &mut v)?;
                Ok(v[0])
            }
            (Api::Fmi2(f), VarType::Integer) => {
                let mut v: c_int = 0;
                let s = unsafe { (f.get_integer)(self.handle, vrs.as_ptr(), 1, &mut v) };
                self.check("fmi2GetInteger", s).map(|()| f64::from(v))
            }
            (Api::Fmi2(f), _) => {
                let mut v: c_int = 0;
                let s = unsafe { (f.get_boolean)(self.handle, vrs.as_ptr(), 1, &mut v) };
                self.check("fmi2GetBoolean", s).map(|()| f64::from(u8::from(v != 0)))
            }
            (Api::Fmi3(f), VarType::Integer) => {
                let mut v: i32 = 0;
                let s = unsafe { (f.get_int32)(self.handle, vrs.as_ptr(), 1, &mut v, 1) };
                self.check("fmi3GetInt32", s).map(|()| f64::from(v))
            }
            (Api::Fmi3(f), _) => {
                let mut v = false;
                let s = unsafe { (f.get_boolean)(self.handle, vrs.as_ptr(), 1, &mut v, 1) };
                self.check("fmi3GetBoolean", s).map(|()| f64::from(u8::from(v)))
            }
        }
    }

    /// `EnterEventMode`.
    pub fn enter_event_mode(&mut self) -> Result<(), CallError> {
        match self.api {
            Api::Fmi2(f) => {
                let s = unsafe { (f.enter_event_mode)(self.handle) };
                self.check("fmi2EnterEventMode", s)
            }
            Api::Fmi3(f) => {
                let s = unsafe { (f.enter_event_mode)(self.handle) };
                self.check("fmi3EnterEventMode", s)
            }
        }
    }

    /// The event iteration: `NewDiscreteStates` (FMI 2) or
    /// `UpdateDiscreteStates` (FMI 3) until no new discrete states are
    /// needed, the FMU asks to terminate, or `max_iterations` calls.
    pub fn event_iteration(&mut self, max_iterations: u32) -> Result<EventResult, EventIterationError> {
        let mut result = EventResult::default();
        loop {
            result.iterations += 1;
            let (needed, terminate, nominals, values, next) = match self.api {
                Api::Fmi2(f) => {
                    let mut info = Fmi2EventInfo::default();
                    let s = unsafe { (f.new_discrete_states)(self.handle, &mut info) };
                    self.check("fmi2NewDiscreteStates", s)?;
                    (
                        info.new_discrete_states_needed != 0,
                        info.terminate_simulation != 0,
                        info.nominals_changed != 0,
                        info.values_changed != 0,
                        (info.next_event_time_defined != 0).then_some(info.next_event_time),
                    )
                }
                Api::Fmi3(f) => {
                    let (mut needed, mut terminate, mut nominals, mut values, mut defined) =
                        (false, false, false, false, false);
                    let mut next = 0.0;
                    let s = unsafe {
                        (f.update_discrete_states)(
                            self.handle,
                            &mut needed,
                            &mut terminate,
                            &mut nominals,
                            &mut values,
                            &mut defined,
                            &mut next,
                        )
                    };
                    self.check("fmi3UpdateDiscreteStates", s)?;
                    (needed, terminate, nominals, values, defined.then_some(next))
                }
            };
            // The changes of one event are OR-ed over its iterations
            // (modelica/fmi-standard #333).
            result.values_changed |= values;
            result.nominals_changed |= nominals;
            result.next_event_time = next;
            if terminate {
                result.terminate = true;
                return Ok(result);
            }
            if !needed {
                return Ok(result);
            }
            if result.iterations >= max_iterations {
                return Err(EventIterationError::Diverges(result.iterations));
            }
        }
    }

    /// `EnterContinuousTimeMode`.
    pub fn enter_continuous_time_mode(&mut self) -> Result<(), CallError> {
        match self.api {
            Api::Fmi2(f) => {
                let s = unsafe { (f.enter_continuous_time_mode)(self.handle) };
                self.check("fmi2EnterContinuousTimeMode", s)
            }
            Api::Fmi3(f) => {
                let s = unsafe { (f.enter_continuous_time_mode)(self.handle) };
                self.check("fmi3EnterContinuousTimeMode", s)
            }
        }
    }

    /// `CompletedIntegratorStep`: whether the FMU asks for an event and
    /// whether it asks to terminate.
    pub fn completed_integrator_step(&mut self) -> Result<(bool, bool), CallError> {
        match self.api {
            Api::Fmi2(f) => {
                let (mut enter, mut stop): (c_int, c_int) = (0, 0);
                let s = unsafe { (f.completed_integrator_step)(self.handle, 1, &mut enter, &mut stop) };
                self.check("fmi2CompletedIntegratorStep", s)
                    .map(|()| (enter != 0, stop != 0))
            }
            Api::Fmi3(f) => {
                let (mut enter, mut stop) = (false, false);
                let s = unsafe { (f.completed_integrator_step)(self.handle, true, &mut enter, &mut stop) };
                self.check("fmi3CompletedIntegratorStep", s).map(|()| (enter, stop))
            }
        }
    }

    /// `SetTime` and `SetContinuousStates`.
    pub fn set_point(&mut self, t: f64, y: &[f64]) -> Result<(), CallError> {
        match self.api {
            Api::Fmi2(f) => {
                let s = unsafe { (f.set_time)(self.handle, t) };
                self.check("fmi2SetTime", s)?;
                if !y.is_empty() {
                    let s = unsafe { (f.set_continuous_states)(self.handle, y.as_ptr(), y.len()) };
                    self.check("fmi2SetContinuousStates", s)?;
                }
                Ok(())
            }
            Api::Fmi3(f) => {
                let s = unsafe { (f.set_time)(self.handle, t) };
                self.check("fmi3SetTime", s)?;
                if !y.is_empty() {
                    let s = unsafe { (f.set_continuous_states)(self.handle, y.as_ptr(), y.len()) };
                    self.check("fmi3SetContinuousStates", s)?;
                }
                Ok(())
            }
        }
    }

    /// The derivatives of the continuous states.
    pub fn derivatives(&mut self, dy: &mut [f64]) -> Result<(), CallError> {
        if dy.is_empty() {
            return Ok(());
        }
        match self.api {
            Api::Fmi2(f) => {
                let s = unsafe { (f.get_derivatives)(self.handle, dy.as_mut_ptr(), dy.len()) };
                self.check("fmi2GetDerivatives", s)
            }
            Api::Fmi3(f) => {
                let s = unsafe { (f.get_derivatives)(self.handle, dy.as_mut_ptr(), dy.len()) };
                self.check("fmi3GetContinuousStateDerivatives", s)
            }
        }
    }

    /// The event indicators.
    pub fn event_indicators(&mut self, z: &mut [f64]) -> Result<(), CallError> {
        if z.is_empty() {
            return Ok(());
        }
        match self.api {
            Api::Fmi2(f) => {
                let s = unsafe { (f.get_event_indicators)(self.handle, z.as_mut_ptr(), z.len()) };
                self.check("fmi2GetEventIndicators", s)
            }
            Api::Fmi3(f) => {
                let s = unsafe { (f.get_event_indicators)(self.handle, z.as_mut_ptr(), z.len()) };
                self.check("fmi3GetEventIndicators", s)
            }
        }
    }

    /// The continuous states.
    pub fn states(&mut self, y: &mut [f64]) -> Result<(), CallError> {
        if y.is_empty() {
            return Ok(());
        }
        match self.api {
            Api::Fmi2(f) => {
                let s = unsafe { (f.get_continuous_states)(self.handle, y.as_mut_ptr(), y.len()) };
                self.check("fmi2GetContinuousStates", s)
            }
            Api::Fmi3(f) => {
                let s = unsafe { (f.get_continuous_states)(self.handle, y.as_mut_ptr(), y.len()) };
                self.check("fmi3GetContinuousStates", s)
            }
        }
    }

    /// The nominal values of the continuous states.
    pub fn nominals(&mut self, out: &mut [f64]) -> Result<(), CallError> {
        if out.is_empty() {
            return Ok(());
        }
        match self.api {
            Api::Fmi2(f) => {
                let s = unsafe { (f.get_nominals)(self.handle, out.as_mut_ptr(), out.len()) };
                self.check("fmi2GetNominalsOfContinuousStates", s)
            }
            Api::Fmi3(f) => {
                let s = unsafe { (f.get_nominals)(self.handle, out.as_mut_ptr(), out.len()) };
                self.check("fmi3GetNominalsOfContinuousStates", s)
            }
        }
    }

    /// FMI 3's `GetNumberOfEventIndicators`, where the FMU has it (after
    /// initialization: an indicator array's size may depend on parameters).
    pub fn number_of_event_indicators(&mut self) -> Option<Result<usize, CallError>> {
        match self.api {
            Api::Fmi3(Fmi3 {
                get_number_of_event_indicators: Some(f),
                ..
            }) => {
                let mut n = 0usize;
                // SAFETY: a live handle; `n` outlives the call.
                let s = unsafe { f(self.handle, &mut n) };
                Some(self.check("fmi3GetNumberOfEventIndicators", s).map(|()| n))
            }
            _ => None,
        }
    }

    /// Whether the FMU has `GetDirectionalDerivative`.
    pub fn has_directional_derivative(&self) -> bool {
        match self.api {
            Api::Fmi2(f) => f.get_directional_derivative.is_some(),
            Api::Fmi3(f) => f.get_directional_derivative.is_some(),
        }
    }

    /// `∂(unknowns)/∂(knowns) · seed` into `out` (a column of the
    /// Jacobian when the seed is a unit vector).
    pub fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<(), CallError> {
        match self.api {
            Api::Fmi2(Fmi2 {
                get_directional_derivative: Some(g),
                ..
            }) => {
                let s = unsafe {
                    g(
                        self.handle,
                        unknowns.as_ptr(),
                        unknowns.len(),
                        knowns.as_ptr(),
                        knowns.len(),
                        seed.as_ptr(),
                        out.as_mut_ptr(),
                    )
                };
                self.check("fmi2GetDirectionalDerivative", s)
            }
            Api::Fmi3(Fmi3 {
                get_directional_derivative: Some(g),
                ..
            }) => {
                let s = unsafe {
                    g(
                        self.handle,
                        unknowns.as_ptr(),
                        unknowns.len(),
                        knowns.as_ptr(),
                        knowns.len(),
                        seed.as_ptr(),
                        seed.len(),
                        out.as_mut_ptr(),
                        out.len(),
                    )
                };
                self.check("fmi3GetDirectionalDerivative", s)
            }
            _ => Err(CallError {
                function: "GetDirectionalDerivative",
                status: 3,
                log: vec!["the FMU does not provide it".into()],
            }),
        }
    }

    /// `Terminate`.
    pub fn terminate(&mut self) -> Result<(), CallError> {
        match self.api {
            Api::Fmi2(f) => {
                let s = unsafe { (f.terminate)(self.handle) };
                self.check("fmi2Terminate", s)
            }
            Api::Fmi3(f) => {
                let s = unsafe { (f.terminate)(self.handle) };
                self.check("fmi3Terminate", s)
            }
        }
    }
}

use crate::binding::{Fmi2, Fmi3};

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: the handle is live and freed once.
        match self.api {
            Api::Fmi2(f) => unsafe { (f.free_instance)(self.handle) },
            Api::Fmi3(f) => unsafe { (f.free_instance)(self.handle) },
        }
    }
}

/// An event iteration that failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EventIterationError {
    /// A call failed.
    #[error(transparent)]
    Call(#[from] CallError),
    /// The FMU kept asking for new discrete states.
    #[error("the event iteration did not converge: the FMU still needed new discrete states after {0} calls")]
    Diverges(u32),
}

/// The `file:///` URI of `path`, percent-encoded, with a trailing slash
/// (FMI 2's `fmuResourceLocation`).
pub fn file_uri(path: &std::path::Path) -> String {
    let mut out = String::from("file://");
    for b in path.display().to_string().bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'/' | b'-' | b'_' | b'.' | b'~' => out.push(b as char),
            _ => out.push_str(&format!("%{b:02X}")),
        }
    }
    if !out.ends_with('/') {
        out.push('/');
    }
    out
}
