//! The uniform Cartesian grid: the one description of `schemas::grid`, shared with the
//! mapper, written for any dimension `D` so that a 3D solver is an instantiation of the same
//! indexing, not a rewrite. The solver uses it for `D = 2` and `D = 3`.
//!
//! Convention (docs/VARIABLES.md): cell `(i, j)` spans
//! `[x_min + i dx, x_min + (i + 1) dx] x [z_min + j dz, z_min + (j + 1) dz]`, and the
//! cell-field index is `i + nx * j` (x fastest, bottom row first). Faces normal to axis `a`
//! have `n_a + 1` entries along that axis and are indexed the same way (x fastest).

pub use schemas::grid::{Grid, Grid2, Grid3, GridError, GridParams};

/// Fewest cells along each axis the solver's stencils need (a cell and its neighbour).
pub const MIN_CELLS: usize = 2;
