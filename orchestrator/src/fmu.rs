//! FMI 3.0: `orchestrator fmu ROLE --case CASE --out DIR` writes a built-in component as an
//! FMU; `[components.ROLE] fmu = "X.fmu"` serves an FMU as a role (docs/FMI.md).

use crate::case::Launch;
use std::path::{Path, PathBuf};

#[cfg(feature = "builtin")]
pub use with_models::{export, serve};

/// The hidden subcommand that hosts an FMU on the bus.
pub const HOST_SUBCOMMAND: &str = "fmu-host";

/// The command that serves `[components.ROLE] fmu` (a path relative to the case's folder).
pub fn host_command(launch: &Launch, fmu: &Path, case_dir: &Path) -> Vec<String> {
    let exe = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("orchestrator"));
    let path = if fmu.is_relative() {
        case_dir.join(fmu)
    } else {
        fmu.to_path_buf()
    };
    let mut cmd = vec![
        exe.display().to_string(),
        HOST_SUBCOMMAND.into(),
        path.display().to_string(),
    ];
    for (role_var, fmu_var) in &launch.variables {
        cmd.push("--map".into());
        cmd.push(format!("{role_var}={fmu_var}"));
    }
    cmd
}

/// What needs the models linked in (the FMU binary's export, and the host that loads an FMU
/// through the same crate): the binary built with the feature `builtin`, so that the
/// library stays a master for any component (docs/ARCHITECTURE.md).
#[cfg(feature = "builtin")]
mod with_models {
    use crate::case;
    use anyhow::{bail, Context, Result};
    use schemas::roles::{FLUID, MAPPER, SOLID};
    use schemas::{Location, Model};
    use std::collections::BTreeMap;
    use std::path::{Path, PathBuf};
    use std::process::ExitCode;

    /// Write `<out>/<role>.fmu` for the case at `case_path` (with `--set` overrides).
    pub fn export(role: &str, case_path: &Path, sets: &[String], out: &Path) -> Result<PathBuf> {
        if ![FLUID, SOLID, MAPPER].contains(&role) {
            let near = schemas::nearest(role, &schemas::roles::ALL)
                .map(|n| format!("did you mean `{n}`? "))
                .unwrap_or_default();
            bail!(
                "`{role}`: no built-in component of this name ({near}roles: {})",
                schemas::roles::ALL.join(", ")
            );
        }
        // The case's errors name its file.
        let case = case::load(case_path, sets)?;
        let exe = std::env::current_exe().context("finding this program")?;
        let library = dam_fmu::export::find_library(&exe).with_context(|| {
            format!(
                "no FMU binary (libdam_fmu) beside {}: build it with `cargo build --release -p dam-fmu`",
                exe.display()
            )
        })?;
        let c = &case.coupling;
        let step = if role == FLUID {
            c.solid_dt / f64::from(c.ratio.max(1))
        } else {
            c.solid_dt
        };
        let mut open_entries = std::collections::HashMap::new();
        if role == MAPPER && case.section(SOLID).is_some() {
            // The mapper learns the solid's mesh from its inputs: the FMU's arrays on it get the
            // counts the case's solid starts with.
            let solid = dam_fmu::export::entries_of(SOLID, &case.params(SOLID))
                .context("instantiating the case's solid for its mesh counts")?;
            for (loc, n) in solid {
                if matches!(
                    loc,
                    Location::SolidNodes | Location::SolidTriangles | Location::SolidTetrahedra
                ) {
                    open_entries.insert(loc, n);
                }
            }
        }
        let path = dam_fmu::export::export_fmu(&dam_fmu::export::ExportRequest {
            role,
            params: case.params(role),
            experiment: (case.case.start_time, case.case.end_time, step),
            open_entries,
            library: &library,
            out_dir: out,
        })
        .with_context(|| format!("exporting the {role} FMU"))?;
        Ok(path)
    }

    /// `orchestrator fmu-host X.fmu [--map ROLEVAR=FMUVAR]... --run RUN --role ROLE ...`: load
    /// the FMU and serve it on the bus as the role.
    pub fn serve(fmu: &Path, maps: &[String], args: Vec<String>) -> ExitCode {
        let mut to_fmu = BTreeMap::new();
        for m in maps {
            match m.split_once('=') {
                Some((r, f)) if !r.is_empty() && !f.is_empty() => {
                    to_fmu.insert(r.to_string(), f.to_string());
                }
                _ => {
                    eprintln!("--map `{m}`: expected ROLE_VARIABLE=FMU_VARIABLE");
                    return ExitCode::from(2);
                }
            }
        }
        let role = args
            .iter()
            .position(|a| a == "--role")
            .and_then(|i| args.get(i + 1))
            .cloned()
            .unwrap_or_else(|| "fmu".into());
        match dam_fmu::host::FmuModel::load(fmu, &role, to_fmu) {
            Ok(model) => {
                eprintln!(
                    "serving {} ({} {}) as the {role}",
                    fmu.display(),
                    model.describe().name,
                    model.describe().version
                );
                schemas::bus::component_main_with_args(&role, move || model, args)
            }
            Err(e) => {
                match &e {
                    // The error names the file already.
                    dam_fmu::FmuError::Io { path, .. } if path == fmu => eprintln!("{e}"),
                    _ => eprintln!("{}: {e}", fmu.display()),
                }
                ExitCode::from(2)
            }
        }
    }
}
