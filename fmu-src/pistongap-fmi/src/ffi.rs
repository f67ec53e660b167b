//! What the FMI 2.0 and 3.0 shells share at the C boundary: running a call on an instance
//! under `catch_unwind` with the phase check, array arguments, strings, and FMU states as
//! boxed [`Snapshot`]s. Both versions number their status codes alike (OK = 0 … Fatal = 4).

use crate::instance::{CallError, CallResult, Instance, Phase, Snapshot, Status};
use std::ffi::{CStr, c_char, c_uint, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// An FMI 2 or 3 status code.
pub type Code = c_uint;

pub const ERROR: Code = 3;

pub const ANY: &[Phase] = &[
    Phase::Instantiated,
    Phase::InitializationMode,
    Phase::StepComplete,
    Phase::Terminated,
    Phase::Error,
];
pub const READABLE: &[Phase] = &[
    Phase::InitializationMode,
    Phase::StepComplete,
    Phase::Terminated,
    Phase::Error,
];
pub const WRITABLE: &[Phase] = &[
    Phase::Instantiated,
    Phase::InitializationMode,
    Phase::StepComplete,
];

pub fn code(s: Status) -> Code {
    match s {
        Status::Ok => 0,
        Status::Warning => 1,
        Status::Discard => 2,
        Status::Error => 3,
        Status::Fatal => 4,
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `f` on the instance behind `c` if the call is allowed in its phase; a panic comes out
/// as Error with a log message, never as an unwind into the host.
pub unsafe fn call(
    c: *mut c_void,
    function: &str,
    allowed: &[Phase],
    f: impl FnOnce(&mut Instance) -> CallResult,
) -> Code {
    if c.is_null() {
        return ERROR;
    }
    let inst = unsafe { &mut *(c as *mut Instance) };
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        inst.require(function, allowed)?;
        f(&mut *inst)
    }));
    match outcome {
        Ok(Ok(s)) => code(s),
        Ok(Err(e)) => code(inst.report(function, e)),
        Err(p) => code(inst.report(
            function,
            CallError::Failed(format!("internal error (panic): {}", panic_message(&*p))),
        )),
    }
}

pub unsafe fn slice<'a, T>(ptr: *const T, n: usize) -> Result<&'a [T], CallError> {
    if n == 0 {
        Ok(&[])
    } else if ptr.is_null() {
        Err(CallError::Refused("null array pointer".into()))
    } else {
        Ok(unsafe { std::slice::from_raw_parts(ptr, n) })
    }
}

pub unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize) -> Result<&'a mut [T], CallError> {
    if n == 0 {
        Ok(&mut [])
    } else if ptr.is_null() {
        Err(CallError::Refused("null array pointer".into()))
    } else {
        Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
    }
}

pub unsafe fn string(s: *const c_char) -> String {
    if s.is_null() {
        String::new()
    } else {
        unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned()
    }
}

pub fn unsupported(what: &str) -> CallResult {
    Err(CallError::Refused(format!(
        "{what} is not supported by this FMU (see its modelDescription.xml capability flags)"
    )))
}

/// The snapshot behind an FMU state handed out earlier.
pub fn snapshot_ref<'a>(s: *mut c_void) -> Result<&'a Snapshot, CallError> {
    if s.is_null() {
        Err(CallError::Refused("the FMU state is null".into()))
    } else {
        Ok(unsafe { &*(s as *const Snapshot) })
    }
}

/// Stores `snap` in `*state`: a new box if it is null, else over the one it points to.
pub unsafe fn put_snapshot(state: *mut *mut c_void, snap: Snapshot) -> CallResult {
    if state.is_null() {
        return Err(CallError::Refused("FMU state pointer is null".into()));
    }
    unsafe {
        if (*state).is_null() {
            *state = Box::into_raw(Box::new(snap)) as *mut c_void;
        } else {
            *((*state) as *mut Snapshot) = snap;
        }
    }
    Ok(Status::Ok)
}

pub unsafe fn free_snapshot(state: *mut *mut c_void) -> CallResult {
    unsafe {
        if !state.is_null() && !(*state).is_null() {
            drop(Box::from_raw((*state) as *mut Snapshot));
            *state = std::ptr::null_mut();
        }
    }
    Ok(Status::Ok)
}

/// Writes the serialized snapshot into `bytes` (exactly `size` of them).
pub unsafe fn serialize_into(state: *mut c_void, bytes: *mut u8, size: usize) -> CallResult {
    let data = snapshot_ref(state)?.to_bytes();
    if data.len() != size {
        return Err(CallError::Refused(format!(
            "size = {size} differs from the serialized size {}",
            data.len()
        )));
    }
    unsafe { slice_mut(bytes, size)? }.copy_from_slice(&data);
    Ok(Status::Ok)
}

pub unsafe fn deserialize_into(
    bytes: *const u8,
    size: usize,
    state: *mut *mut c_void,
) -> CallResult {
    let snap = Snapshot::from_bytes(unsafe { slice(bytes, size)? }).map_err(CallError::Refused)?;
    unsafe { put_snapshot(state, snap) }
}
