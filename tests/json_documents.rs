//! Every JSON document the command prints or writes has each key once: the
//! documents of every outcome, of an output directory and of a sweep, read
//! with the strict reader that rejects a repeated key. (Before, the
//! step-limit error carried `kind` twice.)

use hybridsim_io::strict;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hybridsim"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hybridsim-json-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Parses `bytes` as one document with duplicate keys rejected.
fn strict_document(what: &str, bytes: &[u8]) -> Value {
    strict::parse(bytes).unwrap_or_else(|(field, e)| {
        panic!(
            "{what}: {e} at {field:?}\n{}",
            String::from_utf8_lossy(bytes).chars().take(2000).collect::<String>()
        )
    })
}

/// A ball automaton with `edits` merged in.
fn ball(edits: Value) -> Value {
    let mut doc = json!({
        "model": "automaton",
        "variables": [{"name": "h", "init": 1.0}, {"name": "v", "init": 0.0}],
        "parameters": {"g": 9.81},
        "modes": [{"name": "fly", "flow": {"h": "v", "v": "-g"}}],
        "edges": [{"name": "bounce", "from": "fly", "to": "fly", "guard": "-h", "kind": "rising",
                   "reset": {"v": "-0.5 * v"}}],
        "initial_mode": "fly",
        "t_end": 5.0
    });
    if let (Value::Object(d), Value::Object(e)) = (&mut doc, edits) {
        d.extend(e);
    }
    doc
}

#[test]
fn every_document_of_every_outcome_has_each_key_once() {
    let dir = scratch("outcomes");
    let cases: Vec<(&str, Value)> = vec![
        ("completed", ball(json!({"t_end": 0.2}))),
        (
            "zeno",
            ball(
                json!({"edges": [{"name": "bounce", "from": "fly", "to": "fly", "guard": "min(-h, -v)",
                                   "kind": "jump_set", "reset": {"v": "-0.5 * v"}}]}),
            ),
        ),
        ("step_limit", ball(json!({"solver": {"max_steps": 3}}))),
        ("jump_limit", ball(json!({"events": {"max_jumps": 2}}))),
        (
            "non_finite",
            ball(json!({"modes": [{"name": "fly", "flow": {"h": "v", "v": "ln(h - 0.5)"}}]})),
        ),
        (
            "chattering",
            ball(json!({"edges": [{"name": "loop", "from": "fly", "to": "fly", "guard": "1", "kind": "jump_set"}]})),
        ),
        (
            "stopped",
            ball(
                json!({"edges": [{"name": "land", "from": "fly", "to": "fly", "guard": "-h", "kind": "rising",
                                   "terminal": true}]}),
            ),
        ),
        ("invalid", ball(json!({"initial_mode": "nowhere", "t_end": -1}))),
    ];
    for (name, doc) in cases {
        let file = dir.join(format!("{name}.json"));
        std::fs::write(&file, serde_json::to_vec(&doc).unwrap()).unwrap();
        let out = bin().args(["run", file.to_str().unwrap(), "--json"]).output().unwrap();
        let v = strict_document(name, &out.stdout);
        let status = v["outcome"]["status"].as_str().unwrap_or_default().to_string();
        let kind = v["outcome"]["error"]["kind"].as_str().unwrap_or_default().to_string();
        // Each case reaches the outcome it is named for.
        assert!(
            status == name || kind == name || (name == "non_finite" && kind.starts_with("non_finite")),
            "{name}: status {status}, error {kind}"
        );
        // And the output directory's documents.
        let out_dir = dir.join(format!("{name}-out"));
        let written = bin()
            .args(["run", file.to_str().unwrap(), "--out", out_dir.to_str().unwrap()])
            .output()
            .unwrap();
        if out_dir.is_dir() {
            for entry in std::fs::read_dir(&out_dir).unwrap() {
                let path = entry.unwrap().path();
                if path.extension().and_then(|e| e.to_str()) == Some("json") {
                    strict_document(&path.display().to_string(), &std::fs::read(&path).unwrap());
                }
            }
        } else {
            assert_eq!(name, "invalid", "{}", String::from_utf8_lossy(&written.stderr));
        }
    }
}

#[test]
fn every_record_of_a_sweep_has_each_key_once() {
    let dir = scratch("sweep");
    let base = dir.join("ball.json");
    std::fs::write(&base, serde_json::to_vec(&ball(json!({}))).unwrap()).unwrap();
    let sweep = dir.join("sweep.json");
    let doc = json!({
        "base": "ball.json",
        "vary": [{"path": "solver.max_steps", "values": [3, 100000]}]
    });
    std::fs::write(&sweep, serde_json::to_vec(&doc).unwrap()).unwrap();
    let out_dir = dir.join("out");
    let out = bin()
        .args(["sweep", sweep.to_str().unwrap(), "--out", out_dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out_dir.is_dir(), "{}", String::from_utf8_lossy(&out.stderr));
    let runs = std::fs::read_to_string(out_dir.join("runs.jsonl")).unwrap();
    assert_eq!(runs.lines().count(), 2);
    for line in runs.lines() {
        strict_document("runs.jsonl", line.as_bytes());
    }
    for entry in std::fs::read_dir(&out_dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) == Some("json") {
            strict_document(&path.display().to_string(), &std::fs::read(&path).unwrap());
        }
    }
}
