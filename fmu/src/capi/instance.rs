//! One instance of the FMU: the component it runs, the FMI mode it is in, and its
//! variables read and written by value reference; made from the FMU's resource file.

use crate::ffi::{self, InstanceEnvironment, LogMessage, Status, ValueReference};
use crate::layout::{FmiType, FmuVariable, Slot};
use crate::{Hosted, Resource, RESOURCE_FILE};
use schemas::{Call, Field, IndexField, Location, ReplyData, Value, ValueKind};
use std::collections::{BTreeMap, HashMap};
use std::ffi::CString;
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Phase {
    Instantiated,
    Initialization,
    Step,
    Terminated,
}

pub(super) struct Inst {
    pub(super) name: String,
    pub(super) resource: Resource,
    pub(super) comp: Box<dyn Hosted>,
    pub(super) params: serde_json::Value,
    pub(super) phase: Phase,
    pub(super) time: f64,
    pub(super) log: LogMessage,
    pub(super) env: InstanceEnvironment,
    /// Mesh versions the importer set for the inputs at a location.
    pub(super) versions: HashMap<Location, u64>,
    /// Sizes the importer set for a location whose count the model leaves open.
    pub(super) sizes: BTreeMap<u32, usize>,
    /// The strings last handed out by fmi3GetString (valid until the next call).
    pub(super) strings: Vec<CString>,
}

/// The values of one variable.
pub(super) enum Values {
    F64(Vec<f64>),
    I64(Vec<i64>),
    U64(Vec<u64>),
    U32(Vec<u32>),
    Bool(Vec<bool>),
    Text(String),
}

impl Inst {
    pub(super) fn log(&self, status: Status, message: &str) {
        if let Some(cb) = self.log {
            let category = match status {
                ffi::OK => "logEvents",
                ffi::WARNING => "logStatusWarning",
                _ => "logStatusError",
            };
            let category = CString::new(category).unwrap_or_default();
            let message = CString::new(format!("{}: {message}", self.name).replace('\0', " "))
                .unwrap_or_default();
            // SAFETY: the callback the importer handed to fmi3InstantiateCoSimulation.
            unsafe { cb(self.env, status, category.as_ptr(), message.as_ptr()) };
        }
    }

    pub(super) fn variable(&self, vr: ValueReference) -> Result<FmuVariable, String> {
        self.resource
            .layout
            .by_vr(vr)
            .cloned()
            .ok_or_else(|| format!("no variable has value reference {vr}"))
    }

    fn info_var(&self, i: usize) -> Result<schemas::VariableInfo, String> {
        self.comp
            .info()
            .variables
            .get(i)
            .cloned()
            .ok_or_else(|| format!("the model has no variable {i}"))
    }

    fn size_of_location(&self, vr: u32, loc: Location) -> usize {
        if let Some(n) = self.comp.entries(loc) {
            return n;
        }
        self.sizes
            .get(&vr)
            .copied()
            .or_else(|| self.resource.layout.structural_start(vr))
            .unwrap_or(0)
    }

    pub(super) fn size(&self, v: &FmuVariable) -> usize {
        v.dims
            .iter()
            .map(|d| match *d {
                crate::layout::Dim::Fixed(n) => n as usize,
                crate::layout::Dim::Structural(svr) => match self.resource.layout.by_vr(svr) {
                    Some(FmuVariable {
                        slot: Slot::Structural(loc),
                        ..
                    }) => self.size_of_location(svr, *loc),
                    _ => 0,
                },
            })
            .product()
    }

    fn need_model(&self, what: &str) -> Result<(), String> {
        match self.phase {
            Phase::Initialization | Phase::Step => Ok(()),
            p => Err(format!(
                "{what} needs initialization or step mode (the FMU is {p:?})"
            )),
        }
    }

    pub(super) fn get(&mut self, vr: ValueReference) -> Result<(FmiType, Values), String> {
        let v = self.variable(vr)?;
        let values = match &v.slot {
            Slot::Time => Values::F64(vec![self.time]),
            Slot::Parameters => Values::Text(self.params.to_string()),
            Slot::Structural(loc) => Values::U64(vec![self.size_of_location(vr, *loc) as u64]),
            Slot::MeshVersion(loc) => {
                Values::U64(vec![self.versions.get(loc).copied().unwrap_or(0)])
            }
            Slot::Variable(i) => {
                self.need_model(&format!("reading `{}`", v.name))?;
                let name = self.info_var(*i)?.name;
                let reply = self
                    .comp
                    .call(Call::Get {
                        names: vec![name.clone()],
                    })
                    .map_err(|e| e.to_string())?;
                let value = match reply {
                    ReplyData::Values { mut values } => values.remove(&name),
                    _ => None,
                }
                .ok_or_else(|| format!("the model gave no value for `{name}`"))?;
                match value {
                    Value::F64 { value } => Values::F64(vec![value]),
                    Value::I64 { value } => Values::I64(vec![value]),
                    Value::Bool { value } => Values::Bool(vec![value]),
                    Value::Text { value } => Values::Text(value),
                    Value::Field(f) => Values::F64(f.data),
                    Value::Indices(f) => Values::U32(f.data),
                }
            }
        };
        Ok((v.ty, values))
    }

    /// The mesh version for an input at `loc`: the importer's, else (at a solid location)
    /// that of the model's own output at the same location, else 0 (the fixed grid).
    fn version_for(&mut self, loc: Location) -> u64 {
        if let Some(v) = self.versions.get(&loc) {
            return *v;
        }
        if !matches!(
            loc,
            Location::SolidNodes | Location::SolidTriangles | Location::SolidTetrahedra
        ) {
            return 0;
        }
        let output = self.comp.info().variables.iter().find(|v| {
            v.location == loc
                && v.causality == schemas::Causality::Output
                && matches!(v.kind, ValueKind::Field | ValueKind::Indices)
        });
        let Some(name) = output.map(|v| v.name.clone()) else {
            return 0;
        };
        match self.comp.call(Call::Get {
            names: vec![name.clone()],
        }) {
            Ok(ReplyData::Values { values }) => match values.get(&name) {
                Some(Value::Field(f)) => f.mesh_version,
                Some(Value::Indices(f)) => f.mesh_version,
                _ => 0,
            },
            _ => 0,
        }
    }

    pub(super) fn set(&mut self, vr: ValueReference, values: Values) -> Result<(), String> {
        let v = self.variable(vr)?;
        match (&v.slot, values) {
            (Slot::Parameters, Values::Text(t)) => {
                if self.phase != Phase::Instantiated {
                    return Err("`parameters` can be set only before initialization".into());
                }
                self.params = serde_json::from_str(&t)
                    .map_err(|e| format!("`parameters` is not JSON: {e}"))?;
                Ok(())
            }
            (Slot::MeshVersion(loc), Values::U64(x)) => {
                self.versions.insert(*loc, x.first().copied().unwrap_or(0));
                Ok(())
            }
            (Slot::Structural(loc), Values::U64(x)) => {
                let n = x.first().copied().unwrap_or(0) as usize;
                match self.comp.entries(*loc) {
                    Some(have) if have != n => Err(format!(
                        "`{}` is {have} for these parameters; the model decides it",
                        v.name
                    )),
                    _ => {
                        self.sizes.insert(vr, n);
                        Ok(())
                    }
                }
            }
            (Slot::Variable(i), values) => {
                self.need_model(&format!("setting `{}`", v.name))?;
                let info = self.info_var(*i)?;
                let value = match (info.kind, values) {
                    (ValueKind::F64, Values::F64(x)) => Value::f64(x[0]),
                    (ValueKind::I64, Values::I64(x)) => Value::i64(x[0]),
                    (ValueKind::Bool, Values::Bool(x)) => Value::bool(x[0]),
                    (ValueKind::Text, Values::Text(t)) => Value::text(t),
                    (ValueKind::Field, Values::F64(data)) => Value::Field(Field {
                        location: info.location,
                        mesh_version: self.version_for(info.location),
                        components: self.comp.components(&info.name).unwrap_or(info.components),
                        data,
                    }),
                    (ValueKind::Indices, Values::U32(data)) => Value::Indices(IndexField {
                        location: info.location,
                        mesh_version: self.version_for(info.location),
                        components: self.comp.components(&info.name).unwrap_or(info.components),
                        data,
                    }),
                    _ => return Err(format!("`{}` takes another type", v.name)),
                };
                let values = BTreeMap::from([(info.name, value)]);
                self.comp
                    .call(Call::Set { values })
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            }
            _ => Err(format!("`{}` cannot be set", v.name)),
        }
    }
}

pub(super) fn instantiate(
    name: String,
    token: String,
    resources: String,
    log: LogMessage,
    env: InstanceEnvironment,
) -> Result<Inst, String> {
    let mut path = PathBuf::from(resources.strip_prefix("file://").unwrap_or(&resources));
    path.push(RESOURCE_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let resource: Resource =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    if resource.instantiation_token != token {
        return Err(format!(
            "instantiation token `{token}` is not this FMU's (`{}`)",
            resource.instantiation_token
        ));
    }
    let comp = crate::component(&resource.role).map_err(|e| e.to_string())?;
    Ok(Inst {
        name,
        params: resource.params.clone(),
        resource,
        comp,
        phase: Phase::Instantiated,
        time: 0.0,
        log,
        env,
        versions: HashMap::new(),
        sizes: BTreeMap::new(),
        strings: Vec::new(),
    })
}
