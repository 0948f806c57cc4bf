//! Cell-element overlaps: every piece of every triangle (2D) or tetrahedron (3D,
//! [`crate::overlap3`]) inside every grid cell, by exact clipping. They give the porosity
//! (solid to fluid) and the conservative nodal forces (fluid to solid); both depend only on
//! the mesh, so they are built once per mesh. The cut of one element into its pieces is one
//! source for both dimensions (`clip_element`); what differs is the shape (`Simplex`:
//! [`Polygon`] or [`crate::clip3::Polyhedron`]) and the mesh (`SimplexMesh`).

// Loops over the axes index several arrays with one index; iterators would hide that.
#![allow(clippy::needless_range_loop)]

use crate::clip::Polygon;
use crate::error::MapError;
use crate::grid::Grid;
use crate::mesh::SolidMesh;
use crate::pieces::{Chunk, Pieces};
use crate::sweep::{Convex, Sweep};

/// The pieces of the solid mesh on the grid, grouped by triangle in mesh order.
#[derive(Debug, Clone, Default)]
pub struct Overlaps {
    pieces: Pieces<3>,
    /// Total area of the triangles \[m2\].
    pub solid_area: f64,
    /// Area of the triangles that lie entirely inside the grid \[m2\], and the sum of their
    /// pieces: equal to round-off when the clipping is right.
    pub inside_area: f64,
    pub inside_piece_area: f64,
}

/// Triangles per parallel task. Fixed, not derived from the thread count, so that the
/// compensated sums are combined in the same order whatever the machine: same bytes.
const CHUNK: usize = 1024;

impl Overlaps {
    /// Clip every triangle of the mesh against the cells of its bounding box. Chunks of
    /// triangles are clipped in parallel, kept in mesh order (deterministic).
    pub fn build(grid: &Grid, mesh: &SolidMesh) -> Result<Self, MapError> {
        let mut o = Overlaps::default();
        o.rebuild(grid, mesh)?;
        Ok(o)
    }

    /// [`Overlaps::build`] into the buffers of a previous build: a moving mesh is clipped
    /// every step, and fresh megabyte-sized buffers would cost page faults each time.
    pub fn rebuild(&mut self, grid: &Grid, mesh: &SolidMesh) -> Result<(), MapError> {
        let [solid, inside, inside_pieces] = self.pieces.rebuild(
            mesh.triangle_count(),
            mesh.node_count(),
            grid.cell_count(),
            CHUNK,
            // A triangle of about a cell in size cuts four to six cells.
            |chunk, first, end| fill::<2, 3, Polygon>(chunk, grid, mesh, first, end, 6),
        )?;
        self.solid_area = solid;
        self.inside_area = inside;
        self.inside_piece_area = inside_pieces;
        Ok(())
    }

    pub fn pieces(&self) -> usize {
        self.pieces.count()
    }

    /// Solid area in each cell \[m2\] (the raw sum of pieces: above the cell area only where
    /// triangles overlap each other).
    pub fn covered_area_per_cell(&self, cells: usize) -> Vec<f64> {
        let mut covered = Vec::new();
        self.covered_area_into(cells, &mut covered);
        covered
    }

    /// [`Overlaps::covered_area_per_cell`] into a caller's buffer (`cells`: the grid's cell
    /// count, which the pieces were built on).
    pub fn covered_area_into(&self, cells: usize, covered: &mut Vec<f64>) {
        self.pieces.measure_into(covered);
        covered.resize(cells, 0.0);
    }

    /// Conservative nodal forces [N/m] from a piecewise-constant cell force density
    /// `density` [N/m3] with `components` values per cell: F_k = sum over the pieces of
    /// density(cell) times the integral of node k's shape function over the piece. Their sum
    /// is the integral of the density over the covered cells.
    pub fn nodal_totals(&self, density: &[f64], components: usize) -> Result<Vec<f64>, MapError> {
        self.pieces.nodal_totals(density, components)
    }

    /// The integral of a cell density over the covered cells, sum over cells of
    /// density(cell) times the solid area in the cell [N/m for N/m3].
    pub fn covered_integral(
        &self,
        covered: &[f64],
        density: &[f64],
        components: usize,
    ) -> Result<Vec<f64>, MapError> {
        self.pieces
            .covered_integral("covered areas", covered, density, components)
    }
}

/// An element shape the sweep cuts: a triangle as a [`Polygon`] (D = 2, N = 3 nodes) or a
/// tetrahedron as a [`crate::clip3::Polyhedron`] (D = 3, N = 4).
pub(crate) trait Simplex<const D: usize, const N: usize>: Convex {
    /// Make this shape the element of vertices `v`.
    fn set_element(&mut self, v: [[f64; D]; N]);
    /// The element's signed measure [m2 or m3], `self` holding it (set by `set_element`).
    fn element_measure(&self, v: &[[f64; D]; N]) -> f64;
    /// The element's barycentric coordinates (the linear shape functions) at `p`, for an
    /// element of vertices `v` and measure `measure`; equal shares if it has none.
    fn shape(v: &[[f64; D]; N], measure: f64, p: [f64; D]) -> [f64; N];
    /// A piece's measure and centroid.
    fn measure_and_centroid(&self) -> (f64, [f64; D]);
}

impl Simplex<2, 3> for Polygon {
    fn set_element(&mut self, [a, b, c]: [[f64; 2]; 3]) {
        self.set_triangle(a, b, c);
    }
    fn element_measure(&self, _: &[[f64; 2]; 3]) -> f64 {
        self.area_and_centroid().0
    }
    fn shape([la, lb, lc]: &[[f64; 2]; 3], area: f64, p: [f64; 2]) -> [f64; 3] {
        let twice_area = 2.0 * area;
        if twice_area <= 0.0 {
            return [1.0 / 3.0; 3];
        }
        let cross = |u: [f64; 2], v: [f64; 2], w: [f64; 2]| {
            (v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0])
        };
        let na = cross(p, *lb, *lc) / twice_area;
        let nb = cross(p, *lc, *la) / twice_area;
        [na, nb, 1.0 - na - nb]
    }
    fn measure_and_centroid(&self) -> (f64, [f64; 2]) {
        self.area_and_centroid()
    }
}

/// A mesh of simplices of N nodes in D dimensions.
pub(crate) trait SimplexMesh<const D: usize, const N: usize>: Sync {
    fn element_nodes(&self, t: usize) -> [usize; N];
    /// The vertex positions of element `t` [m].
    fn element(&self, t: usize) -> [[f64; D]; N];
}

impl SimplexMesh<2, 3> for SolidMesh {
    fn element_nodes(&self, t: usize) -> [usize; 3] {
        self.triangle_nodes(t)
    }
    fn element(&self, t: usize) -> [[f64; 2]; 3] {
        self.triangle(t)
    }
}

/// The pieces of elements `first..end`, sequentially, into one chunk's buffers (`hint`:
/// pieces expected per element).
pub(crate) fn fill<const D: usize, const N: usize, P: Simplex<D, N>>(
    chunk: &mut Chunk<N>,
    grid: &schemas::grid::Grid<D>,
    mesh: &impl SimplexMesh<D, N>,
    first: usize,
    end: usize,
    hint: usize,
) -> Result<(), MapError> {
    chunk.reset(end - first, hint);
    let mut sweep = Sweep::<P>::default();
    for t in first..end {
        chunk
            .element_nodes
            .push(mesh.element_nodes(t).map(|k| k as u32));
        clip_element(grid, mesh.element(t), chunk, &mut sweep)?;
        chunk.start.push(chunk.cell.len());
    }
    Ok(())
}

/// floor(x) by an integer conversion: `f64::floor` is a libm call on the x86-64 baseline,
/// and it runs five times per triangle. Exact for |x| < 2^63; larger values saturate, which
/// the callers clamp to the grid anyway.
pub(crate) fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// Cut one element into cell pieces: along axis 0 one slab per cell face, each slab along
/// axis 1 (a column in 2D), and so on down to the cells ([`Sweep`]). Coordinates are
/// relative to the corner of the first cell the element touches, so that the arithmetic is
/// on numbers of the cell's size, not of the domain's.
fn clip_element<const D: usize, const N: usize, P: Simplex<D, N>>(
    grid: &schemas::grid::Grid<D>,
    element: [[f64; D]; N],
    o: &mut Chunk<N>,
    sweep: &mut Sweep<P>,
) -> Result<(), MapError> {
    let mut lo = [0.0; D];
    let mut hi = [0.0; D];
    let mut c_lo = [0.0; D];
    let mut first = [0usize; D];
    let mut last = [0usize; D];
    for a in 0..D {
        lo[a] = element.iter().map(|p| p[a]).fold(f64::INFINITY, f64::min);
        hi[a] = element
            .iter()
            .map(|p| p[a])
            .fold(f64::NEG_INFINITY, f64::max);
        let n = grid.cells[a] as f64;
        // Cell coordinates of the bounding box (may be outside 0..n).
        c_lo[a] = floor((lo[a] - grid.origin[a]) / grid.spacing[a]);
        let c_hi = floor((hi[a] - grid.origin[a]) / grid.spacing[a]);
        first[a] = c_lo[a].clamp(0.0, n - 1.0) as usize;
        last[a] = c_hi.clamp(0.0, n - 1.0) as usize;
    }
    let origin = grid.cell_corner(first);
    let local = element.map(|p| std::array::from_fn(|a| p[a] - origin[a]));
    let shape = sweep.element();
    shape.set_element(local);
    let measure = shape.element_measure(&local);
    o.sums[0].add(measure);
    let inside = (0..D).all(|a| c_lo[a] >= 0.0 && hi[a] <= grid.upper[a]);
    if inside {
        o.sums[1].add(measure);
    }
    if (0..D).any(|a| hi[a] < grid.origin[a] || lo[a] > grid.upper[a]) {
        return Ok(());
    }
    sweep.run(grid, first, last, c_lo, &mut |piece, cell| {
        let (m, centroid) = piece.measure_and_centroid();
        if m == 0.0 {
            return Ok(());
        }
        let n = P::shape(&local, measure, centroid);
        o.cell.push(grid.cell_index(cell) as u32);
        o.measure.push(m);
        o.share.push(n.map(|nk| m * nk));
        if inside {
            o.sums[2].add(m);
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::flume_grid;

    fn mesh(nodes: &[[f64; 2]], tris: &[[u32; 3]]) -> SolidMesh {
        SolidMesh::new(
            1,
            nodes.iter().flatten().copied().collect(),
            tris.iter().flatten().copied().collect(),
        )
        .unwrap()
    }

    #[test]
    fn square_of_two_triangles_covers_its_cells_exactly() {
        // Unit grid of 4 x 4 cells of 0.25 m; the square [0.25, 0.75]^2 in two triangles
        // covers the four central cells fully.
        let grid = flume_grid(0.0, 1.0, 0.0, 1.0, 4, 4).unwrap();
        let m = mesh(
            &[[0.25, 0.25], [0.75, 0.25], [0.75, 0.75], [0.25, 0.75]],
            &[[0, 1, 2], [0, 2, 3]],
        );
        let o = Overlaps::build(&grid, &m).unwrap();
        let covered = o.covered_area_per_cell(grid.cell_count());
        for j in 0..4 {
            for i in 0..4 {
                let expect = if (1..3).contains(&i) && (1..3).contains(&j) {
                    0.0625
                } else {
                    0.0
                };
                // Dyadic numbers: round-off only from the diagonal cut points.
                assert!(
                    (covered[grid.cell_index([i, j])] - expect).abs() < 1e-17,
                    "cell ({i}, {j})"
                );
            }
        }
        assert!((o.solid_area - 0.25).abs() < 1e-16);
    }

    #[test]
    fn triangle_hanging_out_of_the_grid_keeps_only_its_inside_part() {
        // Right triangle with legs 2 m at the corner (-1, -1): the part inside the unit-square
        // grid [0, 1]^2 is the triangle (0,0), (1,0), (0,1) of area 0.5.
        let grid = flume_grid(0.0, 1.0, 0.0, 1.0, 3, 5).unwrap();
        let m = mesh(&[[-1.0, -1.0], [2.0, -1.0], [-1.0, 2.0]], &[[0, 1, 2]]);
        let o = Overlaps::build(&grid, &m).unwrap();
        let inside: f64 = o.covered_area_per_cell(grid.cell_count()).iter().sum();
        assert!((inside - 0.5).abs() < 1e-15, "inside {inside}");
        assert!((o.solid_area - 4.5).abs() < 1e-15);
        assert_eq!(o.inside_area, 0.0);
    }

    #[test]
    fn nodal_shares_are_the_shape_function_integrals() {
        // A triangle of area A inside one cell: each node's share is A / 3 exactly in
        // exact arithmetic (the integral of a P1 shape function).
        let grid = flume_grid(0.0, 1.0, 0.0, 1.0, 1, 1).unwrap();
        let m = mesh(&[[0.1, 0.1], [0.7, 0.2], [0.3, 0.8]], &[[0, 1, 2]]);
        let o = Overlaps::build(&grid, &m).unwrap();
        let f = o.nodal_totals(&[3.0], 1).unwrap();
        let a = o.solid_area;
        for fk in f {
            assert!((fk - a).abs() < 1e-15, "{fk} vs {a}");
        }
    }
}
