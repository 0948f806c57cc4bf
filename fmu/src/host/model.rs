//! The model's calls (`impl Model for FmuModel`): instantiation, the modes, getting and
//! setting variables, stepping, and saving and restoring the FMU's state.

use super::api::{log_message, LAST_MESSAGE};
use super::FmuModel;
use crate::ffi::{self, FmuState};
use crate::layout::{mesh_version_name, FmiType};
use schemas::{
    ComponentInfo, Field, IndexField, Location, Model, ModelError, Params, StepOutcome, Value,
};
use std::ffi::{c_char, CStr, CString};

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
