//! The FMI 3.0 co-simulation functions exported by the shared library, over the same
//! instances ([`crate::shell::Fmu`]) as FMI 2.0. Model exchange, scheduled execution, event mode, clocks and
//! intermediate updates are not declared; their functions are exported (importers load them
//! all) and refuse with a message.

#![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]

use crate::ffi::*;
use crate::machine::{CallError, Category, Phase, Status};
use crate::shell::{Core, LogSink, instance_for};
use crate::vars::Kind;
use fmi_sys::fmi3::*;
use std::ffi::{CString, c_char};
use std::panic::catch_unwind;

#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

fn sink(env: fmi3InstanceEnvironment, log: fmi3LogMessageCallback) -> Option<LogSink> {
    let log = log?;
    let env = env as usize;
    Some(std::sync::Arc::new(
        move |s: Status, category: &str, msg: &str| {
            let msg = CString::new(msg.replace('\0', "")).unwrap_or_default();
            let category = CString::new(category).unwrap_or_default();
            unsafe {
                log(
                    env as fmi3InstanceEnvironment,
                    code(s),
                    category.as_ptr(),
                    msg.as_ptr(),
                )
            };
        },
    ))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    loggingOn: fmi3Boolean,
    eventModeUsed: fmi3Boolean,
    earlyReturnAllowed: fmi3Boolean,
    _requiredIntermediateVariables: *const fmi3ValueReference,
    _nRequiredIntermediateVariables: usize,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    _intermediateUpdate: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    let result = catch_unwind(|| {
        let name = unsafe { string(instanceName) };
        let sink = sink(instanceEnvironment, logMessage);
        let logger = Core::new(&name, sink.clone(), loggingOn);
        let token = unsafe { string(instantiationToken) };
        let refuse = |m: &str| {
            logger.log(
                Category::Error,
                Status::Error,
                &format!("fmi3InstantiateCoSimulation: {m}"),
            );
            std::ptr::null_mut()
        };
        if eventModeUsed || earlyReturnAllowed {
            return refuse("event mode and early return are not supported (hasEventMode=false)");
        }
        match instance_for(&token, &name, sink, loggingOn) {
            Ok(inst) => register(inst) as fmi3Instance,
            Err(m) => refuse(&format!("instantiationToken {m}")),
        }
    });
    result.unwrap_or(std::ptr::null_mut())
}

/// Model exchange and scheduled execution are not offered: no instance.
unsafe fn no_instance(
    log: fmi3LogMessageCallback,
    env: fmi3InstanceEnvironment,
    what: &str,
) -> fmi3Instance {
    if let Some(sink) = sink(env, log) {
        sink(
            Status::Error,
            "logStatusError",
            &format!("{what}: PistonGap is a co-simulation FMU only"),
        );
    }
    std::ptr::null_mut()
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    _instanceName: fmi3String,
    _instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    _loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
) -> fmi3Instance {
    unsafe {
        no_instance(
            logMessage,
            instanceEnvironment,
            "fmi3InstantiateModelExchange",
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    _instanceName: fmi3String,
    _instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    _loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    _clockUpdate: fmi3ClockUpdateCallback,
    _lockPreemption: fmi3LockPreemptionCallback,
    _unlockPreemption: fmi3UnlockPreemptionCallback,
) -> fmi3Instance {
    unsafe {
        no_instance(
            logMessage,
            instanceEnvironment,
            "fmi3InstantiateScheduledExecution",
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(instance: fmi3Instance) {
    let _ = catch_unwind(|| unregister(instance));
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: fmi3Instance,
    loggingOn: fmi3Boolean,
    nCategories: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    unsafe {
        call(instance, "fmi3SetDebugLogging", ANY, |inst| {
            let cats: Vec<String> = slice(categories, nCategories)?
                .iter()
                .map(|&s| string(s))
                .collect();
            inst.set_debug_logging(loggingOn, &cats)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: fmi3Instance,
    _toleranceDefined: fmi3Boolean,
    _tolerance: fmi3Float64,
    startTime: fmi3Float64,
    stopTimeDefined: fmi3Boolean,
    stopTime: fmi3Float64,
) -> fmi3Status {
    unsafe {
        call(
            instance,
            "fmi3EnterInitializationMode",
            &[Phase::Instantiated],
            |inst| {
                inst.setup_experiment(startTime, stopTimeDefined.then_some(stopTime))?;
                inst.enter_initialization_mode()
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: fmi3Instance) -> fmi3Status {
    unsafe {
        call(
            instance,
            "fmi3ExitInitializationMode",
            &[Phase::InitializationMode],
            |inst| inst.exit_initialization_mode(),
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Terminate(instance: fmi3Instance) -> fmi3Status {
    unsafe {
        call(instance, "fmi3Terminate", &[Phase::StepComplete], |inst| {
            inst.terminate()
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Reset(instance: fmi3Instance) -> fmi3Status {
    unsafe { call(instance, "fmi3Reset", ANY, |inst| inst.reset()) }
}

/// PistonGap's variables are scalars: as many values as value references.
fn scalar_counts(n_refs: usize, n_values: usize) -> crate::machine::CallResult<()> {
    if n_refs == n_values {
        Ok(())
    } else {
        Err(CallError::Refused(format!(
            "nValues = {n_values} differs from nValueReferences = {n_refs} (PistonGap has scalar variables only)"
        )))
    }
}

unsafe fn get<T>(
    c: fmi3Instance,
    function: &str,
    kinds: &[Kind],
    vr: *const fmi3ValueReference,
    n: usize,
    out: *mut T,
    n_out: usize,
    conv: fn(f64) -> T,
) -> fmi3Status {
    unsafe {
        call(c, function, READABLE, |inst| {
            scalar_counts(n, n_out)?;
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
    c: fmi3Instance,
    function: &str,
    kinds: &[Kind],
    vr: *const fmi3ValueReference,
    n: usize,
    values: *const T,
    n_values: usize,
    conv: fn(T) -> f64,
) -> fmi3Status {
    unsafe {
        call(c, function, WRITABLE, |inst| {
            scalar_counts(n, n_values)?;
            for (&r, &v) in slice(vr, n)?.iter().zip(slice(values, n)?) {
                inst.set(r, kinds, conv(v))?;
            }
            Ok(Status::Ok)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Float64,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        get(
            instance,
            "fmi3GetFloat64",
            &[Kind::Real],
            valueReferences,
            nValueReferences,
            values,
            nValues,
            |x| x,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetInt32(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Int32,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        get(
            instance,
            "fmi3GetInt32",
            &[Kind::Integer],
            valueReferences,
            nValueReferences,
            values,
            nValues,
            |x| x as i32,
        )
    }
}

/// Enumerations are Int64 in FMI 3.0.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetInt64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Int64,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        get(
            instance,
            "fmi3GetInt64",
            &[Kind::Enumeration],
            valueReferences,
            nValueReferences,
            values,
            nValues,
            |x| x as i64,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetBoolean(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Boolean,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        get(
            instance,
            "fmi3GetBoolean",
            &[Kind::Boolean],
            valueReferences,
            nValueReferences,
            values,
            nValues,
            |x| x != 0.0,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetString(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3String,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        call(instance, "fmi3GetString", READABLE, |inst| {
            scalar_counts(nValueReferences, nValues)?;
            let texts = inst.get_strings(slice(valueReferences, nValueReferences)?)?;
            slice_mut(values, nValues)?.copy_from_slice(&texts);
            Ok(Status::Ok)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetString(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3String,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        call(instance, "fmi3SetString", WRITABLE, |inst| {
            scalar_counts(nValueReferences, nValues)?;
            let vrs = slice(valueReferences, nValueReferences)?;
            for (&r, &v) in vrs.iter().zip(slice(values, nValues)?) {
                inst.set_string(r, &string(v))?;
            }
            Ok(Status::Ok)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Float64,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        set(
            instance,
            "fmi3SetFloat64",
            &[Kind::Real],
            valueReferences,
            nValueReferences,
            values,
            nValues,
            |x| x,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetInt32(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Int32,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        set(
            instance,
            "fmi3SetInt32",
            &[Kind::Integer],
            valueReferences,
            nValueReferences,
            values,
            nValues,
            f64::from,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetInt64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Int64,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        set(
            instance,
            "fmi3SetInt64",
            &[Kind::Enumeration],
            valueReferences,
            nValueReferences,
            values,
            nValues,
            |x| x as f64,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetBoolean(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Boolean,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        set(
            instance,
            "fmi3SetBoolean",
            &[Kind::Boolean],
            valueReferences,
            nValueReferences,
            values,
            nValues,
            |b| if b { 1.0 } else { 0.0 },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFMUState(
    instance: fmi3Instance,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe {
        call_with_states(instance, "fmi3GetFMUState", ANY, |inst, states| {
            states.put(FMUState, inst.snapshot())
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFMUState(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
) -> fmi3Status {
    unsafe {
        call_with_states(instance, "fmi3SetFMUState", ANY, |inst, states| {
            inst.restore(states.get(FMUState)?)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeFMUState(
    instance: fmi3Instance,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe {
        call_with_states(instance, "fmi3FreeFMUState", ANY, |_, states| {
            states.free(FMUState)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    unsafe {
        call_with_states(instance, "fmi3SerializedFMUStateSize", ANY, |_, states| {
            slice_mut(size, 1)?[0] = states.get(FMUState)?.to_bytes().len();
            Ok(Status::Ok)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
    serializedState: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    unsafe {
        call_with_states(instance, "fmi3SerializeFMUState", ANY, |_, states| {
            states.serialize_into(FMUState, serializedState, size)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    instance: fmi3Instance,
    serializedState: *const fmi3Byte,
    size: usize,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe {
        call_with_states(instance, "fmi3DeserializeFMUState", ANY, |_, states| {
            states.deserialize_into(serializedState, size, FMUState)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3DoStep(
    instance: fmi3Instance,
    currentCommunicationPoint: fmi3Float64,
    communicationStepSize: fmi3Float64,
    _noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
    eventHandlingNeeded: *mut fmi3Boolean,
    terminateSimulation: *mut fmi3Boolean,
    earlyReturn: *mut fmi3Boolean,
    lastSuccessfulTime: *mut fmi3Float64,
) -> fmi3Status {
    unsafe {
        call(instance, "fmi3DoStep", &[Phase::StepComplete], |inst| {
            let status = inst.do_step(currentCommunicationPoint, communicationStepSize);
            for flag in [eventHandlingNeeded, terminateSimulation, earlyReturn] {
                if !flag.is_null() {
                    *flag = false;
                }
            }
            if !lastSuccessfulTime.is_null() {
                *lastSuccessfulTime = inst.time();
            }
            status
        })
    }
}

/// String, Binary and the other numeric types: PistonGap has no such variables.
unsafe fn no_variables_of(
    instance: fmi3Instance,
    function: &str,
    allowed: &[Phase],
    n: usize,
    vr: *const fmi3ValueReference,
    kind: &str,
) -> fmi3Status {
    unsafe {
        call(instance, function, allowed, |_| {
            if n == 0 {
                return Ok(Status::Ok);
            }
            let first = slice(vr, n)?[0];
            Err(CallError::Refused(format!(
                "value reference {first}: PistonGap has no {kind} variables"
            )))
        })
    }
}

mod unsupported;
pub use unsupported::*;
