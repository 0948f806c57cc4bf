//! The fluid fields as a legacy VTK file (STRUCTURED_POINTS, cell data) for ParaView.
//! Hand-written, ASCII: no extra dependency, readable by ParaView, VisIt and meshio.

use crate::solver::FluidSolver;
use std::io::Write;

/// Write porosity, wet fraction, pressure and the cell-centred Darcy velocity.
pub fn write_legacy_vtk(s: &FluidSolver, path: &std::path::Path) -> std::io::Result<()> {
    let g = s.grid();
    let [nx, nz] = g.cells;
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        w,
        "# vtk DataFile Version 3.0\nfluid-node fields\nASCII\nDATASET STRUCTURED_POINTS"
    )?;
    // x along the flume, y = z (up), one layer across.
    writeln!(w, "DIMENSIONS {} {} 1", nx + 1, nz + 1)?;
    writeln!(w, "ORIGIN {} {} 0", g.origin[0], g.origin[1])?;
    writeln!(w, "SPACING {} {} 1", g.spacing[0], g.spacing[1])?;
    writeln!(w, "CELL_DATA {}", nx * nz)?;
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
    for k in 0..nx * nz {
        writeln!(w, "{:e} {:e} 0", v[2 * k], v[2 * k + 1])?;
    }
    w.flush()
}
