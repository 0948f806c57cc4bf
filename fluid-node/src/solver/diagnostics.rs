//! What the solver reports: the divergence check of a step, cell-centred velocity and drag,
//! bottom pressure heads at the sensors, the largest pore speed.

use super::band;
use super::{step_index, FluidError, FluidSolver, WET_THRESHOLD};

/// What a diverging face velocity is called in an error, per axis.
fn face_quantity(axis: usize, dimensions: usize) -> &'static str {
    match (axis, dimensions) {
        (0, _) => "pore velocity u_x/n at the cell's west face [m/s]",
        (1, 3) => "pore velocity u_y/n at the cell's front face [m/s]",
        _ => "pore velocity u_z/n at the cell's bottom face [m/s]",
    }
}

impl<const D: usize> FluidSolver<D> {
    /// A diverging step is an error naming where and what.
    pub(super) fn check(&self, t: f64) -> Result<(), FluidError> {
        let g = self.cfg.grid;
        let vmax = self.cfg.numerics.max_velocity;
        let fail = |mut idx: [usize; D], quantity: &'static str, value: f64| {
            for a in 0..D {
                idx[a] = idx[a].min(g.cells[a] - 1);
            }
            let (cell, centre) = self.cell_place(g.cell_index(idx));
            Err(FluidError::Diverged {
                t,
                cell,
                centre,
                quantity,
                value,
            })
        };
        for a in 0..D {
            let shape = g.face_shape(a);
            let ua = &self.u[a];
            // Outside the band the faces are at rest, the cells dry and at zero pressure.
            for (start, mut idx, lo, hi) in band::spans(shape, &self.band.faces[a]) {
                let k0 = self.cell_at(idx);
                for (i, &u) in ua[start..start + hi].iter().enumerate().skip(lo) {
                    idx[0] = i;
                    let n_f = self.porosity_between(self.cells_beside(a, idx, k0 + i));
                    if !u.is_finite() || (u / n_f).abs() > vmax {
                        return fail(idx, face_quantity(a, D), u / n_f);
                    }
                }
            }
        }
        for (start, _, lo, hi) in band::spans(g.cells, &self.band.cells) {
            for k in start + lo..start + hi {
                if !self.pressure[k].is_finite() {
                    return fail(g.cell_multi_index(k), "pressure [Pa]", self.pressure[k]);
                }
                if !self.fraction[k].is_finite() {
                    return fail(g.cell_multi_index(k), "wet fraction", self.fraction[k]);
                }
            }
        }
        Ok(())
    }

    /// Cell-centred Darcy velocity, D components per cell interleaved ((x, z) in 2D,
    /// (x, y, z) in 3D) [m/s].
    pub fn cell_velocity(&self) -> Vec<f64> {
        let g = &self.cfg.grid;
        let ncell = g.cell_count();
        let mut out = vec![0.0; D * ncell];
        let mut idx = [0; D];
        for k in 0..ncell {
            for a in 0..D {
                let lo = self.face_at(a, idx);
                let hi = lo + self.face_strides[a][a];
                out[D * k + a] = 0.5 * (self.u[a][lo] + self.u[a][hi]);
            }
            step_index(&mut idx, &g.cells);
        }
        out
    }

    /// D(u) per unit volume at the cell centres, interleaved as [`Self::cell_velocity`]
    /// [N/m^3], weighted by the wet fraction (the drag acts where water is).
    pub fn darcy_force(&self) -> Vec<f64> {
        let v = self.cell_velocity();
        let ph = &self.cfg.physics;
        let mut out = vec![0.0; v.len()];
        for k in 0..self.porosity.len() {
            if self.solid[k] || self.fraction[k] == 0.0 {
                continue;
            }
            let u: [f64; D] = std::array::from_fn(|a| v[D * k + a]);
            let d = ph
                .resistance
                .force(self.porosity[k], ph.viscosity, ph.density, u);
            for a in 0..D {
                out[D * k + a] = self.fraction[k] * d[a];
            }
        }
        out
    }

    /// Pressure on the flume bottom below the centre of the bottom cell `k0` [Pa].
    fn bottom_pressure(&self, k0: usize) -> f64 {
        let layer = self.layer();
        let dz = self.cfg.grid.spacing[D - 1];
        let rho_g = self.cfg.physics.density * self.cfg.physics.gravity[1].abs();
        let k1 = k0 + layer;
        let wet = |k: usize| !self.solid[k] && self.fraction[k] >= WET_THRESHOLD;
        if wet(k0) && wet(k1) {
            // Linear extrapolation from the two lowest centres: exact for any linear profile.
            1.5 * self.pressure[k0] - 0.5 * self.pressure[k1]
        } else if wet(k0) {
            self.pressure[k0] + 0.5 * rho_g * dz
        } else {
            // A layer thinner than half a cell: hydrostatic over its depth.
            rho_g * self.fraction[k0] * dz
        }
    }

    /// The bottom pressure interpolated along x between column centres, in the row of
    /// bottom cells starting at `row` (cell index of i = 0) [Pa].
    fn bottom_pressure_along_x(&self, x: f64, row: usize) -> Option<f64> {
        let g = self.cfg.grid;
        let nx = g.cells[0];
        let s = ((x - g.origin[0]) / g.spacing[0] - 0.5).clamp(0.0, (nx - 1) as f64);
        let i0 = (s.floor() as usize).min(nx - 1);
        let i1 = (i0 + 1).min(nx - 1);
        let mut w = s - i0 as f64;
        // Next to an obstacle (the core) only the open column counts.
        match (self.solid[row + i0], self.solid[row + i1]) {
            (true, false) => w = 1.0,
            (false, true) => w = 0.0,
            (true, true) => return None,
            _ => {}
        }
        Some((1.0 - w) * self.bottom_pressure(row + i0) + w * self.bottom_pressure(row + i1))
    }

    /// Largest pore speed over the faces [m/s].
    pub fn max_pore_speed(&self) -> f64 {
        let g = &self.cfg.grid;
        let mut m: f64 = 0.0;
        for a in 0..D {
            let shape = g.face_shape(a);
            let mut idx = [0; D];
            for &u in &self.u[a] {
                m = m.max((u / self.face_porosity(a, idx)).abs());
                step_index(&mut idx, &shape);
            }
        }
        m
    }
}

impl FluidSolver<2> {
    /// Bottom pressure head p / (rho g) at x \[m\], interpolated between column centres.
    pub fn bottom_head(&self, x: f64) -> f64 {
        let rho_g = self.cfg.physics.density * self.cfg.physics.gravity[1].abs();
        match self.bottom_pressure_along_x(x, 0) {
            Some(p) => p / rho_g,
            None => 0.0,
        }
    }
}

impl FluidSolver<3> {
    /// Bottom pressure head p / (rho g) at (x, y) \[m\], interpolated bilinearly between
    /// column centres (obstacles span the width, so the x rule of 2D holds on every row).
    pub fn bottom_head(&self, x: f64, y: f64) -> f64 {
        let g = self.cfg.grid;
        let (nx, ny) = (g.cells[0], g.cells[1]);
        let rho_g = self.cfg.physics.density * self.cfg.physics.gravity[1].abs();
        let s = ((y - g.origin[1]) / g.spacing[1] - 0.5).clamp(0.0, (ny - 1) as f64);
        let j0 = (s.floor() as usize).min(ny - 1);
        let j1 = (j0 + 1).min(ny - 1);
        let w = s - j0 as f64;
        let (Some(p0), Some(p1)) = (
            self.bottom_pressure_along_x(x, nx * j0),
            self.bottom_pressure_along_x(x, nx * j1),
        ) else {
            return 0.0;
        };
        ((1.0 - w) * p0 + w * p1) / rho_g
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::box_solver;
    use super::super::{Physics, SideCondition};
    use super::*;

    #[test]
    fn the_bottom_head_of_a_hydrostatic_column_is_its_depth() {
        // p = rho g (d - z) at the wet centres: the linear extrapolation to the bottom is
        // exact, so the head is d; a film thinner than half a cell gives its own depth.
        let physics = Physics::default();
        let mut s = box_solver(12, 8, SideCondition::Outflow, physics, vec![]);
        let [nx, _] = s.cfg.grid.cells;
        let dz = s.cfg.grid.spacing[1];
        let rho_g = physics.density * physics.gravity[1].abs();
        let depth = 0.37;
        for j in 0..4 {
            for i in 0..6 {
                let k = i + nx * j;
                s.fraction[k] = ((depth - j as f64 * dz) / dz).clamp(0.0, 1.0);
                if s.fraction[k] >= WET_THRESHOLD {
                    s.pressure[k] = rho_g * (depth - (j as f64 + 0.5) * dz);
                }
            }
        }
        for i in 6..nx {
            s.fraction[i] = 0.3;
        }
        assert!((s.bottom_head(0.25) - depth).abs() < 1e-15);
        // Column centres at 0.55 and 0.65 m: between the column and the film, linear.
        let between = s.bottom_head(0.6);
        assert!(
            (between - 0.5 * (depth + 0.3 * dz)).abs() < 1e-14,
            "{between}"
        );
        assert!((s.bottom_head(1.0) - 0.3 * dz).abs() < 1e-15);
    }

    #[test]
    fn a_diverging_velocity_is_an_error_naming_its_cell_and_quantity() {
        let mut s = box_solver(12, 8, SideCondition::Outflow, Physics::default(), vec![]);
        let nx = s.cfg.grid.cells[0];
        s.u[1][3 + nx * 2] = 25.0;
        let e = s.check(1.5).expect_err("25 m/s is beyond max_velocity");
        assert!(
            matches!(
                e,
                FluidError::Diverged {
                    ref cell,
                    value,
                    ..
                } if cell.0 == [3, 2] && value == 25.0
            ),
            "{e}"
        );
        let text = e.to_string();
        assert!(text.contains("t = 1.5") && text.contains("u_z/n"), "{text}");
        s.u[1][3 + nx * 2] = 0.0;
        s.pressure[5] = f64::NAN;
        assert!(s.check(1.5).unwrap_err().to_string().contains("pressure"));
    }

    #[test]
    fn cell_velocity_and_drag_follow_the_faces_and_the_law() {
        // A uniform Darcy velocity (0.02, -0.01) in a porous wet cell: the cell value is
        // the face average, the drag f D(u) from the resistance law.
        let physics = Physics::default();
        let mut s = box_solver(12, 8, SideCondition::Outflow, physics, vec![]);
        let mut n = vec![1.0; 96];
        n[14] = 0.41;
        s.set_porosity(&n).expect("porosity");
        s.u[0].iter_mut().for_each(|u| *u = 0.02);
        s.u[1].iter_mut().for_each(|u| *u = -0.01);
        s.fraction[14] = 0.75;
        let v = s.cell_velocity();
        assert_eq!((v[28], v[29]), (0.02, -0.01));
        let d = s.darcy_force();
        let law = physics
            .resistance
            .force(0.41, physics.viscosity, physics.density, [0.02, -0.01]);
        assert_eq!((d[28], d[29]), (0.75 * law[0], 0.75 * law[1]));
        assert!(law[0] > 0.0 && law[1] < 0.0, "drag along the flow: {law:?}");
        // Dry cells carry no drag.
        assert_eq!((d[26], d[27]), (0.0, 0.0));
        // The largest pore speed is on the x-faces of that cell, n_f = (1 + 0.41) / 2.
        let expected_speed = 0.02 / (0.5 * (1.0 + 0.41));
        assert!((s.max_pore_speed() - expected_speed).abs() < 1e-15);
    }
}
