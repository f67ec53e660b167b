//! One piston in its bore over time: the model the FMU wraps.
//!
//! Time stepping (physics.md §10, thesis §2.1.4). The balance at the current state gives the
//! axis velocities; the axis moves by them over an internal step; then the balance is solved
//! at the new state, which gives the outputs there and the velocities of the next step. Two
//! settings (`time_stepping`):
//! - **fixed** (the thesis'): steps of a fixed shaft angle (`angle_step / omega`,
//!   `angle_step_dead_centre / omega` within `dead_centre_zone` of ODC and IDC, at most
//!   `time_step_max`), explicit Euler for the axis, backward Euler for the film's storage;
//! - **adaptive**: the axis moves by the second-order Adams–Bashforth formula over the last
//!   two balances, the storage term takes the second-order backward difference (BDF2), and
//!   each step is chosen from the last one's error estimate ([`PistonGapModel::control_step`]).
//!
//! `axis_scheme` sets the axis' scheme apart from the steps: Adams–Bashforth with fixed steps
//! is nearer the limit of fine steps than Euler in a rigid revolution (uniform 0.5° steps
//! as near as Euler's 0.25° / 0.1°), but with half Euler's region of stability it makes the
//! revolutions of a thin film less repeatable, which the heat model's settling needs
//! (docs/decisions.md).
//!
//! The last step of a communication step is shortened to land on the communication point
//! (adaptive: two equal steps where one and a bit would remain); at standstill the step is
//! `time_step_max` and grows once the axis settles. Inputs are held constant over a
//! communication step, or move along the importer's derivatives (each internal step at the
//! inputs of its end); when they change, the balance at the end of the last internal step is
//! solved again with the new inputs (as if they had held over that step, so the film keeps
//! the memory its compressibility gives it) before the first internal step.

use crate::Vec4;
use crate::error::{ModelError, ParamError};
use crate::fields::{FieldSeries, GapFields};
use crate::film::assembly::translational_squeeze;
use crate::film::multigrid::Stop;
use crate::film::profile::SurfaceProfile;
use crate::film::reynolds::{
    CellProperties, FlowConditions, PressureSolver, ReynoldsSolver, Transient,
};
use crate::film::thickness::rigid_thickness;
use crate::film::{Film, PistonAxis};
use crate::fluid::Fluid;
use crate::grid::GapGrid;
use crate::hd::analysis::{analyse, surface_speed};
use crate::hd::halfspace::HalfSpace;
use crate::hd::integrated::{
    Layout, LeafElasticity, LeafMemory, LeafPressure, RefinedSummary, Refinement,
};
use crate::map::{GapMap, MapOutputs};
use crate::motion::balance::{
    self, Balance, BalanceContact, BalanceProblem, NewtonSettings, PressureResponse,
};
use crate::motion::chamber::{Chamber, ChamberFlow, ChamberModel, ChamberState, Ports};
use crate::motion::contact::{AxisStep, ContactLaw};
use crate::motion::kinematics::{GapExtent, gap_length_range, piston_motion};
use crate::motion::loads::{LoadCase, external_loads};
use crate::numerics::anderson::Anderson;
use crate::params::in_range;
use crate::params::{AUTO_MULTIGRID_CELLS, AUTO_MULTIGRID_SIDE, PressureSolverKind, PressureStop};
use crate::params::{
    AxisScheme, BushingSupport, CorrectionMethod, HdModel, ModelMode, NeighbourPressure,
    Parameters, SettleChamber, TimeStepping,
};
use crate::sensors::{self, AtHole, FilmAtHoles, SENSORS};
use crate::solids::block_mesh::BORES;
use crate::solids::coupling::{CouplingSettings, JumpResponse, Placement, Solids};
use crate::thermal::bodies::OnBody;
use crate::thermal::{Placing, Thermal, ThermalState};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};
use std::path::PathBuf;

/// The inputs of the contract (fmi.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// Shaft speed, rad/s, >= 0.
    pub shaft_speed: f64,
    /// Displacement-chamber pressure (absolute), Pa.
    pub p_dc: f64,
    /// Swash-plate angle, rad.
    pub swash_angle: f64,
    /// Pressures (absolute) of the leading and the trailing neighbouring chamber, Pa: used
    /// with `NeighbourPressure::Inputs` only.
    #[serde(default = "atmosphere")]
    pub p_dc_lead: f64,
    #[serde(default = "atmosphere")]
    pub p_dc_trail: f64,
    /// Temperatures of the oil in the chamber and in the case, K: used with the thermal model
    /// (`film_energy` on) only.
    #[serde(default = "chamber_oil")]
    pub t_dc: f64,
    #[serde(default = "case_oil")]
    pub t_case: f64,
    /// The high pressure of the operating point (absolute), Pa: used by the map mode only
    /// (`model_mode = map`), which looks the operating point up by it.
    #[serde(default = "high_pressure")]
    pub p_hp: f64,
    /// The low pressure (the valve plate's low-pressure port), absolute, Pa: used with
    /// `chamber = build_up` only (as `p_hp` is).
    #[serde(default = "atmosphere")]
    pub p_lp: f64,
}

fn atmosphere() -> f64 {
    1e5
}
fn high_pressure() -> f64 {
    320e5
}
fn chamber_oil() -> f64 {
    318.15
}
fn case_oil() -> f64 {
    333.15
}

/// Oil temperatures accepted as inputs, K.
pub const OIL_TEMPERATURES: (f64, f64) = (200.0, 500.0);

impl Default for Inputs {
    fn default() -> Self {
        Self {
            shaft_speed: 2500.0 * PI / 30.0,
            p_dc: 1e5,
            swash_angle: 14f64.to_radians(),
            p_dc_lead: 1e5,
            p_dc_trail: 1e5,
            t_dc: chamber_oil(),
            t_case: case_oil(),
            p_hp: high_pressure(),
            p_lp: atmosphere(),
        }
    }
}

impl Inputs {
    /// All inputs zero: as rates ([`PistonGapModel::do_step_ramped`]), inputs held.
    pub const HELD: Inputs = Inputs::from_array([0.0; 9]);

    /// These inputs `t` seconds on along `rates` (each input's time derivative, in its unit
    /// per second).
    pub fn ramped(&self, rates: &Inputs, t: f64) -> Inputs {
        let (x, r) = (self.to_array(), rates.to_array());
        Inputs::from_array(std::array::from_fn(|k| {
            if r[k] == 0.0 { x[k] } else { x[k] + r[k] * t }
        }))
    }

    /// Whether `other` differs from these inputs by more than round-off (a relative
    /// [`INPUT_SLACK`]): an importer's interpolation lands a ramp's end within some ulps of
    /// the next step's value, which is then no new input to solve the balance again for.
    fn differs(&self, other: &Inputs) -> bool {
        let near = |x: f64, y: f64| (x - y).abs() <= INPUT_SLACK * x.abs().max(y.abs());
        (self.to_array().iter().zip(other.to_array())).any(|(&x, y)| !near(x, y))
    }

    /// The inputs in their declaration order.
    fn to_array(self) -> [f64; 9] {
        [
            self.shaft_speed,
            self.p_dc,
            self.swash_angle,
            self.p_dc_lead,
            self.p_dc_trail,
            self.t_dc,
            self.t_case,
            self.p_hp,
            self.p_lp,
        ]
    }

    const fn from_array(
        [
            shaft_speed,
            p_dc,
            swash_angle,
            p_dc_lead,
            p_dc_trail,
            t_dc,
            t_case,
            p_hp,
            p_lp,
        ]: [f64; 9],
    ) -> Self {
        Self {
            shaft_speed,
            p_dc,
            swash_angle,
            p_dc_lead,
            p_dc_trail,
            t_dc,
            t_case,
            p_hp,
            p_lp,
        }
    }

    /// The reference operating point of reference-pump.md at shaft angle `phi` (rad): 2500 rpm,
    /// 14°, the ideal valve plate between 1 and 320 bar with 20° transitions.
    pub fn reference_pump(phi: f64) -> Self {
        Self {
            shaft_speed: 2500.0 * PI / 30.0,
            p_dc: crate::motion::kinematics::ideal_valve_plate(phi, 1e5, 320e5, 20f64.to_radians()),
            swash_angle: 14f64.to_radians(),
            ..Self::default()
        }
    }
}

/// Largest chamber pressure accepted, Pa (the fluid models' range).
pub const P_DC_MAX: f64 = 1e9;
/// Largest shaft speed accepted, rad/s (20 000 rpm).
pub const SHAFT_SPEED_MAX: f64 = 20_000.0 * PI / 30.0;

impl Inputs {
    /// Refuses NaN, infinities and values outside the contract, naming the variable.
    pub fn validate(&self, params: &Parameters) -> Result<(), ParamError> {
        in_range("shaft_speed", self.shaft_speed, 0.0, SHAFT_SPEED_MAX)?;
        in_range("p_DC", self.p_dc, p_dc_min(params), P_DC_MAX)?;
        let beta = swash_angle_max(params);
        in_range("swash_angle", self.swash_angle, -beta, beta)?;
        in_range("p_DC_lead", self.p_dc_lead, 0.0, P_DC_MAX)?;
        in_range("p_DC_trail", self.p_dc_trail, 0.0, P_DC_MAX)?;
        let (lo, hi) = OIL_TEMPERATURES;
        in_range("T_DC", self.t_dc, lo, hi)?;
        in_range("T_case", self.t_case, lo, hi)?;
        in_range("p_HP", self.p_hp, 0.0, P_DC_MAX)?;
        in_range("p_LP", self.p_lp, 0.0, P_DC_MAX)?;
        Ok(())
    }
}

/// Communication steps shorter than this fraction of the internal step are absorbed: the time
/// advances without a solve.
pub const ROUND_OFF_STEP: f64 = 1e-9;

/// The last internal step of a communication step is stretched by up to this fraction
/// to land on the communication point rather than leave a sliver: an importer's clock (whole
/// nanoseconds, say) makes steps a hair longer than a multiple of the internal step, and a
/// sliver of a nanosecond would weigh the film's storage and squeeze terms by its inverse.
const STRETCH_LAST: f64 = 0.01;

/// The most times in a row an adaptive step is taken again (each time shorter by at least
/// the estimate's factor, so that it reaches `angle_step_min` within a few).
const MAX_REJECTIONS: usize = 8;

/// Relative slack of the input limits that depend on parameters: an importer that
/// interpolates a constant signal as `(1 - w) a + w a` may land an ulp beyond `a`.
const INPUT_SLACK: f64 = 1e-12;

/// The largest `|swash_angle|` accepted: `beta_max`, up to round-off.
pub fn swash_angle_max(params: &Parameters) -> f64 {
    params.beta_max * (1.0 + INPUT_SLACK)
}

/// The smallest `p_DC` accepted: `p_cav`, up to round-off.
pub fn p_dc_min(params: &Parameters) -> f64 {
    params.p_cav * (1.0 - INPUT_SLACK)
}

/// Everything the FMU reports (fmi.md), SI units.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Outputs {
    pub f_friction: f64,
    pub m_friction: f64,
    pub q_leak: f64,
    pub q_leak_dc: f64,
    pub p_loss: f64,
    pub p_loss_mech: f64,
    pub p_loss_vol: f64,
    pub q_leak_mean: f64,
    pub p_loss_mean: f64,
    pub f_friction_mean: f64,
    pub v_leak: f64,
    pub e_loss: f64,
    /// Smallest film the balance stood on (deformed, with deformation), m.
    pub h_min_film: f64,
    pub p_max_film: f64,
    pub e_dc_x: f64,
    pub e_dc_y: f64,
    pub e_case_x: f64,
    pub e_case_y: f64,
    pub f_correction_ratio: f64,
    pub shaft_angle: f64,
    pub l_gap: f64,
    pub f_side: f64,
    pub balance_residual: f64,
    /// Largest radial bore deformation, m (0 without deformation).
    #[serde(default)]
    pub deformation_max: f64,
    /// Internal steps of the last communication step whose film penetrates the bore (smallest
    /// film below 0), whose correction force exceeds the external load, and whose
    /// pressure–deformation loop stopped unconverged: states that contradict physics or are
    /// not solved, reported rather than hidden.
    #[serde(default)]
    pub penetrating_steps: f64,
    #[serde(default)]
    pub overloaded_steps: f64,
    #[serde(default)]
    pub unconverged_coupling_steps: f64,
    /// Smallest film of the rigid surfaces at the piston's position, m.
    #[serde(default)]
    pub h_min_rigid: f64,
    /// Internal steps of the last communication step whose force balance stopped above its
    /// tolerance.
    #[serde(default)]
    pub unconverged_balance_steps: f64,
    /// The correction force `|F_c|` (4-vector norm at the gap ends), N.
    #[serde(default)]
    pub f_correction: f64,
    /// Heat (with `film_energy` on; else 0): the leakage's mixed-cup temperature, the film's
    /// largest and mean temperature, the largest temperatures of piston and bushing (K); the
    /// heat into the piston and into the bore and the film's dissipation (W); the largest
    /// change of a solid temperature at the last update of the bodies (K).
    #[serde(default)]
    pub t_leak: f64,
    #[serde(default)]
    pub t_film_max: f64,
    #[serde(default)]
    pub t_film_mean: f64,
    #[serde(default)]
    pub t_piston_max: f64,
    #[serde(default)]
    pub t_bore_max: f64,
    #[serde(default)]
    pub q_heat_piston: f64,
    #[serde(default)]
    pub q_heat_bore: f64,
    #[serde(default)]
    pub p_dissipation: f64,
    #[serde(default)]
    pub thermal_change: f64,
    /// The pressure sensors behind their capillary holes ([`crate::sensors`]) and the film
    /// pressure at their holes, Pa.
    #[serde(default)]
    pub p_sensor: [f64; SENSORS],
    #[serde(default)]
    pub p_film_sensor: [f64; SENSORS],
    /// The chamber ([`crate::motion::chamber`]): its pressure (the input `p_DC`, or built
    /// up), Pa; the flows out of it into the high- and the low-pressure port, m³/s (0 with
    /// the input), at the end of the step and averaged over it; its volume, m³; the power the
    /// piston gives its oil `p (-dV/dt)`, W, at the end and averaged.
    #[serde(default)]
    pub p_chamber: f64,
    #[serde(default)]
    pub q_hp: f64,
    #[serde(default)]
    pub q_lp: f64,
    #[serde(default)]
    pub q_hp_mean: f64,
    #[serde(default)]
    pub q_lp_mean: f64,
    #[serde(default)]
    pub v_chamber: f64,
    #[serde(default)]
    pub p_displacement: f64,
    #[serde(default)]
    pub p_displacement_mean: f64,
    /// The HD patch analysis at the end of the step (`hd_model = analysis`; else 0): its
    /// patches, their refined cells, the share of their load the refined films carry
    /// (`sum carried / sum required`; 1 without patches), and the patches whose refined film
    /// did not settle (not counted as carried).
    #[serde(default)]
    pub hd_patches: f64,
    #[serde(default)]
    pub hd_refined_cells: f64,
    #[serde(default)]
    pub hd_support: f64,
    #[serde(default)]
    pub hd_unsettled: f64,
}

/// The state that evolves (what a saved FMU state must hold).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    pub time: f64,
    /// Shaft angle, rad (unwrapped).
    pub phi: f64,
    pub axis: PistonAxis,
    /// Axis velocities at the gap ends from the balance at the current state, m/s.
    pub e_dot: [f64; 4],
    /// Film pressure of the last balance, Pa (warm start and lagged properties).
    pub pressure: Vec<f64>,
    /// Cavitated cells of the last pressure solve (the warm start of the next one; part of
    /// the state so that a restored state continues bit for bit).
    pub cavitated: Vec<bool>,
    /// Inputs the current balance was solved with.
    pub inputs: Inputs,
    pub v_leak: f64,
    pub e_loss: f64,
    pub outputs: Outputs,
    /// A tunable parameter changed: the balance is solved again before the next step.
    pub needs_balance: bool,
    /// Radial bore deformation per cell of the last balance, m (empty without deformation):
    /// the start of the next pressure–deformation loop and the reference of the EHD squeeze.
    pub deformation: Vec<f64>,
    /// Its rate over the last internal step, m/s (empty without deformation or before the
    /// first step): the next loop's first guess extrapolates with it.
    #[serde(default)]
    pub deformation_rate: Vec<f64>,
    /// The last loop's estimate of its fixed point ([`Coupled::estimate`]), m (empty without
    /// deformation): where the next loop's first guess starts.
    #[serde(default)]
    pub deformation_estimate: Vec<f64>,
    /// How that estimate answered the last jump of the chamber pressure (empty without
    /// deformation or before the first jump): the first guesses after the next jump add it.
    #[serde(default)]
    pub jump_response: JumpResponse,
    /// The piston's part of `deformation` (only kept for the variant that counts it in `h_K`).
    #[serde(default)]
    pub piston_deformation: Vec<f64>,
    /// Void fraction per cell of the last balance (mass-conserving cavitation; empty with the
    /// floor): the film content the next step starts from.
    #[serde(default)]
    pub void_fraction: Vec<f64>,
    /// Iterative correction: the contact stress per cell of the last balance, Pa (empty
    /// otherwise): the start of the next instant's stress update.
    #[serde(default)]
    pub contact_stress: Vec<f64>,
    /// The integrated HD model: the leaves of the last balance's refined boxes, and of the
    /// balance at the start of the last internal step (their compressibility storage's memory;
    /// empty without boxes).
    #[serde(default)]
    pub hd_leaves: Vec<LeafPressure>,
    #[serde(default)]
    pub hd_leaves_before: Vec<LeafPressure>,
    /// Velocity correction: the correction force of the last balance, N (the extra
    /// displacement of the next step).
    #[serde(default)]
    pub correction_force: [f64; 4],
    /// At standstill: the internal step reached, s (0: `time_step_max`). It doubles after
    /// every step in which the axis moved by less than `SETTLED_MOTION`, and falls back to
    /// `time_step_max` when it moves more or the inputs change.
    #[serde(default)]
    pub standstill_step: f64,
    /// The chamber pressure over the last revolution, Pa, in `CHAMBER_HISTORY_BINS` bins of
    /// shaft angle (the last balance's in each; `None` where no balance has been): the
    /// neighbouring chambers' pressures of `NeighbourPressure::History`.
    #[serde(default)]
    pub chamber_history: Vec<Option<f64>>,
    /// Temperatures of film and bodies and what the current revolution has collected (with
    /// `film_energy` on).
    #[serde(default)]
    pub thermal: ThermalState,
    /// Adaptive steps: the axis velocities of the balance before the current one and the
    /// step from it to the current one, s (0: none yet, the next step is explicit Euler).
    #[serde(default)]
    pub e_dot_prev: [f64; 4],
    #[serde(default)]
    pub dt_prev: f64,
    /// Adaptive steps: the next internal step the error estimate asks for, s (0: none yet).
    #[serde(default)]
    pub step_next: f64,
    /// The film pressure and void fraction at the start of the last internal step, and its
    /// length, s (empty and 0 before the first): the balance at the end of that step is
    /// solved again from them when the inputs change.
    #[serde(default)]
    pub pressure_before: Vec<f64>,
    #[serde(default)]
    pub void_before: Vec<f64>,
    #[serde(default)]
    pub dt_last: f64,
    /// Adaptive steps: the film pressure at the start of the step before the last (the
    /// storage term's BDF2; empty: none).
    #[serde(default)]
    pub pressure_older: Vec<f64>,
    /// The Newton Jacobian the last balance left (`reuse_jacobian`), column-major, N s/m.
    #[serde(default)]
    pub jacobian: Option<[f64; 16]>,
    /// The film pressure's response to the axis velocities, where the balance's trial solves
    /// start.
    #[serde(default)]
    pub pressure_response: PressureResponse,
    /// What the pressure solver carries from one communication step into the next besides
    /// the cavitated cells (multigrid's contraction per cycle); every communication step
    /// starts its solver afresh from it.
    #[serde(default)]
    pub solver_memory: Option<f64>,
    /// The pressures in the sensors' volumes, Pa.
    #[serde(default)]
    pub sensor_pressure: [f64; SENSORS],
    /// The displacement chamber: pressure, port flows, volume (with the input `p_DC`, its
    /// pressure is the input's).
    #[serde(default)]
    pub chamber: ChamberState,
    /// The pressure–deformation loop's secant pairs (its Anderson acceleration), kept from
    /// one instant to the next (`None` before the first loop).
    #[serde(default)]
    pub coupling_memory: Option<Anderson>,
}

/// `T_film` must lie within the oil table's temperatures.
fn check_table_temperature(table: &crate::fluid::OilTable, t_film: f64) -> Result<(), ParamError> {
    let (lo, hi) = table.temperatures();
    if (lo..=hi).contains(&t_film) {
        Ok(())
    } else {
        Err(ParamError::new(
            "T_film",
            t_film,
            format!("lies outside the oil table's temperatures {lo} … {hi} K"),
        ))
    }
}

/// At standstill, an internal step in which the axis ends move by less than this (m) counts
/// as settled, and the next one is twice as long.
const SETTLED_MOTION: f64 = 1e-12;
/// The longest internal step at standstill, s.
const STANDSTILL_STEP_MAX: f64 = 1.0;

/// Bins of the chamber-pressure history over one revolution (half a degree each).
pub const CHAMBER_HISTORY_BINS: usize = 720;

/// The bin of shaft angle `phi` (rad) in the chamber-pressure history.
fn history_bin(phi: f64) -> usize {
    let turn = phi.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU;
    ((turn * CHAMBER_HISTORY_BINS as f64) as usize).min(CHAMBER_HISTORY_BINS - 1)
}

/// Measured surface profiles.
#[derive(Debug, Clone, Default)]
struct Profiles {
    piston: Option<SurfaceProfile>,
    bore: Option<SurfaceProfile>,
}

/// The parts of the state a balance writes.
struct BalanceState {
    pressure: Vec<f64>,
    e_dot: [f64; 4],
    jacobian: Option<[f64; 16]>,
    cavitated: Vec<bool>,
    void_fraction: Vec<f64>,
    last_balance: Option<Balance>,
    hd_leaves: Vec<LeafPressure>,
}

/// The pressure a balance left, for the deformation it causes.
fn pressure_of((_, state): &(Balance, BalanceState)) -> &[f64] {
    &state.pressure
}

/// Where and how often the fields are written.
#[derive(Debug)]
struct FieldOutput {
    series: FieldSeries,
    /// Shaft angle between two writes, and the next one, rad.
    every: f64,
    next: f64,
}

/// The film at the start of an internal step: what the time derivatives difference against.
#[derive(Debug, Default)]
struct StepStart {
    pressure: Vec<f64>,
    void: Vec<f64>,
    /// Adaptive steps: the pressure at the start of the step before, and the ratio of this
    /// step to that one (the storage term's BDF2); no ratio: backward Euler.
    older: Vec<f64>,
    older_ratio: Option<f64>,
    /// The integrated HD model's leaves then.
    leaves: Vec<LeafPressure>,
    /// How the step after the balance will move the axis (the linear correction's
    /// end-of-step film).
    axis_step: AxisStep,
}

/// Work counters, for benchmarks and the log.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counters {
    pub steps: usize,
    pub balances: usize,
    pub newton_iterations: usize,
    pub unconverged_balances: usize,
    pub pressure_solves: usize,
    /// Numeric Cholesky factorisations or multigrid set-ups (one per film and set of
    /// cavitated cells).
    pub factorizations: usize,
    /// Multigrid cycles, work units (fine-grid sweeps) and fallbacks to the direct solver.
    pub cycles: usize,
    pub work_units: f64,
    pub fallbacks: usize,
    /// Work units of the first pressure solve of each balance (warm-started from the
    /// previous one), summed.
    pub warm_work_units: f64,
    /// Pressure–deformation iterations, and instants where they did not reach the tolerance.
    pub deformation_iterations: usize,
    pub unconverged_deformation: usize,
    /// The largest last change of the deformation where the loop stopped unconverged, m.
    pub worst_deformation_change: f64,
    /// Mass-conserving cavitation: dry cells (no oil left, mass equation dropped) summed over
    /// the balances.
    pub dry_cells: usize,
    /// Newton Jacobians built from squeeze responses (the others were reused).
    pub jacobians: usize,
    /// Internal steps taken again as two halves because their pressure–deformation loop
    /// did not converge.
    pub halved_steps: usize,
    /// Adaptive internal steps taken again shorter because their error estimate exceeded
    /// `step_reject` times `step_tol`.
    pub rejected_steps: usize,
}

/// What one communication step did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepReport {
    pub internal_steps: usize,
    /// Balances that did not reach the tolerance (the step went on with the best found):
    /// (time, residual).
    pub unconverged: Vec<(f64, f64)>,
    /// Instants whose film penetrates the bore: (time, smallest film in m, below 0).
    pub penetrating: Vec<(f64, f64)>,
    /// Instants whose correction force exceeds the external load: (time, ratio above 1).
    pub overloaded: Vec<(f64, f64)>,
    /// Instants whose pressure–deformation loop stopped unconverged: (time, last change, m).
    pub unconverged_coupling: Vec<(f64, f64)>,
    /// Instants whose film temperature stopped unconverged: (time, last change, K).
    pub unconverged_heat: Vec<(f64, f64)>,
    /// Initialisation with `thermal_settle`: the revolutions run and the last change of a
    /// solid temperature, K.
    pub settled: Option<(usize, f64)>,
    /// Instants whose film temperature leaves the oil table's temperatures (where the
    /// properties are held at the table's edge): (time, the temperature furthest out, K).
    pub outside_table: Vec<(f64, f64)>,
    /// Instants whose film pressure exceeds the pressure-dependent fluid model's range
    /// (`P_MAX_CORRELATION`, where its properties are held): (time, the largest pressure, Pa).
    pub beyond_fluid_range: Vec<(f64, f64)>,
}

impl StepReport {
    /// Records what the balance at `time` contradicts or leaves unsolved.
    fn check(&mut self, time: f64, b: &Balance, outputs: &Outputs, coupling: Option<(bool, f64)>) {
        if !b.converged {
            self.unconverged.push((time, b.residual));
        }
        if outputs.h_min_film < 0.0 {
            self.penetrating.push((time, outputs.h_min_film));
        }
        if outputs.f_correction_ratio > 1.0 {
            self.overloaded.push((time, outputs.f_correction_ratio));
        }
        if let Some((false, change)) = coupling {
            self.unconverged_coupling.push((time, change));
        }
    }

    /// Whether anything is to be reported.
    pub fn is_clean(&self) -> bool {
        self.unconverged.is_empty()
            && self.penetrating.is_empty()
            && self.overloaded.is_empty()
            && self.unconverged_coupling.is_empty()
            && self.unconverged_heat.is_empty()
            && self.outside_table.is_empty()
            && self.beyond_fluid_range.is_empty()
    }

    fn count_into(&self, o: &mut Outputs) {
        o.unconverged_balance_steps = self.unconverged.len() as f64;
        o.penetrating_steps = self.penetrating.len() as f64;
        o.overloaded_steps = self.overloaded.len() as f64;
        o.unconverged_coupling_steps = self.unconverged_coupling.len() as f64;
    }
}

/// One piston–bore pair with its state.
pub struct PistonGapModel {
    params: Parameters,
    fluid: Fluid,
    /// The user's oil table, if one was given (else the reference oil's).
    oil_table: Option<crate::fluid::OilTable>,
    /// Measured surface profiles of the piston and the bore, if given.
    profiles: Profiles,
    contact: ContactLaw,
    solver: ReynoldsSolver,
    state: State,
    /// Scratch copy of the film at the start of an internal step.
    start: StepStart,
    /// The bushing's elastic deformation, if switched on.
    deformation: Option<Solids>,
    /// Heat in the film and the bodies, if switched on.
    thermal: Option<Thermal>,
    /// Field files to write while stepping, if asked for.
    field_output: Option<FieldOutput>,
    /// The map of the map mode (`model_mode = map`).
    map: Option<std::sync::Arc<GapMap>>,
    /// Whether the last balance's pressure–deformation loop converged, and its last change.
    last_coupling: Option<(bool, f64)>,
    /// The integrated HD model: the boxes and leaves of the instant being balanced (rebuilt
    /// at every instant from its first iterate's film).
    hd_layout: Option<Layout>,
    last_balance: Option<Balance>,
    pub counters: Counters,
}

struct Instant {
    grid: GapGrid,
    extent: GapExtent,
    film: Film,
    props: CellProperties,
    cond: FlowConditions,
    case: LoadCase,
    omega_k: f64,
    /// Smallest film of the rigid surfaces, m.
    h_min_rigid: f64,
}

impl PistonGapModel {
    /// Builds the model at `phi0` with a centred piston. Fails with the offending parameter.
    pub fn new(params: Parameters) -> Result<Self, ModelError> {
        Self::build(params, None)
    }

    /// As [`Self::new`], with the bushing's support meshed (`deformation.bushing_support =
    /// Mesh`): the text of a Gmsh MSH 4.1 file with the groups of [`crate::solids::mesh_influence`],
    /// the reference bore's axis at `(d_B / 2, 0)` parallel to `z`, `y` along the direction of
    /// rotation, the block's top face towards `+z`. One material, the bushing's.
    pub fn with_bushing_mesh(params: Parameters, msh: &str) -> Result<Self, ModelError> {
        Self::build(params, Some(msh))
    }

    fn build(params: Parameters, bushing_mesh: Option<&str>) -> Result<Self, ModelError> {
        params.validate()?;
        let (l_short, _) = gap_length_range(&params.geometry, params.beta_max);
        if l_short < 2.0 * params.geometry.clearance() {
            return Err(ParamError::new(
                "beta_max",
                params.beta_max,
                format!("the gap would close: shortest gap {l_short} m"),
            )
            .into());
        }
        let g = &params.geometry;
        let n = &params.numerics;
        let grid = GapGrid::new(n.n_circ, n.n_axial, g.r_k(), g.l_f);
        // V-cycles in the time stepping: its solves are warm (or responses to one squeeze
        // mode), and there the V-cycle gains more per work unit than the W-cycle (bench
        // `--tolerances`).
        let multigrid = PressureSolver::Multigrid {
            stop: match n.pressure_stop {
                PressureStop::Residual => Stop::Residual(n.pressure_tol),
                PressureStop::Error => Stop::Error(n.pressure_tol),
            },
            gamma: 1,
        };
        let method = match n.pressure_solver {
            PressureSolverKind::Direct => PressureSolver::Direct,
            PressureSolverKind::Multigrid => multigrid,
            PressureSolverKind::Auto
                if grid.len() >= AUTO_MULTIGRID_CELLS
                    && grid.n_circ.min(grid.n_axial) >= AUTO_MULTIGRID_SIDE =>
            {
                multigrid
            }
            PressureSolverKind::Auto => PressureSolver::Direct,
        };
        let solver = if params.mass_conserving {
            ReynoldsSolver::mass_conserving(&grid)?
        } else {
            ReynoldsSolver::new(&grid, method)?
        };
        // The map mode solves nothing: no bodies to build.
        let full = params.model_mode == ModelMode::Full;
        let deformation = if full && params.deformation.enabled {
            Some(Solids::build(
                g,
                &params.materials,
                &params.deformation,
                n.n_circ,
                bushing_mesh,
            )?)
        } else {
            None
        };
        let mut thermal = if full && params.thermal.enabled() {
            Some(Thermal::build(&params, bushing_mesh)?)
        } else {
            None
        };
        let thermal_state = match thermal.as_mut() {
            Some(t) => t.uniform(params.fluid.t_film)?,
            None => ThermalState::default(),
        };
        let contact = ContactLaw::new(
            params.h_min,
            params.materials.e_equivalent(),
            g.r_k(),
            &params.contact,
        );
        let state = State {
            time: 0.0,
            phi: params.phi0,
            axis: PistonAxis::centred(g.l_e + g.l_f, g.l_e),
            e_dot: [0.0; 4],
            pressure: vec![params.p_case; grid.len()],
            cavitated: vec![false; grid.len()],
            inputs: Inputs::default(),
            v_leak: 0.0,
            e_loss: 0.0,
            outputs: Outputs::default(),
            needs_balance: false,
            deformation: Vec::new(),
            void_fraction: Vec::new(),
            piston_deformation: Vec::new(),
            deformation_rate: Vec::new(),
            deformation_estimate: Vec::new(),
            jump_response: JumpResponse::default(),
            contact_stress: Vec::new(),
            hd_leaves: Vec::new(),
            hd_leaves_before: Vec::new(),
            chamber_history: Vec::new(),
            standstill_step: 0.0,
            correction_force: [0.0; 4],
            thermal: thermal_state,
            e_dot_prev: [0.0; 4],
            dt_prev: 0.0,
            step_next: 0.0,
            jacobian: None,
            pressure_response: PressureResponse::default(),
            solver_memory: None,
            sensor_pressure: [0.0; SENSORS],
            chamber: ChamberState::default(),
            coupling_memory: None,
            pressure_before: Vec::new(),
            void_before: Vec::new(),
            dt_last: 0.0,
            pressure_older: Vec::new(),
        };
        Ok(Self {
            fluid: Fluid::new(params.fluid),
            oil_table: None,
            profiles: Profiles::default(),
            params,
            contact,
            solver,
            state,
            start: StepStart::default(),
            deformation,
            thermal,
            field_output: None,
            map: None,
            last_coupling: None,
            hd_layout: None,
            last_balance: None,
            counters: Counters::default(),
        })
    }

    /// The map the map mode interpolates (`model_mode = map`); set before initialisation.
    pub fn set_map(&mut self, map: GapMap) {
        self.map = Some(std::sync::Arc::new(map));
    }

    fn map(&self) -> Result<&GapMap, ModelError> {
        self.map.as_deref().ok_or_else(|| {
            ModelError::Map("model_mode = map needs a map: map_file is empty".into())
        })
    }

    /// The map's outputs at the operating point of `inputs` and shaft angle `phi`.
    fn map_outputs(&self, inputs: &Inputs, phi: f64) -> Result<MapOutputs, ModelError> {
        self.map()?
            .at(inputs.shaft_speed, inputs.p_hp, inputs.swash_angle, phi)
            .map_err(ModelError::Map)
    }

    fn set_map_outputs(&mut self, at: &MapOutputs) {
        let o = &mut self.state.outputs;
        o.f_friction = at.f_friction;
        o.m_friction = at.m_friction;
        o.q_leak = at.q_leak;
        o.p_loss = at.p_loss;
        o.p_loss_mech = at.p_loss_mech;
        o.p_loss_vol = at.p_loss - at.p_loss_mech;
        o.shaft_angle = self.state.phi;
        o.v_leak = self.state.v_leak;
        o.e_loss = self.state.e_loss;
    }

    /// The map mode's step: the outputs at its end, its means by the trapezoidal rule over
    /// sub-steps of at most half the map's angle step. On error the state is unchanged.
    /// Along `rates` the sub-steps see the inputs at their ends, and the shaft angle moves
    /// by the mean speed.
    fn advance_map(
        &mut self,
        h: f64,
        inputs: &Inputs,
        rates: &Inputs,
    ) -> Result<StepReport, ModelError> {
        let map_step = TAU / self.map()?.angles.len() as f64;
        let fastest = inputs.shaft_speed.max(inputs.ramped(rates, h).shaft_speed);
        let n = ((fastest * h / (0.5 * map_step)).ceil() as usize).clamp(1, 1 << 20);
        let dt = h / n as f64;
        let phi0 = self.state.phi;
        let (omega, accel) = (inputs.shaft_speed, rates.shaft_speed);
        let angle = |k: f64| phi0 + omega * dt * k + 0.5 * accel * (dt * k).powi(2);
        let mut before = self.map_outputs(inputs, phi0)?;
        let (mut q, mut e, mut f) = (0.0, 0.0, 0.0);
        let mut at = *inputs;
        for k in 1..=n {
            at = inputs.ramped(rates, dt * k as f64);
            let now = self.map_outputs(&at, angle(k as f64))?;
            q += 0.5 * (before.q_leak + now.q_leak) * dt;
            e += 0.5 * (before.p_loss + now.p_loss) * dt;
            f += 0.5 * (before.f_friction + now.f_friction) * dt;
            before = now;
        }
        self.state.phi = phi0 + omega * h + 0.5 * accel * h * h;
        self.state.time += h;
        self.state.v_leak += q;
        self.state.e_loss += e;
        self.state.inputs = at;
        self.set_map_outputs(&before);
        let o = &mut self.state.outputs;
        (o.q_leak_mean, o.p_loss_mean, o.f_friction_mean) = (q / h, e / h, f / h);
        Ok(StepReport::default())
    }

    fn builds_up(&self) -> bool {
        self.params.chamber.model == ChamberModel::BuildUp
    }

    /// `inputs` as the model uses them: with `chamber = build_up` the chamber's own pressure
    /// for `p_DC`; the ports' and the neighbouring chambers' pressures where the parameters
    /// leave them unused at their defaults, so that a change of an unused input (an importer
    /// that connects every input) does not solve the balance again.
    fn effective_inputs(&self, inputs: &Inputs) -> Inputs {
        let mut at = *inputs;
        let unused = Inputs::default();
        if self.builds_up() {
            at.p_dc = self.state.chamber.p;
        } else {
            (at.p_hp, at.p_lp) = (unused.p_hp, unused.p_lp);
        }
        let d = &self.params.deformation;
        let neighbours = d.enabled
            && d.bushing_support != BushingSupport::HeldTube
            && d.neighbours == NeighbourPressure::Inputs;
        if !neighbours {
            (at.p_dc_lead, at.p_dc_trail) = (unused.p_dc_lead, unused.p_dc_trail);
        }
        at
    }

    /// The chamber at the start of a run: built up, where the ports balance the
    /// displacement (or, closed, at the pressure of the port it last left); with the input,
    /// at `p_DC`.
    fn start_chamber(&mut self, inputs: &Inputs) {
        let (phi, omega, beta) = (self.state.phi, inputs.shaft_speed, inputs.swash_angle);
        let chamber = chamber_of(&self.params, &self.fluid, inputs.t_dc);
        self.state.chamber = if self.builds_up() {
            chamber.start(phi, omega, beta, 0.0, ports_of(inputs))
        } else {
            chamber.held(inputs.p_dc, phi, omega, beta)
        };
    }

    /// The chamber moved on over the internal step `dt` from the current shaft angle (its
    /// start), with the gap's inflow of the last balance; what passed its ports added to
    /// `flow`. `start` and `end` are the inputs at the step's ends (the built-up chamber
    /// moves at the start's speed and swash angle, the held one is at the end's). The inputs
    /// of the step's end, with its chamber pressure.
    fn advance_chamber(
        &mut self,
        start: &Inputs,
        end: &Inputs,
        dt: f64,
        flow: &mut ChamberFlow,
    ) -> Inputs {
        let (phi, omega, beta) = (self.state.phi, start.shaft_speed, start.swash_angle);
        let chamber = chamber_of(&self.params, &self.fluid, start.t_dc);
        let mut at = self.effective_inputs(end);
        let state = &mut self.state.chamber;
        if self.params.chamber.model == ChamberModel::BuildUp {
            let q_gap = self.state.outputs.q_leak_dc;
            let step = chamber.advance(state, phi, omega, beta, dt, q_gap, ports_of(end));
            flow.v_hp += step.v_hp;
            flow.v_lp += step.v_lp;
            flow.work += step.work;
        } else {
            let phi_end = phi + 0.5 * (omega + end.shaft_speed) * dt;
            *state = chamber.held(end.p_dc, phi_end, end.shaft_speed, end.swash_angle);
            flow.work += state.p_displacement * dt;
        }
        at.p_dc = state.p;
        at
    }

    /// The thermal model's work so far (`None` without it).
    pub fn thermal_work(&self) -> Option<crate::thermal::ThermalWork> {
        self.thermal.as_ref().map(|t| t.work)
    }

    /// What building the model had to say that is not an error (cache entries that were
    /// damaged or altered and rebuilt).
    pub fn notes(&self) -> &[String] {
        self.deformation.as_ref().map_or(&[], |s| &s.notes)
    }

    pub fn params(&self) -> &Parameters {
        &self.params
    }

    pub fn state(&self) -> &State {
        &self.state
    }

    /// The balance at the current state: loads, fluid and correction forces, velocities.
    pub fn last_balance(&self) -> Option<&Balance> {
        self.last_balance.as_ref()
    }

    pub fn outputs(&self) -> &Outputs {
        &self.state.outputs
    }

    /// Replaces the state (a restored FMU state). The caller guarantees it came from a model
    /// with the same parameters.
    pub fn set_state(&mut self, state: State) -> Result<(), ModelError> {
        self.check_state(&state)?;
        self.solver.set_active_set(&state.cavitated);
        self.state = state;
        Ok(())
    }

    /// Whether a state fits this model: its grid, finite values, void fractions in [0, 1],
    /// valid inputs.
    pub fn check_state(&self, state: &State) -> Result<(), ModelError> {
        let n = self.params.numerics.n_circ * self.params.numerics.n_axial;
        let bad = |m: String| Err(ModelError::InvalidState(m));
        if state.pressure.len() != n || state.cavitated.len() != n {
            return bad(format!(
                "{} pressures and {} cavitation flags for a grid of {n} cells",
                state.pressure.len(),
                state.cavitated.len()
            ));
        }
        for (name, field) in [
            ("deformation", &state.deformation),
            ("piston_deformation", &state.piston_deformation),
            ("deformation_rate", &state.deformation_rate),
            ("deformation_estimate", &state.deformation_estimate),
            ("void_fraction", &state.void_fraction),
            ("contact_stress", &state.contact_stress),
            ("pressure_before", &state.pressure_before),
            ("void_before", &state.void_before),
            ("pressure_older", &state.pressure_older),
        ] {
            if !(field.is_empty() || field.len() == n) {
                return bad(format!(
                    "{} values of {name} for a grid of {n} cells",
                    field.len()
                ));
            }
        }
        if state
            .solver_memory
            .is_some_and(|q| !(q.is_finite() && (0.0..1.0).contains(&q)))
        {
            return bad(format!(
                "solver_memory = {:?}: a contraction per cycle in [0, 1)",
                state.solver_memory
            ));
        }
        if !state.pressure_response.fits(n) {
            return bad(format!(
                "pressure_response: columns that are not four of {n} finite values"
            ));
        }
        if !state.jump_response.fits(n) {
            return bad(format!(
                "jump_response: fields that are not {n} finite values each, or more than {} stages",
                JumpResponse::STAGES
            ));
        }
        if state.coupling_memory.as_ref().is_some_and(|a| !a.fits(n)) {
            return bad(format!(
                "coupling_memory: secant pairs that are not {n} finite values each"
            ));
        }
        if !(state.standstill_step.is_finite()
            && (0.0..=STANDSTILL_STEP_MAX).contains(&state.standstill_step))
        {
            return bad(format!(
                "standstill_step = {:e} s outside 0 … {STANDSTILL_STEP_MAX} s",
                state.standstill_step
            ));
        }
        let scalars = [state.time, state.phi, state.v_leak, state.e_loss];
        let finite = |v: &f64| v.is_finite();
        if !(scalars.iter().all(finite)
            && state.e_dot.iter().all(finite)
            && state.axis.is_finite()
            && state.pressure.iter().all(finite)
            && state.deformation.iter().all(finite)
            && state.piston_deformation.iter().all(finite)
            && state.deformation_rate.iter().all(finite)
            && state.deformation_estimate.iter().all(finite)
            && state.correction_force.iter().all(finite)
            && state.e_dot_prev.iter().all(finite)
            && state.pressure_before.iter().all(finite)
            && state.pressure_older.iter().all(finite)
            && state.void_before.iter().all(|r| (0.0..=1.0).contains(r))
            && state.jacobian.iter().flatten().all(finite)
            && state
                .hd_leaves
                .iter()
                .chain(&state.hd_leaves_before)
                .all(|l| l.is_valid(n))
            && state.outputs.as_array().iter().all(finite))
        {
            return bad("a non-finite value".into());
        }
        let step = |v: f64| v.is_finite() && v >= 0.0;
        if !(step(state.dt_prev) && step(state.step_next) && step(state.dt_last)) {
            return bad("a negative or non-finite internal step".into());
        }
        if state.void_fraction.iter().any(|r| !(0.0..=1.0).contains(r)) {
            return bad("a void fraction outside [0, 1]".into());
        }
        if state
            .contact_stress
            .iter()
            .any(|s| !(s.is_finite() && *s >= 0.0))
        {
            return bad("a contact stress that is negative or not finite".into());
        }
        if !(state.chamber_history.is_empty()
            || state.chamber_history.len() == CHAMBER_HISTORY_BINS)
        {
            return bad(format!(
                "{} bins of chamber_history (0 or {CHAMBER_HISTORY_BINS})",
                state.chamber_history.len()
            ));
        }
        if state
            .chamber_history
            .iter()
            .flatten()
            .any(|p| !(p.is_finite() && (0.0..=P_DC_MAX).contains(p)))
        {
            return bad("a chamber pressure in chamber_history out of range".into());
        }
        if let Some(t) = &self.thermal
            && !t.fits(&state.thermal, n)
        {
            return bad("thermal fields that do not fit the bodies and the grid".into());
        }
        state.inputs.validate(&self.params)?;
        Ok(())
    }

    /// Uses measured surface profiles (physics.md §8) of the piston (moving with it) and of the
    /// bore; `None` keeps that surface nominal.
    pub fn set_profiles(&mut self, piston: Option<SurfaceProfile>, bore: Option<SurfaceProfile>) {
        self.profiles = Profiles { piston, bore };
        self.state.needs_balance = true;
    }

    /// Uses a table of one's own for the tabulated fluid model (measured oil data). Refused if
    /// `T_film` lies outside its temperatures (the table is not extrapolated).
    pub fn set_oil_table(&mut self, table: crate::fluid::OilTable) -> Result<(), ParamError> {
        check_table_temperature(&table, self.params.fluid.t_film)?;
        self.fluid = Fluid::with_table(self.params.fluid, table.clone());
        self.oil_table = Some(table);
        Ok(())
    }

    /// Changes a tunable parameter between steps (case pressure, film temperature).
    pub fn params_mut_tunable(
        &mut self,
        f: impl FnOnce(&mut Parameters),
    ) -> Result<(), ParamError> {
        let mut p = self.params;
        f(&mut p);
        p.validate()?;
        if let Some(table) = &self.oil_table {
            check_table_temperature(table, p.fluid.t_film)?;
        }
        self.params = p;
        self.fluid = match &self.oil_table {
            Some(table) => Fluid::with_table(p.fluid, table.clone()),
            None => Fluid::new(p.fluid),
        };
        self.state.needs_balance = true;
        Ok(())
    }

    /// Internal time step at shaft speed `omega` from the current shaft angle, s.
    pub fn internal_step(&self, omega: f64) -> f64 {
        self.internal_step_at(self.state.phi, omega)
    }

    /// Internal time step at shaft speed `omega` from shaft angle `phi`, s.
    fn internal_step_at(&self, phi: f64, omega: f64) -> f64 {
        let n = &self.params.numerics;
        if omega <= 0.0 {
            return n.time_step_max;
        }
        // Distance to the nearer dead centre (0 or 180°).
        let to_dead_centre = {
            let a = phi.rem_euclid(PI);
            a.min(PI - a)
        };
        let angle = if to_dead_centre < n.dead_centre_zone {
            n.angle_step_dead_centre
        } else {
            n.angle_step
        };
        (angle / omega).min(n.time_step_max)
    }

    fn extent(&self, inputs: &Inputs) -> GapExtent {
        let g = &self.params.geometry;
        GapExtent::new(
            g,
            piston_motion(g, self.state.phi, inputs.shaft_speed, inputs.swash_angle).stroke,
        )
    }

    fn instant(&self, inputs: &Inputs) -> Instant {
        let p = &self.params;
        let g = &p.geometry;
        let motion = piston_motion(g, self.state.phi, inputs.shaft_speed, inputs.swash_angle);
        let extent = GapExtent::new(g, motion.stroke);
        let grid = GapGrid::new(
            p.numerics.n_circ,
            p.numerics.n_axial,
            g.r_k(),
            extent.length(),
        );
        let e = self.state.axis.at_ends(extent.zeta_dc, extent.zeta_case);
        let mut film = Film::rigid(&grid, g.clearance(), &e);
        self.add_profiles(&grid, &extent, &mut film);
        if let Some(thermal) = &self.thermal
            && let Some((bore, piston)) = thermal.expansion(
                &self.state.thermal,
                &grid,
                &self.placing_of(&extent, grid.length),
            )
        {
            // The bodies' thermal expansion; the piston's is fixed to it (part of h_K).
            film.add(&bore);
            film.add(&piston);
            match film.moving.as_mut() {
                Some(moving) => moving.add(&piston),
                None => film.moving = Some(Box::new(piston)),
            }
        }
        let props = if self.fluid.is_constant() {
            let s = self.fluid.state(p.p_case, p.fluid.t_film);
            CellProperties::uniform_compressible(&grid, s.mu, s.rho, s.bulk_modulus)
        } else {
            // Properties lag by one balance: evaluated at the previous pressure field, and with
            // the thermal model at the film's last temperature.
            let temperature = self
                .thermal
                .as_ref()
                .and_then(|t| t.cell_temperatures(&self.state.thermal, grid.len()));
            let states: Vec<_> = self
                .state
                .pressure
                .iter()
                .enumerate()
                .map(|(k, &pk)| {
                    let t = temperature.as_ref().map_or(p.fluid.t_film, |t| t[k]);
                    self.fluid.state(pk, t)
                })
                .collect();
            CellProperties {
                mu: states.iter().map(|s| s.mu).collect(),
                rho: states.iter().map(|s| s.rho).collect(),
                drho_dp: states.iter().map(|s| s.rho / s.bulk_modulus).collect(),
            }
        };
        let omega_k = g.speed_k * inputs.shaft_speed;
        let cond = FlowConditions {
            u: omega_k * g.r_k(),
            // The grid's y runs from the DC end out of the bore; the stroke is into the bore.
            v: -motion.velocity,
            p_dc: inputs.p_dc,
            p_case: p.p_case,
            h_min: p.h_min,
            // The continuous collapsed-cell form only with deformation (its loop needs it); the
            // rigid model keeps the thesis' switch.
            collapse_band: if p.deformation.enabled {
                p.deformation.collapse_band
            } else {
                0.0
            },
            p_cav: p.cavitation.then_some(p.p_cav),
        };
        let slipper_drag = if p.slipper_friction {
            let mu = self.fluid.state(p.p_case, p.fluid.t_film).mu;
            mu * PI / 4.0 * (g.d_out_g * g.d_out_g - g.d_in_g * g.d_in_g) / p.h_g
        } else {
            0.0
        };
        let case = LoadCase {
            phi: self.state.phi,
            omega: inputs.shaft_speed,
            beta: inputs.swash_angle,
            p_dc: inputs.p_dc,
            p_case: p.p_case,
            motion,
            extent,
            slipper_drag,
        };
        Instant {
            grid,
            extent,
            h_min_rigid: film.h.min(),
            film,
            props,
            cond,
            case,
            omega_k,
        }
    }

    /// Adds the surface profiles to the rigid film where the gap lies on each body: the bore's
    /// at its place in the bore, the piston's where the piston has moved and spun to (the
    /// spin angle `speed_K phi`), which is also the film's moving part `h_K`.
    fn add_profiles(&self, grid: &GapGrid, extent: &GapExtent, film: &mut Film) {
        let g = &self.params.geometry;
        if let Some(bore) = &self.profiles.bore {
            let on_bushing = g.l_e + g.l_f - extent.zeta_dc;
            film.add(&bore.bore_film(grid, on_bushing));
        }
        if let Some(piston) = &self.profiles.piston {
            let on_piston = extent.zeta_flat - extent.zeta_dc;
            let spin = g.speed_k * self.state.phi;
            let part = piston.piston_film(grid, on_piston, spin);
            film.add(&part);
            film.moving = Some(Box::new(part));
        }
    }

    /// Solves the balance at the current state with `inputs`; stores velocities and outputs.
    /// `dt` is the step over which the contact film is predicted; `dt_back`, if given, the
    /// step that led to this instant (the compressibility term's backward difference from
    /// the pressure of the last balance). Without it (the first balance) the pressure is that
    /// of the steady equation; new inputs at the same instant go to [`Self::balance_again`].
    fn balance(
        &mut self,
        inputs: &Inputs,
        dt: f64,
        dt_back: Option<f64>,
    ) -> Result<(Balance, Instant), ModelError> {
        let mut start = std::mem::take(&mut self.start);
        start.pressure.clone_from(&self.state.pressure);
        start.void.clone_from(&self.state.void_fraction);
        start.leaves.clone_from(&self.state.hd_leaves);
        start.older_ratio = self.bdf2_ratio(dt_back);
        if start.older_ratio.is_some() {
            start.older.clone_from(&self.state.pressure_older);
        }
        // The step after this balance continues the line from the velocities that the step
        // before it started from (`advance` keeps them as its history).
        let v_before = Vec4::from(self.state.e_dot);
        start.axis_step = match dt_back.and_then(|db| self.adams_bashforth_ratio(inputs, dt, db)) {
            Some(r) => AxisStep {
                scale: 1.0 + 0.5 * r,
                offset: v_before * (-0.5 * r),
            },
            None => AxisStep::default(),
        };
        let result = self.balance_from(inputs, dt, dt_back, &start, false);
        self.start = start;
        result
    }

    /// The balance at the end of the last internal step solved again with new `inputs`, as
    /// if they had held over that step: the film keeps the memory its compressibility gives
    /// it (the steady equation would reset the film pressure to the new inputs' at once, so
    /// that results depended on the communication step; with mass-conserving cavitation it
    /// created or destroyed several per cent of the film's oil at once). Before the first
    /// step, the steady balance.
    fn balance_again(
        &mut self,
        inputs: &Inputs,
        dt: f64,
    ) -> Result<(Balance, Instant), ModelError> {
        let n = self.state.pressure.len();
        if !(self.state.dt_last > 0.0 && self.state.pressure_before.len() == n) {
            return self.balance(inputs, dt, None);
        }
        let mut start = std::mem::take(&mut self.start);
        start.pressure.clone_from(&self.state.pressure_before);
        start.void.clone_from(&self.state.void_before);
        start.leaves.clone_from(&self.state.hd_leaves_before);
        start.older_ratio = None;
        // The next step's history shifts with the velocities' jump (see `advance`): it keeps
        // the trend of the velocities held until now.
        let s = &self.state;
        start.axis_step = match self.adams_bashforth_ratio(inputs, dt, s.dt_prev) {
            Some(r) => AxisStep {
                scale: 1.0,
                offset: (Vec4::from(s.e_dot) - Vec4::from(s.e_dot_prev)) * (0.5 * r),
            },
            None => AxisStep::default(),
        };
        let result = self.balance_from(inputs, dt, Some(self.state.dt_last), &start, true);
        self.start = start;
        result
    }

    /// The ratio `r` of a step `dt` to the step `dt_before` before it where the axis moves by
    /// Adams–Bashforth over both (`axis_scheme`, at a shaft speed above zero, the step
    /// before known); `None`: Euler.
    fn adams_bashforth_ratio(&self, inputs: &Inputs, dt: f64, dt_before: f64) -> Option<f64> {
        let omega = inputs.shaft_speed;
        let second_order = match self.params.numerics.axis_scheme {
            AxisScheme::Auto => self.adaptive(omega),
            AxisScheme::AdamsBashforth => true,
            AxisScheme::Euler => false,
        };
        (second_order && omega > 0.0 && dt_before > 0.0).then(|| dt / dt_before)
    }

    /// The ratio of the step `dt_back` to the one before, where the storage term takes the
    /// second-order difference over both: with adaptive steps, the film full (the floor
    /// model; the void storage of JFO stays backward Euler) and the pressure of the step
    /// before known.
    fn bdf2_ratio(&self, dt_back: Option<f64>) -> Option<f64> {
        let dt = dt_back?;
        let s = &self.state;
        let known = self.adaptive(s.inputs.shaft_speed)
            && !self.params.mass_conserving
            && s.dt_prev > 0.0
            && s.pressure_older.len() == s.pressure.len();
        known.then(|| dt / s.dt_prev)
    }

    /// [`Self::balance`] from the film pressure of `start`; `again`: the balance at the end
    /// of the last step, solved again (its deformation started a step ago).
    fn balance_from(
        &mut self,
        inputs: &Inputs,
        dt: f64,
        dt_back: Option<f64>,
        start: &StepStart,
        again: bool,
    ) -> Result<(Balance, Instant), ModelError> {
        self.hd_layout = None;
        let mut inst = self.instant(inputs);
        let result = if self.deformation.is_none() {
            self.balance_on(inputs, &inst, &inst.film, None, dt, dt_back, start)
        } else {
            self.pressure_deformation_loop(inputs, &mut inst, dt, dt_back, start, again)
        };
        let result = result?;
        if self.deformation.is_some() {
            // The step swept its angle at this chamber pressure (held over it).
            let swept = match dt_back {
                Some(dt) if !again => inputs.shaft_speed * dt,
                _ => 0.0,
            };
            self.record_chamber_pressure(inputs.p_dc, swept);
        }
        self.state.correction_force = if self.contact.method == CorrectionMethod::Velocity {
            result.contact_force.into()
        } else {
            [0.0; 4]
        };
        Ok((result, inst))
    }

    /// The pressure–deformation loop of one instant: balance on the film deformed by the
    /// current deformation, the deformation of the resulting pressure, relaxed, until it
    /// changes by less than `deformation.tol`. The rate of deformation since the last step
    /// enters the squeeze term (EHD squeeze) when switched on.
    fn pressure_deformation_loop(
        &mut self,
        inputs: &Inputs,
        inst: &mut Instant,
        dt: f64,
        dt_back: Option<f64>,
        step_start: &StepStart,
        again: bool,
    ) -> Result<Balance, ModelError> {
        let d = self.params.deformation;
        let n = inst.grid.len();
        let now = if self.state.deformation.len() == n {
            self.state.deformation.clone()
        } else {
            vec![0.0; n]
        };
        let rate = (self.state.deformation_rate.len() == n).then_some(&self.state.deformation_rate);
        let estimate = match &self.state.deformation_estimate {
            e if e.len() == n => e.clone(),
            _ => now.clone(),
        };
        // After a jump of the chamber pressure the guesses add the last jump's response
        // (where the loop steps from a last rate, the only guesses it learns from).
        let jumps = &self.state.jump_response;
        let jump = inputs.p_dc - self.state.inputs.p_dc;
        let stage = jumps
            .stage(again)
            .filter(|_| dt_back.is_some() && rate.is_some());
        let (start, base): (Vec<f64>, Vec<f64>) = match (dt_back, rate) {
            // Solved again: the step started from the deformation a step ago, and the last
            // solution's estimate is the guess.
            (Some(dtb), Some(rate)) if again => (
                now.iter().zip(rate).map(|(d, r)| d - r * dtb).collect(),
                estimate.clone(),
            ),
            // The first guess: the last estimate carried on at the last rate over this step
            // (right after a jump at the estimate's rate: the deformation's includes the jump).
            (Some(dtb), Some(rate)) => {
                let guess = match &jumps.estimate_rate {
                    r if stage.is_some() && r.len() == n => {
                        let carried = estimate.iter().zip(r);
                        carried.map(|(d, &r)| d + f64::from(r) * dtb).collect()
                    }
                    _ => estimate
                        .iter()
                        .zip(rate)
                        .map(|(d, r)| d + r * dtb)
                        .collect(),
                };
                (now, guess)
            }
            _ => (now.clone(), estimate.clone()),
        };
        let guess = match stage {
            Some(k) => jumps.predict(k, if again { jump } else { jumps.jump }, &base),
            None => base.clone(),
        };
        let piston_start = if d.piston_in_h_k && self.state.piston_deformation.len() == n {
            self.state.piston_deformation.clone()
        } else {
            vec![0.0; n]
        };
        let settings = CouplingSettings {
            relaxation: d.relaxation,
            tol: d.tol,
            max_iter: d.max_iter,
            ehd_squeeze: self.params.terms.ehd_squeeze,
            piston_in_h_k: d.piston_in_h_k && self.params.terms.translational_squeeze,
        };
        let at = self.placement(inputs, inst);
        let mut solids = self.deformation.take().expect("deformation switched on");
        let inst_now: &Instant = inst;
        let law = self.contact;
        let sigma_start = if self.state.contact_stress.len() == n {
            self.state.contact_stress.clone()
        } else {
            vec![0.0; n]
        };
        let contact =
            (law.method == CorrectionMethod::Iterative).then_some((&law, sigma_start.as_slice()));
        let mut acceleration = self
            .state
            .coupling_memory
            .take()
            .unwrap_or_else(|| Solids::acceleration(settings.relaxation));
        let coupled = solids.couple(
            &settings,
            &inst_now.grid,
            &inst_now.film,
            &at,
            &start,
            &guess,
            &piston_start,
            contact,
            dt_back,
            &mut acceleration,
            |film, sigma| {
                let balance =
                    self.balance_on(inputs, inst_now, film, sigma, dt, dt_back, step_start)?;
                Ok((balance, self.balance_state()))
            },
            pressure_of,
        );
        self.deformation = Some(solids);
        self.state.coupling_memory = Some(acceleration);
        let best = coupled?;
        self.counters.deformation_iterations += best.iterations;
        self.last_coupling = Some((best.converged, best.change));
        if !best.converged {
            self.counters.unconverged_deformation += 1;
            self.counters.worst_deformation_change =
                self.counters.worst_deformation_change.max(best.change);
        }
        let (balance, state) = best.value;
        self.restore_balance_state(state);
        if let Some(dtb) = dt_back {
            self.state.deformation_rate = best
                .deformation
                .iter()
                .zip(&start)
                .map(|(d, s)| (d - s) / dtb)
                .collect();
        }
        self.state.deformation = best.deformation;
        if let Some(dtb) = dt_back {
            let rate_over = (!again).then_some((estimate.as_slice(), dtb));
            self.state
                .jump_response
                .learn(stage, jump, &base, &best.estimate, rate_over);
        }
        self.state.deformation_estimate = best.estimate;
        self.state.contact_stress = best.contact_stress;
        if d.piston_in_h_k {
            self.state.piston_deformation = best.piston_part;
        }
        inst.film = best.film;
        Ok(balance)
    }

    /// Where the gap lies on the two bodies: the bushing's axis runs from its chamber end,
    /// the piston's from its flat end.
    fn placement(&self, inputs: &Inputs, inst: &Instant) -> Placement {
        let (g, ext) = (&self.params.geometry, &inst.extent);
        Placement {
            on_bushing: g.l_e + g.l_f - ext.zeta_dc,
            on_piston: ext.zeta_flat - ext.zeta_dc,
            length: inst.grid.length,
            p_dc: inputs.p_dc,
            p_case: self.params.p_case,
            neighbours: self.neighbour_pressures(inputs),
        }
    }

    /// The leading and the trailing neighbouring chamber's pressure (`[lead, trail]`) at the
    /// current shaft angle.
    pub fn neighbour_pressures(&self, inputs: &Inputs) -> [f64; 2] {
        match self.params.deformation.neighbours {
            NeighbourPressure::Own => [inputs.p_dc; 2],
            NeighbourPressure::Inputs => [inputs.p_dc_lead, inputs.p_dc_trail],
            NeighbourPressure::History => {
                // The leading bore is one pitch angle ahead in shaft angle: it was where it
                // is now at that angle of the last revolution; the trailing one a pitch ago.
                let pitch = std::f64::consts::TAU / BORES as f64;
                let phi = self.state.phi;
                [phi + pitch, phi - pitch].map(|at| {
                    self.state
                        .chamber_history
                        .get(history_bin(at))
                        .copied()
                        .flatten()
                        .unwrap_or(inputs.p_dc)
                })
            }
        }
    }

    /// Keeps the chamber pressure of a balance in the bins of the shaft angle its step swept
    /// (`swept` rad up to the current angle; at least the current bin): a step longer than
    /// a bin leaves none empty.
    fn record_chamber_pressure(&mut self, p_dc: f64, swept: f64) {
        let history = &mut self.state.chamber_history;
        if history.len() != CHAMBER_HISTORY_BINS {
            *history = vec![None; CHAMBER_HISTORY_BINS];
        }
        // From the bin where the step started (just after its start) to the current one.
        let swept = swept.min(std::f64::consts::TAU);
        let (first, last) = (
            history_bin(self.state.phi - swept * (1.0 - 1e-9)),
            history_bin(self.state.phi),
        );
        let count = (last + CHAMBER_HISTORY_BINS - first) % CHAMBER_HISTORY_BINS;
        for k in 0..=count {
            history[(first + k) % CHAMBER_HISTORY_BINS] = Some(p_dc);
        }
    }

    /// The fields of the current state, per fluid cell: pressure, the rigid and the deformed
    /// film (the film the last balance stood on), each body's deformation under the current
    /// pressure, the correction stress of the deformed film, the cavitated cells and the void
    /// fraction (mass-conserving cavitation).
    pub fn fields(&mut self) -> GapFields {
        let inputs = self.state.inputs;
        let inst = self.instant(&inputs);
        let n = inst.grid.len();
        let rigid = inst.film.h.values.clone();
        let deformation = if self.state.deformation.len() == n {
            self.state.deformation.clone()
        } else {
            vec![0.0; n]
        };
        let film: Vec<f64> = rigid.iter().zip(&deformation).map(|(h, d)| h + d).collect();
        let at = self.placement(&inputs, &inst);
        let (bushing, piston) = match self.deformation.as_mut() {
            Some(solids) => solids.parts(&inst.grid, &at, &self.state.pressure),
            None => (vec![0.0; n], vec![0.0; n]),
        };
        let contact = if self.state.contact_stress.len() == n {
            self.state.contact_stress.clone()
        } else {
            film.iter().map(|&h| self.contact.stress(h)).collect()
        };
        let cavitated = self
            .state
            .cavitated
            .iter()
            .map(|&c| f64::from(u8::from(c)))
            .collect();
        let void = if self.state.void_fraction.len() == n {
            self.state.void_fraction.clone()
        } else {
            vec![0.0; n]
        };
        let mut cells = vec![
            ("pressure_Pa", self.state.pressure.clone()),
            ("film_m", film),
            ("film_rigid_m", rigid),
            ("deformation_bushing_m", bushing),
            ("deformation_piston_m", piston),
            ("contact_stress_Pa", contact),
            ("cavitated", cavitated),
            ("void_fraction", void),
        ];
        if let Some(thermal) = &self.thermal {
            let placing = self.placing_of(&inst.extent, inst.grid.length);
            let (bore, piston) = thermal.walls(&self.state.thermal, &inst.grid, &placing);
            let film = thermal
                .cell_temperatures(&self.state.thermal, n)
                .unwrap_or_else(|| vec![self.params.fluid.t_film; n]);
            cells.push(("temperature_film_K", film));
            cells.push(("temperature_bore_K", bore));
            cells.push(("temperature_piston_K", piston));
        }
        GapFields {
            grid: inst.grid,
            zeta_dc: inst.extent.zeta_dc,
            time: self.state.time,
            shaft_angle: self.state.phi,
            cells,
        }
    }

    /// Writes the fields into `folder` every `every` radians of shaft angle from the current
    /// one (at the first internal step at or past each), as a `.pvd` series; `None` stops.
    pub fn set_field_output(&mut self, folder: Option<PathBuf>, every: f64) {
        self.field_output = folder.filter(|_| every > 0.0).map(|f| FieldOutput {
            series: FieldSeries::new(f),
            every,
            next: self.state.phi,
        });
    }

    /// The field files written so far (time, file name in the folder).
    pub fn field_files(&self) -> &[(f64, String)] {
        self.field_output
            .as_ref()
            .map_or(&[], |o| o.series.written())
    }

    /// Writes the fields if the shaft angle has reached the next output angle.
    fn write_fields_if_due(&mut self) -> Result<(), ModelError> {
        let due = self
            .field_output
            .as_ref()
            .is_some_and(|o| self.state.phi >= o.next - 1e-9 * o.every);
        if !due {
            return Ok(());
        }
        let fields = self.fields();
        let out = self.field_output.as_mut().expect("due");
        out.series.write(&fields).map_err(ModelError::Output)?;
        while out.next <= self.state.phi + 1e-9 * out.every {
            out.next += out.every;
        }
        Ok(())
    }

    /// What a balance leaves in the state (for going back to a better iterate).
    fn balance_state(&self) -> BalanceState {
        BalanceState {
            pressure: self.state.pressure.clone(),
            e_dot: self.state.e_dot,
            jacobian: self.state.jacobian,
            cavitated: self.state.cavitated.clone(),
            void_fraction: self.state.void_fraction.clone(),
            last_balance: self.last_balance.clone(),
            hd_leaves: self.state.hd_leaves.clone(),
        }
    }

    fn restore_balance_state(&mut self, b: BalanceState) {
        self.solver.set_active_set(&b.cavitated);
        self.state.pressure = b.pressure;
        self.state.e_dot = b.e_dot;
        self.state.jacobian = b.jacobian;
        self.state.cavitated = b.cavitated;
        self.state.void_fraction = b.void_fraction;
        self.last_balance = b.last_balance;
        self.state.hd_leaves = b.hd_leaves;
    }

    /// One force balance on a given film; `contact_stress` is the iterative method's stress
    /// field (its force is given to the balance).
    #[allow(clippy::too_many_arguments)]
    fn balance_on(
        &mut self,
        inputs: &Inputs,
        inst: &Instant,
        film: &Film,
        contact_stress: Option<&[f64]>,
        dt: f64,
        dt_back: Option<f64>,
        start: &StepStart,
    ) -> Result<Balance, ModelError> {
        let transient = dt_back.map(|dt| Transient {
            dt,
            p_prev: &start.pressure,
            p_older: start.older_ratio.map(|w| (start.older.as_slice(), w)),
            void_prev: &start.void,
        });
        self.solver.prepare_with(
            &inst.grid,
            film,
            &inst.props,
            &inst.cond,
            &self.params.terms,
            transient,
        );
        let geometry = self.params.geometry;
        let case = inst.case;
        let loads = move |f_tk: f64| external_loads(&geometry, &case, f_tk);
        // The velocity method corrects after the balance (below); the iterative method always
        // runs inside the pressure–deformation loop, which gives its stress.
        let contact = match (self.contact.method, contact_stress) {
            (CorrectionMethod::Linear, _) => BalanceContact::Implicit {
                law: &self.contact,
                dt,
                step: start.axis_step,
            },
            (_, Some(sigma)) => {
                let (f, cells) = ContactLaw::force_of_stress(&inst.grid, sigma);
                BalanceContact::Given(f, cells)
            }
            (_, None) => BalanceContact::Given(Vec4::zeros(), 0),
        };
        let integrated = self.params.hd.model == HdModel::Integrated;
        let (other_rate, temperatures) = if integrated {
            self.refinement_inputs(inst, film, transient)
        } else {
            (Vec::new(), None)
        };
        let t_film = self.params.fluid.t_film;
        let m = &self.params.materials;
        let elastic = self.params.hd.half_space.then(|| LeafElasticity {
            half_space: HalfSpace::two_bodies(m.e_k, m.nu_k, m.e_b, m.nu_b),
            relative: self.params.deformation.enabled,
            p_case: self.params.p_case,
        });
        // Within an instant the coupling's iterates keep the first one's boxes and leaves.
        let layout = self.hd_layout.take();
        let fluid = &self.fluid;
        // The leaves' storage, backward Euler (BDF2 steps keep it on the standard cells only).
        let memory = transient
            .filter(|_| self.params.terms.compressibility)
            .map(|t| LeafMemory {
                dt: t.dt,
                p_prev: t.p_prev,
                leaves: &start.leaves,
            });
        // The rigid film of the axis (as `Film::rigid`), which the refined cells sample exactly.
        let (c, length) = (self.params.geometry.clearance(), inst.grid.length);
        let e = self
            .state
            .axis
            .at_ends(inst.extent.zeta_dc, inst.extent.zeta_case);
        let rigid = move |theta: f64, y: f64| rigid_thickness(c, &e, y / length, theta.sin_cos());
        let refinement = integrated.then(|| {
            Refinement::new(
                &inst.grid,
                film,
                rigid,
                inst.cond,
                fluid,
                &self.params.hd,
                &other_rate,
                memory,
                layout.as_ref(),
                elastic,
                |cells| {
                    temperatures.as_ref().map_or(t_film, |t| {
                        cells.iter().map(|&k| t[k]).sum::<f64>() / cells.len() as f64
                    })
                },
            )
        });
        if integrated {
            self.hd_layout = layout.or_else(|| refinement.as_ref().map(Refinement::layout));
        }
        // Without a thin film the balance is the standard one.
        let refinement = refinement.filter(|r| !r.is_empty());
        let problem = BalanceProblem {
            grid: &inst.grid,
            film,
            props: &inst.props,
            cond: &inst.cond,
            omega_k: inst.omega_k,
            contact,
            loads: &loads,
            refinement: refinement.as_ref(),
        };
        let n = &self.params.numerics;
        let settings = NewtonSettings {
            solver: n.balance_solver,
            tol: n.newton_tol,
            max_iter: n.newton_max_iter,
            delta_v: n.delta_v,
            reuse_jacobian: n.reuse_jacobian,
        };
        let guess = Vec4::from(self.state.e_dot);
        let jacobian = self
            .state
            .jacobian
            .map(|j| balance::Jacobian::from_column_slice(&j));
        let mut result = balance::solve(
            &problem,
            &mut self.solver,
            &settings,
            guess,
            &mut self.state.pressure,
            jacobian,
            &mut self.state.pressure_response,
        )?;
        if let Some(refinement) = &refinement {
            // The accepted velocities' leaves (the last evaluation may have been a trial).
            let mut accepted = self.state.pressure.clone();
            refinement.apply(&result.e_dot, &mut accepted);
            self.state.hd_leaves = refinement.leaves();
            let (law, grid, h) = (&self.contact, &inst.grid, &film.h.values);
            let e_dot = result.e_dot;
            let sigma = |k: usize| match (law.method, contact_stress) {
                (CorrectionMethod::Linear, _) => {
                    let w = grid.reduction_weights(k % grid.n_circ, k / grid.n_circ);
                    law.end_of_step_stress(h[k], &w, &start.axis_step.velocity(&e_dot), dt)
                }
                (_, Some(sigma)) => sigma[k],
                (_, None) => law.stress(h[k]),
            };
            result.refined = Some(refinement.summary_with_support(&self.state.pressure, sigma));
        } else if integrated {
            self.state.hd_leaves.clear();
            result.refined = Some(RefinedSummary {
                support: 1.0,
                ..RefinedSummary::default()
            });
        }
        self.state.jacobian = result.jacobian.map(|j| {
            let mut a = [0.0; 16];
            a.copy_from_slice(j.as_slice());
            a
        });
        self.counters.jacobians += result.jacobians_built;
        if self.contact.method == CorrectionMethod::Velocity {
            // Pelosi: the correction of the balanced film, after the balance.
            (result.contact_force, result.contact_cells) =
                self.contact.force(&inst.grid, film, &Vec4::zeros(), 0.0);
        }
        self.counters.balances += 1;
        self.counters.newton_iterations += result.iterations;
        self.counters.pressure_solves += result.pressure_solves;
        self.counters.factorizations = self.solver.totals.factorizations;
        self.counters.cycles = self.solver.totals.cycles;
        self.counters.work_units = self.solver.totals.work_units;
        self.counters.fallbacks = self.solver.totals.fallbacks;
        self.counters.warm_work_units += result.first_solve.work_units;
        if !result.converged {
            self.counters.unconverged_balances += 1;
        }
        self.state.e_dot = result.e_dot.into();
        self.state
            .cavitated
            .copy_from_slice(self.solver.active_set());
        self.counters.dry_cells += self.solver.dry_cells();
        if let Some(void) = self.solver.void_fraction() {
            self.state.void_fraction.clear();
            self.state.void_fraction.extend_from_slice(void);
        }
        self.state.inputs = *inputs;
        self.last_balance = Some(result.clone());
        Ok(result)
    }

    /// What the integrated HD model's refinement of the balance on `film` needs besides it
    /// ([`crate::hd::integrated`]): per cell the film's rate besides the axis motion (the
    /// translating features of the piston, the elastic deformation's rate), m/s, and with
    /// heat the film's temperature, K.
    fn refinement_inputs(
        &self,
        inst: &Instant,
        film: &Film,
        transient: Option<Transient>,
    ) -> (Vec<f64>, Option<Vec<f64>>) {
        let (grid, cond, terms) = (&inst.grid, inst.cond, &self.params.terms);
        let area = grid.cell_area();
        let other_rate = (0..grid.len())
            .map(|k| {
                let mut rate = 0.0;
                if let (true, Some(r)) = (terms.ehd_squeeze, &film.rate) {
                    rate += r[k];
                }
                if terms.translational_squeeze && film.moving.is_some() {
                    let (i, j) = (k % grid.n_circ, k / grid.n_circ);
                    rate -= translational_squeeze(grid, film, &cond, terms, transient, i, j) / area;
                }
                rate
            })
            .collect();
        let temperatures = self
            .thermal
            .as_ref()
            .and_then(|t| t.cell_temperatures(&self.state.thermal, grid.len()));
        (other_rate, temperatures)
    }

    /// What the pressure sensors' holes see of the film just balanced.
    fn holes(&self, inst: &Instant) -> [AtHole; SENSORS] {
        let g = &self.params.geometry;
        let film = FilmAtHoles {
            grid: &inst.grid,
            p: &self.state.pressure,
            h: &inst.film.h.values,
            mu: &inst.props.mu,
            rho: &inst.props.rho,
            drho_dp: &inst.props.drho_dp,
            offset: g.l_e + g.l_f - inst.extent.zeta_dc,
            h_min: self.params.h_min,
            p_dc: self.state.inputs.p_dc,
            p_case: self.params.p_case,
        };
        std::array::from_fn(|k| film.at(&self.params.sensors, k))
    }

    /// The outputs of the balance `b` at `inst`; the pressure sensors moved on towards the film
    /// by `sensor_dt` seconds (infinite: settled at it).
    fn set_outputs(&mut self, b: &Balance, inst: &Instant, sensor_dt: f64) {
        let holes = self.holes(inst);
        sensors::advance(&mut self.state.sensor_pressure, holes, sensor_dt);
        let e = self
            .state
            .axis
            .at_ends(inst.extent.zeta_dc, inst.extent.zeta_case);
        let ext = b.loads.vector().norm();
        let o = &mut self.state.outputs;
        o.f_friction = b.gap.friction_force;
        o.m_friction = b.gap.friction_torque;
        o.q_leak = b.gap.q_case;
        o.q_leak_dc = b.gap.q_dc;
        o.p_loss_mech = b.gap.p_loss_mech;
        o.p_loss_vol = b.gap.p_loss_vol;
        o.p_loss = b.gap.p_loss();
        o.h_min_film = b.gap.h_min;
        o.h_min_rigid = inst.h_min_rigid;
        o.f_correction = b.contact_force.norm();
        o.deformation_max = self
            .state
            .deformation
            .iter()
            .fold(0.0, |m: f64, x| m.max(x.abs()));
        o.p_max_film = b.gap.p_max;
        (o.e_dc_x, o.e_dc_y, o.e_case_x, o.e_case_y) = (e[0], e[1], e[2], e[3]);
        o.f_correction_ratio = if ext > 0.0 {
            b.contact_force.norm() / ext
        } else {
            0.0
        };
        o.shaft_angle = self.state.phi;
        o.p_sensor = self.state.sensor_pressure;
        o.p_film_sensor = holes.map(|h| h.p);
        let c = &self.state.chamber;
        (o.p_chamber, o.q_hp, o.q_lp) = (c.p, c.q_hp, c.q_lp);
        (o.v_chamber, o.p_displacement) = (c.volume, c.p_displacement);
        o.l_gap = inst.grid.length;
        o.f_side = (b.loads.radial[0].powi(2) + b.loads.radial[1].powi(2)).sqrt();
        o.balance_residual = b.residual;
        if let Some(r) = b.refined {
            o.hd_patches = r.patches as f64;
            o.hd_refined_cells = r.leaves as f64;
            o.hd_support = r.support;
            o.hd_unsettled = r.unsettled as f64;
        }
        o.v_leak = self.state.v_leak;
        o.e_loss = self.state.e_loss;
        if self.thermal.is_some() {
            let (h, t) = (&self.state.thermal.outputs, &self.state.thermal);
            o.t_leak = h.t_leak;
            o.t_film_max = h.t_film_max;
            o.t_film_mean = h.t_film_mean;
            o.t_piston_max = h.t_piston_max;
            o.t_bore_max = h.t_bore_max;
            o.q_heat_piston = h.heat_piston;
            o.q_heat_bore = h.heat_bore;
            o.p_dissipation = h.dissipation;
            o.thermal_change = t.last_change;
        }
    }

    /// With the thermal model: the film's temperature at the instant just balanced, its heat
    /// collected over the step `dt` that led here (0: none), the bodies updated at the end of
    /// a period.
    fn heat(
        &mut self,
        inputs: &Inputs,
        inst: &Instant,
        dt: f64,
        report: &mut StepReport,
    ) -> Result<(), ModelError> {
        let placing = self.placing_of(&inst.extent, inst.grid.length);
        let Some(thermal) = self.thermal.as_mut() else {
            return Ok(());
        };
        let fluid = &self.fluid;
        let pressure = &self.state.pressure;
        let of = |k: usize, t: f64| fluid.viscosity_and_log_slope(pressure[k], t);
        let viscosity = crate::thermal::film::Viscosity {
            of: &of,
            smooth: self.params.fluid.model != crate::params::FluidModel::Tabulated,
        };
        let at = crate::thermal::Instant {
            grid: &inst.grid,
            film: &inst.film,
            mu: &inst.props.mu,
            rho: &inst.props.rho,
            p: &self.state.pressure,
            cond: &inst.cond,
            void: &self.state.void_fraction,
            placing,
            t_dc: inputs.t_dc,
            t_case: inputs.t_case,
            viscosity,
        };
        let heat = thermal.step(&mut self.state.thermal, &at, dt, inputs.shaft_speed)?;
        if !heat.converged {
            report.unconverged_heat.push((self.state.time, heat.change));
        }
        if let Some((lo, hi)) = self.fluid.table_temperatures() {
            let film = &self.state.thermal.film;
            let t_min = film.iter().copied().fold(f64::INFINITY, f64::min);
            if heat.t_max > hi {
                report.outside_table.push((self.state.time, heat.t_max));
            } else if t_min < lo {
                report.outside_table.push((self.state.time, t_min));
            }
        }
        Ok(())
    }

    /// Records a balance whose film pressure leaves the range of a pressure-dependent fluid
    /// model (its properties are held at their values at the range's end there).
    fn check_fluid_range(&self, b: &Balance, report: &mut StepReport) {
        if !self.fluid.is_constant() && b.gap.p_max > crate::fluid::P_MAX_CORRELATION {
            report
                .beyond_fluid_range
                .push((self.state.time, b.gap.p_max));
        }
    }

    /// Where the gap of extent `ext` and `length` lies on the bodies as heat sees them (the
    /// piston turned by its spin).
    fn placing_of(&self, ext: &GapExtent, length: f64) -> Placing {
        let g = &self.params.geometry;
        Placing {
            bushing: OnBody {
                offset: g.l_e + g.l_f - ext.zeta_dc,
                length,
                turn: 0.0,
            },
            piston: OnBody {
                offset: ext.zeta_flat - ext.zeta_dc,
                length,
                turn: g.speed_k * self.state.phi,
            },
        }
    }

    /// Runs revolutions at the start `inputs` until the bodies' temperatures change by less
    /// than `settle_tol` per revolution (at most `settle_revolutions`), then returns to the
    /// state of the start with the settled temperatures: the revolutions run and the last
    /// change. Where the chamber pressure is an input, `settle_chamber = ports` builds it up
    /// through the valve plate's ports for these revolutions (the chamber model of
    /// `chamber = build_up`, from `p_HP` and `p_LP`), as the operating point would.
    fn settle(&mut self, inputs: &Inputs) -> Result<(usize, f64), ModelError> {
        let start = self.state.clone();
        let params = self.params;
        let t = params.thermal;
        if !self.builds_up() && t.settle_chamber == SettleChamber::Ports {
            self.params.chamber.model = ChamberModel::BuildUp;
            self.start_chamber(inputs);
        }
        let period = if inputs.shaft_speed > 0.0 {
            std::f64::consts::TAU / inputs.shaft_speed
        } else {
            crate::thermal::PERIOD_MAX
        };
        let mut revolutions = 0;
        let result = loop {
            let updates = self.state.thermal.updates;
            if let Err(e) = self.advance(period, inputs, &Inputs::HELD) {
                break Err(e);
            }
            revolutions += 1;
            let settled = self.state.thermal.updates > updates
                && self.state.thermal.last_change < t.settle_tol;
            if settled || revolutions >= t.settle_revolutions {
                break Ok((revolutions, self.state.thermal.last_change));
            }
        };
        let mut thermal = std::mem::take(&mut self.state.thermal);
        self.params = params;
        self.state = start;
        self.solver.set_active_set(&self.state.cavitated);
        if result.is_ok() {
            // The settled temperatures, a new period from here.
            thermal.period_time = 0.0;
            thermal.period_angle = 0.0;
            thermal.t_dc_time = 0.0;
            thermal.t_case_time = 0.0;
            thermal.energy = [0.0; 5];
            self.state.thermal = thermal;
        }
        result
    }

    /// Solves the balance at the start (outputs valid right after initialisation).
    pub fn initialize(&mut self, inputs: &Inputs) -> Result<StepReport, ModelError> {
        inputs.validate(&self.params)?;
        let start_inputs = inputs;
        if self.params.model_mode == ModelMode::Map {
            let at = self.map_outputs(inputs, self.state.phi)?;
            self.state.inputs = *inputs;
            self.set_map_outputs(&at);
            let o = &mut self.state.outputs;
            (o.q_leak_mean, o.p_loss_mean, o.f_friction_mean) = (o.q_leak, o.p_loss, o.f_friction);
            return Ok(StepReport::default());
        }
        let dt = self.internal_step(inputs.shaft_speed);
        let mut report = StepReport::default();
        self.start_chamber(inputs);
        let inputs = &self.effective_inputs(inputs);
        let (mut b, mut inst) = self.balance(inputs, dt, None)?;
        if self.thermal.is_some() {
            // The film's temperature of the start, and the balance again with its viscosity.
            self.heat(inputs, &inst, 0.0, &mut report)?;
            if self.params.thermal.settle {
                report.settled = Some(self.settle(start_inputs)?);
            }
            (b, inst) = self.balance(inputs, dt, None)?;
            self.heat(inputs, &inst, 0.0, &mut report)?;
        }
        // The sensors start settled at the film's pressure.
        self.set_outputs(&b, &inst, f64::INFINITY);
        report.check(self.state.time, &b, &self.state.outputs, self.last_coupling);
        self.check_fluid_range(&b, &mut report);
        let o = &mut self.state.outputs;
        (o.q_leak_mean, o.p_loss_mean, o.f_friction_mean) = (o.q_leak, o.p_loss, o.f_friction);
        report.count_into(o);
        self.state.solver_memory = self.solver.memory();
        Ok(report)
    }

    /// Advances by `h` seconds with `inputs` held constant. On error the state is unchanged.
    pub fn do_step(&mut self, h: f64, inputs: &Inputs) -> Result<StepReport, ModelError> {
        self.do_step_ramped(h, inputs, &Inputs::HELD)
    }

    /// Advances by `h` seconds with the inputs `inputs` at the start moving on at `rates`
    /// (each input's time derivative, in its unit per second: an importer's first input
    /// derivatives), so that every internal step sees them at its own end. On error the state
    /// is unchanged.
    pub fn do_step_ramped(
        &mut self,
        h: f64,
        inputs: &Inputs,
        rates: &Inputs,
    ) -> Result<StepReport, ModelError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(
                ParamError::new("communicationStepSize", h, "must be finite and > 0").into(),
            );
        }
        inputs.validate(&self.params)?;
        let end = inputs.ramped(rates, h);
        end.validate(&self.params).map_err(|e| {
            ParamError::new(
                e.name,
                e.value,
                format!(
                    "{} (the value its input derivative reaches at the end of the communication step)",
                    e.reason
                ),
            )
        })?;
        if self.params.model_mode == ModelMode::Map {
            return self.advance_map(h, inputs, rates);
        }
        if h < ROUND_OFF_STEP * self.internal_step(inputs.shaft_speed) {
            // A remainder of the importer's time arithmetic: the film cannot change measurably
            // in it, and a solve over it would divide by almost nothing. The time advances,
            // the state and the outputs stay (the step means are the current values).
            self.state.time += h;
            let o = &mut self.state.outputs;
            (o.q_leak_mean, o.p_loss_mean, o.f_friction_mean) = (o.q_leak, o.p_loss, o.f_friction);
            (o.q_hp_mean, o.q_lp_mean) = (o.q_hp, o.q_lp);
            o.p_displacement_mean = o.p_displacement;
            self.state.v_leak += o.q_leak * h;
            self.state.e_loss += o.p_loss * h;
            (o.v_leak, o.e_loss) = (self.state.v_leak, self.state.e_loss);
            return Ok(StepReport::default());
        }
        self.check_work(h, inputs.shaft_speed.max(end.shaft_speed))?;
        let saved = self.state.clone();
        self.solver.start_from(self.state.solver_memory);
        let result = self.advance(h, inputs, rates);
        self.state.solver_memory = self.solver.memory();
        if result.is_err() {
            self.solver.set_active_set(&saved.cavitated);
            self.state = saved;
        } else if self.params.hd.model == HdModel::Analysis {
            self.hd_analysis();
        }
        result
    }

    /// The ch. 5 patch analysis of the current state into the outputs (the standard model's
    /// state is not changed).
    fn hd_analysis(&mut self) {
        let speed = surface_speed(&self.params.geometry, self.state.phi, &self.state.inputs);
        let fields = self.fields();
        let reports = analyse(
            &fields,
            &self.params,
            &self.fluid,
            speed,
            self.params.hd.levels,
        );
        // An unsettled film carries nothing here; a settled one at most its patch's load.
        let carried: f64 = reports
            .iter()
            .filter(|r| r.converged)
            .map(|r| r.carried.min(r.required))
            .sum();
        let unsettled = reports.iter().filter(|r| !r.converged).count();
        let required_all: f64 = reports.iter().map(|r| r.required).sum();
        let o = &mut self.state.outputs;
        o.hd_patches = reports.len() as f64;
        o.hd_refined_cells = reports.iter().map(|r| r.refined_cells).sum::<usize>() as f64;
        o.hd_support = if required_all > 0.0 {
            carried / required_all
        } else {
            1.0
        };
        o.hd_unsettled = unsettled as f64;
    }

    /// The next internal step from shaft angle `phi` with `remaining` seconds to the
    /// communication point, and whether it is the last: the last one is shortened (or
    /// stretched by round-off) to land on the point.
    fn next_step(&self, phi: f64, remaining: f64, omega: f64) -> (f64, bool) {
        self.next_step_from(phi, remaining, omega, self.state.standstill_step)
    }

    /// [`Self::next_step`] with the standstill step `grown` (s; 0: `time_step_max`).
    fn next_step_from(&self, phi: f64, remaining: f64, omega: f64, grown: f64) -> (f64, bool) {
        if self.adaptive(omega) {
            let dt = self.adaptive_step(omega);
            return if remaining <= dt * (1.0 + STRETCH_LAST) {
                (remaining, true)
            } else if remaining < 2.0 * dt {
                // Two equal steps rather than a long one and a short one.
                (0.5 * remaining, false)
            } else {
                (dt, false)
            };
        }
        let mut dt_nominal = self.internal_step_at(phi, omega);
        if omega <= 0.0 {
            dt_nominal = dt_nominal.max(grown);
        }
        if remaining <= dt_nominal * (1.0 + STRETCH_LAST) {
            (remaining, true)
        } else {
            (dt_nominal, false)
        }
    }

    /// Whether the internal steps follow the error estimate (at a shaft speed above zero; at
    /// standstill the steps grow as the axis settles, with either setting).
    fn adaptive(&self, omega: f64) -> bool {
        self.params.numerics.time_stepping == TimeStepping::Adaptive && omega > 0.0
    }

    /// The adaptive step at shaft speed `omega`: the error estimate's, or `angle_step` before
    /// the first estimate, within the limits, s.
    fn adaptive_step(&self, omega: f64) -> f64 {
        let n = &self.params.numerics;
        let (lo, hi) = (n.angle_step_min / omega, n.angle_step_max / omega);
        let dt = if self.state.step_next > 0.0 {
            self.state.step_next
        } else {
            n.angle_step / omega
        };
        dt.clamp(lo, hi.max(lo)).min(n.time_step_max)
    }

    /// The standstill step after a settled one: twice the nominal step `grown` stood for (a
    /// last step shortened to land on the communication point does not shrink it).
    fn doubled(&self, grown: f64) -> f64 {
        (2.0 * self.params.numerics.time_step_max.max(grown)).min(STANDSTILL_STEP_MAX)
    }

    /// Refuses a step that needs more internal steps than `max_internal_steps`, counting them
    /// as [`Self::advance`] will take them (no solve). At standstill it counts the steps as if
    /// the motion had settled (each twice the last); [`Self::advance`] stops at the limit if
    /// it has not.
    fn check_work(&self, h: f64, omega: f64) -> Result<(), ModelError> {
        let limit = self.params.numerics.max_internal_steps;
        let (mut t, mut phi) = (self.state.time, self.state.phi);
        let mut grown = self.state.standstill_step;
        let t_end = t + h;
        for _ in 0..limit {
            let (dt, last) = self.next_step_from(phi, t_end - t, omega, grown);
            if last {
                return Ok(());
            }
            t += dt;
            phi += omega * dt;
            grown = self.doubled(grown);
        }
        Err(self.too_much_work(h))
    }

    fn too_much_work(&self, h: f64) -> ModelError {
        let limit = self.params.numerics.max_internal_steps;
        ParamError::new(
            "communicationStepSize",
            h,
            format!(
                "needs more than max_internal_steps = {limit} internal steps; split it into shorter steps or raise max_internal_steps"
            ),
        )
        .into()
    }

    /// Adaptive steps, after the balance at the end of a step `dt` that started with the
    /// velocities `v_now` (and the earlier ones with their step ratio, `history`): the local
    /// error of the axis position estimated from the new velocities, and the next step that
    /// holds it at `step_tol`.
    ///
    /// With a history the step was Adams–Bashforth; the trapezoidal step over the same
    /// interval, with the new velocities, differs from it by `dt/2 |v_new - v_line|`, where
    /// `v_line` continues the straight line of the last two velocities, and the
    /// Adams–Bashforth error is 5/6 of that difference (Milne's device; third order in
    /// `dt`). Without one (the first step) the step was Euler, whose error is
    /// `dt/2 |v_new - v_now|` (second order). The step changes by at most a factor 2 and at
    /// least 0.2 per step. Returns the error over `step_tol`: [`Self::advance`] takes the
    /// step again where it exceeds `step_reject` (else the error shortens the next step).
    fn control_step(&mut self, v_now: Vec4, history: Option<(Vec4, f64)>, dt: f64) -> f64 {
        let v_new = Vec4::from(self.state.e_dot);
        let largest = |v: Vec4| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let (error, order) = match history {
            Some((v_prev, r)) => {
                let v_line = v_now + (v_now - v_prev) * r;
                (5.0 / 12.0 * dt * largest(v_new - v_line), 2.0)
            }
            None => (0.5 * dt * largest(v_new - v_now), 1.0),
        };
        let tol = self.params.numerics.step_tol;
        let factor = if error > 0.0 {
            (0.9 * (tol / error).powf(1.0 / (order + 1.0))).clamp(0.2, 2.0)
        } else {
            2.0
        };
        self.state.e_dot_prev = v_now.into();
        self.state.dt_prev = dt;
        self.state.step_next = dt * factor;
        error / tol
    }

    /// Whether an instant whose pressure–deformation loop stopped unconverged is solved
    /// again (`coupling_halvings` above 0, deformation on).
    fn retries_coupling(&self) -> bool {
        self.deformation.is_some() && self.params.deformation.coupling_halvings > 0
    }

    /// What [`Self::retry_from`] needs to solve an instant again: the state before it, and
    /// the counter of the worst unconverged change. Without the thermal state, the largest
    /// part with heat on (film and bodies' temperatures, the revolutions' acceleration): it
    /// changes only in [`Self::heat`], after a step's retries are decided; and without the
    /// loop's secant pairs, the largest part with deformation (a step taken again keeps the
    /// pairs its first attempt left, see there).
    fn before_retry(&mut self) -> (State, f64) {
        let thermal = std::mem::take(&mut self.state.thermal);
        let pairs = self.state.coupling_memory.take();
        let saved = self.state.clone();
        self.state.thermal = thermal;
        self.state.coupling_memory = pairs;
        (saved, self.counters.worst_deformation_change)
    }

    /// Back to the state before an instant, to solve it again: an instant whose loop stopped
    /// `unconverged` is not counted as such (its work stays counted). The loop's secant pairs
    /// are those the attempt left, forgotten if it stopped unconverged (they describe a map
    /// whose active sets switched between iterates).
    fn retry_from(&mut self, (state, worst): (State, f64), unconverged: bool) {
        if unconverged {
            self.counters.unconverged_deformation -= 1;
        }
        self.counters.worst_deformation_change = worst;
        self.solver.set_active_set(&state.cavitated);
        let thermal = std::mem::take(&mut self.state.thermal);
        let mut pairs = self.state.coupling_memory.take();
        if let Some(pairs) = pairs.as_mut().filter(|_| unconverged) {
            pairs.restart(self.params.deformation.relaxation);
        }
        self.state = state;
        self.state.thermal = thermal;
        self.state.coupling_memory = pairs;
    }

    fn advance(
        &mut self,
        h: f64,
        inputs: &Inputs,
        rates: &Inputs,
    ) -> Result<StepReport, ModelError> {
        let mut report = StepReport::default();
        let (raw, t0) = (*inputs, self.state.time);
        let inputs = &self.effective_inputs(inputs);
        let mut chamber_flow = ChamberFlow::default();
        // The values at the start of the step, for the trapezoidal integrals: with new inputs
        // (or a changed tunable parameter) the balance there is solved again.
        let o = self.state.outputs;
        let mut before = (o.q_leak, o.p_loss, o.f_friction);
        if self.state.inputs.differs(inputs) || self.state.needs_balance {
            self.state.standstill_step = 0.0;
            let dt = self.internal_step(inputs.shaft_speed);
            let v_held = Vec4::from(self.state.e_dot);
            let saved = self.retries_coupling().then(|| self.before_retry());
            let (mut b, _) = self.balance_again(inputs, dt)?;
            if let (Some((false, _)), Some(saved)) = (self.last_coupling, saved) {
                // No step to halve: the balance again at the new inputs is solved once more,
                // its loop without the secant pairs of the last instants.
                self.retry_from(saved, true);
                self.state.coupling_memory = None;
                (b, _) = self.balance_again(inputs, dt)?;
            }
            // Reported as the internal steps are (the outputs stay those of the last step).
            if !b.converged {
                report.unconverged.push((self.state.time, b.residual));
            }
            if let Some((false, change)) = self.last_coupling {
                report.unconverged_coupling.push((self.state.time, change));
            }
            // The velocities jump with the inputs (held over the communication step): the
            // Adams–Bashforth history shifts with them, keeping its trend.
            let jump = Vec4::from(self.state.e_dot) - v_held;
            self.state.e_dot_prev = (Vec4::from(self.state.e_dot_prev) + jump).into();
            before = (b.gap.q_case, b.gap.p_loss(), b.gap.friction_force);
            self.state.needs_balance = false;
        }
        let (mut int_q, mut int_p, mut int_f) = (0.0, 0.0, 0.0);
        let t_end = self.state.time + h;
        let mut n_steps = 0;
        // A step whose pressure–deformation loop did not converge is taken again as a half
        // step (up to `coupling_halvings` times), and an adaptive step whose error estimate
        // exceeds `step_reject` times `step_tol` at the length the estimate asks for, both
        // from the state before it.
        let (mut halvings, mut halved) = (0, 0);
        let mut retry: Option<f64> = None;
        let mut rejections = 0;
        loop {
            // The inputs at the step's start (along their rates).
            let start = self.effective_inputs(&raw.ramped(rates, self.state.time - t0));
            let (dt, last) = match retry.take() {
                Some(dt) => (dt, false),
                None => self.next_step(self.state.phi, t_end - self.state.time, start.shaft_speed),
            };
            let adaptive = self.adaptive(start.shaft_speed);
            let retries =
                self.retries_coupling() && halvings < self.params.deformation.coupling_halvings;
            let rejects = adaptive && self.params.numerics.step_reject > 0.0;
            let mut before_step = (retries || rejects).then(|| (self.before_retry(), chamber_flow));
            let extent = self.extent(&start);
            let v_now = Vec4::from(self.state.e_dot);
            let history = self
                .adams_bashforth_ratio(&start, dt, self.state.dt_prev)
                .map(|r| (Vec4::from(self.state.e_dot_prev), r));
            // Adams–Bashforth over the last two balances (variable step: `v + r/2 (v -
            // v_prev)`, `r` the ratio of the steps), or explicit Euler.
            let v_step = match history {
                Some((v_prev, r)) => v_now + (v_now - v_prev) * (0.5 * r),
                None => v_now,
            };
            // The velocity correction (2.6; zero force with the other methods).
            let e_dot = v_step
                + ContactLaw::velocity_correction(
                    &Vec4::from(self.state.correction_force),
                    self.params.geometry.m_k,
                    dt,
                );
            self.state
                .axis
                .advance(extent.zeta_dc, extent.zeta_case, &e_dot, dt);
            let t_next = if last { t_end } else { self.state.time + dt };
            let end = raw.ramped(rates, t_next - t0);
            let step_inputs = self.advance_chamber(&start, &end, dt, &mut chamber_flow);
            let inputs = &step_inputs;
            self.state.phi += 0.5 * (start.shaft_speed + inputs.shaft_speed) * dt;
            self.state.time = t_next;
            // At standstill the step grows once the axis has settled.
            let standstill = inputs.shaft_speed <= 0.0;
            let motion = e_dot.iter().fold(0.0f64, |m, v| m.max(v.abs())) * dt;
            if standstill {
                // At speed again, the adaptive steps start afresh.
                (self.state.dt_prev, self.state.step_next) = (0.0, 0.0);
                self.state.standstill_step = if motion < SETTLED_MOTION {
                    self.doubled(self.state.standstill_step)
                } else {
                    0.0
                };
            }
            let dt_next = if standstill {
                self.internal_step(0.0).max(self.state.standstill_step)
            } else if adaptive {
                self.adaptive_step(inputs.shaft_speed)
            } else {
                self.internal_step(inputs.shaft_speed)
            };
            if adaptive {
                std::mem::swap(
                    &mut self.state.pressure_older,
                    &mut self.state.pressure_before,
                );
            }
            self.state.pressure_before.clone_from(&self.state.pressure);
            self.state.void_before.clone_from(&self.state.void_fraction);
            self.state
                .hd_leaves_before
                .clone_from(&self.state.hd_leaves);
            self.state.dt_last = dt;
            let (b, inst) = self.balance(inputs, dt_next, Some(dt))?;
            let unconverged = matches!(self.last_coupling, Some((false, _)));
            let halve = unconverged && retries;
            if let Some((saved, flow)) = before_step.take_if(|_| halve) {
                self.retry_from(saved, true);
                self.counters.halved_steps += 1;
                chamber_flow = flow;
                halvings += 1;
                halved += 1;
                retry = Some(0.5 * dt);
                continue;
            }
            halvings = 0;
            if adaptive {
                let error = self.control_step(v_now, history, dt);
                let shortest = self.params.numerics.angle_step_min / inputs.shaft_speed;
                let reject = self.params.numerics.step_reject;
                // Not a step at the shortest length (or the last step of a communication
                // step stretched from it), which taken again would be the same step; and at most
                // `MAX_REJECTIONS` times in a row, whatever the estimate says.
                let rejected = reject > 0.0
                    && error > reject
                    && dt > shortest * (1.0 + STRETCH_LAST)
                    && rejections < MAX_REJECTIONS;
                if let Some((saved, flow)) = before_step.take_if(|_| rejected) {
                    // Taken again from the state before it, at the length its estimate asks
                    // (an unconverged loop of the step is not counted: the step is not kept).
                    let next = self.state.step_next;
                    self.retry_from(saved, unconverged);
                    self.state.step_next = next;
                    chamber_flow = flow;
                    self.counters.rejected_steps += 1;
                    halved += 1;
                    rejections += 1;
                    continue;
                }
            }
            rejections = 0;
            if !adaptive && !standstill {
                // The history of the next step (adaptive steps keep it in `control_step`).
                self.state.e_dot_prev = v_now.into();
                self.state.dt_prev = dt;
            }
            self.heat(inputs, &inst, dt, &mut report)?;
            // Trapezoidal integrals over the internal step.
            let now = (b.gap.q_case, b.gap.p_loss(), b.gap.friction_force);
            let q = 0.5 * (before.0 + now.0) * dt;
            let e = 0.5 * (before.1 + now.1) * dt;
            int_q += q;
            int_p += e;
            int_f += 0.5 * (before.2 + now.2) * dt;
            before = now;
            self.state.v_leak += q;
            self.state.e_loss += e;
            self.set_outputs(&b, &inst, dt);
            report.check(self.state.time, &b, &self.state.outputs, self.last_coupling);
            self.check_fluid_range(&b, &mut report);
            self.write_fields_if_due()?;
            self.counters.steps += 1;
            n_steps += 1;
            if last {
                break;
            }
            // The steps that replace steps taken again are not the work check's to refuse
            // (halves: at most `coupling_halvings` per step; shorter adaptive steps: down to
            // `angle_step_min`).
            let limit = self.params.numerics.max_internal_steps + halved;
            if n_steps >= limit {
                // At standstill the motion did not settle as the work check assumed.
                return Err(ParamError::new(
                    "communicationStepSize",
                    h,
                    format!(
                        "needs more than max_internal_steps = {limit} internal steps: at standstill the piston's axis still moves by {motion:.2e} m per step (settled below {SETTLED_MOTION:e} m), so the step cannot grow; split it into shorter steps or raise max_internal_steps"
                    ),
                )
                .into());
            }
        }
        let o = &mut self.state.outputs;
        (o.q_leak_mean, o.p_loss_mean, o.f_friction_mean) = (int_q / h, int_p / h, int_f / h);
        (o.q_hp_mean, o.q_lp_mean) = (chamber_flow.v_hp / h, chamber_flow.v_lp / h);
        o.p_displacement_mean = chamber_flow.work / h;
        report.count_into(o);
        if o.as_array().iter().any(|v| !v.is_finite()) {
            return Err(ModelError::NonFinite("outputs"));
        }
        report.internal_steps = n_steps;
        Ok(report)
    }
}

/// The displacement chamber of `params`, its oil at `t_dc`.
fn chamber_of<'a>(params: &'a Parameters, fluid: &'a Fluid, t_dc: f64) -> Chamber<'a> {
    Chamber {
        params: &params.chamber,
        geometry: &params.geometry,
        fluid,
        t_dc,
        p_floor: params.p_cav,
        p_ceiling: P_DC_MAX,
    }
}

/// The valve plate's port pressures of `inputs`.
fn ports_of(inputs: &Inputs) -> Ports {
    Ports {
        p_hp: inputs.p_hp,
        p_lp: inputs.p_lp,
    }
}

impl Outputs {
    /// All outputs, for checks that none is NaN.
    pub fn as_array(&self) -> [f64; 51 + 2 * SENSORS] {
        [
            self.f_friction,
            self.m_friction,
            self.q_leak,
            self.q_leak_dc,
            self.p_loss,
            self.p_loss_mech,
            self.p_loss_vol,
            self.q_leak_mean,
            self.p_loss_mean,
            self.f_friction_mean,
            self.v_leak,
            self.e_loss,
            self.h_min_film,
            self.p_max_film,
            self.e_dc_x,
            self.e_dc_y,
            self.e_case_x,
            self.e_case_y,
            self.f_correction_ratio,
            self.shaft_angle,
            self.l_gap,
            self.f_side,
            self.balance_residual,
            self.deformation_max,
            self.penetrating_steps,
            self.overloaded_steps,
            self.unconverged_coupling_steps,
            self.h_min_rigid,
            self.unconverged_balance_steps,
            self.f_correction,
            self.t_leak,
            self.t_film_max,
            self.t_film_mean,
            self.t_piston_max,
            self.t_bore_max,
            self.q_heat_piston,
            self.q_heat_bore,
            self.p_dissipation,
            self.thermal_change,
            self.p_sensor[0],
            self.p_sensor[1],
            self.p_sensor[2],
            self.p_film_sensor[0],
            self.p_film_sensor[1],
            self.p_film_sensor[2],
            self.p_chamber,
            self.q_hp,
            self.q_lp,
            self.q_hp_mean,
            self.q_lp_mean,
            self.v_chamber,
            self.p_displacement,
            self.p_displacement_mean,
            self.hd_patches,
            self.hd_refined_cells,
            self.hd_support,
            self.hd_unsettled,
        ]
    }
}
