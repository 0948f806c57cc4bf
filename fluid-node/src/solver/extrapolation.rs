//! Step 4 of a sub-step: the velocity extrapolated from the faces of wet cells into the
//! air, a few face layers deep, so that the VOF fluxes near the surface have a velocity.

use super::band;
use super::{multi_index, strides, take_arrays, Face, FluidSolver, EXTRAPOLATION_LAYERS};

impl<const D: usize> FluidSolver<D> {
    /// Fill the faces that touch no wet cell with the average of their known neighbours,
    /// layer by layer (Jacobi order, so the result does not depend on the loop order).
    /// Only the band's faces can be reached (module `band`); its work arrays are left at
    /// rest (false) again.
    pub(super) fn extrapolate(&mut self) {
        let g = self.cfg.grid;
        let cells = g.cells;
        let cs = strides(cells);
        let nx = cells[0];
        let mut known = take_arrays(&mut self.known);
        let [mut near, mut near_next] = std::mem::take(&mut self.near);
        let wet = &self.wet;
        let bands = &self.band;
        // Known: fixed faces and faces next to a wet cell.
        for a in 0..D {
            // The cells beside a face follow from the line's first cell (k0 + i, and one
            // stride down along the axis), not from the multi-index per face.
            let fa = &self.faces[a];
            let (sa, na) = (cs[a], cells[a]);
            let ka = &mut known[a];
            for (start, mut idx, lo, hi) in band::spans(g.face_shape(a), &bands.faces[a]) {
                let k0 = self.cell_at(idx);
                for i in lo..hi {
                    idx[0] = i;
                    let k = k0 + i;
                    ka[start + i] = fa[start + i].is_fixed()
                        || (idx[a] > 0 && wet[k - sa])
                        || (idx[a] < na && wet[k]);
                }
            }
        }
        // Only faces within two cells of water can carry it or enter a stencil that does:
        // the extrapolation visits those alone (most of the flume is air).
        for (start, _, lo, hi) in band::spans(cells, &bands.cells) {
            for k in start + lo..start + hi {
                near[k] = self.fraction[k] > 0.0;
            }
        }
        for _ in 0..2 {
            for (start, mut idx, lo, hi) in band::spans(cells, &bands.cells) {
                for i in lo..hi {
                    idx[0] = i;
                    let k = start + i;
                    let mut n = near[k];
                    for a in 0..D {
                        n = n
                            || (idx[a] > 0 && near[k - cs[a]])
                            || (idx[a] + 1 < cells[a] && near[k + cs[a]]);
                    }
                    near_next[k] = n;
                }
            }
            std::mem::swap(&mut near, &mut near_next);
        }
        let candidates: [Vec<usize>; D] = std::array::from_fn(|a| {
            let ka = &known[a];
            let sa = cs[a];
            let mut out = Vec::new();
            for (start, mut idx, lo, hi) in band::spans(g.face_shape(a), &bands.faces[a]) {
                let k0 = self.cell_at(idx);
                for i in lo..hi {
                    idx[0] = i;
                    let f = start + i;
                    if ka[f] {
                        continue;
                    }
                    let k = k0 + i;
                    let lower = idx[a] > 0 && near[k - sa];
                    let upper = idx[a] < cells[a] && near[k];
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
                let shape = g.face_shape(a);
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
        // Beyond the extrapolation band there is no water to carry: rest. Then the work
        // arrays back at rest.
        for a in 0..D {
            let shape = g.face_shape(a);
            for (start, _, lo, hi) in band::spans(shape, &bands.faces[a]) {
                for f in start + lo..start + hi {
                    if !known[a][f] {
                        self.u[a][f] = 0.0;
                    }
                }
            }
            band::fill(&mut known[a], &bands.faces[a], shape[0], false);
        }
        band::fill(&mut near, &bands.cells, nx, false);
        band::fill(&mut near_next, &bands.cells, nx, false);
        self.known = known;
        self.near = [near, near_next];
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
