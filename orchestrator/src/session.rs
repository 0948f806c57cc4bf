//! The orchestrator's session of one run, and its components started (or attached to) and
//! described on it: what a run, a replay and the parameter check before a study share.

use crate::case::Case;
use crate::launch::{self, ChildComponent};
use crate::run_error::RunError;
use schemas::bus::{self, BusError, Endpoints, RemoteComponent};
use schemas::ComponentInfo;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A component as the master sees it.
pub struct Peer {
    pub proxy: RemoteComponent,
    pub info: ComponentInfo,
    pub child: Option<ChildComponent>,
}

/// The components of a run, described, on the session that reaches them.
pub struct Started {
    pub run_id: String,
    /// Kept open while the components are used (the proxies share it).
    pub session: zenoh::Session,
    /// `dam/<run>/orchestrator/alive`: the components exit when it goes.
    pub token: zenoh::liveliness::LivelinessToken,
    pub peers: BTreeMap<&'static str, Peer>,
}

/// Open a fresh run's session (also listening on `listen`), start every role's component
/// as a child process logging into `log_dir` (a relative program path resolved against
/// `case_dir`) or attach to it, and wait until each has described itself.
pub fn start_components(
    case: &Case,
    listen: &[String],
    case_dir: &Path,
    log_dir: &Path,
) -> Result<Started, RunError> {
    let run_id = bus::new_run_id();
    // The case's endpoints beside the flag's; the loopback one is always open.
    let mut listen: Vec<String> = listen.to_vec();
    listen.extend(
        case.bus
            .listen
            .iter()
            .filter(|e| e.as_str() != crate::case::OWN_ENDPOINT)
            .cloned(),
    );
    check_endpoint_list("bus.listen", &listen).map_err(RunError::Setup)?;
    let tls = tls_files(&case.bus, case_dir);
    let attach_connect: Vec<String> = case
        .components
        .values()
        .filter(|l| l.attach)
        .flat_map(|l| l.connect.clone())
        .collect();
    let (started, attached): (Vec<&str>, Vec<&str>) = case
        .roles()
        .into_iter()
        .partition(|r| !case.components.get(*r).is_some_and(|l| l.attach));
    let access =
        crate::access::RunAccess::new(&run_id, &started, &attached).map_err(RunError::Setup)?;
    bus::check_endpoints(&Endpoints {
        listen: listen.clone(),
        connect: attach_connect.clone(),
        tls: tls.clone(),
    })
    .map_err(|e| RunError::Setup(format!("the case's [bus] or --listen: {e}")))?;
    let (session, token, own) = open_run_session(
        &run_id,
        &listen,
        attach_connect,
        tls,
        &access.session_access(),
    )?;
    let connect = vec![own];
    std::fs::create_dir_all(log_dir)
        .map_err(|e| RunError::Setup(format!("{}: {e}", log_dir.display())))?;

    let mut peers = BTreeMap::new();
    // Start every process first, then wait for all: their start-ups overlap.
    let mut pending = Vec::new();
    for role in case.roles() {
        let launch_cfg = case.components.get(role);
        let (run, child) = match launch_cfg {
            Some(l) if l.attach => (l.run.clone().unwrap_or_else(|| run_id.clone()), None),
            _ => {
                let child = launch::spawn(
                    role,
                    launch_cfg,
                    &run_id,
                    &connect,
                    access.password(role).unwrap_or_default(),
                    log_dir,
                    case_dir,
                )
                .map_err(RunError::Setup)?;
                (run_id.clone(), Some(child))
            }
        };
        let mut proxy = RemoteComponent::new(&session, &run, role);
        proxy.timeout = timeout("coupling.call_timeout_s", case.coupling.call_timeout_s)?;
        proxy.step_timeout = timeout("coupling.step_timeout_s", case.coupling.step_timeout_s)?;
        if let Some(c) = &child {
            proxy.set_death_probe(Box::new(c.death_probe()));
        }
        pending.push((role, proxy, child));
    }
    let within = timeout("coupling.start_timeout_s", case.coupling.start_timeout_s)?;
    for (role, mut proxy, child) in pending {
        let info = proxy.wait_ready(within).map_err(|e| match (&child, e) {
            (Some(c), BusError::Timeout { .. } | BusError::NoReply { .. }) => match c.death() {
                Some(cause) => RunError::Bus(BusError::Died {
                    role: role.into(),
                    op: "start".into(),
                    cause,
                }),
                None => RunError::Bus(BusError::Timeout {
                    role: role.into(),
                    op: "describe".into(),
                    timeout: within,
                }),
            },
            (_, e) => RunError::Bus(e),
        })?;
        if info.role != role {
            tracing::info!(
                "the component serving `{role}` describes itself as role `{}`",
                info.role
            );
        }
        peers.insert(role, Peer { proxy, info, child });
    }
    Ok(Started {
        run_id,
        session,
        token,
        peers,
    })
}

/// The orchestrator's session of one run: listening on a free loopback port (plus `listen`),
/// connected to `connect`, authenticated and accepting as `access` says, holding `dam/<run>/orchestrator/alive` so that its components exit
/// when it goes. Returns the loopback endpoint its components connect to.
pub fn open_run_session(
    run_id: &str,
    listen: &[String],
    connect: Vec<String>,
    tls: Option<bus::Tls>,
    access: &schemas::auth::Access,
) -> Result<(zenoh::Session, zenoh::liveliness::LivelinessToken, String), RunError> {
    let own = bus::free_loopback_endpoint()?;
    let mut all_listen = vec![own.clone()];
    all_listen.extend(listen.iter().cloned());
    let session = bus::open(
        &Endpoints {
            listen: all_listen,
            connect,
            tls,
        },
        access,
    )
    .map_err(|e| match e {
        // zenoh's error, a JSON5 or bind error with its source paths: the first line.
        BusError::Zenoh(m) if !listen.is_empty() => RunError::Setup(format!(
            "cannot open the bus listening on {} (--listen or [bus] listen) and on {own}: {}",
            listen.join(", "),
            m.lines().next().unwrap_or("")
        )),
        e => RunError::Bus(e),
    })?;
    let token = zenoh::Wait::wait(
        session
            .liveliness()
            .declare_token(schemas::keys::alive(run_id, "orchestrator")),
    )
    .map_err(|e| {
        RunError::Setup(format!(
            "cannot declare the orchestrator's liveliness token: {e}"
        ))
    })?;
    Ok((session, token, own))
}

/// A timeout of the case as a `Duration` (case/validate.rs caps them; `Duration::from_secs_f64`
/// would panic on a negative, non-finite or huge one).
pub fn timeout(key: &str, seconds: f64) -> Result<Duration, RunError> {
    Duration::try_from_secs_f64(seconds)
        .map_err(|e| RunError::Setup(format!("case key `{key}`: {seconds} s: {e}")))
}

pub fn case_dir(path: &Path) -> PathBuf {
    path.parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// The transports an endpoint may name (zenoh's `PROTOCOL/ADDRESS`).
const PROTOCOLS: [&str; 6] = ["tcp", "udp", "tls", "quic", "ws", "unixsock-stream"];

/// The TLS certificates of `[bus]`, relative paths against the case's folder; None
/// without a CA.
pub fn tls_files(b: &crate::case::Bus, case_dir: &Path) -> Option<bus::Tls> {
    let at = |p: &PathBuf| case_dir.join(p);
    b.ca.as_ref().map(|ca| bus::Tls {
        ca: at(ca),
        certificate: b.certificate.as_ref().map(at),
        key: b.key.as_ref().map(at),
        mutual: b.mutual_tls,
    })
}

/// Check `--listen` endpoints before anything starts, in the option's words (zenoh's own
/// error is a JSON5 parse error naming its sources).
pub fn check_listen(listen: &[String]) -> Result<(), String> {
    check_endpoint_list("--listen", listen)
}

/// [`check_listen`] for the endpoints of `what` (an option or a case key).
pub fn check_endpoint_list(what: &str, listen: &[String]) -> Result<(), String> {
    for ep in listen {
        let example = "e.g. tls/0.0.0.0:7447";
        let Some((protocol, address)) = ep.split_once('/') else {
            return Err(format!(
                "{what} `{ep}`: not an endpoint PROTOCOL/ADDRESS ({example})"
            ));
        };
        if !PROTOCOLS.contains(&protocol) {
            return Err(format!(
                "{what} `{ep}`: unknown protocol `{protocol}` (one of {}; {example})",
                PROTOCOLS.join(", ")
            ));
        }
        if protocol != "unixsock-stream" {
            let port = address
                .split('#')
                .next()
                .and_then(|a| a.rsplit_once(':'))
                .filter(|(host, _)| !host.is_empty())
                .map(|(_, port)| port.parse::<u16>());
            if !matches!(port, Some(Ok(_))) {
                return Err(format!(
                    "{what} `{ep}`: the address `{address}` must be HOST:PORT with a port from 0 to 65535 ({example})"
                ));
            }
        }
        if ep.parse::<zenoh::config::EndPoint>().is_err() {
            return Err(format!(
                "{what} `{ep}`: not an endpoint zenoh accepts ({example})"
            ));
        }
    }
    Ok(())
}
