//! One FMU instance, independent of the FMI version: the model binding (variables onto the
//! model's parameters, inputs and outputs through the generated [`vars::slot`] and
//! [`vars::output`]), value checks, FMU states, and stepping, driven through the phases of
//! [`crate::machine`]. The exported C functions (`fmi2.rs`, `fmi3/`) only convert arguments
//! and call in here.

use crate::shell::{self, Core, Fmu, Saved, check_range, info_of};
use crate::vars::{self, Causality, Kind, Slot, Var, VarInfo};
use pistongap::film::profile::SurfaceProfile;
use pistongap::fluid::OilTable;
use pistongap::map::GapMap;
use pistongap::model::{State, StepReport, p_dc_min, swash_angle_max};
use pistongap::params::{BushingSupport, ChamberModel, FluidModel, ModelMode, SettleChamber};
use pistongap::{Inputs, ModelError, Number, Parameters, PistonGapModel};
use serde::{Deserialize, Serialize};

use crate::machine::refuse;
pub use crate::machine::{CallError, CallResult, Category, Phase, Status};
pub use crate::shell::LogSink;

/// All of an instance but its logger: what `fmi2GetFMUstate` saves and
/// `fmi2SetFMUstate` restores, and what `fmi2SerializeFMUstate` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    phase: Phase,
    params: Parameters,
    files: Files,
    inputs: Inputs,
    /// The inputs' derivatives set for the next communication step.
    rates: Inputs,
    model: Option<State>,
    model_stale: bool,
    start_time: f64,
    stop_time: Option<f64>,
    time: f64,
}

/// First bytes of a serialized state: a tag, then the GUID, so that a state is only ever
/// read back by the FMU that wrote it.
const STATE_TAG: &[u8] = b"PistonGap state 1\0";

impl Snapshot {
    pub fn to_bytes(&self) -> Vec<u8> {
        shell::encode(STATE_TAG, vars::GUID, self)
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        shell::decode(STATE_TAG, vars::GUID, bytes)
    }
}

/// Largest files the String parameters may name: a Gmsh mesh, an oil table.
const MESH_FILE_LIMIT: u64 = 256 << 20;
const TABLE_FILE_LIMIT: u64 = 16 << 20;
/// The largest map file read, bytes (a map of 1000 operating points at 1° is about 30 MB).
const MAP_FILE_LIMIT: u64 = 256 << 20;

/// Reads a regular file of at most `limit` bytes as text. Anything else (a folder, a device
/// such as /dev/zero, a FIFO that would block) is refused before it is opened.
fn read_regular_file(path: &str, limit: u64) -> Result<String, String> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err("not a regular file".into());
    }
    if meta.len() > limit {
        return Err(format!(
            "{} bytes, more than the limit of {limit} bytes",
            meta.len()
        ));
    }
    let mut text = String::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(limit + 1).read_to_string(&mut text))
        .map_err(|e| e.to_string())?;
    if text.len() as u64 > limit {
        return Err(format!("more than the limit of {limit} bytes"));
    }
    Ok(text)
}

/// Checks a value for a variable as every setter does: finite, within the variable's range,
/// and the input limits that depend on parameters.
fn check_value(info: &VarInfo, value: f64, params: &Parameters) -> CallResult<()> {
    let shown = Number(value);
    check_range(info, value)?;
    if info.var == Var::swash_angle && value.abs() > swash_angle_max(params) {
        return refuse(format!(
            "swash_angle = {shown} rad exceeds beta_max = {} rad",
            params.beta_max
        ));
    }
    if matches!(info.var, Var::n_circ | Var::n_axial) {
        // The grid's memory, refused here rather than when the instance builds it.
        let mut p = *params;
        if info.var == Var::n_circ {
            p.numerics.n_circ = value as usize;
        } else {
            p.numerics.n_axial = value as usize;
        }
        if let Err(e) = p.check_memory(info.name, value) {
            return refuse(e.to_string());
        }
    }
    if info.var == Var::p_DC && value < p_dc_min(params) {
        return refuse(format!(
            "p_DC = {shown} Pa is below p_cav = {} Pa",
            params.p_cav
        ));
    }
    Ok(())
}

/// Checks every parameter and input of a snapshot as the setters would, then the
/// parameters together as the model does.
fn check_values(params: &Parameters, inputs: &Inputs) -> CallResult<()> {
    let (mut p, mut i) = (*params, *inputs);
    for info in vars::VARIABLES {
        if let Some(slot) = vars::slot(info.var, &mut p, &mut i) {
            let value = slot.value();
            check_value(info, value, params).map_err(|e| match e {
                CallError::Refused(m) | CallError::Failed(m) => {
                    CallError::Refused(format!("the state's {m}"))
                }
            })?;
        }
    }
    params
        .validate()
        .map_err(|e| CallError::Refused(format!("the state's {e}")))?;
    Ok(())
}

/// The String parameters: paths of the bushing's mesh (empty: the held tube), of the oil
/// table (empty: the reference oil's), of the fields' folder (empty: none), of the piston's
/// and the bore's surface profiles (empty: nominal) and of the map mode's map.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct Files {
    bushing_mesh: String,
    oil_table: String,
    fields_folder: String,
    piston_profile: String,
    bore_profile: String,
    #[serde(default)]
    map_file: String,
}

pub struct Instance {
    core: Core,
    params: Parameters,
    files: Files,
    inputs: Inputs,
    /// The inputs' first time derivatives for the next communication step (the importer's
    /// interpolation, `fmi2SetRealInputDerivatives`); that step clears them.
    rates: Inputs,
    model: Option<PistonGapModel>,
    /// Parameters or inputs changed since the model was built in initialisation mode.
    model_stale: bool,
}

impl Instance {
    pub fn new(name: &str, sink: Option<LogSink>, logging_on: bool) -> Self {
        Self {
            core: Core::new(name, sink, logging_on),
            params: Parameters::default(),
            files: Files::default(),
            inputs: Inputs::default(),
            rates: Inputs::HELD,
            model: None,
            model_stale: true,
        }
    }

    /// Builds the model from the parameters and solves the balance at the start, so that
    /// outputs are valid in initialisation mode and right after it.
    fn ensure_model(&mut self) -> CallResult {
        if self.model.is_some() && !self.model_stale {
            return Ok(Status::Ok);
        }
        let mut model = self.build_model(self.params)?;
        let report = model
            .initialize(&self.inputs)
            .map_err(|e| CallError::Refused(e.to_string()))?;
        for note in model.notes() {
            self.log(Category::Warning, Status::Warning, note);
        }
        let mut settled = true;
        if let Some((revolutions, change)) = report.settled {
            let t = &self.params.thermal;
            settled = change < t.settle_tol;
            let chamber = if self.params.chamber.model == ChamberModel::BuildUp {
                String::new()
            } else if t.settle_chamber == SettleChamber::Ports {
                format!(
                    " (the chamber built up through the ports at p_HP = {:.2} bar, p_LP = {:.2} bar)",
                    self.inputs.p_hp / 1e5,
                    self.inputs.p_lp / 1e5
                )
            } else {
                format!(" (p_DC held at {:.2} bar)", self.inputs.p_dc / 1e5)
            };
            let msg = format!(
                "thermal_settle: {revolutions} revolutions at the start inputs{chamber}, last change of a solid temperature {change:.3e} K (tolerance {} K)",
                t.settle_tol
            );
            if settled {
                self.log(Category::Solver, Status::Ok, &msg);
            } else {
                self.log(
                    Category::Warning,
                    Status::Warning,
                    &format!("{msg}: not settled within thermal_settle_revolutions"),
                );
            }
        }
        let status = if model.notes().is_empty() && settled {
            self.step_status(&report)
        } else {
            self.step_status(&report).max(Status::Warning)
        };
        self.model = Some(model);
        self.model_stale = false;
        Ok(status)
    }

    /// A model for `params`, with the bushing's mesh, the oil table and the surface profiles
    /// read from the files the String parameters name (when they are set and used); errors
    /// name the parameter.
    fn build_model(&self, params: Parameters) -> CallResult<PistonGapModel> {
        let named = |name: &str, path: &str, e: String| {
            CallError::Refused(format!("{name} = \"{path}\": {e}"))
        };
        let d = &params.deformation;
        let mut model = if d.enabled && d.bushing_support == BushingSupport::Mesh {
            let path = &self.files.bushing_mesh;
            if path.is_empty() {
                return Err(CallError::Refused(
                    "bushing_support = mesh needs a mesh file: bushing_mesh is empty".into(),
                ));
            }
            let text = read_regular_file(path, MESH_FILE_LIMIT)
                .map_err(|e| named("bushing_mesh", path, e))?;
            PistonGapModel::with_bushing_mesh(params, &text)
                .map_err(|e| named("bushing_mesh", path, e.to_string()))?
        } else {
            PistonGapModel::new(params).map_err(|e| CallError::Refused(e.to_string()))?
        };
        if params.fluid.model == FluidModel::Tabulated && !self.files.oil_table.is_empty() {
            let path = &self.files.oil_table;
            let table = read_regular_file(path, TABLE_FILE_LIMIT)
                .and_then(|text| OilTable::from_csv(&text))
                .map_err(|e| named("oil_table", path, e))?;
            model
                .set_oil_table(table)
                .map_err(|e| CallError::Refused(format!("{e} (oil_table = {path})")))?;
        }
        let profile = |name: &str, path: &str| -> CallResult<Option<SurfaceProfile>> {
            if path.is_empty() {
                return Ok(None);
            }
            read_regular_file(path, TABLE_FILE_LIMIT)
                .and_then(|text| SurfaceProfile::parse(&text))
                .map(Some)
                .map_err(|e| named(name, path, e))
        };
        let piston = profile("piston_profile", &self.files.piston_profile)?;
        let bore = profile("bore_profile", &self.files.bore_profile)?;
        if piston.is_some() || bore.is_some() {
            model.set_profiles(piston, bore);
        }
        if params.model_mode == ModelMode::Map {
            model.set_map(self.read_map()?);
        }
        let fields_folder = &self.files.fields_folder;
        if !fields_folder.is_empty() && params.fields_every > 0.0 {
            let folder = std::path::PathBuf::from(fields_folder);
            std::fs::create_dir_all(&folder)
                .map_err(|e| named("fields_folder", fields_folder, e.to_string()))?;
            model.set_field_output(Some(folder), params.fields_every);
        }
        Ok(model)
    }

    /// The map file of the map mode, read and checked against this instance's parameters.
    fn read_map(&self) -> CallResult<GapMap> {
        let path = &self.files.map_file;
        let refused = |e: String| CallError::Refused(format!("map_file = \"{path}\": {e}"));
        if path.is_empty() {
            return Err(CallError::Refused(
                "model_mode = map needs a map: map_file is empty".into(),
            ));
        }
        let map = read_regular_file(path, MAP_FILE_LIMIT)
            .and_then(|text| GapMap::parse(&text))
            .map_err(refused)?;
        let mut params = self.params;
        let mut inputs = self.inputs;
        for info in vars::VARIABLES.iter().filter(|i| vars::map_checked(i.var)) {
            let own = vars::slot(info.var, &mut params, &mut inputs)
                .expect("a parameter")
                .value();
            let Some(&(_, made)) = map.parameters.iter().find(|(n, _)| n == info.name) else {
                return Err(refused(format!(
                    "the map does not say which {} it was made with: make it again with this FMU",
                    info.name
                )));
            };
            if (made - own).abs() > 1e-12 * made.abs().max(own.abs()) {
                return Err(refused(format!(
                    "the map was made with {} = {made}, this instance has {own}: make the map with this instance's parameters, or set {} = {made}",
                    info.name, info.name
                )));
            }
        }
        Ok(map)
    }

    pub fn exit_initialization_mode(&mut self) -> CallResult {
        let status = self.ensure_model()?;
        self.core.phase = Phase::StepComplete;
        Ok(status)
    }

    /// Ends the simulation; logs the work of the whole run (category `logSolver`).
    pub fn terminate(&mut self) -> CallResult {
        self.core.phase = Phase::Terminated;
        if let Some(model) = &self.model {
            let c = model.counters;
            let per = |n: usize| n as f64 / c.balances.max(1) as f64;
            let mut msg = format!(
                "the run's work: {} internal steps, {} balances ({:.2} Newton iterations, {:.2} pressure solves, {:.1} multigrid work units each; {:.3} Jacobians built), {} unconverged balances",
                c.steps,
                c.balances,
                per(c.newton_iterations),
                per(c.pressure_solves),
                c.work_units / c.balances.max(1) as f64,
                per(c.jacobians),
                c.unconverged_balances
            );
            if c.rejected_steps > 0 {
                msg.push_str(&format!(
                    "; {} adaptive steps taken again (their error above step_reject times step_tol)",
                    c.rejected_steps
                ));
            }
            if c.halved_steps > 0 {
                msg.push_str(&format!(
                    "; {} steps taken again in halves (their pressure-deformation loop unconverged)",
                    c.halved_steps
                ));
            }
            if c.deformation_iterations > 0 {
                msg.push_str(&format!(
                    "; {:.2} pressure-deformation iterations per step, {} unconverged",
                    c.deformation_iterations as f64 / c.steps.max(1) as f64,
                    c.unconverged_deformation
                ));
            }
            if let Some(w) = model.thermal_work() {
                msg.push_str(&format!(
                    "; {} film temperature solves ({:.1} sweeps each, {:.3} s), {} updates of the solids ({:.3} s)",
                    w.film_solves,
                    w.film_sweeps as f64 / w.film_solves.max(1) as f64,
                    w.film_seconds,
                    w.updates,
                    w.update_seconds
                ));
            }
            self.log(Category::Solver, Status::Ok, &msg);
        }
        Ok(Status::Ok)
    }

    pub fn reset(&mut self) -> CallResult {
        self.core.reset();
        (self.params, self.files, self.inputs) = Default::default();
        self.rates = Inputs::HELD;
        (self.model, self.model_stale) = (None, true);
        Ok(Status::Ok)
    }

    /// Logs what the step's report holds as Warnings (each with its worst instant), and
    /// gives the step's status.
    fn step_status(&self, report: &StepReport) -> Status {
        if report.is_clean() {
            return Status::Ok;
        }
        // The instant with the largest `size` of a list of (time, value).
        let worst = |list: &[(f64, f64)], size: fn(f64) -> f64| {
            list.iter().copied().fold((0.0, f64::NAN), |acc, (t, v)| {
                if acc.1.is_nan() || size(v) > size(acc.1) {
                    (t, v)
                } else {
                    acc
                }
            })
        };
        let warn = |msg: String| self.log(Category::Warning, Status::Warning, &msg);
        if !report.unconverged.is_empty() {
            let (t, r) = worst(&report.unconverged, |r| r);
            warn(format!(
                "force balance not converged at {} instants of the step (worst residual {r:.3e} at t = {t:.6e} s, tolerance {}); the step continued with the best velocities found",
                report.unconverged.len(),
                self.params.numerics.newton_tol
            ));
        }
        if !report.penetrating.is_empty() {
            let (t, h) = worst(&report.penetrating, |h| -h);
            warn(format!(
                "the film penetrates the bore in {} of the internal steps (smallest film {:.3} um at t = {t:.6e} s): the correction stress does not keep the surfaces apart",
                report.penetrating.len(),
                h * 1e6
            ));
        }
        if !report.overloaded.is_empty() {
            let (t, r) = worst(&report.overloaded, |r| r);
            warn(format!(
                "the correction force exceeds the external load in {} of the internal steps (F_correction_ratio {r:.3} at t = {t:.6e} s)",
                report.overloaded.len()
            ));
        }
        if !report.unconverged_coupling.is_empty() {
            let (t, c) = worst(&report.unconverged_coupling, |c| c);
            warn(format!(
                "the pressure-deformation loop did not converge at {} instants of the step, also when solved again (last change {:.3e} um at t = {t:.6e} s, tolerance {:.3e} um); the best iterate was used",
                report.unconverged_coupling.len(),
                c * 1e6,
                self.params.deformation.tol * 1e6
            ));
        }
        if !report.outside_table.is_empty() {
            let (t, temp) = report.outside_table[0];
            warn(format!(
                "the film's temperature leaves the oil table's temperatures in {} of the internal steps ({temp:.2} K at t = {t:.6e} s): its properties are held at the table's edge there; extend the table",
                report.outside_table.len()
            ));
        }
        if !report.beyond_fluid_range.is_empty() {
            let (t, p) = worst(&report.beyond_fluid_range, |p| p);
            warn(format!(
                "the film pressure exceeds the fluid model's range of {:.0} MPa in {} of the internal steps (largest {:.0} MPa at t = {t:.6e} s): the oil's properties are held at their values there, and the piezoviscous oil's shear at such pressures overstates friction and loss (a rigid film pressed into the bore; switch deformation on)",
                pistongap::fluid::P_MAX_CORRELATION / 1e6,
                report.beyond_fluid_range.len(),
                p / 1e6
            ));
        }
        if !report.unconverged_heat.is_empty() {
            let (t, c) = worst(&report.unconverged_heat, |c| c);
            warn(format!(
                "the film's temperature did not converge in {} of the internal steps (last change {c:.3e} K at t = {t:.6e} s, film_energy_tol {} K, film_energy_max_sweeps {}); the last sweep was used",
                report.unconverged_heat.len(),
                self.params.thermal.film_tol,
                self.params.thermal.film_max_sweeps
            ));
        }
        Status::Warning
    }

    pub fn do_step(&mut self, current: f64, h: f64) -> CallResult {
        self.core.check_step(current, h)?;
        #[cfg(feature = "fault-injection")]
        if self.core.name.starts_with("panic-in-do-step") {
            panic!("injected panic in the core");
        }
        let model = self
            .model
            .as_mut()
            .expect("model exists after initialisation");
        let before = model.counters;
        let report = match model.do_step_ramped(h, &self.inputs, &self.rates) {
            Ok(r) => r,
            Err(ModelError::Param(e)) => return refuse(e.to_string()),
            Err(e) => {
                return Err(CallError::Failed(format!(
                    "step from t = {current} s failed: {e}"
                )));
            }
        };
        let c = model.counters;
        self.core.time = current + h;
        self.rates = Inputs::HELD;
        self.log(
            Category::Solver,
            Status::Ok,
            &format!(
                "t = {:.6e} s: {} internal steps, {} balances, {} Newton iterations, {} pressure solves",
                self.core.time,
                report.internal_steps,
                c.balances - before.balances,
                c.newton_iterations - before.newton_iterations,
                c.pressure_solves - before.pressure_solves
            ),
        );
        Ok(self.step_status(&report))
    }

    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            phase: self.core.phase,
            params: self.params,
            files: self.files.clone(),
            inputs: self.inputs,
            rates: self.rates,
            model: self.model.as_ref().map(|m| m.state().clone()),
            model_stale: self.model_stale,
            start_time: self.core.start_time,
            stop_time: self.core.stop_time,
            time: self.core.time,
        }
    }

    /// Makes this instance what the snapshot saved (any instance of this FMU). Every value
    /// is checked as `set` and initialisation check it; a refused snapshot changes nothing.
    pub fn restore(&mut self, s: &Snapshot) -> CallResult {
        if s.phase == Phase::Error {
            return refuse("a state saved in the error phase cannot be restored");
        }
        check_values(&s.params, &s.inputs)?;
        for (name, t) in [("start time", s.start_time), ("time", s.time)] {
            if !t.is_finite() {
                return refuse(format!("the state's {name} {t} is not finite"));
            }
        }
        let old_files = std::mem::replace(&mut self.files, s.files.clone());
        let model = match self.restored_model(s, &old_files) {
            Ok(model) => model,
            Err(e) => {
                self.files = old_files;
                return Err(e);
            }
        };
        self.model = model;
        self.core.phase = s.phase;
        self.params = s.params;
        self.inputs = s.inputs;
        self.rates = s.rates;
        self.model_stale = s.model_stale;
        self.core.start_time = s.start_time;
        self.core.stop_time = s.stop_time;
        self.core.time = s.time;
        Ok(Status::Ok)
    }

    /// The model a snapshot needs, its state checked before anything is replaced: the
    /// current one if parameters and files are the same (the snapshot's files are already
    /// in place; `old_files` are the instance's before), else one built anew.
    fn restored_model(
        &mut self,
        s: &Snapshot,
        old_files: &Files,
    ) -> CallResult<Option<PistonGapModel>> {
        let Some(state) = &s.model else {
            return Ok(None);
        };
        let refused = |e: ModelError| CallError::Refused(e.to_string());
        let same_files = *old_files == self.files;
        let mut model = match &self.model {
            Some(m) if *m.params() == s.params && same_files => {
                m.check_state(state).map_err(refused)?;
                self.model.take().expect("checked above")
            }
            _ => self.build_model(s.params)?,
        };
        model.set_state(state.clone()).map_err(refused)?;
        Ok(Some(model))
    }

    fn info(vr: u32, kinds: &[Kind]) -> CallResult<&'static VarInfo> {
        info_of(vars::lookup, vr, kinds)
    }

    /// Reads a variable of any kind as `f64` (Integer, Boolean and Enumeration exactly).
    pub fn get(&mut self, vr: u32, kinds: &[Kind]) -> CallResult<f64> {
        let info = Self::info(vr, kinds)?;
        if info.var == Var::time {
            return Ok(self.core.time);
        }
        if info.causality == Causality::Output {
            if self.core.phase == Phase::InitializationMode {
                self.ensure_model()?;
            }
            let Some(model) = &self.model else {
                return refuse(format!("{} is not computed yet", info.name));
            };
            return Ok(vars::output(info.var, model.outputs()).expect("an output"));
        }
        Ok(self.slot(info.var).map_err(CallError::Refused)?.value())
    }

    /// Reads String variables; the texts stay valid until the next String getter.
    pub fn get_strings(&mut self, vrs: &[u32]) -> CallResult<Vec<*const std::ffi::c_char>> {
        let mut texts = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            let info = Self::info(vr, &[Kind::String])?;
            texts.push(match info.var {
                Var::bushing_mesh => self.files.bushing_mesh.clone(),
                Var::oil_table => self.files.oil_table.clone(),
                Var::fields_folder => self.files.fields_folder.clone(),
                Var::piston_profile => self.files.piston_profile.clone(),
                Var::bore_profile => self.files.bore_profile.clone(),
                Var::map_file => self.files.map_file.clone(),
                other => unreachable!("{other:?} is not a String"),
            });
        }
        Ok(self.core.hand_out(texts))
    }

    /// Writes a String variable after checking phase and causality.
    pub fn set_string(&mut self, vr: u32, text: &str) -> CallResult {
        let info = Self::info(vr, &[Kind::String])?;
        self.core.check_settable(info)?;
        match info.var {
            Var::bushing_mesh => {
                self.files.bushing_mesh = text.to_string();
                let support = &mut self.params.deformation.bushing_support;
                if !text.is_empty() {
                    *support = BushingSupport::Mesh;
                } else if *support == BushingSupport::Mesh {
                    *support = BushingSupport::HeldTube;
                }
            }
            Var::oil_table => self.files.oil_table = text.to_string(),
            Var::fields_folder => self.files.fields_folder = text.to_string(),
            Var::piston_profile => self.files.piston_profile = text.to_string(),
            Var::bore_profile => self.files.bore_profile = text.to_string(),
            Var::map_file => self.files.map_file = text.to_string(),
            other => unreachable!("{other:?} is not a String"),
        }
        self.model_stale = true;
        Ok(Status::Ok)
    }

    /// Writes a variable after checking phase, causality, finiteness and range.
    pub fn set(&mut self, vr: u32, kinds: &[Kind], value: f64) -> CallResult {
        let info = Self::info(vr, kinds)?;
        self.core.check_settable(info)?;
        check_value(info, value, &self.params)?;
        let old = self.slot(info.var).map_err(CallError::Refused)?.value();
        let var = info.var;
        if !self.slot(var).map_err(CallError::Refused)?.assign(value) {
            return refuse(format!("{var:?} = {value} is the value of no item"));
        }
        if self.core.phase == Phase::StepComplete && info.causality == Causality::Parameter {
            // A tunable parameter during the run: the model validates and takes it.
            let params = self.params;
            let model = self
                .model
                .as_mut()
                .expect("model exists after initialisation");
            if let Err(e) = model.params_mut_tunable(|p| *p = params) {
                self.slot(info.var).map_err(CallError::Refused)?.assign(old);
                return refuse(e.to_string());
            }
        } else if info.causality == Causality::Parameter || self.core.phase != Phase::StepComplete {
            self.model_stale = true;
        }
        Ok(Status::Ok)
    }

    /// An input's time derivative of `order` over the next communication step, from its
    /// start: first derivatives move the input linearly through the step (each internal step
    /// sees it at its own end); higher ones are ignored with a Warning. The step clears them.
    pub fn set_input_derivative(&mut self, vr: u32, order: i32, value: f64) -> CallResult {
        let info = Self::info(vr, &[Kind::Real])?;
        if info.causality != Causality::Input {
            return refuse(format!(
                "{} is not an input: only inputs take derivatives",
                info.name
            ));
        }
        self.core.check_settable(info)?;
        if !value.is_finite() {
            return refuse(format!(
                "the derivative of order {order} of {} = {value} is not finite",
                info.name
            ));
        }
        match order {
            1 => {}
            o if o > 1 => {
                self.log(
                    Category::Warning,
                    Status::Warning,
                    &format!(
                        "the derivative of order {o} of {} is ignored: the inputs move linearly over a communication step (first derivatives)",
                        info.name
                    ),
                );
                return Ok(Status::Warning);
            }
            o => {
                return refuse(format!(
                    "order = {o} for {}: input derivatives have order 1 or higher",
                    info.name
                ));
            }
        }
        let mut params = self.params;
        vars::slot(info.var, &mut params, &mut self.rates)
            .ok_or_else(|| CallError::Refused(format!("{} is not an input", info.name)))?
            .assign(value);
        Ok(Status::Ok)
    }

    /// The storage of a parameter or input (generated from `variables.toml`).
    fn slot(&mut self, var: Var) -> Result<Slot<'_>, String> {
        vars::slot(var, &mut self.params, &mut self.inputs)
            .ok_or_else(|| format!("{var:?} is an output or the time"))
    }
}

impl Fmu for Instance {
    fn core(&self) -> &Core {
        &self.core
    }
    fn core_mut(&mut self) -> &mut Core {
        &mut self.core
    }
    fn exit_initialization_mode(&mut self) -> CallResult {
        Instance::exit_initialization_mode(self)
    }
    fn terminate(&mut self) -> CallResult {
        Instance::terminate(self)
    }
    fn reset(&mut self) -> CallResult {
        Instance::reset(self)
    }
    fn do_step(&mut self, current: f64, h: f64) -> CallResult {
        Instance::do_step(self, current, h)
    }
    fn get(&mut self, vr: u32, kinds: &[Kind]) -> CallResult<f64> {
        Instance::get(self, vr, kinds)
    }
    fn set(&mut self, vr: u32, kinds: &[Kind], value: f64) -> CallResult {
        Instance::set(self, vr, kinds, value)
    }
    fn set_input_derivative(&mut self, vr: u32, order: i32, value: f64) -> CallResult {
        Instance::set_input_derivative(self, vr, order, value)
    }
    fn get_strings(&mut self, vrs: &[u32]) -> CallResult<Vec<*const std::ffi::c_char>> {
        Instance::get_strings(self, vrs)
    }
    fn set_string(&mut self, vr: u32, text: &str) -> CallResult {
        Instance::set_string(self, vr, text)
    }
    fn snapshot(&self) -> Saved {
        Saved::Gap(Box::new(Instance::snapshot(self)))
    }
    fn restore(&mut self, s: &Saved) -> CallResult {
        match s {
            Saved::Gap(s) => Instance::restore(self, s),
            Saved::Circuit(_) => {
                refuse("the FMU state is a PistonGapCircuit state, not a PistonGap one")
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An instance at 24 × 12 cells after one step, and its snapshot.
    fn stepped() -> (Instance, Snapshot) {
        let mut fmu = Instance::new("test", None, false);
        fmu.set(lookup_name("n_circ"), &[Kind::Integer], 24.0)
            .unwrap();
        fmu.set(lookup_name("n_axial"), &[Kind::Integer], 12.0)
            .unwrap();
        fmu.setup_experiment(0.0, None).unwrap();
        fmu.enter_initialization_mode().unwrap();
        fmu.exit_initialization_mode().unwrap();
        fmu.do_step(0.0, 1e-4).unwrap();
        let snapshot = fmu.snapshot();
        (fmu, snapshot)
    }

    fn lookup_name(name: &str) -> u32 {
        vars::VARIABLES.iter().find(|v| v.name == name).unwrap().vr
    }

    /// A map of 2 speeds × 1 pressure × 1 swash angle × 4 angles, made with the parameters of
    /// `fmu` (all but `skip`), friction 10 N at 1000 rpm and 20 N at 2000 rpm.
    fn write_map(fmu: &mut Instance, skip: &str, path: &std::path::Path) {
        let mut text = format!("{}\n", pistongap::map::MAP_HEADER);
        for info in vars::VARIABLES
            .iter()
            .filter(|i| i.causality == Causality::Parameter)
        {
            let Ok(slot) = fmu.slot(info.var) else {
                continue;
            };
            if info.name != skip {
                text += &format!("# parameter {} = {:?}\n", info.name, slot.value());
            }
        }
        text += &pistongap::map::MAP_COLUMNS.join(",");
        for (rpm, f) in [(1000.0, 10.0), (2000.0, 20.0)] {
            for angle in [90, 180, 270, 360] {
                text += &format!("\n{rpm},320,14,{angle},{f},-0.1,1e-6,50,40");
            }
        }
        std::fs::write(path, text).unwrap();
    }

    /// Map mode: a map made with the instance's parameters gives its values; a map made with
    /// another parameter value, or silent about one, or no map at all, is refused by name.
    #[test]
    fn the_map_mode_uses_a_matching_map_and_refuses_others() {
        let dir = std::env::temp_dir().join(format!("pistongap-map-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("gap_map.csv");
        let init = |fmu: &mut Instance| -> CallResult {
            fmu.set(lookup_name("model_mode"), &[Kind::Enumeration], 2.0)?;
            fmu.set(
                lookup_name("shaft_speed"),
                &[Kind::Real],
                1500.0 * std::f64::consts::PI / 30.0,
            )?;
            fmu.setup_experiment(0.0, None)?;
            fmu.enter_initialization_mode()?;
            fmu.exit_initialization_mode()
        };
        let message = |r: CallResult| match r {
            Err(CallError::Refused(m)) => m,
            other => panic!("not refused: {other:?}"),
        };
        let mut fmu = Instance::new("map", None, false);
        assert!(message(init(&mut fmu)).contains("map_file is empty"));

        let mut fmu = Instance::new("map", None, false);
        write_map(&mut fmu, "", &path);
        fmu.set_string(lookup_name("map_file"), path.to_str().unwrap())
            .unwrap();
        init(&mut fmu).unwrap();
        // Half way between 10 N and 20 N at 0° (= 360°).
        let f = fmu.get(lookup_name("F_friction"), &[Kind::Real]).unwrap();
        assert!((f - 15.0).abs() < 1e-12, "{f}");
        let loss = fmu.get(lookup_name("P_loss_vol"), &[Kind::Real]).unwrap();
        assert!((loss - 10.0).abs() < 1e-12, "{loss}");

        let mut fmu = Instance::new("map", None, false);
        write_map(&mut fmu, "", &path);
        fmu.set(lookup_name("d_K"), &[Kind::Real], 19.0e-3).unwrap();
        fmu.set_string(lookup_name("map_file"), path.to_str().unwrap())
            .unwrap();
        let m = message(init(&mut fmu));
        assert!(m.contains("d_K") && m.contains("made with"), "{m}");

        let mut fmu = Instance::new("map", None, false);
        write_map(&mut fmu, "l_F", &path);
        fmu.set_string(lookup_name("map_file"), path.to_str().unwrap())
            .unwrap();
        let m = message(init(&mut fmu));
        assert!(m.contains("which l_F"), "{m}");
        std::fs::remove_dir_all(&dir).ok();
    }

    fn refused(fmu: &mut Instance, s: &Snapshot) -> String {
        match fmu.restore(s) {
            Err(CallError::Refused(m)) => m,
            other => panic!("restored: {other:?}"),
        }
    }

    #[test]
    fn a_restored_state_is_checked_as_the_setters_check() {
        let (mut fmu, good) = stepped();
        let mut s = good.clone();
        s.params.geometry.m_k = 1000.0;
        assert!(refused(&mut fmu, &s).contains("m_K = 1000 is outside"));
        let mut s = good.clone();
        s.params.materials.e_k = 1e14;
        assert!(refused(&mut fmu, &s).contains("E_K = 100000000000000 is outside"));
        let mut s = good.clone();
        s.params.numerics.time_step_max = 1e-300;
        assert!(refused(&mut fmu, &s).contains("time_step_max"));
        let mut s = good.clone();
        s.inputs.p_dc = f64::NAN;
        assert!(refused(&mut fmu, &s).contains("p_DC = NaN is not a finite number"));
        let mut s = good.clone();
        s.model.as_mut().unwrap().pressure[0] = f64::NAN;
        assert!(refused(&mut fmu, &s).contains("non-finite"));
        let mut s = good.clone();
        s.files.bushing_mesh = "/somewhere".into();
        s.params.numerics.n_circ = 0;
        refused(&mut fmu, &s);
        // A refused snapshot changed nothing: the instance goes on, and the good one restores.
        assert!(fmu.files.bushing_mesh.is_empty());
        fmu.do_step(1e-4, 1e-4).unwrap();
        fmu.restore(&good).unwrap();
        assert_eq!(fmu.snapshot(), good);
    }

    #[test]
    fn surface_profiles_are_read_at_initialisation_and_bad_ones_refused_naming_file_and_line() {
        let folder = std::env::temp_dir().join(format!("pistongap-profile-{}", std::process::id()));
        std::fs::create_dir_all(&folder).unwrap();
        let write = |name: &str, text: &str| {
            let path = folder.join(name);
            std::fs::write(&path, text).unwrap();
            path.to_string_lossy().into_owned()
        };
        let init = |vr_name: &str, path: &str| {
            let mut fmu = Instance::new("profile", None, false);
            fmu.set(lookup_name("n_circ"), &[Kind::Integer], 24.0)
                .unwrap();
            fmu.set(lookup_name("n_axial"), &[Kind::Integer], 12.0)
                .unwrap();
            fmu.set_string(lookup_name(vr_name), path).unwrap();
            fmu.setup_experiment(0.0, None).unwrap();
            fmu.enter_initialization_mode().unwrap();
            fmu.exit_initialization_mode().map(|_| fmu)
        };
        let good = write(
            "worn.csv",
            "z_m,deviation_m\n0,3e-6\n0.01,0\n0.03,0\n0.0341,3e-6\n",
        );
        let mut fmu = init("bore_profile", &good).unwrap();
        fmu.do_step(0.0, 1e-4).unwrap();
        for (name, text, says) in [
            (
                "nan.csv",
                "z_m,deviation_m\n0,0\n0.01,nan\n",
                "line 3: deviation_m",
            ),
            (
                "short.csv",
                "z_m,angle_deg,deviation_m\n0,0\n",
                "line 2: 2 values",
            ),
            (
                "unsorted.csv",
                "z_m,deviation_m\n0.01,0\n0,0\n",
                "line 3: z_m = 0 does not increase",
            ),
        ] {
            let path = write(name, text);
            let Err(CallError::Refused(m)) = init("piston_profile", &path) else {
                panic!("{name} accepted");
            };
            assert!(
                m.contains("piston_profile") && m.contains(&path) && m.contains(says),
                "{m}"
            );
        }
        let dir = folder.to_string_lossy().into_owned();
        let Err(CallError::Refused(m)) = init("bore_profile", &dir) else {
            panic!("a folder accepted");
        };
        assert!(m.contains("not a regular file"), "{m}");
        std::fs::remove_dir_all(&folder).ok();
    }

    /// The log an instance wrote: (status, category) of each message.
    type Log = std::sync::Arc<std::sync::Mutex<Vec<(Status, String)>>>;

    /// An instance whose log lands in a shared list.
    fn logged() -> (Instance, Log) {
        let log = Log::default();
        let sink_log = log.clone();
        let sink: LogSink = std::sync::Arc::new(move |status, category, _msg| {
            sink_log
                .lock()
                .unwrap()
                .push((status, category.to_string()));
        });
        (Instance::new("log", Some(sink), true), log)
    }

    #[test]
    fn logging_follows_the_categories_and_errors_always_pass() {
        let (mut fmu, log) = logged();
        fmu.set_debug_logging(true, &["logStatusError".into()])
            .unwrap();
        fmu.log(Category::Warning, Status::Warning, "a warning");
        fmu.log(Category::Calls, Status::Ok, "a call");
        fmu.log(Category::Error, Status::Error, "an error");
        assert_eq!(
            *log.lock().unwrap(),
            [(Status::Error, "logStatusError".to_string())]
        );
        fmu.set_debug_logging(false, &[]).unwrap();
        fmu.log(Category::Warning, Status::Warning, "a warning");
        fmu.log(Category::Error, Status::Error, "an error");
        assert_eq!(log.lock().unwrap().len(), 2);
        assert!(fmu.set_debug_logging(true, &["logNothing".into()]).is_err());
    }

    #[test]
    fn refusals_show_numbers_short() {
        let mut fmu = Instance::new("n", None, false);
        let err = fmu
            .set(lookup_name("h_min"), &[Kind::Real], -1e-300)
            .unwrap_err();
        let CallError::Refused(m) = err else { panic!() };
        assert!(m.starts_with("h_min = -1e-300 is outside"), "{m}");
        assert!(m.len() < 100, "{m}");
    }
}
