//! Wall time of the solid steps of a recorded coupled run, each re-run from its recorded state
//! with the loads the fluid gave it: the distribution a coupled run sees, without the fluid.
//!
//!     SOLID_DUMP_DIR=/tmp/dump target/release/orchestrator run cases/a2_1.toml   # records
//!         # the parameters and the state before every solid step
//!     CARGO_TARGET_DIR=/work/target-solid cargo run --release -p solid-node \
//!         --no-default-features --example bench_recorded -- /tmp/dump [EVERY] [numerics.key=value ...]
//!
//! Takes every EVERY-th state (20 by default) in time order. Each step is run twice from its
//! state and the second is timed: in a run the mesh's sparsity pattern and symbolic
//! factorisation are cached from the step before (unless it remeshed), which the first call
//! has to build. Prints each step's wall time and attempts, then the median, 90th percentile
//! and total, split into assembly and linear solve.

#[path = "common/overrides.rs"]
mod overrides;

use schemas::Model;
use solid_node::component::SolidModel;
use std::time::Instant;

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.first() else {
        return Err("usage: bench_recorded DUMP_DIR [EVERY] [numerics.key=value ...]".into());
    };
    let dir = std::path::Path::new(dir);
    let (every, overrides) = match args.get(1).and_then(|s| s.parse::<usize>().ok()) {
        Some(n) => (n.max(1), &args[2..]),
        None => (20, &args[1..]),
    };
    let mut params: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("params.json"))?)?;
    overrides::apply(&mut params, overrides)?;
    let mut states: Vec<(f64, std::path::PathBuf)> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let t: f64 = name
                .strip_prefix("state_")?
                .strip_suffix(".bin")?
                .parse()
                .ok()?;
            Some((t, e.path()))
        })
        .collect();
    states.sort_by(|a, b| a.0.total_cmp(&b.0));
    let dt = 0.1;
    let mut model = SolidModel::new();
    model.instantiate(&params)?;
    model.enter_initialization(0.0, 1e9)?;
    model.exit_initialization()?;
    let (mut wall, mut assembly, mut solve) = (vec![], vec![], vec![]);
    let mut failed = 0;
    for (t, path) in states.iter().step_by(every) {
        let state = std::fs::read(path)?;
        model.set_state(&state)?;
        let warm = model.do_step(*t, dt);
        model.set_state(&state)?;
        let t0 = Instant::now();
        let r = model.do_step(*t, dt);
        let seconds = t0.elapsed().as_secs_f64();
        let b = model.body().ok_or("no body")?;
        let outcome = match (&warm, &r) {
            (_, Err(e)) => {
                failed += 1;
                format!("ERR {e}")
            }
            (Err(_), Ok(_)) => "ok (warm-up step failed)".into(),
            _ => "ok".into(),
        };
        println!(
            "t = {t:7.2} s  {:7.1} ms  assembly {:6.1} ms  solve {:6.1} ms  attempts [ldlt newton adaptive lagged picard exact] {:?} by {:?}  substeps {}  {outcome}",
            1e3 * seconds,
            1e3 * b.last.assembly_seconds,
            1e3 * b.last.solve_seconds,
            b.last.attempt_iterations,
            b.last.converged_by,
            b.last.substeps,
        );
        wall.push(seconds);
        assembly.push(b.last.assembly_seconds);
        solve.push(b.last.solve_seconds);
    }
    for v in [&mut wall, &mut assembly, &mut solve] {
        v.sort_by(f64::total_cmp);
    }
    println!(
        "{} steps (every {every}-th of {}), {failed} failed: median {:.1} ms (assembly {:.1}, solve {:.1}), 90th percentile {:.1} ms, max {:.1} ms, total {:.2} s",
        wall.len(),
        states.len(),
        1e3 * percentile(&wall, 0.5),
        1e3 * percentile(&assembly, 0.5),
        1e3 * percentile(&solve, 0.5),
        1e3 * percentile(&wall, 0.9),
        1e3 * percentile(&wall, 1.0),
        wall.iter().sum::<f64>(),
    );
    Ok(())
}
