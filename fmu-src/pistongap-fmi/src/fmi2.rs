//! The FMI 2.0 co-simulation functions exported by the shared library.
//!
//! Each function converts its C arguments, checks the phase of the call sequence (FMI 2.0,
//! table of §4.2.4) and calls [`Instance`]. No panic crosses into the host: every body runs
//! under `catch_unwind`, and a panic comes out as `fmi2Error` with a log message.

#![allow(non_snake_case, clippy::missing_safety_doc)]

use crate::ffi::*;
use crate::machine::{Category, Phase, Status};
use crate::shell::{Core, LogSink, instance_for};
use crate::vars::Kind;
use fmi_sys::fmi2::*;
use std::ffi::{CString, c_char};
use std::panic::catch_unwind;

const OK: fmi2Status = fmi2Status_fmi2OK;
const DISCARD: fmi2Status = fmi2Status_fmi2Discard;

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// The host's logger as a sink for [`Core::log`].
fn sink(functions: &fmi2CallbackFunctions, name: &str) -> Option<LogSink> {
    let logger = functions.logger?;
    let env = functions.componentEnvironment as usize;
    let name = CString::new(name.replace('\0', "")).unwrap_or_default();
    Some(std::sync::Arc::new(
        move |s: Status, category: &str, msg: &str| {
            // '#' introduces a variable reference in FMI log messages: escape it.
            let msg = CString::new(msg.replace('\0', "").replace('#', "##")).unwrap_or_default();
            let category = CString::new(category).unwrap_or_default();
            unsafe {
                logger(
                    env as fmi2ComponentEnvironment,
                    name.as_ptr(),
                    code(s),
                    category.as_ptr(),
                    c"%s".as_ptr(),
                    msg.as_ptr(),
                )
            };
        },
    ))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    _fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let result = catch_unwind(|| {
        let name = unsafe { string(instanceName) };
        let sink = if functions.is_null() {
            None
        } else {
            sink(unsafe { &*functions }, &name)
        };
        let logger = Core::new(&name, sink.clone(), loggingOn != 0);
        let guid = unsafe { string(fmuGUID) };
        if fmuType != fmi2Type_fmi2CoSimulation {
            logger.log(
                Category::Error,
                Status::Error,
                "fmi2Instantiate: PistonGap supports co-simulation only",
            );
            return std::ptr::null_mut();
        }
        match instance_for(&guid, &name, sink, loggingOn != 0) {
            Ok(inst) => register(inst) as fmi2Component,
            Err(m) => {
                logger.log(
                    Category::Error,
                    Status::Error,
                    &format!("fmi2Instantiate: GUID {m}"),
                );
                std::ptr::null_mut()
            }
        }
    });
    result.unwrap_or(std::ptr::null_mut())
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    let _ = catch_unwind(|| unregister(c));
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetDebugLogging", ANY, |inst| {
            let cats: Vec<String> = slice(categories, nCategories)?
                .iter()
                .map(|&s| string(s))
                .collect();
            inst.set_debug_logging(loggingOn != 0, &cats)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    _toleranceDefined: fmi2Boolean,
    _tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetupExperiment", &[Phase::Instantiated], |inst| {
            inst.setup_experiment(startTime, (stopTimeDefined != 0).then_some(stopTime))
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(
            c,
            "fmi2EnterInitializationMode",
            &[Phase::Instantiated],
            |inst| inst.enter_initialization_mode(),
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(
            c,
            "fmi2ExitInitializationMode",
            &[Phase::InitializationMode],
            |inst| inst.exit_initialization_mode(),
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(c, "fmi2Terminate", &[Phase::StepComplete], |inst| {
            inst.terminate()
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    unsafe { call(c, "fmi2Reset", ANY, |inst| inst.reset()) }
}

unsafe fn get<T>(
    c: fmi2Component,
    function: &str,
    kinds: &[Kind],
    vr: *const fmi2ValueReference,
    n: usize,
    out: *mut T,
    conv: fn(f64) -> T,
) -> fmi2Status {
    unsafe {
        call(c, function, READABLE, |inst| {
            let vrs = slice(vr, n)?;
            let out = slice_mut(out, n)?;
            for (o, &r) in out.iter_mut().zip(vrs) {
                *o = conv(inst.get(r, kinds)?);
            }
            Ok(Status::Ok)
        })
    }
}

unsafe fn set<T: Copy>(
    c: fmi2Component,
    function: &str,
    kinds: &[Kind],
    vr: *const fmi2ValueReference,
    n: usize,
    values: *const T,
    conv: fn(T) -> f64,
) -> fmi2Status {
    unsafe {
        call(c, function, WRITABLE, |inst| {
            let vrs = slice(vr, n)?;
            let values = slice(values, n)?;
            for (&r, &v) in vrs.iter().zip(values) {
                inst.set(r, kinds, conv(v))?;
            }
            Ok(Status::Ok)
        })
    }
}

const INTEGERS: &[Kind] = &[Kind::Integer, Kind::Enumeration];

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe { get(c, "fmi2GetReal", &[Kind::Real], vr, nvr, value, |x| x) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        get(c, "fmi2GetInteger", INTEGERS, vr, nvr, value, |x| {
            x as fmi2Integer
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        get(c, "fmi2GetBoolean", &[Kind::Boolean], vr, nvr, value, |x| {
            fmi2Boolean::from(x != 0.0)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetString", READABLE, |inst| {
            let texts = inst.get_strings(slice(vr, nvr)?)?;
            slice_mut(value, nvr)?.copy_from_slice(&texts);
            Ok(Status::Ok)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    unsafe { set(c, "fmi2SetReal", &[Kind::Real], vr, nvr, value, |x| x) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    unsafe { set(c, "fmi2SetInteger", INTEGERS, vr, nvr, value, f64::from) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    unsafe {
        set(c, "fmi2SetBoolean", &[Kind::Boolean], vr, nvr, value, |b| {
            if b != 0 { 1.0 } else { 0.0 }
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetString", WRITABLE, |inst| {
            for (&r, &v) in slice(vr, nvr)?.iter().zip(slice(value, nvr)?) {
                inst.set_string(r, &string(v))?;
            }
            Ok(Status::Ok)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        call_with_states(c, "fmi2GetFMUstate", ANY, |inst, states| {
            states.put(state, inst.snapshot())
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    unsafe {
        call_with_states(c, "fmi2SetFMUstate", ANY, |inst, states| {
            inst.restore(states.get(state)?)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe { call_with_states(c, "fmi2FreeFMUstate", ANY, |_, states| states.free(state)) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    unsafe {
        call_with_states(c, "fmi2SerializedFMUstateSize", ANY, |_, states| {
            slice_mut(size, 1)?[0] = states.get(state)?.to_bytes().len();
            Ok(Status::Ok)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    unsafe {
        call_with_states(c, "fmi2SerializeFMUstate", ANY, |_, states| {
            states.serialize_into(state, bytes as *mut u8, size)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        call_with_states(c, "fmi2DeSerializeFMUstate", ANY, |_, states| {
            states.deserialize_into(bytes as *const u8, size, state)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _unknown: *const fmi2ValueReference,
    _n_unknown: usize,
    _known: *const fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const fmi2Real,
    _dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetDirectionalDerivative", ANY, |_| {
            unsupported("fmi2GetDirectionalDerivative (providesDirectionalDerivative=false)")
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetRealInputDerivatives", WRITABLE, |inst| {
            let vrs = slice(vr, nvr)?;
            let orders = slice(order, nvr)?;
            let values = slice(value, nvr)?;
            let mut status = Status::Ok;
            for ((&r, &o), &v) in vrs.iter().zip(orders).zip(values) {
                status = status.max(inst.set_input_derivative(r, o, v)?);
            }
            Ok(status)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetRealOutputDerivatives", ANY, |_| {
            unsupported("fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder=0)")
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2DoStep", &[Phase::StepComplete], |inst| {
            inst.do_step(currentCommunicationPoint, communicationStepSize)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // fmi2DoStep never returns fmi2Pending, so there is never a step to cancel.
    unsafe { call(c, "fmi2CancelStep", &[], |_| Ok(Status::Ok)) }
}

const STATUS_PHASES: &[Phase] = &[Phase::StepComplete, Phase::Terminated];

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    _s: fmi2StatusKind,
    _value: *mut fmi2Status,
) -> fmi2Status {
    // Only meaningful after fmi2Pending, which this FMU never returns.
    let s = unsafe { call(c, "fmi2GetStatus", STATUS_PHASES, |_| Ok(Status::Discard)) };
    if s == OK { DISCARD } else { s }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetRealStatus", STATUS_PHASES, |inst| {
            if s == fmi2StatusKind_fmi2LastSuccessfulTime && !value.is_null() {
                *value = inst.time();
                Ok(Status::Ok)
            } else {
                Ok(Status::Discard)
            }
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    _s: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetIntegerStatus", STATUS_PHASES, |_| {
            Ok(Status::Discard)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetBooleanStatus", STATUS_PHASES, |inst| {
            if s == fmi2StatusKind_fmi2Terminated && !value.is_null() {
                *value = fmi2Boolean::from(inst.phase() == Phase::Terminated);
                Ok(Status::Ok)
            } else {
                Ok(Status::Discard)
            }
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    _s: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetStringStatus", STATUS_PHASES, |_| {
            Ok(Status::Discard)
        })
    }
}

// The exported signatures are the standard's (checked against fmi-sys' bindgen types).
const _: fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);
const _: fmi2GetVersionTYPE = Some(fmi2GetVersion);
const _: fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);
const _: fmi2InstantiateTYPE = Some(fmi2Instantiate);
const _: fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);
const _: fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);
const _: fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);
const _: fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);
const _: fmi2TerminateTYPE = Some(fmi2Terminate);
const _: fmi2ResetTYPE = Some(fmi2Reset);
const _: fmi2GetRealTYPE = Some(fmi2GetReal);
const _: fmi2GetIntegerTYPE = Some(fmi2GetInteger);
const _: fmi2GetBooleanTYPE = Some(fmi2GetBoolean);
const _: fmi2GetStringTYPE = Some(fmi2GetString);
const _: fmi2SetRealTYPE = Some(fmi2SetReal);
const _: fmi2SetIntegerTYPE = Some(fmi2SetInteger);
const _: fmi2SetBooleanTYPE = Some(fmi2SetBoolean);
const _: fmi2SetStringTYPE = Some(fmi2SetString);
const _: fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);
const _: fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);
const _: fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);
const _: fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);
const _: fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);
const _: fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);
const _: fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);
const _: fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);
const _: fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);
const _: fmi2DoStepTYPE = Some(fmi2DoStep);
const _: fmi2CancelStepTYPE = Some(fmi2CancelStep);
const _: fmi2GetStatusTYPE = Some(fmi2GetStatus);
const _: fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);
const _: fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);
const _: fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);
const _: fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);
