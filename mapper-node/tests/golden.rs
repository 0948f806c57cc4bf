//! The mapper's results pinned bit for bit: FNV-1a hashes of the bits of every covered
//! measure, nodal total, covered integral, sum and interpolated field, in 2D and 3D, on
//! meshes that cross cell faces, the grid's boundary and an obstacle. Recorded from the
//! geometry before it was made one source for both dimensions; any change of a bit fails
//! here (a refactoring of the geometry must keep every floating-point operation and its
//! order).

use mapper_node::fixtures::{case_a_dam, dam_section, jittered_rectangle};
use mapper_node::fixtures3::{extruded, jittered_box};
use mapper_node::grid::flume_grid3;
use mapper_node::obstacle::blocked_cells;
use mapper_node::{flume_grid, NodeWeights, NodeWeights3, Obstacle, Overlaps, Overlaps3};

/// FNV-1a 64 over the little-endian bytes of the values.
fn fnv1a(values: &[f64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in v.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// A field of `components` values per cell, of both signs, different in every cell.
fn density(cells: usize, components: usize) -> Vec<f64> {
    (0..components * cells)
        .map(|k| ((k * 7919) % 1000) as f64 * 0.37 - 185.0)
        .collect()
}

/// Every result of the 2D transfers on one mesh, as one list of values.
fn results_2d(grid: &mapper_node::Grid, mesh: &mapper_node::SolidMesh) -> Vec<f64> {
    let core = Obstacle {
        x_min: -0.10,
        x_max: 0.0,
        z_min: 0.0,
        z_max: 1.0,
    };
    let cells = grid.cell_count();
    let o = Overlaps::build(grid, mesh).unwrap();
    let covered = o.covered_area_per_cell(cells);
    let d = density(cells, 2);
    let mut out = covered.clone();
    out.extend(o.nodal_totals(&d, 2).unwrap());
    out.extend(o.covered_integral(&covered, &d, 2).unwrap());
    out.extend([o.solid_area, o.inside_area, o.inside_piece_area]);
    let w = NodeWeights::build(grid, mesh, &blocked_cells(grid, &[core]));
    out.extend(w.interpolate(&density(cells, 1), 1).unwrap());
    out.extend(w.interpolate(&d, 2).unwrap());
    out
}

/// Every result of the 3D transfers on one mesh.
fn results_3d(grid: &schemas::grid::Grid3, mesh: &mapper_node::TetMesh) -> Vec<f64> {
    let cells = grid.cell_count();
    let o = Overlaps3::build(grid, mesh).unwrap();
    let covered = o.covered_volume_per_cell();
    let d = density(cells, 3);
    let mut out = covered.clone();
    out.extend(o.nodal_totals(&d, 3).unwrap());
    out.extend(o.covered_integral(&covered, &d, 3).unwrap());
    out.extend([o.solid_volume, o.inside_volume, o.inside_piece_volume]);
    // A block of cells left out, as an obstacle is.
    let blocked: Vec<bool> = (0..cells).map(|c| c % 97 < 9).collect();
    let w = NodeWeights3::build(grid, mesh, &blocked);
    out.extend(w.interpolate(&density(cells, 1), 1).unwrap());
    out.extend(w.interpolate(&d, 3).unwrap());
    out
}

#[test]
fn the_2d_transfers_keep_their_bits() {
    let a2 = flume_grid(-1.0, 5.5, 0.0, 1.6, 325, 80).unwrap();
    let dam = case_a_dam(1).unwrap();
    let fine = dam_section(1, 0.0, 1.5, 1.9, 3.4, 1.0, 99, 99).unwrap();
    // A jittered rectangle across the grid's left and top boundaries.
    let crossing = jittered_rectangle(1, -1.3, 0.7, 0.9, 1.9, 37, 23, 0.2, 7).unwrap();
    let hashes = [
        fnv1a(&results_2d(&a2, &dam)),
        fnv1a(&results_2d(&a2, &fine)),
        fnv1a(&results_2d(&a2, &crossing)),
    ];
    assert_eq!(
        hashes,
        [0xac6509c24c3209e3, 0xe7f2aa63c591fb14, 0x5d7d2b89d1c96565],
        "{hashes:#018x?}"
    );
}

#[test]
fn the_3d_transfers_keep_their_bits() {
    let grid = flume_grid3([-1.0, 5.5], [-0.1, 2.56], [0.0, 1.6], [52, 14, 16]).unwrap();
    let dam = extruded(1, &case_a_dam(1).unwrap(), 2.46, 6).unwrap();
    // A jittered box across the grid's boundaries.
    let bx = jittered_box(1, [-1.2, 0.3, 1.1], [0.4, 2.8, 1.9], [9, 7, 5], 0.2, 11).unwrap();
    let hashes = [
        fnv1a(&results_3d(&grid, &dam)),
        fnv1a(&results_3d(&grid, &bx)),
    ];
    assert_eq!(
        hashes,
        [0xe222c903f0f44120, 0xa7a48875c468ce5d],
        "{hashes:#018x?}"
    );
}
