//! A corpus of bad inputs, each refused with a clear error: case files, `--set` values, CLI
//! arguments, truncated and foreign logs, runs whose components fail, and crafted wire
//! messages. For each: the exit code, the key or cause the message must name, no panic
//! anywhere (the orchestrator's output and every component log), and `summary.json`
//! written exactly when a run had started.
//!
//! `cargo test --release -p tests --test bad_inputs -- --nocapture` prints the corpus as a
//! table (input, exit code, message).

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

/// One bad input for the orchestrator binary.
struct Bad {
    what: &'static str,
    args: Vec<String>,
    env: Vec<(&'static str, String)>,
    code: i32,
    /// Every one of these must appear in stderr + stdout.
    names: Vec<&'static str>,
    /// A run started: summary.json must be in the output folder (and say why it failed).
    run_started: bool,
}

fn bad(what: &'static str, args: &[&str], code: i32, names: &[&'static str]) -> Bad {
    Bad {
        what,
        args: args.iter().map(|s| s.to_string()).collect(),
        env: Vec::new(),
        code,
        names: names.to_vec(),
        run_started: false,
    }
}

fn a2_1() -> String {
    workspace_root()
        .join("cases/a2_1.toml")
        .display()
        .to_string()
}

/// `run cases/a2_1.toml --set KEY=VALUE`: refused when the case is read.
fn set(what: &'static str, kv: &str, names: &[&'static str]) -> Bad {
    Bad {
        what,
        args: vec![
            "run".into(),
            a2_1(),
            "--quiet".into(),
            "--set".into(),
            kv.into(),
        ],
        env: Vec::new(),
        code: 2,
        names: names.to_vec(),
        run_started: false,
    }
}

/// A case file with `text`, run.
fn case_file(dir: &Path, what: &'static str, text: &str, code: i32, names: &[&'static str]) -> Bad {
    let path = dir.join(format!("case{}.toml", unique()));
    std::fs::write(&path, text).unwrap();
    Bad {
        what,
        args: vec!["run".into(), path.display().to_string(), "--quiet".into()],
        env: Vec::new(),
        code,
        names: names.to_vec(),
        run_started: false,
    }
}

fn unique() -> usize {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    N.fetch_add(1, Ordering::SeqCst)
}

fn ode_cmd() -> Vec<String> {
    vec![ode_bin().display().to_string()]
}

/// A small ODE-pair case that runs in about a second.
fn ode_pair(solid_extra: &str) -> String {
    ode_case(3, 4, 2, 0.1, &ode_cmd(), &ode_cmd(), solid_extra)
}

/// A valid log of a short run, and its size.
fn short_log(dir: &Path) -> PathBuf {
    let case = dir.join("log_case.toml");
    std::fs::write(&case, ode_pair("")).unwrap();
    let out = dir.join("log_run");
    let o = run_orchestrator(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out.join("run.mcap")
}

fn run_one(b: &Bad, out_dir: &Path) -> (i32, String) {
    let mut cmd = Command::new(orchestrator_bin());
    cmd.args(&b.args);
    // Runs write into their own folder, so that summary.json is looked for in the right one.
    if b.args.first().is_some_and(|a| a == "run") {
        cmd.arg("--out").arg(out_dir);
    }
    for (k, v) in &b.env {
        cmd.env(k, v);
    }
    cmd.env_remove(schemas::auth::PASSWORD_ENV);
    let o = cmd.output().expect("orchestrator starts");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
    (o.status.code().unwrap_or(-1), text)
}

/// The first line of the message that names the cause, for the table.
fn headline(text: &str) -> String {
    let line = text
        .lines()
        .find(|l| l.starts_with("error:") || l.starts_with("failed"))
        .or_else(|| text.lines().find(|l| !l.trim().is_empty()))
        .unwrap_or("");
    let mut s: String = line.chars().take(150).collect();
    if line.chars().count() > 150 {
        s.push_str("...");
    }
    s.replace('|', "\\|")
}

fn check(b: &Bad, out_dir: &Path) -> Result<String, String> {
    let (code, text) = run_one(b, out_dir);
    let mut problems = Vec::new();
    if code != b.code {
        problems.push(format!("exit code {code}, expected {}", b.code));
    }
    for n in &b.names {
        if !text.contains(n) {
            problems.push(format!("the message does not name `{n}`"));
        }
    }
    // An error's cause said once: a `source` of a typed error printed again by the chain
    // reads as two errors.
    if text.matches("(os error").count() > 1 {
        problems.push("the message repeats its operating-system error".into());
    }
    // A panic of the orchestrator, or of a component unless it is the test component's
    // deliberate crash.
    let panics = text
        .lines()
        .filter(|l| l.contains("panicked at"))
        .filter(|l| !(b.what.contains("crashes") && l.contains("tests/src/lib.rs")));
    if panics.count() > 0 {
        problems.push("a panic".into());
    }
    let summary = out_dir.join("summary.json");
    if b.run_started {
        match std::fs::read_to_string(&summary) {
            Ok(s) => {
                let v: serde_json::Value =
                    serde_json::from_str(&s).map_err(|e| format!("summary.json: {e}"))?;
                if v["status"] != "failed" {
                    problems.push(format!("summary.json status {}", v["status"]));
                }
                let error = v["error"].as_str().unwrap_or("");
                if error.contains('\u{1b}') {
                    problems.push("ANSI escapes in summary.json's error".into());
                }
                for n in &b.names {
                    if !error.contains(n) && !text.contains(n) {
                        problems.push(format!("summary.json's error does not name `{n}`"));
                    }
                }
            }
            Err(_) => problems.push("no summary.json although the run started".into()),
        }
        // No component may have panicked either.
        if let Ok(logs) = std::fs::read_dir(out_dir.join("logs")) {
            for l in logs.flatten() {
                let t = std::fs::read_to_string(l.path()).unwrap_or_default();
                if t.contains("panicked") && !b.what.contains("crashes") {
                    problems.push(format!("{} holds a panic", l.path().display()));
                }
            }
        }
    } else if summary.exists() {
        problems.push("summary.json written although no run started".into());
    }
    if problems.is_empty() {
        Ok(format!("| {} | {code} | {} |", b.what, headline(&text)))
    } else {
        Err(format!("{}: {}\n{text}", b.what, problems.join("; ")))
    }
}

#[test]
fn every_bad_input_gets_a_clear_error_and_none_panics() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let log = short_log(d);
    let bytes = std::fs::read(&log).unwrap();
    let truncated = d.join("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let empty = d.join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let random = d.join("random.mcap");
    std::fs::write(
        &random,
        (0..4096u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect::<Vec<u8>>(),
    )
    .unwrap();
    let json = d.join("summary.mcap");
    std::fs::write(&json, br#"{"status": "completed"}"#).unwrap();
    let magic_only = d.join("magic.mcap");
    std::fs::write(&magic_only, &bytes[..8]).unwrap();
    let p = |p: &Path| p.display().to_string();

    let mut corpus = vec![
        // Case files, through --set on A2.1 (refused when read: no run starts).
        set(
            "call timeout 1e300 s",
            "coupling.call_timeout_s=1e300",
            &["coupling.call_timeout_s", "at most 86400"],
        ),
        set(
            "start timeout 1e300 s",
            "coupling.start_timeout_s=1e300",
            &["coupling.start_timeout_s"],
        ),
        set(
            "step timeout 0 s",
            "coupling.step_timeout_s=0",
            &["coupling.step_timeout_s"],
        ),
        set(
            "step timeout negative",
            "coupling.step_timeout_s=-5.0",
            &["coupling.step_timeout_s"],
        ),
        set(
            "call timeout NaN",
            "coupling.call_timeout_s=nan",
            &["coupling.call_timeout_s", "not a finite number"],
        ),
        set(
            "fluid CFL NaN",
            "fluid.cfl=nan",
            &["fluid.cfl", "not a finite number"],
        ),
        set(
            "fluid CFL infinite",
            "fluid.cfl=inf",
            &["fluid.cfl", "not a finite number"],
        ),
        set(
            "nested material value -inf",
            "solid.material.density=-inf",
            &["solid.material.density"],
        ),
        set(
            "polygon coordinate NaN",
            "solid.polygon=[[0.0,0.0],[3.4,nan],[1.9,1.0]]",
            &["solid.polygon[1][1]"],
        ),
        set(
            "hydrograph value NaN",
            "fluid.hydrograph=[[0.0,nan]]",
            &["fluid.hydrograph[0][1]"],
        ),
        set(
            "sensor x NaN",
            "sensors=[{name=\"s\",x=nan}]",
            &["sensors[0].x"],
        ),
        set(
            "sensor outside the grid",
            "sensors=[{name=\"far\",x=99.0}]",
            &["sensors[0].x", "outside the fluid grid"],
        ),
        set(
            "dam vertex outside the grid",
            "solid.polygon=[[0.0,0.0],[9.0,0.0],[1.9,1.0],[1.5,1.0]]",
            &["solid.polygon[1]", "outside the fluid grid"],
        ),
        set(
            "rigid dam entirely outside the grid",
            "fluid.rigid_dam={polygon=[[10.0,0.0],[12.0,0.0],[11.0,1.0]],porosity=0.41}",
            &["fluid.rigid_dam.polygon[0]", "outside the fluid grid"],
        ),
        set(
            "grid x_min above x_max",
            "grid.x_min=9.0",
            &["grid", "x_min"],
        ),
        set("coupling ratio 0", "coupling.ratio=0", &["coupling.ratio"]),
        set(
            "coupling ratio negative",
            "coupling.ratio=-5",
            &["coupling.ratio"],
        ),
        set("coupling ratio a word", "coupling.ratio=ten", &["ratio"]),
        set(
            "solid dt negative",
            "coupling.solid_dt=-0.1",
            &["coupling.solid_dt"],
        ),
        set(
            "end time before start",
            "case.end_time=-1",
            &["case.end_time"],
        ),
        set("end time infinite", "case.end_time=inf", &["case.end_time"]),
        set(
            "case name with a slash",
            "case.name=\"a/b\"",
            &["case.name"],
        ),
        set(
            "kinetic energy growth below 1",
            "steady.kinetic_energy_growth=0.5",
            &["steady.kinetic_energy_growth"],
        ),
        set(
            "Foxglove period negative",
            "output.foxglove_every_s=-1.0",
            &["output.foxglove_every_s"],
        ),
        set(
            "unknown coupling key",
            "coupling.solid_dtt=0.1",
            &["solid_dtt", "did you mean `solid_dt`"],
        ),
        set("unknown top-level section", "couplng.ratio=3", &["couplng"]),
        set(
            "unknown component role",
            "components.flud.attach=true",
            &["components.flud", "did you mean `fluid`"],
        ),
        set(
            "--set without '='",
            "coupling.ratio",
            &["coupling.ratio", "KEY=VALUE"],
        ),
        set(
            "--set with an empty key part",
            "coupling..ratio=3",
            &["coupling..ratio", "not a dotted key"],
        ),
        set(
            "--set into a value that is not a table",
            "case.name.sub=1",
            &["`name` is not a table"],
        ),
    ];
    // Refused when the bus is opened: the run has started (its folder and summary.json).
    let mut attach = set(
        "attach without the run's password",
        "components.fluid.attach=true",
        &["DAM_BUS_PASSWORD"],
    );
    attach.code = 1;
    attach.run_started = true;
    corpus.push(attach);
    corpus.extend([
        case_file(d, "TOML syntax error", "[case\nname = 1", 2, &["expected"]),
        case_file(d, "missing [case]", "[fluid]\na = 1.0\n", 2, &["case"]),
        case_file(
            d,
            "binary garbage as a case",
            "\u{0}\u{1}\u{2}PK\u{3}\u{4}",
            2,
            &["case"],
        ),
        case_file(
            d,
            "connection endpoint without a dot",
            &ode_pair("").replace("from = \"solid.x\"", "from = \"solidx\""),
            2,
            &["connections.from", "role.variable"],
        ),
        case_file(
            d,
            "both command and attach",
            &ode_pair("").replace("[components.solid]", "[components.solid]\nattach = true"),
            2,
            &["components.solid", "not both"],
        ),
        case_file(
            d,
            "empty component command",
            &ode_pair("").replace(
                &format!("[components.fluid]\ncommand = {}", toml_command(&ode_cmd())),
                "[components.fluid]\ncommand = []",
            ),
            2,
            &["components.fluid.command", "is empty"],
        ),
        bad(
            "case file that does not exist",
            &["run", "/nonexistent/case.toml", "--quiet"],
            2,
            &["cannot read case file", "/nonexistent/case.toml"],
        ),
        bad(
            "case file that is a folder",
            &["run", "/tmp", "--quiet"],
            2,
            &["cannot read case file"],
        ),
    ]);
    // Runs that start and fail: summary.json says why.
    let mut started = vec![
        case_file(
            d,
            "component program missing",
            &ode_pair("").replace(&toml_command(&ode_cmd()), "[\"/nonexistent/component\"]"),
            1,
            &["cannot start", "/nonexistent/component"],
        ),
        case_file(
            d,
            "component exits at once",
            &ode_pair("").replace(&toml_command(&ode_cmd()), "[\"/bin/false\"]"),
            1,
            &["exited with"],
        ),
        case_file(
            d,
            "component refuses a parameter",
            &ode_pair("nn = 3"),
            1,
            &["solid", "nn"],
        ),
        case_file(
            d,
            "component crashes mid-run",
            &ode_pair("crash_after_steps = 2"),
            1,
            &["solid", "panicked"],
        ),
        case_file(
            d,
            "self-intersecting dam polygon",
            &std::fs::read_to_string(a2_1()).unwrap().replace(
                "polygon = [[0.0, 0.0], [3.4, 0.0], [1.9, 1.0], [1.5, 1.0]]",
                "polygon = [[0.0, 0.0], [3.4, 0.0], [0.5, 1.0], [2.5, 0.5]]",
            ),
            1,
            &["polygon", "not simple"],
        ),
    ];
    for b in &mut started {
        b.run_started = true;
    }
    corpus.extend(started);
    corpus.extend([
        // CLI arguments.
        bad("unknown subcommand", &["runn"], 2, &["runn"]),
        bad("run without a case", &["run"], 2, &["CASE"]),
        bad(
            "unknown log compression",
            &["run", &a2_1(), "--log-compression", "lz5"],
            2,
            &["lz5"],
        ),
        bad(
            "study of an unknown parameter",
            &["study", &a2_1(), "--param", "porosty", "--values", "0.4"],
            2,
            &["porosty"],
        ),
        bad(
            "study values that are not numbers",
            &["study", &a2_1(), "--param", "porosity", "--values", "a,b"],
            2,
            &["a"],
        ),
        bad(
            "replay without --role",
            &["replay", &p(&log)],
            2,
            &["--role"],
        ),
        bad(
            "built-in component of an unknown role",
            &["component", "pump", "--run", "r1"],
            2,
            &["pump"],
        ),
        bad(
            "built-in component without --run",
            &["component", "fluid"],
            2,
            &["--run is required"],
        ),
        bad(
            "component without the run's password",
            &[
                "component",
                "fluid",
                "--run",
                "r1",
                "--connect",
                "tcp/127.0.0.1:9",
            ],
            2,
            &["DAM_BUS_PASSWORD"],
        ),
        bad(
            "component with a run id that is no key chunk",
            &[
                "component",
                "fluid",
                "--run",
                "a/b",
                "--connect",
                "tcp/127.0.0.1:9",
            ],
            2,
            &["DAM_BUS_PASSWORD"],
        ),
        // Logs.
        bad(
            "inspect an empty file",
            &["inspect", &p(&empty)],
            2,
            &["not an MCAP file", "empty"],
        ),
        bad(
            "inspect random bytes",
            &["inspect", &p(&random)],
            2,
            &["not an MCAP file"],
        ),
        bad(
            "inspect a JSON file",
            &["inspect", &p(&json)],
            2,
            &["not an MCAP file"],
        ),
        bad(
            "inspect a missing file",
            &["inspect", "/nonexistent/run.mcap"],
            2,
            &["cannot read", "/nonexistent/run.mcap"],
        ),
        bad(
            "inspect a folder",
            &["inspect", "/tmp"],
            2,
            &["cannot read"],
        ),
        bad(
            "inspect a truncated log",
            &["inspect", &p(&truncated)],
            0,
            &["truncated", "complete messages"],
        ),
        bad(
            "inspect the magic bytes alone",
            &["inspect", &p(&magic_only)],
            0,
            &["truncated", "0 complete messages"],
        ),
        bad(
            "replay an empty file",
            &["replay", &p(&empty), "--role", "fluid"],
            2,
            &["not an MCAP file"],
        ),
        bad(
            "replay random bytes",
            &["replay", &p(&random), "--role", "fluid"],
            2,
            &["not an MCAP file"],
        ),
        bad(
            "replay a role the log lacks",
            &["replay", &p(&log), "--role", "mapper"],
            2,
            &["no calls to role `mapper`", "fluid, solid"],
        ),
        bad(
            "replay a truncated log",
            &[
                "replay",
                &p(&truncated),
                "--role",
                "fluid",
                "--with",
                &p(&ode_bin()),
            ],
            0,
            &[
                "truncated",
                "replies match as far as the truncated log reaches",
            ],
        ),
    ]);

    let mut rows = Vec::new();
    let mut failures = Vec::new();
    for b in &corpus {
        let out = d.join(format!("out{}", unique()));
        match check(b, &out) {
            Ok(row) => rows.push(row),
            Err(e) => failures.push(e),
        }
    }
    println!("| input | exit code | message |\n|---|---|---|");
    for r in &rows {
        println!("{r}");
    }
    assert!(corpus.len() >= 50, "the corpus has {} inputs", corpus.len());
    assert!(
        failures.is_empty(),
        "{} of {} bad inputs were not refused clearly:\n\n{}",
        failures.len(),
        corpus.len(),
        failures.join("\n\n")
    );
}

/// Crafted wire messages to a component: each answered with an error of the right kind
/// that names the problem, the reply carrying the call's sequence number when it had one,
/// and the component still usable afterwards.
#[test]
fn crafted_wire_messages_get_error_replies_naming_the_problem() {
    use schemas::wire::{self, Call, Reply, Request};
    use schemas::{Component, Field, Location, Value};
    use std::collections::BTreeMap;
    let mut c = Component::new(tests::OdeModel::new());
    let request = |seq: u64, call: Call| {
        wire::encode(&Request {
            v: 1,
            seq,
            sim_time: 0.0,
            call,
        })
        .unwrap()
    };
    for call in [
        Call::Instantiate {
            params: serde_json::json!({"n": 3, "a": 0.7, "c": 0.3, "x0": 1.0}),
        },
        Call::EnterInitialization {
            start_time: 0.0,
            stop_time: 1.0,
        },
    ] {
        c.call(call).unwrap();
    }
    let set = |data: Vec<f64>| {
        let mut values = BTreeMap::new();
        values.insert(
            "u".to_string(),
            Value::Field(Field::scalar(Location::GridCells, 0, data)),
        );
        Call::Set { values }
    };
    let mut version_2 = request(7, Call::Describe);
    // `v` is the first key of the map: a1 61 76 01 -> ... 02.
    let at = version_2
        .windows(3)
        .position(|w| w == [0x61, b'v', 0x01])
        .unwrap();
    version_2[at + 2] = 0x02;
    let mut huge = request(
        8,
        Call::SetState {
            state: vec![1, 2, 3],
        },
    );
    let at = huge.windows(2).position(|w| w == [0x43, 1]).unwrap();
    huge.splice(
        at..at + 1,
        [0x5b, 0x7f, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff],
    );
    let whole = request(9, set(vec![1.0, 2.0, 3.0]));
    // (what it is, the message, the sequence number the error reply must carry (None: not
    // checked, the message's own cannot be read), the error's kind, words it must name)
    type Crafted<'a> = (&'a str, Vec<u8>, Option<u64>, &'a str, &'a [&'a str]);
    let cases: Vec<Crafted> = vec![
        (
            "another protocol version",
            version_2,
            Some(7),
            "protocol",
            &["version 2"],
        ),
        (
            "a byte string claiming 2^63 bytes",
            huge,
            Some(8),
            "protocol",
            &[],
        ),
        (
            "a message cut in half",
            whole[..whole.len() / 2].to_vec(),
            Some(9),
            "protocol",
            &[],
        ),
        ("no message at all", Vec::new(), None, "protocol", &[]),
        (
            "a field of the wrong length",
            request(10, set(vec![1.0, 2.0])),
            Some(10),
            "bad_value",
            &["u", "3"],
        ),
        (
            "a NaN in a field",
            request(11, set(vec![1.0, f64::NAN, 3.0])),
            Some(11),
            "bad_value",
            &["u", "index 1"],
        ),
        (
            "an infinity in a field",
            request(12, set(vec![f64::INFINITY, 1.0, 3.0])),
            Some(12),
            "bad_value",
            &["u", "index 0"],
        ),
        (
            "an unknown variable",
            request(
                13,
                Call::Get {
                    names: vec!["pressure".into()],
                },
            ),
            Some(13),
            "unknown_variable",
            &["pressure"],
        ),
        (
            "a step before exit_initialization",
            request(14, Call::DoStep { t: 0.0, dt: 0.1 }),
            Some(14),
            "out_of_order",
            &["do_step"],
        ),
        (
            "a second instantiate",
            request(
                15,
                Call::Instantiate {
                    params: serde_json::json!({}),
                },
            ),
            Some(15),
            "out_of_order",
            &["instantiate"],
        ),
    ];
    println!("| wire message | reply error | message |\n|---|---|---|");
    for (what, bytes, seq, kind, names) in cases {
        let reply: Reply = wire::decode(&c.handle_bytes(&bytes)).unwrap();
        let error = reply
            .error
            .unwrap_or_else(|| panic!("{what}: answered {:?}", reply.ok));
        let tagged = serde_json::to_value(&error).unwrap();
        assert_eq!(tagged["kind"], kind, "{what}: {error}");
        let text = error.to_string();
        for n in names {
            assert!(text.contains(n), "{what}: `{text}` does not name `{n}`");
        }
        if let Some(seq) = seq {
            assert_eq!(reply.seq, seq, "{what}");
        }
        println!("| {what} | {kind} | {} |", text.replace('|', "\\|"));
    }
    // Still usable: a good set and the initialisation go through.
    c.call(set(vec![1.0, 2.0, 3.0])).unwrap();
    c.call(Call::ExitInitialization).unwrap();
}
