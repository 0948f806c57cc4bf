//! Step 4 of a sub-step: the velocity extrapolated from the faces of wet cells into the
//! air, a few face layers deep, so that the VOF fluxes near the surface have a velocity.

use super::{Face, FluidSolver, EXTRAPOLATION_LAYERS};

impl FluidSolver {
    /// Fill the faces that touch no wet cell with the average of their known neighbours,
    /// layer by layer (Jacobi order, so the result does not depend on the loop order).
    pub(super) fn extrapolate(&mut self) {
        let g = self.cfg.grid;
        let [nx, nz] = g.cells;
        // Faces of the active rows only (the rest are at rest, see `active_rows`).
        let rows = self.active_rows;
        let (nfx, nfz, ncell) = ((nx + 1) * rows, nx * (rows + 1), nx * rows);
        let wet = &self.wet;
        // Known: fixed faces and faces next to a wet cell.
        let mut known_x: Vec<bool> = (0..nfx)
            .map(|f| {
                let (i, j) = (f % (nx + 1), f / (nx + 1));
                matches!(self.xface[f], Face::Wall(_) | Face::Inlet(_))
                    || (i > 0 && wet[i - 1 + nx * j])
                    || (i < nx && wet[i + nx * j])
            })
            .collect();
        let mut known_z: Vec<bool> = (0..nfz)
            .map(|f| {
                let (i, j) = (f % nx, f / nx);
                matches!(self.zface[f], Face::Wall(_) | Face::Inlet(_))
                    || (j > 0 && wet[i + nx * (j - 1)])
                    || (j < nz && wet[i + nx * j])
            })
            .collect();
        let is_wall_x = |f: usize| matches!(self.xface[f], Face::Wall(_));
        let is_wall_z = |f: usize| matches!(self.zface[f], Face::Wall(_));
        // Only faces within two cells of water can carry it or enter a stencil that does:
        // the extrapolation visits those alone (most of the flume is air).
        let mut band: Vec<bool> = (0..ncell).map(|k| self.fraction[k] > 0.0).collect();
        for _ in 0..2 {
            let prev = band.clone();
            for k in 0..ncell {
                let (i, j) = (k % nx, k / nx);
                band[k] = prev[k]
                    || (i > 0 && prev[k - 1])
                    || (i + 1 < nx && prev[k + 1])
                    || (j > 0 && prev[k - nx])
                    || (j + 1 < rows && prev[k + nx]);
            }
        }
        let cand_x: Vec<usize> = (0..nfx)
            .filter(|&f| {
                let (i, j) = (f % (nx + 1), f / (nx + 1));
                !known_x[f] && ((i > 0 && band[i - 1 + nx * j]) || (i < nx && band[i + nx * j]))
            })
            .collect();
        let cand_z: Vec<usize> = (0..nfz)
            .filter(|&f| {
                let (i, j) = (f % nx, f / nx);
                !known_z[f] && ((j > 0 && band[i + nx * (j - 1)]) || (j < rows && band[i + nx * j]))
            })
            .collect();
        let mut new_x = Vec::new();
        let mut new_z = Vec::new();
        for _ in 0..EXTRAPOLATION_LAYERS {
            new_x.clear();
            for &f in &cand_x {
                if known_x[f] {
                    continue;
                }
                let (i, j) = (f % (nx + 1), f / (nx + 1));
                let mut s = 0.0;
                let mut c = 0;
                let mut take = |q: usize| {
                    if known_x[q] && !is_wall_x(q) {
                        s += self.ux[q];
                        c += 1;
                    }
                };
                if i > 0 {
                    take(f - 1);
                }
                if i < nx {
                    take(f + 1);
                }
                if j > 0 {
                    take(f - (nx + 1));
                }
                if j + 1 < rows {
                    take(f + nx + 1);
                }
                if c > 0 {
                    new_x.push((f, s / c as f64));
                }
            }
            new_z.clear();
            for &f in &cand_z {
                if known_z[f] {
                    continue;
                }
                let (i, j) = (f % nx, f / nx);
                let mut s = 0.0;
                let mut c = 0;
                let mut take = |q: usize| {
                    if known_z[q] && !is_wall_z(q) {
                        s += self.uz[q];
                        c += 1;
                    }
                };
                if i > 0 {
                    take(f - 1);
                }
                if i + 1 < nx {
                    take(f + 1);
                }
                if j > 0 {
                    take(f - nx);
                }
                if j < rows {
                    take(f + nx);
                }
                if c > 0 {
                    new_z.push((f, s / c as f64));
                }
            }
            if new_x.is_empty() && new_z.is_empty() {
                break;
            }
            for &(f, v) in &new_x {
                self.ux[f] = v;
                known_x[f] = true;
            }
            for &(f, v) in &new_z {
                self.uz[f] = v;
                known_z[f] = true;
            }
        }
        // Beyond the extrapolation band there is no water to carry: rest.
        for f in 0..nfx {
            if !known_x[f] {
                self.ux[f] = 0.0;
            }
        }
        for f in 0..nfz {
            if !known_z[f] {
                self.uz[f] = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{box_solver, mark_wet};
    use super::super::{Physics, SideCondition};

    #[test]
    fn a_uniform_velocity_is_carried_unchanged_into_the_air_and_stops_beyond_the_band() {
        // Wet cells in the bottom three rows, a film (f = 0.2) on row 3, air above. The
        // faces of wet cells carry (U, W); the extrapolated faces near the film must get
        // exactly (U, W) (averages of equal values), and faces more than two cells from any
        // water must be at rest.
        let mut s = box_solver(12, 8, SideCondition::Outflow, Physics::default(), vec![]);
        let [nx, nz] = s.cfg.grid.cells;
        for k in 0..3 * nx {
            s.fraction[k] = 1.0;
        }
        for i in 0..nx {
            s.fraction[i + 3 * nx] = 0.2;
        }
        mark_wet(&mut s);
        let (u, w) = (0.3, -0.1);
        for j in 0..nz {
            for i in 1..nx {
                s.ux[i + (nx + 1) * j] = if j < 3 { u } else { 7.0 };
            }
        }
        for j in 1..=nz {
            for i in 0..nx {
                s.uz[i + nx * j] = if j <= 3 { w } else { 7.0 };
            }
        }
        s.extrapolate();
        for j in 0..nz {
            for i in 1..nx {
                let v = s.ux[i + (nx + 1) * j];
                // Rows 3 to 5 (the film and two rows above it) are within two cells of
                // water and within four face layers of the wet faces.
                let expected = if j < 6 { u } else { 0.0 };
                assert_eq!(v, expected, "x-face ({i}, {j})");
            }
        }
        for j in 1..=nz {
            for i in 0..nx {
                let v = s.uz[i + nx * j];
                let expected = if j <= 6 { w } else { 0.0 };
                assert_eq!(v, expected, "z-face ({i}, {j})");
            }
        }
        // The walls keep no velocity.
        for j in 0..nz {
            assert_eq!(s.ux[(nx + 1) * j], 0.0);
            assert_eq!(s.ux[nx + (nx + 1) * j], 0.0);
        }
    }
}
