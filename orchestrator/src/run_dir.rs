//! A run owns its output folder: an advisory lock (`run.lock`, held while the run lives and
//! released by the kernel when the process ends, however it ends) refuses a second run in
//! the same folder, and a folder that holds a previous run's outputs is refused unless the
//! user asks for them to be replaced (`run --overwrite`), which removes them first.

use std::fs::File;
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file in the output folder. It stays after the run (an empty lock is harmless);
/// what counts is the lock on it, which only a living process holds.
pub const LOCK_FILE: &str = "run.lock";

/// Everything a run writes into its folder (files and folders), what `--overwrite`
/// removes and what the check for a previous run looks for.
pub const OUTPUTS: [&str; 8] = [
    "run.mcap",
    "run.mcap.interrupted",
    "summary.json",
    "timeseries.csv",
    "plots",
    "vtk",
    "logs",
    crate::checkpoint::DIR_NAME,
];

#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("the output folder {path} holds a previous run's outputs ({found}): give --overwrite to replace them, or another --out")]
    Occupied { path: PathBuf, found: String },
    #[error("another run is writing into {path} (its lock {lock} is held{holder}); wait for it to end, or give another --out")]
    Locked {
        path: PathBuf,
        lock: PathBuf,
        holder: String,
    },
    #[error("cannot lock the output folder {path}: {cause}")]
    Lock {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("cannot remove the previous output {path}: {cause}")]
    Remove {
        path: PathBuf,
        cause: std::io::Error,
    },
}

/// The lock of an output folder, held until dropped (or the process ends).
#[derive(Debug)]
pub struct RunDirLock {
    _file: File,
}

/// Take the folder's lock, or say which process holds it.
pub fn lock(dir: &Path) -> Result<RunDirLock, RunDirError> {
    let path = dir.join(LOCK_FILE);
    let err = |cause| RunDirError::Lock {
        path: dir.to_path_buf(),
        cause,
    };
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(err)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let mut text = String::new();
            let _ = (&mut file).take(64).read_to_string(&mut text);
            let holder = match text.trim().parse::<u32>() {
                Ok(pid) => format!(" by process {pid}"),
                Err(_) => String::new(),
            };
            return Err(RunDirError::Locked {
                path: dir.to_path_buf(),
                lock: path,
                holder,
            });
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(err(e)),
    }
    // The holder's pid, for the message of a run refused beside it.
    let _ = file.set_len(0);
    let _ = file.rewind();
    let _ = writeln!(file, "{}", std::process::id());
    Ok(RunDirLock { _file: file })
}

/// The outputs of a previous run in `dir`, by name.
pub fn previous_outputs(dir: &Path) -> Vec<&'static str> {
    OUTPUTS
        .iter()
        .copied()
        .filter(|name| std::fs::symlink_metadata(dir.join(name)).is_ok())
        .collect()
}

/// Refuse a folder with a previous run's outputs, or (`overwrite`) remove them.
pub fn claim(dir: &Path, overwrite: bool) -> Result<(), RunDirError> {
    let found = previous_outputs(dir);
    if found.is_empty() {
        return Ok(());
    }
    if !overwrite {
        return Err(RunDirError::Occupied {
            path: dir.to_path_buf(),
            found: found.join(", "),
        });
    }
    for name in found {
        let path = dir.join(name);
        // A symlink is removed, never followed.
        let is_dir = std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_dir());
        let removed = if is_dir {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.map_err(|cause| RunDirError::Remove { path, cause })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_while_the_first_is_held() {
        let dir = tempfile::tempdir().unwrap();
        let first = lock(dir.path()).unwrap();
        let e = lock(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("another run") && e.contains(&std::process::id().to_string()),
            "{e}"
        );
        drop(first);
        lock(dir.path()).unwrap();
    }

    #[test]
    fn previous_outputs_are_refused_or_removed() {
        let dir = tempfile::tempdir().unwrap();
        claim(dir.path(), false).unwrap();
        std::fs::write(dir.path().join("summary.json"), "{}").unwrap();
        std::fs::create_dir(dir.path().join("plots")).unwrap();
        std::fs::write(dir.path().join("notes.txt"), "mine").unwrap();
        let e = claim(dir.path(), false).unwrap_err().to_string();
        assert!(
            e.contains("summary.json, plots") && e.contains("--overwrite"),
            "{e}"
        );
        claim(dir.path(), true).unwrap();
        assert!(previous_outputs(dir.path()).is_empty());
        // Not an output of a run: left alone.
        assert!(dir.path().join("notes.txt").is_file());
    }
}
