//! The fluid's uniform Cartesian grid, one description for every component that reads the
//! shared `grid` parameter: the fluid solves on it, the mapper clips the solid's mesh
//! against its cells, a writer lays fields on it.
//!
//! Convention (docs/VARIABLES.md): axis 0 is x (along the flume), the last axis is z (up);
//! in 3D axis 1 is y (across the flume). Cell `(i, j)` spans
//! `[x_min + i dx, x_min + (i + 1) dx] x [z_min + j dz, z_min + (j + 1) dz]`, and a cell
//! field is indexed `i + nx * j` (axis 0 fastest). Faces normal to axis `a` have `n_a + 1`
//! entries along that axis and are indexed the same way.
//!
//! The dimension is a const parameter (`Grid<2>`, `Grid<3>`), so 2D and 3D code share the
//! indexing rather than copying it.

// Grid code indexes several per-axis arrays with one axis index; iterators would hide that.
#![allow(clippy::needless_range_loop)]

use serde::{Deserialize, Serialize};

/// Most cells a grid may have: beyond what a 2-core machine solves, and below the `u32`
/// cell indices of the mapper's tables.
pub const MAX_CELLS: usize = 50_000_000;

/// A uniform grid in `D` dimensions. Build it with [`Grid::new`] (or from the shared
/// parameter, [`GridParams::to_grid`]): `spacing = (upper - origin) / cells` per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid<const D: usize> {
    /// Lower corner \[m\].
    pub origin: [f64; D],
    /// Upper corner as given \[m\] (`origin + cells * spacing` up to round-off).
    pub upper: [f64; D],
    /// Cell size along each axis \[m\].
    pub spacing: [f64; D],
    /// Number of cells along each axis.
    pub cells: [usize; D],
}

/// The 2D flume grid (x, z).
pub type Grid2 = Grid<2>;
/// The 3D flume grid (x, y, z).
pub type Grid3 = Grid<3>;

/// Why a grid description is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    #[error("grid needs at least {min} cell(s) along each axis, got {cells:?}")]
    TooFewCells { cells: Vec<usize>, min: usize },
    #[error("grid extent must be finite and increasing along each axis, got lower {lower:?} and upper {upper:?} m")]
    BadExtent { lower: Vec<f64>, upper: Vec<f64> },
    #[error("grid of {0} cells is beyond what the components accept (at most 50 million)")]
    TooLarge(usize),
}

impl<const D: usize> Grid<D> {
    /// A checked grid: finite, increasing bounds, at least one cell along each axis, at most
    /// [`MAX_CELLS`] cells.
    pub fn new(origin: [f64; D], upper: [f64; D], cells: [usize; D]) -> Result<Self, GridError> {
        let increasing =
            (0..D).all(|a| origin[a].is_finite() && upper[a].is_finite() && upper[a] > origin[a]);
        if !increasing {
            return Err(GridError::BadExtent {
                lower: origin.to_vec(),
                upper: upper.to_vec(),
            });
        }
        if cells.contains(&0) {
            return Err(GridError::TooFewCells {
                cells: cells.to_vec(),
                min: 1,
            });
        }
        let count = cells.iter().try_fold(1usize, |n, &c| n.checked_mul(c));
        if count.is_none_or(|n| n > MAX_CELLS) {
            return Err(GridError::TooLarge(
                cells.iter().fold(1usize, |n, &c| n.saturating_mul(c)),
            ));
        }
        let mut spacing = [0.0; D];
        for a in 0..D {
            spacing[a] = (upper[a] - origin[a]) / cells[a] as f64;
        }
        Ok(Grid {
            origin,
            upper,
            spacing,
            cells,
        })
    }

    /// Refuse a grid with fewer than `min` cells along any axis (a solver's stencil may
    /// need two).
    pub fn require_cells(&self, min: usize) -> Result<(), GridError> {
        if self.cells.iter().any(|&c| c < min) {
            return Err(GridError::TooFewCells {
                cells: self.cells.to_vec(),
                min,
            });
        }
        Ok(())
    }

    /// Total number of cells.
    pub fn cell_count(&self) -> usize {
        self.cells.iter().product()
    }

    /// Linear index of a cell (axis 0 fastest).
    #[inline]
    pub fn cell_index(&self, idx: [usize; D]) -> usize {
        let mut k = 0;
        let mut stride = 1;
        for a in 0..D {
            k += idx[a] * stride;
            stride *= self.cells[a];
        }
        k
    }

    /// Multi-index of a cell from its linear index.
    pub fn cell_multi_index(&self, mut k: usize) -> [usize; D] {
        let mut idx = [0; D];
        for a in 0..D {
            idx[a] = k % self.cells[a];
            k /= self.cells[a];
        }
        idx
    }

    /// Shape of the array of faces normal to `axis`: one more entry along that axis.
    pub fn face_shape(&self, axis: usize) -> [usize; D] {
        let mut s = self.cells;
        s[axis] += 1;
        s
    }

    /// Number of faces normal to `axis`.
    pub fn face_count(&self, axis: usize) -> usize {
        self.face_shape(axis).iter().product()
    }

    /// Linear index of the face normal to `axis` at multi-index `idx` (the face at the lower
    /// side of cell `idx` along `axis`; `idx[axis]` may equal `cells[axis]`).
    #[inline]
    pub fn face_index(&self, axis: usize, idx: [usize; D]) -> usize {
        let shape = self.face_shape(axis);
        let mut k = 0;
        let mut stride = 1;
        for a in 0..D {
            k += idx[a] * stride;
            stride *= shape[a];
        }
        k
    }

    /// Centre of a cell \[m\].
    pub fn cell_centre(&self, idx: [usize; D]) -> [f64; D] {
        let mut c = [0.0; D];
        for a in 0..D {
            c[a] = self.origin[a] + (idx[a] as f64 + 0.5) * self.spacing[a];
        }
        c
    }

    /// Lower corner of a cell \[m\].
    pub fn cell_corner(&self, idx: [usize; D]) -> [f64; D] {
        let mut c = [0.0; D];
        for a in 0..D {
            c[a] = self.origin[a] + idx[a] as f64 * self.spacing[a];
        }
        c
    }

    /// Volume of one cell [m^D] (area per metre of width in 2D).
    pub fn cell_volume(&self) -> f64 {
        self.spacing.iter().product()
    }

    /// Area of a face normal to `axis` [m^(D-1)].
    pub fn face_area(&self, axis: usize) -> f64 {
        self.cell_volume() / self.spacing[axis]
    }

    /// The cell containing a point, if it is inside the grid.
    pub fn cell_containing(&self, x: [f64; D]) -> Option<[usize; D]> {
        let mut idx = [0; D];
        for a in 0..D {
            let s = (x[a] - self.origin[a]) / self.spacing[a];
            // NaN fails the range test too.
            if !(0.0..self.cells[a] as f64).contains(&s) {
                return None;
            }
            idx[a] = s as usize;
        }
        Some(idx)
    }
}

/// The shared `grid` parameter piece of a 2D case (docs/VARIABLES.md) \[m\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridParams {
    pub x_min: f64,
    pub x_max: f64,
    pub z_min: f64,
    pub z_max: f64,
    pub nx: usize,
    pub nz: usize,
}

impl From<&Grid2> for GridParams {
    /// The parameters that describe `grid` (a component's `grid` parameter).
    fn from(grid: &Grid2) -> Self {
        GridParams {
            x_min: grid.origin[0],
            x_max: grid.upper[0],
            z_min: grid.origin[1],
            z_max: grid.upper[1],
            nx: grid.cells[0],
            nz: grid.cells[1],
        }
    }
}

impl GridParams {
    /// The 2D grid these parameters describe.
    pub fn to_grid(&self) -> Result<Grid2, GridError> {
        Grid::new(
            [self.x_min, self.z_min],
            [self.x_max, self.z_max],
            [self.nx, self.nz],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(x: [f64; 2], z: [f64; 2], nx: usize, nz: usize) -> GridParams {
        GridParams {
            x_min: x[0],
            x_max: x[1],
            z_min: z[0],
            z_max: z[1],
            nx,
            nz,
        }
    }

    #[test]
    fn indexing_follows_the_shared_convention() {
        let g = params([-1.0, 5.5], [0.0, 1.6], 13, 4)
            .to_grid()
            .expect("valid grid");
        assert_eq!(g.cell_index([3, 2]), 3 + 13 * 2);
        assert_eq!(g.cell_multi_index(3 + 13 * 2), [3, 2]);
        assert_eq!(g.face_count(0), 14 * 4);
        assert_eq!(g.face_count(1), 13 * 5);
        assert_eq!(g.face_index(0, [13, 3]), 13 + 14 * 3);
        assert_eq!(g.face_index(1, [12, 4]), 12 + 13 * 4);
        let c = g.cell_centre([0, 0]);
        assert!((c[0] - (-1.0 + 0.25)).abs() < 1e-12 && (c[1] - 0.2).abs() < 1e-12);
        assert_eq!(g.cell_corner([2, 1]), [-1.0 + 2.0 * 0.5, 0.4]);
        assert_eq!(g.cell_containing([-0.9, 0.1]), Some([0, 0]));
        assert_eq!(g.cell_containing([5.6, 0.1]), None);
        assert_eq!(g.cell_containing([f64::NAN, 0.1]), None);
        assert_eq!(g.upper, [5.5, 1.6]);
    }

    #[test]
    fn a_3d_grid_indexes_x_fastest_then_y_then_z() {
        let g = Grid::new([0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [2, 4, 6]).expect("valid");
        assert_eq!(g.cell_index([1, 2, 3]), 1 + 2 * 2 + 2 * 4 * 3);
        assert_eq!(g.cell_multi_index(1 + 2 * 2 + 2 * 4 * 3), [1, 2, 3]);
        assert_eq!(g.face_count(1), 2 * 5 * 6);
        assert_eq!(g.face_index(2, [1, 3, 6]), 1 + 2 * 3 + 2 * 4 * 6);
        assert_eq!(g.cell_volume(), 0.5 * 0.5 * 0.5);
        assert_eq!(g.face_area(0), 0.25);
    }

    #[test]
    fn bad_grids_are_refused_naming_the_problem() {
        let flat = params([0.0, 0.0], [0.0, 1.0], 4, 4).to_grid();
        assert!(matches!(flat, Err(GridError::BadExtent { .. })));
        let nan = params([0.0, f64::NAN], [0.0, 1.0], 4, 4).to_grid();
        assert!(matches!(nan, Err(GridError::BadExtent { .. })));
        let none = params([0.0, 1.0], [0.0, 1.0], 0, 4).to_grid();
        assert!(matches!(none, Err(GridError::TooFewCells { min: 1, .. })));
        let huge = params([0.0, 1.0], [0.0, 1.0], 100_000, 100_000).to_grid();
        assert_eq!(huge, Err(GridError::TooLarge(10_000_000_000)));
        let overflow = params([0.0, 1.0], [0.0, 1.0], usize::MAX, 2).to_grid();
        assert_eq!(overflow, Err(GridError::TooLarge(usize::MAX)));
        let one = params([0.0, 1.0], [0.0, 1.0], 1, 4)
            .to_grid()
            .expect("one cell is a grid");
        let e = one
            .require_cells(2)
            .expect_err("a solver needing two")
            .to_string();
        assert!(e.contains("at least 2") && e.contains("[1, 4]"), "{e}");
    }
}
