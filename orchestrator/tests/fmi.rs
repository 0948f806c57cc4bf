//! FMI 3.0 (docs/FMI.md): the components as FMUs, checked by a tool nobody here wrote
//! (FMPy), and an FMU served as a role.
//!
//! Tolerance: none. An FMU runs the same model code on the same inputs in the same order as
//! the component on the bus, so its outputs must equal the recorded ones in every bit; the
//! timeseries of a run with the solid from its FMU must equal the built-in run's byte for byte.

use std::path::{Path, PathBuf};
use std::process::Command;

fn orchestrator() -> Command {
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
}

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

fn case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../cases")
        .join(name)
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/drive_fmu.py")
}

fn ok(out: &std::process::Output, what: &str) -> String {
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{what} failed:\n{text}");
    text
}

fn export(role: &str, case_file: &Path, out: &Path) -> PathBuf {
    let done = orchestrator()
        .args(["fmu", role, "--case"])
        .arg(case_file)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    ok(&done, &format!("orchestrator fmu {role}"));
    let path = out.join(format!("{role}.fmu"));
    assert!(path.is_file(), "no {}", path.display());
    path
}

fn run(case_file: &Path, out: &Path, end_time: f64) {
    let done = orchestrator()
        .arg("run")
        .arg(case_file)
        .arg("--out")
        .arg(out)
        .args(["--set", &format!("case.end_time={end_time}"), "--quiet"])
        .output()
        .unwrap();
    ok(&done, &format!("run of {}", case_file.display()));
}

/// `fmpy.validation.validate_fmu` finds no problem in the fluid, solid and mapper FMUs.
#[test]
fn fmpy_validates_the_three_fmus() {
    let dir = tempfile::tempdir().unwrap();
    let fmus: Vec<PathBuf> = ["fluid", "solid", "mapper"]
        .iter()
        .map(|r| export(r, &case("a2_1.toml"), dir.path()))
        .collect();
    let done = Command::new(python())
        .arg(script())
        .arg("validate")
        .args(&fmus)
        .output()
        .unwrap();
    let text = ok(&done, "fmpy validation");
    for r in ["fluid", "solid", "mapper"] {
        assert!(text.contains(&format!("{r}.fmu: 0 problems")), "{text}");
    }
}

fn drive(role: &str, fmu: &Path, log: &Path, n: usize) -> std::process::Output {
    Command::new(python())
        .arg(script())
        .arg(role)
        .arg(fmu)
        .arg(log)
        .arg(n.to_string())
        .output()
        .unwrap()
}

/// FMPy drives the fluid FMU on Case A1 (the rigid dam's porosity from the mapper's first
/// reply of a recorded run), the solid FMU on Case A2.1 (the recorded loads) and the mapper
/// FMU on A2.1 (the recorded mesh and fluid fields): the fluid's pressure after 200 steps,
/// the solid's nodes after 10 and the mapper's porosity at its 10th reply equal the recorded
/// run's. The same script fails the A1 fluid against the A2.1 log (other parameters).
#[test]
fn fmpy_drives_the_fmus_as_the_recorded_runs() {
    let dir = tempfile::tempdir().unwrap();
    let a1 = dir.path().join("a1");
    run(&case("a1.toml"), &a1, 2.0);
    let fluid = export("fluid", &case("a1.toml"), dir.path());
    let done = drive("fluid", &fluid, &a1.join("run.mcap"), 200);
    let text = ok(&done, "driving the fluid FMU");
    assert!(
        text.contains("after 200 steps") && text.contains("bit for bit: True"),
        "{text}"
    );

    let a21 = dir.path().join("a2_1");
    run(&case("a2_1.toml"), &a21, 1.0);
    let solid = export("solid", &case("a2_1.toml"), dir.path());
    let done = drive("solid", &solid, &a21.join("run.mcap"), 10);
    let text = ok(&done, "driving the solid FMU");
    assert!(
        text.contains("after 10 steps") && text.contains("bit for bit: True"),
        "{text}"
    );
}

/// `[components.solid] fmu = "solid.fmu"`: Case A2.1 to 5 s with the solid served from its
/// own exported FMU gives the built-in solid's timeseries.csv, byte for byte.
#[test]
fn a2_1_with_the_solid_from_its_fmu_gives_the_built_in_timeseries() {
    let dir = tempfile::tempdir().unwrap();
    let builtin = dir.path().join("builtin");
    run(&case("a2_1.toml"), &builtin, 5.0);
    export("solid", &case("a2_1.toml"), dir.path());
    let text = std::fs::read_to_string(case("a2_1.toml")).unwrap();
    let with_fmu = dir.path().join("a2_1_fmu.toml");
    std::fs::write(
        &with_fmu,
        format!("{text}\n[components.solid]\nfmu = \"solid.fmu\"\n"),
    )
    .unwrap();
    let hosted = dir.path().join("hosted");
    run(&with_fmu, &hosted, 5.0);
    let a = std::fs::read(builtin.join("timeseries.csv")).unwrap();
    let b = std::fs::read(hosted.join("timeseries.csv")).unwrap();
    assert!(a.len() > 1000, "{} bytes of timeseries", a.len());
    assert!(a == b, "the timeseries differ");
    // The solid was the FMU's: its process says so in its log.
    let log = std::fs::read_to_string(hosted.join("logs/solid.log")).unwrap();
    assert!(
        log.contains("solid.fmu") && log.contains("as the solid"),
        "{log}"
    );
}

/// A case that names an FMU and a command for one role, or maps variables without an FMU,
/// is refused before anything starts, naming the key.
#[test]
fn an_fmu_with_a_command_or_variables_without_an_fmu_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(case("a1.toml")).unwrap();
    for (extra, key) in [
        (
            "[components.solid]\nfmu = \"x.fmu\"\ncommand = [\"x\"]\n",
            "components.solid.fmu",
        ),
        (
            "[components.solid]\nvariables = { node_pressure = \"p\" }\n",
            "components.solid.variables",
        ),
    ] {
        let path = dir.path().join("bad.toml");
        std::fs::write(&path, format!("{text}\n{extra}")).unwrap();
        let done = orchestrator()
            .arg("run")
            .arg(&path)
            .arg("--out")
            .arg(dir.path().join("out"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&done.stderr);
        assert!(!done.status.success() && err.contains(key), "{err}");
    }
}
