//! B (docs/MODEL.md section 4): the horizontal distance from the initial downstream toe to the
//! initial position of the highest node of the failed region, a node failing when its
//! displacement exceeds the threshold; the failed region is the failed nodes connected
//! (through mesh edges between failed nodes) to a failed node that started within
//! `failure_toe_radius` (default a third of the body's height) of the toe.

use solid_node::body::{Body, BodyConfig};
use solid_node::mesh::mesh_polygon;

fn case_a() -> Body {
    let mesh = mesh_polygon(&[[0.0, 0.0], [3.4, 0.0], [1.9, 1.0], [1.5, 1.0]], 300).unwrap();
    let mut config = BodyConfig::reference();
    config.x_toe = 3.4;
    Body::new(mesh, config).unwrap()
}

/// Nodes on the downstream face (z = (3.4 - x) / 1.5) with initial z below `z_max`.
fn face_below(body: &Body, z_max: f64) -> Vec<usize> {
    (0..body.nodes.len())
        .filter(|&i| {
            let p = body.initial[i];
            (p[1] - (3.4 - p[0]) / 1.5).abs() < 1e-9 && p[1] <= z_max + 1e-9
        })
        .collect()
}

/// The face node nearest height z.
fn face_node(body: &Body, z: f64) -> usize {
    face_below(body, 1.0)
        .into_iter()
        .min_by(|&a, &b| {
            (body.initial[a][1] - z)
                .abs()
                .total_cmp(&(body.initial[b][1] - z).abs())
        })
        .unwrap()
}

#[test]
fn b_uses_the_initial_position_of_the_highest_failed_node() {
    let mut body = case_a();
    assert_eq!(body.advance_of_failure(), 0.0);
    let (low, high) = (face_node(&body, 0.2), face_node(&body, 0.6));
    let (x_low, x_high) = (body.initial[low][0], body.initial[high][0]);
    // Below the 3 cm threshold: nothing has failed.
    for i in face_below(&body, 0.6) {
        body.nodes[i][0] += 0.029;
    }
    assert_eq!(body.advance_of_failure(), 0.0);
    // The face from the toe up to the low node fails: B reaches it.
    for i in face_below(&body, body.initial[low][1]) {
        body.nodes[i][0] += 0.01;
    }
    body.nodes[low][1] -= 0.1;
    assert!((body.advance_of_failure() - (3.4 - x_low)).abs() < 1e-12);
    // The face up to the higher node fails too: B is measured from its initial position,
    // wherever it went.
    for i in face_below(&body, body.initial[high][1]) {
        body.nodes[i][0] += 0.01;
    }
    body.nodes[high][0] += 0.5;
    assert!((body.advance_of_failure() - (3.4 - x_high)).abs() < 1e-12);
    assert!(3.4 - x_high > 3.4 - x_low);
}

/// A failed patch at the crest that is not connected to a failure at the toe (the jet
/// impact of Case B) leaves B at 0, or at the top of the toe's failed region; it shows in
/// `failed_anywhere`. Once the face between them has failed, B reaches the crest.
#[test]
fn b_follows_the_failed_region_connected_to_the_toe() {
    let mut body = case_a();
    let crest = face_node(&body, 1.0);
    let x_crest = body.initial[crest][0];
    body.nodes[crest][0] += 0.05;
    assert_eq!(
        body.advance_of_failure(),
        0.0,
        "a crest patch alone is no advance"
    );
    assert!((body.failed_anywhere() - (3.4 - x_crest)).abs() < 1e-12);
    // A failure at the toe, up to z = 0.2, apart from the crest patch.
    let toe_region = face_below(&body, 0.2);
    assert!(toe_region.len() >= 3, "{} face nodes", toe_region.len());
    let x_top = toe_region
        .iter()
        .map(|&i| body.initial[i])
        .max_by(|a, b| a[1].total_cmp(&b[1]))
        .unwrap()[0];
    for &i in &toe_region {
        body.nodes[i][0] += 0.05;
    }
    assert!((body.advance_of_failure() - (3.4 - x_top)).abs() < 1e-12);
    assert!((body.failed_anywhere() - (3.4 - x_crest)).abs() < 1e-12);
    // The whole face fails: one region, from the toe to the crest.
    for i in face_below(&body, 1.0) {
        body.nodes[i][0] += 0.05;
    }
    assert!((body.advance_of_failure() - (3.4 - x_crest)).abs() < 1e-12);
    assert!((body.failed_anywhere() - body.advance_of_failure()).abs() < 1e-12);
}
