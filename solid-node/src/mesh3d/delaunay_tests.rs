//! Unit tests of the Delaunay mesher: its predicates' conventions, the Hilbert order, and
//! degenerate clouds inserted in chosen orders.

use super::*;

/// The face table matches `faces_outward` (same faces, same orientation up to rotation).
#[test]
fn face_table_is_the_outward_faces() {
    let t = [10, 11, 12, 13];
    let outward = super::super::faces_outward(t);
    for i in 0..4 {
        let f = FACE_OPPOSITE[i].map(|k| t[k]);
        let rotations = [f, [f[1], f[2], f[0]], [f[2], f[0], f[1]]];
        assert!(outward.iter().any(|g| rotations.contains(g)), "face {i}");
        assert!(!f.contains(&t[i]));
    }
}

/// The unit tetrahedron: orientation +, circumradius sqrt(3)/2, the sphere's centre
/// inside, a far point outside, a fifth cospherical corner of the cube exactly on it.
#[test]
fn predicates_follow_the_mesh_convention() {
    let (a, b, c, d) = ([0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
    assert!(orientation(a, b, c, d) > 0.0);
    assert!(orientation(b, a, c, d) < 0.0);
    assert!(in_sphere(a, b, c, d, [0.5; 3]) > 0.0);
    assert!(in_sphere(a, b, c, d, [2.0; 3]) < 0.0);
    assert_eq!(in_sphere(a, b, c, d, [1.0; 3]), 0.0);
    let r = circumradius(a, b, c, d);
    assert!((r - 0.75f64.sqrt()).abs() < 1e-15, "{r}");
}

#[test]
fn hilbert_order_visits_neighbouring_cells() {
    // On the 4^3 grid consecutive indices are face neighbours.
    let mut cells: Vec<(u64, [u32; 3])> = Vec::new();
    for x in 0..4 {
        for y in 0..4 {
            for z in 0..4 {
                cells.push((hilbert_index([x, y, z], 2), [x, y, z]));
            }
        }
    }
    cells.sort_unstable();
    for (k, w) in cells.windows(2).enumerate() {
        assert_eq!(w[1].0, w[0].0 + 1);
        let dist: u32 = (0..3).map(|d| w[0].1[d].abs_diff(w[1].1[d])).sum();
        assert_eq!(dist, 1, "step {k}: {:?} -> {:?}", w[0].1, w[1].1);
    }
}

/// Validity apart from the mesher's bookkeeping: every tetrahedron exactly positive, the
/// neighbour lists symmetric over shared faces, no node strictly inside the sphere of a
/// neighbour across an interior face, every node used, and the faces without neighbour a
/// closed surface (each edge in two of them) with every node on or inside each face's plane,
/// i.e. the convex hull.
fn assert_valid(pts: &[[f64; 3]], dt: &Delaunay3d, what: &str) {
    let mut used = vec![false; pts.len()];
    let mut hull_edges: std::collections::BTreeMap<(usize, usize), u32> = Default::default();
    for (t, tet) in dt.tets.iter().enumerate() {
        let [a, b, c, d] = tet.map(|k| pts[k]);
        assert!(
            orientation(a, b, c, d) > 0.0,
            "{what}: tetrahedron {t} {tet:?}"
        );
        for i in 0..4 {
            used[tet[i]] = true;
            let face = FACE_OPPOSITE[i].map(|k| tet[k]);
            match dt.neighbours[t][i] {
                Some(n) => {
                    let j = (0..4)
                        .find(|&j| !face.contains(&dt.tets[n][j]))
                        .expect("a neighbour shares three nodes");
                    assert!(
                        face.iter().all(|k| dt.tets[n].contains(k)),
                        "{what}: {t}-{n}"
                    );
                    assert_eq!(dt.neighbours[n][j], Some(t), "{what}: {t}-{n}");
                    let e = pts[dt.tets[n][j]];
                    assert!(in_sphere(a, b, c, d, e) <= 0.0, "{what}: face {t}-{n}");
                }
                None => {
                    let [p, q, r] = face.map(|k| pts[k]);
                    for (k, &x) in pts.iter().enumerate() {
                        assert!(
                            orientation(p, q, r, x) <= 0.0,
                            "{what}: node {k} beyond {face:?}"
                        );
                    }
                    for m in 0..3 {
                        let (u, v) = (face[m], face[(m + 1) % 3]);
                        *hull_edges.entry((u.min(v), u.max(v))).or_default() += 1;
                    }
                }
            }
        }
    }
    assert!(used.iter().all(|&u| u), "{what}: a node unused");
    assert!(
        hull_edges.values().all(|&c| c == 2),
        "{what}: the hull is not closed"
    );
}

/// Hand-placed nodes inserted after a first tetrahedron, in many orders: on the line of a hull
/// edge beyond its end, on a hull edge, on the plane of a hull face outside it, inside a hull
/// face, cospherical with a tetrahedron, outside in general position.
#[test]
fn nodes_on_hull_lines_and_planes_insert_in_any_order() {
    let first = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    let rest = [
        [2.0, 0.0, 0.0],   // on the line of edge 0-1, beyond 1
        [3.0, 0.0, 0.0],   // further on it
        [1.5, 0.0, 0.0],   // on a hull edge once 2 and 3 are in
        [1.0, 1.0, 0.0],   // on the plane z = 0, outside the face
        [0.25, 0.25, 0.0], // inside the face z = 0
        [-1.0, -1.0, 0.0], // on z = 0, on the line x = y
        [0.0, 0.0, 2.0],   // on the line of edge 0-3
        [0.0, 0.5, 0.5],   // on edge 2-3
        [1.0, 1.0, 1.0],   // cospherical with the unit cube's corners
        [1.0, 0.0, 1.0],
        [0.0, 1.0, 1.0],
        [0.3, 0.2, -0.7], // general position
    ];
    let mut rng = 0x1234_5678_9abc_def0u64;
    for trial in 0..300 {
        let mut pts: Vec<[f64; 3]> = first.to_vec();
        let mut tail = rest.to_vec();
        // Fisher-Yates with splitmix: 300 reproducible orders.
        for k in (1..tail.len()).rev() {
            rng = splitmix(rng);
            tail.swap(k, (rng % (k as u64 + 1)) as usize);
        }
        pts.extend(tail);
        let order: Vec<u32> = (0..pts.len() as u32).collect();
        let dt = build(&pts, order).unwrap();
        assert_valid(&pts, &dt, &format!("order {trial}"));
    }
}

/// Small integer lattices (every cell cospherical, every hull node on a flat face) inserted in
/// random orders, so that nodes keep landing on hull planes, hull edges' lines and spheres.
#[test]
fn lattices_insert_in_random_orders() {
    let mut pts = Vec::new();
    for i in 0..4 {
        for j in 0..3 {
            for k in 0..3 {
                pts.push([i as f64, j as f64, k as f64]);
            }
        }
    }
    let mut rng = 7u64;
    for trial in 0..300 {
        let mut order: Vec<u32> = (0..pts.len() as u32).collect();
        for k in (1..order.len()).rev() {
            rng = splitmix(rng);
            order.swap(k, (rng % (k as u64 + 1)) as usize);
        }
        let dt = build(&pts, order).unwrap();
        assert_valid(&pts, &dt, &format!("order {trial}"));
        let volume: f64 = dt
            .tets
            .iter()
            .map(|t| {
                let [a, b, c, d] = t.map(|k| pts[k]);
                super::super::signed_volume(a, b, c, d)
            })
            .sum();
        assert!(
            (volume - 12.0).abs() < 1e-12,
            "order {trial}: volume {volume}"
        );
    }
}
