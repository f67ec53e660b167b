//! One instance of the circuit FMU (`PistonGapCircuit`): the binding of
//! `modelDescription/circuit.toml`'s variables onto [`pistongap::circuit::Circuit`], through
//! the same shell as the PistonGap FMU ([`crate::shell`]: call sequence, checks, states).

use crate::machine::{CallError, CallResult, Phase, Status, refuse};
use crate::shell::{self, Core, Fmu, LogSink, Saved, check_range, info_of};
use crate::vars::circuit::{self as vars, Var, VarInfo};
use crate::vars::{Causality, Kind};
use pistongap::circuit::{Circuit, CircuitInputs, CircuitParams, CircuitState};
use serde::{Deserialize, Serialize};

/// What `fmi2GetFMUstate` saves of a circuit instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CircuitSnapshot {
    phase: Phase,
    params: CircuitParams,
    inputs: CircuitInputs,
    state: Option<CircuitState>,
    stale: bool,
    start_time: f64,
    stop_time: Option<f64>,
    time: f64,
}

const STATE_TAG: &[u8] = b"PistonGapCircuit state 1\0";

impl CircuitSnapshot {
    pub fn to_bytes(&self) -> Vec<u8> {
        shell::encode(STATE_TAG, vars::GUID, self)
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        shell::decode(STATE_TAG, vars::GUID, bytes)
    }

    /// Whether `bytes` are a circuit state (by their tag).
    pub fn is_one(bytes: &[u8]) -> bool {
        bytes.starts_with(STATE_TAG)
    }
}

pub struct CircuitInstance {
    core: Core,
    params: CircuitParams,
    inputs: CircuitInputs,
    circuit: Option<Circuit>,
    /// Parameters or inputs changed since the circuit was built in initialisation mode.
    stale: bool,
}

impl CircuitInstance {
    pub fn new(name: &str, sink: Option<LogSink>, logging_on: bool) -> Self {
        Self {
            core: Core::new(name, sink, logging_on),
            params: CircuitParams::default(),
            inputs: CircuitInputs::default(),
            circuit: None,
            stale: true,
        }
    }

    /// Builds the circuit from the parameters (outputs valid in initialisation mode).
    fn ensure_circuit(&mut self) -> CallResult {
        if self.circuit.is_some() && !self.stale {
            return Ok(Status::Ok);
        }
        let refused = |e: pistongap::ParamError| CallError::Refused(e.to_string());
        let mut circuit = Circuit::new(self.params).map_err(refused)?;
        circuit.initialize(&self.inputs).map_err(refused)?;
        self.circuit = Some(circuit);
        self.stale = false;
        Ok(Status::Ok)
    }

    fn slot(&mut self, var: Var) -> Result<crate::vars::Slot<'_>, String> {
        vars::slot(var, &mut self.params, &mut self.inputs)
            .ok_or_else(|| format!("{var:?} is an output or the time"))
    }

    fn info(vr: u32, kinds: &[Kind]) -> CallResult<&'static VarInfo> {
        info_of(vars::lookup, vr, kinds)
    }
}

impl Fmu for CircuitInstance {
    fn core(&self) -> &Core {
        &self.core
    }

    fn core_mut(&mut self) -> &mut Core {
        &mut self.core
    }

    fn exit_initialization_mode(&mut self) -> CallResult {
        let status = self.ensure_circuit()?;
        self.core.phase = Phase::StepComplete;
        Ok(status)
    }

    fn terminate(&mut self) -> CallResult {
        self.core.phase = Phase::Terminated;
        Ok(Status::Ok)
    }

    fn reset(&mut self) -> CallResult {
        self.core.reset();
        (self.params, self.inputs) = Default::default();
        (self.circuit, self.stale) = (None, true);
        Ok(Status::Ok)
    }

    fn do_step(&mut self, current: f64, h: f64) -> CallResult {
        self.core.check_step(current, h)?;
        let circuit = self
            .circuit
            .as_mut()
            .expect("the circuit exists after initialisation");
        circuit
            .do_step(h, &self.inputs)
            .map_err(|e| CallError::Refused(e.to_string()))?;
        self.core.time = current + h;
        Ok(Status::Ok)
    }

    fn get(&mut self, vr: u32, kinds: &[Kind]) -> CallResult<f64> {
        let info = Self::info(vr, kinds)?;
        if info.var == Var::time {
            return Ok(self.core.time);
        }
        if info.causality == Causality::Output {
            if self.core.phase == Phase::InitializationMode {
                self.ensure_circuit()?;
            }
            let Some(circuit) = &self.circuit else {
                return refuse(format!("{} is not computed yet", info.name));
            };
            return Ok(vars::output(info.var, circuit.outputs()).expect("an output"));
        }
        Ok(self.slot(info.var).map_err(CallError::Refused)?.value())
    }

    fn set(&mut self, vr: u32, kinds: &[Kind], value: f64) -> CallResult {
        let info = Self::info(vr, kinds)?;
        self.core.check_settable(info)?;
        check_range(info, value)?;
        self.slot(info.var)
            .map_err(CallError::Refused)?
            .assign(value);
        if self.core.phase != Phase::StepComplete {
            self.stale = true;
        }
        Ok(Status::Ok)
    }

    fn get_strings(&mut self, vrs: &[u32]) -> CallResult<Vec<*const std::ffi::c_char>> {
        // The circuit has no String variables: any reference is refused by its type.
        for &vr in vrs {
            Self::info(vr, &[Kind::String])?;
        }
        Ok(Vec::new())
    }

    fn set_string(&mut self, vr: u32, _text: &str) -> CallResult {
        Self::info(vr, &[Kind::String])?;
        unreachable!("the circuit has no String variables")
    }

    fn snapshot(&self) -> Saved {
        Saved::Circuit(Box::new(CircuitSnapshot {
            phase: self.core.phase,
            params: self.params,
            inputs: self.inputs,
            state: self.circuit.as_ref().map(|c| *c.state()),
            stale: self.stale,
            start_time: self.core.start_time,
            stop_time: self.core.stop_time,
            time: self.core.time,
        }))
    }

    fn restore(&mut self, s: &Saved) -> CallResult {
        let Saved::Circuit(s) = s else {
            return refuse("the FMU state is a PistonGap state, not a PistonGapCircuit one");
        };
        if s.phase == Phase::Error {
            return refuse("a state saved in the error phase cannot be restored");
        }
        let (mut params, mut inputs) = (s.params, s.inputs);
        for info in vars::VARIABLES {
            if let Some(slot) = vars::slot(info.var, &mut params, &mut inputs) {
                check_range(info, slot.value()).map_err(|e| match e {
                    CallError::Refused(m) | CallError::Failed(m) => {
                        CallError::Refused(format!("the state's {m}"))
                    }
                })?;
            }
        }
        for (name, t) in [("start time", s.start_time), ("time", s.time)] {
            if !t.is_finite() {
                return refuse(format!("the state's {name} {t} is not finite"));
            }
        }
        let refused = |e: pistongap::ParamError| CallError::Refused(format!("the state's {e}"));
        let circuit = match s.state {
            Some(state) => {
                let mut c = Circuit::new(s.params).map_err(refused)?;
                c.set_state(state).map_err(refused)?;
                Some(c)
            }
            None => None,
        };
        self.circuit = circuit;
        (self.params, self.inputs, self.stale) = (s.params, s.inputs, s.stale);
        self.core.phase = s.phase;
        (self.core.start_time, self.core.stop_time, self.core.time) =
            (s.start_time, s.stop_time, s.time);
        Ok(Status::Ok)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vr(name: &str) -> u32 {
        vars::VARIABLES.iter().find(|v| v.name == name).unwrap().vr
    }

    fn running() -> CircuitInstance {
        let mut c = CircuitInstance::new("circuit", None, false);
        c.setup_experiment(0.0, None).unwrap();
        c.enter_initialization_mode().unwrap();
        c.set(vr("p_start"), &[Kind::Real], 300e5).unwrap();
        c.exit_initialization_mode().unwrap();
        c
    }

    #[test]
    fn a_circuit_instance_steps_refuses_bad_values_by_name_and_restores_its_state() {
        let mut c = running();
        assert_eq!(c.get(vr("p_HP"), &[Kind::Real]).unwrap(), 300e5);
        for k in 1..=9 {
            c.set(vr(&format!("Q_in_{k}")), &[Kind::Real], 15.0 / 6e4)
                .unwrap();
        }
        let e = c.set(vr("Q_in_3"), &[Kind::Real], f64::NAN).unwrap_err();
        assert!(
            matches!(&e, CallError::Refused(m) if m.contains("Q_in_3")),
            "{e:?}"
        );
        let e = c.set(vr("V_line"), &[Kind::Real], 1e-3).unwrap_err();
        assert!(
            matches!(&e, CallError::Refused(m) if m.contains("V_line")),
            "{e:?}"
        );
        let h = 1e-4;
        c.do_step(0.0, h).unwrap();
        let saved = c.snapshot();
        let bytes = saved.to_bytes();
        let mut a = Vec::new();
        for n in 1..20 {
            c.do_step(n as f64 * h, h).unwrap();
            a.push(c.get(vr("p_HP"), &[Kind::Real]).unwrap());
        }
        let mut again = CircuitInstance::new("again", None, false);
        again.restore(&Saved::from_bytes(&bytes).unwrap()).unwrap();
        for (n, p) in (1..20).zip(&a) {
            again.do_step(n as f64 * h, h).unwrap();
            assert_eq!(again.get(vr("p_HP"), &[Kind::Real]).unwrap(), *p);
        }
        // A PistonGap state is not a circuit's.
        let gap = crate::instance::Instance::new("gap", None, false);
        assert!(again.restore(&Fmu::snapshot(&gap)).is_err());
        assert!(Saved::from_bytes(&Fmu::snapshot(&gap).to_bytes()).is_ok());
    }
}
