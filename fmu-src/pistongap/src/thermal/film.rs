//! The film's energy equation (physics.md §6): the heat of viscous dissipation, carried by
//! the flow and conducted into the piston and the bore.
//!
//! The film is thin, so conduction along it is negligible beside conduction across it and the
//! advection along it. In each cell the velocity across the film is the sum of the piston's
//! shear flow and the pressure flow (the profiles of the Reynolds equation, with `zeta` the
//! height above the piston over the film `h`):
//!
//! ```text
//! u(zeta) = U (1 - zeta) + (h² / 2 mu) grad p (zeta² - zeta)
//! rho c_p (u · grad T) = lambda d²T/dz² + mu |du/dz|²
//! ```
//!
//! **In time**: the film's heat capacity enters by a backward difference over the internal
//! step (`rho c_p h (T - T_prev) / dt`; without a step, at initialisation, the steady film):
//! conducting across a 20 µm film takes about 5 ms (`h²/kappa`), a third of a revolution at
//! 2500 rpm, so the film is not quasi-steady on the scale of a step. The advection keeps its
//! exact non-conservative form `m · grad T`: where the flows are not divergence-free (a
//! squeezed film changing its volume, the cavitation floor) the oil that appears or disappears
//! does so at the local temperature (the balance's "stored" enthalpy).
//!
//! Two forms ([`FilmEnergy`]):
//! - **resolved**: `layers` finite-volume layers across the film. Each face's Poiseuille and
//!   Couette mass flows (from the solved pressure, [`FaceFlows`]) are shared between the layers
//!   by the two profiles; the dissipation of each layer is the exact integral of
//!   `mu |du/dz|²` over it; the layers conduct to each other and to the walls (second order
//!   in the layer height); advection is upwind in each layer. Gauss–Seidel sweeps over the
//!   cells, alternating in direction, with one tridiagonal solve per cell.
//! - **averaged**: one temperature per cell, the film's mean. The heat into the walls follows
//!   from the profile that the cell's own sources give with both walls held — Couette
//!   dissipation uniform across the film, Poiseuille dissipation growing with the square of the
//!   distance from mid-film, their cross term odd about it — and the advection counted as a
//!   uniform source. It is exact for fully developed Couette–Poiseuille flow between held
//!   walls and for adiabatic walls, and it is the cheaper switch.
//!
//! The viscosity of a cell is taken at its mean temperature (the pressure solve has one
//! viscosity per cell: a named simplification of the resolved form, whose full version would
//! need the generalised Reynolds equation with the viscosity varying across the film). The
//! flows are those the pressure was solved with, at the previous step's temperature; their
//! dissipation is taken at the viscosity of the temperature being solved for (the shear flow
//! is the surfaces' motion, and the pressure flow that carries the load follows from
//! continuity, so both dissipate in proportion to the viscosity), linearised in the sweeps so
//! that they stay stable where the dissipation is large. The pressure flow's dissipation is
//! that of each cell's own face flows ([`dissipation`]): a cell-centred pressure difference
//! charged a piezoviscous peak's steep gradient to the thin oil beside it, whose temperature
//! then ran away within a few steps.

use crate::film::reynolds::{FaceFlows, FlowConditions};
use crate::grid::GapGrid;
pub use crate::params::FilmEnergy;

/// Thermal properties of the oil.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OilHeat {
    /// Thermal conductivity, W/(m K).
    pub conductivity: f64,
    /// Specific heat capacity, J/(kg K).
    pub heat_capacity: f64,
}

/// What a wall of the film does with heat.
#[derive(Debug, Clone, Copy)]
pub enum Wall<'a> {
    /// Held at a temperature per cell, K (the solid's surface temperature).
    Temperature(&'a [f64]),
    /// No heat passes (validation).
    Adiabatic,
}

/// How the viscosity follows the temperature.
#[derive(Clone, Copy)]
pub struct Viscosity<'a> {
    /// The viscosity of cell `k` at temperature `T` (K), Pa·s, at the cell's pressure, and
    /// the slope of its logarithm in the temperature, 1/K
    /// ([`crate::fluid::Fluid::viscosity_and_log_slope`]).
    pub of: &'a dyn Fn(usize, f64) -> (f64, f64),
    /// Whether `ln mu` is smooth in the temperature (the correlations; a table's interpolation
    /// has kinks at its temperatures): then a solve evaluates each cell's viscosity once per
    /// [`SMOOTH_OVER`] of its temperature and takes `ln mu` as linear in between, else at every
    /// temperature it meets.
    pub smooth: bool,
}

impl std::fmt::Debug for Viscosity<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Viscosity")
            .field("smooth", &self.smooth)
            .finish_non_exhaustive()
    }
}

/// Temperature change of a cell within one solve after which a smooth viscosity is evaluated
/// again, K.
pub const SMOOTH_OVER: f64 = 0.25;

/// A cell's viscosity about the temperature `t` it was last evaluated at: `mu` there and the
/// slope of `ln mu`, 1/K.
#[derive(Debug, Clone, Copy)]
struct Linearized {
    t: f64,
    mu: f64,
    log_slope: f64,
}

impl Linearized {
    /// Not yet evaluated.
    const NONE: Self = Self {
        t: f64::NAN,
        mu: f64::NAN,
        log_slope: f64::NAN,
    };

    /// The viscosity at `temp` and its derivative, from `mu` (the viscosity and the slope of
    /// its logarithm) evaluated anew if `temp` lies farther than `over` from where it last was.
    fn at(&mut self, temp: f64, over: f64, mu: impl Fn(f64) -> (f64, f64)) -> (f64, f64) {
        // Also where `t` is NaN (not yet evaluated).
        let near = (temp - self.t).abs() <= over;
        if !near {
            let (mu, log_slope) = mu(temp);
            *self = Self {
                t: temp,
                mu,
                log_slope,
            };
        }
        let m = self.mu * (self.log_slope * (temp - self.t)).exp();
        (m, m * self.log_slope)
    }
}

/// A solved film, as the energy equation needs it.
#[derive(Clone, Copy)]
pub struct FilmFlow<'a> {
    pub grid: &'a GapGrid,
    /// Film per cell, m (collapsed cells at `h_min`).
    pub h: &'a [f64],
    /// Viscosity per cell the pressure was solved with, Pa·s.
    pub mu: &'a [f64],
    /// Density per cell, kg/m³.
    pub rho: &'a [f64],
    /// Pressure per cell, Pa.
    pub p: &'a [f64],
    pub cond: &'a FlowConditions,
    pub flows: &'a FaceFlows,
    /// How the viscosity follows the temperature (`None`: it does not).
    pub viscosity: Option<Viscosity<'a>>,
    /// The step that led to this instant, s, with the film's temperature at its start as the
    /// field given to [`FilmEnergySolver::solve`] (`None`: the steady film).
    pub dt: Option<f64>,
}

/// The temperatures around the film.
#[derive(Debug, Clone, Copy)]
pub struct Surroundings<'a> {
    /// The piston's surface (`zeta = 0`) and the bore's (`zeta = 1`).
    pub piston: Wall<'a>,
    pub bore: Wall<'a>,
    /// Temperature of the oil that enters from the chamber and from the case, K.
    pub t_dc: f64,
    pub t_case: f64,
}

/// The heat of one instant.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FilmHeat {
    /// Heat flux into the piston and into the bore per cell, W/m².
    pub q_piston: Vec<f64>,
    pub q_bore: Vec<f64>,
    /// Viscous dissipation in the whole film, W.
    pub dissipation: f64,
    /// Heat into the piston and into the bore, W.
    pub heat_piston: f64,
    pub heat_bore: f64,
    /// Enthalpy carried out through both ends by the oil, above the enthalpy it brings in,
    /// W (enthalpy counted from `t_case`).
    pub enthalpy_out: f64,
    /// Enthalpy that stays in the film where its volume grows (the rest of the balance
    /// `dissipation = heat_piston + heat_bore + enthalpy_out + enthalpy_stored`), W.
    pub enthalpy_stored: f64,
    /// Mixed-cup temperature of the oil that leaves through the case end, K (`None` if none
    /// leaves there).
    pub t_leak: Option<f64>,
    /// Largest and mean film temperature, K.
    pub t_max: f64,
    pub t_mean: f64,
    /// Sweeps taken, whether the largest change of the last one was below the tolerance, and
    /// that change, K.
    pub sweeps: usize,
    pub converged: bool,
    pub change: f64,
}

/// The energy equation's solver and its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilmEnergySolver {
    pub form: FilmEnergy,
    /// Layers across the film of the resolved form.
    pub layers: usize,
    pub oil: OilHeat,
    /// Largest change of a temperature in the last sweep at convergence, K.
    pub tol: f64,
    pub max_sweeps: usize,
}

/// The dissipation of one cell: its Couette and Poiseuille parts per area (W/m²), and the
/// coefficient `a` of the cross term `a s` per volume (`s` the height above mid-film).
#[derive(Debug, Clone, Copy, Default)]
struct Dissipation {
    couette: f64,
    poiseuille: f64,
    cross: f64,
    /// `h (U · grad p) / 6`: the cross term's share of the heat that goes to the piston
    /// rather than the bore, W/m².
    shift: f64,
}

impl Dissipation {
    /// The dissipation of the same flow at `ratio` times the viscosity.
    fn scaled(&self, ratio: f64) -> Self {
        Self {
            couette: ratio * self.couette,
            poiseuille: ratio * self.poiseuille,
            cross: ratio * self.cross,
            shift: ratio * self.shift,
        }
    }

    fn total(&self) -> f64 {
        self.couette + self.poiseuille
    }

    /// `int mu |du/dz|² dz` over the layer from `s0` to `s1` (heights above mid-film), W/m².
    fn layer(&self, h: f64, s0: f64, s1: f64) -> f64 {
        let c = 12.0 * self.poiseuille / (h * h * h);
        self.couette * (s1 - s0) / h
            + c * (s1 * s1 * s1 - s0 * s0 * s0) / 3.0
            + 0.5 * self.cross * (s1 * s1 - s0 * s0)
    }
}

/// The shares of a face's Couette and Poiseuille flows that pass through layer
/// `[zeta0, zeta1]`: `2 int (1 - zeta)` and `6 int zeta (1 - zeta)`.
fn layer_shares(zeta0: f64, zeta1: f64) -> [f64; 2] {
    let couette = |z: f64| 2.0 * z - z * z;
    let poiseuille = |z: f64| 3.0 * z * z - 2.0 * z * z * z;
    [
        couette(zeta1) - couette(zeta0),
        poiseuille(zeta1) - poiseuille(zeta0),
    ]
}

/// What lies beyond a face of a cell: another cell, or beyond an end the oil there at its
/// temperature, K.
#[derive(Debug, Clone, Copy)]
enum Beyond {
    Cell(usize),
    Oil(f64),
}

impl FilmEnergySolver {
    /// Layers of the temperature field: `layers` resolved, 1 averaged.
    pub fn depth(&self) -> usize {
        match self.form {
            FilmEnergy::Resolved => self.layers,
            _ => 1,
        }
    }

    /// Solves the film's temperature `t` (K, `depth()` values per cell, layer 0 at the
    /// piston; a field of another size is started from the chamber oil's temperature) and
    /// returns the heat it exchanges.
    pub fn solve(&self, f: &FilmFlow, s: &Surroundings, t: &mut Vec<f64>) -> FilmHeat {
        let grid = f.grid;
        let (nx, ny) = (grid.n_circ, grid.n_axial);
        let n = grid.len();
        let nl = self.depth();
        if t.len() != n * nl {
            *t = vec![s.t_dc; n * nl];
        }
        let lagged = dissipation(f);
        let before = t.clone();
        let c_p = self.oil.heat_capacity;
        let lambda = self.oil.conductivity;
        let area = grid.cell_area();
        // The film's heat capacity per layer and kelvin over the step, W/K.
        let storage = |k: usize| {
            f.dt.map_or(0.0, |dt| f.rho[k] * c_p * f.h[k] / nl as f64 * area / dt)
        };
        let shares: Vec<[f64; 2]> = (0..nl)
            .map(|l| layer_shares(l as f64 / nl as f64, (l + 1) as f64 / nl as f64))
            .collect();
        // Each face of a cell with the sign that makes its flow enter the cell, and what lies
        // beyond.
        let faces = |k: usize| -> [(&[f64; 2], f64, Beyond); 4] {
            let (i, j) = (k % nx, k / nx);
            let kw = grid.index(grid.west(i), j);
            let ke = grid.index(grid.east(i), j);
            let south = if j == 0 {
                Beyond::Oil(s.t_dc)
            } else {
                Beyond::Cell(k - nx)
            };
            let north = if j + 1 == ny {
                Beyond::Oil(s.t_case)
            } else {
                Beyond::Cell(k + nx)
            };
            [
                (&f.flows.east[kw], 1.0, Beyond::Cell(kw)),
                (&f.flows.east[k], -1.0, Beyond::Cell(ke)),
                (&f.flows.north[j * nx + i], 1.0, south),
                (&f.flows.north[(j + 1) * nx + i], -1.0, north),
            ]
        };
        let wall = |w: &Wall, k: usize| match w {
            Wall::Temperature(t) => Some(t[k]),
            Wall::Adiabatic => None,
        };
        let mut sweeps = 0;
        let mut change = f64::INFINITY;
        let mut lin = vec![Linearized::NONE; n];
        let (mut diag, mut rhs) = (vec![0.0; nl], vec![0.0; nl]);
        let (mut sub, mut sup) = (vec![0.0; nl], vec![0.0; nl]);
        let mut rank_u = vec![0.0; nl];
        let mut column = vec![0.0; nl];
        let (mut diag_copy, mut z) = (vec![0.0; nl], vec![0.0; nl]);
        while sweeps < self.max_sweeps && change > self.tol {
            change = 0.0;
            let forward = sweeps % 2 == 0;
            for step in 0..n {
                let k = if forward { step } else { n - 1 - step };
                let h = f.h[k];
                // Advection: what flows in through each face, at the temperature it has there.
                diag.iter_mut().for_each(|d| *d = 0.0);
                rhs.iter_mut().for_each(|r| *r = 0.0);
                for (flow, sign, beyond) in faces(k) {
                    for l in 0..nl {
                        let m = sign * (flow[0] * shares[l][1] + flow[1] * shares[l][0]);
                        if m > 0.0 {
                            let t_in = match beyond {
                                Beyond::Cell(kb) => t[kb * nl + l],
                                Beyond::Oil(t_oil) => t_oil,
                            };
                            diag[l] += m * c_p;
                            rhs[l] += m * c_p * t_in;
                        }
                    }
                }
                let c_store = storage(k);
                for l in 0..nl {
                    diag[l] += c_store;
                    rhs[l] += c_store * before[k * nl + l];
                }
                let (tp, tb) = (wall(&s.piston, k), wall(&s.bore, k));
                if nl == 1 {
                    // The dissipation falls as the oil heats: linearised about the last
                    // iterate (a sink on the diagonal), so that the sweeps stay stable where it
                    // is large.
                    let (scale, slope) = self.response(f, k, t[k], &mut lin[k]);
                    let d = lagged[k].scaled(scale);
                    let falls = if scale > 0.0 {
                        (-slope / scale).max(0.0)
                    } else {
                        0.0
                    };
                    // The averaged form: the walls take 12 lambda / h (T - T_wall mean) and the
                    // Poiseuille dissipation's surplus over a uniform source.
                    let mut source = d.total();
                    if let (Some(tp), Some(tb)) = (tp, tb) {
                        let g = 12.0 * lambda / h * area;
                        diag[0] += g;
                        rhs[0] += g * 0.5 * (tp + tb);
                        source -= 0.4 * d.poiseuille;
                    }
                    let sink = falls * source.max(0.0) * area;
                    diag[0] += sink;
                    rhs[0] += source * area + sink * t[k];
                    column[0] = rhs[0] / diag[0];
                } else {
                    // The viscosity of the column's mean temperature (the one the pressure
                    // solve has); the dissipation's fall with it, linearised about the last
                    // iterate, couples every layer to the mean: a rank-one term `u w^T`
                    // (`w = 1 / nl`), solved by Sherman–Morrison with two tridiagonal solves.
                    let mean = t[k * nl..(k + 1) * nl].iter().sum::<f64>() / nl as f64;
                    let (scale, slope) = self.response(f, k, mean, &mut lin[k]);
                    let d = lagged[k].scaled(scale);
                    let falls = if scale > 0.0 {
                        (-slope / scale).max(0.0)
                    } else {
                        0.0
                    };
                    let g = lambda * nl as f64 / h * area;
                    for l in 0..nl {
                        let s0 = (l as f64 / nl as f64 - 0.5) * h;
                        let s1 = ((l + 1) as f64 / nl as f64 - 0.5) * h;
                        let source = d.layer(h, s0, s1) * area;
                        rank_u[l] = falls * source.max(0.0);
                        rhs[l] += source + rank_u[l] * mean;
                        (sub[l], sup[l]) = (0.0, 0.0);
                        if l > 0 {
                            diag[l] += g;
                            sub[l] = -g;
                        } else if let Some(tp) = tp {
                            diag[l] += 2.0 * g;
                            rhs[l] += 2.0 * g * tp;
                        }
                        if l + 1 < nl {
                            diag[l] += g;
                            sup[l] = -g;
                        } else if let Some(tb) = tb {
                            diag[l] += 2.0 * g;
                            rhs[l] += 2.0 * g * tb;
                        }
                    }
                    diag_copy.copy_from_slice(&diag);
                    thomas(&sub, &mut diag, &sup, &mut rhs, &mut column);
                    if rank_u.iter().any(|&u| u > 0.0) {
                        diag.copy_from_slice(&diag_copy);
                        thomas(&sub, &mut diag, &sup, &mut rank_u, &mut z);
                        let wx = column.iter().sum::<f64>() / nl as f64;
                        let wz = z.iter().sum::<f64>() / nl as f64;
                        let c = wx / (1.0 + wz);
                        column.iter_mut().zip(&z).for_each(|(x, z)| *x -= c * z);
                    }
                }
                for l in 0..nl {
                    let old = &mut t[k * nl + l];
                    change = change.max((column[l] - *old).abs());
                    *old = column[l];
                }
            }
            sweeps += 1;
        }
        // The dissipation at the solved temperatures.
        let diss: Vec<Dissipation> = (0..n)
            .map(|k| {
                let mean = t[k * nl..(k + 1) * nl].iter().sum::<f64>() / nl as f64;
                lagged[k].scaled(self.response(f, k, mean, &mut lin[k]).0)
            })
            .collect();
        let mut heat = self.heat(f, s, t, &diss, sweeps, change);
        // The film's own enthalpy change over the step.
        for k in 0..n {
            for l in 0..nl {
                heat.enthalpy_stored += storage(k) * (t[k * nl + l] - before[k * nl + l]);
            }
        }
        heat
    }

    /// The dissipation of cell `k` at mean temperature `temp` (K) relative to that of the
    /// viscosity the pressure was solved with, and its derivative, 1/K. The flows are those of
    /// the solved film: the shear flow is the surfaces' motion, and the pressure flow that
    /// carries the load follows from continuity (wedge and squeeze), so both dissipate in
    /// proportion to the viscosity.
    ///
    /// A smooth viscosity is evaluated (with the slope of its logarithm) at most once per
    /// [`SMOOTH_OVER`] of temperature change of the cell within a solve, and taken as
    /// exponential in the temperature in between (`ln mu` linear: the curvature of the
    /// correlations' `ln mu` leaves less than 1e-4 of `mu` over that interval, which stands
    /// for less than a thousandth of a kelvin in the film's temperature: test).
    fn response(&self, f: &FilmFlow, k: usize, temp: f64, lin: &mut Linearized) -> (f64, f64) {
        let Some(mu) = f.viscosity else {
            return (1.0, 0.0);
        };
        let over = if mu.smooth { SMOOTH_OVER } else { 0.0 };
        let (m, dm) = lin.at(temp, over, |t| (mu.of)(k, t));
        (m / f.mu[k], dm / f.mu[k])
    }

    /// The heat of a solved temperature field.
    fn heat(
        &self,
        f: &FilmFlow,
        s: &Surroundings,
        t: &[f64],
        diss: &[Dissipation],
        sweeps: usize,
        change: f64,
    ) -> FilmHeat {
        let grid = f.grid;
        let (nx, ny) = (grid.n_circ, grid.n_axial);
        let n = grid.len();
        let nl = self.depth();
        let (lambda, c_p) = (self.oil.conductivity, self.oil.heat_capacity);
        let area = grid.cell_area();
        let shares: Vec<[f64; 2]> = (0..nl)
            .map(|l| layer_shares(l as f64 / nl as f64, (l + 1) as f64 / nl as f64))
            .collect();
        let layer_flow =
            |flow: &[f64; 2], l: usize| flow[0] * shares[l][1] + flow[1] * shares[l][0];
        let (mut q_piston, mut q_bore) = (vec![0.0; n], vec![0.0; n]);
        for k in 0..n {
            let h = f.h[k];
            let col = &t[k * nl..(k + 1) * nl];
            let d = &diss[k];
            if nl == 1 {
                if let (Wall::Temperature(tp), Wall::Temperature(tb)) = (s.piston, s.bore) {
                    let (tp, tb) = (tp[k], tb[k]);
                    let through =
                        12.0 * lambda / h * (col[0] - 0.5 * (tp + tb)) + 0.4 * d.poiseuille;
                    let across = lambda * (tb - tp) / h;
                    q_piston[k] = across + 0.5 * through + d.shift;
                    q_bore[k] = -across + 0.5 * through - d.shift;
                }
            } else {
                let g = 2.0 * lambda * nl as f64 / h;
                if let Wall::Temperature(tp) = s.piston {
                    q_piston[k] = g * (col[0] - tp[k]);
                }
                if let Wall::Temperature(tb) = s.bore {
                    q_bore[k] = g * (col[nl - 1] - tb[k]);
                }
            }
        }
        // What the oil carries through the ends, counted from the case oil's temperature.
        let (mut enthalpy_out, mut leak_mass, mut leak_heat) = (0.0, 0.0, 0.0);
        for i in 0..nx {
            let (bottom, top) = (i, (ny - 1) * nx + i);
            for l in 0..nl {
                let m = layer_flow(&f.flows.north[i], l);
                let t_dc_side = if m > 0.0 { s.t_dc } else { t[bottom * nl + l] };
                enthalpy_out -= m * c_p * (t_dc_side - s.t_case);
                let m = layer_flow(&f.flows.north[ny * nx + i], l);
                if m > 0.0 {
                    let tl = t[top * nl + l];
                    enthalpy_out += m * c_p * (tl - s.t_case);
                    leak_mass += m;
                    leak_heat += m * tl;
                }
            }
        }
        // The film's growth: the net inflow of each layer of each cell stays at its temperature.
        let mut enthalpy_stored = 0.0;
        for k in 0..n {
            let (i, j) = (k % nx, k / nx);
            let kw = grid.index(grid.west(i), j);
            for l in 0..nl {
                let inflow = layer_flow(&f.flows.east[kw], l) - layer_flow(&f.flows.east[k], l)
                    + layer_flow(&f.flows.north[j * nx + i], l)
                    - layer_flow(&f.flows.north[(j + 1) * nx + i], l);
                enthalpy_stored += inflow * c_p * (t[k * nl + l] - s.t_case);
            }
        }
        let dissipation = diss.iter().map(Dissipation::total).sum::<f64>() * area;
        FilmHeat {
            heat_piston: q_piston.iter().sum::<f64>() * area,
            heat_bore: q_bore.iter().sum::<f64>() * area,
            q_piston,
            q_bore,
            dissipation,
            enthalpy_out,
            enthalpy_stored,
            t_leak: (leak_mass > 0.0).then(|| leak_heat / leak_mass),
            t_max: t.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            t_mean: t.iter().sum::<f64>() / t.len() as f64,
            sweeps,
            converged: change <= self.tol,
            change,
        }
    }
}

/// The dissipation of every cell from its pressure flow: the mean of the Poiseuille flows
/// through its two faces in each direction (volume flow per width `q`), with the cell's own
/// viscosity, `12 mu |q|² / h³`, and the pressure gradient that drives it,
/// `-12 mu q / h³`. Where the viscosity changes steeply from cell to cell (a piezoviscous
/// pressure peak beside ordinary oil) the flow is what the Reynolds equation let through,
/// whereas a cell-centred pressure difference would charge a whole cell's steep gradient to
/// the thin oil of one side.
fn dissipation(f: &FilmFlow) -> Vec<Dissipation> {
    let grid = f.grid;
    let nx = grid.n_circ;
    let (dx, dy) = (grid.dx(), grid.dy());
    let (u, v) = (f.cond.u, f.cond.v);
    (0..grid.len())
        .map(|k| {
            let (i, j) = (k % nx, k / nx);
            let kw = grid.index(grid.west(i), j);
            let rho = f.rho[k];
            let qx = (f.flows.east[k][0] + f.flows.east[kw][0]) / (2.0 * rho * dy);
            let qy = (f.flows.north[j * nx + i][0] + f.flows.north[(j + 1) * nx + i][0])
                / (2.0 * rho * dx);
            let (h, mu) = (f.h[k], f.mu[k]);
            let resistance = 12.0 * mu / (h * h * h);
            let (px, py) = (-resistance * qx, -resistance * qy);
            let drive = u * px + v * py;
            Dissipation {
                couette: mu * (u * u + v * v) / h,
                poiseuille: resistance * (qx * qx + qy * qy),
                cross: -2.0 * drive / h,
                shift: h * drive / 6.0,
            }
        })
        .collect()
}

/// Solves the tridiagonal system `sub x[l-1] + diag x[l] + sup x[l+1] = rhs` (Thomas;
/// `diag` and `rhs` are overwritten).
fn thomas(sub: &[f64], diag: &mut [f64], sup: &[f64], rhs: &mut [f64], x: &mut [f64]) {
    let n = diag.len();
    for l in 1..n {
        let w = sub[l] / diag[l - 1];
        diag[l] -= w * sup[l - 1];
        rhs[l] -= w * rhs[l - 1];
    }
    x[n - 1] = rhs[n - 1] / diag[n - 1];
    for l in (0..n - 1).rev() {
        x[l] = (rhs[l] - sup[l] * x[l + 1]) / diag[l];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_linearized_viscosity_follows_the_correlations_within_its_interval() {
        use crate::fluid::Fluid;
        use crate::params::{FluidModel, Parameters};
        let mut params = Parameters::default().fluid;
        params.model = FluidModel::RoelandsDowsonHigginson;
        let fluid = Fluid::new(params);
        // The largest relative error of the viscosity, and of the temperature it stands for
        // (K: the error over the slope of `ln mu`).
        let (mut worst, mut worst_t): (f64, f64) = (0.0, 0.0);
        for p in [1e5, 50e5, 320e5, 1e8, 5e8, 1e9] {
            for t_c in [30.0, 45.0, 60.0, 90.0, 120.0] {
                let t0 = 273.15 + t_c;
                let mu = |t: f64| fluid.state(p, t).mu;
                let of = |t: f64| fluid.viscosity_and_log_slope(p, t);
                let mut lin = Linearized::NONE;
                lin.at(t0, SMOOTH_OVER, of);
                for d in [-0.25, -0.1, 0.05, 0.2, 0.25] {
                    let (m, _) = lin.at(t0 + d, SMOOTH_OVER, of);
                    assert_eq!(lin.t, t0, "evaluated again within the interval");
                    let err = (m / mu(t0 + d)).ln().abs();
                    worst = worst.max(err);
                    worst_t = worst_t.max(err / lin.log_slope.abs());
                }
                // Beyond the interval it is evaluated anew.
                let (m, _) = lin.at(t0 + 0.3, SMOOTH_OVER, of);
                assert_eq!(lin.t, t0 + 0.3);
                assert_eq!(m, mu(t0 + 0.3));
            }
        }
        assert!(worst < 1e-4 && worst_t < 1e-3, "{worst:e}, {worst_t:e} K");
        eprintln!("largest relative error {worst:.1e}, as a temperature {worst_t:.1e} K");
    }

    #[test]
    fn layer_shares_sum_to_one() {
        let n = 7;
        let s: [f64; 2] = (0..n).fold([0.0, 0.0], |acc, l| {
            let sh = layer_shares(l as f64 / n as f64, (l + 1) as f64 / n as f64);
            [acc[0] + sh[0], acc[1] + sh[1]]
        });
        assert!(
            (s[0] - 1.0).abs() < 1e-14 && (s[1] - 1.0).abs() < 1e-14,
            "{s:?}"
        );
    }

    #[test]
    fn layer_dissipation_integrates_to_the_total() {
        let d = Dissipation {
            couette: 3.0,
            poiseuille: 5.0,
            cross: 7.0e6,
            shift: 0.0,
        };
        let h = 2e-5;
        let n = 5;
        let sum: f64 = (0..n)
            .map(|l| {
                let s0 = (l as f64 / n as f64 - 0.5) * h;
                let s1 = ((l + 1) as f64 / n as f64 - 0.5) * h;
                d.layer(h, s0, s1)
            })
            .sum();
        assert!((sum - 8.0).abs() < 1e-12, "{sum}");
    }
}
