//! Step 3 of a sub-step: the pressure Poisson equation `div((h beta n / rho) grad p) =
//! div(u*)` over the wet cells (ghost-fluid p = 0 at the free surface, p = 0 on outflow
//! boundaries) and the velocity correction that makes the wet cells divergence-free.

use super::band;
use super::{strides, Face, FluidError, FluidSolver};
use crate::pressure::PressureMethod;

impl<const D: usize> FluidSolver<D> {
    /// Distance from the centre of wet cell `c` to the interface towards air cell `a`, in
    /// cells: `f_c - 1/2` inside c plus `f_a` into a (exact for an interface normal to the
    /// line of centres), kept away from zero so the coefficient stays bounded.
    #[inline]
    fn interface_distance(&self, c: usize, a: usize) -> f64 {
        (self.fraction[c] - 0.5 + self.fraction[a]).clamp(self.cfg.numerics.theta_min, 1.0)
    }

    /// Solve for the pressure and make the velocity divergence-free in the wet cells.
    pub(super) fn project(&mut self, t: f64, h: f64) -> Result<(), FluidError> {
        let g = self.cfg.grid;
        let cells = g.cells;
        let ncell = g.cell_count();
        let cs = strides(cells);
        let nx = cells[0];
        let rho = self.cfg.physics.density;
        // The unknowns are a pattern of cells covering the wet ones with a margin; cells of
        // the pattern that are not wet get the identity row p = 0. The symbolic analysis
        // then survives the free surface moving by a cell, and is redone only when a wet
        // cell leaves the pattern or the pattern has grown far larger than the water.
        // The wet cells are in the band; the pressure is 0 but in the cells of the pattern,
        // which were in the band before.
        let mut wet_count = 0;
        let mut escaped = false;
        for (start, _, lo, hi) in band::spans(cells, &self.band.cells) {
            for k in start + lo..start + hi {
                if self.wet[k] {
                    wet_count += 1;
                    escaped |= !self.in_pattern[k];
                }
            }
        }
        if wet_count == 0 {
            band::fill(&mut self.pressure, &self.prev_band.cells, nx, 0.0);
            return Ok(());
        }
        // The slack: four layers of cells across each axis (4 (nx + nz) in 2D).
        let slack: usize = 4 * (0..D).map(|a| ncell / cells[a]).sum::<usize>();
        if escaped || self.wet_list.len() > 2 * wet_count + slack {
            // The new pattern (the wet cells and their neighbours) is in the band: clear
            // the old one, then visit the band in grid order.
            for &k in &self.wet_list {
                self.in_pattern[k as usize] = false;
                self.unknown[k as usize] = u32::MAX;
            }
            self.wet_list.clear();
            for (start, mut idx, lo, hi) in band::spans(cells, &self.band.cells) {
                for i in lo..hi {
                    idx[0] = i;
                    let k = start + i;
                    let mut near = self.wet[k];
                    for a in 0..D {
                        near = near
                            || (idx[a] > 0 && self.wet[k - cs[a]])
                            || (idx[a] + 1 < cells[a] && self.wet[k + cs[a]]);
                    }
                    if near && !self.solid[k] {
                        self.in_pattern[k] = true;
                        self.unknown[k] = self.wet_list.len() as u32;
                        self.wet_list.push(k as u32);
                    }
                }
            }
            self.update_pattern_spans();
        }
        let m = self.wet_list.len();
        self.csc.clear();
        self.rhs.clear();
        let inverse_square: [f64; D] = std::array::from_fn(|a| 1.0 / (g.spacing[a] * g.spacing[a]));
        for r in 0..m {
            let k = self.wet_list[r] as usize;
            let idx = g.cell_multi_index(k);
            let mut diag = 0.0;
            // The entries below the diagonal: towards the next cell along each axis.
            let mut lower: [(usize, f64); D] = [(usize::MAX, 0.0); D];
            if !self.wet[k] {
                // Identity row, with explicit zeros towards later pattern neighbours.
                self.rhs.push(0.0);
                diag = 1.0;
                for a in 0..D {
                    if idx[a] + 1 < cells[a] && self.in_pattern[k + cs[a]] {
                        lower[a] = (self.unknown[k + cs[a]] as usize, 0.0);
                    }
                }
            } else {
                let lo: [usize; D] = std::array::from_fn(|a| self.face_at(a, idx));
                let step: [usize; D] = std::array::from_fn(|a| self.face_strides[a][a]);
                let mut div = (self.u[0][lo[0] + step[0]] - self.u[0][lo[0]]) / g.spacing[0];
                for a in 1..D {
                    div += (self.u[a][lo[a] + step[a]] - self.u[a][lo[a]]) / g.spacing[a];
                }
                self.rhs.push(-rho / h * div);
                for a in 0..D {
                    let mut up = idx;
                    up[a] += 1;
                    // (face, neighbour cell, coefficient without the interface distance)
                    let sides = [
                        (
                            lo[a],
                            (idx[a] > 0).then(|| k - cs[a]),
                            self.beta[a][lo[a]] * self.face_porosity(a, idx) * inverse_square[a],
                            false,
                        ),
                        (
                            lo[a] + step[a],
                            (idx[a] + 1 < cells[a]).then(|| k + cs[a]),
                            self.beta[a][lo[a] + step[a]]
                                * self.face_porosity(a, up)
                                * inverse_square[a],
                            true,
                        ),
                    ];
                    for (f, nb, w, upper) in sides {
                        match self.faces[a][f] {
                            Face::Wall(_) | Face::Inlet(_) | Face::Inflow(_) => {}
                            Face::Outflow => diag += w / 0.5,
                            Face::Interior => {
                                let Some(nb) = nb else { continue };
                                let later = upper && self.in_pattern[nb];
                                if self.wet[nb] {
                                    diag += w;
                                    if later {
                                        lower[a] = (self.unknown[nb] as usize, -w);
                                    }
                                } else {
                                    diag += w / self.interface_distance(k, nb);
                                    if later {
                                        lower[a] = (self.unknown[nb] as usize, 0.0);
                                    }
                                }
                            }
                        }
                    }
                }
            }
            self.csc.row_idx.push(r);
            self.csc.values.push(diag);
            for (row, v) in lower {
                if row != usize::MAX {
                    self.csc.row_idx.push(row);
                    self.csc.values.push(v);
                }
            }
            self.csc.col_ptr.push(self.csc.row_idx.len());
        }
        // The multigrid starts from the previous pressure (0 in cells that were not wet);
        // cells of the pattern that are not wet now start at, and are written as, 0.
        let p_previous = &self.pressure;
        let wet = &self.wet;
        self.guess.clear();
        self.guess.extend(self.wet_list.iter().map(|&k| {
            if wet[k as usize] {
                p_previous[k as usize]
            } else {
                0.0
            }
        }));
        band::fill(&mut self.pressure, &self.prev_band.cells, nx, 0.0);
        let rhs = std::mem::take(&mut self.rhs);
        let solved = self
            .pressure_solver
            .solve(&self.wet_list, &self.csc, &rhs, &mut self.guess);
        if let Err(reason) = solved {
            let k = self.wet.iter().position(|&w| w).unwrap_or(0);
            self.rhs = rhs;
            return Err(FluidError::PressureSolve {
                t,
                wet_cells: wet_count,
                cell: self.cell_place(k).0,
                reason: reason.to_string(),
            });
        }
        let every_pattern_cell = self.pressure_solver.method() == PressureMethod::Cholesky;
        for r in 0..m {
            let k = self.wet_list[r] as usize;
            // The Cholesky's identity rows come out exactly 0; CG's only to its tolerance.
            if every_pattern_cell || self.wet[k] {
                self.pressure[k] = self.guess[r];
            }
        }
        self.rhs = rhs;
        // Velocity correction on every face touching a wet cell.
        let c = h / rho;
        for a in 0..D {
            let shape = g.face_shape(a);
            let d = g.spacing[a];
            let (sa, na) = (self.cell_strides[a], g.cells[a]);
            // Line by line, the cells beside a face from the line's first cell (see
            // `lines`): the same faces in the same order as a flat loop.
            for (start, mut idx, lo, hi) in band::spans(shape, &self.band.faces[a]) {
                let k0 = self.cell_at(idx);
                for i in lo..hi {
                    idx[0] = i;
                    let (f, k) = (start + i, k0 + i);
                    let (l, r) = ((idx[a] > 0).then(|| k - sa), (idx[a] < na).then_some(k));
                    let p = &self.pressure;
                    let wl = l.is_some_and(|q| self.wet[q]);
                    let wr = r.is_some_and(|q| self.wet[q]);
                    let grad = match (self.faces[a][f], l, r) {
                        (Face::Interior, Some(l), Some(r)) => match (wl, wr) {
                            (true, true) => (p[r] - p[l]) / d,
                            (true, false) => -p[l] / (self.interface_distance(l, r) * d),
                            (false, true) => p[r] / (self.interface_distance(r, l) * d),
                            (false, false) => continue,
                        },
                        (Face::Outflow, Some(l), None) if wl => -p[l] / (0.5 * d),
                        (Face::Outflow, None, Some(r)) if wr => p[r] / (0.5 * d),
                        _ => continue,
                    };
                    let du = c * self.beta[a][f] * self.porosity_between((l, r)) * grad;
                    self.u[a][f] -= du;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{box_solver, mark_wet, obstacle, random_porosity, Random};
    use super::super::{Physics, SideCondition};
    use super::*;

    /// Largest |div u| over the wet cells [1/s].
    fn largest_wet_divergence(s: &FluidSolver) -> f64 {
        let [nx, nz] = s.cfg.grid.cells;
        let [dx, dz] = s.cfg.grid.spacing;
        let mut worst: f64 = 0.0;
        for j in 0..nz {
            for i in 0..nx {
                let k = i + nx * j;
                if s.wet[k] {
                    let fx = i + (nx + 1) * j;
                    let div =
                        (s.u[0][fx + 1] - s.u[0][fx]) / dx + (s.u[1][k + nx] - s.u[1][k]) / dz;
                    worst = worst.max(div.abs());
                }
            }
        }
        worst
    }

    #[test]
    fn the_projection_leaves_the_wet_cells_divergence_free() {
        // Random porosity, random resistance factors beta, an obstacle in the water, a
        // free surface at a random height in each column (partial cells: the ghost-fluid
        // distance), and a random predicted velocity: after the projection every wet cell's
        // net Darcy flux vanishes to the round-off of the Cholesky solve.
        let mut s = box_solver(
            12,
            8,
            SideCondition::Outflow,
            Physics::default(),
            vec![obstacle()],
        );
        let mut rng = Random::new(23);
        random_porosity(&mut s, &mut rng);
        let [nx, nz] = s.cfg.grid.cells;
        for i in 0..nx {
            let level = rng.between(2.5, 6.5);
            for j in 0..nz {
                let k = i + nx * j;
                if !s.solid[k] {
                    s.fraction[k] = (level - j as f64).clamp(0.0, 1.0);
                }
            }
        }
        mark_wet(&mut s);
        let [ux, uz] = &mut s.u;
        for u in ux.iter_mut().chain(uz.iter_mut()) {
            *u = rng.between(-0.05, 0.05);
        }
        let [bx, bz] = &mut s.beta;
        for b in bx.iter_mut().chain(bz.iter_mut()) {
            *b = rng.between(0.2, 1.0);
        }
        s.set_boundary_velocities(0.0);
        let before = largest_wet_divergence(&s);
        s.project(0.0, 0.01).expect("pressure solve");
        let after = largest_wet_divergence(&s);
        // Before: about |u| / dx = 0.5 1/s. After: the solve is backward stable, so the
        // residual is a few ulps of the largest flux term (|u| / dx), 1e-12 of it leaves
        // three orders of margin for the conditioning of a 70-unknown system.
        assert!(before > 0.1, "a vacuous test: divergence {before} before");
        assert!(
            after < 1e-12 * 0.05 / 0.1,
            "divergence {after:e} 1/s left in a wet cell"
        );
        assert!(s.pressure.iter().all(|p| p.is_finite()));
        for k in 0..s.pressure.len() {
            if !s.wet[k] {
                assert_eq!(s.pressure[k], 0.0, "pressure in dry cell {k}");
            }
        }
    }

    #[test]
    fn still_water_under_a_level_surface_gets_the_hydrostatic_pressure_exactly() {
        // Water up to the face z = 0.4 m over random porosity; the predictor's gravity
        // velocity u*_z = h n_f g on the faces between wet cells. The projection must give
        // p = rho g (0.4 - z) at the centres and bring the water back to rest: the porosity
        // cancels face by face, and the ghost-fluid distance of a full cell under an empty
        // one is half a cell (the interface on the face).
        let physics = Physics {
            resistance: crate::resistance::ResistanceLaw::None,
            ..Physics::default()
        };
        let mut s = box_solver(12, 8, SideCondition::Outflow, physics, vec![]);
        let mut rng = Random::new(5);
        random_porosity(&mut s, &mut rng);
        let [nx, _] = s.cfg.grid.cells;
        let dz = s.cfg.grid.spacing[1];
        for k in 0..4 * nx {
            s.fraction[k] = 1.0;
        }
        mark_wet(&mut s);
        let h = 0.01;
        let g = physics.gravity[1];
        for j in 1..=4 {
            for i in 0..nx {
                s.u[1][i + nx * j] = h * s.face_porosity(1, [i, j]) * g;
            }
        }
        s.project(0.0, h).expect("pressure solve");
        let rho_g = physics.density * g.abs();
        for j in 0..4 {
            for i in 0..nx {
                let exact = rho_g * (0.4 - (j as f64 + 0.5) * dz);
                let p = s.pressure[i + nx * j];
                assert!(
                    (p - exact).abs() < 1e-12 * rho_g,
                    "cell ({i}, {j}): {p} against {exact}"
                );
            }
        }
        let speed = s.u[0]
            .iter()
            .chain(&s.u[1])
            .fold(0.0f64, |m, u| m.max(u.abs()));
        assert!(speed < 1e-14, "water not at rest: {speed:e} m/s");
    }
}
