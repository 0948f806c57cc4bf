//! Starting components as child processes, and knowing when one has died.

use crate::case::Launch;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};

/// A component process started by the orchestrator.
pub struct ChildComponent {
    pub role: String,
    pub command: Vec<String>,
    pub log_path: PathBuf,
    child: Arc<Mutex<Child>>,
}

impl ChildComponent {
    /// None while the process runs; otherwise why it is gone (exit status and the tail of
    /// its log, where a panic message or an error would be).
    pub fn death(&self) -> Option<String> {
        death_of(&self.child, &self.role, &self.command, &self.log_path)
    }

    /// A closure that reports the death, for the bus proxy to poll while it waits.
    pub fn death_probe(&self) -> impl Fn() -> Option<String> + Send + Sync + 'static {
        let (child, role, command, log_path) = (
            self.child.clone(),
            self.role.clone(),
            self.command.clone(),
            self.log_path.clone(),
        );
        move || death_of(&child, &role, &command, &log_path)
    }

    pub fn kill(&self) {
        if let Ok(mut c) = self.child.lock() {
            if let Ok(None) = c.try_wait() {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }

    /// Wait up to `within` for a voluntary exit (after terminate), then kill.
    pub fn finish(&self, within: std::time::Duration) {
        let start = std::time::Instant::now();
        while start.elapsed() < within {
            if let Ok(mut c) = self.child.lock() {
                if let Ok(Some(_)) = c.try_wait() {
                    return;
                }
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        self.kill();
    }
}

impl Drop for ChildComponent {
    fn drop(&mut self) {
        self.kill();
    }
}

/// What a dead component last said: its panic message when it panicked (a backtrace after
/// it would hide it in a plain tail), else the last lines of its output.
fn death_of(
    child: &Mutex<Child>,
    role: &str,
    command: &[String],
    log_path: &Path,
) -> Option<String> {
    let status = child.lock().ok()?.try_wait().ok()??;
    let tail = log_tail(log_path, 6);
    Some(format!(
        "the `{role}` process ({}) exited with {status}{}",
        command.first().map(String::as_str).unwrap_or("?"),
        if tail.is_empty() {
            String::new()
        } else {
            format!("; its last output:\n{tail}")
        }
    ))
}

fn log_tail(path: &Path, lines: usize) -> String {
    // The last 64 KiB of the log hold its tail: a component that wrote gigabytes is not
    // read whole.
    let text = (|| -> std::io::Result<String> {
        use std::io::{Read, Seek, SeekFrom};
        let mut f = File::open(path)?;
        let len = f.metadata()?.len();
        f.seek(SeekFrom::Start(len.saturating_sub(64 << 10)))?;
        let mut bytes = Vec::new();
        f.take(64 << 10).read_to_end(&mut bytes)?;
        Ok(String::from_utf8_lossy(&bytes).into_owned())
    })()
    .unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    if let Some(i) = all.iter().rposition(|l| l.contains("panicked at")) {
        return all[i..(i + 2).min(all.len())].join("\n");
    }
    all[all.len().saturating_sub(lines)..].join("\n")
}

/// The command that runs a role's component by default: the orchestrator's own binary as
/// `orchestrator component <role>`, a process of its own running the same library code as
/// the `<role>-node` binary. Not the sibling `<role>-node` binary: `cargo run --release`
/// rebuilds only the orchestrator, so a sibling left by an earlier `cargo build --workspace`
/// would run an older solver (it happened). A case names a separate binary in
/// `[components.ROLE] command`.
pub fn default_command(role: &str) -> Vec<String> {
    let exe = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("orchestrator"));
    vec![exe.display().to_string(), "component".into(), role.into()]
}

/// Start the component of `role` for run `run`, connecting to `connect`, with the role's
/// bus password in its environment (never on its command line, which any local user can
/// read).
#[allow(clippy::too_many_arguments)]
pub fn spawn(
    role: &str,
    launch: Option<&Launch>,
    run: &str,
    connect: &[String],
    password: &str,
    log_dir: &Path,
    case_dir: &Path,
) -> Result<ChildComponent, String> {
    let mut command = match launch {
        Some(l @ Launch { fmu: Some(fmu), .. }) => crate::fmu::host_command(l, fmu, case_dir),
        _ => match launch.and_then(|l| l.command.clone()) {
            Some(c) => c,
            None => default_command(role),
        },
    };
    // A relative program path in a case file is relative to the case file.
    if let Some(prog) = command.first_mut() {
        let p = Path::new(prog.as_str());
        if p.components().count() > 1 && p.is_relative() {
            let joined = case_dir.join(p);
            if joined.exists() {
                *prog = joined.display().to_string();
            }
        }
    }
    let log_path = log_dir.join(format!("{role}.log"));
    let log = File::create(&log_path)
        .map_err(|e| format!("cannot create {}: {e}", log_path.display()))?;
    let log2 = log.try_clone().map_err(|e| e.to_string())?;
    let mut cmd = Command::new(&command[0]);
    cmd.args(&command[1..])
        .arg("--run")
        .arg(run)
        .arg("--role")
        .arg(role);
    for ep in connect {
        cmd.arg("--connect").arg(ep);
    }
    cmd.env(schemas::auth::PASSWORD_ENV, password);
    cmd.stdin(Stdio::null()).stdout(log).stderr(log2);
    // Own process group: Ctrl-C reaches only the orchestrator, which then stops the
    // components in order instead of having them die under it.
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        cmd.process_group(0);
    }
    let child = cmd.spawn().map_err(|e| {
        format!(
            "cannot start the `{role}` component `{}`: {e}",
            command.join(" ")
        )
    })?;
    let child = Arc::new(Mutex::new(child));
    if let Ok(mut all) = CHILDREN.lock() {
        all.retain(|c| c.strong_count() > 0);
        all.push(Arc::downgrade(&child));
    }
    Ok(ChildComponent {
        role: role.into(),
        command,
        log_path,
        child,
    })
}

/// Every component process started, for [`kill_all`].
static CHILDREN: Mutex<Vec<std::sync::Weak<Mutex<Child>>>> = Mutex::new(Vec::new());

/// Kill every component process still running: the orchestrator stopping at once (a signal
/// before the loop, or a second one) does not leave them behind.
pub fn kill_all() {
    let Ok(all) = CHILDREN.lock() else { return };
    for c in all.iter().filter_map(std::sync::Weak::upgrade) {
        if let Ok(mut c) = c.lock() {
            if let Ok(None) = c.try_wait() {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }
}
