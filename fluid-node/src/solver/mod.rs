//! The porous Navier-Stokes solver with a free surface (docs/MODEL.md section 1) on a staggered
//! (MAC) grid of any dimension `D` (2: x, z; 3: x, y, z): Darcy velocity on the faces,
//! pressure, porosity and the volume fraction in the cells.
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
//!
//! The dimension is a const parameter, as in `pressure` and `schemas::grid`: every step
//! loops over the D face arrays `u[a]` with the same code. In 2D the loops do the same
//! floating-point operations in the same order as the 2D-only solver they replaced (sums
//! over axes start from the x term, never from 0), so the 2D results keep their bits
//! (tests/golden_2d.rs).

mod balance;
mod band;
mod config;
mod diagnostics;
mod extrapolation;
mod momentum;
mod projection;
#[cfg(test)]
mod testing;
mod vof;

pub use balance::WaterBalance;
pub use config::{
    Boundaries, CellIndex, FluidConfig, FluidError, Numerics, Physics, Position, Rect,
    SideCondition, WallKind,
};

use crate::grid::{Grid, MIN_CELLS};
use crate::pressure::{LowerCsc, PressureSolver};
use band::{Band, Span, BAND_MARGIN};

/// A cell counts as wet (a pressure unknown) when its centre is in water: f >= 0.5.
pub const WET_THRESHOLD: f64 = 0.5;
/// Porosity above 1 by at most this much is taken as 1 (round-off in a mapper's field).
const POROSITY_ROUND_OFF: f64 = 1e-9;
/// Layers of faces the velocity is extrapolated into the air.
const EXTRAPOLATION_LAYERS: usize = 4;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Face {
    /// Between two open cells.
    Interior,
    /// No flow: the box walls and the faces of obstacles.
    Wall(WallKind),
    /// Prescribed inflow of the hydrograph; the share of q this face carries.
    Inlet(f64),
    /// A prescribed Darcy velocity along the axis [m/s] (`SideCondition::Inflow`).
    Inflow(f64),
    /// Zero pressure beyond the face.
    Outflow,
}

impl Face {
    /// Faces whose velocity the boundary conditions fix.
    #[inline]
    fn is_fixed(self) -> bool {
        matches!(self, Face::Wall(_) | Face::Inlet(_) | Face::Inflow(_))
    }
}

/// Multi-index of entry `k` of an array of shape `shape` (axis 0 fastest).
#[inline]
fn multi_index<const D: usize>(shape: [usize; D], mut k: usize) -> [usize; D] {
    let mut idx = [0; D];
    for a in 0..D {
        idx[a] = k % shape[a];
        k /= shape[a];
    }
    idx
}

/// The next multi-index of an array of shape `shape` in storage order (axis 0 fastest):
/// loops over an array carry the index along instead of dividing for it.
#[inline]
fn step_index<const D: usize>(idx: &mut [usize; D], shape: &[usize; D]) {
    for a in 0..D {
        idx[a] += 1;
        if idx[a] < shape[a] {
            return;
        }
        idx[a] = 0;
    }
}

/// The arrays of `a`, leaving empty ones (`std::mem::take` for an array of any length).
#[inline]
fn take_arrays<T, const D: usize>(a: &mut [Vec<T>; D]) -> [Vec<T>; D] {
    std::array::from_fn(|i| std::mem::take(&mut a[i]))
}

/// Strides of an array of shape `shape` (axis 0 fastest).
#[inline]
fn strides<const D: usize>(shape: [usize; D]) -> [usize; D] {
    let mut s = [1; D];
    for a in 1..D {
        s[a] = s[a - 1] * shape[a - 1];
    }
    s
}

/// The solver state and its work arrays, on a `D`-dimensional grid (2 by default).
pub struct FluidSolver<const D: usize = 2> {
    pub cfg: FluidConfig<D>,
    solid: Vec<bool>,
    /// The kind of every face, per axis.
    faces: [Vec<Face>; D],
    /// Strides of the face arrays: `face_strides[a][b]` along axis b in the faces of axis a.
    face_strides: [[usize; D]; D],
    /// Strides of the cell arrays.
    cell_strides: [usize; D],
    /// Porosity per cell \[1\].
    pub porosity: Vec<f64>,
    /// Volume fraction of the pore space filled with water, per cell \[1\].
    pub fraction: Vec<f64>,
    /// Darcy velocity normal to the faces of each axis [m/s]: `u[0]` on the x-faces
    /// ((nx + 1) nz in 2D), `u[D - 1]` on the z-faces, `u[1]` on the y-faces in 3D; each
    /// indexed as `Grid::face_index`.
    pub u: [Vec<f64>; D],
    /// Pressure \[Pa\], 0 outside the wet cells.
    pub pressure: Vec<f64>,
    /// The water balance, per metre of width in 2D [m^3/m], in m^3 in 3D.
    pub balance: WaterBalance,
    /// Wall time spent in the predictor, the pressure solve and correction, the
    /// extrapolation and the VOF advection \[s\] (statistics, not state).
    pub timing: [f64; 4],
    /// Cells of the active band summed over the sub-steps: the cell-updates actually done
    /// (statistic, not state; the rest of the grid is air at rest and skipped).
    pub active_cell_updates: u64,
    /// Sub-steps taken since the start (also fixes the VOF sweep order).
    pub substeps: u64,
    /// The cells that can hold or receive water in this sub-step (module `band`): outside
    /// them every face is at rest, every cell dry and at zero pressure, so no stage visits
    /// them. After a sub-step, the band it used (the velocities are zero outside it).
    band: Band<D>,
    /// The band of the sub-step before: where the work arrays hold its values.
    prev_band: Band<D>,
    /// Per line of cells, the cells water enters through (the inlet, inflow sides).
    sources: Vec<Span>,
    /// Per line of cells, the span of the pressure pattern.
    pattern_spans: Vec<Span>,
    /// The whole grid as the band, every sub-step (to check the band against).
    full_sweep: bool,
    /// The faces the boundary conditions fix, per axis.
    fixed: [Vec<u32>; D],
    // work arrays, each at rest (0, 1 or false) outside the band between uses
    beta: [Vec<f64>; D],
    /// The predictor's output, swapped with `u`; zero everywhere between sub-steps.
    u_next: [Vec<f64>; D],
    /// The extrapolation's known faces and its cells near water.
    known: [Vec<bool>; D],
    near: [Vec<bool>; 2],
    /// The VOF's face fluxes and cell changes, and the frozen wet indicator.
    flux: [Vec<f64>; D],
    change: Vec<f64>,
    indicator: Vec<f64>,
    wet: Vec<bool>,
    unknown: Vec<u32>,
    /// Cells of the pressure pattern (wet cells and a margin), in grid order.
    wet_list: Vec<u32>,
    in_pattern: Vec<bool>,
    csc: LowerCsc,
    rhs: Vec<f64>,
    /// The previous pressure over the pattern: the multigrid's initial guess, then its
    /// solution.
    guess: Vec<f64>,
    pressure_solver: PressureSolver<D>,
    /// The discharge of the whole flume an importer set (the `inflow_discharge` input)
    /// [m^3/s], in place of the hydrograph's from then on; None: the hydrograph's.
    discharge_override: Option<f64>,
}

/// Statistics of the last `advance` call.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AdvanceReport {
    pub substeps: u32,
    pub smallest_substep: f64,
}

impl<const D: usize> FluidSolver<D> {
    pub fn new(cfg: FluidConfig<D>) -> Result<Self, FluidError> {
        if !(2..=3).contains(&D) {
            return Err(FluidError::Input(format!(
                "the fluid solves in 2D or 3D, not in {D} dimensions"
            )));
        }
        let g = cfg.grid;
        g.require_cells(MIN_CELLS)
            .map_err(|e| FluidError::Input(format!("grid: {e}")))?;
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
        let ncell = g.cell_count();
        let solid: Vec<bool> = (0..ncell)
            .map(|k| {
                let c = g.cell_centre(g.cell_multi_index(k));
                cfg.obstacles.iter().any(|r| r.contains([c[0], c[D - 1]]))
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
        for a in 0..D {
            for upper in [false, true] {
                if let SideCondition::Inflow(v) = b.side::<D>(a, upper) {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(FluidError::Input(format!(
                            "an inflow side needs a finite velocity >= 0 into the box, got {v} m/s"
                        )));
                    }
                }
            }
        }
        let faces: [Vec<Face>; D] = std::array::from_fn(|a| Self::face_kinds(&g, b, &solid, a));
        let fixed: [Vec<u32>; D] = std::array::from_fn(|a| {
            (0..faces[a].len())
                .filter(|&f| faces[a][f].is_fixed())
                .map(|f| f as u32)
                .collect()
        });
        // The cells beside the faces water enters through.
        let nx = g.cells[0];
        let mut sources = vec![Span::EMPTY; ncell / nx];
        for a in 0..D {
            let shape = g.face_shape(a);
            for (f, face) in faces[a].iter().enumerate() {
                if !matches!(face, Face::Inlet(_) | Face::Inflow(_)) {
                    continue;
                }
                let idx = multi_index(shape, f);
                let mut cell = idx;
                if idx[a] == g.cells[a] {
                    cell[a] -= 1;
                }
                let k = g.cell_index(cell);
                let i = (k % nx) as u32;
                sources[k / nx] = sources[k / nx].hull(Span { lo: i, hi: i + 1 });
            }
        }
        Ok(FluidSolver {
            porosity: vec![1.0; ncell],
            fraction: vec![0.0; ncell],
            u: std::array::from_fn(|a| vec![0.0; g.face_count(a)]),
            pressure: vec![0.0; ncell],
            balance: WaterBalance::default(),
            timing: [0.0; 4],
            active_cell_updates: 0,
            substeps: 0,
            band: Band::full(&g),
            prev_band: Band::full(&g),
            sources,
            pattern_spans: vec![Span::EMPTY; ncell / nx],
            full_sweep: false,
            fixed,
            beta: std::array::from_fn(|a| vec![1.0; g.face_count(a)]),
            u_next: std::array::from_fn(|a| vec![0.0; g.face_count(a)]),
            known: std::array::from_fn(|a| vec![false; g.face_count(a)]),
            near: std::array::from_fn(|_| vec![false; ncell]),
            flux: std::array::from_fn(|a| vec![0.0; g.face_count(a)]),
            change: vec![0.0; ncell],
            indicator: vec![0.0; ncell],
            wet: vec![false; ncell],
            unknown: vec![u32::MAX; ncell],
            wet_list: Vec::new(),
            in_pattern: vec![false; ncell],
            csc: LowerCsc::default(),
            rhs: Vec::new(),
            guess: Vec::new(),
            pressure_solver: PressureSolver::new(cfg.numerics.pressure_solver, g.cells),
            discharge_override: None,
            face_strides: std::array::from_fn(|a| strides(g.face_shape(a))),
            cell_strides: strides(g.cells),
            solid,
            faces,
            cfg,
        })
    }

    /// The kind of every face normal to `axis`: box sides, the inlet on the left side,
    /// obstacle faces (slip walls), interior.
    fn face_kinds(g: &Grid<D>, b: &Boundaries, solid: &[bool], axis: usize) -> Vec<Face> {
        let dz = g.spacing[D - 1];
        let side = |upper: bool| match b.side::<D>(axis, upper) {
            SideCondition::Wall(w) => Face::Wall(w),
            SideCondition::Outflow => Face::Outflow,
            SideCondition::Inflow(v) => Face::Inflow(if upper { -v } else { v }),
        };
        let shape = g.face_shape(axis);
        let n = g.cells[axis];
        (0..g.face_count(axis))
            .map(|f| {
                let idx = multi_index(shape, f);
                let mut below = idx;
                below[axis] = idx[axis].wrapping_sub(1);
                if idx[axis] == 0 {
                    let mut face = side(false);
                    if axis == 0 {
                        let z0 = g.origin[D - 1] + idx[D - 1] as f64 * dz;
                        let zc = z0 + 0.5 * dz;
                        if let Some(za) = b.left_outflow_above {
                            if zc > za {
                                face = Face::Outflow;
                            }
                        }
                        if let Some((a0, a1)) = b.inlet {
                            let overlap = (z0 + dz).min(a1) - z0.max(a0);
                            if overlap > 0.0 {
                                face = Face::Inlet(overlap / (a1 - a0));
                            }
                        }
                    }
                    if solid[g.cell_index(idx)] {
                        face = Face::Wall(WallKind::Slip);
                    }
                    face
                } else if idx[axis] == n {
                    if solid[g.cell_index(below)] {
                        Face::Wall(WallKind::Slip)
                    } else {
                        side(true)
                    }
                } else if solid[g.cell_index(below)] || solid[g.cell_index(idx)] {
                    Face::Wall(WallKind::Slip)
                } else {
                    Face::Interior
                }
            })
            .collect()
    }

    pub fn grid(&self) -> &Grid<D> {
        &self.cfg.grid
    }

    /// True for cells inside an obstacle.
    pub fn is_solid(&self, cell: usize) -> bool {
        self.solid[cell]
    }

    /// Cells in one layer of constant z (nx in 2D, nx ny in 3D).
    #[inline]
    fn layer(&self) -> usize {
        self.cfg.grid.cells[..D - 1].iter().product()
    }

    /// Index of the face normal to `axis` at multi-index `idx` (the lower face of cell
    /// `idx`), from the cached strides.
    #[inline]
    fn face_at(&self, axis: usize, idx: [usize; D]) -> usize {
        let s = &self.face_strides[axis];
        let mut f = idx[0] * s[0];
        for b in 1..D {
            f += idx[b] * s[b];
        }
        f
    }

    /// Index of the cell at multi-index `idx`, from the cached strides.
    #[inline]
    fn cell_at(&self, idx: [usize; D]) -> usize {
        let s = &self.cell_strides;
        let mut k = idx[0];
        for a in 1..D {
            k += idx[a] * s[a];
        }
        k
    }

    /// The cells below (lower along `axis`) and above a face, where they exist.
    #[inline]
    fn face_cells(&self, axis: usize, idx: [usize; D]) -> (Option<usize>, Option<usize>) {
        // The cell the face's multi-index names (one past the box on the upper side), and
        // the one below it along the axis.
        self.cells_beside(axis, idx, self.cell_at(idx))
    }

    /// [`Self::face_cells`] given `k = cell_at(idx)`, which a loop along a line of faces
    /// has as its first cell plus the offset along x.
    #[inline]
    fn cells_beside(
        &self,
        axis: usize,
        idx: [usize; D],
        k: usize,
    ) -> (Option<usize>, Option<usize>) {
        let lower = (idx[axis] > 0).then(|| k - self.cell_strides[axis]);
        let upper = (idx[axis] < self.cfg.grid.cells[axis]).then_some(k);
        (lower, upper)
    }

    /// Porosity of a face: the mean of its two cells, or its one cell on the box sides.
    #[inline]
    fn face_porosity(&self, axis: usize, idx: [usize; D]) -> f64 {
        self.porosity_between(self.face_cells(axis, idx))
    }

    /// [`Self::face_porosity`] from the face's cells, for loops that know them already.
    #[inline]
    fn porosity_between(&self, cells: (Option<usize>, Option<usize>)) -> f64 {
        let n = &self.porosity;
        match cells {
            (Some(l), Some(r)) => 0.5 * (n[l] + n[r]),
            (None, Some(c)) | (Some(c), None) => n[c],
            (None, None) => 1.0,
        }
    }

    /// The gravity component along `axis` [m/s^2]: (x, z) from the physics, none along y.
    #[inline]
    fn gravity_along(&self, axis: usize) -> f64 {
        let g = self.cfg.physics.gravity;
        if axis == 0 {
            g[0]
        } else if axis == D - 1 {
            g[1]
        } else {
            0.0
        }
    }

    /// The largest stable sub-step for the current velocity field \[s\].
    pub fn stable_substep(&self) -> f64 {
        let g = self.cfg.grid;
        let mut rate: f64 = 0.0;
        for a in 0..D {
            let shape = g.face_shape(a);
            let ua = &self.u[a];
            for (start, mut idx, lo, hi) in band::spans(shape, &self.band.faces[a]) {
                let k0 = self.cell_at(idx);
                for (i, &u) in ua[start..start + hi].iter().enumerate().skip(lo) {
                    if u != 0.0 {
                        idx[0] = i;
                        let n_f = self.porosity_between(self.cells_beside(a, idx, k0 + i));
                        rate = rate.max(u.abs() / (n_f * g.spacing[a]));
                    }
                }
            }
        }
        let mut h = g.spacing[0];
        for a in 1..D {
            h = h.min(g.spacing[a]);
        }
        let gmag =
            (self.cfg.physics.gravity[0].powi(2) + self.cfg.physics.gravity[1].powi(2)).sqrt();
        // The gravity-wave speed sqrt(g h) bounds what a face gains within one sub-step.
        rate += (gmag * h).sqrt() / h;
        let nu = self.cfg.physics.viscosity / self.cfg.physics.density;
        let mut step = self.cfg.numerics.cfl / rate.max(1e-30);
        if nu > 0.0 {
            let mut inverse_squares = 1.0 / (g.spacing[0] * g.spacing[0]);
            for a in 1..D {
                inverse_squares += 1.0 / (g.spacing[a] * g.spacing[a]);
            }
            step = step.min(0.4 / (nu * inverse_squares));
        }
        step.min(self.cfg.numerics.max_substep)
    }

    /// Inlet velocity of a face carrying `share` of q at time t [m/s]: q share / dz, the
    /// same in 3D at every y (the inlet spans the width, so a box of width L_y takes q L_y).
    fn inlet_velocity(&self, share: f64, t: f64) -> f64 {
        let q = self.discharge(t) / self.cfg.physics.flume_width;
        q * share / self.cfg.grid.spacing[D - 1]
    }

    /// The discharge of the whole flume entering at time t [m^3/s]: the one set from
    /// outside (an inflow component), else the hydrograph's.
    pub fn discharge(&self, t: f64) -> f64 {
        self.discharge_override
            .unwrap_or_else(|| self.cfg.hydrograph.discharge(t))
    }

    /// Take the discharge from outside from now on, held until set again (a zero-order
    /// hold over each step, as a co-simulation input is).
    pub fn set_discharge(&mut self, q: f64) -> Result<(), FluidError> {
        if !q.is_finite() || q < 0.0 {
            return Err(FluidError::Input(format!(
                "inflow_discharge = {q} m3/s: a discharge must be finite and >= 0"
            )));
        }
        self.discharge_override = Some(q);
        Ok(())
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
        self.update_band();
        let nx = self.cfg.grid.cells[0];
        band::fill(&mut self.wet, &self.prev_band.cells, nx, false);
        for (start, _, lo, hi) in band::spans(self.cfg.grid.cells, &self.band.cells) {
            for k in start + lo..start + hi {
                self.wet[k] = !self.solid[k] && self.fraction[k] >= WET_THRESHOLD;
            }
        }
        self.active_cell_updates += self.band.count as u64;
        self.set_boundary_velocities(t + 0.5 * h);
        let clock = std::time::Instant::now();
        self.predictor(h);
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

    /// The band of this sub-step from the water now (the one before kept as `prev_band`):
    /// the cells with f > 0 and the sources, grown by `BAND_MARGIN`, and the pattern.
    fn update_band(&mut self) {
        let g = self.cfg.grid;
        std::mem::swap(&mut self.band, &mut self.prev_band);
        if self.full_sweep {
            self.band = Band::full(&g);
            return;
        }
        let nx = g.cells[0];
        let seed: Vec<Span> = self
            .fraction
            .chunks_exact(nx)
            .zip(&self.sources)
            .map(|(row, &source)| {
                let water = match row.iter().position(|&f| f > 0.0) {
                    Some(lo) => {
                        let hi = row.iter().rposition(|&f| f > 0.0).unwrap_or(lo) + 1;
                        Span {
                            lo: lo as u32,
                            hi: hi as u32,
                        }
                    }
                    None => Span::EMPTY,
                };
                water.hull(source)
            })
            .collect();
        band::dilate(&g, &seed, BAND_MARGIN, &self.pattern_spans, &mut self.band);
    }

    /// Visit the whole grid every sub-step instead of the band (a check of the band: the
    /// results must not change by a bit).
    pub fn set_full_sweep(&mut self, on: bool) {
        self.full_sweep = on;
    }

    /// The pattern's span per line of cells, after the pattern changed.
    fn update_pattern_spans(&mut self) {
        let nx = self.cfg.grid.cells[0];
        self.pattern_spans.fill(Span::EMPTY);
        for &k in &self.wet_list {
            let k = k as usize;
            let i = (k % nx) as u32;
            let s = &mut self.pattern_spans[k / nx];
            *s = s.hull(Span { lo: i, hi: i + 1 });
        }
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
        // A restored state may hold water anywhere: the whole grid is the band; the next
        // sub-step narrows it again from the water.
        let g = self.cfg.grid;
        self.band = Band::full(&g);
        self.prev_band = Band::full(&g);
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
        self.update_pattern_spans();
        Ok(())
    }

    /// Pressure analyses computed and reused so far: symbolic Cholesky factorisations, or
    /// multigrid hierarchies.
    pub fn factorisation_counts(&self) -> (u64, u64) {
        self.pressure_solver.analysis_counts()
    }

    /// CG iterations of the multigrid pressure solves so far (0 with the Cholesky).
    pub fn pressure_iterations(&self) -> u64 {
        self.pressure_solver.iterations()
    }

    /// The place of a cell for an error message.
    fn cell_place(&self, k: usize) -> (CellIndex, Position) {
        let g = &self.cfg.grid;
        let idx = g.cell_multi_index(k);
        (
            CellIndex(idx.to_vec()),
            Position(g.cell_centre(idx).to_vec()),
        )
    }
}

/// The 2D solver (x, z), the one the component serves.
pub type FluidSolver2 = FluidSolver<2>;
/// The 3D solver (x, y, z).
pub type FluidSolver3 = FluidSolver<3>;

#[cfg(test)]
mod tests;
