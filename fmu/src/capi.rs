//! The FMI 3.0 C API of the FMU binary (Co-Simulation only), over one of the built-in
//! components in its contract state machine.
//!
//! Every function takes the pointers the FMI 3.0 standard describes (valid for the lengths
//! given, an instance made by `fmi3InstantiateCoSimulation`); that is the safety contract of
//! each. No panic crosses into the caller: one becomes `fmi3Fatal`, with a log message.
#![allow(clippy::missing_safety_doc)]

use crate::ffi::{
    self, FmuState, Instance, InstanceEnvironment, LogMessage, Status, ValueReference,
};
use crate::layout::{FmiType, FmuVariable, Slot};
use crate::{Hosted, Resource, RESOURCE_FILE};
use schemas::{Call, Field, IndexField, Location, ReplyData, Value, ValueKind};
use std::collections::{BTreeMap, HashMap};
use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Instantiated,
    Initialization,
    Step,
    Terminated,
}

struct Inst {
    name: String,
    resource: Resource,
    comp: Box<dyn Hosted>,
    params: serde_json::Value,
    phase: Phase,
    time: f64,
    log: LogMessage,
    env: InstanceEnvironment,
    /// Mesh versions the importer set for the inputs at a location.
    versions: HashMap<Location, u64>,
    /// Sizes the importer set for a location whose count the model leaves open.
    sizes: BTreeMap<u32, usize>,
    /// The strings last handed out by fmi3GetString (valid until the next call).
    strings: Vec<CString>,
}

/// The values of one variable.
enum Values {
    F64(Vec<f64>),
    I64(Vec<i64>),
    U64(Vec<u64>),
    U32(Vec<u32>),
    Bool(Vec<bool>),
    Text(String),
}

impl Inst {
    fn log(&self, status: Status, message: &str) {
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

    fn variable(&self, vr: ValueReference) -> Result<FmuVariable, String> {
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

    fn size(&self, v: &FmuVariable) -> usize {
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

    fn get(&mut self, vr: ValueReference) -> Result<(FmiType, Values), String> {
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

    fn set(&mut self, vr: ValueReference, values: Values) -> Result<(), String> {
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

/// Run `f` on the instance, turning an error into a logged `fmi3Error` and a panic into
/// `fmi3Fatal`.
unsafe fn with(instance: Instance, f: impl FnOnce(&mut Inst) -> Result<Status, String>) -> Status {
    if instance.is_null() {
        return ffi::ERROR;
    }
    // SAFETY: a pointer fmi3InstantiateCoSimulation returned (the caller's contract).
    let inst = unsafe { &mut *(instance as *mut Inst) };
    match catch_unwind(AssertUnwindSafe(|| f(inst))) {
        Ok(Ok(s)) => s,
        Ok(Err(message)) => {
            inst.log(ffi::ERROR, &message);
            ffi::ERROR
        }
        Err(panic) => {
            let m = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            inst.log(ffi::FATAL, &format!("panic: {m}"));
            ffi::FATAL
        }
    }
}

unsafe fn slice<'a, T>(p: *const T, n: usize) -> &'a [T] {
    if n == 0 || p.is_null() {
        &[]
    } else {
        // SAFETY: the caller's contract: p points to n values.
        unsafe { std::slice::from_raw_parts(p, n) }
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> &'a mut [T] {
    if n == 0 || p.is_null() {
        &mut []
    } else {
        // SAFETY: the caller's contract: p points to room for n values.
        unsafe { std::slice::from_raw_parts_mut(p, n) }
    }
}

unsafe fn text(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: a NUL-terminated string (the caller's contract).
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

fn instantiate(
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

#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    _instance: Instance,
    _logging_on: bool,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    ffi::OK
}

#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate: *const ValueReference,
    _n_required_intermediate: usize,
    env: InstanceEnvironment,
    log: LogMessage,
    _intermediate_update: ffi::IntermediateUpdate,
) -> Instance {
    let (name, token, resources) = unsafe {
        (
            text(instance_name),
            text(instantiation_token),
            text(resource_path),
        )
    };
    let report = |m: &str| {
        if let Some(cb) = log {
            let cat = CString::new("logStatusError").unwrap_or_default();
            let msg = CString::new(format!("{name}: {m}").replace('\0', " ")).unwrap_or_default();
            // SAFETY: the importer's callback.
            unsafe { cb(env, ffi::ERROR, cat.as_ptr(), msg.as_ptr()) };
        }
    };
    if event_mode_used {
        report("this FMU has no event mode");
        return std::ptr::null_mut();
    }
    let made = catch_unwind(AssertUnwindSafe(|| {
        instantiate(name.clone(), token, resources, log, env)
    }));
    match made {
        Ok(Ok(inst)) => Box::into_raw(Box::new(inst)) as *mut c_void,
        Ok(Err(m)) => {
            report(&m);
            std::ptr::null_mut()
        }
        Err(_) => {
            report("panic while instantiating");
            std::ptr::null_mut()
        }
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: Instance) {
    if !instance.is_null() {
        // SAFETY: made by Box::into_raw in fmi3InstantiateCoSimulation.
        let inst = unsafe { Box::from_raw(instance as *mut Inst) };
        let _ = catch_unwind(AssertUnwindSafe(move || drop(inst)));
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: Instance,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    stop_time_defined: bool,
    stop_time: f64,
) -> Status {
    unsafe {
        with(instance, |i| {
            if i.phase != Phase::Instantiated {
                return Err(format!("enter initialization in {:?}", i.phase));
            }
            i.comp
                .call(Call::Instantiate {
                    params: i.params.clone(),
                })
                .map_err(|e| e.to_string())?;
            for v in &i.resource.layout.variables {
                if let Slot::Structural(loc) = v.slot {
                    let start = v.start.first().copied().unwrap_or(0.0) as usize;
                    if let Some(n) = i.comp.entries(loc) {
                        if n != start {
                            return Err(format!(
                                "these parameters give {n} {}, but this FMU was exported for {start}: export it again for them",
                                loc.as_str()
                            ));
                        }
                    }
                }
            }
            let stop = if stop_time_defined {
                stop_time
            } else {
                f64::MAX
            };
            i.comp
                .call(Call::EnterInitialization {
                    start_time,
                    stop_time: stop,
                })
                .map_err(|e| e.to_string())?;
            i.time = start_time;
            i.phase = Phase::Initialization;
            Ok(ffi::OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: Instance) -> Status {
    unsafe {
        with(instance, |i| {
            i.comp
                .call(Call::ExitInitialization)
                .map_err(|e| e.to_string())?;
            i.phase = Phase::Step;
            Ok(ffi::OK)
        })
    }
}

#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3DoStep(
    instance: Instance,
    current: f64,
    step: f64,
    _no_set_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    unsafe {
        with(instance, |i| {
            let reply = i.comp.call(Call::DoStep {
                t: current,
                dt: step,
            });
            let outcome = match reply {
                Ok(ReplyData::Step(s)) => s,
                Ok(other) => return Err(format!("do_step answered {other:?}")),
                Err(e) => return Err(e.to_string()),
            };
            i.time = outcome.time_reached;
            for (p, v) in [
                (event_handling_needed, false),
                (terminate_simulation, false),
                (early_return, outcome.early_return),
            ] {
                if !p.is_null() {
                    *p = v;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = i.time;
            }
            Ok(ffi::OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: Instance) -> Status {
    unsafe {
        with(instance, |i| {
            if matches!(i.phase, Phase::Initialization | Phase::Step) {
                i.comp.call(Call::Terminate).map_err(|e| e.to_string())?;
            }
            i.phase = Phase::Terminated;
            Ok(ffi::OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: Instance) -> Status {
    unsafe {
        with(instance, |i| {
            i.comp = crate::component(&i.resource.role).map_err(|e| e.to_string())?;
            i.params = i.resource.params.clone();
            i.phase = Phase::Instantiated;
            i.time = 0.0;
            i.versions.clear();
            i.sizes.clear();
            Ok(ffi::OK)
        })
    }
}

/// fmi3GetX: the values of each value reference in turn, `n_values` in all.
unsafe fn get_typed<T: Copy>(
    instance: Instance,
    vrs: *const ValueReference,
    nvr: usize,
    values: *mut T,
    n_values: usize,
    ty: FmiType,
    pick: fn(Values) -> Option<Vec<T>>,
) -> Status {
    unsafe {
        let vrs = slice(vrs, nvr);
        let out = slice_mut(values, n_values);
        with(instance, |i| {
            let mut at = 0;
            for &vr in vrs {
                let (have, got) = i.get(vr)?;
                if have != ty {
                    return Err(format!(
                        "value reference {vr} is a {}, not a {}",
                        have.element(),
                        ty.element()
                    ));
                }
                let got = pick(got).ok_or_else(|| format!("value reference {vr}: wrong type"))?;
                let end = at + got.len();
                if end > out.len() {
                    return Err(format!(
                        "{n_values} values asked for, but the variables have more (value reference {vr} has {})",
                        got.len()
                    ));
                }
                out[at..end].copy_from_slice(&got);
                at = end;
            }
            if at != out.len() {
                return Err(format!(
                    "{n_values} values asked for, the variables have {at}"
                ));
            }
            Ok(ffi::OK)
        })
    }
}

/// fmi3SetX: the values of each value reference in turn, by the variable's current size.
unsafe fn set_typed<T: Copy>(
    instance: Instance,
    vrs: *const ValueReference,
    nvr: usize,
    values: *const T,
    n_values: usize,
    ty: FmiType,
    wrap: fn(Vec<T>) -> Values,
) -> Status {
    unsafe {
        let vrs = slice(vrs, nvr);
        let input = slice(values, n_values);
        with(instance, |i| {
            let mut at = 0;
            for &vr in vrs {
                let v = i.variable(vr)?;
                if v.ty != ty {
                    return Err(format!(
                        "`{}` is a {}, not a {}",
                        v.name,
                        v.ty.element(),
                        ty.element()
                    ));
                }
                // A lone array whose size the model leaves open takes the values given.
                let n = if vrs.len() == 1 && !v.dims.is_empty() {
                    n_values
                } else {
                    i.size(&v).max(1)
                };
                let chunk = input.get(at..at + n).ok_or_else(|| {
                    format!("`{}` needs {n} values, {} given in all", v.name, n_values)
                })?;
                i.set(vr, wrap(chunk.to_vec()))?;
                at += n;
            }
            if at != input.len() {
                return Err(format!("{n_values} values given, the variables take {at}"));
            }
            Ok(ffi::OK)
        })
    }
}

macro_rules! get_set {
    ($get:ident, $set:ident, $t:ty, $ty:expr, $variant:ident) => {
        #[no_mangle]
        pub unsafe extern "C" fn $get(
            instance: Instance,
            vrs: *const ValueReference,
            nvr: usize,
            values: *mut $t,
            n_values: usize,
        ) -> Status {
            unsafe {
                get_typed(instance, vrs, nvr, values, n_values, $ty, |v| match v {
                    Values::$variant(x) => Some(x),
                    _ => None,
                })
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn $set(
            instance: Instance,
            vrs: *const ValueReference,
            nvr: usize,
            values: *const $t,
            n_values: usize,
        ) -> Status {
            unsafe { set_typed(instance, vrs, nvr, values, n_values, $ty, Values::$variant) }
        }
    };
}

get_set!(fmi3GetFloat64, fmi3SetFloat64, f64, FmiType::Float64, F64);
get_set!(fmi3GetInt64, fmi3SetInt64, i64, FmiType::Int64, I64);
get_set!(fmi3GetUInt64, fmi3SetUInt64, u64, FmiType::UInt64, U64);
get_set!(fmi3GetUInt32, fmi3SetUInt32, u32, FmiType::UInt32, U32);
get_set!(fmi3GetBoolean, fmi3SetBoolean, bool, FmiType::Boolean, Bool);

#[no_mangle]
pub unsafe extern "C" fn fmi3GetString(
    instance: Instance,
    vrs: *const ValueReference,
    nvr: usize,
    values: *mut *const c_char,
    n_values: usize,
) -> Status {
    unsafe {
        let vrs = slice(vrs, nvr);
        let out = slice_mut(values, n_values);
        with(instance, |i| {
            if vrs.len() != out.len() {
                return Err(format!(
                    "{} strings asked for {} variables",
                    out.len(),
                    vrs.len()
                ));
            }
            let mut strings = Vec::with_capacity(vrs.len());
            for &vr in vrs {
                match i.get(vr)? {
                    (_, Values::Text(t)) => {
                        strings.push(CString::new(t.replace('\0', " ")).unwrap_or_default())
                    }
                    _ => return Err(format!("value reference {vr} is not a String")),
                }
            }
            for (o, s) in out.iter_mut().zip(&strings) {
                *o = s.as_ptr();
            }
            i.strings = strings;
            Ok(ffi::OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetString(
    instance: Instance,
    vrs: *const ValueReference,
    nvr: usize,
    values: *const *const c_char,
    n_values: usize,
) -> Status {
    unsafe {
        let vrs = slice(vrs, nvr);
        let input: Vec<String> = slice(values, n_values).iter().map(|p| text(*p)).collect();
        with(instance, |i| {
            if vrs.len() != input.len() {
                return Err(format!(
                    "{} strings given for {} variables",
                    input.len(),
                    vrs.len()
                ));
            }
            for (&vr, t) in vrs.iter().zip(input) {
                let v = i.variable(vr)?;
                if v.ty != FmiType::String {
                    return Err(format!("`{}` is not a String", v.name));
                }
                i.set(vr, Values::Text(t))?;
            }
            Ok(ffi::OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(instance: Instance, state: *mut FmuState) -> Status {
    unsafe {
        with(instance, |i| {
            if state.is_null() {
                return Err("no place for the state".into());
            }
            let bytes = match i.comp.call(Call::GetState).map_err(|e| e.to_string())? {
                ReplyData::State { state } => state,
                other => return Err(format!("get_state answered {other:?}")),
            };
            if !(*state).is_null() {
                drop(Box::from_raw(*state as *mut Vec<u8>));
            }
            *state = Box::into_raw(Box::new(bytes)) as FmuState;
            Ok(ffi::OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(instance: Instance, state: FmuState) -> Status {
    unsafe {
        with(instance, |i| {
            if state.is_null() {
                return Err("no state given".into());
            }
            let bytes = (*(state as *const Vec<u8>)).clone();
            let time = bytes
                .get(..8)
                .and_then(|b| b.try_into().ok())
                .map(f64::from_le_bytes);
            i.comp
                .call(Call::SetState { state: bytes })
                .map_err(|e| e.to_string())?;
            if let Some(t) = time {
                i.time = t;
            }
            Ok(ffi::OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(_instance: Instance, state: *mut FmuState) -> Status {
    unsafe {
        if !state.is_null() && !(*state).is_null() {
            drop(Box::from_raw(*state as *mut Vec<u8>));
            *state = std::ptr::null_mut();
        }
    }
    ffi::OK
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    _instance: Instance,
    state: FmuState,
    size: *mut usize,
) -> Status {
    unsafe {
        if state.is_null() || size.is_null() {
            return ffi::ERROR;
        }
        *size = (*(state as *const Vec<u8>)).len();
    }
    ffi::OK
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    _instance: Instance,
    state: FmuState,
    out: *mut u8,
    size: usize,
) -> Status {
    unsafe {
        if state.is_null() {
            return ffi::ERROR;
        }
        let bytes = &*(state as *const Vec<u8>);
        if bytes.len() != size {
            return ffi::ERROR;
        }
        slice_mut(out, size).copy_from_slice(bytes);
    }
    ffi::OK
}

#[no_mangle]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    _instance: Instance,
    bytes: *const u8,
    size: usize,
    state: *mut FmuState,
) -> Status {
    unsafe {
        if state.is_null() {
            return ffi::ERROR;
        }
        let v = slice(bytes, size).to_vec();
        *state = Box::into_raw(Box::new(v)) as FmuState;
    }
    ffi::OK
}

/// The rest of the FMI 3.0 API (Model Exchange, Scheduled Execution, event mode, clocks,
/// derivatives, the other integer and float widths): exported so that a tool finds every
/// symbol, each refusing with fmi3Error. Only the instance argument is read.
macro_rules! unsupported {
    ($($name:ident),* $(,)?) => {
        $(
            #[no_mangle]
            pub unsafe extern "C" fn $name(instance: Instance) -> Status {
                unsafe {
                    with(instance, |_| {
                        Err(concat!(stringify!($name), " is not supported by this Co-Simulation FMU").into())
                    })
                }
            }
        )*
    };
}

unsupported!(
    fmi3EnterEventMode,
    fmi3EnterStepMode,
    fmi3GetFloat32,
    fmi3GetInt8,
    fmi3GetUInt8,
    fmi3GetInt16,
    fmi3GetUInt16,
    fmi3GetInt32,
    fmi3GetBinary,
    fmi3GetClock,
    fmi3SetFloat32,
    fmi3SetInt8,
    fmi3SetUInt8,
    fmi3SetInt16,
    fmi3SetUInt16,
    fmi3SetInt32,
    fmi3SetBinary,
    fmi3SetClock,
    fmi3GetNumberOfVariableDependencies,
    fmi3GetVariableDependencies,
    fmi3GetDirectionalDerivative,
    fmi3GetAdjointDerivative,
    fmi3EnterConfigurationMode,
    fmi3ExitConfigurationMode,
    fmi3GetIntervalDecimal,
    fmi3GetIntervalFraction,
    fmi3GetShiftDecimal,
    fmi3GetShiftFraction,
    fmi3SetIntervalDecimal,
    fmi3SetIntervalFraction,
    fmi3SetShiftDecimal,
    fmi3SetShiftFraction,
    fmi3EvaluateDiscreteStates,
    fmi3UpdateDiscreteStates,
    fmi3EnterContinuousTimeMode,
    fmi3CompletedIntegratorStep,
    fmi3SetTime,
    fmi3SetContinuousStates,
    fmi3GetContinuousStateDerivatives,
    fmi3GetEventIndicators,
    fmi3GetContinuousStates,
    fmi3GetNominalsOfContinuousStates,
    fmi3GetNumberOfEventIndicators,
    fmi3GetNumberOfContinuousStates,
    fmi3GetOutputDerivatives,
    fmi3ActivateModelPartition,
);

/// Model Exchange and Scheduled Execution are not offered: no instance.
#[no_mangle]
pub extern "C" fn fmi3InstantiateModelExchange() -> Instance {
    std::ptr::null_mut()
}

#[no_mangle]
pub extern "C" fn fmi3InstantiateScheduledExecution() -> Instance {
    std::ptr::null_mut()
}
