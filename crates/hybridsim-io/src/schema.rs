//! The JSON Schema (draft 2020-12) of scenario files, as `hybridsim
//! schema` prints it: the common fields from the engine's option types and
//! each model's own fields from its entry
//! ([`crate::registry::ScenarioModel::fields_schema`]), both derived from
//! the serde types that parse them, so the schema says what the loader
//! accepts. What it cannot say — a value's domain beyond its type (`rtol >
//! 0`), names only the model knows (`output.components`) — the loader
//! checks, naming the field.

use crate::registry::Registry;
use hybridsim::options::{EventOptions, OutputOptions, StepControl};
use serde_json::{json, Map, Value};

/// The schema of `T` as a JSON value, every subschema inlined (no `$defs`
/// unless `T` is recursive), without its `$schema` and `title` (it is
/// embedded in a larger document).
pub(crate) fn inlined<T: schemars::JsonSchema>() -> Value {
    let generator = schemars::generate::SchemaSettings::draft2020_12()
        .with(|s| s.inline_subschemas = true)
        .into_generator();
    let mut value = generator.into_root_schema_for::<T>().to_value();
    if let Value::Object(map) = &mut value {
        map.remove("$schema");
        map.remove("title");
    }
    value
}

/// The JSON Schema (draft 2020-12, every subschema inlined) of a model's
/// fields type `T`, the serde type its entry parses them with, for
/// [`crate::registry::ScenarioModel::fields_schema`]: derived from that
/// type, so it says what the parser accepts.
pub fn fields_schema<T: schemars::JsonSchema>() -> Value {
    inlined::<T>()
}

/// The `output` section: [`OutputOptions`], with what the loader resolves
/// by name once the model is known (`components`, and `event_states` as a
/// list of state names).
fn output_schema() -> Value {
    let mut output = inlined::<OutputOptions>();
    if let Some(props) = output.get_mut("properties").and_then(Value::as_object_mut) {
        props.insert(
            "components".into(),
            json!({
                "description": "The state and output names to write and draw (default: all).",
                "type": ["array", "null"],
                "items": {"type": "string"}
            }),
        );
        if let Some(states) = props.remove("event_states") {
            props.insert(
                "event_states".into(),
                json!({"anyOf": [states, {"type": "array", "items": {"type": "string"}}]}),
            );
        }
    }
    output
}

/// The scenario schema of the models `registry` offers: the common fields,
/// then, per model (`"model": name`), its own fields; no other field.
pub fn scenario_schema(registry: &Registry) -> Value {
    let names = registry.names();
    let per_model: Vec<Value> = names
        .iter()
        .filter_map(|&name| registry.find(name).map(|entry| (name, entry)))
        .map(|(name, entry)| {
            let then = match entry.fields_schema() {
                Some(Value::Object(mut fields)) => {
                    // The model's fields sit beside the common ones: the
                    // document's `unevaluatedProperties` closes the object.
                    fields.remove("additionalProperties");
                    Value::Object(fields)
                }
                // Fields not described: any.
                _ => json!({"additionalProperties": true}),
            };
            json!({
                "if": {"properties": {"model": {"const": name}}, "required": ["model"]},
                "then": then
            })
        })
        .collect();
    let mut properties = Map::new();
    properties.insert(
        "model".into(),
        json!({"description": "The model: a built-in one's name.", "enum": names}),
    );
    properties.insert(
        "description".into(),
        json!({"description": "Free text, shown in the report.", "type": "string"}),
    );
    properties.insert(
        "t0".into(),
        json!({"description": "The start time.", "type": "number", "default": 0.0}),
    );
    properties.insert(
        "t_end".into(),
        json!({"description": "The end time (> t0).", "type": "number"}),
    );
    properties.insert("solver".into(), inlined::<StepControl>());
    properties.insert("events".into(), inlined::<EventOptions>());
    properties.insert("output".into(), output_schema());
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "hybridsim scenario",
        "type": "object",
        "required": ["model", "t_end"],
        "properties": properties,
        "allOf": per_model,
        "unevaluatedProperties": false
    })
}
