//! All-or-none output under faults: an earlier output is replaced whole or
//! kept whole; a directory that is not an output is left alone; temporaries
//! of killed runs are cleaned up; a file-size limit mid-write changes
//! nothing.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hybridsim"))
}

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models/thermostat.json")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hybridsim-output-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// An earlier output: a summary.json that says "old", an events.json that
/// is a directory (which blocked the old per-file renames), and a stray file.
fn earlier_output(out: &Path) {
    std::fs::create_dir_all(out.join("events.json")).unwrap();
    std::fs::write(out.join("summary.json"), "old").unwrap();
    std::fs::write(out.join("stray.txt"), "old").unwrap();
}

#[test]
fn an_earlier_output_is_replaced_whole() {
    let root = scratch("replace");
    let out = root.join("out");
    earlier_output(&out);
    let o = bin()
        .args(["run", scenario().to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        names(&out),
        [
            "events.json",
            "states.png",
            "states.svg",
            "summary.json",
            "trajectory.csv"
        ]
    );
    assert!(out.join("events.json").is_file());
    assert_ne!(std::fs::read_to_string(out.join("summary.json")).unwrap(), "old");
    // Nothing left beside it.
    assert_eq!(names(&root), ["out"]);
}

#[test]
fn a_directory_that_is_not_an_output_is_left_alone() {
    let root = scratch("foreign");
    let out = root.join("mine");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "keep me").unwrap();
    let o = bin()
        .args(["run", scenario().to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("holds no earlier output"));
    assert_eq!(names(&out), ["notes.txt"]);
    assert_eq!(names(&root), ["mine"]);
}

#[test]
fn temporaries_of_killed_runs_are_removed_by_the_next_run() {
    let root = scratch("stale");
    let out = root.join("out");
    // A run with a pid that does not exist left its temporary behind.
    let stale = root.join(".out.hybridsim-tmp-4000000000-abcdef");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("summary.json"), "half").unwrap();
    let o = bin()
        .args(["run", scenario().to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(names(&root), ["out"]);
}

#[test]
#[cfg(target_os = "linux")]
fn a_file_size_limit_mid_write_leaves_the_earlier_output_whole() {
    use std::os::unix::process::CommandExt;
    let root = scratch("fsize");
    let out = root.join("out");
    earlier_output(&out);
    let before = names(&out);
    let mut cmd = bin();
    cmd.args(["run", scenario().to_str().unwrap(), "--out", out.to_str().unwrap()]);
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let limit = libc::rlimit {
                rlim_cur: 4096,
                rlim_max: 4096,
            };
            libc::setrlimit(libc::RLIMIT_FSIZE, &limit);
            // Without this the process dies of SIGXFSZ; with it the write fails.
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            Ok(())
        });
    }
    let o = cmd.output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(names(&out), before, "the earlier output is kept whole");
    assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), "old");
    assert_eq!(names(&root), ["out"], "no temporary is left behind");
}
