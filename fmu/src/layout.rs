//! How a component's variables become FMI 3.0 variables: value references, types, array
//! dimensions. Built once at export from the instantiated model and stored in the FMU's
//! resource file, so that the binary and modelDescription.xml cannot disagree.

use schemas::{ComponentInfo, Location, ValueKind};
use serde::{Deserialize, Serialize};

/// The value reference of the independent variable `time`.
pub const VR_TIME: u32 = 0;
/// The value reference of the String parameter holding the component's parameters (JSON).
pub const VR_PARAMETERS: u32 = 1;
/// First value reference of the structural parameters (one per mesh location).
pub const VR_STRUCTURAL: u32 = 10;
/// First value reference of the mesh-version inputs (one per solid location of an input).
pub const VR_MESH_VERSION: u32 = 100;
/// Value reference of the component's variable `i` (in `describe` order): this plus `i`.
pub const VR_VARIABLES: u32 = 1000;

/// The name of the String parameter that carries the component's parameters as JSON.
pub const PARAMETERS: &str = "parameters";

/// The FMI 3.0 type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FmiType {
    Float64,
    Int64,
    UInt64,
    UInt32,
    Boolean,
    String,
}

impl FmiType {
    pub fn element(self) -> &'static str {
        match self {
            FmiType::Float64 => "Float64",
            FmiType::Int64 => "Int64",
            FmiType::UInt64 => "UInt64",
            FmiType::UInt32 => "UInt32",
            FmiType::Boolean => "Boolean",
            FmiType::String => "String",
        }
    }
}

/// What a value reference stands for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Slot {
    Time,
    Parameters,
    /// The number of entries at a location (an array dimension).
    Structural(Location),
    /// The version of the mesh the inputs at a solid location live on.
    MeshVersion(Location),
    /// The component's variable of this index in its `describe`.
    Variable(usize),
}

/// One array dimension: a structural parameter (by value reference) or a fixed size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Dim {
    Structural(u32),
    Fixed(u32),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FmuVariable {
    pub vr: u32,
    pub name: String,
    pub ty: FmiType,
    pub slot: Slot,
    /// Empty for a scalar; entries first, then the components of a vector (row-major:
    /// the component index fastest, as the contract interleaves them).
    pub dims: Vec<Dim>,
    /// "input", "output", "parameter", "structuralParameter", "independent".
    pub causality: String,
    pub unit: String,
    pub description: String,
    /// Start values: the structural parameter's size, an input's value before it is set
    /// (as the model has it after `enter_initialization`), empty where FMI wants none.
    pub start: Vec<f64>,
    pub start_text: Option<String>,
}

/// The FMU's variables, in value-reference order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layout {
    pub variables: Vec<FmuVariable>,
}

/// What the export knows of an instantiated model.
pub trait Probe {
    /// Entries at `location`, as the model has them after `instantiate`.
    fn entries(&self, location: Location) -> Option<usize>;
    /// Components per entry of variable `name` (the grid's dimension for a vector).
    fn components(&self, name: &str) -> Option<u32>;
    /// An input's value before anything is set (None when the model does not say).
    fn input_start(&mut self, name: &str) -> Option<Vec<f64>>;
}

impl Layout {
    /// The layout of a component's FMU: `time`, `parameters`, one structural parameter
    /// `n_<location>` per location that has entries, one `<location>_mesh_version` input
    /// per solid location an input lives on, then the component's variables. A variable on
    /// a location with no entries in this case (a 3D mesh in a 2D case) is left out.
    pub fn new(info: &ComponentInfo, probe: &mut dyn Probe, params_json: &str) -> Layout {
        let mut variables = vec![
            FmuVariable {
                vr: VR_TIME,
                name: "time".into(),
                ty: FmiType::Float64,
                slot: Slot::Time,
                dims: vec![],
                causality: "independent".into(),
                unit: "s".into(),
                description: "simulated time".into(),
                start: vec![],
                start_text: None,
            },
            FmuVariable {
                vr: VR_PARAMETERS,
                name: PARAMETERS.into(),
                ty: FmiType::String,
                slot: Slot::Parameters,
                dims: vec![],
                causality: "parameter".into(),
                unit: String::new(),
                description: "the component's parameters (its section of the case file and \
                              the shared pieces), as JSON"
                    .into(),
                start: vec![],
                start_text: Some(params_json.into()),
            },
        ];
        let mut locations: Vec<(Location, usize)> = Vec::new();
        for v in &info.variables {
            let on_mesh = matches!(v.kind, ValueKind::Field | ValueKind::Indices)
                && !matches!(v.location, Location::Scalar | Location::Free);
            if on_mesh && !locations.iter().any(|(l, _)| *l == v.location) {
                if let Some(n) = probe.entries(v.location).filter(|n| *n > 0) {
                    locations.push((v.location, n));
                }
            }
        }
        let structural_vr = |loc: Location| {
            locations
                .iter()
                .position(|(l, _)| *l == loc)
                .map(|i| VR_STRUCTURAL + i as u32)
        };
        for (i, (loc, n)) in locations.iter().enumerate() {
            variables.push(FmuVariable {
                vr: VR_STRUCTURAL + i as u32,
                name: format!("n_{}", loc.as_str()),
                ty: FmiType::UInt64,
                slot: Slot::Structural(*loc),
                dims: vec![],
                causality: "structuralParameter".into(),
                unit: String::new(),
                description: format!("number of {} (an array dimension)", loc.as_str()),
                start: vec![*n as f64],
                start_text: None,
            });
        }
        let mut versioned: Vec<Location> = Vec::new();
        for v in &info.variables {
            let solid_loc = matches!(
                v.location,
                Location::SolidNodes | Location::SolidTriangles | Location::SolidTetrahedra
            );
            if v.causality == schemas::Causality::Input
                && solid_loc
                && structural_vr(v.location).is_some()
                && !versioned.contains(&v.location)
            {
                versioned.push(v.location);
            }
        }
        for (i, loc) in versioned.iter().enumerate() {
            variables.push(FmuVariable {
                vr: VR_MESH_VERSION + i as u32,
                name: mesh_version_name(*loc),
                ty: FmiType::UInt64,
                slot: Slot::MeshVersion(*loc),
                dims: vec![],
                causality: "input".into(),
                unit: String::new(),
                description: format!(
                    "version of the mesh the inputs on {} live on (unset: the component's own)",
                    loc.as_str()
                ),
                start: vec![0.0],
                start_text: None,
            });
        }
        for (i, v) in info.variables.iter().enumerate() {
            let (ty, dims) = match v.kind {
                ValueKind::F64 => (FmiType::Float64, vec![]),
                ValueKind::I64 => (FmiType::Int64, vec![]),
                ValueKind::Bool => (FmiType::Boolean, vec![]),
                ValueKind::Text => (FmiType::String, vec![]),
                ValueKind::Field | ValueKind::Indices => {
                    let Some(svr) = structural_vr(v.location) else {
                        continue;
                    };
                    let c = probe.components(&v.name).unwrap_or(v.components);
                    let mut dims = vec![Dim::Structural(svr)];
                    if c != 1 {
                        dims.push(Dim::Fixed(c));
                    }
                    let ty = if v.kind == ValueKind::Field {
                        FmiType::Float64
                    } else {
                        FmiType::UInt32
                    };
                    (ty, dims)
                }
            };
            let input = v.causality == schemas::Causality::Input;
            let size = dims
                .iter()
                .map(|d| match d {
                    Dim::Fixed(n) => *n as usize,
                    Dim::Structural(svr) => locations[(svr - VR_STRUCTURAL) as usize].1,
                })
                .product::<usize>();
            let (start, start_text) = match (input, ty) {
                (false, _) => (vec![], None),
                (true, FmiType::String) => (vec![], Some(String::new())),
                (true, _) => {
                    let s = probe
                        .input_start(&v.name)
                        .filter(|s| s.len() == size)
                        .unwrap_or_else(|| vec![0.0; size]);
                    (s, None)
                }
            };
            let unit = if ty == FmiType::Float64 && v.unit != "-" {
                v.unit.clone()
            } else {
                String::new()
            };
            variables.push(FmuVariable {
                vr: VR_VARIABLES + i as u32,
                name: v.name.clone(),
                ty,
                slot: Slot::Variable(i),
                dims,
                causality: if input { "input" } else { "output" }.into(),
                unit,
                description: v.description.clone(),
                start,
                start_text,
            });
        }
        Layout { variables }
    }

    pub fn by_vr(&self, vr: u32) -> Option<&FmuVariable> {
        self.variables.iter().find(|v| v.vr == vr)
    }

    pub fn structural_start(&self, vr: u32) -> Option<usize> {
        self.by_vr(vr)
            .and_then(|v| v.start.first())
            .map(|n| *n as usize)
    }
}

/// The name of the mesh-version input of a location.
pub fn mesh_version_name(loc: Location) -> String {
    format!("{}_mesh_version", loc.as_str())
}

/// The location named by a structural parameter `n_<location>`, if it is one of the contract's.
pub fn location_of_structural(name: &str) -> Option<Location> {
    let rest = name.strip_prefix("n_")?;
    ALL_LOCATIONS.iter().copied().find(|l| l.as_str() == rest)
}

pub const ALL_LOCATIONS: [Location; 9] = [
    Location::GridCells,
    Location::GridFacesX,
    Location::GridFacesY,
    Location::GridFacesZ,
    Location::SolidNodes,
    Location::SolidTriangles,
    Location::SolidTetrahedra,
    Location::Sensors,
    Location::Free,
];
