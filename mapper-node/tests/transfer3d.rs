//! Fluid to solid in 3D: consistent (trilinear) interpolation at the tetrahedra's nodes and
//! conservative nodal forces, checked against exact answers (linear fields, totals, first
//! moments, the buoyancy of a closed body).

use mapper_node::fixtures::{dam_section, Rng};
use mapper_node::fixtures3::{extruded, jittered_box};
use mapper_node::interp::{node_weights3, Placement3};
use mapper_node::sum::sum;
use mapper_node::{flume_grid3, NodeWeights3, Overlaps3, TetMesh};
use schemas::grid::Grid3;

fn cell_field(grid: &Grid3, f: impl Fn([f64; 3]) -> f64) -> Vec<f64> {
    (0..grid.cell_count())
        .map(|c| f(grid.cell_centre(grid.cell_multi_index(c))))
        .collect()
}

/// A linear field a + b . x at cell centres comes out exact at any node inside the grid,
/// corners, faces and the half-cell boundary strips included: 1e-12 of the field's scale.
#[test]
fn linear_fields_are_exact() {
    let mut rng = Rng::new(501);
    let mut worst: f64 = 0.0;
    for case in 0..64 {
        let cells = [rng.int(1, 30), rng.int(1, 30), rng.int(1, 30)];
        let lo = [
            rng.range(-2.0, 0.0),
            rng.range(-2.0, 0.0),
            rng.range(-2.0, 0.0),
        ];
        let hi = [
            lo[0] + rng.range(0.1, 3.0),
            lo[1] + rng.range(0.1, 3.0),
            lo[2] + rng.range(0.1, 3.0),
        ];
        let grid = flume_grid3([lo[0], hi[0]], [lo[1], hi[1]], [lo[2], hi[2]], cells).unwrap();
        let a = rng.range(-1e4, 1e4);
        let b = [
            rng.range(-1e4, 1e4),
            rng.range(-1e4, 1e4),
            rng.range(-1e4, 1e4),
        ];
        // A grid of one cell along an axis holds a constant along it: no slope there.
        let b: [f64; 3] = std::array::from_fn(|k| if cells[k] == 1 { 0.0 } else { b[k] });
        let f = |p: [f64; 3]| a + b[0] * p[0] + b[1] * p[1] + b[2] * p[2];
        let field = cell_field(&grid, f);
        let mut points: Vec<[f64; 3]> = (0..200)
            .map(|_| std::array::from_fn(|k| rng.range(lo[k], hi[k])))
            .collect();
        // The eight corners of the grid.
        points.extend(
            (0..8).map(|c| std::array::from_fn(|k| if c >> k & 1 == 1 { hi[k] } else { lo[k] })),
        );
        let nodes: Vec<f64> = points.iter().flatten().copied().collect();
        let mesh = TetMesh::new(1, nodes, vec![]).unwrap();
        let w = NodeWeights3::build(&grid, &mesh, &[]);
        let got = w.interpolate(&field, 1).unwrap();
        let scale = a.abs()
            + (0..3)
                .map(|k| b[k].abs() * (lo[k].abs() + hi[k].abs()))
                .sum::<f64>();
        for (p, g) in points.iter().zip(&got) {
            worst = worst.max((g - f(*p)).abs() / scale);
            assert!(
                (g - f(*p)).abs() <= 1e-12 * scale,
                "case {case} at {p:?}: {g} vs {}",
                f(*p)
            );
        }
        assert_eq!(w.outside_nodes, 0);
    }
    println!("linear fields: worst error {worst:.2e} of the scale");
}

/// Nodes outside the grid get 0; a node whose eight cells are all in obstacles gets 0;
/// next to obstacle cells the open cells' weights are renormalised (garbage in the blocked
/// cells does not reach the node).
#[test]
fn outside_and_blocked_nodes() {
    let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [4, 4, 4]).unwrap();
    assert_eq!(
        node_weights3(&grid, [-0.01, 0.5, 0.5], &[]),
        Placement3::Outside
    );
    assert_eq!(
        node_weights3(&grid, [0.5, 1.001, 0.5], &[]),
        Placement3::Outside
    );
    assert_eq!(
        node_weights3(&grid, [0.5, 0.5, f64::NAN], &[]),
        Placement3::Outside
    );
    assert!(matches!(
        node_weights3(&grid, [1.0, 0.0, 1.0], &[]),
        Placement3::Inside(..)
    ));
    // Cells with x < 0.5 blocked; a field of 7 in open cells, 1e9 in blocked ones.
    let blocked: Vec<bool> = (0..grid.cell_count())
        .map(|c| grid.cell_multi_index(c)[0] < 2)
        .collect();
    let field: Vec<f64> = blocked.iter().map(|&b| if b { 1e9 } else { 7.0 }).collect();
    let mesh = TetMesh::new(1, vec![0.5, 0.4, 0.6, 0.1, 0.5, 0.5, 2.0, 0.5, 0.5], vec![]).unwrap();
    let w = NodeWeights3::build(&grid, &mesh, &blocked);
    let got = w.interpolate(&field, 1).unwrap();
    assert!((got[0] - 7.0).abs() < 1e-12, "{}", got[0]);
    assert_eq!(got[1], 0.0);
    assert_eq!(got[2], 0.0);
    assert_eq!((w.blocked_nodes, w.outside_nodes), (1, 1));
    assert!(w.interpolate(&field[1..], 1).is_err());
}

/// A random density of both signs: the nodal totals add up to the integral of the density
/// over the solid (sum over cells of D times the solid volume), 1e-12 of the integral of |D|.
#[test]
fn nodal_totals_sum_to_the_covered_integral() {
    let mut rng = Rng::new(502);
    let mut worst: f64 = 0.0;
    for case in 0..24 {
        let cells = [rng.int(1, 16), rng.int(1, 16), rng.int(1, 16)];
        let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], cells).unwrap();
        let lo = [
            rng.range(-0.3, 0.5),
            rng.range(-0.3, 0.5),
            rng.range(-0.3, 0.5),
        ];
        let hi = [
            lo[0] + rng.range(0.1, 0.9),
            lo[1] + rng.range(0.1, 0.9),
            lo[2] + rng.range(0.1, 0.9),
        ];
        let m = [rng.int(1, 8), rng.int(1, 8), rng.int(1, 8)];
        let mesh = jittered_box(1, lo, hi, m, rng.range(0.0, 0.12), rng.next_u64()).unwrap();
        let o = Overlaps3::build(&grid, &mesh).unwrap();
        let density: Vec<f64> = (0..3 * grid.cell_count())
            .map(|_| rng.range(-1e4, 1e4))
            .collect();
        let nodal = o.nodal_totals(&density, 3).unwrap();
        let covered = o.covered_volume_per_cell();
        let integral = o.covered_integral(&covered, &density, 3).unwrap();
        let scale: f64 = covered
            .iter()
            .enumerate()
            .map(|(c, v)| v * (0..3).map(|k| density[3 * c + k].abs()).fold(0.0, f64::max))
            .sum();
        for d in 0..3 {
            let s = sum((0..mesh.node_count()).map(|k| nodal[3 * k + d]));
            worst = worst.max((s - integral[d]).abs() / scale.max(f64::MIN_POSITIVE));
            assert!(
                (s - integral[d]).abs() <= 1e-12 * scale.max(f64::MIN_POSITIVE),
                "case {case}, component {d}: {s} vs {}",
                integral[d]
            );
        }
    }
    println!("nodal totals: worst {worst:.2e} of the integral of |D|");
}

/// The split is the Galerkin one, F_k = integral of D_h N_k, so sum_k F_k x_k is the exact
/// first moment of D_h over the box (sum over cells of D_c times the box-cell overlap's
/// volume times its centre), 1e-12 of the integral of |D| (coordinates below 1 m). An equal
/// 1/4 split would keep the total and fail this.
#[test]
fn nodal_split_keeps_the_first_moment() {
    let mut rng = Rng::new(503);
    let mut worst: f64 = 0.0;
    for case in 0..16 {
        let cells = [rng.int(1, 12), rng.int(1, 12), rng.int(1, 12)];
        let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], cells).unwrap();
        let lo = [
            rng.range(0.0, 0.5),
            rng.range(0.0, 0.5),
            rng.range(0.0, 0.5),
        ];
        let hi = [
            rng.range(0.5, 1.0),
            rng.range(0.5, 1.0),
            rng.range(0.5, 1.0),
        ];
        let m = [rng.int(1, 7), rng.int(1, 7), rng.int(1, 7)];
        let mesh = jittered_box(1, lo, hi, m, rng.range(0.0, 0.12), rng.next_u64()).unwrap();
        let o = Overlaps3::build(&grid, &mesh).unwrap();
        let density: Vec<f64> = (0..grid.cell_count())
            .map(|_| rng.range(-1.0, 1.0))
            .collect();
        let nodal = o.nodal_totals(&density, 1).unwrap();
        let mut exact = [0.0; 3];
        let mut scale = 0.0;
        for (c, &d) in density.iter().enumerate() {
            let corner = grid.cell_corner(grid.cell_multi_index(c));
            let a: [f64; 3] = std::array::from_fn(|k| lo[k].max(corner[k]));
            let b: [f64; 3] = std::array::from_fn(|k| hi[k].min(corner[k] + grid.spacing[k]));
            if (0..3).all(|k| b[k] > a[k]) {
                let v: f64 = (0..3).map(|k| b[k] - a[k]).product();
                for k in 0..3 {
                    exact[k] += d * v * 0.5 * (a[k] + b[k]);
                }
                scale += d.abs() * v;
            }
        }
        for (dim, want) in exact.iter().enumerate() {
            let moment = sum((0..mesh.node_count()).map(|k| nodal[k] * mesh.node(k)[dim]));
            worst = worst.max((moment - want).abs() / scale);
            assert!(
                (moment - want).abs() <= 1e-12 * scale,
                "case {case}, dim {dim}: {moment} vs {want}"
            );
        }
    }
    println!("first moments: worst {worst:.2e} of the integral of |D|");
}

/// Integral of each node's shape function over the tetrahedra around it: V_t / 4 per
/// tetrahedron.
fn shape_integrals(mesh: &TetMesh) -> Vec<f64> {
    let mut m = vec![0.0; mesh.node_count()];
    for t in 0..mesh.tet_count() {
        let v = mesh.tet_volume(t);
        for k in mesh.tet_nodes(t) {
            m[k] += v / 4.0;
        }
    }
    m
}

/// The Case A section extruded across the 2.46 m flume (a closed tetrahedral body) on a
/// 4 cm grid, in uniform pressure gradients G (hydrostatic, and a seepage-like one):
/// - consistent: p at the cell centres, interpolated at the nodes, is exact (linear), so the
///   force of the pressure on the body, -integral of grad p_h over the tetrahedra (P1), and
///   the surface form -sum over boundary faces of p_h n dA (exact for linear p_h on flat
///   faces: mean of the three nodal values) both equal -G V, Archimedes: 1e-12 relative;
/// - conservative: the cell density -G gives nodal forces that add up to -G V (1e-12) and
///   node by node equal -G times the integral of the node's shape function (1e-11).
#[test]
fn buoyancy_of_a_closed_body_in_a_uniform_pressure_gradient() {
    let section = dam_section(1, 0.0, 1.5, 1.9, 3.4, 1.0, 24, 10).unwrap();
    let mesh = extruded(1, &section, 2.46, 12).unwrap();
    let grid = flume_grid3([-1.0, 5.5], [0.0, 2.46], [0.0, 1.6], [162, 62, 40]).unwrap();
    let volume = sum((0..mesh.tet_count()).map(|t| mesh.tet_volume(t)));
    assert!((volume - 1.9 * 2.46).abs() < 1e-12 * volume);
    let weights = NodeWeights3::build(&grid, &mesh, &[]);
    let overlaps = Overlaps3::build(&grid, &mesh).unwrap();
    let rho_g = 1000.0 * 9.81;
    for gradient in [[0.0, 0.0, -rho_g], [-1234.5, 321.0, -rho_g]] {
        let p = |x: [f64; 3]| {
            rho_g * 1.2 + gradient[0] * x[0] + gradient[1] * x[1] + gradient[2] * x[2]
        };
        let nodal_p = weights.interpolate(&cell_field(&grid, p), 1).unwrap();
        let want: [f64; 3] = gradient.map(|g| -g * volume);
        let size = want.iter().map(|w| w.abs()).fold(0.0, f64::max);
        // Volume form: per tetrahedron, the P1 gradient of p_h from its four nodal values.
        let mut volume_form = [0.0; 3];
        for t in 0..mesh.tet_count() {
            let [a, b, c, d] = mesh.tet(t);
            let ix = mesh.tet_nodes(t);
            let e = [b, c, d].map(|q| [q[0] - a[0], q[1] - a[1], q[2] - a[2]]);
            let dp = [1, 2, 3].map(|k| nodal_p[ix[k]] - nodal_p[ix[0]]);
            // Solve e g = dp by Cramer's rule.
            let det = |m: [[f64; 3]; 3]| {
                m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                    - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                    + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
            };
            let d0 = det(e);
            let v = d0 / 6.0;
            for k in 0..3 {
                let mut m = e;
                for r in 0..3 {
                    m[r][k] = dp[r];
                }
                volume_form[k] -= v * det(m) / d0;
            }
        }
        // Surface form over the boundary faces (held by one tetrahedron), oriented outward.
        let mut faces = std::collections::BTreeMap::new();
        for t in 0..mesh.tet_count() {
            let [a, b, c, d] = mesh.tet_nodes(t);
            for f in [[a, c, b], [a, b, d], [a, d, c], [b, c, d]] {
                let mut key = f;
                key.sort_unstable();
                faces.entry(key).or_insert((0, f)).0 += 1;
            }
        }
        let mut surface_form = [0.0; 3];
        for (_, (count, f)) in faces {
            if count != 1 {
                continue;
            }
            let [a, b, c] = f.map(|k| mesh.node(k));
            let (u, w) = (
                [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
            );
            let n = [
                u[1] * w[2] - u[2] * w[1],
                u[2] * w[0] - u[0] * w[2],
                u[0] * w[1] - u[1] * w[0],
            ];
            let mean_p = (nodal_p[f[0]] + nodal_p[f[1]] + nodal_p[f[2]]) / 3.0;
            for k in 0..3 {
                surface_form[k] -= mean_p * 0.5 * n[k];
            }
        }
        // Conservative: the cell density -G.
        let density: Vec<f64> = (0..grid.cell_count())
            .flat_map(|_| gradient.map(|g| -g))
            .collect();
        let nodal_f = overlaps.nodal_totals(&density, 3).unwrap();
        let shares = shape_integrals(&mesh);
        for k in 0..3 {
            assert!(
                (volume_form[k] - want[k]).abs() < 1e-12 * size,
                "{gradient:?} volume form {k}: {} vs {}",
                volume_form[k],
                want[k]
            );
            assert!(
                (surface_form[k] - want[k]).abs() < 1e-12 * size,
                "{gradient:?} surface form {k}: {} vs {}",
                surface_form[k],
                want[k]
            );
            let total = sum((0..mesh.node_count()).map(|n| nodal_f[3 * n + k]));
            assert!(
                (total - want[k]).abs() < 1e-12 * size,
                "{gradient:?} nodal total {k}: {total} vs {}",
                want[k]
            );
        }
        let worst = (0..mesh.node_count())
            .flat_map(|n| (0..3).map(move |k| (n, k)))
            .filter(|&(_, k)| gradient[k] != 0.0)
            .map(|(n, k)| {
                (nodal_f[3 * n + k] + gradient[k] * shares[n]).abs()
                    / (gradient[k].abs() * shares[n])
            })
            .fold(0.0, f64::max);
        assert!(worst < 1e-11, "{gradient:?}: worst node {worst:e}");
        println!(
            "buoyancy {gradient:?}: volume form {:.2e}, surface form {:.2e}, worst node share {worst:.2e}",
            (0..3).map(|k| (volume_form[k] - want[k]).abs()).fold(0.0, f64::max) / size,
            (0..3).map(|k| (surface_form[k] - want[k]).abs()).fold(0.0, f64::max) / size,
        );
    }
}

/// A smooth field, sin 3x cos 2y + x z^2 on [0, 1]^3, at 500 random points (the boundary
/// strips included) converges at second order: the observed order between successive
/// grids of n = 8 ... 64 cells per axis lies in (1.8, 2.3), as in 2D.
#[test]
fn smooth_field_converges_at_second_order() {
    let f = |p: [f64; 3]| (3.0 * p[0]).sin() * (2.0 * p[1]).cos() + p[0] * p[2] * p[2];
    let mut rng = Rng::new(504);
    let points: Vec<f64> = (0..3 * 500).map(|_| rng.uniform()).collect();
    let mesh = TetMesh::new(1, points, vec![]).unwrap();
    let mut errors = Vec::new();
    for n in [8, 16, 32, 64] {
        let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [n, n, n]).unwrap();
        let got = NodeWeights3::build(&grid, &mesh, &[])
            .interpolate(&cell_field(&grid, f), 1)
            .unwrap();
        let e = (0..mesh.node_count())
            .map(|k| (got[k] - f(mesh.node(k))).abs())
            .fold(0.0, f64::max);
        errors.push(e);
    }
    let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    println!("smooth field: max errors {errors:?}, orders {orders:.3?}");
    for o in &orders {
        assert!(*o > 1.8 && *o < 2.3, "orders {orders:?}, errors {errors:?}");
    }
}
