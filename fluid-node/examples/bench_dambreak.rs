//! OpenFOAM's 2D `damBreak` tutorial (multiphase/interFoam/laminar/damBreak/damBreak) run
//! by this solver, to compare the speed per cell-step and per simulated second with
//! interFoam side by side (`bench/interfoam_compare.sh`).
//!
//!     cargo run --release -p fluid-node --no-default-features --example bench_dambreak -- [refine] [end_time]
//!     RAYON_NUM_THREADS=1 FAER_SEQ=1 ...   # one core
//!
//! The tutorial's geometry: a 0.584 m square box, a water column 0.1461 m wide and 0.292 m
//! high against the left wall, an obstacle 0.024 m x 0.048 m on the bottom from x = 0.292 m,
//! walls (no-slip) left, right and bottom, the top open to the atmosphere (here: zero
//! pressure, water may leave, air may enter), water with nu = 1e-6 m2/s, g = 9.81 m/s2,
//! 1 s simulated. interFoam's mesh is graded around the obstacle (2,268 cells at
//! `refine = 1`, 4 and 16 times as many at 2 and 4); this solver's grid is uniform, 48 x 48
//! cells times `refine` in each direction (2,304 / 9,216 / 36,864 cells, within 1.6% of
//! interFoam's). The obstacle is the cells whose centre lies in it: 0.0243 m x 0.0487 m at
//! every `refine` (the grid line x = 0.292 m exists for even cell counts). What this solver
//! leaves out: the air phase (zero pressure instead) and surface tension (sigma = 0.07 N/m
//! in the tutorial); its obstacle faces are slip walls.
//!
//! Prints the cells, the steps (of 0.05 s, the tutorial's write interval) and the
//! sub-steps, the wall time of the time loop, cell-updates per second (cells x sub-steps /
//! wall time, pressure solve included; all cells count, as for interFoam, although the rows
//! above the highest water plus a margin are skipped and their share is printed), and a
//! final `RESULT` line for the script.

use fluid_node::grid::GridParams;
use fluid_node::resistance::{Hydrograph, ResistanceLaw};
use fluid_node::solver::{
    Boundaries, FluidConfig, FluidSolver, Numerics, Physics, Rect, SideCondition, WallKind,
};
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let refine: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let end_time: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    anyhow::ensure!(refine >= 1, "refine must be >= 1");
    if std::env::var("FAER_SEQ").is_ok_and(|v| v == "1") {
        faer::set_global_parallelism(faer::Par::Seq);
    }
    let side = 0.584;
    let n = 48 * refine;
    let grid = GridParams {
        x_min: 0.0,
        x_max: side,
        z_min: 0.0,
        z_max: side,
        nx: n,
        nz: n,
        y_min: None,
        y_max: None,
        ny: None,
    }
    .to_grid()
    .map_err(|e| anyhow::anyhow!("grid: {e}"))?;
    let wall = SideCondition::Wall(WallKind::NoSlip);
    let cfg = FluidConfig {
        grid,
        physics: Physics {
            density: 1000.0,
            viscosity: 1.0e-3,
            gravity: [0.0, -9.81],
            resistance: ResistanceLaw::None,
            flume_width: 1.0,
        },
        numerics: Numerics::default(),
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
        hydrograph: Hydrograph::new(&[[0.0, 0.0]]).map_err(|e| anyhow::anyhow!("{e}"))?,
    };
    let mut s = FluidSolver::new(cfg)?;
    s.fill_still_water(0.292, 0.1461);
    let cells = n * n;
    let solid = (0..cells).filter(|&k| s.is_solid(k)).count();
    let dx = side / n as f64;
    let obstacle_width = (0..n).filter(|&i| s.is_solid(i)).count() as f64 * dx;
    println!(
        "damBreak: {n} x {n} = {cells} cells (dx = {:.2} mm), obstacle {solid} cells ({obstacle_width:.4} m x {:.4} m), water {:.5} m2, threads {}",
        1e3 * dx,
        dx * solid as f64 / (obstacle_width / dx).round().max(1.0),
        s.stored_volume(),
        rayon::current_num_threads()
    );
    let step = 0.05;
    let steps = (end_time / step).round().max(1.0) as usize;
    let start = Instant::now();
    let mut substeps = 0u64;
    let mut smallest = f64::INFINITY;
    // Before the water reaches the obstacle (t <= 0.25 s): the centre of the rightmost
    // bottom cell and of the highest left-wall cell at least half full, to set against
    // interFoam's alpha.water >= 0.5 at the same times (its cell centres differ a little).
    let mut shape = Vec::new();
    for k in 0..steps {
        let t = k as f64 * step;
        let r = s.advance(t, step)?;
        substeps += r.substeps as u64;
        smallest = smallest.min(r.smallest_substep);
        if (k + 1) as f64 * step <= 0.25 + 1e-9 {
            let centre = |m: usize| (m as f64 + 0.5) * dx;
            let front = (0..n).rev().find(|&i| s.fraction[i] >= 0.5).map(centre);
            let height = (0..n).rev().find(|&j| s.fraction[n * j] >= 0.5).map(centre);
            shape.push(((k + 1) as f64 * step, front, height));
        }
    }
    let wall_s = start.elapsed().as_secs_f64();
    let sim = steps as f64 * step;
    let [tp, ts, te, tv] = s.timing;
    let (builds, reuses) = s.factorisation_counts();
    let wet = (0..cells)
        .filter(|&k| !s.is_solid(k) && s.fraction[k] >= 0.5)
        .count();
    println!(
        "{steps} steps of {step} s ({sim} s simulated), {substeps} sub-steps (mean {:.3e} s, smallest {smallest:.3e} s), wall {wall_s:.3} s",
        sim / substeps as f64
    );
    println!(
        "{:.3e} cell-updates/s, {:.1} ns per cell-step, {:.3} s wall per simulated second; the active band (visited) was {:.0}% of the cell-updates",
        cells as f64 * substeps as f64 / wall_s,
        1e9 * wall_s / (cells as f64 * substeps as f64),
        wall_s / sim,
        100.0 * s.active_cell_updates as f64 / (cells as f64 * substeps as f64)
    );
    println!(
        "time split: predictor {:.0}%, pressure {:.0}%, extrapolation {:.0}%, VOF {:.0}%; symbolic analyses {builds} (reused {reuses}); {wet} wet cells at the end; water {:.5} m2 (left through the top {:.2e}), clipping {:+.2e}, closure {:+.2e}",
        100.0 * tp / wall_s,
        100.0 * ts / wall_s,
        100.0 * te / wall_s,
        100.0 * tv / wall_s,
        s.stored_volume(),
        s.balance.outflow,
        s.balance.clipping,
        s.balance_error()
    );
    for (t, front, height) in shape {
        println!(
            "t = {t:.2} s: front (bottom cell centre, f >= 0.5) x = {:.4} m, column at the left wall z = {:.4} m",
            front.unwrap_or(f64::NAN),
            height.unwrap_or(f64::NAN)
        );
    }
    println!("RESULT cells={cells} substeps={substeps} sim={sim} wall={wall_s:.6}");
    Ok(())
}
