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
