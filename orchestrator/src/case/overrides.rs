//! `--set key=value` overrides: a dotted key of the case given a TOML value, refused when
//! it is of another kind than the case's own at that key.

use super::error::CaseError;

/// `a.b.c=VALUE`, VALUE in TOML (a bare word is taken as a string).
pub fn apply_override(doc: &mut toml::Table, arg: &str) -> Result<(), CaseError> {
    let err = |message: String| CaseError::Override {
        arg: arg.into(),
        message,
    };
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| err("expected KEY=VALUE".into()))?;
    let key = key.trim();
    let value: toml::Value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.trim().into()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(err(format!("`{key}` is not a dotted key")));
    }
    let mut table = doc;
    for part in &parts[..parts.len() - 1] {
        let entry = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
        table = entry
            .as_table_mut()
            .ok_or_else(|| err(format!("`{part}` is not a table")))?;
    }
    let last = parts[parts.len() - 1];
    // A value of another kind than the case's own at this key is a mistake the component
    // would refuse without naming the key (`fluid.cfl="0.4"`: "invalid type: string").
    if let Some(old) = table.get(last) {
        let (was, is) = (kind(old), kind(&value));
        if was != is {
            return Err(err(format!(
                "`{key}` is {was} in the case ({}), and this value is {is}",
                shown(old)
            )));
        }
    }
    table.insert(last.to_string(), value);
    Ok(())
}

/// A TOML value's kind, in words (an integer and a float are both numbers).
fn kind(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) | toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// A value for a message, cut to 60 characters.
fn shown(v: &toml::Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 60 {
        format!("{}...", s.chars().take(60).collect::<String>())
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use crate::case::parse;
    use crate::case::tests::MINIMAL;
    use std::path::Path;

    #[test]
    fn set_overrides_dotted_keys_with_toml_values() {
        let case = parse(
            MINIMAL,
            Path::new("t.toml"),
            &[
                "coupling.ratio=4".into(),
                "fluid.a=2.5".into(),
                "fluid.law=\"ergun\"".into(),
                "fluid.b=word".into(),
            ],
        )
        .unwrap();
        assert_eq!(case.coupling.ratio, 4);
        let p = case.params("fluid");
        assert_eq!(p["a"], 2.5);
        assert_eq!(p["law"], "ergun");
        assert_eq!(p["b"], "word");
    }
}
