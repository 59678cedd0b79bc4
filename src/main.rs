//! The `hybridsim` command.

use clap::{Parser, Subcommand};
use hybridsim_io::report::{run_into_dir, run_scenario};
use hybridsim_io::scenario;
use hybridsim_io::Error;
use std::path::PathBuf;
use std::process::ExitCode;

/// Simulate hybrid systems with exact event location.
///
/// Exit codes: 0 completed or stopped by a terminal jump, 1 output could not
/// be written, 2 bad input,
/// 3 Zeno behaviour or chattering, 4 the simulation failed.
#[derive(Parser)]
#[command(name = "hybridsim", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario file (JSON) and print a summary.
    Run {
        /// The scenario, e.g. models/bouncing-ball.json (`-`: read it from
        /// standard input).
        scenario: PathBuf,
        /// Replace one field first: PATH is a dotted path (x0[0], lambda,
        /// solver.rtol, candidates.box[0][1]) or a JSON pointer (/x0/0);
        /// VALUE is JSON, or else taken as a string. Repeatable.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        /// Check the scenario and exit (0 valid, 2 not); run nothing.
        #[arg(long)]
        validate: bool,
        /// Make the scenario's warnings (a parameter no expression reads, a
        /// variable that never changes and is never read) errors.
        #[arg(long)]
        strict: bool,
        /// Write summary.json, events.json and trajectory.csv into this directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Print the JSON summary to stdout instead of the human summary.
        #[arg(long)]
        json: bool,
    },
    /// Run a sweep: one base scenario with fields varied (lists, ranges,
    /// random draws), in parallel; writes runs.jsonl (a line per run, in
    /// run order, as they finish) and summary.json.
    Sweep {
        /// The sweep file (see `hybridsim_io::sweep`).
        sweep: PathBuf,
        /// Directory for runs.jsonl and summary.json.
        #[arg(long, value_name = "DIR", default_value = "out/sweep")]
        out: PathBuf,
        /// Threads (default: all cores). The output does not depend on it.
        #[arg(long, value_name = "N")]
        jobs: Option<usize>,
        /// Run only shard K of N (1-based): runs K−1, K−1+N, … — N array
        /// jobs of a batch scheduler cover the sweep; `merge` joins them.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Skip the runs already in DIR/runs.jsonl and append the rest.
        #[arg(long)]
        resume: bool,
    },
    /// Join the runs.jsonl of sweep shards into one directory.
    Merge {
        /// The shards' output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Directory for the joined runs.jsonl and summary.json.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Print the JSON Schema (draft 2020-12) of scenario files: the common
    /// fields and every built-in model's own, for editors and validators.
    Schema,
    /// Reproduce Fig. 4 of Hespanha, Liberzon and Morse (1999): exact and
    /// practical regulation over the box of candidates, side by side, both
    /// paths, and an animation (SVG with SMIL).
    Fig4 {
        /// Directory for fig4.svg/png, paths.svg/png, animation.svg, fig4.json
        /// and each run's outputs in exact/ and practical/.
        #[arg(long, value_name = "DIR", default_value = "out/fig4")]
        out: PathBuf,
        /// The exact-law scenario (default: the shipped models/fig4-exact.json).
        #[arg(long, value_name = "FILE")]
        exact: Option<PathBuf>,
        /// The practical-law scenario (default: the shipped models/fig4-practical.json).
        #[arg(long, value_name = "FILE")]
        practical: Option<PathBuf>,
        /// Print the comparison as JSON.
        #[arg(long)]
        json: bool,
    },
}

/// SIGINT and SIGTERM while an output directory is written. The handler
/// only sets a flag, which the library reads as its [`Cancel`]: the write
/// stops, its temporary directory goes, and the command ends with 130. The
/// handlers are installed only around writes (and restored after), so that
/// a signal during a run with nothing to clean up ends it as by default; a
/// signal the parent ignores (nohup, a background job) stays ignored.
mod signals {
    use hybridsim_io::publish::Cancel;
    use std::sync::atomic::{AtomicBool, Ordering};

    static SIGNALLED: AtomicBool = AtomicBool::new(false);

    #[cfg(unix)]
    extern "C" fn on_signal(_: libc::c_int) {
        SIGNALLED.store(true, Ordering::SeqCst);
    }

    /// The handlers while it lives.
    pub struct Guard {
        #[cfg(unix)]
        previous: [libc::sighandler_t; 2],
    }

    impl Guard {
        pub fn install() -> Self {
            SIGNALLED.store(false, Ordering::SeqCst);
            #[cfg(unix)]
            {
                let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
                // SAFETY: the handler only stores to an atomic, which is
                // async-signal-safe.
                let previous = unsafe {
                    [
                        libc::signal(libc::SIGINT, handler),
                        libc::signal(libc::SIGTERM, handler),
                    ]
                };
                for (signal, old) in [libc::SIGINT, libc::SIGTERM].into_iter().zip(previous) {
                    if old == libc::SIG_IGN {
                        // SAFETY: restores the ignored disposition.
                        unsafe {
                            libc::signal(signal, libc::SIG_IGN);
                        }
                    }
                }
                Guard { previous }
            }
            #[cfg(not(unix))]
            Guard {}
        }

        /// What the library's write checks.
        pub fn cancel(&self) -> Cancel {
            Cancel::when(|| SIGNALLED.load(Ordering::SeqCst))
        }

        /// Whether a signal came while it lived.
        pub fn signalled(&self) -> bool {
            SIGNALLED.load(Ordering::SeqCst)
        }
    }

    impl Drop for Guard {
        fn drop(&mut self) {
            #[cfg(unix)]
            // SAFETY: restores the handlers `install` replaced.
            unsafe {
                libc::signal(libc::SIGINT, self.previous[0]);
                libc::signal(libc::SIGTERM, self.previous[1]);
            }
        }
    }
}

/// Exit code of a command ended by SIGINT or SIGTERM (128 + SIGINT, as a
/// shell reports it).
const INTERRUPTED: u8 = 130;

/// Writes a line to stderr; a failure to write there is ignored (there is
/// nowhere left to report it), never a panic.
macro_rules! say_err {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

/// Writes `text` to stdout and flushes. A closed pipe (`… | head -c1`) ends
/// the run quietly with 141 (128 + SIGPIPE, as a shell reports it); any
/// other failure (a full disk, `> /dev/full`) with a message and 1.
fn print_out(text: &str) -> Result<(), ExitCode> {
    print_with(|w| w.write_all(text.as_bytes()))
}

/// Writes to a buffered stdout with `write`, then flushes; failures as in
/// [`print_out`].
fn print_with(write: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>) -> Result<(), ExitCode> {
    use std::io::Write as _;
    let mut out = std::io::BufWriter::with_capacity(1 << 16, std::io::stdout().lock());
    match write(&mut out).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(ExitCode::from(141)),
        Err(e) => {
            say_err!("error: cannot write to standard output: {e}");
            Err(ExitCode::from(1))
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            scenario,
            set,
            validate,
            strict,
            out,
            json,
        } => run(&scenario, &set, validate, strict, out.as_deref(), json),
        Command::Sweep {
            sweep,
            out,
            jobs,
            shard,
            resume,
        } => sweep_cmd(&sweep, &out, jobs, shard.as_deref(), resume),
        Command::Merge { dirs, out } => merge_cmd(&dirs, &out),
        Command::Schema => {
            let schema = hybridsim_io::schema::scenario_schema(hybridsim_cli::registry());
            let text = serde_json::to_string_pretty(&schema).unwrap_or_default() + "\n";
            print_out(&text).err().unwrap_or(ExitCode::SUCCESS)
        }
        Command::Fig4 {
            out,
            exact,
            practical,
            json,
        } => fig4(&out, exact.as_deref(), practical.as_deref(), json),
    }
}

fn fig4(
    out: &std::path::Path,
    exact: Option<&std::path::Path>,
    practical: Option<&std::path::Path>,
    json: bool,
) -> ExitCode {
    use hybridsim_hlm1999::fig4;
    let loaded = fig4::load(exact, fig4::EXACT, "models/fig4-exact.json")
        .and_then(|e| Ok((e, fig4::load(practical, fig4::PRACTICAL, "models/fig4-practical.json")?)))
        .and_then(|(e, p)| fig4::run(e, p));
    let fig = match loaded {
        Ok(f) => f,
        Err(e) => {
            say_err!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let signals = signals::Guard::install();
    let written = fig.write(out);
    if signals.signalled() {
        say_err!("interrupted");
        return ExitCode::from(INTERRUPTED);
    }
    drop(signals);
    if let Err(e) = written {
        say_err!("error: cannot write the results into {}: {e}", out.display());
        return ExitCode::from(1);
    }
    let text = if json {
        serde_json::to_string_pretty(&fig.summary()).unwrap_or_default() + "\n"
    } else {
        format!("{}  written to {}\n", fig.human(), out.display())
    };
    if let Err(code) = print_out(&text) {
        return code;
    }
    let worst = fig.exact.report.exit_code().max(fig.practical.report.exit_code());
    ExitCode::from(worst as u8)
}

/// With `--json`, a file that cannot run still gives one JSON document on
/// stdout: `{"outcome": {"status": "invalid", "errors": [...]}}`.
fn print_invalid(errors: Vec<serde_json::Value>) {
    let doc = serde_json::json!({"outcome": {"status": "invalid", "errors": errors}});
    // The exit code is 2 whatever happens to stdout.
    let _ = print_out(&(serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n"));
}

/// Writes every line of `message` to stderr as `error: line`, so that each
/// of a file's errors reads the same.
fn say_errors(message: &str) {
    for line in message.lines() {
        say_err!("error: {line}");
    }
}

fn run(
    path: &std::path::Path,
    set: &[String],
    validate: bool,
    strict: bool,
    out: Option<&std::path::Path>,
    json: bool,
) -> ExitCode {
    let mut overrides = Vec::with_capacity(set.len());
    for arg in set {
        match hybridsim_io::overrides::parse(arg) {
            Ok(o) => overrides.push(o),
            Err(message) => {
                say_err!("error: --set {message}");
                if json {
                    print_invalid(vec![
                        serde_json::json!({"file": null, "field": arg, "message": message}),
                    ]);
                }
                return ExitCode::from(2);
            }
        }
    }
    let loaded = scenario::load_with(hybridsim_cli::registry(), path, &overrides).and_then(|s| {
        if strict {
            s.strict()
        } else {
            Ok(s)
        }
    });
    let scenario = match loaded {
        Ok(s) => s,
        Err(e) => {
            say_errors(&e.to_string());
            if json {
                let file = e.file.display().to_string();
                print_invalid(
                    e.errors()
                        .map(|(field, kind)| serde_json::json!({"file": file, "field": field, "message": kind.to_string()}))
                        .collect(),
                );
            }
            return ExitCode::from(2);
        }
    };
    if validate {
        let text = if json {
            let warnings: Vec<String> = scenario.warnings.iter().map(ToString::to_string).collect();
            serde_json::json!({"outcome": {"status": "valid"}, "warnings": warnings}).to_string() + "\n"
        } else {
            let mut text = format!(
                "{}: valid ({}, {} states)\n",
                path.display(),
                scenario.model_name,
                scenario.model.dim()
            );
            for w in &scenario.warnings {
                text.push_str(&format!("  warning: {w}\n"));
            }
            text
        };
        return print_out(&text).err().unwrap_or(ExitCode::SUCCESS);
    }
    let report = match out {
        None => run_scenario(&scenario).map_err(Error::from),
        Some(dir) => {
            let signals = signals::Guard::install();
            let report = run_into_dir(&scenario, dir, signals.cancel());
            if signals.signalled() {
                // Either the write stopped (nothing written) or it was
                // complete when the signal came.
                let what = if report.is_ok() {
                    "the output is complete"
                } else {
                    "no output was written"
                };
                say_err!("interrupted: {what}");
                return ExitCode::from(INTERRUPTED);
            }
            report
        }
    };
    let report = match report {
        Ok(r) => r,
        Err(e) => {
            if let Error::Setup(setup) = &e {
                say_err!("error: {}: {setup}", path.display());
                if json {
                    let file = path.display().to_string();
                    print_invalid(vec![
                        serde_json::json!({"file": file, "field": null, "message": setup.to_string()}),
                    ]);
                }
            } else {
                say_err!("error: {e}");
            }
            return exit_code(&e);
        }
    };
    let printed = if json {
        // Streamed into a buffered stdout, never held as one string.
        print_with(|w| {
            serde_json::to_writer_pretty(&mut *w, &report.summary).map_err(std::io::Error::other)?;
            w.write_all(b"\n")
        })
    } else {
        print_out(&report.human)
    };
    if let Err(code) = printed {
        return code;
    }
    ExitCode::from(report.exit_code() as u8)
}

/// `K/N` with 1 ≤ K ≤ N.
fn parse_shard(s: &str) -> Option<(usize, usize)> {
    let (k, n) = s.split_once('/')?;
    let (k, n) = (k.trim().parse().ok()?, n.trim().parse().ok()?);
    (1 <= k && k <= n).then_some((k, n))
}

fn sweep_cmd(
    path: &std::path::Path,
    out: &std::path::Path,
    jobs: Option<usize>,
    shard: Option<&str>,
    resume: bool,
) -> ExitCode {
    use hybridsim_io::sweep;
    let mut plan = match sweep::load(hybridsim_cli::registry(), path) {
        Ok(p) => p,
        Err(e) => {
            say_errors(&e.to_string());
            return ExitCode::from(2);
        }
    };
    let shard = match shard.map(parse_shard) {
        None => (1, 1),
        Some(Some(s)) => s,
        Some(None) => {
            say_err!("error: --shard expects K/N with 1 ≤ K ≤ N, e.g. 2/8");
            return ExitCode::from(2);
        }
    };
    let jobs = jobs
        .filter(|&j| j > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    // A bar with ETA on a terminal; a line every 2 s otherwise (a log file).
    let bar = std::io::IsTerminal::is_terminal(&std::io::stderr()).then(|| {
        let bar = indicatif::ProgressBar::new(0);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {per_sec}, {eta} left") {
            bar.set_style(style);
        }
        bar
    });
    let mut last_report = std::time::Instant::now();
    let options = sweep::RunOptions { jobs, shard, resume };
    let done = sweep::run_into_dir(&mut plan, out, options, |p| {
        if let Some(bar) = &bar {
            bar.set_length(p.total as u64);
            bar.set_position(p.finished as u64);
        } else if last_report.elapsed().as_secs_f64() >= 2.0 || p.finished == p.total {
            last_report = std::time::Instant::now();
            let rate = p.finished as f64 / p.elapsed_s.max(1e-9);
            let eta = (p.total - p.finished) as f64 / rate.max(1e-9);
            say_err!(
                "sweep: {}/{} runs, {rate:.1} runs/s, about {eta:.0} s left",
                p.finished,
                p.total
            );
        }
    });
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    match done {
        Ok(done) => {
            say_err!("sweep: {} runs in {}", done.runs, out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            say_errors(&e.to_string());
            exit_code(&e)
        }
    }
}

/// The exit code of an error of the I/O layer: 2 for input that cannot be
/// used (the run never started), 1 for an output that cannot be read or
/// written, 130 for an interrupted write.
fn exit_code(e: &Error) -> ExitCode {
    ExitCode::from(match e {
        Error::Scenario(_) | Error::Sweep(_) | Error::Setup(_) => 2,
        Error::Read { .. } | Error::Write { .. } => 1,
        Error::Interrupted => INTERRUPTED,
    })
}

fn merge_cmd(dirs: &[PathBuf], out: &std::path::Path) -> ExitCode {
    let signals = signals::Guard::install();
    let merged = hybridsim_io::sweep::merge(dirs, out, signals.cancel());
    if signals.signalled() {
        say_err!("interrupted");
        return ExitCode::from(INTERRUPTED);
    }
    drop(signals);
    match merged {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            say_errors(&e.to_string());
            exit_code(&e)
        }
    }
}
