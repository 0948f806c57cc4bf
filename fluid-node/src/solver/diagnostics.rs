//! What the solver reports: the divergence check of a step, cell-centred velocity and drag,
//! bottom pressure heads at the sensors, the largest pore speed.

use super::{FluidError, FluidSolver, WET_THRESHOLD};

impl FluidSolver {
    /// A diverging step is an error naming where and what.
    pub(super) fn check(&self, t: f64) -> Result<(), FluidError> {
        let g = self.cfg.grid;
        let [nx, nz] = g.cells;
        let vmax = self.cfg.numerics.max_velocity;
        let fail = |i: usize, j: usize, quantity: &'static str, value: f64| {
            let c = g.cell_centre([i.min(nx - 1), j.min(nz - 1)]);
            Err(FluidError::Diverged {
                t,
                i: i.min(nx - 1),
                j: j.min(nz - 1),
                x: c[0],
                z: c[1],
                quantity,
                value,
            })
        };
        let rows = self.active_rows;
        for j in 0..rows {
            for i in 0..=nx {
                let u = self.ux[i + (nx + 1) * j];
                if !u.is_finite() || (u / self.face_porosity_x(i, j)).abs() > vmax {
                    return fail(
                        i,
                        j,
                        "pore velocity u_x/n at the cell's west face [m/s]",
                        u / self.face_porosity_x(i, j),
                    );
                }
            }
        }
        for j in 0..=rows {
            for i in 0..nx {
                let u = self.uz[i + nx * j];
                if !u.is_finite() || (u / self.face_porosity_z(i, j)).abs() > vmax {
                    return fail(
                        i,
                        j,
                        "pore velocity u_z/n at the cell's bottom face [m/s]",
                        u / self.face_porosity_z(i, j),
                    );
                }
            }
        }
        for k in 0..nx * rows {
            if !self.pressure[k].is_finite() {
                return fail(k % nx, k / nx, "pressure [Pa]", self.pressure[k]);
            }
            if !self.fraction[k].is_finite() {
                return fail(k % nx, k / nx, "wet fraction", self.fraction[k]);
            }
        }
        Ok(())
    }

    /// Cell-centred Darcy velocity (x, z) interleaved [m/s].
    pub fn cell_velocity(&self) -> Vec<f64> {
        let [nx, nz] = self.cfg.grid.cells;
        let mut out = vec![0.0; 2 * nx * nz];
        for j in 0..nz {
            for i in 0..nx {
                let k = i + nx * j;
                out[2 * k] = 0.5 * (self.ux[i + (nx + 1) * j] + self.ux[i + 1 + (nx + 1) * j]);
                out[2 * k + 1] = 0.5 * (self.uz[k] + self.uz[k + nx]);
            }
        }
        out
    }

    /// D(u) per unit volume at the cell centres (x, z) interleaved [N/m^3], weighted by the
    /// wet fraction (the drag acts where water is).
    pub fn darcy_force(&self) -> Vec<f64> {
        let v = self.cell_velocity();
        let ph = &self.cfg.physics;
        let mut out = vec![0.0; v.len()];
        for k in 0..self.porosity.len() {
            if self.solid[k] || self.fraction[k] == 0.0 {
                continue;
            }
            let d = ph.resistance.force(
                self.porosity[k],
                ph.viscosity,
                ph.density,
                [v[2 * k], v[2 * k + 1]],
            );
            out[2 * k] = self.fraction[k] * d[0];
            out[2 * k + 1] = self.fraction[k] * d[1];
        }
        out
    }

    /// Pressure on the flume bottom below the centre of column i [Pa].
    fn bottom_pressure(&self, i: usize) -> f64 {
        let nx = self.cfg.grid.cells[0];
        let dz = self.cfg.grid.spacing[1];
        let rho_g = self.cfg.physics.density * self.cfg.physics.gravity[1].abs();
        let (k0, k1) = (i, i + nx);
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

    /// Bottom pressure head p / (rho g) at x \[m\], interpolated between column centres.
    pub fn bottom_head(&self, x: f64) -> f64 {
        let g = self.cfg.grid;
        let nx = g.cells[0];
        let rho_g = self.cfg.physics.density * self.cfg.physics.gravity[1].abs();
        let s = ((x - g.origin[0]) / g.spacing[0] - 0.5).clamp(0.0, (nx - 1) as f64);
        let i0 = (s.floor() as usize).min(nx - 1);
        let i1 = (i0 + 1).min(nx - 1);
        let mut w = s - i0 as f64;
        // Next to an obstacle (the core) only the open column counts.
        match (self.solid[i0], self.solid[i1]) {
            (true, false) => w = 1.0,
            (false, true) => w = 0.0,
            (true, true) => return 0.0,
            _ => {}
        }
        ((1.0 - w) * self.bottom_pressure(i0) + w * self.bottom_pressure(i1)) / rho_g
    }

    /// Largest pore speed over the faces [m/s].
    pub fn max_pore_speed(&self) -> f64 {
        let [nx, nz] = self.cfg.grid.cells;
        let mut m: f64 = 0.0;
        for j in 0..nz {
            for i in 0..=nx {
                m = m.max((self.ux[i + (nx + 1) * j] / self.face_porosity_x(i, j)).abs());
            }
        }
        for j in 0..=nz {
            for i in 0..nx {
                m = m.max((self.uz[i + nx * j] / self.face_porosity_z(i, j)).abs());
            }
        }
        m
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
        s.uz[3 + nx * 2] = 25.0;
        let e = s.check(1.5).expect_err("25 m/s is beyond max_velocity");
        assert!(
            matches!(
                e,
                FluidError::Diverged {
                    i: 3,
                    j: 2,
                    value,
                    ..
                } if value == 25.0
            ),
            "{e}"
        );
        let text = e.to_string();
        assert!(text.contains("t = 1.5") && text.contains("u_z/n"), "{text}");
        s.uz[3 + nx * 2] = 0.0;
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
        s.ux.iter_mut().for_each(|u| *u = 0.02);
        s.uz.iter_mut().for_each(|u| *u = -0.01);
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
