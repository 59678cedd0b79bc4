//! The integration tests, one module per file of this directory, built as
//! one test binary: one link and one copy of the engine's generic code for
//! all of them, instead of one per file (which made the release build of
//! the tests most of CI's time). `cargo test --release <module>::` runs one
//! file's tests.

#[macro_use]
mod common;

mod automaton;
mod automaton_language;
mod book_reference;
mod book_tables;
mod cli;
mod cli_streaming;
mod event_differential;
mod event_guarantees;
mod event_semantics;
mod events;
mod expressions;
mod fmu;
mod hardening;
mod json_documents;
mod linear;
mod long_horizon;
mod models;
mod output;
mod parking;
mod parking_box;
mod parking_control;
mod scenario_fuzz;
mod sinks;
mod stepper;
mod stepping;
mod stiff;
mod stiff_models;
mod sweep;
mod tableau;
mod tableau_dop853;
mod trace;
