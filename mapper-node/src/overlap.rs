//! Cell-triangle overlaps: every piece of every triangle inside every grid cell, by exact
//! clipping. They give the porosity (solid to fluid) and the conservative nodal forces
//! (fluid to solid); both depend only on the mesh, so they are built once per mesh.

use crate::clip::Polygon;
use crate::error::MapError;
use crate::grid::Grid;
use crate::mesh::SolidMesh;
use crate::pieces::{Chunk, Pieces};
use crate::sweep::Sweep;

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
            |chunk, first, end| fill(chunk, grid, mesh, first, end),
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

/// The pieces of triangles `first..end`, sequentially, into one chunk's buffers.
fn fill(
    chunk: &mut Chunk<3>,
    grid: &Grid,
    mesh: &SolidMesh,
    first: usize,
    end: usize,
) -> Result<(), MapError> {
    // A triangle of about a cell in size cuts four to six cells.
    chunk.reset(end - first, 6);
    let mut sweep = Sweep::default();
    for t in first..end {
        let [a, b, c] = mesh.triangle_nodes(t);
        chunk.element_nodes.push([a as u32, b as u32, c as u32]);
        clip_triangle(grid, mesh.triangle(t), chunk, &mut sweep)?;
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

/// Cut one triangle into cell pieces: split off one column at a time by the vertical cell
/// edges, then each column into cells by the horizontal edges. Coordinates are relative to
/// the corner of the first cell the triangle touches, so that the arithmetic is on numbers
/// of the cell's size, not of the domain's.
fn clip_triangle(
    grid: &Grid,
    tri: [[f64; 2]; 3],
    o: &mut Chunk<3>,
    sweep: &mut Sweep<Polygon>,
) -> Result<(), MapError> {
    let poly = sweep.element();
    let (dx, dz) = (grid.spacing[0], grid.spacing[1]);
    let x_lo = tri[0][0].min(tri[1][0]).min(tri[2][0]);
    let x_hi = tri[0][0].max(tri[1][0]).max(tri[2][0]);
    let z_lo = tri[0][1].min(tri[1][1]).min(tri[2][1]);
    let z_hi = tri[0][1].max(tri[1][1]).max(tri[2][1]);
    let (nx, nz) = (grid.cells[0] as f64, grid.cells[1] as f64);
    // Cell coordinates of the bounding box (may be outside 0..n).
    let (ci_lo, ci_hi) = (
        floor((x_lo - grid.origin[0]) / dx),
        floor((x_hi - grid.origin[0]) / dx),
    );
    let (cj_lo, cj_hi) = (
        floor((z_lo - grid.origin[1]) / dz),
        floor((z_hi - grid.origin[1]) / dz),
    );

    let i0 = ci_lo.clamp(0.0, nx - 1.0) as usize;
    let i1 = ci_hi.clamp(0.0, nx - 1.0) as usize;
    let j0 = cj_lo.clamp(0.0, nz - 1.0) as usize;
    let j1 = cj_hi.clamp(0.0, nz - 1.0) as usize;
    let origin = grid.cell_corner([i0, j0]);
    let local = |p: [f64; 2]| [p[0] - origin[0], p[1] - origin[1]];
    let (la, lb, lc) = (local(tri[0]), local(tri[1]), local(tri[2]));
    poly.set_triangle(la, lb, lc);
    let (tri_area, _) = poly.area_and_centroid();
    o.sums[0].add(tri_area);

    let inside_x = ci_lo >= 0.0 && x_hi <= grid.upper[0];
    let inside_z = cj_lo >= 0.0 && z_hi <= grid.upper[1];
    let inside = inside_x && inside_z;
    if inside {
        o.sums[1].add(tri_area);
    }
    if x_hi < grid.origin[0]
        || x_lo > grid.upper[0]
        || z_hi < grid.origin[1]
        || z_lo > grid.upper[1]
    {
        return Ok(());
    }

    // Barycentric coordinates of a point of the triangle, for the nodal shares.
    let twice_area = 2.0 * tri_area;
    let shape = |p: [f64; 2]| -> [f64; 3] {
        if twice_area <= 0.0 {
            return [1.0 / 3.0; 3];
        }
        let cross = |u: [f64; 2], v: [f64; 2], w: [f64; 2]| {
            (v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0])
        };
        let na = cross(p, lb, lc) / twice_area;
        let nb = cross(p, lc, la) / twice_area;
        [na, nb, 1.0 - na - nb]
    };

    sweep.run(
        grid,
        [i0, j0],
        [i1, j1],
        [ci_lo, cj_lo],
        &mut |piece, [i, j]| {
            let (a, centroid) = piece.area_and_centroid();
            if a == 0.0 {
                return Ok(());
            }
            let n = shape(centroid);
            o.cell.push(grid.cell_index([i, j]) as u32);
            o.measure.push(a);
            o.share.push([a * n[0], a * n[1], a * n[2]]);
            if inside {
                o.sums[2].add(a);
            }
            Ok(())
        },
    )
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
