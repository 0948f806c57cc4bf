//! The contract over a real bus: a component process answers bad calls with clear errors
//! and stays usable.

mod common;
use common::*;
use schemas::bus::{self, BusError, Endpoints, RemoteComponent};
use schemas::{Call, Field, Location, ModelError, ReplyData, Request, Value};
use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use zenoh::Wait;

struct Killed(std::process::Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn remote_error(r: Result<ReplyData, BusError>) -> ModelError {
    match r {
        Err(BusError::Remote { error, .. }) => error,
        other => panic!("expected an error reply, got {other:?}"),
    }
}

fn set_u(data: Vec<f64>) -> Call {
    let mut values = BTreeMap::new();
    values.insert(
        "u".to_string(),
        Value::Field(Field::scalar(Location::GridCells, 0, data)),
    );
    Call::Set { values }
}

#[test]
fn bad_calls_get_clear_errors_and_the_component_stays_usable() {
    let endpoint = bus::free_loopback_endpoint().unwrap();
    let run = bus::new_run_id();
    let access = orchestrator::access::RunAccess::new(&run, &["solid"], &[]).unwrap();
    let session = bus::open(
        &Endpoints {
            listen: vec![endpoint.clone()],
            connect: vec![],
            tls: None,
        },
        &access.session_access(),
    )
    .unwrap();
    let child = Command::new(ode_bin())
        .args(["--run", &run, "--role", "solid", "--connect", &endpoint])
        .env(
            schemas::auth::PASSWORD_ENV,
            access.password("solid").unwrap(),
        )
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let _guard = Killed(child);
    let mut c = RemoteComponent::new(&session, &run, "solid");
    let info = c.wait_ready(Duration::from_secs(20)).unwrap();
    assert_eq!(info.name, "ode-component");
    let mut rec = |_: bus::Traffic<'_>| {};

    // Out of order: a step before instantiation.
    let e = remote_error(c.call(Call::DoStep { t: 0.0, dt: 0.1 }, 0.0, &mut rec));
    assert!(matches!(e, ModelError::OutOfOrder(_)), "{e}");
    // Bad parameters name the key.
    let e = remote_error(c.call(
        Call::Instantiate {
            params: serde_json::json!({"a": 1.0, "c": 1.0, "x0": 0.0, "nn": 3}),
        },
        0.0,
        &mut rec,
    ));
    assert!(e.to_string().contains("nn"), "{e}");
    c.call(
        Call::Instantiate {
            params: serde_json::json!({"n": 3, "a": 1.0, "c": 2.0, "x0": 0.0}),
        },
        0.0,
        &mut rec,
    )
    .unwrap();
    c.call(
        Call::EnterInitialization {
            start_time: 0.0,
            stop_time: 1.0,
        },
        0.0,
        &mut rec,
    )
    .unwrap();
    c.call(Call::ExitInitialization, 0.0, &mut rec).unwrap();
    // Unknown variable, wrong length, NaN.
    let e = remote_error(c.call(
        Call::Get {
            names: vec!["y".into()],
        },
        0.0,
        &mut rec,
    ));
    assert!(matches!(e, ModelError::UnknownVariable(_)), "{e}");
    let e = remote_error(c.call(set_u(vec![1.0; 4]), 0.0, &mut rec));
    assert!(e.to_string().contains("needs 3 values"), "{e}");
    let e = remote_error(c.call(set_u(vec![1.0, f64::INFINITY, 0.0]), 0.0, &mut rec));
    assert!(e.to_string().contains("index 1"), "{e}");
    // Another protocol version: refused, not misread.
    let req = Request {
        v: 2,
        seq: 99,
        sim_time: 0.0,
        call: Call::Describe,
    };
    let reply_bytes = c
        .call_bytes(
            "describe",
            schemas::wire::encode(&req).unwrap(),
            0.0,
            &mut rec,
        )
        .unwrap();
    let reply: schemas::Reply = schemas::wire::decode(&reply_bytes).unwrap();
    assert!(
        matches!(reply.error, Some(ModelError::Protocol(ref m)) if m.contains("version 2")),
        "{reply:?}"
    );
    // Garbage bytes.
    let reply_bytes = c
        .call_bytes("describe", vec![0xde, 0xad, 0xbe, 0xef], 0.0, &mut rec)
        .unwrap();
    let reply: schemas::Reply = schemas::wire::decode(&reply_bytes).unwrap();
    assert!(
        matches!(reply.error, Some(ModelError::Protocol(_))),
        "{reply:?}"
    );

    // Still usable, and the arithmetic is right: x = 0 + 0.5 * (-1 * 0 + 2 * u).
    c.call(set_u(vec![1.0, 2.0, 3.0]), 0.0, &mut rec).unwrap();
    c.call(Call::DoStep { t: 0.0, dt: 0.5 }, 0.0, &mut rec)
        .unwrap();
    match c
        .call(
            Call::Get {
                names: vec!["x".into()],
            },
            0.5,
            &mut rec,
        )
        .unwrap()
    {
        ReplyData::Values { values } => {
            assert_eq!(values["x"].as_field().unwrap().data, vec![1.0, 2.0, 3.0])
        }
        other => panic!("{other:?}"),
    }
    // State round trip is byte-exact.
    let state = match c.call(Call::GetState, 0.5, &mut rec).unwrap() {
        ReplyData::State { state } => state,
        other => panic!("{other:?}"),
    };
    c.call(Call::DoStep { t: 0.5, dt: 0.5 }, 0.5, &mut rec)
        .unwrap();
    c.call(
        Call::SetState {
            state: state.clone(),
        },
        1.0,
        &mut rec,
    )
    .unwrap();
    match c.call(Call::GetState, 0.5, &mut rec).unwrap() {
        ReplyData::State { state: again } => assert_eq!(again, state),
        other => panic!("{other:?}"),
    }
    c.call(Call::Terminate, 0.5, &mut rec).unwrap();
}

/// A component computes its calls on a thread of its own, not in zenoh's callback: the
/// link's receiving task goes on reading the keep-alives through a step longer than the
/// orchestrator's lease. (A step computed in the callback would hold that task; the link
/// would expire, and the component take the orchestrator for gone and exit.)
#[test]
fn a_step_longer_than_the_lease_keeps_the_component_connected() {
    let endpoint = bus::free_loopback_endpoint().unwrap();
    let run = bus::new_run_id();
    let access = orchestrator::access::RunAccess::new(&run, &["solid"], &[]).unwrap();
    let endpoints = Endpoints {
        listen: vec![endpoint.clone()],
        connect: vec![],
        tls: None,
    };
    let mut config = bus::config(&endpoints, &access.session_access()).unwrap();
    // 1 s in place of zenoh's 10 s (keep-alives every 250 ms), for a step of 2.5 s.
    config
        .zenoh
        .insert_json5("transport/link/tx/lease", "1000")
        .unwrap();
    let session = bus::open_config(config).unwrap();
    let _token = session
        .liveliness()
        .declare_token(schemas::keys::alive(&run, "orchestrator"))
        .wait()
        .unwrap();
    let lost = Arc::new(AtomicBool::new(false));
    let seen = lost.clone();
    let _watch = session
        .liveliness()
        .declare_subscriber(schemas::keys::alive(&run, "solid"))
        .callback(move |s| {
            if s.kind() == zenoh::sample::SampleKind::Delete {
                seen.store(true, Ordering::SeqCst);
            }
        })
        .wait()
        .unwrap();
    let child = Command::new(ode_bin())
        .args(["--run", &run, "--role", "solid", "--connect", &endpoint])
        .env(
            schemas::auth::PASSWORD_ENV,
            access.password("solid").unwrap(),
        )
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut guard = Killed(child);
    let mut c = RemoteComponent::new(&session, &run, "solid");
    c.wait_ready(Duration::from_secs(20)).unwrap();
    let mut rec = |_: bus::Traffic<'_>| {};
    let params = serde_json::json!({"n": 1, "a": 1.0, "c": 1.0, "x0": 0.0, "step_seconds": 2.5});
    for call in [
        Call::Instantiate { params },
        Call::EnterInitialization {
            start_time: 0.0,
            stop_time: 1.0,
        },
        Call::ExitInitialization,
    ] {
        c.call(call, 0.0, &mut rec).unwrap();
    }
    let step = c.call(Call::DoStep { t: 0.0, dt: 0.1 }, 0.0, &mut rec);
    assert!(matches!(step, Ok(ReplyData::Step(_))), "{step:?}");
    // The next call finds the same component, and its token never went away.
    let info = c.call(Call::Describe, 0.1, &mut rec);
    assert!(matches!(info, Ok(ReplyData::Info(_))), "{info:?}");
    assert!(
        !lost.load(Ordering::SeqCst),
        "the component's token went away"
    );
    assert!(
        matches!(guard.0.try_wait(), Ok(None)),
        "the component exited"
    );
}

/// A role's session and one ode component process serving it.
fn ode_on_bus(run: &str) -> (zenoh::Session, Killed) {
    let endpoint = bus::free_loopback_endpoint().unwrap();
    let access = orchestrator::access::RunAccess::new(run, &["solid"], &[]).unwrap();
    let session = bus::open(
        &Endpoints {
            listen: vec![endpoint.clone()],
            connect: vec![],
            tls: None,
        },
        &access.session_access(),
    )
    .unwrap();
    let child = Command::new(ode_bin())
        .args(["--run", run, "--role", "solid", "--connect", &endpoint])
        .env(
            schemas::auth::PASSWORD_ENV,
            access.password("solid").unwrap(),
        )
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    (session, Killed(child))
}

#[test]
fn a_batch_is_logged_as_its_calls_alone_and_stops_at_the_first_error() {
    let calls = || {
        vec![
            Call::Instantiate {
                params: serde_json::json!({"n": 3, "a": 1.0, "c": 2.0, "x0": 0.0}),
            },
            Call::EnterInitialization {
                start_time: 0.0,
                stop_time: 1.0,
            },
            Call::ExitInitialization,
            set_u(vec![1.0, 2.0, 3.0]),
            Call::DoStep { t: 0.0, dt: 0.25 },
            Call::DoStep { t: 0.25, dt: 0.25 },
            Call::Get {
                names: vec!["x".into(), "steps".into()],
            },
        ]
    };
    // What the recorder sees: (direction, op, sim time, bytes).
    type Log = Vec<(&'static str, &'static str, f64, Vec<u8>)>;
    let mut logs: Vec<Log> = Vec::new();
    let mut answers = Vec::new();
    let mut procs = Vec::new();
    for batched in [false, true] {
        let run = bus::new_run_id();
        let (session, guard) = ode_on_bus(&run);
        let mut c = RemoteComponent::new(&session, &run, "solid");
        let info = c.wait_ready(Duration::from_secs(20)).unwrap();
        assert!(info.batch, "a Rust component takes batches");
        let mut log: Log = Vec::new();
        let mut rec = |t: bus::Traffic<'_>| {
            log.push((t.direction, t.op, t.sim_time, t.bytes.to_vec()));
        };
        let timed: Vec<(Call, f64)> = calls()
            .into_iter()
            .enumerate()
            .map(|(k, c)| (c, 0.1 * k as f64))
            .collect();
        let replies = if batched {
            let before = c.stats();
            let out = c.call_batch(timed, &mut rec);
            assert!(out.error.is_none(), "{:?}", out.error);
            let after = c.stats();
            assert_eq!(after.round_trips - before.round_trips, 1);
            assert_eq!(after.calls - before.calls, 7);
            out.replies
        } else {
            timed
                .into_iter()
                .map(|(call, t)| c.call(call, t, &mut rec).unwrap())
                .collect()
        };
        answers.push(replies);
        logs.push(log);
        procs.push((session, guard, c));
    }
    assert_eq!(answers[0], answers[1]);
    // The describe of wait_ready is in neither log; the 7 calls and replies are, in the
    // same order and byte for byte: a batched run's log reads as one of single calls.
    assert_eq!(logs[0].len(), 14);
    assert_eq!(logs[0], logs[1]);

    // A step from the wrong time stops the batch: the calls before it are answered, the
    // error names the call and its place, and the call after it is not made.
    let (_, _, c) = &mut procs[1];
    let mut rec = |_: bus::Traffic<'_>| {};
    let seq_before = c.last_seq();
    let out = c.call_batch(
        vec![
            (Call::DoStep { t: 0.5, dt: 0.5 }, 0.5),
            (Call::DoStep { t: 0.5, dt: 0.5 }, 1.0),
            (set_u(vec![10.0; 3]), 1.0),
        ],
        &mut rec,
    );
    assert_eq!(out.replies.len(), 1);
    let e = out.error.expect("an error");
    let text = e.to_string();
    assert!(
        text.contains("`do_step` (call 2 of 3 of a batch)") && text.contains("out of order"),
        "{text}"
    );
    // The component goes on from where the first step left it, with u unchanged.
    c.call(Call::DoStep { t: 1.0, dt: 0.5 }, 1.0, &mut rec)
        .unwrap();
    // Each call of a batch takes its own number.
    assert_eq!(c.last_seq(), seq_before + 4);
}
