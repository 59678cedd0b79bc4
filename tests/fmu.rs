//! FMU import (FMI 2.0 and 3.0 Model Exchange) against closed forms and
//! against the same model as a JSON automaton, with the test FMUs of
//! `tests/fmu` built by `scripts/build_test_fmus.py` (gcc): every model in
//! both versions, every bad-FMU class, parameters checked by name, sweeps.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

const G: f64 = 9.81;

/// The test FMUs, built once per test binary.
fn fmus() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("hybridsim-test-fmus-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/build_test_fmus.py");
        let out = Command::new("python3")
            .arg(script)
            .arg(&dir)
            .output()
            .expect("python3 runs");
        assert!(
            out.status.success(),
            "building the test FMUs: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        dir
    })
}

fn fmu(name: &str, version: u8) -> PathBuf {
    fmus().join(format!("{name}-fmi{version}.fmu"))
}

fn scratch(name: &str) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("hybridsim-fmutest-{}-{k}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `hybridsim run --json` on `doc`, written beside nothing (the FMU
/// path is absolute).
fn run_doc(doc: &Value) -> Output {
    let dir = scratch("doc");
    let path = dir.join("scenario.json");
    std::fs::write(&path, doc.to_string()).unwrap();
    Command::new(env!("CARGO_BIN_EXE_hybridsim"))
        .args(["run", "--json"])
        .arg(&path)
        .output()
        .unwrap()
}

fn summary(doc: &Value) -> Value {
    let out = run_doc(doc);
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn event_times(s: &Value) -> Vec<f64> {
    s["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["t"].as_f64().unwrap())
        .collect()
}

/// The ball's impact times from `h0` at rest: `t1 = √(2 h0/g)`, then
/// flights of `2 eᵏ v1 / g`.
fn impacts(h0: f64, e: f64, t_end: f64) -> Vec<f64> {
    let t1 = (2.0 * h0 / G).sqrt();
    let v1 = G * t1;
    let mut out = vec![t1];
    let mut speed = e * v1;
    while out.len() < 50 {
        let next = out[out.len() - 1] + 2.0 * speed / G;
        if next > t_end {
            break;
        }
        out.push(next);
        speed *= e;
    }
    out
}

#[test]
fn the_ball_bounces_at_the_closed_form_impact_times_in_both_versions() {
    for version in [2, 3] {
        let doc = json!({"model": "fmu", "fmu": fmu("ball", version), "t_end": 2.0,
                          "solver": {"rtol": 1e-10, "atol": 1e-12}});
        let s = summary(&doc);
        let times = event_times(&s);
        let expected = impacts(1.0, 0.7, 2.0);
        assert_eq!(times.len(), expected.len(), "FMI {version}: {times:?}");
        for (t, x) in times.iter().zip(&expected) {
            assert!((t - x).abs() < 1e-9, "FMI {version}: impact at {t}, closed form {x}");
        }
        // Each event names its indicator (by index; in FMI 3 also by its
        // variable), and the reset is the FMU's.
        let name = if version == 2 { "z[0]" } else { "z[0] indicator_0" };
        for e in s["events"].as_array().unwrap() {
            assert_eq!(e["guards"], json!([name]));
            let (before, after) = (e["y_minus"][1].as_f64().unwrap(), e["y_plus"][1].as_f64().unwrap());
            assert!((after + 0.7 * before).abs() < 1e-12, "v⁺ = −e v⁻: {before} → {after}");
        }
    }
}

#[test]
fn parameters_and_start_values_reach_the_fmu_by_name() {
    for version in [2, 3] {
        // The impacts accumulate at t1 (1 + e)/(1 − e) = 3 t1 = 1.9157: the
        // run stops before.
        let doc = json!({"model": "fmu", "fmu": fmu("ball", version), "t_end": 1.8,
                          "parameters": {"e": 0.5}, "start": {"h": 2.0},
                          "solver": {"rtol": 1e-10, "atol": 1e-12}});
        let times = event_times(&summary(&doc));
        let expected = impacts(2.0, 0.5, 1.8);
        assert_eq!(times.len(), expected.len(), "FMI {version}: {times:?}");
        for (t, x) in times.iter().zip(&expected) {
            assert!((t - x).abs() < 1e-9, "FMI {version}: impact at {t}, closed form {x}");
        }
    }
}

#[test]
fn zeno_behaviour_of_an_fmu_is_detected_as_for_a_built_in_model() {
    for version in [2, 3] {
        let doc = json!({"model": "fmu", "fmu": fmu("ball", version), "t_end": 3.0,
                          "parameters": {"e": 0.5}, "start": {"h": 2.0},
                          "solver": {"rtol": 1e-10, "atol": 1e-12}});
        let out = run_doc(&doc);
        // Exit code 3: Zeno behaviour.
        assert_eq!(out.status.code(), Some(3), "{}", String::from_utf8_lossy(&out.stderr));
        let s: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(s["outcome"]["status"], "zeno", "FMI {version}: {}", s["outcome"]);
        let t1 = (2.0 * 2.0 / G).sqrt();
        let t_acc = s["outcome"]["t_accumulation"].as_f64().unwrap();
        assert!(
            (t_acc - 3.0 * t1).abs() < 1e-5,
            "FMI {version}: accumulation {t_acc}, closed form {}",
            3.0 * t1
        );
    }
}

#[test]
fn the_stair_steps_exactly_at_its_time_events_without_a_continuous_state() {
    for version in [2, 3] {
        let dir = scratch("stair");
        let doc = json!({"model": "fmu", "fmu": fmu("stair", version), "t_end": 5.5});
        let path = dir.join("s.json");
        std::fs::write(&path, doc.to_string()).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_hybridsim"))
            .arg("run")
            .arg(&path)
            .arg("--out")
            .arg(dir.join("out"))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let events: Value = serde_json::from_slice(&std::fs::read(dir.join("out/events.json")).unwrap()).unwrap();
        let times: Vec<f64> = events
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["t"].as_f64().unwrap())
            .collect();
        // Time events are hit exactly: the instants themselves.
        assert_eq!(times, vec![1.0, 2.0, 3.0, 4.0, 5.0], "FMI {version}");
        // The counter (an output) is ⌊t⌋ at every sample, by name.
        let csv = std::fs::read_to_string(dir.join("out/trajectory.csv")).unwrap();
        let mut lines = csv.lines();
        assert!(lines.next().unwrap().ends_with(",counter"), "a counter column, last");
        let mut rows = 0;
        for line in lines {
            // The mode column is quoted JSON with commas: the counter is the
            // last field, t and kind the first and third.
            let counter: f64 = line.rsplit(',').next().unwrap().parse().unwrap();
            let mut fields = line.split(',');
            let t: f64 = fields.next().unwrap().parse().unwrap();
            let j: f64 = fields.next().unwrap().parse().unwrap();
            // After j stairs the counter is j (so ⌊t⌋ between the events,
            // and the old value in the samples at t⁻ of each).
            assert_eq!(counter, j, "FMI {version}: counter at t = {t}, j = {j}");
            assert!(
                j == t.floor() || (j == t.floor() - 1.0 && t.fract() == 0.0),
                "j = {j} at t = {t}"
            );
            rows += 1;
        }
        assert!(rows > 10);
    }
}

#[test]
fn van_der_pol_agrees_with_the_same_equations_as_a_json_automaton() {
    let automaton = json!({
        "model": "automaton", "t_end": 10.0,
        "variables": [{"name": "x", "init": 2.0}, {"name": "y", "init": 0.0}],
        "parameters": {"mu": 1.0},
        "modes": [{"name": "run", "flow": {"x": "y", "y": "mu * (1 - x*x) * y - x"}}],
        "edges": [],
        "initial_mode": "run",
        "solver": {"rtol": 1e-10, "atol": 1e-12}
    });
    let reference = summary(&automaton);
    for version in [2, 3] {
        let doc = json!({"model": "fmu", "fmu": fmu("vanderpol", version), "t_end": 10.0,
                          "solver": {"rtol": 1e-10, "atol": 1e-12}});
        let s = summary(&doc);
        for (k, name) in ["x", "y"].iter().enumerate() {
            let a = s["final"]["x"][k].as_f64().unwrap();
            let b = reference["final"]["x"][k].as_f64().unwrap();
            assert!((a - b).abs() < 1e-8, "FMI {version}: {name}(10) = {a}, automaton {b}");
        }
    }
}

#[test]
fn stiff_methods_use_the_fmus_directional_derivatives() {
    for method in ["radau5", "rodas5p"] {
        let automaton = json!({
            "model": "automaton", "t_end": 10.0,
            "variables": [{"name": "x", "init": 2.0}, {"name": "y", "init": 0.0}],
            "parameters": {"mu": 1.0},
            "modes": [{"name": "run", "flow": {"x": "y", "y": "mu * (1 - x*x) * y - x"}}],
            "edges": [],
            "initial_mode": "run",
            "solver": {"method": method, "rtol": 1e-8, "atol": 1e-10}
        });
        let reference = summary(&automaton);
        for version in [2, 3] {
            let doc = json!({"model": "fmu", "fmu": fmu("vanderpol", version), "t_end": 10.0,
                              "solver": {"method": method, "rtol": 1e-8, "atol": 1e-10}});
            let s = summary(&doc);
            assert!(
                s["stats"]["jac_evals"].as_u64().unwrap() > 0,
                "{method}: {}",
                s["stats"]
            );
            // The Jacobian came from GetDirectionalDerivative: no flow
            // evaluations spent on its columns (differences would take one
            // per state, 2); Rodas5P's ∂f/∂t quotient takes one each (an
            // FMU does not say whether its flow reads t).
            let (jacs, extra) = (
                s["stats"]["jac_evals"].as_u64().unwrap(),
                s["stats"]["jac_rhs_evals"].as_u64().unwrap(),
            );
            let per_jacobian = if method == "rodas5p" { 1 } else { 0 };
            assert_eq!(extra, per_jacobian * jacs, "{method}: {}", s["stats"]);
            for k in 0..2 {
                let a = s["final"]["x"][k].as_f64().unwrap();
                let b = reference["final"]["x"][k].as_f64().unwrap();
                assert!(
                    (a - b).abs() < 1e-6,
                    "{method}, FMI {version}: {a} against the automaton's {b}"
                );
            }
        }
    }
}

#[test]
fn an_event_iteration_changes_the_discrete_state_twice_at_one_instant() {
    for version in [2, 3] {
        let doc = json!({"model": "fmu", "fmu": fmu("iteration", version), "t_end": 2.0});
        let s = summary(&doc);
        let times = event_times(&s);
        assert_eq!(times.len(), 1, "FMI {version}: one event, its iteration inside it");
        assert!((times[0] - 1.0).abs() < 1e-12, "x = t crosses 1 at t = 1: {}", times[0]);
        assert_eq!(s["events"][0]["from"]["d"], json!(0.0));
        assert_eq!(
            s["events"][0]["to"]["d"],
            json!(2.0),
            "d: 0 → 1 → 2 in one event iteration"
        );
    }
}

#[test]
fn terminate_simulation_ends_the_run_as_stopped() {
    for version in [2, 3] {
        let doc = json!({"model": "fmu", "fmu": fmu("terminate", version), "t_end": 2.0});
        let s = summary(&doc);
        assert_eq!(s["outcome"]["status"], "stopped", "FMI {version}");
        let t = s["outcome"]["t"].as_f64().unwrap();
        assert!((t - 0.5).abs() < 1e-12, "x = t crosses 0.5 at t = 0.5: {t}");
    }
}

/// A run of `doc` that must fail with exit 2, its stderr naming `expected`.
fn refused(doc: &Value, expected: &[&str]) {
    let out = run_doc(doc);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{doc}: {err}");
    for e in expected {
        assert!(err.contains(e), "stderr lacks {e:?}: {err}");
    }
}

#[test]
fn parameters_are_checked_against_the_model_description() {
    for version in [2, 3] {
        let ball = fmu("ball", version);
        let with = |section: &str, name: &str, value: Value| json!({"model": "fmu", "fmu": ball, "t_end": 1.0, section: {name: value}});
        refused(
            &with("parameters", "ee", json!(0.5)),
            &["parameters.ee", "did you mean `e`"],
        );
        refused(&with("parameters", "e", json!(1.5)), &["parameters.e", "at most 1"]);
        refused(
            &with("parameters", "h", json!(1.0)),
            &["parameters.h", "not `parameter`", "start"],
        );
        refused(&with("start", "g", json!(1.0)), &["start.g", "parameter"]);
        refused(
            &with("start", "der(h)", json!(1.0)),
            &["start.der(h)", "computed by the FMU"],
        );
        refused(
            &json!({"model": "fmu", "fmu": ball, "t_end": 1.0, "paramters": {}}),
            &["paramters"],
        );
    }
}

/// A zip's entries: name and bytes.
type Entries<'a> = Vec<(&'a str, Vec<u8>)>;

/// Writes a zip of `entries` (name, bytes) as `path`.
fn write_zip(path: &Path, entries: &[(&str, Vec<u8>)]) {
    let list: Vec<Value> = entries
        .iter()
        .map(|(n, b)| json!([n, b.iter().map(|&x| x as u32).collect::<Vec<_>>()]))
        .collect();
    let script = "import json, sys, zipfile\nentries = json.load(sys.stdin)\nwith zipfile.ZipFile(sys.argv[1], 'w') as z:\n    for name, data in entries:\n        z.writestr(name, bytes(data))\n";
    let mut child = Command::new("python3")
        .args(["-c", script])
        .arg(path)
        .stdin(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::io::Write::write_all(child.stdin.as_mut().unwrap(), Value::Array(list).to_string().as_bytes()).unwrap();
    assert!(child.wait().unwrap().success());
}

/// The entries of a built test FMU.
fn entries_of(path: &Path) -> Vec<(String, Vec<u8>)> {
    let script = "import json, sys, zipfile\nz = zipfile.ZipFile(sys.argv[1])\nprint(json.dumps([[i.filename, list(z.read(i))] for i in z.infolist()]))\n";
    let out = Command::new("python3").args(["-c", script]).arg(path).output().unwrap();
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    v.as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let bytes = e[1]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| b.as_u64().unwrap() as u8)
                .collect();
            (e[0].as_str().unwrap().to_string(), bytes)
        })
        .collect()
}

#[test]
fn every_bad_fmu_is_exit_2_naming_the_file_and_what_is_wrong() {
    let dir = scratch("bad");
    let good = entries_of(&fmu("ball", 2));
    let xml = String::from_utf8(
        good.iter()
            .find(|(n, _)| n == "modelDescription.xml")
            .unwrap()
            .1
            .clone(),
    )
    .unwrap();
    let binary = good.iter().find(|(n, _)| n.starts_with("binaries/")).unwrap().clone();
    let with_xml = |x: &str| {
        vec![
            ("modelDescription.xml", x.as_bytes().to_vec()),
            (binary.0.as_str(), binary.1.clone()),
        ]
    };
    // A library without the FMI functions.
    let empty_c = dir.join("empty.c");
    std::fs::write(&empty_c, "int nothing(void) { return 0; }\n").unwrap();
    let empty_so = dir.join("empty.so");
    assert!(Command::new("gcc")
        .args(["-shared", "-fPIC"])
        .arg(&empty_c)
        .arg("-o")
        .arg(&empty_so)
        .status()
        .unwrap()
        .success());
    let cases: Vec<(&str, Entries, &str)> = vec![
        (
            "no-description",
            vec![(binary.0.as_str(), binary.1.clone())],
            "no modelDescription.xml",
        ),
        (
            "malformed",
            with_xml("<fmiModelDescription fmiVersion=\"2.0\""),
            "malformed XML",
        ),
        (
            "version",
            with_xml(&xml.replace("fmiVersion=\"2.0\"", "fmiVersion=\"1.0\"")),
            "fmiVersion 1.0 is not supported",
        ),
        (
            "cosimulation",
            with_xml(&xml.replace(
                "<ModelExchange modelIdentifier=\"ball\"/>",
                "<CoSimulation modelIdentifier=\"ball\"/>",
            )),
            "Co-Simulation only",
        ),
        (
            "no-binary",
            vec![("modelDescription.xml", xml.as_bytes().to_vec())],
            "no binary for this platform",
        ),
        (
            "missing-function",
            vec![
                ("modelDescription.xml", xml.as_bytes().to_vec()),
                (binary.0.as_str(), std::fs::read(&empty_so).unwrap()),
            ],
            "has no function fmi2Instantiate",
        ),
        (
            "escape",
            vec![
                ("modelDescription.xml", xml.as_bytes().to_vec()),
                ("../escaped.txt", b"x".to_vec()),
            ],
            "leaves the archive",
        ),
        (
            "absolute",
            vec![
                ("modelDescription.xml", xml.as_bytes().to_vec()),
                ("/tmp/hybridsim-absolute.txt", b"x".to_vec()),
            ],
            "absolute path",
        ),
    ];
    for (name, entries, expected) in cases {
        let path = dir.join(format!("{name}.fmu"));
        write_zip(&path, &entries);
        let file = path.display().to_string();
        refused(&json!({"model": "fmu", "fmu": path, "t_end": 1.0}), &[&file, expected]);
    }
    assert!(!std::env::temp_dir().join("escaped.txt").exists());
    // Not a zip at all.
    let text = dir.join("text.fmu");
    std::fs::write(&text, "not a zip").unwrap();
    refused(
        &json!({"model": "fmu", "fmu": text, "t_end": 1.0}),
        &["text.fmu", "not a zip"],
    );
    // No such file.
    refused(
        &json!({"model": "fmu", "fmu": dir.join("nothing.fmu"), "t_end": 1.0}),
        &["nothing.fmu", "no such file"],
    );
}

#[test]
fn a_symbolic_link_in_the_archive_is_refused() {
    let dir = scratch("symlink");
    let path = dir.join("link.fmu");
    let good = entries_of(&fmu("ball", 3));
    let xml = good
        .iter()
        .find(|(n, _)| n == "modelDescription.xml")
        .unwrap()
        .1
        .clone();
    let script = "import sys, zipfile\nz = zipfile.ZipFile(sys.argv[1], 'w')\nz.writestr('modelDescription.xml', open(sys.argv[2], 'rb').read())\ni = zipfile.ZipInfo('binaries/link')\ni.create_system = 3\ni.external_attr = (0o120777 << 16)\nz.writestr(i, '/etc/passwd')\nz.close()\n";
    let xml_file = dir.join("md.xml");
    std::fs::write(&xml_file, xml).unwrap();
    assert!(Command::new("python3")
        .args(["-c", script])
        .arg(&path)
        .arg(&xml_file)
        .status()
        .unwrap()
        .success());
    refused(
        &json!({"model": "fmu", "fmu": path, "t_end": 1.0}),
        &["link.fmu", "symbolic link"],
    );
}

#[test]
fn a_sweep_runs_one_instance_per_run_in_parallel() {
    let dir = scratch("sweep");
    let base = json!({"model": "fmu", "fmu": fmu("ball", 2), "t_end": 1.2, "output": {"steps": false},
                       "solver": {"rtol": 1e-10, "atol": 1e-12}});
    std::fs::write(dir.join("base.json"), base.to_string()).unwrap();
    // Each below its accumulation time t1 (1 + e)/(1 − e) ≥ 1.35.
    let es = [0.5, 0.6, 0.7, 0.9];
    let sweep = json!({"base": "base.json", "vary": [{"path": "parameters.e", "values": es}]});
    std::fs::write(dir.join("sweep.json"), sweep.to_string()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_hybridsim"))
        .arg("sweep")
        .arg(dir.join("sweep.json"))
        .arg("--out")
        .arg(dir.join("out"))
        .args(["--jobs", "4"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let runs = std::fs::read_to_string(dir.join("out/runs.jsonl")).unwrap();
    let records: Vec<Value> = runs.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(records.len(), es.len());
    for (rec, e) in records.iter().zip(es) {
        assert_eq!(rec["status"], "completed");
        // Each run's impacts are its own e's: the runs did not share an instance.
        assert_eq!(
            rec["jumps"].as_u64().unwrap() as usize,
            impacts(1.0, e, 1.2).len(),
            "e = {e}: {rec}"
        );
    }
}

/// The start time reaches the FMU (FMPy #638): from t0 = 2.5 the stair's
/// initial event iteration sets the counter to 2 and announces t = 3; an
/// output grid whose points miss the events by an ulp (0.1·30 ≠ 3) shows
/// the counter after each event, never a second event.
#[test]
fn the_start_time_reaches_the_fmu_and_grid_points_beside_time_events_are_clean() {
    for version in [2, 3] {
        let doc = json!({"model": "fmu", "fmu": fmu("stair", version), "t0": 2.5, "t_end": 5.5,
                          "output": {"dt": 0.1, "steps": false}});
        let s = summary(&doc);
        assert_eq!(event_times(&s), vec![3.0, 4.0, 5.0], "FMI {version}");
        assert_eq!(
            s["events"][0]["from"]["counter"],
            json!(2.0),
            "FMI {version}: counter at t0 = 2.5"
        );
    }
}

/// A scalar `atol` is scaled by the states' nominal values (FMPy #588): the
/// FMU of nominal 100 with atol 1e-9 takes exactly the steps of the same
/// equations as an automaton with atol 1e-7 per state.
#[test]
fn a_scalar_atol_is_scaled_by_the_nominal_values() {
    let automaton = |atol: Value| {
        summary(&json!({
            "model": "automaton", "t_end": 10.0,
            "variables": [{"name": "x", "init": 2.0}, {"name": "y", "init": 0.0}],
            "parameters": {"mu": 1.0},
            "modes": [{"name": "run", "flow": {"x": "y", "y": "mu * (1 - x*x) * y - x"}}],
            "edges": [],
            "initial_mode": "run",
            "solver": {"rtol": 1e-12, "atol": atol}
        }))
    };
    let scaled = automaton(json!([1e-7, 1e-7]));
    let unscaled = automaton(json!(1e-9));
    for version in [2, 3] {
        let s = summary(&json!({"model": "fmu", "fmu": fmu("scaled", version), "t_end": 10.0,
                                 "solver": {"rtol": 1e-12, "atol": 1e-9}}));
        let steps = |s: &Value| s["stats"]["steps_accepted"].as_u64().unwrap();
        assert_eq!(steps(&s), steps(&scaled), "FMI {version}: the steps of atol 1e-7");
        assert!(steps(&unscaled) > steps(&s), "atol 1e-9 unscaled takes more steps");
    }
}

/// An error status from the FMU ends the run with an error naming the
/// function, its status and the time, and exit code 4.
#[test]
fn an_error_status_from_the_fmu_ends_the_run_naming_the_function_and_t() {
    for (version, function) in [(2, "fmi2GetDerivatives"), (3, "fmi3GetContinuousStateDerivatives")] {
        let out = run_doc(&json!({"model": "fmu", "fmu": fmu("failing", version), "t_end": 1.0}));
        assert_eq!(out.status.code(), Some(4), "{}", String::from_utf8_lossy(&out.stderr));
        let s: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(s["outcome"]["status"], "error");
        let message = s["outcome"]["message"].as_str().unwrap();
        assert!(message.contains(&format!("{function} returned Error")), "{message}");
        // The run stops at the first failing call, the first evaluation at
        // or after t = 0.5 (where the steps put it), and says when.
        let t = s["outcome"]["t"].as_f64().unwrap();
        assert!((0.5..1.0).contains(&t), "at t = {t}: {message}");
        assert!(message.contains(&format!("at t = {t}")), "{message}");
        assert!(
            s["final"]["t"].as_f64().unwrap() < 0.5,
            "the state kept is the last good one"
        );
    }
}
