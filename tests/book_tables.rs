//! The book's table of shipped scenarios (`book/src/getting-started.md`)
//! states what the runs give: each row's scenario is run, and every figure
//! the row states that this test can read — the outcome, a count of
//! switches, jumps or impacts, the last switch time, `|x_u(30)|`, `|x(30)|`,
//! an accumulation time, the time of a named event — agrees with the run to
//! the digits it is written with. A row that names two scenarios (Fig. 4's
//! pair, the automata that restate the built-ins) states figures of both
//! together and is not read here; their own tests check them.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// The number right after `prefix` in `text` (e.g. `the last at t = `),
/// with the half-unit of its last written digit.
fn number_after(text: &str, prefix: &str) -> Option<(f64, f64)> {
    let start = text.find(prefix)? + prefix.len();
    let written: String = text[start..]
        .chars()
        .take_while(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '-' | '+'))
        .collect();
    let written = written.trim_end_matches(['.', '-', '+']);
    let value: f64 = written.parse().ok()?;
    let (mantissa, exponent) = match written.split_once(['e', 'E']) {
        Some((m, e)) => (m, e.parse::<i32>().ok()?),
        None => (written, 0),
    };
    let decimals = mantissa.split_once('.').map_or(0, |(_, d)| d.len()) as i32;
    Some((value, 0.5 * 10f64.powi(exponent - decimals)))
}

fn assert_close(row: &str, what: &str, actual: f64, (written, half_unit): (f64, f64)) {
    assert!(
        (actual - written).abs() <= half_unit * (1.0 + 1e-9),
        "{row}: {what} is {actual}, the book says {written}"
    );
}

#[test]
fn every_figure_of_the_shipped_scenarios_table_is_what_the_run_gives() {
    let chapter = std::fs::read_to_string(repo("book/src/getting-started.md")).unwrap();
    let rows: Vec<&str> = chapter.lines().filter(|l| l.starts_with("| `")).collect();
    assert!(rows.len() >= 10, "the table has its rows");
    let mut checked = 0;
    for row in rows {
        let cells: Vec<&str> = row.trim_matches('|').split(" | ").map(str::trim).collect();
        let (files, outcome) = (cells[0], cells[cells.len() - 1].replace("\\|", "|"));
        if files.contains(',') {
            continue;
        }
        let file = files.trim_matches('`');
        let out = Command::new(env!("CARGO_BIN_EXE_hybridsim"))
            .current_dir(repo(""))
            .args(["run", &format!("models/{file}"), "--json"])
            .output()
            .unwrap();
        let s: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|_| panic!("{file}: no summary"));
        let events: Vec<&Value> = s["events"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|e| e["cause"] != "initial")
            .collect();
        let mut facts = 0;
        // The outcome: the first status word the row names.
        let status = ["completed", "zeno", "stopped", "chattering"]
            .into_iter()
            .filter_map(|w| outcome.find(&format!("`{w}`")).map(|k| (k, w)))
            .min();
        if let Some((_, w)) = status {
            assert_eq!(s["outcome"]["status"], w, "{file}");
            facts += 1;
        }
        // A count: "5 switches", "after 63 impacts", "25 switches in".
        for unit in [" switches", " impacts"] {
            if let Some(k) = outcome.find(unit) {
                let digits: String = outcome[..k].chars().rev().take_while(char::is_ascii_digit).collect();
                if let Ok(n) = digits.chars().rev().collect::<String>().parse::<u64>() {
                    let counted = s["switches"].as_u64().unwrap_or(events.len() as u64);
                    assert_eq!(counted, n, "{file}: {unit}");
                    facts += 1;
                }
            }
        }
        for (prefix, actual) in [
            ("the last at t = ", s["last_switch_t"].as_f64()),
            ("1 switch at t = ", s["last_switch_t"].as_f64()),
            ("|x_u(30)| = ", s["final"]["norm_x_u"].as_f64()),
            ("|x(30)| = ", s["final"]["norm_x"].as_f64()),
            (
                "accumulation estimated at t = ",
                s["outcome"]["t_accumulation"].as_f64(),
            ),
            ("accumulation at t = ", s["outcome"]["t_accumulation"].as_f64()),
        ] {
            if let Some(written) = number_after(&outcome, prefix) {
                let actual = actual.unwrap_or_else(|| panic!("{file}: the run has no value for `{prefix}`"));
                if prefix == "|x(30)| = " {
                    // Written to two significant digits.
                    assert!(
                        (actual / written.0 - 1.0).abs() < 0.05 / 2.0,
                        "{file}: {actual} against {}",
                        written.0
                    );
                } else {
                    assert_close(file, prefix, actual, written);
                }
                facts += 1;
            }
        }
        // Named events: "`close_in` at t = 110.207", "`dwell_end` at t = δ = 0.5".
        for (k, part) in outcome.split('`').enumerate() {
            if k % 2 == 1 {
                let after = outcome.split('`').nth(k + 1).unwrap_or("");
                let written = number_after(after, " at t = ").or_else(|| number_after(after, " at t = δ = "));
                if let (true, Some(written)) = (after.starts_with(" at t = "), written) {
                    let t = events
                        .iter()
                        .find(|e| e["kind"] == part)
                        .and_then(|e| e["t"].as_f64())
                        .unwrap_or_else(|| panic!("{file}: no event `{part}`"));
                    assert_close(file, part, t, written);
                    facts += 1;
                }
            }
        }
        if outcome.contains("no crossing") {
            assert!(events.is_empty(), "{file}: events where the book says none");
            facts += 1;
        }
        assert!(facts > 0, "{file}: the test reads nothing of the row `{outcome}`");
        checked += 1;
    }
    assert!(checked >= 9, "{checked} rows checked");
}
