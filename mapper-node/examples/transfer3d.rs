//! Time of the 3D transfers at the A1 size: the Case A section (3,422 triangles, the
//! source's PFEM size) extruded across the 2.46 m flume in `LAYERS` layers (default 62,
//! 4 cm), on the A1 flume at 4 cm cells (163 x 62 x 40 = 404,240 cells). Prints the median
//! and minimum of `MAPPER_BENCH_RUNS` runs (default 5) after one warm-up, and the accuracy.
//!
//!     cargo run --release -p mapper-node --no-default-features --example transfer3d
//!     RAYON_NUM_THREADS=1 cargo run ...     # one core

use mapper_node::fixtures::{case_a_dam, Rng};
use mapper_node::fixtures3::extruded;
use mapper_node::overlap3::porosity_from_covered;
use mapper_node::sum::sum;
use mapper_node::{flume_grid3, NodeWeights3, Overlaps3, TetMesh};
use std::hint::black_box;
use std::time::Instant;

fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, f64) {
    black_box(f());
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            black_box(f());
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[runs / 2], t[0])
}

fn report(what: &str, (median, min): (f64, f64)) {
    println!("  {what:<52} median {median:9.2} ms   min {min:9.2} ms");
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let env = |k: &str, d: usize| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let runs = env("MAPPER_BENCH_RUNS", 5).max(1);
    let layers = env("LAYERS", 62).max(1);
    let grid = flume_grid3([-1.0, 5.5], [0.0, 2.46], [0.0, 1.6], [163, 62, 40])?;
    let mesh = extruded(1, &case_a_dam(1)?, 2.46, layers)?;
    println!(
        "A1 3D: grid {:?} = {} cells, mesh {} nodes, {} tetrahedra, {} threads",
        grid.cells,
        grid.cell_count(),
        mesh.node_count(),
        mesh.tet_count(),
        rayon::current_num_threads()
    );
    report(
        "mesh check: TetMesh::new",
        time(runs, || {
            TetMesh::new(1, mesh.nodes().to_vec(), mesh.tets().to_vec())
        }),
    );
    let mut overlaps = Overlaps3::build(&grid, &mesh)?;
    report(
        "solid->fluid: clip all tetrahedra (mesh changed)",
        time(runs, || overlaps.rebuild(&grid, &mesh)),
    );
    let mut covered = Vec::new();
    report(
        "solid->fluid: porosity from cached overlaps",
        time(runs, || {
            overlaps.covered_volume_into(&mut covered);
            porosity_from_covered(&covered, grid.cell_volume(), 0.41)
        }),
    );
    let mut weights = NodeWeights3::default();
    report(
        "fluid->solid: node stencils (mesh changed)",
        time(runs, || weights.rebuild(&grid, &mesh, &[])),
    );
    let mut rng = Rng::new(11);
    let pressure: Vec<f64> = (0..grid.cell_count())
        .map(|_| rng.range(0.0, 2e4))
        .collect();
    let darcy: Vec<f64> = (0..3 * grid.cell_count())
        .map(|_| rng.range(-500.0, 500.0))
        .collect();
    report(
        "fluid->solid: pressure + Darcy force, consistent",
        time(runs, || {
            (
                weights.interpolate(&pressure, 1),
                weights.interpolate(&darcy, 3),
            )
        }),
    );
    report(
        "fluid->solid: conservative nodal totals",
        time(runs, || overlaps.nodal_totals(&darcy, 3)),
    );

    overlaps.covered_volume_into(&mut covered);
    let exact = 1.9 * 2.46;
    let total = sum(covered.iter().copied());
    let (_, _, clamped) = porosity_from_covered(&covered, grid.cell_volume(), 0.41);
    let nodal = overlaps.nodal_totals(&darcy, 3)?;
    let integral = overlaps.covered_integral(&covered, &darcy, 3)?;
    // The density is at most 500 N/m3 in magnitude: its integral of |D| is below 500 V.
    let scale = 500.0 * total;
    let force_error = (0..3)
        .map(|d| (sum((0..mesh.node_count()).map(|k| nodal[3 * k + d])) - integral[d]).abs())
        .fold(0.0, f64::max)
        / scale;
    println!(
        "  pieces {}, covered volume {total:.15} m3 (exact {exact}), relative error {:.1e}, \
         clamped {clamped:.1e} m3, nodal force total error {force_error:.1e} (of 500 N/m3 x V)",
        overlaps.pieces(),
        (total - exact).abs() / exact
    );
    Ok(())
}
