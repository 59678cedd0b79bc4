//! JSON automata as a language a user can trust (issue 22): nothing in a
//! file or an override is a silent no-op, every mistake of a file shows in
//! one pass, and guards that never fire say why.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn hybridsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hybridsim"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn scratch(name: &str) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("hybridsim-lang-{}-{k}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn tank() -> Value {
    serde_json::from_slice(&std::fs::read(repo("models/automaton-sump-tank.json")).unwrap()).unwrap()
}

/// Writes `doc` into a fresh directory as `name`.
fn write(doc: &Value, name: &str) -> PathBuf {
    let path = scratch(name).join(name);
    std::fs::write(&path, serde_json::to_vec_pretty(doc).unwrap()).unwrap();
    path
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn summary(out: &Output) -> Value {
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON document")
}

#[test]
fn a_misspelt_set_parameter_is_exit_2_with_a_suggestion() {
    let file = repo("models/automaton-sump-tank.json");
    for path in ["parameters.Qpp", "/parameters/Qpp"] {
        let out = hybridsim(&["run", file.to_str().unwrap(), "--set", &format!("{path}=0.02")]);
        assert_eq!(out.status.code(), Some(2), "{path}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains(path) && err.contains("did you mean `Qp`?"), "{err}");
        assert!(out.stdout.is_empty(), "no summary for a run that did not happen");
    }
    // The parameter spelt right is taken: the pump starts at the same time
    // (the inflow is unchanged) and drains faster, so it stops sooner.
    let out = hybridsim(&["run", file.to_str().unwrap(), "--set", "parameters.Qp=0.05", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let s = summary(&out);
    let stop = s["edges"][1]["first_t"].as_f64().unwrap();
    // Drained from 2 to 1 at (Qp − Qin)/A = 0.04 m/s after the start at 50 s.
    assert!((stop - 75.0).abs() < 1e-9, "{stop}");
}

#[test]
fn a_sweep_over_a_misspelt_parameter_fails_before_its_first_run() {
    let dir = scratch("sweep-misspelt");
    let sweep = json!({
        "base": repo("models/automaton-sump-tank.json"),
        "vary": [{"path": "parameters.Qpp", "values": [0.02, 0.03, 0.04]}]
    });
    let file = dir.join("sweep.json");
    std::fs::write(&file, sweep.to_string()).unwrap();
    let out_dir = dir.join("out");
    let out = hybridsim(&["sweep", file.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("vary[0].path") && stderr(&out).contains("Qpp"),
        "{}",
        stderr(&out)
    );
    assert!(!out_dir.join("runs.jsonl").exists(), "no run was made");
}

#[test]
fn an_unused_parameter_is_a_warning_that_strict_makes_an_error() {
    let mut doc = tank();
    doc["parameters"]["spare"] = json!(1.0);
    let file = write(&doc, "unused.json");
    let out = hybridsim(&["run", file.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let warnings = summary(&out)["warnings"].clone();
    assert!(
        warnings
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("parameters.spare")),
        "{warnings}"
    );
    let text = hybridsim(&["run", file.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("warning: field `parameters.spare`"));
    let strict = hybridsim(&["run", file.to_str().unwrap(), "--strict"]);
    assert_eq!(strict.status.code(), Some(2), "{}", stderr(&strict));
    assert!(stderr(&strict).contains("parameters.spare"));
    // Setting it from outside is an error even without --strict.
    let set = hybridsim(&["run", file.to_str().unwrap(), "--set", "parameters.spare=2"]);
    assert_eq!(set.status.code(), Some(2), "{}", stderr(&set));
}

#[test]
fn an_inert_variable_is_a_warning() {
    let mut doc = tank();
    doc["variables"]
        .as_array_mut()
        .unwrap()
        .push(json!({"name": "spare", "init": 1.0}));
    for m in doc["modes"].as_array_mut().unwrap() {
        m["flow"]["spare"] = json!("0");
    }
    let file = write(&doc, "inert.json");
    let out = hybridsim(&["run", file.to_str().unwrap(), "--strict"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("variable `spare` never changes"),
        "{}",
        stderr(&out)
    );
    // `cycles` has flow 0 too, but a reset changes it: no warning.
    assert!(!stderr(&out).contains("`cycles`"), "{}", stderr(&out));
}

#[test]
fn every_mistake_of_a_file_is_reported_in_one_pass() {
    let mut doc = tank();
    // A misspelt key, an unknown name in an expression and an unknown mode.
    let edges = doc["edges"].as_array_mut().unwrap();
    let guard = edges[0].as_object_mut().unwrap().remove("guard").unwrap();
    edges[0]["gaurd"] = guard;
    edges[1]["guard"] = json!("h_low - hh");
    edges[1]["to"] = json!("idel");
    edges[0]["reset"] = json!({"cycle": "cycles + 1"});
    doc["solver"] = json!({"rtoll": 1e-9});
    let file = write(&doc, "three.json");
    let out = hybridsim(&["run", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    for (field, hint) in [
        ("edges[0].gaurd", "did you mean `guard`?"),
        ("edges[1].guard", "did you mean `h`?"),
        ("edges[1].to", "did you mean `idle`?"),
        ("edges[0].reset.cycle", "did you mean `cycles`?"),
        ("solver.rtoll", "did you mean `rtol`?"),
    ] {
        let line = err.lines().find(|l| l.contains(&format!("`{field}`")));
        assert!(line.is_some_and(|l| l.contains(hint)), "{field}: {err}");
    }
    assert!(err.lines().all(|l| l.starts_with("error: ")), "{err}");
    // The same errors as JSON.
    let out = hybridsim(&["run", file.to_str().unwrap(), "--json"]);
    assert_eq!(summary(&out)["outcome"]["errors"].as_array().unwrap().len(), 5);
}

#[test]
fn a_wrong_type_is_reported_with_the_model_checks_after_it() {
    let mut doc = tank();
    doc["edges"][0]["priority"] = json!("high");
    doc["edges"][1]["from"] = json!("pumpin");
    let file = write(&doc, "types.json");
    let err = stderr(&hybridsim(&["run", file.to_str().unwrap()]));
    assert!(err.contains("edges[0].priority"), "{err}");
    assert!(err.contains("did you mean `pumping`?"), "{err}");
}

#[test]
fn a_guard_written_with_the_wrong_sign_says_so() {
    let mut doc = tank();
    // The level rises through h_high, so `h_high − h` falls through zero:
    // declared rising, it never fires.
    doc["edges"][0]["guard"] = json!("h_high - h");
    let file = write(&doc, "sign.json");
    let out = hybridsim(&["run", file.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let edge = &summary(&out)["edges"][0];
    assert_eq!(edge["fired"], 0);
    // Idle all run: h = 1.5 + 0.01 t crosses h_high once, at t = 50.
    assert_eq!(edge["crossed_other_way"], 1, "{edge}");
    let text = String::from_utf8_lossy(&hybridsim(&["run", file.to_str().unwrap()]).stdout).into_owned();
    assert!(
        text.contains("crossed zero falling 1 time and is declared rising"),
        "{text}"
    );
    // The pump's mode was never entered.
    assert!(
        text.contains("edge stop (pumping → idle, rising): fired 0 times; its mode was never active"),
        "{text}"
    );
}

#[test]
fn a_guard_that_never_comes_near_zero_gives_its_closest_approach() {
    let mut doc = tank();
    // The pump never starts: h rises from 1.5 to 6.5 at t_end = 500.
    doc["edges"][0]["guard"] = json!("h - 10");
    let file = write(&doc, "far.json");
    let s = summary(&hybridsim(&["run", file.to_str().unwrap(), "--json"]));
    let edge = &s["edges"][0];
    assert_eq!(edge["fired"], 0);
    assert_eq!(edge["crossed_other_way"], 0);
    let nearest = edge["nearest"].as_f64().unwrap();
    assert!((nearest - 3.5).abs() < 1e-9, "{nearest}");
}

#[test]
fn edge_counts_and_times_match_the_hand_check() {
    let file = repo("models/automaton-sump-tank.json");
    let s = summary(&hybridsim(&["run", file.to_str().unwrap(), "--json"]));
    // Starts at 50 + 150 k, stops at 100 + 150 k (k = 0, 1, 2).
    for (edge, first, last) in [(&s["edges"][0], 50.0, 350.0), (&s["edges"][1], 100.0, 400.0)] {
        assert_eq!(edge["fired"], 3, "{edge}");
        let tol = 1e-12 * 400.0 * 10.0;
        assert!((edge["first_t"].as_f64().unwrap() - first).abs() < tol, "{edge}");
        assert!((edge["last_t"].as_f64().unwrap() - last).abs() < tol, "{edge}");
    }
    assert_eq!(s["final"]["values"]["cycles"], 3.0);
}

#[test]
fn sweep_records_hold_each_edges_count_and_times() {
    let dir = scratch("sweep-edges");
    let inflows = [0.005, 0.01, 0.02];
    let sweep = json!({
        "base": repo("models/automaton-sump-tank.json"),
        "vary": [{"path": "parameters.Qin", "values": inflows}]
    });
    let file = dir.join("sweep.json");
    std::fs::write(&file, sweep.to_string()).unwrap();
    let out_dir = dir.join("out");
    let out = hybridsim(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = std::fs::read_to_string(out_dir.join("runs.jsonl")).unwrap();
    let mut firsts = Vec::new();
    for (line, q) in text.lines().zip(inflows) {
        let rec: Value = serde_json::from_str(line).unwrap();
        let start = &rec["fields"]["edges"][0];
        assert_eq!(start["name"], "start");
        // The pump first starts when 1.5 + q t reaches 2.
        let t = start["first_t"].as_f64().unwrap();
        assert!((t - 0.5 / q).abs() < 1e-9, "{rec}");
        firsts.push(t);
        assert!(rec["final"]["values"]["h"].is_number());
    }
    let summary: Value = serde_json::from_slice(&std::fs::read(out_dir.join("summary.json")).unwrap()).unwrap();
    let q = &summary["edges"]["start"]["first_t"];
    let (lo, hi) = (
        firsts.iter().copied().fold(f64::INFINITY, f64::min),
        firsts.iter().copied().fold(0.0, f64::max),
    );
    assert_eq!(q["min"].as_f64().unwrap(), lo);
    assert_eq!(q["max"].as_f64().unwrap(), hi);
    assert!(summary["final"]["h"]["median"].is_number(), "{summary}");
}

/// Runs `doc` (written next to `files`, each `(name, text)`) and returns
/// the summary, failing on a non-zero exit.
fn run_doc(doc: &Value, name: &str, files: &[(&str, &str)]) -> Value {
    let path = write(doc, name);
    for (f, text) in files {
        std::fs::write(path.parent().unwrap().join(f), text).unwrap();
    }
    let out = hybridsim(&["run", path.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    summary(&out)
}

fn events_named(s: &Value, name: &str) -> Vec<f64> {
    s["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] == name)
        .map(|e| e["t"].as_f64().unwrap())
        .collect()
}

/// 100·ε·|t|, the event-time resolution, with a factor for the bracket.
fn resolution(t: f64) -> f64 {
    4.0 * 100.0 * f64::EPSILON * t.abs().max(1.0)
}

#[test]
fn inputs_and_tables_match_their_closed_forms() {
    let doc = json!({
        "model": "automaton",
        "variables": [{"name": "x", "init": 0.0}, {"name": "z", "init": 0.0}, {"name": "w", "init": 0.0}],
        "inputs": {
            // A ramp to 2 at t = 1, then level: x = t² up to 1, then 1 + 2 (t − 1).
            "r": {"t": [0, 1, 3], "value": [0, 2, 2]},
            // A step from 0 to 1 at t = 1, held: z = max(t − 1, 0).
            "u": {"csv": "steps.csv", "column": "u", "interpolation": "hold"}
        },
        // w' = 1 + w up to w = 1 (w = eᵗ − 1, until ln 2), then 2.
        "tables": {"valve": {"x": [0, 1], "y": [1, 2]}},
        "modes": [{"name": "a", "flow": {"x": "r", "z": "u", "w": "valve(w)"}}],
        "edges": [
            {"name": "x2", "from": "a", "to": "a", "guard": "x - 2", "kind": "rising"},
            {"name": "u_up", "from": "a", "to": "a", "guard": "u - 0.5", "kind": "rising"},
            {"name": "w2", "from": "a", "to": "a", "guard": "w - 2", "kind": "rising"}
        ],
        "initial_mode": "a",
        "t_end": 3.0,
        "solver": {"rtol": 1e-12, "atol": 1e-12}
    });
    let s = run_doc(&doc, "inputs.json", &[("steps.csv", "t,u,w\n0,0,5\n1,1,6\n2,1,7\n")]);
    // Breakpoints after t0 are time events, hit exactly (that at t_end
    // too, as a timer's would be).
    assert_eq!(events_named(&s, "input"), vec![1.0, 2.0, 3.0]);
    // x = 1 + 2 (t − 1) = 2 at t = 1.5.
    let x2 = events_named(&s, "x2");
    assert!(x2.len() == 1 && (x2[0] - 1.5).abs() < resolution(1.5), "{x2:?}");
    // The held step of u crosses 0.5 at t = 1 (just after the breakpoint).
    let up = events_named(&s, "u_up");
    assert!(up.len() == 1 && (up[0] - 1.0).abs() < resolution(1.0), "{up:?}");
    let w2 = events_named(&s, "w2");
    let exact = 2f64.ln() + 0.5;
    assert!(w2.len() == 1 && (w2[0] - exact).abs() < 1e-9, "{w2:?} against {exact}");
    let x = &s["final"]["values"];
    assert!((x["x"].as_f64().unwrap() - 5.0).abs() < 1e-9, "{x}");
    assert!((x["z"].as_f64().unwrap() - 2.0).abs() < 1e-9, "{x}");
    assert!(
        (x["w"].as_f64().unwrap() - (1.0 + 2.0 * (3.0 - 2f64.ln()))).abs() < 1e-8,
        "{x}"
    );
}

#[test]
fn outputs_are_columns_values_and_names_in_guards_with_per_mode_definitions() {
    let dir = scratch("outputs");
    let mut doc = tank();
    // The outflow: Qin in idle, Qin − Qp when pumping (per mode), and the
    // power k·Qp² drawn only while pumping.
    doc["parameters"]["k"] = json!(1000.0);
    doc["outputs"] = json!({"net": "Qin", "power": "0"});
    doc["modes"][1]["outputs"] = json!({"net": "Qin - Qp", "power": "k * Qp^2"});
    doc["modes"][0]["flow"]["h"] = json!("net / A");
    doc["modes"][1]["flow"]["h"] = json!("net / A");
    // A guard on an output: power is 0.9 throughout pumping, so this
    // rising guard starts above zero in every pumping phase and never fires.
    doc["edges"].as_array_mut().unwrap().push(json!(
        {"name": "powered", "from": "pumping", "to": "pumping", "guard": "power - 0.5", "kind": "rising"}
    ));
    doc["output"] = json!({"dt": 10.0});
    let file = write(&doc, "outputs.json");
    let out = hybridsim(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        dir.join("o").to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let s = summary(&out);
    // The same events as the tank without outputs: the flows read the same.
    let edges = &s["edges"];
    assert_eq!(edges[0]["fired"], 3);
    assert!((edges[0]["first_t"].as_f64().unwrap() - 50.0).abs() < 1e-9);
    // power = 1000·0.03² = 0.9 in pumping: its guard is 0.4 from zero.
    assert_eq!(edges[2]["fired"], 0);
    assert!(
        (edges[2]["nearest"].as_f64().unwrap() - 0.4).abs() < 1e-12,
        "{}",
        edges[2]
    );
    // The CSV has the outputs after the states, per mode.
    let csv = std::fs::read_to_string(dir.join("o/trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), "t,j,kind,mode,h,cycles,net,power");
    let mut rows = 0;
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let (mode, net, power): (&str, f64, f64) = (cells[3], cells[6].parse().unwrap(), cells[7].parse().unwrap());
        let (want_net, want_power) = if mode == "pumping" {
            (0.01 - 0.03, 1000.0 * 0.03 * 0.03)
        } else {
            (0.01, 0.0)
        };
        assert!(
            (net - want_net).abs() < 1e-15 && (power - want_power).abs() < 1e-12,
            "{line}"
        );
        rows += 1;
    }
    assert!(rows > 50);
    assert!((s["final"]["values"]["net"].as_f64().unwrap() - 0.01).abs() < 1e-15);
    // `output.components` chooses outputs as well as states.
    let mut doc2 = doc.clone();
    doc2["output"]["components"] = json!(["h", "power"]);
    let file = write(&doc2, "components.json");
    let out = hybridsim(&["run", file.to_str().unwrap(), "--out", dir.join("p").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let header = std::fs::read_to_string(dir.join("p/trajectory.csv")).unwrap();
    assert_eq!(header.lines().next().unwrap(), "t,j,kind,mode,h,power");
}

#[test]
fn an_output_in_a_guard_fires_where_its_definition_does() {
    let mut doc = tank();
    doc["parameters"]["k"] = json!(0.5);
    doc["outputs"] = json!({"q": "k * h"});
    // q = 0.5·h reaches 1 when h = 2: the same instant as h − h_high.
    doc["edges"][0]["guard"] = json!("q - 1");
    let s = run_doc(&doc, "q.json", &[]);
    let start = &s["edges"][0];
    assert_eq!(start["fired"], 3);
    assert!((start["first_t"].as_f64().unwrap() - 50.0).abs() < 1e-9, "{start}");
    // h_high is no longer read: a warning, not a silent no-op.
    assert!(
        s["warnings"].to_string().contains("parameters.h_high"),
        "{}",
        s["warnings"]
    );
}

#[test]
fn a_global_clock_ticks_at_k_periods_whatever_the_modes_do() {
    // A PWM carrier every T sets the switch on; the duty timer of mode
    // `on` turns it off after D·T; the inductor current's own edge (into
    // `low` when it falls below i_low) changes the mode mid-period. The
    // carrier must tick at exactly k·T all the same.
    let doc = json!({
        "model": "automaton",
        "variables": [{"name": "i", "init": 0.0}],
        "parameters": {"V": 10.0, "R": 1.0, "L": 0.05, "T": 0.01, "D": 0.4, "i_low": 3.0},
        "modes": [
            {"name": "on", "flow": {"i": "(V - R * i) / L"}},
            {"name": "off", "flow": {"i": "-R * i / L"}},
            {"name": "low", "flow": {"i": "-R * i / L"}}
        ],
        "edges": [
            {"name": "carrier", "from": "*", "to": "on", "every": "T"},
            {"name": "duty", "from": "on", "to": "off", "after": "D * T"},
            {"name": "dip", "from": "off", "to": "low", "guard": "i_low - i", "kind": "rising"}
        ],
        "initial_mode": "on",
        "t_end": 0.2
    });
    let s = run_doc(&doc, "pwm.json", &[]);
    let ticks = events_named(&s, "carrier");
    let expected: Vec<f64> = (1..=20).map(|k| k as f64 * 0.01).collect();
    assert_eq!(ticks, expected, "bit for bit at k·T");
    // Each period's duty ends D·T after its tick.
    let duty = events_named(&s, "duty");
    assert_eq!(duty.len(), 20);
    for (k, t) in duty.iter().enumerate() {
        assert!((t - (k as f64 * 0.01 + 0.004)).abs() < 1e-15, "{t}");
    }
    // The current dips below i_low in some periods: the clock did not care.
    assert!(s["edges"][2]["fired"].as_u64().unwrap() > 0, "{}", s["edges"]);
}

#[test]
fn a_guarded_edge_from_every_mode_trips_from_whichever_is_active() {
    let mut doc = tank();
    // The inflow exceeds the pump: the level climbs while pumping too.
    doc["parameters"]["Qp"] = json!(0.005);
    doc["parameters"]["h_max"] = json!(3.0);
    doc["modes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"name": "tripped", "flow": {"h": "0", "cycles": "0"}}));
    doc["edges"].as_array_mut().unwrap().push(json!(
        {"name": "trip", "from": "*", "to": "tripped", "guard": "h - h_max", "kind": "rising", "terminal": true}
    ));
    let s = run_doc(&doc, "trip.json", &[]);
    assert_eq!(s["outcome"]["status"], "stopped", "{}", s["outcome"]);
    // Pumping from t = 50 at h = 2, rising at 0.005: h = 3 at t = 250.
    let trip = events_named(&s, "trip");
    assert!(trip.len() == 1 && (trip[0] - 250.0).abs() < 1e-9, "{trip:?}");
    assert_eq!(s["edges"][2]["from"], "*");
}

#[test]
fn bad_tables_inputs_and_outputs_name_their_field() {
    let mut doc = tank();
    doc["tables"] = json!({"valve": {"x": [0, 0], "y": [1, 2]}});
    doc["inputs"] = json!({"u": {"csv": "missing.csv"}, "v": {"t": [0, 1]}});
    doc["outputs"] = json!({"q": "k * h"});
    doc["modes"][1]["outputs"] = json!({"r": "h"});
    let file = write(&doc, "bad-tables.json");
    let err = stderr(&hybridsim(&["run", file.to_str().unwrap()]));
    for field in [
        "tables.valve",
        "inputs.u.csv",
        "inputs.v",
        "outputs.q",
        "modes[0].outputs",
    ] {
        assert!(err.contains(&format!("`{field}`")), "{field}: {err}");
    }
    assert!(
        err.contains("increase strictly") && err.contains("missing.csv"),
        "{err}"
    );
}

#[test]
fn figures_have_a_panel_per_drawn_column_with_the_events_on_each() {
    use hybridsim_io::{report, scenario};
    let mut doc = tank();
    doc["outputs"] = json!({"volume": "A * h"});
    let load = |doc: &Value| {
        scenario::parse(
            hybridsim_cli::registry(),
            Path::new("tank.json"),
            doc.to_string().as_bytes(),
        )
        .unwrap()
    };
    let r = report::run_scenario(&load(&doc)).unwrap();
    let states = &r.charts.iter().find(|(stem, _)| stem == "states").unwrap().1;
    let titles: Vec<&str> = states.panels.iter().map(|p| p.y_label.as_str()).collect();
    assert_eq!(titles, ["h", "cycles", "volume"]);
    for p in &states.panels {
        assert_eq!(p.markers.len(), 6, "{}", p.y_label);
        assert_eq!(p.series.len(), 1);
    }
    // `output.components` chooses what is drawn as well as written.
    doc["output"] = json!({"components": ["volume", "h"]});
    let r = report::run_scenario(&load(&doc)).unwrap();
    let states = &r.charts.iter().find(|(stem, _)| stem == "states").unwrap().1;
    let titles: Vec<&str> = states.panels.iter().map(|p| p.y_label.as_str()).collect();
    assert_eq!(titles, ["volume", "h"]);
}

#[test]
fn many_columns_share_panels_by_order_of_magnitude() {
    use hybridsim_io::{report, scenario};
    // Ten clocks: five of rate 1 (0..10) and five of rate 100 (0..1000).
    let names: Vec<String> = (0..10).map(|k| format!("c{k}")).collect();
    let variables: Vec<Value> = names.iter().map(|n| json!({"name": n, "init": 0.0})).collect();
    let flow: serde_json::Map<String, Value> = names
        .iter()
        .enumerate()
        .map(|(k, n)| (n.clone(), json!(if k < 5 { "1" } else { "100" })))
        .collect();
    let doc = json!({
        "model": "automaton", "variables": variables, "modes": [{"name": "m", "flow": flow}],
        "initial_mode": "m", "t_end": 9.0
    });
    let s = scenario::parse(
        hybridsim_cli::registry(),
        Path::new("clocks.json"),
        doc.to_string().as_bytes(),
    )
    .unwrap();
    let r = report::run_scenario(&s).unwrap();
    let states = &r.charts.iter().find(|(stem, _)| stem == "states").unwrap().1;
    let groups: Vec<usize> = states.panels.iter().map(|p| p.series.len()).collect();
    assert_eq!(
        groups,
        [5, 5],
        "{:?}",
        states.panels.iter().map(|p| &p.y_label).collect::<Vec<_>>()
    );
}

#[test]
fn the_guide_shows_what_the_command_prints() {
    let readme = std::fs::read_to_string(repo("book/src/getting-started.md")).unwrap();
    let at = readme
        .find("hybridsim run models/automaton-sump-tank.json\n")
        .expect("the guide's command");
    let block = &readme[at..];
    let start = block.find("```text\n").unwrap() + "```text\n".len();
    let shown = &block[start..start + block[start..].find("```").unwrap()];
    let out = Command::new(env!("CARGO_BIN_EXE_hybridsim"))
        .current_dir(repo(""))
        .args(["run", "models/automaton-sump-tank.json"])
        .output()
        .unwrap();
    let printed = String::from_utf8_lossy(&out.stdout);
    for line in shown.lines().filter(|l| !l.contains('…')) {
        assert!(
            printed.lines().any(|p| p == line),
            "line of the guide not printed: {line:?}\n{printed}"
        );
    }
}

#[test]
fn a_misspelt_function_or_table_gets_a_suggestion() {
    let mut doc = tank();
    doc["tables"] = json!({"valve": {"x": [0, 1], "y": [0, 1]}});
    doc["modes"][0]["flow"]["h"] = json!("valv(h) + sinn(h)");
    let file = write(&doc, "functions.json");
    let err = stderr(&hybridsim(&["run", file.to_str().unwrap()]));
    // The first unknown function of an expression is reported.
    assert!(err.contains("unknown function `valv`; did you mean `valve`?"), "{err}");
    doc["modes"][0]["flow"]["h"] = json!("valve(h) + sinn(h)");
    let file = write(&doc, "functions2.json");
    let err = stderr(&hybridsim(&["run", file.to_str().unwrap()]));
    assert!(err.contains("unknown function `sinn`; did you mean `sin`?"), "{err}");
}
