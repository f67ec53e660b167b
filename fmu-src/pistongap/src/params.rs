//! Parameters of one piston–bore pair, with the reference pump of `reference-pump.md` as
//! defaults. Names follow the input format pump engineers know (`d_B`, `l_KG`, ...); all
//! values are SI.

use crate::error::ParamError;
pub use crate::motion::chamber::{ChamberModel, ChamberParams};
use crate::sensors::SENSORS;
pub use crate::sensors::SensorParams;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Machine geometry and masses (reference-pump.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// Pitch diameter of the pistons in the block, m.
    pub d_b: f64,
    /// Piston diameter, m.
    pub d_k: f64,
    /// Bore (bushing) diameter, m.
    pub d_z: f64,
    /// Piston length, flat end to ball centre, m.
    pub l_k: f64,
    /// Piston gap surface length, measured from the flat end, m. The chamfer (`l_ch`) lies
    /// inside it, at the flat end; the cylindrical part spans `[l_ch, l_KG]` from the flat
    /// end. This reading reproduces the figures of reference-pump.md (gap 34.1 → 27.1 mm,
    /// entry into the bushing at 109.5°).
    pub l_kg: f64,
    /// Chamfer length at the piston's flat end, m.
    pub l_ch: f64,
    /// Bushing length, m.
    pub l_f: f64,
    /// Block top face to start of the bushing, m.
    pub l_e: f64,
    /// Piston flat end at ODC to the bottom of the chamber, m.
    pub l_z0: f64,
    /// Cylinder block length, m.
    pub length_b: f64,
    /// Kidney canal length (block bottom face to the chamber bottom), m.
    pub length_canal_b: f64,
    /// Ball centre to the centre of mass of piston and slipper, m.
    pub l_sk: f64,
    /// Mass of the piston/slipper assembly, kg.
    pub m_k: f64,
    /// Ball centre to the slipper running face, m.
    pub l_g: f64,
    /// Slipper sealing land outer diameter, m.
    pub d_out_g: f64,
    /// Slipper sealing land inner diameter, m.
    pub d_in_g: f64,
    /// Piston spin relative to the bore per shaft revolution, 1.
    pub speed_k: f64,
}

impl Geometry {
    /// Piston radius `R_K`, m.
    pub fn r_k(&self) -> f64 {
        0.5 * self.d_k
    }
    /// Pitch radius `R_B`, m.
    pub fn r_b(&self) -> f64 {
        0.5 * self.d_b
    }
    /// Radial clearance `R_Z - R_K`, m.
    pub fn clearance(&self) -> f64 {
        0.5 * (self.d_z - self.d_k)
    }
}

impl Default for Geometry {
    fn default() -> Self {
        Self {
            d_b: 84.16e-3,
            d_k: 19.464e-3,
            d_z: 19.504e-3,
            l_k: 62.0e-3,
            l_kg: 51.62e-3,
            l_ch: 1.17e-3,
            l_f: 34.1e-3,
            l_e: 0.5e-3,
            l_z0: 21.358e-3,
            length_b: 69.44e-3,
            length_canal_b: 9.95e-3,
            l_sk: 26.022e-3,
            m_k: 103.117e-3,
            l_g: 5.24e-3,
            d_out_g: 27.0e-3,
            d_in_g: 9.0e-3,
            speed_k: 1.0,
        }
    }
}

/// Elastic constants of piston (`K`) and bushing (`B`, `Z` in the thesis).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Materials {
    pub e_k: f64,
    pub nu_k: f64,
    pub e_b: f64,
    pub nu_b: f64,
}

impl Materials {
    /// Equivalent modulus `E' = 1 / ((1 - nu_K²)/E_K + (1 - nu_Z²)/E_Z)` (thesis 2.4).
    pub fn e_equivalent(&self) -> f64 {
        1.0 / ((1.0 - self.nu_k * self.nu_k) / self.e_k + (1.0 - self.nu_b * self.nu_b) / self.e_b)
    }
}

impl Default for Materials {
    fn default() -> Self {
        Self {
            e_k: 210e9,
            nu_k: 0.27,
            e_b: 130e9,
            nu_b: 0.32,
        }
    }
}

/// Which fluid-property model the gap uses (physics.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FluidModel {
    /// Constant `mu`, `rho`, `K`.
    Constant,
    /// Roelands viscosity and Dowson–Higginson density with a thermal term.
    RoelandsDowsonHigginson,
    /// A (p, T) table to 137.8 MPa blending into Roelands / Dowson–Higginson above it.
    Tabulated,
}

impl FluidParams {
    /// The correlations (the Roelands–Dowson–Higginson model, and the reference oil's table
    /// sampled from them) must give, at `T_film`, a liquid's viscosity at ambient pressure
    /// (`fluid::MU_RANGE` up to `fluid::MU_AMBIENT_MAX`), one the film can be solved with at
    /// the largest chamber pressure (up to `MU_RANGE`'s top), and a positive density.
    pub fn check_viscosity(&self) -> Result<(), ParamError> {
        if self.model == FluidModel::Constant {
            return Ok(());
        }
        let (lo, hi) = crate::fluid::MU_RANGE;
        let t = self.t_film;
        let ambient = crate::fluid::correlations(self, crate::fluid::P_ATM, t);
        let hi_ambient = crate::fluid::MU_AMBIENT_MAX;
        if !(lo..=hi_ambient).contains(&ambient.mu) {
            return Err(ParamError::new(
                "roelands_G0",
                self.roelands_g0,
                format!(
                    "gives a viscosity of {:.3e} Pa·s at ambient pressure and T_film = {t} K, outside {lo:e} … {hi_ambient} Pa·s",
                    ambient.mu
                ),
            ));
        }
        let top = crate::fluid::correlations(self, 1e9, t).mu;
        if top.is_nan() || top > hi {
            return Err(ParamError::new(
                "roelands_Z",
                self.roelands_z,
                format!(
                    "gives a viscosity of {top:.3e} Pa·s at 1 GPa and T_film = {t} K, above {hi:e} Pa·s"
                ),
            ));
        }
        if ambient.rho.is_nan() || ambient.rho <= 0.0 {
            return Err(ParamError::new(
                "c_rho_T",
                self.c_rho_t,
                format!("gives a density of {} kg/m³ at T_film = {t} K", ambient.rho),
            ));
        }
        Ok(())
    }
}

/// Oil properties.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FluidParams {
    pub model: FluidModel,
    /// Dynamic viscosity of the constant-property fluid, Pa·s.
    pub mu_const: f64,
    /// Density of the constant-property fluid, kg/m³.
    pub rho_const: f64,
    /// Bulk modulus of the constant-property fluid, Pa.
    pub k_const: f64,
    /// Film temperature, K (the gap is isothermal until the thermal model lands).
    pub t_film: f64,
    /// Roelands constants `G0`, `S0`, `Z` (physics.md §5).
    pub roelands_g0: f64,
    pub roelands_s0: f64,
    pub roelands_z: f64,
    /// Density at ambient pressure and `t_ref`, kg/m³, and its temperature coefficient.
    pub rho0: f64,
    pub c_rho_t: f64,
    /// Reference temperature of `rho0`, K.
    pub t_ref: f64,
}

impl Default for FluidParams {
    fn default() -> Self {
        Self {
            model: FluidModel::Constant,
            // ISO VG 32 at about 50 °C (Roelands with the constants below gives 18.5 mPa·s).
            mu_const: 0.0185,
            rho_const: 871.0,
            k_const: 1.586e9,
            t_film: 323.15,
            roelands_g0: 3.6,
            roelands_s0: 1.2,
            roelands_z: 0.6,
            rho0: 871.0,
            c_rho_t: -0.6,
            t_ref: 288.15,
        }
    }
}

/// Terms of the Reynolds equation beyond the rigid-film form, each behind a switch so that
/// the thesis' model variants (incompressible, no EHD squeeze, ...) are settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReynoldsTerms {
    /// `h drho/dt`, by a backward difference of the pressure over the internal step (off: the
    /// incompressible variant).
    pub compressibility: bool,
    /// `-U · grad(h_K)` of features fixed to the piston surface (needs `Film::moving`).
    pub translational_squeeze: bool,
    /// `rho dh/dt` of the elastic deformation (needs `Film::rate`).
    pub ehd_squeeze: bool,
    /// Shang's simplified form (thesis 6.1–6.2): the film's change over the step by
    /// differences, `(h_now - h_prev) / dt`, for the part fixed to the piston too (its value
    /// one step back is the current one a distance `U dt` upstream), instead of `-U · grad h_K`.
    /// The rigid squeeze and the deformation rate are differences over the step already. Steady
    /// solves (no step) keep the gradient form.
    #[serde(default)]
    pub shang_form: bool,
}

impl Default for ReynoldsTerms {
    fn default() -> Self {
        Self {
            compressibility: true,
            translational_squeeze: true,
            ehd_squeeze: true,
            shang_form: false,
        }
    }
}

/// Elastic deformation of the bushing and the piston: influence matrices of a tube
/// around the bore whose outer surface is held, and of the hollow piston held at its ball.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeformationParams {
    pub enabled: bool,
    /// Outer diameter of the elastic tube, m: by default the distance between neighbouring
    /// bore centres (the web of the block around the bore), with the bushing's material.
    pub d_outer: f64,
    /// Rings of surface cells along the bushing, and element layers through the wall.
    pub n_axial: usize,
    pub n_radial: usize,
    /// The piston's deformation too (with `enabled`).
    #[serde(default = "yes")]
    pub piston: bool,
    /// The thesis' variant that counts the piston's pressure deformation in `h_K`: it slides
    /// past the grid with the piston surface (translational squeeze `-rho U · grad`).
    #[serde(default)]
    pub piston_in_h_k: bool,
    /// How the bushing is supported: the tube with its outer surface held, the block sector
    /// meshed by the program, or a meshed body (its mesh is given to
    /// [`crate::PistonGapModel::with_bushing_mesh`]).
    #[serde(default)]
    pub bushing_support: BushingSupport,
    /// Where the pressures of the neighbouring chambers come from (a meshed block loads its
    /// neighbouring bores with them).
    #[serde(default)]
    pub neighbours: NeighbourPressure,
    /// Inner bore diameter of the hollow piston, m (the reference data do not give it; a
    /// small bore approximates a solid piston).
    #[serde(default = "piston_bore")]
    pub d_piston_bore: f64,
    /// Rings of surface cells along the piston (flat end to ball centre, `l_K`).
    #[serde(default = "piston_rings")]
    pub n_axial_piston: usize,
    /// Relaxation of the plain step of the pressure–deformation loop's Anderson acceleration
    /// (0.2: the fewest unconverged instants of the reference revolution among 0.1, 0.2,
    /// 0.5), its tolerance on the change of the deformation, m (3 nm: from 0.1 to 10 nm the
    /// reference revolution's mean leakage and loss stay within 0.06 % at 35 × 25, iterative
    /// correction, held tube), and its iterations.
    pub relaxation: f64,
    pub tol: f64,
    pub max_iter: usize,
    /// How often an internal step whose loop did not converge is taken again as a half step
    /// (from the state before it; 0: never, the step goes on with the loop's best iterate).
    #[serde(default = "coupling_halvings")]
    pub coupling_halvings: usize,
    /// With deformation, the collapsed-cell form (thesis 3.3: below `h_min` the gradient
    /// terms of `h` and the squeeze vanish) fades into the open form linearly over
    /// `collapse_band * h_min` above `h_min` instead of switching at `h_min` (0: the sharp
    /// switch, which the rigid model always uses). The sharp switch makes the loop's map
    /// discontinuous at cells that touch (collapsed: the neighbours' contact pressure opens
    /// them; just open: the wedge cavitates them and they close), so that no fixed point
    /// exists there: 13 % of the reference revolution's instants stopped unconverged, 1.4 %
    /// with 3. The band takes part of the thinnest films' wedge away: the rigid reference
    /// revolution with it loses 0.3 % more power at 35 × 25, 4.3 % at 70 × 50.
    #[serde(default = "collapse_band")]
    pub collapse_band: f64,
    /// A meshed bushing's (block sector's) influence matrix is kept and applied as a
    /// hierarchical low-rank matrix with this relative Frobenius error against the dense one
    /// (0: dense).
    #[serde(default = "influence_tol")]
    pub influence_tol: f64,
}

/// The bushing's support in the deformation model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum BushingSupport {
    /// A tube out to `d_outer` whose outer surface is held.
    #[default]
    HeldTube,
    /// A meshed body (Gmsh MSH 4.1 with the groups of [`crate::solids::mesh_influence`]).
    Mesh,
    /// The cylinder block's sector around the bore with its two neighbours, meshed by the
    /// program ([`crate::solids::block_mesh::BlockSector::for_grid`]; bottom face and cut faces
    /// held).
    BlockSector,
}

/// The pressures of the two neighbouring displacement chambers (thesis §3.4), which deform
/// the block around the reference bore (a meshed block only; the tubes have no neighbours).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum NeighbourPressure {
    /// This piston's own chamber pressure one pitch angle (`360°/9`) ahead and behind in
    /// shaft angle, from its history over the last revolution: exact in periodic operation.
    /// Until the history covers an angle, the current chamber pressure stands in for it.
    #[default]
    History,
    /// The inputs `p_DC_lead` and `p_DC_trail` (a whole-pump model connects its chambers).
    Inputs,
    /// Both at this chamber's current pressure (Pelosi's model: all chambers at the
    /// reference bore's pressure).
    Own,
}

fn coupling_halvings() -> usize {
    6
}

fn collapse_band() -> f64 {
    3.0
}
fn influence_tol() -> f64 {
    1e-4
}
fn yes() -> bool {
    true
}
fn piston_bore() -> f64 {
    6e-3
}
fn piston_rings() -> usize {
    36
}

impl Default for DeformationParams {
    fn default() -> Self {
        Self {
            enabled: false,
            d_outer: 28.8e-3,
            n_axial: 20,
            n_radial: 2,
            piston: true,
            piston_in_h_k: false,
            bushing_support: BushingSupport::HeldTube,
            neighbours: NeighbourPressure::History,
            d_piston_bore: piston_bore(),
            n_axial_piston: piston_rings(),
            relaxation: 0.2,
            collapse_band: collapse_band(),
            coupling_halvings: coupling_halvings(),
            influence_tol: influence_tol(),
            tol: 3e-9,
            max_iter: 40,
        }
    }
}

/// How the film's temperature is found (physics.md §6, [`crate::thermal::film`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum FilmEnergy {
    /// The isothermal film at `T_film`.
    #[default]
    Off,
    /// One temperature per cell, the film's mean, with the wall heat of the profile its own
    /// sources give.
    Averaged,
    /// `ThermalParams::layers` finite-volume layers across the film.
    Resolved,
}

/// Where the chamber pressure of `thermal_settle`'s revolutions comes from, where the chamber
/// pressure is an input (`chamber = input`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum SettleChamber {
    /// Built up by the piston's displacement through the valve plate's ports at the start's
    /// `p_HP` and `p_LP` (the chamber model of `chamber = build_up`): the operating point's
    /// periodic pressure.
    #[default]
    Ports,
    /// `p_DC` held at its start value (a steady chamber pressure).
    Held,
}

/// Heat in the film and the solids (physics.md §6): the energy equation of the film, steady
/// conduction in the piston and the bushing, quasi-steady coupling once per revolution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThermalParams {
    pub film_energy: FilmEnergy,
    /// Layers across the film of the resolved form.
    pub layers: usize,
    /// Thermal conductivity (W/(m K)) and specific heat capacity (J/(kg K)) of the oil.
    pub lambda_oil: f64,
    pub c_p_oil: f64,
    /// Thermal conductivity of the piston's steel and of the bushing, W/(m K).
    pub lambda_piston: f64,
    pub lambda_bushing: f64,
    /// Convection coefficients on the surfaces in the chamber oil and in the case oil,
    /// W/(m² K).
    pub alpha_dc: f64,
    pub alpha_case: f64,
    /// Thermal deformation of both bodies into the film (the piston's part moves with it).
    /// Off by default: with the rigid film the revolutions do not settle with it; with the
    /// deforming bodies and the iterative correction they do (docs/decisions.md).
    pub deformation: bool,
    /// Expansion coefficients of the piston and of the bore, 1/K (the bore's: a bronze
    /// bushing pressed into a steel block follows the block, so steel's), and the temperature
    /// at which `d_K` and `d_Z` are their sizes, K.
    pub expansion_piston: f64,
    pub expansion_bushing: f64,
    pub t_assembly: f64,
    /// Relaxation of the plain step of the revolutions' Anderson acceleration of the wall
    /// temperatures (1: the new field).
    pub relaxation: f64,
    /// Each update solves the bodies' common warming through the film at once (their means
    /// on the film's side, [`crate::thermal::Thermal`]); off: the plain revolution map, in
    /// which each body sees the other's last temperature (slower, and the block sector's walls
    /// swing; for comparison). The same settled state either way.
    #[serde(default = "common_mode")]
    pub common_mode: bool,
    /// Largest change of a temperature in the film's last sweep at convergence, K, and the
    /// most sweeps.
    pub film_tol: f64,
    pub film_max_sweeps: usize,
    /// Initialisation runs revolutions at the start inputs until the solids' temperatures
    /// change by less than `settle_tol` (K) per revolution, at most `settle_revolutions`.
    pub settle: bool,
    pub settle_tol: f64,
    pub settle_revolutions: usize,
    /// Where the settling revolutions' chamber pressure comes from with `chamber = input`.
    #[serde(default)]
    pub settle_chamber: SettleChamber,
}

impl Default for ThermalParams {
    fn default() -> Self {
        Self {
            film_energy: FilmEnergy::Off,
            layers: 10,
            lambda_oil: 0.13,
            c_p_oil: 1880.0,
            // Steel; a bronze bushing.
            lambda_piston: 46.0,
            lambda_bushing: 60.0,
            alpha_dc: 3000.0,
            alpha_case: 2000.0,
            deformation: false,
            expansion_piston: 1.2e-5,
            expansion_bushing: 1.2e-5,
            t_assembly: 293.15,
            relaxation: 1.0,
            common_mode: true,
            film_tol: 1e-3,
            film_max_sweeps: 400,
            settle: false,
            settle_tol: 0.5,
            settle_revolutions: 40,
            settle_chamber: SettleChamber::Ports,
        }
    }
}

impl ThermalParams {
    pub fn enabled(&self) -> bool {
        self.film_energy != FilmEnergy::Off
    }

    fn validate(&self) -> Result<(), ParamError> {
        for (name, v) in [
            ("lambda_oil", self.lambda_oil),
            ("c_p_oil", self.c_p_oil),
            ("lambda_piston", self.lambda_piston),
            ("lambda_bushing", self.lambda_bushing),
            ("film_energy_tol", self.film_tol),
            ("thermal_settle_tol", self.settle_tol),
        ] {
            positive(name, v)?;
        }
        in_range("alpha_DC", self.alpha_dc, 0.0, 1e6)?;
        in_range("expansion_piston", self.expansion_piston, 0.0, 1e-3)?;
        in_range("expansion_bushing", self.expansion_bushing, 0.0, 1e-3)?;
        in_range("T_assembly", self.t_assembly, 200.0, 500.0)?;
        in_range("alpha_case", self.alpha_case, 0.0, 1e6)?;
        if self.enabled() && self.alpha_dc + self.alpha_case <= 0.0 {
            return Err(ParamError::new(
                "alpha_case",
                self.alpha_case,
                "with alpha_DC = 0 too, no surface gives heat to the oil and the solids' temperature is undetermined",
            ));
        }
        in_range("thermal_relaxation", self.relaxation, 1e-3, 1.0)?;
        in_range("film_layers", self.layers as f64, 2.0, 64.0)?;
        in_range(
            "film_energy_max_sweeps",
            self.film_max_sweeps as f64,
            1.0,
            1e5,
        )?;
        in_range(
            "thermal_settle_revolutions",
            self.settle_revolutions as f64,
            1.0,
            1e4,
        )?;
        Ok(())
    }
}

/// What computes the outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ModelMode {
    /// The model: film, balance, solids, heat.
    #[default]
    Full,
    /// The outputs interpolated from a map of settled operating points ([`crate::map`]):
    /// friction, friction torque, leakage and losses only.
    Map,
}

/// How film collapse is prevented (physics.md §10, thesis 2.2–2.6, 3.8–3.9): the correction
/// stress `sigma = C (h_min - h)` of the cells thinner than `h_min`, `C = 2 E'/R_K` (2.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CorrectionMethod {
    /// The stress of the end-of-step film inside the force balance (implicit in the axis
    /// velocities): a penalty the solids do not feel.
    #[default]
    Linear,
    /// Pelosi's velocity correction (2.6): the balance without contact, then the axis moved
    /// by `F_c dt^2 / (2 m_K)` on top of its velocity (cheap; breaks mass conservation).
    Velocity,
    /// The contact stress `sigma >= 0` (3.8–3.9) that keeps the deformed film nowhere thinner
    /// than `h_min` by more than `ContactParams::tol`, solved exactly at every iterate of the
    /// pressure–deformation loop (the limit of the thesis' update by `C (h_min - h)`); it
    /// loads both bodies with the film pressure and enters the balance as a given force; the
    /// piston then moves explicitly. Needs deformation.
    Iterative,
}

/// The correction (contact) stress.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactParams {
    pub method: CorrectionMethod,
    /// `C` over the thesis' `2 E'/R_K` (2.3): below 1 for thin walls (thesis §3.5.1). The
    /// iterative method solves the contact exactly and does not use it.
    pub stiffness_scale: f64,
    /// Iterative method: how far the deformed film may stay below `h_min`, m.
    pub tol: f64,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            method: CorrectionMethod::Linear,
            stiffness_scale: 1.0,
            tol: 1e-8,
        }
    }
}

/// How the force balance is solved (physics.md §10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum BalanceSolver {
    /// Newton with the exact Jacobian of the current cavitation piece and a backtracking line
    /// search; where its step fails (a singular Jacobian: every cell on the cavitation floor),
    /// one step of the line-search method.
    #[default]
    Newton,
    /// Mizell's method (thesis 6.4–6.6): along the net force, the velocity change that
    /// minimises `|dF|`, then a new direction, until `|dF|` is below the tolerance.
    LineSearch,
}

/// How the internal time steps are chosen (physics.md §10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TimeStepping {
    /// Fixed shaft-angle steps (`angle_step`, `angle_step_dead_centre` within
    /// `dead_centre_zone` of the dead centres).
    #[default]
    Fixed,
    /// Steps that follow an estimate of the local error of the axis motion: the next balance
    /// tells how far the velocity left the straight line of the last two (the difference of
    /// the Adams–Bashforth and the trapezoidal step, Milne's device), and the next step is the
    /// one that holds that error at `step_tol`, between `angle_step_min` and
    /// `angle_step_max`.
    Adaptive,
}

/// How an internal step moves the piston's axis from the balances' velocities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum AxisScheme {
    /// Euler with fixed steps, Adams–Bashforth with adaptive ones.
    #[default]
    Auto,
    /// Second-order Adams–Bashforth over the last two balances' velocities (variable step:
    /// `v + r/2 (v - v_prev)`, `r` the ratio of the step to the one before); the first step
    /// after a start or a standstill is Euler's. Its region of stability is half Euler's:
    /// with fixed steps it suits rigid runs, not the heat model's settling (docs/decisions.md).
    AdamsBashforth,
    /// Explicit Euler with the last balance's velocities (thesis §2.1.4): first order.
    Euler,
}

/// Grid size from which `PressureSolverKind::Auto` uses multigrid: one revolution of the
/// reference pump takes as long with both solvers at 35 × 25 = 875 cells, half as long with
/// multigrid at 70 × 50 and a quarter at 140 × 100.
pub const AUTO_MULTIGRID_CELLS: usize = 1000;

/// `PressureSolverKind::Auto` keeps the direct solver for grids with fewer cells than this on
/// a side: they cannot be coarsened along it, and multigrid degenerates into smoothing (a
/// 4096 × 4 grid took minutes per step with it, 0.2 s with the direct solver).
pub const AUTO_MULTIGRID_SIDE: usize = 8;

/// How the linear systems of the pressure equation are solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PressureSolverKind {
    /// Direct below [`AUTO_MULTIGRID_CELLS`] cells, multigrid from there on (the measured
    /// crossover of one revolution of the reference pump), except on grids with fewer than
    /// [`AUTO_MULTIGRID_SIDE`] cells on a side.
    Auto,
    /// Sparse Cholesky factorisation: exact to round-off, cost growing like N^1.5.
    Direct,
    /// Multigrid-preconditioned conjugate gradients to `pressure_tol`, cost growing like N.
    Multigrid,
}

/// When a multigrid pressure solve has converged (`pressure_tol` is the bound of either).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PressureStop {
    /// The row-scaled residual (the largest Jacobi correction over the largest pressure):
    /// underestimates the error of smooth modes by up to about `2 (n_axial / pi)²`.
    Residual,
    /// The estimated pressure error (max-norm, over the largest pressure), from the
    /// contraction of the conjugate-gradient corrections ([`crate::film::multigrid::Stop::Error`]).
    #[default]
    Error,
}

/// Numerics of the gap solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Numerics {
    pub n_circ: usize,
    pub n_axial: usize,
    /// Internal shaft-angle step, rad.
    pub angle_step: f64,
    /// Internal shaft-angle step near the dead centres, rad (reference-pump.md: 0.1°), where
    /// the chamber pressure switches and the piston reverses.
    pub angle_step_dead_centre: f64,
    /// Half-width of the zones around ODC and IDC with the finer step, rad.
    pub dead_centre_zone: f64,
    /// Largest internal time step, s (the step at standstill and at low speed).
    pub time_step_max: f64,
    /// Force-balance tolerance, relative to the external load.
    pub newton_tol: f64,
    /// Most iterations of one balance (Newton steps or line-search directions).
    pub newton_max_iter: usize,
    #[serde(default)]
    pub balance_solver: BalanceSolver,
    /// Most internal steps of one communication step: a longer step is refused at once, so
    /// that no call runs unbounded.
    #[serde(default = "max_internal_steps")]
    pub max_internal_steps: usize,
    /// Most memory an instance may plan for, MiB: a grid whose estimate
    /// ([`Parameters::memory_estimate`]) exceeds it is refused.
    #[serde(default = "memory_limit")]
    pub memory_limit_mib: usize,
    /// Velocity perturbation of the finite-difference Jacobian, m/s.
    pub delta_v: f64,
    pub pressure_solver: PressureSolverKind,
    /// Bound of the multigrid pressure solves' `pressure_stop` measure.
    pub pressure_tol: f64,
    #[serde(default)]
    pub pressure_stop: PressureStop,
    /// Newton balances start from the Jacobian of the last one (Broyden-updated).
    #[serde(default = "reuse_jacobian")]
    pub reuse_jacobian: bool,
    #[serde(default)]
    pub time_stepping: TimeStepping,
    #[serde(default)]
    pub axis_scheme: AxisScheme,
    /// Adaptive steps: the local error of the axis position per internal step they hold, m.
    #[serde(default = "step_tol")]
    pub step_tol: f64,
    /// Adaptive steps: a step whose error estimate exceeds this multiple of `step_tol` is
    /// taken again, from the state before it, at the length the estimate asks for (0: every
    /// step is kept, its error shortening the next one).
    #[serde(default = "step_reject")]
    pub step_reject: f64,
    /// Adaptive steps: the shortest and the longest shaft-angle step, rad.
    #[serde(default = "angle_step_min")]
    pub angle_step_min: f64,
    #[serde(default = "angle_step_max")]
    pub angle_step_max: f64,
}

fn common_mode() -> bool {
    true
}

fn reuse_jacobian() -> bool {
    true
}

fn step_reject() -> f64 {
    2.0
}

fn step_tol() -> f64 {
    0.5e-9
}

fn angle_step_min() -> f64 {
    0.1_f64.to_radians()
}

fn angle_step_max() -> f64 {
    2_f64.to_radians()
}

impl Default for Numerics {
    fn default() -> Self {
        Self {
            n_circ: 70,
            n_axial: 50,
            angle_step: 0.25_f64.to_radians(),
            angle_step_dead_centre: 0.1_f64.to_radians(),
            dead_centre_zone: 10_f64.to_radians(),
            time_step_max: 1e-4,
            newton_tol: 0.01,
            newton_max_iter: 20,
            balance_solver: BalanceSolver::Newton,
            max_internal_steps: max_internal_steps(),
            memory_limit_mib: memory_limit(),
            delta_v: 1e-6,
            pressure_solver: PressureSolverKind::Auto,
            pressure_tol: 1e-5,
            pressure_stop: PressureStop::Error,
            reuse_jacobian: reuse_jacobian(),
            time_stepping: TimeStepping::Fixed,
            axis_scheme: AxisScheme::Auto,
            step_tol: step_tol(),
            step_reject: step_reject(),
            angle_step_min: angle_step_min(),
            angle_step_max: angle_step_max(),
        }
    }
}

fn memory_limit() -> usize {
    8192
}

/// Bytes per fluid cell of an instance (fields, operator, multigrid hierarchy, solver
/// buffers), and the fixed part: measured on the rigid model from 70 × 50 to 560 × 400 cells
/// (603 B per cell and 3.8 MB), with a margin.
const BYTES_PER_CELL: f64 = 650.0;
const BYTES_FIXED: f64 = 8e6;

fn max_internal_steps() -> usize {
    20_000
}

/// Everything that defines one piston–bore pair and how it is solved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Parameters {
    pub terms: ReynoldsTerms,
    pub deformation: DeformationParams,
    pub geometry: Geometry,
    pub materials: Materials,
    pub fluid: FluidParams,
    pub numerics: Numerics,
    /// Case pressure (absolute), Pa.
    pub p_case: f64,
    /// Cavitation pressure, the floor of the film pressure (absolute), Pa.
    pub p_cav: f64,
    /// Whether the cavitation floor is applied (off only for validation).
    pub cavitation: bool,
    /// Mass-conserving (JFO) cavitation instead of the Swift–Stieber floor: the void fraction
    /// is part of the state, the film ruptures and reforms conserving oil (direct solver only).
    #[serde(default)]
    pub mass_conserving: bool,
    /// Minimum film (surface roughness), m.
    pub h_min: f64,
    /// The correction stress below `h_min`.
    #[serde(default)]
    pub contact: ContactParams,
    /// Largest swash angle accepted as input, rad.
    pub beta_max: f64,
    /// Shaft angle at the start, rad (0 = ODC).
    pub phi0: f64,
    /// Slipper friction on the swash plate included in the loads.
    pub slipper_friction: bool,
    /// Slipper film thickness of the Couette estimate of `F_TG`, m.
    pub h_g: f64,
    /// Output, not physics: the shaft angle between two writes of the gap's fields (VTK
    /// files, [`crate::fields`]), rad; 0 writes none.
    #[serde(default)]
    pub fields_every: f64,
    /// Heat in the film and the solids.
    #[serde(default)]
    pub thermal: ThermalParams,
    /// Pressure sensors behind capillary holes in the bore (outputs only).
    #[serde(default)]
    pub sensors: SensorParams,
    /// The model, or the map of settled operating points.
    #[serde(default)]
    pub model_mode: ModelMode,
    /// The displacement chamber: its pressure an input, or built up by the valve plate.
    #[serde(default)]
    pub chamber: ChamberParams,
    /// The high-definition model.
    #[serde(default)]
    pub hd: HdParams,
}

/// The high-definition model (physics.md §11, thesis ch. 5–6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum HdModel {
    /// The standard model alone.
    #[default]
    Off,
    /// The thesis' ch. 5 patch analysis alongside the standard model, at the end of every
    /// communication step ([`crate::hd::analysis`]): each patch's film resolved on refined
    /// cells with the half-space, its offset lowered until it carries the patch's load or
    /// collapses. The standard model's motion is not changed by it.
    Analysis,
    /// The thesis' ch. 6 model: where the film is thinner than `3 h_min`, the pressure solved
    /// again on the adaptive levels at every evaluation of the force balance, and the forces,
    /// leakage and deformation of the refined pressure ([`crate::hd::integrated`]).
    Integrated,
}

/// The high-definition model's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HdParams {
    pub model: HdModel,
    /// Most levels of refinement of a patch's box beyond the standard cells (each halves
    /// the cells' sides where the film is non-uniform).
    pub levels: usize,
    /// A cell is refined where the film's non-uniformity `U_h` to a neighbour exceeds this
    /// (the thesis' 0.3).
    #[serde(default = "hd_threshold")]
    pub threshold: f64,
    /// The integrated model: the refined leaves' surfaces deformed by the half-space under
    /// the pressure they add to the standard cells' (the whole pressure with rigid standard
    /// surfaces), pressure and deformation solved together; off: rigid leaves on the
    /// standard surfaces.
    #[serde(default)]
    pub half_space: bool,
}

fn hd_threshold() -> f64 {
    crate::hd::levels::THRESHOLD
}

/// The most levels of the patch analysis (the thesis' five).
pub const HD_MAX_LEVELS: usize = crate::hd::levels::MAX_LEVELS;

impl Default for HdParams {
    fn default() -> Self {
        Self {
            model: HdModel::Off,
            levels: 3,
            threshold: hd_threshold(),
            half_space: false,
        }
    }
}

impl HdParams {
    fn validate(&self) -> Result<(), ParamError> {
        if !(1..=HD_MAX_LEVELS).contains(&self.levels) {
            return Err(ParamError::new(
                "hd_levels",
                self.levels as f64,
                format!("must be 1 to {HD_MAX_LEVELS}"),
            ));
        }
        in_range("hd_threshold", self.threshold, 1e-3, 0.99)
    }
}

impl Default for Parameters {
    fn default() -> Self {
        Self {
            terms: ReynoldsTerms::default(),
            deformation: DeformationParams::default(),
            geometry: Geometry::default(),
            materials: Materials::default(),
            fluid: FluidParams::default(),
            numerics: Numerics::default(),
            p_case: 1e5,
            p_cav: 0.2e5,
            cavitation: true,
            mass_conserving: false,
            h_min: 0.1e-6,
            contact: ContactParams::default(),
            beta_max: 14f64.to_radians(),
            phi0: 0.0,
            slipper_friction: true,
            h_g: 10e-6,
            fields_every: 0.0,
            thermal: ThermalParams::default(),
            sensors: SensorParams::default(),
            model_mode: ModelMode::Full,
            chamber: ChamberParams::default(),
            hd: HdParams::default(),
        }
    }
}

pub(crate) fn positive(name: &'static str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(name, v, "must be finite and > 0"))
    }
}

/// `Ok` if `v` is finite and in `[lo, hi]`, else an error naming the variable and the value.
pub(crate) fn in_range(name: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), ParamError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ParamError::new(
            name,
            v,
            format!("must lie in [{lo}, {hi}]"),
        ))
    }
}

impl Default for SensorParams {
    fn default() -> Self {
        Self::reference(Geometry::default().l_f)
    }
}

/// The sensors' positions (from the bushing's chamber end; a hole beyond its case end sees the
/// case) and their sizes.
fn validate_sensors(s: &SensorParams) -> Result<(), ParamError> {
    const Z: [&str; SENSORS] = ["z_sensor_1", "z_sensor_2", "z_sensor_3"];
    const ANGLE: [&str; SENSORS] = ["angle_sensor_1", "angle_sensor_2", "angle_sensor_3"];
    for k in 0..SENSORS {
        in_range(Z[k], s.z[k], 0.0, 1.0)?;
        in_range(ANGLE[k], s.angle[k], 0.0, TAU)?;
    }
    positive("V_sensor", s.volume)?;
    positive("R_sensor_hole", s.r_hole)?;
    if !(s.r_land > s.r_hole && s.r_land.is_finite()) {
        return Err(ParamError::new(
            "R_sensor_land",
            s.r_land,
            format!(
                "must exceed R_sensor_hole = {} m (the land lies around the hole)",
                s.r_hole
            ),
        ));
    }
    Ok(())
}

/// `influence_tol`: 0 (dense) or in `[MIN_TOL, 0.1]`, the compressed form's range.
fn influence_tol_in_range(v: f64) -> Result<(), ParamError> {
    use crate::numerics::hmatrix::MIN_TOL;
    if v == 0.0 {
        return Ok(());
    }
    in_range("influence_tol", v, MIN_TOL, 0.1).map_err(|_| {
        ParamError::new(
            "influence_tol",
            v,
            format!(
                "must be 0 (the dense matrix) or lie in [{MIN_TOL:e}, 0.1] (the single-precision compressed form honours no smaller one)"
            ),
        )
    })
}

impl Parameters {
    /// The memory an instance of these parameters needs, bytes: the film's fields and solver
    /// per cell, and with deformation the bodies' influence matrices (a meshed bushing's dense
    /// matrix is `(n_circ n_axial_body)²` values). Building a mesh's matrices needs its
    /// finite-element factorisation besides, for the time of the build.
    pub fn memory_estimate(&self) -> f64 {
        let n = &self.numerics;
        let cells = (n.n_circ * n.n_axial) as f64;
        let mut bytes = BYTES_FIXED + BYTES_PER_CELL * cells;
        let d = &self.deformation;
        if d.enabled {
            let surface = (n.n_circ * d.n_axial) as f64;
            bytes += match d.bushing_support {
                BushingSupport::HeldTube => 8.0 * d.n_axial as f64 * surface,
                BushingSupport::BlockSector | BushingSupport::Mesh => 8.0 * surface * surface,
            };
            if d.piston {
                bytes += 8.0 * d.n_axial_piston as f64 * (n.n_circ * d.n_axial_piston) as f64;
            }
        }
        bytes
    }

    /// Refuses parameters whose [`Self::memory_estimate`] exceeds `memory_limit`, naming the
    /// parameter `name` just set to `value`.
    pub fn check_memory(&self, name: &'static str, value: f64) -> Result<(), ParamError> {
        let n = &self.numerics;
        let need = self.memory_estimate() / 1048576.0;
        if need > n.memory_limit_mib as f64 {
            return Err(ParamError::new(
                name,
                value,
                format!(
                    "makes a grid of {} x {} cells that needs about {need:.0} MiB, more than memory_limit = {} MiB; coarsen the grid or raise memory_limit",
                    n.n_circ, n.n_axial, n.memory_limit_mib
                ),
            ));
        }
        Ok(())
    }

    /// Checks every value and the consistency of the geometry.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = &self.geometry;
        for (name, v) in [
            ("d_B", g.d_b),
            ("d_K", g.d_k),
            ("d_Z", g.d_z),
            ("l_K", g.l_k),
            ("l_KG", g.l_kg),
            ("l_F", g.l_f),
            ("l_Z0", g.l_z0),
            ("length_B", g.length_b),
            ("m_K", g.m_k),
            ("d_outG", g.d_out_g),
            ("mu_const", self.fluid.mu_const),
            ("rho_const", self.fluid.rho_const),
            ("K_const", self.fluid.k_const),
            ("T_film", self.fluid.t_film),
            ("rho0", self.fluid.rho0),
            ("E_K", self.materials.e_k),
            ("E_B", self.materials.e_b),
            ("h_min", self.h_min),
            ("h_G", self.h_g),
            ("angle_step", self.numerics.angle_step),
            ("time_step_max", self.numerics.time_step_max),
            ("newton_tol", self.numerics.newton_tol),
            ("delta_v", self.numerics.delta_v),
        ] {
            positive(name, v)?;
        }
        for (name, v) in [
            ("l_ch", g.l_ch),
            ("l_e", g.l_e),
            ("length_canal_B", g.length_canal_b),
            ("l_SK", g.l_sk),
            ("l_G", g.l_g),
            ("d_inG", g.d_in_g),
            ("speed_K", g.speed_k),
            ("roelands_S0", self.fluid.roelands_s0),
            ("roelands_Z", self.fluid.roelands_z),
        ] {
            in_range(name, v, 0.0, f64::MAX)?;
        }
        if g.d_b <= g.d_z {
            return Err(ParamError::new(
                "d_B",
                g.d_b,
                format!(
                    "the pitch diameter must exceed the bore diameter d_Z = {} m",
                    g.d_z
                ),
            ));
        }
        self.thermal.validate()?;
        validate_sensors(&self.sensors)?;
        self.chamber.validate()?;
        self.hd.validate()?;
        if self.chamber.model == ChamberModel::BuildUp && self.model_mode == ModelMode::Map {
            return Err(ParamError::new(
                "chamber",
                2.0,
                "chamber = build_up needs the model (model_mode = full): the map mode has no film whose leakage the chamber could lose",
            ));
        }
        let chamber_bottom = g.length_b - g.length_canal_b;
        if g.l_e + g.l_f > chamber_bottom {
            return Err(ParamError::new(
                "l_F",
                g.l_f,
                format!(
                    "the bushing (l_e + l_F) must end above the chamber bottom (length_B - length_canal_B = {chamber_bottom} m)"
                ),
            ));
        }
        in_range("nu_K", self.materials.nu_k, 0.0, 0.4999)?;
        in_range("nu_B", self.materials.nu_b, 0.0, 0.4999)?;
        in_range("p_case", self.p_case, 0.0, 1e9)?;
        in_range("p_cav", self.p_cav, 0.0, self.p_case)?;
        in_range("beta_max", self.beta_max, 0.0, 30f64.to_radians())?;
        in_range("pressure_tol", self.numerics.pressure_tol, 1e-14, 1e-3)?;
        in_range("collapse_band", self.deformation.collapse_band, 0.0, 100.0)?;
        in_range(
            "coupling_halvings",
            self.deformation.coupling_halvings as f64,
            0.0,
            10.0,
        )?;
        influence_tol_in_range(self.deformation.influence_tol)?;
        in_range(
            "correction_stiffness_scale",
            self.contact.stiffness_scale,
            1e-6,
            1e3,
        )?;
        in_range("contact_tol", self.contact.tol, 1e-12, 1e-5)?;
        if self.contact.method == CorrectionMethod::Iterative && !self.deformation.enabled {
            return Err(ParamError::new(
                "correction_method",
                3.0,
                "iterative correction separates the surfaces by deforming them: it needs \
                 deformation = true (the rigid model has linear or velocity)",
            ));
        }
        in_range(
            "fields_every",
            self.fields_every,
            0.0,
            2.0 * std::f64::consts::TAU,
        )?;
        if self.deformation.enabled {
            let d = &self.deformation;
            in_range("d_bushing_outer", d.d_outer, 1.05 * g.d_z, 1.0)?;
            if d.piston {
                in_range("d_piston_bore", d.d_piston_bore, 1e-4, 0.9 * g.d_k)?;
            }
        }
        if self.hd.model == HdModel::Integrated && !self.cavitation {
            return Err(ParamError::new(
                "hd_model",
                3.0,
                "the integrated HD model's refined film has the cavitation floor: switch \
                 cavitation on",
            ));
        }
        if self.mass_conserving && self.numerics.pressure_solver == PressureSolverKind::Multigrid {
            return Err(ParamError::new(
                "pressure_solver",
                2.0,
                "mass-conserving cavitation is solved by the direct sparse LU (its system is not \
                 symmetric): choose direct or auto",
            ));
        }
        in_range("phi0", self.phi0, -1e3, 1e3)?;
        in_range(
            "angle_step",
            self.numerics.angle_step,
            1e-5,
            5f64.to_radians(),
        )?;
        in_range(
            "angle_step_dead_centre",
            self.numerics.angle_step_dead_centre,
            1e-5,
            self.numerics.angle_step,
        )?;
        in_range("step_tol", self.numerics.step_tol, 1e-15, 1e-6)?;
        if self.numerics.step_reject != 0.0 {
            in_range("step_reject", self.numerics.step_reject, 1.0, 100.0)?;
        }
        in_range(
            "angle_step_min",
            self.numerics.angle_step_min,
            1e-5,
            5f64.to_radians(),
        )?;
        in_range(
            "angle_step_max",
            self.numerics.angle_step_max,
            self.numerics.angle_step_min,
            10f64.to_radians(),
        )?;
        in_range(
            "dead_centre_zone",
            self.numerics.dead_centre_zone,
            0.0,
            90f64.to_radians(),
        )?;
        in_range("roelands_G0", self.fluid.roelands_g0, 0.0, 20.0)?;
        self.fluid.check_viscosity()?;
        in_range("c_rho_T", self.fluid.c_rho_t, -10.0, 10.0)?;
        in_range("T_ref", self.fluid.t_ref, 200.0, 500.0)?;
        in_range("T_film", self.fluid.t_film, 200.0, 500.0)?;
        let n = &self.numerics;
        in_range("n_circ", n.n_circ as f64, 8.0, 4096.0)?;
        in_range("n_axial", n.n_axial as f64, 4.0, 4096.0)?;
        in_range("newton_max_iter", n.newton_max_iter as f64, 1.0, 1000.0)?;
        self.check_memory("n_circ", n.n_circ as f64)?;
        if g.d_z <= g.d_k {
            return Err(ParamError::new(
                "d_Z",
                g.d_z,
                format!("must exceed d_K = {}", g.d_k),
            ));
        }
        if g.d_in_g >= g.d_out_g {
            return Err(ParamError::new(
                "d_inG",
                g.d_in_g,
                "must be smaller than d_outG",
            ));
        }
        if g.l_ch >= g.l_kg {
            return Err(ParamError::new("l_ch", g.l_ch, "must be shorter than l_KG"));
        }
        if g.l_kg > g.l_k {
            return Err(ParamError::new(
                "l_KG",
                g.l_kg,
                "must not exceed the piston length l_K",
            ));
        }
        if g.length_canal_b + g.l_z0 >= g.length_b {
            return Err(ParamError::new(
                "l_Z0",
                g.l_z0,
                "leaves no room for the piston in the block",
            ));
        }
        let full_stroke = 2.0 * g.r_b() * self.beta_max.tan();
        if full_stroke >= g.l_z0 {
            return Err(ParamError::new(
                "beta_max",
                self.beta_max,
                format!(
                    "the full stroke 2 R_B tan(beta_max) = {full_stroke} m would drive the piston into the chamber bottom (l_Z0 = {} m)",
                    g.l_z0
                ),
            ));
        }
        if self.h_min >= g.clearance() {
            return Err(ParamError::new(
                "h_min",
                self.h_min,
                "must be smaller than the clearance",
            ));
        }
        Ok(())
    }
}
