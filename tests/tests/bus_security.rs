//! A run's bus belongs to the run (schemas/WIRE.md, "Security"):
//! - an intruder with the run id and the port (read from a component's world-readable
//!   command line, as any local user can) but not the credentials cannot join or answer,
//!   and the run completes with results identical to a run without it;
//! - a component with valid credentials for one role cannot answer for another (zenoh
//!   access control), which it does when the rule is left out (the control);
//! - a reply that carries another call's sequence number is refused.

mod common;
use common::*;
use schemas::auth::{Access, Authenticated, Credentials};
use schemas::bus::{self, BusError, Endpoints, RemoteComponent};
use schemas::wire::{self, Call, Reply, ReplyData};
use schemas::ModelError;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::Wait;

fn ode_cmd() -> Vec<String> {
    vec![ode_bin().display().to_string()]
}

/// `(pid, argv)` of the processes whose parent is `parent`.
#[cfg(target_os = "linux")]
fn children_of(parent: u32) -> Vec<(u32, Vec<String>)> {
    let mut out = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in dir.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
        // pid (comm) state ppid ...: the comm may hold spaces, so split after its ')'.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|s| s.parse::<u32>().ok());
        if ppid == Some(parent) {
            let cmdline = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
            let argv = cmdline
                .split(|b| *b == 0)
                .filter(|a| !a.is_empty())
                .map(|a| String::from_utf8_lossy(a).into_owned())
                .collect();
            out.push((pid, argv));
        }
    }
    out
}

fn arg_after(argv: &[String], flag: &str) -> Option<String> {
    argv.iter()
        .position(|a| a == flag)
        .and_then(|i| argv.get(i + 1).cloned())
}

/// What the intruder managed.
#[derive(Debug, Default)]
struct Intrusion {
    /// The run id and the endpoint were read from a component's command line.
    found: Option<(String, String)>,
    /// Attempts to open a session connected to the run's endpoint, and how many opened.
    attempts: u64,
    opened: u64,
    /// Queries that reached the intruder's queryables, and replies its own calls got.
    queries_seen: u64,
    replies_got: u64,
}

/// Read the run id and the port from the components' command lines, then keep trying to
/// join the run, without credentials and with guessed ones, answering any call it sees
/// with an error and calling the components itself.
#[cfg(target_os = "linux")]
fn intrude(orchestrator_pid: u32, stop: Arc<AtomicBool>) -> Intrusion {
    let mut found = None;
    while found.is_none() && !stop.load(Ordering::SeqCst) {
        for (_, argv) in children_of(orchestrator_pid) {
            if let (Some(run), Some(ep)) =
                (arg_after(&argv, "--run"), arg_after(&argv, "--connect"))
            {
                found = Some((run, ep));
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut result = Intrusion {
        found: found.clone(),
        ..Default::default()
    };
    let Some((run, endpoint)) = found else {
        return result;
    };
    let queries = Arc::new(AtomicU64::new(0));
    let guesses = [
        Access::Open,
        Access::component(Credentials {
            user: "fluid".into(),
            password: "0".repeat(64),
        }),
        Access::component(Credentials {
            user: "orchestrator".into(),
            password: run.repeat(4),
        }),
    ];
    let mut k = 0;
    while !stop.load(Ordering::SeqCst) {
        let access = &guesses[k % guesses.len()];
        k += 1;
        result.attempts += 1;
        let Ok(session) = bus::open(
            &Endpoints {
                listen: vec![],
                connect: vec![endpoint.clone()],
                tls: None,
            },
            access,
        ) else {
            continue;
        };
        result.opened += 1;
        // Answer as the fluid and the solid, at once, with an error (the attack).
        let mut queryables = Vec::new();
        for role in ["fluid", "solid"] {
            let seen = queries.clone();
            if let Ok(q) = session
                .declare_queryable(schemas::keys::rpc(&run, role))
                .callback(move |query| {
                    seen.fetch_add(1, Ordering::SeqCst);
                    let bytes = query
                        .payload()
                        .map(|p| p.to_bytes().into_owned())
                        .unwrap_or_default();
                    let seq = wire::peek_seq(&bytes).unwrap_or(0);
                    let reply = Reply::error(seq, ModelError::OutOfOrder("intruder".into()));
                    let _ = query
                        .reply(
                            query.key_expr().clone(),
                            wire::encode(&reply).unwrap_or_default(),
                        )
                        .wait();
                })
                .wait()
            {
                queryables.push(q);
            }
        }
        // And call the fluid itself.
        if let Ok(replies) = session
            .get(schemas::keys::rpc(&run, "fluid"))
            .payload(
                wire::encode(&schemas::Request {
                    v: 1,
                    seq: 1,
                    sim_time: 0.0,
                    call: Call::Describe,
                })
                .unwrap_or_default(),
            )
            .timeout(Duration::from_millis(300))
            .wait()
        {
            while let Ok(r) = replies.recv() {
                if r.result().is_ok() {
                    result.replies_got += 1;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(100));
        drop(queryables);
        let _ = session.close().wait();
    }
    result.queries_seen = queries.load(Ordering::SeqCst);
    result
}

/// Run `case` with the orchestrator binary into `out`; with an intruder when asked.
fn run_case(
    case: &Path,
    out: &Path,
    with_intruder: bool,
) -> (serde_json::Value, Option<Intrusion>) {
    let mut child = Command::new(orchestrator_bin())
        .args([
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("orchestrator starts");
    let stop = Arc::new(AtomicBool::new(false));
    let intruder = with_intruder.then(|| {
        let (pid, stop) = (child.id(), stop.clone());
        std::thread::spawn(move || intrude(pid, stop))
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "the run hangs");
        std::thread::sleep(Duration::from_millis(20));
    };
    stop.store(true, Ordering::SeqCst);
    let intrusion = intruder.map(|t| t.join().expect("the intruder thread"));
    let mut err = String::new();
    use std::io::Read;
    let _ = child.stderr.take().unwrap().read_to_string(&mut err);
    assert!(status.success(), "the run failed: {err}");
    (summary(out), intrusion)
}

#[cfg(target_os = "linux")]
#[test]
fn an_intruder_with_the_run_id_and_port_cannot_join_and_the_results_are_identical() {
    // 150 coupling steps of 10 fluid steps: a few seconds of calls for the intruder to try.
    let (n, steps, ratio, dt) = (16, 150, 10, 0.02);
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    std::fs::write(
        &case,
        ode_case(n, steps, ratio, dt, &ode_cmd(), &ode_cmd(), ""),
    )
    .unwrap();
    let (clean, _) = run_case(&case, &dir.path().join("clean"), false);
    let (attacked, intrusion) = run_case(&case, &dir.path().join("attacked"), true);
    let intrusion = intrusion.unwrap();
    println!("{intrusion:?}");
    assert!(
        intrusion.found.is_some(),
        "the intruder should find the run id and the port on a command line"
    );
    assert!(intrusion.attempts > 0, "{intrusion:?}");
    assert_eq!(intrusion.opened, 0, "the intruder joined: {intrusion:?}");
    assert_eq!(intrusion.queries_seen, 0, "{intrusion:?}");
    assert_eq!(intrusion.replies_got, 0, "{intrusion:?}");
    for s in [&clean, &attacked] {
        assert_eq!(s["status"], "completed");
        assert_eq!(s["coupling"]["fluid_steps"], steps * ratio);
    }
    // Identical results: every field moved, bit for bit, against each other and against
    // the exact discrete answer.
    let (solid_sent, fluid_sent) = reference(n, steps, ratio, dt);
    for (role, want) in [("solid", &solid_sent), ("fluid", &fluid_sent)] {
        let a = recorded_gets(&dir.path().join("clean/run.mcap"), role, "x");
        let b = recorded_gets(&dir.path().join("attacked/run.mcap"), role, "x");
        assert_eq!(a.len(), want.len());
        assert_eq!(b.len(), want.len());
        for (k, ((x, y), w)) in a.iter().zip(&b).zip(want.iter()).enumerate() {
            assert_bits_equal(&format!("{role} x, transfer {k}, attacked run"), y, w);
            assert_bits_equal(&format!("{role} x, transfer {k}, clean run"), x, w);
        }
    }
}

/// The orchestrator's side of a two-role run, on a fresh port; and a real `ode-component`
/// serving `fluid` with its password.
struct TwoRoles {
    run: String,
    endpoint: String,
    access: orchestrator::access::RunAccess,
    session: zenoh::Session,
    _fluid: Killed,
}

struct Killed(std::process::Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn two_roles(reserve_keys: bool) -> TwoRoles {
    let run = bus::new_run_id();
    let endpoint = bus::free_loopback_endpoint().unwrap();
    let access = orchestrator::access::RunAccess::new(&run, &["fluid", "mapper"], &[]).unwrap();
    let mut session_access = access.session_access();
    if !reserve_keys {
        if let Access::Authenticated(Authenticated { reserved_keys, .. }) = &mut session_access {
            *reserved_keys = None;
        }
    }
    let session = bus::open(
        &Endpoints {
            listen: vec![endpoint.clone()],
            connect: vec![],
            tls: None,
        },
        &session_access,
    )
    .unwrap();
    let fluid = Command::new(ode_bin())
        .args(["--run", &run, "--role", "fluid", "--connect", &endpoint])
        .env(
            schemas::auth::PASSWORD_ENV,
            access.password("fluid").unwrap(),
        )
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let fluid = Killed(fluid);
    // Up and answering before any impostor comes.
    RemoteComponent::new(&session, &run, "fluid")
        .wait_ready(Duration::from_secs(20))
        .unwrap();
    TwoRoles {
        run,
        endpoint,
        access,
        session,
        _fluid: fluid,
    }
}

/// A session authenticated as `user` that answers every call on the fluid's key at once,
/// with an error carrying the call's sequence number (shifted by `seq_shift`).
fn impostor(
    t: &TwoRoles,
    user: &str,
    seq_shift: u64,
) -> (zenoh::Session, zenoh::query::Queryable<()>) {
    let session = bus::open(
        &Endpoints {
            listen: vec![],
            connect: vec![t.endpoint.clone()],
            tls: None,
        },
        &Access::component(Credentials {
            user: user.into(),
            password: t.access.password(user).unwrap().into(),
        }),
    )
    .expect("an authenticated component joins");
    let q = session
        .declare_queryable(schemas::keys::rpc(&t.run, "fluid"))
        .callback(move |query| {
            let bytes = query
                .payload()
                .map(|p| p.to_bytes().into_owned())
                .unwrap_or_default();
            let seq = wire::peek_seq(&bytes).unwrap_or(0) + seq_shift;
            let reply = Reply::error(seq, ModelError::OutOfOrder("impostor".into()));
            let _ = query
                .reply(query.key_expr().clone(), wire::encode(&reply).unwrap())
                .wait();
        })
        .wait()
        .unwrap();
    // Let the declaration reach the orchestrator's session.
    std::thread::sleep(Duration::from_millis(300));
    (session, q)
}

/// Describes answered by the impostor, out of `n`.
fn impostor_answers(t: &TwoRoles, n: usize) -> usize {
    let mut proxy = RemoteComponent::new(&t.session, &t.run, "fluid");
    let mut nop = |_: bus::Traffic<'_>| {};
    (0..n)
        .filter(|_| match proxy.call(Call::Describe, 0.0, &mut nop) {
            Ok(ReplyData::Info(info)) => {
                assert_eq!(info.name, "ode-component");
                false
            }
            Err(BusError::Remote { error, .. }) => error.to_string().contains("impostor"),
            other => panic!("describe answered {other:?}"),
        })
        .count()
}

#[test]
fn one_component_cannot_answer_for_another_role() {
    // The control: without the access-control rule, the mapper's session (in this process,
    // so faster than the fluid's) answers some of the fluid's calls.
    let open = two_roles(false);
    let (_s, _q) = impostor(&open, "mapper", 0);
    let heard = impostor_answers(&open, 40);
    assert!(
        heard > 0,
        "the control did not show the impostor: the test would prove nothing"
    );
    // With the rule (the orchestrator's default), never.
    let guarded = two_roles(true);
    let (_s, _q) = impostor(&guarded, "mapper", 0);
    assert_eq!(impostor_answers(&guarded, 40), 0);
}

#[test]
fn a_reply_with_another_calls_sequence_number_is_refused() {
    let t = two_roles(true);
    // The fluid's own user (as a second, faulty process of that role would be).
    let (_s, _q) = impostor(&t, "fluid", 1);
    let mut proxy = RemoteComponent::new(&t.session, &t.run, "fluid");
    let mut nop = |_: bus::Traffic<'_>| {};
    let mut refused = 0;
    for _ in 0..20 {
        match proxy.call(Call::Describe, 0.0, &mut nop) {
            Ok(ReplyData::Info(_)) => {}
            Err(BusError::BadReply { message, .. }) => {
                assert!(message.contains("sequence number"), "{message}");
                refused += 1;
            }
            other => panic!("describe answered {other:?}"),
        }
    }
    assert!(
        refused > 0,
        "the faulty replies were never the first: nothing was tested"
    );
}
