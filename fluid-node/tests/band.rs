//! The active band against the sweep over the whole grid, sub-step by sub-step, in 2D and
//! 3D: every face velocity, volume fraction, pressure (the air cells' included), the water
//! balance and the pressure pattern must be the same bits (tolerance: none; the band only
//! leaves out cells whose values the whole sweep leaves at rest, dry and at zero).

use fluid_node::grid::Grid;
use fluid_node::resistance::{Hydrograph, ResistanceLaw};
use fluid_node::solver::{
    Boundaries, FluidConfig, FluidSolver, Numerics, Physics, Rect, SideCondition, WallKind,
};

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Run the same configuration with the band and over the whole grid for `substeps`
/// sub-steps, comparing everything after each; the band must have left out some cells.
fn same_bits<const D: usize>(
    make: impl Fn() -> FluidSolver<D>,
    substeps: usize,
    at_least_skipped: f64,
) {
    let mut band = make();
    let mut full = make();
    full.set_full_sweep(true);
    let mut t = 0.0;
    for step in 0..substeps {
        let h = band.stable_substep();
        assert_eq!(
            h.to_bits(),
            full.stable_substep().to_bits(),
            "sub-step {step}: h"
        );
        band.substep(t, h).expect("band sub-step");
        full.substep(t, h).expect("full sub-step");
        t += h;
        for a in 0..D {
            assert!(
                bits(&band.u[a]) == bits(&full.u[a]),
                "sub-step {step}: velocity along axis {a} differs"
            );
        }
        assert!(
            bits(&band.fraction) == bits(&full.fraction),
            "sub-step {step}: f"
        );
        assert!(
            bits(&band.pressure) == bits(&full.pressure),
            "sub-step {step}: pressure"
        );
        assert_eq!(band.balance, full.balance, "sub-step {step}: balance");
        assert_eq!(band.pattern_mask(), full.pattern_mask(), "sub-step {step}");
    }
    let cells = band.fraction.len() as f64 * substeps as f64;
    let visited = band.active_cell_updates as f64 / cells;
    assert!(
        visited < 1.0 - at_least_skipped,
        "the band visited {:.0} % of the cell-updates",
        100.0 * visited
    );
    assert_eq!(full.active_cell_updates as f64, cells);
    let moved = band
        .fraction
        .iter()
        .filter(|&&f| f > 0.0 && f < 1.0)
        .count();
    assert!(moved > 0, "no free surface: a vacuous test");
}

/// The damBreak box (interFoam's tutorial) in `D` dimensions: a water column falling onto
/// an obstacle, splashing (drops leave the water and fall back), open top.
fn dambreak<const D: usize>(n: usize, ny: usize) -> FluidSolver<D> {
    let side = 0.584;
    let mut cells = [n; D];
    let mut upper = [side; D];
    let origin = [0.0; D];
    if D == 3 {
        cells[1] = ny;
        upper[1] = 0.1;
    }
    let grid = Grid::new(origin, upper, cells).expect("grid");
    let wall = SideCondition::Wall(WallKind::NoSlip);
    let mut s = FluidSolver::new(FluidConfig {
        grid,
        physics: Physics {
            resistance: ResistanceLaw::None,
            flume_width: 0.1,
            ..Physics::default()
        },
        numerics: Numerics::default_for::<D>(),
        boundaries: Boundaries {
            left: wall,
            right: wall,
            bottom: wall,
            top: SideCondition::Outflow,
            front: SideCondition::Wall(WallKind::Slip),
            back: SideCondition::Wall(WallKind::Slip),
            inlet: None,
            left_outflow_above: None,
        },
        obstacles: vec![Rect {
            x_min: 0.292,
            x_max: 0.316,
            z_min: 0.0,
            z_max: 0.048,
        }],
        hydrograph: Hydrograph::new(&[[0.0, 0.0]]).expect("hydrograph"),
    })
    .expect("solver");
    s.fill_still_water(0.292, 0.1461);
    s
}

/// A flume fed through the inlet (z 0..0.3 m) over still water at 0.2 m, a porous block
/// (n = 0.4, Ergun) across it, outflow downstream.
fn flume<const D: usize>(nx: usize, ny: usize, nz: usize) -> FluidSolver<D> {
    let mut cells = [nx; D];
    cells[D - 1] = nz;
    let mut upper = [3.0; D];
    upper[D - 1] = 1.0;
    if D == 3 {
        cells[1] = ny;
        upper[1] = 0.5;
    }
    let grid = Grid::new([0.0; D], upper, cells).expect("grid");
    let mut boundaries = Boundaries::flume((0.0, 0.3), None);
    boundaries.right = SideCondition::Outflow;
    let mut s = FluidSolver::new(FluidConfig {
        grid,
        physics: Physics {
            flume_width: 0.5,
            ..Physics::default()
        },
        numerics: Numerics::default_for::<D>(),
        boundaries,
        obstacles: vec![],
        hydrograph: Hydrograph::new(&[[0.0, 0.02], [1.0, 0.08]]).expect("hydrograph"),
    })
    .expect("solver");
    let n: Vec<f64> = (0..s.fraction.len())
        .map(|k| {
            let c = grid.cell_centre(grid.cell_multi_index(k));
            if (1.2..1.8).contains(&c[0]) && c[D - 1] < 0.5 {
                0.4
            } else {
                1.0
            }
        })
        .collect();
    s.set_porosity(&n).expect("porosity");
    s.fill_still_water(0.2, 1.0);
    s
}

#[test]
fn the_band_gives_the_bits_of_the_whole_sweep_in_2d() {
    // 300 sub-steps: the column falls, hits the obstacle and splashes.
    same_bits(|| dambreak::<2>(48, 0), 300, 0.2);
    same_bits(|| flume::<2>(60, 0, 20), 300, 0.2);
}

#[test]
fn the_band_gives_the_bits_of_the_whole_sweep_in_3d() {
    same_bits(|| dambreak::<3>(24, 4), 120, 0.2);
    same_bits(|| flume::<3>(30, 5, 10), 120, 0.2);
}
