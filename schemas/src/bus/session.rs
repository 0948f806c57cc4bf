//! A run's zenoh session: where it listens and what it connects to, the checks that keep
//! plaintext on loopback and TLS with its certificates, the configuration, and opening it.

use super::{z, BusError};
use crate::auth::Access;
use zenoh::{Session, Wait};

/// Where a session listens and what it connects to. The default is loopback only.
#[derive(Debug, Clone, Default)]
pub struct Endpoints {
    /// e.g. `tcp/127.0.0.1:0` (any free port). Empty: listen nowhere.
    pub listen: Vec<String>,
    /// e.g. `tcp/127.0.0.1:7447`.
    pub connect: Vec<String>,
    /// The certificates of the session's TLS endpoints (`tls/...`), which any endpoint off
    /// loopback must be.
    pub tls: Option<Tls>,
}

/// The certificates of a session's TLS links (PEM files).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tls {
    /// The certificate authority the other side's certificate must be signed by (the run's
    /// CA of `orchestrator certs`).
    pub ca: std::path::PathBuf,
    /// This side's certificate and its private key: presented when it listens, and when
    /// it connects to a listener that asks (mutual TLS).
    pub certificate: Option<std::path::PathBuf>,
    pub key: Option<std::path::PathBuf>,
    /// A listener that refuses a connection without a certificate signed by `ca`.
    pub mutual: bool,
}

/// The host of an endpoint `PROTOCOL/HOST:PORT[#...]`, without brackets; None for one
/// without a host (a Unix socket).
fn endpoint_host(endpoint: &str) -> Option<(&str, &str, &str)> {
    let (protocol, rest) = endpoint.split_once('/')?;
    let address = rest.split(['#', '?']).next().unwrap_or(rest);
    let (host, _) = address.rsplit_once(':')?;
    Some((
        protocol,
        address,
        host.trim_start_matches('[').trim_end_matches(']'),
    ))
}

/// Whether an endpoint stays on this machine: a loopback address, `localhost`, or a Unix
/// socket.
pub fn is_loopback(endpoint: &str) -> bool {
    if endpoint.starts_with("unixsock-stream/") {
        return true;
    }
    match endpoint_host(endpoint) {
        Some((_, _, host)) => {
            host == "localhost"
                || host
                    .parse::<std::net::IpAddr>()
                    .is_ok_and(|ip| ip.is_loopback())
        }
        None => false,
    }
}

/// Refuse a session whose traffic could leave the machine in plaintext: every endpoint
/// off loopback must be `tls/`, and TLS endpoints need the certificates.
pub fn check_endpoints(endpoints: &Endpoints) -> Result<(), BusError> {
    let all = endpoints.listen.iter().map(|e| (e, true));
    for (ep, listening) in all.chain(endpoints.connect.iter().map(|e| (e, false))) {
        let tls = ep.starts_with("tls/");
        if !tls && !is_loopback(ep) {
            let address = endpoint_host(ep).map_or(ep.as_str(), |h| h.1).to_string();
            return Err(BusError::Plaintext {
                endpoint: ep.clone(),
                address,
            });
        }
        if tls {
            let missing = match &endpoints.tls {
                None => Some("no certificate authority (ca)".to_string()),
                Some(t) if listening && (t.certificate.is_none() || t.key.is_none()) => {
                    Some("a listener needs its certificate and key".to_string())
                }
                Some(t) if t.certificate.is_some() != t.key.is_some() => {
                    Some("a certificate goes with its key".to_string())
                }
                Some(_) => None,
            };
            if let Some(missing) = missing {
                return Err(BusError::NoCertificates {
                    endpoint: ep.clone(),
                    missing,
                });
            }
        }
    }
    Ok(())
}

/// Put the TLS certificates into a zenoh configuration.
fn apply_tls(c: &mut zenoh::Config, tls: &Tls) -> Result<(), BusError> {
    let path = |p: &std::path::Path| -> Result<String, BusError> {
        // zenoh reads the files when a link opens: say which one is missing now.
        std::fs::metadata(p).map_err(|e| BusError::NoCertificates {
            endpoint: "tls".into(),
            missing: format!("{}: {e}", p.display()),
        })?;
        serde_json::to_string(&p.display().to_string()).map_err(z)
    };
    c.insert_json5("transport/link/tls/root_ca_certificate", &path(&tls.ca)?)
        .map_err(z)?;
    if let (Some(cert), Some(key)) = (&tls.certificate, &tls.key) {
        for side in ["listen", "connect"] {
            c.insert_json5(
                &format!("transport/link/tls/{side}_certificate"),
                &path(cert)?,
            )
            .map_err(z)?;
            c.insert_json5(
                &format!("transport/link/tls/{side}_private_key"),
                &path(key)?,
            )
            .map_err(z)?;
        }
    }
    c.insert_json5(
        "transport/link/tls/enable_mtls",
        if tls.mutual { "true" } else { "false" },
    )
    .map_err(z)?;
    // zenoh checks that the listener's certificate names the host it was reached at
    // (`orchestrator certs --host`), against the CA given (and the public roots: the name
    // check is what keeps a certificate of another's host out).
    Ok(())
}

/// A zenoh configuration, with the password dictionary it names (a private temporary
/// file that must exist until the session is open).
pub struct BusConfig {
    pub zenoh: zenoh::Config,
    dictionary: Option<tempfile::TempDir>,
}

/// A zenoh configuration that keeps the session on the given endpoints: peer mode, no
/// multicast scouting, no gossip, so nothing is announced or heard beyond them; and the
/// session authenticated as `access` says (crate::auth).
pub fn config(endpoints: &Endpoints, access: &Access) -> Result<BusConfig, BusError> {
    check_endpoints(endpoints)?;
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", r#""peer""#).map_err(z)?;
    c.insert_json5("scouting/multicast/enabled", "false")
        .map_err(z)?;
    c.insert_json5("scouting/gossip/enabled", "false")
        .map_err(z)?;
    let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    c.insert_json5("listen/endpoints", &list(&endpoints.listen))
        .map_err(z)?;
    c.insert_json5("connect/endpoints", &list(&endpoints.connect))
        .map_err(z)?;
    if !endpoints.connect.is_empty() {
        // A session that cannot connect (refused credentials, nobody listening) fails to
        // open with zenoh's reason, instead of retrying unseen for ever.
        c.insert_json5("connect/exit_on_failure", "true")
            .map_err(z)?;
        c.insert_json5("connect/timeout_ms", "10000").map_err(z)?;
    }
    if let Some(tls) = &endpoints.tls {
        apply_tls(&mut c, tls)?;
    }
    // Large fields go through shared memory between processes on this machine.
    c.insert_json5("transport/shared_memory/enabled", "true")
        .map_err(z)?;
    let dictionary = crate::auth::apply(&mut c, access).map_err(BusError::Zenoh)?;
    Ok(BusConfig {
        zenoh: c,
        dictionary,
    })
}

/// Open a session; the password dictionary is removed once zenoh has read it.
pub fn open_config(config: BusConfig) -> Result<Session, BusError> {
    let session = zenoh::open(config.zenoh).wait().map_err(z);
    drop(config.dictionary);
    session
}

pub fn open(endpoints: &Endpoints, access: &Access) -> Result<Session, BusError> {
    open_config(config(endpoints, access)?)
}

/// A loopback TCP endpoint on a port that is free now. (zenoh's own query of the listening
/// locators is unstable API; binding port 0 and reading it back is the stable way.)
pub fn free_loopback_endpoint() -> Result<String, BusError> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(z)?;
    let port = l.local_addr().map_err(z)?.port();
    Ok(format!("tcp/127.0.0.1:{port}"))
}

/// A fresh run id: the key space `dam/<run>/...` of one run.
pub fn new_run_id() -> String {
    let u = uuid::Uuid::new_v4().simple().to_string();
    format!("r{}", &u[..12])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endpoint_off_loopback_must_be_tls_with_certificates() {
        let only = |listen: &[&str], connect: &[&str], tls: Option<Tls>| {
            check_endpoints(&Endpoints {
                listen: listen.iter().map(|s| s.to_string()).collect(),
                connect: connect.iter().map(|s| s.to_string()).collect(),
                tls,
            })
        };
        for ep in [
            "tcp/127.0.0.1:0",
            "tcp/127.3.4.5:7447",
            "tcp/[::1]:7447",
            "tcp/localhost:7447",
            "unixsock-stream//tmp/dam.sock",
        ] {
            only(&[ep], &[ep], None).unwrap_or_else(|e| panic!("{ep}: {e}"));
        }
        for ep in [
            "tcp/0.0.0.0:7447",
            "tcp/10.0.0.1:7447",
            "udp/192.168.1.2:7447",
        ] {
            let e = only(&[], &[ep], None).unwrap_err().to_string();
            assert!(
                e.contains("not on loopback") && e.contains("tls/"),
                "{ep}: {e}"
            );
        }
        let e = only(&["tls/10.0.0.1:7447"], &[], None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("certificate authority"), "{e}");
        let ca_only = Tls {
            ca: "ca.pem".into(),
            ..Default::default()
        };
        let e = only(&["tls/10.0.0.1:7447"], &[], Some(ca_only.clone()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("listener needs its certificate and key"), "{e}");
        // Connecting with the CA alone is fine (no mutual TLS then).
        only(&[], &["tls/10.0.0.1:7447"], Some(ca_only)).unwrap();
    }
}
