//! The FMI 2.0 functions called as a host calls them (in-process, through the C ABI).

use fmi_sys::fmi2::*;
use pistongap_fmi::fmi2::*;
use pistongap_fmi::vars::{self, Causality, GUID, Kind, VARIABLES};
use std::ffi::{CStr, CString, c_char};
use std::sync::Mutex;

static LOG: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// A logger with the variadic signature's first six arguments (the FMU always passes "%s"
/// and the message), which is how the x86-64 System V ABI passes them to a variadic callee.
unsafe extern "C" fn capture(
    _env: fmi2ComponentEnvironment,
    name: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    _fmt: fmi2String,
    msg: *const c_char,
) {
    let s = unsafe {
        format!(
            "[{}:{}:{}] {}",
            CStr::from_ptr(name).to_string_lossy(),
            status,
            CStr::from_ptr(category).to_string_lossy(),
            CStr::from_ptr(msg).to_string_lossy()
        )
    };
    LOG.lock().unwrap().push(s);
}

fn callbacks() -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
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
            >(capture as *const ())
        }),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    }
}

fn vr(name: &str) -> u32 {
    VARIABLES
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .vr
}

struct Fmu(fmi2Component);

impl Fmu {
    fn new(name: &str) -> Self {
        let cb = Box::leak(Box::new(callbacks()));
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
        Fmu(c)
    }
    fn set(&self, name: &str, v: f64) -> fmi2Status {
        unsafe { fmi2SetReal(self.0, &vr(name), 1, &v) }
    }
    fn set_int(&self, name: &str, v: i32) -> fmi2Status {
        unsafe { fmi2SetInteger(self.0, &vr(name), 1, &v) }
    }
    fn get(&self, name: &str) -> f64 {
        let mut v = f64::NAN;
        assert_eq!(
            unsafe { fmi2GetReal(self.0, &vr(name), 1, &mut v) },
            fmi2Status_fmi2OK,
            "get {name}"
        );
        v
    }
    /// Small grid and coarse step, so that tests stay fast.
    fn coarse(&self) {
        assert_eq!(self.set_int("n_circ", 24), 0);
        assert_eq!(self.set_int("n_axial", 12), 0);
        assert_eq!(self.set("angle_step", 2f64.to_radians()), 0);
    }
    fn init(&self, stop: Option<f64>) {
        unsafe {
            assert_eq!(
                fmi2SetupExperiment(
                    self.0,
                    0,
                    0.0,
                    0.0,
                    i32::from(stop.is_some()),
                    stop.unwrap_or(0.0)
                ),
                0
            );
            assert_eq!(fmi2EnterInitializationMode(self.0), 0);
            assert_eq!(fmi2ExitInitializationMode(self.0), 0);
        }
    }
    fn step(&self, t: f64, h: f64) -> fmi2Status {
        unsafe { fmi2DoStep(self.0, t, h, 1) }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.0) }
    }
}

fn logged(pattern: &str) -> bool {
    LOG.lock().unwrap().iter().any(|l| l.contains(pattern))
}

#[test]
fn model_description_and_value_references_come_from_one_source() {
    let source = pistongap_vars::ModelVariables::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../modelDescription/variables.toml"),
    )
    .unwrap();
    assert_eq!(source.guid, GUID);
    assert_eq!(source.variables.len(), VARIABLES.len());
    for (s, v) in source.variables.iter().zip(VARIABLES) {
        assert_eq!(
            (
                s.name.as_str(),
                s.vr,
                s.start.as_ref().and_then(|x| x.as_f64())
            ),
            (v.name, v.vr, v.start)
        );
        assert_eq!(vars::lookup(v.vr).unwrap().name, v.name);
    }
}

#[test]
fn start_values_of_the_model_description_are_the_model_defaults() {
    // The defaults of the core (the reference pump) and the start values of the
    // modelDescription must agree, variable by variable.
    let f = Fmu::new("defaults");
    unsafe { assert_eq!(fmi2EnterInitializationMode(f.0), 0) };
    for v in VARIABLES
        .iter()
        .filter(|v| !matches!(v.causality, Causality::Output | Causality::Independent))
    {
        let got = match v.kind {
            Kind::String => {
                // The one String, the bushing's mesh path, starts empty (the held tube).
                let mut text: fmi2String = std::ptr::null();
                assert_eq!(unsafe { fmi2GetString(f.0, &v.vr, 1, &mut text) }, 0);
                let text = unsafe { std::ffi::CStr::from_ptr(text) };
                assert_eq!(text.to_str().unwrap(), "", "{}", v.name);
                assert!(v.start.is_none());
                continue;
            }
            Kind::Real => f.get(v.name),
            Kind::Integer | Kind::Enumeration => {
                let mut i = 0;
                assert_eq!(unsafe { fmi2GetInteger(f.0, &v.vr, 1, &mut i) }, 0);
                f64::from(i)
            }
            Kind::Boolean => {
                let mut b = 0;
                assert_eq!(unsafe { fmi2GetBoolean(f.0, &v.vr, 1, &mut b) }, 0);
                f64::from(b)
            }
        };
        let start = v.start.unwrap();
        assert!(
            (got - start).abs() <= 1e-12 * start.abs(),
            "{}: model default {got}, modelDescription start {start}",
            v.name
        );
    }
}

#[test]
fn calls_out_of_sequence_are_refused_with_a_message() {
    let f = Fmu::new("sequence");
    assert_eq!(
        f.step(0.0, 1e-4),
        fmi2Status_fmi2Error,
        "doStep before initialisation"
    );
    assert!(logged(
        "[sequence:3:logStatusError] fmi2DoStep: not allowed in phase Instantiated"
    ));
    let mut v = 0.0;
    assert_eq!(
        unsafe { fmi2GetReal(f.0, &vr("Q_leak"), 1, &mut v) },
        fmi2Status_fmi2Error,
        "get before initialisation"
    );
    assert_eq!(
        unsafe { fmi2ExitInitializationMode(f.0) },
        fmi2Status_fmi2Error
    );
    f.coarse();
    f.init(None);
    assert_eq!(
        unsafe { fmi2EnterInitializationMode(f.0) },
        fmi2Status_fmi2Error,
        "second initialisation"
    );
    assert_eq!(
        f.set_int("n_circ", 30),
        fmi2Status_fmi2Error,
        "fixed parameter after initialisation"
    );
    assert!(logged(
        "n_circ (Parameter, Fixed) cannot be set in phase StepComplete"
    ));
    assert_eq!(
        f.set("p_case", 2e5),
        0,
        "tunable parameter after initialisation"
    );
    assert_eq!(
        f.set("Q_leak", 1.0),
        fmi2Status_fmi2Error,
        "outputs cannot be set"
    );
    assert_eq!(f.step(0.0, 1e-4), 0);
    assert_eq!(
        f.step(0.0, 1e-4),
        fmi2Status_fmi2Error,
        "wrong communication point"
    );
    assert!(logged(
        "currentCommunicationPoint = 0 does not match the FMU's time 0.0001"
    ));
    assert_eq!(unsafe { fmi2Terminate(f.0) }, 0);
    assert_eq!(
        f.step(1e-4, 1e-4),
        fmi2Status_fmi2Error,
        "doStep after terminate"
    );
    assert_eq!(unsafe { fmi2Reset(f.0) }, 0);
    f.coarse();
    f.init(Some(2e-4));
    assert_eq!(
        f.step(0.0, 3e-4),
        fmi2Status_fmi2Error,
        "past the stop time"
    );
    assert_eq!(f.step(0.0, 2e-4), 0);
}

#[test]
fn bad_inputs_are_refused_naming_variable_and_value() {
    let f = Fmu::new("inputs");
    f.coarse();
    f.init(None);
    let speed = f.get("shaft_speed");
    for (name, value, message) in [
        (
            "shaft_speed",
            f64::NAN,
            "shaft_speed = NaN is not a finite number",
        ),
        (
            "shaft_speed",
            f64::INFINITY,
            "shaft_speed = inf is not a finite number",
        ),
        ("shaft_speed", -1.0, "shaft_speed = -1 is outside [0,"),
        ("swash_angle", 0.4, "swash_angle = 0.4 rad exceeds beta_max"),
        ("p_DC", -5.0, "p_DC = -5 is outside"),
        ("p_DC", f64::NAN, "p_DC = NaN is not a finite number"),
    ] {
        assert_eq!(f.set(name, value), fmi2Status_fmi2Error, "{name} = {value}");
        assert!(
            logged(message),
            "no message '{message}' in {:?}",
            LOG.lock().unwrap()
        );
    }
    assert_eq!(f.get("shaft_speed"), speed, "a refused value is not taken");
    let bad = 9999;
    let mut v = 0.0;
    assert_eq!(
        unsafe { fmi2GetReal(f.0, &bad, 1, &mut v) },
        fmi2Status_fmi2Error
    );
    assert!(logged("unknown value reference 9999"));
    let mut i = 0;
    assert_eq!(
        unsafe { fmi2GetInteger(f.0, &vr("Q_leak"), 1, &mut i) },
        fmi2Status_fmi2Error,
        "wrong type"
    );
    // The instance stays usable.
    assert_eq!(f.step(0.0, 1e-4), 0);
    assert!(f.get("Q_leak").is_finite());
}

#[test]
fn wrong_guid_or_model_exchange_gives_no_instance() {
    let cb = callbacks();
    let c = unsafe {
        fmi2Instantiate(
            c"x".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            c"{not-the-guid}".as_ptr(),
            c"".as_ptr(),
            &cb,
            0,
            0,
        )
    };
    assert!(c.is_null());
    assert!(logged("GUID {not-the-guid} does not match"));
    let g = CString::new(GUID).unwrap();
    let c = unsafe {
        fmi2Instantiate(
            c"x".as_ptr(),
            fmi2Type_fmi2ModelExchange,
            g.as_ptr(),
            c"".as_ptr(),
            &cb,
            0,
            0,
        )
    };
    assert!(c.is_null());
}

#[test]
fn standstill_and_zero_swash_angle_are_valid() {
    let f = Fmu::new("standstill");
    f.coarse();
    unsafe { assert_eq!(fmi2SetupExperiment(f.0, 0, 0.0, 0.0, 0, 0.0), 0) };
    assert_eq!(f.set("shaft_speed", 0.0), 0);
    assert_eq!(f.set("swash_angle", 0.0), 0);
    assert_eq!(f.set("p_DC", 200e5), 0);
    unsafe {
        assert_eq!(fmi2EnterInitializationMode(f.0), 0);
        assert_eq!(fmi2ExitInitializationMode(f.0), 0);
    }
    let mut t = 0.0;
    for _ in 0..5 {
        assert_eq!(f.step(t, 1e-3), 0);
        t += 1e-3;
    }
    assert_eq!(f.get("shaft_angle"), 0.0);
    // At standstill there is no shear: the leakage lies between that of the concentric gap
    // and 2.5x it (fully eccentric), plus what the squeeze pushes out.
    let q = f.get("Q_leak");
    let (d, c, l, mu): (f64, f64, f64, f64) = (19.464e-3, 20e-6, 34.1e-3, 0.0185);
    let q0 = std::f64::consts::PI * d * c.powi(3) * 199e5 / (12.0 * mu * l);
    assert!(
        q > 0.9 * q0 && q < 2.6 * q0,
        "Q_leak {q} vs concentric {q0}"
    );
    assert!(f.get("P_loss").is_finite());
}

#[test]
fn two_instances_in_one_process_are_independent_and_identical() {
    let (a, b) = (Fmu::new("a"), Fmu::new("b"));
    for f in [&a, &b] {
        f.coarse();
        f.init(None);
    }
    let h = 1e-3;
    for k in 0..6 {
        let p = if k % 2 == 0 { 300e5 } else { 2e5 };
        // Interleaved calls: a step of a, a step of b.
        for f in [&a, &b] {
            assert_eq!(f.set("p_DC", p), 0);
            // OK, or Warning when the rigid film penetrates the bore (reported, see README).
            assert!(f.step(k as f64 * h, h) <= 1);
        }
        for name in ["F_friction", "Q_leak", "P_loss", "e_DC_x", "h_min_film"] {
            assert_eq!(a.get(name).to_bits(), b.get(name).to_bits(), "{name}");
        }
    }
    // A third instance with another load differs.
    let c = Fmu::new("c");
    c.coarse();
    assert_eq!(c.set("p_DC", 100e5), 0);
    c.init(None);
    assert_eq!(c.step(0.0, h), 0);
    assert_ne!(c.get("Q_leak"), a.get("Q_leak"));
}

#[test]
fn log_categories_are_honoured() {
    let f = Fmu::new("logging");
    f.coarse();
    f.init(None);
    let off = c"logSolver";
    unsafe { assert_eq!(fmi2SetDebugLogging(f.0, 0, 1, &off.as_ptr()), 0) };
    assert_eq!(f.step(0.0, 1e-4), 0);
    assert!(!logged("[logging:0:logSolver]"));
    unsafe { assert_eq!(fmi2SetDebugLogging(f.0, 1, 1, &off.as_ptr()), 0) };
    assert_eq!(f.step(1e-4, 1e-4), 0);
    assert!(logged("[logging:0:logSolver] t = 2.000000e-4 s"));
    let unknown = c"logNothing";
    unsafe {
        assert_eq!(
            fmi2SetDebugLogging(f.0, 1, 1, &unknown.as_ptr()),
            fmi2Status_fmi2Error
        )
    };
    assert!(logged("unknown log category 'logNothing'"));
}

const OUTPUTS: [&str; 6] = [
    "F_friction",
    "Q_leak",
    "P_loss",
    "e_DC_x",
    "e_case_y",
    "V_leak",
];

fn run(f: &Fmu, t0: f64, steps: usize, h: f64) -> Vec<u64> {
    let mut out = Vec::new();
    for k in 0..steps {
        let t = t0 + k as f64 * h;
        let p = if (t / h) as usize % 4 < 2 { 320e5 } else { 1e5 };
        assert_eq!(f.set("p_DC", p), 0);
        assert_eq!(f.step(t, h), 0);
        out.extend(OUTPUTS.iter().map(|n| f.get(n).to_bits()));
    }
    out
}

#[test]
fn a_restored_state_continues_bit_for_bit_also_in_a_fresh_instance() {
    let f = Fmu::new("state");
    f.coarse();
    f.init(None);
    let h = 2e-4;
    run(&f, 0.0, 5, h);
    let mut state: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(f.0, &mut state) }, 0);
    let first = run(&f, 5.0 * h, 10, h);
    assert_eq!(unsafe { fmi2SetFMUstate(f.0, state) }, 0);
    assert_eq!(
        run(&f, 5.0 * h, 10, h),
        first,
        "restored in the same instance"
    );

    // Serialized, and read back by another instance (with other parameters before).
    let mut size = 0;
    assert_eq!(
        unsafe { fmi2SerializedFMUstateSize(f.0, state, &mut size) },
        0
    );
    let mut bytes = vec![0 as fmi2Byte; size];
    assert_eq!(
        unsafe { fmi2SerializeFMUstate(f.0, state, bytes.as_mut_ptr(), size) },
        0
    );
    assert_eq!(unsafe { fmi2FreeFMUstate(f.0, &mut state) }, 0);
    assert!(state.is_null());
    let g = Fmu::new("fresh");
    g.init(None);
    let mut restored: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(
        unsafe { fmi2DeSerializeFMUstate(g.0, bytes.as_ptr(), size, &mut restored) },
        0
    );
    assert_eq!(unsafe { fmi2SetFMUstate(g.0, restored) }, 0);
    assert_eq!(
        run(&g, 5.0 * h, 10, h),
        first,
        "deserialized into a fresh instance"
    );
    assert_eq!(unsafe { fmi2FreeFMUstate(g.0, &mut restored) }, 0);
    // Garbage is refused.
    bytes[3] ^= 0x55;
    let mut bad: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(
        unsafe { fmi2DeSerializeFMUstate(g.0, bytes.as_ptr(), size, &mut bad) },
        fmi2Status_fmi2Error
    );
    assert!(logged("not a state of this FMU"));
}

#[test]
fn serialized_state_size_at_the_reference_grid() {
    let f = Fmu::new("size");
    f.init(None);
    assert_eq!(f.step(0.0, 1e-4), 0);
    let mut state: fmi2FMUstate = std::ptr::null_mut();
    let mut size = 0;
    unsafe {
        assert_eq!(fmi2GetFMUstate(f.0, &mut state), 0);
        assert_eq!(fmi2SerializedFMUstateSize(f.0, state, &mut size), 0);
        assert_eq!(fmi2FreeFMUstate(f.0, &mut state), 0);
    }
    eprintln!("serialized state at 70 x 50 cells: {size} bytes");
    // 3500 pressures of 8 bytes, the pressures at the last step's start (the balance solved
    // again at an input change), the pressure's response to the four axis velocities (four
    // columns of 3500: where the balance's trial solves start), 3500 flags, and about two
    // kilobytes more (the parameters, the outputs, the motion).
    assert!(size > 3500 * 49 && size < 3500 * 49 + 2500, "{size}");
}

#[test]
fn an_unconverged_force_balance_is_reported_as_a_warning() {
    let f = Fmu::new("unconverged");
    f.coarse();
    // A tolerance no balance reaches in one iteration.
    assert_eq!(f.set("newton_tol", 1e-12), 0);
    assert_eq!(f.set_int("newton_max_iter", 1), 0);
    assert_eq!(f.set("p_DC", 300e5), 0);
    unsafe {
        assert_eq!(fmi2SetupExperiment(f.0, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(f.0), 0);
        fmi2ExitInitializationMode(f.0);
    }
    assert_eq!(f.step(0.0, 1e-3), fmi2Status_fmi2Warning);
    assert!(logged(
        "[unconverged:1:logStatusWarning] force balance not converged"
    ));
    assert!(f.get("Q_leak").is_finite());
}

#[test]
fn misused_handles_give_errors_not_crashes() {
    let f = Fmu::new("handles");
    f.coarse();
    f.init(None);
    let g = Fmu::new("other");
    g.coarse();
    g.init(None);
    // A state freed, then used: set, serialize, free again.
    let mut state: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(f.0, &mut state) }, 0);
    let stale = state;
    assert_eq!(unsafe { fmi2FreeFMUstate(f.0, &mut state) }, 0);
    assert_eq!(unsafe { fmi2SetFMUstate(f.0, stale) }, fmi2Status_fmi2Error);
    assert!(logged("not one this instance handed out"));
    let mut again = stale;
    assert_eq!(
        unsafe { fmi2FreeFMUstate(f.0, &mut again) },
        fmi2Status_fmi2Error
    );
    let mut size = 0;
    assert_eq!(
        unsafe { fmi2SerializedFMUstateSize(f.0, stale, &mut size) },
        fmi2Status_fmi2Error
    );
    // Another instance's state, and a pointer that was never a state.
    let mut theirs: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(g.0, &mut theirs) }, 0);
    assert_eq!(
        unsafe { fmi2SetFMUstate(f.0, theirs) },
        fmi2Status_fmi2Error
    );
    let mut junk = [0u64; 8];
    let fake = junk.as_mut_ptr() as fmi2FMUstate;
    assert_eq!(unsafe { fmi2SetFMUstate(f.0, fake) }, fmi2Status_fmi2Error);
    // Getting into a foreign state overwrites nothing of it.
    assert_eq!(
        unsafe { fmi2GetFMUstate(f.0, &mut theirs) },
        fmi2Status_fmi2Error
    );
    assert_eq!(unsafe { fmi2SetFMUstate(g.0, theirs) }, 0);
    // The instance's own states go with it (no leak, no double free): one left here.
    let mut kept: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(g.0, &mut kept) }, 0);
    // A freed instance: every call refused, freeing again nothing.
    let dead = f.0;
    drop(f);
    assert_eq!(
        unsafe { fmi2DoStep(dead, 0.0, 1e-4, 1) },
        fmi2Status_fmi2Error
    );
    let mut v = 0.0;
    assert_eq!(
        unsafe { fmi2GetReal(dead, &vr("Q_leak"), 1, &mut v) },
        fmi2Status_fmi2Error
    );
    unsafe { fmi2FreeInstance(dead) };
    // A pointer that was never an instance.
    let never = junk.as_mut_ptr() as fmi2Component;
    assert_eq!(
        unsafe { fmi2DoStep(never, 0.0, 1e-4, 1) },
        fmi2Status_fmi2Error
    );
    unsafe { fmi2FreeInstance(never) };
    assert_eq!(
        junk, [0u64; 8],
        "nothing was written through a foreign pointer"
    );
    assert_eq!(g.step(0.0, 1e-4), 0, "the other instance goes on");
}

#[test]
fn two_threads_on_one_instance_are_refused_not_raced() {
    // FMI forbids it; a host that does it anyway gets Errors (with a message) for the calls
    // that collide, and the instance goes on with the calls that ran.
    let f = Fmu::new("threads");
    f.coarse();
    f.init(None);
    let c = f.0 as usize;
    let done = std::sync::atomic::AtomicBool::new(false);
    let (step, reads) = std::thread::scope(|s| {
        let stepper = s.spawn(|| {
            // About a hundred internal steps.
            let h = 40f64.to_radians() / (2500.0 * std::f64::consts::PI / 30.0);
            let status = unsafe { fmi2DoStep(c as fmi2Component, 0.0, h, 1) };
            done.store(true, std::sync::atomic::Ordering::SeqCst);
            status
        });
        let reader = s.spawn(|| {
            let mut statuses = Vec::new();
            while !done.load(std::sync::atomic::Ordering::SeqCst) {
                let mut v = 0.0;
                statuses.push(unsafe { fmi2GetReal(c as fmi2Component, &vr("Q_leak"), 1, &mut v) });
            }
            statuses
        });
        (stepper.join().unwrap(), reader.join().unwrap())
    });
    assert_eq!(step, 0, "the step ran");
    assert!(
        reads.iter().all(|&s| s == 0 || s == fmi2Status_fmi2Error),
        "{reads:?}"
    );
    let refused = reads.iter().filter(|&&s| s == fmi2Status_fmi2Error).count();
    assert!(refused > 0, "no call collided in {} reads", reads.len());
    assert!(logged("another thread is inside a call on this instance"));
    let mut v = 0.0;
    assert_eq!(unsafe { fmi2GetReal(f.0, &vr("Q_leak"), 1, &mut v) }, 0);
    assert!(v.is_finite(), "the instance is intact");
}

#[test]
fn terminate_logs_the_work_of_the_run() {
    let f = Fmu::new("work");
    f.coarse();
    let cats = [c"logSolver".as_ptr()];
    assert_eq!(unsafe { fmi2SetDebugLogging(f.0, 1, 1, cats.as_ptr()) }, 0);
    f.init(None);
    for k in 0..3 {
        assert_eq!(f.step(k as f64 * 1e-4, 1e-4), 0);
    }
    assert_eq!(unsafe { fmi2Terminate(f.0) }, 0);
    assert!(
        logged("[work:0:logSolver] the run's work: "),
        "{:?}",
        LOG.lock().unwrap().last()
    );
}
