//! Kill and resume: a coupled run killed (SIGKILL) after a checkpoint, resumed with
//! `run --resume`, gives the time series and the components' replies of the same run left
//! alone, byte for byte; its log replays through; a checkpoint of another case is refused.
//! Also the compact log read by the Python reference decoder, and the VTK export read by
//! meshio.
//!
//! The case is A2.1 on a coarse grid, its rockfill given a friction angle of 25 degrees,
//! under the 34 degrees of its downstream slope (1 : 1.5): the slope slides under its own
//! weight from the first steps, nodes move past the 3 cm failure threshold, and B grows
//! (checked), so the checkpoints hold a failure under way.

use orchestrator::recorder::read_log;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use vtk_files::read_back::read_back;

const SETS: [&str; 9] = [
    "case.end_time=1.6",
    "grid.nx=65",
    "grid.nz=20",
    "solid.target_triangles=300",
    "solid.material.friction_angle_deg=25.0",
    "output.foxglove_every_s=0.2",
    "output.checkpoint_every_s=0.4",
    "steady.enabled=false",
    "fluid.initial_water={level = 0.5, x_max = 1.0}",
];

fn orchestrator() -> Command {
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
}

fn case_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("cases")
        .join("a2_1.toml")
}

fn run_args(out: &Path) -> Vec<String> {
    let mut args = vec![
        "run".to_string(),
        case_file().display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--quiet".into(),
    ];
    for s in SETS {
        args.push("--set".into());
        args.push(s.into());
    }
    args
}

/// The replies (or calls) of one channel with the sequence number set to 0: the numbers
/// count the components' start-up `describe` attempts too, which two runs need not share.
fn without_seq(log: &Path, topic: &str) -> Vec<Vec<u8>> {
    let (messages, complete) = read_log(log).unwrap();
    assert!(complete, "{} is closed", log.display());
    messages
        .into_iter()
        .filter(|m| m.topic == topic)
        .map(|m| {
            if topic.ends_with("reply") {
                let mut r: schemas::Reply = schemas::wire::decode(&m.data).unwrap();
                r.seq = 0;
                schemas::wire::encode(&r).unwrap()
            } else {
                let mut r: schemas::wire::Request = schemas::wire::decode(&m.data).unwrap();
                r.seq = 0;
                schemas::wire::encode(&r).unwrap()
            }
        })
        .collect()
}

/// The Python of the test suite's .venv (made by ./run-tests), or $DAM_PYTHON.
fn python() -> PathBuf {
    if let Ok(p) = std::env::var("DAM_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    assert!(
        venv.is_file(),
        "no Python with the test packages: run ./run-tests (it makes .venv) or set DAM_PYTHON"
    );
    venv
}

fn csv_rows(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

#[test]
fn a_run_killed_and_resumed_gives_the_same_series_and_replies() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let whole = root.join("whole");
    let cut = root.join("cut");

    let status = orchestrator()
        .args(run_args(&whole))
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    // A completed run leaves no checkpoint.
    assert!(!whole.join("checkpoint").exists());

    // The same run, killed once its second checkpoint is written and a step or two more
    // have been made past it.
    let mut child = orchestrator()
        .args(run_args(&cut))
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let checkpoint = cut.join("checkpoint").join("checkpoint.cbor");
    let started = Instant::now();
    let mut at_rows = None;
    loop {
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "no checkpoint in time"
        );
        if let Some(Ok(cp)) = checkpoint
            .exists()
            .then(|| orchestrator::checkpoint::Checkpoint::load(&cut))
        {
            if cp.number >= 2 {
                let rows = cp.master.rows.len();
                at_rows.get_or_insert(rows);
                if csv_rows(&cut.join("timeseries.csv")) > rows + 2 {
                    break;
                }
            }
        }
        if let Ok(Some(_)) = child.try_wait() {
            panic!("the run ended before it could be killed");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let cp = orchestrator::checkpoint::Checkpoint::load(&cut).unwrap();
    assert!(cp.sim_time < 1.6 - 1e-9);
    // B had grown by the checkpoint: the slope was failing.
    let b = cp.master.rows.last().and_then(|r| r.advance_of_failure);
    assert!(b.is_some_and(|b| b > 0.0), "B at the checkpoint: {b:?}");

    // Another case is refused, naming the key, and touches nothing.
    let log_before = std::fs::read(cut.join("run.mcap")).unwrap();
    let refused = orchestrator()
        .args(["run", &case_file().display().to_string(), "--resume"])
        .arg(&cut)
        .args(SETS.iter().flat_map(|s| ["--set", s]))
        .args(["--set", "coupling.ratio=5"])
        .output()
        .unwrap();
    assert_eq!(refused.status.code(), Some(2));
    let message = String::from_utf8_lossy(&refused.stderr);
    assert!(
        message.contains("`coupling.ratio` is 10 in the checkpoint and 5 now"),
        "{message}"
    );
    assert_eq!(std::fs::read(cut.join("run.mcap")).unwrap(), log_before);

    // Resumed with the case file and overrides the checkpoint names.
    let resumed = orchestrator()
        .args(["run", "--quiet", "--resume"])
        .arg(&cut)
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(resumed.success());

    assert_eq!(
        std::fs::read(whole.join("timeseries.csv")).unwrap(),
        std::fs::read(cut.join("timeseries.csv")).unwrap(),
        "timeseries.csv"
    );
    for role in ["fluid", "mapper", "solid"] {
        for direction in ["call", "reply"] {
            let topic = format!("/{role}/{direction}");
            let a = without_seq(&whole.join("run.mcap"), &topic);
            let b = without_seq(&cut.join("run.mcap"), &topic);
            assert_eq!(a.len(), b.len(), "{topic}: message count");
            for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                assert!(x == y, "{topic}: message {k} differs");
            }
        }
    }
    // The restore is on its own channels: instantiate, enter and exit initialisation,
    // set_state, for each role.
    let (messages, _) = read_log(&cut.join("run.mcap")).unwrap();
    let restores = messages
        .iter()
        .filter(|m| m.topic == "/solid/restore/call")
        .count();
    assert_eq!(restores, 4);
    // The whole resumed log replays through one solid, byte for byte.
    let replay = orchestrator()
        .args(["replay"])
        .arg(cut.join("run.mcap"))
        .args(["--role", "solid"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&replay.stdout);
    assert!(
        replay.status.success() && text.contains("replies match"),
        "{text}\n{}",
        String::from_utf8_lossy(&replay.stderr)
    );

    check_python_reads_the_compact_log(&cut.join("run.mcap"), root);
    check_export(&whole.join("run.mcap"), &root.join("vtk"));
}

/// The Python reference decoder (orchestrator/tests/python/read_log.py, schemas/WIRE.md)
/// gives every call and reply of the log, byte for byte, as the orchestrator reads them.
fn check_python_reads_the_compact_log(log: &Path, dir: &Path) {
    let out = dir.join("decoded.bin");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_log.py");
    let done = Command::new(python())
        .arg(&script)
        .arg(log)
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let bytes = std::fs::read(&out).unwrap();
    let (messages, _) = read_log(log).unwrap();
    let expected: Vec<_> = messages
        .iter()
        .filter(|m| m.topic.ends_with("/call") || m.topic.ends_with("/reply"))
        .collect();
    let mut at = 0;
    let mut take = |n: usize| {
        let s = &bytes[at..at + n];
        at += n;
        s
    };
    for m in &expected {
        let n = u32::from_le_bytes(take(4).try_into().unwrap()) as usize;
        assert_eq!(take(n), m.topic.as_bytes());
        let n = u32::from_le_bytes(take(4).try_into().unwrap()) as usize;
        assert!(take(n) == m.data.as_slice(), "{} differs", m.topic);
    }
    assert_eq!(at, bytes.len(), "Python decoded more messages");
}

/// `export --vtk`: every frame read by readers written elsewhere (vtk-files/tests/read_vtk.py):
/// the fluid series (`fluid.pvd`) by Kitware's VTK, each frame the pressure of every cell;
/// every solid frame by meshio and by VTK, the mesh and the displacement of every node, and
/// the mapper's water pressure at every node (the input set every coupling step).
fn check_export(log: &Path, dir: &Path) {
    let done = orchestrator()
        .args(["export"])
        .arg(log)
        .arg("--vtk")
        .arg(dir)
        .args(["--every", "0.4"])
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    // 0, 0.4, 0.8, 1.2, 1.6 s and the end fields.
    let fluid = read_back("pressure", &[dir.join("fluid.pvd")]).unwrap();
    assert!(fluid.len() >= 5, "{fluid:?}");
    for (k, frame) in fluid.iter().enumerate() {
        assert_eq!(frame.cells, 65 * 20, "{}", frame.file);
        let p = frame
            .field
            .as_ref()
            .unwrap_or_else(|| panic!("{}: no pressure", frame.file));
        assert_eq!(p.len(), 65 * 20, "{}", frame.file);
        assert!(p.iter().all(|v| v.is_finite()), "{}", frame.file);
        if k > 0 {
            assert!(frame.timestep >= fluid[k - 1].timestep, "{}", frame.file);
        }
    }
    let series = read_back("displacement", &[dir.join("solid.pvd")]).unwrap();
    assert!(series.len() >= 5, "{series:?}");
    let files: Vec<PathBuf> = series.iter().map(|f| dir.join(&f.file)).collect();
    let solid = read_back("displacement", &files).unwrap();
    let mapped = read_back("node_pressure", &files).unwrap();
    for (k, (frame, by_vtk)) in solid.iter().zip(&series).enumerate() {
        assert!(frame.points > 100 && frame.cells > 100, "{}", frame.file);
        assert_eq!(
            frame.cell_types.as_deref(),
            Some(&["triangle".to_string()][..])
        );
        // meshio and VTK read the same mesh and values.
        assert_eq!((frame.points, frame.cells), (by_vtk.points, by_vtk.cells));
        assert_eq!(frame.field.as_ref().map(Vec::len), Some(3 * frame.points));
        assert_eq!(frame.field, by_vtk.field, "{}", frame.file);
        // The mapper's water pressure at every node, from the first coupling step on (the
        // frame at t = 0 is written before the mapper's first `set`).
        if k > 0 {
            let p = mapped[k].field.as_ref();
            assert_eq!(p.map(Vec::len), Some(frame.points), "{}", frame.file);
        }
    }
}

/// A run of a study, killed after its first checkpoint, resumes from its folder alone: the
/// checkpoint names the study's own `--set` beside the user's, so the case loaded again is
/// the one the study ran (without it the resume is refused as another case).
#[test]
fn a_study_run_killed_resumes_with_the_study_value() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = orchestrator()
        .args(["study", &case_file().display().to_string()])
        .args(["--param", "solid.failure_threshold", "--values", "0.02"])
        .arg("--out")
        .arg(dir.path())
        .arg("--quiet")
        .args(SETS.iter().flat_map(|s| ["--set", s]))
        .stderr(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let run = dir
        .path()
        .join("study_a2_1_solid.failure_threshold")
        .join("solid.failure_threshold=0.02");
    let started = Instant::now();
    loop {
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "no checkpoint in time"
        );
        if run.join("checkpoint").join("checkpoint.cbor").exists()
            && orchestrator::checkpoint::Checkpoint::load(&run).is_ok()
        {
            break;
        }
        if let Ok(Some(_)) = child.try_wait() {
            panic!("the study ended before it could be killed");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let cp = orchestrator::checkpoint::Checkpoint::load(&run).unwrap();
    assert_eq!(
        cp.overrides.last().map(String::as_str),
        Some("solid.failure_threshold=0.02"),
        "{:?}",
        cp.overrides
    );
    let resumed = orchestrator()
        .args(["run", "--quiet", "--resume"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
}
