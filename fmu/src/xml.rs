//! modelDescription.xml (FMI 3.0) from a [`Layout`].

use crate::layout::{Dim, FmiType, Layout};
use std::fmt::Write;

/// What the `<fmiModelDescription>` and `<CoSimulation>` elements say besides the variables.
pub struct Header<'a> {
    pub model_name: &'a str,
    pub model_identifier: &'a str,
    pub instantiation_token: &'a str,
    pub description: &'a str,
    pub version: &'a str,
    pub can_get_and_set_state: bool,
    pub variable_step: bool,
    /// start, stop, step \[s\] of the case.
    pub experiment: Option<(f64, f64, f64)>,
}

pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            c => out.push(c),
        }
    }
    out
}

/// The SI base-unit exponents (kg, m, s) of the units the components use; None: unknown
/// (the unit is then defined by name only).
fn base_unit(unit: &str) -> Option<(i32, i32, i32)> {
    Some(match unit {
        "1" => (0, 0, 0),
        "s" => (0, 0, 1),
        "m" => (0, 1, 0),
        "m/s" => (0, 1, -1),
        "Pa" => (1, -1, -2),
        "Pa s" => (1, -1, -1),
        "N" => (1, 1, -2),
        "N/m" => (1, 0, -2),
        "N/m3" => (1, -2, -2),
        "J/m" => (1, 1, -2),
        "m2/m" => (0, 1, 0),
        "m3/m" => (0, 2, 0),
        "m3" => (0, 3, 0),
        "m3/s" => (0, 3, -1),
        "m3/s/m" => (0, 2, -1),
        _ => return None,
    })
}

/// A start value list: shortest round-trip decimal of each value.
fn start_list(values: &[f64], ty: FmiType) -> String {
    let mut s = String::new();
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        match ty {
            FmiType::Float64 => {
                let _ = write!(s, "{v:?}");
            }
            FmiType::Boolean => s.push_str(if *v != 0.0 { "true" } else { "false" }),
            _ => {
                let _ = write!(s, "{}", *v as i64);
            }
        }
    }
    s
}

pub fn model_description(h: &Header, layout: &Layout) -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="3.0" modelName="{}" instantiationToken="{}" description="{}" version="{}" generationTool="orchestrator fmu (dam-fmu)" variableNamingConvention="flat">"#,
        escape(h.model_name),
        escape(h.instantiation_token),
        escape(h.description),
        escape(h.version)
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{}" canHandleVariableCommunicationStepSize="{}" canGetAndSetFMUState="{}" canSerializeFMUState="{}" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false" providesIntermediateUpdate="false"/>"#,
        escape(h.model_identifier),
        h.variable_step,
        h.can_get_and_set_state,
        h.can_get_and_set_state
    );
    let mut units: Vec<&str> = layout
        .variables
        .iter()
        .filter(|v| v.ty == FmiType::Float64 && !v.unit.is_empty())
        .map(|v| v.unit.as_str())
        .collect();
    units.sort_unstable();
    units.dedup();
    if !units.is_empty() {
        let _ = writeln!(x, "  <UnitDefinitions>");
        for u in units {
            match base_unit(u) {
                Some((kg, m, s)) => {
                    let mut attrs = String::new();
                    for (name, e) in [("kg", kg), ("m", m), ("s", s)] {
                        if e != 0 {
                            let _ = write!(attrs, r#" {name}="{e}""#);
                        }
                    }
                    let _ = writeln!(
                        x,
                        r#"    <Unit name="{}"><BaseUnit{attrs}/></Unit>"#,
                        escape(u)
                    );
                }
                None => {
                    let _ = writeln!(x, r#"    <Unit name="{}"/>"#, escape(u));
                }
            }
        }
        let _ = writeln!(x, "  </UnitDefinitions>");
    }
    if let Some((start, stop, step)) = h.experiment {
        let _ = writeln!(
            x,
            r#"  <DefaultExperiment startTime="{start:?}" stopTime="{stop:?}" stepSize="{step:?}"/>"#
        );
    }
    let _ = writeln!(x, "  <ModelVariables>");
    for v in &layout.variables {
        let variability = match (v.causality.as_str(), v.ty) {
            ("structuralParameter" | "parameter", _) => "fixed",
            (_, FmiType::Float64) => "continuous",
            _ => "discrete",
        };
        let mut attrs = format!(
            r#"name="{}" valueReference="{}" causality="{}" variability="{variability}""#,
            escape(&v.name),
            v.vr,
            v.causality
        );
        if !v.description.is_empty() {
            let _ = write!(attrs, r#" description="{}""#, escape(&v.description));
        }
        if !v.unit.is_empty() {
            let _ = write!(attrs, r#" unit="{}""#, escape(&v.unit));
        }
        if v.causality == "output" {
            attrs.push_str(r#" initial="calculated""#);
        }
        if v.ty != FmiType::String && !v.start.is_empty() {
            let _ = write!(attrs, r#" start="{}""#, start_list(&v.start, v.ty));
        }
        let mut children = String::new();
        for d in &v.dims {
            match d {
                Dim::Structural(vr) => {
                    let _ = write!(children, r#"<Dimension valueReference="{vr}"/>"#);
                }
                Dim::Fixed(n) => {
                    let _ = write!(children, r#"<Dimension start="{n}"/>"#);
                }
            }
        }
        if let Some(t) = &v.start_text {
            let _ = write!(children, r#"<Start value="{}"/>"#, escape(t));
        }
        let el = v.ty.element();
        if children.is_empty() {
            let _ = writeln!(x, "    <{el} {attrs}/>");
        } else {
            let _ = writeln!(x, "    <{el} {attrs}>{children}</{el}>");
        }
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>");
    let outputs: Vec<u32> = layout
        .variables
        .iter()
        .filter(|v| v.causality == "output")
        .map(|v| v.vr)
        .collect();
    for vr in &outputs {
        let _ = writeln!(x, r#"    <Output valueReference="{vr}"/>"#);
    }
    for vr in &outputs {
        let _ = writeln!(x, r#"    <InitialUnknown valueReference="{vr}"/>"#);
    }
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}
