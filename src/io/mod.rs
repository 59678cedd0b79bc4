//! Files in and out: scenario files, run reports, figures and the Fig. 4
//! command. The command-line binary (`main.rs`) is a thin layer over this.

pub mod fig4;
pub mod figures;
pub mod report;
pub mod scenario;
