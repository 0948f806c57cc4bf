//! A free body (no support, free surface all round) falls under gravity: the time
//! integration (Bossak-Newmark), the lumped mass and the sign of gravity, without any
//! material resistance (a rigid translation has no strain rate, p' = 0).

use solid_node::body::{Body, BodyConfig, Rect};
use solid_node::mesh::mesh_polygon;

#[test]
fn free_body_falls_with_g() {
    let square = [[0.0, 1.0], [0.2, 1.0], [0.2, 1.2], [0.0, 1.2]];
    let mesh = mesh_polygon(&square, 60).unwrap();
    let mut config = BodyConfig::reference();
    config.bottom_z = -100.0;
    config.bounding_box = Rect {
        x_min: -10.0,
        x_max: 10.0,
        z_min: -100.0,
        z_max: 10.0,
    };
    let mut body = Body::new(mesh, config).unwrap();
    body.compute_rest_pressure().unwrap();
    let (dt, steps) = (0.05, 20);
    for _ in 0..steps {
        body.advance(dt).unwrap();
    }
    let t = dt * steps as f64;
    let g = body.config.gravity;
    let v_mean = body.velocity.iter().map(|u| u[1]).sum::<f64>() / body.nodes.len() as f64;
    let dz_mean = body.displacement().iter().map(|d| d[1]).sum::<f64>() / body.nodes.len() as f64;
    let vx_max = body.velocity.iter().map(|u| u[0].abs()).fold(0.0, f64::max);
    eprintln!("after {t} s: v {v_mean:.5} m/s (exact {:.5}), dz {dz_mean:.5} m (exact {:.5}), |u_x| <= {vx_max:.2e}", -g * t, -0.5 * g * t * t);
    // The run starts from rest with a^0 = 0 (right for a supported body); Bossak's start-up
    // error decays like (alpha / (1 - alpha))^n and leaves at most about one step's worth of
    // velocity, g dt, and g dt t of position. A wrong sign or a factor in the mass or in g is
    // far outside (9.81 m/s and 4.9 m here).
    assert!((v_mean + g * t).abs() < g * dt, "velocity {v_mean}");
    assert!(
        (dz_mean + 0.5 * g * t * t).abs() < g * dt * t,
        "drop {dz_mean}"
    );
    // Nothing pushes sideways: round-off with LU (1e-14), the converged iterate of the
    // PSPG inertia term with LDLT (1e-8); 1e-6 m/s is far below any physical motion here.
    assert!(vx_max < 1e-6, "sideways velocity {vx_max}");
    assert_eq!(
        body.remesh_count, 0,
        "a rigid translation does not distort the mesh"
    );
}
