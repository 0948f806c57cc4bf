//! A 3D case end to end over the bus: Case A1 on a coarse grid, its rockfill extruded across
//! the flume and held rigid. Uniform across the width (rigid dam extruded, the inlet across
//! the whole upstream wall, slip side walls), the 3D water is the 2D water: every sensor
//! line's heads are the 2D case's heads and the flows are the 2D ones times the width. That
//! holds only if the fluid, the mapper (tetrahedra clipped against the cells), the solid
//! (the extruded mesh) and the orchestrator (grid, sensors, connections) all do 3D right.

mod common;
use common::{run_orchestrator, summary};
use std::collections::BTreeMap;
use std::path::Path;
use vtk_files::read_back::read_back;

const WIDTH: f64 = 2.46;

/// 10 cm cells (65 x 16 in x-z, 3 across), a coarse section mesh, 25 s of filling (the
/// seepage reaches the first sensors).
fn coarse(three_d: bool) -> Vec<String> {
    let mut set: Vec<String> = [
        "grid.nx=65",
        "grid.nz=16",
        "solid.target_triangles=400",
        "case.end_time=25.0",
        // The 2D case's solver, so that the two differ by round-off only.
        "fluid.pressure_solver=\"cholesky\"",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    if three_d {
        set.extend(["grid.ny=3".into(), "solid.extrusion.layers=3".into()]);
    }
    set
}

fn run(case: &str, set: &[String], out: &Path) {
    let case = common::workspace_root().join("cases").join(case);
    let mut args = vec![
        "run".to_string(),
        case.display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--quiet".into(),
    ];
    for s in set {
        args.extend(["--set".into(), s.clone()]);
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = run_orchestrator(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The columns of timeseries.csv by header.
fn series(dir: &Path) -> BTreeMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut cols: BTreeMap<String, Vec<f64>> = header.iter().map(|h| (h.clone(), vec![])).collect();
    for line in lines {
        for (h, v) in header.iter().zip(line.split(',')) {
            cols.get_mut(h).unwrap().push(v.parse().unwrap_or(f64::NAN));
        }
    }
    cols
}

#[test]
fn a1_in_3d_uniform_across_the_flume_is_the_2d_answer_on_every_sensor_line() {
    let dir = tempfile::tempdir().unwrap();
    let (out2, out3) = (dir.path().join("2d"), dir.path().join("3d"));
    run("a1.toml", &coarse(false), &out2);
    run("a1_3d.toml", &coarse(true), &out3);
    let (s2, s3) = (series(&out2), series(&out3));
    assert_eq!(s2["time_s"], s3["time_s"]);
    let rows = s2["time_s"].len();
    assert_eq!(rows, 251, "a row at the start and after each coupling step");

    // The water filled the reservoir and reached the dam: the comparison is not of zeros.
    let inflow2 = *s2["inflow_m3"].last().unwrap();
    // timeseries.csv has 10 significant digits: 1e-9 relative is its resolution.
    assert!(
        (inflow2 - 0.02546 / WIDTH * 25.0).abs() < 1e-9 * inflow2,
        "{inflow2}"
    );
    for q in ["inflow_m3", "outflow_m3", "stored_m3"] {
        for (a, b) in s2[q].iter().zip(&s3[q]) {
            // 3D volumes are the whole flume's, 2D volumes per metre of width.
            assert!(
                (b - a * WIDTH).abs() <= 1e-9 * (a * WIDTH).abs().max(1e-3),
                "{q}: 3D {b} against 2D {a} x W"
            );
        }
    }
    let mut compared = 0;
    let mut wet = 0;
    for (name, h2) in s2.iter().filter(|(n, _)| n.starts_with("head_x")) {
        let x = &name["head_".len()..];
        for y in ["0.04", "1.23", "2.42"] {
            let h3 = &s3[&format!("head_y{y}{x}")];
            for (k, (a, b)) in h2.iter().zip(h3).enumerate() {
                assert!(
                    (a - b).abs() < 1e-9,
                    "{name} at y = {y} m, row {k}: 3D {b} m against 2D {a} m"
                );
                wet += usize::from(*a > 1e-3);
                compared += 1;
            }
        }
    }
    assert_eq!(compared, 16 * 3 * rows);
    assert!(wet > 0, "some sensor is wet within 25 s");
    let balance = s3["water_balance_error"].last().unwrap().abs();
    assert!(balance < 1e-9, "{balance}");

    // The 3D outputs: 10 fluid steps per solid step, the sensors' lines, 3D VTK.
    let s = summary(&out3);
    assert_eq!(s["status"], "completed");
    assert_eq!(s["coupling"]["solid_steps"], 250);
    assert_eq!(s["coupling"]["fluid_steps"], 2500);
    assert_eq!(s["sensors"][17]["y_m"], 1.23);
    assert!(summary(&out2)["sensors"][0].get("y_m").is_none());
    // The end fields as VTK and meshio read them: the 65 x 3 x 16 grid's pressure in every
    // cell; the rockfill as tetrahedra.
    let fluid = read_back("pressure", &[out3.join("vtk/fluid.pvd")]).unwrap();
    assert_eq!(
        (fluid[0].cells, fluid[0].points),
        (65 * 3 * 16, 66 * 4 * 17),
        "3D ImageData"
    );
    assert_eq!(fluid[0].field.as_ref().map(Vec::len), Some(65 * 3 * 16));
    let solid = read_back("effective_pressure", &[out3.join("vtk/solid_end.vtu")]).unwrap();
    assert_eq!(
        solid[0].cell_types.as_deref(),
        Some(&["tetra".to_string()][..])
    );
    assert_eq!(solid[0].field.as_ref().map(Vec::len), Some(solid[0].points));
    let profiles = std::fs::read_to_string(out3.join("plots/pressure_head_profiles.csv")).unwrap();
    assert!(profiles.starts_with("time_s,discharge_l_s,sensor,x_m,y_m,"));
}
