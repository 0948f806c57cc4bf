//! The run's fields as VTK files for ParaView, through the workspace's one VTK writer
//! ([`vtk_files`]): the fluid grid as ImageData (`.vti`, cell data), the solid mesh as an
//! UnstructuredGrid (`.vtu`), each series with a `.pvd` collection. The 2D section x-z maps
//! to VTK's x-y; a 3D case is written as it is (x, y, z), its rockfill as tetrahedra.

use crate::report::EndFields;
use schemas::grid::{Grid2, Grid3};
use schemas::{Location, Value};
use std::collections::BTreeMap;
use std::path::Path;
pub use vtk_files::{write_collection, VtkError};
use vtk_files::{CellKind, Field, Image, Mesh};

/// The fields of `fields` at `location` with `entries` values each, as VTK arrays (a 2D
/// vector padded to three components).
fn arrays(
    fields: &BTreeMap<String, Value>,
    location: Location,
    entries: usize,
    skip: &str,
) -> Vec<Field> {
    fields
        .iter()
        .filter(|(name, _)| name.as_str() != skip)
        .filter_map(|(name, v)| v.as_field().map(|f| (name, f)))
        .filter(|(_, f)| f.location == location && f.entries() == entries)
        .map(|(name, f)| match f.components {
            1 => Field::scalars(name, f.data.clone()),
            c => Field::vectors(name, c as usize, &f.data),
        })
        .collect()
}

/// Write the 2D fluid grid's cell fields to `path` (`.vti`).
pub fn write_fluid(
    path: &Path,
    grid: &Grid2,
    fields: &BTreeMap<String, Value>,
) -> Result<(), VtkError> {
    let image = Image::from_axes(grid.cells, grid.origin, grid.spacing);
    let cells = arrays(fields, Location::GridCells, image.cell_count(), "");
    vtk_files::write_image(path, &image, &cells)
}

/// Write the 3D fluid grid's cell fields to `path` (`.vti`): the fluid's cell order (x
/// fastest, then y, then z) is VTK's own.
pub fn write_fluid3(
    path: &Path,
    grid: &Grid3,
    fields: &BTreeMap<String, Value>,
) -> Result<(), VtkError> {
    let image = Image::from_axes(grid.cells, grid.origin, grid.spacing);
    let cells = arrays(fields, Location::GridCells, grid.cell_count(), "");
    vtk_files::write_image(path, &image, &cells)
}

/// Write the solid mesh (`nodes` and `triangles`, or `tetrahedra` in 3D) with its node and
/// element fields to `path` (`.vtu`). `Ok(false)`: the fields hold no mesh, nothing written.
pub fn write_solid(path: &Path, fields: &BTreeMap<String, Value>) -> Result<bool, VtkError> {
    let Some(nodes) = fields.get("nodes").and_then(Value::as_field) else {
        return Ok(false);
    };
    let (cells, kind, cell_location) = match fields.get("tetrahedra") {
        Some(t) => (
            t.as_indices(),
            CellKind::Tetrahedron,
            Location::SolidTetrahedra,
        ),
        None => (
            fields.get("triangles").and_then(Value::as_indices),
            CellKind::Triangle,
            Location::SolidTriangles,
        ),
    };
    let Some(cells) = cells else {
        return Ok(false);
    };
    let points: Vec<[f64; 3]> = match nodes.components {
        3 => nodes.data.chunks(3).map(|p| [p[0], p[1], p[2]]).collect(),
        _ => nodes.data.chunks(2).map(|p| [p[0], p[1], 0.0]).collect(),
    };
    let mesh = Mesh {
        points,
        connectivity: cells.data.iter().map(|&i| i as usize).collect(),
        kind,
    };
    let point_fields = arrays(fields, Location::SolidNodes, nodes.entries(), "nodes");
    let cell_fields = arrays(fields, cell_location, mesh.cell_count(), "");
    vtk_files::write_mesh(path, &mesh, &point_fields, &cell_fields)?;
    Ok(true)
}

/// The fields at the end of a run, as `vtk/fluid_end.vti`, `vtk/solid_end.vtu` and their `.pvd`.
pub fn write_end_fields(dir: &Path, f: &EndFields, t: f64) -> Result<(), VtkError> {
    if f.fluid.is_empty() && f.solid.is_empty() {
        return Ok(());
    }
    std::fs::create_dir_all(dir).map_err(|e| VtkError::Write {
        path: dir.to_path_buf(),
        cause: e.to_string(),
    })?;
    if !f.fluid.is_empty() {
        let path = dir.join("fluid_end.vti");
        let written = match (&f.grid, &f.grid3) {
            (_, Some(grid)) => write_fluid3(&path, grid, &f.fluid).map(|()| true),
            (Some(grid), None) => write_fluid(&path, grid, &f.fluid).map(|()| true),
            (None, None) => Ok(false),
        }?;
        if written {
            write_collection(&dir.join("fluid.pvd"), &[(t, "fluid_end.vti".into())])?;
        }
    }
    if write_solid(&dir.join("solid_end.vtu"), &f.solid)? {
        write_collection(&dir.join("solid.pvd"), &[(t, "solid_end.vtu".into())])?;
    }
    Ok(())
}
