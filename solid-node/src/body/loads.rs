//! The body forces of a step (gravity, drag, the pore-pressure gradient) and the effective
//! pressure of the body held at rest under them.

use super::{Body, BodyError, DragExchange};
use crate::fem;

impl Body {
    /// Body forces: gravity and drag at the nodes, the pore-pressure gradient per element.
    pub(crate) fn forces(&self) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
        let c = &self.config;
        let drag_factor = match c.drag_exchange {
            DragExchange::Source => 1.0,
            DragExchange::MomentumConsistent => c.porosity,
        };
        let nodal: Vec<[f64; 2]> = self
            .darcy_force
            .iter()
            .map(|d| {
                [
                    drag_factor * d[0],
                    -c.density * c.gravity + drag_factor * d[1],
                ]
            })
            .collect();
        let element: Vec<[f64; 2]> = self
            .triangles
            .iter()
            .map(|&tri| match fem::element(&self.nodes, tri) {
                Some(el) => {
                    let mut g = [0.0; 2];
                    for k in 0..3 {
                        for d in 0..2 {
                            g[d] += self.water_pressure[tri[k]] * el.grad[k][d];
                        }
                    }
                    [-(1.0 - c.porosity) * g[0], -(1.0 - c.porosity) * g[1]]
                }
                None => [0.0; 2],
            })
            .collect();
        (nodal, element)
    }

    /// Effective pressure of the body held at rest under its current loads (the rigid
    /// rockfill's pressure and the initial state of the PFEM body).
    pub fn compute_rest_pressure(&mut self) -> Result<(), BodyError> {
        let (nodal, element) = self.forces();
        self.pressure = fem::rest_pressure(
            &self.nodes,
            &self.triangles,
            &self.pressure_fixed,
            &nodal,
            &element,
        )?;
        let rest_mu: Vec<f64> = self
            .triangles
            .iter()
            .map(|t| {
                let p = (self.pressure[t[0]] + self.pressure[t[1]] + self.pressure[t[2]]) / 3.0;
                self.config.rheology.apparent_viscosity(p, 0.0)
            })
            .collect();
        self.viscosity = rest_mu;
        self.shear_rate = vec![0.0; self.triangles.len()];
        Ok(())
    }
}
