//! Same inputs, same bytes: the parallel clipping is joined in mesh order and its
//! compensated sums are combined in a fixed order, whatever the number of threads.

use mapper_node::fixtures::dam_section;
use mapper_node::{flume_grid, Grid, Overlaps};

fn fingerprint(grid: &Grid, o: &Overlaps, cells: usize) -> Vec<u64> {
    let density: Vec<f64> = (0..2 * cells)
        .map(|k| ((k * 7919) % 1000) as f64 - 500.0)
        .collect();
    let mut bits: Vec<u64> = o
        .covered_area_per_cell(grid.cell_count())
        .iter()
        .map(|v| v.to_bits())
        .collect();
    bits.extend(
        o.nodal_totals(&density, 2)
            .unwrap()
            .iter()
            .map(|v| v.to_bits()),
    );
    bits.extend([o.solid_area, o.inside_area, o.inside_piece_area].map(f64::to_bits));
    bits
}

#[test]
fn thread_count_determinism() {
    let grid = flume_grid(-1.0, 5.5, 0.0, 1.6, 500, 200).unwrap();
    // 19,602 triangles: 20 parallel chunks.
    let mesh = dam_section(1, 0.0, 1.5, 1.9, 3.4, 1.0, 99, 99).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let o = Overlaps::build(&grid, &mesh).unwrap();
            fingerprint(&grid, &o, grid.cell_count())
        })
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
    assert_eq!(one, run(2), "a second run with the same threads");
}

#[test]
fn rebuilding_in_old_buffers_gives_the_same_bytes() {
    let grid = flume_grid(-1.0, 5.5, 0.0, 1.6, 325, 80).unwrap();
    let big = dam_section(1, 0.0, 1.5, 1.9, 3.4, 1.0, 99, 99).unwrap();
    let small = dam_section(2, 0.2, 1.4, 1.8, 3.0, 0.8, 59, 29).unwrap();
    // Buffers sized for the big mesh, refilled with the small one (fewer chunks, fewer pieces).
    let mut reused = Overlaps::build(&grid, &big).unwrap();
    reused.rebuild(&grid, &small).unwrap();
    let fresh = Overlaps::build(&grid, &small).unwrap();
    assert_eq!(reused.pieces(), fresh.pieces());
    assert_eq!(
        fingerprint(&grid, &reused, grid.cell_count()),
        fingerprint(&grid, &fresh, grid.cell_count())
    );
}
