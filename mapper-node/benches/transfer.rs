//! Time per transfer, both directions, at the sizes: a 100,000-cell grid with a
//! 10,000-node mesh, and the A2 sizes (grid 325 x 80 at 2 cm, the Case A dam in 1,800 nodes
//! and 3,422 triangles). Prints the median and the minimum of repeated runs, and the
//! accuracy figures of the same transfers.
//!
//!     CARGO_TARGET_DIR=/work/target-mapper cargo bench -p mapper-node --no-default-features --bench transfer

use mapper_node::fixtures::{dam_section, Rng};
use mapper_node::obstacle::blocked_cells;
use mapper_node::sum::sum;
use mapper_node::{flume_grid, Grid, Mapper, NodeWeights, Overlaps, SolidMesh};
use schemas::{Field, IndexField, Location, Model, Value};
use std::hint::black_box;
use std::time::Instant;

/// Median and minimum of `runs` timings of `f` [ms], after one warm-up run.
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
    println!("  {what:<58} median {median:8.3} ms   min {min:8.3} ms");
}

fn case(name: &str, grid: Grid, mesh: SolidMesh, runs: usize) {
    println!(
        "{name}: grid {} x {} = {} cells, mesh {} nodes, {} triangles",
        grid.cells[0],
        grid.cells[1],
        grid.cell_count(),
        mesh.node_count(),
        mesh.triangle_count()
    );
    let mut rng = Rng::new(11);
    let pressure: Vec<f64> = (0..grid.cell_count())
        .map(|_| rng.range(0.0, 2e4))
        .collect();
    let darcy: Vec<f64> = (0..2 * grid.cell_count())
        .map(|_| rng.range(-500.0, 500.0))
        .collect();
    let open = vec![false; grid.cell_count()];
    let blocked = blocked_cells(&grid, &[]);

    // Checking a mesh as it arrives (indices, orientation).
    report(
        "mesh check: SolidMesh::new (nodes moved or remeshed)",
        time(runs, || {
            SolidMesh::new(
                mesh.version(),
                mesh.nodes().to_vec(),
                mesh.triangles().to_vec(),
            )
        }),
    );

    // Solid to fluid.
    // Into the buffers of the previous build, as the component does.
    let mut overlaps = Overlaps::build(&grid, &mesh).unwrap();
    report(
        "solid->fluid: clip all triangles (mesh changed)",
        time(runs, || overlaps.rebuild(&grid, &mesh)),
    );
    report("solid->fluid: porosity from cached overlaps", {
        // Reused buffers, as in the component.
        let (mut covered, mut porosity) = (Vec::new(), Vec::new());
        time(runs, || {
            overlaps.covered_area_into(grid.cell_count(), &mut covered);
            let a = grid.cell_volume();
            porosity.clear();
            porosity.extend(covered.iter().map(|c| 1.0 - (c / a).clamp(0.0, 1.0) * 0.59));
            porosity.len()
        })
    });

    // Fluid to solid.
    let mut weights = NodeWeights::build(&grid, &mesh, &open);
    report(
        "fluid->solid: node stencils (mesh changed)",
        time(runs, || weights.rebuild(&grid, &mesh, &blocked)),
    );
    report(
        "fluid->solid: pressure + Darcy force, consistent",
        time(runs, || {
            (
                weights.interpolate(&pressure, 1).unwrap(),
                weights.interpolate(&darcy, 2).unwrap(),
            )
        }),
    );
    report(
        "fluid->solid: Darcy force, conservative nodal totals",
        time(runs, || overlaps.nodal_totals(&darcy, 2).unwrap()),
    );

    // The component, as a coupling step uses it: nodes moved (same version), porosity, fluid
    // fields in, the three nodal fields out.
    let mut mapper = Mapper::new();
    let params = serde_json::json!({ "grid": schemas::grid::GridParams::from(&grid), "solid_porosity": 0.41 });
    mapper.instantiate(&params).unwrap();
    let tri = Value::Indices(IndexField {
        location: Location::SolidTriangles,
        mesh_version: mesh.version(),
        components: 3,
        data: mesh.triangles().to_vec(),
    });
    let nodes_at = |shift: f64| {
        let data = mesh
            .nodes()
            .iter()
            .enumerate()
            .map(|(k, &v)| if k % 2 == 0 { v + shift } else { v })
            .collect();
        Value::Field(Field::vector(Location::SolidNodes, mesh.version(), 2, data))
    };
    mapper.set("solid_nodes", nodes_at(0.0)).unwrap();
    mapper.set("solid_triangles", tri).unwrap();
    let p_field = Value::Field(Field::scalar(Location::GridCells, 0, pressure.clone()));
    let d_field = Value::Field(Field::vector(Location::GridCells, 0, 2, darcy.clone()));
    let mut step = 0;
    let nodal_names = [
        "node_pressure",
        "node_darcy_force",
        "node_darcy_force_total",
    ];
    report(
        "component: moved nodes + porosity (solid->fluid)",
        time(runs, || {
            step += 1;
            mapper
                .set("solid_nodes", nodes_at(1e-6 * step as f64))
                .unwrap();
            mapper.get("porosity").unwrap()
        }),
    );
    report(
        "component: fluid fields + 3 nodal fields (fluid->solid)",
        time(runs, || {
            mapper.set("fluid_pressure", p_field.clone()).unwrap();
            mapper.set("fluid_darcy_force", d_field.clone()).unwrap();
            nodal_names.map(|n| mapper.get(n).unwrap())
        }),
    );
    report(
        "component: same mesh again + porosity (rigid solid)",
        time(runs, || {
            mapper
                .set("solid_nodes", nodes_at(1e-6 * step as f64))
                .unwrap();
            mapper.get("porosity").unwrap()
        }),
    );

    // Accuracy of the same transfers.
    let covered = overlaps.covered_area_per_cell(grid.cell_count());
    let total = sum(covered.iter().copied());
    let nodal = overlaps.nodal_totals(&darcy, 2).unwrap();
    let integral = overlaps.covered_integral(&covered, &darcy, 2).unwrap();
    let sx = sum(nodal.iter().step_by(2).copied());
    let sz = sum(nodal.iter().skip(1).step_by(2).copied());
    let scale: f64 = covered
        .iter()
        .enumerate()
        .map(|(c, a)| a * darcy[2 * c].abs().max(darcy[2 * c + 1].abs()))
        .sum();
    println!(
        "  accuracy: {} pieces; covered area {total:.15} m2, solid area {:.15} m2, relative difference {:.2e}",
        overlaps.pieces(),
        overlaps.solid_area,
        (total - overlaps.solid_area).abs() / overlaps.solid_area
    );
    println!(
        "  accuracy: conservative Darcy totals, |sum - integral| / integral of |D|: x {:.2e}, z {:.2e}",
        (sx - integral[0]).abs() / scale,
        (sz - integral[1]).abs() / scale
    );
    for name in [
        "covered_area",
        "solid_area",
        "clamped_area",
        "clip_area_error",
        "darcy_force_total_error",
        "rebuilds",
    ] {
        println!("  component {name} = {:?}", mapper.get(name).unwrap());
    }
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` does not, and a few runs there
    // keep that check quick. MAPPER_BENCH_RUNS overrides the count (more runs give the minimum
    // a better chance on a shared machine).
    let default_runs = if std::env::args().any(|a| a == "--bench") {
        51
    } else {
        3
    };
    let runs = std::env::var("MAPPER_BENCH_RUNS")
        .ok()
        .and_then(|r| r.parse::<usize>().ok())
        .unwrap_or(default_runs)
        .max(1);
    let a2 = flume_grid(-1.0, 5.5, 0.0, 1.6, 325, 80).unwrap();
    case(
        "A2 sizes",
        a2,
        dam_section(1, 0.0, 1.5, 1.9, 3.4, 1.0, 59, 29).unwrap(),
        runs,
    );
    let big = flume_grid(-1.0, 5.5, 0.0, 1.6, 500, 200).unwrap();
    case(
        "100,000 cells x 10,000 nodes",
        big,
        dam_section(1, 0.0, 1.5, 1.9, 3.4, 1.0, 99, 99).unwrap(),
        runs,
    );
}
