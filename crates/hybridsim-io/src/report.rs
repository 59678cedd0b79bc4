//! Turning a run into what the command line prints and writes: the JSON
//! summary, the event log, the trajectory CSV, the figures and a short
//! human summary; and writing them atomically.

pub use crate::content::{Content, WriteFn};
pub use crate::csv::mode_label;
use crate::figures::{thin_by, thin_steps, Chart, Series, MAX_POINTS, PALETTE};
use crate::registry::LoadedModel;
use crate::registry::{JsonMode, ModelReport, ModelRun};
use crate::scenario::Scenario;
use hybridsim::event_log::{Event, GuardNames};
use hybridsim::simulator::SetupError;
use hybridsim::trace::{EventKind, Outcome, Stats, Stop, Trace, Trajectory};
use serde::Serialize;
use serde_json::{Map, Value};
use std::fmt::Write as _;
use std::io;

/// Everything one run of a scenario produces, ready to print or write.
/// The trajectory CSV is rendered only when it is written ([`files`]).
#[derive(Debug, Clone)]
pub struct Report {
    /// The JSON document of `--json` and `summary.json`.
    pub summary: Summary,
    /// The samples of the run (`trajectory.csv`).
    pub trajectory: Trajectory,
    /// The state names, the CSV's columns.
    pub names: Vec<String>,
    /// The CSV's state columns (`output.components`; default all).
    pub columns: Vec<usize>,
    /// A few lines for a person.
    pub human: String,
    /// Figures by file stem, rendered to SVG and PNG by [`write_dir`].
    pub charts: Vec<(String, Chart)>,
}

/// The summary of a run (`summary.json`, `--json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The scenario file.
    pub scenario: String,
    /// The model's name.
    pub model: &'static str,
    /// The scenario's description.
    pub description: Option<String>,
    /// How the run ended, with `status` one of `completed`, `zeno`,
    /// `chattering`, `error`.
    pub outcome: Outcome<JsonMode>,
    /// The event log, as in `events.json`.
    pub events: EventLog,
    /// The final point, with the model's own final fields.
    #[serde(rename = "final")]
    pub final_point: FinalPoint,
    /// The engine's counters.
    pub stats: Stats,
    /// The model's own fields (for the supervisor: `switches`,
    /// `last_switch_t`, the candidate set, `p_true`, `warnings`).
    #[serde(flatten)]
    pub model_fields: Map<String, Value>,
}

/// The final point of a run.
#[derive(Debug, Clone, Serialize)]
pub struct FinalPoint {
    /// Time.
    pub t: f64,
    /// Jump counter.
    pub j: u64,
    /// State.
    pub x: Vec<f64>,
    /// Mode.
    pub mode: JsonMode,
    /// The model's own final fields (for the supervisor: `x_u`, `norm_x_u`,
    /// `sigma`).
    #[serde(flatten)]
    pub model_fields: Map<String, Value>,
}

/// The event log: the run's events, serialized as [`EventEntry`]s one at
/// a time (never copied whole), after an optional initial entry.
#[derive(Debug, Clone, Default)]
pub struct EventLog {
    /// The `initial` entry of models that report their initial mode.
    pub initial: Option<EventEntry<'static>>,
    /// The run's events.
    pub events: hybridsim::EventLog<JsonMode>,
}

impl EventLog {
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.events.len() + usize::from(self.initial.is_some())
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The entries, in order.
    pub fn entries(&self) -> impl Iterator<Item = EventEntry<'_>> + '_ {
        self.initial
            .iter()
            .cloned()
            .chain(self.events.iter().map(EventEntry::of))
    }
}

impl Serialize for EventLog {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.entries())
    }
}

/// One entry of the event log (`events.json`).
///
/// `kind` is the model's label where it gives one (for the supervisor:
/// `switch`, `dwell_end`, `change_of_variables`), else the engine's cause.
/// `cause` is what made the jump: `guard` (a located state event or a jump
/// set that holds; `guards` names them), `time` (a time event) or, for the
/// first entry of models that report their initial mode, `initial`.
/// An entry borrows from its event (written one at a time, nothing is
/// copied).
#[derive(Debug, Clone, Serialize)]
pub struct EventEntry<'a> {
    /// Time.
    pub t: f64,
    /// Jump counter before the jump.
    pub j: u64,
    /// The model's label, else the cause.
    pub kind: &'a str,
    /// `guard`, `time` or `initial`.
    pub cause: &'static str,
    /// The guards that fired (absent for the initial entry).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub guards: Option<GuardNames<'a>>,
    /// Mode before (absent for the initial entry).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub from: Option<JsonMode>,
    /// Mode after.
    pub to: JsonMode,
    /// `y(t⁻)` (absent for the initial entry).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y_minus: Option<&'a [f64]>,
    /// `y(t⁺)` (absent for the initial entry).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y_plus: Option<&'a [f64]>,
}

impl<'a> EventEntry<'a> {
    fn of(e: Event<'a, JsonMode>) -> Self {
        let cause = match e.kind {
            EventKind::Guard => "guard",
            EventKind::Time => "time",
        };
        EventEntry {
            t: e.t,
            j: e.j,
            kind: e.label.unwrap_or(cause),
            cause,
            guards: Some(e.guards),
            from: Some(e.from.clone()),
            to: e.to.clone(),
            // Absent when the run kept no event states (`event_states: none`).
            y_minus: (!e.y_minus.is_empty()).then_some(e.y_minus),
            y_plus: (!e.y_plus.is_empty()).then_some(e.y_plus),
        }
    }
}

impl EventEntry<'static> {
    fn initial(t0: f64, mode0: Value) -> Self {
        let mode0 = JsonMode::new(mode0);
        EventEntry {
            t: t0,
            j: 0,
            kind: "initial",
            cause: "initial",
            guards: None,
            from: None,
            to: mode0,
            y_minus: None,
            y_plus: None,
        }
    }
}

/// The process exit code for an outcome: 0 completed or stopped by a
/// terminal jump, 3 Zeno or chattering, 4 a simulation error. (1 and 2, output and input errors, are
/// the command's own.)
pub fn exit_code<M>(outcome: &Outcome<M>) -> u8 {
    match outcome {
        Outcome::Stop(Stop::Completed { .. }) | Outcome::Stop(Stop::Terminal { .. }) => 0,
        Outcome::Stop(Stop::Zeno { .. }) | Outcome::Stop(Stop::Chattering { .. }) => 3,
        _ => 4,
    }
}

impl Report {
    /// The process exit code of this run's outcome ([`exit_code`]).
    pub fn exit_code(&self) -> u8 {
        exit_code(&self.summary.outcome)
    }

    /// `completed`, `zeno`, `chattering` or `error`.
    pub fn status(&self) -> &'static str {
        self.summary.outcome.status()
    }
}

/// Runs a validated scenario.
pub fn run_scenario<L: LoadedModel + ?Sized>(scenario: &Scenario<L>) -> Result<Report, SetupError> {
    Ok(build(scenario, scenario.run()?))
}

/// Builds the report of a finished run.
pub fn build<L: LoadedModel + ?Sized>(scenario: &Scenario<L>, run: ModelRun) -> Report {
    build_with(scenario, run, true)
}

/// As [`build`], with no figures (for sweeps, which draw none per run).
pub fn build_without_figures<L: LoadedModel + ?Sized>(scenario: &Scenario<L>, run: ModelRun) -> Report {
    build_with(scenario, run, false)
}

fn build_with<L: LoadedModel + ?Sized>(scenario: &Scenario<L>, run: ModelRun, figures: bool) -> Report {
    let ModelRun { mut trace, report } = run;
    let ModelReport {
        initial,
        mut fields,
        final_fields,
        charts,
        human: model_human,
    } = report;
    let names = scenario.model.column_names();
    let initial = initial.map(|m| EventEntry::initial(scenario.t0, m));
    let mut human = human(scenario, &trace, &names);
    for line in model_human {
        let _ = writeln!(human, "{line}");
    }
    // The scenario's warnings join the model's own, in `warnings`.
    if !scenario.warnings.is_empty() {
        let list = fields.entry("warnings").or_insert_with(|| Value::Array(Vec::new()));
        if let Value::Array(list) = list {
            for w in &scenario.warnings {
                let _ = writeln!(human, "  warning: {w}");
                list.push(Value::String(w.to_string()));
            }
        }
    }
    let stem = scenario
        .file
        .file_stem()
        .map_or_else(|| scenario.model_name.to_string(), |s| s.to_string_lossy().into_owned());
    let mut charts = if !figures {
        Vec::new()
    } else if charts.is_empty() {
        // A run that kept no samples (`output.in_memory: false`) has only
        // the figures of its events.
        let mut c = Vec::new();
        if !trace.trajectory.is_empty() {
            let all: Vec<usize> = (0..names.len()).collect();
            let columns = scenario.components.as_deref().unwrap_or(&all);
            c.push(("states".into(), states_chart(&trace, &names, columns)));
        }
        if let Some(m) = modes_chart(scenario.t0, &trace) {
            c.push(("modes".into(), m));
        }
        if !trace.events.is_empty() {
            c.push(("hybrid_time".into(), hybrid_time_chart(scenario.t0, &trace)));
        }
        c
    } else {
        charts
    };
    // Titles name the scenario, so that a figure read on its own says what it shows.
    for (_, c) in &mut charts {
        c.title = format!("{stem}: {}", c.title);
        if let Some(first) = c.panels.first_mut() {
            first.title = format!("{stem}: {}", first.title);
        }
    }
    let summary = Summary {
        scenario: scenario.file.display().to_string(),
        model: scenario.model_name,
        description: scenario.description.clone(),
        events: EventLog {
            initial,
            events: std::mem::take(&mut trace.events),
        },
        final_point: FinalPoint {
            t: trace.t_final,
            j: trace.j_final,
            x: trace.y_final.clone(),
            mode: trace.mode_final.clone(),
            model_fields: final_fields,
        },
        stats: trace.stats,
        model_fields: fields,
        outcome: trace.outcome,
    };
    Report {
        summary,
        columns: scenario
            .components
            .clone()
            .unwrap_or_else(|| (0..trace.trajectory.dim).collect()),
        trajectory: std::mem::take(&mut trace.trajectory),
        names,
        human,
        charts,
    }
}

impl Report {
    /// Writes `trajectory.csv` into `w` ([`crate::csv`]).
    pub fn write_csv(&self, w: &mut dyn io::Write) -> io::Result<()> {
        let events = &self.summary.events.events;
        // The mode before the first jump is that jump's `from`.
        let mode0 = events.first().map_or(&self.summary.final_point.mode, |e| e.from);
        crate::csv::write_columns(w, &self.trajectory, &self.names, &self.columns, |j| {
            mode_label(hybridsim::trace::mode_at::<JsonMode>(events, mode0, j))
        })
    }
}

/// At most this many columns get a panel each; more are grouped by the
/// order of magnitude of their values.
const PANELS: usize = 8;

/// The drawn columns (`output.components`, default all: states, then
/// outputs) against `t`, a panel per column — or, for many columns, per
/// group of columns of one order of magnitude, so that a clock of 0–140 does
/// not flatten a level of 1–2 —, with the jump instants marked on each.
fn states_chart(trace: &Trace<JsonMode>, names: &[String], columns: &[usize]) -> Chart {
    let tr = &trace.trajectory;
    let columns: Vec<usize> = columns.iter().copied().filter(|&i| i < tr.dim).collect();
    let series = |i: usize, color: usize| Series {
        name: names.get(i).cloned().unwrap_or_else(|| format!("y{i}")),
        // Thinned as built: the figure shows no more, and a long run's
        // samples are not copied whole.
        points: thin_by(tr.len(), MAX_POINTS, |k| (tr.t[k], tr.y_at(k)[i])),
        color: PALETTE[color % PALETTE.len()],
        width: 2,
    };
    let groups: Vec<Vec<usize>> = if columns.len() <= PANELS {
        columns.iter().map(|&i| vec![i]).collect()
    } else {
        let magnitude = |i: usize| {
            let m = (0..tr.len())
                .map(|k| tr.y_at(k)[i].abs())
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max);
            if m > 0.0 {
                m.log10().floor() as i32
            } else {
                i32::MIN
            }
        };
        let mut groups: Vec<(i32, Vec<usize>)> = Vec::new();
        for &i in &columns {
            let m = magnitude(i);
            match groups.iter_mut().find(|(g, _)| *g == m) {
                Some((_, list)) => list.push(i),
                None => groups.push((m, vec![i])),
            }
        }
        groups.into_iter().map(|(_, list)| list).collect()
    };
    let panels = groups
        .iter()
        .map(|group| {
            let label = group
                .iter()
                .map(|&i| names.get(i).cloned().unwrap_or_else(|| format!("y{i}")))
                .collect::<Vec<_>>()
                .join(", ");
            Chart {
                title: label.clone(),
                x_label: "t".into(),
                y_label: label,
                series: group
                    .iter()
                    .enumerate()
                    .map(|(c, &i)| series(i, if group.len() == 1 { i } else { c }))
                    .collect(),
                markers: trace.events.iter().map(|e| e.t).collect(),
                marker_name: format!("jump ({})", trace.events.len()),
                ..Chart::default()
            }
        })
        .collect();
    Chart {
        title: "state against t".into(),
        x_label: "t".into(),
        y_label: "state".into(),
        panels,
        ..Chart::default()
    }
}

/// The mode as a step trace (modes numbered in order of first appearance,
/// the numbering in the axis label), when the run visits more than one.
fn modes_chart(t0: f64, trace: &Trace<JsonMode>) -> Option<Chart> {
    let mut labels: Vec<String> = Vec::new();
    let mut index = |m: &Value| {
        let l = mode_label(m);
        labels.iter().position(|x| *x == l).unwrap_or_else(|| {
            labels.push(l);
            labels.len() - 1
        }) as f64
    };
    // The mode before the first jump is that jump's `from`.
    let mut values = vec![index(trace.events.first()?.from)];
    for e in &trace.events {
        values.push(index(e.to));
    }
    let time = |k: usize| if k == 0 { t0 } else { trace.events.times()[k - 1] };
    if labels.len() < 2 {
        return None;
    }
    let mut key: Vec<String> = labels
        .iter()
        .enumerate()
        .map(|(k, l)| format!("{k}: {l}"))
        .take(6)
        .collect();
    if labels.len() > 6 {
        key.push(format!("… ({} modes)", labels.len()));
    }
    Some(Chart {
        title: "mode against t".into(),
        x_label: "t".into(),
        y_label: format!("mode ({})", key.join(", ")),
        series: vec![Series {
            name: "mode".into(),
            points: thin_steps(values.len(), trace.t_final, MAX_POINTS, time, |k| values[k]),
            color: PALETTE[0],
            width: 2,
        }],
        ..Chart::default()
    })
}

/// The hybrid time domain: the jump count `j` against `t`, each jump a
/// unit step (the `(t, j)` plane of a hybrid arc, as HyEQ draws it).
fn hybrid_time_chart(t0: f64, trace: &Trace<JsonMode>) -> Chart {
    let time = |k: usize| if k == 0 { t0 } else { trace.events.times()[k - 1] };
    let n = trace.events.len() + 1;
    Chart {
        title: format!("hybrid time domain ({} jumps)", trace.events.len()),
        x_label: "t".into(),
        y_label: "j".into(),
        series: vec![Series {
            name: "j(t)".into(),
            points: thin_steps(n, trace.t_final, MAX_POINTS, time, |k| k as f64),
            color: PALETTE[5],
            width: 2,
        }],
        ..Chart::default()
    }
}

fn human<L: LoadedModel + ?Sized>(scenario: &Scenario<L>, trace: &Trace<JsonMode>, names: &[String]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{} ({})", scenario.model_name, scenario.file.display());
    let _ = match &trace.outcome {
        Outcome::Stop(Stop::Completed { .. }) => writeln!(s, "  outcome: {}", trace.outcome),
        other => writeln!(s, "  outcome: {}: {other}", other.status()),
    };
    let n = trace.events.len();
    let _ = writeln!(s, "  events: {n}");
    let show = 5;
    for (k, e) in trace.events.iter().enumerate() {
        if k == show && n > 2 * show {
            let _ = writeln!(s, "    … {} more …", n - 2 * show);
        }
        if k < show || k + show >= n || n <= 2 * show {
            let what = e.label.map(str::to_string).unwrap_or_else(|| {
                if e.guards.is_empty() {
                    "time event".into()
                } else {
                    e.guards.join("+")
                }
            });
            let _ = writeln!(s, "    t = {:<22} j = {:<4} {what:<16} → {}", e.t, e.j, e.to);
        }
    }
    let shown = 6;
    let mut state: Vec<String> = trace
        .y_final
        .iter()
        .take(shown)
        .enumerate()
        .map(|(i, v)| format!("{} = {v:.6e}", names.get(i).map_or("?", |n| n)))
        .collect();
    if trace.y_final.len() > shown {
        state.push(format!("… ({} components)", trace.y_final.len()));
    }
    let _ = writeln!(
        s,
        "  final: t = {}, mode {}, {}",
        trace.t_final,
        trace.mode_final,
        state.join(", ")
    );
    let st = &trace.stats;
    let _ = writeln!(
        s,
        "  stats: {} RHS evaluations, {} steps ({} rejected), {} guard evaluations, {} root iterations, {:.3} ms",
        st.rhs_evals,
        st.steps_accepted,
        st.steps_rejected,
        st.guard_evals,
        st.root_iterations,
        st.wall_s * 1e3
    );
    s
}

/// The files of a run's output directory: `summary.json`, `events.json`,
/// `trajectory.csv` and the figures (`<stem>.svg`, `<stem>.png`, with the
/// `figures` feature).
pub fn files(report: &Report) -> io::Result<Vec<(String, Content<'_>)>> {
    let mut files = files_but_trajectory(report)?;
    files.push((
        "trajectory.csv".to_string(),
        Content::Stream(Box::new(|w: &mut dyn io::Write| report.write_csv(w))),
    ));
    Ok(files)
}

/// As [`files`], without `trajectory.csv`.
fn files_but_trajectory(report: &Report) -> io::Result<Vec<(String, Content<'_>)>> {
    fn json<'a>(value: &'a dyn erased::Json) -> Content<'a> {
        Content::Stream(Box::new(move |w: &mut dyn io::Write| {
            value.write_pretty(w)?;
            w.write_all(b"\n")
        }))
    }
    #[allow(unused_mut)] // without figures, nothing more is added
    let mut files = vec![
        ("summary.json".to_string(), json(&report.summary)),
        ("events.json".to_string(), json(&report.summary.events)),
    ];
    #[cfg(feature = "figures")]
    for (stem, chart) in &report.charts {
        let (svg, png) = chart.render().map_err(io::Error::other)?;
        files.push((format!("{stem}.svg"), Content::Bytes(svg.into_bytes())));
        files.push((format!("{stem}.png"), Content::Bytes(png)));
    }
    Ok(files)
}

/// Pretty JSON streamed into a writer, for any serializable value behind a
/// reference of one type.
mod erased {
    use std::io;

    pub trait Json {
        fn write_pretty(&self, w: &mut dyn io::Write) -> io::Result<()>;
    }

    impl<T: serde::Serialize> Json for T {
        fn write_pretty(&self, w: &mut dyn io::Write) -> io::Result<()> {
            serde_json::to_writer_pretty(w, self).map_err(io::Error::other)
        }
    }
}

/// Writes the run's files as the directory `dir`, all or none
/// ([`crate::publish`]).
#[cfg(feature = "publish")]
pub fn write_dir(dir: &std::path::Path, report: &Report) -> io::Result<()> {
    crate::publish::publish(dir, &files(report)?)
}

/// Runs `scenario` and writes its output directory `dir`, all or none
/// ([`crate::publish::Staging`]): `trajectory.csv` is written by a
/// thread of its own while the run goes ([`crate::csv::CsvThread`]),
/// the other files after it. The returned report's trajectory is empty (its
/// samples are in the file).
#[cfg(feature = "publish")]
pub fn run_into_dir<L: LoadedModel + ?Sized>(
    scenario: &Scenario<L>,
    dir: &std::path::Path,
    cancel: crate::publish::Cancel,
) -> Result<Report, crate::Error> {
    use crate::publish::Staging;
    let fail = |e: io::Error| crate::Error::write(dir, e);
    let staging = Staging::new(dir, cancel).map_err(fail)?;
    let file = staging.create("trajectory.csv").map_err(fail)?;
    let names = scenario.model.column_names();
    let columns = scenario
        .components
        .clone()
        .unwrap_or_else(|| (0..names.len()).collect());
    let w = io::BufWriter::with_capacity(1 << 20, crate::publish::DurableFile::new(file));
    let cancel = staging.cancel();
    let mut csv = crate::csv::CsvThread::new(w, &names, &columns)
        .map_err(fail)?
        .stop_when(move || cancel.is_cancelled());
    let run = scenario.model.run(&scenario.request(true), &mut csv)?;
    staging.check().map_err(fail)?;
    let mut report = build(scenario, run);
    // The samples are in the file and the figures are built: the kept copy
    // goes before the figures are drawn and the JSON written.
    report.trajectory = Trajectory::new(0);
    for (rel, content) in files_but_trajectory(&report).map_err(fail)? {
        staging.write(&rel, &content).map_err(fail)?;
    }
    // The CSV thread has flushed and synced its file meanwhile. A failed
    // write stopped the run: an output error, not the run's.
    csv.into_inner().map_err(fail)?;
    staging.commit().map_err(fail)?;
    Ok(report)
}
