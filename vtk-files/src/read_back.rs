//! The tests' check of a file by readers written elsewhere: `tests/read_vtk.py` (Kitware's
//! VTK for `.vti` and `.pvd`, meshio for `.vtu`), run with the Python of the workspace's
//! `.venv` (made by `./run-tests`) or `$DAM_PYTHON`.

use std::path::{Path, PathBuf};
use std::process::Command;

/// One data set as the reader saw it.
#[derive(Debug, serde::Deserialize)]
pub struct ReadBack {
    pub file: String,
    pub points: usize,
    pub cells: usize,
    /// The points' x, y, z minimum, then maximum \[m\].
    pub bounds: [f64; 6],
    /// The asked field's values, flattened (None: the file has no such field).
    pub field: Option<Vec<f64>>,
    /// A collection's entry: its time step \[s\].
    pub timestep: Option<f64>,
    /// meshio's cell types (`triangle`, `tetra`).
    pub cell_types: Option<Vec<String>>,
}

fn python() -> Result<PathBuf, String> {
    if let Ok(p) = std::env::var("DAM_PYTHON") {
        return Ok(PathBuf::from(p));
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    if venv.is_file() {
        Ok(venv)
    } else {
        Err(format!(
            "{}: no Python with the test packages: run ./run-tests (it makes .venv) or set DAM_PYTHON",
            venv.display()
        ))
    }
}

/// Read `files` (a collection gives one entry for each of its data sets) and the values of
/// `field` in each.
pub fn read_back(field: &str, files: &[PathBuf]) -> Result<Vec<ReadBack>, String> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_vtk.py");
    let out = Command::new(python()?)
        .arg(&script)
        .arg(field)
        .args(files)
        .output()
        .map_err(|e| format!("{}: {e}", script.display()))?;
    if !out.status.success() {
        return Err(format!(
            "{}: {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).map_err(|e| format!("{l}: {e}")))
        .collect()
}
