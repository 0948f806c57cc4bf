//! End-to-end tests of the backbone: real child processes over zenoh, the orchestrator
//! binary, the MCAP log, replay, and the contract's error replies.

mod common;
use common::*;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

fn ode_cmd() -> Vec<String> {
    vec![ode_bin().display().to_string()]
}

#[test]
fn staggered_loop_moves_million_entry_fields_in_the_right_order() {
    // Two coupled linear ODEs with 1,000,000 entries each; every field the orchestrator
    // moved is checked bit for bit against the exact discrete answer of the staggered loop
    // (solid state -> fluid input, R fluid steps, fluid state -> solid input, one solid step).
    let (n, steps, ratio, dt) = (1_000_000, 3, 10, 0.05);
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    std::fs::write(
        &case,
        ode_case(n, steps, ratio, dt, &ode_cmd(), &ode_cmd(), ""),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = run_orchestrator(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        o.status.success(),
        "run failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = summary(&out);
    assert_eq!(s["status"], "completed");
    assert_eq!(s["coupling"]["fluid_steps"], 30);
    assert_eq!(s["coupling"]["solid_steps"], 3);
    let (solid_sent, fluid_sent) = reference(n, steps, ratio, dt);
    let log = out.join("run.mcap");
    let solid_got = recorded_gets(&log, "solid", "x");
    let fluid_got = recorded_gets(&log, "fluid", "x");
    assert_eq!(solid_got.len(), solid_sent.len(), "solid transfers");
    assert_eq!(fluid_got.len(), fluid_sent.len(), "fluid transfers");
    for (k, (g, w)) in solid_got.iter().zip(&solid_sent).enumerate() {
        assert_bits_equal(&format!("solid x sent before fluid block {k}"), g, w);
    }
    for (k, (g, w)) in fluid_got.iter().zip(&fluid_sent).enumerate() {
        assert_bits_equal(&format!("fluid x sent before solid step {k}"), g, w);
    }
    // A wrong ratio would change the answer; check that it is not insensitive to it.
    let (_, wrong) = reference(n, steps, ratio - 1, dt);
    assert_ne!(
        wrong.last().unwrap()[0].to_bits(),
        fluid_sent.last().unwrap()[0].to_bits()
    );

    let o = run_orchestrator(&["inspect", log.to_str().unwrap(), "--json"]);
    assert!(o.status.success());
    let i: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(i["fluid_steps"], 30);
    assert_eq!(i["solid_steps"], 3);
    assert_eq!(i["ratio"], 10.0);
    assert_eq!(i["ratio_min"], 10);
    assert_eq!(i["ratio_max"], 10);
    // Every call is paired with its reply: 30 fluid and 3 solid steps, and the time in calls
    // fits in the log's span.
    let calls = i["time_in_calls"].as_array().unwrap();
    let steps = |role: &str| {
        calls
            .iter()
            .find(|c| c["role"] == role && c["op"] == "do_step")
            .map(|c| c["calls"].as_u64().unwrap())
    };
    assert_eq!(steps("fluid"), Some(30));
    assert_eq!(steps("solid"), Some(3));
    let in_calls: f64 = calls.iter().map(|c| c["seconds"].as_f64().unwrap()).sum();
    let span = i["time_span_s"].as_f64().unwrap();
    assert!(
        in_calls > 0.0 && in_calls <= span,
        "{in_calls} s in calls, {span} s of log: {calls:?}"
    );
    let comps: Vec<&str> = i["components"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    assert!(
        comps.contains(&"fluid") && comps.contains(&"solid"),
        "{comps:?}"
    );

    // The bus's cost: every call of the Rust components came back with their timing, which
    // fits inside the round trip the master measured; the transport is the difference.
    let bus = &s["bus"];
    for role in ["fluid", "solid"] {
        let r = &bus["roles"][role];
        let f = |k: &str| {
            r[k].as_f64()
                .unwrap_or_else(|| panic!("bus.{role}.{k}: {r}"))
        };
        // At least the loop's steps (30 fluid, 3 solid), each with a set or a get beside it.
        let steps = if role == "fluid" { 30.0 } else { 3.0 };
        assert!(f("calls") > steps + 3.0, "{role}: {r}");
        // Every round trip (a batch counts once) came back with its timing; a batch carries
        // several calls, so there are fewer round trips than calls.
        assert_eq!(r["timed_calls"], r["round_trips"], "{role}: {r}");
        assert!(f("round_trips") < f("calls"), "{role}: batched: {r}");
        // 8 MB fields are encoded and decoded on both sides.
        assert!(
            f("component_codec_s") > 0.0 && f("master_codec_s") > 0.0,
            "{role}: {r}"
        );
        let inside = f("work_s") + f("component_codec_s");
        assert!(
            inside < f("round_trip_s"),
            "{role}: the component's time {inside} s exceeds the round trip: {r}"
        );
        let transport = f("round_trip_s") - inside;
        assert!(
            (f("transport_s") - transport).abs() <= 1e-9 * f("round_trip_s"),
            "{role}: {r}"
        );
    }
    let share = bus["transport_share"].as_f64().unwrap();
    let total = bus["bus_share"].as_f64().unwrap();
    assert!(share > 0.0 && share < total && total < 1.0, "{bus}");
}

#[test]
fn crashing_component_fails_the_run_within_two_seconds_and_the_log_stays_readable() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    std::fs::write(
        &case,
        ode_case(
            1000,
            10,
            10,
            0.05,
            &ode_cmd(),
            &ode_cmd(),
            "crash_after_steps = 2",
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = run_orchestrator(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "a failed run exits 1: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    assert_eq!(s["failed_role"], "solid");
    let err = s["error"].as_str().unwrap();
    assert!(
        err.contains("deliberate crash"),
        "the cause is named: {err}"
    );
    assert_eq!(s["coupling"]["solid_steps"], 2);

    // Detection time: from the call the component died in to the summary.
    let log = out.join("run.mcap");
    let (messages, _) = orchestrator::recorder::read_log(&log).unwrap();
    let last_call = messages
        .iter()
        .filter(|m| m.topic == "/solid/call")
        .map(|m| m.log_time)
        .max()
        .unwrap();
    let written = std::fs::metadata(out.join("summary.json"))
        .unwrap()
        .modified()
        .unwrap();
    let written_ns = written.duration_since(UNIX_EPOCH).unwrap().as_nanos() as u64;
    let delay = Duration::from_nanos(written_ns.saturating_sub(last_call));
    assert!(
        delay < Duration::from_secs(2),
        "crash reported after {delay:?}"
    );

    let o = run_orchestrator(&["inspect", log.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let i: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        i["solid_steps"], 3,
        "the fatal third do_step call is in the log"
    );
    assert_eq!(i["fluid_steps"], 30);
    let _ = SystemTime::now();
}

#[test]
fn replay_reproduces_the_solid_and_catches_a_changed_one() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    std::fs::write(
        &case,
        ode_case(5000, 4, 10, 0.05, &ode_cmd(), &ode_cmd(), ""),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = run_orchestrator(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = out.join("run.mcap");
    let ode = ode_bin().display().to_string();
    let o = run_orchestrator(&[
        "replay",
        log.to_str().unwrap(),
        "--role",
        "solid",
        "--with",
        &ode,
        "--json",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "same binary replays identically: {text} {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let json_end = text.rfind('}').unwrap();
    let r: serde_json::Value = serde_json::from_str(&text[..=json_end]).unwrap();
    assert_eq!(r["calls"], r["identical_replies"]);
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("the component's log is in"),
        "a replay that matches leaves no log behind"
    );

    let changed = format!("env ODE_PERTURB=1e-9 {ode}");
    let o = run_orchestrator(&[
        "replay",
        log.to_str().unwrap(),
        "--role",
        "fluid",
        "--with",
        &changed,
        "--json",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(1),
        "a changed component differs: {text}"
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    let kept = stderr
        .lines()
        .find_map(|l| l.strip_prefix("the component's log is in "))
        .unwrap_or_else(|| panic!("a replay that differs names the component's log: {stderr}"));
    assert!(std::path::Path::new(kept.trim()).is_dir(), "{kept}");
    let json_end = text.rfind('}').unwrap();
    let r: serde_json::Value = serde_json::from_str(&text[..=json_end]).unwrap();
    let max_abs = r["differences"]["x"]["max_abs"].as_f64().unwrap();
    // 10 fluid steps per block, each adds 1e-9 (slightly damped): the drift is ~1e-8.
    assert!(max_abs > 5e-9 && max_abs < 1e-7, "x differs by {max_abs}");
    // Within a tolerance, the same comparison passes.
    let o = run_orchestrator(&[
        "replay",
        log.to_str().unwrap(),
        "--role",
        "fluid",
        "--with",
        &changed,
        "--abs-tolerance",
        "1e-6",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

#[test]
fn python_component_takes_the_place_of_a_rust_one() {
    // The solid role is served by examples/python/ode_component.py (zenoh + cbor2 + numpy,
    // no Rust): the coupled answer must be the same to the bit.
    let (n, steps, ratio, dt) = (2000, 3, 10, 0.05);
    let script = workspace_root().join("examples/python/ode_component.py");
    let py = vec![python().display().to_string(), script.display().to_string()];
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    std::fs::write(&case, ode_case(n, steps, ratio, dt, &ode_cmd(), &py, "")).unwrap();
    let out = dir.path().join("out");
    let o = run_orchestrator(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let log = std::fs::read_to_string(out.join("logs/solid.log")).unwrap_or_default();
    assert!(
        o.status.success(),
        "run failed: {}\nsolid log:\n{log}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = summary(&out);
    assert_eq!(s["components"]["solid"], "ode-component-python");
    // The Python component sends no timing (it is optional): counted, not split.
    let py_bus = &s["bus"]["roles"]["solid"];
    assert!(py_bus["calls"].as_u64().unwrap() > 0, "{py_bus}");
    assert_eq!(py_bus["timed_calls"], 0, "{py_bus}");
    assert_eq!(py_bus["transport_s"], 0.0, "{py_bus}");
    // Every round trip of the Rust fluid is timed; the Python solid, which does not take
    // batches, gets one call per round trip.
    assert_eq!(
        s["bus"]["roles"]["fluid"]["timed_calls"],
        s["bus"]["roles"]["fluid"]["round_trips"]
    );
    assert_eq!(py_bus["round_trips"], py_bus["calls"], "{py_bus}");
    let (solid_sent, fluid_sent) = reference(n, steps, ratio, dt);
    let got = recorded_gets(&out.join("run.mcap"), "solid", "x");
    assert_eq!(got.len(), solid_sent.len());
    for (k, (g, w)) in got.iter().zip(&solid_sent).enumerate() {
        assert_bits_equal(&format!("python solid x at transfer {k}"), g, w);
    }
    let got = recorded_gets(&out.join("run.mcap"), "fluid", "x");
    assert_bits_equal(
        "fluid x at the end",
        got.last().unwrap(),
        fluid_sent.last().unwrap(),
    );
}

#[test]
fn a_typo_in_the_case_is_an_error_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    let text =
        ode_case(10, 1, 10, 0.05, &ode_cmd(), &ode_cmd(), "").replace("ratio = 10", "ration = 10");
    std::fs::write(&case, text).unwrap();
    let o = run_orchestrator(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("ration") && err.contains("did you mean `ratio`"),
        "{err}"
    );

    // A component's own parameters: the component names the key.
    let text = ode_case(10, 1, 10, 0.05, &ode_cmd(), &ode_cmd(), "x00 = 1.0");
    std::fs::write(&case, text).unwrap();
    let out = dir.path().join("o2");
    let o = run_orchestrator(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let s = summary(&out);
    assert_eq!(s["failed_role"], "solid");
    assert!(
        s["error"].as_str().unwrap().contains("x00"),
        "{}",
        s["error"]
    );
}
