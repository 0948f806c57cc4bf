//! The FMI 3.0 C API of the FMU binary (Co-Simulation only), over one of the built-in
//! components in its contract state machine.
//!
//! Every function takes the pointers the FMI 3.0 standard describes (valid for the lengths
//! given, an instance made by `fmi3InstantiateCoSimulation`); that is the safety contract of
//! each. No panic crosses into the caller: one becomes `fmi3Fatal`, with a log message.
#![allow(clippy::missing_safety_doc)]

mod instance;
mod lifecycle;
mod state;
mod unsupported;
mod values;

pub use lifecycle::*;
pub use state::*;
pub use unsupported::*;
pub use values::*;

use crate::ffi::{self, Instance, Status};
use instance::Inst;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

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
