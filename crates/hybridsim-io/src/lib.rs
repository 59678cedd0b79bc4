//! # hybridsim-io
//!
//! Scenarios in, results out, around the `hybridsim` engine: the
//! [`registry`] traits through which models meet scenario files, scenario
//! loading and validation ([`scenario`], [`strict`] JSON, [`overrides`] for
//! `--set`), run reports ([`report`], [`csv`]), charts as data
//! ([`figures`]) and their drawing ([`render`], feature `figures`),
//! all-or-none output directories ([`publish`], feature `publish`) and
//! sweeps ([`sweep`], feature `sweep`: the runner with shards, resume,
//! records and progress).
//!
//! Its operations fail with one [`Error`].
//!
//! It knows no model: a [`registry::Registry`] of the models a program
//! offers is handed to every load. Modules in dependency order:
//! `strict`, `overrides` → `registry`, `figures` → `scenario`, `schema` →
//! `error` → `csv`,
//! `publish` → `report` → `render`, `sweep`.

#![deny(missing_docs)]

pub use error::Error;

pub mod content;
pub mod csv;
pub mod error;
pub mod figures;
pub mod overrides;
#[cfg(feature = "publish")]
pub mod publish;
pub mod registry;
#[cfg(feature = "figures")]
pub mod render;
pub mod report;
pub mod scenario;
pub mod schema;
pub mod strict;
#[cfg(feature = "sweep")]
pub mod sweep;
