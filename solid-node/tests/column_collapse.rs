//! A collapsing rockfill column (a vertical cohesionless face always fails): large
//! deformation with remeshing must conserve the body's area (the material is incompressible).

use solid_node::body::{Body, BodyConfig, Rect};
use solid_node::mesh::{mesh_polygon, polygon_area};

const COLUMN: [[f64; 2]; 4] = [[0.0, 0.0], [0.4, 0.0], [0.4, 0.8], [0.0, 0.8]];

fn column(triangles: usize) -> Body {
    let mesh = mesh_polygon(&COLUMN, triangles).unwrap();
    let mut config = BodyConfig::reference();
    config.rheology.tan_friction = 30f64.to_radians().tan();
    config.obstacles = vec![Rect {
        x_min: -0.2,
        x_max: 0.0,
        z_min: 0.0,
        z_max: 1.5,
    }];
    config.bounding_box = Rect {
        x_min: -0.2,
        x_max: 3.0,
        z_min: -0.1,
        z_max: 1.5,
    };
    config.x_toe = 0.4;
    // A wider alpha shape keeps more of the thinning front (1.4 loses 8.8 % here, 1.6 less).
    config.alpha = 1.6;
    let mut body = Body::new(mesh, config).unwrap();
    body.compute_rest_pressure().unwrap();
    body
}

struct Collapse {
    worst_area_change: f64,
    runout: f64,
    remeshes: u64,
}

/// Run the collapse for `duration` s in steps of `dt`.
fn collapse(body: &mut Body, duration: f64, dt: f64) -> Collapse {
    let a0 = polygon_area(&COLUMN);
    let mut worst: f64 = 0.0;
    let steps = (duration / dt).round() as usize;
    for k in 0..steps {
        if let Err(e) = body.advance(dt) {
            panic!("step at t = {} s failed: {e}", k as f64 * dt);
        }
        // The mesh a step hands on (to the mapper) holds no inverted triangle, the area
        // correction at the surface included.
        assert!(
            !body.has_inverted_element(),
            "inverted triangle after the step at t = {} s",
            k as f64 * dt
        );
        worst = worst.max((body.area() - a0).abs() / a0);
    }
    let runout = body.nodes.iter().map(|p| p[0]).fold(f64::MIN, f64::max) - 0.4;
    Collapse {
        worst_area_change: worst,
        runout,
        remeshes: body.remesh_count,
    }
}

/// The criterion: the area stays within 1 % through the collapse (dt = 0.01 s, 400
/// triangles), the mesh is regenerated, the front runs out. The area is held by the
/// free-surface correction (`area_correction`, on by default); the raw numerical loss it
/// restores is reported (`area_corrected`) and bounded here by 10 % of the area, so that a
/// solve that stops being incompressible (losing tens of percent) still fails the test.
#[test]
fn collapsing_column_conserves_area_through_remeshing() {
    let mut body = column(400);
    let r = collapse(&mut body, 1.0, 0.01);
    let a0 = polygon_area(&COLUMN);
    eprintln!(
        "column dt 0.01: worst area change {:.3} %, area restored by the correction {:.2} % of the area, remeshes {}, runout {:.3} m, mesh version {}",
        100.0 * r.worst_area_change,
        100.0 * body.area_corrected / a0,
        r.remeshes,
        r.runout,
        body.mesh_version
    );
    assert!(r.remeshes > 0, "a large deformation must remesh");
    assert_eq!(
        body.mesh_version, r.remeshes,
        "every remesh bumps the mesh version"
    );
    assert!(r.runout > 0.1, "runout {}", r.runout);
    assert!(
        r.worst_area_change < 0.01,
        "area change {}",
        r.worst_area_change
    );
    assert!(
        body.area_corrected < 0.1 * a0,
        "raw loss {}",
        body.area_corrected
    );
}

/// Without the correction: the raw loss of the discretisation (measured 6.2 % at
/// dt = 0.01 s: the second-order area change of each Lagrangian move of a P1 field, and the
/// alpha shape at the thinning front). Bounded at 7 % as a regression measure.
#[test]
#[ignore = "a size report of the raw area loss without the correction, not a check of the default"]
fn raw_area_loss_without_correction() {
    let mut body = column(400);
    body.config.area_correction = false;
    let r = collapse(&mut body, 1.0, 0.01);
    eprintln!(
        "column without correction: worst area change {:.2} %, remeshes {}",
        100.0 * r.worst_area_change,
        r.remeshes
    );
    assert!(
        r.worst_area_change < 0.07,
        "area change {}",
        r.worst_area_change
    );
}
