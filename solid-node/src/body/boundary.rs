//! Constraints from the flume geometry (bottom: fixed; obstacle faces: slip), the free
//! surface (p'_s = 0), and contact (nodes crossing a wall put back on it).

use super::{Body, GEOMETRY_TOL};
use crate::mesh::Mesh;

impl Body {
    /// Velocity constraints from the positions: the flume bottom holds a node (no slip);
    /// an obstacle face holds its normal component (slip).
    pub(super) fn update_constraints(&mut self) {
        let tol = GEOMETRY_TOL.max(1e-9 * self.mesh_size);
        for (i, p) in self.nodes.iter().enumerate() {
            let mut f = [false; 2];
            if p[1] <= self.config.bottom_z + tol {
                f = [true, true];
            }
            for r in &self.config.obstacles {
                let within_z = p[1] >= r.z_min - tol && p[1] <= r.z_max + tol;
                let within_x = p[0] >= r.x_min - tol && p[0] <= r.x_max + tol;
                if within_z && ((p[0] - r.x_min).abs() <= tol || (p[0] - r.x_max).abs() <= tol) {
                    f[0] = true;
                }
                if within_x && ((p[1] - r.z_min).abs() <= tol || (p[1] - r.z_max).abs() <= tol) {
                    f[1] = true;
                }
            }
            self.fixed[i] = f;
        }
    }

    fn on_wall(&self, p: [f64; 2]) -> bool {
        let tol = GEOMETRY_TOL.max(1e-9 * self.mesh_size);
        if p[1] <= self.config.bottom_z + tol {
            return true;
        }
        self.config.obstacles.iter().any(|r| {
            let within_z = p[1] >= r.z_min - tol && p[1] <= r.z_max + tol;
            let within_x = p[0] >= r.x_min - tol && p[0] <= r.x_max + tol;
            (within_z && ((p[0] - r.x_min).abs() <= tol || (p[0] - r.x_max).abs() <= tol))
                || (within_x && ((p[1] - r.z_min).abs() <= tol || (p[1] - r.z_max).abs() <= tol))
        })
    }

    /// The free surface: nodes on a boundary edge that does not lie on the bottom or an
    /// obstacle. p'_s = 0 there (the grain skeleton carries no pressure at its surface).
    pub(super) fn update_free_surface(&mut self) {
        self.pressure_fixed = vec![false; self.nodes.len()];
        let mesh = Mesh {
            nodes: Vec::new(),
            triangles: self.triangles.clone(),
        };
        for [a, b] in mesh.boundary_edges() {
            let (pa, pb) = (self.nodes[a], self.nodes[b]);
            let mid = [0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1])];
            if !self.on_wall(mid) {
                self.pressure_fixed[a] = true;
                self.pressure_fixed[b] = true;
            }
        }
    }

    /// Nodes that crossed the bottom or entered an obstacle are put back on its surface and
    /// lose the velocity component into it.
    pub(super) fn enforce_contacts(&mut self) {
        let bottom = self.config.bottom_z;
        let tol = GEOMETRY_TOL.max(1e-9 * self.mesh_size);
        for i in 0..self.nodes.len() {
            let p = &mut self.nodes[i];
            if p[1] < bottom {
                p[1] = bottom;
                self.velocity[i] = [0.0; 2];
                self.acceleration[i] = [0.0; 2];
            }
            for r in &self.config.obstacles {
                if r.strictly_contains(*p, tol) {
                    // Project onto the nearest face.
                    let d = [
                        p[0] - r.x_min,
                        r.x_max - p[0],
                        p[1] - r.z_min,
                        r.z_max - p[1],
                    ];
                    let k = (0..4).min_by(|&a, &b| d[a].total_cmp(&d[b])).unwrap_or(0);
                    match k {
                        0 => p[0] = r.x_min,
                        1 => p[0] = r.x_max,
                        2 => p[1] = r.z_min,
                        _ => p[1] = r.z_max,
                    }
                    let c = if k < 2 { 0 } else { 1 };
                    self.velocity[i][c] = 0.0;
                    self.acceleration[i][c] = 0.0;
                }
            }
        }
    }
}
