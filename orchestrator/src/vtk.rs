//! VTK XML files for ParaView: the fluid grid as ImageData (cell data), the solid mesh as an
//! UnstructuredGrid, each with a `.pvd` collection. The 2D section x-z maps to VTK's x-y; a
//! 3D case is written as it is (x, y, z), its rockfill as tetrahedra.

use crate::report::EndFields;
use schemas::grid::{Grid2, Grid3};
use schemas::{Location, Value};
use std::fmt::Write as _;
use std::path::Path;

fn data_array(out: &mut String, name: &str, comps: usize, data: &[f64]) {
    // VTK vectors have 3 components: (x, z) -> (x, y, 0).
    let vtk_comps = if comps == 2 { 3 } else { comps };
    let _ = writeln!(out, "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{vtk_comps}\" format=\"ascii\">");
    for chunk in data.chunks(comps.max(1)) {
        for v in chunk {
            let _ = write!(out, "{v:e} ");
        }
        if comps == 2 {
            out.push_str("0 ");
        }
    }
    out.push_str("\n</DataArray>\n");
}

/// Errors of writing the VTK files.
#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    #[error("{path}: {cause}")]
    Io { path: String, cause: std::io::Error },
}

/// Write `text` (a `.vti`, `.vtu` or `.pvd`) to `path`.
pub fn write_text(path: &Path, text: &str) -> Result<(), VtkError> {
    std::fs::write(path, text).map_err(|cause| VtkError::Io {
        path: path.display().to_string(),
        cause,
    })
}

/// A ParaView collection (`.pvd`) of `files` (time \[s\], file name beside the collection).
pub fn write_collection(path: &Path, files: &[(f64, String)]) -> Result<(), VtkError> {
    collection(path, files).map_err(|cause| VtkError::Io {
        path: path.display().to_string(),
        cause,
    })
}

fn collection(path: &Path, files: &[(f64, String)]) -> std::io::Result<()> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
    );
    for (t, f) in files {
        let _ = writeln!(s, "<DataSet timestep=\"{t}\" part=\"0\" file=\"{f}\"/>");
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    std::fs::write(path, s)
}

pub fn fluid_vti(grid: &Grid2, fields: &std::collections::BTreeMap<String, Value>) -> String {
    let dx = grid.spacing[0];
    let dz = grid.spacing[1];
    let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    let _ = writeln!(
        s,
        "<ImageData WholeExtent=\"0 {nx} 0 {nz} 0 0\" Origin=\"{} {} 0\" Spacing=\"{dx} {dz} 1\">\n<Piece Extent=\"0 {nx} 0 {nz} 0 0\">\n<CellData>",
        grid.origin[0],
        grid.origin[1],
        nx = grid.cells[0],
        nz = grid.cells[1]
    );
    for (name, v) in fields {
        if let Some(f) = v.as_field() {
            if f.location == Location::GridCells && f.entries() == grid.cells[0] * grid.cells[1] {
                data_array(&mut s, name, f.components as usize, &f.data);
            }
        }
    }
    s.push_str("</CellData>\n</Piece>\n</ImageData>\n</VTKFile>\n");
    s
}

/// The 3D fluid grid as ImageData: cell index i + nx (k + ny j) is VTK's own cell order.
pub fn fluid_vti3(grid: &Grid3, fields: &std::collections::BTreeMap<String, Value>) -> String {
    let [nx, ny, nz] = grid.cells;
    let [dx, dy, dz] = grid.spacing;
    let [x0, y0, z0] = grid.origin;
    let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    let _ = writeln!(
        s,
        "<ImageData WholeExtent=\"0 {nx} 0 {ny} 0 {nz}\" Origin=\"{x0} {y0} {z0}\" Spacing=\"{dx} {dy} {dz}\">\n<Piece Extent=\"0 {nx} 0 {ny} 0 {nz}\">\n<CellData>"
    );
    for (name, v) in fields {
        if let Some(f) = v.as_field() {
            if f.location == Location::GridCells && f.entries() == grid.cell_count() {
                data_array(&mut s, name, f.components as usize, &f.data);
            }
        }
    }
    s.push_str("</CellData>\n</Piece>\n</ImageData>\n</VTKFile>\n");
    s
}

pub fn solid_vtu(fields: &std::collections::BTreeMap<String, Value>) -> Option<String> {
    let nodes = fields.get("nodes")?.as_field()?;
    // A 3D rockfill is tetrahedra (VTK_TETRA 10), a 2D one triangles (VTK_TRIANGLE 5).
    let (tris, per_cell, vtk_type, cell_location) = match fields.get("tetrahedra") {
        Some(t) => (t.as_indices()?, 4, "10 ", Location::SolidTetrahedra),
        None => (
            fields.get("triangles")?.as_indices()?,
            3,
            "5 ",
            Location::SolidTriangles,
        ),
    };
    let n_nodes = nodes.entries();
    let n_tris = tris.data.len() / per_cell;
    let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{n_nodes}\" NumberOfCells=\"{n_tris}\">\n<Points>"
    );
    data_array(&mut s, "Points", nodes.components as usize, &nodes.data);
    s.push_str(
        "</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n",
    );
    for i in &tris.data {
        let _ = write!(s, "{i} ");
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for k in 1..=n_tris {
        let _ = write!(s, "{} ", per_cell * k);
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    s.push_str(&vtk_type.repeat(n_tris));
    s.push_str("\n</DataArray>\n</Cells>\n<PointData>\n");
    for (name, v) in fields {
        if let Some(f) = v.as_field() {
            if name != "nodes" && f.location == Location::SolidNodes && f.entries() == n_nodes {
                data_array(&mut s, name, f.components as usize, &f.data);
            }
        }
    }
    s.push_str("</PointData>\n<CellData>\n");
    for (name, v) in fields {
        if let Some(f) = v.as_field() {
            if f.location == cell_location && f.entries() == n_tris {
                data_array(&mut s, name, f.components as usize, &f.data);
            }
        }
    }
    s.push_str("</CellData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    Some(s)
}

/// The fields at the end of a run, as `vtk/fluid_end.vti`, `vtk/solid_end.vtu` and their `.pvd`.
pub fn write_end_fields(dir: &Path, f: &EndFields, t: f64) -> std::io::Result<()> {
    if f.fluid.is_empty() && f.solid.is_empty() {
        return Ok(());
    }
    std::fs::create_dir_all(dir)?;
    let fluid = match (&f.grid, &f.grid3) {
        (_, Some(grid)) => Some(fluid_vti3(grid, &f.fluid)),
        (Some(grid), None) => Some(fluid_vti(grid, &f.fluid)),
        (None, None) => None,
    };
    if let Some(vti) = fluid.filter(|_| !f.fluid.is_empty()) {
        std::fs::write(dir.join("fluid_end.vti"), vti)?;
        collection(&dir.join("fluid.pvd"), &[(t, "fluid_end.vti".into())])?;
    }
    if let Some(vtu) = solid_vtu(&f.solid) {
        std::fs::write(dir.join("solid_end.vtu"), vtu)?;
        collection(&dir.join("solid.pvd"), &[(t, "solid_end.vtu".into())])?;
    }
    Ok(())
}
