//! Consistent interpolation of cell-centred fluid fields at the nodes of a tetrahedral mesh:
//! trilinear between the eight cell centres around the node, the 3D sibling of
//! [`crate::interp`] with the same rules (linear extrapolation within half a cell of the
//! boundary, so linear fields are exact up to it; nodes outside get 0; cells whose centre is
//! in an obstacle left out and the weights renormalised, first order there).

// Loops over the three axes and the vertex slots index several arrays with one index;
// iterators would hide that.
#![allow(clippy::needless_range_loop)]

use crate::interp::{axis, Placed, Stencils, OUTSIDE_TOLERANCE};
use crate::tet_mesh::TetMesh;
use schemas::grid::Grid3;

/// The eight cells and weights of every node of a tetrahedral mesh.
pub type NodeWeights3 = Stencils<8>;
/// Where a node falls on a 3D grid: the eight cells (bit 0 of the corner index is x, bit 1 y,
/// bit 2 z).
pub type Placement3 = Placed<8>;

impl Stencils<8> {
    /// Weights of each node of the mesh; `blocked[c]` marks cells left out (obstacles).
    pub fn build(grid: &Grid3, mesh: &TetMesh, blocked: &[bool]) -> Self {
        let mut w = NodeWeights3::default();
        w.rebuild(grid, mesh, blocked);
        w
    }

    /// [`NodeWeights3::build`] into the buffers of a previous build.
    pub fn rebuild(&mut self, grid: &Grid3, mesh: &TetMesh, blocked: &[bool]) {
        self.fill(grid.cell_count(), mesh.node_count(), |k| {
            node_weights3(grid, mesh.node(k), blocked)
        });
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
