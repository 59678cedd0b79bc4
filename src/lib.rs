//! # hybridsim-cli
//!
//! The `hybridsim` command's library half: [`registry`], every built-in
//! model of the workspace — the generic ones of `hybridsim-models` and the
//! 1999 paper's supervisor of `hybridsim-hlm1999` — as one table, which
//! the command, the Python package, the tests and the benches load
//! scenarios with. The command itself (`src/main.rs`: argument parsing,
//! signals, exit codes) is a thin layer over `hybridsim-io`.

#![deny(missing_docs)]

use hybridsim_io::registry::Registry;
use std::sync::OnceLock;

/// Every built-in model: `hybridsim-models`', `hybridsim-hlm1999`'s, then
/// `hybridsim-fmi`'s (`"model": "fmu"`).
pub fn registry() -> &'static Registry {
    static REGISTRY: OnceLock<Registry> = OnceLock::new();
    REGISTRY.get_or_init(|| {
        Registry::new()
            .with(hybridsim_models::MODELS)
            .with(hybridsim_hlm1999::MODELS)
            .with(hybridsim_fmi::MODELS)
    })
}

/// The guide to adding a model, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../book/src/adding-a-model.md")]
pub struct AddingAModelDoctests;
