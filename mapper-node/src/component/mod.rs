//! The mapper on the contract: `schemas::Model` with the mapper variables of
//! docs/VARIABLES.md, plus the accuracy report and the cache counters.
//!
//! Inputs are stored as they arrive; outputs are computed on `get`, from caches that depend on
//! the mesh (cell-element overlaps, node stencils) and are rebuilt only when the mesh changes.
//! A `set` call applies its values in alphabetical order (`fluid_darcy_force`,
//! `fluid_pressure`, `solid_nodes`, `solid_tetrahedra` / `solid_triangles`), so a remeshed
//! solid's new nodes arrive before its new elements: nodes of a new mesh version wait for the
//! elements of the same version (in the same call or a later one) before the mesh is replaced.
//!
//! The grid parameter fixes the dimension: without y the mesh is triangles with (x, z) nodes
//! (docs/VARIABLES.md), with y it is tetrahedra with (x, y, z) nodes and the vectors have 3
//! components ("3D"). One component serves both: [`MapperGrid`], `Mesh` and `Kernels` hold
//! the dimension-specific pieces, everything else (versions, caches, totals, state) is shared.
//!
//! This file is the contract side (variables, `set` / `get`, the saved state); `params` the
//! parameters, `geometry` the mesh and its cache, `transfer` the fields moved.

use crate::error::MapError;
use crate::grid::{Grid, GridParams};
use crate::interp::{NodeWeights, NodeWeights3};
use crate::mesh::{check_nodes, validate, SolidMesh};
use crate::obstacle::{blocked_cells, obstacle_fraction, Obstacle};
use crate::overlap::Overlaps;
use crate::overlap3::Overlaps3;
use crate::sum::{self, Sum};
use crate::tet_mesh::{self, TetMesh};
use schemas::grid::Grid3;
use schemas::{
    params_into, Causality, ComponentInfo, Field, IndexField, Location, Model, ModelError, Params,
    StepOutcome, Value, ValueKind, VariableInfo,
};
use serde::{Deserialize, Serialize};

mod geometry;
mod params;
mod transfer;

use geometry::{Geometry, Mesh};
use params::{extruded, Setup};
pub use params::{MapperGrid, MapperParams, DEFAULT_SOLID_POROSITY};
use transfer::Totals;

/// The mapper component.
#[derive(Debug, Default)]
pub struct Mapper {
    setup: Option<Setup>,
    mesh: Option<Mesh>,
    pending_nodes: Option<(u64, Vec<f64>)>,
    /// Triangles (2D) or tetrahedra (3D) waiting for their nodes.
    pending_triangles: Option<(u64, Vec<u32>)>,
    /// Mesh version of the grid fields: the grid is fixed, so the first field fixes it.
    grid_version: Option<u64>,
    pressure: Option<Vec<f64>>,
    darcy_force: Option<Vec<f64>>,
    geometry: Option<Geometry>,
    /// The buffers of an outdated geometry, refilled by the next rebuild (a moving mesh is
    /// rebuilt every step; fresh buffers of megabytes would cost page faults each time).
    spare: Geometry,
    node_pressure: Option<Vec<f64>>,
    node_darcy_force: Option<Vec<f64>>,
    totals: Option<Totals>,
    rebuilds: u64,
    remeshes: u64,
    /// The next rebuild restores a saved state's caches and is not counted.
    rebuild_after_restore: bool,
}

/// What `get_state` saves: the inputs and counters; caches are rebuilt from them. The mesh's
/// elements are triangles or tetrahedra as `dimension` says.
#[derive(Debug, Serialize, Deserialize)]
struct SavedState {
    /// 3 for a 3D mapper; absent in 2D, so that a 2D state has the bytes it always had.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    dimension: Option<u8>,
    mesh: Option<(u64, Vec<f64>, Vec<u32>)>,
    pending_nodes: Option<(u64, Vec<f64>)>,
    pending_triangles: Option<(u64, Vec<u32>)>,
    grid_version: Option<u64>,
    pressure: Option<Vec<f64>>,
    darcy_force: Option<Vec<f64>>,
    rebuilds: u64,
    remeshes: u64,
    geometry_built: bool,
}

fn input(
    name: &str,
    location: Location,
    unit: &str,
    components: u32,
    description: &str,
) -> VariableInfo {
    VariableInfo::field(
        name,
        Causality::Input,
        location,
        unit,
        components,
        description,
    )
}

fn output(
    name: &str,
    location: Location,
    unit: &str,
    components: u32,
    description: &str,
) -> VariableInfo {
    VariableInfo::field(
        name,
        Causality::Output,
        location,
        unit,
        components,
        description,
    )
}

fn scalar(name: &str, unit: &str, description: &str) -> VariableInfo {
    VariableInfo::scalar(name, Causality::Output, unit, description)
}

fn count(name: &str, description: &str) -> VariableInfo {
    VariableInfo::of_kind(
        name,
        Causality::Output,
        ValueKind::I64,
        Location::Scalar,
        "1",
        1,
        description,
    )
}

impl Mapper {
    pub fn new() -> Self {
        Mapper::default()
    }

    fn setup(&self) -> Result<&Setup, ModelError> {
        self.setup
            .as_ref()
            .ok_or_else(|| ModelError::OutOfOrder("the mapper is not instantiated".into()))
    }

    /// `solid_triangles` or `solid_tetrahedra`.
    fn elements_name(&self) -> &'static str {
        self.setup
            .as_ref()
            .map_or("solid_triangles", |s| s.grid.elements_name())
    }

    fn grid_field(&self, data: Vec<f64>) -> Value {
        Value::Field(Field::scalar(
            Location::GridCells,
            self.grid_version.unwrap_or(0),
            data,
        ))
    }

    /// 2 or 3, as the grid parameter gives.
    fn dimension(&self) -> Result<usize, ModelError> {
        Ok(self.setup()?.grid.dimension())
    }

    /// `d` components per node, or one.
    fn node_field(&self, vector: bool, data: Vec<f64>) -> Result<Value, ModelError> {
        let components = if vector { self.dimension()? as u32 } else { 1 };
        let version = self.current_mesh()?.version();
        Ok(Value::Field(Field::vector(
            Location::SolidNodes,
            version,
            components,
            data,
        )))
    }
}

fn stale(name: &str, v: u64, current: u64) -> ModelError {
    ModelError::BadValue(format!(
        "`{name}` is at mesh version {v}, older than the current mesh version {current}"
    ))
}

fn not_set(name: &str) -> ModelError {
    ModelError::OutOfOrder(format!("`{name}` has not been set"))
}

impl Model for Mapper {
    fn describe(&self) -> ComponentInfo {
        use Location::*;
        let variables = vec![
            input("solid_nodes", SolidNodes, "m", 2, "solid node positions (x, z); (x, y, z) in 3D; with the elements defines the mesh"),
            VariableInfo::of_kind(
                "solid_triangles",
                Causality::Input,
                ValueKind::Indices,
                SolidTriangles,
                "-",
                3,
                "node indices of the solid triangles, counter-clockwise (2D)",
            ),
            VariableInfo::of_kind(
                "solid_tetrahedra",
                Causality::Input,
                ValueKind::Indices,
                SolidTetrahedra,
                "-",
                4,
                "node indices of the solid tetrahedra, positive volume (3D)",
            ),
            input("fluid_pressure", GridCells, "Pa", 1, "cell-centred water pressure, 0 in the air"),
            input("fluid_darcy_force", GridCells, "N/m3", 2, "cell-centred Darcy force D(u) per unit volume (x, z); (x, y, z) in 3D"),
            output("porosity", GridCells, "1", 1, "n = 1 - f (1 - n_r), f the cell fraction (area, or volume in 3D) covered by the solid"),
            output(
                "obstacle_fraction",
                GridCells,
                "1",
                1,
                "cell fraction covered by the fixed obstacles (porosity there is not changed)",
            ),
            output("node_pressure", SolidNodes, "Pa", 1, "fluid pressure at the nodes (bilinear, trilinear in 3D; consistent)"),
            output("node_darcy_force", SolidNodes, "N/m3", 2, "Darcy force density at the nodes (bilinear, trilinear in 3D; consistent)"),
            output(
                "node_darcy_force_total",
                SolidNodes,
                "N/m",
                2,
                "conservative nodal Darcy forces (N in 3D): they sum to the integral over the covered cells",
            ),
            scalar("covered_area", "m2/m", "integral over the grid of the covered fraction (1 - n) / (1 - n_r) (in 3D a volume, m3)"),
            scalar("solid_area", "m2/m", "area of the solid's triangles (in 3D the volume of its tetrahedra, m3)"),
            scalar("clamped_area", "m2/m", "area removed by clamping the covered fraction to [0, 1] (overlapping elements; m3 in 3D)"),
            scalar(
                "clip_area_error",
                "1",
                "relative difference between the clipped pieces and the areas (volumes) of the elements inside the grid",
            ),
            scalar("darcy_force_integral_x", "N/m", "integral of the x component of the Darcy force density over the covered cells (N in 3D)"),
            scalar("darcy_force_integral_y", "N", "3D only: integral of the y component of the Darcy force density over the covered cells"),
            scalar("darcy_force_integral_z", "N/m", "integral of the z component of the Darcy force density over the covered cells (N in 3D)"),
            scalar(
                "darcy_force_total_error",
                "1",
                "relative difference between the sum of node_darcy_force_total and the integral",
            ),
            count("rebuilds", "times the mesh-dependent caches (overlaps, node stencils) were built"),
            count("remeshes", "mesh versions received"),
            count("mesh_version", "version of the current solid mesh"),
            count("outside_nodes", "solid nodes outside the grid (they receive 0)"),
            count("blocked_nodes", "solid nodes whose four cells (eight in 3D) are all inside obstacles (they receive 0)"),
        ];
        ComponentInfo {
            name: "mapper-node".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            role: schemas::roles::MAPPER.into(),
            variables,
            can_get_and_set_state: true,
            needs_fixed_step: false,
            batch: false,
        }
    }

    fn instantiate(&mut self, params: &Params) -> Result<(), ModelError> {
        let params: MapperParams = params_into(params)?;
        let grid = params.validate()?;
        let (obstacle_fraction, blocked) = match &grid {
            MapperGrid::Two(g) => (
                obstacle_fraction(g, &params.obstacles),
                blocked_cells(g, &params.obstacles),
            ),
            MapperGrid::Three(g) => {
                // The rectangles on the (x, z) grid, the same in every y layer.
                let xz = GridParams {
                    y_min: None,
                    y_max: None,
                    ny: None,
                    ..params.grid
                }
                .to_grid()
                .map_err(|e| MapError::BadGrid(e.to_string()))?;
                (
                    extruded(&obstacle_fraction(&xz, &params.obstacles), g.cells),
                    extruded(&blocked_cells(&xz, &params.obstacles), g.cells),
                )
            }
        };
        *self = Mapper {
            setup: Some(Setup {
                params,
                grid,
                obstacle_fraction,
                blocked,
            }),
            ..Mapper::default()
        };
        Ok(())
    }

    fn components(&self, name: &str) -> Option<u32> {
        let d = self.setup.as_ref()?.grid.dimension() as u32;
        match name {
            "solid_nodes" | "fluid_darcy_force" | "node_darcy_force" | "node_darcy_force_total" => {
                Some(d)
            }
            _ => None,
        }
    }

    fn entries(&self, location: Location) -> Option<usize> {
        match location {
            // The solid's counts are redefined by its mesh inputs; checked in `set`.
            Location::GridCells => self.setup.as_ref().map(|s| s.grid.cell_count()),
            _ => None,
        }
    }

    fn enter_initialization(
        &mut self,
        _start_time: f64,
        _stop_time: f64,
    ) -> Result<(), ModelError> {
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        Ok(())
    }

    fn set(&mut self, name: &str, value: Value) -> Result<(), ModelError> {
        let elements = self.setup()?.grid.elements_name();
        match (name, value) {
            ("solid_nodes", Value::Field(f)) => self.set_nodes(f),
            (n @ ("solid_triangles" | "solid_tetrahedra"), Value::Indices(f)) => {
                if n == elements {
                    self.set_elements(f)
                } else {
                    let (d, has) = if elements == "solid_triangles" {
                        (2, "no y")
                    } else {
                        (3, "y")
                    };
                    Err(ModelError::BadValue(format!(
                        "`{n}` is not an input of a {d}D mapper (the grid has {has}): its mesh \
                         comes as `solid_nodes` and `{elements}`"
                    )))
                }
            }
            ("fluid_pressure", Value::Field(f)) => {
                let data = self.set_grid_field(name, f, 1)?;
                self.pressure = Some(data);
                self.node_pressure = None;
                Ok(())
            }
            ("fluid_darcy_force", Value::Field(f)) => {
                let d = self.dimension()?;
                let data = self.set_grid_field(name, f, d)?;
                self.darcy_force = Some(data);
                self.node_darcy_force = None;
                self.totals = None;
                Ok(())
            }
            (
                n @ ("solid_nodes" | "solid_triangles" | "solid_tetrahedra" | "fluid_pressure"
                | "fluid_darcy_force"),
                v,
            ) => Err(ModelError::BadValue(format!(
                "`{n}` cannot take a {:?}",
                v.kind()
            ))),
            (n, _) => Err(ModelError::UnknownVariable(format!(
                "`{n}` is not an input of the mapper"
            ))),
        }
    }

    fn get(&mut self, name: &str) -> Result<Value, ModelError> {
        match name {
            "porosity" => {
                let p = self.geometry()?.porosity.clone();
                Ok(self.grid_field(p))
            }
            "obstacle_fraction" => Ok(self.grid_field(self.setup()?.obstacle_fraction.clone())),
            "node_pressure" => {
                let p = self.node_pressure()?;
                self.node_field(false, p)
            }
            "node_darcy_force" => {
                let d = self.node_darcy_force()?;
                self.node_field(true, d)
            }
            "node_darcy_force_total" => {
                let t = self.totals()?.nodal.clone();
                self.node_field(true, t)
            }
            "covered_area" => Ok(Value::f64(self.geometry()?.covered_area)),
            "solid_area" => Ok(Value::f64(self.geometry()?.kernels.measures()[0])),
            "clamped_area" => Ok(Value::f64(self.geometry()?.clamped_area)),
            "clip_area_error" => {
                let [_, inside, pieces] = self.geometry()?.kernels.measures();
                let e = (pieces - inside).abs() / inside.abs().max(f64::MIN_POSITIVE);
                Ok(Value::f64(e))
            }
            "darcy_force_integral_x" => Ok(Value::f64(self.totals()?.integral[0])),
            "darcy_force_integral_y" => {
                if self.dimension()? != 3 {
                    return Err(ModelError::BadValue(
                        "`darcy_force_integral_y` is given by a 3D mapper only (the grid has no y)"
                            .into(),
                    ));
                }
                Ok(Value::f64(self.totals()?.integral[1]))
            }
            "darcy_force_integral_z" => {
                let d = self.dimension()?;
                Ok(Value::f64(self.totals()?.integral[d - 1]))
            }
            "darcy_force_total_error" => Ok(Value::f64(self.totals()?.relative_error)),
            "rebuilds" => Ok(Value::i64(self.rebuilds as i64)),
            "remeshes" => Ok(Value::i64(self.remeshes as i64)),
            "mesh_version" => Ok(Value::i64(self.current_mesh()?.version() as i64)),
            "outside_nodes" => Ok(Value::i64(self.geometry()?.kernels.node_counts()[1] as i64)),
            "blocked_nodes" => Ok(Value::i64(self.geometry()?.kernels.node_counts()[2] as i64)),
            n => Err(ModelError::UnknownVariable(format!(
                "`{n}` is not a variable of the mapper"
            ))),
        }
    }

    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepOutcome, ModelError> {
        // The mapper has no dynamics: its outputs are functions of its latest inputs.
        Ok(StepOutcome::completed(t + dt, 1))
    }

    fn get_state(&self) -> Result<Vec<u8>, ModelError> {
        let dimension = self.setup.as_ref().map_or(2, |s| s.grid.dimension());
        let saved = SavedState {
            dimension: (dimension == 3).then_some(3),
            mesh: self
                .mesh
                .as_ref()
                .map(|m| (m.version(), m.nodes().to_vec(), m.elements().to_vec())),
            pending_nodes: self.pending_nodes.clone(),
            pending_triangles: self.pending_triangles.clone(),
            grid_version: self.grid_version,
            pressure: self.pressure.clone(),
            darcy_force: self.darcy_force.clone(),
            rebuilds: self.rebuilds,
            remeshes: self.remeshes,
            geometry_built: self.geometry.is_some(),
        };
        let mut bytes = Vec::new();
        ciborium::into_writer(&saved, &mut bytes)
            .map_err(|e| ModelError::Other(format!("cannot save state: {e}")))?;
        Ok(bytes)
    }

    fn set_state(&mut self, state: &[u8]) -> Result<(), ModelError> {
        let setup = self
            .setup
            .clone()
            .ok_or_else(|| ModelError::OutOfOrder("the mapper is not instantiated".into()))?;
        let saved: SavedState = ciborium::from_reader(state)
            .map_err(|e| ModelError::BadState(format!("mapper state: {e}")))?;
        let d = setup.grid.dimension();
        let saved_dimension = saved.dimension.map_or(2, usize::from);
        if saved_dimension != d {
            return Err(ModelError::BadState(format!(
                "the state is of a {saved_dimension}D mapper, this one is {d}D"
            )));
        }
        let cells = setup.grid.cell_count();
        let bad_len =
            |v: &Option<Vec<f64>>, c: usize| v.as_ref().is_some_and(|d| d.len() != cells * c);
        if bad_len(&saved.pressure, 1) || bad_len(&saved.darcy_force, d) {
            return Err(ModelError::BadState(
                "saved fluid fields do not fit this grid".into(),
            ));
        }
        let mesh = match saved.mesh {
            Some((v, nodes, elements)) => {
                setup
                    .grid
                    .check_mesh("mesh", &nodes, &elements)
                    .map_err(|e| {
                        // The mesh error's own text, as before the 3D mapper.
                        let m = match e {
                            ModelError::BadValue(m) => m,
                            other => other.to_string(),
                        };
                        ModelError::BadState(format!("saved mesh: {m}"))
                    })?;
                Some(setup.grid.mesh(v, nodes, elements))
            }
            None => None,
        };
        *self = Mapper {
            setup: Some(setup),
            mesh,
            pending_nodes: saved.pending_nodes,
            pending_triangles: saved.pending_triangles,
            grid_version: saved.grid_version,
            pressure: saved.pressure,
            darcy_force: saved.darcy_force,
            rebuilds: saved.rebuilds,
            remeshes: saved.remeshes,
            rebuild_after_restore: saved.geometry_built,
            ..Mapper::default()
        };
        Ok(())
    }
}
