//! Getting and setting variables: fmi3GetX and fmi3SetX for each type the FMU has, by
//! value reference.

use super::instance::Values;
use super::{slice, slice_mut, text, with};
use crate::ffi::{self, Instance, Status, ValueReference};
use crate::layout::FmiType;
use std::ffi::{c_char, CString};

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
