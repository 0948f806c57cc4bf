//! The `ode-component` child process of the bus benchmark: where its binary is, and a guard
//! that kills it when the bench ends, however it ends.

use std::path::PathBuf;
use std::process::Child;
use std::sync::{Arc, Mutex};

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// The child process, killed when the bench ends, however it ends.
pub struct ChildGuard(pub Arc<Mutex<Child>>);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Ok(mut c) = self.0.lock() {
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
    }
}

pub fn ode_component_bin() -> Result<PathBuf, BoxError> {
    if let Some(p) = std::env::var_os("ODE_COMPONENT") {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe()?;
    // target/<profile>/examples/bench_bus -> target/<profile>/ode-component
    let dir = exe
        .parent()
        .and_then(|p| p.parent())
        .ok_or("cannot find the target directory of this example")?;
    let bin = dir.join(format!("ode-component{}", std::env::consts::EXE_SUFFIX));
    if !bin.is_file() {
        return Err(format!(
            "{} is missing: build it first with `cargo build --release -p tests --bin ode-component`",
            bin.display()
        )
        .into());
    }
    Ok(bin)
}
