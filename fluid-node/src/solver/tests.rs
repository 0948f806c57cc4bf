//! Unit tests of the fluid solver: what it refuses at construction.

use super::*;
use crate::grid::GridParams;
use crate::resistance::Hydrograph;

#[test]
fn a_grid_one_cell_wide_is_refused_by_name() {
    let grid = GridParams {
        x_min: 0.0,
        x_max: 1.0,
        z_min: 0.0,
        z_max: 1.0,
        nx: 1,
        nz: 8,
        y_min: None,
        y_max: None,
        ny: None,
    }
    .to_grid()
    .expect("one column is a grid");
    let e = FluidSolver::new(FluidConfig {
        grid,
        physics: Physics::default(),
        numerics: Numerics::default(),
        boundaries: Boundaries::flume((0.0, 0.3), None),
        obstacles: vec![],
        hydrograph: Hydrograph::new(&[[0.0, 0.0]]).expect("hydrograph"),
    })
    .err()
    .expect("the stencils need two cells");
    assert!(e.to_string().contains("grid: grid needs at least 2"), "{e}");
}
