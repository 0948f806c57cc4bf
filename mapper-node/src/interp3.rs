//! Consistent interpolation of cell-centred fluid fields at the nodes of a tetrahedral mesh:
//! trilinear between the eight cell centres around the node, the 3D sibling of
//! [`crate::interp`] with the same rules (linear extrapolation within half a cell of the
//! boundary, so linear fields are exact up to it; nodes outside get 0; cells whose centre is
//! in an obstacle left out and the weights renormalised, first order there).

// Loops over the three axes and the vertex slots index several arrays with one index;
// iterators would hide that.
#![allow(clippy::needless_range_loop)]

use crate::error::MapError;
use crate::interp::{axis, OUTSIDE_TOLERANCE};
use crate::tet_mesh::TetMesh;
use schemas::grid::Grid3;

/// The eight cells and weights of every node.
#[derive(Debug, Clone, Default)]
pub struct NodeWeights3 {
    grid_cells: usize,
    cells: Vec<[u32; 8]>,
    weights: Vec<[f64; 8]>,
    /// Nodes outside the grid (they receive 0).
    pub outside_nodes: usize,
    /// Nodes whose eight cells are all in obstacles (they receive 0).
    pub blocked_nodes: usize,
}

/// Where a node falls.
#[derive(Debug, Clone, PartialEq)]
pub enum Placement3 {
    /// The eight cells (axis 0 fastest: bit 0 of the corner index is x, bit 1 y, bit 2 z)
    /// and their weights, which sum to 1.
    Inside([u32; 8], [f64; 8]),
    Outside,
    Blocked,
}

impl NodeWeights3 {
    /// Weights of each node of the mesh; `blocked[c]` marks cells left out (obstacles).
    pub fn build(grid: &Grid3, mesh: &TetMesh, blocked: &[bool]) -> Self {
        let mut w = NodeWeights3::default();
        w.rebuild(grid, mesh, blocked);
        w
    }

    /// [`NodeWeights3::build`] into the buffers of a previous build.
    pub fn rebuild(&mut self, grid: &Grid3, mesh: &TetMesh, blocked: &[bool]) {
        self.grid_cells = grid.cell_count();
        self.cells.clear();
        self.weights.clear();
        self.outside_nodes = 0;
        self.blocked_nodes = 0;
        for k in 0..mesh.node_count() {
            let (cells, weights) = match node_weights3(grid, mesh.node(k), blocked) {
                Placement3::Inside(c, w) => (c, w),
                Placement3::Outside => {
                    self.outside_nodes += 1;
                    ([0; 8], [0.0; 8])
                }
                Placement3::Blocked => {
                    self.blocked_nodes += 1;
                    ([0; 8], [0.0; 8])
                }
            };
            self.cells.push(cells);
            self.weights.push(weights);
        }
    }

    pub fn nodes(&self) -> usize {
        self.cells.len()
    }

    /// Interpolate a cell field with `components` values per cell at every node.
    pub fn interpolate(&self, field: &[f64], components: usize) -> Result<Vec<f64>, MapError> {
        if components == 0 || field.len() != self.grid_cells * components {
            return Err(MapError::BadField(format!(
                "a cell field of {} values on a grid of {} cells x {components} components",
                field.len(),
                self.grid_cells
            )));
        }
        let mut out = vec![0.0; self.cells.len() * components];
        for (k, (cells, weights)) in self.cells.iter().zip(&self.weights).enumerate() {
            for m in 0..components {
                out[k * components + m] = cells
                    .iter()
                    .zip(weights)
                    .map(|(&c, &w)| w * field[c as usize * components + m])
                    .sum();
            }
        }
        Ok(out)
    }
}

/// The trilinear stencil of point `p` \[m\].
pub fn node_weights3(grid: &Grid3, p: [f64; 3], blocked: &[bool]) -> Placement3 {
    let mut s = [0.0; 3];
    for a in 0..3 {
        s[a] = (p[a] - grid.origin[a]) / grid.spacing[a];
        // NaN fails this test too.
        let tol = OUTSIDE_TOLERANCE;
        if !(s[a] >= -tol && s[a] <= grid.cells[a] as f64 + tol) {
            return Placement3::Outside;
        }
    }
    let ax: [(usize, usize, f64); 3] = std::array::from_fn(|a| axis(s[a] - 0.5, grid.cells[a]));
    let mut cells = [0usize; 8];
    for (corner, c) in cells.iter_mut().enumerate() {
        let pick = |a: usize| {
            if corner >> a & 1 == 0 {
                ax[a].0
            } else {
                ax[a].1
            }
        };
        *c = grid.cell_index([pick(0), pick(1), pick(2)]);
    }
    let trilinear = |t: [f64; 3]| -> [f64; 8] {
        std::array::from_fn(|corner| {
            (0..3)
                .map(|a| {
                    if corner >> a & 1 == 0 {
                        1.0 - t[a]
                    } else {
                        t[a]
                    }
                })
                .product()
        })
    };
    let t = [ax[0].2, ax[1].2, ax[2].2];
    let mut w = trilinear(t);
    let any_blocked = cells
        .iter()
        .zip(&w)
        .any(|(&c, &wc)| wc != 0.0 && blocked.get(c) == Some(&true));
    if any_blocked {
        // No extrapolation next to an obstacle: positive weights, so renormalising them over
        // the open cells cannot blow up.
        w = trilinear(t.map(|ti| ti.clamp(0.0, 1.0)));
        for (wc, &c) in w.iter_mut().zip(&cells) {
            if blocked.get(c) == Some(&true) {
                *wc = 0.0;
            }
        }
        let sum: f64 = w.iter().sum();
        if sum <= 0.0 {
            return Placement3::Blocked;
        }
        for wc in &mut w {
            *wc /= sum;
        }
    }
    Placement3::Inside(cells.map(|c| c as u32), w)
}
