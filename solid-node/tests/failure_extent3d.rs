//! The 3D failure measures (`failure_extent3d`) against the 2D ones on Case A's section
//! extruded across the 2.46 m flume: the same 2D displacement field on every layer must
//! give the 2D B on every slice, the 2D depth and the 2D failed area times the width; a
//! failure reaching higher up the face on one side of the flume than on the other must show
//! as slice B growing across y.

use solid_node::body::{Body, BodyConfig};
use solid_node::failure_extent::{self, Face, ToeZone};
use solid_node::failure_extent3d::{measure, FailureExtent3d, Slicing};
use solid_node::mesh::{mesh_polygon, Mesh};
use solid_node::mesh3d::{extrude, TetMesh};

const CASE_A: [[f64; 2]; 4] = [[0.0, 0.0], [3.4, 0.0], [1.9, 1.0], [1.5, 1.0]];
const W: f64 = 2.46;
const X_TOE: f64 = 3.4;
const THRESHOLD: f64 = 0.03;
/// B's default toe radius: a third of the 1 m height.
const ZONE: ToeZone = ToeZone {
    toe: [X_TOE, 0.0],
    radius: 1.0 / 3.0,
};

fn face() -> Face {
    Face::of_polygon(&CASE_A, 0.0, 1e-9).unwrap()
}

/// Case A's section as a 2D body (for its B) and the section extruded in `layers` layers.
fn case_a(triangles: usize, layers: usize) -> (Body, TetMesh) {
    let mesh = mesh_polygon(&CASE_A, triangles).unwrap();
    let mut config = BodyConfig::reference();
    config.x_toe = X_TOE;
    config.failure_threshold = THRESHOLD;
    let body = Body::new(mesh, config).unwrap();
    let section = Mesh {
        nodes: body.initial.clone(),
        triangles: body.triangles.clone(),
    };
    let solid = extrude(&section, W, layers).unwrap();
    (body, solid)
}

/// Node k of the section in layer l (the extrusion's numbering) moved by the section's
/// displacement of node k.
fn extruded_positions(body: &Body, solid: &TetMesh) -> Vec<[f64; 3]> {
    let n = body.initial.len();
    solid
        .nodes
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let q = body.nodes[i % n];
            [q[0], p[1], q[1]]
        })
        .collect()
}

fn measure_3d(solid: &TetMesh, current: &[[f64; 3]], slices: usize) -> FailureExtent3d {
    let slicing = Slicing { width: W, slices };
    measure(
        &solid.nodes,
        current,
        &solid.tets,
        THRESHOLD,
        ZONE,
        Some(face()),
        slicing,
    )
    .unwrap()
}

/// At rest every measure is 0 (the toe node is at x_toe), on every slice.
#[test]
fn a_body_at_rest_measures_zero() {
    let (_, solid) = case_a(300, 4);
    let m = measure_3d(&solid, &solid.nodes, 8);
    // 5 node layers at y = 0, W/4, .. W fall in slices 0, 2, 4, 6, 7.
    let zero = Some(0.0);
    assert_eq!(
        m.b_slices,
        vec![zero, None, zero, None, zero, None, zero, zero]
    );
    assert_eq!(
        (m.failed_nodes, m.b_centreline, m.b_min, m.b_max, m.b_spread),
        (0, 0.0, 0.0, 0.0, 0.0)
    );
    assert_eq!((m.depth, m.failed_volume), (0.0, 0.0));
    assert!(m.toe_advance.abs() < 1e-12, "{}", m.toe_advance);
}

/// A slide of the face: the nodes less than 0.15 m behind it and below z = 0.6 moved by
/// (6, -2) cm, and a crest patch (z > 0.9, x < 1.7, moved 5 cm) that no failed node joins to
/// the toe. The 2D measures of the section and the 3D ones of its extrusion with the field
/// on every layer agree: B on every slice holding nodes (6 layers in 6, 8 and 3 slices),
/// spread 0, the depth, the region's nodes (7 x the section's) and the volume (the 2D area
/// x W: each prism's three tetrahedra have a third of its volume and hold its nodes twice
/// in turn, so the quarter shares add up to the triangle's thirds).
#[test]
fn the_extruded_section_measures_as_the_section() {
    let (mut body, solid) = case_a(300, 6);
    let f = face();
    for i in 0..body.initial.len() {
        let p = body.initial[i];
        if f.depth_of(p) < 0.15 && p[1] < 0.6 {
            body.nodes[i] = [p[0] + 0.06, p[1] - 0.02];
        } else if p[1] > 0.9 && p[0] < 1.7 {
            body.nodes[i] = [p[0] + 0.05, p[1]];
        }
    }
    let b = body.advance_of_failure();
    let flat = failure_extent::of_body(&body, Some(f));
    // The crest patch has failed but is not B's: the highest failed node anywhere is
    // further from the toe than B.
    assert!(b > 0.5 && body.failed_anywhere() > b + 0.5, "B {b}");
    assert!(flat.failed_nodes > 0 && flat.depth > 0.1);
    let current = extruded_positions(&body, &solid);
    for slices in [6, 8, 3] {
        let m = measure_3d(&solid, &current, slices);
        assert_eq!(m.failed_nodes, 7 * flat.failed_nodes);
        let held: Vec<f64> = m.b_slices.iter().flatten().copied().collect();
        assert_eq!(held.len(), slices.min(7), "{:?}", m.b_slices);
        for bs in held {
            assert!((bs - b).abs() < 1e-12, "{slices} slices: {bs} against {b}");
        }
        assert!((m.b_centreline - b).abs() < 1e-12);
        assert!(m.b_spread.abs() < 1e-12);
        assert!((m.depth - flat.depth).abs() < 1e-12);
        let volume = flat.failed_area * W;
        assert!(
            (m.failed_volume - volume).abs() < 1e-12 * volume,
            "{} against {volume}",
            m.failed_volume
        );
        // The toe node moved 6 cm downstream with the slide.
        assert!((m.toe_advance - 0.06).abs() < 1e-12 && flat.toe_advance == m.toe_advance);
        println!(
            "{slices} slices: B {b:.4} m, depth {:.4} m, volume {:.6} m3 = area x W to {:.1e}",
            m.depth,
            m.failed_volume,
            (m.failed_volume - volume).abs() / volume
        );
    }
    // The crest patch alone (the face at rest) is no failure in 3D either.
    let mut crest_only = solid.nodes.clone();
    for (c, p) in crest_only.iter_mut().zip(&current) {
        if p[2] > 0.9 {
            *c = *p;
        }
    }
    let m = measure_3d(&solid, &crest_only, 6);
    assert_eq!((m.failed_nodes, m.b_max, m.failed_volume), (0, 0.0, 0.0));
}

/// A failure that reaches further up the face across the flume: the face nodes below
/// z = 0.1 + 0.6 y / W moved 5 cm downstream, the rest at rest. In 7 slices over 6 layers
/// each slice holds one node layer (y = W l / 6 lies in slice floor(7 l / 6) = l); its B is
/// 1.5 z of the highest face node of that layer under the line (the face x = 3.4 - 1.5 z),
/// so B grows across y, from 1.5 x 0.1 to 1.5 x 0.7 m less the face's node spacing, and the
/// spread is the last slice's B less the first's. The centreline slice (3) holds y = W/2.
#[test]
fn a_failure_growing_across_the_flume_spreads_b() {
    let layers = 6;
    let (body, solid) = case_a(600, layers);
    let f = face();
    let on_face = |p: [f64; 3]| f.depth_of([p[0], p[2]]).abs() < 1e-9;
    let reach = |y: f64| 0.1 + 0.6 * y / W;
    let current: Vec<[f64; 3]> = solid
        .nodes
        .iter()
        .map(|&p| {
            if on_face(p) && p[2] <= reach(p[1]) {
                [p[0] + 0.05, p[1], p[2]]
            } else {
                p
            }
        })
        .collect();
    let m = measure_3d(&solid, &current, layers + 1);
    let n = body.initial.len();
    let expected: Vec<f64> = (0..=layers)
        .map(|l| {
            let y = W * (l as f64 / layers as f64);
            let z_top = solid.nodes[l * n..(l + 1) * n]
                .iter()
                .filter(|&&p| on_face(p) && p[2] <= reach(y))
                .map(|p| p[2])
                .fold(0.0, f64::max);
            1.5 * z_top
        })
        .collect();
    println!("slice B {:?}", m.b_slices);
    println!("expected {expected:?}");
    for (s, (got, want)) in m.b_slices.iter().zip(&expected).enumerate() {
        let got = got.unwrap();
        assert!((got - want).abs() < 1e-9, "slice {s}: {got} against {want}");
    }
    for pair in expected.windows(2) {
        assert!(pair[1] > pair[0], "B does not grow across y: {expected:?}");
    }
    let (first, last) = (expected[0], expected[layers]);
    assert!(
        first <= 0.15 + 1e-9 && last <= 1.05 + 1e-9 && last > 0.9,
        "{expected:?}"
    );
    assert!((m.b_min - first).abs() < 1e-9 && (m.b_max - last).abs() < 1e-9);
    assert!((m.b_spread - (last - first)).abs() < 1e-9);
    assert!((m.b_centreline - expected[3]).abs() < 1e-9);
    // A surface ravel: every failed node started on the face.
    assert!(m.depth.abs() < 1e-9, "depth {}", m.depth);
}
