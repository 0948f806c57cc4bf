//! Checkpoints of a run, and resuming a run from its last one.
//!
//! Every `[output] checkpoint_every_s` of simulated time, at the end of a coupling step,
//! the master asks every component for its state (`get_state`, recorded like any call),
//! writes a marker (`/run/checkpoint`) into the log, waits until the log is on disk, then
//! writes `checkpoint/checkpoint.cbor` in the output folder: the states, the master's own
//! (the loop's position, the time series so far, which the steady criterion's window is
//! read from, the values it holds for the next calls and frames, the calls' sequence
//! numbers), and what identifies the run (the case as loaded, the builds). The file is
//! written whole to a temporary name, synced, and renamed over the last one, so a crash
//! leaves the last checkpoint or the new one, never a part.
//!
//! `orchestrator run --resume DIR` starts fresh components, brings each to the checkpoint
//! (instantiate, enter and exit initialisation, `set_state`: recorded on the channels
//! `/ROLE/restore/call` and `/ROLE/restore/reply`), cuts the log back to the checkpoint's
//! marker (what came after it is done again) and continues the loop. The calls and replies
//! of the loop then follow in `/ROLE/call` and `/ROLE/reply` as they would have in the run
//! that was not interrupted, with the same sequence numbers: `replay` reads them through,
//! one component all along. `timeseries.csv` is written again from the checkpoint's rows.

use crate::case::Case;
use crate::report::Row;
use schemas::{ComponentInfo, Value};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Folder of the checkpoint inside the output folder.
pub const DIR_NAME: &str = "checkpoint";
pub const FILE_NAME: &str = "checkpoint.cbor";
/// Version of the checkpoint file's layout: 2, the checkpoint's CBOR inside an envelope
/// with its SHA-256 digest (`Envelope`).
pub const FORMAT_VERSION: u32 = 2;
pub use crate::recorder::MARKER_TOPIC;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("no checkpoint in {0} (a run writes one every [output] checkpoint_every_s of simulated time, and removes it when it completes)")]
    Missing(PathBuf),
    #[error("cannot read the checkpoint {path}: {message}")]
    Read { path: PathBuf, message: String },
    #[error("the checkpoint {path} is damaged: its content's SHA-256 is {actual}, not the {recorded} written with it (changed or corrupted after it was written); nothing was restored from it")]
    Damaged {
        path: PathBuf,
        recorded: String,
        actual: String,
    },
    #[error("cannot write the checkpoint {path}: {cause}")]
    Write {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("the checkpoint {path} is of another case: {difference}")]
    OtherCase { path: PathBuf, difference: String },
    #[error("the checkpoint {path} was written by another build of {what}; resume it with the build that wrote it")]
    OtherBuild { path: PathBuf, what: String },
}

/// The checkpoint file: the checkpoint's CBOR bytes and their SHA-256, checked before
/// anything is read from them.
#[derive(Debug, Serialize, Deserialize)]
struct Envelope {
    format: u32,
    /// SHA-256 of `body`, hexadecimal.
    sha256: String,
    body: serde_bytes::ByteBuf,
}

/// SHA-256 of `bytes`, hexadecimal.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// What a checkpoint holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: u32,
    /// The orchestrator's version and a hash of its executable.
    pub build: Build,
    /// The case as loaded (overrides applied), as JSON: a resumed run must run the same.
    pub case: String,
    /// The case file and the overrides it was loaded with (`run --resume DIR` without a
    /// case file loads them again).
    pub case_path: PathBuf,
    pub overrides: Vec<String>,
    /// Each role's component as it described itself, with a hash of its executable when
    /// the orchestrator started it from a file.
    pub components: BTreeMap<String, ComponentIdentity>,
    /// 1 for the run's first checkpoint, then 2, ...; the log's marker carries it.
    pub number: u64,
    /// Simulated time of the checkpoint: the end of a coupling step \[s\].
    pub sim_time: f64,
    /// The coupling step the loop continues with (0 is the first).
    pub next_step: u64,
    /// Wall time of the run up to the checkpoint \[s\] (the resumed run adds its own).
    pub wall_time_s: f64,
    /// Each role's `get_state` bytes.
    pub states: BTreeMap<String, serde_bytes::ByteBuf>,
    /// Each role's last call sequence number.
    pub sequence: BTreeMap<String, u64>,
    pub master: MasterState,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Build {
    pub version: String,
    /// FNV-1a 64 of the orchestrator's executable, hexadecimal.
    pub executable_hash: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComponentIdentity {
    pub name: String,
    pub version: String,
    /// FNV-1a 64 of the component's executable, when it was started from a file.
    pub executable_hash: Option<String>,
}

/// The master's own state at a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MasterState {
    pub rows: Vec<Row>,
    pub fluid_steps: u64,
    pub fluid_substeps: u64,
    pub solid_steps: u64,
    /// The solid's counts of `summary.json` (absent from a checkpoint of an earlier build:
    /// zero).
    #[serde(default)]
    pub solid_fallbacks: u64,
    #[serde(default)]
    pub solid_halved_steps: u64,
    #[serde(default)]
    pub solid_substeps: u64,
    #[serde(default)]
    pub solid_answers: BTreeMap<String, u64>,
    pub next_frame_time: f64,
    pub last_row_was_frame: bool,
    /// The Foxglove frame variables the loop moved last (`role.variable` -> value, output?).
    pub frame_cache: BTreeMap<String, (Value, bool)>,
    /// Values fetched ahead for the next calls, by role and variable.
    pub prefetched: BTreeMap<String, BTreeMap<String, Value>>,
    pub next_checkpoint_time: f64,
    /// The meshes (index fields) last set on each role, by `role.variable`: not set again
    /// while unchanged (absent from a checkpoint of an earlier build: none).
    #[serde(default)]
    pub meshes_sent: BTreeMap<String, Value>,
    /// The meshes (index fields) last received from each role, by `role.variable`: not
    /// asked for again while the role's fields keep their mesh version (absent from a
    /// checkpoint of an earlier build: none).
    #[serde(default)]
    pub meshes_received: BTreeMap<String, Value>,
}

/// FNV-1a 64 of a byte stream: a stable fingerprint (not a defence against forgery).
pub fn fnv1a64(mut reader: impl std::io::Read) -> std::io::Result<String> {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = reader.read(&mut buf)?;
        if n == 0 {
            break;
        }
        for b in &buf[..n] {
            hash ^= u64::from(*b);
            hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    Ok(format!("{hash:016x}"))
}

/// The hash of a file, None when it cannot be read.
pub fn file_hash(path: &Path) -> Option<String> {
    std::fs::File::open(path)
        .ok()
        .and_then(|f| fnv1a64(std::io::BufReader::new(f)).ok())
}

/// This orchestrator's build, computed once.
pub fn this_build() -> Build {
    static BUILD: std::sync::OnceLock<Build> = std::sync::OnceLock::new();
    BUILD
        .get_or_init(|| Build {
            version: env!("CARGO_PKG_VERSION").to_string(),
            executable_hash: std::env::current_exe()
                .ok()
                .and_then(|p| file_hash(&p))
                .unwrap_or_else(|| "unknown".into()),
        })
        .clone()
}

/// The identity of a role's component: its description and, started from a file, the
/// file's hash.
pub fn identity(info: &ComponentInfo, command: Option<&[String]>) -> ComponentIdentity {
    let executable_hash = command
        .and_then(|c| c.first())
        .map(Path::new)
        .filter(|p| p.is_file())
        .and_then(file_hash);
    ComponentIdentity {
        name: info.name.clone(),
        version: info.version.clone(),
        executable_hash,
    }
}

/// The case as a checkpoint keeps it.
pub fn case_text(case: &Case) -> String {
    serde_json::to_string(case).unwrap_or_default()
}

/// The first key at which two JSON documents differ, with both values.
fn first_difference(a: &serde_json::Value, b: &serde_json::Value, at: &str) -> Option<String> {
    use serde_json::Value as J;
    match (a, b) {
        (J::Object(x), J::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| {
                let key = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => first_difference(p, q, &key),
                    (p, q) => Some(format!(
                        "`{key}` is {} in the checkpoint and {} now",
                        p.map_or("absent".into(), |v| v.to_string()),
                        q.map_or("absent".into(), |v| v.to_string())
                    )),
                }
            })
        }
        _ if a == b => None,
        _ => Some(format!(
            "`{}` is {a} in the checkpoint and {b} now",
            if at.is_empty() { "the case" } else { at }
        )),
    }
}

pub fn path_in(out_dir: &Path) -> PathBuf {
    out_dir.join(DIR_NAME).join(FILE_NAME)
}

impl Checkpoint {
    /// The checkpoint in `out_dir`, refused unless it is of this build and of `case`.
    pub fn load_matching(out_dir: &Path, case: &Case) -> Result<Checkpoint, CheckpointError> {
        let cp = Checkpoint::load(out_dir)?;
        let path = path_in(out_dir);
        let build = this_build();
        if cp.build != build {
            return Err(CheckpointError::OtherBuild {
                path,
                what: format!(
                    "the orchestrator (version {}, executable {}; this one {}, {})",
                    cp.build.version,
                    cp.build.executable_hash,
                    build.version,
                    build.executable_hash
                ),
            });
        }
        let now = case_text(case);
        if cp.case != now {
            let parse = |s: &str| serde_json::from_str::<serde_json::Value>(s).ok();
            let difference = match (parse(&cp.case), parse(&now)) {
                (Some(a), Some(b)) => first_difference(&a, &b, ""),
                _ => None,
            }
            .unwrap_or_else(|| "the case differs".into());
            return Err(CheckpointError::OtherCase { path, difference });
        }
        Ok(cp)
    }

    /// The checkpoint in `out_dir`, whatever it is of; refused when its digest does not
    /// match its content.
    pub fn load(out_dir: &Path) -> Result<Checkpoint, CheckpointError> {
        let path = path_in(out_dir);
        let read_err = |message: String| CheckpointError::Read {
            path: path.clone(),
            message,
        };
        let bytes =
            match crate::bounded::read(&path, crate::bounded::CHECKPOINT_LIMIT, "checkpoint") {
                Ok(b) => b,
                Err(crate::bounded::BoundedError::Io { cause, .. })
                    if cause.kind() == std::io::ErrorKind::NotFound =>
                {
                    return Err(CheckpointError::Missing(out_dir.to_path_buf()))
                }
                Err(crate::bounded::BoundedError::Io { cause, .. }) => {
                    return Err(read_err(cause.to_string()))
                }
                Err(e) => return Err(read_err(e.to_string())),
            };
        let envelope: Envelope = match ciborium::from_reader(bytes.as_slice()) {
            Ok(e) => e,
            Err(e) => {
                // A checkpoint of the first format had no envelope (and no digest).
                let old = ciborium::from_reader::<Checkpoint, _>(bytes.as_slice()).ok();
                return Err(read_err(match old {
                    Some(cp) => format!(
                        "format version {} without a digest (this program reads {FORMAT_VERSION})",
                        cp.format
                    ),
                    None => format!("not a checkpoint of this format: {e}"),
                }));
            }
        };
        if envelope.format != FORMAT_VERSION {
            return Err(read_err(format!(
                "format version {} (this program reads {FORMAT_VERSION})",
                envelope.format
            )));
        }
        let actual = sha256_hex(&envelope.body);
        if actual != envelope.sha256 {
            return Err(CheckpointError::Damaged {
                path,
                recorded: envelope.sha256,
                actual,
            });
        }
        let cp: Checkpoint = ciborium::from_reader(envelope.body.as_slice())
            .map_err(|e| read_err(format!("not a checkpoint of this format: {e}")))?;
        if cp.format != FORMAT_VERSION {
            return Err(read_err(format!(
                "format version {} (this program reads {FORMAT_VERSION})",
                cp.format
            )));
        }
        Ok(cp)
    }

    /// Check the components of a resumed run against those that wrote the checkpoint.
    pub fn check_components(
        &self,
        now: &BTreeMap<String, ComponentIdentity>,
        out_dir: &Path,
    ) -> Result<(), CheckpointError> {
        for (role, was) in &self.components {
            match now.get(role) {
                Some(is) if is == was => {}
                Some(is) => {
                    return Err(CheckpointError::OtherBuild {
                        path: path_in(out_dir),
                        what: format!(
                            "the `{role}` component ({} {}{}; now {} {}{})",
                            was.name,
                            was.version,
                            was.executable_hash
                                .as_ref()
                                .map(|h| format!(", executable {h}"))
                                .unwrap_or_default(),
                            is.name,
                            is.version,
                            is.executable_hash
                                .as_ref()
                                .map(|h| format!(", executable {h}"))
                                .unwrap_or_default(),
                        ),
                    })
                }
                None => {
                    return Err(CheckpointError::OtherCase {
                        path: path_in(out_dir),
                        difference: format!("the run has no `{role}` component now"),
                    })
                }
            }
        }
        Ok(())
    }

    /// Write the checkpoint into `out_dir` atomically: a temporary file, synced, renamed
    /// over the last checkpoint, and the folder synced. Returns the bytes written.
    pub fn write(&self, out_dir: &Path) -> Result<u64, CheckpointError> {
        let dir = out_dir.join(DIR_NAME);
        let path = dir.join(FILE_NAME);
        let err = |cause| CheckpointError::Write {
            path: path.clone(),
            cause,
        };
        std::fs::create_dir_all(&dir).map_err(err)?;
        let mut body = Vec::new();
        ciborium::into_writer(self, &mut body)
            .map_err(|e| err(std::io::Error::other(e.to_string())))?;
        let envelope = Envelope {
            format: FORMAT_VERSION,
            sha256: sha256_hex(&body),
            body: serde_bytes::ByteBuf::from(body),
        };
        let mut bytes = Vec::new();
        ciborium::into_writer(&envelope, &mut bytes)
            .map_err(|e| err(std::io::Error::other(e.to_string())))?;
        let tmp = dir.join(format!("{FILE_NAME}.tmp"));
        {
            let mut f = std::fs::File::create(&tmp).map_err(err)?;
            f.write_all(&bytes).map_err(err)?;
            f.sync_all().map_err(err)?;
        }
        std::fs::rename(&tmp, &path).map_err(err)?;
        // The rename is durable once the folder is.
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(bytes.len() as u64)
    }

    /// The log's marker of this checkpoint.
    pub fn marker(&self) -> serde_json::Value {
        serde_json::json!({
            "checkpoint": self.number,
            "sim_time_s": self.sim_time,
            "next_step": self.next_step,
        })
    }
}

/// The marker's schema (JSON Schema) on [`MARKER_TOPIC`].
pub const MARKER_SCHEMA: &str = r#"{"title":"dam.Checkpoint","description":"a checkpoint of the run was taken here: its number, simulated time [s] and the coupling step the loop continues with","type":"object","properties":{"checkpoint":{"type":"integer"},"sim_time_s":{"type":"number"},"next_step":{"type":"integer"}}}"#;

/// The log of a run resumed from `cp`: the interrupted log (`run.mcap`, renamed
/// `run.mcap.interrupted` while it is copied) up to the checkpoint's marker, in a new
/// `run.mcap` that the run continues.
pub fn continue_log(
    log_path: &Path,
    compression: Option<mcap::Compression>,
    cp: &Checkpoint,
) -> Result<crate::recorder::Recorder, crate::recorder::RecordError> {
    use crate::recorder::{RecordError, Recorder};
    let interrupted = log_path.with_extension("mcap.interrupted");
    // Left by a resume that stopped while copying: the log to copy from is that one.
    if !interrupted.exists() {
        std::fs::rename(log_path, &interrupted).map_err(|e| RecordError::Continue {
            path: log_path.display().to_string(),
            message: format!("cannot set it aside: {e}"),
        })?;
    }
    let recorder = Recorder::continue_from(log_path, &interrupted, compression, cp.number)?;
    let _ = std::fs::remove_file(&interrupted);
    Ok(recorder)
}

/// The log's channel that says what a checkpoint cost, after it is written.
pub const SAVED_TOPIC: &str = "/run/checkpoint_saved";
pub const SAVED_SCHEMA: &str = r#"{"title":"dam.CheckpointSaved","description":"a checkpoint written: its number, its size [bytes] and the wall time it took, from the first get_state to the file renamed [s]","type":"object","properties":{"checkpoint":{"type":"integer"},"bytes":{"type":"integer"},"seconds":{"type":"number"}}}"#;

/// Remove the checkpoint of a run that completed: there is nothing left to resume.
pub fn remove(out_dir: &Path) {
    let _ = std::fs::remove_dir_all(out_dir.join(DIR_NAME));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a64_is_the_published_function() {
        // Test vectors of the FNV reference (draft-eastlake-fnv): "" and "a".
        assert_eq!(fnv1a64(&b""[..]).unwrap(), "cbf29ce484222325");
        assert_eq!(fnv1a64(&b"a"[..]).unwrap(), "af63dc4c8601ec8c");
        assert_eq!(fnv1a64(&b"foobar"[..]).unwrap(), "85944171f73967e8");
    }

    #[test]
    fn a_checkpoint_of_another_case_names_the_key_that_differs() {
        let dir = tempfile::tempdir().unwrap();
        let case: Case = toml::from_str(include_str!("../../cases/a2_1.toml")).unwrap();
        let cp = Checkpoint {
            format: FORMAT_VERSION,
            build: this_build(),
            case: case_text(&case),
            case_path: "cases/a2_1.toml".into(),
            overrides: vec![],
            components: BTreeMap::new(),
            number: 1,
            sim_time: 5.0,
            next_step: 50,
            wall_time_s: 12.0,
            states: BTreeMap::new(),
            sequence: BTreeMap::new(),
            master: MasterState {
                rows: vec![Row {
                    time: 5.0,
                    heads: Some(vec![0.1, 0.2]),
                    ..Default::default()
                }],
                fluid_steps: 500,
                fluid_substeps: 700,
                solid_steps: 50,
                solid_fallbacks: 1,
                solid_halved_steps: 2,
                solid_substeps: 4,
                solid_answers: BTreeMap::from([("exact".to_string(), 47)]),
                next_frame_time: 5.5,
                last_row_was_frame: true,
                frame_cache: BTreeMap::new(),
                prefetched: BTreeMap::new(),
                meshes_sent: BTreeMap::new(),
                meshes_received: BTreeMap::new(),
                next_checkpoint_time: 10.0,
            },
        };
        cp.write(dir.path()).unwrap();
        let back = Checkpoint::load_matching(dir.path(), &case).unwrap();
        assert_eq!(back.master.rows[0].heads, Some(vec![0.1, 0.2]));
        let mut other = case.clone();
        other.coupling.ratio = 5;
        let e = Checkpoint::load_matching(dir.path(), &other).unwrap_err();
        assert!(
            e.to_string()
                .contains("`coupling.ratio` is 10 in the checkpoint and 5 now"),
            "{e}"
        );
        let mut old = cp.clone();
        old.build.executable_hash = "0000000000000000".into();
        old.write(dir.path()).unwrap();
        let e = Checkpoint::load_matching(dir.path(), &case).unwrap_err();
        assert!(matches!(e, CheckpointError::OtherBuild { .. }), "{e}");
        remove(dir.path());
        assert!(matches!(
            Checkpoint::load(dir.path()),
            Err(CheckpointError::Missing(_))
        ));
    }

    /// A checkpoint whose content was changed after it was written (a byte of a state
    /// flipped, the CBOR still valid) is refused by its digest, naming the file.
    #[test]
    fn a_changed_checkpoint_is_refused_by_its_digest() {
        let dir = tempfile::tempdir().unwrap();
        let case: Case = toml::from_str(include_str!("../../cases/a2_1.toml")).unwrap();
        let mut states = BTreeMap::new();
        states.insert(
            "fluid".to_string(),
            serde_bytes::ByteBuf::from(b"STATE-0123456789".to_vec()),
        );
        let cp = Checkpoint {
            format: FORMAT_VERSION,
            build: this_build(),
            case: case_text(&case),
            case_path: "cases/a2_1.toml".into(),
            overrides: vec![],
            components: BTreeMap::new(),
            number: 1,
            sim_time: 5.0,
            next_step: 50,
            wall_time_s: 12.0,
            states,
            sequence: BTreeMap::new(),
            master: MasterState {
                rows: vec![],
                fluid_steps: 0,
                fluid_substeps: 0,
                solid_steps: 0,
                solid_fallbacks: 0,
                solid_halved_steps: 0,
                solid_substeps: 0,
                solid_answers: BTreeMap::new(),
                next_frame_time: 5.5,
                last_row_was_frame: true,
                frame_cache: BTreeMap::new(),
                prefetched: BTreeMap::new(),
                meshes_sent: BTreeMap::new(),
                meshes_received: BTreeMap::new(),
                next_checkpoint_time: 10.0,
            },
        };
        cp.write(dir.path()).unwrap();
        Checkpoint::load(dir.path()).unwrap();
        let path = path_in(dir.path());
        let mut bytes = std::fs::read(&path).unwrap();
        let at = bytes.windows(5).position(|w| w == b"STATE").unwrap();
        bytes[at] = b'X';
        std::fs::write(&path, &bytes).unwrap();
        let e = Checkpoint::load(dir.path()).unwrap_err();
        assert!(matches!(e, CheckpointError::Damaged { .. }), "{e}");
        let text = e.to_string();
        assert!(
            text.contains("checkpoint.cbor") && text.contains("damaged"),
            "{text}"
        );
    }
}
