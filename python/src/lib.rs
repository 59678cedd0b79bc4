//! `hybridsim._hybridsim`: the extension module under the Python package
//! `hybridsim` (python/hybridsim/__init__.py wraps it).
//!
//! Scenarios come in as a path or as JSON text with `--set`-style overrides
//! (`(path, JSON value)` pairs); runs go out as NumPy arrays that take over
//! the Rust vectors (no copy) and the report's JSON document, which Python
//! parses once. The GIL is released while simulating.

use hybridsim::trace::{mode_at, Outcome, SampleKind, Stats, Stop, Trace, Trajectory};
use hybridsim_io::overrides::{parse_path, Override};
use hybridsim_io::registry::JsonMode;
use hybridsim_io::report::{build_without_figures, mode_label};
use hybridsim_io::{scenario, sweep};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

create_exception!(
    _hybridsim,
    ScenarioError,
    PyValueError,
    "A scenario or sweep that cannot run: the message names the file, the field and what was expected."
);

/// Sample kinds in the order of `kind_index` (and "other" after them).
const KINDS: [&str; 7] = ["start", "step", "grid", "refine", "pre_jump", "post_jump", "other"];

/// `k`'s index in [`KINDS`] (by name: the engine may add kinds).
fn kind_index(k: SampleKind) -> u8 {
    KINDS.iter().position(|&s| s == k.as_str()).unwrap_or(KINDS.len() - 1) as u8
}

/// `(path, JSON text)` pairs as overrides; a bad path or value names it.
fn overrides(pairs: Vec<(String, String)>) -> PyResult<Vec<Override>> {
    pairs
        .into_iter()
        .map(|(path, json)| {
            let steps = parse_path(&path).map_err(|m| ScenarioError::new_err(format!("override `{path}`: {m}")))?;
            let value: Value = serde_json::from_str(&json)
                .map_err(|e| ScenarioError::new_err(format!("override `{path}`: the value is not JSON: {e}")))?;
            Ok(Override { path, steps, value })
        })
        .collect()
}

/// Loads a scenario: `kind` "path" (a file) or "json" (text, reported as
/// `label` in messages).
/// With `strict`, the scenario's warnings are errors (as `--strict`).
fn load(kind: &str, source: &str, label: &str, overrides: &[Override], strict: bool) -> PyResult<scenario::Scenario> {
    let loaded = match kind {
        "path" => scenario::load_with(hybridsim_cli::registry(), Path::new(source), overrides),
        _ => scenario::parse_with(
            hybridsim_cli::registry(),
            Path::new(label),
            source.as_bytes(),
            overrides,
        ),
    };
    let loaded = loaded.and_then(|s| if strict { s.strict() } else { Ok(s) });
    loaded.map_err(|e| ScenarioError::new_err(e.to_string()))
}

/// One finished run, as arrays and the report's JSON document.
#[pyclass(module = "hybridsim._hybridsim", frozen)]
pub struct RunOutput {
    /// Sample times, shape (n,).
    #[pyo3(get)]
    t: Py<PyArray1<f64>>,
    /// Jump counters, shape (n,), int64.
    #[pyo3(get)]
    j: Py<PyArray1<i64>>,
    /// States, shape (n, dim) (n, number of kept components).
    #[pyo3(get)]
    y: Py<PyArray2<f64>>,
    /// Index into `kinds` per sample, uint8.
    #[pyo3(get)]
    kind_index: Py<PyArray1<u8>>,
    /// The sample kinds' names.
    #[pyo3(get)]
    kinds: Vec<&'static str>,
    /// Index into `modes` per sample, int64.
    #[pyo3(get)]
    mode_index: Py<PyArray1<i64>>,
    /// The modes' labels, in order of first appearance.
    #[pyo3(get)]
    modes: Vec<String>,
    /// The state components' names.
    #[pyo3(get)]
    state_names: Vec<String>,
    /// The report (`--json` of the command line), as JSON text.
    #[pyo3(get)]
    report_json: String,
    /// Every step's interpolant when `output.dense` was set.
    dense: Option<Trace<()>>,
}

#[pymethods]
impl RunOutput {
    /// `y(t)` (the right limit at a jump), or None outside the run or
    /// without `output.dense`.
    fn at<'py>(&self, py: Python<'py>, t: f64) -> Option<Bound<'py, PyArray1<f64>>> {
        self.dense.as_ref()?.at(t).map(|v| v.into_pyarray(py))
    }

    /// `y(t⁻)`, the left limit at a jump.
    fn at_left<'py>(&self, py: Python<'py>, t: f64) -> Option<Bound<'py, PyArray1<f64>>> {
        self.dense.as_ref()?.at_left(t).map(|v| v.into_pyarray(py))
    }

    /// Whether the run kept its interpolants (`output.dense`).
    #[getter]
    fn has_dense(&self) -> bool {
        self.dense.is_some()
    }
}

/// The interpolants of a run, in a trace of their own.
fn dense_only(dense: Vec<hybridsim::trace::DenseSegment>, t: f64) -> Trace<()> {
    Trace {
        trajectory: Trajectory::new(0),
        events: hybridsim::EventLog::default(),
        stats: Stats::default(),
        outcome: Outcome::Stop(Stop::Completed { t }),
        t_final: t,
        j_final: 0,
        y_final: Vec::new(),
        mode_final: (),
        dense,
        guards: Vec::new(),
    }
}

/// Runs a scenario (`kind` "path" or "json"); overrides are `(path, JSON)`
/// pairs. Bad input raises `ScenarioError`; a run that fails returns its
/// outcome in the report.
#[pyfunction]
#[pyo3(signature = (kind, source, label, overrides, strict=false))]
fn run(
    py: Python<'_>,
    kind: &str,
    source: &str,
    label: &str,
    overrides: Vec<(String, String)>,
    strict: bool,
) -> PyResult<RunOutput> {
    let ov = self::overrides(overrides)?;
    let s = load(kind, source, label, &ov, strict)?;
    let names = s.model.column_names();
    let dim_all = names.len();
    let columns = s.components.clone();
    // The simulation and the report, without the GIL.
    let built = py.detach(move || -> Result<_, String> {
        let mut run = s.run_without_figures().map_err(|e| e.to_string())?;
        let dense = std::mem::take(&mut run.trace.dense);
        let t_final = run.trace.t_final;
        let report = build_without_figures(&s, run);
        let json = serde_json::to_string(&report.summary).map_err(|e| e.to_string())?;
        Ok((report, json, (!dense.is_empty()).then(|| dense_only(dense, t_final))))
    });
    let (report, report_json, dense) = built.map_err(ScenarioError::new_err)?;
    let tr = report.trajectory;
    let n = tr.len();
    // Modes per sample, as indices into their labels.
    let events = &report.summary.events.events;
    let mode0 = events.first().map_or(&report.summary.final_point.mode, |e| e.from);
    let mut modes: Vec<String> = Vec::new();
    let mut mode_index = Vec::with_capacity(n);
    let mut current: Option<(u64, i64)> = None;
    for &j in &tr.j {
        let idx = match current {
            Some((cj, idx)) if cj == j => idx,
            _ => {
                let label = mode_label(mode_at::<JsonMode>(events, mode0, j));
                let idx = modes.iter().position(|m| *m == label).unwrap_or_else(|| {
                    modes.push(label);
                    modes.len() - 1
                }) as i64;
                current = Some((j, idx));
                idx
            }
        };
        mode_index.push(idx);
    }
    let (y, dim, state_names) = match columns {
        Some(cols) => {
            let mut y = Vec::with_capacity(n * cols.len());
            for k in 0..n {
                let row = tr.y_at(k);
                y.extend(cols.iter().map(|&i| row[i]));
            }
            let names = cols
                .iter()
                .map(|&i| names.get(i).cloned().unwrap_or_default())
                .collect();
            (y, cols.len(), names)
        }
        // `dim_all`, not the trajectory's: a run that kept no samples
        // (`output.in_memory: false`) has an empty one of dimension 0.
        None => (tr.y, dim_all, names),
    };
    let kind_index: Vec<u8> = tr.kind.iter().map(|&k| kind_index(k)).collect();
    let j: Vec<i64> = tr.j.iter().map(|&j| j as i64).collect();
    Ok(RunOutput {
        t: tr.t.into_pyarray(py).unbind(),
        j: j.into_pyarray(py).unbind(),
        y: y.into_pyarray(py).reshape([n, dim])?.unbind(),
        kind_index: kind_index.into_pyarray(py).unbind(),
        kinds: KINDS.to_vec(),
        mode_index: mode_index.into_pyarray(py).unbind(),
        modes,
        state_names,
        report_json,
        dense,
    })
}

/// Runs a scenario and returns the record a sweep keeps of it (the line of
/// `runs.jsonl`, with `run` 0 and `set` the overrides), as JSON text.
#[pyfunction]
#[pyo3(signature = (kind, source, label, overrides, strict=false))]
fn run_record(
    py: Python<'_>,
    kind: &str,
    source: &str,
    label: &str,
    overrides: Vec<(String, String)>,
    strict: bool,
) -> PyResult<String> {
    let ov = self::overrides(overrides)?;
    let s = load(kind, source, label, &ov, strict)?;
    let set = ov.into_iter().map(|o| (o.path, o.value)).collect();
    py.detach(move || {
        let run = s.run_without_figures().map_err(|e| e.to_string())?;
        let report = build_without_figures(&s, run);
        serde_json::to_string(&sweep::record(0, set, &report.summary)).map_err(|e| e.to_string())
    })
    .map_err(ScenarioError::new_err)
}

/// Runs a sweep document (the JSON of a sweep file; a `base` path is read
/// relative to `base_dir`) on `jobs` threads; returns the records in run
/// order as a JSON array.
#[pyfunction]
#[pyo3(signature = (doc, base_dir, jobs=None))]
fn run_sweep(py: Python<'_>, doc: &str, base_dir: &str, jobs: Option<usize>) -> PyResult<String> {
    let value: Value =
        serde_json::from_str(doc).map_err(|e| ScenarioError::new_err(format!("the sweep is not JSON: {e}")))?;
    let file: PathBuf = Path::new(base_dir).join("<sweep>");
    let plan =
        sweep::plan(hybridsim_cli::registry(), &file, value).map_err(|e| ScenarioError::new_err(e.to_string()))?;
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    // A record that cannot be serialized or a pool that cannot start is an
    // `OSError` (pyo3's mapping of `io::Error`).
    py.detach(move || -> std::io::Result<String> {
        let indices: Vec<usize> = (0..plan.len()).collect();
        let mut out = String::from("[");
        sweep::run(&plan, &indices, jobs, |rec| {
            if out.len() > 1 {
                out.push(',');
            }
            out.push_str(&serde_json::to_string(&rec).map_err(std::io::Error::other)?);
            Ok(())
        })?;
        out.push(']');
        Ok(out)
    })
    .map_err(PyErr::from)
}

/// The JSON Schema (draft 2020-12) of scenario files, as `hybridsim schema`
/// prints it.
#[pyfunction]
fn scenario_schema() -> String {
    hybridsim_io::schema::scenario_schema(hybridsim_cli::registry()).to_string()
}

/// The extension module.
#[pymodule]
fn _hybridsim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add_class::<RunOutput>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(run_record, m)?)?;
    m.add_function(wrap_pyfunction!(run_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_schema, m)?)?;
    Ok(())
}
