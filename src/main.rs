//! The `hybridsim` command.

use clap::{Parser, Subcommand};
use hybridsim::report::{run_scenario, write_dir};
use hybridsim::scenario;
use std::path::PathBuf;
use std::process::ExitCode;

/// Simulate hybrid systems with exact event location.
///
/// Exit codes: 0 completed, 1 output could not be written, 2 bad input,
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
        /// The scenario, e.g. models/bouncing-ball.json.
        scenario: PathBuf,
        /// Write summary.json, events.json and trajectory.csv into this directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Print the JSON summary to stdout instead of the human summary.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run { scenario, out, json } => run(&scenario, out.as_deref(), json),
    }
}

fn run(path: &std::path::Path, out: Option<&std::path::Path>, json: bool) -> ExitCode {
    let scenario = match scenario::load(path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let report = match run_scenario(&scenario) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {}: {e}", path.display());
            return ExitCode::from(2);
        }
    };
    if let Some(dir) = out {
        if let Err(e) = write_dir(dir, &report) {
            eprintln!("error: cannot write the results into {}: {e}", dir.display());
            return ExitCode::from(1);
        }
    }
    if json {
        match serde_json::to_string_pretty(&report.summary) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("error: cannot serialize the summary: {e}");
                return ExitCode::from(1);
            }
        }
    } else {
        print!("{}", report.human);
    }
    ExitCode::from(report.exit_code() as u8)
}
