//! Case A1 uncoupled: the rockfill held rigid (rasterised by the fluid itself), Q = 25.46 L/s,
//! run to a steady state; prints the steady bottom pressure-head profile and the water
//! balance. Usage:
//!
//!     cargo run --release -p fluid-node --no-default-features --example case_a1 -- [dx] [t_max] [initial_level] [vtk_path]
//!
//! defaults: dx = 0.02 m, t_max = 600 s, initial_level = 0.6 m (still water upstream of the
//! dam's toe at the start, to shorten the filling; 0 starts dry). The environment variable
//! `Q_LPS` replaces A1's 25.46 L/s (e.g. 90.68 for the overtopping discharge of A2.3, with
//! the rockfill still rigid).

use fluid_node::cases::{case_a, run_to_steady};
use fluid_node::FluidModel;
use schemas::Model;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |k: usize, d: f64| args.get(k).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (dx, t_max, level) = (arg(1, 0.02), arg(2, 600.0), arg(3, 0.6));
    let q_total = std::env::var("Q_LPS")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .map_or(0.02546, |l| l / 1000.0);
    let params = case_a(dx, q_total, (level > 0.0).then_some(level))?;
    let mut model = FluidModel::new();
    model.instantiate(&serde_json::to_value(&params)?)?;
    model.enter_initialization(0.0, t_max)?;
    model.exit_initialization()?;
    let cells = params.grid.nx * params.grid.nz;
    println!(
        "case A1 rigid: {} x {} cells ({cells}), dx = {dx} m, q = {:.5} m2/s",
        params.grid.nx,
        params.grid.nz,
        q_total / 2.46
    );
    // The profile of the issue: x = 1.90 .. 3.40 m every 0.10 m.
    let profile: Vec<f64> = (0..=15).map(|k| 1.90 + 0.10 * k as f64).collect();
    let run = run_to_steady(&mut model, &profile, t_max, 0.5, 20.0, true)?;
    let Some(s) = model.solver() else {
        anyhow::bail!("no solver")
    };
    println!(
        "\n{} at t = {:.1} s; reservoir: bottom head {:.4} m at x = -0.50 m",
        if run.steady { "steady" } else { "NOT steady" },
        run.time_reached,
        s.bottom_head(-0.5)
    );
    println!("bottom pressure-head profile (x [m], h [m]):");
    for (x, h) in &run.heads {
        println!("  {x:.2}  {h:.4}");
    }
    let b = s.balance;
    println!(
        "water balance: in {:.5} out {:.5} stored {:.5} (initial {:.5}) clipping {:+.2e} m3/m, closure {:+.3e}",
        b.inflow,
        b.outflow,
        s.stored_volume(),
        b.stored_initial,
        b.clipping,
        s.balance_error()
    );
    let (builds, reuses) = s.factorisation_counts();
    println!(
        "wall time {:.1} s for {:.1} s simulated, {} sub-steps, {:.3e} cell-updates/s, symbolic analyses {builds} (reused {reuses})",
        run.wall_seconds,
        run.time_reached,
        run.substeps,
        cells as f64 * run.substeps as f64 / run.wall_seconds
    );
    if let Some(path) = args.get(4) {
        fluid_node::vtk::write_vti(s, std::path::Path::new(path))?;
        println!("fields written to {path}");
    }
    Ok(())
}
