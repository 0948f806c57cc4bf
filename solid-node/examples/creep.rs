//! Creep of a resting Case A dam (dry, phi' = 41 degrees): the largest displacement against
//! time, for choosing the regularisation m against the run length (docs/ARCHITECTURE.md).
//!
//!     CARGO_TARGET_DIR=/work/target-solid cargo run -p solid-node --no-default-features \
//!         --example creep [m] [triangles] [duration] [dt]

use solid_node::component::{body_from_params, SolidParams};
use std::time::Instant;

fn main() {
    let arg = |k: usize, d: f64| {
        std::env::args()
            .nth(k)
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (m, tris, duration, dt) = (arg(1, 1e4), arg(2, 600.0), arg(3, 20.0), arg(4, 0.1));
    let p: SolidParams = serde_json::from_value(serde_json::json!({
        "material": { "m": m },
        "polygon": [[0.0, 0.0], [3.4, 0.0], [1.9, 1.0], [1.5, 1.0]],
        "target_triangles": tris as usize,
        "x_toe": 3.4,
    }))
    .expect("parameters");
    let mut body = body_from_params(&p).expect("body");
    body.compute_rest_pressure().expect("rest");
    let steps = (duration / dt).round() as usize;
    let report_every = (steps / 10).max(1);
    for k in 1..=steps {
        let t0 = Instant::now();
        let s = body.advance(dt).expect("step");
        if k % report_every == 0 || k <= 3 {
            println!(
                "t {:7.2} s: max displacement {:.3e} m, iterations {:3}, substeps {}, step {:.0} ms, remeshes {}",
                k as f64 * dt,
                body.max_displacement(),
                s.picard_iterations,
                s.substeps,
                1e3 * t0.elapsed().as_secs_f64(),
                body.remesh_count
            );
        }
    }
}
