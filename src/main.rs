//! The `hybridsim` command.

use clap::{Parser, Subcommand};
use hybridsim::io::report::{run_scenario, write_dir};
use hybridsim::io::scenario;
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
        /// Write summary.json, events.json and trajectory.csv into this directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Print the JSON summary to stdout instead of the human summary.
        #[arg(long)]
        json: bool,
    },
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
            out,
            json,
        } => run(&scenario, &set, validate, out.as_deref(), json),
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
    use hybridsim::io::fig4;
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
    if let Err(e) = fig.write(out) {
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

fn run(path: &std::path::Path, set: &[String], validate: bool, out: Option<&std::path::Path>, json: bool) -> ExitCode {
    let mut overrides = Vec::with_capacity(set.len());
    for arg in set {
        match hybridsim::io::overrides::parse(arg) {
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
    let scenario = match scenario::load_with(path, &overrides) {
        Ok(s) => s,
        Err(e) => {
            say_err!("error: {e}");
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
            serde_json::json!({"outcome": {"status": "valid"}}).to_string() + "\n"
        } else {
            format!(
                "{}: valid ({}, {} states)\n",
                path.display(),
                scenario.model_name,
                scenario.model.dim()
            )
        };
        return print_out(&text).err().unwrap_or(ExitCode::SUCCESS);
    }
    let report = match run_scenario(&scenario) {
        Ok(r) => r,
        Err(e) => {
            say_err!("error: {}: {e}", path.display());
            if json {
                let file = path.display().to_string();
                print_invalid(vec![
                    serde_json::json!({"file": file, "field": null, "message": e.to_string()}),
                ]);
            }
            return ExitCode::from(2);
        }
    };
    if let Some(dir) = out {
        if let Err(e) = write_dir(dir, &report) {
            say_err!("error: cannot write the results into {}: {e}", dir.display());
            return ExitCode::from(1);
        }
    }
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
