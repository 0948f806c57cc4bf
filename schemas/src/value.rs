//! Variables and fields: what moves between components.

use serde::{Deserialize, Serialize};

/// Where the values of a field live. A field is meaningless without its location: the
/// mapper and the orchestrator check it before moving data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Location {
    /// A single number (time, a total, a parameter).
    Scalar,
    /// One value per fluid grid cell, row-major with x fastest (index = i + nx * j).
    GridCells,
    /// One value per grid face normal to x (normal velocity u_x): (nx + 1) * nz in 2D,
    /// (nx + 1) * ny * nz in 3D, x fastest.
    GridFacesX,
    /// 3D only: one value per grid face normal to y (u_y), nx * (ny + 1) * nz, x fastest.
    GridFacesY,
    /// One value per grid face normal to z (normal velocity u_z): nx * (nz + 1) in 2D,
    /// nx * ny * (nz + 1) in 3D, x fastest.
    GridFacesZ,
    /// One value per solid node, in the order of the current mesh.
    SolidNodes,
    /// One value per solid triangle, in the order of the current mesh (2D).
    SolidTriangles,
    /// One value per solid tetrahedron, in the order of the current mesh (3D).
    SolidTetrahedra,
    /// One value per sensor of the case, in case order.
    Sensors,
    /// A small array with no mesh (a polygon, a list of parameters).
    Free,
}

impl Location {
    /// Name on the wire, as documented in `WIRE.md`.
    pub fn as_str(self) -> &'static str {
        match self {
            Location::Scalar => "scalar",
            Location::GridCells => "grid_cells",
            Location::GridFacesX => "grid_faces_x",
            Location::GridFacesY => "grid_faces_y",
            Location::GridFacesZ => "grid_faces_z",
            Location::SolidNodes => "solid_nodes",
            Location::SolidTriangles => "solid_triangles",
            Location::SolidTetrahedra => "solid_tetrahedra",
            Location::Sensors => "sensors",
            Location::Free => "free",
        }
    }
}

/// An array of f64 on a mesh, with `components` values per location entry stored
/// interleaved (a 2D vector field is `[x0, z0, x1, z1, ...]`, a 3D one `[x0, y0, z0, ...]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Field {
    pub location: Location,
    /// Version of the mesh the values live on; bumps whenever the mesh changes.
    pub mesh_version: u64,
    /// Values per entry: 1 for a scalar field, 2 for a 2D vector, 3 for a triangle's nodes.
    pub components: u32,
    #[serde(with = "crate::le_bytes::f64_le_bytes")]
    pub data: Vec<f64>,
}

impl Field {
    pub fn scalar(location: Location, mesh_version: u64, data: Vec<f64>) -> Self {
        Field {
            location,
            mesh_version,
            components: 1,
            data,
        }
    }

    pub fn vector(location: Location, mesh_version: u64, components: u32, data: Vec<f64>) -> Self {
        Field {
            location,
            mesh_version,
            components,
            data,
        }
    }

    /// Number of location entries (data length divided by the components).
    pub fn entries(&self) -> usize {
        if self.components == 0 {
            0
        } else {
            self.data.len() / self.components as usize
        }
    }

    /// Index of the first non-finite value, if any: a NaN must never cross the bus unnoticed.
    pub fn first_non_finite(&self) -> Option<usize> {
        self.data.iter().position(|v| !v.is_finite())
    }
}

/// An array of indices on a mesh (the solid mesh's triangles, 3 node indices each, or
/// its tetrahedra, 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IndexField {
    pub location: Location,
    pub mesh_version: u64,
    pub components: u32,
    #[serde(with = "crate::le_bytes::u32_le_bytes")]
    pub data: Vec<u32>,
}

/// The value of one variable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Value {
    F64 { value: f64 },
    I64 { value: i64 },
    Bool { value: bool },
    Text { value: String },
    Field(Field),
    Indices(IndexField),
}

impl Value {
    pub fn f64(value: f64) -> Self {
        Value::F64 { value }
    }
    pub fn i64(value: i64) -> Self {
        Value::I64 { value }
    }
    pub fn bool(value: bool) -> Self {
        Value::Bool { value }
    }
    pub fn text(value: impl Into<String>) -> Self {
        Value::Text {
            value: value.into(),
        }
    }

    /// The kind as documented on the wire.
    pub fn kind(&self) -> ValueKind {
        match self {
            Value::F64 { .. } => ValueKind::F64,
            Value::I64 { .. } => ValueKind::I64,
            Value::Bool { .. } => ValueKind::Bool,
            Value::Text { .. } => ValueKind::Text,
            Value::Field(_) => ValueKind::Field,
            Value::Indices(_) => ValueKind::Indices,
        }
    }

    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::F64 { value } => Some(*value),
            Value::I64 { value } => Some(*value as f64),
            _ => None,
        }
    }

    pub fn as_field(&self) -> Option<&Field> {
        match self {
            Value::Field(f) => Some(f),
            _ => None,
        }
    }

    pub fn into_field(self) -> Option<Field> {
        match self {
            Value::Field(f) => Some(f),
            _ => None,
        }
    }

    pub fn as_indices(&self) -> Option<&IndexField> {
        match self {
            Value::Indices(f) => Some(f),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValueKind {
    F64,
    I64,
    Bool,
    Text,
    Field,
    Indices,
}

/// Whether a variable is read, written, or fixed at instantiation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Causality {
    /// Set by the master before a step.
    Input,
    /// Read by the master after a step.
    Output,
}

/// One variable of a component, as `describe` lists it (FMI's ModelVariables).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariableInfo {
    pub name: String,
    pub causality: Causality,
    pub kind: ValueKind,
    pub location: Location,
    /// SI unit, e.g. "Pa", "m/s", "1" for dimensionless.
    pub unit: String,
    /// Values per location entry (1 scalar, 2 for a 2D vector).
    pub components: u32,
    pub description: String,
}

impl VariableInfo {
    pub fn field(
        name: &str,
        causality: Causality,
        location: Location,
        unit: &str,
        components: u32,
        description: &str,
    ) -> Self {
        VariableInfo {
            name: name.into(),
            causality,
            kind: ValueKind::Field,
            location,
            unit: unit.into(),
            components,
            description: description.into(),
        }
    }

    pub fn scalar(name: &str, causality: Causality, unit: &str, description: &str) -> Self {
        VariableInfo {
            name: name.into(),
            causality,
            kind: ValueKind::F64,
            location: Location::Scalar,
            unit: unit.into(),
            components: 1,
            description: description.into(),
        }
    }

    pub fn of_kind(
        name: &str,
        causality: Causality,
        kind: ValueKind,
        location: Location,
        unit: &str,
        components: u32,
        description: &str,
    ) -> Self {
        VariableInfo {
            name: name.into(),
            causality,
            kind,
            location,
            unit: unit.into(),
            components,
            description: description.into(),
        }
    }
}

/// What a component is (FMI's modelDescription).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComponentInfo {
    pub name: String,
    pub version: String,
    /// "fluid", "solid", "mapper", or a test role.
    pub role: String,
    pub variables: Vec<VariableInfo>,
    pub can_get_and_set_state: bool,
    /// True when the component cannot take a step other than the one it was configured with.
    pub needs_fixed_step: bool,
    /// True when the component takes the `batch` call (schemas/WIRE.md); absent: false.
    /// [`crate::Component`] answers it for every model and says so.
    #[serde(default)]
    pub batch: bool,
}

impl ComponentInfo {
    pub fn variable(&self, name: &str) -> Option<&VariableInfo> {
        self.variables.iter().find(|v| v.name == name)
    }
}
