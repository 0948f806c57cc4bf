//! The optional `inflow` role (README "Substituting a component"): the upstream discharge
//! from a component of the user's instead of the case's hydrograph, here an FMU nobody here
//! wrote (the Modelica Association's Reference FMU Dahlquist, fmu/tests/data).
//!
//! Tolerances: none for the series (the orchestrator hands on the FMU's f64 as it is, and the
//! time series writes it in the shortest text that reads back to the same f64); 1e-9
//! relative for the fluid's inflow volume: the time series prints it with 10 significant
//! digits (5e-10 relative), and the sum of sub-step fluxes (q / dz) dz dt it is adds some
//! 1e-16 per sub-step.

use std::path::{Path, PathBuf};
use std::process::Command;

fn orchestrator() -> Command {
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
}

fn a1_without_its_hydrograph() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/a1.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let kept: Vec<&str> = text
        .lines()
        .filter(|l| !l.starts_with("hydrograph"))
        .collect();
    assert!(
        kept.len() + 1 == text.lines().count(),
        "a1.toml has one hydrograph line"
    );
    kept.join("\n")
}

fn dahlquist() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fmu/tests/data/reference-fmus/Dahlquist.fmu")
}

/// Case A1 with its discharge from Dahlquist (x' = -k x, forward Euler with the FMU's fixed
/// step of 0.1 s, the coupling step): x starts at A1's 0.02546 m3/s and recedes at k =
/// 0.5 /s. The inflow series is the FMU's output at each coupling time, bit for bit (the
/// Euler recurrence), and the fluid took it: the water it let in over each coupling step is
/// Q at the step's start times dt / W (zero-order hold, 2D per metre of the 2.46 m width).
#[test]
fn a1_with_its_discharge_from_a_reference_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = dahlquist();
    let case = dir.path().join("a1_inflow.toml");
    let text = format!(
        "{}\n[components.inflow]\nfmu = {:?}\nvariables = {{ discharge = \"x\" }}\n\n\
         [inflow]\nx = 0.02546\nk = 0.5\n",
        a1_without_its_hydrograph(),
        fmu.display().to_string()
    );
    std::fs::write(&case, text).unwrap();
    let out = dir.path().join("out");
    let done = orchestrator()
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .args(["--set", "case.end_time=2.0", "--quiet"])
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    let (t_col, q_col, v_col) = (
        col("time_s"),
        col("inflow_discharge_m3_s"),
        col("inflow_m3"),
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 21, "the initial row and 20 coupling steps");
    let (k, h, width) = (0.5f64, 0.1f64, 2.46f64);
    let mut x = 0.02546f64;
    let mut volume = 0.0f64;
    let mut last_q = f64::NAN;
    for (n, r) in rows.iter().enumerate() {
        let t: f64 = r[t_col].parse().unwrap();
        assert!((t - n as f64 * h).abs() < 1e-9, "row {n} at t = {t}");
        let q: f64 = r[q_col].parse().unwrap();
        assert_eq!(q.to_bits(), x.to_bits(), "Q at t = {t}: {q} against {x}");
        last_q = q;
        let v: f64 = r[v_col].parse().unwrap();
        assert!(
            (v - volume).abs() <= 1e-9 * volume.max(1e-300) || (n == 0 && v == 0.0),
            "inflow volume at t = {t}: {v} against {volume}"
        );
        volume += x * h / width;
        x += h * (-k * x);
    }
    // The discharge receded: 0.95^20 of its start at 2 s.
    let left = last_q / 0.02546;
    assert!((left - 0.95f64.powi(20)).abs() < 1e-12, "{left}");
    // The inflow's process says whose it was.
    let log = std::fs::read_to_string(out.join("logs/inflow.log")).unwrap();
    assert!(log.contains("Dahlquist.fmu"), "{log}");
}

/// A case with an inflow component and a hydrograph, or an `[inflow]` section with no
/// component for it, is refused before anything starts, naming the key.
#[test]
fn an_inflow_with_a_hydrograph_or_without_a_component_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let a1 =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/a1.toml"))
            .unwrap();
    let fmu = format!("{:?}", dahlquist().display().to_string());
    for (text, key) in [
        (
            format!("{a1}\n[components.inflow]\nfmu = {fmu}\n"),
            "fluid.hydrograph",
        ),
        (
            format!("{}\n[inflow]\nk = 0.5\n", a1_without_its_hydrograph()),
            "inflow",
        ),
        (
            format!("{}\n[components.inflow]\n", a1_without_its_hydrograph()),
            "components.inflow",
        ),
    ] {
        let path = dir.path().join("bad.toml");
        std::fs::write(&path, text).unwrap();
        let done = orchestrator()
            .arg("run")
            .arg(&path)
            .arg("--out")
            .arg(dir.path().join("out"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&done.stderr);
        assert!(
            !done.status.success() && err.contains(&format!("`{key}`")),
            "{key}: {err}"
        );
    }
}
