//! Solid to fluid: the porosity field conserves the solid's area (verification).

use mapper_node::fixtures::{case_a_dam, jittered_rectangle, Rng};
use mapper_node::sum::sum;
use mapper_node::{flume_grid, Grid, Overlaps, SolidMesh};

/// Sum over the cells of the raw covered areas [m2]. Compensated sums here and below, so that
/// the test measures the mapping, not the round-off of adding 1e4 cell areas.
fn covered_total(grid: &Grid, mesh: &SolidMesh) -> (f64, Overlaps) {
    let o = Overlaps::build(grid, mesh).unwrap();
    let total = sum(o.covered_area_per_cell(grid.cell_count()));
    (total, o)
}

/// Integral of (1 - n) over the grid, n = 1 - min(f, 1) (1 - n_r) as the component does it.
fn solid_integral(grid: &Grid, mesh: &SolidMesh, n_r: f64) -> f64 {
    let o = Overlaps::build(grid, mesh).unwrap();
    let a = grid.cell_volume();
    sum(o.covered_area_per_cell(grid.cell_count()).iter().map(|&c| {
        let n = 1.0 - (c / a).clamp(0.0, 1.0) * (1.0 - n_r);
        (1.0 - n) * a
    }))
}

// Round-off: each piece's area carries a few ulps of the cell area; 1e-12 relative to the
// total leaves room for 1e4 pieces adding errors of 1e-16 each, and is 1e9 times smaller than
// one cell of a 100 x 100 grid lost or counted twice, so a wrong clip cannot pass.
const AREA_TOLERANCE: f64 = 1e-12;

/// Random jittered triangulations of a random rectangle inside a random grid: triangles
/// from 1/20 of a cell (many triangles per cell, cells cut by several triangles) to 20
/// cells in size.
#[test]
fn area_is_conserved_for_random_triangulations() {
    // 64 cases drawn from a fixed seed: the same cases in every run.
    let mut rng = Rng::new(101);
    for _ in 0..64 {
        let x_min = rng.range(-10.0, 10.0);
        let width = rng.range(0.1, 20.0);
        let z_min = rng.range(-10.0, 10.0);
        let height = rng.range(0.1, 20.0);
        let nx = rng.int(1, 80);
        let nz = rng.int(1, 80);
        let mx = rng.int(1, 40);
        let mz = rng.int(1, 40);
        let jitter = rng.range(0.0, 0.24);
        let seed = rng.next_u64();
        let fx0 = rng.range(0.0, 0.5);
        let fx1 = rng.range(0.5, 1.0);
        let fz0 = rng.range(0.0, 0.5);
        let fz1 = rng.range(0.5, 1.0);
        let n_r = rng.range(0.0, 0.9);

        let grid = flume_grid(x_min, x_min + width, z_min, z_min + height, nx, nz).unwrap();
        let (x0, x1) = (x_min + fx0 * width, x_min + fx1 * width);
        let (z0, z1) = (z_min + fz0 * height, z_min + fz1 * height);
        let mesh = jittered_rectangle(1, x0, x1, z0, z1, mx, mz, jitter, seed).unwrap();
        let exact = (x1 - x0) * (z1 - z0);
        let (total, o) = covered_total(&grid, &mesh);
        assert!(
            (o.solid_area - exact).abs() <= AREA_TOLERANCE * exact,
            "triangle areas {} vs rectangle {exact}",
            o.solid_area
        );
        assert!(
            (total - o.solid_area).abs() <= AREA_TOLERANCE * o.solid_area,
            "covered {total} vs solid {}: rel {:e}",
            o.solid_area,
            (total - o.solid_area).abs() / o.solid_area
        );
        let integral = solid_integral(&grid, &mesh, n_r);
        let expect = (1.0 - n_r) * o.solid_area;
        assert!(
            (integral - expect).abs() <= AREA_TOLERANCE * expect,
            "integral of (1 - n) {integral} vs (1 - n_r) A {expect}"
        );
    }
}

/// A rectangle overlapping the grid's boundary: only its part inside the grid is covered.
#[test]
fn only_the_part_inside_the_grid_is_covered() {
    // 64 cases drawn from a fixed seed: the same cases in every run.
    let mut rng = Rng::new(102);
    for _ in 0..64 {
        let nx = rng.int(1, 60);
        let nz = rng.int(1, 60);
        let mx = rng.int(1, 30);
        let mz = rng.int(1, 30);
        let x0 = rng.range(-1.0, 0.9);
        let x1 = rng.range(0.1, 2.0);
        let z0 = rng.range(-1.0, 0.9);
        let z1 = rng.range(0.1, 2.0);
        let jitter = rng.range(0.0, 0.24);
        let seed = rng.next_u64();

        if !(x1 > x0 + 0.05 && z1 > z0 + 0.05) {
            continue;
        }
        let grid = flume_grid(0.0, 1.0, 0.0, 1.0, nx, nz).unwrap();
        let mesh = jittered_rectangle(3, x0, x1, z0, z1, mx, mz, jitter, seed).unwrap();
        let (total, _) = covered_total(&grid, &mesh);
        let inside = (x1.min(1.0) - x0.max(0.0)).max(0.0) * (z1.min(1.0) - z0.max(0.0)).max(0.0);
        // The rectangle's sides are straight lines of nodes, so the part inside is exact.
        assert!(
            (total - inside).abs() <= AREA_TOLERANCE * (x1 - x0) * (z1 - z0),
            "covered {total} vs inside {inside}"
        );
    }
}

/// A random soup of triangles (overlapping each other, of any size and shape): the raw
/// covered areas add up to the sum of the triangle areas.
#[test]
fn random_triangle_soup_is_conserved() {
    // 64 cases drawn from a fixed seed: the same cases in every run.
    let mut rng = Rng::new(103);
    for _ in 0..64 {
        let seed = rng.next_u64();
        let count = rng.int(1, 200);
        let nx = rng.int(1, 50);
        let nz = rng.int(1, 50);

        let grid = flume_grid(0.0, 1.0, 0.0, 1.0, nx, nz).unwrap();
        let mut rng = Rng::new(seed);
        let mut nodes = Vec::new();
        let mut triangles = Vec::new();
        for t in 0..count {
            // At most 0.178 m about a centre in [0.2, 0.8]: inside the unit grid.
            let size = 10f64.powf(rng.range(-3.0, -0.75));
            let c = [rng.range(0.2, 0.8), rng.range(0.2, 0.8)];
            let mut p: Vec<[f64; 2]> = (0..3)
                .map(|_| {
                    [
                        c[0] + size * rng.range(-1.0, 1.0),
                        c[1] + size * rng.range(-1.0, 1.0),
                    ]
                })
                .collect();
            let twice = (p[1][0] - p[0][0]) * (p[2][1] - p[0][1])
                - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
            if twice < 0.0 {
                p.swap(1, 2);
            }
            nodes.extend(p.iter().flatten());
            triangles.extend([3 * t as u32, 3 * t as u32 + 1, 3 * t as u32 + 2]);
        }
        let mesh = SolidMesh::new(1, nodes, triangles).unwrap();
        let (total, o) = covered_total(&grid, &mesh);
        assert!(
            (total - o.solid_area).abs() <= AREA_TOLERANCE * o.solid_area,
            "covered {total} vs solid {}",
            o.solid_area
        );
        // The per-triangle check of the accuracy report agrees.
        assert!((o.inside_piece_area - o.inside_area).abs() <= AREA_TOLERANCE * o.inside_area);
    }
}

#[test]
fn triangles_much_smaller_than_a_cell() {
    // 2 x 2 cells of 0.5 m, a mesh of 2 * 100 * 100 triangles of 5 mm: thousands per cell.
    let grid = flume_grid(0.0, 1.0, 0.0, 1.0, 2, 2).unwrap();
    let mesh = jittered_rectangle(1, 0.1, 0.6, 0.2, 0.7, 100, 100, 0.2, 7).unwrap();
    let o = Overlaps::build(&grid, &mesh).unwrap();
    let covered = o.covered_area_per_cell(grid.cell_count());
    // The rectangle [0.1, 0.6] x [0.2, 0.7] covers 0.4 x 0.3, 0.1 x 0.3, 0.4 x 0.2, 0.1 x 0.2
    // of the four cells (the cell edges at 0.5 are crossed by the jittered interior).
    let expect = [0.12, 0.03, 0.08, 0.02];
    for (c, (&got, &want)) in covered.iter().zip(&expect).enumerate() {
        assert!((got - want).abs() < 1e-13, "cell {c}: {got} vs {want}");
    }
}

#[test]
fn one_triangle_over_many_cells() {
    // A single triangle over a 50 x 40 grid: full cells, cut cells, corner cells.
    let grid = flume_grid(-1.0, 4.0, 0.0, 2.0, 50, 40).unwrap();
    let mesh = SolidMesh::new(1, vec![-0.73, 0.11, 3.91, 0.37, 1.23, 1.97], vec![0, 1, 2]).unwrap();
    let (total, o) = covered_total(&grid, &mesh);
    let exact = 0.5 * ((3.91 + 0.73) * (1.97 - 0.11) - (0.37 - 0.11) * (1.23 + 0.73));
    assert!((o.solid_area - exact).abs() < 1e-14 * exact);
    assert!(
        (total - exact).abs() < 1e-13 * exact,
        "rel {:e}",
        (total - exact).abs() / exact
    );
    // Every covered fraction is within [0, 1] to round-off (a single triangle never overlaps).
    let a = grid.cell_volume();
    for c in o.covered_area_per_cell(grid.cell_count()) {
        assert!(c >= -1e-15 && c <= a * (1.0 + 1e-12), "{c}");
    }
}

#[test]
fn case_a_dam_on_the_a2_grid() {
    // The A2 sizes: grid 325 x 80 at 2 cm over x -1..5.5, z 0..1.6; the dam 1.90 m2.
    let grid = flume_grid(-1.0, 5.5, 0.0, 1.6, 325, 80).unwrap();
    let mesh = case_a_dam(1).unwrap();
    assert_eq!(mesh.triangle_count(), 3422);
    let (total, o) = covered_total(&grid, &mesh);
    assert!(
        (o.solid_area - 1.9).abs() < 1e-12 * 1.9,
        "dam area {}",
        o.solid_area
    );
    assert!((total - 1.9).abs() < 1e-12 * 1.9, "covered {total}");
    let integral = solid_integral(&grid, &mesh, 0.41);
    assert!(
        (integral - 0.59 * 1.9).abs() < 1e-12 * 1.9,
        "integral of (1 - n) {integral}"
    );
}

#[test]
fn cells_cut_by_several_triangles() {
    // A fan of 6 triangles around (0.43, 0.57) covering the square [0.1, 0.9]^2 (split at its
    // corners and edge midpoints of the bottom and top): on a 1 x 1 grid the one cell is cut by
    // all six; on a 2 x 2 grid each cell by two to four.
    let c = [0.43, 0.57];
    let ring = [
        [0.1, 0.1],
        [0.5, 0.1],
        [0.9, 0.1],
        [0.9, 0.9],
        [0.5, 0.9],
        [0.1, 0.9],
    ];
    let mut nodes: Vec<f64> = c.to_vec();
    nodes.extend(ring.iter().flatten());
    let triangles: Vec<u32> = (0..6u32)
        .flat_map(|k| [0, 1 + k, 1 + (k + 1) % 6])
        .collect();
    let mesh = SolidMesh::new(1, nodes, triangles).unwrap();
    let one = flume_grid(0.0, 1.0, 0.0, 1.0, 1, 1).unwrap();
    let (total, _) = covered_total(&one, &mesh);
    // 0.8 x 0.8 = 0.64; round-off only.
    assert!((total - 0.64).abs() < 1e-15, "{total}");
    let four = flume_grid(0.0, 1.0, 0.0, 1.0, 2, 2).unwrap();
    let covered = Overlaps::build(&four, &mesh)
        .unwrap()
        .covered_area_per_cell(4);
    for (k, a) in covered.iter().enumerate() {
        // Each cell holds a 0.4 x 0.4 square of the solid.
        assert!((a - 0.16).abs() < 1e-15, "cell {k}: {a}");
    }
}
