//! The contract over zenoh: serve a [`Component`] as a queryable with a liveliness token,
//! and call a remote one with timeouts.

use crate::auth::Access;
use crate::component::{Component, State};
use crate::keys;
use crate::model::{Model, ModelError};
use crate::wire::{
    self, BatchReply, Call, CallTiming, Reply, ReplyData, Request, PROTOCOL_VERSION,
};
use std::io::Read;
use std::process::ExitCode;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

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

fn payload_bytes(z: &zenoh::bytes::ZBytes) -> Vec<u8> {
    // A large payload arrives in many slices; one read into a sized buffer is the cheap path.
    let mut out = Vec::with_capacity(z.len());
    let _ = z.reader().read_to_end(&mut out);
    out
}

/// Serve `component` on `dam/<run>/<role>/rpc` until it is terminated.
pub fn serve<M: Model>(
    session: &Session,
    run: &str,
    role: &str,
    mut component: Component<M>,
) -> Result<(), BusError> {
    for (what, value) in [("run id", run), ("role", role)] {
        if !keys::is_valid_chunk(value) {
            return Err(BusError::BadName {
                what,
                value: value.into(),
            });
        }
    }
    let queryable = session
        .declare_queryable(keys::rpc(run, role))
        .wait()
        .map_err(z)?;
    let _token = session
        .liveliness()
        .declare_token(keys::alive(run, role))
        .wait()
        .map_err(z)?;
    tracing::info!(run, role, "serving");
    while let Ok(query) = queryable.recv() {
        let request = query.payload().map(payload_bytes).unwrap_or_default();
        let (reply, timing) = component.handle_bytes_timed(&request);
        query
            .reply(query.key_expr().clone(), reply)
            .attachment(timing.encode())
            .wait()
            .map_err(z)?;
        if component.state() == State::Terminated {
            break;
        }
    }
    tracing::info!(run, role, "terminated");
    Ok(())
}

/// The whole `main` of a component binary:
/// `NAME --run RUN [--role ROLE] [--connect ENDPOINT]... [--listen ENDPOINT]...`.
/// With no `--connect` and no `--listen` it listens on `tcp/127.0.0.1:7447`.
/// The process exits when terminated, or when the orchestrator of its run disappears.
pub fn component_main<M: Model + 'static>(
    default_role: &str,
    make: impl FnOnce() -> M,
) -> ExitCode {
    component_main_with_args(default_role, make, std::env::args().skip(1).collect())
}

/// [`component_main`] with the arguments given (for a binary that serves several models).
pub fn component_main_with_args<M: Model + 'static>(
    default_role: &str,
    make: impl FnOnce() -> M,
    args: Vec<String>,
) -> ExitCode {
    let _ = tracing_subscriber_init();
    let parsed = match parse_component_args(&args, default_role) {
        Ok(p) => p,
        Err(msg) => {
            eprintln!("{msg}");
            return ExitCode::from(2);
        }
    };
    let Some(parsed) = parsed else {
        return ExitCode::SUCCESS;
    };
    let model = make();
    if parsed.describe {
        match serde_json::to_string_pretty(&model.describe()) {
            Ok(s) => println!("{s}"),
            Err(e) => eprintln!("cannot describe: {e}"),
        }
        return ExitCode::SUCCESS;
    }
    // The password comes from the environment, never the command line.
    let access = match Access::component_from_env(&parsed.role) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{}: {e}", parsed.role);
            return ExitCode::from(2);
        }
    };
    let session = match open(&parsed.endpoints, &access) {
        Ok(s) => s,
        Err(e) => {
            let why = if parsed.endpoints.connect.is_empty() {
                String::new()
            } else {
                format!(
                    "; no session at {} accepted this component: nobody listens there yet, or it was refused (a certificate not signed by the run's CA, or not the run's password in {})",
                    parsed.endpoints.connect.join(", "),
                    crate::auth::PASSWORD_ENV
                )
            };
            eprintln!("{}: cannot open the zenoh session: {e}{why}", parsed.role);
            return ExitCode::from(3);
        }
    };
    // Without its orchestrator a component is an orphan: exit when the orchestrator's
    // liveliness token goes away.
    let watch_key = keys::alive(&parsed.run, "orchestrator");
    let role = parsed.role.clone();
    let _watch = session
        .liveliness()
        .declare_subscriber(&watch_key)
        .callback(move |sample| {
            if sample.kind() == SampleKind::Delete {
                eprintln!("{role}: the orchestrator is gone; exiting");
                std::process::exit(4);
            }
        })
        .wait();
    match serve(&session, &parsed.run, &parsed.role, Component::new(model)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{}: {e}", parsed.role);
            ExitCode::from(1)
        }
    }
}

/// Warnings of our own; zenoh's start-up notes (gossip off, by design) only as errors.
pub const QUIET_LOG_FILTER: &str = "warn,zenoh=error,zenoh_transport=error,zenoh_link_tcp=error";

/// Components log to stderr (the orchestrator keeps it in the run's folder); RUST_LOG
/// selects the level, `warn` by default.
fn tracing_subscriber_init() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(QUIET_LOG_FILTER));
    use std::io::IsTerminal;
    // Colours only on a terminal: the orchestrator keeps a component's stderr in a file and
    // quotes its tail in error messages.
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .try_init()
}

struct ComponentArgs {
    run: String,
    role: String,
    endpoints: Endpoints,
    describe: bool,
}

const COMPONENT_USAGE: &str = "usage: DAM_BUS_PASSWORD=... COMPONENT --run RUN [--role ROLE] [--connect ENDPOINT]... \
[--listen ENDPOINT]... | --describe\n\
  DAM_BUS_PASSWORD   (environment) the role's password for this run, given by the orchestrator\n\
  --run RUN          run id: the component serves dam/RUN/ROLE/rpc\n\
  --role ROLE        role on the bus (default: the component's own)\n\
  --connect EP       zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447\n\
  --listen EP        zenoh endpoint to listen on (default tcp/127.0.0.1:7447 when nothing is given)\n\
  --tls-ca FILE      the run's CA (PEM): needed for tls/ endpoints, which any endpoint off loopback must be\n\
  --tls-certificate FILE, --tls-key FILE   this component's certificate and key (mutual TLS)\n\
  --describe         print the component's description as JSON and exit";

fn parse_component_args(
    args: &[String],
    default_role: &str,
) -> Result<Option<ComponentArgs>, String> {
    let mut run = None;
    let mut role = default_role.to_string();
    let mut endpoints = Endpoints::default();
    let mut describe = false;
    let mut tls = Tls::default();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| {
            it.next()
                .cloned()
                .ok_or_else(|| format!("{name} needs a value\n{COMPONENT_USAGE}"))
        };
        match a.as_str() {
            "--run" => run = Some(value("--run")?),
            "--role" => role = value("--role")?,
            "--connect" => endpoints.connect.push(value("--connect")?),
            "--listen" => endpoints.listen.push(value("--listen")?),
            "--tls-ca" => tls.ca = value("--tls-ca")?.into(),
            "--tls-certificate" => tls.certificate = Some(value("--tls-certificate")?.into()),
            "--tls-key" => tls.key = Some(value("--tls-key")?.into()),
            "--describe" => describe = true,
            "-h" | "--help" => {
                println!("{COMPONENT_USAGE}");
                return Ok(None);
            }
            other => return Err(format!("unknown argument `{other}`\n{COMPONENT_USAGE}")),
        }
    }
    if describe {
        return Ok(Some(ComponentArgs {
            run: String::new(),
            role,
            endpoints,
            describe,
        }));
    }
    let run = run.ok_or_else(|| format!("--run is required\n{COMPONENT_USAGE}"))?;
    if endpoints.connect.is_empty() && endpoints.listen.is_empty() {
        endpoints.listen.push("tcp/127.0.0.1:7447".into());
    }
    if tls != Tls::default() {
        if tls.ca.as_os_str().is_empty() {
            return Err(format!(
                "--tls-certificate and --tls-key need --tls-ca\n{COMPONENT_USAGE}"
            ));
        }
        // Mutual TLS where the component has a certificate: it shows it when it connects,
        // and asks for the orchestrator's when it listens.
        tls.mutual = tls.certificate.is_some();
        endpoints.tls = Some(tls);
    }
    Ok(Some(ComponentArgs {
        run,
        role,
        endpoints,
        describe,
    }))
}

/// One message crossing the bus, as the recorder sees it.
pub struct Traffic<'a> {
    pub role: &'a str,
    /// "call" (master to component) or "reply".
    pub direction: &'static str,
    pub op: &'static str,
    /// Wall-clock send time, nanoseconds since the Unix epoch.
    pub send_time_ns: u64,
    pub sim_time: f64,
    pub bytes: &'a [u8],
}

pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// What a proxy's calls cost: measured on the master's side, and split into the component's
/// own time and the bus's where the component sends its [`CallTiming`] with the reply.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CallStats {
    /// The calls of the contract, each call of a batch counted.
    pub calls: u64,
    /// Messages sent and answered: a batch is one, whatever it holds.
    pub round_trips: u64,
    /// Calls whose reply came with a timing.
    pub timed_calls: u64,
    /// From handing each call to zenoh to holding its reply's bytes \[s\].
    pub round_trip_s: f64,
    /// The round trips of the timed calls alone \[s\].
    pub timed_round_trip_s: f64,
    /// The component's time in its model, over the timed calls \[s\].
    pub work_s: f64,
    /// The component's decoding of calls and encoding of replies, over the timed calls \[s\].
    pub component_codec_s: f64,
    /// The master's encoding of calls and decoding of replies \[s\].
    pub master_codec_s: f64,
}

impl CallStats {
    /// What the transport (zenoh, loopback TCP, the scheduling of the two processes) adds:
    /// the timed round trips less the component's own time \[s\].
    pub fn transport_s(&self) -> f64 {
        (self.timed_round_trip_s - self.work_s - self.component_codec_s).max(0.0)
    }
}

/// What a batch returned: the replies of the calls that succeeded, in order, and the error
/// that stopped it, if any.
#[derive(Debug)]
pub struct BatchOutcome {
    pub replies: Vec<ReplyData>,
    pub error: Option<BusError>,
}

/// A proxy for a component on the bus.
pub struct RemoteComponent {
    session: Session,
    role: String,
    key: String,
    seq: u64,
    /// Longest wait for a reply; a `do_step` may take long, so it has its own.
    pub timeout: Duration,
    pub step_timeout: Duration,
    /// Polled while waiting for a reply: Some(cause) when the component is known dead, so
    /// that a crash is reported at once instead of after the timeout.
    death_probe: Option<DeathProbe>,
    stats: CallStats,
}

/// Tells why a component is dead, or None while it lives.
pub type DeathProbe = Box<dyn Fn() -> Option<String> + Send + Sync>;

impl RemoteComponent {
    pub fn new(session: &Session, run: &str, role: &str) -> Self {
        RemoteComponent {
            session: session.clone(),
            role: role.to_string(),
            key: keys::rpc(run, role),
            seq: 0,
            timeout: Duration::from_secs(30),
            step_timeout: Duration::from_secs(600),
            death_probe: None,
            stats: CallStats::default(),
        }
    }

    /// What this proxy's calls have cost so far.
    pub fn stats(&self) -> CallStats {
        self.stats
    }

    pub fn set_death_probe(&mut self, probe: DeathProbe) {
        self.death_probe = Some(probe);
    }

    fn dead(&self) -> Option<String> {
        self.death_probe.as_ref().and_then(|p| p())
    }

    pub fn role(&self) -> &str {
        &self.role
    }

    /// The sequence number of the last call sent.
    pub fn last_seq(&self) -> u64 {
        self.seq
    }

    /// Number the next call `last + 1`: a run resumed from a checkpoint keeps each role's
    /// sequence across the interruption.
    pub fn continue_after(&mut self, last: u64) {
        self.seq = last;
    }

    /// Wait until the component's queryable answers (it may still be starting).
    pub fn wait_ready(&mut self, within: Duration) -> Result<crate::ComponentInfo, BusError> {
        let start = Instant::now();
        loop {
            let saved = self.timeout;
            self.timeout = Duration::from_millis(500);
            let r = self.call(Call::Describe, 0.0, &mut |_| {});
            self.timeout = saved;
            match r {
                Ok(ReplyData::Info(info)) => return Ok(info),
                Ok(_) => {
                    return Err(BusError::BadReply {
                        role: self.role.clone(),
                        op: "describe".into(),
                        message: "describe did not return a description".into(),
                    })
                }
                Err(BusError::Timeout { .. } | BusError::NoReply { .. })
                    if start.elapsed() < within =>
                {
                    std::thread::sleep(Duration::from_millis(50))
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Send one call and wait for its reply. `record` sees the call and the reply bytes.
    pub fn call(
        &mut self,
        call: Call,
        sim_time: f64,
        record: &mut dyn FnMut(Traffic<'_>),
    ) -> Result<ReplyData, BusError> {
        self.seq += 1;
        let op = call.op();
        let request = Request {
            v: PROTOCOL_VERSION,
            seq: self.seq,
            sim_time,
            call,
        };
        let encoding = Instant::now();
        let bytes = wire::encode(&request).map_err(|e| BusError::BadReply {
            role: self.role.clone(),
            op: op.into(),
            message: e.to_string(),
        })?;
        let mut codec = encoding.elapsed();
        let reply_bytes = self.call_bytes(op, bytes, sim_time, record)?;
        let decoding = Instant::now();
        let reply: Result<Reply, _> = wire::decode(&reply_bytes);
        codec += decoding.elapsed();
        self.stats.master_codec_s += codec.as_secs_f64();
        let reply = reply.map_err(|e| BusError::BadReply {
            role: self.role.clone(),
            op: op.into(),
            message: e.to_string(),
        })?;
        // Calls are one at a time: a reply for another call is no answer to this one. (An
        // error with seq 0 is a component that could not read the call at all: its error
        // says why.)
        let unreadable_call = reply.seq == 0 && reply.error.is_some();
        if reply.seq != self.seq && !unreadable_call {
            return Err(BusError::BadReply {
                role: self.role.clone(),
                op: op.into(),
                message: format!(
                    "the reply carries sequence number {} but the call was number {}",
                    reply.seq, self.seq
                ),
            });
        }
        reply.into_result().map_err(|error| BusError::Remote {
            role: self.role.clone(),
            op: op.into(),
            place: String::new(),
            error,
        })
    }

    /// Send `calls` in one `batch` message and wait for its reply (schemas/WIRE.md "Batches").
    /// Each call takes its own sequence number, and `record` sees each call and its reply as
    /// if they had been sent alone (call, reply, call, reply, ...), with the sim time given
    /// beside each call: the log of a batched run reads as that of single calls. Returns the
    /// replies in order; on an error, those before it with the error (of the call that
    /// failed, named by its op and position, or of the whole message).
    pub fn call_batch(
        &mut self,
        calls: Vec<(Call, f64)>,
        record: &mut dyn FnMut(Traffic<'_>),
    ) -> BatchOutcome {
        match self.try_batch(calls, record) {
            Ok(replies) => BatchOutcome {
                replies,
                error: None,
            },
            Err((replies, e)) => BatchOutcome {
                replies,
                error: Some(e),
            },
        }
    }

    #[allow(clippy::result_large_err)]
    fn try_batch(
        &mut self,
        calls: Vec<(Call, f64)>,
        record: &mut dyn FnMut(Traffic<'_>),
    ) -> Result<Vec<ReplyData>, (Vec<ReplyData>, BusError)> {
        let n = calls.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let first = self.seq + 1;
        self.seq += n as u64;
        let batch_sim_time = calls.last().map_or(0.0, |c| c.1);
        let encoding = Instant::now();
        let bad = |role: &str, op: &str, message: String| BusError::BadReply {
            role: role.into(),
            op: op.into(),
            message,
        };
        // The calls as the log keeps them: each in its own envelope.
        let mut logged: Vec<(&'static str, f64, Vec<u8>)> = Vec::with_capacity(n);
        let mut inner = Vec::with_capacity(n);
        for (k, (call, sim_time)) in calls.into_iter().enumerate() {
            let op = call.op();
            let request = Request {
                v: PROTOCOL_VERSION,
                seq: first + k as u64,
                sim_time,
                call,
            };
            let bytes = wire::encode(&request)
                .map_err(|e| (Vec::new(), bad(&self.role, op, e.to_string())))?;
            logged.push((op, sim_time, bytes));
            inner.push(request.call);
        }
        let ops: Vec<&'static str> = logged.iter().map(|l| l.0).collect();
        let request = Request {
            v: PROTOCOL_VERSION,
            seq: first,
            sim_time: batch_sim_time,
            call: Call::Batch { calls: inner },
        };
        let bytes = wire::encode(&request)
            .map_err(|e| (Vec::new(), bad(&self.role, "batch", e.to_string())))?;
        let mut codec = encoding.elapsed();
        let timeout = if ops.contains(&"do_step") {
            self.step_timeout
        } else {
            self.timeout
        };
        let sent_ns = now_ns();
        let sent = self.send("batch", bytes, timeout).map_err(|e| {
            // Sent, not answered: the log shows the calls without replies.
            for (op, sim_time, bytes) in &logged {
                record(Traffic {
                    role: &self.role,
                    direction: "call",
                    op,
                    send_time_ns: sent_ns,
                    sim_time: *sim_time,
                    bytes,
                });
            }
            (Vec::new(), e)
        })?;
        self.stats.calls += n as u64 - 1;
        let received_ns = now_ns();
        let decoding = Instant::now();
        let reply: Result<Reply, _> = wire::decode(&sent);
        codec += decoding.elapsed();
        let reply = reply.map_err(|e| (Vec::new(), bad(&self.role, "batch", e.to_string())));
        let reply = match reply {
            Ok(r) => r,
            Err(e) => {
                self.stats.master_codec_s += codec.as_secs_f64();
                return Err(e);
            }
        };
        let unreadable_call = reply.seq == 0 && reply.error.is_some();
        if reply.seq != first && !unreadable_call {
            self.stats.master_codec_s += codec.as_secs_f64();
            return Err((
                Vec::new(),
                bad(
                    &self.role,
                    "batch",
                    format!(
                        "the reply carries sequence number {} but the batch was number {first}",
                        reply.seq
                    ),
                ),
            ));
        }
        let items = match reply.into_result() {
            Ok(ReplyData::Batch { replies }) => replies,
            Ok(other) => {
                self.stats.master_codec_s += codec.as_secs_f64();
                return Err((
                    Vec::new(),
                    bad(
                        &self.role,
                        "batch",
                        format!("a batch answered with {other:?}"),
                    ),
                ));
            }
            Err(error) => {
                self.stats.master_codec_s += codec.as_secs_f64();
                return Err((
                    Vec::new(),
                    BusError::Remote {
                        role: self.role.clone(),
                        op: "batch".into(),
                        place: String::new(),
                        error,
                    },
                ));
            }
        };
        let complete = items.len() == n && items.iter().all(|i| i.error.is_none());
        let stopped = items.len() <= n
            && items.last().is_some_and(|i| i.error.is_some())
            && items[..items.len() - 1].iter().all(|i| i.error.is_none());
        if !(complete || stopped) {
            self.stats.master_codec_s += codec.as_secs_f64();
            return Err((
                Vec::new(),
                bad(
                    &self.role,
                    "batch",
                    format!(
                        "{} replies to a batch of {n} calls (all of them, or up to the first error)",
                        items.len()
                    ),
                ),
            ));
        }
        let mut out = Vec::with_capacity(items.len());
        let mut failure = None;
        for (k, (item, (op, sim_time, call_bytes))) in items.into_iter().zip(&logged).enumerate() {
            let BatchReply { ok, error } = item;
            let single = Reply {
                v: PROTOCOL_VERSION,
                seq: first + k as u64,
                ok,
                error,
            };
            let encoding = Instant::now();
            let reply_bytes = wire::encode(&single).unwrap_or_default();
            codec += encoding.elapsed();
            record(Traffic {
                role: &self.role,
                direction: "call",
                op,
                send_time_ns: sent_ns,
                sim_time: *sim_time,
                bytes: call_bytes,
            });
            record(Traffic {
                role: &self.role,
                direction: "reply",
                op,
                send_time_ns: received_ns,
                sim_time: *sim_time,
                bytes: &reply_bytes,
            });
            match single.into_result() {
                Ok(data) => out.push(data),
                Err(error) => {
                    failure = Some(BusError::Remote {
                        role: self.role.clone(),
                        op: op.to_string(),
                        place: format!(" (call {} of {n} of a batch)", k + 1),
                        error,
                    })
                }
            }
        }
        self.stats.master_codec_s += codec.as_secs_f64();
        match failure {
            None => Ok(out),
            Some(e) => Err((out, e)),
        }
    }

    /// Send encoded request bytes; return the reply bytes (used by replay, which resends
    /// recorded bytes verbatim).
    pub fn call_bytes(
        &mut self,
        op: &'static str,
        bytes: Vec<u8>,
        sim_time: f64,
        record: &mut dyn FnMut(Traffic<'_>),
    ) -> Result<Vec<u8>, BusError> {
        let timeout = if op == "do_step" {
            self.step_timeout
        } else {
            self.timeout
        };
        record(Traffic {
            role: &self.role,
            direction: "call",
            op,
            send_time_ns: now_ns(),
            sim_time,
            bytes: &bytes,
        });
        let out = self.send(op, bytes, timeout)?;
        record(Traffic {
            role: &self.role,
            direction: "reply",
            op,
            send_time_ns: now_ns(),
            sim_time,
            bytes: &out,
        });
        Ok(out)
    }

    /// One message out, its reply's bytes back, counted and timed as one round trip.
    fn send(&mut self, op: &str, bytes: Vec<u8>, timeout: Duration) -> Result<Vec<u8>, BusError> {
        let sent = Instant::now();
        let replies = self
            .session
            .get(&self.key)
            .payload(bytes)
            // One component answers: deliver its reply at once, without waiting for the
            // query to be finalised (consolidation would hold it until then).
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(timeout)
            .wait()
            .map_err(z)?;
        let start = Instant::now();
        let reply = loop {
            match replies.recv_timeout(Duration::from_millis(50)) {
                Ok(Some(r)) => break r,
                Ok(None) => {}
                // The reply channel closed without a reply: nobody answers the key, or the
                // component's session went away. A dying process may take a moment to be
                // reaped: give the probe up to a second to name the cause.
                Err(_) => {
                    let closed = Instant::now();
                    loop {
                        if let Some(cause) = self.dead() {
                            return Err(BusError::Died {
                                role: self.role.clone(),
                                op: op.into(),
                                cause,
                            });
                        }
                        if self.death_probe.is_none() || closed.elapsed() > Duration::from_secs(1) {
                            break;
                        }
                        std::thread::sleep(Duration::from_millis(20));
                    }
                    return Err(BusError::NoReply {
                        role: self.role.clone(),
                        op: op.into(),
                    });
                }
            }
            if let Some(cause) = self.dead() {
                return Err(BusError::Died {
                    role: self.role.clone(),
                    op: op.into(),
                    cause,
                });
            }
            if start.elapsed() > timeout + Duration::from_millis(200) {
                return Err(BusError::Timeout {
                    role: self.role.clone(),
                    op: op.into(),
                    timeout,
                });
            }
        };
        let (out, timing) = match reply.result() {
            Ok(sample) => (
                payload_bytes(sample.payload()),
                sample
                    .attachment()
                    .and_then(|a| CallTiming::decode(&a.to_bytes())),
            ),
            // zenoh answers a query that expired with an error reply of its own.
            Err(e) if payload_bytes(e.payload()) == b"Timeout" => {
                if let Some(cause) = self.dead() {
                    return Err(BusError::Died {
                        role: self.role.clone(),
                        op: op.into(),
                        cause,
                    });
                }
                return Err(BusError::Timeout {
                    role: self.role.clone(),
                    op: op.into(),
                    timeout,
                });
            }
            Err(e) => {
                return Err(BusError::BadReply {
                    role: self.role.clone(),
                    op: op.into(),
                    message: String::from_utf8_lossy(&payload_bytes(e.payload())).into_owned(),
                })
            }
        };
        let round_trip = sent.elapsed().as_secs_f64();
        self.stats.calls += 1;
        self.stats.round_trips += 1;
        self.stats.round_trip_s += round_trip;
        if let Some(t) = timing {
            self.stats.timed_calls += 1;
            self.stats.timed_round_trip_s += round_trip;
            self.stats.work_s += t.work_s;
            self.stats.component_codec_s += t.codec_s;
        }
        Ok(out)
    }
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
