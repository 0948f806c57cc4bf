//! Wall time of a solid step, split into remeshing, assembly and linear solve, and the remesh
//! counts of a resting and a failing body.
//!
//!     CARGO_TARGET_DIR=/work/target-solid cargo run --release -p solid-node \
//!         --no-default-features --example bench_step [steps] [--parallel] [--failing] [--solver=lu|ldlt]
//!
//! NEWTON_WEIGHT=w overrides numerics.newton_weight (0.5).
//!
//! Case A (3,400 triangles) and Case B (8,000 triangles) bodies at rest (phi' = 41 degrees,
//! dry: they must never remesh), and Case A at phi' = 25 degrees (it fails and remeshes).

use solid_node::body::Body;
use solid_node::component::{body_from_params, SolidParams};
use std::time::Instant;

fn params(
    polygon: serde_json::Value,
    triangles: usize,
    phi: f64,
    obstacles: serde_json::Value,
    x_toe: f64,
) -> SolidParams {
    serde_json::from_value(serde_json::json!({
        "material": { "friction_angle_deg": phi },
        "polygon": polygon,
        "target_triangles": triangles,
        "obstacles": obstacles,
        "x_toe": x_toe,
    }))
    .expect("benchmark parameters")
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        0.0
    } else {
        v[v.len() / 2]
    }
}

fn run(name: &str, mut body: Body, steps: usize, dt: f64) {
    body.compute_rest_pressure().expect("rest state");
    let n_tri = body.triangles.len();
    let (mut total, mut asm, mut sol, mut rem, mut its) = (vec![], vec![], vec![], vec![], vec![]);
    let mut t = 0.0;
    for _ in 0..steps {
        let t0 = Instant::now();
        match body.advance(dt) {
            Ok(s) => {
                total.push(t0.elapsed().as_secs_f64());
                asm.push(s.assembly_seconds);
                sol.push(s.solve_seconds);
                rem.push(s.remesh_seconds);
                its.push(s.picard_iterations as f64);
            }
            Err(e) => {
                println!("{name}: step at t = {t:.3} s failed: {e}");
                break;
            }
        }
        t += dt;
    }
    println!(
        "{name}: {n_tri} triangles, {} nodes, {} steps of {dt} s: median step {:.1} ms (assembly {:.1} ms, solve {:.1} ms, remesh+bc {:.2} ms), median iterations {}, remeshes {}, max displacement {:.3e} m, B {:.3} m",
        body.nodes.len(),
        total.len(),
        1e3 * median(total),
        1e3 * median(asm),
        1e3 * median(sol),
        1e3 * median(rem),
        median(its),
        body.remesh_count,
        body.max_displacement(),
        body.advance_of_failure(),
    );
}

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    // As the component does by default (numerics.parallel_lu = false).
    if std::env::args().any(|a| a == "--parallel") {
        println!("faer: rayon");
    } else {
        faer::set_global_parallelism(faer::Par::Seq);
        println!("faer: sequential");
    }
    let case_a = serde_json::json!([[0.0, 0.0], [3.4, 0.0], [1.9, 1.0], [1.5, 1.0]]);
    let case_b = serde_json::json!([[0.0, 0.0], [1.8, 0.0], [0.3, 1.0], [0.0, 1.0]]);
    let core = serde_json::json!([{ "x_min": -0.1, "x_max": 0.0, "z_min": 0.0, "z_max": 1.0 }]);
    let only_failing = std::env::args().any(|a| a == "--failing");
    for (name, poly, tri, phi, obst, toe) in [
        (
            "case A resting",
            &case_a,
            3400,
            41.0,
            serde_json::json!([]),
            3.4,
        ),
        ("case B resting", &case_b, 8000, 41.0, core.clone(), 1.8),
        (
            "case A failing (phi 25)",
            &case_a,
            3400,
            25.0,
            serde_json::json!([]),
            3.4,
        ),
    ] {
        if only_failing && phi > 30.0 {
            continue;
        }
        let p = params(poly.clone(), tri, phi, obst, toe);
        let mut body = body_from_params(&p).expect("body");
        if let Some(solver) =
            std::env::args().find_map(|a| a.strip_prefix("--solver=").map(str::to_owned))
        {
            body.config.numerics.linear_solver = match solver.as_str() {
                "lu" => solid_node::fem::LinearSolver::Lu,
                "ldlt" => solid_node::fem::LinearSolver::Ldlt,
                _ => solid_node::fem::LinearSolver::Auto,
            };
        }
        if let Some(w) = std::env::var("NEWTON_WEIGHT")
            .ok()
            .and_then(|s| s.parse().ok())
        {
            body.config.numerics.newton_weight = w;
        }
        run(name, body, steps, 0.05);
    }
}
