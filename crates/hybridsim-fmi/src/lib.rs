//! # hybridsim-fmi
//!
//! FMI 2.0 and 3.0 Model Exchange import: an FMU runs on hybridsim's
//! integrators with its event indicators as guards located exactly, its
//! time events hit exactly, and the standard's event iteration at every
//! event. In scenario files, `"model": "fmu"` ([`scenario::FmuFields`]):
//!
//! ```json
//! {"model": "fmu", "fmu": "BouncingBall.fmu", "t_end": 3,
//!  "parameters": {"e": 0.7}, "start": {"h": 1}}
//! ```
//!
//! Modules: [`archive`] (safe unpacking), [`description`]
//! (`modelDescription.xml`), [`binding`] (the C functions), [`instance`]
//! (one instance's calls), [`model`] (the FMU as a `HybridModel`),
//! [`scenario`] (the scenario entry and the run).
//!
//! Supported: scalar Real/Float64 continuous states; parameters and start
//! values of type Real/Float64, Integer/Int32 and Boolean; outputs of type
//! Real/Float64. Co-Simulation and Scheduled Execution FMUs, array
//! variables and clocks are refused or left out, with a message.

#![deny(missing_docs)]

pub mod archive;
pub mod binding;
pub mod description;
pub mod instance;
pub mod model;
pub mod scenario;

use hybridsim_io::registry::ScenarioModel;

/// The FMU entry, as scenario files name it (`"model": "fmu"`).
pub static MODELS: &[&dyn ScenarioModel] = &[&scenario::FmuEntry];

/// Why an FMU cannot be loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FmuError {
    /// The file cannot be read.
    #[error("cannot read the FMU: {0}")]
    Read(String),
    /// The file is not a zip archive.
    #[error("not an FMU (not a zip archive: {0})")]
    NotZip(String),
    /// An entry would escape the directory it is unpacked into.
    #[error("refused: {0}")]
    UnsafeEntry(String),
    /// No `modelDescription.xml` at the archive's top level.
    #[error("not an FMU: no modelDescription.xml in the archive")]
    NoDescription,
    /// `modelDescription.xml` cannot be used.
    #[error("modelDescription.xml: {0}")]
    Description(String),
    /// Neither FMI 2.0 nor 3.0.
    #[error("fmiVersion {0} is not supported (FMI 2.0 and 3.0 are)")]
    Version(String),
    /// A Co-Simulation (or Scheduled Execution) FMU without Model Exchange.
    #[error("the FMU is for Co-Simulation only; hybridsim imports Model Exchange FMUs (it integrates the FMU's equations itself)")]
    NotModelExchange,
    /// Something the import does not support.
    #[error("not supported: {0}")]
    Unsupported(String),
    /// No binary for this platform.
    #[error("no binary for this platform: {0}")]
    NoBinary(String),
    /// The binary lacks a function the import needs.
    #[error("the binary has no function {0}")]
    MissingFunction(String),
    /// Instantiation failed.
    #[error("the FMU could not be instantiated{}", if .0.is_empty() { String::new() } else { format!(" (it logged: {})", .0) })]
    Instantiate(String),
}
