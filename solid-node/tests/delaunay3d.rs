//! The 3D Delaunay mesher and alpha shape (src/mesh3d/delaunay.rs, alpha_shape.rs) on the
//! clouds a PFEM body has, each result checked apart from the mesher (tests/cloud3d).

mod cloud3d;

use cloud3d::{check, generate, Kind, Rng, Sum, PRISM_VOLUME};
use solid_node::mesh3d::alpha_shape::{alpha_shape, alpha_shape_of, mean_edge_length};
use solid_node::mesh3d::delaunay::{Delaunay3d, DelaunayError};
use std::collections::HashMap;

/// Random nodes in a box plus its 8 corners, so the hull is the box: a valid Delaunay mesh of
/// the box's volume (1e-12 relative), for several seeds and sizes.
#[test]
fn random_clouds_give_a_valid_delaunay_mesh_of_the_hull() {
    let size = [2.0, 1.0, 0.5];
    for (seed, n) in [(1, 50), (2, 1000), (3, 20_000)] {
        let mut rng = Rng(seed);
        let mut pts: Vec<[f64; 3]> = (0..n)
            .map(|_| std::array::from_fn(|d| size[d] * 0.5 * (1.0 + rng.sym())))
            .collect();
        for c in 0..8 {
            pts.push(std::array::from_fn(|d| {
                if c >> d & 1 == 1 {
                    size[d]
                } else {
                    0.0
                }
            }));
        }
        let dt = Delaunay3d::new(&pts).unwrap();
        let r = check(&pts, &dt, Some(1.0));
        println!(
            "{n} random nodes: {} tetrahedra, {} hull faces",
            r.tets, r.boundary_faces
        );
    }
}

/// In general position (every node jittered) the Delaunay mesh is unique: the count must be
/// TetGen's on the same cloud (50,142 tetrahedra, measured in docs/decisions/0022).
#[test]
fn jittered_cloud_has_tetgens_tetrahedron_count() {
    let pts = generate(Kind::TrapJitterAll, 0.09, 1);
    assert_eq!(pts.len(), 7560);
    let dt = Delaunay3d::new(&pts).unwrap();
    let r = check(&pts, &dt, None);
    assert_eq!(r.tets, 50_142);
    assert_eq!(r.cospherical_faces, 0);
}

/// The unjittered lattice of A2.2's section extruded: every hull node exactly on a flat face,
/// groups of 8 cospherical nodes everywhere. Valid, Delaunay, the prism's volume.
#[test]
fn unjittered_section_lattice_is_meshed_exactly() {
    let pts = generate(Kind::TrapLattice, 0.09, 1);
    let dt = Delaunay3d::new(&pts).unwrap();
    let r = check(&pts, &dt, Some(PRISM_VOLUME));
    assert!(r.cospherical_faces > 0);
    println!(
        "lattice: {} tetrahedra, {} cospherical faces",
        r.tets, r.cospherical_faces
    );
}

/// Interior nodes jittered, hull nodes exactly on the prism's faces (the cloud the `delaunay`
/// crate refused as degenerate).
#[test]
fn jittered_interior_with_hull_nodes_on_the_faces() {
    for h in [0.15, 0.09] {
        let pts = generate(Kind::TrapJitter, h, 1);
        let dt = Delaunay3d::new(&pts).unwrap();
        let r = check(&pts, &dt, Some(PRISM_VOLUME));
        println!("h = {h}: {} nodes, {} tetrahedra", pts.len(), r.tets);
    }
}

/// A cubic lattice of the section's bounding box: every cell's 8 corners cospherical.
#[test]
fn cubic_lattice_is_meshed_exactly() {
    let pts = generate(Kind::BoxLattice, 0.15, 1);
    let dt = Delaunay3d::new(&pts).unwrap();
    let box_volume = cloud3d::bounding_box_volume(&pts);
    let r = check(&pts, &dt, Some(box_volume));
    // Each cell is cut into tetrahedra that share its sphere: 8 cospherical corners.
    let s = 0.15 * 0.75f64.sqrt();
    assert!(dt.circumradii.iter().all(|&c| (c - s).abs() < 1e-12 * s));
    println!("{} nodes, {} tetrahedra", pts.len(), r.tets);
}

/// Two lattice layers only: every node on one of the two hull planes, and the first nodes
/// inserted span neither, so most nodes land on or beside the plane of a hull face.
#[test]
fn slab_of_two_layers_is_meshed_exactly() {
    let mut pts = Vec::new();
    for k in 0..2 {
        for j in 0..30 {
            for i in 0..40 {
                pts.push([i as f64 * 0.1, j as f64 * 0.1, k as f64 * 0.1]);
            }
        }
    }
    let dt = Delaunay3d::new(&pts).unwrap();
    check(&pts, &dt, Some(3.9 * 2.9 * 0.1));
}

/// The same cloud twice gives the same mesh, neighbours and radii bit for bit.
#[test]
fn same_cloud_same_mesh() {
    for kind in [Kind::TrapLattice, Kind::TrapJitter] {
        let pts = generate(kind, 0.15, 7);
        let a = Delaunay3d::new(&pts).unwrap();
        let b = Delaunay3d::new(&pts).unwrap();
        assert_eq!(a.tets, b.tets);
        assert_eq!(a.neighbours, b.neighbours);
        let bits = |d: &Delaunay3d| {
            d.circumradii
                .iter()
                .map(|r| r.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b));
    }
}

/// Two nodes at one point (also 0.0 against -0.0) are named; all nodes on one plane, on one
/// line or fewer than 4 are refused; so are non-finite coordinates.
#[test]
fn bad_clouds_are_typed_errors() {
    let mut pts = generate(Kind::TrapJitter, 0.3, 1);
    let n = pts.len();
    pts.push(pts[17]);
    pts.push(pts[5]);
    match Delaunay3d::new(&pts) {
        Err(DelaunayError::Duplicate {
            first,
            second,
            count,
            ..
        }) => assert_eq!((first, second, count), (17, n, 2)),
        other => panic!("{other:?}"),
    }
    let signed_zero = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [-0.0, 0.0, -0.0],
    ];
    assert!(matches!(
        Delaunay3d::new(&signed_zero),
        Err(DelaunayError::Duplicate {
            first: 0,
            second: 4,
            ..
        })
    ));
    let plane: Vec<[f64; 3]> = (0..50)
        .map(|k| [(k % 7) as f64, (k / 7) as f64, 0.5])
        .collect();
    assert_eq!(
        Delaunay3d::new(&plane),
        Err(DelaunayError::Flat { count: 50 })
    );
    let line: Vec<[f64; 3]> = (0..10).map(|k| [k as f64, 2.0 * k as f64, 1.0]).collect();
    assert_eq!(
        Delaunay3d::new(&line),
        Err(DelaunayError::Flat { count: 10 })
    );
    let three = [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    assert_eq!(
        Delaunay3d::new(&three),
        Err(DelaunayError::Flat { count: 3 })
    );
    let mut nan = generate(Kind::TrapJitter, 0.3, 1);
    nan[9][2] = f64::NAN;
    assert!(matches!(
        Delaunay3d::new(&nan),
        Err(DelaunayError::BadCoordinate { node: 9, .. })
    ));
}

/// Lattice of an L-shaped prism: the unit cube less the notch x > 0.5, z > 0.5.
fn notched_cloud(s: f64) -> Vec<[f64; 3]> {
    let m = (1.0 / s).round() as usize;
    let mut pts = Vec::new();
    for k in 0..=m {
        for j in 0..=m {
            for i in 0..=m {
                let (x, y, z) = (i as f64 * s, k as f64 * s, j as f64 * s);
                if !(2 * i > m && 2 * j > m) {
                    pts.push([x, y, z]);
                }
            }
        }
    }
    pts
}

/// At alpha = 1.2 (spacing s as h) the notch is removed: the kept volume is the L's 0.75 m3
/// plus at most the half cell along its inner edge that the lattice's spheres reach (s^2 / 2
/// per unit length), and no kept tetrahedron lies deeper in the notch; at large alpha the
/// notch is filled (the hull: the cube less the corner cut off by the plane through the
/// notch's outer edges, 0.875 m3).
#[test]
fn alpha_shape_removes_a_notch_that_a_large_alpha_fills() {
    let s = 0.1;
    let pts = notched_cloud(s);
    let dt = Delaunay3d::new(&pts).unwrap();
    check(&pts, &dt, Some(0.875));
    let volume = |tets: &[[usize; 4]]| {
        let mut v = Sum::default();
        for t in tets {
            let [a, b, c, d] = t.map(|k| pts[k]);
            v.add(solid_node::mesh3d::signed_volume(a, b, c, d));
        }
        v.value()
    };
    let small = alpha_shape_of(&dt, &pts, 1.2, s);
    let v = volume(&small.tets);
    assert!(
        v >= 0.75 - 1e-12 && v <= 0.75 + 0.5 * s * s + 1e-12,
        "volume {v}"
    );
    for t in &small.tets {
        let centroid: [f64; 3] =
            std::array::from_fn(|d| t.iter().map(|&k| pts[k][d]).sum::<f64>() / 4.0);
        assert!(
            !(centroid[0] > 0.5 + s && centroid[2] > 0.5 + s),
            "{t:?} in the notch"
        );
    }
    let large = alpha_shape_of(&dt, &pts, 1e3, s);
    let v_large = volume(&large.tets);
    assert!((v_large - 0.875).abs() < 1e-12, "volume {v_large}");
    println!("notch: {v:.6} m3 at alpha 1.2, {v_large:.12} m3 at alpha 1000");
}

/// The boundary of a box cloud's alpha shape is closed and oriented (each edge in exactly two
/// boundary faces, once each way) and encloses the box: (1/3) sum x . n dA = the volume and
/// sum n dA = 0, 1e-12 relative (the divergence theorem with outward normals); its nodes are
/// those on the box's faces.
#[test]
fn alpha_shape_boundary_of_a_box_is_closed_and_outward() {
    let mut rng = Rng(11);
    let size: [f64; 3] = [1.2, 0.8, 0.6];
    let h: f64 = 0.1;
    // A lattice on the faces, jittered inside: the PFEM body's kind of cloud.
    let m: [usize; 3] = std::array::from_fn(|d| (size[d] / h).round() as usize);
    let mut pts = Vec::new();
    let mut on_faces = Vec::new();
    for i in 0..=m[0] {
        for j in 0..=m[1] {
            for k in 0..=m[2] {
                let idx = [i, j, k];
                let on_face = (0..3).any(|d| idx[d] == 0 || idx[d] == m[d]);
                if on_face {
                    on_faces.push(pts.len());
                }
                pts.push(std::array::from_fn(|d| {
                    let x = size[d] * idx[d] as f64 / m[d] as f64;
                    if on_face {
                        x
                    } else {
                        x + 0.2 * h * rng.sym()
                    }
                }));
            }
        }
    }
    let dt = Delaunay3d::new(&pts).unwrap();
    let h_mean = mean_edge_length(&pts, &dt.tets);
    let shape = alpha_shape(&pts, 2.0, h_mean).unwrap();
    let mut edges: HashMap<(usize, usize), i32> = HashMap::new();
    let (mut flux, mut area) = (Sum::default(), 0.0);
    let mut total = [Sum::default(), Sum::default(), Sum::default()];
    for f in &shape.boundary_faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { 100 };
        }
        let [a, b, c] = f.map(|k| pts[k]);
        let n = cloud3d::cross(cloud3d::sub(b, a), cloud3d::sub(c, a)).map(|v| 0.5 * v);
        for k in 0..3 {
            total[k].add(n[k]);
        }
        area += cloud3d::dot(n, n).sqrt();
        flux.add(cloud3d::dot(a, n) / 3.0);
    }
    assert!(
        edges.values().all(|&c| c == 101),
        "an edge not in two faces both ways"
    );
    let v: f64 = size.iter().product();
    assert!(
        (flux.value() - v).abs() < 1e-12 * v,
        "{} vs {v}",
        flux.value()
    );
    for t in &total {
        assert!(
            t.value().abs() < 1e-12 * area,
            "sum of normals {}",
            t.value()
        );
    }
    assert_eq!(
        shape.tets.len(),
        dt.tets.len(),
        "alpha 2 keeps the whole box"
    );
    assert_eq!(
        shape.boundary_nodes(),
        on_faces,
        "the surface's nodes are the box faces'"
    );
    println!(
        "{} boundary faces, area {area:.6} m2",
        shape.boundary_faces.len()
    );
}
