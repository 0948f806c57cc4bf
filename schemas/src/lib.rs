//! The co-simulation contract of the rockfill-dam model.
//!
//! - [`value`]: variables and fields, which carry their location and mesh version;
//! - [`model`]: the FMI-style API a model implements ([`Model`]);
//! - [`component`]: the state machine that wraps every model ([`Component`]);
//! - [`wire`]: the versioned CBOR envelope (documented for other languages in `WIRE.md`);
//! - [`roles`] and [`vars`]: the names of the roles and of the variables the loop moves;
//! - [`keys`]: zenoh key expressions `dam/<run>/<role>/...`;
//! - `bus` (feature `bus`): serve a component over zenoh, call a remote one;
//! - `auth` (feature `bus`): who may join a run's bus (zenoh authentication, access control).

mod cbor;
pub mod component;
pub mod grid;
pub mod keys;
mod le_bytes;
pub mod model;
pub mod roles;
pub mod value;
pub mod vars;
pub mod wire;

#[cfg(feature = "bus")]
pub mod auth;
#[cfg(feature = "bus")]
pub mod bus;

pub use component::{Component, State};
pub use model::{params_into, Model, ModelError, Params, StepOutcome};
pub use value::{
    Causality, ComponentInfo, Field, IndexField, Location, Value, ValueKind, VariableInfo,
};
pub use wire::{Call, CallTiming, Reply, ReplyData, Request, PROTOCOL_VERSION};

/// The displacement beyond which a node of the rockfill counts as failed, when the case
/// does not set `solid.failure_threshold` \[m\] (docs/MODEL.md section 4). Here because the
/// solid and the orchestrator's report both need it.
pub const DEFAULT_FAILURE_THRESHOLD_M: f64 = 0.03;

/// The candidate closest to `word` by edit distance, if it is close enough to be a typo.
pub fn nearest<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    let best = candidates
        .iter()
        .map(|c| (levenshtein(word, c), *c))
        .min_by_key(|(d, _)| *d)?;
    let limit = (word.chars().count() / 3).max(2);
    (best.0 <= limit).then_some(best.1)
}

fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let cost = usize::from(ca != *cb);
            cur[j + 1] = (prev[j] + cost).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    #[test]
    fn nearest_finds_typos_only() {
        let keys = ["porosity", "d50", "friction_angle"];
        assert_eq!(super::nearest("porossity", &keys), Some("porosity"));
        assert_eq!(
            super::nearest("friction_angel", &keys),
            Some("friction_angle")
        );
        assert_eq!(super::nearest("completely_else", &keys), None);
    }
}
