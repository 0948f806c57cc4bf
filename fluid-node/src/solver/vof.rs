//! Step 5 of a sub-step: the volume fraction advected with the Darcy flux (directionally
//! split donor-acceptor fluxes, Weymouth-Yue divergence correction), conserving
//! `sum n f V` to round-off; what clipping f into [0, 1] adds or removes is measured.

use super::{Face, FluidSolver, WET_THRESHOLD};
use rayon::prelude::*;

impl FluidSolver {
    /// Interface normal in a cell from the Youngs (3 x 3) gradient of f: true when it points
    /// mostly along x.
    fn normal_is_along_x(&self, i: usize, j: usize) -> bool {
        let [nx, nz] = self.cfg.grid.cells;
        let [dx, dz] = self.cfg.grid.spacing;
        let fc = self.fraction[i + nx * j];
        let f = |ii: isize, jj: isize| -> f64 {
            if ii < 0 || jj < 0 || ii >= nx as isize || jj >= nz as isize {
                return fc;
            }
            let k = ii as usize + nx * jj as usize;
            if self.solid[k] {
                fc
            } else {
                self.fraction[k]
            }
        };
        let (ii, jj) = (i as isize, j as isize);
        let gx = (f(ii + 1, jj - 1) + 2.0 * f(ii + 1, jj) + f(ii + 1, jj + 1)
            - f(ii - 1, jj - 1)
            - 2.0 * f(ii - 1, jj)
            - f(ii - 1, jj + 1))
            / dx;
        let gz = (f(ii - 1, jj + 1) + 2.0 * f(ii, jj + 1) + f(ii + 1, jj + 1)
            - f(ii - 1, jj - 1)
            - 2.0 * f(ii, jj - 1)
            - f(ii + 1, jj - 1))
            / dz;
        gx.abs() > gz.abs()
    }

    /// Donor-acceptor water flux [m^3/m] from donor d to acceptor a through a face carrying
    /// the volume `v` (|u| h A) in a sweep along x (`along_x`) or z.
    #[inline]
    fn donor_acceptor(&self, d: usize, a: usize, v: f64, along_x: bool, vol: f64) -> f64 {
        let nx = self.cfg.grid.cells[0];
        let (fd, fa) = (self.fraction[d], self.fraction[a]);
        let normal_along_sweep = self.normal_is_along_x(d % nx, d / nx) == along_x;
        // Interface across the flux: take the acceptor's fraction, so the donor fills up
        // before passing water on (Hirt and Nichols 1981); otherwise the donor's.
        let f_ad = if normal_along_sweep { fa } else { fd };
        let nd = self.porosity[d];
        let water = nd * fd * vol;
        let air = nd * (1.0 - fd) * vol;
        let extra = ((1.0 - f_ad) * v - air).max(0.0);
        (f_ad * v + extra).min(water).max(0.0)
    }

    /// Advect f with the Darcy flux, x then z (alternating), conserving sum n f V.
    pub(super) fn advect_fraction(&mut self, h: f64) {
        let g = self.cfg.grid;
        let [nx, nz] = g.cells;
        // Active rows only (see `active_rows`); the cell updates reach one row further so
        // that no flux across the top active face can be dropped.
        let rows = self.active_rows;
        let ncell = nx * (rows + 1).min(nz);
        let [dx, dz] = g.spacing;
        let vol = g.cell_volume();
        // Weymouth-Yue: the cell indicator is frozen over both sweeps so the divergence terms
        // sum to the (zero) full divergence.
        let indicator: Vec<f64> = self
            .fraction
            .iter()
            .map(|&f| if f >= WET_THRESHOLD { 1.0 } else { 0.0 })
            .collect();
        let x_first = self.substeps.is_multiple_of(2);
        for pass in 0..2 {
            let along_x = (pass == 0) == x_first;
            let mut change = vec![0.0; nx * nz];
            if along_x {
                let mut flux = vec![0.0; self.ux.len()];
                flux.par_chunks_mut(nx + 1)
                    .take(rows)
                    .enumerate()
                    .for_each(|(j, row)| {
                        for (i, out) in row.iter_mut().enumerate() {
                            let f = i + (nx + 1) * j;
                            let u = self.ux[f];
                            let v = u.abs() * h * dz;
                            *out = match self.xface[f] {
                                Face::Wall(_) => 0.0,
                                Face::Inlet(_) => u * h * dz,
                                Face::Outflow => {
                                    if i == nx && u > 0.0 {
                                        let d = nx - 1 + nx * j;
                                        (self.fraction[d] * v)
                                            .min(self.porosity[d] * self.fraction[d] * vol)
                                    } else if i == 0 && u < 0.0 {
                                        let d = nx * j;
                                        -(self.fraction[d] * v)
                                            .min(self.porosity[d] * self.fraction[d] * vol)
                                    } else {
                                        0.0
                                    }
                                }
                                Face::Interior => {
                                    let (l, r) = (i - 1 + nx * j, i + nx * j);
                                    if u > 0.0 {
                                        self.donor_acceptor(l, r, v, true, vol)
                                    } else if u < 0.0 {
                                        -self.donor_acceptor(r, l, v, true, vol)
                                    } else {
                                        0.0
                                    }
                                }
                            };
                        }
                    });
                for j in 0..rows {
                    for i in 0..=nx {
                        let f = i + (nx + 1) * j;
                        let q = flux[f];
                        match self.xface[f] {
                            Face::Inlet(_) => self.balance.inflow += q,
                            Face::Outflow => self.balance.outflow += if i == nx { q } else { -q },
                            _ => {}
                        }
                        if i > 0 {
                            change[i - 1 + nx * j] -= q;
                        }
                        if i < nx {
                            change[i + nx * j] += q;
                        }
                    }
                }
                for j in 0..rows {
                    for i in 0..nx {
                        let k = i + nx * j;
                        let div = (self.ux[k + j + 1] - self.ux[k + j]) * h * dz;
                        change[k] += indicator[k] * div;
                    }
                }
            } else {
                let mut flux = vec![0.0; self.uz.len()];
                flux.par_chunks_mut(nx)
                    .take(rows + 1)
                    .enumerate()
                    .for_each(|(j, row)| {
                        for (i, out) in row.iter_mut().enumerate() {
                            let f = i + nx * j;
                            let u = self.uz[f];
                            let v = u.abs() * h * dx;
                            *out = match self.zface[f] {
                                Face::Wall(_) => 0.0,
                                Face::Inlet(_) => u * h * dx,
                                Face::Outflow => {
                                    if j == nz && u > 0.0 {
                                        let d = i + nx * (nz - 1);
                                        (self.fraction[d] * v)
                                            .min(self.porosity[d] * self.fraction[d] * vol)
                                    } else if j == 0 && u < 0.0 {
                                        let d = i;
                                        -(self.fraction[d] * v)
                                            .min(self.porosity[d] * self.fraction[d] * vol)
                                    } else {
                                        0.0
                                    }
                                }
                                Face::Interior => {
                                    let (b, a) = (i + nx * (j - 1), i + nx * j);
                                    if u > 0.0 {
                                        self.donor_acceptor(b, a, v, false, vol)
                                    } else if u < 0.0 {
                                        -self.donor_acceptor(a, b, v, false, vol)
                                    } else {
                                        0.0
                                    }
                                }
                            };
                        }
                    });
                for j in 0..=rows {
                    for i in 0..nx {
                        let f = i + nx * j;
                        let q = flux[f];
                        match self.zface[f] {
                            Face::Inlet(_) => self.balance.inflow += q,
                            Face::Outflow => self.balance.outflow += if j == nz { q } else { -q },
                            _ => {}
                        }
                        if j > 0 {
                            change[i + nx * (j - 1)] -= q;
                        }
                        if j < nz {
                            change[i + nx * j] += q;
                        }
                    }
                }
                for k in 0..ncell {
                    let div = (self.uz[k + nx] - self.uz[k]) * h * dx;
                    change[k] += indicator[k] * div;
                }
            }
            for k in 0..ncell {
                if self.solid[k] {
                    continue;
                }
                self.fraction[k] += change[k] / (self.porosity[k] * vol);
            }
        }
        // Clip into [0, 1]; what that adds or removes is the scheme's volume error.
        let mut clipped = 0.0;
        for k in 0..ncell {
            let f = self.fraction[k];
            let c = if f < 1e-12 { 0.0 } else { f.min(1.0) };
            if c != f {
                clipped += (c - f) * self.porosity[k] * vol;
                self.fraction[k] = c;
            }
        }
        self.balance.clipping += clipped;
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{box_solver, obstacle, random_porosity, Random};
    use super::super::{Physics, SideCondition, WallKind};
    use super::*;

    /// A discretely divergence-free Darcy field from a random stream function on the nodes,
    /// zero on the box walls and on the nodes of obstacle cells (so every wall face carries
    /// nothing): `u_x = d psi / dz`, `u_z = -d psi / dx` make each cell's face sum vanish.
    fn stream_function_velocity(s: &mut FluidSolver, rng: &mut Random, amplitude: f64) {
        let g = s.cfg.grid;
        let [nx, nz] = g.cells;
        let [dx, dz] = g.spacing;
        let node = |i: usize, j: usize| i + (nx + 1) * j;
        let mut psi = vec![0.0; (nx + 1) * (nz + 1)];
        for j in 1..nz {
            for i in 1..nx {
                let touches_solid = [(i - 1, j - 1), (i, j - 1), (i - 1, j), (i, j)]
                    .iter()
                    .any(|&(a, b)| s.solid[a + nx * b]);
                if !touches_solid {
                    psi[node(i, j)] = amplitude * rng.between(-1.0, 1.0);
                }
            }
        }
        for j in 0..nz {
            for i in 0..=nx {
                s.ux[i + (nx + 1) * j] = (psi[node(i, j + 1)] - psi[node(i, j)]) / dz;
            }
        }
        for j in 0..=nz {
            for i in 0..nx {
                s.uz[i + nx * j] = -(psi[node(i + 1, j)] - psi[node(i, j)]) / dx;
            }
        }
    }

    #[test]
    fn vof_fluxes_conserve_the_stored_water_to_round_off_on_a_random_field() {
        // A closed box (walls on every side, an obstacle inside), random porosity, a random
        // volume fraction with empty and full cells among partial ones, and a random
        // divergence-free velocity: twenty sweeps (both orders) move water about, and
        // sum n f V changes only by what the clipping reports.
        let wall = SideCondition::Wall(WallKind::Slip);
        let mut s = box_solver(12, 8, wall, Physics::default(), vec![obstacle()]);
        let mut rng = Random::new(22);
        random_porosity(&mut s, &mut rng);
        for k in 0..s.fraction.len() {
            let r = rng.next();
            s.fraction[k] = if s.solid[k] || r < 0.2 {
                0.0
            } else if r > 0.8 {
                1.0
            } else {
                rng.next()
            };
        }
        s.restart_balance();
        let stored0 = s.stored_volume();
        // psi up to 2e-3 m2/s: face speeds up to 0.04 m/s, a Courant number (with n >= 0.3)
        // of at most 0.27 at h = 0.2 s.
        stream_function_velocity(&mut s, &mut rng, 2e-3);
        let h = 0.2;
        let mut moved = 0.0;
        for step in 0..20 {
            let before = s.fraction.clone();
            s.advect_fraction(h);
            s.substeps += 1;
            moved += before
                .iter()
                .zip(&s.fraction)
                .map(|(a, b)| (a - b).abs())
                .sum::<f64>();
            let drift = s.stored_volume() - stored0 - s.balance.clipping;
            // Round-off: each cell update adds a relative error of about 1e-16 of the
            // stored water (0.3 m3/m here), so 1e-14 allows a hundred updates' worth;
            // one mis-booked face flux (1e-4 m3/m at these speeds) is ten orders larger.
            assert!(
                drift.abs() < 1e-14 * stored0.max(1.0),
                "sweep {step}: stored water drifted by {drift:e} m3/m (clipping {:e})",
                s.balance.clipping
            );
        }
        assert!(
            moved > 1.0,
            "the field barely moved ({moved}): a vacuous test"
        );
        assert_eq!((s.balance.inflow, s.balance.outflow), (0.0, 0.0));
        for (k, &f) in s.fraction.iter().enumerate() {
            assert!(
                (0.0..=1.0).contains(&f),
                "f = {f} at cell {k} after clipping"
            );
            if s.solid[k] {
                assert_eq!(f, 0.0, "water entered obstacle cell {k}");
            }
        }
    }

    #[test]
    fn water_leaving_through_an_outflow_face_is_booked_as_outflow() {
        // Open top, a uniform upward flux through a full column: what crosses the top face
        // is outflow, and stored + outflow is conserved.
        let mut s = box_solver(12, 8, SideCondition::Outflow, Physics::default(), vec![]);
        let [nx, nz] = s.cfg.grid.cells;
        for j in 0..nz {
            s.fraction[5 + nx * j] = 1.0;
        }
        for j in 0..=nz {
            s.uz[5 + nx * j] = 0.01;
        }
        s.restart_balance();
        let stored0 = s.stored_volume();
        s.advect_fraction(0.5);
        // The top face carries u h dx = 0.01 * 0.5 * 0.1 = 5e-4 m3/m (f = 1 donor).
        assert!((s.balance.outflow - 5e-4).abs() < 1e-18 + 1e-15 * 5e-4);
        let closure = s.stored_volume() + s.balance.outflow - s.balance.clipping - stored0;
        assert!(closure.abs() < 1e-15, "closure {closure:e}");
    }
}
