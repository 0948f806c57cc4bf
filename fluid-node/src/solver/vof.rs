//! Step 5 of a sub-step: the volume fraction advected with the Darcy flux (directionally
//! split donor-acceptor fluxes, Weymouth-Yue divergence correction), conserving
//! `sum n f V` to round-off; what clipping f into [0, 1] adds or removes is measured.

use super::band::{self, Span};
use super::{multi_index, take_arrays, Face, FluidSolver, WET_THRESHOLD};
use rayon::prelude::*;

impl<const D: usize> FluidSolver<D> {
    /// The axis the interface normal points most along in cell `idx`, from the Youngs
    /// gradient of f (weights 1, 2, 1 across each transverse axis); ties go to z.
    fn normal_axis(&self, idx: [usize; D]) -> usize {
        let g = &self.cfg.grid;
        let cells = g.cells;
        let fc = self.fraction[self.cell_at(idx)];
        // f at an offset (x, z, y): in the section the cell's own beyond the box and in
        // obstacles (the 2D rule); across the width the side walls mirror it.
        let at = |ox: isize, oz: isize, oy: isize| -> f64 {
            let x = idx[0] as isize + ox;
            let z = idx[D - 1] as isize + oz;
            if x < 0 || z < 0 || x >= cells[0] as isize || z >= cells[D - 1] as isize {
                return fc;
            }
            let mut c = idx;
            c[0] = x as usize;
            c[D - 1] = z as usize;
            if D == 3 {
                c[1] = (idx[1] as isize + oy).clamp(0, cells[1] as isize - 1) as usize;
            }
            let k = self.cell_at(c);
            if self.solid[k] {
                fc
            } else {
                self.fraction[k]
            }
        };
        // Across the width the three values combine as (f_-1 + f_+1) + 2 f_0: exactly
        // 4 f for a flow uniform in y, so an extruded 2D flow takes the 2D decisions.
        let v = |ox: isize, oz: isize| -> f64 {
            if D == 3 {
                (at(ox, oz, -1) + at(ox, oz, 1)) + 2.0 * at(ox, oz, 0)
            } else {
                at(ox, oz, 0)
            }
        };
        let gx = (v(1, -1) + 2.0 * v(1, 0) + v(1, 1) - v(-1, -1) - 2.0 * v(-1, 0) - v(-1, 1))
            / g.spacing[0];
        let gz = (v(-1, 1) + 2.0 * v(0, 1) + v(1, 1) - v(-1, -1) - 2.0 * v(0, -1) - v(1, -1))
            / g.spacing[D - 1];
        let mut best = (0, gx.abs());
        if D == 3 {
            let mut gy = 0.0;
            for oz in -1..=1isize {
                for ox in -1..=1isize {
                    let w = if ox == 0 { 2.0 } else { 1.0 } * if oz == 0 { 2.0 } else { 1.0 };
                    gy += w * (at(ox, oz, 1) - at(ox, oz, -1));
                }
            }
            let gy = (gy / g.spacing[1]).abs();
            if gy >= best.1 {
                best = (1, gy);
            }
        }
        if gz.abs() >= best.1 {
            D - 1
        } else {
            best.0
        }
    }

    /// Donor-acceptor water flux [m^3 per metre of width in 2D, m^3 in 3D] from donor d
    /// to acceptor a through a face carrying the volume `v` (|u| h A) in a sweep along
    /// `axis`.
    #[inline]
    fn donor_acceptor(
        &self,
        (d, donor): (usize, [usize; D]),
        a: usize,
        v: f64,
        axis: usize,
        vol: f64,
    ) -> f64 {
        let (fd, fa) = (self.fraction[d], self.fraction[a]);
        if fd.to_bits() == 0 {
            // A dry donor gives nothing: `(..).min(water = +0).max(0)` below is +0 whatever
            // the rest (the interface normal is not needed).
            return 0.0;
        }
        // Interface across the flux: take the acceptor's fraction, so the donor fills up
        // before passing water on (Hirt and Nichols 1981); otherwise the donor's. Where
        // the two are equal (inside the water) the choice, and so the normal, is moot.
        let f_ad = if fd.to_bits() == fa.to_bits() || self.normal_axis(donor) != axis {
            fd
        } else {
            fa
        };
        let nd = self.porosity[d];
        let water = nd * fd * vol;
        let air = nd * (1.0 - fd) * vol;
        let extra = ((1.0 - f_ad) * v - air).max(0.0);
        (f_ad * v + extra).min(water).max(0.0)
    }

    /// Advect f with the Darcy flux, one sweep per axis (x first on even sub-steps, z
    /// first on odd ones), conserving sum n f V. Only the band moves (module `band`): its
    /// faces carry every flux, its cells receive every change.
    pub(super) fn advect_fraction(&mut self, h: f64) {
        let g = self.cfg.grid;
        let cells = g.cells;
        let nx = cells[0];
        let vol = g.cell_volume();
        // Face areas: the product of the other spacings (dz and dx in 2D).
        let area: [f64; D] = std::array::from_fn(|a| {
            let mut product: Option<f64> = None;
            for b in 0..D {
                if b != a {
                    product = Some(product.map_or(g.spacing[b], |p| p * g.spacing[b]));
                }
            }
            product.unwrap_or(1.0)
        });
        let mut flux = take_arrays(&mut self.flux);
        let mut change = std::mem::take(&mut self.change);
        let mut indicator = std::mem::take(&mut self.indicator);
        // Weymouth-Yue: the cell indicator is frozen over all sweeps so the divergence
        // terms sum to the (zero) full divergence.
        for (start, _, lo, hi) in band::spans(cells, &self.band.cells) {
            for k in start + lo..start + hi {
                indicator[k] = if self.fraction[k] >= WET_THRESHOLD {
                    1.0
                } else {
                    0.0
                };
            }
        }
        let forward = self.substeps.is_multiple_of(2);
        for pass in 0..D {
            let axis = if forward { pass } else { D - 1 - pass };
            let na = g.cells[axis];
            let shape = g.face_shape(axis);
            let step = self.face_strides[axis][axis];
            let this = &*self;
            let line = shape[0];
            let face_spans: &[Span] = &this.band.faces[axis];
            let line_of = |(l, (row, span)): (usize, (&mut [f64], &Span))| {
                if span.is_empty() {
                    return;
                }
                let mut idx = multi_index(shape, l * line);
                let (lo, hi) = (span.lo as usize, span.hi as usize);
                for (i, out) in row[..hi].iter_mut().enumerate().skip(lo) {
                    idx[0] = i;
                    let f = l * line + i;
                    let u = this.u[axis][f];
                    let v = u.abs() * h * area[axis];
                    *out = match this.faces[axis][f] {
                        Face::Wall(_) => 0.0,
                        Face::Inlet(_) | Face::Inflow(_) => u * h * area[axis],
                        Face::Outflow => {
                            let (below, above) = this.face_cells(axis, idx);
                            match (below, above) {
                                (Some(d), None) if u > 0.0 => (this.fraction[d] * v)
                                    .min(this.porosity[d] * this.fraction[d] * vol),
                                (None, Some(d)) if u < 0.0 => -(this.fraction[d] * v)
                                    .min(this.porosity[d] * this.fraction[d] * vol),
                                _ => 0.0,
                            }
                        }
                        Face::Interior => match this.face_cells(axis, idx) {
                            (Some(l), Some(r)) if u > 0.0 => {
                                let mut below = idx;
                                below[axis] -= 1;
                                this.donor_acceptor((l, below), r, v, axis, vol)
                            }
                            (Some(l), Some(r)) if u < 0.0 => {
                                -this.donor_acceptor((r, idx), l, v, axis, vol)
                            }
                            _ => 0.0,
                        },
                    };
                }
            };
            // Small bands stay on this thread (see the predictor).
            if band::total(face_spans) >= band::PARALLEL_FACES {
                flux[axis]
                    .par_chunks_mut(line)
                    .zip(face_spans.par_iter())
                    .enumerate()
                    .for_each(line_of);
            } else {
                flux[axis]
                    .chunks_mut(line)
                    .zip(face_spans.iter())
                    .enumerate()
                    .for_each(line_of);
            }
            let sa = self.cell_strides[axis];
            let fluxes = &flux[axis];
            for (start, mut idx, lo, hi) in band::spans(shape, &self.band.faces[axis]) {
                let k0 = self.cell_at(idx);
                for i in lo..hi {
                    idx[0] = i;
                    let (f, k) = (start + i, k0 + i);
                    let q = fluxes[f];
                    let upper_side = idx[axis] == na;
                    match self.faces[axis][f] {
                        Face::Inlet(_) | Face::Inflow(_) => {
                            self.balance.inflow += if upper_side { -q } else { q }
                        }
                        Face::Outflow => self.balance.outflow += if upper_side { q } else { -q },
                        _ => {}
                    }
                    if idx[axis] > 0 {
                        change[k - sa] -= q;
                    }
                    if idx[axis] < na {
                        change[k] += q;
                    }
                }
            }
            // The divergence terms of the cells under the indicator (a line of cells has
            // its lower faces consecutive, stride 1 along x).
            let ua = &self.u[axis];
            for (start, cell, lo, hi) in band::spans(cells, &self.band.cells) {
                let lo0 = self.face_at(axis, cell);
                for i in lo..hi {
                    let k = start + i;
                    if indicator[k] == 0.0 {
                        continue;
                    }
                    let face = lo0 + i;
                    let div = (ua[face + step] - ua[face]) * h * area[axis];
                    change[k] += indicator[k] * div;
                }
            }
            for (start, _, lo, hi) in band::spans(cells, &self.band.cells) {
                for k in start + lo..start + hi {
                    if self.solid[k] {
                        continue;
                    }
                    self.fraction[k] += change[k] / (self.porosity[k] * vol);
                }
            }
            band::fill(&mut change, &self.band.cells, nx, 0.0);
            band::fill(&mut flux[axis], &self.band.faces[axis], line, 0.0);
        }
        // Clip into [0, 1]; what that adds or removes is the scheme's volume error.
        let mut clipped = 0.0;
        for (start, _, lo, hi) in band::spans(cells, &self.band.cells) {
            for k in start + lo..start + hi {
                let f = self.fraction[k];
                let c = if f < 1e-12 { 0.0 } else { f.min(1.0) };
                if c != f {
                    clipped += (c - f) * self.porosity[k] * vol;
                    self.fraction[k] = c;
                }
            }
        }
        self.balance.clipping += clipped;
        self.flux = flux;
        self.change = change;
        self.indicator = indicator;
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
                s.u[0][i + (nx + 1) * j] = (psi[node(i, j + 1)] - psi[node(i, j)]) / dz;
            }
        }
        for j in 0..=nz {
            for i in 0..nx {
                s.u[1][i + nx * j] = -(psi[node(i + 1, j)] - psi[node(i, j)]) / dx;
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
            s.u[1][5 + nx * j] = 0.01;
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
