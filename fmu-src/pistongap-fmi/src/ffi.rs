//! What the FMI 2.0 and 3.0 shells share at the C boundary: the live instances and their FMU
//! states, running a call on an instance under `catch_unwind` with the phase check, array
//! arguments and strings. Both versions number their status codes alike (OK = 0 … Fatal = 4).
//!
//! **Handles are checked.** An instance handle is a key into the process-wide registry of
//! live instances ([`register`]), never dereferenced unchecked: a call with a freed or
//! foreign handle returns Error, and freeing twice does nothing. Each instance is behind its
//! own lock, taken without waiting: a call while another thread is inside one on the same
//! instance returns Error, with a message to the instance's logger, instead of racing it (FMI
//! forbids such calls; they cost the host the refused call only). An FMU state handle is checked against the states its instance
//! handed out and has not freed; the instance's remaining states are freed with it. The
//! registry is the one piece of global state and holds only these keys; its lock is held for
//! a lookup, so instances in different threads run in parallel.

use crate::machine::{CallError, CallResult, Phase, Status};
use crate::shell::{Fmu, LogSink, Saved};
use std::collections::{BTreeMap, HashSet};
use std::ffi::{CStr, c_char, c_uint, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError, TryLockError};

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

/// One live instance and the FMU states it has handed out (their boxes' addresses).
struct Slot {
    inst: Box<dyn Fmu>,
    states: HashSet<usize>,
}

impl Drop for Slot {
    fn drop(&mut self) {
        for state in self.states.drain() {
            drop(unsafe { Box::from_raw(state as *mut Saved) });
        }
    }
}

/// A live instance behind its lock, with the host's logger outside it (to tell a second
/// thread why its call is refused).
struct Entry {
    slot: Mutex<Slot>,
    log: Option<LogSink>,
}

type Shared = Arc<Entry>;

/// The live instances by handle.
static LIVE: Mutex<BTreeMap<usize, Shared>> = Mutex::new(BTreeMap::new());

fn live() -> MutexGuard<'static, BTreeMap<usize, Shared>> {
    LIVE.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Makes `inst` live; its handle for the host.
pub fn register(inst: Box<dyn Fmu>) -> *mut c_void {
    let log = inst.sink();
    let shared = Arc::new(Entry {
        slot: Mutex::new(Slot {
            inst,
            states: HashSet::new(),
        }),
        log,
    });
    let handle = Arc::as_ptr(&shared) as usize;
    live().insert(handle, shared);
    handle as *mut c_void
}

/// Ends the instance of `handle` (nothing if it is not live). If another thread is inside a
/// call on it, the instance goes when that call returns.
pub fn unregister(handle: *mut c_void) {
    let shared = live().remove(&(handle as usize));
    drop(shared);
}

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

/// Runs `f` on the instance behind `c` if the call is allowed in its phase; a panic comes out
/// as Error with a log message, never as an unwind into the host. A handle that is not live
/// gives Error (there is no logger to tell); an instance that another thread is in gives
/// Error with a message to its logger.
pub unsafe fn call(
    c: *mut c_void,
    function: &str,
    allowed: &[Phase],
    f: impl FnOnce(&mut dyn Fmu) -> CallResult,
) -> Code {
    unsafe { call_with_states(c, function, allowed, |inst, _| f(inst)) }
}

/// [`call`] with the instance's FMU states.
pub unsafe fn call_with_states(
    c: *mut c_void,
    function: &str,
    allowed: &[Phase],
    f: impl FnOnce(&mut dyn Fmu, &mut States) -> CallResult,
) -> Code {
    let Some(shared) = live().get(&(c as usize)).cloned() else {
        return ERROR;
    };
    let mut guard = match shared.slot.try_lock() {
        Ok(guard) => guard,
        // A call that panicked was caught inside the lock: the instance is still whole.
        Err(TryLockError::Poisoned(p)) => p.into_inner(),
        Err(TryLockError::WouldBlock) => {
            if let Some(log) = &shared.log {
                log(
                    Status::Error,
                    "logStatusError",
                    &format!(
                        "{function}: refused: another thread is inside a call on this instance (FMI allows one call at a time per instance)"
                    ),
                );
            }
            return ERROR;
        }
    };
    let Slot { inst, states } = &mut *guard;
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        inst.require(function, allowed)?;
        f(&mut **inst, &mut States(states))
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

/// The FMU states an instance handed out and has not freed.
pub struct States<'a>(&'a mut HashSet<usize>);

impl States<'_> {
    /// The snapshot behind an FMU state this instance handed out and has not freed.
    pub fn get(&self, s: *mut c_void) -> Result<&Saved, CallError> {
        if s.is_null() {
            Err(CallError::Refused("the FMU state is null".into()))
        } else if !self.0.contains(&(s as usize)) {
            Err(CallError::Refused(
                "the FMU state is not one this instance handed out (freed, or another instance's)"
                    .into(),
            ))
        } else {
            Ok(unsafe { &*(s as *const Saved) })
        }
    }

    /// Stores `snap` in `*state`: a new state if it is null, else over the one it points to
    /// (which must be this instance's).
    pub unsafe fn put(&mut self, state: *mut *mut c_void, snap: Saved) -> CallResult {
        if state.is_null() {
            return Err(CallError::Refused("FMU state pointer is null".into()));
        }
        let old = unsafe { *state };
        if old.is_null() {
            let new = Box::into_raw(Box::new(snap));
            self.0.insert(new as usize);
            unsafe { *state = new as *mut c_void };
        } else {
            self.get(old)?;
            unsafe { *(old as *mut Saved) = snap };
        }
        Ok(Status::Ok)
    }

    /// Frees the state `*state` (this instance's) and sets it to null; a null state is
    /// nothing to free.
    pub unsafe fn free(&mut self, state: *mut *mut c_void) -> CallResult {
        if state.is_null() || unsafe { (*state).is_null() } {
            return Ok(Status::Ok);
        }
        let s = unsafe { *state };
        self.get(s)?;
        self.0.remove(&(s as usize));
        drop(unsafe { Box::from_raw(s as *mut Saved) });
        unsafe { *state = std::ptr::null_mut() };
        Ok(Status::Ok)
    }

    /// Writes the serialized state into `bytes` (exactly `size` of them).
    pub unsafe fn serialize_into(
        &self,
        state: *mut c_void,
        bytes: *mut u8,
        size: usize,
    ) -> CallResult {
        let data = self.get(state)?.to_bytes();
        if data.len() != size {
            return Err(CallError::Refused(format!(
                "size = {size} differs from the serialized size {}",
                data.len()
            )));
        }
        unsafe { slice_mut(bytes, size)? }.copy_from_slice(&data);
        Ok(Status::Ok)
    }

    /// A new state (or over `*state`, this instance's) from serialized bytes.
    pub unsafe fn deserialize_into(
        &mut self,
        bytes: *const u8,
        size: usize,
        state: *mut *mut c_void,
    ) -> CallResult {
        let snap = Saved::from_bytes(unsafe { slice(bytes, size)? }).map_err(CallError::Refused)?;
        unsafe { self.put(state, snap) }
    }
}
