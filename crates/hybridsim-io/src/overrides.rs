//! `--set PATH=VALUE`: one field of a scenario document replaced before it
//! is validated. `PATH` is a JSON pointer (`/x0/0`) or a dotted path
//! (`x0[0]`, `lambda`, `candidates.box[0][1]`, `parameters.eps`); `VALUE` is
//! JSON (`0.1`, `[1, 2]`, `"on"`), or, when it does not parse as JSON, the
//! text itself as a string (`solver.method=dop853`). Missing object fields
//! on the way are created; array indices must exist.

use serde_json::{Map, Value};

/// One step of a path: an object key or an array index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Step {
    /// An object's field.
    Key(String),
    /// An array's element.
    Index(usize),
}

/// A parsed `--set` argument.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// The path as written.
    pub path: String,
    /// Its steps.
    pub steps: Vec<Step>,
    /// The new value.
    pub value: Value,
}

impl Override {
    /// The path in dotted form (`parameters.k`, `x0[1]`), whatever form it
    /// was written in: what field errors name.
    pub fn dotted(&self) -> String {
        dotted(&self.steps)
    }

    /// Whether setting this path sets the field `field` or part of it, or
    /// replaces an object or array that holds it.
    pub fn touches(&self, field: &str) -> bool {
        let path = self.dotted();
        let within = |inner: &str, outer: &str| {
            inner == outer
                || inner
                    .strip_prefix(outer)
                    .is_some_and(|rest| rest.starts_with('.') || rest.starts_with('['))
        };
        within(&path, field) || within(field, &path)
    }
}

/// `steps` as a dotted path: `parameters.k`, `x0[1]`, `edges[2].guard`.
pub fn dotted(steps: &[Step]) -> String {
    let mut out = String::new();
    for step in steps {
        match step {
            Step::Key(k) => {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push_str(k);
            }
            Step::Index(i) => out.push_str(&format!("[{i}]")),
        }
    }
    out
}

/// Parses `PATH=VALUE`; the error says what is wrong with the argument.
pub fn parse(arg: &str) -> Result<Override, String> {
    let (path, raw) = arg
        .split_once('=')
        .ok_or_else(|| format!("`{arg}`: expected PATH=VALUE, e.g. x0[0]=1.5 or solver.rtol=1e-10"))?;
    let steps = parse_path(path).map_err(|m| format!("`{path}`: {m}"))?;
    let value = serde_json::from_str(raw).unwrap_or_else(|_| Value::String(raw.to_string()));
    Ok(Override {
        path: path.to_string(),
        steps,
        value,
    })
}

/// The steps of a path (a JSON pointer or a dotted path).
pub fn parse_path(path: &str) -> Result<Vec<Step>, String> {
    if path.is_empty() {
        return Err("the path is empty".into());
    }
    if let Some(pointer) = path.strip_prefix('/') {
        // RFC 6901: `~1` is `/`, `~0` is `~`; a number is an index where
        // the document has an array (decided when applied).
        return Ok(pointer
            .split('/')
            .map(|t| {
                let t = t.replace("~1", "/").replace("~0", "~");
                match t.parse::<usize>() {
                    Ok(i) => Step::Index(i),
                    Err(_) => Step::Key(t),
                }
            })
            .collect());
    }
    let mut steps = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() && (steps.is_empty() || rest.is_empty()) {
            return Err("a field name is empty".into());
        }
        if !key.is_empty() {
            steps.push(Step::Key(key.to_string()));
        }
        while !rest.is_empty() {
            let close = rest.find(']').ok_or("a `[` is not closed")?;
            let index = rest[1..close]
                .trim()
                .parse::<usize>()
                .map_err(|_| format!("`{}` is not an array index", &rest[1..close]))?;
            steps.push(Step::Index(index));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return Err(format!("unexpected `{rest}` after an index"));
            }
        }
    }
    Ok(steps)
}

/// Applies `o` to `doc`; the error names the path and what it met.
pub fn apply(doc: &mut Value, o: &Override) -> Result<(), String> {
    let mut at = doc;
    let mut walked = String::new();
    for (k, step) in o.steps.iter().enumerate() {
        let last = k + 1 == o.steps.len();
        at = match (step, at) {
            (Step::Key(key), Value::Object(map)) => {
                walked.push_str(if walked.is_empty() { "" } else { "." });
                walked.push_str(key);
                if last {
                    map.insert(key.clone(), o.value.clone());
                    return Ok(());
                }
                map.entry(key.clone()).or_insert_with(|| Value::Object(Map::new()))
            }
            (Step::Index(i), Value::Array(items)) => {
                let len = items.len();
                let item = items.get_mut(*i).ok_or_else(|| {
                    format!(
                        "index {i} is out of range: `{}` has {len} elements (from --set)",
                        if walked.is_empty() { "the document" } else { &walked }
                    )
                })?;
                walked.push_str(&format!("[{i}]"));
                if last {
                    *item = o.value.clone();
                    return Ok(());
                }
                item
            }
            // A pointer's number step into an object is a key.
            (Step::Index(i), Value::Object(map)) => {
                let key = i.to_string();
                if last {
                    map.insert(key, o.value.clone());
                    return Ok(());
                }
                map.entry(key).or_insert_with(|| Value::Object(Map::new()))
            }
            (step, other) => {
                let what = match other {
                    Value::Null => "null",
                    Value::Bool(_) => "a boolean",
                    Value::Number(_) => "a number",
                    Value::String(_) => "a string",
                    Value::Array(_) => "an array",
                    Value::Object(_) => "an object",
                };
                let wanted = match step {
                    Step::Key(key) => format!("field `{key}`"),
                    Step::Index(i) => format!("element [{i}]"),
                };
                return Err(format!(
                    "`{}` is {what}, it has no {wanted} (from --set)",
                    if walked.is_empty() { "the document" } else { &walked }
                ));
            }
        };
    }
    // An empty path is refused by `parse`.
    Err("the path is empty (from --set)".to_string())
}
