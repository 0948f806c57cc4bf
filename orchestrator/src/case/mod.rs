//! Case files: parsing, `--set` overrides, validation with errors that name the key.
//!
//! The case's pieces, each in its file: its schema (`schema.rs`, the sections a case file
//! may have, with their defaults), the data moved between components (`connections.rs`),
//! what each role is given (`params.rs`), the checks of its values (`validate.rs`), the
//! `--set` overrides (`overrides.rs`) and its errors (`error.rs`). This file reads a case
//! file through them.

mod connections;
mod error;
mod overrides;
mod params;
mod schema;
mod validate;

pub use connections::{default_connections, Connection, Phase, RoleVar};
pub use error::CaseError;
pub use overrides::apply_override;
pub use params::ROLES;
pub use schema::{
    toml_number, Bus, Case, CaseInfo, Coupling, Launch, Output, Sensor, Steady, OWN_ENDPOINT,
};
pub use validate::{MAX_FLUID_STEPS, MAX_SOLID_STEPS, MAX_TIMEOUT_S};

use std::path::Path;

/// The first number of `value` that is NaN or infinite, by its dotted key (TOML has `nan`
/// and `inf`; JSON, which carries the parameters to the components, has neither and would
/// turn them into null).
fn non_finite_key(value: &toml::Value, key: &str) -> Option<(String, f64)> {
    match value {
        toml::Value::Float(f) if !f.is_finite() => Some((key.to_string(), *f)),
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| {
            let sub = if key.is_empty() {
                k.clone()
            } else {
                format!("{key}.{k}")
            };
            non_finite_key(v, &sub)
        }),
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, v)| non_finite_key(v, &format!("{key}[{i}]"))),
        _ => None,
    }
}

/// Read a case file, apply `--set key=value` overrides, validate.
pub fn load(path: &Path, overrides: &[String]) -> Result<Case, CaseError> {
    // A regular file of at most CASE_FILE_LIMIT bytes: a FIFO or /dev/zero is refused
    // before it is opened.
    let text = crate::bounded::read_text(path, crate::bounded::CASE_FILE_LIMIT, "case file")
        .map_err(CaseError::Read)?;
    parse(&text, path, overrides)
}

pub fn parse(text: &str, path: &Path, overrides: &[String]) -> Result<Case, CaseError> {
    let mut doc: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| CaseError::Parse {
            path: path.into(),
            message: e.to_string(),
        })?;
    for arg in overrides {
        apply_override(&mut doc, arg)?;
    }
    if let Some((key, v)) = doc.iter().find_map(|(k, v)| non_finite_key(v, k)) {
        return Err(CaseError::Invalid {
            key,
            message: format!("{v} is not a finite number"),
        });
    }
    let case: Case = toml::Value::Table(doc.clone())
        .try_into()
        .map_err(|e: toml::de::Error| CaseError::Parse {
            path: path.into(),
            message: with_suggestion(&e.to_string()),
        })?;
    case.validate()?;
    Ok(case)
}

/// serde says "unknown field `x`, expected one of `a`, `b`": add the nearest one.
pub fn with_suggestion(message: &str) -> String {
    let Some(rest) = message.split("unknown field `").nth(1) else {
        return message.to_string();
    };
    let Some((field, tail)) = rest.split_once('`') else {
        return message.to_string();
    };
    let expected: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
    match schemas::nearest(field, &expected) {
        Some(n) => format!("{message} (did you mean `{n}`?)"),
        None => message.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fluid alone, with no data moved (the default connections need all three roles).
    pub(super) const MINIMAL: &str = r#"
connections = []
[case]
name = "t"
end_time = 1.0
[fluid]
a = 1.0
"#;

    #[test]
    fn typo_in_a_case_key_names_the_nearest_one() {
        let text = MINIMAL.replace("[fluid]", "[coupling]\nsolid_dtt = 0.1\n[fluid]");
        let e = parse(&text, Path::new("t.toml"), &[])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("solid_dtt") && e.contains("did you mean `solid_dt`"),
            "{e}"
        );
    }
}
