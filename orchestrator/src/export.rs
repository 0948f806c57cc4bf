//! `orchestrator export LOG.mcap --vtk DIR [--every S]`: the fields of a run as a VTK time
//! series for ParaView, from the log alone, written by [`crate::vtk`] (the workspace's VTK
//! writer, `vtk-files`).
//!
//! The log holds every value the loop moved: the replies to `get` (a component's outputs)
//! and the `set` calls (its inputs). Reading it in order, the exporter keeps each role's
//! latest values; a role's outputs go stale at its next `do_step` (but its mesh, read only
//! when its version changes, stays until the next one), its inputs stay what was set. At the end of a coupling step (each `/report/timeseries` row) at or after the next
//! multiple of S, it writes the fluid's current cell fields (`fluid_NNNNN.vti`) and the
//! solid's mesh with its node and triangle fields (`solid_NNNNN.vtu`), and at the end of
//! the log the fields read last (the run's end fields). `fluid.pvd` and `solid.pvd` list
//! them with their simulated times.
//!
//! Which fields a frame has is what the run read at that step: the pressure, the porosity
//! and the solid mesh move every coupling step; the velocity, the wet fraction and the
//! displacement are read on the steps of the Foxglove frames (`output.foxglove_every_s`).

use crate::logread::LogReader;
use crate::vtk;
use schemas::grid::{Grid2, GridParams};
use schemas::roles::{FLUID, SOLID};
use schemas::wire::{self, Reply, ReplyData, Request};
use schemas::{Call, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    Log(#[from] crate::logread::LogError),
    #[error("{path} is not a log of this project: {why}")]
    Foreign { path: PathBuf, why: String },
    #[error("the log has no `instantiate` call of the fluid with its `grid`: the cells cannot be placed")]
    NoGrid,
    #[error(transparent)]
    Vtk(#[from] vtk::VtkError),
    // `cause`, not `source`: a source would be printed a second time by the error chain.
    #[error("{path}: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
}

/// What was written.
#[derive(Debug, Default, serde::Serialize)]
pub struct Exported {
    /// (simulated time \[s\], file) of each fluid frame.
    pub fluid: Vec<(f64, String)>,
    pub solid: Vec<(f64, String)>,
    /// Why the log ended early (cut short or damaged): the frames are those before the cut.
    pub truncated: Option<String>,
}

#[derive(Default)]
struct RoleValues {
    /// Outputs read since the role's last step.
    outputs: BTreeMap<String, Value>,
    /// Inputs as last set.
    inputs: BTreeMap<String, Value>,
    /// Whether anything changed since the last frame written.
    fresh: bool,
}

impl RoleValues {
    fn all(&self) -> BTreeMap<String, Value> {
        let mut v = self.inputs.clone();
        v.extend(self.outputs.iter().map(|(k, x)| (k.clone(), x.clone())));
        v
    }
}

/// Export `log` into `dir`, a frame every `every` seconds of simulated time (0: every
/// coupling step).
pub fn export_vtk(log: &Path, dir: &Path, every: f64) -> Result<Exported, ExportError> {
    // Checked as inspect and replay check it: a regular file that starts as an MCAP file.
    let mut reader = LogReader::open(log)?;
    std::fs::create_dir_all(dir).map_err(|cause| ExportError::Io {
        path: dir.to_path_buf(),
        cause,
    })?;
    // Calls of this project's contract read: none, and the log is not one of its runs.
    let mut calls = 0u64;
    let mut roles: BTreeMap<String, RoleValues> = BTreeMap::new();
    let mut pending_get: BTreeMap<String, bool> = BTreeMap::new();
    let mut grid: Option<Grid2> = None;
    let mut next_time = f64::NEG_INFINITY;
    let mut out = Exported::default();
    let mut last_time = 0.0;
    let mut error: Option<ExportError> = None;
    let write_frame = |t: f64,
                       roles: &mut BTreeMap<String, RoleValues>,
                       grid: &Option<Grid2>,
                       out: &mut Exported|
     -> Result<(), ExportError> {
        let k = out.fluid.len().max(out.solid.len());
        if let (Some(g), Some(f)) = (grid, roles.get_mut(FLUID)) {
            if f.fresh {
                let name = format!("fluid_{k:05}.vti");
                vtk::write_fluid(&dir.join(&name), g, &f.all())?;
                out.fluid.push((t, name));
                f.fresh = false;
            }
        }
        if let Some(s) = roles.get_mut(SOLID) {
            if s.fresh {
                let name = format!("solid_{k:05}.vtu");
                if vtk::write_solid(&dir.join(&name), &s.all())? {
                    out.solid.push((t, name));
                }
                s.fresh = false;
            }
        }
        Ok(())
    };
    let slack = 1e-9;
    while let Some(m) = reader.next_message() {
        let parts: Vec<&str> = m.topic.trim_start_matches('/').split('/').collect();
        match parts.as_slice() {
            [role, "call"] => {
                let Ok(request) = wire::decode::<Request>(&m.data) else {
                    continue;
                };
                calls += 1;
                let values = roles.entry(role.to_string()).or_default();
                pending_get.insert(role.to_string(), matches!(request.call, Call::Get { .. }));
                match request.call {
                    Call::Instantiate { params } if *role == FLUID => {
                        grid = params
                            .get("grid")
                            .cloned()
                            .and_then(|g| serde_json::from_value::<GridParams>(g).ok())
                            .and_then(|g| g.to_grid().ok());
                    }
                    Call::Set { values: set } => {
                        values.inputs.extend(set);
                        values.fresh = true;
                    }
                    // A mesh (index field) stays the role's until a new one is read: the
                    // orchestrator asks for it again only when its version changes.
                    Call::DoStep { .. } => {
                        values.outputs.retain(|_, v| matches!(v, Value::Indices(_)))
                    }
                    _ => {}
                }
            }
            [role, "reply"] if pending_get.remove(*role) == Some(true) => {
                if let Ok(Reply {
                    ok: Some(ReplyData::Values { values }),
                    ..
                }) = wire::decode::<Reply>(&m.data)
                {
                    let r = roles.entry(role.to_string()).or_default();
                    r.outputs.extend(values);
                    r.fresh = true;
                }
            }
            _ if m.topic == "/report/timeseries" => {
                let t = serde_json::from_slice::<serde_json::Value>(&m.data)
                    .ok()
                    .and_then(|v| v["time_s"].as_f64());
                if let Some(t) = t {
                    last_time = t;
                    if t >= next_time - slack {
                        if let Err(e) = write_frame(t, &mut roles, &grid, &mut out) {
                            error = Some(e);
                            break;
                        }
                        // The next multiple of `every` after t, counted from the first frame.
                        if every > 0.0 {
                            if !next_time.is_finite() {
                                next_time = t;
                            }
                            while next_time <= t + slack {
                                next_time += every;
                            }
                        } else {
                            next_time = t;
                        }
                    }
                }
            }
            _ => {}
        }
    }
    if let Some(e) = error {
        return Err(e);
    }
    let end = reader.end().and_then(crate::logread::LogEnd::describe);
    if calls == 0 {
        return Err(ExportError::Foreign {
            path: log.to_path_buf(),
            why: format!(
                "no message on a /ROLE/call channel reads as a call of the contract (schemas/WIRE.md){}",
                end.map(|e| format!("; {e}")).unwrap_or_default()
            ),
        });
    }
    out.truncated = end;
    if grid.is_none() && roles.contains_key(FLUID) {
        return Err(ExportError::NoGrid);
    }
    // The fields read after the last row: the run's end fields.
    write_frame(last_time, &mut roles, &grid, &mut out)?;
    if !out.fluid.is_empty() {
        vtk::write_collection(&dir.join("fluid.pvd"), &out.fluid)?;
    }
    if !out.solid.is_empty() {
        vtk::write_collection(&dir.join("solid.pvd"), &out.solid)?;
    }
    Ok(out)
}
