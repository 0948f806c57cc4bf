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

use crate::error::MapError;
use crate::grid::{Grid, GridParams};
use crate::interp::NodeWeights;
use crate::interp3::NodeWeights3;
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

/// The fluid's grid, of the dimension the `grid` parameter gives.
#[derive(Debug, Clone, PartialEq)]
pub enum MapperGrid {
    /// x and z: triangles.
    Two(Grid),
    /// x, y and z: tetrahedra.
    Three(Grid3),
}

impl MapperGrid {
    /// 2 or 3: also the components of a vector (nodes, Darcy force).
    pub fn dimension(&self) -> usize {
        match self {
            MapperGrid::Two(_) => 2,
            MapperGrid::Three(_) => 3,
        }
    }

    pub fn cell_count(&self) -> usize {
        match self {
            MapperGrid::Two(g) => g.cell_count(),
            MapperGrid::Three(g) => g.cell_count(),
        }
    }

    /// Area (2D, m2 per metre) or volume (3D, m3) of a cell.
    pub fn cell_volume(&self) -> f64 {
        match self {
            MapperGrid::Two(g) => g.cell_volume(),
            MapperGrid::Three(g) => g.cell_volume(),
        }
    }

    /// The mesh input of this dimension: `solid_triangles` or `solid_tetrahedra`.
    pub fn elements_name(&self) -> &'static str {
        match self {
            MapperGrid::Two(_) => "solid_triangles",
            MapperGrid::Three(_) => "solid_tetrahedra",
        }
    }

    /// Node indices per element: 3 or 4.
    fn arity(&self) -> usize {
        self.dimension() + 1
    }

    /// Check node positions on arrival: finite, whole (x, z) or (x, y, z) tuples.
    fn check_nodes(&self, nodes: &[f64]) -> Result<(), ModelError> {
        match self {
            MapperGrid::Two(_) => Ok(check_nodes(nodes)?),
            // With no tetrahedra, `validate` checks the nodes alone.
            MapperGrid::Three(_) => {
                tet_mesh::validate(nodes, &[]).map_err(|e| named("solid_nodes", e))
            }
        }
    }

    /// Check a whole mesh (indices in range, no inverted element) before it is taken; in 3D
    /// the error names `input`, the variable whose arrival completed the mesh.
    fn check_mesh(&self, input: &str, nodes: &[f64], elements: &[u32]) -> Result<(), ModelError> {
        match self {
            MapperGrid::Two(_) => Ok(validate(nodes, elements)?),
            MapperGrid::Three(_) => {
                tet_mesh::validate(nodes, elements).map_err(|e| named(input, e))
            }
        }
    }

    /// A mesh of this dimension from checked nodes and elements.
    fn mesh(&self, version: u64, nodes: Vec<f64>, elements: Vec<u32>) -> Mesh {
        match self {
            MapperGrid::Two(_) => Mesh::Two(SolidMesh {
                version,
                nodes,
                triangles: elements,
            }),
            MapperGrid::Three(_) => Mesh::Three(TetMesh {
                version,
                nodes,
                tets: elements,
            }),
        }
    }
}

/// A 3D mesh error, naming the variable (the 2D messages are kept as they were).
fn named(name: &str, e: MapError) -> ModelError {
    ModelError::BadValue(format!("`{name}`: {e}"))
}

/// The 2D field `xz` (index `i + nx j`) repeated along y on a 3D grid (index
/// `i + nx (k + ny j)`): the obstacles are rectangles in (x, z), extruded across the flume.
fn extruded<T: Copy>(xz: &[T], cells: [usize; 3]) -> Vec<T> {
    let [nx, ny, nz] = cells;
    let mut out = Vec::with_capacity(nx * ny * nz);
    for j in 0..nz {
        for _ in 0..ny {
            out.extend_from_slice(&xz[j * nx..(j + 1) * nx]);
        }
    }
    out
}

impl MapperParams {
    /// Check the parameters; the grid they describe (2D or 3D as `grid` says).
    pub fn validate(&self) -> Result<MapperGrid, ModelError> {
        let bad = |e: schemas::grid::GridParamsError| MapError::BadGrid(e.to_string());
        let grid = match self.grid.dimension().map_err(bad)? {
            2 => MapperGrid::Two(self.grid.to_grid().map_err(bad)?),
            _ => MapperGrid::Three(self.grid.to_grid3().map_err(bad)?),
        };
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
    grid: MapperGrid,
    obstacle_fraction: Vec<f64>,
    blocked: Vec<bool>,
}

/// The solid's current mesh: triangles (2D) or tetrahedra (3D).
#[derive(Debug, Clone)]
enum Mesh {
    Two(SolidMesh),
    Three(TetMesh),
}

impl Mesh {
    fn version(&self) -> u64 {
        match self {
            Mesh::Two(m) => m.version,
            Mesh::Three(m) => m.version,
        }
    }

    fn nodes(&self) -> &[f64] {
        match self {
            Mesh::Two(m) => &m.nodes,
            Mesh::Three(m) => &m.nodes,
        }
    }

    /// Node indices, 3 or 4 per element.
    fn elements(&self) -> &[u32] {
        match self {
            Mesh::Two(m) => &m.triangles,
            Mesh::Three(m) => &m.tets,
        }
    }
}

/// The dimension's overlaps and node stencils.
#[derive(Debug, Clone)]
enum Kernels {
    Two(Overlaps, NodeWeights),
    Three(Overlaps3, NodeWeights3),
}

impl Default for Kernels {
    fn default() -> Self {
        Kernels::Two(Overlaps::default(), NodeWeights::default())
    }
}

impl Kernels {
    /// Clip the mesh and place its nodes, into the previous buffers when they are of the
    /// same dimension.
    fn rebuild(
        &mut self,
        grid: &MapperGrid,
        mesh: &Mesh,
        blocked: &[bool],
    ) -> Result<(), ModelError> {
        match (grid, mesh) {
            (MapperGrid::Two(g), Mesh::Two(m)) => {
                if !matches!(self, Kernels::Two(..)) {
                    *self = Kernels::default();
                }
                if let Kernels::Two(o, w) = self {
                    o.rebuild(g, m)?;
                    w.rebuild(g, m, blocked);
                }
            }
            (MapperGrid::Three(g), Mesh::Three(m)) => {
                if !matches!(self, Kernels::Three(..)) {
                    *self = Kernels::Three(Overlaps3::default(), NodeWeights3::default());
                }
                if let Kernels::Three(o, w) = self {
                    o.rebuild(g, m)?;
                    w.rebuild(g, m, blocked);
                }
            }
            _ => {
                return Err(ModelError::Other(
                    "the mesh and the grid differ in dimension".into(),
                ))
            }
        }
        Ok(())
    }

    fn pieces(&self) -> usize {
        match self {
            Kernels::Two(o, _) => o.pieces(),
            Kernels::Three(o, _) => o.pieces(),
        }
    }

    /// Solid area (2D) or volume (3D) in each cell, the raw sum of pieces.
    fn covered_into(&self, cells: usize, covered: &mut Vec<f64>) {
        match self {
            Kernels::Two(o, _) => o.covered_area_into(cells, covered),
            Kernels::Three(o, _) => o.covered_volume_into(covered),
        }
    }

    /// Measure of all the elements, of those wholly inside the grid, and of their pieces.
    fn measures(&self) -> [f64; 3] {
        match self {
            Kernels::Two(o, _) => [o.solid_area, o.inside_area, o.inside_piece_area],
            Kernels::Three(o, _) => [o.solid_volume, o.inside_volume, o.inside_piece_volume],
        }
    }

    fn nodal_totals(&self, density: &[f64], components: usize) -> Result<Vec<f64>, MapError> {
        match self {
            Kernels::Two(o, _) => o.nodal_totals(density, components),
            Kernels::Three(o, _) => o.nodal_totals(density, components),
        }
    }

    fn covered_integral(
        &self,
        covered: &[f64],
        density: &[f64],
        components: usize,
    ) -> Result<Vec<f64>, MapError> {
        match self {
            Kernels::Two(o, _) => o.covered_integral(covered, density, components),
            Kernels::Three(o, _) => o.covered_integral(covered, density, components),
        }
    }

    fn interpolate(&self, field: &[f64], components: usize) -> Result<Vec<f64>, MapError> {
        match self {
            Kernels::Two(_, w) => w.interpolate(field, components),
            Kernels::Three(_, w) => w.interpolate(field, components),
        }
    }

    /// Nodes placed, outside the grid, and with all their cells blocked.
    fn node_counts(&self) -> [usize; 3] {
        match self {
            Kernels::Two(_, w) => [w.nodes(), w.outside_nodes, w.blocked_nodes],
            Kernels::Three(_, w) => [w.nodes(), w.outside_nodes, w.blocked_nodes],
        }
    }
}

/// The solid-to-fluid transfer of the current mesh.
#[derive(Debug, Clone, Default)]
struct Geometry {
    kernels: Kernels,
    /// Solid area [m2] (2D) or volume [m3] (3D) in each cell, before clamping.
    covered: Vec<f64>,
    porosity: Vec<f64>,
    /// Integral of the clamped covered fraction over the grid [m2 or m3].
    covered_area: f64,
    /// Area (volume) removed by clamping the covered fraction to [0, 1].
    clamped_area: f64,
}

/// The conservative transfer of the current Darcy force.
#[derive(Debug, Clone)]
struct Totals {
    nodal: Vec<f64>,
    /// Per component (x, z) or (x, y, z).
    integral: Vec<f64>,
    relative_error: f64,
}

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

    /// The committed mesh, or why there is none to use.
    fn current_mesh(&self) -> Result<&Mesh, ModelError> {
        let elements = self.elements_name();
        if self.pending_nodes.is_some() || self.pending_triangles.is_some() {
            let committed = self.mesh.as_ref().map(|m| m.version());
            let nodes = self.pending_nodes.as_ref().map(|p| p.0).or(committed);
            let triangles = self.pending_triangles.as_ref().map(|p| p.0).or(committed);
            let show = |v: Option<u64>| v.map_or("none".to_string(), |v| v.to_string());
            return Err(ModelError::BadValue(format!(
                "`solid_nodes` is at mesh version {} but `{elements}` at {}: set both for \
                 the same version before reading the transfer",
                show(nodes),
                show(triangles)
            )));
        }
        self.mesh.as_ref().ok_or_else(|| {
            ModelError::OutOfOrder(format!("no solid mesh: set `solid_nodes` and `{elements}`"))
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

    fn commit(&mut self, mesh: Mesh) {
        if self.mesh.as_ref().map(|m| m.version()) != Some(mesh.version()) {
            self.remeshes += 1;
        }
        self.mesh = Some(mesh);
        self.mesh_changed();
    }

    fn set_nodes(&mut self, f: Field) -> Result<(), ModelError> {
        let grid = self.setup()?.grid.clone();
        grid.check_nodes(&f.data)?;
        let d = grid.dimension();
        let v = f.mesh_version;
        if let Some(mesh) = &self.mesh {
            if v < mesh.version() {
                return Err(stale("solid_nodes", v, mesh.version()));
            }
            if v == mesh.version() {
                if f.data.len() != mesh.nodes().len() {
                    return Err(ModelError::BadValue(format!(
                        "`solid_nodes` has {} nodes at mesh version {v}, which has {}: a mesh \
                         whose nodes change in number must bump its version",
                        f.data.len() / d,
                        mesh.nodes().len() / d
                    )));
                }
                // A rigid solid sends the same positions every step: equal values keep the
                // caches (the clipping is the expensive part); any moved node rebuilds them.
                if f.data != mesh.nodes() {
                    grid.check_mesh("solid_nodes", &f.data, mesh.elements())?;
                    let moved = grid.mesh(v, f.data, mesh.elements().to_vec());
                    self.mesh = Some(moved);
                    self.mesh_changed();
                }
                self.pending_nodes = None;
                return Ok(());
            }
        }
        // Checked before anything is taken, so that a rejected field leaves the pending one.
        match &self.pending_triangles {
            Some((tv, elements)) if *tv == v => {
                grid.check_mesh("solid_nodes", &f.data, elements)?;
                let elements = self
                    .pending_triangles
                    .take()
                    .map(|p| p.1)
                    .unwrap_or_default();
                self.commit(grid.mesh(v, f.data, elements));
                self.pending_nodes = None;
            }
            _ => self.pending_nodes = Some((v, f.data)),
        }
        Ok(())
    }

    /// `solid_triangles` (2D) or `solid_tetrahedra` (3D).
    fn set_elements(&mut self, f: IndexField) -> Result<(), ModelError> {
        let grid = self.setup()?.grid.clone();
        let name = grid.elements_name();
        if f.data.len() % grid.arity() > 0 {
            return Err(MapError::BadMesh(format!(
                "`{name}` has {} indices, not {}",
                f.data.len(),
                if grid.arity() == 3 {
                    "triples"
                } else {
                    "quadruples"
                }
            ))
            .into());
        }
        let v = f.mesh_version;
        if let Some(mesh) = &self.mesh {
            if v < mesh.version() {
                return Err(stale(name, v, mesh.version()));
            }
            if v == mesh.version() {
                if f.data != mesh.elements() {
                    return Err(ModelError::BadValue(format!(
                        "`{name}` changed at mesh version {v}: a new mesh must bump its version"
                    )));
                }
                self.pending_triangles = None;
                return Ok(());
            }
        }
        match &self.pending_nodes {
            Some((nv, nodes)) if *nv == v => {
                grid.check_mesh(name, nodes, &f.data)?;
                let nodes = self.pending_nodes.take().map(|p| p.1).unwrap_or_default();
                self.commit(grid.mesh(v, nodes, f.data));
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
            g.kernels.rebuild(grid, mesh, &setup.blocked)?;
            tracing::debug!(
                mesh_version = mesh.version(),
                dimension = grid.dimension(),
                pieces = g.kernels.pieces(),
                outside_nodes = g.kernels.node_counts()[1],
                "rebuilt the cell-element overlaps and node stencils"
            );
            g.kernels.covered_into(grid.cell_count(), &mut g.covered);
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
                // docs/MODEL.md section 1: n = 1 - f (1 - n_r).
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
            self.node_pressure = Some(g.kernels.interpolate(p, 1)?);
        }
        self.node_pressure
            .clone()
            .ok_or_else(|| ModelError::Other("node pressure missing".into()))
    }

    fn node_darcy_force(&mut self) -> Result<Vec<f64>, ModelError> {
        if self.node_darcy_force.is_none() {
            self.geometry()?;
            let dim = self.dimension()?;
            let d = self
                .darcy_force
                .as_ref()
                .ok_or_else(|| not_set("fluid_darcy_force"))?;
            let g = self
                .geometry
                .as_ref()
                .ok_or_else(|| ModelError::Other("geometry cache missing".into()))?;
            self.node_darcy_force = Some(g.kernels.interpolate(d, dim)?);
        }
        self.node_darcy_force
            .clone()
            .ok_or_else(|| ModelError::Other("node Darcy force missing".into()))
    }

    fn totals(&mut self) -> Result<&Totals, ModelError> {
        if self.totals.is_none() {
            self.geometry()?;
            let dim = self.dimension()?;
            let d = self
                .darcy_force
                .as_ref()
                .ok_or_else(|| not_set("fluid_darcy_force"))?;
            let g = self
                .geometry
                .as_ref()
                .ok_or_else(|| ModelError::Other("geometry cache missing".into()))?;
            let nodes = g.kernels.node_counts()[0];
            let nodal = g.kernels.nodal_totals(d, dim)?;
            let integral = g.kernels.covered_integral(&g.covered, d, dim)?;
            // The largest difference over the components (non-negative, so a fold from 0
            // is the max of them).
            let error = (0..dim)
                .map(|m| {
                    let nodal_sum = sum::sum((0..nodes).map(|k| nodal[dim * k + m]));
                    (nodal_sum - integral[m]).abs()
                })
                .fold(0.0, f64::max);
            // Relative to the size of the integrand, so that a zero total is not 0/0.
            let scale = sum::sum(g.covered.iter().enumerate().map(|(c, &a)| {
                a.abs()
                    * d[dim * c..dim * (c + 1)]
                        .iter()
                        .fold(0.0, |m: f64, v| m.max(v.abs()))
            }))
            .max(f64::MIN_POSITIVE);
            let relative_error = error / scale;
            self.totals = Some(Totals {
                nodal,
                integral,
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
