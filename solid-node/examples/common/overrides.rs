//! `key.path=value` overrides of a component's parameters, shared by the examples that
//! re-run recorded steps (`probe_step`, `bench_recorded`).

/// Set each `a.b.c=value` in `params`; the value is read as JSON, else taken as a string.
pub fn apply(
    params: &mut serde_json::Value,
    overrides: &[String],
) -> Result<(), Box<dyn std::error::Error>> {
    for o in overrides {
        let (key, value) = o.split_once('=').ok_or("override must be key=value")?;
        let value: serde_json::Value =
            serde_json::from_str(value).unwrap_or(serde_json::Value::String(value.into()));
        let mut slot = &mut *params;
        for part in key.split('.') {
            if slot.get(part).is_none() {
                slot[part] = serde_json::json!({});
            }
            slot = &mut slot[part];
        }
        *slot = value;
    }
    Ok(())
}
