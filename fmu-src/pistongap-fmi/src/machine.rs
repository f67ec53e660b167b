//! The generic FMI state machine, the same for every model: the phases of the call sequence,
//! the statuses, and why a call failed. Which calls each phase allows is said by the callers
//! (`fmi2.rs`, `fmi3/`) through [`check_phase`].

use serde::{Deserialize, Serialize};

/// Where the instance is in the FMI call sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    Instantiated,
    InitializationMode,
    StepComplete,
    Terminated,
    Error,
}

/// FMI's return status, in its order of severity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

/// Log categories of modelDescription.xml, by index into [`crate::vars::LOG_CATEGORIES`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Category {
    Error = 0,
    Warning = 1,
    Solver = 2,
    Calls = 3,
}

/// Why a call failed. A refused call leaves the instance as it was; a failure puts it into
/// the error phase (only reset, free and reading values remain).
#[derive(Debug, Clone, PartialEq)]
pub enum CallError {
    Refused(String),
    Failed(String),
}

pub type CallResult<T = Status> = Result<T, CallError>;

pub(crate) fn refuse<T>(msg: impl Into<String>) -> CallResult<T> {
    Err(CallError::Refused(msg.into()))
}

/// Refuses a call made in a phase not in `allowed`, naming the phase.
pub fn check_phase(phase: Phase, allowed: &[Phase]) -> CallResult<()> {
    if allowed.contains(&phase) {
        Ok(())
    } else {
        refuse(format!(
            "not allowed in phase {phase:?} (allowed: {allowed:?})"
        ))
    }
}
