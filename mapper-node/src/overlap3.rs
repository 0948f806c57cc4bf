//! Cell-tetrahedron overlaps: every piece of every tetrahedron inside every grid cell, by
//! exact clipping, through the cut of [`crate::overlap`] (one source for both dimensions)
//! with the tetrahedron's shape and mesh. They give the porosity (solid to fluid) and the
//! conservative nodal forces (fluid to solid); both depend only on the mesh, so they are
//! built once per mesh.

use crate::clip3::Polyhedron;
use crate::error::MapError;
use crate::overlap::{fill, Simplex, SimplexMesh};
use crate::pieces::Pieces;
use crate::sum::Sum;
use crate::tet_mesh::{six_volume, TetMesh};
use schemas::grid::Grid3;

/// The pieces of the tetrahedral mesh on the grid, grouped by tetrahedron in mesh order.
#[derive(Debug, Clone, Default)]
pub struct Overlaps3 {
    pieces: Pieces<4>,
    /// Total volume of the tetrahedra \[m3\].
    pub solid_volume: f64,
    /// Volume of the tetrahedra that lie entirely inside the grid \[m3\], and the sum of their
    /// pieces: equal to round-off when the clipping is right.
    pub inside_volume: f64,
    pub inside_piece_volume: f64,
}

/// Tetrahedra per parallel task: fixed, not derived from the thread count, so that the sums
/// combine in the same order on any machine (same bytes).
const CHUNK: usize = 512;

impl Overlaps3 {
    /// Clip every tetrahedron against the cells of its bounding box, chunks in parallel,
    /// kept in mesh order (deterministic).
    pub fn build(grid: &Grid3, mesh: &TetMesh) -> Result<Self, MapError> {
        let mut o = Overlaps3::default();
        o.rebuild(grid, mesh)?;
        Ok(o)
    }

    /// [`Overlaps3::build`] into the buffers of a previous build.
    pub fn rebuild(&mut self, grid: &Grid3, mesh: &TetMesh) -> Result<(), MapError> {
        let [solid, inside, inside_pieces] = self.pieces.rebuild(
            mesh.tet_count(),
            mesh.node_count(),
            grid.cell_count(),
            CHUNK,
            // A tetrahedron of about a cell in size cuts some ten cells.
            |chunk, first, end| fill::<3, 4, Polyhedron>(chunk, grid, mesh, first, end, 10),
        )?;
        self.solid_volume = solid;
        self.inside_volume = inside;
        self.inside_piece_volume = inside_pieces;
        Ok(())
    }

    pub fn pieces(&self) -> usize {
        self.pieces.count()
    }

    /// Solid volume in each cell \[m3\] (the raw sum of pieces).
    pub fn covered_volume_per_cell(&self) -> Vec<f64> {
        let mut covered = Vec::new();
        self.covered_volume_into(&mut covered);
        covered
    }

    /// [`Overlaps3::covered_volume_per_cell`] into a caller's buffer; sequential in mesh
    /// order, so the same bytes on every run.
    pub fn covered_volume_into(&self, covered: &mut Vec<f64>) {
        self.pieces.measure_into(covered);
    }

    /// Conservative nodal forces \[N\] from a piecewise-constant cell force density
    /// \[N/m3\] with `components` values per cell: F_k = sum over the pieces of density(cell)
    /// times the integral of node k's shape function over the piece (the Galerkin load of
    /// the 2D mapper). Their sum is the integral of the density over the solid.
    pub fn nodal_totals(&self, density: &[f64], components: usize) -> Result<Vec<f64>, MapError> {
        self.pieces.nodal_totals(density, components)
    }

    /// The integral of a cell density over the solid, sum over cells of density(cell) times
    /// the solid volume in the cell \[N for N/m3\], compensated.
    pub fn covered_integral(
        &self,
        covered: &[f64],
        density: &[f64],
        components: usize,
    ) -> Result<Vec<f64>, MapError> {
        self.pieces
            .covered_integral("covered volumes", covered, density, components)
    }
}

/// The porosity of each cell from the solid volume in it, `n = 1 - f (1 - n_r)` with the
/// covered fraction `f` clamped to [0, 1] (docs/MODEL.md 1, as the 2D mapper), and the
/// clamped covered volume and the volume clamped away \[m3\] (round-off for a valid mesh).
pub fn porosity_from_covered(
    covered: &[f64],
    cell_volume: f64,
    solid_porosity: f64,
) -> (Vec<f64>, f64, f64) {
    let solid_fraction = 1.0 - solid_porosity;
    let mut covered_total = Sum::default();
    let mut clamped = Sum::default();
    let porosity = covered
        .iter()
        .map(|&v| {
            let f = v / cell_volume;
            let fc = f.clamp(0.0, 1.0);
            if fc != 0.0 {
                covered_total.add(fc * cell_volume);
            }
            if f != fc {
                clamped.add((f - fc).abs() * cell_volume);
            }
            1.0 - fc * solid_fraction
        })
        .collect();
    (porosity, covered_total.value(), clamped.value())
}

impl Simplex<3, 4> for Polyhedron {
    fn set_element(&mut self, [a, b, c, d]: [[f64; 3]; 4]) {
        self.set_tetrahedron(a, b, c, d);
    }
    fn element_measure(&self, [a, b, c, d]: &[[f64; 3]; 4]) -> f64 {
        six_volume(*a, *b, *c, *d) / 6.0
    }
    fn shape([la, lb, lc, ld]: &[[f64; 3]; 4], _: f64, p: [f64; 3]) -> [f64; 4] {
        let six = six_volume(*la, *lb, *lc, *ld);
        if six <= 0.0 {
            return [0.25; 4];
        }
        let na = six_volume(p, *lb, *lc, *ld) / six;
        let nb = six_volume(*la, p, *lc, *ld) / six;
        let nc = six_volume(*la, *lb, p, *ld) / six;
        [na, nb, nc, 1.0 - na - nb - nc]
    }
    fn measure_and_centroid(&self) -> (f64, [f64; 3]) {
        self.volume_and_centroid()
    }
}

impl SimplexMesh<3, 4> for TetMesh {
    fn element_nodes(&self, t: usize) -> [usize; 4] {
        self.tet_nodes(t)
    }
    fn element(&self, t: usize) -> [[f64; 3]; 4] {
        self.tet(t)
    }
}
