//! B (MODEL.md section 4): the horizontal distance from the initial downstream toe to the
//! initial position of the highest node of the failed region, a node failing when its
//! displacement exceeds the threshold; the failed region is the failed nodes connected
//! (through mesh edges) to the failed node nearest the toe.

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
    // The higher node fails too, with the face between them: B is measured from its initial
    // position, wherever it went.
    body.nodes[high][0] += 0.5;
    for i in 0..body.nodes.len() {
        let p = body.initial[i];
        if (p[1] - (3.4 - p[0]) / 1.5).abs() < 1e-9 && p[1] < 0.6 && i != low && i != high {
            body.nodes[i][0] += 0.04;
        }
    }
    assert!((body.advance_of_failure() - (3.4 - x_high)).abs() < 1e-12);
    assert!(3.4 - x_high > 3.4 - x_low);
}

/// A failed patch near the crest that is not connected to the toe's failed region (the jet
/// impact of Case B) leaves B at the toe region's top; `failed_anywhere` sees it. Once the
/// failed nodes join the two, B reaches the patch.
#[test]
fn b_follows_the_failed_region_connected_to_the_toe() {
    let mut body = case_a();
    let toe_node = (0..body.nodes.len())
        .min_by(|&a, &b| {
            let d = |i: usize| (body.nodes[i][0] - 3.4).hypot(body.nodes[i][1]);
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    let crest_node = (0..body.nodes.len())
        .filter(|&i| (body.nodes[i][1] - 1.0).abs() < 1e-9)
        .max_by(|&a, &b| body.nodes[a][0].total_cmp(&body.nodes[b][0]))
        .unwrap();
    let x_toe_node = body.initial[toe_node][0];
    let x_crest = body.initial[crest_node][0];
    body.nodes[toe_node][0] += 0.05;
    body.nodes[crest_node][0] += 0.05;
    assert!((body.advance_of_failure() - (3.4 - x_toe_node)).abs() < 1e-12);
    assert!((body.failed_anywhere() - (3.4 - x_crest)).abs() < 1e-12);
    // Fail every node of the downstream face from the toe to the crest: one region.
    let face: Vec<usize> = (0..body.nodes.len())
        .filter(|&i| (body.nodes[i][1] - (3.4 - body.nodes[i][0]) / 1.5).abs() < 1e-9)
        .collect();
    assert!(face.len() > 5, "{} face nodes", face.len());
    for &i in &face {
        body.nodes[i][0] += 0.05;
    }
    assert!((body.advance_of_failure() - (3.4 - x_crest)).abs() < 1e-12);
    assert!((body.failed_anywhere() - body.advance_of_failure()).abs() < 1e-12);
}
