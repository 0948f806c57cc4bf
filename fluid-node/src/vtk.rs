//! The fluid fields as a legacy VTK file (STRUCTURED_POINTS, cell data) for ParaView.
//! Hand-written, ASCII: no extra dependency, readable by ParaView, VisIt and meshio.

use crate::solver::FluidSolver;
use std::io::Write;

/// Write porosity, wet fraction, pressure and the cell-centred Darcy velocity, from a 2D
/// solver (the section in the VTK x-y plane, one layer: x along the flume, VTK y = z up)
/// or a 3D one (x, y, z as they are).
pub fn write_legacy_vtk<const D: usize>(
    s: &FluidSolver<D>,
    path: &std::path::Path,
) -> std::io::Result<()> {
    let g = s.grid();
    let ncell = g.cell_count();
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        w,
        "# vtk DataFile Version 3.0\nfluid-node fields\nASCII\nDATASET STRUCTURED_POINTS"
    )?;
    // Points per axis, origin and spacing as three VTK axes (a 2D section gets one layer).
    let axis = |a: usize| -> (usize, f64, f64) {
        if a < D {
            (g.cells[a] + 1, g.origin[a], g.spacing[a])
        } else {
            (1, 0.0, 1.0)
        }
    };
    let (p0, o0, d0) = axis(0);
    let (p1, o1, d1) = axis(1);
    let (p2, o2, d2) = axis(2);
    writeln!(w, "DIMENSIONS {p0} {p1} {p2}")?;
    writeln!(w, "ORIGIN {o0} {o1} {o2}")?;
    writeln!(w, "SPACING {d0} {d1} {d2}")?;
    writeln!(w, "CELL_DATA {ncell}")?;
    for (name, data) in [
        ("porosity", &s.porosity),
        ("wet_fraction", &s.fraction),
        ("pressure", &s.pressure),
    ] {
        writeln!(w, "SCALARS {name} double 1\nLOOKUP_TABLE default")?;
        for v in data.iter() {
            writeln!(w, "{v:e}")?;
        }
    }
    let v = s.cell_velocity();
    writeln!(w, "VECTORS darcy_velocity double")?;
    for k in 0..ncell {
        if D == 3 {
            writeln!(w, "{:e} {:e} {:e}", v[3 * k], v[3 * k + 1], v[3 * k + 2])?;
        } else {
            writeln!(w, "{:e} {:e} 0", v[D * k], v[D * k + 1])?;
        }
    }
    w.flush()
}
