//! What a run of an automaton adds to its report: per edge, how often it
//! fired and when first and last, and for a guarded edge the diagnostics of
//! its guard (crossings the other way, the closest approach to zero), so
//! that a sign error reads as one and not as a result.

use super::{Automaton, AutomatonMode, Timing};
use hybridsim::model::{Direction, GuardKind};
use hybridsim::trace::Trace;
use hybridsim_io::registry::ModelReport;
use serde::Serialize;
use serde_json::Value;

/// One edge's part of the summary (`edges` in `summary.json` and in sweep
/// records).
#[derive(Debug, Clone, Serialize)]
pub struct EdgeReport {
    /// The edge's name (its label in the event log).
    pub name: String,
    /// Source mode (`*`: every mode).
    pub from: String,
    /// Target mode.
    pub to: String,
    /// `jump_set`, `rising`, `falling`, `either`, `after` or `every`.
    pub trigger: &'static str,
    /// Times it was taken.
    pub fired: u64,
    /// When it was first taken.
    pub first_t: Option<f64>,
    /// When it was last taken.
    pub last_t: Option<f64>,
    /// For a crossing guard: changes of side in the direction it does not
    /// watch, which are no event.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crossed_other_way: Option<u64>,
    /// For a guard: the smallest `|g|` seen at a step's end while its mode
    /// was active (`null` if its mode never was). The diagnostics of
    /// guards that share a name are pooled.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nearest: Option<Option<f64>>,
}

fn trigger(kind: Option<GuardKind>, timing: Option<Timing>) -> &'static str {
    match (kind, timing) {
        (Some(GuardKind::JumpSet), _) => "jump_set",
        (Some(GuardKind::Crossing(Direction::Rising)), _) => "rising",
        (Some(GuardKind::Crossing(Direction::Falling)), _) => "falling",
        (Some(GuardKind::Crossing(_)), _) => "either",
        (None, Some(Timing::Every(_))) => "every",
        _ => "after",
    }
}

/// The edges' reports of a finished run, one per edge of the document (an
/// edge from `*` counts its firings from every mode).
pub fn edge_reports(a: &Automaton, trace: &Trace<AutomatonMode>) -> Vec<EdgeReport> {
    let mut out: Vec<EdgeReport> = a
        .written
        .iter()
        .enumerate()
        .map(|(k, [name, from, to])| {
            let e = a.edges.iter().find(|e| e.spec == k);
            let kind = e.and_then(|e| e.guard.as_ref().map(|(_, k)| *k));
            let guard = kind.and_then(|_| trace.guards.iter().find(|g| g.name == *name));
            EdgeReport {
                name: name.clone(),
                from: from.clone(),
                to: to.clone(),
                trigger: trigger(kind, e.and_then(|e| e.timing)),
                fired: 0,
                first_t: None,
                last_t: None,
                crossed_other_way: match kind {
                    Some(GuardKind::Crossing(_)) => Some(guard.map_or(0, |g| g.crossed_other_way)),
                    _ => None,
                },
                nearest: kind.map(|_| guard.and_then(|g| g.nearest)),
            }
        })
        .collect();
    // Edges may share a name (one transition from several modes): the mode
    // left tells them apart. (The first edge of a name and mode wins, as
    // it does when the automaton picks one.)
    let mut by_label: std::collections::HashMap<(&str, &str), usize> = std::collections::HashMap::new();
    for e in &a.edges {
        by_label.entry((&e.name, &a.modes[e.from].name)).or_insert(e.spec);
    }
    for ev in &trace.events {
        let (Some(label), from) = (ev.label, &*ev.from.name) else {
            continue;
        };
        if let Some(r) = by_label.get(&(label, from)).and_then(|&k| out.get_mut(k)) {
            r.fired += 1;
            r.first_t.get_or_insert(ev.t);
            r.last_t = Some(ev.t);
        }
    }
    out
}

/// The report: `edges` in the summary, and a line per edge for a person,
/// with a note on each guard that never fired.
pub fn report(a: &Automaton, trace: &Trace<AutomatonMode>) -> ModelReport {
    let edges = edge_reports(a, trace);
    let mut human = Vec::new();
    const SHOWN: usize = 20;
    for r in edges.iter().take(SHOWN) {
        let when = match (r.first_t, r.last_t) {
            (Some(a), Some(b)) if r.fired > 1 => format!(", first at t = {a}, last at t = {b}"),
            (Some(a), _) => format!(" at t = {a}"),
            _ => String::new(),
        };
        let mut line = format!(
            "  edge {} ({} → {}, {}): fired {} time{}{when}",
            r.name,
            r.from,
            r.to,
            r.trigger,
            r.fired,
            if r.fired == 1 { "" } else { "s" }
        );
        if r.fired == 0 {
            line.push_str(&never_fired(r));
        }
        human.push(line);
    }
    if edges.len() > SHOWN {
        human.push(format!(
            "  … and {} more edges (see `edges` in --json)",
            edges.len() - SHOWN
        ));
    }
    let mut fields = serde_json::Map::new();
    fields.insert("edges".into(), serde_json::to_value(&edges).unwrap_or(Value::Null));
    // The final point by name, outputs included, for sweep records and
    // their quantiles.
    let mut values: serde_json::Map<String, Value> = a
        .variables
        .iter()
        .zip(&trace.y_final)
        .map(|(n, v)| (n.clone(), serde_json::json!(v)))
        .collect();
    if !a.outputs.is_empty() && trace.y_final.len() == a.variables.len() {
        let m = trace.mode_final.index;
        let mut out = vec![0.0; a.outputs.len()];
        a.eval_outputs(m, trace.t_final, &trace.y_final, &mut out);
        for (n, v) in a.outputs.iter().zip(out) {
            values.insert(n.clone(), serde_json::json!(v));
        }
    }
    let mut final_fields = serde_json::Map::new();
    final_fields.insert("values".into(), Value::Object(values));
    ModelReport {
        fields,
        final_fields,
        human,
        ..ModelReport::default()
    }
}

/// Why a guard may never have fired, in words.
fn never_fired(r: &EdgeReport) -> String {
    let other = match r.trigger {
        "rising" => "falling",
        "falling" => "rising",
        _ => "",
    };
    match (r.crossed_other_way, r.nearest) {
        (Some(n), _) if n > 0 => format!(
            "; its guard crossed zero {other} {n} time{} and is declared {}: check its sign or its kind",
            if n == 1 { "" } else { "s" },
            r.trigger
        ),
        (_, Some(None)) => "; its mode was never active".into(),
        (_, Some(Some(d))) => format!("; its guard never came nearer to zero than |g| = {d:.3e}"),
        _ => String::new(),
    }
}
