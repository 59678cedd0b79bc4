//! `run --out` streams `trajectory.csv` while the run goes: the bytes are
//! those of the in-memory CSV, and with `output.in_memory: false` a run of
//! ten million samples needs memory for none of them.

use hybridsim_io::report::run_scenario;
use hybridsim_io::scenario;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hybridsim"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hybridsim-streaming-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write_json(dir: &Path, name: &str, doc: &serde_json::Value) -> PathBuf {
    let file = dir.join(name);
    std::fs::write(&file, serde_json::to_vec(doc).unwrap()).unwrap();
    file
}

/// A relay automaton with two modes, sampled on a fine grid so that the
/// stream is handed over in many batches and the mode label changes inside
/// them.
fn relay(t_end: f64, output: serde_json::Value) -> serde_json::Value {
    serde_json::json!({
        "model": "automaton",
        "variables": [{"name": "T", "init": 20.0}, {"name": "energy", "init": 0.0}],
        "parameters": {"rate": 0.5, "ambient": 10.0, "heater": 30.0, "low": 18.0, "high": 22.0},
        "modes": [
            {"name": "on", "flow": {"T": "rate * (heater - T)", "energy": "1"}},
            {"name": "off, idle", "flow": {"T": "rate * (ambient - T)", "energy": "0"}}
        ],
        "edges": [
            {"name": "too_warm", "from": "on", "to": "off, idle", "guard": "T - high"},
            {"name": "too_cold", "from": "off, idle", "to": "on", "guard": "low - T"}
        ],
        "initial_mode": "on",
        "t_end": t_end,
        "output": output
    })
}

fn run_out(file: &Path, out: &Path) -> std::process::Output {
    bin()
        .args(["run", file.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap()
}

#[test]
fn the_streamed_csv_is_the_in_memory_csv_byte_for_byte() {
    let root = scratch("bytes");
    // 300 000 grid samples of 1 component: several batches of the CSV
    // thread, and a mode label with a comma (quoted) changing inside them.
    for output in [
        serde_json::json!({"dt": 0.01}),
        serde_json::json!({"dt": 0.01, "components": ["energy"]}),
        serde_json::json!({"dt": 0.01, "steps": false, "in_memory": false}),
    ] {
        let file = write_json(&root, "relay.json", &relay(3000.0, output.clone()));
        let out = root.join("out");
        let o = run_out(&file, &out);
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
        let streamed = std::fs::read(out.join("trajectory.csv")).unwrap();

        // The same run in memory, with its CSV written after the run.
        let mut kept = output.clone();
        kept.as_object_mut().unwrap().remove("in_memory");
        let file = write_json(&root, "kept.json", &relay(3000.0, kept));
        let report = run_scenario(&scenario::load(hybridsim_cli::registry(), &file).unwrap()).unwrap();
        let mut in_memory = Vec::new();
        report.write_csv(&mut in_memory).unwrap();
        assert!(report.trajectory.len() > 300_000);
        assert!(
            report.summary.events.len() > 100,
            "{} events",
            report.summary.events.len()
        );
        assert!(
            streamed == in_memory,
            "{output}: the streamed CSV differs from the in-memory one"
        );
    }
}

#[test]
fn a_run_that_keeps_no_samples_draws_only_the_figures_of_its_events() {
    let root = scratch("figures");
    let file = write_json(
        &root,
        "relay.json",
        &relay(50.0, serde_json::json!({"in_memory": false})),
    );
    let out = root.join("out");
    let o = run_out(&file, &out);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let has = |f: &str| out.join(f).is_file();
    assert!(has("trajectory.csv") && has("summary.json") && has("events.json"));
    assert!(has("modes.svg") && has("hybrid_time.svg"));
    assert!(!has("states.svg"), "a states figure without samples");
    // The supervisor, whose own figures mostly plot samples, keeps σ and s.
    let parking = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/parking-exact.json");
    let out = root.join("parking");
    let o = bin()
        .args(["run", parking.to_str().unwrap(), "--set", "output.in_memory=false"])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("sigma.svg").is_file() && out.join("flag.svg").is_file());
    assert!(!out.join("path.svg").exists() && !out.join("states.svg").exists());
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv.lines().count() > 100);
}

/// Runs `cmd` to its end; returns its exit code and its peak resident
/// memory in bytes (`wait4` reports that child's own, in kilobytes).
#[cfg(target_os = "linux")]
fn run_measured(cmd: &mut Command) -> (Option<i32>, u64) {
    // Reaped by `wait4` below, which std cannot do with the usage.
    #[allow(clippy::zombie_processes)]
    let child = cmd
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut status = 0;
    // SAFETY: waits for our own child; `usage` is written by the call.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = unsafe { libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as libc::pid_t);
    let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
    (code, usage.ru_maxrss as u64 * 1024)
}

#[test]
#[cfg(target_os = "linux")]
fn ten_million_samples_stream_to_csv_in_bounded_memory() {
    let root = scratch("ten-million");
    // y' = −y on a grid of 1e-6 over [0, 10]: 10⁷ + 1 samples. Kept, the
    // samples alone would take 10⁷ × 25 bytes = 250 MB.
    let doc = serde_json::json!({
        "model": "automaton",
        "variables": [{"name": "y", "init": 1.0}],
        "modes": [{"name": "decay", "flow": {"y": "-y"}}],
        "edges": [],
        "initial_mode": "decay",
        "t_end": 10.0,
        "solver": {"rtol": 1e-10, "atol": 1e-12},
        "output": {"dt": 1e-6, "steps": false, "in_memory": false}
    });
    let file = write_json(&root, "decay.json", &doc);
    let out = root.join("out");
    let (code, peak) = run_measured(bin().args(["run", file.to_str().unwrap(), "--out", out.to_str().unwrap()]));
    assert_eq!(code, Some(0));
    assert!(peak < 64 << 20, "peak RSS {} MB", peak >> 20);

    // Every row is there, and it is the solution: y = e^{−t}.
    use std::io::BufRead;
    let csv = std::io::BufReader::with_capacity(1 << 20, std::fs::File::open(out.join("trajectory.csv")).unwrap());
    let mut rows = 0u64;
    let mut worst = 0.0f64;
    for (k, line) in csv.lines().enumerate() {
        let line = line.unwrap();
        if k == 0 {
            assert_eq!(line, "t,j,kind,mode,y");
            continue;
        }
        rows += 1;
        // Check every 997th row, to keep the parse short.
        if k % 997 == 0 {
            let mut f = line.split(',');
            let t: f64 = f.next().unwrap().parse().unwrap();
            let y: f64 = f.nth(3).unwrap().parse().unwrap();
            worst = worst.max((y - (-t).exp()).abs());
        }
    }
    assert!(rows > 10_000_000, "{rows} rows");
    assert!(worst < 1e-8, "largest error against e^-t: {worst:e}");
    let _ = std::fs::remove_dir_all(&root);
}

/// A hand-written `LoadedModel` that does not stream while it runs: it
/// hands its samples to the stream after the run with `registry::replay`.
#[derive(Debug)]
struct OnlyRun(Box<dyn hybridsim_io::registry::LoadedModel>);

impl hybridsim_io::registry::LoadedModel for OnlyRun {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn state_names(&self) -> Vec<String> {
        self.0.state_names()
    }
    fn output_names(&self) -> Vec<String> {
        self.0.output_names()
    }
    fn unused_fields(&self) -> Vec<hybridsim_io::registry::FieldError> {
        self.0.unused_fields()
    }
    fn run(
        &self,
        request: &hybridsim_io::registry::RunRequest<'_>,
        stream: &mut dyn hybridsim::sink::Sink<serde_json::Value>,
    ) -> Result<hybridsim_io::registry::ModelRun, hybridsim::SetupError> {
        let mut run = self.0.run(request, &mut hybridsim::sink::Discard::default())?;
        if let Err(e) = hybridsim_io::registry::replay(&run.trace, stream) {
            run.trace.outcome = hybridsim::Outcome::output_error(run.trace.t_final, e);
        }
        Ok(run)
    }
}

#[test]
fn a_run_replayed_after_it_ends_streams_the_samples_it_would_have_streamed() {
    let root = scratch("replay");
    let file = write_json(&root, "relay.json", &relay(200.0, serde_json::json!({"dt": 0.01})));
    let s = scenario::load(hybridsim_cli::registry(), &file).unwrap();
    let names = s.model.state_names();
    // Taken out of the scenario to be wrapped (a Box<dyn LoadedModel>).
    let loaded = hybridsim_cli::registry()
        .find("automaton")
        .unwrap()
        .load(
            serde_json::from_slice::<serde_json::Value>(&std::fs::read(&file).unwrap())
                .map(|mut v| {
                    let o = v.as_object_mut().unwrap();
                    for k in ["model", "t_end", "output"] {
                        o.remove(k);
                    }
                    v
                })
                .unwrap(),
            &hybridsim_io::registry::LoadContext {
                t0: 0.0,
                t_end: 200.0,
                dir: None,
            },
        )
        .unwrap();
    let model = OnlyRun(loaded);
    use hybridsim_io::registry::LoadedModel;
    let mut csv = hybridsim_io::csv::CsvSink::new(Vec::new(), &names, model.dim()).unwrap();
    let request = hybridsim_io::registry::RunRequest {
        t0: 0.0,
        t_end: 200.0,
        options: &s.options,
        charts: true,
    };
    let run = model.run(&request, &mut csv).unwrap();
    let mut direct = Vec::new();
    let report = run_scenario(&s).unwrap();
    report.write_csv(&mut direct).unwrap();
    assert!(run.trace.trajectory.len() > 20_000);
    assert!(
        csv.into_inner() == direct,
        "the replayed samples differ from the run's CSV"
    );
}
