//! The bad-input corpus at the edges: inputs that would read without end (devices, FIFOs,
//! files past a cap), a run's folder taken by another run, logs that are foreign, truncated
//! or damaged, case values typed right that could not take effect, checkpoints changed
//! after they were written, components that stop answering, and messages that must name
//! their cause once.
//!
//! Each input runs the real binary with a time bound of its own (a run past it is killed
//! and reported as hung) and asserts the exit status, the words that name the cause, no
//! operating-system error printed twice, no panic, and that nothing was lost: a folder
//! given as `keep` has every byte it had before. The unbounded reads run under
//! `prlimit --as` (256 MiB of address space: the orchestrator refusing an input needs a
//! few tens of MB; a read of /dev/zero into memory would pass it within a second).
//!
//! `cargo test --release -p tests --test edge_inputs -- --nocapture` prints the corpus as a
//! table (input, exit status, seconds, message).

mod common;
use common::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The address-space limit of the unbounded reads [bytes].
const MEMORY_CAP: u64 = 256 << 20;

/// The time bound of an input refused before any run starts: it is refused in well under
/// a second; 20 s leaves room for a loaded machine.
const REFUSAL_BOUND: Duration = Duration::from_secs(20);

/// One input.
struct Edge {
    what: String,
    args: Vec<String>,
    code: i32,
    /// Every one must appear in stderr + stdout.
    names: Vec<String>,
    /// Run under `prlimit --as=MEMORY_CAP`.
    memory: bool,
    /// Folders whose every byte must be as before (the lock file aside).
    keep: Vec<PathBuf>,
    /// Paths that must not exist afterwards (e.g. a summary.json of a run that never
    /// started).
    absent: Vec<PathBuf>,
    bound: Duration,
}

fn edge(what: &str, args: &[&str], code: i32, names: &[&str]) -> Edge {
    Edge {
        what: what.into(),
        args: args.iter().map(|s| s.to_string()).collect(),
        code,
        names: names.iter().map(|s| s.to_string()).collect(),
        memory: false,
        keep: Vec::new(),
        absent: Vec::new(),
        bound: REFUSAL_BOUND,
    }
}

impl Edge {
    fn memory(mut self) -> Self {
        self.memory = true;
        self
    }
    fn keep(mut self, dir: &Path) -> Self {
        self.keep.push(dir.to_path_buf());
        self
    }
    fn absent(mut self, p: &Path) -> Self {
        self.absent.push(p.to_path_buf());
        self
    }
}

fn p(path: &Path) -> String {
    path.display().to_string()
}

fn a2_1() -> String {
    p(&workspace_root().join("cases/a2_1.toml"))
}

/// Run the orchestrator with `args`, killed at `bound`; returns the exit code (-1 when
/// killed by a signal, -2 when it overran the bound), the text, and the time it took.
fn run_bounded(args: &[String], memory: bool, bound: Duration) -> (i32, String, Duration) {
    let dir = tempfile::tempdir().unwrap();
    let (out, err) = (dir.path().join("out"), dir.path().join("err"));
    let mut cmd = if memory {
        let mut c = Command::new("prlimit");
        c.arg(format!("--as={MEMORY_CAP}")).arg(orchestrator_bin());
        c
    } else {
        Command::new(orchestrator_bin())
    };
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::fs::File::create(&err).unwrap())
        .env_remove(schemas::auth::PASSWORD_ENV);
    let start = Instant::now();
    let mut child = cmd.spawn().expect("orchestrator starts");
    let code = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status.code().unwrap_or(-1);
        }
        if start.elapsed() > bound {
            let _ = child.kill();
            let _ = child.wait();
            break -2;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let took = start.elapsed();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&std::fs::read(&err).unwrap_or_default()),
        String::from_utf8_lossy(&std::fs::read(&out).unwrap_or_default())
    );
    (code, text, took)
}

/// Every file under `dir` with its bytes (the lock file aside: a refused run may take and
/// release it).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let path = e.path();
            let t = e.file_type().unwrap();
            if t.is_dir() {
                stack.push(path);
            } else if path.file_name().is_some_and(|n| n != "run.lock") {
                let bytes = if t.is_file() {
                    std::fs::read(&path).unwrap()
                } else {
                    b"(not a regular file)".to_vec()
                };
                out.insert(path.strip_prefix(dir).unwrap().to_path_buf(), bytes);
            }
        }
    }
    out
}

fn check(e: &Edge) -> Result<String, String> {
    let before: Vec<_> = e.keep.iter().map(|d| snapshot(d)).collect();
    let (code, text, took) = run_bounded(&e.args, e.memory, e.bound);
    let mut problems = Vec::new();
    if code == -2 {
        problems.push(format!("hung: killed after {:?}", e.bound));
    } else if code != e.code {
        problems.push(format!("exit status {code}, expected {}", e.code));
    }
    for n in &e.names {
        if !text.contains(n.as_str()) {
            problems.push(format!("the message does not name `{n}`"));
        }
    }
    if text.matches("(os error").count() > 1 {
        problems.push("the message repeats its operating-system error".into());
    }
    if text.contains("panicked at") {
        problems.push("a panic".into());
    }
    for (dir, was) in e.keep.iter().zip(before) {
        let now = snapshot(dir);
        if now != was {
            let changed: Vec<String> = was
                .keys()
                .chain(now.keys())
                .filter(|k| was.get(*k) != now.get(*k))
                .map(|k| k.display().to_string())
                .collect();
            problems.push(format!("{} changed: {}", dir.display(), changed.join(", ")));
        }
    }
    for a in &e.absent {
        if a.exists() {
            problems.push(format!("{} exists", a.display()));
        }
    }
    let headline = text
        .lines()
        .find(|l| {
            l.starts_with("error:") || l.starts_with("partial") || l.starts_with("undecodable")
        })
        .or_else(|| text.lines().find(|l| !l.trim().is_empty()))
        .unwrap_or("")
        .chars()
        .take(160)
        .collect::<String>()
        .replace('|', "\\|");
    if problems.is_empty() {
        Ok(format!(
            "| {} | {code} | {:.2} | {headline} |",
            e.what,
            took.as_secs_f64()
        ))
    } else {
        Err(format!("{}: {}\n{text}", e.what, problems.join("; ")))
    }
}

fn run_all(corpus: &[Edge]) {
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    for e in corpus {
        match check(e) {
            Ok(r) => rows.push(r),
            Err(f) => failures.push(f),
        }
    }
    println!("| input | exit status | s | message |\n|---|---|---|---|");
    for r in &rows {
        println!("{r}");
    }
    assert!(
        failures.is_empty(),
        "{} of {} inputs were not handled as they should:\n\n{}",
        failures.len(),
        corpus.len(),
        failures.join("\n\n")
    );
}

fn ode_cmd() -> Vec<String> {
    vec![ode_bin().display().to_string()]
}

/// A run of the ODE pair into `out` (`extra` appended to the case); returns its case file.
fn ode_run(dir: &Path, name: &str, steps: u32, extra: &str, out: &Path) -> (PathBuf, i32) {
    let case = dir.join(format!("{name}.toml"));
    let text = ode_case(3, steps, 2, 0.1, &ode_cmd(), &ode_cmd(), "") + extra;
    std::fs::write(&case, text).unwrap();
    let o = run_orchestrator(&["run", &p(&case), "--out", &p(out), "--quiet"]);
    (case, o.status.code().unwrap_or(-1))
}

/// The tiny real case (A2.1 on a coarse grid for 0.3 s, about 2 s): a log the exporter
/// can draw.
fn tiny_real_run(out: &Path) {
    let o = run_orchestrator(&[
        "run",
        &a2_1(),
        "--out",
        &p(out),
        "--quiet",
        "--set",
        "case.end_time=0.3",
        "--set",
        "grid.nx=65",
        "--set",
        "grid.nz=16",
        "--set",
        "solid.target_triangles=300",
        "--set",
        "steady.enabled=false",
        "--set",
        "output.checkpoint_every_s=0",
        "--set",
        "output.foxglove_every_s=0.1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// An MCAP file with one channel `topic` of `encoding` holding `messages`.
fn foreign_mcap(path: &Path, topic: &str, encoding: &str, messages: &[&[u8]]) {
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(path).unwrap(),
    ))
    .unwrap();
    let channel = w.add_channel(0, topic, encoding, &BTreeMap::new()).unwrap();
    for (i, m) in messages.iter().enumerate() {
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: i as u32,
                log_time: 1_000 + i as u64,
                publish_time: 1_000 + i as u64,
            },
            m,
        )
        .unwrap();
    }
    w.finish().unwrap();
}

fn mkfifo(path: &Path) {
    let s = Command::new("mkfifo").arg(path).status().unwrap();
    assert!(s.success(), "mkfifo {}", path.display());
}

/// `run A2.1 --set KV --out OUT`: refused when the case is read; OUT gets no summary.
fn set(d: &Path, what: &str, kv: &str, names: &[&str]) -> Edge {
    let out = d.join(format!("set_out_{}", what.replace(' ', "_")));
    edge(
        what,
        &["run", &a2_1(), "--quiet", "--out", &p(&out), "--set", kv],
        2,
        names,
    )
    .absent(&out.join("summary.json"))
}

#[test]
fn every_edge_input_is_refused_or_labelled_in_time_and_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    // Unbounded reads.
    let zero = d.join("zero.toml");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let urandom = d.join("urandom.toml");
    std::os::unix::fs::symlink("/dev/urandom", &urandom).unwrap();
    let fifo = d.join("fifo.toml");
    mkfifo(&fifo);
    let zero_log = d.join("zero.mcap");
    std::os::unix::fs::symlink("/dev/zero", &zero_log).unwrap();
    let urandom_log = d.join("urandom.mcap");
    std::os::unix::fs::symlink("/dev/urandom", &urandom_log).unwrap();
    let fifo_log = d.join("fifo.mcap");
    mkfifo(&fifo_log);
    // A sparse 1 GiB file: past the case file's cap of 16 MiB, refused by its size.
    let huge = d.join("huge.toml");
    std::fs::File::create(&huge)
        .unwrap()
        .set_len(1 << 30)
        .unwrap();
    let not_utf8 = d.join("latin1.toml");
    std::fs::write(&not_utf8, b"[case]\nname = \"caf\xe9\"\n").unwrap();

    // A run to protect, and a failed run with a checkpoint to resume.
    let old = d.join("old_run");
    let (ode_case_path, code) = ode_run(d, "ode", 4, "", &old);
    assert_eq!(code, 0);
    let user_file = old.join("my_notes.txt");
    std::fs::write(&user_file, "not the run's").unwrap();
    let half = d.join("half_run");
    std::fs::create_dir_all(&half).unwrap();
    std::fs::write(half.join("summary.json"), "{\"status\": \"failed\"}\n").unwrap();
    let plots_only = d.join("plots_only");
    std::fs::create_dir_all(plots_only.join("plots")).unwrap();
    std::fs::write(plots_only.join("plots/failure_1.0s.svg"), "<svg/>").unwrap();
    let locked = d.join("locked_run");
    std::fs::create_dir_all(&locked).unwrap();
    let lock = std::fs::File::create(locked.join("run.lock")).unwrap();
    lock.try_lock().unwrap();

    let crashed = d.join("crashed_run");
    let (_, code) = ode_run(
        d,
        "crash",
        6,
        "\n[output]\ncheckpoint_every_s = 0.2\n",
        &crashed,
    );
    assert_eq!(code, 0, "the crash case without its crash completes");
    // The same case, with a solid that crashes at its 5th step: a checkpoint is left.
    let crash_case = d.join("crash5.toml");
    let text = ode_case(
        3,
        6,
        2,
        0.1,
        &ode_cmd(),
        &ode_cmd(),
        "crash_after_steps = 4",
    ) + "\n[output]\ncheckpoint_every_s = 0.2\n";
    std::fs::write(&crash_case, text).unwrap();
    let cp_run = d.join("cp_run");
    let o = run_orchestrator(&["run", &p(&crash_case), "--out", &p(&cp_run), "--quiet"]);
    assert_eq!(o.status.code(), Some(1));
    let cp_file = cp_run.join("checkpoint/checkpoint.cbor");
    assert!(cp_file.is_file(), "the crashed run left a checkpoint");
    // Copies of the crashed run with its checkpoint damaged in three ways.
    let copy_run = |name: &str| {
        let to = d.join(name);
        let s = Command::new("cp")
            .arg("-a")
            .arg(&cp_run)
            .arg(&to)
            .status()
            .unwrap();
        assert!(s.success());
        to
    };
    let edited = copy_run("cp_edited");
    edit_checkpoint_state(&edited.join("checkpoint/checkpoint.cbor"));
    let flipped = copy_run("cp_flipped");
    {
        let f = flipped.join("checkpoint/checkpoint.cbor");
        let mut b = std::fs::read(&f).unwrap();
        let n = b.len();
        b[n - 1] ^= 0x01;
        std::fs::write(&f, b).unwrap();
    }
    let cut = copy_run("cp_cut");
    {
        let f = cut.join("checkpoint/checkpoint.cbor");
        let b = std::fs::read(&f).unwrap();
        std::fs::write(&f, &b[..b.len() / 2]).unwrap();
    }
    let cp_zero = copy_run("cp_zero");
    {
        let f = cp_zero.join("checkpoint/checkpoint.cbor");
        std::fs::remove_file(&f).unwrap();
        std::os::unix::fs::symlink("/dev/zero", &f).unwrap();
    }
    let cp_fifo = copy_run("cp_fifo");
    {
        let f = cp_fifo.join("checkpoint/checkpoint.cbor");
        std::fs::remove_file(&f).unwrap();
        mkfifo(&f);
    }

    // Logs: the tiny real run's, cut and damaged; foreign ones.
    let real = d.join("real_run");
    tiny_real_run(&real);
    let log = real.join("run.mcap");
    let bytes = std::fs::read(&log).unwrap();
    let truncated = d.join("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let damaged = d.join("damaged.mcap");
    {
        let mut b = bytes.clone();
        let mid = b.len() / 2;
        for x in &mut b[mid..mid + 64] {
            *x ^= 0x5a;
        }
        std::fs::write(&damaged, b).unwrap();
    }
    let magic = d.join("magic.mcap");
    std::fs::write(&magic, &bytes[..8]).unwrap();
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
    let json = d.join("json.mcap");
    std::fs::write(&json, br#"{"status": "completed"}"#).unwrap();
    let camera = d.join("camera.mcap");
    foreign_mcap(&camera, "/camera/image", "json", &[br#"{"w": 640}"#, b"{}"]);
    let impostor = d.join("impostor.mcap");
    foreign_mcap(
        &impostor,
        "/fluid/call",
        "cbor",
        &[b"\xa1\x61\x78\x01", b"not cbor at all"],
    );
    let vtk_file = d.join("a_file_not_a_folder");
    std::fs::write(&vtk_file, "x").unwrap();
    let out_file = d.join("out_is_a_file");
    std::fs::write(&out_file, "x").unwrap();
    let exported = |name: &str| d.join(format!("vtk_{name}"));

    let mut corpus = vec![
        // Unbounded reads: refused at once, under the memory cap.
        edge(
            "case file a symlink to /dev/zero",
            &["run", &p(&zero), "--quiet", "--out", &p(&d.join("o1"))],
            2,
            &["zero.toml", "not a regular file", "character device"],
        )
        .memory(),
        edge(
            "case file a symlink to /dev/urandom",
            &["run", &p(&urandom), "--quiet", "--out", &p(&d.join("o2"))],
            2,
            &["urandom.toml", "not a regular file"],
        )
        .memory(),
        edge(
            "case file a FIFO with no writer",
            &["run", &p(&fifo), "--quiet", "--out", &p(&d.join("o3"))],
            2,
            &["fifo.toml", "a FIFO"],
        )
        .memory(),
        edge(
            "case file of 1 GiB (sparse)",
            &["run", &p(&huge), "--quiet", "--out", &p(&d.join("o4"))],
            2,
            &[
                "huge.toml",
                "1073741824 bytes",
                "16777216 bytes a case file",
            ],
        )
        .memory(),
        edge(
            "case file /dev/null",
            &["run", "/dev/null", "--quiet", "--out", &p(&d.join("o5"))],
            2,
            &["/dev/null", "character device"],
        )
        .memory(),
        edge(
            "case file not UTF-8",
            &["run", &p(&not_utf8), "--quiet", "--out", &p(&d.join("o6"))],
            2,
            &["latin1.toml", "not UTF-8"],
        )
        .memory(),
        edge(
            "export of a /dev/zero symlink",
            &["export", &p(&zero_log), "--vtk", &p(&exported("zero"))],
            2,
            &["zero.mcap", "not a regular file"],
        )
        .memory()
        .absent(&exported("zero")),
        edge(
            "export of a /dev/urandom symlink",
            &[
                "export",
                &p(&urandom_log),
                "--vtk",
                &p(&exported("urandom")),
            ],
            2,
            &["urandom.mcap", "not a regular file"],
        )
        .memory(),
        edge(
            "export of a FIFO",
            &["export", &p(&fifo_log), "--vtk", &p(&exported("fifo"))],
            2,
            &["fifo.mcap", "a FIFO"],
        )
        .memory(),
        edge(
            "inspect of a /dev/zero symlink",
            &["inspect", &p(&zero_log)],
            2,
            &["zero.mcap", "not a regular file"],
        )
        .memory(),
        edge(
            "inspect of a FIFO",
            &["inspect", &p(&fifo_log)],
            2,
            &["fifo.mcap", "a FIFO"],
        )
        .memory(),
        edge(
            "replay of a FIFO",
            &["replay", &p(&fifo_log), "--role", "fluid"],
            2,
            &["fifo.mcap", "a FIFO"],
        )
        .memory(),
        edge(
            "resume from a checkpoint that is /dev/zero",
            &["run", "--quiet", "--resume", &p(&cp_zero)],
            2,
            &["checkpoint.cbor", "not a regular file"],
        )
        .memory()
        .keep(&cp_zero),
        edge(
            "resume from a checkpoint that is a FIFO",
            &["run", "--quiet", "--resume", &p(&cp_fifo)],
            2,
            &["checkpoint.cbor", "a FIFO"],
        )
        .memory()
        .keep(&cp_fifo),
        // A run's folder is its own.
        edge(
            "run into a previous run's folder",
            &["run", &p(&ode_case_path), "--quiet", "--out", &p(&old)],
            2,
            &["previous run's outputs", "run.mcap", "--overwrite"],
        )
        .keep(&old),
        edge(
            "run into a folder with a summary.json only",
            &["run", &p(&ode_case_path), "--quiet", "--out", &p(&half)],
            2,
            &["summary.json", "--overwrite"],
        )
        .keep(&half),
        edge(
            "run into a folder with old plots only",
            &[
                "run",
                &p(&ode_case_path),
                "--quiet",
                "--out",
                &p(&plots_only),
            ],
            2,
            &["plots", "--overwrite"],
        )
        .keep(&plots_only),
        edge(
            "run into a folder another run holds",
            &["run", &p(&ode_case_path), "--quiet", "--out", &p(&locked)],
            2,
            &["another run is writing", "run.lock"],
        )
        .keep(&locked),
        edge(
            "--overwrite with --resume",
            &["run", "--resume", &p(&cp_run), "--overwrite"],
            2,
            &["--overwrite", "--resume"],
        )
        .keep(&cp_run),
        edge(
            "--out that is a file",
            &["run", &p(&ode_case_path), "--quiet", "--out", &p(&out_file)],
            2,
            &["out_is_a_file", "File exists"],
        ),
        // Logs that are not this project's, or not whole.
        edge(
            "export of an empty file",
            &["export", &p(&empty), "--vtk", &p(&exported("empty"))],
            2,
            &["empty.mcap", "not an MCAP file"],
        )
        .absent(&exported("empty")),
        edge(
            "export of random bytes",
            &["export", &p(&random), "--vtk", &p(&exported("random"))],
            2,
            &["not an MCAP file"],
        ),
        edge(
            "export of a JSON file",
            &["export", &p(&json), "--vtk", &p(&exported("json"))],
            2,
            &["json.mcap", "not an MCAP file"],
        ),
        edge(
            "export of a foreign MCAP",
            &["export", &p(&camera), "--vtk", &p(&exported("camera"))],
            2,
            &["camera.mcap", "not a log of this project"],
        ),
        edge(
            "export of a foreign MCAP with this project's topic names",
            &["export", &p(&impostor), "--vtk", &p(&exported("impostor"))],
            2,
            &["impostor.mcap", "not a log of this project"],
        ),
        edge(
            "export of the magic bytes alone",
            &["export", &p(&magic), "--vtk", &p(&exported("magic"))],
            2,
            &["not a log of this project", "truncated"],
        ),
        edge(
            "export of a truncated log",
            &[
                "export",
                &p(&truncated),
                "--vtk",
                &p(&exported("truncated")),
            ],
            3,
            &["partial export", "truncated", "exit status 3"],
        ),
        edge(
            "export of a log damaged in the middle",
            &["export", &p(&damaged), "--vtk", &p(&exported("damaged"))],
            3,
            &["partial export", "truncated"],
        ),
        edge(
            "export into a file",
            &["export", &p(&log), "--vtk", &p(&vtk_file)],
            2,
            &["a_file_not_a_folder", "File exists"],
        ),
        edge(
            "inspect of a foreign MCAP with this project's topic names",
            &["inspect", &p(&impostor)],
            0,
            &[
                "components: none",
                "undecodable: /fluid/call",
                "none of its 2 messages",
            ],
        ),
        edge(
            "inspect of a foreign MCAP",
            &["inspect", &p(&camera)],
            0,
            &["components: none", "/camera/image"],
        ),
        edge(
            "replay of a foreign MCAP with this project's topic names",
            &["replay", &p(&impostor), "--role", "fluid"],
            2,
            &["unreadable"],
        ),
        // Checkpoints changed after they were written.
        edge(
            "resume from a checkpoint edited and re-encoded",
            &["run", "--quiet", "--resume", &p(&edited)],
            2,
            &["checkpoint.cbor", "damaged", "SHA-256"],
        )
        .keep(&edited),
        edge(
            "resume from a checkpoint with a byte flipped",
            &["run", "--quiet", "--resume", &p(&flipped)],
            2,
            &["checkpoint.cbor", "damaged"],
        )
        .keep(&flipped),
        edge(
            "resume from a checkpoint cut in half",
            &["run", "--quiet", "--resume", &p(&cut)],
            2,
            &["checkpoint.cbor", "cannot read the checkpoint"],
        )
        .keep(&cut),
        edge(
            "resume with --set that changes the case",
            &[
                "run",
                "--quiet",
                "--resume",
                &p(&cp_run),
                "--set",
                "coupling.ratio=3",
            ],
            2,
            &["coupling.ratio", "is 2 in the checkpoint and 3 now"],
        )
        .keep(&cp_run),
    ];
    // Inputs typed right that could not take effect (A2.1 through --set).
    corpus.extend([
        set(
            d,
            "inlet above the grid",
            "fluid.inlet={z_min=2.0,z_max=2.3}",
            &["fluid.inlet", "outside the fluid grid", "never enter"],
        ),
        set(
            d,
            "inlet below the grid",
            "fluid.inlet={z_min=-0.5,z_max=-0.1}",
            &["fluid.inlet", "outside the fluid grid"],
        ),
        set(
            d,
            "inlet upside down",
            "fluid.inlet={z_min=0.3,z_max=0.1}",
            &["fluid.inlet", "z_min 0.3 < z_max 0.1 needed"],
        ),
        set(
            d,
            "inlet behind an obstacle on the upstream wall",
            "obstacles=[{x_min=-1.0,x_max=-0.9,z_min=0.0,z_max=0.5}]",
            &["fluid.inlet", "inside an obstacle"],
        ),
        set(
            d,
            "obstacle covering the whole grid",
            "obstacles=[{x_min=-2.0,x_max=9.0,z_min=-1.0,z_max=3.0}]",
            &["obstacles", "no room for water"],
        ),
        set(
            d,
            "two obstacles covering the grid together",
            "obstacles=[{x_min=-1.0,x_max=2.0,z_min=0.0,z_max=1.6},{x_min=2.0,x_max=5.5,z_min=0.0,z_max=1.6}]",
            &["obstacles", "no room for water"],
        ),
        set(
            d,
            "obstacle wholly downstream of the grid",
            "obstacles=[{x_min=10.0,x_max=11.0,z_min=0.0,z_max=1.0}]",
            &["obstacles[0]", "wholly outside the fluid grid"],
        ),
        set(
            d,
            "obstacle wholly above the grid",
            "obstacles=[{x_min=1.0,x_max=2.0,z_min=1.7,z_max=2.0}]",
            &["obstacles[0]", "wholly outside the fluid grid"],
        ),
        set(
            d,
            "obstacle with x_min above x_max",
            "obstacles=[{x_min=2.0,x_max=1.0,z_min=0.0,z_max=1.0}]",
            &["obstacles[0]", "x_min 2 < x_max 1"],
        ),
        set(
            d,
            "rockfill wholly outside the grid",
            "solid.polygon=[[10.0,0.0],[13.4,0.0],[11.9,1.0],[11.5,1.0]]",
            &["solid.polygon[0]", "outside the fluid grid"],
        ),
        set(
            d,
            "two sensors of one name",
            "sensors=[{name=\"s\",x=1.0},{name=\"s\",x=2.0}]",
            &["sensors[1].name", "also the name of sensors[0]"],
        ),
        set(
            d,
            "solid_dt that does not divide the run",
            "coupling.solid_dt=0.7",
            &["coupling.solid_dt", "does not divide", "429 steps"],
        ),
        set(
            d,
            "solid_dt longer than the run",
            "coupling.solid_dt=400",
            &["coupling.solid_dt", "longer than the run's span"],
        ),
        set(
            d,
            "solid_dt of 1e-300 s",
            "coupling.solid_dt=1e-300",
            &["coupling.solid_dt", "3.000e302 coupling steps", "1e8"],
        ),
        set(
            d,
            "3e8 coupling steps",
            "coupling.solid_dt=1e-6",
            &["coupling.solid_dt", "3.000e8 coupling steps"],
        ),
        set(
            d,
            "3e9 fluid steps",
            "coupling.ratio=1000000",
            &["coupling.ratio", "3.000e9 fluid steps", "1e9"],
        ),
        set(
            d,
            "end time off the coupling steps",
            "case.end_time=0.25",
            &["coupling.solid_dt", "does not divide", "0.25 s"],
        ),
        // Messages that name their cause.
        set(
            d,
            "a string for a number",
            "fluid.cfl=\"0.4\"",
            &["fluid.cfl", "a number in the case", "a string"],
        ),
        set(
            d,
            "a negative cell count",
            "grid.nx=-5",
            &["grid.nx", "-5 must be a whole number of cells"],
        ),
        set(
            d,
            "a number for a boolean",
            "steady.enabled=1",
            &["steady.enabled", "a boolean in the case"],
        ),
        set(
            d,
            "a table for an array",
            "solid.polygon={x=1}",
            &["solid.polygon", "an array in the case"],
        ),
    ]);
    let listen = |what: &str, ep: &str, names: &[&str]| {
        let out = d.join(format!("listen_{}", what.replace(' ', "_")));
        edge(
            what,
            &[
                "run",
                &p(&ode_case_path),
                "--quiet",
                "--out",
                &p(&out),
                "--listen",
                ep,
            ],
            2,
            names,
        )
        .absent(&out.join("summary.json"))
    };
    corpus.extend([
        listen(
            "--listen without a protocol",
            "foo",
            &["--listen `foo`", "PROTOCOL/ADDRESS"],
        ),
        listen(
            "--listen of an unknown protocol",
            "carrier-pigeon/a:1",
            &["--listen", "unknown protocol `carrier-pigeon`"],
        ),
        listen(
            "--listen with a port too large",
            "tcp/127.0.0.1:99999",
            &["--listen", "port from 0 to 65535"],
        ),
        listen(
            "--listen without a port",
            "tcp/127.0.0.1",
            &["--listen", "HOST:PORT"],
        ),
    ]);
    assert!(corpus.len() >= 55, "the corpus has {} inputs", corpus.len());
    run_all(&corpus);
    drop(lock);

    // What the refusals protected is still usable: the old run's folder is replaced with
    // --overwrite, its outputs removed first, and the user's own file kept.
    let stale = old.join("plots/stale_from_before.svg");
    std::fs::write(&stale, "<svg/>").unwrap();
    let o = run_orchestrator(&[
        "run",
        &p(&ode_case_path),
        "--quiet",
        "--out",
        &p(&old),
        "--overwrite",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        !stale.exists(),
        "--overwrite leaves an old plot beside the new ones"
    );
    assert!(
        user_file.is_file(),
        "--overwrite removed a file that is not the run's"
    );
    assert_eq!(summary(&old)["status"], "completed");
    // The export of the whole log writes frames and exits 0; the truncated one wrote some.
    let o = run_orchestrator(&["export", &p(&log), "--vtk", &p(&exported("whole"))]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let frames = |dir: &Path| {
        std::fs::read_dir(dir)
            .map(|r| {
                r.flatten()
                    .filter(|e| e.path().extension().is_some_and(|x| x == "vti"))
                    .count()
            })
            .unwrap_or(0)
    };
    let (whole, part) = (frames(&exported("whole")), frames(&exported("truncated")));
    assert!(
        part >= 1 && part <= whole,
        "the truncated log's frames: {part} of {whole}"
    );
}

/// Change one byte of the first component state inside the checkpoint's body and encode
/// the checkpoint again, valid CBOR with the digest it had: what an edit by hand gives.
fn edit_checkpoint_state(path: &Path) {
    use ciborium::Value;
    let bytes = std::fs::read(path).unwrap();
    let mut envelope: Value = ciborium::from_reader(bytes.as_slice()).unwrap();
    let Value::Map(fields) = &mut envelope else {
        panic!("the checkpoint is not a CBOR map")
    };
    let body = fields
        .iter_mut()
        .find(|(k, _)| k.as_text() == Some("body"))
        .map(|(_, v)| v)
        .expect("a body");
    let Value::Bytes(body_bytes) = body else {
        panic!("the body is not bytes")
    };
    let mut cp: Value = ciborium::from_reader(body_bytes.as_slice()).unwrap();
    let Value::Map(cp_fields) = &mut cp else {
        panic!("the checkpoint's body is not a map")
    };
    let states = cp_fields
        .iter_mut()
        .find(|(k, _)| k.as_text() == Some("states"))
        .map(|(_, v)| v)
        .expect("states");
    let Value::Map(states) = states else {
        panic!("states is not a map")
    };
    let Value::Bytes(state) = &mut states[0].1 else {
        panic!("a state is not bytes")
    };
    let last = state.len() - 1;
    state[last] ^= 0x40;
    let mut again = Vec::new();
    ciborium::into_writer(&cp, &mut again).unwrap();
    *body = Value::Bytes(again);
    let mut out = Vec::new();
    ciborium::into_writer(&envelope, &mut out).unwrap();
    std::fs::write(path, out).unwrap();
}

/// The process id of the child of `parent` started for `role` (its command line has
/// `--role ROLE`).
fn child_of(parent: u32, role: &str) -> Option<u32> {
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: the comm may hold spaces, so after the last ')'.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|s| s.parse::<u32>().ok());
        if ppid != Some(parent) {
            continue;
        }
        let cmdline = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
        let args: Vec<&[u8]> = cmdline.split(|b| *b == 0).collect();
        if args
            .windows(2)
            .any(|w| w[0] == b"--role" && w[1] == role.as_bytes())
        {
            return Some(pid);
        }
    }
    None
}

fn signal(pid: u32, sig: &str) {
    let s = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(pid.to_string())
        .status()
        .unwrap();
    assert!(s.success(), "kill -{sig} {pid}");
}

/// Lines of a file (0 when it is not there yet).
fn lines(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

/// A component stopped (SIGSTOP) in the middle of a run is reported within the call's
/// timeout plus one second: for the fluid and the solid of the ODE pair, and the mapper
/// of a real case. The orchestrator's exit is timed from the stop; the bound, timeout +
/// 1 s, includes the call already under way (started at most one step before the stop),
/// the shutdown of the others and the outputs.
#[test]
fn a_stopped_component_is_reported_within_the_timeout_and_a_second() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let timeout_s = 2.0;
    let timeouts = format!("step_timeout_s = {timeout_s:?}\ncall_timeout_s = {timeout_s:?}\n");
    // 20000 steps of the ODE pair: far longer than the test waits.
    let ode = ode_case(3, 20_000, 2, 0.1, &ode_cmd(), &ode_cmd(), "")
        .replace("step_timeout_s = 60.0\ncall_timeout_s = 60.0\n", &timeouts)
        + "\n[output]\ncheckpoint_every_s = 0.0\n";
    assert!(ode.contains("call_timeout_s = 2.0"));
    let ode_path = d.join("ode_long.toml");
    std::fs::write(&ode_path, ode).unwrap();
    let mut report = Vec::new();
    for role in ["fluid", "solid", "mapper"] {
        let out = d.join(format!("stop_{role}"));
        let mut args: Vec<String> = if role == "mapper" {
            vec![
                "run".into(),
                a2_1(),
                "--set".into(),
                format!("coupling.call_timeout_s={timeout_s:?}"),
                "--set".into(),
                format!("coupling.step_timeout_s={timeout_s:?}"),
                "--set".into(),
                "grid.nx=65".into(),
                "--set".into(),
                "grid.nz=16".into(),
                "--set".into(),
                "solid.target_triangles=300".into(),
                "--set".into(),
                "steady.enabled=false".into(),
                "--set".into(),
                "output.checkpoint_every_s=0".into(),
            ]
        } else {
            vec!["run".into(), p(&ode_path)]
        };
        args.extend(["--quiet".into(), "--out".into(), p(&out)]);
        let mut child = Command::new(orchestrator_bin())
            .args(&args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d.join(format!("{role}.err"))).unwrap())
            .spawn()
            .unwrap();
        // Wait for the loop: a few rows of the time series.
        let start = Instant::now();
        while lines(&out.join("timeseries.csv")) < 4 {
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "{role}: the run did not reach its loop"
            );
            assert!(child.try_wait().unwrap().is_none(), "{role}: the run ended");
            std::thread::sleep(Duration::from_millis(20));
        }
        let pid = child_of(child.id(), role).expect("the component's process");
        signal(pid, "STOP");
        let stopped = Instant::now();
        let bound = Duration::from_secs_f64(timeout_s + 1.0);
        let code = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s.code();
            }
            if stopped.elapsed() > Duration::from_secs(30) {
                let _ = child.kill();
                let _ = child.wait();
                signal(pid, "KILL");
                panic!("{role}: still running 30 s after its component stopped");
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let took = stopped.elapsed();
        // The stopped process is killed by the orchestrator, not left behind.
        let gone = Command::new("kill")
            .arg("-0")
            .arg(pid.to_string())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        if gone.success() {
            signal(pid, "KILL");
        }
        let s = summary(&out);
        let error = s["error"].as_str().unwrap_or("").to_string();
        report.push(format!(
            "| {role} | {:.2} s | {error} |",
            took.as_secs_f64()
        ));
        assert_eq!(code, Some(1), "{role}: exit status");
        assert_eq!(s["status"], "failed");
        assert_eq!(s["failed_role"], role, "{error}");
        assert!(
            error.contains("no reply") && error.contains(role),
            "{error}"
        );
        assert!(
            took <= bound,
            "{role}: reported {took:?} after it stopped, more than the timeout {timeout_s} s + 1 s"
        );
        assert!(
            !gone.success(),
            "{role}: the stopped process was left running"
        );
    }
    println!("| stopped role | exit after the stop | error |\n|---|---|---|");
    for r in report {
        println!("{r}");
    }
}

/// SIGTERM before the loop begins (the components starting: one that never comes up)
/// stops the orchestrator at once, with status 130, and its components with it.
#[test]
fn sigterm_while_the_components_start_stops_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let case = ode_case(
        3,
        4,
        2,
        0.1,
        &ode_cmd(),
        // A component that never comes up: `sh -c 'exec sleep 600'` with the arguments
        // appended as the script's own.
        &[
            "/bin/sh".to_string(),
            "-c".to_string(),
            "exec sleep 600".to_string(),
            "never".to_string(),
        ],
        "",
    )
    .replace("start_timeout_s = 30.0", "start_timeout_s = 600.0");
    let path = d.join("never_starts.toml");
    std::fs::write(&path, case).unwrap();
    let out = d.join("out");
    let mut child = Command::new(orchestrator_bin())
        .args(["run", &p(&path), "--quiet", "--out", &p(&out)])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(d.join("err")).unwrap())
        .spawn()
        .unwrap();
    // Until the components are started (both children exist).
    let start = Instant::now();
    while children_of(child.id()).len() < 2 {
        assert!(start.elapsed() < Duration::from_secs(30), "no components");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let started = children_of(child.id());
    signal(child.id(), "TERM");
    let termed = Instant::now();
    let code = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s.code();
        }
        if termed.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("SIGTERM while the components start: still running after 10 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let err = std::fs::read_to_string(d.join("err")).unwrap();
    assert_eq!(code, Some(130), "{err}");
    assert!(
        termed.elapsed() < Duration::from_secs(2),
        "{:?}",
        termed.elapsed()
    );
    assert!(err.contains("before the run's loop began"), "{err}");
    // The components, the one that never came up too, are not left behind.
    std::thread::sleep(Duration::from_millis(200));
    for pid in started {
        let alive = Command::new("kill")
            .arg("-0")
            .arg(pid.to_string())
            .stderr(Stdio::null())
            .status()
            .unwrap()
            .success();
        if alive {
            signal(pid, "KILL");
        }
        assert!(!alive, "the starting component {pid} was left running");
    }
}

/// The process ids of the children of `parent`.
fn children_of(parent: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let ppid = std::fs::read_to_string(e.path().join("stat"))
            .ok()
            .and_then(|stat| {
                stat.rsplit_once(')')
                    .and_then(|(_, rest)| rest.split_whitespace().nth(1))
                    .and_then(|s| s.parse::<u32>().ok())
            });
        if ppid == Some(parent) {
            out.push(pid);
        }
    }
    out
}

/// Two runs into one folder at once: the second is refused while the first is alive,
/// naming the first's process; the first goes on and its log reads whole.
#[test]
fn a_second_run_into_a_living_runs_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let case = ode_case(3, 20_000, 2, 0.1, &ode_cmd(), &ode_cmd(), "")
        + "\n[output]\ncheckpoint_every_s = 0.0\n";
    let path = d.join("long.toml");
    std::fs::write(&path, case).unwrap();
    let out = d.join("shared");
    let mut first = Command::new(orchestrator_bin())
        .args(["run", &p(&path), "--quiet", "--out", &p(&out)])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while lines(&out.join("timeseries.csv")) < 4 {
        assert!(start.elapsed() < Duration::from_secs(60), "no loop");
        std::thread::sleep(Duration::from_millis(20));
    }
    for overwrite in [false, true] {
        let mut args = vec![
            "run".to_string(),
            p(&path),
            "--quiet".into(),
            "--out".into(),
            p(&out),
        ];
        if overwrite {
            args.push("--overwrite".into());
        }
        let (code, text, took) = run_bounded(&args, false, REFUSAL_BOUND);
        assert_eq!(code, 2, "{text}");
        assert!(
            text.contains("another run is writing")
                && text.contains(&format!("by process {}", first.id())),
            "{text}"
        );
        assert!(took < REFUSAL_BOUND);
    }
    assert!(first.try_wait().unwrap().is_none(), "the first run stopped");
    signal(first.id(), "TERM");
    let status = first.wait().unwrap();
    assert_eq!(status.code(), Some(1), "an interrupted run exits 1");
    assert_eq!(summary(&out)["status"], "interrupted");
    let o = run_orchestrator(&["inspect", &p(&out.join("run.mcap")), "--json"]);
    let i: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(i["complete"], true, "{i}");
}
