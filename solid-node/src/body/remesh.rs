//! Distortion and remeshing (alpha shape of the node cloud), the removal of nodes that left
//! the bounding box, and the area correction.

use super::{Body, BodyError};
use crate::fem;
use crate::mesh::{self, Mesh};

impl Body {
    /// Whether a triangle has a zero or negative (clockwise) area.
    pub fn has_inverted_element(&self) -> bool {
        self.triangles.iter().any(|t| {
            !(mesh::signed_area(self.nodes[t[0]], self.nodes[t[1]], self.nodes[t[2]]) > 0.0)
        })
    }

    pub(super) fn is_distorted(&self) -> bool {
        self.triangles
            .iter()
            .zip(&self.quality_at_mesh)
            .any(|(&[a, b, c], &q0)| {
                let q = mesh::quality(self.nodes[a], self.nodes[b], self.nodes[c]);
                q <= 0.0 || (q < self.config.remesh_quality && q < q0)
            })
    }

    /// Restore the body's area (the material is incompressible) by moving the free-surface
    /// nodes along their outward normal by the same distance. The discrete motion of a P1
    /// field and the alpha shape lose area; a loss below 1e-9 of the area (a creeping body)
    /// is left alone so that a resting body stays exactly where it is.
    pub(super) fn correct_area(&mut self) {
        let deficit = self.target_area - self.area();
        if !(deficit.abs() > 1e-9 * self.target_area) {
            return;
        }
        let mesh = Mesh {
            nodes: Vec::new(),
            triangles: self.triangles.clone(),
        };
        let mut normal = vec![[0.0; 2]; self.nodes.len()];
        for [a, b] in mesh.boundary_edges() {
            if !(self.pressure_fixed[a] && self.pressure_fixed[b]) {
                continue;
            }
            let (pa, pb) = (self.nodes[a], self.nodes[b]);
            // Body on the left of a -> b: the outward normal (length = edge length) is (dz, -dx).
            let n = [pb[1] - pa[1], -(pb[0] - pa[0])];
            for i in [a, b] {
                normal[i][0] += 0.5 * n[0];
                normal[i][1] += 0.5 * n[1];
            }
        }
        // Moving node i by delta * unit normal sweeps about delta * |normal_i| of area.
        let movable = |i: usize, f: &[[bool; 2]]| !f[i][0] && !f[i][1];
        let sweep: f64 = (0..self.nodes.len())
            .filter(|&i| movable(i, &self.fixed))
            .map(|i| normal[i][0].hypot(normal[i][1]))
            .sum();
        if !(sweep > 0.0) {
            return;
        }
        let delta = deficit / sweep;
        for i in 0..self.nodes.len() {
            let len = normal[i][0].hypot(normal[i][1]);
            if movable(i, &self.fixed) && len > 0.0 {
                self.nodes[i][0] += delta * normal[i][0] / len;
                self.nodes[i][1] += delta * normal[i][1] / len;
            }
        }
        self.area_corrected += deficit;
        self.enforce_contacts();
    }

    /// Remove the nodes outside the bounding box; true if any was removed.
    pub(super) fn remove_escaped_nodes(&mut self) -> bool {
        let keep: Vec<bool> = self
            .nodes
            .iter()
            .map(|&p| self.config.bounding_box.contains(p))
            .collect();
        if keep.iter().all(|&k| k) {
            return false;
        }
        // The material that left takes its area with it: the triangles touching a removed node.
        let lost: f64 = self
            .triangles
            .iter()
            .filter(|t| t.iter().any(|&i| !keep[i]))
            .map(|t| mesh::signed_area(self.nodes[t[0]], self.nodes[t[1]], self.nodes[t[2]]))
            .sum();
        self.target_area = (self.target_area - lost).max(0.0);
        let filter = |v: &mut Vec<[f64; 2]>| {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&true));
        };
        filter(&mut self.nodes);
        filter(&mut self.initial);
        filter(&mut self.velocity);
        filter(&mut self.acceleration);
        filter(&mut self.darcy_force);
        let mut k = keep.iter();
        self.pressure.retain(|_| *k.next().unwrap_or(&true));
        let mut k = keep.iter();
        self.water_pressure.retain(|_| *k.next().unwrap_or(&true));
        let mut k = keep.iter();
        self.fixed.retain(|_| *k.next().unwrap_or(&true));
        let mut k = keep.iter();
        self.pressure_fixed.retain(|_| *k.next().unwrap_or(&true));
        true
    }

    /// PFEM remeshing: Delaunay of the node cloud trimmed by the alpha shape. The nodes keep
    /// their state (the node set is unchanged), so no interpolation is needed; element
    /// quantities are recomputed from the nodal fields.
    pub fn remesh(&mut self) -> Result<(), BodyError> {
        self.triangles = mesh::alpha_shape(&self.nodes, self.config.alpha, self.mesh_size)?;
        if self.triangles.is_empty() {
            return Err(BodyError::Invalid(
                "the alpha shape left no triangle".into(),
            ));
        }
        self.quality_at_mesh = self
            .triangles
            .iter()
            .map(|&[a, b, c]| mesh::quality(self.nodes[a], self.nodes[b], self.nodes[c]))
            .collect();
        let elements: Vec<fem::Element> = self
            .triangles
            .iter()
            .filter_map(|&t| fem::element(&self.nodes, t))
            .collect();
        let rheology = self.config.rheology;
        self.shear_rate = elements
            .iter()
            .zip(&self.triangles)
            .map(|(el, &t)| {
                let [exx, ezz, exz] = fem::strain_rate(el, t, &self.velocity);
                crate::rheology::shear_rate(exx, ezz, exz)
            })
            .collect();
        self.viscosity = self
            .triangles
            .iter()
            .zip(&self.shear_rate)
            .map(|(t, &g)| {
                rheology.apparent_viscosity(
                    (self.pressure[t[0]] + self.pressure[t[1]] + self.pressure[t[2]]) / 3.0,
                    g,
                )
            })
            .collect();
        self.mesh_version += 1;
        self.remesh_count += 1;
        Ok(())
    }
}
