//! The body as an XML VTK unstructured grid (`.vtu`, ASCII), readable by ParaView and meshio:
//! points, triangles (tetrahedra in 3D), and the nodal and element fields of the component.

use crate::body::Body;
use crate::component::Rigid3d;
use std::fmt::Write as _;
use std::path::Path;

/// The `.vtu` document of the body's current state.
pub fn vtu_string(body: &Body) -> String {
    let n = body.nodes.len();
    let nt = body.triangles.len();
    let mut s = header(n, nt);
    for p in &body.nodes {
        let _ = writeln!(s, "{:e} {:e} 0", p[0], p[1]);
    }
    let _ = writeln!(s, "</DataArray></Points>");
    cells(&mut s, &body.triangles, 5);
    let _ = writeln!(s, "<PointData>");
    vectors(&mut s, "velocity", &body.velocity);
    vectors(&mut s, "displacement", &body.displacement());
    scalars(&mut s, "effective_pressure", &body.pressure);
    scalars(&mut s, "water_pressure", &body.water_pressure);
    let _ = writeln!(s, "</PointData>");
    let _ = writeln!(s, "<CellData>");
    scalars(&mut s, "apparent_viscosity", &body.viscosity);
    let yielded: Vec<f64> = body
        .yielded()
        .iter()
        .map(|&y| f64::from(u8::from(y)))
        .collect();
    scalars(&mut s, "yielded", &yielded);
    let _ = writeln!(s, "</CellData>");
    let _ = writeln!(s, "</Piece></UnstructuredGrid></VTKFile>");
    s
}

pub fn write_vtu(body: &Body, path: &Path) -> std::io::Result<()> {
    std::fs::write(path, vtu_string(body))
}

/// The `.vtu` document of the rigid 3D body: its tetrahedra (VTK type 10) and nodal and
/// element fields (the velocity and displacement are zero: the body is held rigid).
pub fn vtu_string_tets(body: &Rigid3d) -> String {
    let (n, nt) = (body.mesh.nodes.len(), body.mesh.tets.len());
    let mut s = header(n, nt);
    for p in &body.mesh.nodes {
        let _ = writeln!(s, "{:e} {:e} {:e}", p[0], p[1], p[2]);
    }
    let _ = writeln!(s, "</DataArray></Points>");
    cells(&mut s, &body.mesh.tets, 10);
    let zero = vec![[0.0; 3]; n];
    let _ = writeln!(s, "<PointData>");
    vectors(&mut s, "velocity", &zero);
    vectors(&mut s, "displacement", &zero);
    scalars(&mut s, "effective_pressure", &body.pressure);
    scalars(&mut s, "water_pressure", &body.water_pressure);
    vectors(&mut s, "darcy_force", &body.darcy_force);
    let _ = writeln!(s, "</PointData>");
    let _ = writeln!(s, "<CellData>");
    scalars(&mut s, "apparent_viscosity", &body.viscosity);
    scalars(&mut s, "yielded", &body.yielded());
    let _ = writeln!(s, "</CellData>");
    let _ = writeln!(s, "</Piece></UnstructuredGrid></VTKFile>");
    s
}

pub fn write_vtu_tets(body: &Rigid3d, path: &Path) -> std::io::Result<()> {
    std::fs::write(path, vtu_string_tets(body))
}

/// The `<Cells>` block of elements of N nodes each, of VTK cell type `vtk_type`
/// (5 triangle, 10 tetrahedron).
fn cells<const N: usize>(s: &mut String, elements: &[[usize; N]], vtk_type: u8) {
    let _ = writeln!(s, "<Cells>");
    let _ = writeln!(
        s,
        r#"<DataArray type="Int64" Name="connectivity" format="ascii">"#
    );
    for e in elements {
        let ids: Vec<String> = e.iter().map(usize::to_string).collect();
        let _ = writeln!(s, "{}", ids.join(" "));
    }
    let _ = writeln!(s, "</DataArray>");
    let _ = writeln!(
        s,
        r#"<DataArray type="Int64" Name="offsets" format="ascii">"#
    );
    for k in 1..=elements.len() {
        let _ = write!(s, "{} ", N * k);
    }
    let _ = writeln!(s, "\n</DataArray>");
    let _ = writeln!(s, r#"<DataArray type="UInt8" Name="types" format="ascii">"#);
    let _ = writeln!(s, "{}", format!("{vtk_type} ").repeat(elements.len()));
    let _ = writeln!(s, "</DataArray></Cells>");
}

/// The document's opening up to the points' values: `n` points, `nt` cells.
fn header(n: usize, nt: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0"?>"#);
    let _ = writeln!(
        s,
        r#"<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">"#
    );
    let _ = writeln!(
        s,
        r#"<UnstructuredGrid><Piece NumberOfPoints="{n}" NumberOfCells="{nt}">"#
    );
    let _ = writeln!(
        s,
        r#"<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">"#
    );
    s
}

/// A point or cell field of 3-vectors; a 2D vector's third component is written as 0.
fn vectors<const D: usize>(s: &mut String, name: &str, v: &[[f64; D]]) {
    let _ = writeln!(
        s,
        r#"<DataArray type="Float64" Name="{name}" NumberOfComponents="3" format="ascii">"#
    );
    for u in v {
        for (k, x) in u.iter().enumerate() {
            let _ = write!(s, "{}{x:e}", if k == 0 { "" } else { " " });
        }
        let _ = writeln!(s, "{}", if D == 2 { " 0" } else { "" });
    }
    let _ = writeln!(s, "</DataArray>");
}

/// A point or cell field of scalars.
fn scalars(s: &mut String, name: &str, v: &[f64]) {
    let _ = writeln!(
        s,
        r#"<DataArray type="Float64" Name="{name}" format="ascii">"#
    );
    for x in v {
        let _ = write!(s, "{x:e} ");
    }
    let _ = writeln!(s, "\n</DataArray>");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::BodyConfig;
    use crate::mesh::mesh_polygon;

    #[test]
    fn vtu_lists_every_point_and_cell() {
        let mesh = mesh_polygon(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], 20).unwrap();
        let (n, nt) = (mesh.nodes.len(), mesh.triangles.len());
        let body = Body::new(mesh, BodyConfig::reference()).unwrap();
        let s = vtu_string(&body);
        assert!(s.contains(&format!(r#"NumberOfPoints="{n}" NumberOfCells="{nt}""#)));
        // Points 1, cells 3 (connectivity, offsets, types), point data 4, cell data 2.
        assert_eq!(s.matches("<DataArray").count(), 1 + 3 + 4 + 2);
        assert!(s.contains(&format!("{} ", 3 * nt)));
    }
}
