//! Cases B1a, B1b, B1c uncoupled: the shoulder held rigid against the fixed core, water
//! entering above the core and falling onto it; runs to a steady state and prints the
//! bottom pressure-head profile and the water balance. Usage:
//!
//!     cargo run --release -p fluid-node --no-default-features --example case_b1 -- [b1a|b1b|b1c] [dx] [t_max] [vtk_path]

use fluid_node::cases::{case_b, run_to_steady, CoreDam};
use fluid_node::FluidModel;
use schemas::Model;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let case = args.get(1).map(String::as_str).unwrap_or("b1a");
    let arg = |k: usize, d: f64| args.get(k).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (dx, t_max) = (arg(2, 0.02), arg(3, 300.0));
    let (q, dam) = match case {
        "b1a" => (0.00593, CoreDam::High),
        "b1b" => (0.00400, CoreDam::Low),
        "b1c" => (0.01670, CoreDam::Low),
        other => anyhow::bail!("unknown case `{other}`: b1a, b1b or b1c"),
    };
    let params = case_b(dx, q, dam)?;
    let sensors: Vec<f64> = params.sensors.iter().map(|s| s.x).collect();
    let mut model = FluidModel::new();
    model.instantiate(&serde_json::to_value(&params)?)?;
    model.enter_initialization(0.0, t_max)?;
    model.exit_initialization()?;
    println!(
        "case {case} rigid: {} x {} cells, dx = {dx} m, q = {:.5} m2/s",
        params.grid.nx,
        params.grid.nz,
        q / 2.46
    );
    let run = run_to_steady(&mut model, &sensors, t_max, 0.5, 20.0, true)?;
    println!(
        "\n{} at t = {:.1} s; bottom pressure head (x [m], h [m]):",
        if run.steady { "steady" } else { "NOT steady" },
        run.time_reached
    );
    for (x, h) in &run.heads {
        println!("  {x:.2}  {h:.4}");
    }
    let Some(s) = model.solver() else {
        anyhow::bail!("no solver")
    };
    let b = s.balance;
    println!(
        "water balance: in {:.5} out {:.5} stored {:.5} clipping {:+.2e} m3/m, closure {:+.3e}",
        b.inflow,
        b.outflow,
        s.stored_volume(),
        b.clipping,
        s.balance_error()
    );
    println!(
        "wall time {:.1} s, {} sub-steps",
        run.wall_seconds, run.substeps
    );
    if let Some(path) = args.get(4) {
        fluid_node::vtk::write_vti(s, std::path::Path::new(path))?;
    }
    Ok(())
}
