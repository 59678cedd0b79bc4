//! The FMI 2.0 and 3.0 Model Exchange C functions, declared from the
//! standard's headers (`fmi2FunctionTypes.h`, `fmi3FunctionTypes.h`) and
//! looked up in the FMU's shared library. A function the import needs and
//! the library lacks is an error when the FMU is loaded, naming it; the
//! optional ones (`GetDirectionalDerivative`) are `None`.

#![allow(non_camel_case_types, non_snake_case)]

use crate::description::Version;
use crate::FmuError;
use std::ffi::{c_char, c_int, c_void};

/// `fmi2Component`, `fmi3Instance`.
pub type Handle = *mut c_void;
/// A status: `OK` 0, `Warning` 1, `Discard` 2, `Error` 3, `Fatal` 4
/// (FMI 2 also `Pending` 5).
pub type Status = c_int;

/// `fmi2CallbackLogger`. Variadic in the standard; declared here without
/// the variadic tail (a Rust function cannot be C-variadic on stable): the
/// caller passes the format arguments in registers and on its own stack,
/// which a callee that does not read them leaves alone on every supported
/// ABI — the same as FMPy's ctypes logger.
pub type Fmi2Logger = unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct Fmi2Callbacks {
    /// `logger`.
    pub logger: Option<Fmi2Logger>,
    /// `allocateMemory` (`calloc`).
    pub allocate: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// `freeMemory` (`free`).
    pub free: Option<unsafe extern "C" fn(*mut c_void)>,
    /// `stepFinished` (Co-Simulation only).
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    /// `componentEnvironment`: handed back to the logger.
    pub environment: *mut c_void,
}

/// `fmi2EventInfo`.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy)]
pub struct Fmi2EventInfo {
    /// `newDiscreteStatesNeeded`.
    pub new_discrete_states_needed: c_int,
    /// `terminateSimulation`.
    pub terminate_simulation: c_int,
    /// `nominalsOfContinuousStatesChanged`.
    pub nominals_changed: c_int,
    /// `valuesOfContinuousStatesChanged`.
    pub values_changed: c_int,
    /// `nextEventTimeDefined`.
    pub next_event_time_defined: c_int,
    /// `nextEventTime`.
    pub next_event_time: f64,
}

/// `fmi3LogMessageCallback`.
pub type Fmi3Logger = unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char);

macro_rules! functions {
    ($table:ident, { $($field:ident : $name:literal => fn($($arg:ty),*) $(-> $ret:ty)?;)* } optional { $($ofield:ident : $oname:literal => fn($($oarg:ty),*) $(-> $oret:ty)?;)* }) => {
        /// The functions of one FMI version, looked up in the library.
        #[derive(Clone, Copy)]
        pub struct $table {
            $(
                #[doc = concat!("`", $name, "`.")]
                pub $field: unsafe extern "C" fn($($arg),*) $(-> $ret)?,
            )*
            $(
                #[doc = concat!("`", $oname, "`, if the library has it.")]
                pub $ofield: Option<unsafe extern "C" fn($($oarg),*) $(-> $oret)?>,
            )*
        }

        impl $table {
            /// Looks every function up in `library`.
            ///
            /// # Safety
            /// The library must be an FMU binary of this FMI version: the
            /// symbols are taken to have the standard's signatures.
            pub unsafe fn load(library: &libloading::Library) -> Result<Self, FmuError> {
                Ok($table {
                    $(
                        $field: *library
                            .get::<unsafe extern "C" fn($($arg),*) $(-> $ret)?>(concat!($name, "\0").as_bytes())
                            .map_err(|_| FmuError::MissingFunction($name.to_string()))?,
                    )*
                    $(
                        $ofield: library
                            .get::<unsafe extern "C" fn($($oarg),*) $(-> $oret)?>(concat!($oname, "\0").as_bytes())
                            .ok()
                            .map(|f| *f),
                    )*
                })
            }
        }
    };
}

functions!(Fmi2, {
    instantiate: "fmi2Instantiate" => fn(*const c_char, c_int, *const c_char, *const c_char, *const Fmi2Callbacks, c_int, c_int) -> Handle;
    free_instance: "fmi2FreeInstance" => fn(Handle);
    setup_experiment: "fmi2SetupExperiment" => fn(Handle, c_int, f64, f64, c_int, f64) -> Status;
    enter_initialization_mode: "fmi2EnterInitializationMode" => fn(Handle) -> Status;
    exit_initialization_mode: "fmi2ExitInitializationMode" => fn(Handle) -> Status;
    terminate: "fmi2Terminate" => fn(Handle) -> Status;
    get_real: "fmi2GetReal" => fn(Handle, *const u32, usize, *mut f64) -> Status;
    get_integer: "fmi2GetInteger" => fn(Handle, *const u32, usize, *mut c_int) -> Status;
    get_boolean: "fmi2GetBoolean" => fn(Handle, *const u32, usize, *mut c_int) -> Status;
    set_real: "fmi2SetReal" => fn(Handle, *const u32, usize, *const f64) -> Status;
    set_integer: "fmi2SetInteger" => fn(Handle, *const u32, usize, *const c_int) -> Status;
    set_boolean: "fmi2SetBoolean" => fn(Handle, *const u32, usize, *const c_int) -> Status;
    enter_event_mode: "fmi2EnterEventMode" => fn(Handle) -> Status;
    new_discrete_states: "fmi2NewDiscreteStates" => fn(Handle, *mut Fmi2EventInfo) -> Status;
    enter_continuous_time_mode: "fmi2EnterContinuousTimeMode" => fn(Handle) -> Status;
    completed_integrator_step: "fmi2CompletedIntegratorStep" => fn(Handle, c_int, *mut c_int, *mut c_int) -> Status;
    set_time: "fmi2SetTime" => fn(Handle, f64) -> Status;
    set_continuous_states: "fmi2SetContinuousStates" => fn(Handle, *const f64, usize) -> Status;
    get_derivatives: "fmi2GetDerivatives" => fn(Handle, *mut f64, usize) -> Status;
    get_event_indicators: "fmi2GetEventIndicators" => fn(Handle, *mut f64, usize) -> Status;
    get_continuous_states: "fmi2GetContinuousStates" => fn(Handle, *mut f64, usize) -> Status;
    get_nominals: "fmi2GetNominalsOfContinuousStates" => fn(Handle, *mut f64, usize) -> Status;
} optional {
    get_directional_derivative: "fmi2GetDirectionalDerivative" => fn(Handle, *const u32, usize, *const u32, usize, *const f64, *mut f64) -> Status;
});

functions!(Fmi3, {
    instantiate: "fmi3InstantiateModelExchange" => fn(*const c_char, *const c_char, *const c_char, bool, bool, *mut c_void, Option<Fmi3Logger>) -> Handle;
    free_instance: "fmi3FreeInstance" => fn(Handle);
    enter_initialization_mode: "fmi3EnterInitializationMode" => fn(Handle, bool, f64, f64, bool, f64) -> Status;
    exit_initialization_mode: "fmi3ExitInitializationMode" => fn(Handle) -> Status;
    terminate: "fmi3Terminate" => fn(Handle) -> Status;
    get_float64: "fmi3GetFloat64" => fn(Handle, *const u32, usize, *mut f64, usize) -> Status;
    get_int32: "fmi3GetInt32" => fn(Handle, *const u32, usize, *mut i32, usize) -> Status;
    get_boolean: "fmi3GetBoolean" => fn(Handle, *const u32, usize, *mut bool, usize) -> Status;
    set_float64: "fmi3SetFloat64" => fn(Handle, *const u32, usize, *const f64, usize) -> Status;
    set_int32: "fmi3SetInt32" => fn(Handle, *const u32, usize, *const i32, usize) -> Status;
    set_boolean: "fmi3SetBoolean" => fn(Handle, *const u32, usize, *const bool, usize) -> Status;
    enter_event_mode: "fmi3EnterEventMode" => fn(Handle) -> Status;
    update_discrete_states: "fmi3UpdateDiscreteStates" => fn(Handle, *mut bool, *mut bool, *mut bool, *mut bool, *mut bool, *mut f64) -> Status;
    enter_continuous_time_mode: "fmi3EnterContinuousTimeMode" => fn(Handle) -> Status;
    completed_integrator_step: "fmi3CompletedIntegratorStep" => fn(Handle, bool, *mut bool, *mut bool) -> Status;
    set_time: "fmi3SetTime" => fn(Handle, f64) -> Status;
    set_continuous_states: "fmi3SetContinuousStates" => fn(Handle, *const f64, usize) -> Status;
    get_derivatives: "fmi3GetContinuousStateDerivatives" => fn(Handle, *mut f64, usize) -> Status;
    get_event_indicators: "fmi3GetEventIndicators" => fn(Handle, *mut f64, usize) -> Status;
    get_continuous_states: "fmi3GetContinuousStates" => fn(Handle, *mut f64, usize) -> Status;
    get_nominals: "fmi3GetNominalsOfContinuousStates" => fn(Handle, *mut f64, usize) -> Status;
} optional {
    get_directional_derivative: "fmi3GetDirectionalDerivative" => fn(Handle, *const u32, usize, *const u32, usize, *const f64, usize, *mut f64, usize) -> Status;
    get_number_of_event_indicators: "fmi3GetNumberOfEventIndicators" => fn(Handle, *mut usize) -> Status;
});

/// The functions of the FMU's version.
#[derive(Clone, Copy)]
pub enum Api {
    /// FMI 2.0.
    Fmi2(Fmi2),
    /// FMI 3.0.
    Fmi3(Fmi3),
}

impl Api {
    /// Looks the functions of `version` up in `library`.
    ///
    /// # Safety
    /// As [`Fmi2::load`].
    pub unsafe fn load(library: &libloading::Library, version: Version) -> Result<Self, FmuError> {
        Ok(match version {
            Version::Fmi2 => Api::Fmi2(Fmi2::load(library)?),
            Version::Fmi3 => Api::Fmi3(Fmi3::load(library)?),
        })
    }
}
