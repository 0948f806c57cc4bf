//! Consistent interpolation of cell-centred fluid fields at the solid's nodes, one source
//! for 2D and 3D (the dimension a const parameter).
//!
//! Multilinear between the 2^D cell centres around the node (bilinear in 2D, trilinear in
//! 3D), so that linear fields are reproduced exactly. Within half a cell of the grid's boundary the same formula is used with
//! the outermost pair of cells (linear extrapolation), which keeps linear fields exact up to
//! the boundary: the hydrostatic pressure at a bottom node at z = z_min is exact, not the
//! value half a cell higher. Nodes outside the grid (beyond `OUTSIDE_TOLERANCE` cells) get 0.
//! Cells whose centre is inside an obstacle are left out and the remaining weights
//! renormalised (within the cell box, no extrapolation), since the fluid's values in an
//! obstacle are not water pressure; there the interpolation is first order.
//!
//! The grid is uniform, so the cell of a node is found by one division: no search structure.

// Loops over the axes index several arrays with one index; iterators would hide that.
#![allow(clippy::needless_range_loop)]

use crate::error::MapError;
use crate::mesh::SolidMesh;
use crate::tet_mesh::TetMesh;
use schemas::grid::Grid;

/// A node closer than this fraction of a cell to the grid's boundary counts as on it (nodes
/// fixed on the flume bottom may carry round-off).
pub const OUTSIDE_TOLERANCE: f64 = 1e-9;

/// The cells and weights of every node's stencil: N = 4 (bilinear, 2D) or 8 (trilinear,
/// 3D); one table and one interpolation for both.
#[derive(Debug, Clone)]
pub struct Stencils<const N: usize> {
    /// Cells of the grid the stencils were built on.
    grid_cells: usize,
    cells: Vec<[u32; N]>,
    weights: Vec<[f64; N]>,
    /// Nodes outside the grid (they receive 0).
    pub outside_nodes: usize,
    /// Nodes whose cells are all in obstacles (they receive 0).
    pub blocked_nodes: usize,
}

impl<const N: usize> Default for Stencils<N> {
    fn default() -> Self {
        Stencils {
            grid_cells: 0,
            cells: Vec::new(),
            weights: Vec::new(),
            outside_nodes: 0,
            blocked_nodes: 0,
        }
    }
}

/// Where a node falls.
#[derive(Debug, Clone, PartialEq)]
pub enum Placed<const N: usize> {
    /// The cells around the node (axis 0 fastest: bit a of the corner index is axis a's upper
    /// cell) and their weights, which sum to 1.
    Inside([u32; N], [f64; N]),
    Outside,
    Blocked,
}

/// The four cells and weights of every node of a triangle mesh.
pub type NodeWeights = Stencils<4>;
/// The eight cells and weights of every node of a tetrahedral mesh.
pub type NodeWeights3 = Stencils<8>;
/// Where a node falls on a 2D grid: the four cells (i0 j0, i1 j0, i0 j1, i1 j1).
pub type Placement = Placed<4>;
/// Where a node falls on a 3D grid: the eight cells (bit 0 of the corner index is x, bit 1 y,
/// bit 2 z).
pub type Placement3 = Placed<8>;

/// The nodes of a mesh, as points of D coordinates \[m\].
pub trait MeshNodes<const D: usize> {
    fn node_count(&self) -> usize;
    fn node(&self, k: usize) -> [f64; D];
}

impl MeshNodes<2> for SolidMesh {
    fn node_count(&self) -> usize {
        SolidMesh::node_count(self)
    }
    fn node(&self, k: usize) -> [f64; 2] {
        SolidMesh::node(self, k)
    }
}

impl MeshNodes<3> for TetMesh {
    fn node_count(&self) -> usize {
        TetMesh::node_count(self)
    }
    fn node(&self, k: usize) -> [f64; 3] {
        TetMesh::node(self, k)
    }
}

impl<const N: usize> Stencils<N> {
    /// The stencils of `nodes` nodes on a grid of `grid_cells` cells, `place(k)` node k's.
    pub(crate) fn fill(
        &mut self,
        grid_cells: usize,
        nodes: usize,
        place: impl Fn(usize) -> Placed<N>,
    ) {
        self.grid_cells = grid_cells;
        self.cells.clear();
        self.weights.clear();
        self.outside_nodes = 0;
        self.blocked_nodes = 0;
        for k in 0..nodes {
            let (cells, weights) = match place(k) {
                Placed::Inside(c, wt) => (c, wt),
                Placed::Outside => {
                    self.outside_nodes += 1;
                    ([0; N], [0.0; N])
                }
                Placed::Blocked => {
                    self.blocked_nodes += 1;
                    ([0; N], [0.0; N])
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

impl<const N: usize> Stencils<N> {
    /// The stencils of every node of `mesh` on `grid` (N = 2^D cells each); `blocked[c]`
    /// marks cells left out (obstacles).
    pub fn build<const D: usize>(
        grid: &Grid<D>,
        mesh: &impl MeshNodes<D>,
        blocked: &[bool],
    ) -> Self {
        let mut w = Stencils::default();
        w.rebuild(grid, mesh, blocked);
        w
    }

    /// [`Stencils::build`] into the buffers of a previous build.
    pub fn rebuild<const D: usize>(
        &mut self,
        grid: &Grid<D>,
        mesh: &impl MeshNodes<D>,
        blocked: &[bool],
    ) {
        self.fill(grid.cell_count(), mesh.node_count(), |k| {
            stencil(grid, mesh.node(k), blocked)
        });
    }
}

/// Lower cell-centre index and the local coordinate along one axis: `s` is the position in
/// cell-centre units (cell i's centre at s = i).
pub(crate) fn axis(s: f64, n: usize) -> (usize, usize, f64) {
    if n == 1 {
        return (0, 0, 0.0);
    }
    let i0 = s.floor().clamp(0.0, (n - 2) as f64);
    (i0 as usize, i0 as usize + 1, s - i0)
}

/// The multilinear weights of the 2^D corners at local coordinates `t`: corner c takes
/// `t[a]` along the axes a whose bit is set in c, `1 - t[a]` along the others, multiplied
/// in axis order (in 2D the bilinear `(1 - t) (1 - u), t (1 - u), (1 - t) u, t u`).
fn multilinear<const D: usize, const N: usize>(t: [f64; D]) -> [f64; N] {
    std::array::from_fn(|corner| {
        (0..D)
            .map(|a| {
                if corner >> a & 1 == 0 {
                    1.0 - t[a]
                } else {
                    t[a]
                }
            })
            .product()
    })
}

/// The multilinear stencil of point `p` \[m\]: N = 2^D cells.
pub fn stencil<const D: usize, const N: usize>(
    grid: &Grid<D>,
    p: [f64; D],
    blocked: &[bool],
) -> Placed<N> {
    const { assert!(N == 1 << D, "a stencil has 2^D cells") };
    let mut s = [0.0; D];
    for a in 0..D {
        s[a] = (p[a] - grid.origin[a]) / grid.spacing[a];
        // NaN fails this test too.
        let tol = OUTSIDE_TOLERANCE;
        if !(s[a] >= -tol && s[a] <= grid.cells[a] as f64 + tol) {
            return Placed::Outside;
        }
    }
    let ax: [(usize, usize, f64); D] = std::array::from_fn(|a| axis(s[a] - 0.5, grid.cells[a]));
    let cells: [usize; N] = std::array::from_fn(|corner| {
        grid.cell_index(std::array::from_fn(|a| {
            if corner >> a & 1 == 0 {
                ax[a].0
            } else {
                ax[a].1
            }
        }))
    });
    let t: [f64; D] = std::array::from_fn(|a| ax[a].2);
    let mut w: [f64; N] = multilinear(t);
    let any_blocked = cells
        .iter()
        .zip(&w)
        .any(|(&c, &wc)| wc != 0.0 && blocked.get(c) == Some(&true));
    if any_blocked {
        // No extrapolation next to an obstacle: the weights stay positive, so that
        // renormalising them over the open cells cannot blow up.
        w = multilinear(t.map(|ti| ti.clamp(0.0, 1.0)));
        for (wc, &c) in w.iter_mut().zip(&cells) {
            if blocked.get(c) == Some(&true) {
                *wc = 0.0;
            }
        }
        let sum: f64 = w.iter().sum();
        if sum <= 0.0 {
            return Placed::Blocked;
        }
        for wc in &mut w {
            *wc /= sum;
        }
    }
    Placed::Inside(cells.map(|c| c as u32), w)
}

/// The bilinear stencil of point `p` \[m\] on a 2D grid.
pub fn node_weights(grid: &Grid<2>, p: [f64; 2], blocked: &[bool]) -> Placement {
    stencil(grid, p, blocked)
}

/// The trilinear stencil of point `p` \[m\] on a 3D grid.
pub fn node_weights3(grid: &Grid<3>, p: [f64; 3], blocked: &[bool]) -> Placement3 {
    stencil(grid, p, blocked)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::flume_grid;

    #[test]
    fn corners_and_outside() {
        let grid = flume_grid(0.0, 1.0, 0.0, 2.0, 4, 4).unwrap();
        let open = vec![false; 16];
        // At a cell centre the cell itself has weight 1.
        match node_weights(&grid, [0.375, 0.75], &open) {
            Placement::Inside(c, w) => {
                let k = c
                    .iter()
                    .position(|&ci| ci as usize == grid.cell_index([1, 1]))
                    .unwrap();
                assert!((w[k] - 1.0).abs() < 1e-15);
            }
            p => panic!("{p:?}"),
        }
        assert_eq!(node_weights(&grid, [-0.01, 0.5], &open), Placement::Outside);
        assert_eq!(node_weights(&grid, [0.5, 2.001], &open), Placement::Outside);
        // On the boundary: inside.
        assert!(matches!(
            node_weights(&grid, [1.0, 0.0], &open),
            Placement::Inside(..)
        ));
    }
}
