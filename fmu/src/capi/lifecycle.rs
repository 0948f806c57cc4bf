//! The instance's life through the FMI modes: instantiation and freeing, initialization,
//! stepping, termination and reset.

use super::instance::{instantiate, Inst, Phase};
use super::{text, with};
use crate::ffi::{self, Instance, InstanceEnvironment, LogMessage, Status, ValueReference};
use crate::layout::Slot;
use schemas::{Call, ReplyData};
use std::ffi::{c_char, c_void, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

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
