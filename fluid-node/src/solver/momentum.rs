//! Steps 1 and 2 of a sub-step: the explicit momentum predictor (advection with the pore
//! velocity u/n, viscous diffusion, gravity n g) and the point-implicit resistance.

use super::{Face, FluidSolver, SideCondition, WallKind};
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

impl FluidSolver {
    pub(super) fn set_boundary_velocities(&mut self, t: f64) {
        for k in 0..self.xface.len() {
            match self.xface[k] {
                Face::Inlet(share) => self.ux[k] = self.inlet_velocity(share, t),
                Face::Wall(_) => self.ux[k] = 0.0,
                _ => {}
            }
        }
        for k in 0..self.zface.len() {
            if let Face::Wall(_) = self.zface[k] {
                self.uz[k] = 0.0;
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

    fn side_wall(c: SideCondition) -> Option<WallKind> {
        match c {
            SideCondition::Wall(w) => Some(w),
            SideCondition::Outflow => None,
        }
    }

    /// Explicit momentum (advection with u/n, viscosity, gravity n g) and the point-implicit
    /// resistance; fills `beta_x`, `beta_z`.
    pub(super) fn predictor(&mut self, h: f64) -> (Vec<f64>, Vec<f64>) {
        let g = self.cfg.grid;
        let [nx, nz] = g.cells;
        let [dx, dz] = g.spacing;
        let ph = self.cfg.physics;
        let nu = ph.viscosity / ph.density;
        let b = &self.cfg.boundaries;
        let (ux, uz) = (&self.ux, &self.uz);
        let top_wall = Self::side_wall(b.top);
        let bottom_wall = Self::side_wall(b.bottom);
        let left_wall = Self::side_wall(b.left);
        let right_wall = Self::side_wall(b.right);
        let this = &*self;
        let mut ux_new = vec![0.0; ux.len()];
        let mut bx = vec![1.0; ux.len()];
        // Rows above the water (and its margin) stay at rest: see `active_rows`.
        let rows = self.active_rows;
        ux_new
            .par_chunks_mut(nx + 1)
            .zip(bx.par_chunks_mut(nx + 1))
            .take(rows)
            .enumerate()
            .for_each(|(j, (row, brow))| {
                for i in 0..=nx {
                    let k = i + (nx + 1) * j;
                    match this.xface[k] {
                        Face::Wall(_) | Face::Inlet(_) => {
                            row[i] = ux[k];
                            continue;
                        }
                        _ => {}
                    }
                    let left_water = i > 0 && this.cell_has_water(i - 1 + nx * j);
                    let right_water = i < nx && this.cell_has_water(i + nx * j);
                    if !(left_water || right_water) {
                        row[i] = 0.0;
                        continue;
                    }
                    let u = ux[k];
                    let n_f = this.face_porosity_x(i, j);
                    // Tangential neighbours along z, with wall ghosts.
                    let below = if j == 0 {
                        Self::ghost(u, bottom_wall)
                    } else {
                        match this.xface[k - (nx + 1)] {
                            Face::Wall(_) if i > 0 && i < nx => u,
                            _ => ux[k - (nx + 1)],
                        }
                    };
                    let above = if j + 1 == nz {
                        Self::ghost(u, top_wall)
                    } else {
                        match this.xface[k + nx + 1] {
                            Face::Wall(_) if i > 0 && i < nx => u,
                            _ => ux[k + nx + 1],
                        }
                    };
                    let west = if i == 0 { u } else { ux[k - 1] };
                    let east = if i == nx { u } else { ux[k + 1] };
                    // Second neighbours for the limited reconstruction; across a wall they
                    // repeat the first (the slope limiter then flattens there).
                    let tx = |q: usize| match this.xface[q] {
                        Face::Wall(_) if i > 0 && i < nx => None,
                        _ => Some(ux[q]),
                    };
                    let s = nx + 1;
                    let below2 = if j >= 2 {
                        tx(k - s).and(tx(k - 2 * s)).unwrap_or(below)
                    } else {
                        below
                    };
                    let above2 = if j + 2 < nz {
                        tx(k + s).and(tx(k + 2 * s)).unwrap_or(above)
                    } else {
                        above
                    };
                    let west2 = if i >= 2 { ux[k - 2] } else { west };
                    let east2 = if i + 2 <= nx { ux[k + 2] } else { east };
                    // Transverse pore velocity: the four z-faces around this x-face.
                    let mut wz = 0.0;
                    let mut cnt = 0.0;
                    for ic in [i.wrapping_sub(1), i] {
                        if ic < nx {
                            wz += uz[ic + nx * j] + uz[ic + nx * (j + 1)];
                            cnt += 2.0;
                        }
                    }
                    let vz = wz / cnt / n_f;
                    let vx = u / n_f;
                    let dudx = limited_derivative([west2, west, u, east, east2], vx, dx);
                    let dudz = limited_derivative([below2, below, u, above, above2], vz, dz);
                    let lap =
                        (west - 2.0 * u + east) / (dx * dx) + (below - 2.0 * u + above) / (dz * dz);
                    let star = u + h * (-(vx * dudx + vz * dudz) + nu * lap + n_f * ph.gravity[0]);
                    let (a, bq) = ph.resistance.coefficients(n_f, ph.viscosity, ph.density);
                    let speed = (u * u + (wz / cnt).powi(2)).sqrt();
                    let beta = 1.0 / (1.0 + h * n_f * (a + bq * speed) / ph.density);
                    row[i] = beta * star;
                    brow[i] = beta;
                }
            });
        let mut uz_new = vec![0.0; uz.len()];
        let mut bz = vec![1.0; uz.len()];
        uz_new
            .par_chunks_mut(nx)
            .zip(bz.par_chunks_mut(nx))
            .take(rows + 1)
            .enumerate()
            .for_each(|(j, (row, brow))| {
                let zf = g.origin[1] + j as f64 * dz;
                for i in 0..nx {
                    let k = i + nx * j;
                    match this.zface[k] {
                        Face::Wall(_) | Face::Inlet(_) => {
                            row[i] = uz[k];
                            continue;
                        }
                        _ => {}
                    }
                    let below_water = j > 0 && this.cell_has_water(i + nx * (j - 1));
                    let above_water = j < nz && this.cell_has_water(i + nx * j);
                    if !(below_water || above_water) {
                        row[i] = 0.0;
                        continue;
                    }
                    let u = uz[k];
                    let n_f = this.face_porosity_z(i, j);
                    let west = if i == 0 {
                        // The left side at this height: inlet (no tangential velocity), outflow, wall.
                        let inlet = b.inlet.is_some_and(|(a0, a1)| zf >= a0 && zf <= a1);
                        let outflow = b.left_outflow_above.is_some_and(|za| zf > za);
                        if inlet {
                            -u
                        } else if outflow {
                            u
                        } else {
                            Self::ghost(u, left_wall)
                        }
                    } else {
                        match this.zface[k - 1] {
                            Face::Wall(_) if j > 0 && j < nz => u,
                            _ => uz[k - 1],
                        }
                    };
                    let east = if i + 1 == nx {
                        Self::ghost(u, right_wall)
                    } else {
                        match this.zface[k + 1] {
                            Face::Wall(_) if j > 0 && j < nz => u,
                            _ => uz[k + 1],
                        }
                    };
                    let below = if j == 0 { u } else { uz[k - nx] };
                    let above = if j == nz { u } else { uz[k + nx] };
                    let tz = |q: usize| match this.zface[q] {
                        Face::Wall(_) if j > 0 && j < nz => None,
                        _ => Some(uz[q]),
                    };
                    let west2 = if i >= 2 {
                        tz(k - 1).and(tz(k - 2)).unwrap_or(west)
                    } else {
                        west
                    };
                    let east2 = if i + 2 < nx {
                        tz(k + 1).and(tz(k + 2)).unwrap_or(east)
                    } else {
                        east
                    };
                    let below2 = if j >= 2 { uz[k - 2 * nx] } else { below };
                    let above2 = if j + 2 <= nz { uz[k + 2 * nx] } else { above };
                    let mut wx = 0.0;
                    let mut cnt = 0.0;
                    for jc in [j.wrapping_sub(1), j] {
                        if jc < nz {
                            wx += ux[i + (nx + 1) * jc] + ux[i + 1 + (nx + 1) * jc];
                            cnt += 2.0;
                        }
                    }
                    let vx = wx / cnt / n_f;
                    let vz = u / n_f;
                    let dudx = limited_derivative([west2, west, u, east, east2], vx, dx);
                    let dudz = limited_derivative([below2, below, u, above, above2], vz, dz);
                    let lap =
                        (west - 2.0 * u + east) / (dx * dx) + (below - 2.0 * u + above) / (dz * dz);
                    let star = u + h * (-(vx * dudx + vz * dudz) + nu * lap + n_f * ph.gravity[1]);
                    let (a, bq) = ph.resistance.coefficients(n_f, ph.viscosity, ph.density);
                    let speed = (u * u + (wx / cnt).powi(2)).sqrt();
                    let beta = 1.0 / (1.0 + h * n_f * (a + bq * speed) / ph.density);
                    row[i] = beta * star;
                    brow[i] = beta;
                }
            });
        self.beta_x = bx;
        self.beta_z = bz;
        (ux_new, uz_new)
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
        let (ux, uz) = s.predictor(h);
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
                assert_eq!(s.beta_z[f], beta);
            }
        }
        // Fine gravel (D50 = 5 mm) at n = 0.3 damps strongly (beta about 0.23), so the test
        // would see a missing n or rho in the resistance factor.
        assert!(smallest_beta < 0.5, "smallest beta {smallest_beta}");
        // The bottom is a wall: no velocity there.
        assert!(uz[..nx].iter().all(|&u| u == 0.0));
    }
}
