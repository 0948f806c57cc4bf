//! The mapper's parameters and what they fix: the fluid's grid (its dimension: triangles on
//! an x-z grid, tetrahedra on an x-y-z one), the fixed obstacles and the solid porosity.

use super::*;

/// Default solid porosity n_r (docs/MODEL.md 5, the reference rockfill).
pub const DEFAULT_SOLID_POROSITY: f64 = 0.41;

pub(super) fn default_solid_porosity() -> f64 {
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
    pub(super) fn arity(&self) -> usize {
        self.dimension() + 1
    }

    /// Check node positions on arrival: finite, whole (x, z) or (x, y, z) tuples.
    pub(super) fn check_nodes(&self, nodes: &[f64]) -> Result<(), ModelError> {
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
    pub(super) fn check_mesh(
        &self,
        input: &str,
        nodes: &[f64],
        elements: &[u32],
    ) -> Result<(), ModelError> {
        match self {
            MapperGrid::Two(_) => Ok(validate(nodes, elements)?),
            MapperGrid::Three(_) => {
                tet_mesh::validate(nodes, elements).map_err(|e| named(input, e))
            }
        }
    }

    /// A mesh of this dimension from checked nodes and elements.
    pub(super) fn mesh(&self, version: u64, nodes: Vec<f64>, elements: Vec<u32>) -> Mesh {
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
pub(super) fn named(name: &str, e: MapError) -> ModelError {
    ModelError::BadValue(format!("`{name}`: {e}"))
}

/// The 2D field `xz` (index `i + nx j`) repeated along y on a 3D grid (index
/// `i + nx (k + ny j)`): the obstacles are rectangles in (x, z), extruded across the flume.
pub(super) fn extruded<T: Copy>(xz: &[T], cells: [usize; 3]) -> Vec<T> {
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
pub(super) struct Setup {
    pub(super) params: MapperParams,
    /// The grid `params.grid` describes.
    pub(super) grid: MapperGrid,
    pub(super) obstacle_fraction: Vec<f64>,
    pub(super) blocked: Vec<bool>,
}
