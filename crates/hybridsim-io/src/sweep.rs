//! Sweeps: one base scenario run many times with fields varied, in
//! parallel, with results that do not depend on the number of threads.
//!
//! A sweep file (JSON):
//!
//! ```json
//! {
//!   "base": "parking-exact.json",
//!   "vary": [
//!     {"path": "lambda", "values": [0.5, 1.0, 2.0]},
//!     {"path": "solver.rtol", "logspace": [-10, -6, 5]},
//!     {"path": "x0[0]", "linspace": [-2, 2, 9]},
//!     {"path": "x0", "uniform": [[-2, -2, -3], [2, 2, 3]], "n": 100}
//!   ],
//!   "combine": "product",
//!   "seed": 1
//! }
//! ```
//!
//! `base` is a scenario file (relative to the sweep file) or an inline
//! scenario object. Each `vary` entry gives a `path` (as for `--set`) and
//! one of `values` (a list), `linspace` `[a, b, n]`, `logspace` `[a, b, n]`
//! (`10^a` to `10^b`), or `uniform` `[low, high]` with `n` draws (numbers,
//! or arrays of numbers drawn per component) from the sweep's `seed`.
//! `combine` is `product` (every combination, the last entry fastest) or
//! `zip` (the k-th value of each, all of one length). `"keep":
//! {"trajectory": true}` also writes each run's trajectory CSV.

use crate::overrides::{self, Override, Step};
use crate::registry::Registry;
use crate::report::Summary;
use crate::scenario::{self, ScenarioError};
use serde::Serialize;
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};

pub use crate::error::SweepError;

/// A planned sweep: the base scenario document and every run's overrides.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Where the base document came from (errors and records name it).
    pub base_file: PathBuf,
    /// The base scenario as JSON.
    pub base: Value,
    /// The varied paths, in the file's order.
    pub paths: Vec<String>,
    /// Each varied path's steps, parsed once.
    steps: Vec<Vec<Step>>,
    /// For each run, the value of each varied path.
    pub runs: Vec<Vec<Value>>,
    /// `"keep": {"trajectory": true}`: each run's trajectory CSV is written
    /// into this directory as `run-<index>.csv` (set by the caller; the
    /// CLI uses `DIR/trajectories`). Default: no trajectory is kept.
    pub trajectories: Option<PathBuf>,
    /// Whether the sweep file asked for the trajectories.
    pub keep_trajectory: bool,
    /// The models the runs' scenarios may name.
    pub registry: Registry,
}

/// Reads and plans a sweep file whose scenarios name models of `registry`.
pub fn load(registry: &Registry, path: &Path) -> Result<Plan, SweepError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| SweepError {
        file: file.clone(),
        field: String::new(),
        message: format!("cannot read the file: {e}"),
    })?;
    let doc = crate::strict::parse(&bytes).map_err(|(field, message)| SweepError {
        file: file.clone(),
        field: field.unwrap_or_default(),
        message: format!("not valid JSON: {message}"),
    })?;
    plan(registry, path, doc)
}

/// Plans a sweep document; `path` names it and anchors a relative `base`.
pub fn plan(registry: &Registry, path: &Path, doc: Value) -> Result<Plan, SweepError> {
    let file = path.display().to_string();
    let fail = |field: &str, message: String| SweepError {
        file: file.clone(),
        field: field.to_string(),
        message,
    };
    let Value::Object(mut map) = doc else {
        return Err(fail("", "a sweep file is a JSON object".into()));
    };
    let (base_file, base) = match map.remove("base") {
        Some(Value::String(name)) => {
            let p = path.parent().unwrap_or(Path::new(".")).join(&name);
            let bytes = std::fs::read(&p).map_err(|e| fail("base", format!("cannot read {}: {e}", p.display())))?;
            let v = crate::strict::parse(&bytes)
                .map_err(|(_, m)| fail("base", format!("{} is not valid JSON: {m}", p.display())))?;
            (p, v)
        }
        Some(v @ Value::Object(_)) => (path.to_path_buf(), v),
        Some(_) => {
            return Err(fail(
                "base",
                "expected a scenario file name or an inline scenario object".into(),
            ))
        }
        None => return Err(fail("base", "missing: the scenario to vary".into())),
    };
    let seed = match map.remove("seed") {
        None => 0,
        Some(v) => v
            .as_u64()
            .ok_or_else(|| fail("seed", format!("expected a non-negative integer, found {v}")))?,
    };
    let zip = match map.remove("combine") {
        None => false,
        Some(Value::String(s)) if s == "product" => false,
        Some(Value::String(s)) if s == "zip" => true,
        Some(v) => return Err(fail("combine", format!("expected \"product\" or \"zip\", found {v}"))),
    };
    let Some(Value::Array(vary)) = map.remove("vary") else {
        return Err(fail("vary", "missing or not a list: the fields to vary".into()));
    };
    let keep_trajectory = match map.remove("keep") {
        None => false,
        Some(Value::Object(mut keep)) => {
            let t = match keep.remove("trajectory") {
                None => false,
                Some(Value::Bool(b)) => b,
                Some(v) => return Err(fail("keep.trajectory", format!("expected true or false, found {v}"))),
            };
            if let Some(k) = keep.keys().next() {
                return Err(fail(&format!("keep.{k}"), "unknown field; expected trajectory".into()));
            }
            t
        }
        Some(v) => {
            return Err(fail(
                "keep",
                format!("expected an object such as {{\"trajectory\": true}}, found {v}"),
            ))
        }
    };
    if let Some(k) = map.keys().next() {
        return Err(fail(
            k,
            "unknown field; expected base, vary, combine, seed, keep".into(),
        ));
    }
    let mut rng = SplitMix64(seed);
    let mut paths = Vec::new();
    let mut steps = Vec::new();
    let mut columns: Vec<Vec<Value>> = Vec::new();
    for (k, entry) in vary.into_iter().enumerate() {
        let at = |f: &str| format!("vary[{k}].{f}");
        let Value::Object(mut e) = entry else {
            return Err(fail(&format!("vary[{k}]"), "expected an object with a path".into()));
        };
        let path = match e.remove("path") {
            Some(Value::String(p)) => p,
            _ => return Err(fail(&at("path"), "missing or not a string".into())),
        };
        let path_steps = overrides::parse_path(&path).map_err(|m| fail(&at("path"), format!("`{path}`: {m}")))?;
        let n_of = |v: &Value, f: &str| -> Result<usize, SweepError> {
            match v.as_u64() {
                Some(n) if n >= 1 => Ok(n as usize),
                _ => Err(fail(&at(f), format!("expected a count of at least 1, found {v}"))),
            }
        };
        let values: Vec<Value> = if let Some(v) = e.remove("values") {
            match v {
                Value::Array(a) if !a.is_empty() => a,
                _ => return Err(fail(&at("values"), "expected a non-empty list".into())),
            }
        } else if let Some((v, log)) = e
            .remove("linspace")
            .map(|v| (v, false))
            .or_else(|| e.remove("logspace").map(|v| (v, true)))
        {
            let key = if log { "logspace" } else { "linspace" };
            let points = range(&v).map_err(|m| fail(&at(key), m))?;
            if log {
                points
                    .iter()
                    .map(|x| json!(10f64.powf(x.as_f64().unwrap_or(f64::NAN))))
                    .collect()
            } else {
                points
            }
        } else if let Some(v) = e.remove("uniform") {
            let n = n_of(e.get("n").unwrap_or(&Value::Null), "n")?;
            e.remove("n");
            uniform(&v, n, &mut rng).map_err(|m| fail(&at("uniform"), m))?
        } else {
            return Err(fail(
                &format!("vary[{k}]"),
                "expected one of values, linspace, logspace, uniform".into(),
            ));
        };
        if let Some(extra) = e.keys().next() {
            return Err(fail(&at(extra), "unknown field".into()));
        }
        paths.push(path);
        steps.push(path_steps);
        columns.push(values);
    }
    if columns.is_empty() {
        return Err(fail("vary", "is empty: nothing to sweep".into()));
    }
    let runs = if zip {
        let n = columns[0].len();
        if let Some(k) = columns.iter().position(|c| c.len() != n) {
            return Err(fail(
                &format!("vary[{k}]"),
                format!("has {} values; zip needs {n} like vary[0]", columns[k].len()),
            ));
        }
        (0..n).map(|i| columns.iter().map(|c| c[i].clone()).collect()).collect()
    } else {
        let total: usize = columns.iter().map(Vec::len).product();
        (0..total)
            .map(|mut i| {
                let mut row = vec![Value::Null; columns.len()];
                for (c, col) in columns.iter().enumerate().rev() {
                    row[c] = col[i % col.len()].clone();
                    i /= col.len();
                }
                row
            })
            .collect()
    };
    let plan = Plan {
        base_file,
        base,
        paths,
        steps,
        runs,
        trajectories: None,
        keep_trajectory,
        registry: registry.clone(),
    };
    // A path that does not fit the base (an index past an array, a field
    // of a number) or a field the scenario does not know is the sweep
    // file's error, found before any run: check the first run's scenario.
    let base_bytes = serde_json::to_vec(&plan.base).unwrap_or_default();
    if let Err(e) = scenario::parse_with(registry, &plan.base_file, &base_bytes, &plan.overrides(0)) {
        let (field, kind) = e
            .errors()
            .next()
            .map_or((None, String::new()), |(f, k)| (f, k.to_string()));
        let field = field.unwrap_or_default();
        let k = plan
            .paths
            .iter()
            .position(|p| !field.is_empty() && (field.starts_with(p.as_str()) || p.starts_with(field)));
        let at = k.map_or_else(|| "base".to_string(), |k| format!("vary[{k}].path"));
        return Err(fail(
            &at,
            format!("the first run's scenario is not valid: {field}: {kind}"),
        ));
    }
    Ok(plan)
}

/// `[a, b, n]`: n evenly spaced numbers from a to b.
fn range(v: &Value) -> Result<Vec<Value>, String> {
    let Some([a, b, n]) = v.as_array().map(|a| a.as_slice()) else {
        return Err(format!("expected [a, b, n], found {v}"));
    };
    let (Some(a), Some(b), Some(n)) = (a.as_f64(), b.as_f64(), n.as_u64()) else {
        return Err(format!("expected two numbers and a count, found {v}"));
    };
    if n == 0 {
        return Err("the count n must be at least 1 (an empty range)".into());
    }
    if !(a.is_finite() && b.is_finite()) {
        return Err("the ends must be finite".into());
    }
    Ok((0..n)
        .map(|k| {
            let x = if n == 1 {
                a
            } else {
                a + (b - a) * k as f64 / (n - 1) as f64
            };
            json!(x)
        })
        .collect())
}

/// `n` draws, uniform on `[low, high]` (numbers or arrays of numbers).
fn uniform(v: &Value, n: usize, rng: &mut SplitMix64) -> Result<Vec<Value>, String> {
    let Some([lo, hi]) = v.as_array().map(|a| a.as_slice()) else {
        return Err(format!("expected [low, high], found {v}"));
    };
    let bounds: Vec<(f64, f64)> = match (lo, hi) {
        (Value::Number(a), Value::Number(b)) => vec![(a.as_f64().unwrap_or(f64::NAN), b.as_f64().unwrap_or(f64::NAN))],
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() && !a.is_empty() => a
            .iter()
            .zip(b)
            .map(|(x, y)| (x.as_f64().unwrap_or(f64::NAN), y.as_f64().unwrap_or(f64::NAN)))
            .collect(),
        _ => return Err("low and high must be two numbers or two arrays of numbers of one length".into()),
    };
    if bounds.iter().any(|(a, b)| !(a.is_finite() && b.is_finite() && a <= b)) {
        return Err("each interval must be finite with low ≤ high".into());
    }
    let scalar = lo.is_number();
    Ok((0..n)
        .map(|_| {
            let draw: Vec<f64> = bounds.iter().map(|&(a, b)| a + (b - a) * rng.unit()).collect();
            if scalar {
                json!(draw[0])
            } else {
                json!(draw)
            }
        })
        .collect())
}

/// SplitMix64 (Steele, Lea and Flood 2014): a stated, platform-independent
/// stream, so that a sweep's draws are the same on every machine and
/// version (rand's `StdRng` promises neither).
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// What a sweep keeps of one run (one line of `runs.jsonl`).
#[derive(Debug, Clone, Serialize)]
pub struct RunRecord {
    /// The run's index in the plan.
    pub run: usize,
    /// The varied fields' values.
    pub set: Map<String, Value>,
    /// `completed`, `zeno`, …, or `invalid` (the varied scenario failed
    /// its checks).
    pub status: String,
    /// The outcome's message, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// Jumps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jumps: Option<usize>,
    /// The final point and the model's final fields.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r#final: Option<Value>,
    /// The model's own summary fields (the supervisor's `switches`,
    /// `last_switch_t`, …).
    #[serde(skip_serializing_if = "Map::is_empty")]
    pub fields: Map<String, Value>,
    /// Counters, without the wall time (so that records are reproducible).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stats: Option<Value>,
    /// Simulation time in seconds (not part of the comparable record).
    #[serde(skip)]
    pub wall_s: f64,
}

impl Plan {
    /// Number of runs.
    pub fn len(&self) -> usize {
        self.runs.len()
    }

    /// Whether the plan has no runs.
    pub fn is_empty(&self) -> bool {
        self.runs.is_empty()
    }

    /// The overrides of run `i`.
    pub fn overrides(&self, i: usize) -> Vec<Override> {
        (self.paths.iter().zip(&self.steps))
            .zip(&self.runs[i])
            .map(|((p, s), v)| Override {
                path: p.clone(),
                steps: s.clone(),
                value: v.clone(),
            })
            .collect()
    }

    /// Runs run `i` and keeps its record.
    pub fn run_one(&self, i: usize) -> RunRecord {
        let set: Map<String, Value> = self.paths.iter().cloned().zip(self.runs[i].iter().cloned()).collect();
        let invalid = |message: String| RunRecord {
            run: i,
            set: set.clone(),
            status: "invalid".into(),
            message: Some(message),
            jumps: None,
            r#final: None,
            fields: Map::new(),
            stats: None,
            wall_s: 0.0,
        };
        // The overrides go through the scenario loader, which refuses one
        // that would change nothing.
        let bytes = serde_json::to_vec(&self.base).unwrap_or_default();
        let scenario = match scenario::parse_with(&self.registry, &self.base_file, &bytes, &self.overrides(i)) {
            Ok(s) => s,
            Err(e) => return invalid(first_error(&e)),
        };
        let run = match scenario.run_without_figures() {
            Ok(r) => r,
            Err(e) => return invalid(e.to_string()),
        };
        let report = crate::report::build_without_figures(&scenario, run);
        let mut rec = record(i, set, &report.summary);
        if let Some(dir) = &self.trajectories {
            let path = dir.join(format!("run-{i}.csv"));
            let written = std::fs::File::create(&path).and_then(|f| {
                let mut w = std::io::BufWriter::new(f);
                report.write_csv(&mut w)?;
                std::io::Write::flush(&mut w)
            });
            if let Err(e) = written {
                rec.status = "error".into();
                rec.message = Some(format!("cannot write {}: {e}", path.display()));
            }
        }
        rec
    }
}

fn first_error(e: &ScenarioError) -> String {
    e.errors()
        .next()
        .map(|(f, k)| match f {
            Some(f) => format!("{f}: {k}"),
            None => k.to_string(),
        })
        .unwrap_or_default()
}

/// The record of run `i` with varied values `set` from its summary: what
/// `runs.jsonl` keeps (also for runs made elsewhere, such as the Python
/// package's `run_record`, so that they compare equal).
pub fn record(i: usize, set: Map<String, Value>, s: &Summary) -> RunRecord {
    let outcome = serde_json::to_value(&s.outcome).unwrap_or(Value::Null);
    let mut stats = serde_json::to_value(s.stats).unwrap_or(Value::Null);
    if let Value::Object(m) = &mut stats {
        m.remove("wall_s");
    }
    let mut fields = s.model_fields.clone();
    // A grid's candidate list is the same for every run.
    fields.remove("candidates");
    RunRecord {
        run: i,
        set,
        status: s.outcome.status().to_string(),
        message: outcome.get("message").and_then(Value::as_str).map(str::to_string),
        jumps: Some(s.events.events.len()),
        r#final: serde_json::to_value(&s.final_point).ok(),
        fields,
        stats: Some(stats),
        wall_s: s.stats.wall_s,
    }
}

/// Which runs shard `k` of `n` (1-based) takes: every n-th from k − 1.
pub fn in_shard(run: usize, shard: (usize, usize)) -> bool {
    run % shard.1 == shard.0 - 1
}

/// Runs `indices` of the plan on `jobs` threads and hands each record to
/// `sink` in increasing run order as soon as it and all before it are
/// done (so the output does not depend on `jobs`).
pub fn run<F>(plan: &Plan, indices: &[usize], jobs: usize, mut sink: F) -> std::io::Result<()>
where
    F: FnMut(RunRecord) -> std::io::Result<()> + Send,
{
    use rayon::prelude::*;
    use std::collections::BTreeMap;
    use std::sync::mpsc;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(std::io::Error::other)?;
    let (tx, rx) = mpsc::channel::<(usize, RunRecord)>();
    let mut result = Ok(());
    std::thread::scope(|scope| {
        scope.spawn(|| {
            pool.install(|| {
                indices.par_iter().enumerate().for_each_with(tx, |tx, (pos, &i)| {
                    let _ = tx.send((pos, plan.run_one(i)));
                });
            });
        });
        // Records arrive in any order; they leave in plan order.
        let mut pending = BTreeMap::new();
        let mut next = 0;
        for (pos, rec) in rx {
            pending.insert(pos, rec);
            while let Some(rec) = pending.remove(&next) {
                next += 1;
                if result.is_ok() {
                    result = sink(rec);
                }
            }
        }
    });
    result
}

/// The numbers a sweep's summary is made of, per run.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    /// Runs by status.
    pub by_status: std::collections::BTreeMap<String, usize>,
    /// Jumps, switches and last switch times of the runs that have them.
    pub jumps: Vec<f64>,
    /// The model's `switches`, where it reports them.
    pub switches: Vec<f64>,
    /// The model's `last_switch_t`, where it reports one.
    pub last_switch_t: Vec<f64>,
    /// Summed simulation time of the runs, in seconds.
    pub sim_s: f64,
    /// Per run: the first varied value (its first component for an
    /// array), the last switch time (else the jump count), and the status.
    pub points: Vec<(f64, f64, String)>,
    /// The first varied path, the figures' abscissa.
    pub x_name: Option<String>,
    /// Per edge of an automaton (by name, in the order first met): its
    /// firing count, first and last firing times over the runs.
    pub edges: Vec<(String, [Vec<f64>; 3])>,
    /// Per named final value (`final.values` of an automaton: variables
    /// and outputs), over the runs.
    pub finals: Vec<(String, Vec<f64>)>,
}

impl Tally {
    /// Counts one record (a line of `runs.jsonl`).
    pub fn add(&mut self, rec: &Value, wall_s: f64) {
        let status = rec["status"].as_str().unwrap_or("unknown").to_string();
        *self.by_status.entry(status).or_default() += 1;
        if let Some(j) = rec["jumps"].as_f64() {
            self.jumps.push(j);
        }
        if let Some(s) = rec["fields"]["switches"].as_f64() {
            self.switches.push(s);
        }
        if let Some(t) = rec["fields"]["last_switch_t"].as_f64() {
            self.last_switch_t.push(t);
        }
        self.sim_s += wall_s;
        if let Some(edges) = rec["fields"]["edges"].as_array() {
            for e in edges {
                let Some(name) = e["name"].as_str() else { continue };
                let k = match self.edges.iter().position(|(n, _)| n == name) {
                    Some(k) => k,
                    None => {
                        self.edges.push((name.to_string(), Default::default()));
                        self.edges.len() - 1
                    }
                };
                let lists = &mut self.edges[k].1;
                for (list, key) in lists.iter_mut().zip(["fired", "first_t", "last_t"]) {
                    if let Some(v) = e[key].as_f64() {
                        list.push(v);
                    }
                }
            }
        }
        if let Some(values) = rec["final"]["values"].as_object() {
            for (name, v) in values {
                let Some(v) = v.as_f64() else { continue };
                match self.finals.iter_mut().find(|(n, _)| n == name) {
                    Some((_, list)) => list.push(v),
                    None => self.finals.push((name.clone(), vec![v])),
                }
            }
        }
        if let Some((name, v)) = rec["set"].as_object().and_then(|m| m.iter().next()) {
            self.x_name.get_or_insert_with(|| name.clone());
            let x = v.as_f64().or_else(|| v.get(0).and_then(Value::as_f64));
            let y = rec["fields"]["last_switch_t"]
                .as_f64()
                .or_else(|| rec["jumps"].as_f64());
            if let (Some(x), Some(y)) = (x, y) {
                self.points
                    .push((x, y, rec["status"].as_str().unwrap_or("unknown").to_string()));
            }
        }
    }

    /// The sweep's figures: a histogram of switch counts (else jump counts)
    /// and the last switch time (else the jump count) against the first
    /// varied field, coloured by outcome.
    pub fn charts(&self) -> Vec<(String, crate::figures::Chart)> {
        use crate::figures::{steps, Chart, Series, PALETTE};
        let (counts, what) = if self.switches.is_empty() {
            (&self.jumps, "jumps")
        } else {
            (&self.switches, "switches")
        };
        let mut out = Vec::new();
        if let Some(&max) = counts.iter().max_by(|a, b| a.total_cmp(b)) {
            let bins = max as usize + 1;
            let mut hist = vec![0.0; bins];
            for &c in counts {
                hist[(c as usize).min(bins - 1)] += 1.0;
            }
            let edges: Vec<f64> = (0..bins).map(|k| k as f64 - 0.5).collect();
            out.push((
                "sweep_counts".to_string(),
                Chart {
                    title: format!("{what} per run ({} runs)", counts.len()),
                    x_label: what.into(),
                    y_label: "runs".into(),
                    series: vec![Series {
                        name: "runs".into(),
                        points: steps(&edges, &hist, bins as f64 - 0.5),
                        color: PALETTE[0],
                        width: 2,
                    }],
                    ..Chart::default()
                },
            ));
        }
        if !self.points.is_empty() {
            let y_name = if self.last_switch_t.is_empty() {
                "jumps"
            } else {
                "last switch time"
            };
            let mut statuses: Vec<&str> = self.points.iter().map(|p| p.2.as_str()).collect();
            statuses.sort_unstable();
            statuses.dedup();
            let series = statuses
                .iter()
                .enumerate()
                .map(|(k, st)| Series {
                    name: st.to_string(),
                    points: self.points.iter().filter(|p| p.2 == *st).map(|p| (p.0, p.1)).collect(),
                    color: PALETTE[k % PALETTE.len()],
                    width: 1,
                })
                .collect();
            let x = self.x_name.clone().unwrap_or_default();
            out.push((
                "sweep_scatter".to_string(),
                Chart {
                    title: format!("{y_name} against {x}, by outcome"),
                    x_label: x,
                    y_label: y_name.into(),
                    series,
                    scatter: true,
                    ..Chart::default()
                },
            ));
        }
        out
    }

    /// `summary.json`: counts by outcome, quantiles, and the timing.
    pub fn summary(&self, runs: usize, elapsed_s: f64, jobs: usize) -> Value {
        let edges: Map<String, Value> = self
            .edges
            .iter()
            .map(|(name, [fired, first, last])| {
                (
                    name.clone(),
                    json!({"fired": quantiles(fired), "first_t": quantiles(first), "last_t": quantiles(last)}),
                )
            })
            .collect();
        let finals: Map<String, Value> = self.finals.iter().map(|(n, v)| (n.clone(), quantiles(v))).collect();
        let mut doc = json!({
            "runs": runs,
            "by_status": self.by_status,
            "jumps": quantiles(&self.jumps),
            "switches": quantiles(&self.switches),
            "last_switch_t": quantiles(&self.last_switch_t),
            "jobs": jobs,
            "elapsed_s": elapsed_s,
            "simulation_s": self.sim_s,
            "per_run_s": if runs > 0 { elapsed_s / runs as f64 } else { 0.0 },
            "runs_per_s": if elapsed_s > 0.0 { runs as f64 / elapsed_s } else { 0.0 },
        });
        // Only for models that report them (automata).
        if !edges.is_empty() {
            doc["edges"] = Value::Object(edges);
        }
        if !finals.is_empty() {
            doc["final"] = Value::Object(finals);
        }
        doc
    }
}

/// min, quartiles, max and mean of `v` (`null` when empty).
fn quantiles(v: &[f64]) -> Value {
    if v.is_empty() {
        return Value::Null;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    // Linear interpolation between closest ranks (NumPy's default).
    let q = |p: f64| {
        let x = p * (s.len() - 1) as f64;
        let (lo, hi) = (x.floor() as usize, x.ceil() as usize);
        s[lo] + (s[hi] - s[lo]) * (x - lo as f64)
    };
    json!({
        "min": s[0], "q25": q(0.25), "median": q(0.5), "q75": q(0.75), "max": s[s.len() - 1],
        "mean": s.iter().sum::<f64>() / s.len() as f64,
    })
}

/// Reads `runs.jsonl` in `dir`: its complete lines, each as a record and as
/// its text (which `merge` copies unchanged: re-printing parsed floats could
/// change their last digit). A last line cut short by a killed sweep is
/// dropped (and cut off the file when `truncate`), so that a resumed sweep
/// appends after whole records.
pub fn read_runs(dir: &Path, truncate: bool) -> std::io::Result<Vec<(Value, String)>> {
    let path = dir.join("runs.jsonl");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e),
    };
    let mut records = Vec::new();
    let mut good = 0;
    for line in text.split_inclusive('\n') {
        if !line.ends_with('\n') {
            break;
        }
        match serde_json::from_str::<Value>(line) {
            Ok(v) => {
                records.push((v, line.to_string()));
                good += line.len();
            }
            Err(_) => break,
        }
    }
    if truncate && good < text.len() {
        std::fs::OpenOptions::new()
            .write(true)
            .open(&path)?
            .set_len(good as u64)?;
    }
    Ok(records)
}

/// How [`run_into_dir`] runs a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunOptions {
    /// Threads (at least 1). The output does not depend on it.
    pub jobs: usize,
    /// Shard `(k, n)`, 1-based: runs `k − 1`, `k − 1 + n`, … (`(1, 1)`: all).
    pub shard: (usize, usize),
    /// Skip the runs already in `DIR/runs.jsonl` and append the rest.
    pub resume: bool,
}

/// How far a sweep has come, for the caller's progress display.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Runs finished in this invocation.
    pub finished: usize,
    /// Runs to make in this invocation.
    pub total: usize,
    /// Seconds since they began.
    pub elapsed_s: f64,
}

/// What [`run_into_dir`] did.
#[derive(Debug, Clone)]
pub struct SweepDone {
    /// Runs in `runs.jsonl` now (resumed ones included).
    pub runs: usize,
    /// The counts behind `summary.json` and the figures.
    pub tally: Tally,
}

/// Runs the plan's runs of shard `options.shard` into `out`:
/// `runs.jsonl` a line per run in run order, each flushed as it finishes (a
/// journal: a killed sweep loses nothing it finished, and `resume` appends
/// after its last whole line), then `summary.json`, each file of which
/// (and each figure, with the `figures` feature) appears whole or not at
/// all (written beside and renamed). `progress` is called after each run.
pub fn run_into_dir(
    plan: &mut Plan,
    out: &Path,
    options: RunOptions,
    mut progress: impl FnMut(Progress) + Send,
) -> Result<SweepDone, crate::Error> {
    use std::io::Write as _;
    let fail = |path: PathBuf| move |error: std::io::Error| crate::Error::write(path, error);
    if plan.keep_trajectory {
        let dir = out.join("trajectories");
        std::fs::create_dir_all(&dir).map_err(fail(dir.clone()))?;
        plan.trajectories = Some(dir);
    }
    std::fs::create_dir_all(out).map_err(fail(out.to_path_buf()))?;
    let journal = out.join("runs.jsonl");
    let done = if options.resume {
        read_runs(out, true).map_err(|e| crate::Error::read(&journal, e))?
    } else {
        Vec::new()
    };
    let seen: std::collections::HashSet<u64> = done.iter().filter_map(|(r, _)| r["run"].as_u64()).collect();
    let todo: Vec<usize> = (0..plan.len())
        .filter(|&i| in_shard(i, options.shard) && !seen.contains(&(i as u64)))
        .collect();
    let file = std::fs::OpenOptions::new()
        .create(true)
        .write(true)
        .append(options.resume)
        .truncate(!options.resume)
        .open(&journal)
        .map_err(fail(journal.clone()))?;
    let mut file = std::io::BufWriter::new(file);
    let mut tally = Tally::default();
    for (r, _) in &done {
        tally.add(r, 0.0);
    }
    let clock = std::time::Instant::now();
    let total = todo.len();
    let mut finished = 0usize;
    run(plan, &todo, options.jobs, |rec| {
        let value = serde_json::to_value(&rec).map_err(std::io::Error::other)?;
        serde_json::to_writer(&mut file, &value).map_err(std::io::Error::other)?;
        file.write_all(b"\n")?;
        // A line per finished run reaches the disk, so a killed sweep loses
        // nothing it finished.
        file.flush()?;
        tally.add(&value, rec.wall_s);
        finished += 1;
        progress(Progress {
            finished,
            total,
            elapsed_s: clock.elapsed().as_secs_f64(),
        });
        Ok(())
    })
    .map_err(fail(journal.clone()))?;
    let runs = done.len() + total;
    let summary = tally.summary(runs, clock.elapsed().as_secs_f64(), options.jobs);
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default() + "\n";
    replace_file(&out.join("summary.json"), text.as_bytes())?;
    #[cfg(feature = "figures")]
    for (name, bytes) in figures(&tally).map_err(fail(out.to_path_buf()))? {
        replace_file(&out.join(name), &bytes)?;
    }
    Ok(SweepDone { runs, tally })
}

/// Merges the sweep directories `dirs` (the shards of one sweep, say) into
/// the directory `out`, all or none ([`crate::publish`]): their
/// `runs.jsonl` records in run order, a run met twice kept once, with the
/// summary and figures of them all. Returns the number of runs.
pub fn merge(dirs: &[PathBuf], out: &Path, cancel: crate::publish::Cancel) -> Result<usize, crate::Error> {
    use crate::content::Content;
    let mut all = Vec::new();
    for d in dirs {
        all.extend(read_runs(d, false).map_err(|e| crate::Error::read(d.join("runs.jsonl"), e))?);
    }
    all.sort_by_key(|(r, _)| r["run"].as_u64().unwrap_or(u64::MAX));
    all.dedup_by_key(|(r, _)| r["run"].as_u64());
    let mut tally = Tally::default();
    let mut text = String::new();
    for (r, line) in &all {
        tally.add(r, 0.0);
        text.push_str(line);
    }
    let summary = serde_json::to_string_pretty(&tally.summary(all.len(), 0.0, 0)).unwrap_or_default() + "\n";
    let files: crate::publish::Files<'_> = vec![
        ("runs.jsonl".into(), Content::Bytes(text.into_bytes())),
        ("summary.json".into(), Content::Bytes(summary.into_bytes())),
    ];
    #[cfg(feature = "figures")]
    let files = {
        let mut files = files;
        files.extend(
            figures(&tally)
                .map_err(|e| crate::Error::write(out, e))?
                .into_iter()
                .map(|(name, bytes)| (name, Content::Bytes(bytes))),
        );
        files
    };
    crate::publish::publish_with(out, &files, cancel).map_err(|e| crate::Error::write(out, e))?;
    Ok(all.len())
}

/// A sweep's figures as `(file name, bytes)`, SVG and PNG each.
#[cfg(feature = "figures")]
pub fn figures(tally: &Tally) -> std::io::Result<Vec<(String, Vec<u8>)>> {
    let mut files = Vec::new();
    for (stem, chart) in tally.charts() {
        let (svg, png) = chart.render().map_err(std::io::Error::other)?;
        files.push((format!("{stem}.svg"), svg.into_bytes()));
        files.push((format!("{stem}.png"), png));
    }
    Ok(files)
}

/// Writes `bytes` as `path`, whole or not at all: into a new file beside
/// it, synced, then renamed over it.
fn replace_file(path: &Path, bytes: &[u8]) -> Result<(), crate::Error> {
    let fail = |error: std::io::Error| crate::Error::write(path, error);
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(fail)?;
    std::io::Write::write_all(&mut tmp, bytes).map_err(fail)?;
    tmp.as_file().sync_all().map_err(fail)?;
    tmp.persist(path).map_err(|e| fail(e.error))?;
    Ok(())
}
