//! The fluid behind the contract (`schemas::Model`), with the variables of
//! docs/VARIABLES.md (fluid section, and its "3D" section for a grid with y) and a few
//! more (see the crate README). The grid parameter decides the dimension: the model holds
//! a `FluidSolver<2>` or a `FluidSolver<3>`, and every variable has one generic code path.

use crate::grid::{Grid, Grid2, GridParams};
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

/// The solver of either dimension, chosen by the grid parameter (boxed: the enum moves
/// with the model, the solvers' arrays stay put).
enum Solver {
    Two(Box<FluidSolver<2>>),
    Three(Box<FluidSolver<3>>),
}

/// Evaluate `$body` with `$s` bound to the solver of either dimension: one source, compiled
/// for D = 2 and D = 3.
macro_rules! each_solver {
    ($solver:expr, $s:ident => $body:expr) => {
        match $solver {
            Solver::Two($s) => $body,
            Solver::Three($s) => $body,
        }
    };
}

/// The fluid component.
#[derive(Default)]
pub struct FluidModel {
    params: Option<FluidParams>,
    solver: Option<Solver>,
}

/// The first bytes of a saved state, by dimension: a state restores only into a fluid of
/// its own dimension (and grid).
const STATE_MAGIC: &[u8; 8] = b"FLUIDST1";
const STATE_MAGIC_3D: &[u8; 8] = b"FLUIDST3";

fn state_magic(dimension: usize) -> &'static [u8; 8] {
    if dimension == 3 {
        STATE_MAGIC_3D
    } else {
        STATE_MAGIC
    }
}

fn step_error(e: FluidError) -> ModelError {
    match e {
        FluidError::Input(m) => ModelError::BadValue(m),
        other => ModelError::StepFailed(other.to_string()),
    }
}

/// A grid's cell counts as `nx x nz` (2D) or `nx x ny x nz` (3D).
fn cells_text(cells: &[usize]) -> String {
    cells
        .iter()
        .map(|n| n.to_string())
        .collect::<Vec<_>>()
        .join(" x ")
}

/// The bottom head a sensor reads, in the solver's dimension.
trait SensorHead {
    fn sensor_head(&self, sensor: &Sensor) -> f64;
}

impl SensorHead for FluidSolver<2> {
    fn sensor_head(&self, sensor: &Sensor) -> f64 {
        self.bottom_head(sensor.x)
    }
}

impl SensorHead for FluidSolver<3> {
    fn sensor_head(&self, sensor: &Sensor) -> f64 {
        // `config3` refused a sensor without y; the centreline is never used.
        let g = self.grid();
        let y = sensor.y.unwrap_or(0.5 * (g.origin[1] + g.upper[1]));
        self.bottom_head(sensor.x, y)
    }
}

/// A solver for `cfg`, with the rigid dam (a polygon in x-z) rasterised on the section and
/// extruded across y in 3D.
fn build<const D: usize>(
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

/// The value of output `name` (checked against the describe reply by the wrapper).
fn output<const D: usize>(
    s: &FluidSolver<D>,
    sensors: &[Sensor],
    name: &str,
) -> Result<Value, ModelError>
where
    FluidSolver<D>: SensorHead,
{
    let cells = |data: Vec<f64>, components: usize| {
        Value::Field(Field::vector(
            Location::GridCells,
            0,
            components as u32,
            data,
        ))
    };
    let faces = |location: Location, axis: usize| {
        Value::Field(Field::scalar(location, 0, s.u[axis].clone()))
    };
    let v = match name {
        "porosity" => cells(s.porosity.clone(), 1),
        "pressure" => cells(s.pressure.clone(), 1),
        "darcy_force" => cells(s.darcy_force(), D),
        "velocity" => cells(s.cell_velocity(), D),
        "wet_fraction" => cells(s.fraction.clone(), 1),
        "sensor_heads" => Value::Field(Field::scalar(
            Location::Sensors,
            0,
            sensors.iter().map(|x| s.sensor_head(x)).collect(),
        )),
        "velocity_faces_x" => faces(Location::GridFacesX, 0),
        "velocity_faces_y" if D == 3 => faces(Location::GridFacesY, 1),
        "velocity_faces_y" => {
            return Err(ModelError::UnknownVariable(
                "`velocity_faces_y` exists on a 3D grid only; this fluid's grid is 2D (x, z)"
                    .into(),
            ))
        }
        "velocity_faces_z" => faces(Location::GridFacesZ, D - 1),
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

/// The whole state, little-endian: the magic of the dimension, the cell counts, the
/// sub-step counter, the balance, porosity, f, the face velocities of each axis, pressure,
/// and the pressure pattern (one byte per cell).
fn save<const D: usize>(s: &FluidSolver<D>) -> Vec<u8> {
    let faces: usize = s.u.iter().map(Vec::len).sum();
    let mut out = Vec::with_capacity(8 * (4 * s.porosity.len() + faces) + 128);
    out.extend_from_slice(state_magic(D));
    for n in s.grid().cells {
        out.extend_from_slice(&(n as u64).to_le_bytes());
    }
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
    let arrays = [&s.porosity, &s.fraction]
        .into_iter()
        .chain(s.u.iter())
        .chain([&s.pressure]);
    for arr in arrays {
        for v in arr.iter() {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out.extend(s.pattern_mask().iter().map(|&m| u8::from(m)));
    out
}

/// Restore what [`save`] wrote, refusing a state of another dimension or grid.
fn restore<const D: usize>(s: &mut FluidSolver<D>, state: &[u8]) -> Result<(), ModelError> {
    let cells = s.grid().cells;
    let magic = state_magic(D);
    let other = 5 - D;
    if state.len() >= 8 && &state[..8] == state_magic(other) {
        return Err(ModelError::BadState(format!(
            "this is a {other}D fluid state ({:?}), but this fluid is {D}D ({} cells)",
            std::str::from_utf8(state_magic(other)).unwrap_or("?"),
            cells_text(&cells)
        )));
    }
    let ncell = s.porosity.len();
    let faces: usize = s.u.iter().map(Vec::len).sum();
    let expected = 8 + 8 * (D + 1) + 8 * 5 + 8 * (ncell * 3 + faces) + ncell;
    if state.len() != expected || &state[..8] != magic {
        return Err(ModelError::BadState(format!(
            "fluid state must be {expected} bytes starting with {:?}, got {} bytes",
            std::str::from_utf8(magic).unwrap_or("?"),
            state.len()
        )));
    }
    let word = |k: usize| -> [u8; 8] {
        let mut w = [0u8; 8];
        w.copy_from_slice(&state[8 + 8 * k..16 + 8 * k]);
        w
    };
    if (0..D).any(|a| u64::from_le_bytes(word(a)) != cells[a] as u64) {
        return Err(ModelError::BadState(format!(
            "state is for another grid (this one is {})",
            cells_text(&cells)
        )));
    }
    s.substeps = u64::from_le_bytes(word(D));
    let f = |k: usize| f64::from_le_bytes(word(k));
    s.balance.inflow = f(D + 1);
    s.balance.outflow = f(D + 2);
    s.balance.stored_initial = f(D + 3);
    s.balance.porosity_exchange = f(D + 4);
    s.balance.clipping = f(D + 5);
    let mut k = D + 6;
    let FluidSolver {
        porosity,
        fraction,
        u,
        pressure,
        ..
    } = s;
    let arrays = [porosity, fraction]
        .into_iter()
        .chain(u.iter_mut())
        .chain([pressure]);
    for arr in arrays {
        for v in arr.iter_mut() {
            *v = f(k);
            k += 1;
        }
    }
    let mask: Vec<bool> = state[8 + 8 * k..].iter().map(|&b| b != 0).collect();
    s.set_pattern_mask(&mask)
        .map_err(|e| ModelError::BadState(e.to_string()))
}

impl FluidModel {
    pub fn new() -> Self {
        Self::default()
    }

    /// The 2D solver, once instantiated on a 2D grid (for tests and examples).
    pub fn solver(&self) -> Option<&FluidSolver> {
        match self.solver.as_ref()? {
            Solver::Two(s) => Some(s),
            Solver::Three(_) => None,
        }
    }

    /// The 3D solver, once instantiated on a 3D grid.
    pub fn solver3(&self) -> Option<&FluidSolver<3>> {
        match self.solver.as_ref()? {
            Solver::Three(s) => Some(s),
            Solver::Two(_) => None,
        }
    }

    /// The grid's dimension (2 or 3), once instantiated.
    pub fn dimension(&self) -> Option<usize> {
        self.solver.as_ref().map(|s| match s {
            Solver::Two(_) => 2,
            Solver::Three(_) => 3,
        })
    }

    fn solver_ref(&self) -> Result<&Solver, ModelError> {
        self.solver
            .as_ref()
            .ok_or_else(|| ModelError::OutOfOrder("the fluid is not instantiated".into()))
    }

    fn solver_mut(&mut self) -> Result<&mut Solver, ModelError> {
        self.solver
            .as_mut()
            .ok_or_else(|| ModelError::OutOfOrder("the fluid is not instantiated".into()))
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
                    "D(u) per unit volume (docs/MODEL.md 1), times the wet fraction; (x, z) in 2D, (x, y, z) in 3D",
                ),
                VariableInfo::field(
                    "velocity",
                    Output,
                    cells,
                    "m/s",
                    2,
                    "cell-centred Darcy velocity; (x, z) in 2D, (x, y, z) in 3D",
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
                    "bottom pressure head p/(rho g) at each sensor's x (and y in 3D)",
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
                    "velocity_faces_y",
                    Output,
                    Location::GridFacesY,
                    "m/s",
                    1,
                    "Darcy velocity normal to the y-faces (3D only)",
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
                    "cumulative inflow: m3/m (2D, per metre of width), m3 (3D)",
                ),
                VariableInfo::scalar(
                    "outflow_volume",
                    Output,
                    "m3/m",
                    "cumulative outflow: m3/m (2D, per metre of width), m3 (3D)",
                ),
                VariableInfo::scalar(
                    "stored_volume",
                    Output,
                    "m3/m",
                    "integral of n times the wet fraction: m3/m (2D), m3 (3D)",
                ),
                VariableInfo::scalar(
                    "porosity_exchange_volume",
                    Output,
                    "m3/m",
                    "stored water changed by porosity updates: m3/m (2D), m3 (3D)",
                ),
                VariableInfo::scalar(
                    "clipping_volume",
                    Output,
                    "m3/m",
                    "water created (+) or destroyed (-) by bounding the wet fraction: m3/m (2D), m3 (3D)",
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
                VariableInfo::scalar(
                    "inflow_discharge",
                    Input,
                    "m3/s",
                    "discharge of the whole flume at the inlet, in place of the hydrograph once set; held until set again, and not part of the saved state (set it at every step, as the orchestrator does)",
                ),
            ],
            can_get_and_set_state: true,
            needs_fixed_step: false,
            batch: false,
        }
    }

    fn instantiate(&mut self, params: &Params) -> Result<(), ModelError> {
        let mut p: FluidParams = params_into(params)?;
        let dimension = p
            .grid
            .dimension()
            .map_err(|e| ModelError::BadParameter(format!("grid: {e}")))?;
        let solver = if dimension == 3 {
            // An absent key means the 3D default (the Cholesky's fill grows as N^(4/3)).
            if params.get("pressure_solver").is_none() {
                p.pressure_solver = Numerics::default_for::<3>().pressure_solver;
            }
            Solver::Three(Box::new(build(&p, p.config3()?)?))
        } else {
            Solver::Two(Box::new(build(&p, p.config()?)?))
        };
        self.params = Some(p);
        self.solver = Some(solver);
        Ok(())
    }

    fn entries(&self, location: Location) -> Option<usize> {
        let solver = self.solver.as_ref()?;
        let (cells, faces_x, faces_y, faces_z) = each_solver!(solver, s => {
            let g = s.grid();
            let d = g.cells.len();
            (
                g.cell_count(),
                g.face_count(0),
                (d == 3).then(|| g.face_count(1)),
                g.face_count(d - 1),
            )
        });
        match location {
            Location::GridCells => Some(cells),
            Location::GridFacesX => Some(faces_x),
            Location::GridFacesY => faces_y,
            Location::GridFacesZ => Some(faces_z),
            Location::Sensors => self.params.as_ref().map(|p| p.sensors.len()),
            Location::Scalar => Some(1),
            _ => None,
        }
    }

    fn components(&self, name: &str) -> Option<u32> {
        // The vectors have the grid's dimension (the describe reply says 2).
        match name {
            "darcy_force" | "velocity" => self.dimension().map(|d| d as u32),
            _ => None,
        }
    }

    fn enter_initialization(&mut self, _start: f64, _stop: f64) -> Result<(), ModelError> {
        self.solver_mut()?;
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        let initial = self.params.as_ref().and_then(|p| p.initial_water);
        let solver = self.solver_mut()?;
        each_solver!(solver, s => match initial {
            Some(w) => s.fill_still_water(w.level, w.x_max),
            None => s.restart_balance(),
        });
        Ok(())
    }

    fn set(&mut self, name: &str, value: Value) -> Result<(), ModelError> {
        match name {
            "porosity" => {
                let f = value
                    .into_field()
                    .ok_or_else(|| ModelError::BadValue("porosity must be a field".into()))?;
                let solver = self.solver_mut()?;
                each_solver!(solver, s => s.set_porosity(&f.data))
                    .map_err(|e| ModelError::BadValue(e.to_string()))
            }
            "inflow_discharge" => {
                let q = value.as_f64().ok_or_else(|| {
                    ModelError::BadValue("inflow_discharge must be a number [m3/s]".into())
                })?;
                let solver = self.solver_mut()?;
                each_solver!(solver, s => s.set_discharge(q))
                    .map_err(|e| ModelError::BadValue(e.to_string()))
            }
            other => Err(ModelError::UnknownVariable(format!(
                "`{other}` is not an input of the fluid"
            ))),
        }
    }

    fn get(&mut self, name: &str) -> Result<Value, ModelError> {
        let solver = self.solver_ref()?;
        let sensors = self
            .params
            .as_ref()
            .map(|p| p.sensors.as_slice())
            .unwrap_or(&[]);
        each_solver!(solver, s => output(&**s, sensors, name))
    }

    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepOutcome, ModelError> {
        let solver = self
            .solver
            .as_mut()
            .ok_or_else(|| ModelError::OutOfOrder("the fluid is not instantiated".into()))?;
        let report = each_solver!(solver, s => s.advance(t, dt)).map_err(step_error)?;
        let mut out = StepOutcome::completed(t + dt, report.substeps);
        out.note = format!("smallest sub-step {:.3e} s", report.smallest_substep);
        Ok(out)
    }

    fn get_state(&self) -> Result<Vec<u8>, ModelError> {
        let solver = self.solver_ref()?;
        Ok(each_solver!(solver, s => save(&**s)))
    }

    fn set_state(&mut self, state: &[u8]) -> Result<(), ModelError> {
        let solver = self.solver_mut()?;
        each_solver!(solver, s => restore(&mut **s, state))
    }
}
