//! Files in and out: scenario files, run reports, figures and the Fig. 4
//! command. The command-line binary (`main.rs`) is a thin layer over this.

pub mod csv;
#[cfg(feature = "cli")]
pub mod fig4;
pub mod figures;
pub mod overrides;
#[cfg(feature = "cli")]
pub mod publish;
#[cfg(feature = "figures")]
pub mod render;
pub mod report;
pub mod scenario;
pub mod strict;
#[cfg(feature = "sweep")]
pub mod sweep;
