//! Fluid to solid, consistent: bilinear interpolation of cell-centred fields at the nodes.

use mapper_node::fixtures::{jittered_rectangle, Rng};
use mapper_node::interp::{node_weights, Placement};
use mapper_node::obstacle::blocked_cells;
use mapper_node::{flume_grid, Grid, NodeWeights, Obstacle, SolidMesh};

/// A cell field sampled from `f` at the cell centres, `components` values per cell.
fn sample(grid: &Grid, components: usize, f: impl Fn([f64; 2]) -> Vec<f64>) -> Vec<f64> {
    let mut out = Vec::with_capacity(grid.cell_count() * components);
    for j in 0..grid.cells[1] {
        for i in 0..grid.cells[0] {
            out.extend(f(grid.cell_centre([i, j])));
        }
    }
    out
}

fn points_mesh(points: &[[f64; 2]]) -> SolidMesh {
    SolidMesh::new(1, points.iter().flatten().copied().collect(), vec![]).unwrap()
}

/// A linear field a + b x + c z is reproduced exactly at any point of the grid, including
/// within half a cell of its boundary (linear extrapolation there) and on it.
#[test]
fn linear_fields_are_exact() {
    // 128 cases drawn from a fixed seed: the same cases in every run.
    let mut rng = Rng::new(201);
    for _ in 0..128 {
        let x_min = rng.range(-5.0, 5.0);
        let width = rng.range(0.1, 10.0);
        let z_min = rng.range(-5.0, 5.0);
        let height = rng.range(0.1, 10.0);
        let nx = rng.int(1, 60);
        let nz = rng.int(1, 60);
        let a = rng.range(-1e5, 1e5);
        let b = rng.range(-1e4, 1e4);
        let c = rng.range(-1e4, 1e4);
        let seed = rng.next_u64();

        let grid = flume_grid(x_min, x_min + width, z_min, z_min + height, nx, nz).unwrap();
        // A one-cell direction has no gradient to interpolate: keep the field constant there.
        let b = if nx == 1 { 0.0 } else { b };
        let c = if nz == 1 { 0.0 } else { c };
        let f = |p: [f64; 2]| a + b * p[0] + c * p[1];
        let field = sample(&grid, 1, |p| vec![f(p)]);
        let mut rng = Rng::new(seed);
        let mut points: Vec<[f64; 2]> = (0..200)
            .map(|_| {
                [
                    rng.range(x_min, x_min + width),
                    rng.range(z_min, z_min + height),
                ]
            })
            .collect();
        // The corners and edges of the grid.
        points.extend([
            [x_min, z_min],
            [x_min + width, z_min + height],
            [x_min, z_min + 0.3 * height],
            [x_min + 0.6 * width, z_min],
        ]);
        let w = NodeWeights::build(
            &grid,
            &points_mesh(&points),
            &vec![false; grid.cell_count()],
        );
        let got = w.interpolate(&field, 1).unwrap();
        // Round-off: the weights carry ulps of 1, times the field's magnitude at most
        // |a| + |b| |x| + |c| |z|; 1e-12 of that is far below any first-order error (which
        // would be of the size of b dx).
        let scale = a.abs() + b.abs() * (x_min.abs() + width) + c.abs() * (z_min.abs() + height);
        for (p, g) in points.iter().zip(&got) {
            assert!(
                (g - f(*p)).abs() <= 1e-12 * scale,
                "at {p:?}: {g} vs {}",
                f(*p)
            );
        }
    }
}

#[test]
fn vector_fields_use_the_same_weights_per_component() {
    let grid = flume_grid(0.0, 2.0, 0.0, 1.0, 20, 10).unwrap();
    let field = sample(&grid, 2, |p| {
        vec![3.0 * p[0] - 1.0, -2.0 * p[1] + 0.5 * p[0]]
    });
    let points = [[0.0, 0.0], [1.234, 0.567], [2.0, 1.0], [0.01, 0.99]];
    let got = NodeWeights::build(&grid, &points_mesh(&points), &[false; 200])
        .interpolate(&field, 2)
        .unwrap();
    for (k, p) in points.iter().enumerate() {
        // Round-off only (values of order 1).
        assert!((got[2 * k] - (3.0 * p[0] - 1.0)).abs() < 1e-13);
        assert!((got[2 * k + 1] - (-2.0 * p[1] + 0.5 * p[0])).abs() < 1e-13);
    }
}

/// Max error of interpolating a smooth field at fixed points on an n x n grid of [0, 1]^2.
fn smooth_error(n: usize, points: &[[f64; 2]]) -> f64 {
    let grid = flume_grid(0.0, 1.0, 0.0, 1.0, n, n).unwrap();
    let f = |p: [f64; 2]| (3.0 * p[0]).sin() * (2.0 * p[1]).cos() + p[0] * p[1] * p[1];
    let field = sample(&grid, 1, |p| vec![f(p)]);
    let got = NodeWeights::build(&grid, &points_mesh(points), &vec![false; grid.cell_count()])
        .interpolate(&field, 1)
        .unwrap();
    points
        .iter()
        .zip(&got)
        .map(|(p, g)| (g - f(*p)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn smooth_field_converges_at_second_order() {
    let mut rng = Rng::new(42);
    // Points anywhere, including the boundary strips where the stencil extrapolates.
    let points: Vec<[f64; 2]> = (0..500).map(|_| [rng.uniform(), rng.uniform()]).collect();
    let sizes = [10, 20, 40, 80, 160];
    let errors: Vec<f64> = sizes.iter().map(|&n| smooth_error(n, &points)).collect();
    let mut orders = Vec::new();
    for k in 1..sizes.len() {
        let order = (errors[k - 1] / errors[k]).log2();
        println!(
            "n = {:4}: max error {:.3e}, observed order {:.3}",
            sizes[k], errors[k], order
        );
        orders.push(order);
    }
    // Bilinear interpolation is second order: the observed order tends to 2. 1.8 fails a
    // first-order scheme (order 1) with a clear margin, and allows the pre-asymptotic
    // wobble of the max norm over random points.
    for o in &orders[1..] {
        assert!(*o > 1.8 && *o < 2.3, "observed orders {orders:?}");
    }
}

#[test]
fn nodes_outside_the_grid_get_zero() {
    let grid = flume_grid(0.0, 1.0, 0.0, 1.0, 10, 10).unwrap();
    let field = vec![7.0; 100];
    let points = [
        [-0.001, 0.5],
        [1.001, 0.5],
        [0.5, -0.001],
        [0.5, 1.2],
        [0.5, 0.5],
        [0.0, 0.0],
    ];
    let w = NodeWeights::build(&grid, &points_mesh(&points), &[false; 100]);
    let got = w.interpolate(&field, 1).unwrap();
    assert_eq!(&got[..4], &[0.0; 4]);
    // Inside and on the corner: the constant.
    assert!((got[4] - 7.0).abs() < 1e-14 && (got[5] - 7.0).abs() < 1e-14);
    assert_eq!(w.outside_nodes, 4);
}

#[test]
fn hydrostatic_pressure_with_a_free_surface() {
    // Water at rest up to h = 0.73 m on a 2 cm grid; the fluid puts p = 0 in the air cells.
    let (rho, g, h) = (1000.0, 9.81, 0.73);
    let grid = flume_grid(-1.0, 5.5, 0.0, 1.6, 325, 80).unwrap();
    let field = sample(&grid, 1, |p| {
        vec![if p[1] < h { rho * g * (h - p[1]) } else { 0.0 }]
    });
    let points = [
        [1.0, 0.0],
        [2.3, 0.35],
        [3.0, 0.72],
        [0.2, 0.8],
        [4.0, 1.5],
        [2.0, 1.6],
    ];
    let got = NodeWeights::build(
        &grid,
        &points_mesh(&points),
        &vec![false; grid.cell_count()],
    )
    .interpolate(&field, 1)
    .unwrap();
    // Below the last wet cell centre (z = 0.71): exact, bottom node included (extrapolated).
    for k in 0..2 {
        let exact = rho * g * (h - points[k][1]);
        assert!(
            (got[k] - exact).abs() < 1e-9 * exact,
            "node {k}: {} vs {exact}",
            got[k]
        );
    }
    // Between the last wet centre (z = 0.71) and the first dry one (z = 0.73): between their values.
    assert!(got[2] > 0.0 && got[2] < rho * g * 0.02);
    // More than a cell above the surface: exactly zero, the fluid's value there.
    assert_eq!(&got[3..], &[0.0, 0.0, 0.0]);
}

#[test]
fn cells_inside_an_obstacle_are_not_used() {
    // Case B's core: cells with centre in x -0.10..0.00 hold garbage; a node on the core's face
    // and one half a cell away take only water cells.
    let grid = flume_grid(-0.10, 4.50, 0.0, 1.50, 230, 75).unwrap();
    let core = Obstacle {
        x_min: -0.10,
        x_max: 0.0,
        z_min: 0.0,
        z_max: 1.0,
    };
    let blocked = blocked_cells(&grid, &[core]);
    let field = sample(&grid, 1, |p| {
        vec![if core.contains(p) {
            1e9
        } else {
            100.0 + 10.0 * p[1]
        }]
    });
    let points = [[0.0, 0.5], [0.01, 0.3], [0.5, 0.5], [-0.05, 0.5]];
    let w = NodeWeights::build(&grid, &points_mesh(&points), &blocked);
    let got = w.interpolate(&field, 1).unwrap();
    for k in 0..3 {
        let exact = 100.0 + 10.0 * points[k][1];
        // The field is linear in z, and only x-weights are renormalised: exact to round-off.
        assert!(
            (got[k] - exact).abs() < 1e-10,
            "node {k}: {} vs {exact}",
            got[k]
        );
    }
    // Inside the core all four cells are blocked: 0.
    assert_eq!(got[3], 0.0);
    assert_eq!(w.blocked_nodes, 1);
    assert!(matches!(
        node_weights(&grid, points[3], &blocked),
        Placement::Blocked
    ));
}

#[test]
fn interpolation_at_the_nodes_of_a_mesh() {
    // A solid mesh's nodes: the consistent transfer is exact for linear fields.
    let grid = flume_grid(0.0, 1.0, 0.0, 1.0, 17, 13).unwrap();
    let mesh = jittered_rectangle(1, 0.0, 1.0, 0.0, 0.5, 30, 15, 0.2, 3).unwrap();
    let field = sample(&grid, 1, |p| vec![9810.0 * (0.5 - p[1]) + 5.0 * p[0]]);
    let got = NodeWeights::build(&grid, &mesh, &vec![false; grid.cell_count()])
        .interpolate(&field, 1)
        .unwrap();
    for (k, g) in got.iter().enumerate() {
        let p = mesh.node(k);
        // Round-off of values of 1e4 Pa.
        assert!((g - (9810.0 * (0.5 - p[1]) + 5.0 * p[0])).abs() < 1e-9);
    }
}

#[test]
fn a_field_of_the_wrong_length_is_an_error_not_a_panic() {
    let grid = flume_grid(0.0, 1.0, 0.0, 1.0, 4, 4).unwrap();
    let mesh = jittered_rectangle(1, 0.2, 0.8, 0.2, 0.8, 3, 3, 0.0, 0).unwrap();
    let w = NodeWeights::build(&grid, &mesh, &[false; 16]);
    assert!(matches!(
        w.interpolate(&[0.0; 15], 1),
        Err(mapper_node::MapError::BadField(_))
    ));
    assert!(matches!(
        w.interpolate(&[0.0; 16], 2),
        Err(mapper_node::MapError::BadField(_))
    ));
    let o = mapper_node::Overlaps::build(&grid, &mesh).unwrap();
    assert!(matches!(
        o.nodal_totals(&[0.0; 31], 2),
        Err(mapper_node::MapError::BadField(_))
    ));
    assert!(o.nodal_totals(&[0.0; 32], 2).is_ok());
}
