//! The uniform Cartesian grid, written for any dimension `D` so that the 3D solver is an
//! instantiation of the same indexing, not a rewrite. Only `D = 2` is used today.
//!
//! Convention (docs/VARIABLES.md): cell `(i, j)` spans
//! `[x_min + i dx, x_min + (i + 1) dx] x [z_min + j dz, z_min + (j + 1) dz]`, and the
//! cell-field index is `i + nx * j` (x fastest, bottom row first). Faces normal to axis `a`
//! have `n_a + 1` entries along that axis and are indexed the same way (x fastest).

use serde::{Deserialize, Serialize};

/// A uniform grid in `D` dimensions (axis 0 = x, axis D-1 = z, up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid<const D: usize> {
    /// Lower corner [m].
    pub origin: [f64; D],
    /// Cell size along each axis [m].
    pub spacing: [f64; D],
    /// Number of cells along each axis.
    pub cells: [usize; D],
}

/// The 2D flume grid.
pub type Grid2 = Grid<2>;

/// The shared `grid` parameter piece (docs/VARIABLES.md) [m].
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

impl<const D: usize> Grid<D> {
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

    /// Centre of a cell [m].
    pub fn cell_centre(&self, idx: [usize; D]) -> [f64; D] {
        let mut c = [0.0; D];
        for a in 0..D {
            c[a] = self.origin[a] + (idx[a] as f64 + 0.5) * self.spacing[a];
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

    /// Upper corner [m].
    pub fn upper(&self) -> [f64; D] {
        let mut u = [0.0; D];
        for a in 0..D {
            u[a] = self.origin[a] + self.cells[a] as f64 * self.spacing[a];
        }
        u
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

/// Why a grid description is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    #[error("grid needs nx >= 2 and nz >= 2, got nx = {nx}, nz = {nz}")]
    TooFewCells { nx: usize, nz: usize },
    #[error("grid extent must be finite with x_max > x_min and z_max > z_min, got x [{x_min}, {x_max}], z [{z_min}, {z_max}]")]
    BadExtent {
        x_min: f64,
        x_max: f64,
        z_min: f64,
        z_max: f64,
    },
    #[error("grid of {0} cells is beyond what this solver accepts (at most 50 million)")]
    TooLarge(usize),
}

impl GridParams {
    /// The 2D grid these parameters describe.
    pub fn to_grid(&self) -> Result<Grid2, GridError> {
        let GridParams {
            x_min,
            x_max,
            z_min,
            z_max,
            nx,
            nz,
        } = *self;
        if nx < 2 || nz < 2 {
            return Err(GridError::TooFewCells { nx, nz });
        }
        let finite = [x_min, x_max, z_min, z_max].iter().all(|v| v.is_finite());
        if !finite || x_max <= x_min || z_max <= z_min {
            return Err(GridError::BadExtent {
                x_min,
                x_max,
                z_min,
                z_max,
            });
        }
        let n = nx.saturating_mul(nz);
        if n > 50_000_000 {
            return Err(GridError::TooLarge(n));
        }
        Ok(Grid {
            origin: [x_min, z_min],
            spacing: [(x_max - x_min) / nx as f64, (z_max - z_min) / nz as f64],
            cells: [nx, nz],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indexing_follows_the_shared_convention() {
        let g = GridParams {
            x_min: -1.0,
            x_max: 5.5,
            z_min: 0.0,
            z_max: 1.6,
            nx: 13,
            nz: 4,
        }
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
        assert_eq!(g.cell_containing([-0.9, 0.1]), Some([0, 0]));
        assert_eq!(g.cell_containing([5.6, 0.1]), None);
    }

    #[test]
    fn bad_grids_are_refused() {
        let bad = GridParams {
            x_min: 0.0,
            x_max: 0.0,
            z_min: 0.0,
            z_max: 1.0,
            nx: 4,
            nz: 4,
        };
        assert!(matches!(bad.to_grid(), Err(GridError::BadExtent { .. })));
        let few = GridParams {
            x_min: 0.0,
            x_max: 1.0,
            z_min: 0.0,
            z_max: 1.0,
            nx: 1,
            nz: 4,
        };
        assert!(matches!(few.to_grid(), Err(GridError::TooFewCells { .. })));
    }
}
