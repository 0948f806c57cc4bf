//! The fluid's `.vti` files read back by Kitware's VTK (tests/read_vtk.py of vtk-files): the
//! cell count, and one field's values in VTK's cell order, for a 2D section and a 3D box.
//! Exact: the arrays are binary Float64.

use fluid_node::grid::Grid;
use fluid_node::pressure::PressureMethod;
use fluid_node::resistance::Hydrograph;
use fluid_node::solver::{
    Boundaries, FluidConfig, FluidSolver, Numerics, Physics, SideCondition, WallKind,
};
use vtk_files::read_back::read_back;

const SLIP: SideCondition = SideCondition::Wall(WallKind::Slip);

fn solver<const D: usize>(lower: [f64; D], upper: [f64; D], cells: [usize; D]) -> FluidSolver<D> {
    FluidSolver::new(FluidConfig {
        grid: Grid::new(lower, upper, cells).expect("grid"),
        physics: Physics::default(),
        numerics: Numerics {
            pressure_solver: PressureMethod::Multigrid,
            ..Numerics::default_for::<D>()
        },
        boundaries: Boundaries {
            left: SLIP,
            right: SLIP,
            bottom: SLIP,
            top: SideCondition::Outflow,
            front: SLIP,
            back: SLIP,
            inlet: None,
            left_outflow_above: None,
        },
        obstacles: vec![],
        hydrograph: Hydrograph::new(&[[0.0, 0.0]]).expect("hydrograph"),
    })
    .expect("solver")
}

fn path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("fluid_vtk_{}_{name}", std::process::id()))
}

#[test]
fn a_section_reads_back_in_vtk_with_every_cell_and_its_pressure() {
    let mut s = solver([0.0, 0.0], [0.5, 0.3], [5, 3]);
    // A pressure that differs in every cell, so that a transposed order would show.
    for (k, p) in s.pressure.iter_mut().enumerate() {
        *p = 1000.0 + 0.5 * k as f64;
    }
    let file = path("section.vti");
    fluid_node::vtk::write_vti(&s, &file).expect("write");
    let read = read_back("pressure", std::slice::from_ref(&file)).expect("read");
    std::fs::remove_file(&file).ok();
    assert_eq!(read[0].cells, 15);
    // One layer of points: a flat image, 6 x 4.
    assert_eq!(read[0].points, 24);
    assert_eq!(read[0].field.as_deref(), Some(s.pressure.as_slice()));
}

#[test]
fn a_box_reads_back_in_vtk_with_three_velocity_components_per_cell() {
    // A 5 x 4 x 2 box with a velocity along each axis.
    let mut s = solver([0.0, 0.0, 0.0], [0.5, 0.4, 0.2], [5, 4, 2]);
    for (a, value) in [0.1, 0.2, 0.3].into_iter().enumerate() {
        s.u[a].iter_mut().for_each(|u| *u = value);
    }
    let file = path("box.vti");
    fluid_node::vtk::write_vti(&s, &file).expect("write");
    let read = read_back("darcy_velocity", std::slice::from_ref(&file)).expect("read");
    std::fs::remove_file(&file).ok();
    assert_eq!((read[0].cells, read[0].points), (40, 6 * 5 * 3));
    assert_eq!(read[0].field.as_deref(), Some(s.cell_velocity().as_slice()));
}
