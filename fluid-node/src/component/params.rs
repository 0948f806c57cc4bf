//! The fluid's parameters (its section of the case, plus the shared pieces), the 2D or 3D
//! solver configuration they describe, and the solver built from them.

use crate::grid::{Grid, Grid2, GridParams};
use crate::pressure::PressureMethod;
use crate::raster::porosity_from_polygon;
use crate::resistance::{Hydrograph, ResistanceLaw};
use crate::solver::{Boundaries, FluidConfig, FluidSolver, Numerics, Physics, Rect};
use schemas::ModelError;
use serde::{Deserialize, Serialize};

/// A bottom pressure-head sensor (the shared `sensors` piece).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    pub name: String,
    /// Position along the flume \[m\].
    pub x: f64,
    /// Position across the flume \[m\]: required on a 3D grid, refused on a 2D one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<f64>,
}

/// Inlet segment on the upstream wall \[m\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InletParams {
    pub z_min: f64,
    pub z_max: f64,
}

impl Default for InletParams {
    /// Case A: z from 0 to 0.30 m.
    fn default() -> Self {
        InletParams {
            z_min: 0.0,
            z_max: 0.30,
        }
    }
}

/// Still water at the start: filled up to `level` upstream of `x_max` \[m\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialWater {
    pub level: f64,
    pub x_max: f64,
}

/// A rigid rockfill body given as a polygon, rasterised by the fluid itself (uncoupled
/// runs and tests without the mapper; in coupled runs the mapper sets `porosity`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidDam {
    /// Vertices (x, z) \[m\], either orientation.
    pub polygon: Vec<[f64; 2]>,
    /// Porosity of the rockfill \[1\].
    #[serde(default = "default_rock_porosity")]
    pub porosity: f64,
    /// Sub-cell samples per direction.
    #[serde(default = "default_samples")]
    pub samples: usize,
}

fn default_rock_porosity() -> f64 {
    0.41
}
fn default_samples() -> usize {
    8
}
fn default_density() -> f64 {
    1000.0
}
fn default_viscosity() -> f64 {
    1.0e-3
}
fn default_gravity() -> f64 {
    9.81
}
/// The 2D flume width when `flume_width` is absent \[m\] (the Case A and B flume).
const DEFAULT_WIDTH: f64 = 2.46;
/// How far a given `flume_width` may differ from a 3D grid's width \[m\] (round-off of
/// the case's numbers; a real mismatch would scale the inflow).
const WIDTH_TOLERANCE: f64 = 1e-9;
fn default_hydrograph() -> Vec<[f64; 2]> {
    vec![[0.0, 0.0]]
}
fn default_cfl() -> f64 {
    Numerics::default().cfl
}
fn default_max_substep() -> f64 {
    Numerics::default().max_substep
}
fn default_max_velocity() -> f64 {
    Numerics::default().max_velocity
}

/// The fluid's parameters (its section of the case, plus the shared pieces).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidParams {
    pub grid: GridParams,
    #[serde(default)]
    pub obstacles: Vec<Rect>,
    #[serde(default)]
    pub sensors: Vec<Sensor>,
    /// rho_f [kg/m^3], default 1000.
    #[serde(default = "default_density")]
    pub density: f64,
    /// mu [Pa s], default 1.0e-3.
    #[serde(default = "default_viscosity")]
    pub viscosity: f64,
    /// g [m/s^2], default 9.81, acting along -z.
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    /// Flume width W \[m\]: q = Q / W. In 2D default 2.46; in 3D it is the grid's width
    /// y_max - y_min (given, it must equal that within 1e-9 m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flume_width: Option<f64>,
    /// Hydrograph rows [t s, Q m^3/s] for the whole flume, piecewise linear; default no inflow.
    #[serde(default = "default_hydrograph")]
    pub hydrograph: Vec<[f64; 2]>,
    #[serde(default)]
    pub inlet: InletParams,
    /// The upstream wall is a zero-pressure outflow above this height \[m\] (Case B).
    #[serde(default)]
    pub left_outflow_above: Option<f64>,
    /// Resistance law: `{law = "ergun", d50 = 0.03504}` (default), `{law = "quadratic",
    /// alpha, beta}`, `{law = "none"}`.
    #[serde(default)]
    pub resistance: ResistanceLaw,
    #[serde(default)]
    pub initial_water: Option<InitialWater>,
    #[serde(default)]
    pub rigid_dam: Option<RigidDam>,
    /// Courant number (pore velocity + sqrt(g dx)), default 0.4.
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// Largest internal sub-step \[s\], default 0.05.
    #[serde(default = "default_max_substep")]
    pub max_substep: f64,
    /// A pore speed above this is a diverging step [m/s], default 20.
    #[serde(default = "default_max_velocity")]
    pub max_velocity: f64,
    /// The pressure solver: `"cholesky"` (the 2D default) or `"multigrid"`. A 3D fluid
    /// given no `pressure_solver` key takes `Numerics::default_for::<3>()`'s (the
    /// multigrid); `FluidModel::instantiate` sets it here, since a struct cannot tell an
    /// absent key from the default.
    #[serde(default)]
    pub pressure_solver: PressureMethod,
}

impl FluidParams {
    /// The 2D solver configuration these parameters describe (an error for a 3D grid).
    pub fn config(&self) -> Result<FluidConfig, ModelError> {
        let grid: Grid2 = self
            .grid
            .to_grid()
            .map_err(|e| ModelError::BadParameter(format!("grid: {e}")))?;
        let hydrograph = self.hydrograph_and_gravity()?;
        for (i, s) in self.sensors.iter().enumerate() {
            self.check_sensor_x(s)?;
            if let Some(y) = s.y {
                return Err(ModelError::BadParameter(format!(
                    "sensors[{i}].y: sensor `{}` has y = {y} m, but the grid is 2D (no y_min, y_max, ny)",
                    s.name
                )));
            }
        }
        Ok(self.config_on(grid, self.flume_width.unwrap_or(DEFAULT_WIDTH), hydrograph))
    }

    /// The 3D solver configuration these parameters describe (an error for a 2D grid):
    /// the inlet rectangle spans the width on the upstream wall, obstacles are extruded
    /// across y, the flume width is the grid's, and every sensor has a y in the grid.
    pub fn config3(&self) -> Result<FluidConfig<3>, ModelError> {
        let grid = self
            .grid
            .to_grid3()
            .map_err(|e| ModelError::BadParameter(format!("grid: {e}")))?;
        let hydrograph = self.hydrograph_and_gravity()?;
        let (y0, y1) = (grid.origin[1], grid.upper[1]);
        let width = y1 - y0;
        if let Some(w) = self.flume_width {
            // The inlet takes q L_y = (Q / W) L_y: only W = L_y lets Q through.
            // (A NaN compares false: refused too.)
            let equal = (w - width).abs() <= WIDTH_TOLERANCE;
            if !equal {
                return Err(ModelError::BadParameter(format!(
                    "flume_width = {w} m differs from the 3D grid's width y_max - y_min = {width} m; leave it out or make them equal"
                )));
            }
        }
        for (i, s) in self.sensors.iter().enumerate() {
            self.check_sensor_x(s)?;
            match s.y {
                None => {
                    return Err(ModelError::BadParameter(format!(
                        "sensors[{i}].y: sensor `{}` needs a y on a 3D grid",
                        s.name
                    )))
                }
                Some(y) if !(y >= y0 && y <= y1) => {
                    return Err(ModelError::BadParameter(format!(
                    "sensors[{i}].y: sensor `{}` at y = {y} m lies outside the grid [{y0}, {y1}]",
                    s.name
                )))
                }
                Some(_) => {}
            }
        }
        Ok(self.config_on(grid, width, hydrograph))
    }

    /// The hydrograph, once gravity is checked too (both dimensions need them).
    fn hydrograph_and_gravity(&self) -> Result<Hydrograph, ModelError> {
        let hydrograph = Hydrograph::new(&self.hydrograph)
            .map_err(|e| ModelError::BadParameter(format!("hydrograph: {e}")))?;
        if !(self.gravity.is_finite() && self.gravity > 0.0) {
            return Err(ModelError::BadParameter(format!(
                "gravity must be > 0 m/s2, got {}",
                self.gravity
            )));
        }
        Ok(hydrograph)
    }

    fn check_sensor_x(&self, s: &Sensor) -> Result<(), ModelError> {
        if !(s.x >= self.grid.x_min && s.x <= self.grid.x_max) {
            return Err(ModelError::BadParameter(format!(
                "sensor `{}` at x = {} m lies outside the grid [{}, {}]",
                s.name, s.x, self.grid.x_min, self.grid.x_max
            )));
        }
        Ok(())
    }

    /// What 2D and 3D share: the physics, numerics, flume boundaries and obstacles.
    fn config_on<const D: usize>(
        &self,
        grid: Grid<D>,
        flume_width: f64,
        hydrograph: Hydrograph,
    ) -> FluidConfig<D> {
        FluidConfig {
            grid,
            physics: Physics {
                density: self.density,
                viscosity: self.viscosity,
                gravity: [0.0, -self.gravity],
                resistance: self.resistance,
                flume_width,
            },
            numerics: Numerics {
                cfl: self.cfl,
                max_substep: self.max_substep,
                max_velocity: self.max_velocity,
                pressure_solver: self.pressure_solver,
                ..Numerics::default()
            },
            boundaries: Boundaries::flume(
                (self.inlet.z_min, self.inlet.z_max),
                self.left_outflow_above,
            ),
            obstacles: self.obstacles.clone(),
            hydrograph,
        }
    }
}

/// A solver for `cfg`, with the rigid dam (a polygon in x-z) rasterised on the section and
/// extruded across y in 3D.
pub(super) fn build<const D: usize>(
    p: &FluidParams,
    cfg: FluidConfig<D>,
) -> Result<FluidSolver<D>, ModelError> {
    let mut solver = FluidSolver::new(cfg).map_err(|e| ModelError::BadParameter(e.to_string()))?;
    if let Some(dam) = &p.rigid_dam {
        if dam.polygon.len() < 3 || !(dam.porosity > 0.0 && dam.porosity <= 1.0) {
            return Err(ModelError::BadParameter(format!(
                "rigid_dam needs >= 3 vertices and porosity in (0, 1], got {} vertices, n = {}",
                dam.polygon.len(),
                dam.porosity
            )));
        }
        // The x-z section: in 2D the solver's own grid, built the same way.
        let section = GridParams {
            y_min: None,
            y_max: None,
            ny: None,
            ..p.grid
        }
        .to_grid()
        .map_err(|e| ModelError::BadParameter(format!("grid: {e}")))?;
        let n2 = porosity_from_polygon(&section, &dam.polygon, dam.porosity, dam.samples);
        let g = *solver.grid();
        let nx = g.cells[0];
        let n: Vec<f64> = (0..g.cell_count())
            .map(|k| {
                let idx = g.cell_multi_index(k);
                n2[idx[0] + nx * idx[D - 1]]
            })
            .collect();
        solver
            .set_porosity(&n)
            .map_err(|e| ModelError::BadParameter(e.to_string()))?;
    }
    Ok(solver)
}
