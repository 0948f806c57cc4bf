//! Steps 1 and 2 of a sub-step: the explicit momentum predictor (advection with the pore
//! velocity u/n, viscous diffusion, gravity n g) and the point-implicit resistance.

use super::band::{self, Span};
use super::{multi_index, take_arrays, Face, FluidSolver, SideCondition, WallKind};
use rayon::prelude::*;

/// Upwind derivative of u along one direction with a minmod-limited linear reconstruction
/// (MUSCL): second order where u is smooth, first-order upwind at extrema, so the explicit
/// update stays bounded under the CFL limit. `u` holds the values at offsets -2..=2, `v` is
/// the advecting pore velocity, `h` the spacing.
#[inline]
fn limited_derivative(u: [f64; 5], v: f64, h: f64) -> f64 {
    let minmod = |a: f64, b: f64| {
        if a * b <= 0.0 {
            0.0
        } else if a.abs() < b.abs() {
            a
        } else {
            b
        }
    };
    let [m2, m1, c, p1, p2] = u;
    if v > 0.0 {
        let right = c + 0.5 * minmod(p1 - c, c - m1);
        let left = m1 + 0.5 * minmod(c - m1, m1 - m2);
        (right - left) / h
    } else {
        let right = p1 - 0.5 * minmod(p2 - p1, p1 - c);
        let left = c - 0.5 * minmod(p1 - c, c - m1);
        (right - left) / h
    }
}

/// A line of the predictor's output: its number, its velocities and resistance factors,
/// and its span of the band.
type LineItem<'a> = (usize, ((&'a mut [f64], &'a mut [f64]), &'a Span));

impl<const D: usize> FluidSolver<D> {
    pub(super) fn set_boundary_velocities(&mut self, t: f64) {
        for a in 0..D {
            for &k in &self.fixed[a] {
                let k = k as usize;
                match self.faces[a][k] {
                    Face::Inlet(share) => self.u[a][k] = self.inlet_velocity(share, t),
                    Face::Inflow(v) => self.u[a][k] = v,
                    Face::Wall(_) => self.u[a][k] = 0.0,
                    _ => {}
                }
            }
        }
    }

    /// True when a face touches water (either adjacent cell has some): only those carry
    /// momentum; the rest are reset and later filled by extrapolation.
    #[inline]
    fn cell_has_water(&self, k: usize) -> bool {
        self.fraction[k] > 0.0
    }

    /// Ghost value of a tangential neighbour across a wall: slip mirrors the value (zero
    /// gradient), no-slip negates it (zero velocity on the wall).
    #[inline]
    fn ghost(u: f64, kind: Option<WallKind>) -> f64 {
        match kind {
            Some(WallKind::NoSlip) => -u,
            _ => u,
        }
    }

    /// The ghost rule of a side: a wall's own, mirrored at an outflow, negated at an
    /// inflow (no tangential velocity where the velocity is prescribed).
    fn side_wall(c: SideCondition) -> Option<WallKind> {
        match c {
            SideCondition::Wall(w) => Some(w),
            SideCondition::Outflow => None,
            SideCondition::Inflow(_) => Some(WallKind::NoSlip),
        }
    }

    /// The tangential ghost of `u` across the lower or upper box side of axis `b`, for a
    /// face at height `z` \[m\]: on the left side the inlet (no tangential velocity) and
    /// the outflow above a height (mirrored) come first.
    #[inline]
    fn side_ghost(&self, b: usize, upper: bool, u: f64, z: f64) -> f64 {
        let bd = &self.cfg.boundaries;
        if b == 0 && !upper {
            let inlet = bd.inlet.is_some_and(|(a0, a1)| z >= a0 && z <= a1);
            let outflow = bd.left_outflow_above.is_some_and(|za| z > za);
            if inlet {
                -u
            } else if outflow {
                u
            } else {
                Self::ghost(u, Self::side_wall(bd.left))
            }
        } else {
            Self::ghost(u, Self::side_wall(bd.side::<D>(b, upper)))
        }
    }

    /// Explicit momentum (advection with u/n, viscosity, gravity n g) and the point-implicit
    /// resistance on every face of the band (the others are at rest or fixed), into `u`;
    /// fills `beta`.
    pub(super) fn predictor(&mut self, h: f64) {
        // The output starts at rest everywhere (`u_next`'s invariant), beta at 1 but where
        // the band before left its values.
        let mut u_new = take_arrays(&mut self.u_next);
        let mut beta = take_arrays(&mut self.beta);
        for a in 0..D {
            let shape = self.cfg.grid.face_shape(a);
            let line = shape[0];
            band::fill(&mut beta[a], &self.prev_band.faces[a], line, 1.0);
            let this = &*self;
            let spans: &[Span] = &self.band.faces[a];
            let line_of = |(l, ((row, brow), span)): LineItem| {
                if span.is_empty() {
                    return;
                }
                let (lo, hi) = (span.lo as usize, span.hi as usize);
                let (row, brow) = (&mut row[..hi], &mut brow[..hi]);
                // x and z are constants (0 and D - 1): each gets its own inlined copy
                // of the line with the axis folded in, so the stencil's `b == axis`
                // and side tests are decided at compile time, as the 2D-only solver's
                // separate x and z loops were (only y, in 3D, stays a variable).
                if a == 0 {
                    this.predict_line(0, shape, l, lo, row, brow, h);
                } else if a == D - 1 {
                    this.predict_line(D - 1, shape, l, lo, row, brow, h);
                } else {
                    this.predict_line(a, shape, l, lo, row, brow, h);
                }
            };
            // Small bands stay on this thread: waking the pool costs more than it saves.
            if band::total(spans) >= band::PARALLEL_FACES {
                u_new[a]
                    .par_chunks_mut(line)
                    .zip(beta[a].par_chunks_mut(line))
                    .zip(spans.par_iter())
                    .enumerate()
                    .for_each(line_of);
            } else {
                u_new[a]
                    .chunks_mut(line)
                    .zip(beta[a].chunks_mut(line))
                    .zip(spans.iter())
                    .enumerate()
                    .for_each(line_of);
            }
        }
        self.beta = beta;
        // The old velocities become the next output: back to rest where they could move
        // (the band of the sub-step that made them).
        self.u_next = std::mem::replace(&mut self.u, u_new);
        for a in 0..D {
            let line = self.cfg.grid.face_shape(a)[0];
            band::fill(&mut self.u_next[a], &self.prev_band.faces[a], line, 0.0);
        }
    }

    /// The predicted velocities and resistance factors of line `l` (along x) of the faces
    /// normal to `axis` (face shape `shape`) from x index `lo` on, into `row` and `brow`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn predict_line(
        &self,
        axis: usize,
        shape: [usize; D],
        l: usize,
        lo: usize,
        row: &mut [f64],
        brow: &mut [f64],
        h: f64,
    ) {
        let line = shape[0];
        let mut idx = multi_index(shape, l * line);
        for (i, (v, b)) in row.iter_mut().zip(brow.iter_mut()).enumerate().skip(lo) {
            idx[0] = i;
            (*v, *b) = self.predict_face(axis, idx, l * line + i, h);
        }
    }

    /// The predicted velocity and the resistance factor beta of face `k` (multi-index
    /// `idx`) normal to `axis`.
    #[inline(always)]
    fn predict_face(&self, axis: usize, idx: [usize; D], k: usize, h: f64) -> (f64, f64) {
        let ua = &self.u[axis];
        if self.faces[axis][k].is_fixed() {
            return (ua[k], 1.0);
        }
        let cells = self.face_cells(axis, idx);
        let (below_cell, above_cell) = cells;
        let water = below_cell.is_some_and(|c| self.cell_has_water(c))
            || above_cell.is_some_and(|c| self.cell_has_water(c));
        if !water {
            return (0.0, 1.0);
        }
        let g = &self.cfg.grid;
        let ph = &self.cfg.physics;
        let nu = ph.viscosity / ph.density;
        let stride = self.face_strides[axis];
        let na = g.cells[axis];
        let u = ua[k];
        let n_f = self.porosity_between(cells);
        // Across an obstacle's wall face the tangential neighbour is this face's own value.
        let interior = idx[axis] > 0 && idx[axis] < na;
        let neighbour = |q: usize| match self.faces[axis][q] {
            Face::Wall(_) if interior => None,
            _ => Some(ua[q]),
        };
        let dz = g.spacing[D - 1];
        let z = if axis == D - 1 {
            g.origin[D - 1] + idx[D - 1] as f64 * dz
        } else {
            let z0 = g.origin[D - 1] + idx[D - 1] as f64 * dz;
            z0 + 0.5 * dz
        };
        // Per axis b: the five values around the face along b, the advecting pore velocity
        // along b, and the square of the transverse Darcy velocity (for |u|).
        let mut stencil = [[0.0; 5]; D];
        let mut pore_velocity = [0.0; D];
        let mut transverse_sq = [0.0; D];
        for b in 0..D {
            let s = stride[b];
            if b == axis {
                let west = if idx[b] == 0 { u } else { ua[k - s] };
                let east = if idx[b] == na { u } else { ua[k + s] };
                let west2 = if idx[b] >= 2 { ua[k - 2 * s] } else { west };
                let east2 = if idx[b] + 2 <= na {
                    ua[k + 2 * s]
                } else {
                    east
                };
                stencil[b] = [west2, west, u, east, east2];
                pore_velocity[b] = u / n_f;
            } else {
                let nb = g.cells[b];
                let below = if idx[b] == 0 {
                    self.side_ghost(b, false, u, z)
                } else {
                    neighbour(k - s).unwrap_or(u)
                };
                let above = if idx[b] + 1 == nb {
                    self.side_ghost(b, true, u, z)
                } else {
                    neighbour(k + s).unwrap_or(u)
                };
                // Second neighbours for the limited reconstruction; across a wall they
                // repeat the first (the slope limiter then flattens there).
                let below2 = if idx[b] >= 2 {
                    neighbour(k - s).and(neighbour(k - 2 * s)).unwrap_or(below)
                } else {
                    below
                };
                let above2 = if idx[b] + 2 < nb {
                    neighbour(k + s).and(neighbour(k + 2 * s)).unwrap_or(above)
                } else {
                    above
                };
                stencil[b] = [below2, below, u, above, above2];
                // Transverse velocity: the four (2D) b-faces of the cells beside this face.
                let step_b = self.face_strides[b][b];
                let mut w = 0.0;
                let mut cnt = 0.0;
                for c in [idx[axis].wrapping_sub(1), idx[axis]] {
                    if c < na {
                        let mut cell = idx;
                        cell[axis] = c;
                        let lo = self.face_at(b, cell);
                        w += self.u[b][lo] + self.u[b][lo + step_b];
                        cnt += 2.0;
                    }
                }
                pore_velocity[b] = w / cnt / n_f;
                transverse_sq[b] = (w / cnt).powi(2);
            }
        }
        let d = g.spacing;
        let mut advection =
            pore_velocity[0] * limited_derivative(stencil[0], pore_velocity[0], d[0]);
        let [_, m0, _, p0, _] = stencil[0];
        let mut lap = (m0 - 2.0 * u + p0) / (d[0] * d[0]);
        for b in 1..D {
            advection += pore_velocity[b] * limited_derivative(stencil[b], pore_velocity[b], d[b]);
            let [_, m, _, p, _] = stencil[b];
            lap += (m - 2.0 * u + p) / (d[b] * d[b]);
        }
        let star = u + h * (-advection + nu * lap + n_f * self.gravity_along(axis));
        let (ca, cb) = ph.resistance.coefficients(n_f, ph.viscosity, ph.density);
        let mut speed_sq = u * u;
        for b in 0..D {
            if b != axis {
                speed_sq += transverse_sq[b];
            }
        }
        let speed = speed_sq.sqrt();
        let beta = 1.0 / (1.0 + h * n_f * (ca + cb * speed) / ph.density);
        (beta * star, beta)
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{box_solver, Random};
    use super::super::Physics;
    use super::*;
    use crate::resistance::ResistanceLaw;

    #[test]
    fn the_limited_update_stays_between_a_face_and_its_upwind_neighbour() {
        // u_new = u - h v du/dx at Courant number sigma = |v| h / dx <= 1/2: with the minmod
        // slopes, h v du/dx = sigma (u - u_up) k with k in [1/2, 3/2], so u_new lies between
        // u and its upwind neighbour u_up (no new extremum, whatever the five values).
        let mut rng = Random::new(7);
        let dx = 0.02;
        for case in 0..20_000 {
            let u: [f64; 5] = std::array::from_fn(|_| rng.between(-1.0, 1.0));
            let v = rng.between(-2.0, 2.0);
            let sigma = rng.between(0.0, 0.5);
            let h = sigma * dx / v.abs();
            let new = u[2] - h * v * limited_derivative(u, v, dx);
            let upwind = if v > 0.0 { u[1] } else { u[3] };
            let (lo, hi) = (u[2].min(upwind), u[2].max(upwind));
            assert!(
                new >= lo - 1e-15 && new <= hi + 1e-15,
                "case {case}: {u:?}, v = {v}, sigma = {sigma}: {new} outside [{lo}, {hi}]"
            );
        }
    }

    #[test]
    fn the_limited_derivative_is_exact_on_a_linear_profile() {
        // Second order where u is smooth: a linear profile has equal slopes, which minmod
        // keeps, so the derivative is the slope for either sign of v.
        let dx = 0.05;
        let u = [0.1, 0.25, 0.4, 0.55, 0.7];
        for v in [1.0, -1.0] {
            let d = limited_derivative(u, v, dx);
            assert!((d - 0.15 / dx).abs() < 1e-12, "v = {v}: {d}");
        }
        // At an extremum the slope towards the peak is dropped (first order there).
        let peak = [0.0, 0.5, 1.0, 0.5, 0.0];
        assert_eq!(limited_derivative(peak, 1.0, 1.0), 0.25);
    }

    #[test]
    fn still_water_gains_n_g_h_damped_by_the_implicit_resistance() {
        // Water at rest in a box with porous cells: the predictor leaves u*_z = beta h n g
        // on every face between two wet cells, beta = 1 / (1 + h n a / rho) (|u| = 0, so
        // only the linear Ergun term), and nothing along x.
        let physics = Physics {
            resistance: ResistanceLaw::Ergun { d50: 0.005 },
            ..Physics::default()
        };
        let mut s = box_solver(12, 8, SideCondition::Outflow, physics, vec![]);
        let mut rng = Random::new(3);
        let n: Vec<f64> = (0..96).map(|_| rng.between(0.3, 1.0)).collect();
        s.set_porosity(&n).expect("porosity");
        let [nx, _] = s.cfg.grid.cells;
        for k in 0..nx * 4 {
            s.fraction[k] = 1.0;
        }
        let h = 0.1;
        let mut smallest_beta: f64 = 1.0;
        s.predictor(h);
        let [ux, uz] = s.u.clone();
        assert!(ux.iter().all(|&u| u == 0.0), "x momentum from still water");
        for j in 1..4 {
            for i in 0..nx {
                let f = i + nx * j;
                let n_f = 0.5 * (n[i + nx * (j - 1)] + n[i + nx * j]);
                let (a, _) =
                    physics
                        .resistance
                        .coefficients(n_f, physics.viscosity, physics.density);
                let beta = 1.0 / (1.0 + h * n_f * a / physics.density);
                let expected = beta * h * n_f * physics.gravity[1];
                assert!(
                    (uz[f] - expected).abs() <= 1e-14 * expected.abs(),
                    "face ({i}, {j}): {} against {expected}",
                    uz[f]
                );
                smallest_beta = smallest_beta.min(beta);
                assert_eq!(s.beta[1][f], beta);
            }
        }
        // Fine gravel (D50 = 5 mm) at n = 0.3 damps strongly (beta about 0.23), so the test
        // would see a missing n or rho in the resistance factor.
        assert!(smallest_beta < 0.5, "smallest beta {smallest_beta}");
        // The bottom is a wall: no velocity there.
        assert!(uz[..nx].iter().all(|&u| u == 0.0));
    }
}
