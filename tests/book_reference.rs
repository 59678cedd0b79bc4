//! The scenario reference (`book/src/scenarios.md`) against the types it
//! documents: its table of the `solver`, `events` and `output` sections
//! names every field of `StepControl`, `EventOptions` and `OutputOptions`
//! (and nothing they lack, but `output.components`, which the scenario
//! loader resolves), and every default it writes as a literal (a number, a
//! boolean, a word in backticks) is the type's `Default`; a default it
//! describes in words ("run length", "what fits in 2 GB") is one the type
//! leaves to the run (`null` or empty). So a new option cannot go
//! undocumented, and a changed default cannot leave the book behind.

use hybridsim::options::{EventOptions, OutputOptions, StepControl};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// The table's rows: section → field → the default as written.
fn reference_table() -> BTreeMap<String, BTreeMap<String, String>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("book/src/scenarios.md");
    let text = std::fs::read_to_string(path).unwrap();
    let mut table: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    let mut section = String::new();
    let start = text
        .find("| section | field | default | meaning |")
        .expect("the reference table");
    for line in text[start..].lines().skip(2) {
        if !line.starts_with('|') {
            break;
        }
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        if !cells[0].is_empty() {
            section = cells[0].trim_matches('`').to_string();
        }
        // One row may name several fields: "`zeno_shrink`, `zeno_min_intervals`".
        let names: Vec<&str> = cells[1].split(',').map(|n| n.trim().trim_matches('`')).collect();
        let defaults: Vec<&str> = cells[2].split(',').map(str::trim).collect();
        for (k, name) in names.iter().enumerate() {
            let default = if names.len() == defaults.len() {
                defaults[k]
            } else {
                cells[2]
            };
            table
                .entry(section.clone())
                .or_default()
                .insert(name.to_string(), default.to_string());
        }
    }
    table
}

/// The default as written, if it is a literal: a number (with thin
/// spaces), `true`/`false`, or one word in backticks.
fn literal(written: &str) -> Option<Value> {
    let compact: String = written.chars().filter(|c| !c.is_whitespace()).collect();
    if let Ok(x) = compact.parse::<f64>() {
        return Some(serde_json::json!(x));
    }
    match written {
        "true" => return Some(Value::Bool(true)),
        "false" => return Some(Value::Bool(false)),
        _ => {}
    }
    let word = written.strip_prefix('`')?.strip_suffix('`')?;
    (!word.contains(' ')).then(|| Value::String(word.to_string()))
}

fn check(section: &str, defaults: Value, extra: &[&str]) {
    let table = reference_table();
    let rows = table
        .get(section)
        .unwrap_or_else(|| panic!("no `{section}` rows in the table"));
    let Value::Object(fields) = defaults else {
        panic!("{section}: the defaults are not an object")
    };
    for name in fields.keys() {
        assert!(
            rows.contains_key(name),
            "{section}.{name} is an option the scenario reference does not list"
        );
    }
    for name in rows.keys() {
        assert!(
            fields.contains_key(name) || extra.contains(&name.as_str()),
            "the scenario reference lists {section}.{name}, which is no option"
        );
    }
    for (name, value) in &fields {
        let written = &rows[name];
        match literal(written) {
            Some(Value::Number(n)) => assert_eq!(
                value.as_f64(),
                n.as_f64(),
                "{section}.{name}: the book says {written}, the default is {value}"
            ),
            Some(lit) => assert_eq!(
                value, &lit,
                "{section}.{name}: the book says {written}, the default is {value}"
            ),
            None => assert!(
                value.is_null() || value.as_array().is_some_and(Vec::is_empty),
                "{section}.{name}: the book describes its default as \"{written}\", but it is {value}"
            ),
        }
    }
}

#[test]
fn the_solver_section_of_the_reference_is_step_control() {
    check("solver", serde_json::to_value(StepControl::default()).unwrap(), &[]);
}

#[test]
fn the_events_section_of_the_reference_is_event_options() {
    check("events", serde_json::to_value(EventOptions::default()).unwrap(), &[]);
}

#[test]
fn the_output_section_of_the_reference_is_output_options() {
    check(
        "output",
        serde_json::to_value(OutputOptions::default()).unwrap(),
        &["components"],
    );
}

/// The book's copy of the scenario schema is what `hybridsim schema`
/// prints today: a new option or model field cannot leave it behind.
#[test]
fn the_books_scenario_schema_is_the_programs() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("book/src/scenario.schema.json");
    let written: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let schema = hybridsim_io::schema::scenario_schema(hybridsim_cli::registry());
    assert!(
        written == schema,
        "book/src/scenario.schema.json is out of date: regenerate it with \
         `cargo run --release -- schema > book/src/scenario.schema.json`"
    );
    // Every model of the registry is described, and every option section.
    let models: Vec<&str> = schema["allOf"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["if"]["properties"]["model"]["const"].as_str().unwrap())
        .collect();
    assert_eq!(models, hybridsim_cli::registry().names());
    for (section, default) in [
        ("solver", serde_json::to_value(StepControl::default()).unwrap()),
        ("events", serde_json::to_value(EventOptions::default()).unwrap()),
        ("output", serde_json::to_value(OutputOptions::default()).unwrap()),
    ] {
        let props = schema["properties"][section]["properties"].as_object().unwrap();
        for field in default.as_object().unwrap().keys() {
            assert!(props.contains_key(field), "{section}.{field} missing from the schema");
        }
    }
}
