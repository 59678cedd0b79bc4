//! The `hybridsim` command as a user runs it.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hybridsim"))
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

fn scratch(name: &str) -> PathBuf {
    // A counter keeps directories of tests running in parallel apart.
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("hybridsim-cli-{}-{k}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn json_of(out: &Output) -> Value {
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON document")
}

#[test]
fn thermostat_scenario_completes_with_exit_code_0() {
    let out = run(&["run", repo("models/thermostat.json").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("completed"), "{text}");
}

#[test]
fn bouncing_ball_scenario_reports_zeno_with_exit_code_3() {
    let out = run(&["run", repo("models/bouncing-ball.json").to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(3));
    let doc = json_of(&out);
    assert_eq!(doc["outcome"]["status"], "zeno");
    let t_acc = doc["outcome"]["t_accumulation"].as_f64().unwrap();
    // The impacts accumulate at t1·(1 + e)/(1 − e), t1 = sqrt(2 h0/g) the
    // first impact (the file: h0 = 10, g = 9.81, e = 0.8); the estimate from
    // the last intervals' ratio is exact for geometric intervals.
    let (h0, g, e) = (10.0_f64, 9.81, 0.8);
    let t_closed = (2.0 * h0 / g).sqrt() * (1.0 + e) / (1.0 - e);
    assert!(
        (t_acc - t_closed).abs() < 1e-3,
        "t_accumulation {t_acc}, closed form {t_closed}"
    );
    assert!(doc["outcome"]["message"].as_str().unwrap().contains("Zeno"));
}

#[test]
fn json_summary_has_the_documented_fields() {
    let out = run(&["run", repo("models/thermostat.json").to_str().unwrap(), "--json"]);
    let doc = json_of(&out);
    assert_eq!(doc["outcome"]["status"], "completed");
    let events = doc["events"].as_array().unwrap();
    assert!(!events.is_empty());
    for e in events {
        for field in ["t", "j", "kind", "to"] {
            assert!(e.get(field).is_some(), "event without `{field}`: {e}");
        }
    }
    assert_eq!(events.first().unwrap()["to"], "off");
    assert_eq!(doc["final"]["t"], 20.0);
    assert_eq!(doc["final"]["x"].as_array().unwrap().len(), 1);
    for field in [
        "rhs_evals",
        "steps_accepted",
        "steps_rejected",
        "guard_evals",
        "jumps",
        "wall_s",
    ] {
        assert!(doc["stats"][field].is_number(), "stats without `{field}`");
    }
}

fn without_wall_time(mut doc: Value) -> Value {
    doc["stats"]["wall_s"] = Value::Null;
    doc
}

#[test]
fn two_runs_give_identical_json_apart_from_wall_time() {
    let path = repo("models/bouncing-ball.json");
    let a = without_wall_time(json_of(&run(&["run", path.to_str().unwrap(), "--json"])));
    let b = without_wall_time(json_of(&run(&["run", path.to_str().unwrap(), "--json"])));
    assert_eq!(serde_json::to_string(&a).unwrap(), serde_json::to_string(&b).unwrap());
}

#[test]
fn out_dir_gets_summary_events_and_trajectory() {
    let dir = scratch("out");
    let path = repo("models/thermostat.json");
    let out = run(&["run", path.to_str().unwrap(), "--out", dir.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let summary: Value = serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(without_wall_time(summary.clone()), without_wall_time(json_of(&out)));
    let events: Value = serde_json::from_slice(&std::fs::read(dir.join("events.json")).unwrap()).unwrap();
    assert_eq!(events, summary["events"]);
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,j,kind,mode,temperature"));
    let rows: Vec<&str> = lines.collect();
    assert!(rows.iter().any(|r| r.contains(",pre_jump,")) && rows.iter().any(|r| r.contains(",grid,")));
    // No temporary file is left behind.
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names.len(),
        10,
        "summary, events, trajectory, the states, modes and hybrid-time figures and the manifest: {names:?}"
    );
    // The manifest lists every other file: what a later run may replace.
    let mut listed: Vec<String> = std::fs::read_to_string(dir.join(".hybridsim-output"))
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    listed.sort();
    let mut others: Vec<String> = names.into_iter().filter(|n| n != ".hybridsim-output").collect();
    others.sort();
    assert_eq!(listed, others);
}

#[test]
fn unwritable_out_dir_fails_cleanly() {
    let dir = scratch("unwritable");
    let blocker = dir.join("not-a-dir");
    std::fs::write(&blocker, "a file").unwrap();
    let out = run(&[
        "run",
        repo("models/thermostat.json").to_str().unwrap(),
        "--out",
        blocker.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot write"));
    assert_eq!(std::fs::read_to_string(&blocker).unwrap(), "a file");
}

/// Writes `text` as a scenario, runs it, and returns (exit code, stderr).
fn run_bad(name: &str, text: &str) -> (Option<i32>, String, PathBuf) {
    let dir = scratch(name);
    let file = dir.join("scenario.json");
    std::fs::write(&file, text).unwrap();
    let out_dir = dir.join("out");
    let out = run(&["run", file.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert!(!out_dir.exists(), "bad input must not create output");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        file,
    )
}

const BALL: &str =
    r#"{"model": "bouncing-ball", "gravity": 9.81, "restitution": 0.8, "x0": [10.0, 0.0], "t_end": 20.0}"#;

fn assert_bad(name: &str, text: &str, field: &str) {
    let (code, stderr, file) = run_bad(name, text);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains(file.to_str().unwrap()),
        "the message must name the file: {stderr}"
    );
    assert!(stderr.contains(field), "the message must name `{field}`: {stderr}");
}

#[test]
fn missing_field_is_bad_input() {
    assert_bad("missing", &BALL.replace(r#", "t_end": 20.0"#, ""), "t_end");
}

#[test]
fn missing_model_parameter_is_bad_input() {
    assert_bad("missing-gravity", &BALL.replace(r#""gravity": 9.81, "#, ""), "gravity");
}

#[test]
fn wrong_type_is_bad_input() {
    assert_bad("type", &BALL.replace("9.81", r#""strong""#), "gravity");
}

#[test]
fn negative_tolerance_is_bad_input() {
    assert_bad(
        "rtol",
        &BALL.replace("}", r#", "solver": {"rtol": -1e-6}}"#),
        "solver.rtol",
    );
}

#[test]
fn unknown_model_is_bad_input() {
    assert_bad("model", &BALL.replace("bouncing-ball", "pinball"), "model");
}

#[test]
fn nan_in_x0_is_bad_input() {
    assert_bad("nan", &BALL.replace("[10.0, 0.0]", "[NaN, 0.0]"), "x0");
}

#[test]
fn huge_number_in_x0_is_bad_input() {
    assert_bad("huge", &BALL.replace("[10.0, 0.0]", "[1e999, 0.0]"), "x0");
}

#[test]
fn unknown_field_is_bad_input() {
    assert_bad("unknown", &BALL.replace("}", r#", "gravityy": 1}"#), "gravityy");
}

#[test]
fn unknown_solver_field_is_bad_input() {
    assert_bad(
        "unknown-solver",
        &BALL.replace("}", r#", "solver": {"rtoll": 1e-6}}"#),
        "rtoll",
    );
}

#[test]
fn wrong_state_length_is_bad_input() {
    assert_bad("length", &BALL.replace("[10.0, 0.0]", "[10.0]"), "x0");
}

#[test]
fn restitution_out_of_range_is_bad_input() {
    assert_bad("restitution", &BALL.replace("0.8", "1.5"), "restitution");
}

#[test]
fn missing_file_is_bad_input() {
    let out = run(&["run", "/nonexistent/scenario.json"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/scenario.json"));
}

#[test]
fn output_grid_too_fine_for_memory_is_bad_input() {
    assert_bad(
        "output-grid",
        &BALL.replace("}", r#", "output": {"dt": 1e-300}}"#),
        "output.dt",
    );
}

const PARKING: &str = r#"{"model": "parking", "regulation": "exact",
  "candidates": {"grid": [[0.5, 1.0], [0.5, 1.0]]}, "p_true": [1.0, 1.0],
  "lambda": 0.5, "h": 0.1, "delta": 0.5, "pi0": 0.01, "x0": [1.0, 1.0, 0.5],
  "estimator_init": "plant", "t_end": 1.0}"#;

#[test]
fn parking_template_is_valid() {
    let file = scratch("parking-ok").join("scenario.json");
    std::fs::write(&file, PARKING).unwrap();
    let out = run(&["run", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn parking_lambda_of_2_is_bad_input() {
    assert_bad(
        "lambda",
        &PARKING.replace(r#""lambda": 0.5"#, r#""lambda": 2.0"#),
        "lambda",
    );
}

#[test]
fn parking_zero_hysteresis_is_bad_input() {
    assert_bad("parking-h", &PARKING.replace(r#""h": 0.1"#, r#""h": 0"#), "`h`");
}

#[test]
fn parking_empty_grid_is_bad_input() {
    assert_bad(
        "parking-grid",
        &PARKING.replace("[[0.5, 1.0], [0.5, 1.0]]", "[[], [0.5, 1.0]]"),
        "candidates.grid[0]",
    );
}

#[test]
fn parking_practical_without_r_star_is_bad_input() {
    assert_bad(
        "parking-r-star",
        &PARKING.replace(r#""exact""#, r#""practical""#),
        "r_star",
    );
}

#[test]
fn parking_negative_candidate_is_bad_input() {
    assert_bad(
        "negative-p",
        &PARKING.replace("[[0.5, 1.0], [0.5, 1.0]]", "[[0.5, -1.0], [0.5, 1.0]]"),
        "grid[0][1]",
    );
}

#[test]
fn parking_wrong_estimator_count_is_bad_input() {
    assert_bad(
        "estimators",
        &PARKING.replace(r#""plant""#, "[[0, 0, 0]]"),
        "estimator_init",
    );
}

#[test]
fn parking_p_true_off_the_grid_is_a_warning() {
    let dir = scratch("parking-warning");
    let file = dir.join("scenario.json");
    std::fs::write(
        &file,
        PARKING.replace(r#""p_true": [1.0, 1.0]"#, r#""p_true": [0.8, 1.0]"#),
    )
    .unwrap();
    let out = run(&["run", file.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let doc = json_of(&out);
    let warnings = doc["warnings"].as_array().unwrap();
    assert!(
        warnings.iter().any(|w| w.as_str().unwrap().contains("not a candidate")),
        "{warnings:?}"
    );
}

#[test]
fn golden_run_of_the_exact_parking_scenario() {
    let golden: Value =
        serde_json::from_slice(&std::fs::read(repo("tests/golden/parking-exact.json")).unwrap()).unwrap();
    let out = run(&["run", repo("models/parking-exact.json").to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let doc = json_of(&out);
    // The golden file predates the long-horizon representation; its change
    // of variables is a jump of the simulation's coordinates, not an event of
    // the paper's system, so it is left out of the comparison.
    let events: Vec<Value> = doc["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] != "change_of_variables")
        .cloned()
        .collect();
    let events = events.as_slice();
    let want = golden["events"].as_array().unwrap();
    let kinds = |v: &[Value]| {
        v.iter()
            .map(|e| e["kind"].as_str().unwrap().to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(kinds(events), kinds(want), "event kinds and order");
    for (k, (e, w)) in events.iter().zip(want).enumerate() {
        assert_eq!(e["to"]["sigma"], w["sigma"], "event {k}: σ");
        assert_eq!(e["to"]["s"], w["s"], "event {k}: s");
        let (te, tw) = (e["t"].as_f64().unwrap(), w["t"].as_f64().unwrap());
        assert!((te - tw).abs() < 1e-6, "event {k}: t = {te}, golden {tw}");
    }
    assert_eq!(doc["switches"], golden["switches"]);
}

#[test]
fn parking_out_dir_gets_its_figures_as_svg_and_png() {
    let dir = scratch("parking-figures");
    let out = run(&[
        "run",
        repo("models/parking-exact.json").to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    for (stem, title) in [
        ("states", "Plant state"),
        ("sigma", "Selected candidate"),
        ("flag", "Regulation flag"),
        ("performance", "Performance signals"),
        ("path", "Path of the robot"),
    ] {
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains(title),
            "{stem}.svg lacks its title"
        );
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png is not a PNG");
        assert!(png.len() > 10_000, "{stem}.png looks empty");
    }
}

#[test]
fn fig4_command_writes_the_figure_the_paths_and_the_animation() {
    let dir = scratch("fig4");
    let out = run(&["fig4", "--out", dir.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json_of(&out);
    for law in ["exact", "practical"] {
        assert!(doc[law]["switches"].as_u64().is_some(), "{law}: switch count");
        assert!(
            doc[law]["entry_for_good"].as_f64().is_some(),
            "{law}: neighbourhood entry"
        );
        assert_eq!(doc[law]["final_sigma"].as_array().unwrap().len(), 2);
        for file in ["summary.json", "states.png", "sigma_path.svg", "performance.png"] {
            assert!(dir.join(law).join(file).exists(), "{law}/{file}");
        }
    }
    for file in [
        "fig4.svg",
        "fig4.png",
        "paths.svg",
        "paths.png",
        "animation.svg",
        "fig4.json",
    ] {
        assert!(dir.join(file).exists(), "{file}");
    }
    let anim = std::fs::read_to_string(dir.join("animation.svg")).unwrap();
    assert_eq!(
        anim.matches("<animateTransform").count(),
        4,
        "translate and rotate for two robots"
    );
    let summary: Value = serde_json::from_slice(&std::fs::read(dir.join("fig4.json")).unwrap()).unwrap();
    assert_eq!(summary, doc);
}

#[test]
fn fig4_rejects_a_grid_scenario() {
    let dir = scratch("fig4-grid");
    let out = run(&[
        "fig4",
        "--out",
        dir.join("out").to_str().unwrap(),
        "--exact",
        repo("models/parking-exact.json").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("box"));
}

const BOX_PARKING: &str = r#"{"model": "parking", "regulation": "exact",
  "candidates": {"box": [[0.1, 2.0], [0.1, 3.0]]}, "p_true": [1.0, 1.0],
  "lambda": 0.5, "h": 0.1, "delta": 0.5, "pi0": 0.01, "x0": [1.0, 1.0, 0.5],
  "estimator_init": "plant", "t_end": 1.0}"#;

#[test]
fn box_with_reversed_bounds_is_bad_input() {
    assert_bad(
        "box-bounds",
        &BOX_PARKING.replace("[0.1, 3.0]", "[3.0, 0.1]"),
        "candidates.box[1][1]",
    );
}

#[test]
fn box_with_wrong_shared_state_count_is_bad_input() {
    assert_bad(
        "box-init",
        &BOX_PARKING.replace(r#""plant""#, "[0, 0, 0]"),
        "estimator_init",
    );
}

#[test]
fn box_run_reports_sigma_in_the_box() {
    let dir = scratch("box-ok");
    let file = dir.join("scenario.json");
    std::fs::write(&file, BOX_PARKING).unwrap();
    let out = run(&["run", file.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json_of(&out);
    assert_eq!(doc["events"][0]["kind"], "initial");
    assert_eq!(
        doc["events"][0]["to"]["sigma"],
        json_of_str("[0.1, 0.1]"),
        "the tie at t = 0 goes to (a1, a2)"
    );
    assert_eq!(doc["box"], json_of_str("[[0.1, 2.0], [0.1, 3.0]]"));
}

fn json_of_str(s: &str) -> Value {
    serde_json::from_str(s).unwrap()
}

/// Writes `doc` into a fresh temporary file and runs `hybridsim run` on it.
fn run_doc(doc: &Value, extra: &[&str]) -> Output {
    let path = scratch("doc").join("scenario.json");
    std::fs::write(&path, serde_json::to_vec(doc).unwrap()).unwrap();
    let mut args = vec!["run", path.to_str().unwrap()];
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn terminal_edge_ends_the_run_with_exit_code_0_and_status_stopped() {
    let doc = serde_json::json!({
        "model": "automaton", "variables": [{"name": "x", "init": 0.0}],
        "modes": [{"name": "a", "flow": {"x": "1"}}],
        "edges": [{"name": "done", "from": "a", "to": "a", "guard": "x - 1.5", "terminal": true}],
        "initial_mode": "a", "t_end": 5.0
    });
    let out = run_doc(&doc, &["--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json_of(&out);
    assert_eq!(doc["outcome"]["status"], "stopped");
    assert_eq!(doc["outcome"]["by"], "done");
    // x = t reaches 1.5 at t = 1.5.
    assert!((doc["outcome"]["t"].as_f64().unwrap() - 1.5).abs() < 1e-9);
}

#[test]
fn a_bad_file_with_json_prints_one_invalid_document_listing_every_error() {
    let doc = serde_json::json!({
        "model": "automaton", "variables": [{"name": "temp", "init": 20.0}],
        "modes": [{"name": "a", "flow": {"temp": "tmp + 1"}}],
        "edges": [{"from": "a", "to": "b", "guard": "temp - 1"}],
        "initial_mode": "a", "t_end": 5.0
    });
    let out = run_doc(&doc, &["--json"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!out.stderr.is_empty(), "the message still goes to stderr");
    let doc = json_of(&out);
    assert_eq!(doc["outcome"]["status"], "invalid");
    let fields: Vec<&str> = doc["outcome"]["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["field"].as_str().unwrap())
        .collect();
    assert_eq!(fields, ["modes[0].flow.temp", "edges[0].to"]);
}

#[test]
fn a_closed_stdout_pipe_is_not_a_panic() {
    // The reader goes away before the summary is written (`… | head -c1`):
    // the run ends quietly (0 if the text fit in the pipe first, 141 for the
    // broken pipe), never with a panic (exit 101).
    let mut child = bin()
        .args(["run", repo("models/parking-exact.json").to_str().unwrap(), "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let code = out.status.code();
    assert!(
        matches!(code, Some(0) | Some(141)),
        "exit {code:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
}

#[test]
#[cfg(target_os = "linux")]
fn a_full_stdout_is_exit_1_with_a_message() {
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    let out = bin()
        .args(["run", repo("models/thermostat.json").to_str().unwrap(), "--json"])
        .stdout(full)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cannot write to standard output"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn the_trajectory_csv_names_the_mode_of_every_sample() {
    let dir = scratch("modes");
    let out = run(&[
        "run",
        repo("models/automaton-thermostat.json").to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let events: Value = serde_json::from_slice(&std::fs::read(dir.join("events.json")).unwrap()).unwrap();
    let events = events.as_array().unwrap();
    assert!(events.len() > 3);
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,j,kind,mode,T"));
    let mut rows = 0;
    for row in lines {
        let f: Vec<&str> = row.split(',').collect();
        let j: usize = f[1].parse().unwrap();
        // Before the first jump the mode is the first event's `from`; after
        // jump j it is event j's `to`.
        let expected = if j == 0 {
            &events.first().unwrap()["from"]
        } else {
            &events.get(j - 1).unwrap()["to"]
        };
        assert_eq!(f[3], expected.as_str().unwrap(), "row {row}");
        rows += 1;
    }
    assert!(rows > 10);
}

#[test]
fn output_components_select_the_csv_columns_by_name() {
    let dir = scratch("components");
    let mut doc: Value = serde_json::from_slice(&std::fs::read(repo("models/bouncing-ball.json")).unwrap()).unwrap();
    doc["output"]["components"] = serde_json::json!(["velocity"]);
    let file = dir.join("ball.json");
    std::fs::write(&file, serde_json::to_vec(&doc).unwrap()).unwrap();
    let out_dir = dir.join("out");
    let out = run(&["run", file.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    // The ball ends in Zeno behaviour: exit 3, the files written.
    assert_eq!(out.status.code(), Some(3), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(out_dir.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,j,kind,mode,velocity"));
    assert!(lines.all(|l| l.split(',').count() == 5));
    // An unknown name is bad input naming the field, with a suggestion.
    doc["output"]["components"] = serde_json::json!(["height", "velocty"]);
    std::fs::write(&file, serde_json::to_vec(&doc).unwrap()).unwrap();
    let out = run(&["run", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("output.components[1]") && stderr.contains("did you mean `velocity`"),
        "{stderr}"
    );
}

#[test]
fn event_states_keep_the_named_components_or_none() {
    let dir = scratch("event-states");
    let mut doc: Value = serde_json::from_slice(&std::fs::read(repo("models/bouncing-ball.json")).unwrap()).unwrap();
    let file = dir.join("ball.json");
    let events_of = |doc: &Value| {
        std::fs::write(&file, serde_json::to_vec(doc).unwrap()).unwrap();
        let out = run(&["run", file.to_str().unwrap(), "--json"]);
        json_of(&out)["events"].as_array().unwrap().clone()
    };
    let all = events_of(&doc);
    doc["output"]["event_states"] = serde_json::json!(["velocity"]);
    let some = events_of(&doc);
    doc["output"]["event_states"] = serde_json::json!("none");
    let none = events_of(&doc);
    assert!(all.len() > 10 && all.len() == some.len() && all.len() == none.len());
    for ((a, s), n) in all.iter().zip(&some).zip(&none) {
        assert_eq!(a["t"], s["t"]);
        assert_eq!(s["y_minus"], serde_json::json!([a["y_minus"][1]]));
        assert_eq!(s["y_plus"], serde_json::json!([a["y_plus"][1]]));
        assert!(n.get("y_minus").is_none() && n.get("y_plus").is_none());
    }
}

/// The ball's impact times from the JSON summary.
fn impacts(out: &Output) -> Vec<f64> {
    json_of(out)["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["t"].as_f64().unwrap())
        .collect()
}

#[test]
fn set_replaces_fields_on_every_kind_of_path() {
    let ball = repo("models/bouncing-ball.json");
    let ball = ball.to_str().unwrap();
    let g: f64 = 9.81;
    // A top-level field, an array element, a nested field (created), and a
    // JSON pointer: the impacts follow the closed form of the edited ball.
    let edited = |t_end: &str| {
        let set = ["restitution=0.5", "x0[0]=5", "solver.method=dop853", t_end];
        let mut args = vec!["run", ball, "--json"];
        args.extend(set.iter().flat_map(|s| ["--set", *s]));
        run(&args)
    };
    // `/t_end/` is the field "" of a number: an error naming the path.
    let out = edited("/t_end/=3");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/t_end/"));
    let out = edited("/t_end=3");
    // From 5 m with e = 0.5 the impacts accumulate at 3 t1 = 3.03 > 3: the
    // run completes at t_end = 3.
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let t1 = (2.0 * 5.0 / g).sqrt();
    let t = impacts(&out);
    let expected = (0..100)
        .take_while(|&k| t1 + 2.0 * 0.5 * t1 * (1.0 - 0.5f64.powi(k)) / 0.5 <= 3.0)
        .count();
    assert_eq!(t.len(), expected, "impacts before t = 3");
    for (k, tk) in t.iter().enumerate() {
        let exact = t1 + 2.0 * 0.5 * t1 * (1.0 - 0.5f64.powi(k as i32)) / 0.5;
        assert!((tk - exact).abs() < 1e-8, "impact {k}: {tk} vs {exact}");
    }
    // Nested arrays: a candidate of the box.
    let out = run(&[
        "run",
        repo("models/fig4-exact.json").to_str().unwrap(),
        "--validate",
        "--json",
        "--set",
        "candidates.box[0][1]=1.8",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(json_of(&out)["outcome"]["status"], "valid");
}

#[test]
fn set_errors_name_the_path() {
    let ball = repo("models/bouncing-ball.json");
    for (arg, expected) in [
        ("x0[7]=1", "x0[7]"),
        ("restitution.a=1", "restitution.a"),
        ("noequals", "PATH=VALUE"),
        ("x0[a]=1", "not an array index"),
        ("restitution=2", "restitution"),
    ] {
        let out = run(&["run", ball.to_str().unwrap(), "--set", arg]);
        assert_eq!(out.status.code(), Some(2), "{arg}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(expected), "{arg}: {stderr}");
    }
}

#[test]
fn validate_runs_nothing_and_a_scenario_can_come_from_stdin() {
    use std::io::Write as _;
    let out = run(&["run", repo("models/thermostat.json").to_str().unwrap(), "--validate"]);
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stdout).contains("valid"));
    let out = run(&[
        "run",
        repo("models/thermostat.json").to_str().unwrap(),
        "--validate",
        "--set",
        "t_end=-1",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let mut child = bin()
        .args(["run", "-", "--json", "--set", "t_end=5"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(&std::fs::read(repo("models/thermostat.json")).unwrap())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    let doc = json_of(&out);
    assert_eq!(doc["final"]["t"], 5.0);
    assert_eq!(doc["scenario"], "<stdin>");
}
