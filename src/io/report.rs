//! Turning a trace into what the command line prints and writes: the JSON
//! summary, the event log, the trajectory CSV and a short human summary;
//! and writing them atomically.

use crate::engine::simulator::{simulate, SetupError};
use crate::engine::trace::{Outcome, Trace};
use crate::io::scenario::{ModelSetup, Scenario};
use serde::Serialize;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::io;
use std::path::Path;

/// Everything one run of a scenario produces, ready to print or write.
#[derive(Debug, Clone)]
pub struct Report {
    /// `completed`, `zeno`, `chattering` or `error`.
    pub status: &'static str,
    /// The JSON document of `--json` and `summary.json`.
    pub summary: Value,
    /// The event log (`events.json`).
    pub events: Value,
    /// The trajectory (`trajectory.csv`).
    pub csv: String,
    /// A few lines for a person.
    pub human: String,
    /// Figures by file stem, rendered to SVG and PNG by [`write_dir`].
    pub charts: Vec<(String, crate::io::figures::Chart)>,
}

impl Report {
    /// The process exit code for this outcome: 0 completed, 3 Zeno or
    /// chattering, 4 a simulation error.
    pub fn exit_code(&self) -> i32 {
        match self.status {
            "completed" => 0,
            "zeno" | "chattering" => 3,
            _ => 4,
        }
    }
}

/// Runs a validated scenario.
pub fn run_scenario(scenario: &Scenario) -> Result<Report, SetupError> {
    let names = scenario.setup.state_names();
    let (t0, t_end, opts) = (scenario.t0, scenario.t_end, &scenario.options);
    Ok(match &scenario.setup {
        ModelSetup::BouncingBall { model, x0 } => {
            let trace = simulate(
                model,
                crate::models::bouncing_ball::BallMode::Flight,
                t0,
                x0,
                t_end,
                opts,
            )?;
            build(scenario, &trace, &names)
        }
        ModelSetup::Thermostat { model, x0, mode0 } => {
            let trace = simulate(model, *mode0, t0, x0, t_end, opts)?;
            build(scenario, &trace, &names)
        }
        ModelSetup::Parking(p) => {
            let trace = simulate(&p.model, p.mode0.clone(), t0, &p.y0, t_end, opts)?;
            let mut report = build(scenario, &trace, &names);
            report.charts = crate::models::parking::figures::charts(&p.model, &p.mode0, &trace, t0);
            let ctx = ParkingContext {
                mode0: &p.mode0,
                t0,
                warnings: &p.warnings,
                candidate_set: ("candidates", json!(p.model.candidates)),
                p_true: p.model.p_true,
            };
            parking_report(&mut report, ctx, &trace);
            report
        }
        ModelSetup::ParkingBox(p) => run_box(scenario, p)?.0,
        ModelSetup::Linear(l) => {
            let (model, y0, mode0) = &**l;
            let trace = simulate(model, mode0.clone(), t0, y0, t_end, opts)?;
            let mut report = build(scenario, &trace, &names);
            let switches: Vec<f64> = trace.events.iter().map(|e| e.t).collect();
            report.summary["switches"] = json!(switches.len());
            report.summary["last_switch_t"] = json!(switches.last());
            report.summary["final"]["norm_x"] =
                json!(trace.y_final[..model.n()].iter().map(|v| v * v).sum::<f64>().sqrt());
            report
        }
        ModelSetup::Automaton(a) => {
            let trace = simulate(&**a, a.mode0(t0), t0, &a.init, t_end, opts)?;
            build(scenario, &trace, &names)
        }
    })
}

/// Runs a box scenario; returns its report and its trace.
pub fn run_box(
    scenario: &Scenario,
    p: &crate::models::parking::config::BoxSetup,
) -> Result<(Report, Trace<crate::models::parking::shared::BoxMode>), SetupError> {
    let names = scenario.setup.state_names();
    let trace = simulate(
        &p.model,
        p.mode0.clone(),
        scenario.t0,
        &p.y0,
        scenario.t_end,
        &scenario.options,
    )?;
    let mut report = build(scenario, &trace, &names);
    report.charts = crate::models::parking::figures::box_charts(&p.model, &p.mode0, &trace, scenario.t0);
    let ctx = ParkingContext {
        mode0: &p.mode0,
        t0: scenario.t0,
        warnings: &p.warnings,
        candidate_set: ("box", json!(p.model.bounds)),
        p_true: p.model.p_true,
    };
    parking_report(&mut report, ctx, &trace);
    Ok((report, trace))
}

/// One event as JSON: `kind` is the model's label where it gives one (for
/// the supervisor: `switch`, `dwell_end`), else the engine's `cause`.
fn event_json<M: Serialize>(e: &crate::engine::trace::EventRecord<M>) -> Value {
    let cause = match e.kind {
        crate::engine::trace::EventKind::Guard => "guard",
        crate::engine::trace::EventKind::Time => "time",
    };
    json!({
        "t": e.t,
        "j": e.j,
        "kind": e.label.as_deref().unwrap_or(cause),
        "cause": cause,
        "guards": e.guards,
        "from": e.from,
        "to": e.to,
        "y_minus": e.y_minus,
        "y_plus": e.y_plus,
    })
}

/// What the supervisor's report needs beside its trace.
pub struct ParkingContext<'a, M> {
    /// The initial mode (the selection at `t0`).
    pub mode0: &'a M,
    /// The start time.
    pub t0: f64,
    /// Warnings of the setup.
    pub warnings: &'a [String],
    /// The candidate set, as JSON (`candidates` of a grid or `box`).
    pub candidate_set: (&'static str, Value),
    /// `p*`.
    pub p_true: [f64; 2],
}

/// The supervisor's additions: the initial selection as the first event,
/// the switch count, the last switch time, `x_u` and `σ` at the end, and the
/// warnings of the setup.
fn parking_report<M: Serialize + crate::models::parking::SupervisorState>(
    report: &mut Report,
    ctx: ParkingContext<'_, M>,
    trace: &Trace<M>,
) {
    let initial = json!({"t": ctx.t0, "j": 0, "kind": "initial", "cause": "initial", "to": ctx.mode0});
    let mut events = vec![initial];
    events.extend(trace.events.iter().map(event_json));
    let switches: Vec<f64> = trace
        .events
        .iter()
        .filter(|e| e.label.as_deref() == Some("switch"))
        .map(|e| e.t)
        .collect();
    let y = &trace.y_final;
    let norm = (y[0] * y[0] + y[1] * y[1] + y[2] * y[2]).sqrt();
    let sigma = trace.mode_final.sigma();
    report.events = Value::Array(events);
    let summary = &mut report.summary;
    summary["events"] = report.events.clone();
    summary["final"]["x_u"] = json!([y[0], y[1], y[2]]);
    summary["final"]["norm_x_u"] = json!(norm);
    summary["final"]["sigma"] = json!(sigma);
    summary["switches"] = json!(switches.len());
    summary["last_switch_t"] = json!(switches.last());
    summary[ctx.candidate_set.0] = ctx.candidate_set.1;
    summary["p_true"] = json!(ctx.p_true);
    summary["warnings"] = json!(ctx.warnings);
    let last = switches.last().map_or("none".to_string(), |t| format!("t = {t}"));
    let _ = writeln!(
        report.human,
        "  parking: {} switches, last {last}; final σ = ({}, {}); |x_u(t_end)| = {norm:.3e}",
        switches.len(),
        sigma[0],
        sigma[1],
    );
    for w in ctx.warnings {
        let _ = writeln!(report.human, "  warning: {w}");
    }
}

/// Builds the report of a finished trace.
pub fn build<M: Serialize>(scenario: &Scenario, trace: &Trace<M>, names: &[String]) -> Report {
    let events = Value::Array(trace.events.iter().map(event_json).collect());
    let summary = json!({
        "scenario": scenario.file.display().to_string(),
        "model": scenario.setup.name(),
        "description": scenario.description,
        "outcome": trace.outcome,
        "events": events,
        "final": {
            "t": trace.t_final,
            "j": trace.j_final,
            "x": trace.y_final,
            "mode": trace.mode_final,
        },
        "stats": trace.stats,
    });
    let mut csv = Vec::new();
    // Writing into a Vec cannot fail.
    let _ = trace.trajectory.write_csv(&mut csv, names);
    let csv = String::from_utf8(csv).unwrap_or_default();
    Report {
        status: trace.outcome.status(),
        summary,
        events,
        csv,
        human: human(scenario, trace, names),
        charts: vec![("states".into(), states_chart(scenario, trace, names))],
    }
}

/// Every state component against `t`, with the jump instants marked.
fn states_chart<M>(scenario: &Scenario, trace: &Trace<M>, names: &[String]) -> crate::io::figures::Chart {
    use crate::io::figures::{Chart, Series, PALETTE};
    let tr = &trace.trajectory;
    Chart {
        title: format!("{}: state against time", scenario.setup.name()),
        x_label: "t".into(),
        y_label: "state".into(),
        series: (0..tr.dim)
            .map(|i| Series {
                name: names.get(i).cloned().unwrap_or_else(|| format!("y{i}")),
                points: (0..tr.len()).map(|k| (tr.t[k], tr.y_at(k)[i])).collect(),
                color: PALETTE[i % PALETTE.len()],
                width: 2,
            })
            .collect(),
        markers: trace.events.iter().map(|e| e.t).collect(),
        marker_name: format!("jump ({})", trace.events.len()),
        ..Chart::default()
    }
}

fn human<M: Serialize>(scenario: &Scenario, trace: &Trace<M>, names: &[String]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{} ({})", scenario.setup.name(), scenario.file.display());
    let _ = match &trace.outcome {
        Outcome::Completed { t } => writeln!(s, "  outcome: completed at t = {t}"),
        Outcome::Zeno { message, .. } | Outcome::Chattering { message, .. } | Outcome::Error { message, .. } => {
            writeln!(s, "  outcome: {}: {message}", trace.outcome.status())
        }
    };
    let n = trace.events.len();
    let _ = writeln!(s, "  events: {n}");
    let show = 5;
    for (k, e) in trace.events.iter().enumerate() {
        if k == show && n > 2 * show {
            let _ = writeln!(s, "    … {} more …", n - 2 * show);
        }
        if k < show || k + show >= n || n <= 2 * show {
            let what = e.label.as_deref().map(str::to_string).unwrap_or_else(|| {
                if e.guards.is_empty() {
                    "time event".into()
                } else {
                    e.guards.join("+")
                }
            });
            let to = serde_json::to_string(&e.to).unwrap_or_default();
            let _ = writeln!(s, "    t = {:<22} j = {:<4} {what:<16} → {to}", e.t, e.j);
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
    let mode = serde_json::to_string(&trace.mode_final).unwrap_or_default();
    let _ = writeln!(s, "  final: t = {}, mode {mode}, {}", trace.t_final, state.join(", "));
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

/// Writes `summary.json`, `events.json`, `trajectory.csv` and the figures
/// (`<stem>.svg`, `<stem>.png`) into `dir` atomically: each is written to a temporary file first and all are renamed
/// only when all were written, so a failure leaves no half-written file.
pub fn write_dir(dir: &Path, report: &Report) -> io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let summary = serde_json::to_string_pretty(&report.summary).map_err(io::Error::other)? + "\n";
    let events = serde_json::to_string_pretty(&report.events).map_err(io::Error::other)? + "\n";
    let mut rendered = Vec::new();
    for (stem, chart) in &report.charts {
        let (svg, png) = chart.render().map_err(io::Error::other)?;
        rendered.push((format!("{stem}.svg"), svg.into_bytes()));
        rendered.push((format!("{stem}.png"), png));
    }
    let mut files: Vec<(&str, &[u8])> = vec![
        ("summary.json", summary.as_bytes()),
        ("events.json", events.as_bytes()),
        ("trajectory.csv", report.csv.as_bytes()),
    ];
    files.extend(rendered.iter().map(|(n, b)| (n.as_str(), b.as_slice())));
    write_all_atomic(dir, &files)
}

/// Writes every `(name, bytes)` into `dir` atomically as a group.
pub fn write_all_atomic(dir: &Path, files: &[(&str, &[u8])]) -> io::Result<()> {
    let pid = std::process::id();
    let mut written = Vec::new();
    let result = (|| {
        for (name, bytes) in files {
            let tmp = dir.join(format!(".{name}.tmp-{pid}"));
            written.push(tmp.clone());
            std::fs::write(&tmp, bytes)?;
        }
        for ((name, _), tmp) in files.iter().zip(&written) {
            std::fs::rename(tmp, dir.join(name))?;
        }
        Ok(())
    })();
    if result.is_err() {
        for tmp in &written {
            let _ = std::fs::remove_file(tmp);
        }
    }
    result
}
