//! Re-run one recorded solid step in-process, to study the nonlinear iteration.
//!
//!     SOLID_DUMP_DIR=/tmp/dump SOLID_DUMP_FROM=52.0 solid-node ...   # (the component dumps
//!         its parameters and the state before every step from that time on)
//!     cargo run --release -p solid-node --no-default-features --example probe_step -- \
//!         /tmp/dump/params.json /tmp/dump/state_52.80.bin [numerics.key=value ...]
//!
//! Prints the iterations, the fallbacks, the wall time and the velocity of the step. A run
//! whose solid step failed writes the same two files into its `probe/` folder.
//! `RUST_LOG=solid_node=debug` prints the iterations.

#[path = "common/overrides.rs"]
mod overrides;

#[path = "common/recorded.rs"]
mod recorded;

use schemas::Model;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The solver's iterations at `RUST_LOG=solid_node=debug` (line searches, continuation
    // stages) or `=trace` (GMRES, the stress-velocity Newton's S).
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [params_path, state_path, overrides @ ..] = args.as_slice() else {
        return Err("usage: probe_step PARAMS.json STATE.bin [numerics.key=value ...]".into());
    };
    let mut params: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(params_path)?)?;
    overrides::apply(&mut params, overrides)?;
    let state = std::fs::read(state_path)?;
    let mut model = recorded::restored(&params, &state)?;
    let t: f64 = state_path
        .rsplit_once("state_")
        .and_then(|(_, s)| s.trim_end_matches(".bin").parse().ok())
        .unwrap_or(0.0);
    let steps: usize = std::env::var("PROBE_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    for k in 0..steps {
        let t0 = Instant::now();
        let tk = t + 0.1 * k as f64;
        let r = model.do_step(tk, 0.1);
        let wall = t0.elapsed().as_secs_f64();
        let b = model.body().ok_or("no body")?;
        let vmax = b
            .velocity
            .iter()
            .map(|v| v[0].hypot(v[1]))
            .fold(0.0, f64::max);
        let vrms = (b
            .velocity
            .iter()
            .map(|v| v[0] * v[0] + v[1] * v[1])
            .sum::<f64>()
            / b.velocity.len() as f64)
            .sqrt();
        println!(
            "t = {tk:.2}: {} | iterations {} substeps {} fallbacks {} residual {:.2e} | wall {wall:.2} s | v max {vmax:.3e} rms {vrms:.3e} | max disp {:.3e} | B {:.3}",
            match &r {
                Ok(_) => "ok".to_string(),
                Err(e) => format!("ERR {e}"),
            },
            b.last.picard_iterations,
            b.last.substeps,
            b.last.fallbacks,
            b.last.residual,
            b.max_displacement(),
            b.advance_of_failure()
        );
        println!(
            "  iterations by attempt [ldlt newton adaptive lagged picard exact continuation] {:?}, converged by {:?}; factorisations {}, GMRES iterations {}; assembly {:.3} s, solve {:.3} s",
            b.last.attempt_iterations, b.last.converged_by, b.last.factorisations, b.last.krylov_iterations,
            b.last.assembly_seconds, b.last.solve_seconds
        );
        if let Ok(list) = std::env::var("PROBE_NODES") {
            for i in list.split(',').filter_map(|s| s.parse::<usize>().ok()) {
                let mus: Vec<String> = b
                    .triangles
                    .iter()
                    .zip(&b.viscosity)
                    .filter(|(t, _)| t.contains(&i))
                    .map(|(_, mu)| format!("{mu:.1e}"))
                    .collect();
                println!(
                    "  node {i}: x {:.4} z {:.4} | v {:.3e} {:.3e} | p' {:.1} fixed p {} | mu of its elements {}",
                    b.nodes[i][0], b.nodes[i][1], b.velocity[i][0], b.velocity[i][1],
                    b.pressure[i], b.pressure_fixed[i], mus.join(" ")
                );
            }
        }
        if r.is_err() {
            break;
        }
    }
    Ok(())
}
