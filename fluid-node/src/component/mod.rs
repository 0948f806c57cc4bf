//! The fluid behind the contract (`schemas::Model`), with the variables of
//! docs/VARIABLES.md (fluid section, and its "3D" section for a grid with y) and a few
//! more (see the crate README). The grid parameter decides the dimension: the model holds
//! a `FluidSolver<2>` or a `FluidSolver<3>`, and every variable has one generic code path.
//!
//! This file is the model's side of the contract: the solver it holds, its `describe`
//! reply, and each call. What it draws on, each in its file: the parameters and the solver
//! they build (`params.rs`), the value of each output (`outputs.rs`), and the saved state
//! (`state.rs`).

mod outputs;
mod params;
mod state;

pub use params::{FluidParams, InitialWater, InletParams, RigidDam, Sensor};

use crate::solver::{FluidError, FluidSolver, Numerics};
use outputs::output;
use params::build;
use schemas::{
    params_into, Causality, ComponentInfo, Location, Model, ModelError, Params, StepOutcome, Value,
    VariableInfo,
};
use state::{restore, save};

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
