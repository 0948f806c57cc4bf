//! The `solid` component: the rockfill body behind the contract (`schemas::Model`), with the
//! variables of docs/VARIABLES.md. Two models share it: `pfem` (the viscoplastic body) and
//! `rigid` (the same mesh, never moving, for uncoupled runs). With `extrusion` the body is 3D
//! (docs/VARIABLES.md, "3D"): the section extruded across the flume, rigid only
//! ([`Rigid3d`]).

use crate::body::{Body, BodyError};
use crate::fem::FemError;
use crate::state;
use schemas::{
    Causality, ComponentInfo, Field, IndexField, Location, Model, ModelError, Params, StepOutcome,
    Value, ValueKind, VariableInfo,
};

mod contract3d;
mod params;
mod rigid3d;
pub use params::*;
pub use rigid3d::Rigid3d;

/// The solid component.
#[derive(Debug, Default)]
pub struct SolidModel {
    kind: ModelKind,
    vtk: Option<(std::path::PathBuf, u64)>,
    steps: u64,
    body: Option<Body>,
    /// Time of the last completed step [s].
    time: f64,
    /// `SOLID_DUMP_DIR` and `SOLID_DUMP_FROM`, read once at `instantiate`: where to dump the
    /// state before every step from that time on.
    dump_states: Option<(std::path::PathBuf, f64)>,
    /// The initial downstream face, from which the failure's depth is measured.
    face: Option<crate::failure_extent::Face>,
    /// The 3D body, when the parameters give `extrusion`; `body` is then its section.
    solid3d: Option<Rigid3d>,
}

impl SolidModel {
    pub fn new() -> Self {
        SolidModel::default()
    }

    /// The 2D body (in 3D: the section the body is extruded from, never stepped).
    pub fn body(&self) -> Option<&Body> {
        self.body.as_ref()
    }

    /// The 3D body (None in 2D).
    pub fn body3d(&self) -> Option<&Rigid3d> {
        self.solid3d.as_ref()
    }

    fn write_vtk(&self) -> Result<(), ModelError> {
        if let (Some((dir, _)), Some(body)) = (&self.vtk, &self.body) {
            let path = dir.join(format!("solid_{:06}.vtu", self.steps));
            let written = match &self.solid3d {
                Some(b3) => crate::vtk::write_vtu_tets(b3, &path),
                None => crate::vtk::write_vtu(body, &path),
            };
            // The error names the file.
            written.map_err(|e| ModelError::Other(e.to_string()))?;
        }
        Ok(())
    }

    fn solid3d_mut(&mut self) -> Result<&mut Rigid3d, ModelError> {
        self.solid3d
            .as_mut()
            .ok_or_else(|| ModelError::OutOfOrder("the 3D solid is not instantiated".into()))
    }

    fn body_ref(&self) -> Result<&Body, ModelError> {
        self.body
            .as_ref()
            .ok_or_else(|| ModelError::OutOfOrder("the solid is not instantiated".into()))
    }

    /// The body, mutable (also to alter a restored state in studies: `examples/probe_step`).
    pub fn body_mut(&mut self) -> Result<&mut Body, ModelError> {
        self.body
            .as_mut()
            .ok_or_else(|| ModelError::OutOfOrder("the solid is not instantiated".into()))
    }
}

/// Write a debugging dump; a failure is logged, never fatal to the run.
fn dump(dir: &std::path::Path, name: &str, bytes: &[u8]) {
    let result = std::fs::create_dir_all(dir).and_then(|()| std::fs::write(dir.join(name), bytes));
    if let Err(e) = result {
        tracing::warn!("cannot write {}: {e}", dir.join(name).display());
    }
}

fn step_error(t: f64, dt: f64, e: BodyError) -> ModelError {
    // The non-finite nodes; a step that did not converge names its worst nodes itself.
    let nodes = match &e {
        BodyError::Fem(FemError::NonFinite { nodes }) => format!(" (nodes {nodes:?})"),
        _ => String::new(),
    };
    ModelError::StepFailed(format!("solid step from t = {t} s by {dt} s: {e}{nodes}"))
}

fn interleave(v: &[[f64; 2]]) -> Vec<f64> {
    v.iter().flat_map(|p| [p[0], p[1]]).collect()
}

impl Model for SolidModel {
    fn describe(&self) -> ComponentInfo {
        use Causality::{Input, Output};
        use Location::{SolidNodes, SolidTriangles};
        let f = VariableInfo::field;
        let s = VariableInfo::scalar;
        ComponentInfo {
            name: "solid-node".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            role: schemas::roles::SOLID.into(),
            variables: vec![
                f(
                    "node_pressure",
                    Input,
                    SolidNodes,
                    "Pa",
                    1,
                    "water pressure at the nodes",
                ),
                f(
                    "node_darcy_force",
                    Input,
                    SolidNodes,
                    "N/m3",
                    2,
                    "Darcy force D per unit volume at the nodes",
                ),
                f(
                    "nodes",
                    Output,
                    SolidNodes,
                    "m",
                    2,
                    "current node positions",
                ),
                VariableInfo::of_kind(
                    "triangles",
                    Output,
                    ValueKind::Indices,
                    SolidTriangles,
                    "-",
                    3,
                    "node indices of the triangles, counter-clockwise",
                ),
                VariableInfo::of_kind(
                    schemas::vars::solid::TETRAHEDRA,
                    Output,
                    ValueKind::Indices,
                    Location::SolidTetrahedra,
                    "-",
                    4,
                    "3D (extrusion): node indices of the tetrahedra, positive volume",
                ),
                f(
                    "displacement",
                    Output,
                    SolidNodes,
                    "m",
                    2,
                    "displacement from the initial position",
                ),
                f(
                    "velocity",
                    Output,
                    SolidNodes,
                    "m/s",
                    2,
                    "solid velocity u_s",
                ),
                f(
                    "effective_pressure",
                    Output,
                    SolidNodes,
                    "Pa",
                    1,
                    "effective pressure p'_s",
                ),
                f(
                    "apparent_viscosity",
                    Output,
                    SolidTriangles,
                    "Pa s",
                    1,
                    "regularised Bingham mu_app",
                ),
                f(
                    "yielded",
                    Output,
                    SolidTriangles,
                    "1",
                    1,
                    "1 where 99 % of the yield stress is mobilised",
                ),
                s(
                    "advance_of_failure",
                    Output,
                    "m",
                    "B: x_toe minus the initial x of the highest node of the failed region connected to the toe (0 for the rigid body, 2D and 3D: it does not fail)",
                ),
                s(
                    "failed_anywhere",
                    Output,
                    "m",
                    "x_toe minus the initial x of the highest failed node anywhere (0 for the rigid body)",
                ),
                s(
                    "failure_depth",
                    Output,
                    "m",
                    "deepest initial position of a node of B's failed region below the initial downstream face, normal to it (0 for the rigid body)",
                ),
                s(
                    "failed_area",
                    Output,
                    "m2/m",
                    "area of B's failed region (each triangle's area times its share of failed nodes; 0 for the rigid body)",
                ),
                s(
                    "toe_advance",
                    Output,
                    "m",
                    "largest x of the body's nodes minus the initial toe's x (runout; 0 for the rigid body)",
                ),
                s(
                    "failed_nodes",
                    Output,
                    "1",
                    "nodes of B's failed region (0 for the rigid body)",
                ),
                s(
                    "water_force_x",
                    Output,
                    "N/m",
                    "x component of the total force of the water on the skeleton (buoyancy, pore-pressure gradient, drag as received)",
                ),
                s(
                    "water_force_z",
                    Output,
                    "N/m",
                    "z component of the total force of the water on the skeleton",
                ),
                s(
                    "kinetic_energy",
                    Output,
                    "J/m",
                    "kinetic energy per metre of width (J in 3D; 0 for the rigid body: it does not move)",
                ),
                s(
                    "body_area",
                    Output,
                    "m2/m",
                    "area of the body (incompressible: constant); the volume in 3D [m3]",
                ),
                s(
                    "mesh_version",
                    Output,
                    "1",
                    "bumps whenever nodes or triangles change",
                ),
                s("remesh_count", Output, "1", "remeshes since the start"),
                s(
                    "picard_iterations",
                    Output,
                    "1",
                    "nonlinear iterations of the last step (all substeps)",
                ),
                s(
                    "substeps",
                    Output,
                    "1",
                    "pieces the last step was split into",
                ),
                s(
                    "discarded_iterations",
                    Output,
                    "1",
                    "nonlinear iterations of the last step's tries at longer substeps that failed",
                ),
                s(
                    "fallbacks",
                    Output,
                    "1",
                    "pieces of the last step whose answer took the lagged yield stress (numerics.lagged_fallback; 0 for the rigid body)",
                ),
                s(
                    "answered_by",
                    Output,
                    "1",
                    "the nonlinear attempt that answered the last step, an index into the contract's list (schemas::vars::solid::ANSWER_NAMES); -1 before the first step and for the rigid body",
                ),
                s(
                    "residual",
                    Output,
                    "1",
                    "the largest scaled residual of the step's equations over the last step's answers (numerics.residual_tolerance; NaN for a lagged answer, 0 for the rigid body)",
                ),
            ],
            can_get_and_set_state: true,
            needs_fixed_step: false,
            batch: false,
        }
    }

    fn instantiate(&mut self, params: &Params) -> Result<(), ModelError> {
        let p: SolidParams = schemas::params_into(params)?;
        let dump_dir = std::env::var_os("SOLID_DUMP_DIR").map(std::path::PathBuf::from);
        if let Some(dir) = &dump_dir {
            dump(dir, "params.json", params.to_string().as_bytes());
        }
        self.dump_states = dump_dir.zip(
            std::env::var("SOLID_DUMP_FROM")
                .ok()
                .and_then(|v| v.parse::<f64>().ok()),
        );
        faer::set_global_parallelism(if p.numerics.parallel_lu {
            faer::Par::rayon(0)
        } else {
            faer::Par::Seq
        });
        self.kind = p.model;
        if p.vtk_every == 0 {
            return Err(ModelError::BadParameter("`vtk_every` must be >= 1".into()));
        }
        self.vtk = match &p.vtk_dir {
            Some(dir) => {
                let dir = std::path::PathBuf::from(dir);
                std::fs::create_dir_all(&dir).map_err(|e| {
                    ModelError::BadParameter(format!("`vtk_dir` {}: {e}", dir.display()))
                })?;
                Some((dir, p.vtk_every))
            }
            None => None,
        };
        // The cheap checks of the extrusion before the meshing.
        let extrusion = extrusion_from_params(&p)?;
        let body = body_from_params(&p)?;
        self.solid3d = match extrusion {
            Some(e) => {
                let b3 = Rigid3d::new(&body, e)?;
                tracing::info!(
                    nodes = b3.mesh.nodes.len(),
                    tetrahedra = b3.mesh.tets.len(),
                    volume_m3 = b3.volume(),
                    "solid extruded to 3D (rigid)"
                );
                Some(b3)
            }
            None => None,
        };
        self.face = crate::failure_extent::Face::of_polygon(&p.polygon, p.bottom_z, 1e-9);
        tracing::info!(
            model = ?self.kind,
            nodes = body.nodes.len(),
            triangles = body.triangles.len(),
            area_m2 = body.area(),
            "solid meshed"
        );
        self.body = Some(body);
        Ok(())
    }

    fn entries(&self, location: Location) -> Option<usize> {
        if let Some(b3) = &self.solid3d {
            return match location {
                Location::SolidNodes => Some(b3.mesh.nodes.len()),
                Location::SolidTetrahedra => Some(b3.mesh.tets.len()),
                _ => None,
            };
        }
        let body = self.body.as_ref()?;
        match location {
            Location::SolidNodes => Some(body.nodes.len()),
            Location::SolidTriangles => Some(body.triangles.len()),
            _ => None,
        }
    }

    /// In 3D the node vectors have (x, y, z).
    fn components(&self, name: &str) -> Option<u32> {
        match name {
            "nodes" | "displacement" | "velocity" | "node_darcy_force"
                if self.solid3d.is_some() =>
            {
                Some(3)
            }
            _ => None,
        }
    }

    fn enter_initialization(&mut self, start_time: f64, _stop_time: f64) -> Result<(), ModelError> {
        self.time = start_time;
        Ok(())
    }

    /// The initial state at rest: the effective pressure under gravity and whatever loads
    /// were set during initialisation, before any step (no shock at t = 0).
    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        let time = self.time;
        if let Some(b3) = &mut self.solid3d {
            return b3
                .compute_rest_pressure()
                .map_err(|e| ModelError::StepFailed(format!("solid at t = {time} s: {e}")));
        }
        self.body_mut()?
            .compute_rest_pressure()
            .map_err(|e| step_error(time, 0.0, e))
    }

    fn set(&mut self, name: &str, value: Value) -> Result<(), ModelError> {
        if self.solid3d.is_some() {
            return self.set3d(name, value);
        }
        let body = self.body_mut()?;
        let field = value.into_field().ok_or_else(|| {
            ModelError::BadValue(format!("`{name}` takes a field on solid_nodes"))
        })?;
        if field.mesh_version != body.mesh_version {
            return Err(ModelError::BadValue(format!(
                "`{name}` is on mesh version {} but the solid mesh is at version {} (the solid remeshed: map again)",
                field.mesh_version, body.mesh_version
            )));
        }
        let n = body.nodes.len();
        match name {
            "node_pressure" if field.data.len() == n => body.water_pressure = field.data,
            "node_darcy_force" if field.data.len() == 2 * n => {
                body.darcy_force = field.data.chunks_exact(2).map(|c| [c[0], c[1]]).collect()
            }
            "node_pressure" | "node_darcy_force" => {
                return Err(ModelError::BadValue(format!(
                    "`{name}` has {} values for {n} nodes",
                    field.data.len()
                )))
            }
            other => return Err(ModelError::UnknownVariable(other.into())),
        }
        Ok(())
    }

    fn get(&mut self, name: &str) -> Result<Value, ModelError> {
        if self.solid3d.is_some() {
            return self.get3d(name);
        }
        if name == schemas::vars::solid::TETRAHEDRA {
            return Err(ModelError::UnknownVariable(
                "`tetrahedra` in a 2D solid (no `extrusion`): its mesh is `triangles`".into(),
            ));
        }
        let b = self.body_ref()?;
        let v = b.mesh_version;
        let nodes = |data| Value::Field(Field::vector(Location::SolidNodes, v, 2, data));
        Ok(match name {
            "node_pressure" => Value::Field(Field::scalar(
                Location::SolidNodes,
                v,
                b.water_pressure.clone(),
            )),
            "node_darcy_force" => nodes(interleave(&b.darcy_force)),
            "nodes" => nodes(interleave(&b.nodes)),
            "triangles" => Value::Indices(IndexField {
                location: Location::SolidTriangles,
                mesh_version: v,
                components: 3,
                data: b
                    .triangles
                    .iter()
                    .flat_map(|t| t.map(|i| i as u32))
                    .collect(),
            }),
            "displacement" => nodes(interleave(&b.displacement())),
            "velocity" => nodes(interleave(&b.velocity)),
            "effective_pressure" => {
                Value::Field(Field::scalar(Location::SolidNodes, v, b.pressure.clone()))
            }
            "apparent_viscosity" => Value::Field(Field::scalar(
                Location::SolidTriangles,
                v,
                b.viscosity.clone(),
            )),
            "yielded" => Value::Field(Field::scalar(
                Location::SolidTriangles,
                v,
                b.yielded()
                    .iter()
                    .map(|&y| if y { 1.0 } else { 0.0 })
                    .collect(),
            )),
            "advance_of_failure" => Value::f64(match self.kind {
                ModelKind::Pfem => b.advance_of_failure(),
                ModelKind::Rigid => 0.0,
            }),
            "failed_anywhere" => Value::f64(match self.kind {
                ModelKind::Pfem => b.failed_anywhere(),
                ModelKind::Rigid => 0.0,
            }),
            "water_force_x" => Value::f64(crate::water_load::total_water_force(b)[0]),
            "water_force_z" => Value::f64(crate::water_load::total_water_force(b)[1]),
            "failure_depth" | "failed_area" | "toe_advance" | "failed_nodes" => {
                let m = match self.kind {
                    ModelKind::Pfem => crate::failure_extent::of_body(b, self.face),
                    ModelKind::Rigid => crate::failure_extent::FailureExtent::default(),
                };
                Value::f64(match name {
                    "failure_depth" => m.depth,
                    "failed_area" => m.failed_area,
                    "toe_advance" => m.toe_advance,
                    _ => m.failed_nodes as f64,
                })
            }
            "kinetic_energy" => Value::f64(b.kinetic_energy()),
            "body_area" => Value::f64(b.area()),
            "area_corrected" => Value::f64(b.area_corrected),
            "mesh_version" => Value::f64(v as f64),
            "remesh_count" => Value::f64(b.remesh_count as f64),
            "picard_iterations" => Value::f64(b.last.picard_iterations as f64),
            "substeps" => Value::f64(b.last.substeps as f64),
            "fallbacks" => Value::f64(b.last.fallbacks as f64),
            "answered_by" => Value::f64(b.last.converged_by.map_or(-1.0, |k| k as usize as f64)),
            "residual" => Value::f64(b.last.residual),
            "discarded_iterations" => Value::f64(b.last.discarded_iterations as f64),
            other => return Err(ModelError::UnknownVariable(other.into())),
        })
    }

    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepOutcome, ModelError> {
        let kind = self.kind;
        // Debugging aid (README, "Reproducing a hard step"): the state before every step from
        // SOLID_DUMP_FROM seconds on, for `examples/probe_step.rs`.
        if let Some((dir, from)) = &self.dump_states {
            if t >= *from {
                dump(dir, &format!("state_{t:.2}.bin"), &self.get_state()?);
            }
        }
        if self.solid3d.is_some() {
            return self.step3d(t, dt);
        }
        let body = self.body_mut()?;
        let outcome = match kind {
            ModelKind::Pfem => {
                let stats = body.advance(dt).map_err(|e| step_error(t, dt, e))?;
                if stats.substeps > 1 || stats.fallbacks > 0 {
                    tracing::warn!(
                        t,
                        dt,
                        substeps = stats.substeps,
                        fallbacks = stats.fallbacks,
                        iterations = stats.picard_iterations,
                        discarded = stats.discarded_iterations,
                        by_attempt = %crate::fem::attempt_summary(&stats.attempt_iterations),
                        factorisations = stats.factorisations,
                        gmres = stats.krylov_iterations,
                        "solid step needed implicit sub-steps or the lagged fallback"
                    );
                }
                if stats.remeshed {
                    tracing::debug!(
                        t,
                        version = body.mesh_version,
                        nodes = body.nodes.len(),
                        "solid remeshed"
                    );
                }
                let mut o = StepOutcome::completed(t + dt, stats.substeps);
                o.note = format!(
                    "{} nonlinear iterations{}",
                    stats.picard_iterations,
                    if stats.remeshed { ", remeshed" } else { "" }
                );
                o
            }
            ModelKind::Rigid => {
                // The rigid rockfill does not move; its effective pressure follows the loads.
                body.compute_rest_pressure()
                    .map_err(|e| step_error(t, dt, e))?;
                StepOutcome::completed(t + dt, 1)
            }
        };
        let bad: Vec<usize> = (0..body.nodes.len())
            .filter(|&i| {
                !(body.nodes[i]
                    .iter()
                    .chain(&body.velocity[i])
                    .all(|v| v.is_finite())
                    && body.pressure[i].is_finite())
            })
            .take(10)
            .collect();
        if !bad.is_empty() {
            return Err(ModelError::StepFailed(format!(
                "solid step from t = {t} s by {dt} s: non-finite state at nodes {bad:?}"
            )));
        }
        self.time = t + dt;
        self.steps += 1;
        if self
            .vtk
            .as_ref()
            .is_some_and(|(_, every)| self.steps.checked_rem(*every) == Some(0))
        {
            self.write_vtk()?;
        }
        Ok(outcome)
    }

    fn get_state(&self) -> Result<Vec<u8>, ModelError> {
        if let Some(b3) = &self.solid3d {
            return Ok(rigid3d::encode(b3, self.time));
        }
        Ok(state::encode(self.body_ref()?, self.time))
    }

    fn set_state(&mut self, bytes: &[u8]) -> Result<(), ModelError> {
        if let Some(b3) = &mut self.solid3d {
            self.time = rigid3d::decode(b3, bytes).map_err(ModelError::BadState)?;
            return Ok(());
        }
        if rigid3d::is_3d_state(bytes) {
            return Err(ModelError::BadState(
                "a 3D solid's state (extrusion) cannot be restored into a 2D solid".into(),
            ));
        }
        let body = self.body_mut()?;
        let time = state::decode(body, bytes).map_err(ModelError::BadState)?;
        self.time = time;
        Ok(())
    }
}
