//! The field transfer: the fluid's grid fields as they arrive, interpolated to the solid's
//! nodes (pressure) or distributed conservatively over them (Darcy force), with the
//! integral the nodal totals must add up to.

use super::*;

/// The conservative transfer of the current Darcy force.
#[derive(Debug, Clone)]
pub(super) struct Totals {
    pub(super) nodal: Vec<f64>,
    /// Per component (x, z) or (x, y, z).
    pub(super) integral: Vec<f64>,
    pub(super) relative_error: f64,
}

impl Mapper {
    pub(super) fn set_grid_field(
        &mut self,
        name: &str,
        f: Field,
        components: usize,
    ) -> Result<Vec<f64>, ModelError> {
        let cells = self.setup()?.grid.cell_count();
        if f.location != Location::GridCells || f.data.len() != cells * components {
            return Err(ModelError::BadValue(format!(
                "`{name}` needs {} values on grid_cells, got {} on {}",
                cells * components,
                f.data.len(),
                f.location.as_str()
            )));
        }
        match self.grid_version {
            Some(g) if g != f.mesh_version => {
                return Err(ModelError::BadValue(format!(
                    "`{name}` is at grid version {}, the grid fields so far at {g}: the fluid grid is fixed",
                    f.mesh_version
                )))
            }
            _ => self.grid_version = Some(f.mesh_version),
        }
        Ok(f.data)
    }

    pub(super) fn node_pressure(&mut self) -> Result<Vec<f64>, ModelError> {
        if self.node_pressure.is_none() {
            self.geometry()?;
            let p = self
                .pressure
                .as_ref()
                .ok_or_else(|| not_set("fluid_pressure"))?;
            let g = self
                .geometry
                .as_ref()
                .ok_or_else(|| ModelError::Other("geometry cache missing".into()))?;
            self.node_pressure = Some(g.kernels.interpolate(p, 1)?);
        }
        self.node_pressure
            .clone()
            .ok_or_else(|| ModelError::Other("node pressure missing".into()))
    }

    pub(super) fn node_darcy_force(&mut self) -> Result<Vec<f64>, ModelError> {
        if self.node_darcy_force.is_none() {
            self.geometry()?;
            let dim = self.dimension()?;
            let d = self
                .darcy_force
                .as_ref()
                .ok_or_else(|| not_set("fluid_darcy_force"))?;
            let g = self
                .geometry
                .as_ref()
                .ok_or_else(|| ModelError::Other("geometry cache missing".into()))?;
            self.node_darcy_force = Some(g.kernels.interpolate(d, dim)?);
        }
        self.node_darcy_force
            .clone()
            .ok_or_else(|| ModelError::Other("node Darcy force missing".into()))
    }

    pub(super) fn totals(&mut self) -> Result<&Totals, ModelError> {
        if self.totals.is_none() {
            self.geometry()?;
            let dim = self.dimension()?;
            let d = self
                .darcy_force
                .as_ref()
                .ok_or_else(|| not_set("fluid_darcy_force"))?;
            let g = self
                .geometry
                .as_ref()
                .ok_or_else(|| ModelError::Other("geometry cache missing".into()))?;
            let nodes = g.kernels.node_counts()[0];
            let nodal = g.kernels.nodal_totals(d, dim)?;
            let integral = g.kernels.covered_integral(&g.covered, d, dim)?;
            // The largest difference over the components (non-negative, so a fold from 0
            // is the max of them).
            let error = (0..dim)
                .map(|m| {
                    let nodal_sum = sum::sum((0..nodes).map(|k| nodal[dim * k + m]));
                    (nodal_sum - integral[m]).abs()
                })
                .fold(0.0, f64::max);
            // Relative to the size of the integrand, so that a zero total is not 0/0.
            let scale = sum::sum(g.covered.iter().enumerate().map(|(c, &a)| {
                a.abs()
                    * d[dim * c..dim * (c + 1)]
                        .iter()
                        .fold(0.0, |m: f64, v| m.max(v.abs()))
            }))
            .max(f64::MIN_POSITIVE);
            let relative_error = error / scale;
            self.totals = Some(Totals {
                nodal,
                integral,
                relative_error,
            });
        }
        self.totals
            .as_ref()
            .ok_or_else(|| ModelError::Other("totals missing".into()))
    }
}
