//! The fluid fields as a VTK ImageData file (`.vti`, cell data) for ParaView, through the
//! workspace's one VTK writer ([`vtk_files`]).

use crate::solver::FluidSolver;
use std::path::Path;
use vtk_files::{Field, Image, VtkError};

/// Write porosity, wet fraction, pressure \[Pa\] and the cell-centred Darcy velocity \[m/s\]
/// of a 2D solver (the section in the VTK x-y plane, flat in VTK z: x along the flume,
/// VTK y = z up) or a 3D one (x, y, z as they are) to `path` (`.vti`).
pub fn write_vti<const D: usize>(s: &FluidSolver<D>, path: &Path) -> Result<(), VtkError> {
    let g = s.grid();
    let image = Image::from_axes(g.cells, g.origin, g.spacing);
    let fields = [
        Field::scalars("porosity", s.porosity.clone()),
        Field::scalars("wet_fraction", s.fraction.clone()),
        Field::scalars("pressure", s.pressure.clone()),
        Field::vectors("darcy_velocity", D, &s.cell_velocity()),
    ];
    vtk_files::write_image(path, &image, &fields)
}
