//! The rockfill of the dam: a viscoplastic PFEM body (docs/MODEL.md section 2) and a rigid
//! rockfill for uncoupled runs, served as the `solid` component.
//!
//! - [`rheology`]: the regularised Bingham law with Mohr-Coulomb yield, and the optional
//!   Barton-Kjaernsli friction angle and mu(I) flow ([`material_laws`]: their case-file keys);
//! - [`mesh`]: constrained Delaunay meshing of the dam polygon, alpha-shape remeshing;
//! - [`fem`]: the monolithic implicit P1-P1 step (Bossak, PSPG, Newton/Picard, sparse LDLT/LU);
//! - [`body`]: nodes and their state, boundary conditions, the PFEM step, B;
//! - [`failure_extent`]: the failure's depth, area and runout beside B;
//! - [`failure_extent3d`]: the same on tetrahedra, with B slice by slice across the flume;
//! - [`component`]: the `solid` component on the contract ([`SolidModel`]);
//! - [`state`]: byte-exact checkpoints;
//! - [`vtk`]: `.vtu` output for ParaView;
//! - [`water_load`]: the total force of the water on the skeleton.

// Element loops index arrays with the indices of the formulas (node i, component a), which
// reads closer to the equations than iterator chains; `!(x > 0.0)` is how NaN is rejected.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod body;
pub mod component;
pub mod failure_extent;
pub mod failure_extent3d;
pub mod fem;
pub mod material_laws;
pub mod mesh;
pub mod mesh3d;
pub mod rheology;
pub mod state;
pub mod vtk;
pub mod water_load;

pub use component::SolidModel;
