//! Any FMI 3.0 Co-Simulation FMU as a [`schemas::Model`], so that the bus serves it as a
//! role (`[components.ROLE] fmu = "X.fmu"`).
//!
//! How FMI variables become the contract's:
//! - a Float64 scalar is an `f64`, an Int64 or UInt64 scalar an `i64`, a Boolean a `bool`, a
//!   String `text`; a Float64 array a field, a UInt32 array an index field; other types are
//!   left out of the component's variables;
//! - an array's first dimension, when it is a structural parameter named `n_<location>`
//!   (as this project's FMUs have them), gives the field's location; otherwise the field is
//!   `free`. Its further fixed dimensions are the components per entry;
//! - a field at a solid location carries the FMU's `mesh_version` output as its mesh version
//!   (0 elsewhere), and an input field's version is handed to the FMU's
//!   `<location>_mesh_version` input where it has one;
//! - the role's variable names map to the FMU's through `variables` of the case;
//! - the role's parameters go to a String parameter `parameters` (JSON) when the FMU has one,
//!   otherwise key by key to the FMU's parameters of the same (mapped) names, and to the
//!   start values an importer may choose (`initial` exact or approx, such as an ODE's
//!   initial state).

use crate::ffi::{self, FmuState, Instance, InstanceEnvironment, Status, ValueReference};
use crate::layout::{location_of_structural, mesh_version_name, FmiType, PARAMETERS};
use crate::FmuError;
use schemas::{
    Causality, ComponentInfo, Field, IndexField, Location, Model, ModelError, Params, StepOutcome,
    Value, ValueKind, VariableInfo,
};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::ffi::{c_char, CStr, CString};
use std::path::Path;

#[derive(Debug, Clone)]
enum DimRef {
    Structural(ValueReference),
    Fixed(usize),
}

#[derive(Debug, Clone)]
struct FmuVar {
    name: String,
    vr: ValueReference,
    ty: FmiType,
    causality: String,
    /// `initial` ("exact", "approx", "calculated" or "" when absent).
    initial: String,
    variability: String,
    dims: Vec<DimRef>,
    unit: String,
    description: String,
}

impl FmuVar {
    /// Whether an importer may set it in the Instantiated mode, where the role's parameters
    /// are set (FMI 3.0, 2.3.2): a parameter, or a variable whose start value is the
    /// importer's to choose (`initial` exact or approx: the initial state of an ODE FMU).
    fn settable_before_initialization(&self) -> bool {
        matches!(self.causality.as_str(), "parameter" | "structuralParameter")
            || (matches!(self.initial.as_str(), "exact" | "approx")
                && self.variability != "constant"
                && self.causality != "independent")
    }
}

/// What the host reads of modelDescription.xml.
#[derive(Debug, Clone)]
struct Description {
    model_name: String,
    version: String,
    token: String,
    identifier: String,
    can_state: bool,
    variable_step: bool,
    vars: Vec<FmuVar>,
}

fn parse_description(text: &str) -> Result<Description, FmuError> {
    let bad = |m: String| FmuError::Description(m);
    let doc = roxmltree::Document::parse(text).map_err(|e| bad(e.to_string()))?;
    let root = doc.root_element();
    let version = root.attribute("fmiVersion").unwrap_or("");
    if !version.starts_with("3.") {
        return Err(bad(format!(
            "fmiVersion `{version}`: only FMI 3.0 FMUs are hosted"
        )));
    }
    let cs = root
        .children()
        .find(|n| n.has_tag_name("CoSimulation"))
        .ok_or_else(|| bad("no <CoSimulation>: not a Co-Simulation FMU".into()))?;
    let flag = |name: &str| cs.attribute(name) == Some("true");
    let mut vars = Vec::new();
    if let Some(mv) = root.children().find(|n| n.has_tag_name("ModelVariables")) {
        for v in mv.children().filter(|n| n.is_element()) {
            let ty = match v.tag_name().name() {
                "Float64" => FmiType::Float64,
                "Int64" => FmiType::Int64,
                "UInt64" => FmiType::UInt64,
                "UInt32" => FmiType::UInt32,
                "Boolean" => FmiType::Boolean,
                "String" => FmiType::String,
                _ => continue,
            };
            let name = v.attribute("name").unwrap_or("").to_string();
            let vr = v
                .attribute("valueReference")
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| bad(format!("`{name}` has no valueReference")))?;
            let mut dims = Vec::new();
            for d in v.children().filter(|n| n.has_tag_name("Dimension")) {
                if let Some(r) = d.attribute("valueReference").and_then(|s| s.parse().ok()) {
                    dims.push(DimRef::Structural(r));
                } else if let Some(n) = d.attribute("start").and_then(|s| s.parse().ok()) {
                    dims.push(DimRef::Fixed(n));
                } else {
                    return Err(bad(format!("`{name}`: a <Dimension> without size")));
                }
            }
            vars.push(FmuVar {
                name,
                vr,
                ty,
                causality: v.attribute("causality").unwrap_or("local").to_string(),
                initial: v.attribute("initial").unwrap_or("").to_string(),
                variability: v.attribute("variability").unwrap_or("").to_string(),
                dims,
                unit: v.attribute("unit").unwrap_or("").to_string(),
                description: v.attribute("description").unwrap_or("").to_string(),
            });
        }
    }
    Ok(Description {
        model_name: root.attribute("modelName").unwrap_or("").to_string(),
        version: root.attribute("version").unwrap_or("").to_string(),
        token: root
            .attribute("instantiationToken")
            .unwrap_or("")
            .to_string(),
        identifier: cs
            .attribute("modelIdentifier")
            .ok_or_else(|| bad("<CoSimulation> has no modelIdentifier".into()))?
            .to_string(),
        can_state: flag("canGetAndSetFMUState") && flag("canSerializeFMUState"),
        variable_step: flag("canHandleVariableCommunicationStepSize"),
        vars,
    })
}

struct Api {
    instantiate: ffi::InstantiateCoSimulation,
    free: ffi::FreeInstance,
    enter_init: ffi::EnterInitializationMode,
    exit_init: ffi::InstanceOnly,
    terminate: ffi::InstanceOnly,
    do_step: ffi::DoStep,
    get_f64: ffi::GetF64,
    set_f64: ffi::SetF64,
    get_i64: ffi::GetI64,
    set_i64: ffi::SetI64,
    get_u64: ffi::GetU64,
    set_u64: ffi::SetU64,
    get_u32: ffi::GetU32,
    set_u32: ffi::SetU32,
    get_bool: ffi::GetBool,
    set_bool: ffi::SetBool,
    get_str: ffi::GetStr,
    set_str: ffi::SetStr,
    get_state: Option<ffi::GetFmuState>,
    set_state: Option<ffi::SetFmuState>,
    free_state: Option<ffi::FreeFmuState>,
    state_size: Option<ffi::SerializedSize>,
    serialize: Option<ffi::Serialize>,
    deserialize: Option<ffi::Deserialize>,
}

thread_local! {
    /// The FMU's last error message, for the error the host returns.
    static LAST_MESSAGE: RefCell<String> = const { RefCell::new(String::new()) };
}

unsafe extern "C" fn log_message(
    _env: InstanceEnvironment,
    status: Status,
    category: *const c_char,
    message: *const c_char,
) {
    let read = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: the FMU passes NUL-terminated strings (FMI 3.0).
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    let (category, message) = (read(category), read(message));
    eprintln!("fmu [{status}] {category}: {message}");
    if status >= ffi::ERROR {
        LAST_MESSAGE.with(|m| *m.borrow_mut() = message);
    }
}

/// An FMU loaded from its archive, as a model.
pub struct FmuModel {
    // The instance and the functions point into the library: dropped before it (fields
    // drop in order; `Drop` frees the instance first).
    inst: Instance,
    api: Api,
    _lib: libloading::Library,
    dir: tempfile::TempDir,
    md: Description,
    info: ComponentInfo,
    role: String,
    /// Role variable name -> FMU variable name, where they differ.
    to_fmu: BTreeMap<String, String>,
}

// SAFETY: the instance is used by one thread at a time (every call takes &mut self), which
// is what FMI 3.0 asks of an importer.
unsafe impl Send for FmuModel {}

impl Drop for FmuModel {
    fn drop(&mut self) {
        if !self.inst.is_null() {
            // SAFETY: made by this library's fmi3InstantiateCoSimulation, freed once.
            unsafe { (self.api.free)(self.inst) };
            self.inst = std::ptr::null_mut();
        }
    }
}

fn symbol<T: Copy>(lib: &libloading::Library, name: &str) -> Result<T, FmuError> {
    // SAFETY: the FMI 3.0 signature of `name` is T (ffi.rs).
    unsafe { lib.get::<T>(name.as_bytes()) }
        .map(|s| *s)
        .map_err(|e| FmuError::Invalid(format!("the FMU's binary has no {name}: {e}")))
}

fn optional<T: Copy>(lib: &libloading::Library, name: &str) -> Option<T> {
    // SAFETY: as in `symbol`.
    unsafe { lib.get::<T>(name.as_bytes()) }.ok().map(|s| *s)
}

impl FmuModel {
    /// Unpack `path` into a private folder, read its description and load its binary.
    /// `to_fmu` maps the role's variable names to the FMU's.
    pub fn load(
        path: &Path,
        role: &str,
        to_fmu: BTreeMap<String, String>,
    ) -> Result<FmuModel, FmuError> {
        let bytes = std::fs::read(path).map_err(|e| FmuError::io(path, e))?;
        let dir = tempfile::Builder::new()
            .prefix("dam-fmu-")
            .tempdir()
            .map_err(|e| FmuError::io(Path::new("a temporary folder"), e))?;
        crate::archive::unpack(&bytes, dir.path())?;
        let md_path = dir.path().join("modelDescription.xml");
        let text = std::fs::read_to_string(&md_path)
            .map_err(|e| FmuError::Archive(format!("modelDescription.xml: {e}")))?;
        let md = parse_description(&text)?;
        let lib_path = dir
            .path()
            .join("binaries")
            .join(ffi::platform_tuple())
            .join(format!("{}{}", md.identifier, ffi::library_extension()));
        if !lib_path.is_file() {
            return Err(FmuError::Archive(format!(
                "no binary for this platform ({}) in {}",
                lib_path
                    .strip_prefix(dir.path())
                    .unwrap_or(&lib_path)
                    .display(),
                path.display()
            )));
        }
        // SAFETY: loading the FMU's binary runs its initialisers, as any FMI importer does.
        let lib = unsafe { libloading::Library::new(&lib_path) }
            .map_err(|e| FmuError::Invalid(format!("{}: {e}", lib_path.display())))?;
        let api = Api {
            instantiate: symbol(&lib, "fmi3InstantiateCoSimulation")?,
            free: symbol(&lib, "fmi3FreeInstance")?,
            enter_init: symbol(&lib, "fmi3EnterInitializationMode")?,
            exit_init: symbol(&lib, "fmi3ExitInitializationMode")?,
            terminate: symbol(&lib, "fmi3Terminate")?,
            do_step: symbol(&lib, "fmi3DoStep")?,
            get_f64: symbol(&lib, "fmi3GetFloat64")?,
            set_f64: symbol(&lib, "fmi3SetFloat64")?,
            get_i64: symbol(&lib, "fmi3GetInt64")?,
            set_i64: symbol(&lib, "fmi3SetInt64")?,
            get_u64: symbol(&lib, "fmi3GetUInt64")?,
            set_u64: symbol(&lib, "fmi3SetUInt64")?,
            get_u32: symbol(&lib, "fmi3GetUInt32")?,
            set_u32: symbol(&lib, "fmi3SetUInt32")?,
            get_bool: symbol(&lib, "fmi3GetBoolean")?,
            set_bool: symbol(&lib, "fmi3SetBoolean")?,
            get_str: symbol(&lib, "fmi3GetString")?,
            set_str: symbol(&lib, "fmi3SetString")?,
            get_state: optional(&lib, "fmi3GetFMUState"),
            set_state: optional(&lib, "fmi3SetFMUState"),
            free_state: optional(&lib, "fmi3FreeFMUState"),
            state_size: optional(&lib, "fmi3SerializedFMUStateSize"),
            serialize: optional(&lib, "fmi3SerializeFMUState"),
            deserialize: optional(&lib, "fmi3DeserializeFMUState"),
        };
        for fmu_name in to_fmu.values() {
            if !md.vars.iter().any(|v| &v.name == fmu_name) {
                let names: Vec<&str> = md.vars.iter().map(|v| v.name.as_str()).collect();
                let near = schemas::nearest(fmu_name, &names)
                    .map(|n| format!(" (did you mean `{n}`?)"))
                    .unwrap_or_default();
                return Err(FmuError::Invalid(format!(
                    "variables: the FMU has no variable `{fmu_name}`{near}"
                )));
            }
        }
        let mut model = FmuModel {
            inst: std::ptr::null_mut(),
            api,
            _lib: lib,
            dir,
            info: ComponentInfo {
                name: String::new(),
                version: String::new(),
                role: role.to_string(),
                variables: vec![],
                can_get_and_set_state: false,
                needs_fixed_step: false,
                batch: false,
            },
            md,
            role: role.to_string(),
            to_fmu,
        };
        model.info = model.describe_fmu();
        Ok(model)
    }

    fn role_name(&self, fmu_name: &str) -> String {
        self.to_fmu
            .iter()
            .find(|(_, f)| f.as_str() == fmu_name)
            .map(|(r, _)| r.clone())
            .unwrap_or_else(|| fmu_name.to_string())
    }

    fn fmu_var(&self, role_name: &str) -> Result<&FmuVar, ModelError> {
        let fmu_name = self
            .to_fmu
            .get(role_name)
            .map(String::as_str)
            .unwrap_or(role_name);
        self.md
            .vars
            .iter()
            .find(|v| v.name == fmu_name)
            .ok_or_else(|| ModelError::UnknownVariable(format!("the FMU has no `{fmu_name}`")))
    }

    fn var_by_vr(&self, vr: ValueReference) -> Option<&FmuVar> {
        self.md.vars.iter().find(|v| v.vr == vr)
    }

    fn location(&self, v: &FmuVar) -> Location {
        match v.dims.first() {
            Some(DimRef::Structural(r)) => self
                .var_by_vr(*r)
                .and_then(|s| location_of_structural(&s.name))
                .unwrap_or(Location::Free),
            _ => Location::Free,
        }
    }

    fn components_of(v: &FmuVar) -> u32 {
        v.dims
            .iter()
            .skip(1)
            .map(|d| match d {
                DimRef::Fixed(n) => *n as u32,
                DimRef::Structural(_) => 1,
            })
            .product::<u32>()
            .max(1)
    }

    fn describe_fmu(&self) -> ComponentInfo {
        let versions: Vec<String> = crate::layout::ALL_LOCATIONS
            .iter()
            .map(|l| mesh_version_name(*l))
            .collect();
        let mut variables = Vec::new();
        for v in &self.md.vars {
            let causality = match v.causality.as_str() {
                "input" if !versions.contains(&v.name) => Causality::Input,
                "output" => Causality::Output,
                _ => continue,
            };
            let (kind, location, components) = match (v.ty, v.dims.is_empty()) {
                (FmiType::Float64, true) => (ValueKind::F64, Location::Scalar, 1),
                (FmiType::Int64 | FmiType::UInt64, true) => (ValueKind::I64, Location::Scalar, 1),
                (FmiType::Boolean, true) => (ValueKind::Bool, Location::Scalar, 1),
                (FmiType::String, true) => (ValueKind::Text, Location::Scalar, 1),
                (FmiType::Float64, false) => {
                    (ValueKind::Field, self.location(v), Self::components_of(v))
                }
                (FmiType::UInt32, false) => {
                    (ValueKind::Indices, self.location(v), Self::components_of(v))
                }
                _ => continue,
            };
            let unit = if kind == ValueKind::Indices {
                "-".to_string()
            } else {
                v.unit.clone()
            };
            variables.push(VariableInfo::of_kind(
                &self.role_name(&v.name),
                causality,
                kind,
                location,
                &unit,
                components,
                &v.description,
            ));
        }
        ComponentInfo {
            name: self.md.model_name.clone(),
            version: self.md.version.clone(),
            role: self.role.clone(),
            variables,
            can_get_and_set_state: self.md.can_state
                && self.api.get_state.is_some()
                && self.api.deserialize.is_some(),
            needs_fixed_step: !self.md.variable_step,
            // The contract's wrapper answers batches for any model it serves.
            batch: false,
        }
    }

    fn check(
        &self,
        status: Status,
        what: &str,
        kind: fn(String) -> ModelError,
    ) -> Result<(), ModelError> {
        if status <= ffi::WARNING {
            return Ok(());
        }
        let last = LAST_MESSAGE.with(|m| std::mem::take(&mut *m.borrow_mut()));
        let detail = if last.is_empty() {
            String::new()
        } else {
            format!(": {last}")
        };
        Err(kind(format!(
            "the FMU's {what} returned status {status}{detail}"
        )))
    }

    fn need_instance(&self) -> Result<Instance, ModelError> {
        if self.inst.is_null() {
            Err(ModelError::OutOfOrder("the FMU is not instantiated".into()))
        } else {
            Ok(self.inst)
        }
    }

    fn get_u64(&self, vr: ValueReference) -> Result<u64, ModelError> {
        let inst = self.need_instance()?;
        let mut x = 0u64;
        // SAFETY: one value reference, room for one value.
        let s = unsafe { (self.api.get_u64)(inst, &vr, 1, &mut x, 1) };
        self.check(s, "fmi3GetUInt64", ModelError::Other)?;
        Ok(x)
    }

    fn size(&self, v: &FmuVar) -> Result<usize, ModelError> {
        let mut n = 1usize;
        for d in &v.dims {
            n *= match d {
                DimRef::Fixed(k) => *k,
                DimRef::Structural(r) => self.get_u64(*r)? as usize,
            };
        }
        Ok(n)
    }

    /// The version of the FMU's solid mesh: its `mesh_version` output, 0 without one.
    fn mesh_version(&mut self) -> Result<u64, ModelError> {
        let Some(v) = self
            .md
            .vars
            .iter()
            .find(|v| v.name == "mesh_version" && v.causality == "output")
        else {
            return Ok(0);
        };
        let (vr, ty) = (v.vr, v.ty);
        let inst = self.need_instance()?;
        match ty {
            FmiType::Float64 => {
                let mut x = 0.0;
                // SAFETY: one value reference, one value.
                let s = unsafe { (self.api.get_f64)(inst, &vr, 1, &mut x, 1) };
                self.check(s, "fmi3GetFloat64", ModelError::Other)?;
                Ok(x as u64)
            }
            FmiType::Int64 => {
                let mut x = 0i64;
                // SAFETY: as above.
                let s = unsafe { (self.api.get_i64)(inst, &vr, 1, &mut x, 1) };
                self.check(s, "fmi3GetInt64", ModelError::Other)?;
                Ok(x as u64)
            }
            _ => Ok(0),
        }
    }

    fn set_parameters(&mut self, params: &Params) -> Result<(), ModelError> {
        let inst = self.need_instance()?;
        if let Some(p) =
            self.md.vars.iter().find(|v| {
                v.name == PARAMETERS && v.ty == FmiType::String && v.causality == "parameter"
            })
        {
            let text = CString::new(params.to_string())
                .map_err(|_| ModelError::BadParameter("parameters hold a NUL byte".into()))?;
            let ptr = text.as_ptr();
            // SAFETY: one value reference, one string.
            let s = unsafe { (self.api.set_str)(inst, &p.vr, 1, &ptr, 1) };
            return self.check(s, "fmi3SetString(parameters)", ModelError::BadParameter);
        }
        let Some(map) = params.as_object() else {
            return Ok(());
        };
        let mut ignored = Vec::new();
        for (key, value) in map {
            let Ok(v) = self.fmu_var(key).cloned() else {
                ignored.push(key.as_str());
                continue;
            };
            if !v.settable_before_initialization() || !v.dims.is_empty() {
                ignored.push(key.as_str());
                continue;
            }
            let bad = || {
                ModelError::BadParameter(format!(
                    "`{key}`: the FMU's `{}` is a {}",
                    v.name,
                    v.ty.element()
                ))
            };
            // SAFETY (each call): one value reference, one value.
            let s = match v.ty {
                FmiType::Float64 => {
                    let x = value.as_f64().ok_or_else(bad)?;
                    unsafe { (self.api.set_f64)(inst, &v.vr, 1, &x, 1) }
                }
                FmiType::Int64 => {
                    let x = value.as_i64().ok_or_else(bad)?;
                    unsafe { (self.api.set_i64)(inst, &v.vr, 1, &x, 1) }
                }
                FmiType::UInt64 => {
                    let x = value.as_u64().ok_or_else(bad)?;
                    unsafe { (self.api.set_u64)(inst, &v.vr, 1, &x, 1) }
                }
                FmiType::Boolean => {
                    let x = value.as_bool().ok_or_else(bad)?;
                    unsafe { (self.api.set_bool)(inst, &v.vr, 1, &x, 1) }
                }
                FmiType::String => {
                    let t = CString::new(value.as_str().ok_or_else(bad)?).map_err(|_| bad())?;
                    let ptr = t.as_ptr();
                    unsafe { (self.api.set_str)(inst, &v.vr, 1, &ptr, 1) }
                }
                FmiType::UInt32 => return Err(bad()),
            };
            self.check(s, &format!("setting `{key}`"), ModelError::BadParameter)?;
        }
        if !ignored.is_empty() {
            tracing::info!(
                "parameters the FMU has no parameter for (left to it): {}",
                ignored.join(", ")
            );
        }
        Ok(())
    }
}

impl Model for FmuModel {
    fn describe(&self) -> ComponentInfo {
        self.info.clone()
    }

    fn instantiate(&mut self, params: &Params) -> Result<(), ModelError> {
        let c = |s: &str| CString::new(s).unwrap_or_default();
        let name = c(&self.role);
        let token = c(&self.md.token);
        let mut resources = self.dir.path().join("resources").display().to_string();
        resources.push(std::path::MAIN_SEPARATOR);
        let resources = c(&resources);
        // SAFETY: NUL-terminated strings that outlive the call; no intermediate variables.
        let inst = unsafe {
            (self.api.instantiate)(
                name.as_ptr(),
                token.as_ptr(),
                resources.as_ptr(),
                false,
                false,
                false,
                false,
                std::ptr::null(),
                0,
                std::ptr::null_mut(),
                Some(log_message),
                None,
            )
        };
        if inst.is_null() {
            let last = LAST_MESSAGE.with(|m| std::mem::take(&mut *m.borrow_mut()));
            return Err(ModelError::BadParameter(format!(
                "the FMU refused to instantiate: {last}"
            )));
        }
        self.inst = inst;
        self.set_parameters(params)
    }

    fn entries(&self, location: Location) -> Option<usize> {
        let name = format!("n_{}", location.as_str());
        let v = self
            .md
            .vars
            .iter()
            .find(|v| v.name == name && v.causality == "structuralParameter")?;
        self.get_u64(v.vr).ok().map(|n| n as usize)
    }

    fn components(&self, name: &str) -> Option<u32> {
        self.fmu_var(name).ok().map(Self::components_of)
    }

    fn enter_initialization(&mut self, start_time: f64, stop_time: f64) -> Result<(), ModelError> {
        let inst = self.need_instance()?;
        // SAFETY: an instance of this library.
        let s = unsafe { (self.api.enter_init)(inst, false, 0.0, start_time, true, stop_time) };
        self.check(s, "fmi3EnterInitializationMode", ModelError::BadParameter)
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        let inst = self.need_instance()?;
        // SAFETY: an instance of this library.
        let s = unsafe { (self.api.exit_init)(inst) };
        self.check(s, "fmi3ExitInitializationMode", ModelError::StepFailed)
    }

    fn set(&mut self, name: &str, value: Value) -> Result<(), ModelError> {
        let inst = self.need_instance()?;
        let v = self.fmu_var(name)?.clone();
        let (version, location) = match &value {
            Value::Field(f) => (Some(f.mesh_version), f.location),
            Value::Indices(f) => (Some(f.mesh_version), f.location),
            _ => (None, Location::Scalar),
        };
        if let Some(version) = version {
            let vname = mesh_version_name(location);
            if let Some(m) = self
                .md
                .vars
                .iter()
                .find(|m| m.name == vname && m.causality == "input")
            {
                // SAFETY: one value reference, one value.
                let s = unsafe { (self.api.set_u64)(inst, &m.vr, 1, &version, 1) };
                self.check(s, &format!("setting `{vname}`"), ModelError::BadValue)?;
            }
        }
        let vr = v.vr;
        // SAFETY (each call): one value reference and as many values as given.
        let s = match (v.ty, value) {
            (FmiType::Float64, Value::Field(f)) => unsafe {
                (self.api.set_f64)(inst, &vr, 1, f.data.as_ptr(), f.data.len())
            },
            (FmiType::Float64, Value::F64 { value }) => unsafe {
                (self.api.set_f64)(inst, &vr, 1, &value, 1)
            },
            (FmiType::Float64, Value::I64 { value }) => {
                let x = value as f64;
                unsafe { (self.api.set_f64)(inst, &vr, 1, &x, 1) }
            }
            (FmiType::UInt32, Value::Indices(f)) => unsafe {
                (self.api.set_u32)(inst, &vr, 1, f.data.as_ptr(), f.data.len())
            },
            (FmiType::Int64, Value::I64 { value }) => unsafe {
                (self.api.set_i64)(inst, &vr, 1, &value, 1)
            },
            (FmiType::UInt64, Value::I64 { value }) => {
                let x = u64::try_from(value)
                    .map_err(|_| ModelError::BadValue(format!("`{name}` cannot be negative")))?;
                unsafe { (self.api.set_u64)(inst, &vr, 1, &x, 1) }
            }
            (FmiType::Boolean, Value::Bool { value }) => unsafe {
                (self.api.set_bool)(inst, &vr, 1, &value, 1)
            },
            (FmiType::String, Value::Text { value }) => {
                let t = CString::new(value)
                    .map_err(|_| ModelError::BadValue(format!("`{name}` holds a NUL byte")))?;
                let ptr = t.as_ptr();
                unsafe { (self.api.set_str)(inst, &vr, 1, &ptr, 1) }
            }
            (ty, other) => {
                return Err(ModelError::BadValue(format!(
                    "`{name}` is an FMU {} and cannot take a {:?}",
                    ty.element(),
                    other.kind()
                )))
            }
        };
        self.check(s, &format!("setting `{name}`"), ModelError::BadValue)
    }

    fn get(&mut self, name: &str) -> Result<Value, ModelError> {
        let inst = self.need_instance()?;
        let v = self.fmu_var(name)?.clone();
        let vr = v.vr;
        let n = self.size(&v)?;
        let what = format!("reading `{name}`");
        if !v.dims.is_empty() {
            let location = self.location(&v);
            let components = Self::components_of(&v);
            let mesh_version = match location {
                Location::SolidNodes | Location::SolidTriangles | Location::SolidTetrahedra => {
                    self.mesh_version()?
                }
                _ => 0,
            };
            return match v.ty {
                FmiType::Float64 => {
                    let mut data = vec![0.0; n];
                    // SAFETY: room for the n values of the array.
                    let s = unsafe { (self.api.get_f64)(inst, &vr, 1, data.as_mut_ptr(), n) };
                    self.check(s, &what, ModelError::Other)?;
                    Ok(Value::Field(Field {
                        location,
                        mesh_version,
                        components,
                        data,
                    }))
                }
                FmiType::UInt32 => {
                    let mut data = vec![0u32; n];
                    // SAFETY: as above.
                    let s = unsafe { (self.api.get_u32)(inst, &vr, 1, data.as_mut_ptr(), n) };
                    self.check(s, &what, ModelError::Other)?;
                    Ok(Value::Indices(IndexField {
                        location,
                        mesh_version,
                        components,
                        data,
                    }))
                }
                ty => Err(ModelError::Other(format!(
                    "`{name}`: arrays of {} are not hosted",
                    ty.element()
                ))),
            };
        }
        // SAFETY (each call): one value reference, one value.
        match v.ty {
            FmiType::Float64 => {
                let mut x = 0.0;
                let s = unsafe { (self.api.get_f64)(inst, &vr, 1, &mut x, 1) };
                self.check(s, &what, ModelError::Other)?;
                Ok(Value::f64(x))
            }
            FmiType::Int64 => {
                let mut x = 0i64;
                let s = unsafe { (self.api.get_i64)(inst, &vr, 1, &mut x, 1) };
                self.check(s, &what, ModelError::Other)?;
                Ok(Value::i64(x))
            }
            FmiType::UInt64 => {
                let mut x = 0u64;
                let s = unsafe { (self.api.get_u64)(inst, &vr, 1, &mut x, 1) };
                self.check(s, &what, ModelError::Other)?;
                Ok(Value::i64(x as i64))
            }
            FmiType::Boolean => {
                let mut x = false;
                let s = unsafe { (self.api.get_bool)(inst, &vr, 1, &mut x, 1) };
                self.check(s, &what, ModelError::Other)?;
                Ok(Value::bool(x))
            }
            FmiType::String => {
                let mut p: *const c_char = std::ptr::null();
                let s = unsafe { (self.api.get_str)(inst, &vr, 1, &mut p, 1) };
                self.check(s, &what, ModelError::Other)?;
                let t = if p.is_null() {
                    String::new()
                } else {
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                };
                Ok(Value::text(t))
            }
            FmiType::UInt32 => {
                let mut x = 0u32;
                let s = unsafe { (self.api.get_u32)(inst, &vr, 1, &mut x, 1) };
                self.check(s, &what, ModelError::Other)?;
                Ok(Value::i64(i64::from(x)))
            }
        }
    }

    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepOutcome, ModelError> {
        let inst = self.need_instance()?;
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, t);
        // SAFETY: an instance of this library; the flags are ours.
        let s = unsafe {
            (self.api.do_step)(
                inst,
                t,
                dt,
                false,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        self.check(
            s,
            &format!("fmi3DoStep at t = {t} s"),
            ModelError::StepFailed,
        )?;
        // The FMU's own count of sub-steps, where it has one (this project's solid does).
        let substeps = match self
            .md
            .vars
            .iter()
            .find(|v| v.name == "substeps" && v.causality == "output" && v.dims.is_empty())
        {
            Some(_) => match self.get("substeps")? {
                Value::F64 { value } if value >= 1.0 => value as u32,
                Value::I64 { value } if value >= 1 => value as u32,
                _ => 1,
            },
            None => 1,
        };
        let mut out = StepOutcome::completed(if early { last } else { t + dt }, substeps);
        out.early_return = early;
        if terminate {
            out.note = "the FMU asked to terminate the simulation".into();
        }
        Ok(out)
    }

    fn get_state(&self) -> Result<Vec<u8>, ModelError> {
        let inst = self.need_instance()?;
        let (Some(get), Some(free), Some(size), Some(ser)) = (
            self.api.get_state,
            self.api.free_state,
            self.api.state_size,
            self.api.serialize,
        ) else {
            return Err(ModelError::Other("the FMU cannot save its state".into()));
        };
        let mut state: FmuState = std::ptr::null_mut();
        // SAFETY: the FMU fills `state`; it is freed below whatever happens.
        let s = unsafe { get(inst, &mut state) };
        self.check(s, "fmi3GetFMUState", ModelError::Other)?;
        let mut n = 0usize;
        let mut bytes = Vec::new();
        let mut s = unsafe { size(inst, state, &mut n) };
        if s <= ffi::WARNING {
            bytes = vec![0u8; n];
            s = unsafe { ser(inst, state, bytes.as_mut_ptr(), n) };
        }
        unsafe { free(inst, &mut state) };
        self.check(s, "fmi3SerializeFMUState", ModelError::Other)?;
        Ok(bytes)
    }

    fn set_state(&mut self, state: &[u8]) -> Result<(), ModelError> {
        let inst = self.need_instance()?;
        let (Some(de), Some(set), Some(free)) = (
            self.api.deserialize,
            self.api.set_state,
            self.api.free_state,
        ) else {
            return Err(ModelError::BadState(
                "the FMU cannot restore a state".into(),
            ));
        };
        let mut fs: FmuState = std::ptr::null_mut();
        // SAFETY: `state` is valid for its length; the FMU's state is freed below.
        let s = unsafe { de(inst, state.as_ptr(), state.len(), &mut fs) };
        self.check(s, "fmi3DeserializeFMUState", ModelError::BadState)?;
        let s = unsafe { set(inst, fs) };
        unsafe { free(inst, &mut fs) };
        self.check(s, "fmi3SetFMUState", ModelError::BadState)
    }

    fn terminate(&mut self) -> Result<(), ModelError> {
        let inst = self.need_instance()?;
        // SAFETY: an instance of this library.
        let s = unsafe { (self.api.terminate)(inst) };
        self.check(s, "fmi3Terminate", ModelError::Other)
    }
}
