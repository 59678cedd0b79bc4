//! `modelDescription.xml` of FMI 2.0 and 3.0, as far as Model Exchange
//! import needs it: the variables (name, value reference, causality,
//! variability, type, start, bounds, nominal), the continuous states in
//! order with their derivatives, the event indicators, and the Model
//! Exchange capabilities.

use crate::FmuError;

/// The FMI major version.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Version {
    /// FMI 2.0.
    Fmi2,
    /// FMI 3.0.
    Fmi3,
}

/// A variable's type, as far as it can be read and set here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    /// `Real` (FMI 2), `Float64` (FMI 3).
    Real,
    /// `Integer` (FMI 2), `Int32` (FMI 3).
    Integer,
    /// `Boolean`.
    Boolean,
    /// Any other (`String`, `Enumeration`, `Float32`, `Int8`, `Binary`, …,
    /// or an array): listed, never read or set.
    Other,
}

/// One model variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Its name.
    pub name: String,
    /// Its value reference.
    pub vr: u32,
    /// `parameter`, `calculatedParameter`, `input`, `output`, `local`,
    /// `independent` or `structuralParameter`.
    pub causality: String,
    /// `constant`, `fixed`, `tunable`, `discrete` or `continuous`.
    pub variability: String,
    /// `exact`, `approx`, `calculated`, or empty when not given.
    pub initial: String,
    /// Its type.
    pub ty: VarType,
    /// The element's name (`Real`, `Float64`, `String`, …), for messages.
    pub type_name: String,
    /// Its start value, if numeric.
    pub start: Option<f64>,
    /// Its bounds.
    pub min: Option<f64>,
    /// Its bounds.
    pub max: Option<f64>,
    /// Its nominal value.
    pub nominal: Option<f64>,
}

/// What import needs of `modelDescription.xml`.
#[derive(Debug, Clone)]
pub struct Description {
    /// 2.0 or 3.0.
    pub version: Version,
    /// `modelName`.
    pub model_name: String,
    /// `guid` (FMI 2) or `instantiationToken` (FMI 3).
    pub token: String,
    /// The Model Exchange `modelIdentifier`: the binary's name.
    pub model_identifier: String,
    /// FMI 2: not `completedIntegratorStepNotNeeded`; FMI 3:
    /// `needsCompletedIntegratorStep`.
    pub needs_completed_step: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub once_per_process: bool,
    /// `providesDirectionalDerivative(s)`.
    pub directional_derivatives: bool,
    /// Every variable, in file order.
    pub variables: Vec<Variable>,
    /// The continuous states, in the order of the derivatives list: the
    /// index of the state's variable and of its derivative's.
    pub states: Vec<(usize, usize)>,
    /// The event indicators' names: `z[i]` (FMI 2), `z[i] name` with the
    /// indicator variable's name (FMI 3).
    pub indicators: Vec<String>,
}

impl Description {
    /// The variable called `name`.
    pub fn find(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }
}

fn bool_attr(node: roxmltree::Node<'_, '_>, name: &str, default: bool) -> bool {
    node.attribute(name).map_or(default, |v| v == "true" || v == "1")
}

fn number(node: roxmltree::Node<'_, '_>, name: &str) -> Option<f64> {
    let text = node.attribute(name)?;
    match text {
        "true" => Some(1.0),
        "false" => Some(0.0),
        _ => text.trim().parse().ok(),
    }
}

fn malformed(message: impl Into<String>) -> FmuError {
    FmuError::Description(message.into())
}

/// Parses `modelDescription.xml`.
pub fn parse(xml: &str) -> Result<Description, FmuError> {
    let doc = roxmltree::Document::parse(xml).map_err(|e| malformed(format!("malformed XML: {e}")))?;
    let root = doc.root_element();
    if root.tag_name().name() != "fmiModelDescription" {
        return Err(malformed(format!(
            "the root element is <{}>, expected <fmiModelDescription>",
            root.tag_name().name()
        )));
    }
    let fmi_version = root
        .attribute("fmiVersion")
        .ok_or_else(|| malformed("<fmiModelDescription> has no fmiVersion"))?;
    let version = if fmi_version == "2.0" || fmi_version.starts_with("2.0.") {
        Version::Fmi2
    } else if fmi_version.starts_with("3.") {
        Version::Fmi3
    } else {
        return Err(FmuError::Version(fmi_version.to_string()));
    };
    let child = |name: &str| root.children().find(|n| n.has_tag_name(name));
    let me = match child("ModelExchange") {
        Some(me) => me,
        None if child("CoSimulation").is_some() || child("ScheduledExecution").is_some() => {
            return Err(FmuError::NotModelExchange)
        }
        None => return Err(malformed("no <ModelExchange> element")),
    };
    let model_identifier = me
        .attribute("modelIdentifier")
        .ok_or_else(|| malformed("<ModelExchange> has no modelIdentifier"))?
        .to_string();
    let token_name = match version {
        Version::Fmi2 => "guid",
        Version::Fmi3 => "instantiationToken",
    };
    let token = root
        .attribute(token_name)
        .ok_or_else(|| malformed(format!("<fmiModelDescription> has no {token_name}")))?
        .to_string();
    let variables_node = child("ModelVariables").ok_or_else(|| malformed("no <ModelVariables>"))?;
    let mut variables = Vec::new();
    // FMI 2: the `derivative` attribute of each Real (a 1-based variable
    // index); FMI 3: of each Float64 (a value reference).
    let mut derivative_of = Vec::new();
    for (k, node) in variables_node.children().filter(|n| n.is_element()).enumerate() {
        let (typed, type_name) = match version {
            Version::Fmi2 => {
                if !node.has_tag_name("ScalarVariable") {
                    continue;
                }
                let typed = node
                    .children()
                    .find(|n| n.is_element())
                    .ok_or_else(|| malformed(format!("variable {} has no type element", k + 1)))?;
                (typed, typed.tag_name().name().to_string())
            }
            Version::Fmi3 => (node, node.tag_name().name().to_string()),
        };
        let name = node
            .attribute("name")
            .ok_or_else(|| malformed(format!("variable {} has no name", k + 1)))?
            .to_string();
        let vr = node
            .attribute("valueReference")
            .and_then(|v| v.trim().parse::<u32>().ok())
            .ok_or_else(|| malformed(format!("variable `{name}` has no valid valueReference")))?;
        let is_array = version == Version::Fmi3 && node.children().any(|n| n.has_tag_name("Dimension"));
        let ty = match (type_name.as_str(), is_array) {
            (_, true) => VarType::Other,
            ("Real" | "Float64", _) => VarType::Real,
            ("Integer" | "Int32", _) => VarType::Integer,
            ("Boolean", _) => VarType::Boolean,
            _ => VarType::Other,
        };
        let causality = node.attribute("causality").unwrap_or("local").to_string();
        let variability = node.attribute("variability").unwrap_or(match ty {
            VarType::Real => "continuous",
            _ => "discrete",
        });
        derivative_of.push(typed.attribute("derivative").and_then(|d| d.trim().parse::<u32>().ok()));
        let has_start = typed.attribute("start").is_some();
        // The standard's default `initial` (FMI 2 table 3, FMI 3 table 22);
        // a start value on an output or local implies it is not calculated.
        let initial = match node.attribute("initial") {
            Some(i) => i,
            None => match causality.as_str() {
                "parameter" | "structuralParameter" => "exact",
                "calculatedParameter" => "calculated",
                "output" | "local" if variability == "constant" || has_start => "exact",
                "output" | "local" => "calculated",
                _ => "",
            },
        };
        variables.push(Variable {
            name,
            vr,
            variability: variability.to_string(),
            initial: initial.to_string(),
            causality,
            ty,
            type_name,
            start: if ty == VarType::Other {
                None
            } else {
                number(typed, "start")
            },
            min: number(typed, "min"),
            max: number(typed, "max"),
            nominal: number(typed, "nominal"),
        });
    }
    let structure = child("ModelStructure");
    let mut states = Vec::new();
    let mut indicators = Vec::new();
    match version {
        Version::Fmi2 => {
            let derivatives = structure.and_then(|s| s.children().find(|n| n.has_tag_name("Derivatives")));
            for unknown in derivatives
                .iter()
                .flat_map(|d| d.children().filter(|n| n.has_tag_name("Unknown")))
            {
                let index = unknown
                    .attribute("index")
                    .and_then(|i| i.trim().parse::<usize>().ok())
                    .filter(|&i| i >= 1 && i <= variables.len())
                    .ok_or_else(|| malformed("a <Derivatives> <Unknown> has no valid index"))?;
                let der = index - 1;
                let state = derivative_of[der]
                    .map(|s| s as usize)
                    .filter(|&s| s >= 1 && s <= variables.len())
                    .ok_or_else(|| {
                        malformed(format!(
                            "derivative `{}` has no valid `derivative` attribute",
                            variables[der].name
                        ))
                    })?;
                states.push((state - 1, der));
            }
            let n = root
                .attribute("numberOfEventIndicators")
                .map_or(Ok(0), |n| n.trim().parse::<usize>())
                .map_err(|_| malformed("numberOfEventIndicators is not a number"))?;
            indicators = (0..n).map(|i| format!("z[{i}]")).collect();
        }
        Version::Fmi3 => {
            let by_vr = |vr: u32| variables.iter().position(|v| v.vr == vr);
            for node in structure.iter().flat_map(|s| s.children().filter(|n| n.is_element())) {
                let vr = node
                    .attribute("valueReference")
                    .and_then(|v| v.trim().parse::<u32>().ok());
                match node.tag_name().name() {
                    "ContinuousStateDerivative" => {
                        let der = vr.and_then(by_vr).ok_or_else(|| {
                            malformed("a <ContinuousStateDerivative> names no variable by its valueReference")
                        })?;
                        let state = derivative_of[der].and_then(by_vr).ok_or_else(|| {
                            malformed(format!(
                                "derivative `{}` has no valid `derivative` attribute",
                                variables[der].name
                            ))
                        })?;
                        states.push((state, der));
                    }
                    "EventIndicator" => {
                        let k = vr
                            .and_then(by_vr)
                            .ok_or_else(|| malformed("an <EventIndicator> names no variable by its valueReference"))?;
                        if variables[k].ty == VarType::Other {
                            return Err(FmuError::Unsupported(format!(
                                "event indicator `{}` is a {} or an array (only scalar Float64 indicators are supported)",
                                variables[k].name, variables[k].type_name
                            )));
                        }
                        // Named by index, as in FMI 2, and by variable.
                        indicators.push(format!("z[{}] {}", indicators.len(), variables[k].name));
                    }
                    _ => {}
                }
            }
        }
    }
    for &(state, der) in &states {
        for k in [state, der] {
            if variables[k].ty != VarType::Real {
                return Err(FmuError::Unsupported(format!(
                    "state or derivative `{}` is a {} (only scalar Real/Float64 states are supported)",
                    variables[k].name, variables[k].type_name
                )));
            }
        }
    }
    let (needs_completed_step, directional) = match version {
        Version::Fmi2 => (
            !bool_attr(me, "completedIntegratorStepNotNeeded", false),
            bool_attr(me, "providesDirectionalDerivative", false),
        ),
        Version::Fmi3 => (
            bool_attr(me, "needsCompletedIntegratorStep", false),
            bool_attr(me, "providesDirectionalDerivatives", false),
        ),
    };
    Ok(Description {
        version,
        model_name: root.attribute("modelName").unwrap_or("").to_string(),
        token,
        model_identifier,
        needs_completed_step,
        once_per_process: bool_attr(me, "canBeInstantiatedOnlyOncePerProcess", false),
        directional_derivatives: directional,
        variables,
        states,
        indicators,
    })
}
