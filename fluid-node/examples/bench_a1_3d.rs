//! Speed of the 3D fluid (`FluidSolver<3>`) on Case A1 extruded across the flume: cells,
//! seconds per sub-step and the split of the time, from still water at 0.6 m upstream of
//! the dam (the filling, so the free surface and the pressure pattern move).
//!
//!     cargo run --release -p fluid-node --no-default-features --example bench_a1_3d -- [dx] [substeps] [width]
//!
//! dx [m] (default 0.04), sub-steps to time (default 20), width across y [m] (default the
//! flume's 2.46 m). `PRESSURE_SOLVER=cholesky` to try the Cholesky (it fills in badly in 3D).

use fluid_node::grid::{Grid, GridParams};
use fluid_node::raster::porosity_from_polygon;
use fluid_node::resistance::Hydrograph;
use fluid_node::solver::{Boundaries, FluidConfig, FluidSolver, Numerics, Physics};
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |k: usize, d: f64| args.get(k).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (dx, substeps, width) = (arg(1, 0.04), arg(2, 20.0) as u64, arg(3, 2.46));
    let (x_min, x_max, z_max) = (-1.0, 5.5, 1.6);
    let nx = ((x_max - x_min) / dx).round() as usize;
    let ny = ((width / dx).round() as usize).max(2);
    let nz = (z_max / dx).round() as usize;
    let grid = Grid::new([x_min, 0.0, 0.0], [x_max, width, z_max], [nx, ny, nz])?;
    let mut numerics = Numerics::default_for::<3>();
    if let Ok(method) = std::env::var("PRESSURE_SOLVER") {
        numerics.pressure_solver = serde_json::from_value(serde_json::Value::String(method))?;
    }
    let mut s = FluidSolver::new(FluidConfig {
        grid,
        physics: Physics::default(),
        numerics,
        boundaries: Boundaries::flume((0.0, 0.30), None),
        obstacles: vec![],
        hydrograph: Hydrograph::new(&[[0.0, 0.02546]]).map_err(anyhow::Error::msg)?,
    })?;
    // The A dam (docs/CASES.md) rasterised on the section and extruded across the width.
    let section = GridParams {
        x_min,
        x_max,
        z_min: 0.0,
        z_max,
        nx,
        nz,
        y_min: None,
        y_max: None,
        ny: None,
    }
    .to_grid()?;
    let n2 = porosity_from_polygon(&section, &fluid_node::cases::CASE_A_DAM, 0.41, 8);
    let n3: Vec<f64> = (0..grid.cell_count())
        .map(|k| {
            let [i, _, l] = grid.cell_multi_index(k);
            n2[i + nx * l]
        })
        .collect();
    s.set_porosity(&n3)?;
    s.fill_still_water(0.6, 0.0);
    let cells = grid.cell_count();
    let start = Instant::now();
    let mut t = 0.0;
    for _ in 0..substeps {
        let h = s.stable_substep();
        s.substep(t, h)?;
        t += h;
    }
    let wall = start.elapsed().as_secs_f64();
    let [tp, ts, te, tv] = s.timing;
    let wet = s.fraction.iter().filter(|&&f| f >= 0.5).count();
    println!(
        "A1 3D dx = {dx} m: {nx} x {ny} x {nz} = {cells} cells ({wet} wet), threads {}, {:?}: {substeps} sub-steps ({t:.3} s simulated) in {wall:.2} s: {:.3} s per sub-step, {:.3e} cell-updates/s",
        rayon::current_num_threads(),
        numerics.pressure_solver,
        wall / substeps as f64,
        cells as f64 * substeps as f64 / wall
    );
    println!(
        "  time split: predictor {:.0}%, pressure {:.0}%, extrapolation {:.0}%, VOF {:.0}%; {:.1} CG iterations per sub-step; band visited {:.0}% of the cell-updates; balance closure {:+.2e}",
        100.0 * tp / wall,
        100.0 * ts / wall,
        100.0 * te / wall,
        100.0 * tv / wall,
        s.pressure_iterations() as f64 / substeps as f64,
        100.0 * s.active_cell_updates as f64 / (cells as f64 * substeps as f64),
        s.balance_error()
    );
    Ok(())
}
