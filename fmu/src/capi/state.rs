//! The FMU's state: getting and setting it, and its serialization (the bytes of the
//! component's saved state).

use super::{slice, slice_mut, with};
use crate::ffi::{self, FmuState, Instance, Status};
use schemas::{Call, ReplyData};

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
