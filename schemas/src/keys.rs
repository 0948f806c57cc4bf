//! Key expressions on the bus: `dam/<run>/<role>/rpc` answers calls,
//! `dam/<run>/<role>/alive` is the liveliness token.

/// The queryable that answers a component's calls.
pub fn rpc(run: &str, role: &str) -> String {
    format!("dam/{run}/{role}/rpc")
}

/// The liveliness token a component holds while it lives.
pub fn alive(run: &str, role: &str) -> String {
    format!("dam/{run}/{role}/alive")
}

/// A run id or role must be one chunk of a key expression.
pub fn is_valid_chunk(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}
