//! Step 4 of a sub-step: the velocity extrapolated from the faces of wet cells into the
//! air, a few face layers deep, so that the VOF fluxes near the surface have a velocity.

use super::{lines, multi_index, strides, Face, FluidSolver, EXTRAPOLATION_LAYERS};

impl<const D: usize> FluidSolver<D> {
    /// Fill the faces that touch no wet cell with the average of their known neighbours,
    /// layer by layer (Jacobi order, so the result does not depend on the loop order).
    pub(super) fn extrapolate(&mut self) {
        let g = self.cfg.grid;
        // Cells and faces of the active layers only (the rest are at rest, see
        // `active_rows`): along z the cells end at `rows`, the z-faces at `rows + 1`.
        let rows = self.active_rows;
        let mut active_cells = g.cells;
        active_cells[D - 1] = rows;
        let ncell = self.layer() * rows;
        let cs = strides(g.cells);
        let wet = &self.wet;
        let shapes: [[usize; D]; D] = std::array::from_fn(|a| {
            let mut s = g.face_shape(a);
            s[D - 1] = if a == D - 1 { rows + 1 } else { rows };
            s
        });
        let nf: [usize; D] = std::array::from_fn(|a| self.active_faces(a));
        // Known: fixed faces and faces next to a wet cell.
        let mut known: [Vec<bool>; D] = std::array::from_fn(|a| {
            // The axis's face kinds borrowed once, each line along x walked with a counter.
            // The cells beside a face follow from the line's first cell (k0 + i, and one
            // stride down along the axis), not from the multi-index per face.
            let fa = &self.faces[a][..nf[a]];
            let (sa, na) = (cs[a], g.cells[a]);
            let mut out = Vec::with_capacity(nf[a]);
            for (start, mut idx) in lines(shapes[a], nf[a]) {
                let k0 = self.cell_at(idx);
                for (i, face) in fa[start..start + shapes[a][0]].iter().enumerate() {
                    idx[0] = i;
                    let k = k0 + i;
                    out.push(
                        face.is_fixed() || (idx[a] > 0 && wet[k - sa]) || (idx[a] < na && wet[k]),
                    );
                }
            }
            out
        });
        // Only faces within two cells of water can carry it or enter a stencil that does:
        // the extrapolation visits those alone (most of the flume is air).
        let mut band: Vec<bool> = (0..ncell).map(|k| self.fraction[k] > 0.0).collect();
        for _ in 0..2 {
            let prev = band.clone();
            for (start, mut idx) in lines(active_cells, ncell) {
                for i in 0..active_cells[0] {
                    idx[0] = i;
                    let k = start + i;
                    let mut near = prev[k];
                    for a in 0..D {
                        near = near
                            || (idx[a] > 0 && prev[k - cs[a]])
                            || (idx[a] + 1 < active_cells[a] && prev[k + cs[a]]);
                    }
                    band[k] = near;
                }
            }
        }
        let candidates: [Vec<usize>; D] = std::array::from_fn(|a| {
            let ka = &known[a];
            let sa = cs[a];
            let mut out = Vec::new();
            for (start, mut idx) in lines(shapes[a], nf[a]) {
                let k0 = self.cell_at(idx);
                for i in 0..shapes[a][0] {
                    idx[0] = i;
                    let f = start + i;
                    if ka[f] {
                        continue;
                    }
                    let k = k0 + i;
                    let lower = idx[a] > 0 && band[k - sa];
                    let upper = idx[a] < active_cells[a] && band[k];
                    if lower || upper {
                        out.push(f);
                    }
                }
            }
            out
        });
        let mut new: [Vec<(usize, f64)>; D] = std::array::from_fn(|_| Vec::new());
        for _ in 0..EXTRAPOLATION_LAYERS {
            for a in 0..D {
                // The axis's arrays borrowed once: the inner stencil then indexes plain
                // slices, not `[Vec; D]` through `self` (which the compiler reloads).
                let (ka, fa, ua) = (&known[a], &self.faces[a][..], &self.u[a][..]);
                let shape = shapes[a];
                let fs = strides(shape);
                let out = &mut new[a];
                out.clear();
                for &f in &candidates[a] {
                    if ka[f] {
                        continue;
                    }
                    let idx = multi_index(shape, f);
                    let mut s = 0.0;
                    let mut c = 0;
                    let mut take = |q: usize| {
                        if ka[q] && !matches!(fa[q], Face::Wall(_)) {
                            s += ua[q];
                            c += 1;
                        }
                    };
                    for b in 0..D {
                        if idx[b] > 0 {
                            take(f - fs[b]);
                        }
                        if idx[b] + 1 < shape[b] {
                            take(f + fs[b]);
                        }
                    }
                    if c > 0 {
                        out.push((f, s / c as f64));
                    }
                }
            }
            if new.iter().all(|n| n.is_empty()) {
                break;
            }
            for a in 0..D {
                for &(f, v) in &new[a] {
                    self.u[a][f] = v;
                    known[a][f] = true;
                }
            }
        }
        // Beyond the extrapolation band there is no water to carry: rest.
        for a in 0..D {
            for f in 0..nf[a] {
                if !known[a][f] {
                    self.u[a][f] = 0.0;
                }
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
                s.u[0][i + (nx + 1) * j] = if j < 3 { u } else { 7.0 };
            }
        }
        for j in 1..=nz {
            for i in 0..nx {
                s.u[1][i + nx * j] = if j <= 3 { w } else { 7.0 };
            }
        }
        s.extrapolate();
        for j in 0..nz {
            for i in 1..nx {
                let v = s.u[0][i + (nx + 1) * j];
                // Rows 3 to 5 (the film and two rows above it) are within two cells of
                // water and within four face layers of the wet faces.
                let expected = if j < 6 { u } else { 0.0 };
                assert_eq!(v, expected, "x-face ({i}, {j})");
            }
        }
        for j in 1..=nz {
            for i in 0..nx {
                let v = s.u[1][i + nx * j];
                let expected = if j <= 6 { w } else { 0.0 };
                assert_eq!(v, expected, "z-face ({i}, {j})");
            }
        }
        // The walls keep no velocity.
        for j in 0..nz {
            assert_eq!(s.u[0][(nx + 1) * j], 0.0);
            assert_eq!(s.u[0][nx + (nx + 1) * j], 0.0);
        }
    }
}
