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

/// An earlier output, as a version before the manifest wrote it: a
/// summary.json that says "old", an events.json, a figure.
fn earlier_output(out: &Path) {
    std::fs::create_dir_all(out).unwrap();
    std::fs::write(out.join("summary.json"), "old").unwrap();
    std::fs::write(out.join("events.json"), "old").unwrap();
    std::fs::write(out.join("states.svg"), "old").unwrap();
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
            ".hybridsim-output",
            "events.json",
            "hybrid_time.png",
            "hybrid_time.svg",
            "modes.png",
            "modes.svg",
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
fn an_output_with_a_file_or_directory_of_the_users_is_left_alone() {
    let root = scratch("users-file");
    let out = root.join("out");
    let run = |out: &Path| {
        bin()
            .args(["run", scenario().to_str().unwrap(), "--out", out.to_str().unwrap()])
            .output()
            .unwrap()
    };
    assert_eq!(run(&out).status.code(), Some(0));
    let written = names(&out);
    // hybridsim's own output is replaced, again and again.
    assert_eq!(run(&out).status.code(), Some(0));
    assert_eq!(names(&out), written);
    // A note of the user's in it, or a directory of theirs: refused with
    // exit 1 naming it, and nothing touched.
    for (entry, make) in [("notes.txt", false), ("mine/data.csv", true)] {
        let path = out.join(entry);
        if make {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        }
        std::fs::write(&path, "keep me").unwrap();
        let summary = std::fs::read(out.join("summary.json")).unwrap();
        let o = run(&out);
        assert_eq!(o.status.code(), Some(1), "{entry}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&format!("holds `{entry}`, which hybridsim did not write")),
            "{err}"
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "keep me");
        assert_eq!(
            std::fs::read(out.join("summary.json")).unwrap(),
            summary,
            "nothing touched"
        );
        assert_eq!(names(&root), ["out"]);
        if make {
            std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
        } else {
            std::fs::remove_file(&path).unwrap();
        }
    }
    // The same for an older output, which has no manifest.
    let old = root.join("old");
    earlier_output(&old);
    std::fs::write(old.join("stray.txt"), "keep me").unwrap();
    let o = run(&old);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("holds `stray.txt`"));
    assert_eq!(std::fs::read_to_string(old.join("summary.json")).unwrap(), "old");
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
    assert!(String::from_utf8_lossy(&o.stderr).contains("holds `notes.txt`, which hybridsim did not write"));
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

#[test]
#[cfg(target_os = "linux")]
fn sigint_at_any_moment_leaves_the_output_whole_or_absent_and_no_temporary() {
    // A run whose output takes a while to write (2e6 trajectory samples,
    // streamed to the temporary directory as the run goes), interrupted at
    // different moments: while simulating and streaming, while writing the
    // other files (either way the temporary is removed, exit 130), or after
    // (the output is complete).
    let root = scratch("sigint");
    let doc = serde_json::json!({
        "model": "thermostat", "rate": 0.5, "ambient": 10.0, "heater": 30.0, "low": 18.0, "high": 22.0,
        "x0": [20.0], "initial_mode": "on", "t_end": 200.0, "output": {"dt": 1e-4, "steps": false}
    });
    let file = root.join("long.json");
    std::fs::write(&file, serde_json::to_vec(&doc).unwrap()).unwrap();
    for (k, delay_ms) in [30u64, 150, 300, 600, 1200].into_iter().enumerate() {
        let out = root.join(format!("out{k}"));
        let mut child = bin()
            .args(["run", file.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        // SAFETY: sends a signal to our own child.
        unsafe {
            libc::kill(child.id() as libc::pid_t, libc::SIGINT);
        }
        let status = child.wait().unwrap();
        // 130 while it wrote (or 0 if it had ended before the signal); the
        // library never ends the process, the command does.
        assert!(
            matches!(status.code(), Some(0 | 130)),
            "delay {delay_ms} ms: {status:?}"
        );
        if !out.exists() {
            assert_eq!(status.code(), Some(130), "delay {delay_ms} ms");
        }
        let leftovers: Vec<String> = names(&root).into_iter().filter(|n| n.contains(".hybridsim-")).collect();
        assert!(leftovers.is_empty(), "delay {delay_ms} ms: {leftovers:?}");
        if out.exists() {
            let have = names(&out);
            for f in ["events.json", "summary.json", "trajectory.csv"] {
                assert!(have.contains(&f.to_string()), "delay {delay_ms} ms: {have:?}");
            }
        }
    }
}

/// Makes `dir` read-only for this process, also when it runs as root (for
/// whom permission bits do not count): the immutable attribute, which
/// root's writes obey too. Undone on drop.
struct ReadOnly<'a>(&'a Path);

impl<'a> ReadOnly<'a> {
    fn new(dir: &'a Path) -> Self {
        // SAFETY: geteuid has no preconditions.
        let root = unsafe { libc::geteuid() } == 0;
        let ok = if root {
            Command::new("chattr")
                .arg("+i")
                .arg(dir)
                .status()
                .is_ok_and(|s| s.success())
        } else {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o555)).is_ok()
        };
        assert!(ok, "could not make {} read-only", dir.display());
        ReadOnly(dir)
    }
}

impl Drop for ReadOnly<'_> {
    fn drop(&mut self) {
        let _ = Command::new("chattr").arg("-i").arg(self.0).status();
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(self.0, std::fs::Permissions::from_mode(0o755));
    }
}

#[test]
#[cfg(target_os = "linux")]
fn a_read_only_target_is_an_error_that_changes_nothing() {
    // On the clone's own file system (the immutable attribute needs ext4 or
    // the like; /tmp may be a tmpfs).
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("output-readonly-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let out = root.join("out");
    earlier_output(&out);
    let before = names(&out);
    let o = {
        let _guard = ReadOnly::new(&root);
        bin()
            .args(["run", scenario().to_str().unwrap(), "--out", out.to_str().unwrap()])
            .output()
            .unwrap()
    };
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(root.to_str().unwrap()),
        "the message names the place: {stderr}"
    );
    assert_eq!(names(&out), before, "the earlier output is kept whole");
    assert_eq!(names(&root), ["out"], "no temporary is left behind");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn two_writes_stop_by_their_own_cancel_only() {
    use hybridsim_io::publish::{publish_with, Cancel};
    use hybridsim_io::report::Content;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let root = scratch("cancel");
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let cancelled = Cancel::when(move || flag.load(Ordering::SeqCst));
    stop.store(true, Ordering::SeqCst);
    let files = || vec![("summary.json".to_string(), Content::Bytes(b"{}".to_vec()))];
    // One write is asked to stop; another, at the same time, is not.
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(|| publish_with(&root.join("a"), &files(), cancelled.clone()));
        let b = s.spawn(|| publish_with(&root.join("b"), &files(), Cancel::never()));
        (a.join().unwrap(), b.join().unwrap())
    });
    assert_eq!(a.unwrap_err().kind(), std::io::ErrorKind::Interrupted);
    b.unwrap();
    assert_eq!(
        names(&root),
        ["b"],
        "the stopped write left nothing, the other is whole"
    );
    assert_eq!(names(&root.join("b")), [".hybridsim-output", "summary.json"]);
}
