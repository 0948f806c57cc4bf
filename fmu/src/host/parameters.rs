//! The role's parameters handed to the FMU before its initialization: as one JSON String
//! parameter `parameters` when it has one, otherwise key by key to its parameters and to the
//! start values an importer may choose.

use super::FmuModel;
use crate::layout::{FmiType, PARAMETERS};
use schemas::{ModelError, Params};
use std::ffi::CString;

impl FmuModel {
    pub(super) fn set_parameters(&mut self, params: &Params) -> Result<(), ModelError> {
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
