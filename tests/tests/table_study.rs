//! End-to-end: `orchestrator table` and `orchestrator study` on the laboratory case files,
//! cut short and coarse, through the real binaries; and the Foxglove channels of the log
//! they write, decoded by hand from the JSON and checked against the components' replies.

mod common;
use base64::Engine as _;
use common::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Short and coarse, with still water in the flume from the start so that heads and
/// pressures are not zero: 0.3 s, 40 x 16 cells, 200 triangles, a frame every 0.2 s.
const QUICK: [&str; 6] = [
    "case.end_time=0.3",
    "grid.nx=40",
    "grid.nz=16",
    "solid.target_triangles=200",
    "output.foxglove_every_s=0.2",
    "fluid.initial_water={level = 0.2, x_max = 4.0}",
];

fn case_file(name: &str) -> PathBuf {
    workspace_root().join("cases").join(name)
}

fn with_sets<'a>(mut args: Vec<&'a str>, sets: &'a [&'a str]) -> Vec<&'a str> {
    for s in sets {
        args.push("--set");
        args.push(s);
    }
    args
}

fn csv_rows(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).expect("CSV written");
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            // The error column (last) is the only one that may be quoted.
            let mut cells: Vec<String> = Vec::new();
            let (plain, quoted) = match l.find('"') {
                Some(i) => (
                    &l[..i],
                    Some(l[i..].trim_matches('"').replace("\"\"", "\"")),
                ),
                None => (l, None),
            };
            cells.extend(plain.split(',').map(String::from));
            if let Some(q) = quoted {
                *cells.last_mut().unwrap() = q;
            }
            header.iter().cloned().zip(cells).collect()
        })
        .collect()
}

fn reply_values(data: &[u8]) -> BTreeMap<String, schemas::Value> {
    let r: schemas::Reply = schemas::wire::decode(data).expect("a reply");
    match r.ok {
        Some(schemas::ReplyData::Values { values }) => values,
        _ => BTreeMap::new(),
    }
}

/// The last `get` reply of `role` before `before` (log time) that holds `name`.
fn last_reply_with(
    messages: &[orchestrator::recorder::LoggedMessage],
    role: &str,
    name: &str,
    before: u64,
) -> Vec<f64> {
    let topic = format!("/{role}/reply");
    messages
        .iter()
        .filter(|m| m.topic == topic && m.log_time <= before)
        .filter_map(|m| reply_values(&m.data).remove(name))
        .next_back()
        .unwrap_or_else(|| panic!("no {role} reply with {name} before the frame"))
        .into_field()
        .expect("a field")
        .data
}

#[test]
fn table_runs_two_short_cases_and_their_logs_carry_foxglove_frames() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("out");
    let missing = dir.path().join("missing.toml");
    let (a1, b1a) = (case_file("a1.toml"), case_file("b1a.toml"));
    let args = with_sets(
        vec![
            "table",
            a1.to_str().unwrap(),
            b1a.to_str().unwrap(),
            missing.to_str().unwrap(),
            "--out",
            root.to_str().unwrap(),
            "--quiet",
        ],
        &QUICK,
    );
    let o = run_orchestrator(&args);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(1),
        "a case that fails makes the command exit 1: {stderr}"
    );
    assert!(
        stderr.contains("[1/3] a1: completed (end_time)"),
        "{stderr}"
    );
    assert!(stderr.contains("[3/3] missing: failed"), "{stderr}");

    let rows = csv_rows(&root.join("table.csv"));
    assert_eq!(rows.len(), 3);
    let (ra, rb, rm) = (&rows[0], &rows[1], &rows[2]);
    assert_eq!(ra["case"], "a1");
    assert_eq!(ra["Q_L_per_s"], "25.46");
    assert_eq!(ra["status"], "completed");
    assert_eq!(ra["stop"], "end_time");
    assert_eq!(ra["fluid_steps"], "30");
    assert_eq!(ra["solid_steps"], "3");
    assert_eq!(ra["fluid_per_solid_step"], "10");
    assert_eq!(rb["case"], "b1a");
    assert_eq!(rb["Q_L_per_s"], "5.93");
    // Case A shows its two published sensors; Case B publishes none and shows all its own.
    assert_eq!(ra["head_x0.00_m"], "");
    assert_eq!(rb["head_x2.20_m"], "");
    let head_columns = rows[0].keys().filter(|k| k.starts_with("head_x")).count();
    assert_eq!(head_columns, 2 + 19);
    assert_eq!(rm["status"], "failed");
    assert!(rm["error"].contains("missing.toml"), "{}", rm["error"]);
    // The heads are those of each run's summary.json: the window mean, or (these runs are
    // shorter than the 10 s window, so they have none) the last sample.
    for (row, case, sensor) in [
        (ra, "a1", "x2.20"),
        (ra, "a1", "x2.70"),
        (rb, "b1a", "x0.50"),
    ] {
        let s = summary(&root.join(case));
        let reading = s["sensors"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["name"] == sensor)
            .unwrap();
        assert!(reading["head_mean_m"].is_null(), "{reading}");
        let want = reading["head_m"].as_f64().unwrap();
        let got: f64 = row[&format!("head_{sensor}_m")].parse().unwrap();
        assert!(
            (got - want).abs() <= 1e-12 * want.abs(),
            "{case} {sensor}: {got} vs {want}"
        );
        assert!(
            got > 0.1 && got < 0.3,
            "{case} {sensor}: still water of 0.2 m: {got}"
        );
    }
    let md = std::fs::read_to_string(root.join("table.md")).unwrap();
    assert!(md.starts_with("| case | Q [L/s] | status | stop |"), "{md}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout
            .lines()
            .any(|l| l.starts_with("a1 ") && l.contains("25.46")),
        "{stdout}"
    );

    // --from-existing rebuilds the same table without running.
    let args = with_sets(
        vec![
            "table",
            a1.to_str().unwrap(),
            b1a.to_str().unwrap(),
            "--out",
            root.to_str().unwrap(),
            "--from-existing",
        ],
        &QUICK,
    );
    let o = run_orchestrator(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again = csv_rows(&root.join("table.csv"));
    assert_eq!(again[..], rows[..2]);

    // The Foxglove channels of A1's log.
    let (messages, complete) =
        orchestrator::recorder::read_log(&root.join("a1").join("run.mcap")).unwrap();
    assert!(complete);
    let grids: Vec<_> = messages
        .iter()
        .filter(|m| m.topic == "/foxglove/fluid")
        .collect();
    // t = 0, 0.2 (every 0.2 s) and the last state at 0.3.
    assert_eq!(grids.len(), 3);
    let frame = grids[1];
    assert_eq!(frame.message_encoding, "json");
    assert_eq!(
        frame.schema,
        Some(("foxglove.Grid".to_string(), "jsonschema".to_string()))
    );
    let g: serde_json::Value = serde_json::from_slice(&frame.data).unwrap();
    assert_eq!(g["timestamp"]["sec"], 0);
    assert_eq!(g["timestamp"]["nsec"], 200_000_000);
    assert_eq!(g["frame_id"], "flume");
    assert_eq!(g["column_count"], 40);
    assert_eq!(g["cell_size"]["x"].as_f64().unwrap(), 6.5 / 40.0);
    assert_eq!(g["cell_size"]["y"].as_f64().unwrap(), 1.6 / 16.0);
    assert_eq!(g["pose"]["position"]["x"].as_f64().unwrap(), -1.0);
    assert_eq!(g["pose"]["position"]["y"].as_f64().unwrap(), 0.0);
    assert_eq!(g["pose"]["position"]["z"].as_f64().unwrap(), 0.0);
    let names: Vec<&str> = g["fields"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["pressure", "porosity", "wet_fraction", "velocity_magnitude"]
    );
    let cell_stride = g["cell_stride"].as_u64().unwrap() as usize;
    let row_stride = g["row_stride"].as_u64().unwrap() as usize;
    assert_eq!(cell_stride, 16);
    assert_eq!(row_stride, 40 * 16);
    let data = base64::engine::general_purpose::STANDARD
        .decode(g["data"].as_str().unwrap())
        .unwrap();
    assert_eq!(data.len() / row_stride, 16, "rows");
    let layer = |name: &str| -> Vec<f32> {
        let f = g["fields"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["name"] == name)
            .unwrap();
        assert_eq!(f["type"], 7, "FLOAT32");
        let off = f["offset"].as_u64().unwrap() as usize;
        (0..40 * 16)
            .map(|c| {
                let at = c * cell_stride + off;
                f32::from_le_bytes(data[at..at + 4].try_into().unwrap())
            })
            .collect()
    };
    let t = frame.log_time;
    let exact = |what: &str, got: Vec<f32>, want: Vec<f32>| {
        assert_eq!(got.len(), want.len(), "{what}");
        for (i, (a, b)) in got.iter().zip(&want).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "{what} at cell {i}: {a} vs {b}");
        }
    };
    let pressure = last_reply_with(&messages, "fluid", "pressure", t);
    assert!(pressure.iter().any(|p| *p > 1000.0), "water in the flume");
    exact(
        "pressure",
        layer("pressure"),
        pressure.iter().map(|v| *v as f32).collect(),
    );
    let wet = last_reply_with(&messages, "fluid", "wet_fraction", t);
    exact(
        "wet_fraction",
        layer("wet_fraction"),
        wet.iter().map(|v| *v as f32).collect(),
    );
    let porosity = last_reply_with(&messages, "mapper", "porosity", t);
    assert!(porosity.iter().any(|n| *n < 0.5), "the dam is on the grid");
    exact(
        "porosity",
        layer("porosity"),
        porosity.iter().map(|v| *v as f32).collect(),
    );
    let velocity = last_reply_with(&messages, "fluid", "velocity", t);
    exact(
        "velocity_magnitude",
        layer("velocity_magnitude"),
        velocity
            .chunks_exact(2)
            .map(|u| u[0].hypot(u[1]) as f32)
            .collect(),
    );

    // The solid mesh: as many points and triangles as the solid's last nodes and triangles.
    let scene = messages
        .iter()
        .filter(|m| m.topic == "/foxglove/solid")
        .nth(1)
        .expect("a scene at 0.2 s");
    assert_eq!(
        scene.schema,
        Some(("foxglove.SceneUpdate".to_string(), "jsonschema".to_string()))
    );
    let s: serde_json::Value = serde_json::from_slice(&scene.data).unwrap();
    let tri = &s["entities"][0]["triangles"][0];
    let nodes = last_reply_with(&messages, "solid", "nodes", scene.log_time);
    assert_eq!(tri["points"].as_array().unwrap().len(), nodes.len() / 2);
    let first = &tri["points"][0];
    assert!((first["x"].as_f64().unwrap() - nodes[0]).abs() <= 5e-5);
    assert!((first["z"].as_f64().unwrap() - nodes[1]).abs() <= 5e-5);
    let indices = tri["indices"].as_array().unwrap();
    assert_eq!(indices.len() % 3, 0);
    assert!(indices.len() >= 3 * 150, "about 200 triangles");

    let series = messages
        .iter()
        .find(|m| m.topic == "/report/timeseries")
        .unwrap();
    assert_eq!(
        series.schema.as_ref().map(|s| s.0.as_str()),
        Some("dam.Timeseries")
    );
    let row: serde_json::Value = serde_json::from_slice(&series.data).unwrap();
    assert!(row["head_x2.20_m"].is_number(), "{row}");

    // A row's fluid quantities come with the loop's fluid `get` before the solid steps,
    // and the next step's solid mesh with the row's solid `get`: between two solid steps
    // the solid answers one `get`, the fluid one (two when a frame needs its fields).
    let op = |m: &orchestrator::recorder::LoggedMessage| -> String {
        let r: schemas::Request = schemas::wire::decode(&m.data).expect("a request");
        serde_json::to_value(&r.call).unwrap()["op"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let calls: Vec<(&str, String)> = messages
        .iter()
        .filter(|m| m.topic.ends_with("/call"))
        .map(|m| (m.topic.as_str(), op(m)))
        .collect();
    let steps: Vec<usize> = (0..calls.len())
        .filter(|&i| calls[i] == ("/solid/call", "do_step".to_string()))
        .collect();
    assert_eq!(steps.len(), 3);
    for w in steps.windows(2) {
        let between = &calls[w[0] + 1..w[1]];
        let gets = |topic: &str| {
            between
                .iter()
                .filter(|(t, o)| *t == topic && o == "get")
                .count()
        };
        assert_eq!(gets("/solid/call"), 1, "solid gets between steps {w:?}");
        assert!(
            (1..=2).contains(&gets("/fluid/call")),
            "fluid gets between steps {w:?}: {}",
            gets("/fluid/call")
        );
    }
    // And every row's heads are those of the fluid's last reply before it.
    let mut checked = 0;
    for series in messages.iter().filter(|m| m.topic == "/report/timeseries") {
        let row: serde_json::Value = serde_json::from_slice(&series.data).unwrap();
        let mut heads: Vec<f64> = row
            .as_object()
            .unwrap()
            .iter()
            .filter(|(k, _)| k.starts_with("head_x"))
            .map(|(_, v)| v.as_f64().unwrap())
            .collect();
        let mut want = last_reply_with(&messages, "fluid", "sensor_heads", series.log_time);
        heads.sort_by(f64::total_cmp);
        want.sort_by(f64::total_cmp);
        assert_eq!(heads, want, "row at {}", row["time_s"]);
        checked += 1;
    }
    assert_eq!(checked, 4, "rows at t = 0, 0.1, 0.2, 0.3 s");
}

#[test]
fn study_sweeps_porosity_into_mapper_and_solid_and_refuses_bad_input_before_any_run() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("out");
    let a1 = case_file("a1.toml");
    let a1s = a1.to_str().unwrap();
    let roots = root.to_str().unwrap();

    let o = run_orchestrator(&[
        "study", a1s, "--param", "porosty", "--values", "0.4", "--out", roots,
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("`porosty`") && stderr.contains("porosity"),
        "{stderr}"
    );
    let o = run_orchestrator(&[
        "study", a1s, "--param", "porosity", "--values", "0.4,abc", "--out", roots,
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("`abc`"), "{stderr}");
    // A value of another kind than the case's, refused by its key before anything starts.
    let o = run_orchestrator(&[
        "study",
        a1s,
        "--param",
        "fluid.cfl",
        "--values",
        "0.3,\"fast\"",
        "--out",
        roots,
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("\"fast\"") && stderr.contains("`fluid.cfl` is a number in the case"),
        "{stderr}"
    );
    // A value the component itself refuses, found by its `instantiate` over the contract.
    let o = run_orchestrator(&[
        "study",
        a1s,
        "--param",
        "fluid.cfl",
        "--values",
        "0.3,0.9",
        "--out",
        roots,
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("0.9")
            && stderr.contains("`fluid` component refuses")
            && stderr.contains("cfl must be in (0, 0.5]"),
        "{stderr}"
    );
    assert!(!root.exists(), "nothing ran");

    let args = with_sets(
        vec![
            "study",
            a1s,
            "--param",
            "porosity",
            "--values",
            "0.38,0.44",
            "--out",
            roots,
            "--quiet",
        ],
        &QUICK,
    );
    let o = run_orchestrator(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let study = root.join("study_a1_porosity");
    let rows = csv_rows(&study.join("study.csv"));
    assert_eq!(rows.len(), 2);
    for (row, value) in rows.iter().zip(["0.38", "0.44"]) {
        assert_eq!(row["porosity"], value);
        assert_eq!(row["case"], "a1");
        assert_eq!(row["status"], "completed");
        // The value reached both the mapper and the solid, as their instantiate calls say.
        let log = study.join(format!("porosity={value}")).join("run.mcap");
        let (messages, _) = orchestrator::recorder::read_log(&log).unwrap();
        let params = |role: &str| -> serde_json::Value {
            messages
                .iter()
                .filter(|m| m.topic == format!("/{role}/call"))
                .find_map(|m| {
                    let r: schemas::Request = schemas::wire::decode(&m.data).ok()?;
                    match r.call {
                        schemas::Call::Instantiate { params } => Some(params),
                        _ => None,
                    }
                })
                .unwrap()
        };
        let want: f64 = value.parse().unwrap();
        assert_eq!(params("mapper")["solid_porosity"], want);
        assert_eq!(params("solid")["material"]["porosity"], want);
    }
    let svg = std::fs::read_to_string(study.join("study.svg")).unwrap();
    assert!(
        svg.contains("<svg") && svg.contains("head at x2.20"),
        "a plot with the heads"
    );
    let md = std::fs::read_to_string(study.join("study.md")).unwrap();
    assert!(md.starts_with("| porosity | case |"), "{md}");
}
