//! Serving a component on the bus: the queryable that answers its calls, and the whole
//! `main` of a component binary with its arguments and logging.

use super::{open, payload_bytes, z, BusError, Endpoints, Tls};
use crate::auth::Access;
use crate::component::{Component, State};
use crate::keys;
use crate::model::Model;
use std::process::ExitCode;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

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
