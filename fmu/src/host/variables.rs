//! How the host's FMI variables become the contract's: the role's names mapped to the FMU's,
//! an array's location and components from its dimensions, the solid mesh version, and the
//! component's variables as the bus shows them.

use super::description::{DimRef, FmuVar};
use super::FmuModel;
use crate::ffi::ValueReference;
use crate::layout::{location_of_structural, mesh_version_name, FmiType};
use schemas::{Causality, ComponentInfo, Location, ModelError, ValueKind, VariableInfo};

impl FmuModel {
    fn role_name(&self, fmu_name: &str) -> String {
        self.to_fmu
            .iter()
            .find(|(_, f)| f.as_str() == fmu_name)
            .map(|(r, _)| r.clone())
            .unwrap_or_else(|| fmu_name.to_string())
    }

    pub(super) fn fmu_var(&self, role_name: &str) -> Result<&FmuVar, ModelError> {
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

    pub(super) fn location(&self, v: &FmuVar) -> Location {
        match v.dims.first() {
            Some(DimRef::Structural(r)) => self
                .var_by_vr(*r)
                .and_then(|s| location_of_structural(&s.name))
                .unwrap_or(Location::Free),
            _ => Location::Free,
        }
    }

    pub(super) fn components_of(v: &FmuVar) -> u32 {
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

    pub(super) fn describe_fmu(&self) -> ComponentInfo {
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

    pub(super) fn get_u64(&self, vr: ValueReference) -> Result<u64, ModelError> {
        let inst = self.need_instance()?;
        let mut x = 0u64;
        // SAFETY: one value reference, room for one value.
        let s = unsafe { (self.api.get_u64)(inst, &vr, 1, &mut x, 1) };
        self.check(s, "fmi3GetUInt64", ModelError::Other)?;
        Ok(x)
    }

    pub(super) fn size(&self, v: &FmuVar) -> Result<usize, ModelError> {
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
    pub(super) fn mesh_version(&mut self) -> Result<u64, ModelError> {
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
}
