//! Transfer of fields between the fluid's fixed Cartesian grid and the solid's moving
//! triangle mesh (docs/MODEL.md 3, steps 1, 3 and 4).
//!
//! - [`clip`]: exact clipping of convex polygons by cell edges;
//! - [`overlap`]: cell-triangle overlaps: porosity (solid to fluid) and conservative nodal
//!   forces (fluid to solid);
//! - [`interp`]: consistent (bilinear, trilinear in 3D) interpolation of cell fields at the
//!   nodes, one source for both dimensions;
//! - [`grid`], [`mesh`], [`obstacle`]: the two discretisations and the fixed obstacles;
//! - [`component`]: the [`Mapper`] on the contract (`schemas::Model`), in 2D or 3D;
//! - in 3D: [`tet_mesh`], [`clip3`], [`overlap3`], the siblings of `mesh`, `clip` and
//!   `overlap` for a tetrahedral mesh on a `Grid3` (the cut of an element into its cell
//!   pieces, [`overlap`]'s, and the sweep are one source for both), and [`fixtures3`].

pub mod clip;
pub mod clip3;
pub mod component;
pub mod error;
pub mod fixtures;
pub mod fixtures3;
pub mod grid;
pub mod interp;
pub mod mesh;
pub mod obstacle;
pub mod overlap;
pub mod overlap3;
mod pieces;
pub mod sum;
mod sweep;
pub mod tet_mesh;

pub use component::{Mapper, MapperGrid, MapperParams, DEFAULT_SOLID_POROSITY};
pub use error::MapError;
pub use grid::{flume_grid, flume_grid3, Grid};
pub use interp::{NodeWeights, NodeWeights3};
pub use mesh::SolidMesh;
pub use obstacle::Obstacle;
pub use overlap::Overlaps;
pub use overlap3::Overlaps3;
pub use tet_mesh::TetMesh;
