//! Transfer of fields between the fluid's fixed Cartesian grid and the solid's moving
//! triangle mesh (docs/MODEL.md 3, steps 1, 3 and 4).
//!
//! - [`clip`]: exact clipping of convex polygons by cell edges;
//! - [`overlap`]: cell-triangle overlaps: porosity (solid to fluid) and conservative nodal
//!   forces (fluid to solid);
//! - [`interp`]: consistent (bilinear) interpolation of cell fields at the nodes;
//! - [`grid`], [`mesh`], [`obstacle`]: the two discretisations and the fixed obstacles;
//! - [`component`]: the [`Mapper`] on the contract (`schemas::Model`).

pub mod clip;
pub mod component;
pub mod error;
pub mod fixtures;
pub mod grid;
pub mod interp;
pub mod mesh;
pub mod obstacle;
pub mod overlap;
pub mod sum;

pub use component::{Mapper, MapperParams, DEFAULT_SOLID_POROSITY};
pub use error::MapError;
pub use grid::{flume_grid, Grid};
pub use interp::NodeWeights;
pub use mesh::SolidMesh;
pub use obstacle::Obstacle;
pub use overlap::Overlaps;
