//! The water balance: stored water, the porosity exchange booked when n changes, the
//! initial still water and the closure error.

use super::{FluidError, FluidSolver, POROSITY_ROUND_OFF};

/// Cumulative water balance, per metre of width in 2D [m^3/m], in m^3 in 3D.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WaterBalance {
    pub inflow: f64,
    pub outflow: f64,
    /// Stored water when the run started (after initialisation).
    pub stored_initial: f64,
    /// Stored water changed by porosity updates (f is kept, so n f changes).
    pub porosity_exchange: f64,
    /// Water created (+) or destroyed (-) by clipping f into [0, 1]: the scheme's loss.
    pub clipping: f64,
}

impl<const D: usize> FluidSolver<D> {
    /// Replace the porosity field. Values must lie in (0, 1] (1 + 1e-9 is taken as 1);
    /// obstacle cells ignore theirs.
    /// The filled fraction f is kept, so stored water changes by `sum (n_new - n_old) f V`,
    /// which is booked as porosity exchange in the water balance.
    pub fn set_porosity(&mut self, n: &[f64]) -> Result<(), FluidError> {
        if n.len() != self.porosity.len() {
            return Err(FluidError::Input(format!(
                "porosity needs {} values, got {}",
                self.porosity.len(),
                n.len()
            )));
        }
        let g = self.cfg.grid;
        for (k, &v) in n.iter().enumerate() {
            // Round-off above 1 (a mapper's 1 - f (1 - n_r) with f = -1e-17) is open water.
            let valid = v > 0.0 && v <= 1.0 + POROSITY_ROUND_OFF;
            if !valid && !self.solid[k] {
                let (cell, centre) = self.cell_place(k);
                return Err(FluidError::Input(format!(
                    "porosity {v} at cell {cell}, {centre} is outside (0, 1]"
                )));
            }
        }
        let vol = g.cell_volume();
        let mut exchange = 0.0;
        for k in 0..n.len() {
            if self.solid[k] {
                continue;
            }
            let nk = n[k].min(1.0);
            exchange += (nk - self.porosity[k]) * self.fraction[k] * vol;
            self.porosity[k] = nk;
        }
        self.balance.porosity_exchange += exchange;
        Ok(())
    }

    /// Fill with still water up to `level` upstream of `x_max` (partial cells get their
    /// covered fraction; in 3D across the whole width), and restart the water balance from
    /// there.
    pub fn fill_still_water(&mut self, level: f64, x_max: f64) {
        let g = self.cfg.grid;
        let (dx, dz) = (g.spacing[0], g.spacing[D - 1]);
        for k in 0..g.cell_count() {
            if self.solid[k] {
                continue;
            }
            let idx = g.cell_multi_index(k);
            let x0 = g.origin[0] + idx[0] as f64 * dx;
            let z0 = g.origin[D - 1] + idx[D - 1] as f64 * dz;
            let fx = ((x_max - x0) / dx).clamp(0.0, 1.0);
            let fz = ((level - z0) / dz).clamp(0.0, 1.0);
            self.fraction[k] = self.fraction[k].max(fx * fz);
        }
        self.restart_balance();
    }

    /// Start the water balance afresh from the current stored water.
    pub fn restart_balance(&mut self) {
        self.balance = WaterBalance {
            stored_initial: self.stored_volume(),
            ..Default::default()
        };
    }

    /// Stored water: the integral of n f [m^3/m in 2D, m^3 in 3D].
    pub fn stored_volume(&self) -> f64 {
        let v = self.cfg.grid.cell_volume();
        self.porosity
            .iter()
            .zip(&self.fraction)
            .map(|(n, f)| n * f)
            .sum::<f64>()
            * v
    }

    /// (in - out + exchange - (stored - stored0)) / max(in, stored0, tiny): the relative
    /// closure of the water balance (docs/VARIABLES.md, with the porosity exchange added,
    /// zero in rigid runs).
    pub fn balance_error(&self) -> f64 {
        let b = &self.balance;
        let residual =
            b.inflow - b.outflow + b.porosity_exchange - (self.stored_volume() - b.stored_initial);
        residual / b.inflow.max(b.stored_initial).max(1e-12)
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{box_solver, Random};
    use super::super::{Physics, SideCondition};

    #[test]
    fn still_water_stores_its_depth_times_length_times_porosity() {
        // Water to 0.33 m upstream of x = 0.47 m (partial cells both ways) over a porous
        // block of whole cells (x 0.2..0.5, z 0..0.2, n = 0.4): stored = 0.33 * 0.47 less
        // (1 - n) of the block's wet part (0.27 m x 0.2 m).
        let mut s = box_solver(12, 8, SideCondition::Outflow, Physics::default(), vec![]);
        let g = s.cfg.grid;
        let mut n = vec![1.0; 96];
        for (k, v) in n.iter_mut().enumerate() {
            let c = g.cell_centre(g.cell_multi_index(k));
            if c[0] > 0.2 && c[0] < 0.5 && c[1] < 0.2 {
                *v = 0.4;
            }
        }
        s.set_porosity(&n).expect("porosity");
        s.fill_still_water(0.33, 0.47);
        let exact = 0.33 * 0.47 - 0.6 * 0.27 * 0.2;
        // Round-off of a sum over 96 cells of 0.01 m2 each.
        assert!(
            (s.stored_volume() - exact).abs() < 1e-14,
            "{}",
            s.stored_volume()
        );
        assert_eq!(s.balance.stored_initial, s.stored_volume());
        assert_eq!(s.balance_error(), 0.0);
    }

    #[test]
    fn a_porosity_update_books_its_exchange_and_keeps_the_balance_closed() {
        let mut s = box_solver(12, 8, SideCondition::Outflow, Physics::default(), vec![]);
        s.fill_still_water(0.45, 1.2);
        let stored0 = s.stored_volume();
        let mut rng = Random::new(11);
        let n: Vec<f64> = (0..96).map(|_| rng.between(0.3, 1.0)).collect();
        s.set_porosity(&n).expect("porosity");
        // f is kept, so the stored water is now sum n f V; the difference is exchange.
        let exchange = s.stored_volume() - stored0;
        assert!(exchange < -0.05, "a vacuous test: exchange {exchange}");
        assert!((s.balance.porosity_exchange - exchange).abs() < 1e-15);
        assert!(s.balance_error().abs() < 1e-14, "{}", s.balance_error());
    }

    #[test]
    fn porosity_round_off_above_one_is_open_water_and_beyond_it_is_refused() {
        let mut s = box_solver(12, 8, SideCondition::Outflow, Physics::default(), vec![]);
        let mut n = vec![1.0 + 1e-12; 96];
        s.set_porosity(&n).expect("round-off above 1 accepted");
        assert!(s.porosity.iter().all(|&v| v == 1.0));
        n[13] = 1.5;
        let e = s.set_porosity(&n).expect_err("1.5 refused").to_string();
        assert!(e.contains("(i = 1, j = 1)") && e.contains("1.5"), "{e}");
        n[13] = 0.0;
        assert!(s.set_porosity(&n).is_err(), "zero porosity accepted");
    }
}
