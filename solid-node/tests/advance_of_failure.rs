//! B (MODEL.md section 4): the horizontal distance from the initial downstream toe to the
//! highest failed node's initial position, a node failing when its displacement exceeds
//! the threshold.

use solid_node::body::{Body, BodyConfig};
use solid_node::mesh::mesh_polygon;

fn case_a() -> Body {
    let mesh = mesh_polygon(&[[0.0, 0.0], [3.4, 0.0], [1.9, 1.0], [1.5, 1.0]], 300).unwrap();
    let mut config = BodyConfig::reference();
    config.x_toe = 3.4;
    Body::new(mesh, config).unwrap()
}

#[test]
fn b_uses_the_initial_position_of_the_highest_failed_node() {
    let mut body = case_a();
    assert_eq!(body.advance_of_failure(), 0.0);
    // Displace two downstream-face nodes: one low (z about 0.2), one higher (z about 0.6).
    let face = |z: f64| {
        (0..body.nodes.len())
            .filter(|&i| (body.nodes[i][1] - (3.4 - body.nodes[i][0]) / 1.5).abs() < 1e-9)
            .min_by(|&a, &b| {
                (body.nodes[a][1] - z)
                    .abs()
                    .total_cmp(&(body.nodes[b][1] - z).abs())
            })
            .unwrap()
    };
    let (low, high) = (face(0.2), face(0.6));
    let (x_low, x_high) = (body.initial[low][0], body.initial[high][0]);
    // Below the 3 cm threshold: nothing has failed.
    body.nodes[high][0] += 0.029;
    assert_eq!(body.advance_of_failure(), 0.0);
    // The low node fails: B reaches it.
    body.nodes[low][0] += 0.5;
    body.nodes[low][1] -= 0.1;
    assert!((body.advance_of_failure() - (3.4 - x_low)).abs() < 1e-12);
    // The higher node fails too: B is measured from its initial position, wherever it went.
    body.nodes[high][0] += 0.5;
    assert!((body.advance_of_failure() - (3.4 - x_high)).abs() < 1e-12);
    assert!(3.4 - x_high > 3.4 - x_low);
}
