//! The FMI 3.0 C types (fmi3PlatformTypes.h, fmi3FunctionTypes.h), as both the exported
//! binary and the host that loads an FMU use them.

use std::ffi::{c_char, c_void};

pub type Instance = *mut c_void;
pub type InstanceEnvironment = *mut c_void;
pub type FmuState = *mut c_void;
pub type ValueReference = u32;
pub type Status = i32;

pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;

/// `void fmi3LogMessageCallback(env, status, category, message)`.
pub type LogMessage =
    Option<unsafe extern "C" fn(InstanceEnvironment, Status, *const c_char, *const c_char)>;

/// `void fmi3IntermediateUpdateCallback(...)`: never called here (no intermediate update).
pub type IntermediateUpdate = Option<
    unsafe extern "C" fn(InstanceEnvironment, f64, bool, bool, bool, bool, *mut bool, *mut f64),
>;

pub type InstantiateCoSimulation = unsafe extern "C" fn(
    *const c_char,
    *const c_char,
    *const c_char,
    bool,
    bool,
    bool,
    bool,
    *const ValueReference,
    usize,
    InstanceEnvironment,
    LogMessage,
    IntermediateUpdate,
) -> Instance;
pub type FreeInstance = unsafe extern "C" fn(Instance);
pub type EnterInitializationMode =
    unsafe extern "C" fn(Instance, bool, f64, f64, bool, f64) -> Status;
pub type InstanceOnly = unsafe extern "C" fn(Instance) -> Status;
pub type DoStep = unsafe extern "C" fn(
    Instance,
    f64,
    f64,
    bool,
    *mut bool,
    *mut bool,
    *mut bool,
    *mut f64,
) -> Status;
pub type GetF64 =
    unsafe extern "C" fn(Instance, *const ValueReference, usize, *mut f64, usize) -> Status;
pub type SetF64 =
    unsafe extern "C" fn(Instance, *const ValueReference, usize, *const f64, usize) -> Status;
pub type GetI64 =
    unsafe extern "C" fn(Instance, *const ValueReference, usize, *mut i64, usize) -> Status;
pub type SetI64 =
    unsafe extern "C" fn(Instance, *const ValueReference, usize, *const i64, usize) -> Status;
pub type GetU64 =
    unsafe extern "C" fn(Instance, *const ValueReference, usize, *mut u64, usize) -> Status;
pub type SetU64 =
    unsafe extern "C" fn(Instance, *const ValueReference, usize, *const u64, usize) -> Status;
pub type GetU32 =
    unsafe extern "C" fn(Instance, *const ValueReference, usize, *mut u32, usize) -> Status;
pub type SetU32 =
    unsafe extern "C" fn(Instance, *const ValueReference, usize, *const u32, usize) -> Status;
pub type GetBool =
    unsafe extern "C" fn(Instance, *const ValueReference, usize, *mut bool, usize) -> Status;
pub type SetBool =
    unsafe extern "C" fn(Instance, *const ValueReference, usize, *const bool, usize) -> Status;
pub type GetStr = unsafe extern "C" fn(
    Instance,
    *const ValueReference,
    usize,
    *mut *const c_char,
    usize,
) -> Status;
pub type SetStr = unsafe extern "C" fn(
    Instance,
    *const ValueReference,
    usize,
    *const *const c_char,
    usize,
) -> Status;
pub type GetFmuState = unsafe extern "C" fn(Instance, *mut FmuState) -> Status;
pub type SetFmuState = unsafe extern "C" fn(Instance, FmuState) -> Status;
pub type FreeFmuState = unsafe extern "C" fn(Instance, *mut FmuState) -> Status;
pub type SerializedSize = unsafe extern "C" fn(Instance, FmuState, *mut usize) -> Status;
pub type Serialize = unsafe extern "C" fn(Instance, FmuState, *mut u8, usize) -> Status;
pub type Deserialize = unsafe extern "C" fn(Instance, *const u8, usize, *mut FmuState) -> Status;

/// The platform folder of an FMU's binary here (FMI 3.0 platform tuple).
pub fn platform_tuple() -> &'static str {
    match (std::env::consts::ARCH, std::env::consts::OS) {
        ("x86_64", "linux") => "x86_64-linux",
        ("aarch64", "linux") => "aarch64-linux",
        ("x86_64", "macos") => "x86_64-darwin",
        ("aarch64", "macos") => "aarch64-darwin",
        ("x86_64", "windows") => "x86_64-windows",
        _ => "unknown",
    }
}

pub fn library_extension() -> &'static str {
    std::env::consts::DLL_SUFFIX
}
