//! Remeshing: the node state survives a remesh unchanged; nodes leaving the bounding box are
//! removed with their state and area; every change of the mesh bumps its version.

use solid_node::body::{Body, BodyConfig, Rect};
use solid_node::mesh::{mesh_polygon, signed_area};

fn block(bounding_box: Rect) -> Body {
    let mesh = mesh_polygon(&[[0.0, 1.0], [0.4, 1.0], [0.4, 1.2], [0.0, 1.2]], 120).unwrap();
    let mut config = BodyConfig::reference();
    config.bottom_z = -100.0;
    config.bounding_box = bounding_box;
    Body::new(mesh, config).unwrap()
}

#[test]
fn remesh_keeps_every_node_and_its_state() {
    let mut body = block(Rect {
        x_min: -10.0,
        x_max: 10.0,
        z_min: -100.0,
        z_max: 10.0,
    });
    for (i, u) in body.velocity.iter_mut().enumerate() {
        *u = [i as f64, -(i as f64)];
    }
    body.pressure = (0..body.nodes.len()).map(|i| 10.0 * i as f64).collect();
    let before = body.clone();
    body.remesh().unwrap();
    assert_eq!(body.nodes, before.nodes);
    assert_eq!(body.velocity, before.velocity);
    assert_eq!(body.pressure, before.pressure);
    assert_eq!(body.initial, before.initial);
    assert_eq!(body.mesh_version, before.mesh_version + 1);
    assert!(body.triangles.iter().all(|t| signed_area(
        body.nodes[t[0]],
        body.nodes[t[1]],
        body.nodes[t[2]]
    ) > 0.0));
    // A convex block: the alpha shape gives back its area (1e-9 relative).
    assert!(
        (body.area() - 0.08).abs() < 1e-9 * 0.08,
        "area {}",
        body.area()
    );
}

/// A falling block crossing the bottom of the bounding box (z = 0.9): the nodes that left
/// are gone, the rest keep their initial positions, the mesh version bumped, and the area
/// the body must keep dropped by what left.
#[test]
fn nodes_leaving_the_bounding_box_are_removed() {
    let mut body = block(Rect {
        x_min: -10.0,
        x_max: 10.0,
        z_min: 0.9,
        z_max: 10.0,
    });
    let n0 = body.nodes.len();
    let mut t = 0.0;
    while body.nodes.len() == n0 && t < 1.0 {
        body.advance(0.02).unwrap();
        t += 0.02;
    }
    assert!(body.nodes.len() < n0, "no node removed by t = {t}");
    assert!(body.mesh_version >= 1);
    assert!(body.nodes.iter().all(|p| p[1] >= 0.9));
    assert_eq!(body.initial.len(), body.nodes.len());
    assert!(body.target_area < 0.08, "target area {}", body.target_area);
    assert!(body
        .triangles
        .iter()
        .flatten()
        .all(|&i| i < body.nodes.len()));
}
