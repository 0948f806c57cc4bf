//! What the host reads of an FMU's modelDescription.xml: its variables, their dimensions
//! and the Co-Simulation capabilities.

use crate::ffi::ValueReference;
use crate::layout::FmiType;
use crate::FmuError;

#[derive(Debug, Clone)]
pub(super) enum DimRef {
    Structural(ValueReference),
    Fixed(usize),
}

#[derive(Debug, Clone)]
pub(super) struct FmuVar {
    pub(super) name: String,
    pub(super) vr: ValueReference,
    pub(super) ty: FmiType,
    pub(super) causality: String,
    /// `initial` ("exact", "approx", "calculated" or "" when absent).
    pub(super) initial: String,
    pub(super) variability: String,
    pub(super) dims: Vec<DimRef>,
    pub(super) unit: String,
    pub(super) description: String,
}

impl FmuVar {
    /// Whether an importer may set it in the Instantiated mode, where the role's parameters
    /// are set (FMI 3.0, 2.3.2): a parameter, or a variable whose start value is the
    /// importer's to choose (`initial` exact or approx: the initial state of an ODE FMU).
    pub(super) fn settable_before_initialization(&self) -> bool {
        matches!(self.causality.as_str(), "parameter" | "structuralParameter")
            || (matches!(self.initial.as_str(), "exact" | "approx")
                && self.variability != "constant"
                && self.causality != "independent")
    }
}

/// What the host reads of modelDescription.xml.
#[derive(Debug, Clone)]
pub(super) struct Description {
    pub(super) model_name: String,
    pub(super) version: String,
    pub(super) token: String,
    pub(super) identifier: String,
    pub(super) can_state: bool,
    pub(super) variable_step: bool,
    pub(super) vars: Vec<FmuVar>,
}

pub(super) fn parse_description(text: &str) -> Result<Description, FmuError> {
    let bad = |m: String| FmuError::Description(m);
    let doc = roxmltree::Document::parse(text).map_err(|e| bad(e.to_string()))?;
    let root = doc.root_element();
    let version = root.attribute("fmiVersion").unwrap_or("");
    if !version.starts_with("3.") {
        return Err(bad(format!(
            "fmiVersion `{version}`: only FMI 3.0 FMUs are hosted"
        )));
    }
    let cs = root
        .children()
        .find(|n| n.has_tag_name("CoSimulation"))
        .ok_or_else(|| bad("no <CoSimulation>: not a Co-Simulation FMU".into()))?;
    let flag = |name: &str| cs.attribute(name) == Some("true");
    let mut vars = Vec::new();
    if let Some(mv) = root.children().find(|n| n.has_tag_name("ModelVariables")) {
        for v in mv.children().filter(|n| n.is_element()) {
            let ty = match v.tag_name().name() {
                "Float64" => FmiType::Float64,
                "Int64" => FmiType::Int64,
                "UInt64" => FmiType::UInt64,
                "UInt32" => FmiType::UInt32,
                "Boolean" => FmiType::Boolean,
                "String" => FmiType::String,
                _ => continue,
            };
            let name = v.attribute("name").unwrap_or("").to_string();
            let vr = v
                .attribute("valueReference")
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| bad(format!("`{name}` has no valueReference")))?;
            let mut dims = Vec::new();
            for d in v.children().filter(|n| n.has_tag_name("Dimension")) {
                if let Some(r) = d.attribute("valueReference").and_then(|s| s.parse().ok()) {
                    dims.push(DimRef::Structural(r));
                } else if let Some(n) = d.attribute("start").and_then(|s| s.parse().ok()) {
                    dims.push(DimRef::Fixed(n));
                } else {
                    return Err(bad(format!("`{name}`: a <Dimension> without size")));
                }
            }
            vars.push(FmuVar {
                name,
                vr,
                ty,
                causality: v.attribute("causality").unwrap_or("local").to_string(),
                initial: v.attribute("initial").unwrap_or("").to_string(),
                variability: v.attribute("variability").unwrap_or("").to_string(),
                dims,
                unit: v.attribute("unit").unwrap_or("").to_string(),
                description: v.attribute("description").unwrap_or("").to_string(),
            });
        }
    }
    Ok(Description {
        model_name: root.attribute("modelName").unwrap_or("").to_string(),
        version: root.attribute("version").unwrap_or("").to_string(),
        token: root
            .attribute("instantiationToken")
            .unwrap_or("")
            .to_string(),
        identifier: cs
            .attribute("modelIdentifier")
            .ok_or_else(|| bad("<CoSimulation> has no modelIdentifier".into()))?
            .to_string(),
        can_state: flag("canGetAndSetFMUState") && flag("canSerializeFMUState"),
        variable_step: flag("canHandleVariableCommunicationStepSize"),
        vars,
    })
}
