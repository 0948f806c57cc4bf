//! The mapper on the contract: `schemas::Model` with the mapper variables of
//! docs/VARIABLES.md, plus the accuracy report and the cache counters.
//!
//! Inputs are stored as they arrive; outputs are computed on `get`, from caches that depend on
//! the mesh (cell-triangle overlaps, node stencils) and are rebuilt only when the mesh changes.
//! A `set` call applies its values in alphabetical order (`fluid_darcy_force`,
//! `fluid_pressure`, `solid_nodes`, `solid_triangles`), so a remeshed solid's new nodes arrive
//! before its new triangles: nodes of a new mesh version wait for the triangles of the same
//! version (in the same call or a later one) before the mesh is replaced.

use crate::error::MapError;
use crate::grid::{Grid, GridParams};
use crate::interp::NodeWeights;
use crate::mesh::{check_nodes, validate, SolidMesh};
use crate::obstacle::{blocked_cells, obstacle_fraction, Obstacle};
use crate::overlap::Overlaps;
use crate::sum::{self, Sum};
use schemas::{
    params_into, Causality, ComponentInfo, Field, IndexField, Location, Model, ModelError, Params,
    StepOutcome, Value, ValueKind, VariableInfo,
};
use serde::{Deserialize, Serialize};

/// Default solid porosity n_r (docs/MODEL.md 5, the reference rockfill).
pub const DEFAULT_SOLID_POROSITY: f64 = 0.41;

fn default_solid_porosity() -> f64 {
    DEFAULT_SOLID_POROSITY
}

/// The mapper's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapperParams {
    /// The fluid's grid (shared parameter).
    pub grid: GridParams,
    /// Fixed impermeable rectangles (shared parameter); none by default.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// Porosity n_r of the rockfill \[1\], in [0, 1). Default 0.41.
    #[serde(default = "default_solid_porosity")]
    pub solid_porosity: f64,
}

impl MapperParams {
    /// Check the parameters; the grid they describe.
    pub fn validate(&self) -> Result<Grid, ModelError> {
        let grid = self
            .grid
            .to_grid()
            .map_err(|e| MapError::BadGrid(e.to_string()))?;
        for (k, o) in self.obstacles.iter().enumerate() {
            o.validate(k)?;
        }
        if !(self.solid_porosity >= 0.0 && self.solid_porosity < 1.0) {
            return Err(ModelError::BadParameter(format!(
                "solid_porosity = {} must be in [0, 1)",
                self.solid_porosity
            )));
        }
        Ok(grid)
    }
}

/// What the parameters fix.
#[derive(Debug, Clone)]
struct Setup {
    params: MapperParams,
    /// The grid `params.grid` describes.
    grid: Grid,
    obstacle_fraction: Vec<f64>,
    blocked: Vec<bool>,
}

/// The solid-to-fluid transfer of the current mesh.
#[derive(Debug, Clone, Default)]
struct Geometry {
    overlaps: Overlaps,
    weights: NodeWeights,
    /// Solid area in each cell [m2], before clamping.
    covered: Vec<f64>,
    porosity: Vec<f64>,
    /// Integral of the clamped covered fraction over the grid [m2].
    covered_area: f64,
    /// Area removed by clamping the covered fraction to [0, 1] [m2].
    clamped_area: f64,
}

/// The conservative transfer of the current Darcy force.
#[derive(Debug, Clone)]
struct Totals {
    nodal: Vec<f64>,
    integral: [f64; 2],
    relative_error: f64,
}

/// The mapper component.
#[derive(Debug, Default)]
pub struct Mapper {
    setup: Option<Setup>,
    mesh: Option<SolidMesh>,
    pending_nodes: Option<(u64, Vec<f64>)>,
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

/// What `get_state` saves: the inputs and counters; caches are rebuilt from them.
#[derive(Debug, Serialize, Deserialize)]
struct SavedState {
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

    /// The committed mesh, or why there is none to use.
    fn current_mesh(&self) -> Result<&SolidMesh, ModelError> {
        if self.pending_nodes.is_some() || self.pending_triangles.is_some() {
            let committed = self.mesh.as_ref().map(|m| m.version);
            let nodes = self.pending_nodes.as_ref().map(|p| p.0).or(committed);
            let triangles = self.pending_triangles.as_ref().map(|p| p.0).or(committed);
            let show = |v: Option<u64>| v.map_or("none".to_string(), |v| v.to_string());
            return Err(ModelError::BadValue(format!(
                "`solid_nodes` is at mesh version {} but `solid_triangles` at {}: set both for \
                 the same version before reading the transfer",
                show(nodes),
                show(triangles)
            )));
        }
        self.mesh.as_ref().ok_or_else(|| {
            ModelError::OutOfOrder("no solid mesh: set `solid_nodes` and `solid_triangles`".into())
        })
    }

    /// Drop everything that depends on the mesh.
    fn mesh_changed(&mut self) {
        if let Some(g) = self.geometry.take() {
            self.spare = g;
        }
        // The next rebuild is for the new mesh, not the restored geometry: it counts.
        self.rebuild_after_restore = false;
        self.node_pressure = None;
        self.node_darcy_force = None;
        self.totals = None;
    }

    fn commit(&mut self, mesh: SolidMesh) {
        if self.mesh.as_ref().map(|m| m.version) != Some(mesh.version) {
            self.remeshes += 1;
        }
        self.mesh = Some(mesh);
        self.mesh_changed();
    }

    fn set_nodes(&mut self, f: Field) -> Result<(), ModelError> {
        check_nodes(&f.data)?;
        let v = f.mesh_version;
        if let Some(mesh) = &self.mesh {
            if v < mesh.version {
                return Err(stale("solid_nodes", v, mesh.version));
            }
            if v == mesh.version {
                if f.data.len() != mesh.nodes.len() {
                    return Err(ModelError::BadValue(format!(
                        "`solid_nodes` has {} nodes at mesh version {v}, which has {}: a mesh \
                         whose nodes change in number must bump its version",
                        f.data.len() / 2,
                        mesh.node_count()
                    )));
                }
                if f.data != mesh.nodes {
                    let moved = SolidMesh::new(v, f.data, mesh.triangles.clone())?;
                    self.mesh = Some(moved);
                    self.mesh_changed();
                }
                self.pending_nodes = None;
                return Ok(());
            }
        }
        // Checked before anything is taken, so that a rejected field leaves the pending one.
        match &self.pending_triangles {
            Some((tv, triangles)) if *tv == v => {
                validate(&f.data, triangles)?;
                let triangles = self
                    .pending_triangles
                    .take()
                    .map(|p| p.1)
                    .unwrap_or_default();
                self.commit(SolidMesh {
                    version: v,
                    nodes: f.data,
                    triangles,
                });
                self.pending_nodes = None;
            }
            _ => self.pending_nodes = Some((v, f.data)),
        }
        Ok(())
    }

    fn set_triangles(&mut self, f: IndexField) -> Result<(), ModelError> {
        if f.data.len() % 3 > 0 {
            return Err(MapError::BadMesh(format!(
                "`solid_triangles` has {} indices, not triples",
                f.data.len()
            ))
            .into());
        }
        let v = f.mesh_version;
        if let Some(mesh) = &self.mesh {
            if v < mesh.version {
                return Err(stale("solid_triangles", v, mesh.version));
            }
            if v == mesh.version {
                if f.data != mesh.triangles {
                    return Err(ModelError::BadValue(format!(
                        "`solid_triangles` changed at mesh version {v}: a new mesh must bump its version"
                    )));
                }
                self.pending_triangles = None;
                return Ok(());
            }
        }
        match &self.pending_nodes {
            Some((nv, nodes)) if *nv == v => {
                validate(nodes, &f.data)?;
                let nodes = self.pending_nodes.take().map(|p| p.1).unwrap_or_default();
                self.commit(SolidMesh {
                    version: v,
                    nodes,
                    triangles: f.data,
                });
                self.pending_triangles = None;
            }
            _ => self.pending_triangles = Some((v, f.data)),
        }
        Ok(())
    }

    fn set_grid_field(
        &mut self,
        name: &str,
        f: Field,
        components: usize,
    ) -> Result<Vec<f64>, ModelError> {
        let cells = self.setup()?.grid.cell_count();
        if f.location != Location::GridCells || f.data.len() != cells * components {
            return Err(ModelError::BadValue(format!(
                "`{name}` needs {} values on grid_cells, got {} on {}",
                cells * components,
                f.data.len(),
                f.location.as_str()
            )));
        }
        match self.grid_version {
            Some(g) if g != f.mesh_version => {
                return Err(ModelError::BadValue(format!(
                    "`{name}` is at grid version {}, the grid fields so far at {g}: the fluid grid is fixed",
                    f.mesh_version
                )))
            }
            _ => self.grid_version = Some(f.mesh_version),
        }
        Ok(f.data)
    }

    /// The overlaps and stencils of the current mesh, rebuilt if the mesh changed.
    fn geometry(&mut self) -> Result<&Geometry, ModelError> {
        if self.geometry.is_none() {
            // Fail before the spare buffers are taken.
            self.setup()?;
            self.current_mesh()?;
            let mut g = std::mem::take(&mut self.spare);
            let setup = self
                .setup
                .as_ref()
                .ok_or_else(|| ModelError::OutOfOrder("the mapper is not instantiated".into()))?;
            let mesh = self.current_mesh()?;
            let grid = &setup.grid;
            g.overlaps.rebuild(grid, mesh)?;
            g.weights.rebuild(grid, mesh, &setup.blocked);
            tracing::debug!(
                mesh_version = mesh.version,
                pieces = g.overlaps.pieces(),
                outside_nodes = g.weights.outside_nodes,
                "rebuilt the cell-triangle overlaps and node stencils"
            );
            g.overlaps
                .covered_area_into(grid.cell_count(), &mut g.covered);
            let cell_area = grid.cell_volume();
            let solid_fraction = 1.0 - setup.params.solid_porosity;
            g.porosity.clear();
            let mut covered_area = Sum::default();
            let mut clamped_area = Sum::default();
            for &a in &g.covered {
                let f = a / cell_area;
                let fc = f.clamp(0.0, 1.0);
                // Most cells hold no solid: skip their zero terms.
                if fc != 0.0 {
                    covered_area.add(fc * cell_area);
                }
                if f != fc {
                    clamped_area.add((f - fc).abs() * cell_area);
                }
                // docs/MODEL.md 1 / issue 5: n = 1 - f (1 - n_r).
                g.porosity.push(1.0 - fc * solid_fraction);
            }
            g.covered_area = covered_area.value();
            g.clamped_area = clamped_area.value();
            self.geometry = Some(g);
            if self.rebuild_after_restore {
                self.rebuild_after_restore = false;
            } else {
                self.rebuilds += 1;
            }
        }
        self.geometry
            .as_ref()
            .ok_or_else(|| ModelError::Other("geometry cache missing".into()))
    }

    fn node_pressure(&mut self) -> Result<Vec<f64>, ModelError> {
        if self.node_pressure.is_none() {
            self.geometry()?;
            let p = self
                .pressure
                .as_ref()
                .ok_or_else(|| not_set("fluid_pressure"))?;
            let g = self
                .geometry
                .as_ref()
                .ok_or_else(|| ModelError::Other("geometry cache missing".into()))?;
            self.node_pressure = Some(g.weights.interpolate(p, 1)?);
        }
        self.node_pressure
            .clone()
            .ok_or_else(|| ModelError::Other("node pressure missing".into()))
    }

    fn node_darcy_force(&mut self) -> Result<Vec<f64>, ModelError> {
        if self.node_darcy_force.is_none() {
            self.geometry()?;
            let d = self
                .darcy_force
                .as_ref()
                .ok_or_else(|| not_set("fluid_darcy_force"))?;
            let g = self
                .geometry
                .as_ref()
                .ok_or_else(|| ModelError::Other("geometry cache missing".into()))?;
            self.node_darcy_force = Some(g.weights.interpolate(d, 2)?);
        }
        self.node_darcy_force
            .clone()
            .ok_or_else(|| ModelError::Other("node Darcy force missing".into()))
    }

    fn totals(&mut self) -> Result<&Totals, ModelError> {
        if self.totals.is_none() {
            self.geometry()?;
            let d = self
                .darcy_force
                .as_ref()
                .ok_or_else(|| not_set("fluid_darcy_force"))?;
            let g = self
                .geometry
                .as_ref()
                .ok_or_else(|| ModelError::Other("geometry cache missing".into()))?;
            let nodes = g.weights.nodes();
            let nodal = g.overlaps.nodal_totals(d, 2)?;
            let integral = g.overlaps.covered_integral(&g.covered, d, 2)?;
            let nodal_sum = [0, 1].map(|m| sum::sum((0..nodes).map(|k| nodal[2 * k + m])));
            // Relative to the size of the integrand, so that a zero total is not 0/0.
            let scale = sum::sum(
                g.covered
                    .iter()
                    .enumerate()
                    .map(|(c, &a)| a.abs() * d[2 * c].abs().max(d[2 * c + 1].abs())),
            )
            .max(f64::MIN_POSITIVE);
            let relative_error = (nodal_sum[0] - integral[0])
                .abs()
                .max((nodal_sum[1] - integral[1]).abs())
                / scale;
            self.totals = Some(Totals {
                nodal,
                integral: [integral[0], integral[1]],
                relative_error,
            });
        }
        self.totals
            .as_ref()
            .ok_or_else(|| ModelError::Other("totals missing".into()))
    }

    fn grid_field(&self, data: Vec<f64>) -> Value {
        Value::Field(Field::scalar(
            Location::GridCells,
            self.grid_version.unwrap_or(0),
            data,
        ))
    }

    fn node_field(&self, components: u32, data: Vec<f64>) -> Result<Value, ModelError> {
        let version = self.current_mesh()?.version;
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
            input("solid_nodes", SolidNodes, "m", 2, "solid node positions (x, z); with solid_triangles defines the mesh"),
            VariableInfo::of_kind(
                "solid_triangles",
                Causality::Input,
                ValueKind::Indices,
                SolidTriangles,
                "-",
                3,
                "node indices of the solid triangles, counter-clockwise",
            ),
            input("fluid_pressure", GridCells, "Pa", 1, "cell-centred water pressure, 0 in the air"),
            input("fluid_darcy_force", GridCells, "N/m3", 2, "cell-centred Darcy force D(u) per unit volume (x, z)"),
            output("porosity", GridCells, "1", 1, "n = 1 - f (1 - n_r), f the cell fraction covered by the solid"),
            output(
                "obstacle_fraction",
                GridCells,
                "1",
                1,
                "cell fraction covered by the fixed obstacles (porosity there is not changed)",
            ),
            output("node_pressure", SolidNodes, "Pa", 1, "fluid pressure at the nodes (bilinear, consistent)"),
            output("node_darcy_force", SolidNodes, "N/m3", 2, "Darcy force density at the nodes (bilinear, consistent)"),
            output(
                "node_darcy_force_total",
                SolidNodes,
                "N/m",
                2,
                "conservative nodal Darcy forces: they sum to the integral over the covered cells",
            ),
            scalar("covered_area", "m2/m", "integral over the grid of the covered fraction (1 - n) / (1 - n_r)"),
            scalar("solid_area", "m2/m", "area of the solid's triangles"),
            scalar("clamped_area", "m2/m", "area removed by clamping the covered fraction to [0, 1] (overlapping triangles)"),
            scalar(
                "clip_area_error",
                "1",
                "relative difference between the clipped pieces and the areas of the triangles inside the grid",
            ),
            scalar("darcy_force_integral_x", "N/m", "integral of the x component of the Darcy force density over the covered cells"),
            scalar("darcy_force_integral_z", "N/m", "integral of the z component of the Darcy force density over the covered cells"),
            scalar(
                "darcy_force_total_error",
                "1",
                "relative difference between the sum of node_darcy_force_total and the integral",
            ),
            count("rebuilds", "times the mesh-dependent caches (overlaps, node stencils) were built"),
            count("remeshes", "mesh versions received"),
            count("mesh_version", "version of the current solid mesh"),
            count("outside_nodes", "solid nodes outside the grid (they receive 0)"),
            count("blocked_nodes", "solid nodes whose four cells are all inside obstacles (they receive 0)"),
        ];
        ComponentInfo {
            name: "mapper-node".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            role: schemas::roles::MAPPER.into(),
            variables,
            can_get_and_set_state: true,
            needs_fixed_step: false,
        }
    }

    fn instantiate(&mut self, params: &Params) -> Result<(), ModelError> {
        let params: MapperParams = params_into(params)?;
        let grid = params.validate()?;
        let obstacle_fraction = obstacle_fraction(&grid, &params.obstacles);
        let blocked = blocked_cells(&grid, &params.obstacles);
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
        self.setup()?;
        match (name, value) {
            ("solid_nodes", Value::Field(f)) => self.set_nodes(f),
            ("solid_triangles", Value::Indices(f)) => self.set_triangles(f),
            ("fluid_pressure", Value::Field(f)) => {
                let data = self.set_grid_field(name, f, 1)?;
                self.pressure = Some(data);
                self.node_pressure = None;
                Ok(())
            }
            ("fluid_darcy_force", Value::Field(f)) => {
                let data = self.set_grid_field(name, f, 2)?;
                self.darcy_force = Some(data);
                self.node_darcy_force = None;
                self.totals = None;
                Ok(())
            }
            (
                n @ ("solid_nodes" | "solid_triangles" | "fluid_pressure" | "fluid_darcy_force"),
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
                self.node_field(1, p)
            }
            "node_darcy_force" => {
                let d = self.node_darcy_force()?;
                self.node_field(2, d)
            }
            "node_darcy_force_total" => {
                let t = self.totals()?.nodal.clone();
                self.node_field(2, t)
            }
            "covered_area" => Ok(Value::f64(self.geometry()?.covered_area)),
            "solid_area" => Ok(Value::f64(self.geometry()?.overlaps.solid_area)),
            "clamped_area" => Ok(Value::f64(self.geometry()?.clamped_area)),
            "clip_area_error" => {
                let o = &self.geometry()?.overlaps;
                let e = (o.inside_piece_area - o.inside_area).abs()
                    / o.inside_area.abs().max(f64::MIN_POSITIVE);
                Ok(Value::f64(e))
            }
            "darcy_force_integral_x" => Ok(Value::f64(self.totals()?.integral[0])),
            "darcy_force_integral_z" => Ok(Value::f64(self.totals()?.integral[1])),
            "darcy_force_total_error" => Ok(Value::f64(self.totals()?.relative_error)),
            "rebuilds" => Ok(Value::i64(self.rebuilds as i64)),
            "remeshes" => Ok(Value::i64(self.remeshes as i64)),
            "mesh_version" => Ok(Value::i64(self.current_mesh()?.version as i64)),
            "outside_nodes" => Ok(Value::i64(self.geometry()?.weights.outside_nodes as i64)),
            "blocked_nodes" => Ok(Value::i64(self.geometry()?.weights.blocked_nodes as i64)),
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
        let saved = SavedState {
            mesh: self
                .mesh
                .as_ref()
                .map(|m| (m.version, m.nodes.clone(), m.triangles.clone())),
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
        let cells = setup.grid.cell_count();
        let bad_len =
            |v: &Option<Vec<f64>>, c: usize| v.as_ref().is_some_and(|d| d.len() != cells * c);
        if bad_len(&saved.pressure, 1) || bad_len(&saved.darcy_force, 2) {
            return Err(ModelError::BadState(
                "saved fluid fields do not fit this grid".into(),
            ));
        }
        let mesh = match saved.mesh {
            Some((v, nodes, triangles)) => Some(
                SolidMesh::new(v, nodes, triangles)
                    .map_err(|e| ModelError::BadState(format!("saved mesh: {e}")))?,
            ),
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
