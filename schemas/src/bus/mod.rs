//! The contract over zenoh: serve a [`Component`](crate::Component) as a queryable with a
//! liveliness token, and call a remote one with timeouts.
//!
//! - `session.rs`: endpoints, the loopback and TLS checks, the session's configuration;
//! - `serving.rs`: serving a component, and a component binary's `main`;
//! - `remote.rs`: the proxy the master calls a component through;
//! - `traffic.rs`: each message for the recorder, and what the calls cost.

mod remote;
mod serving;
mod session;
mod traffic;

pub use remote::{BatchOutcome, DeathProbe, RemoteComponent};
pub use serving::{component_main, component_main_with_args, serve, QUIET_LOG_FILTER};
pub use session::{
    check_endpoints, config, free_loopback_endpoint, is_loopback, new_run_id, open, open_config,
    BusConfig, Endpoints, Tls,
};
pub use traffic::{now_ns, CallStats, Traffic};

use crate::model::ModelError;
use std::io::Read;
use std::time::Duration;

/// Errors of the bus layer.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("no reply from `{role}` to `{op}` within {timeout:?}")]
    Timeout {
        role: String,
        op: String,
        timeout: Duration,
    },
    #[error("`{role}` answered `{op}`{place} with an error: {error}")]
    Remote {
        role: String,
        op: String,
        /// Where the call stood: " (call K of N of a batch)", or empty for a call alone.
        place: String,
        error: ModelError,
    },
    #[error("`{role}` sent an unreadable reply to `{op}`: {message}")]
    BadReply {
        role: String,
        op: String,
        message: String,
    },
    #[error("no component answers `{op}` on the key of `{role}`")]
    NoReply { role: String, op: String },
    #[error("`{role}` died during `{op}`: {cause}")]
    Died {
        role: String,
        op: String,
        cause: String,
    },
    #[error("invalid {what} `{value}`: only letters, digits, '-' and '_'")]
    BadName { what: &'static str, value: String },
    #[error("the endpoint `{endpoint}` is not on loopback: the run's traffic would cross the network in plaintext; use a TLS endpoint (`tls/{address}`) with certificates (schemas/WIRE.md, \"Across hosts\")")]
    Plaintext { endpoint: String, address: String },
    #[error("the TLS endpoint `{endpoint}` needs certificates: {missing}")]
    NoCertificates { endpoint: String, missing: String },
}

fn z<E: std::fmt::Display>(e: E) -> BusError {
    BusError::Zenoh(e.to_string())
}

fn payload_bytes(z: &zenoh::bytes::ZBytes) -> Vec<u8> {
    // A large payload arrives in many slices; one read into a sized buffer is the cheap path.
    let mut out = Vec::with_capacity(z.len());
    let _ = z.reader().read_to_end(&mut out);
    out
}
