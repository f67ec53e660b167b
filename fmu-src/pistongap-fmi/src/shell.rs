//! What every model's instance shares, whichever FMU it is (PistonGap, PistonGapCircuit): the
//! [`Fmu`] interface that the exported C functions call, the [`Core`] of the call sequence
//! (phase, logger and its categories, the experiment's times, the String buffer), the checks
//! of a value against its variable, and [`Saved`], an FMU state of either model.

use crate::circuit::CircuitSnapshot;
use crate::instance::Snapshot;
use crate::machine::{CallError, CallResult, Category, Phase, Status, check_phase, refuse};
use crate::vars::{Causality, Kind, LOG_CATEGORIES, VarInfoOf, Variability};
use pistongap::Number;
use serde::{Deserialize, Serialize};
use std::ffi::{CString, c_char};

/// The host's logger, called only for enabled categories.
pub type LogSink = std::sync::Arc<dyn Fn(Status, &str, &str) + Send + Sync>;

/// One FMU instance as the exported functions see it. Every method is one FMI call (after
/// the phase check of [`Fmu::require`]).
pub trait Fmu: Send {
    fn core(&self) -> &Core;
    fn core_mut(&mut self) -> &mut Core;
    fn exit_initialization_mode(&mut self) -> CallResult;
    fn terminate(&mut self) -> CallResult;
    fn reset(&mut self) -> CallResult;
    fn do_step(&mut self, current: f64, h: f64) -> CallResult;
    /// Reads a variable of any kind as `f64` (Integer, Boolean and Enumeration exactly).
    fn get(&mut self, vr: u32, kinds: &[Kind]) -> CallResult<f64>;
    /// Writes a variable after checking phase, causality, finiteness and range.
    fn set(&mut self, vr: u32, kinds: &[Kind], value: f64) -> CallResult;
    /// Sets the `order`-th time derivative of a Real input for the next communication step
    /// (`fmi2SetRealInputDerivatives`; with `canInterpolateInputs` only).
    fn set_input_derivative(&mut self, vr: u32, order: i32, value: f64) -> CallResult {
        let _ = (vr, order, value);
        crate::ffi::unsupported("fmi2SetRealInputDerivatives (canInterpolateInputs=false)")
    }
    /// Reads String variables; the texts stay valid until the next String getter.
    fn get_strings(&mut self, vrs: &[u32]) -> CallResult<Vec<*const c_char>>;
    fn set_string(&mut self, vr: u32, text: &str) -> CallResult;
    fn snapshot(&self) -> Saved;
    /// Makes this instance what the state saved; a refused state changes nothing.
    fn restore(&mut self, s: &Saved) -> CallResult;

    fn phase(&self) -> Phase {
        self.core().phase
    }
    fn time(&self) -> f64 {
        self.core().time
    }
    fn sink(&self) -> Option<LogSink> {
        self.core().sink()
    }
    fn log(&self, category: Category, status: Status, msg: &str) {
        self.core().log(category, status, msg)
    }
    fn report(&mut self, function: &str, err: CallError) -> Status {
        self.core_mut().report(function, err)
    }
    fn require(&self, function: &str, allowed: &[Phase]) -> CallResult<()> {
        self.core().require(function, allowed)
    }
    fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> CallResult {
        self.core_mut().set_debug_logging(on, categories)
    }
    fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> CallResult {
        self.core_mut().setup_experiment(start, stop)
    }
    fn enter_initialization_mode(&mut self) -> CallResult {
        self.core_mut().phase = Phase::InitializationMode;
        Ok(Status::Ok)
    }
}

/// A new instance of the model whose GUID (FMI 3.0: instantiation token) is `guid`: this
/// library serves both FMUs. An error message for a GUID of neither.
pub fn instance_for(
    guid: &str,
    name: &str,
    sink: Option<LogSink>,
    logging_on: bool,
) -> Result<Box<dyn Fmu>, String> {
    use crate::vars::{GUID, circuit};
    if guid == GUID {
        Ok(Box::new(crate::instance::Instance::new(
            name, sink, logging_on,
        )))
    } else if guid == circuit::GUID {
        Ok(Box::new(crate::circuit::CircuitInstance::new(
            name, sink, logging_on,
        )))
    } else {
        Err(format!(
            "{guid} does not match this FMU's: neither PistonGap's {GUID} nor PistonGapCircuit's {}",
            circuit::GUID
        ))
    }
}

/// An FMU state of either model.
#[derive(Debug, Clone, PartialEq)]
pub enum Saved {
    Gap(Box<Snapshot>),
    Circuit(Box<CircuitSnapshot>),
}

impl Saved {
    pub fn to_bytes(&self) -> Vec<u8> {
        match self {
            Saved::Gap(s) => s.to_bytes(),
            Saved::Circuit(s) => s.to_bytes(),
        }
    }

    /// A state from its bytes (the tag and GUID say whose).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        if CircuitSnapshot::is_one(bytes) {
            CircuitSnapshot::from_bytes(bytes).map(|s| Saved::Circuit(Box::new(s)))
        } else {
            Snapshot::from_bytes(bytes).map(|s| Saved::Gap(Box::new(s)))
        }
    }
}

/// The part of an instance that the call sequence drives, the same for every model.
pub struct Core {
    pub name: String,
    pub phase: Phase,
    sink: Option<LogSink>,
    enabled: [bool; LOG_CATEGORIES.len()],
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub time: f64,
    /// The texts the last String getter handed out (valid until the next call, as FMI says).
    string_buffer: Vec<CString>,
}

impl Core {
    pub fn new(name: &str, sink: Option<LogSink>, logging_on: bool) -> Self {
        let mut enabled = [logging_on; LOG_CATEGORIES.len()];
        // Errors and warnings are reported unless the host switches them off.
        enabled[Category::Error as usize] = true;
        enabled[Category::Warning as usize] = true;
        Self {
            name: name.to_string(),
            phase: Phase::Instantiated,
            sink,
            enabled,
            start_time: 0.0,
            stop_time: None,
            time: 0.0,
            string_buffer: Vec::new(),
        }
    }

    /// The same instance anew (`fmi2Reset`): logger and enabled categories kept.
    pub fn reset(&mut self) {
        let enabled = self.enabled;
        *self = Core::new(&self.name, self.sink.take(), false);
        self.enabled = enabled;
    }

    pub fn sink(&self) -> Option<LogSink> {
        self.sink.clone()
    }

    /// Passes a message to the host's logger if its category is enabled; errors always.
    pub fn log(&self, category: Category, status: Status, msg: &str) {
        if (self.enabled[category as usize] || status >= Status::Error)
            && let Some(sink) = &self.sink
        {
            sink(status, LOG_CATEGORIES[category as usize], msg);
        }
    }

    /// Logs a failed call and moves to the error phase when it was a failure.
    pub fn report(&mut self, function: &str, err: CallError) -> Status {
        let msg = match &err {
            CallError::Refused(m) | CallError::Failed(m) => format!("{function}: {m}"),
        };
        if let CallError::Failed(_) = err {
            self.phase = Phase::Error;
        }
        self.log(Category::Error, Status::Error, &msg);
        Status::Error
    }

    /// Refuses a call made in the wrong phase, naming the phase.
    pub fn require(&self, function: &str, allowed: &[Phase]) -> CallResult<()> {
        self.log(Category::Calls, Status::Ok, function);
        check_phase(self.phase, allowed)
    }

    /// FMI's rule: no categories switch all; with categories, `on` logs only those and `off`
    /// silences those. Errors are passed to the logger whatever is enabled.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> CallResult {
        let mut listed = Vec::with_capacity(categories.len());
        for c in categories {
            let Some(i) = LOG_CATEGORIES.iter().position(|k| k == c) else {
                return refuse(format!(
                    "unknown log category '{c}' (known: {LOG_CATEGORIES:?})"
                ));
            };
            listed.push(i);
        }
        if listed.is_empty() {
            self.enabled = [on; LOG_CATEGORIES.len()];
        } else {
            if on {
                self.enabled = [false; LOG_CATEGORIES.len()];
            }
            listed.iter().for_each(|&i| self.enabled[i] = on);
        }
        Ok(Status::Ok)
    }

    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> CallResult {
        if !start.is_finite() {
            return refuse(format!("startTime = {start} is not finite"));
        }
        if let Some(stop) = stop
            && !(stop.is_finite() && stop >= start)
        {
            return refuse(format!(
                "stopTime = {stop} must be finite and >= startTime = {start}"
            ));
        }
        self.start_time = start;
        self.stop_time = stop;
        self.time = start;
        Ok(Status::Ok)
    }

    /// Refuses a step that does not start at the instance's time, is not positive or would
    /// pass the stop time.
    pub fn check_step(&self, current: f64, h: f64) -> CallResult<()> {
        let tol = 1e-9 * self.time.abs().max(h).max(1e-12);
        if !(current.is_finite() && (current - self.time).abs() <= tol) {
            return refuse(format!(
                "currentCommunicationPoint = {current} does not match the FMU's time {}",
                self.time
            ));
        }
        if !(h.is_finite() && h > 0.0) {
            return refuse(format!(
                "communicationStepSize = {h} must be finite and > 0"
            ));
        }
        if let Some(stop) = self.stop_time
            && current + h > stop + tol
        {
            return refuse(format!(
                "the step to {} would pass stopTime = {stop}",
                current + h
            ));
        }
        Ok(())
    }

    /// Refuses writing a variable of this causality and variability in the current phase.
    pub fn check_settable<V>(&self, info: &VarInfoOf<V>) -> CallResult<()> {
        let allowed = match (self.phase, info.causality, info.variability) {
            (_, Causality::Output | Causality::Independent, _) => false,
            (Phase::Instantiated | Phase::InitializationMode, _, _) => true,
            (Phase::StepComplete, Causality::Input, _)
            | (Phase::StepComplete, _, Variability::Tunable) => true,
            _ => false,
        };
        if allowed {
            Ok(())
        } else {
            refuse(format!(
                "{} ({:?}, {:?}) cannot be set in phase {:?}",
                info.name, info.causality, info.variability, self.phase
            ))
        }
    }

    /// Keeps `texts` for the host until the next String getter; their C pointers.
    pub fn hand_out(&mut self, texts: Vec<String>) -> Vec<*const c_char> {
        self.string_buffer = texts
            .into_iter()
            .map(|t| CString::new(t).unwrap_or_default())
            .collect();
        self.string_buffer.iter().map(|c| c.as_ptr()).collect()
    }
}

/// The variable of `vr` if it is of one of `kinds`, from a model's `lookup`.
pub fn info_of<V>(
    lookup: fn(u32) -> Option<&'static VarInfoOf<V>>,
    vr: u32,
    kinds: &[Kind],
) -> CallResult<&'static VarInfoOf<V>> {
    match lookup(vr) {
        Some(v) if kinds.contains(&v.kind) => Ok(v),
        Some(v) => refuse(format!(
            "value reference {vr} is {} of type {:?}, not {kinds:?}",
            v.name, v.kind
        )),
        None => refuse(format!("unknown value reference {vr}")),
    }
}

/// Refuses a value that is not finite or lies outside its variable's range, naming both.
pub fn check_range<V>(info: &VarInfoOf<V>, value: f64) -> CallResult<()> {
    let shown = Number(value);
    if !value.is_finite() {
        return refuse(format!("{} = {shown} is not a finite number", info.name));
    }
    if info.min.is_some_and(|m| value < m) || info.max.is_some_and(|m| value > m) {
        return refuse(format!(
            "{} = {shown} is outside [{}, {}]",
            info.name,
            Number(info.min.unwrap_or(f64::MIN)),
            Number(info.max.unwrap_or(f64::MAX))
        ));
    }
    Ok(())
}

/// A state's serialized form: a tag, the GUID of the FMU that wrote it, then the postcard
/// bytes, so that a state is only ever read back by the FMU that wrote it.
pub fn encode<T: Serialize>(tag: &[u8], guid: &str, value: &T) -> Vec<u8> {
    let mut bytes = tag.to_vec();
    bytes.extend_from_slice(guid.as_bytes());
    bytes.extend(postcard::to_allocvec(value).expect("a snapshot always serializes"));
    bytes
}

/// The value [`encode`] wrote with this `tag` and `guid`.
pub fn decode<T: for<'de> Deserialize<'de>>(
    tag: &[u8],
    guid: &str,
    bytes: &[u8],
) -> Result<T, String> {
    let head = [tag, guid.as_bytes()].concat();
    let body = bytes
        .strip_prefix(&head[..])
        .ok_or("the bytes are not a state of this FMU (tag or GUID differ)")?;
    postcard::from_bytes(body).map_err(|e| format!("the serialized state does not parse: {e}"))
}
