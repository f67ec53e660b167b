//! Strictness: every function called in every phase of the call sequence, for FMI 2.0 and
//! FMI 3.0. A call the standard does not allow in a phase returns Error with a log message
//! that names the phase; an allowed call is not refused for its phase. With the
//! `fault-injection` feature, a panic in the core comes out as Error and the instance can
//! still be freed.

use fmi_sys::fmi2::*;
use fmi_sys::fmi3::*;
use pistongap_fmi::instance::Phase;
use pistongap_fmi::vars::GUID;
use pistongap_fmi::{fmi2::*, fmi3::*};
use std::ffi::{CStr, CString, c_char};
use std::sync::Mutex;

static LOG: Mutex<Vec<String>> = Mutex::new(Vec::new());

unsafe extern "C" fn log2(
    _e: fmi2ComponentEnvironment,
    name: fmi2String,
    _s: fmi2Status,
    _c: fmi2String,
    _f: fmi2String,
    msg: *const c_char,
) {
    let line = unsafe {
        format!(
            "{}: {}",
            CStr::from_ptr(name).to_string_lossy(),
            CStr::from_ptr(msg).to_string_lossy()
        )
    };
    LOG.lock().unwrap().push(line);
}

unsafe extern "C" fn log3(
    env: fmi3InstanceEnvironment,
    _s: fmi3Status,
    _c: fmi3String,
    msg: fmi3String,
) {
    let name = env as usize;
    let line = unsafe { format!("fmi3-{name}: {}", CStr::from_ptr(msg).to_string_lossy()) };
    LOG.lock().unwrap().push(line);
}

/// Whether `name` (an instance) logged a refusal naming its phase: the call was not allowed
/// there, or the variable cannot be set there (a fixed parameter after initialisation).
fn refused_for_phase(name: &str) -> bool {
    LOG.lock().unwrap().iter().any(|l| {
        l.starts_with(&format!("{name}: "))
            && (l.contains("not allowed in phase") || l.contains("cannot be set in phase"))
    })
}

const PHASES: [Phase; 5] = [
    Phase::Instantiated,
    Phase::InitializationMode,
    Phase::StepComplete,
    Phase::Terminated,
    Phase::Error,
];

fn new2(name: &str) -> fmi2Component {
    let cb = Box::leak(Box::new(fmi2CallbackFunctions {
        logger: Some(unsafe {
            std::mem::transmute::<
                *const (),
                unsafe extern "C" fn(
                    fmi2ComponentEnvironment,
                    fmi2String,
                    fmi2Status,
                    fmi2String,
                    fmi2String,
                    ...
                ),
            >(log2 as *const ())
        }),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    }));
    let (n, g) = (CString::new(name).unwrap(), CString::new(GUID).unwrap());
    let c = unsafe {
        fmi2Instantiate(
            n.as_ptr(),
            fmi2Type_fmi2CoSimulation,
            g.as_ptr(),
            c"".as_ptr(),
            cb,
            0,
            0,
        )
    };
    assert!(!c.is_null());
    let (vrs, vals) = ([600u32, 601], [16, 8]);
    assert_eq!(
        unsafe { fmi2SetInteger(c, vrs.as_ptr(), 2, vals.as_ptr()) },
        0
    );
    c
}

/// A fresh FMI 2 instance driven into `phase` (the error phase through an injected panic).
fn fmi2_in(phase: Phase, name: &str) -> Option<fmi2Component> {
    let c = new2(name);
    unsafe {
        if phase == Phase::Instantiated {
            return Some(c);
        }
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(c), 0);
        if phase == Phase::InitializationMode {
            return Some(c);
        }
        assert_eq!(fmi2ExitInitializationMode(c), 0);
        match phase {
            Phase::StepComplete => Some(c),
            Phase::Terminated => {
                assert_eq!(fmi2Terminate(c), 0);
                Some(c)
            }
            _ => {
                fmi2FreeInstance(c);
                error_instance_2(name)
            }
        }
    }
}

#[cfg(feature = "fault-injection")]
fn error_instance_2(name: &str) -> Option<fmi2Component> {
    let c = new2(&format!("panic-in-do-step-{name}"));
    unsafe {
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(c), 0);
        assert_eq!(fmi2ExitInitializationMode(c), 0);
        assert_eq!(
            fmi2DoStep(c, 0.0, 1e-4, 1),
            fmi2Status_fmi2Error,
            "the panic comes out as Error"
        );
    }
    Some(c)
}

#[cfg(not(feature = "fault-injection"))]
fn error_instance_2(_: &str) -> Option<fmi2Component> {
    None
}

type Call2 = fn(fmi2Component) -> fmi2Status;

fn fmi2_calls() -> Vec<(&'static str, Call2, &'static [Phase])> {
    use Phase::*;
    let any: &'static [Phase] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        Terminated,
        Error,
    ];
    let readable: &'static [Phase] = &[InitializationMode, StepComplete, Terminated, Error];
    vec![
        (
            "fmi2SetDebugLogging",
            |c| unsafe { fmi2SetDebugLogging(c, 1, 0, std::ptr::null()) },
            any,
        ),
        (
            "fmi2SetupExperiment",
            |c| unsafe { fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) },
            &[Instantiated],
        ),
        (
            "fmi2EnterInitializationMode",
            |c| unsafe { fmi2EnterInitializationMode(c) },
            &[Instantiated],
        ),
        (
            "fmi2ExitInitializationMode",
            |c| unsafe { fmi2ExitInitializationMode(c) },
            &[InitializationMode],
        ),
        (
            "fmi2GetReal",
            |c| unsafe {
                let mut v = 0.0;
                fmi2GetReal(c, &1, 1, &mut v)
            },
            readable,
        ),
        (
            "fmi2SetReal",
            |c| unsafe { fmi2SetReal(c, &1, 1, &100.0) },
            &[Instantiated, InitializationMode, StepComplete],
        ),
        (
            "fmi2GetInteger",
            |c| unsafe {
                let mut v = 0;
                fmi2GetInteger(c, &600, 1, &mut v)
            },
            readable,
        ),
        (
            "fmi2GetBoolean",
            |c| unsafe {
                let mut v = 0;
                fmi2GetBoolean(c, &202, 1, &mut v)
            },
            readable,
        ),
        (
            "fmi2DoStep",
            |c| unsafe { fmi2DoStep(c, 0.0, 1e-4, 1) },
            &[StepComplete],
        ),
        (
            "fmi2GetRealStatus",
            |c| unsafe {
                let mut v = 0.0;
                fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut v)
            },
            &[StepComplete, Terminated],
        ),
        ("fmi2CancelStep", |c| unsafe { fmi2CancelStep(c) }, &[]),
        (
            "fmi2GetFMUstate",
            |c| unsafe {
                let mut s: fmi2FMUstate = std::ptr::null_mut();
                let r = fmi2GetFMUstate(c, &mut s);
                fmi2FreeFMUstate(c, &mut s);
                r
            },
            any,
        ),
        (
            "fmi2SetInteger",
            |c| unsafe { fmi2SetInteger(c, &605, 1, &20) },
            &[Instantiated, InitializationMode],
        ),
        (
            "fmi2SetBoolean",
            |c| unsafe { fmi2SetBoolean(c, &206, 1, &1) },
            &[Instantiated, InitializationMode],
        ),
        (
            "fmi2GetString",
            |c| unsafe { fmi2GetString(c, std::ptr::null(), 0, std::ptr::null_mut()) },
            readable,
        ),
        (
            "fmi2SetString",
            |c| unsafe { fmi2SetString(c, std::ptr::null(), 0, std::ptr::null()) },
            &[Instantiated, InitializationMode, StepComplete],
        ),
        (
            "fmi2SerializedFMUstateSize",
            |c| unsafe {
                let mut s: fmi2FMUstate = std::ptr::null_mut();
                fmi2GetFMUstate(c, &mut s);
                let mut n = 0;
                let r = fmi2SerializedFMUstateSize(c, s, &mut n);
                fmi2FreeFMUstate(c, &mut s);
                r
            },
            any,
        ),
        (
            "fmi2SetFMUstate",
            |c| unsafe {
                let mut s: fmi2FMUstate = std::ptr::null_mut();
                fmi2GetFMUstate(c, &mut s);
                let r = fmi2SetFMUstate(c, s);
                fmi2FreeFMUstate(c, &mut s);
                r
            },
            any,
        ),
        (
            "fmi2GetStatus",
            |c| unsafe {
                let mut v = 0;
                fmi2GetStatus(c, fmi2StatusKind_fmi2DoStepStatus, &mut v)
            },
            &[StepComplete, Terminated],
        ),
        (
            "fmi2GetBooleanStatus",
            |c| unsafe {
                let mut v = 0;
                fmi2GetBooleanStatus(c, fmi2StatusKind_fmi2Terminated, &mut v)
            },
            &[StepComplete, Terminated],
        ),
        (
            "fmi2GetIntegerStatus",
            |c| unsafe {
                let mut v = 0;
                fmi2GetIntegerStatus(c, fmi2StatusKind_fmi2DoStepStatus, &mut v)
            },
            &[StepComplete, Terminated],
        ),
        (
            "fmi2Terminate",
            |c| unsafe { fmi2Terminate(c) },
            &[StepComplete],
        ),
        ("fmi2Reset", |c| unsafe { fmi2Reset(c) }, any),
    ]
}

#[test]
fn fmi2_call_matrix() {
    let mut checked = 0;
    for (f, (name, call, allowed)) in fmi2_calls().into_iter().enumerate() {
        for (p, phase) in PHASES.into_iter().enumerate() {
            let tag = format!("m2-{f}-{p}");
            let Some(c) = fmi2_in(phase, &tag) else {
                continue;
            };
            let tag = if phase == Phase::Error {
                format!("panic-in-do-step-{tag}")
            } else {
                tag
            };
            let status = call(c);
            if allowed.contains(&phase) {
                assert!(
                    !refused_for_phase(&tag),
                    "{name} in {phase:?} was refused (status {status})"
                );
            } else {
                assert_eq!(status, fmi2Status_fmi2Error, "{name} in {phase:?}");
                assert!(
                    refused_for_phase(&tag),
                    "{name} in {phase:?}: no message naming the phase"
                );
            }
            unsafe { fmi2FreeInstance(c) };
            checked += 1;
        }
    }
    eprintln!("FMI 2.0 call matrix: {checked} (function, phase) pairs");
    let phases = if cfg!(feature = "fault-injection") {
        5
    } else {
        4
    };
    assert_eq!(
        checked,
        fmi2_calls().len() * phases,
        "every function in every reachable phase"
    );
}

static NEXT3: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(1);

fn new3(name: &str) -> (fmi3Instance, String) {
    let id = NEXT3.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let (n, g) = (CString::new(name).unwrap(), CString::new(GUID).unwrap());
    let c = unsafe {
        fmi3InstantiateCoSimulation(
            n.as_ptr(),
            g.as_ptr(),
            c"".as_ptr(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            id as fmi3InstanceEnvironment,
            Some(log3),
            None,
        )
    };
    assert!(!c.is_null());
    let (vrs, vals) = ([600u32, 601], [16, 8]);
    assert_eq!(
        unsafe { fmi3SetInt32(c, vrs.as_ptr(), 2, vals.as_ptr(), 2) },
        0
    );
    (c, format!("fmi3-{id}"))
}

fn fmi3_in(phase: Phase, name: &str) -> Option<(fmi3Instance, String)> {
    let (c, tag) = new3(name);
    unsafe {
        if phase == Phase::Instantiated {
            return Some((c, tag));
        }
        assert_eq!(
            fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0),
            0
        );
        if phase == Phase::InitializationMode {
            return Some((c, tag));
        }
        assert_eq!(fmi3ExitInitializationMode(c), 0);
        match phase {
            Phase::StepComplete => Some((c, tag)),
            Phase::Terminated => {
                assert_eq!(fmi3Terminate(c), 0);
                Some((c, tag))
            }
            _ => {
                fmi3FreeInstance(c);
                if !cfg!(feature = "fault-injection") {
                    return None;
                }
                let (c, tag) = new3("panic-in-do-step");
                assert_eq!(
                    fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0),
                    0
                );
                assert_eq!(fmi3ExitInitializationMode(c), 0);
                let (mut a, mut b, mut e, mut t) = (false, false, false, 0.0);
                assert_eq!(
                    fmi3DoStep(c, 0.0, 1e-4, true, &mut a, &mut b, &mut e, &mut t),
                    fmi3Status_fmi3Error
                );
                Some((c, tag))
            }
        }
    }
}

type Call3 = fn(fmi3Instance) -> fmi3Status;

fn fmi3_calls() -> Vec<(&'static str, Call3, &'static [Phase])> {
    use Phase::*;
    let any: &'static [Phase] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        Terminated,
        Error,
    ];
    let readable: &'static [Phase] = &[InitializationMode, StepComplete, Terminated, Error];
    vec![
        (
            "fmi3SetDebugLogging",
            |c| unsafe { fmi3SetDebugLogging(c, true, 0, std::ptr::null()) },
            any,
        ),
        (
            "fmi3EnterInitializationMode",
            |c| unsafe { fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0) },
            &[Instantiated],
        ),
        (
            "fmi3ExitInitializationMode",
            |c| unsafe { fmi3ExitInitializationMode(c) },
            &[InitializationMode],
        ),
        (
            "fmi3GetFloat64",
            |c| unsafe {
                let mut v = 0.0;
                fmi3GetFloat64(c, &1, 1, &mut v, 1)
            },
            readable,
        ),
        (
            "fmi3SetFloat64",
            |c| unsafe { fmi3SetFloat64(c, &1, 1, &100.0, 1) },
            &[Instantiated, InitializationMode, StepComplete],
        ),
        (
            "fmi3GetInt64",
            |c| unsafe {
                let mut v = 0;
                fmi3GetInt64(c, &300, 1, &mut v, 1)
            },
            readable,
        ),
        (
            "fmi3DoStep",
            |c| unsafe {
                let (mut a, mut b, mut e, mut t) = (false, false, false, 0.0);
                fmi3DoStep(c, 0.0, 1e-4, true, &mut a, &mut b, &mut e, &mut t)
            },
            &[StepComplete],
        ),
        (
            "fmi3GetFMUState",
            |c| unsafe {
                let mut s: fmi3FMUState = std::ptr::null_mut();
                let r = fmi3GetFMUState(c, &mut s);
                fmi3FreeFMUState(c, &mut s);
                r
            },
            any,
        ),
        (
            "fmi3SetInt32",
            |c| unsafe { fmi3SetInt32(c, &605, 1, &20, 1) },
            &[Instantiated, InitializationMode],
        ),
        (
            "fmi3GetInt32",
            |c| unsafe {
                let mut v = 0;
                fmi3GetInt32(c, &600, 1, &mut v, 1)
            },
            readable,
        ),
        (
            "fmi3GetBoolean",
            |c| unsafe {
                let mut v = false;
                fmi3GetBoolean(c, &202, 1, &mut v, 1)
            },
            readable,
        ),
        (
            "fmi3SetBoolean",
            |c| unsafe { fmi3SetBoolean(c, &206, 1, &true, 1) },
            &[Instantiated, InitializationMode],
        ),
        (
            "fmi3SetFMUState",
            |c| unsafe {
                let mut s: fmi3FMUState = std::ptr::null_mut();
                fmi3GetFMUState(c, &mut s);
                let r = fmi3SetFMUState(c, s);
                fmi3FreeFMUState(c, &mut s);
                r
            },
            any,
        ),
        (
            "fmi3Terminate",
            |c| unsafe { fmi3Terminate(c) },
            &[StepComplete],
        ),
        ("fmi3Reset", |c| unsafe { fmi3Reset(c) }, any),
    ]
}

#[test]
fn fmi3_call_matrix() {
    let mut checked = 0;
    for (name, call, allowed) in fmi3_calls() {
        for phase in PHASES {
            let Some((c, tag)) = fmi3_in(phase, "m3") else {
                continue;
            };
            let status = call(c);
            if allowed.contains(&phase) {
                assert!(
                    !refused_for_phase(&tag),
                    "{name} in {phase:?} was refused (status {status})"
                );
            } else {
                assert_eq!(status, fmi3Status_fmi3Error, "{name} in {phase:?}");
                assert!(
                    refused_for_phase(&tag),
                    "{name} in {phase:?}: no message naming the phase"
                );
            }
            unsafe { fmi3FreeInstance(c) };
            checked += 1;
        }
    }
    eprintln!("FMI 3.0 call matrix: {checked} (function, phase) pairs");
    let phases = if cfg!(feature = "fault-injection") {
        5
    } else {
        4
    };
    assert_eq!(
        checked,
        fmi3_calls().len() * phases,
        "every function in every reachable phase"
    );
}

#[test]
fn fmi3_bad_values_are_refused_naming_variable_and_value() {
    let (c, tag) = new3("values");
    unsafe {
        assert_eq!(
            fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0),
            0
        );
        assert_eq!(fmi3ExitInitializationMode(c), 0);
        for (vr, v, msg) in [
            (1u32, f64::NAN, "shaft_speed = NaN is not a finite number"),
            (1, -2.0, "shaft_speed = -2 is outside"),
            (2, f64::INFINITY, "p_DC = inf is not a finite number"),
            (3, 1.0, "swash_angle = 1 is outside"),
        ] {
            assert_eq!(fmi3SetFloat64(c, &vr, 1, &v, 1), fmi3Status_fmi3Error);
            assert!(
                LOG.lock()
                    .unwrap()
                    .iter()
                    .any(|l| l.starts_with(&format!("{tag}: ")) && l.contains(msg)),
                "{msg}"
            );
        }
        let mut x = 0.0;
        assert_eq!(fmi3GetFloat64(c, &4242, 1, &mut x, 1), fmi3Status_fmi3Error);
        let mut i = 0i32;
        assert_eq!(
            fmi3GetInt32(c, &102, 1, &mut i, 1),
            fmi3Status_fmi3Error,
            "Q_leak is no Int32"
        );
        assert!(
            LOG.lock()
                .unwrap()
                .iter()
                .any(|l| l.contains("unknown value reference 4242"))
        );
        let (mut a, mut b, mut e, mut t) = (false, false, false, 0.0);
        assert_eq!(
            fmi3DoStep(c, 0.0, 1e-4, true, &mut a, &mut b, &mut e, &mut t),
            0,
            "still usable"
        );
        fmi3FreeInstance(c);
    }
}

#[test]
fn unsupported_fmi3_interfaces_refuse() {
    let (c, tag) = new3("unsupported");
    unsafe {
        assert_eq!(fmi3EnterEventMode(c), fmi3Status_fmi3Error);
        let mut v = 0.0f32;
        assert_eq!(fmi3GetFloat32(c, &1, 1, &mut v, 1), fmi3Status_fmi3Error);
        fmi3FreeInstance(c);
    }
    assert!(
        LOG.lock()
            .unwrap()
            .iter()
            .any(|l| l.starts_with(&format!("{tag}: fmi3EnterEventMode: "))
                && l.contains("not supported"))
    );
    let g = CString::new(GUID).unwrap();
    let me = unsafe {
        fmi3InstantiateModelExchange(
            c"me".as_ptr(),
            g.as_ptr(),
            c"".as_ptr(),
            false,
            false,
            std::ptr::null_mut(),
            Some(log3),
        )
    };
    assert!(me.is_null());
}
