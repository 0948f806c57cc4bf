//! The fluid behind the contract (`schemas::Model`), with the variables of
//! docs/VARIABLES.md (fluid section) and a few more (see the crate README).

use crate::grid::{Grid2, GridParams};
use crate::pressure::PressureMethod;
use crate::raster::porosity_from_polygon;
use crate::resistance::{Hydrograph, ResistanceLaw};
use crate::solver::{Boundaries, FluidConfig, FluidError, FluidSolver, Numerics, Physics, Rect};
use schemas::{
    params_into, Causality, ComponentInfo, Field, Location, Model, ModelError, Params, StepOutcome,
    Value, VariableInfo,
};
use serde::{Deserialize, Serialize};

/// A bottom pressure-head sensor (the shared `sensors` piece).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    pub name: String,
    /// Position along the flume \[m\].
    pub x: f64,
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
fn default_width() -> f64 {
    2.46
}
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
    /// Flume width W \[m\], default 2.46: q = Q / W.
    #[serde(default = "default_width")]
    pub flume_width: f64,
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
    /// The pressure solver: `"cholesky"` (default) or `"multigrid"`.
    #[serde(default)]
    pub pressure_solver: PressureMethod,
}

impl FluidParams {
    /// The solver configuration these parameters describe.
    pub fn config(&self) -> Result<FluidConfig, ModelError> {
        let grid: Grid2 = self
            .grid
            .to_grid()
            .map_err(|e| ModelError::BadParameter(format!("grid: {e}")))?;
        let hydrograph = Hydrograph::new(&self.hydrograph)
            .map_err(|e| ModelError::BadParameter(format!("hydrograph: {e}")))?;
        if !(self.gravity.is_finite() && self.gravity > 0.0) {
            return Err(ModelError::BadParameter(format!(
                "gravity must be > 0 m/s2, got {}",
                self.gravity
            )));
        }
        for s in &self.sensors {
            if !(s.x >= self.grid.x_min && s.x <= self.grid.x_max) {
                return Err(ModelError::BadParameter(format!(
                    "sensor `{}` at x = {} m lies outside the grid [{}, {}]",
                    s.name, s.x, self.grid.x_min, self.grid.x_max
                )));
            }
        }
        Ok(FluidConfig {
            grid,
            physics: Physics {
                density: self.density,
                viscosity: self.viscosity,
                gravity: [0.0, -self.gravity],
                resistance: self.resistance,
                flume_width: self.flume_width,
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
        })
    }
}

/// The fluid component.
#[derive(Default)]
pub struct FluidModel {
    params: Option<FluidParams>,
    solver: Option<FluidSolver>,
}

const STATE_MAGIC: &[u8; 8] = b"FLUIDST1";

fn step_error(e: FluidError) -> ModelError {
    match e {
        FluidError::Input(m) => ModelError::BadValue(m),
        other => ModelError::StepFailed(other.to_string()),
    }
}

impl FluidModel {
    pub fn new() -> Self {
        Self::default()
    }

    /// The solver, once instantiated (for tests and examples).
    pub fn solver(&self) -> Option<&FluidSolver> {
        self.solver.as_ref()
    }

    fn solver_mut(&mut self) -> Result<&mut FluidSolver, ModelError> {
        self.solver
            .as_mut()
            .ok_or_else(|| ModelError::OutOfOrder("the fluid is not instantiated".into()))
    }

    fn cells_field(&self, data: Vec<f64>, components: u32) -> Value {
        Value::Field(Field::vector(Location::GridCells, 0, components, data))
    }
}

impl Model for FluidModel {
    fn describe(&self) -> ComponentInfo {
        use Causality::{Input, Output};
        let cells = Location::GridCells;
        ComponentInfo {
            name: "fluid-node".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            role: schemas::roles::FLUID.into(),
            variables: vec![
                VariableInfo::field(
                    "porosity",
                    Input,
                    cells,
                    "1",
                    1,
                    "porosity n per cell (1 in open water)",
                ),
                VariableInfo::field(
                    "pressure",
                    Output,
                    cells,
                    "Pa",
                    1,
                    "water pressure, 0 in the air",
                ),
                VariableInfo::field(
                    "darcy_force",
                    Output,
                    cells,
                    "N/m3",
                    2,
                    "D(u) per unit volume (docs/MODEL.md 1), times the wet fraction",
                ),
                VariableInfo::field(
                    "velocity",
                    Output,
                    cells,
                    "m/s",
                    2,
                    "cell-centred Darcy velocity",
                ),
                VariableInfo::field(
                    "wet_fraction",
                    Output,
                    cells,
                    "1",
                    1,
                    "fraction of the pore space filled with water",
                ),
                VariableInfo::field(
                    "sensor_heads",
                    Output,
                    Location::Sensors,
                    "m",
                    1,
                    "bottom pressure head p/(rho g) at each sensor",
                ),
                VariableInfo::field(
                    "velocity_faces_x",
                    Output,
                    Location::GridFacesX,
                    "m/s",
                    1,
                    "Darcy velocity normal to the x-faces",
                ),
                VariableInfo::field(
                    "velocity_faces_z",
                    Output,
                    Location::GridFacesZ,
                    "m/s",
                    1,
                    "Darcy velocity normal to the z-faces",
                ),
                VariableInfo::scalar(
                    "inflow_volume",
                    Output,
                    "m3/m",
                    "cumulative inflow per metre of width",
                ),
                VariableInfo::scalar(
                    "outflow_volume",
                    Output,
                    "m3/m",
                    "cumulative outflow per metre of width",
                ),
                VariableInfo::scalar(
                    "stored_volume",
                    Output,
                    "m3/m",
                    "integral of n times the wet fraction",
                ),
                VariableInfo::scalar(
                    "porosity_exchange_volume",
                    Output,
                    "m3/m",
                    "stored water changed by porosity updates",
                ),
                VariableInfo::scalar(
                    "clipping_volume",
                    Output,
                    "m3/m",
                    "water created (+) or destroyed (-) by bounding the wet fraction",
                ),
                VariableInfo::scalar(
                    "water_balance_error",
                    Output,
                    "1",
                    "(in - out + exchange - (stored - stored0)) / max(in, stored0)",
                ),
                VariableInfo::scalar(
                    "max_pore_speed",
                    Output,
                    "m/s",
                    "largest |u|/n over the faces",
                ),
            ],
            can_get_and_set_state: true,
            needs_fixed_step: false,
        }
    }

    fn instantiate(&mut self, params: &Params) -> Result<(), ModelError> {
        // The solver runs in 3D (`FluidSolver<3>`), but the shared grid parameter has no y
        // yet: a 3D grid is refused for what it is, not as an unknown key.
        if let Some(grid) = params.get("grid").and_then(|g| g.as_object()) {
            if let Some(key) = ["y_min", "y_max", "ny"]
                .into_iter()
                .find(|k| grid.contains_key(*k))
            {
                return Err(ModelError::BadParameter(format!(
                    "grid: `{key}` given, but the fluid component serves the 2D solver only (the shared grid parameter has no y yet); a 3D grid runs through the library's FluidSolver<3>"
                )));
            }
        }
        let p: FluidParams = params_into(params)?;
        let cfg = p.config()?;
        let mut solver =
            FluidSolver::new(cfg).map_err(|e| ModelError::BadParameter(e.to_string()))?;
        if let Some(dam) = &p.rigid_dam {
            if dam.polygon.len() < 3 || !(dam.porosity > 0.0 && dam.porosity <= 1.0) {
                return Err(ModelError::BadParameter(format!(
                    "rigid_dam needs >= 3 vertices and porosity in (0, 1], got {} vertices, n = {}",
                    dam.polygon.len(),
                    dam.porosity
                )));
            }
            let n = porosity_from_polygon(solver.grid(), &dam.polygon, dam.porosity, dam.samples);
            solver
                .set_porosity(&n)
                .map_err(|e| ModelError::BadParameter(e.to_string()))?;
        }
        self.params = Some(p);
        self.solver = Some(solver);
        Ok(())
    }

    fn entries(&self, location: Location) -> Option<usize> {
        let g = self.solver.as_ref()?.grid();
        match location {
            Location::GridCells => Some(g.cell_count()),
            Location::GridFacesX => Some(g.face_count(0)),
            Location::GridFacesZ => Some(g.face_count(1)),
            Location::Sensors => self.params.as_ref().map(|p| p.sensors.len()),
            Location::Scalar => Some(1),
            _ => None,
        }
    }

    fn enter_initialization(&mut self, _start: f64, _stop: f64) -> Result<(), ModelError> {
        self.solver_mut().map(|_| ())
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        let initial = self.params.as_ref().and_then(|p| p.initial_water);
        let s = self.solver_mut()?;
        match initial {
            Some(w) => s.fill_still_water(w.level, w.x_max),
            None => s.restart_balance(),
        }
        Ok(())
    }

    fn set(&mut self, name: &str, value: Value) -> Result<(), ModelError> {
        match name {
            "porosity" => {
                let f = value
                    .into_field()
                    .ok_or_else(|| ModelError::BadValue("porosity must be a field".into()))?;
                self.solver_mut()?
                    .set_porosity(&f.data)
                    .map_err(|e| ModelError::BadValue(e.to_string()))
            }
            other => Err(ModelError::UnknownVariable(format!(
                "`{other}` is not an input of the fluid"
            ))),
        }
    }

    fn get(&mut self, name: &str) -> Result<Value, ModelError> {
        let s = self
            .solver
            .as_ref()
            .ok_or_else(|| ModelError::OutOfOrder("the fluid is not instantiated".into()))?;
        let v = match name {
            "porosity" => self.cells_field(s.porosity.clone(), 1),
            "pressure" => self.cells_field(s.pressure.clone(), 1),
            "darcy_force" => self.cells_field(s.darcy_force(), 2),
            "velocity" => self.cells_field(s.cell_velocity(), 2),
            "wet_fraction" => self.cells_field(s.fraction.clone(), 1),
            "sensor_heads" => {
                let sensors = self
                    .params
                    .as_ref()
                    .map(|p| p.sensors.as_slice())
                    .unwrap_or(&[]);
                Value::Field(Field::scalar(
                    Location::Sensors,
                    0,
                    sensors.iter().map(|x| s.bottom_head(x.x)).collect(),
                ))
            }
            "velocity_faces_x" => {
                Value::Field(Field::scalar(Location::GridFacesX, 0, s.u[0].clone()))
            }
            "velocity_faces_z" => {
                Value::Field(Field::scalar(Location::GridFacesZ, 0, s.u[1].clone()))
            }
            "inflow_volume" => Value::f64(s.balance.inflow),
            "outflow_volume" => Value::f64(s.balance.outflow),
            "stored_volume" => Value::f64(s.stored_volume()),
            "porosity_exchange_volume" => Value::f64(s.balance.porosity_exchange),
            "clipping_volume" => Value::f64(s.balance.clipping),
            "water_balance_error" => Value::f64(s.balance_error()),
            "max_pore_speed" => Value::f64(s.max_pore_speed()),
            other => return Err(ModelError::UnknownVariable(format!("`{other}`"))),
        };
        Ok(v)
    }

    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepOutcome, ModelError> {
        let s = self.solver_mut()?;
        let report = s.advance(t, dt).map_err(step_error)?;
        let mut out = StepOutcome::completed(t + dt, report.substeps);
        out.note = format!("smallest sub-step {:.3e} s", report.smallest_substep);
        Ok(out)
    }

    fn get_state(&self) -> Result<Vec<u8>, ModelError> {
        let s = self
            .solver
            .as_ref()
            .ok_or_else(|| ModelError::OutOfOrder("the fluid is not instantiated".into()))?;
        let mut out =
            Vec::with_capacity(8 * (4 * s.porosity.len() + s.u[0].len() + s.u[1].len()) + 128);
        out.extend_from_slice(STATE_MAGIC);
        let [nx, nz] = s.grid().cells;
        out.extend_from_slice(&(nx as u64).to_le_bytes());
        out.extend_from_slice(&(nz as u64).to_le_bytes());
        out.extend_from_slice(&s.substeps.to_le_bytes());
        let b = &s.balance;
        for v in [
            b.inflow,
            b.outflow,
            b.stored_initial,
            b.porosity_exchange,
            b.clipping,
        ] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for arr in [&s.porosity, &s.fraction, &s.u[0], &s.u[1], &s.pressure] {
            for v in arr.iter() {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out.extend(s.pattern_mask().iter().map(|&m| u8::from(m)));
        Ok(out)
    }

    fn set_state(&mut self, state: &[u8]) -> Result<(), ModelError> {
        let s = self.solver_mut()?;
        let [nx, nz] = s.grid().cells;
        let ncell = s.porosity.len();
        let expected = 8 + 8 * 3 + 8 * 5 + 8 * (ncell * 3 + s.u[0].len() + s.u[1].len()) + ncell;
        if state.len() != expected || &state[..8] != STATE_MAGIC {
            return Err(ModelError::BadState(format!(
                "fluid state must be {expected} bytes starting with {:?}, got {} bytes",
                std::str::from_utf8(STATE_MAGIC).unwrap_or("?"),
                state.len()
            )));
        }
        let word = |k: usize| -> [u8; 8] {
            let mut w = [0u8; 8];
            w.copy_from_slice(&state[8 + 8 * k..16 + 8 * k]);
            w
        };
        if u64::from_le_bytes(word(0)) != nx as u64 || u64::from_le_bytes(word(1)) != nz as u64 {
            return Err(ModelError::BadState(format!(
                "state is for another grid (this one is {nx} x {nz})"
            )));
        }
        s.substeps = u64::from_le_bytes(word(2));
        let f = |k: usize| f64::from_le_bytes(word(k));
        s.balance.inflow = f(3);
        s.balance.outflow = f(4);
        s.balance.stored_initial = f(5);
        s.balance.porosity_exchange = f(6);
        s.balance.clipping = f(7);
        let mut k = 8;
        let [ux, uz] = &mut s.u;
        for arr in [&mut s.porosity, &mut s.fraction, ux, uz, &mut s.pressure] {
            for v in arr.iter_mut() {
                *v = f(k);
                k += 1;
            }
        }
        let mask: Vec<bool> = state[8 + 8 * k..].iter().map(|&b| b != 0).collect();
        s.set_pattern_mask(&mask)
            .map_err(|e| ModelError::BadState(e.to_string()))
    }
}
