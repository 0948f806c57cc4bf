//! Wall time, iterations and the converging attempt of recorded solid steps, each re-run from
//! its recorded state with the loads the fluid gave it, under the default solver ("default")
//! and with the primal Newton linearisation ("primal",
//! `numerics.newton_linearisation = "primal"`).
//!
//!     cargo run --release -p solid-node --no-default-features --example bench_recorded \
//!         [-- A2.1|A2.1m|B2a.3] [numerics.key=value ...]
//!         # the recorded steps stored in tests/data (A2.1, A2.1m and B2a.3), or one set of them
//!     cargo run --release -p solid-node --no-default-features --example bench_recorded -- \
//!         /tmp/dump [EVERY] [numerics.key=value ...]
//!         # every EVERY-th state (1 by default) of a dump (`SOLID_DUMP_DIR`, README), with
//!         # the overrides applied to both solvers
//!     cargo run ... --example bench_recorded -- --default-only ...
//!         # the default solver only (with the overrides)
//!
//! Each step is run twice from its state and the second is timed: in a run the mesh's
//! sparsity pattern and symbolic factorisation are cached from the step before (unless it
//! remeshed), which the first call has to build. Prints each step (wall time and its
//! assembly, linear-solve and remesh parts in ms, iterations, iterations by attempt, the
//! attempt that converged, substeps, fallbacks, the scaled residual of the answer, and a hash of the
//! state after it), then per solver the median, 90th percentile, largest and total time, the
//! median iterations and the counts of fallbacks and halved steps.

#[path = "common/overrides.rs"]
mod overrides;

use schemas::Model;
use solid_node::component::SolidModel;
use std::path::{Path, PathBuf};
use std::time::Instant;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");

/// A set of recorded steps: the parameters of the run and its states, in time order.
struct Set {
    name: String,
    params: serde_json::Value,
    states: Vec<(f64, PathBuf)>,
}

/// The time of a state file `..._t<time>.bin` or `state_<time>.bin`.
fn state_time(name: &str) -> Option<f64> {
    let stem = name.strip_suffix(".bin")?;
    let (_, t) = stem
        .rsplit_once("_t")
        .or_else(|| stem.rsplit_once("state_"))?;
    t.parse().ok()
}

/// The stored sets: the files `<prefix>*_t<time>.bin` of tests/data with their parameters.
fn stored_sets() -> Result<Vec<Set>, Box<dyn std::error::Error>> {
    let mut sets = Vec::new();
    for (name, prefix, params) in [
        ("A2.1", "a2_1_", "a1_near_yield_params.json"),
        // A2.1 with today's case defaults (the momentum-consistent drag exchange): a creep
        // step before the slide and a slide step, which fell back (with and without the
        // residual continuation) while an earlier solver's stagnation window was 8, and converge
        // implicitly without it (docs/nonlinear-solver.md).
        ("A2.1m", "a2_1m_", "a2_1m_params.json"),
        ("B2a.3", "b2a_3_", "b2a_3_params.json"),
    ] {
        let params_path = Path::new(DATA).join(params);
        if !params_path.exists() {
            eprintln!("{name}: no {params} in tests/data, skipped");
            continue;
        }
        let params = serde_json::from_str(&std::fs::read_to_string(params_path)?)?;
        let mut states: Vec<(f64, PathBuf)> = std::fs::read_dir(DATA)?
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let file = e.file_name().into_string().ok()?;
                if !file.starts_with(prefix) {
                    return None;
                }
                Some((state_time(&file)?, e.path()))
            })
            .collect();
        states.sort_by(|a, b| a.0.total_cmp(&b.0));
        sets.push(Set {
            name: name.into(),
            params,
            states,
        });
    }
    Ok(sets)
}

/// A dump directory (`params.json`, `state_<t>.bin`), every `every`-th state.
fn dump_set(dir: &Path, every: usize) -> Result<Set, Box<dyn std::error::Error>> {
    let params = serde_json::from_str(&std::fs::read_to_string(dir.join("params.json"))?)?;
    let mut states: Vec<(f64, PathBuf)> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let file = e.file_name().into_string().ok()?;
            file.starts_with("state_")
                .then(|| Some((state_time(&file)?, e.path())))
                .flatten()
        })
        .collect();
    states.sort_by(|a, b| a.0.total_cmp(&b.0));
    let states = states.into_iter().step_by(every.max(1)).collect();
    Ok(Set {
        name: dir.display().to_string(),
        params,
        states,
    })
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// FNV-1a of the state bytes: equal hashes, equal states (determinism checks).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x100000001b3)
    })
}

/// Run every step of `set` under `overrides`; print each and the summary.
fn run(set: &Set, label: &str, overrides: &[String]) -> Result<(), Box<dyn std::error::Error>> {
    let mut params = set.params.clone();
    overrides::apply(&mut params, overrides)?;
    let mut model = SolidModel::new();
    model.instantiate(&params)?;
    model.enter_initialization(0.0, 1e9)?;
    model.exit_initialization()?;
    let dt = 0.1;
    let (mut wall, mut iterations) = (vec![], vec![]);
    let (mut failed, mut fallbacks, mut halved) = (0, 0, 0);
    println!("{} ({label}: {})", set.name, overrides.join(" "));
    for (t, path) in &set.states {
        let state = std::fs::read(path)?;
        model.set_state(&state)?;
        let warm = model.do_step(*t, dt);
        model.set_state(&state)?;
        let t0 = Instant::now();
        let r = model.do_step(*t, dt);
        let seconds = t0.elapsed().as_secs_f64();
        let hash = fnv1a(&model.get_state()?);
        let b = model.body().ok_or("no body")?;
        let outcome = match (&warm, &r) {
            (_, Err(e)) => {
                failed += 1;
                format!("ERR {e}")
            }
            (Err(_), Ok(_)) => "ok (warm-up step failed)".into(),
            _ => "ok".into(),
        };
        fallbacks += u32::from(b.last.fallbacks > 0);
        halved += u32::from(b.last.substeps > 1);
        println!(
            "  t = {t:7.2} s  {:8.1} ms (assembly {:.1}, solve {:.1}, remesh {:.1})  iterations {:3}  [ldlt newton adaptive lagged picard exact continuation] {:?}  by {:?}  substeps {}  fallbacks {}  residual {:.2e}  state {hash:016x}  {outcome}",
            1e3 * seconds,
            1e3 * b.last.assembly_seconds,
            1e3 * b.last.solve_seconds,
            1e3 * b.last.remesh_seconds,
            b.last.picard_iterations,
            b.last.attempt_iterations,
            b.last.converged_by,
            b.last.substeps,
            b.last.fallbacks,
            b.last.residual,
        );
        wall.push(seconds);
        iterations.push(f64::from(b.last.picard_iterations));
    }
    let total: f64 = wall.iter().sum();
    wall.sort_by(f64::total_cmp);
    iterations.sort_by(f64::total_cmp);
    println!(
        "  {label}: {} steps, {failed} failed, {fallbacks} with fallbacks, {halved} halved: median {:.1} ms, 90th percentile {:.1} ms, largest {:.1} ms, total {:.2} s; iterations median {}, largest {}",
        wall.len(),
        1e3 * percentile(&wall, 0.5),
        1e3 * percentile(&wall, 0.9),
        1e3 * percentile(&wall, 1.0),
        total,
        percentile(&iterations, 0.5),
        percentile(&iterations, 1.0),
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let default_only = args.first().is_some_and(|a| a == "--default-only");
    if default_only {
        args.remove(0);
    }
    let stored = ["A2.1", "A2.1m", "B2a.3"];
    let (sets, overrides) = match args.first() {
        Some(name) if stored.contains(&name.as_str()) => {
            let sets = stored_sets()?
                .into_iter()
                .filter(|s| &s.name == name)
                .collect();
            (sets, args[1..].to_vec())
        }
        Some(dir) if !dir.contains('=') => {
            let (every, rest) = match args.get(1).and_then(|s| s.parse::<usize>().ok()) {
                Some(n) => (n, &args[2..]),
                None => (1, &args[1..]),
            };
            (vec![dump_set(Path::new(dir), every)?], rest.to_vec())
        }
        _ => (stored_sets()?, args.clone()),
    };
    for set in &sets {
        let mut primal = overrides.clone();
        primal.push("numerics.newton_linearisation=\"primal\"".into());
        run(set, "default", &overrides)?;
        if !default_only {
            run(set, "primal", &primal)?;
        }
    }
    Ok(())
}
