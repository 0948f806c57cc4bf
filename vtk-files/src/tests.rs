use super::*;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("vtk-files-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_field_of_the_wrong_length_is_refused_with_its_name() {
    let path = dir().join("short.vti");
    let image = Image::from_axes([3, 2], [0.0, 0.0], [0.5, 0.5]);
    let e = write_image(&path, &image, &[Field::scalars("pressure", vec![0.0; 5])]).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("pressure") && text.contains("short.vti"),
        "{text}"
    );
}

#[test]
fn a_section_vector_gets_a_zero_third_component() {
    let f = Field::vectors("velocity", 2, &[1.0, 2.0, 3.0, 4.0]);
    assert_eq!(f.components, 3);
    assert_eq!(f.data, vec![1.0, 2.0, 0.0, 3.0, 4.0, 0.0]);
}

/// vtkio reads back what it wrote, every value exact (binary Float64). (vtkio's reader
/// counts no cells on a flat axis: the 2D images are read by VTK itself, in tests/readers.rs.)
#[test]
fn image_and_mesh_read_back_exactly() {
    let d = dir();
    let image = Image::from_axes([3, 2, 1], [1.0, -0.5, 0.0], [0.25, 0.125, 0.5]);
    let p: Vec<f64> = (0..6).map(|k| 0.1 * k as f64 + 1e-13).collect();
    write_image(
        &d.join("g.vti"),
        &image,
        &[Field::scalars("pressure", p.clone())],
    )
    .unwrap();
    let text = std::fs::read_to_string(d.join("g.vti")).unwrap();
    assert!(text.contains("format=\"binary\""), "{text}");
    let vtk = Vtk::import(d.join("g.vti")).unwrap();
    let DataSet::ImageData { pieces, .. } = vtk.data else {
        panic!("not ImageData")
    };
    let vtkio::model::Piece::Inline(piece) = &pieces[0] else {
        panic!("not inline")
    };
    let Attribute::DataArray(a) = &piece.data.cell[0] else {
        panic!("not an array")
    };
    assert_eq!(a.name, "pressure");
    assert_eq!(a.data.clone().into_vec::<f64>().unwrap(), p);

    let mesh = Mesh::from_points(
        &[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
        vec![0, 1, 2, 1, 3, 2],
        CellKind::Triangle,
    );
    let u = Field::vectors("velocity", 2, &[0.5; 8]);
    write_mesh(
        &d.join("m.vtu"),
        &mesh,
        &[u],
        &[Field::scalars("yielded", vec![0.0, 1.0])],
    )
    .unwrap();
    let vtk = Vtk::import(d.join("m.vtu")).unwrap();
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("not an UnstructuredGrid")
    };
    let vtkio::model::Piece::Inline(piece) = &pieces[0] else {
        panic!("not inline")
    };
    assert_eq!(piece.num_points(), 4);
    assert_eq!(piece.cells.types.len(), 2);
}

#[test]
fn a_collection_escapes_its_file_names() {
    let path = dir().join("series.pvd");
    write_collection(&path, &[(0.1, "a&b.vti".into()), (0.2, "c.vti".into())]).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("file=\"a&amp;b.vti\""), "{text}");
    assert!(text.contains("timestep=\"0.2\""), "{text}");
}
