//! The project's VTK files for ParaView, in one place: the fluid grid as ImageData (`.vti`,
//! cell data), a solid mesh as an UnstructuredGrid (`.vtu`, triangles or tetrahedra, point
//! and cell data), and a time series of either as a collection (`.pvd`).
//!
//! The `.vti` and `.vtu` files are VTK XML written by `vtkio`, their arrays in binary
//! (base64, little-endian Float64 / UInt64), every value exact. Not smaller than ASCII
//! everywhere: a full-precision value takes half the characters, but fields of mostly 0 and
//! 1 print shorter in ASCII (docs/OUTPUTS.md gives A2.1's sizes). vtkio 0.6 writes neither
//! ASCII XML nor an appended section, and compresses only with its `compression` feature,
//! which links the system's liblzma; so the arrays are inline and uncompressed. The `.pvd` collection,
//! which vtkio does not write, goes through the XML writer vtkio uses (quick-xml), so that
//! a file name is escaped as XML wants.
//!
//! A 2D section (x along the flume, z up) is written in VTK's x-y plane, one cell thick in
//! ImageData and with z = 0 in a mesh; its vectors get a third component 0.

use std::io::Write;
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, Extent, ImageDataPiece,
    UnstructuredGridPiece, Version, VertexNumbers, Vtk,
};

/// Errors of writing a VTK file: each names the file.
#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    #[error("{path}: {cause}")]
    Write { path: PathBuf, cause: String },
    #[error("{path}: field `{name}` has {len} values, not {expected} ({components} per {per})")]
    FieldLength {
        path: PathBuf,
        name: String,
        len: usize,
        expected: usize,
        components: usize,
        per: &'static str,
    },
    #[error("{path}: {len} node indices are not whole cells of {per_cell}")]
    Connectivity {
        path: PathBuf,
        len: usize,
        per_cell: usize,
    },
}

/// A named array: `components` values per point or cell, one after another.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    pub name: String,
    /// 1 (a scalar) or 3 (a vector).
    pub components: usize,
    pub data: Vec<f64>,
}

impl Field {
    pub fn scalars(name: &str, data: Vec<f64>) -> Field {
        Field {
            name: name.to_string(),
            components: 1,
            data,
        }
    }

    /// Vectors of `components` values each (2 in a section: padded to VTK's three with 0;
    /// any other count is kept as it is).
    pub fn vectors(name: &str, components: usize, data: &[f64]) -> Field {
        if components == 2 {
            let data = data.chunks(2).flat_map(|v| [v[0], v[1], 0.0]).collect();
            Field {
                name: name.to_string(),
                components: 3,
                data,
            }
        } else {
            Field {
                name: name.to_string(),
                components,
                data: data.to_vec(),
            }
        }
    }

    fn attribute(&self) -> Attribute {
        let a = if self.components == 1 {
            Attribute::scalars(self.name.as_str(), 1)
        } else if self.components == 3 {
            Attribute::vectors(self.name.as_str())
        } else {
            Attribute::generic(self.name.as_str(), self.components as u32)
        };
        a.with_data(self.data.clone())
    }

    fn check(&self, path: &Path, count: usize, per: &'static str) -> Result<(), VtkError> {
        if self.data.len() == count * self.components {
            Ok(())
        } else {
            Err(VtkError::FieldLength {
                path: path.to_path_buf(),
                name: self.name.clone(),
                len: self.data.len(),
                expected: count * self.components,
                components: self.components,
                per,
            })
        }
    }
}

/// A regular grid of cells: per VTK axis the cell count, the origin \[m\] and the spacing
/// \[m\]. A 2D section is flat in VTK's z (`cells[2] = 0`: one layer of points, the cells
/// are VTK's pixels), as ParaView shows a 2D image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Image {
    pub cells: [usize; 3],
    pub origin: [f64; 3],
    pub spacing: [f64; 3],
}

impl Image {
    /// The grid of a `D`-dimensional solver (D = 2: the x-z section in VTK's x-y plane).
    pub fn from_axes<const D: usize>(
        cells: [usize; D],
        origin: [f64; D],
        spacing: [f64; D],
    ) -> Image {
        let mut image = Image {
            cells: [0; 3],
            origin: [0.0; 3],
            spacing: [1.0; 3],
        };
        let d = D.min(3);
        image.cells[..d].copy_from_slice(&cells[..d]);
        image.origin[..d].copy_from_slice(&origin[..d]);
        image.spacing[..d].copy_from_slice(&spacing[..d]);
        image
    }

    /// The cells of the grid (a flat axis counts as one layer).
    pub fn cell_count(&self) -> usize {
        self.cells.iter().map(|&n| n.max(1)).product()
    }
}

/// Write the ImageData file `path` (`.vti`) of `image` with its cell fields. VTK's cell
/// order: x fastest, then y, then z. The origin and spacing are single precision in vtkio's
/// model (a relative 6e-8).
pub fn write_image(path: &Path, image: &Image, cell_fields: &[Field]) -> Result<(), VtkError> {
    for f in cell_fields {
        f.check(path, image.cell_count(), "cell")?;
    }
    let extent = Extent::Ranges([
        0..=image.cells[0] as i32,
        0..=image.cells[1] as i32,
        0..=image.cells[2] as i32,
    ]);
    let data = DataSet::ImageData {
        extent: extent.clone(),
        origin: image.origin.map(|v| v as f32),
        spacing: image.spacing.map(|v| v as f32),
        meta: None,
        pieces: vec![vtkio::model::Piece::Inline(Box::new(ImageDataPiece {
            extent,
            data: Attributes {
                point: Vec::new(),
                cell: cell_fields.iter().map(Field::attribute).collect(),
            },
        }))],
    };
    export(path, data)
}

/// The kind of a mesh's cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellKind {
    Triangle,
    Tetrahedron,
}

impl CellKind {
    pub fn nodes(self) -> usize {
        match self {
            CellKind::Triangle => 3,
            CellKind::Tetrahedron => 4,
        }
    }

    fn vtk(self) -> CellType {
        match self {
            CellKind::Triangle => CellType::Triangle,
            CellKind::Tetrahedron => CellType::Tetra,
        }
    }
}

/// An unstructured mesh of one kind of cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// x, y, z of each point \[m\] (a 2D section: z = 0).
    pub points: Vec<[f64; 3]>,
    /// The cells' node indices, `kind.nodes()` a cell.
    pub connectivity: Vec<usize>,
    pub kind: CellKind,
}

impl Mesh {
    /// A mesh of `D`-dimensional points (D = 2: z = 0).
    pub fn from_points<const D: usize>(
        points: &[[f64; D]],
        connectivity: Vec<usize>,
        kind: CellKind,
    ) -> Mesh {
        let points = points
            .iter()
            .map(|p| {
                let mut q = [0.0; 3];
                for (a, x) in p.iter().take(3).enumerate() {
                    q[a] = *x;
                }
                q
            })
            .collect();
        Mesh {
            points,
            connectivity,
            kind,
        }
    }

    pub fn cell_count(&self) -> usize {
        self.connectivity.len() / self.kind.nodes()
    }
}

/// Write the UnstructuredGrid file `path` (`.vtu`) of `mesh` with its point and cell fields.
pub fn write_mesh(
    path: &Path,
    mesh: &Mesh,
    point_fields: &[Field],
    cell_fields: &[Field],
) -> Result<(), VtkError> {
    let per_cell = mesh.kind.nodes();
    if !mesh.connectivity.len().is_multiple_of(per_cell) {
        return Err(VtkError::Connectivity {
            path: path.to_path_buf(),
            len: mesh.connectivity.len(),
            per_cell,
        });
    }
    for f in point_fields {
        f.check(path, mesh.points.len(), "point")?;
    }
    let cells = mesh.cell_count();
    for f in cell_fields {
        f.check(path, cells, "cell")?;
    }
    let data = DataSet::inline(UnstructuredGridPiece {
        points: mesh
            .points
            .iter()
            .flatten()
            .copied()
            .collect::<Vec<f64>>()
            .into(),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: mesh.connectivity.iter().map(|&i| i as u64).collect(),
                offsets: (1..=cells).map(|k| (k * per_cell) as u64).collect(),
            },
            types: vec![mesh.kind.vtk(); cells],
        },
        data: Attributes {
            point: point_fields.iter().map(Field::attribute).collect(),
            cell: cell_fields.iter().map(Field::attribute).collect(),
        },
    });
    export(path, data)
}

fn export(path: &Path, data: DataSet) -> Result<(), VtkError> {
    Vtk {
        version: Version::new((1, 0)),
        byte_order: ByteOrder::LittleEndian,
        title: String::new(),
        file_path: None,
        data,
    }
    .export(path)
    .map_err(|e| VtkError::Write {
        path: path.to_path_buf(),
        cause: e.to_string(),
    })
}

/// Write the collection `path` (`.pvd`) of `files`: (time \[s\], file name relative to the
/// collection's folder), in the order given.
pub fn write_collection(path: &Path, files: &[(f64, String)]) -> Result<(), VtkError> {
    collection(path, files).map_err(|cause| VtkError::Write {
        path: path.to_path_buf(),
        cause,
    })
}

fn collection(path: &Path, files: &[(f64, String)]) -> Result<(), String> {
    use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut w = quick_xml::Writer::new_with_indent(std::io::BufWriter::new(file), b' ', 2);
    let mut event = |e: Event| w.write_event(e).map_err(|e| e.to_string());
    event(Event::Decl(BytesDecl::new(b"1.0", None, None)))?;
    event(Event::Start(
        BytesStart::borrowed_name(b"VTKFile").with_attributes([
            ("type", "Collection"),
            ("version", "0.1"),
            ("byte_order", "LittleEndian"),
        ]),
    ))?;
    event(Event::Start(BytesStart::borrowed_name(b"Collection")))?;
    for (t, f) in files {
        // `{t}` is the shortest decimal that reads back as the same f64.
        let t = t.to_string();
        event(Event::Empty(
            BytesStart::borrowed_name(b"DataSet").with_attributes([
                ("timestep", t.as_str()),
                ("part", "0"),
                ("file", f.as_str()),
            ]),
        ))?;
    }
    event(Event::End(BytesEnd::borrowed(b"Collection")))?;
    event(Event::End(BytesEnd::borrowed(b"VTKFile")))?;
    let mut inner = w.into_inner();
    inner.write_all(b"\n").map_err(|e| e.to_string())?;
    inner.flush().map_err(|e| e.to_string())
}

#[cfg(feature = "read-back")]
pub mod read_back;

#[cfg(test)]
mod tests;
