//! Sweeps: the same bytes for any number of threads, shards that merge
//! into the whole, a resumed sweep that completes a killed one, bad sweep
//! files that name their field, and the library API.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hybridsim"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hybridsim-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// A sweep of the shipped ball: 6 restitutions × 5 random heights.
fn ball_sweep(dir: &Path) -> PathBuf {
    let file = dir.join("ball-sweep.json");
    let doc = json!({
        "base": repo("models/bouncing-ball.json"),
        "vary": [
            {"path": "restitution", "linspace": [0.3, 0.8, 6]},
            {"path": "x0[0]", "uniform": [1.0, 20.0], "n": 5}
        ],
        "seed": 11
    });
    std::fs::write(&file, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
    file
}

fn sweep(file: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut cmd = bin();
    cmd.args(["sweep", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    cmd.args(extra);
    cmd.output().unwrap()
}

fn runs(out: &Path) -> String {
    std::fs::read_to_string(out.join("runs.jsonl")).unwrap()
}

#[test]
fn a_sweep_gives_the_same_bytes_for_one_and_two_threads_and_every_record_is_right() {
    let dir = scratch("jobs");
    let file = ball_sweep(&dir);
    let (one, two) = (dir.join("one"), dir.join("two"));
    assert!(sweep(&file, &one, &["--jobs", "1"]).status.success());
    assert!(sweep(&file, &two, &["--jobs", "2"]).status.success());
    assert_eq!(runs(&one), runs(&two));
    let records: Vec<Value> = runs(&one).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(records.len(), 30);
    let g = 9.81;
    for (i, r) in records.iter().enumerate() {
        assert_eq!(r["run"], i);
        // The product order: restitution slowest, height fastest.
        let e = 0.3 + 0.1 * (i / 5) as f64;
        assert!((r["set"]["restitution"].as_f64().unwrap() - e).abs() < 1e-12);
        let h0 = r["set"]["x0[0]"].as_f64().unwrap();
        assert!((1.0..=20.0).contains(&h0));
        // Each run is the ball it says: the Zeno accumulation time, where
        // it is reached within t_end = 20, against its closed form.
        let t_acc = (2.0 * h0 / g).sqrt() * (1.0 + e) / (1.0 - e);
        if r["status"] == "zeno" {
            let msg = r["message"].as_str().unwrap();
            let near: f64 = msg.rsplit("near t = ").next().unwrap().parse().unwrap();
            assert!((near - t_acc).abs() < 1e-3 * t_acc, "run {i}: {near} vs {t_acc}");
        } else {
            assert_eq!(r["status"], "completed");
            assert!(t_acc > 20.0 * 0.99, "run {i} completed but accumulates at {t_acc}");
        }
    }
    // The figures: the histogram of jump counts (the ball reports no
    // switches) and the scatter against the first varied field.
    for stem in ["sweep_counts", "sweep_scatter"] {
        let svg = std::fs::read_to_string(one.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.starts_with("<svg"), "{stem}.svg");
        assert_eq!(
            &std::fs::read(one.join(format!("{stem}.png"))).unwrap()[..4],
            b"\x89PNG"
        );
    }
    assert!(std::fs::read_to_string(one.join("sweep_scatter.svg"))
        .unwrap()
        .contains("restitution"));
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(one.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["runs"], 30);
    let counted: u64 = summary["by_status"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(counted, 30);
}

#[test]
fn three_shards_in_separate_processes_merge_into_the_whole_sweep() {
    let dir = scratch("shards");
    let file = ball_sweep(&dir);
    let whole = dir.join("whole");
    assert!(sweep(&file, &whole, &[]).status.success());
    let mut shard_dirs = Vec::new();
    for k in 1..=3 {
        let d = dir.join(format!("shard{k}"));
        assert!(sweep(&file, &d, &["--shard", &format!("{k}/3"), "--jobs", "1"])
            .status
            .success());
        shard_dirs.push(d);
    }
    let merged = dir.join("merged");
    let mut cmd = bin();
    cmd.arg("merge");
    cmd.args(&shard_dirs);
    cmd.args(["--out", merged.to_str().unwrap()]);
    assert!(cmd.output().unwrap().status.success());
    assert_eq!(runs(&merged), runs(&whole));
}

#[test]
fn a_resumed_sweep_completes_a_killed_one_without_duplicates() {
    let dir = scratch("resume");
    let file = ball_sweep(&dir);
    let whole = dir.join("whole");
    assert!(sweep(&file, &whole, &[]).status.success());
    let text = runs(&whole);
    // A killed sweep leaves a prefix of its records, the last one perhaps
    // cut short.
    let killed = dir.join("killed");
    std::fs::create_dir_all(&killed).unwrap();
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    let mut prefix: String = lines[..11].concat();
    prefix.push_str(&lines[11][..lines[11].len() / 2]);
    std::fs::write(killed.join("runs.jsonl"), prefix).unwrap();
    let out = sweep(&file, &killed, &["--resume"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(runs(&killed), text);
}

#[test]
fn bad_sweep_files_name_their_field() {
    let dir = scratch("bad");
    let base = repo("models/bouncing-ball.json");
    let cases = [
        (
            json!({"base": base, "vary": [{"path": "x0[9]", "values": [1.0]}]}),
            "vary[0].path",
        ),
        (
            json!({"base": base, "vary": [{"path": "restitutoin", "values": [0.5]}]}),
            "vary[0].path",
        ),
        (
            json!({"base": base, "vary": [{"path": "restitution", "linspace": [0.1, 0.5, 0]}]}),
            "vary[0].linspace",
        ),
        (
            json!({"base": base, "vary": [{"path": "x0[0]", "uniform": [1, 2], "n": 0}]}),
            "vary[0].n",
        ),
        (
            json!({"base": base, "seed": 1.5, "vary": [{"path": "x0[0]", "values": [1]}]}),
            "seed",
        ),
        (json!({"base": base, "vary": []}), "vary"),
        (
            json!({"base": base, "combine": "zip", "vary": [
            {"path": "x0[0]", "values": [1, 2]}, {"path": "restitution", "values": [0.5]}]}),
            "vary[1]",
        ),
        (json!({"vary": [{"path": "x0[0]", "values": [1]}]}), "base"),
    ];
    for (k, (doc, field)) in cases.iter().enumerate() {
        let file = dir.join(format!("bad{k}.json"));
        std::fs::write(&file, serde_json::to_vec(doc).unwrap()).unwrap();
        let out = sweep(&file, &dir.join(format!("out{k}")), &[]);
        assert_eq!(out.status.code(), Some(2), "case {k}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(&format!("field `{field}`")), "case {k}: {stderr}");
    }
}

#[test]
fn the_library_runs_a_sweep_with_a_callback_in_run_order() {
    use hybridsim_io::sweep;
    let dir = scratch("library");
    let file = ball_sweep(&dir);
    let plan = sweep::load(hybridsim_cli::registry(), &file).unwrap();
    assert_eq!(plan.len(), 30);
    let indices: Vec<usize> = (0..plan.len()).collect();
    let mut seen = Vec::new();
    sweep::run(&plan, &indices, 2, |rec| {
        seen.push(rec.run);
        Ok(())
    })
    .unwrap();
    assert_eq!(seen, indices);
}

#[test]
fn the_library_writes_the_sweep_directory_the_command_writes() {
    use hybridsim_io::sweep;
    let dir = scratch("library-dir");
    let file = ball_sweep(&dir);
    // The command's output, and the library's for the same plan.
    let by_command = dir.join("command");
    assert_eq!(sweep(&file, &by_command, &["--jobs", "2"]).status.code(), Some(0));
    let mut plan = sweep::load(hybridsim_cli::registry(), &file).unwrap();
    let by_library = dir.join("library");
    let mut calls = Vec::new();
    let options = sweep::RunOptions {
        jobs: 2,
        shard: (1, 1),
        resume: false,
    };
    let done = sweep::run_into_dir(&mut plan, &by_library, options, |p| calls.push((p.finished, p.total))).unwrap();
    assert_eq!(done.runs, 30);
    assert_eq!(
        calls,
        (1..=30).map(|k| (k, 30)).collect::<Vec<_>>(),
        "one call per run, in order"
    );
    assert_eq!(runs(&by_library), runs(&by_command));
    let summary = |d: &Path| {
        let mut v: Value = serde_json::from_slice(&std::fs::read(d.join("summary.json")).unwrap()).unwrap();
        for k in ["elapsed_s", "simulation_s", "per_run_s", "runs_per_s"] {
            v.as_object_mut().unwrap().remove(k);
        }
        v
    };
    assert_eq!(summary(&by_library), summary(&by_command));
    // Nothing half-written is left beside the files.
    let stray: Vec<_> = std::fs::read_dir(&by_library)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".tmp"))
        .collect();
    assert!(stray.is_empty(), "{stray:?}");
}

#[test]
fn the_shipped_box_sweeps_plan_ten_thousand_starts_in_the_stated_box() {
    use hybridsim_io::sweep;
    for law in ["exact", "practical"] {
        let plan = sweep::load(
            hybridsim_cli::registry(),
            &repo(&format!("models/sweeps/box-starts-{law}.json")),
        )
        .unwrap();
        assert_eq!(plan.len(), 10_000);
        let pi = std::f64::consts::PI;
        for row in &plan.runs {
            let x0: Vec<f64> = row[0].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            assert!(x0[0].abs() <= 2.0 && x0[1].abs() <= 2.0 && x0[2].abs() <= pi, "{x0:?}");
        }
        // The draws fill the box: each coordinate's mean is near the
        // centre (standard error about 0.012 for x1, x2 and 0.018 for θ).
        for c in 0..3 {
            let mean: f64 = plan.runs.iter().map(|r| r[0][c].as_f64().unwrap()).sum::<f64>() / 1e4;
            assert!(mean.abs() < 0.06, "{law}: mean of coordinate {c} is {mean}");
        }
    }
}

#[test]
fn trajectories_are_kept_only_when_asked() {
    let dir = scratch("keep");
    let doc = |keep: bool| {
        json!({
            "base": repo("models/bouncing-ball.json"),
            "vary": [{"path": "restitution", "values": [0.4, 0.5, 0.6]}],
            "keep": {"trajectory": keep}
        })
    };
    for keep in [false, true] {
        let file = dir.join(format!("keep-{keep}.json"));
        std::fs::write(&file, serde_json::to_vec(&doc(keep)).unwrap()).unwrap();
        let out = dir.join(format!("out-{keep}"));
        assert!(sweep(&file, &out, &[]).status.success());
        assert_eq!(out.join("trajectories").exists(), keep);
        if keep {
            for (i, line) in runs(&out).lines().enumerate() {
                let rec: Value = serde_json::from_str(line).unwrap();
                let csv = std::fs::read_to_string(out.join(format!("trajectories/run-{i}.csv"))).unwrap();
                // Each jump appears as its two limits; the record counts jumps.
                let post = csv.lines().filter(|l| l.contains(",post_jump,")).count();
                assert_eq!(post as u64, rec["jumps"].as_u64().unwrap(), "run {i}");
            }
        }
    }
    let bad = dir.join("bad.json");
    std::fs::write(
        &bad,
        serde_json::to_vec(&json!({"base": repo("models/bouncing-ball.json"),
        "vary": [{"path": "restitution", "values": [0.5]}], "keep": {"trajectory": "yes"}}))
        .unwrap(),
    )
    .unwrap();
    let out = sweep(&bad, &dir.join("out-bad"), &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("field `keep.trajectory`"));
}

#[test]
fn a_sweep_over_the_method_runs_each_stiff_method_it_names() {
    // models/sweeps/stiff-methods.json: Robertson with dosing, 3 methods ×
    // 3 tolerances. Every run completes with its own method and the same
    // 12 events (11 doses at 20·k and the threshold).
    let dir = scratch("stiff-methods");
    let out = dir.join("out");
    let o = sweep(&repo("models/sweeps/stiff-methods.json"), &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let records: Vec<Value> = runs(&out).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(records.len(), 9);
    for r in &records {
        assert_eq!(r["status"], "completed", "{r}");
        assert_eq!(r["stats"]["method"], r["set"]["solver.method"], "{r}");
        assert_eq!(r["jumps"], 12, "{r}");
        assert!(r["stats"]["lu_decompositions"].as_u64().unwrap() > 0, "{r}");
    }
}
