//! The body as a VTK UnstructuredGrid file (`.vtu`) for ParaView and meshio, through the
//! workspace's one VTK writer ([`vtk_files`]): points, triangles (tetrahedra in 3D), and the
//! nodal and element fields of the component.

use crate::body::Body;
use crate::component::Rigid3d;
use std::path::Path;
use vtk_files::{CellKind, Field, Mesh, VtkError};

/// Write the 2D body's current state to `path`: node velocity \[m/s\], displacement \[m\],
/// effective and water pressure \[Pa\]; element apparent viscosity \[Pa s\] and yielded (0/1).
pub fn write_vtu(body: &Body, path: &Path) -> Result<(), VtkError> {
    let mesh = Mesh::from_points(
        &body.nodes,
        body.triangles.iter().flatten().copied().collect(),
        CellKind::Triangle,
    );
    let flat = |v: &[[f64; 2]]| v.iter().flatten().copied().collect::<Vec<f64>>();
    let points = [
        Field::vectors("velocity", 2, &flat(&body.velocity)),
        Field::vectors("displacement", 2, &flat(&body.displacement())),
        Field::scalars("effective_pressure", body.pressure.clone()),
        Field::scalars("water_pressure", body.water_pressure.clone()),
    ];
    let yielded = body
        .yielded()
        .iter()
        .map(|&y| f64::from(u8::from(y)))
        .collect();
    let cells = [
        Field::scalars("apparent_viscosity", body.viscosity.clone()),
        Field::scalars("yielded", yielded),
    ];
    vtk_files::write_mesh(path, &mesh, &points, &cells)
}

/// Write the rigid 3D body to `path`: its tetrahedra, and the fields of [`write_vtu`] (the
/// velocity and displacement zero: the body is held rigid) with the nodal Darcy force \[N\].
pub fn write_vtu_tets(body: &Rigid3d, path: &Path) -> Result<(), VtkError> {
    let n = body.mesh.nodes.len();
    let mesh = Mesh::from_points(
        &body.mesh.nodes,
        body.mesh.tets.iter().flatten().copied().collect(),
        CellKind::Tetrahedron,
    );
    let zero = vec![0.0; 3 * n];
    let force: Vec<f64> = body.darcy_force.iter().flatten().copied().collect();
    let points = [
        Field::vectors("velocity", 3, &zero),
        Field::vectors("displacement", 3, &zero),
        Field::scalars("effective_pressure", body.pressure.clone()),
        Field::scalars("water_pressure", body.water_pressure.clone()),
        Field::vectors("darcy_force", 3, &force),
    ];
    let cells = [
        Field::scalars("apparent_viscosity", body.viscosity.clone()),
        Field::scalars("yielded", body.yielded()),
    ];
    vtk_files::write_mesh(path, &mesh, &points, &cells)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::BodyConfig;
    use crate::mesh::mesh_polygon;
    use vtk_files::read_back::read_back;

    /// meshio reads every point and triangle of the body, and the water pressure of every
    /// node as it was written (binary Float64: exact).
    #[test]
    fn meshio_reads_every_point_triangle_and_node_value() {
        let mesh = mesh_polygon(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], 20).unwrap();
        let (n, nt) = (mesh.nodes.len(), mesh.triangles.len());
        let mut body = Body::new(mesh, BodyConfig::reference()).unwrap();
        body.water_pressure = (0..n).map(|k| 9810.0 * (1.0 - body.nodes[k][1])).collect();
        let path = std::env::temp_dir().join(format!("solid_vtu_{}.vtu", std::process::id()));
        write_vtu(&body, &path).unwrap();
        let read = read_back("water_pressure", std::slice::from_ref(&path)).unwrap();
        std::fs::remove_file(&path).ok();
        assert_eq!((read[0].points, read[0].cells), (n, nt));
        assert_eq!(
            read[0].cell_types.as_deref(),
            Some(&["triangle".to_string()][..])
        );
        assert_eq!(
            read[0].field.as_deref(),
            Some(body.water_pressure.as_slice())
        );
    }
}
