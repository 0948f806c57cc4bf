//! The 3D (rigid, extruded) body behind the contract: `set`, `get` and `do_step` of the
//! component's variables when the body is [`Rigid3d`] (docs/VARIABLES.md, "3D").

use super::*;

/// The 3D (rigid, extruded) body behind the same variables.
impl SolidModel {
    pub(super) fn set3d(&mut self, name: &str, value: Value) -> Result<(), ModelError> {
        let b3 = self.solid3d_mut()?;
        let field = value.into_field().ok_or_else(|| {
            ModelError::BadValue(format!("`{name}` takes a field on solid_nodes"))
        })?;
        // The rigid body never remeshes: its mesh stays at version 0.
        if field.mesh_version != 0 {
            return Err(ModelError::BadValue(format!(
                "`{name}` is on mesh version {} but the 3D solid mesh is at version 0",
                field.mesh_version
            )));
        }
        let n = b3.mesh.nodes.len();
        match name {
            "node_pressure" if field.data.len() == n => b3.water_pressure = field.data,
            "node_darcy_force" if field.data.len() == 3 * n => {
                b3.darcy_force = field
                    .data
                    .chunks_exact(3)
                    .map(|c| [c[0], c[1], c[2]])
                    .collect()
            }
            "node_pressure" | "node_darcy_force" => {
                return Err(ModelError::BadValue(format!(
                    "`{name}` has {} values for {n} nodes",
                    field.data.len()
                )))
            }
            other => return Err(ModelError::UnknownVariable(other.into())),
        }
        b3.stale = true;
        Ok(())
    }

    pub(super) fn get3d(&mut self, name: &str) -> Result<Value, ModelError> {
        let time = self.time;
        if let Some(b3) = self.solid3d.as_mut().filter(|b| b.stale) {
            if matches!(name, "effective_pressure" | "apparent_viscosity") {
                // Solved when read, from the loads last set (see `Rigid3d::stale`).
                b3.compute_rest_pressure()
                    .map_err(|e| ModelError::StepFailed(format!("solid at t = {time} s: {e}")))?;
                b3.stale = false;
            }
        }
        let b = self
            .solid3d
            .as_ref()
            .ok_or_else(|| ModelError::OutOfOrder("the 3D solid is not instantiated".into()))?;
        let n = b.mesh.nodes.len();
        let nodes = |data| Value::Field(Field::vector(Location::SolidNodes, 0, 3, data));
        let tets = |data| Value::Field(Field::scalar(Location::SolidTetrahedra, 0, data));
        // The rigid body's answers: it does not move, so nothing fails, nothing flows and
        // there is no kinetic energy (not placeholders: the values of a body held rigid).
        Ok(match name {
            "node_pressure" => Value::Field(Field::scalar(
                Location::SolidNodes,
                0,
                b.water_pressure.clone(),
            )),
            "node_darcy_force" => nodes(b.darcy_force.iter().flatten().copied().collect()),
            "nodes" => nodes(b.mesh.nodes.iter().flatten().copied().collect()),
            "tetrahedra" => Value::Indices(IndexField {
                location: Location::SolidTetrahedra,
                mesh_version: 0,
                components: 4,
                data: b
                    .mesh
                    .tets
                    .iter()
                    .flat_map(|t| t.map(|i| i as u32))
                    .collect(),
            }),
            "triangles" => {
                return Err(ModelError::UnknownVariable(
                    "`triangles` in a 3D solid (`extrusion` given): its mesh is `tetrahedra`"
                        .into(),
                ))
            }
            "displacement" | "velocity" => nodes(vec![0.0; 3 * n]),
            "effective_pressure" => {
                Value::Field(Field::scalar(Location::SolidNodes, 0, b.pressure.clone()))
            }
            "apparent_viscosity" => tets(b.viscosity.clone()),
            "yielded" => tets(b.yielded()),
            "advance_of_failure"
            | "failed_anywhere"
            | "failure_depth"
            | "failed_area"
            | "toe_advance"
            | "failed_nodes"
            | "kinetic_energy"
            | "fallbacks"
            | "residual"
            | "area_corrected"
            | "mesh_version"
            | "remesh_count"
            | "picard_iterations"
            | "substeps"
            | "discarded_iterations" => Value::f64(0.0),
            "answered_by" => Value::f64(-1.0),
            "water_force_x" => Value::f64(b.water_force()[0]),
            "water_force_z" => Value::f64(b.water_force()[2]),
            // The volume in 3D (m3), as the contract's areas become volumes.
            "body_area" => Value::f64(b.volume()),
            other => return Err(ModelError::UnknownVariable(other.into())),
        })
    }

    /// The rigid 3D body holds still; its effective pressure follows the loads, as in 2D,
    /// solved when it is read (`Rigid3d::stale`).
    pub(super) fn step3d(&mut self, t: f64, dt: f64) -> Result<StepOutcome, ModelError> {
        self.solid3d_mut()?;
        self.time = t + dt;
        self.steps += 1;
        if self
            .vtk
            .as_ref()
            .is_some_and(|(_, every)| self.steps.checked_rem(*every) == Some(0))
        {
            // The file carries p': solve it for the loads of this step first.
            let b3 = self.solid3d_mut()?;
            if b3.stale {
                b3.compute_rest_pressure().map_err(|e| {
                    ModelError::StepFailed(format!("solid step from t = {t} s by {dt} s: {e}"))
                })?;
                b3.stale = false;
            }
            self.write_vtk()?;
        }
        Ok(StepOutcome::completed(t + dt, 1))
    }
}
