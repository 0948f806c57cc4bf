//! The FMI 3.0 functions this Co-Simulation FMU does not offer, exported so that a tool
//! finds every symbol.

use super::with;
use crate::ffi::{Instance, Status};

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
