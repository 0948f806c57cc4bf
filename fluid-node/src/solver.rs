//! The porous Navier-Stokes solver with a free surface (docs/MODEL.md section 1) on a staggered
//! (MAC) grid: Darcy velocity on the faces, pressure, porosity and the volume fraction in the
//! cells.
//!
//! One sub-step of length `h`:
//! 1. explicit momentum predictor: advection with the pore velocity u/n (upwind, minmod-
//!    limited second order), viscous diffusion, gravity `n g`;
//! 2. point-implicit resistance: `u* <- beta u*`, `beta = 1 / (1 + h n c / rho)`,
//!    `c = a + b |u^n|` (stiff where the permeability is small; implicit, it cannot overshoot);
//! 3. projection: `div((h beta n / rho) grad p) = div(u*)` over the wet cells, p = 0 in the air
//!    placed at the interface (ghost fluid, distance from the volume fractions) and on
//!    the outflow boundaries;
//! 4. velocity extrapolation into the air, a few cells deep;
//! 5. volume-fraction advection with the Darcy flux (donor-acceptor, direction split with
//!    the Weymouth-Yue divergence correction, so the water volume `sum n f V` is conserved
//!    exactly by the fluxes).
//!
//! Why a VOF and not a level set: water volume is the integral of n f by construction, the
//! fluxes conserve it to round-off, and what is lost (clipping of f into [0, 1]) is measured
//! and reported; a level set needs a volume correction that has no local meaning (docs/MODEL.md
//! asks for a conserved volume with falling jets).

use crate::grid::Grid2;
use crate::pressure::{LowerCsc, PressureSolver};
use crate::resistance::{Hydrograph, ResistanceLaw};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// A cell counts as wet (a pressure unknown) when its centre is in water: f >= 0.5.
pub const WET_THRESHOLD: f64 = 0.5;
/// Porosity above 1 by at most this much is taken as 1 (round-off in a mapper's field).
const POROSITY_ROUND_OFF: f64 = 1e-9;
/// Layers of faces the velocity is extrapolated into the air.
const EXTRAPOLATION_LAYERS: usize = 4;
/// Rows kept active above the highest water: the extrapolation band (4) plus the half cell
/// the water may rise per sub-step, with room to spare.
const ACTIVE_MARGIN: usize = 7;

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

/// A wall's condition on the tangential velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallKind {
    Slip,
    NoSlip,
}

/// The condition on one side of the box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SideCondition {
    Wall(WallKind),
    /// Zero pressure; water leaves freely, air may enter.
    Outflow,
}

/// An impermeable fixed rectangle (the shared `obstacles` parameter) [m].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    pub x_min: f64,
    pub x_max: f64,
    pub z_min: f64,
    pub z_max: f64,
}

impl Rect {
    fn contains(&self, p: [f64; 2]) -> bool {
        p[0] >= self.x_min && p[0] <= self.x_max && p[1] >= self.z_min && p[1] <= self.z_max
    }
}

/// Boundary conditions of the 2D box.
#[derive(Debug, Clone, PartialEq)]
pub struct Boundaries {
    pub left: SideCondition,
    pub right: SideCondition,
    pub bottom: SideCondition,
    pub top: SideCondition,
    /// Inlet segment on the left side, z from .0 to .1 [m], carrying the hydrograph.
    pub inlet: Option<(f64, f64)>,
    /// The left side is a zero-pressure outflow above this height [m] (Case B).
    pub left_outflow_above: Option<f64>,
}

impl Boundaries {
    /// The flume of docs/CASES.md: inlet on the upstream wall, slip bottom and walls, zero
    /// pressure on the top and the downstream end.
    pub fn flume(inlet: (f64, f64), left_outflow_above: Option<f64>) -> Self {
        Boundaries {
            left: SideCondition::Wall(WallKind::Slip),
            right: SideCondition::Outflow,
            bottom: SideCondition::Wall(WallKind::Slip),
            top: SideCondition::Outflow,
            inlet: Some(inlet),
            left_outflow_above,
        }
    }
}

/// Physical constants of the water and the rockfill law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physics {
    /// rho_f [kg/m^3].
    pub density: f64,
    /// mu [Pa s].
    pub viscosity: f64,
    /// Gravity vector (x, z) [m/s^2].
    pub gravity: [f64; 2],
    pub resistance: ResistanceLaw,
    /// Flume width W [m]: q = Q / W.
    pub flume_width: f64,
}

impl Default for Physics {
    fn default() -> Self {
        Physics {
            density: 1000.0,
            viscosity: 1.0e-3,
            gravity: [0.0, -9.81],
            resistance: ResistanceLaw::default(),
            flume_width: 2.46,
        }
    }
}

/// Numerical controls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numerics {
    /// Courant number on the pore velocity plus the gravity-wave speed sqrt(g dx) (< 0.5 for
    /// the split VOF to stay bounded).
    pub cfl: f64,
    /// Largest internal sub-step [s].
    pub max_substep: f64,
    /// A pore velocity above this is a diverging step [m/s].
    pub max_velocity: f64,
    /// Smallest interface distance of the ghost-fluid pressure condition, in cells.
    pub theta_min: f64,
}

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            cfl: 0.4,
            max_substep: 0.05,
            max_velocity: 20.0,
            theta_min: 0.05,
        }
    }
}

/// Everything that fixes a solver instance.
#[derive(Debug, Clone)]
pub struct FluidConfig {
    pub grid: Grid2,
    pub physics: Physics,
    pub numerics: Numerics,
    pub boundaries: Boundaries,
    pub obstacles: Vec<Rect>,
    pub hydrograph: Hydrograph,
}

/// Why a step failed: the time, the place and the quantity.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FluidError {
    #[error("diverging step at t = {t:.6} s: {quantity} = {value:e} at cell (i = {i}, j = {j}), x = {x:.4} m, z = {z:.4} m")]
    Diverged {
        t: f64,
        i: usize,
        j: usize,
        x: f64,
        z: f64,
        quantity: &'static str,
        value: f64,
    },
    #[error("pressure solve failed at t = {t:.6} s over {wet_cells} wet cells (first at cell (i = {i}, j = {j})): {reason}")]
    PressureSolve {
        t: f64,
        wet_cells: usize,
        i: usize,
        j: usize,
        reason: String,
    },
    #[error("{0}")]
    Input(String),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Face {
    /// Between two open cells.
    Interior,
    /// No flow: the box walls and the faces of obstacles.
    Wall(WallKind),
    /// Prescribed inflow; the share of q this face carries.
    Inlet(f64),
    /// Zero pressure beyond the face.
    Outflow,
}

/// Cumulative water balance per metre of width [m^3/m].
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

/// The solver state and its work arrays.
pub struct FluidSolver {
    pub cfg: FluidConfig,
    solid: Vec<bool>,
    xface: Vec<Face>,
    zface: Vec<Face>,
    /// Porosity per cell [1].
    pub porosity: Vec<f64>,
    /// Volume fraction of the pore space filled with water, per cell [1].
    pub fraction: Vec<f64>,
    /// Darcy velocity normal to the x-faces [m/s], (nx + 1) * nz.
    pub ux: Vec<f64>,
    /// Darcy velocity normal to the z-faces [m/s], nx * (nz + 1).
    pub uz: Vec<f64>,
    /// Pressure [Pa], 0 outside the wet cells.
    pub pressure: Vec<f64>,
    pub balance: WaterBalance,
    /// Wall time spent in the predictor, the pressure solve and correction, the
    /// extrapolation and the VOF advection [s] (statistics, not state).
    pub timing: [f64; 4],
    /// Cells of the active rows summed over the sub-steps: the cell-updates actually done
    /// (statistic, not state; the rest of the grid is air at rest and skipped).
    pub active_cell_updates: u64,
    /// Sub-steps taken since the start (also fixes the VOF sweep order).
    pub substeps: u64,
    /// Rows of cells that can hold or receive water in this sub-step: the highest water (or
    /// the inlet) plus `ACTIVE_MARGIN`. Above them every face is at rest and every cell dry,
    /// so the loops skip them (on A1 three quarters of the grid is air above the water).
    active_rows: usize,
    // work arrays
    beta_x: Vec<f64>,
    beta_z: Vec<f64>,
    wet: Vec<bool>,
    unknown: Vec<u32>,
    /// Cells of the pressure pattern (wet cells and a margin), in grid order.
    wet_list: Vec<u32>,
    in_pattern: Vec<bool>,
    csc: LowerCsc,
    rhs: Vec<f64>,
    pressure_solver: PressureSolver,
}

/// Statistics of the last `advance` call.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AdvanceReport {
    pub substeps: u32,
    pub smallest_substep: f64,
}

impl FluidSolver {
    pub fn new(cfg: FluidConfig) -> Result<Self, FluidError> {
        let g = cfg.grid;
        let [nx, nz] = g.cells;
        let p = &cfg.physics;
        if !(p.density > 0.0 && p.viscosity >= 0.0 && p.flume_width > 0.0) {
            return Err(FluidError::Input(format!(
                "density ({}) and flume_width ({}) must be > 0 and viscosity ({}) >= 0",
                p.density, p.flume_width, p.viscosity
            )));
        }
        p.resistance.validate().map_err(FluidError::Input)?;
        let nm = &cfg.numerics;
        if !(nm.cfl > 0.0 && nm.cfl <= 0.5 && nm.max_substep > 0.0 && nm.max_velocity > 0.0) {
            return Err(FluidError::Input(format!(
                "cfl must be in (0, 0.5] (got {}), max_substep ({}) and max_velocity ({}) > 0",
                nm.cfl, nm.max_substep, nm.max_velocity
            )));
        }
        let solid: Vec<bool> = (0..nx * nz)
            .map(|k| {
                let c = g.cell_centre(g.cell_multi_index(k));
                cfg.obstacles.iter().any(|r| r.contains(c))
            })
            .collect();
        let b = &cfg.boundaries;
        if let Some((z0, z1)) = b.inlet {
            if z1.partial_cmp(&z0) != Some(std::cmp::Ordering::Greater) {
                return Err(FluidError::Input(format!(
                    "inlet z_max ({z1}) must exceed z_min ({z0})"
                )));
            }
        }
        let dz = g.spacing[1];
        let side = |c: SideCondition| match c {
            SideCondition::Wall(w) => Face::Wall(w),
            SideCondition::Outflow => Face::Outflow,
        };
        let mut xface = vec![Face::Interior; g.face_count(0)];
        for j in 0..nz {
            let z0 = g.origin[1] + j as f64 * dz;
            let zc = z0 + 0.5 * dz;
            for i in 0..=nx {
                let k = i + (nx + 1) * j;
                xface[k] = if i == 0 {
                    let mut f = side(b.left);
                    if let Some(za) = b.left_outflow_above {
                        if zc > za {
                            f = Face::Outflow;
                        }
                    }
                    if let Some((a0, a1)) = b.inlet {
                        let overlap = (z0 + dz).min(a1) - z0.max(a0);
                        if overlap > 0.0 {
                            f = Face::Inlet(overlap / (a1 - a0));
                        }
                    }
                    if solid[g.cell_index([0, j])] {
                        f = Face::Wall(WallKind::Slip);
                    }
                    f
                } else if i == nx {
                    if solid[g.cell_index([nx - 1, j])] {
                        Face::Wall(WallKind::Slip)
                    } else {
                        side(b.right)
                    }
                } else if solid[g.cell_index([i - 1, j])] || solid[g.cell_index([i, j])] {
                    Face::Wall(WallKind::Slip)
                } else {
                    Face::Interior
                };
            }
        }
        let mut zface = vec![Face::Interior; g.face_count(1)];
        for j in 0..=nz {
            for i in 0..nx {
                let k = i + nx * j;
                zface[k] = if j == 0 {
                    if solid[g.cell_index([i, 0])] {
                        Face::Wall(WallKind::Slip)
                    } else {
                        side(b.bottom)
                    }
                } else if j == nz {
                    if solid[g.cell_index([i, nz - 1])] {
                        Face::Wall(WallKind::Slip)
                    } else {
                        side(b.top)
                    }
                } else if solid[g.cell_index([i, j - 1])] || solid[g.cell_index([i, j])] {
                    Face::Wall(WallKind::Slip)
                } else {
                    Face::Interior
                };
            }
        }
        let ncell = nx * nz;
        Ok(FluidSolver {
            porosity: vec![1.0; ncell],
            fraction: vec![0.0; ncell],
            ux: vec![0.0; g.face_count(0)],
            uz: vec![0.0; g.face_count(1)],
            pressure: vec![0.0; ncell],
            balance: WaterBalance::default(),
            timing: [0.0; 4],
            active_cell_updates: 0,
            substeps: 0,
            active_rows: nz,
            beta_x: vec![1.0; g.face_count(0)],
            beta_z: vec![1.0; g.face_count(1)],
            wet: vec![false; ncell],
            unknown: vec![u32::MAX; ncell],
            wet_list: Vec::new(),
            in_pattern: vec![false; ncell],
            csc: LowerCsc::default(),
            rhs: Vec::new(),
            pressure_solver: PressureSolver::default(),
            solid,
            xface,
            zface,
            cfg,
        })
    }

    pub fn grid(&self) -> &Grid2 {
        &self.cfg.grid
    }

    /// True for cells inside an obstacle.
    pub fn is_solid(&self, cell: usize) -> bool {
        self.solid[cell]
    }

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
                let [i, j] = g.cell_multi_index(k);
                let c = g.cell_centre([i, j]);
                return Err(FluidError::Input(format!(
                    "porosity {v} at cell (i = {i}, j = {j}), x = {:.4} m, z = {:.4} m is outside (0, 1]",
                    c[0], c[1]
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
    /// covered fraction), and restart the water balance from there.
    pub fn fill_still_water(&mut self, level: f64, x_max: f64) {
        let g = self.cfg.grid;
        let [nx, nz] = g.cells;
        let [dx, dz] = g.spacing;
        for j in 0..nz {
            for i in 0..nx {
                let k = g.cell_index([i, j]);
                if self.solid[k] {
                    continue;
                }
                let x0 = g.origin[0] + i as f64 * dx;
                let z0 = g.origin[1] + j as f64 * dz;
                let fx = ((x_max - x0) / dx).clamp(0.0, 1.0);
                let fz = ((level - z0) / dz).clamp(0.0, 1.0);
                self.fraction[k] = self.fraction[k].max(fx * fz);
            }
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

    /// Stored water: the integral of n f [m^3/m].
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

    #[inline]
    fn face_porosity_x(&self, i: usize, j: usize) -> f64 {
        let [nx, _] = self.cfg.grid.cells;
        let n = &self.porosity;
        if i == 0 {
            n[nx * j]
        } else if i == nx {
            n[nx - 1 + nx * j]
        } else {
            0.5 * (n[i - 1 + nx * j] + n[i + nx * j])
        }
    }

    #[inline]
    fn face_porosity_z(&self, i: usize, j: usize) -> f64 {
        let [nx, nz] = self.cfg.grid.cells;
        let n = &self.porosity;
        if j == 0 {
            n[i]
        } else if j == nz {
            n[i + nx * (nz - 1)]
        } else {
            0.5 * (n[i + nx * (j - 1)] + n[i + nx * j])
        }
    }

    /// The largest stable sub-step for the current velocity field [s].
    pub fn stable_substep(&self) -> f64 {
        let g = self.cfg.grid;
        let nx = g.cells[0];
        let nz = self.active_rows;
        let [dx, dz] = g.spacing;
        let mut rate: f64 = 0.0;
        for j in 0..nz {
            for i in 0..=nx {
                let u = self.ux[i + (nx + 1) * j];
                if u != 0.0 {
                    rate = rate.max(u.abs() / (self.face_porosity_x(i, j) * dx));
                }
            }
        }
        for j in 0..=nz {
            for i in 0..nx {
                let u = self.uz[i + nx * j];
                if u != 0.0 {
                    rate = rate.max(u.abs() / (self.face_porosity_z(i, j) * dz));
                }
            }
        }
        let h = dx.min(dz);
        let gmag =
            (self.cfg.physics.gravity[0].powi(2) + self.cfg.physics.gravity[1].powi(2)).sqrt();
        // The gravity-wave speed sqrt(g h) bounds what a face gains within one sub-step.
        rate += (gmag * h).sqrt() / h;
        // The inlet velocity may rise within the step: include the largest it reaches.
        let nu = self.cfg.physics.viscosity / self.cfg.physics.density;
        let mut step = self.cfg.numerics.cfl / rate.max(1e-30);
        if nu > 0.0 {
            step = step.min(0.4 / (nu * (1.0 / (dx * dx) + 1.0 / (dz * dz))));
        }
        step.min(self.cfg.numerics.max_substep)
    }

    /// Inlet velocity of a face carrying `share` of q at time t [m/s].
    fn inlet_velocity(&self, share: f64, t: f64) -> f64 {
        let q = self.cfg.hydrograph.discharge(t) / self.cfg.physics.flume_width;
        q * share / self.cfg.grid.spacing[1]
    }

    /// Advance by exactly `dt` from `t`, in as many stable sub-steps as needed.
    pub fn advance(&mut self, t: f64, dt: f64) -> Result<AdvanceReport, FluidError> {
        let t_end = t + dt;
        let mut now = t;
        let mut report = AdvanceReport {
            substeps: 0,
            smallest_substep: f64::INFINITY,
        };
        while now < t_end {
            let remaining = t_end - now;
            let stable = self.stable_substep();
            let h = if remaining <= stable {
                remaining
            } else if remaining < 2.0 * stable {
                // Two equal halves rather than a full step and a sliver.
                0.5 * remaining
            } else {
                stable
            };
            self.substep(now, h)?;
            report.substeps += 1;
            report.smallest_substep = report.smallest_substep.min(h);
            now = if h == remaining { t_end } else { now + h };
        }
        Ok(report)
    }

    /// One sub-step of length h from time t.
    pub fn substep(&mut self, t: f64, h: f64) -> Result<(), FluidError> {
        let g = self.cfg.grid;
        let [nx, nz] = g.cells;
        for k in 0..nx * nz {
            self.wet[k] = !self.solid[k] && self.fraction[k] >= WET_THRESHOLD;
        }
        self.update_active_rows();
        self.active_cell_updates += (nx * self.active_rows) as u64;
        self.set_boundary_velocities(t + 0.5 * h);
        let clock = std::time::Instant::now();
        let (ux_star, uz_star) = self.predictor(h);
        self.ux = ux_star;
        self.uz = uz_star;
        let t1 = clock.elapsed().as_secs_f64();
        self.project(t, h)?;
        let t2 = clock.elapsed().as_secs_f64();
        self.extrapolate();
        let t3 = clock.elapsed().as_secs_f64();
        self.advect_fraction(h);
        let t4 = clock.elapsed().as_secs_f64();
        for (acc, d) in self.timing.iter_mut().zip([t1, t2 - t1, t3 - t2, t4 - t3]) {
            *acc += d;
        }
        self.substeps += 1;
        self.check(t + h)
    }

    /// Recompute `active_rows`; when it shrinks, clear the rows it gives up so that the
    /// invariant (rest and dry above) holds whatever they held.
    fn update_active_rows(&mut self) {
        let g = self.cfg.grid;
        let [nx, nz] = g.cells;
        let dz = g.spacing[1];
        let highest_water = (0..nx * nz)
            .rev()
            .find(|&k| self.fraction[k] > 0.0)
            .map_or(0, |k| k / nx + 1);
        let inlet_top = self.cfg.boundaries.inlet.map_or(0, |(_, z1)| {
            (((z1 - g.origin[1]) / dz).ceil().max(0.0) as usize).min(nz)
        });
        let rows = (highest_water.max(inlet_top) + ACTIVE_MARGIN).min(nz);
        let old = self.active_rows;
        if rows < old {
            self.ux[(nx + 1) * rows..(nx + 1) * old]
                .iter_mut()
                .for_each(|u| *u = 0.0);
            self.uz[nx * (rows + 1)..nx * (old + 1)]
                .iter_mut()
                .for_each(|u| *u = 0.0);
            self.pressure[nx * rows..nx * old]
                .iter_mut()
                .for_each(|p| *p = 0.0);
        }
        self.active_rows = rows;
    }

    fn set_boundary_velocities(&mut self, t: f64) {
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
    fn predictor(&mut self, h: f64) -> (Vec<f64>, Vec<f64>) {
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

    /// Distance from the centre of wet cell `c` to the interface towards air cell `a`, in
    /// cells: `f_c - 1/2` inside c plus `f_a` into a (exact for an interface normal to the
    /// line of centres), kept away from zero so the coefficient stays bounded.
    #[inline]
    fn interface_distance(&self, c: usize, a: usize) -> f64 {
        (self.fraction[c] - 0.5 + self.fraction[a]).clamp(self.cfg.numerics.theta_min, 1.0)
    }

    /// Solve for the pressure and make the velocity divergence-free in the wet cells.
    fn project(&mut self, t: f64, h: f64) -> Result<(), FluidError> {
        let g = self.cfg.grid;
        let [nx, nz] = g.cells;
        let [dx, dz] = g.spacing;
        let rho = self.cfg.physics.density;
        // The unknowns are a pattern of cells covering the wet ones with a margin; cells of
        // the pattern that are not wet get the identity row p = 0. The symbolic analysis
        // then survives the free surface moving by a cell, and is redone only when a wet
        // cell leaves the pattern or the pattern has grown far larger than the water.
        let wet_count = self.wet.iter().filter(|&&w| w).count();
        self.pressure[..nx * self.active_rows]
            .iter_mut()
            .for_each(|p| *p = 0.0);
        if wet_count == 0 {
            return Ok(());
        }
        let escaped = (0..nx * nz).any(|k| self.wet[k] && !self.in_pattern[k]);
        if escaped || self.wet_list.len() > 2 * wet_count + 4 * (nx + nz) {
            for k in 0..nx * nz {
                let (i, j) = (k % nx, k / nx);
                let near = self.wet[k]
                    || (i > 0 && self.wet[k - 1])
                    || (i + 1 < nx && self.wet[k + 1])
                    || (j > 0 && self.wet[k - nx])
                    || (j + 1 < nz && self.wet[k + nx]);
                self.in_pattern[k] = near && !self.solid[k];
            }
            self.wet_list.clear();
            for k in 0..nx * nz {
                if self.in_pattern[k] {
                    self.unknown[k] = self.wet_list.len() as u32;
                    self.wet_list.push(k as u32);
                } else {
                    self.unknown[k] = u32::MAX;
                }
            }
        }
        let m = self.wet_list.len();
        self.csc.clear();
        self.rhs.clear();
        let (ix2, iz2) = (1.0 / (dx * dx), 1.0 / (dz * dz));
        for r in 0..m {
            let k = self.wet_list[r] as usize;
            let (i, j) = (k % nx, k / nx);
            let mut diag = 0.0;
            let mut lower: [(usize, f64); 2] = [(usize::MAX, 0.0); 2];
            if !self.wet[k] {
                // Identity row, with explicit zeros towards later pattern neighbours.
                self.rhs.push(0.0);
                diag = 1.0;
                if i + 1 < nx && self.in_pattern[k + 1] {
                    lower[0] = (self.unknown[k + 1] as usize, 0.0);
                }
                if j + 1 < nz && self.in_pattern[k + nx] {
                    lower[1] = (self.unknown[k + nx] as usize, 0.0);
                }
            } else {
                let fx_l = i + (nx + 1) * j;
                let fx_r = fx_l + 1;
                let fz_b = i + nx * j;
                let fz_t = fz_b + nx;
                let div =
                    (self.ux[fx_r] - self.ux[fx_l]) / dx + (self.uz[fz_t] - self.uz[fz_b]) / dz;
                self.rhs.push(-rho / h * div);
                // (face kind, neighbour cell, coefficient without the interface distance)
                let faces = [
                    (
                        self.xface[fx_l],
                        i.checked_sub(1).map(|q| q + nx * j),
                        self.beta_x[fx_l] * self.face_porosity_x(i, j) * ix2,
                    ),
                    (
                        self.xface[fx_r],
                        (i + 1 < nx).then(|| k + 1),
                        self.beta_x[fx_r] * self.face_porosity_x(i + 1, j) * ix2,
                    ),
                    (
                        self.zface[fz_b],
                        j.checked_sub(1).map(|q| i + nx * q),
                        self.beta_z[fz_b] * self.face_porosity_z(i, j) * iz2,
                    ),
                    (
                        self.zface[fz_t],
                        (j + 1 < nz).then(|| k + nx),
                        self.beta_z[fz_t] * self.face_porosity_z(i, j + 1) * iz2,
                    ),
                ];
                for (side, (kind, nb, w)) in faces.into_iter().enumerate() {
                    let slot = if side == 1 { 0 } else { 1 };
                    match kind {
                        Face::Wall(_) | Face::Inlet(_) => {}
                        Face::Outflow => diag += w / 0.5,
                        Face::Interior => {
                            let Some(nb) = nb else { continue };
                            let later = nb > k && self.in_pattern[nb];
                            if self.wet[nb] {
                                diag += w;
                                if later {
                                    lower[slot] = (self.unknown[nb] as usize, -w);
                                }
                            } else {
                                diag += w / self.interface_distance(k, nb);
                                if later {
                                    lower[slot] = (self.unknown[nb] as usize, 0.0);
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
        let mut rhs = std::mem::take(&mut self.rhs);
        let solved = self
            .pressure_solver
            .solve(&self.wet_list, &self.csc, &mut rhs);
        if let Err(reason) = solved {
            let k = self.wet.iter().position(|&w| w).unwrap_or(0);
            self.rhs = rhs;
            return Err(FluidError::PressureSolve {
                t,
                wet_cells: wet_count,
                i: k % nx,
                j: k / nx,
                reason,
            });
        }
        for r in 0..m {
            self.pressure[self.wet_list[r] as usize] = rhs[r];
        }
        self.rhs = rhs;
        // Velocity correction on every face touching a wet cell.
        let p = &self.pressure;
        let c = h / rho;
        let rows = self.active_rows;
        for j in 0..rows {
            for i in 0..=nx {
                let f = i + (nx + 1) * j;
                let l = (i > 0).then(|| i - 1 + nx * j);
                let r = (i < nx).then(|| i + nx * j);
                let wl = l.is_some_and(|q| self.wet[q]);
                let wr = r.is_some_and(|q| self.wet[q]);
                let grad = match (self.xface[f], l, r) {
                    (Face::Interior, Some(l), Some(r)) => match (wl, wr) {
                        (true, true) => (p[r] - p[l]) / dx,
                        (true, false) => -p[l] / (self.interface_distance(l, r) * dx),
                        (false, true) => p[r] / (self.interface_distance(r, l) * dx),
                        (false, false) => continue,
                    },
                    (Face::Outflow, Some(l), None) if wl => -p[l] / (0.5 * dx),
                    (Face::Outflow, None, Some(r)) if wr => p[r] / (0.5 * dx),
                    _ => continue,
                };
                self.ux[f] -= c * self.beta_x[f] * self.face_porosity_x(i, j) * grad;
            }
        }
        for j in 0..=rows {
            for i in 0..nx {
                let f = i + nx * j;
                let b = (j > 0).then(|| i + nx * (j - 1));
                let a = (j < nz).then(|| i + nx * j);
                let wb = b.is_some_and(|q| self.wet[q]);
                let wa = a.is_some_and(|q| self.wet[q]);
                let grad = match (self.zface[f], b, a) {
                    (Face::Interior, Some(b), Some(a)) => match (wb, wa) {
                        (true, true) => (p[a] - p[b]) / dz,
                        (true, false) => -p[b] / (self.interface_distance(b, a) * dz),
                        (false, true) => p[a] / (self.interface_distance(a, b) * dz),
                        (false, false) => continue,
                    },
                    (Face::Outflow, Some(b), None) if wb => -p[b] / (0.5 * dz),
                    (Face::Outflow, None, Some(a)) if wa => p[a] / (0.5 * dz),
                    _ => continue,
                };
                self.uz[f] -= c * self.beta_z[f] * self.face_porosity_z(i, j) * grad;
            }
        }
        Ok(())
    }

    /// Fill the faces that touch no wet cell with the average of their known neighbours,
    /// layer by layer (Jacobi order, so the result does not depend on the loop order).
    fn extrapolate(&mut self) {
        let g = self.cfg.grid;
        let [nx, nz] = g.cells;
        // Faces of the active rows only (the rest are at rest, see `active_rows`).
        let rows = self.active_rows;
        let (nfx, nfz, ncell) = ((nx + 1) * rows, nx * (rows + 1), nx * rows);
        let wet = &self.wet;
        // Known: fixed faces and faces next to a wet cell.
        let mut known_x: Vec<bool> = (0..nfx)
            .map(|f| {
                let (i, j) = (f % (nx + 1), f / (nx + 1));
                matches!(self.xface[f], Face::Wall(_) | Face::Inlet(_))
                    || (i > 0 && wet[i - 1 + nx * j])
                    || (i < nx && wet[i + nx * j])
            })
            .collect();
        let mut known_z: Vec<bool> = (0..nfz)
            .map(|f| {
                let (i, j) = (f % nx, f / nx);
                matches!(self.zface[f], Face::Wall(_) | Face::Inlet(_))
                    || (j > 0 && wet[i + nx * (j - 1)])
                    || (j < nz && wet[i + nx * j])
            })
            .collect();
        let is_wall_x = |f: usize| matches!(self.xface[f], Face::Wall(_));
        let is_wall_z = |f: usize| matches!(self.zface[f], Face::Wall(_));
        // Only faces within two cells of water can carry it or enter a stencil that does:
        // the extrapolation visits those alone (most of the flume is air).
        let mut band: Vec<bool> = (0..ncell).map(|k| self.fraction[k] > 0.0).collect();
        for _ in 0..2 {
            let prev = band.clone();
            for k in 0..ncell {
                let (i, j) = (k % nx, k / nx);
                band[k] = prev[k]
                    || (i > 0 && prev[k - 1])
                    || (i + 1 < nx && prev[k + 1])
                    || (j > 0 && prev[k - nx])
                    || (j + 1 < rows && prev[k + nx]);
            }
        }
        let cand_x: Vec<usize> = (0..nfx)
            .filter(|&f| {
                let (i, j) = (f % (nx + 1), f / (nx + 1));
                !known_x[f] && ((i > 0 && band[i - 1 + nx * j]) || (i < nx && band[i + nx * j]))
            })
            .collect();
        let cand_z: Vec<usize> = (0..nfz)
            .filter(|&f| {
                let (i, j) = (f % nx, f / nx);
                !known_z[f] && ((j > 0 && band[i + nx * (j - 1)]) || (j < rows && band[i + nx * j]))
            })
            .collect();
        let mut new_x = Vec::new();
        let mut new_z = Vec::new();
        for _ in 0..EXTRAPOLATION_LAYERS {
            new_x.clear();
            for &f in &cand_x {
                if known_x[f] {
                    continue;
                }
                let (i, j) = (f % (nx + 1), f / (nx + 1));
                let mut s = 0.0;
                let mut c = 0;
                let mut take = |q: usize| {
                    if known_x[q] && !is_wall_x(q) {
                        s += self.ux[q];
                        c += 1;
                    }
                };
                if i > 0 {
                    take(f - 1);
                }
                if i < nx {
                    take(f + 1);
                }
                if j > 0 {
                    take(f - (nx + 1));
                }
                if j + 1 < rows {
                    take(f + nx + 1);
                }
                if c > 0 {
                    new_x.push((f, s / c as f64));
                }
            }
            new_z.clear();
            for &f in &cand_z {
                if known_z[f] {
                    continue;
                }
                let (i, j) = (f % nx, f / nx);
                let mut s = 0.0;
                let mut c = 0;
                let mut take = |q: usize| {
                    if known_z[q] && !is_wall_z(q) {
                        s += self.uz[q];
                        c += 1;
                    }
                };
                if i > 0 {
                    take(f - 1);
                }
                if i + 1 < nx {
                    take(f + 1);
                }
                if j > 0 {
                    take(f - nx);
                }
                if j < rows {
                    take(f + nx);
                }
                if c > 0 {
                    new_z.push((f, s / c as f64));
                }
            }
            if new_x.is_empty() && new_z.is_empty() {
                break;
            }
            for &(f, v) in &new_x {
                self.ux[f] = v;
                known_x[f] = true;
            }
            for &(f, v) in &new_z {
                self.uz[f] = v;
                known_z[f] = true;
            }
        }
        // Beyond the extrapolation band there is no water to carry: rest.
        for f in 0..nfx {
            if !known_x[f] {
                self.ux[f] = 0.0;
            }
        }
        for f in 0..nfz {
            if !known_z[f] {
                self.uz[f] = 0.0;
            }
        }
    }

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
    fn advect_fraction(&mut self, h: f64) {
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

    /// A diverging step is an error naming where and what.
    fn check(&self, t: f64) -> Result<(), FluidError> {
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

    /// Bottom pressure head p / (rho g) at x [m], interpolated between column centres.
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

    /// The cells of the pressure pattern: part of the state, since the factorisation's
    /// ordering (and so the last bits of the pressure) depends on it.
    pub fn pattern_mask(&self) -> &[bool] {
        &self.in_pattern
    }

    /// Restore the pressure pattern (from a saved state).
    pub fn set_pattern_mask(&mut self, mask: &[bool]) -> Result<(), FluidError> {
        if mask.len() != self.in_pattern.len() {
            return Err(FluidError::Input(format!(
                "pattern mask needs {} cells, got {}",
                self.in_pattern.len(),
                mask.len()
            )));
        }
        // A restored state may hold water anywhere: widen the active rows; the next
        // sub-step narrows them again exactly as the saving run did.
        self.active_rows = self.cfg.grid.cells[1];
        self.wet_list.clear();
        for (k, &m) in mask.iter().enumerate() {
            let m = m && !self.solid[k];
            self.in_pattern[k] = m;
            if m {
                self.unknown[k] = self.wet_list.len() as u32;
                self.wet_list.push(k as u32);
            } else {
                self.unknown[k] = u32::MAX;
            }
        }
        Ok(())
    }

    /// Symbolic Cholesky analyses computed and reused so far.
    pub fn factorisation_counts(&self) -> (u64, u64) {
        (
            self.pressure_solver.symbolic_builds,
            self.pressure_solver.symbolic_reuses,
        )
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
