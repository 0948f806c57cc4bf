//! The FMU binary's C API as the host loads it: its functions, looked up by name, and the
//! logger it hands the FMU, which keeps the last error message.

use super::FmuModel;
use crate::ffi::{self, Instance, InstanceEnvironment, Status};
use crate::FmuError;
use schemas::ModelError;
use std::cell::RefCell;
use std::ffi::{c_char, CStr};

pub(super) struct Api {
    pub(super) instantiate: ffi::InstantiateCoSimulation,
    pub(super) free: ffi::FreeInstance,
    pub(super) enter_init: ffi::EnterInitializationMode,
    pub(super) exit_init: ffi::InstanceOnly,
    pub(super) terminate: ffi::InstanceOnly,
    pub(super) do_step: ffi::DoStep,
    pub(super) get_f64: ffi::GetF64,
    pub(super) set_f64: ffi::SetF64,
    pub(super) get_i64: ffi::GetI64,
    pub(super) set_i64: ffi::SetI64,
    pub(super) get_u64: ffi::GetU64,
    pub(super) set_u64: ffi::SetU64,
    pub(super) get_u32: ffi::GetU32,
    pub(super) set_u32: ffi::SetU32,
    pub(super) get_bool: ffi::GetBool,
    pub(super) set_bool: ffi::SetBool,
    pub(super) get_str: ffi::GetStr,
    pub(super) set_str: ffi::SetStr,
    pub(super) get_state: Option<ffi::GetFmuState>,
    pub(super) set_state: Option<ffi::SetFmuState>,
    pub(super) free_state: Option<ffi::FreeFmuState>,
    pub(super) state_size: Option<ffi::SerializedSize>,
    pub(super) serialize: Option<ffi::Serialize>,
    pub(super) deserialize: Option<ffi::Deserialize>,
}

impl Api {
    /// The functions of the FMU's binary: those a Co-Simulation FMU must have, and the
    /// optional ones of its state.
    pub(super) fn load(lib: &libloading::Library) -> Result<Api, FmuError> {
        Ok(Api {
            instantiate: symbol(lib, "fmi3InstantiateCoSimulation")?,
            free: symbol(lib, "fmi3FreeInstance")?,
            enter_init: symbol(lib, "fmi3EnterInitializationMode")?,
            exit_init: symbol(lib, "fmi3ExitInitializationMode")?,
            terminate: symbol(lib, "fmi3Terminate")?,
            do_step: symbol(lib, "fmi3DoStep")?,
            get_f64: symbol(lib, "fmi3GetFloat64")?,
            set_f64: symbol(lib, "fmi3SetFloat64")?,
            get_i64: symbol(lib, "fmi3GetInt64")?,
            set_i64: symbol(lib, "fmi3SetInt64")?,
            get_u64: symbol(lib, "fmi3GetUInt64")?,
            set_u64: symbol(lib, "fmi3SetUInt64")?,
            get_u32: symbol(lib, "fmi3GetUInt32")?,
            set_u32: symbol(lib, "fmi3SetUInt32")?,
            get_bool: symbol(lib, "fmi3GetBoolean")?,
            set_bool: symbol(lib, "fmi3SetBoolean")?,
            get_str: symbol(lib, "fmi3GetString")?,
            set_str: symbol(lib, "fmi3SetString")?,
            get_state: optional(lib, "fmi3GetFMUState"),
            set_state: optional(lib, "fmi3SetFMUState"),
            free_state: optional(lib, "fmi3FreeFMUState"),
            state_size: optional(lib, "fmi3SerializedFMUStateSize"),
            serialize: optional(lib, "fmi3SerializeFMUState"),
            deserialize: optional(lib, "fmi3DeserializeFMUState"),
        })
    }
}

thread_local! {
    /// The FMU's last error message, for the error the host returns.
    pub(super) static LAST_MESSAGE: RefCell<String> = const { RefCell::new(String::new()) };
}

pub(super) unsafe extern "C" fn log_message(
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
    pub(super) fn check(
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

    pub(super) fn need_instance(&self) -> Result<Instance, ModelError> {
        if self.inst.is_null() {
            Err(ModelError::OutOfOrder("the FMU is not instantiated".into()))
        } else {
            Ok(self.inst)
        }
    }
}
