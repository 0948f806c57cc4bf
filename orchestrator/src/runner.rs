//! One case file, run to its outputs: what `orchestrator run`, `table` and `study` share.

use crate::case::{self, Case, CaseError};
use crate::master;
use crate::summary::Summary;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// How to run, beside the case file itself.
#[derive(Clone)]
pub struct RunSettings {
    /// `--set KEY=VALUE` overrides, applied in order.
    pub overrides: Vec<String>,
    /// Extra zenoh listen endpoints.
    pub listen: Vec<String>,
    pub compression: Option<mcap::Compression>,
    /// No progress display and no start line.
    pub quiet: bool,
    /// Set by Ctrl-C; the run stops after the current coupling step.
    pub interrupted: Arc<AtomicBool>,
    /// Continue the run in the output folder from its checkpoint (`run --resume`).
    pub resume: bool,
    /// Replace a previous run's outputs in the output folder (`run --overwrite`); without
    /// it such a folder is refused ([`crate::run_dir`]).
    pub overwrite: bool,
}

impl RunSettings {
    pub fn new(interrupted: Arc<AtomicBool>) -> Self {
        RunSettings {
            overrides: Vec::new(),
            listen: Vec::new(),
            compression: Some(mcap::Compression::Zstd),
            quiet: false,
            interrupted,
            resume: false,
            overwrite: false,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RunFileError {
    #[error(transparent)]
    Case(#[from] CaseError),
    // `cause`, not `source`: a source would be printed a second time by the error chain.
    #[error("creating the output folder {path}: {cause}")]
    OutDir {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error(transparent)]
    RunDir(#[from] crate::run_dir::RunDirError),
    #[error("{0}")]
    Setup(String),
    #[error("writing the outputs into {path}: {message}")]
    Outputs { path: PathBuf, message: String },
    #[error(transparent)]
    Resume(#[from] crate::checkpoint::CheckpointError),
}

/// A run that reached its outputs (completed or failed: see `summary.status`).
pub struct Finished {
    pub case: Case,
    pub out_dir: PathBuf,
    pub summary: Summary,
}

/// `out/<case name>`, the default output folder of a case.
pub fn default_out_dir(case: &Case) -> PathBuf {
    PathBuf::from("out").join(&case.case.name)
}

/// Load `path` with the overrides, run it into `out` (default `out/<case name>`) and write
/// every output. An error means the case could not be run or its outputs not written; a run
/// that failed on the bus is an `Ok` with `summary.status == "failed"`.
pub fn run_case_file(
    path: &Path,
    out: Option<&Path>,
    settings: &RunSettings,
) -> Result<Finished, RunFileError> {
    let case = case::load(path, &settings.overrides)?;
    let out_dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| default_out_dir(&case));
    run_loaded_case(case, path, out_dir, settings)
}

/// [`run_case_file`] for a case already loaded from `path` (its folder resolves relative
/// component commands).
pub fn run_loaded_case(
    case: Case,
    path: &Path,
    out_dir: PathBuf,
    settings: &RunSettings,
) -> Result<Finished, RunFileError> {
    crate::session::check_listen(&settings.listen).map_err(RunFileError::Setup)?;
    std::fs::create_dir_all(&out_dir).map_err(|cause| RunFileError::OutDir {
        path: out_dir.clone(),
        cause,
    })?;
    // Held until the outputs are written; the kernel releases it if this process dies.
    let _lock = crate::run_dir::lock(&out_dir)?;
    if !settings.resume {
        crate::run_dir::claim(&out_dir, settings.overwrite)?;
    }
    let resume = if settings.resume {
        Some(Box::new(crate::checkpoint::Checkpoint::load_matching(
            &out_dir, &case,
        )?))
    } else {
        None
    };
    let opts = master::RunOptions {
        out_dir: out_dir.clone(),
        case_dir: master::case_dir(path),
        listen: settings.listen.clone(),
        compression: settings.compression,
        progress: !settings.quiet,
        interrupted: settings.interrupted.clone(),
        case_path: path.to_path_buf(),
        overrides: settings.overrides.clone(),
        resume,
    };
    if !settings.quiet {
        eprintln!(
            "case {} ({}): t = {} .. {} s, outputs in {}",
            case.case.name,
            path.display(),
            case.case.start_time,
            case.case.end_time,
            out_dir.display()
        );
    }
    let summary = master::run_case(&case, &opts);
    crate::outputs::write_all(&summary, &out_dir).map_err(|message| RunFileError::Outputs {
        path: out_dir.clone(),
        message,
    })?;
    Ok(Finished {
        case,
        out_dir,
        summary,
    })
}
