//! Speed of the fluid on case A1 (rigid dam): cell-updates per second (cells x sub-steps /
//! wall time, pressure solve included), the split of the time, and the peak memory.
//!
//!     cargo run --release -p fluid-node --no-default-features --example bench_a1 -- [dx] [sim_seconds]
//!     RAYON_NUM_THREADS=1 cargo run --release ...   # one core
//!     PRESSURE_SOLVER=multigrid cargo run --release ...   # MG-PCG instead of the Cholesky
//!
//! It starts from still water at 0.6 m upstream of the dam and simulates `sim_seconds`
//! (default 5 s) of the filling and seepage, which exercises the moving free surface.

use fluid_node::cases::case_a;
use fluid_node::FluidModel;
use schemas::Model;
use std::time::Instant;

fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |k: usize, d: f64| args.get(k).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (dx, sim) = (arg(1, 0.02), arg(2, 5.0));
    // FAER_SEQ=1: keep faer's factorisation on one thread (to compare with its default).
    if std::env::var("FAER_SEQ").is_ok_and(|v| v == "1") {
        faer::set_global_parallelism(faer::Par::Seq);
    }
    let mut params = case_a(dx, 0.02546, Some(0.6))?;
    if let Ok(method) = std::env::var("PRESSURE_SOLVER") {
        params.pressure_solver = serde_json::from_value(serde_json::Value::String(method))?;
    }
    let cells = params.grid.nx * params.grid.nz;
    let mut model = FluidModel::new();
    model.instantiate(&serde_json::to_value(&params)?)?;
    model.enter_initialization(0.0, sim)?;
    model.exit_initialization()?;
    let start = Instant::now();
    let mut t = 0.0;
    let mut substeps = 0u64;
    let dt = 0.5;
    while t < sim - 1e-9 {
        substeps += model.do_step(t, dt)?.substeps as u64;
        t += dt;
    }
    let wall = start.elapsed().as_secs_f64();
    let Some(s) = model.solver() else {
        anyhow::bail!("no solver")
    };
    let [tp, ts, te, tv] = s.timing;
    let (builds, reuses) = s.factorisation_counts();
    let wet = s.fraction.iter().filter(|&&f| f >= 0.5).count();
    println!(
        "A1 dx = {dx} m: {} x {} = {cells} cells ({wet} wet at the end), threads {}, {substeps} sub-steps in {wall:.2} s: {:.3e} cell-updates/s, {:.2} ms per sub-step",
        params.grid.nx,
        params.grid.nz,
        rayon::current_num_threads(),
        cells as f64 * substeps as f64 / wall,
        1e3 * wall / substeps as f64
    );
    println!(
        "  time split: predictor {:.0}%, pressure {:.0}%, extrapolation {:.0}%, VOF {:.0}%; pressure analyses {builds} (reused {reuses}); band visited {:.0}% of the cell-updates; peak memory {:.0} MB; balance closure {:+.2e}",
        100.0 * tp / wall,
        100.0 * ts / wall,
        100.0 * te / wall,
        100.0 * tv / wall,
        100.0 * s.active_cell_updates as f64 / (cells as f64 * substeps as f64),
        peak_memory_mb().unwrap_or(f64::NAN),
        s.balance_error()
    );
    println!(
        "  pressure: {:?}, {:.2} ms per sub-step (assembly, solve, correction), {:.1} CG iterations per sub-step",
        params.pressure_solver,
        1e3 * ts / substeps as f64,
        s.pressure_iterations() as f64 / substeps as f64
    );
    Ok(())
}
