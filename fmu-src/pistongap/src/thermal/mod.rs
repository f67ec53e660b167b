//! Heat (physics.md §6): the energy equation of the film ([`film`]), steady conduction in a
//! solid ([`conduction`]), the piston and the bushing (held tube, block sector or a user's
//! mesh) with what their surfaces collect over a revolution ([`bodies`]), and [`Thermal`],
//! which runs them with the time stepping.
//!
//! **Coupling** (quasi-steady, as the thesis): at every internal step, after the force
//! balance, the film's temperature is solved with the solids' surface temperatures as its
//! walls, and its heat flux into each body is collected; the film's viscosity of the next
//! step is taken at its mean temperature per cell (it lags by one internal step: a named
//! simplification of the thesis' relaxed iteration within the step). Once per revolution
//! (or per second at standstill) both bodies are solved with the revolution's mean loads,
//! and how both walls warm together through the film is solved with them
//! (`ThermalParams::common_mode`); Anderson acceleration over the revolutions does the rest.
//! A system simulation settles by itself; [`crate::params::ThermalParams::settle`] asks the
//! initialisation to run revolutions at the start inputs until the solids settle.

pub mod bodies;
pub mod conduction;
pub mod film;

use crate::error::ModelError;
use crate::film::Film;
use crate::film::assembly::{FlowConditions, Operator};
use crate::grid::GapGrid;
use crate::numerics::anderson::Anderson;
use crate::params::{Parameters, ThermalParams};
use crate::solids::coupling::tube_models;
use bodies::{BodyHeat, Oils, OnBody, ThermalBody};
use film::{FilmEnergySolver, FilmFlow, FilmHeat, OilHeat, Surroundings, Wall};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// History of the revolutions' Anderson acceleration.
const ANDERSON_DEPTH: usize = 5;

/// Updates in a row with a growing change after which the acceleration starts afresh: one
/// rise follows any change of the inputs (the pairs of a nearby map still help the next
/// update), a second says they mislead.
const RESTART_RISES: usize = 2;

/// The longest thermal period, s: at standstill (or very slow turning) the bodies are updated
/// after this long.
pub const PERIOD_MAX: f64 = 1.0;

/// The heat of an instant that the FMU reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct HeatOutputs {
    /// Mixed-cup temperature of the leakage into the case, K.
    pub t_leak: f64,
    pub t_film_max: f64,
    pub t_film_mean: f64,
    /// Heat into the piston and into the bore, W.
    pub heat_piston: f64,
    pub heat_bore: f64,
    /// Viscous dissipation in the film, W.
    pub dissipation: f64,
    /// Largest temperature of the piston and of the bushing, K.
    pub t_piston_max: f64,
    pub t_bore_max: f64,
}

/// The thermal part of the state (what a saved FMU state holds).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ThermalState {
    /// The film's temperature, K: per cell, the layers from the piston to the bore.
    pub film: Vec<f64>,
    pub bushing: BodyHeat,
    pub piston: BodyHeat,
    /// The current period so far: its length (s), the shaft angle turned (rad), and
    /// `int T_DC dt`, `int T_case dt` (K s).
    pub period_time: f64,
    pub period_angle: f64,
    pub t_dc_time: f64,
    pub t_case_time: f64,
    /// The film's energy over the period so far, J: dissipation, heat into the piston, into
    /// the bore, enthalpy out through the ends, enthalpy stored.
    pub energy: [f64; 5],
    /// The same as mean powers over the last completed period, W.
    pub period_balance: [f64; 5],
    /// Updates of the bodies so far, and the largest change of a wall temperature in the
    /// last, K.
    pub updates: usize,
    pub last_change: f64,
    /// Updates in a row whose change exceeded the one before.
    #[serde(default)]
    pub rises: usize,
    pub outputs: HeatOutputs,
    /// The coupling's acceleration over the revolutions (`None` before the first update).
    pub acceleration: Option<Anderson>,
}

/// Where the gap lies on the bodies at an instant.
#[derive(Debug, Clone, Copy)]
pub struct Placing {
    pub bushing: OnBody,
    pub piston: OnBody,
}

/// The film's energy solver and both bodies.
#[derive(Debug)]
pub struct Thermal {
    pub film: FilmEnergySolver,
    pub bushing: ThermalBody,
    pub piston: ThermalBody,
    settings: ThermalParams,
    /// Work so far (benchmarks): the film's solves, their sweeps and seconds; the bodies'
    /// updates and their seconds.
    pub work: ThermalWork,
}

/// What the thermal model has done since it was built.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ThermalWork {
    pub film_solves: usize,
    pub film_sweeps: usize,
    pub film_seconds: f64,
    pub updates: usize,
    pub update_seconds: f64,
}

/// What one instant gives the thermal model.
pub struct Instant<'a> {
    pub grid: &'a GapGrid,
    pub film: &'a Film,
    pub mu: &'a [f64],
    pub rho: &'a [f64],
    pub p: &'a [f64],
    pub cond: &'a FlowConditions,
    /// The share of each cell the film fills (mass-conserving cavitation; empty: full).
    pub void: &'a [f64],
    pub placing: Placing,
    pub t_dc: f64,
    pub t_case: f64,
    /// How the viscosity follows the temperature at each cell's pressure.
    pub viscosity: film::Viscosity<'a>,
}

impl Thermal {
    /// The bodies of the parameters, meshed as for their deformation: the piston's tube, and
    /// the bushing of `bushing_support` (the held tube, the block sector, or the mesh
    /// `bushing_mesh`, the text of a Gmsh file).
    pub fn build(p: &Parameters, bushing_mesh: Option<&str>) -> Result<Self, ModelError> {
        let t = p.thermal;
        let d = &p.deformation;
        let (bushing, piston) = tube_models(&p.geometry, &p.materials, d, p.numerics.n_circ);
        let fail = ModelError::Deformation;
        let body = |m, lambda, alpha| {
            let expansion = t.deformation.then_some((alpha, t.t_assembly));
            ThermalBody::tube(m, lambda, expansion).map_err(fail)
        };
        let block = |gmsh: Result<crate::solids::fe::GmshMesh, String>| {
            let axis = [0.5 * p.geometry.d_b, 0.0];
            let material = crate::solids::fe::Material {
                e: p.materials.e_b,
                nu: p.materials.nu_b,
            };
            let expansion = t
                .deformation
                .then_some((material, t.expansion_bushing, t.t_assembly));
            ThermalBody::mesh(
                gmsh.map_err(fail)?,
                axis,
                t.lambda_bushing,
                (p.numerics.n_circ, d.n_axial),
                expansion,
            )
            .map_err(fail)
        };
        use crate::params::BushingSupport;
        let bushing = match (d.bushing_support, bushing_mesh) {
            (BushingSupport::HeldTube, _) => body(&bushing, t.lambda_bushing, t.expansion_bushing)?,
            (BushingSupport::BlockSector, _) => block(
                crate::solids::block_mesh::BlockSector::for_grid(
                    &p.geometry,
                    p.numerics.n_circ,
                    d.n_axial,
                )
                .mesh(),
            )?,
            (BushingSupport::Mesh, Some(msh)) => block(crate::solids::fe::read_msh41(msh))?,
            (BushingSupport::Mesh, None) => {
                return Err(fail(
                    "bushing_support = Mesh needs the mesh (PistonGapModel::with_bushing_mesh)"
                        .into(),
                ));
            }
        };
        Ok(Self {
            film: FilmEnergySolver {
                form: t.film_energy,
                layers: t.layers,
                oil: OilHeat {
                    conductivity: t.lambda_oil,
                    heat_capacity: t.c_p_oil,
                },
                tol: t.film_tol,
                max_sweeps: t.film_max_sweeps,
            },
            bushing,
            piston: body(&piston, t.lambda_piston, t.expansion_piston)?,
            settings: t,
            work: ThermalWork::default(),
        })
    }

    /// A state with film and bodies at the uniform temperature `t` (K).
    pub fn uniform(&mut self, t: f64) -> Result<ThermalState, ModelError> {
        let fail = ModelError::Deformation;
        Ok(ThermalState {
            bushing: self.bushing.uniform(t).map_err(fail)?,
            piston: self.piston.uniform(t).map_err(fail)?,
            ..ThermalState::default()
        })
    }

    /// The bodies' surface temperatures at the film's cells at an instant, K: `(bore, piston)`.
    pub fn walls(
        &self,
        s: &ThermalState,
        grid: &GapGrid,
        placing: &Placing,
    ) -> (Vec<f64>, Vec<f64>) {
        (
            self.bushing.wall(&s.bushing, grid, &placing.bushing),
            self.piston.wall(&s.piston, grid, &placing.piston),
        )
    }

    /// The film's opening by both bodies' thermal expansion at an instant: `(bore, piston)`
    /// (`None` without thermal deformation).
    pub fn expansion(
        &self,
        s: &ThermalState,
        grid: &GapGrid,
        placing: &Placing,
    ) -> Option<(Film, Film)> {
        if s.bushing.expansion.is_empty() || s.piston.expansion.is_empty() {
            return None;
        }
        let bore = Film::from_fn(grid, |th, y| {
            self.bushing
                .sample(&s.bushing.expansion, &placing.bushing, th, y)
        });
        let piston = Film::from_fn(grid, |th, y| {
            self.piston
                .sample(&s.piston.expansion, &placing.piston, th, y)
        });
        Some((bore, piston))
    }

    /// Whether a state fits these bodies and this grid of `cells`.
    pub fn fits(&self, s: &ThermalState, cells: usize) -> bool {
        (s.film.is_empty() || s.film.len() == cells * self.film.depth())
            && s.film.iter().all(|t| t.is_finite() && *t > 0.0)
            && s.bushing.fits(self.bushing.nodes(), self.bushing.cells())
            && s.piston.fits(self.piston.nodes(), self.piston.cells())
            && s.acceleration
                .as_ref()
                .is_none_or(|a| a.fits(self.bushing.nodes() + self.piston.nodes()))
            && [
                s.period_time,
                s.period_angle,
                s.t_dc_time,
                s.t_case_time,
                s.last_change,
            ]
            .iter()
            .chain(&s.energy)
            .chain(&s.period_balance)
            .all(|v| v.is_finite())
    }

    /// The mean temperature of each film cell, K (`None` before the film was first solved).
    pub fn cell_temperatures(&self, s: &ThermalState, cells: usize) -> Option<Vec<f64>> {
        let nl = self.film.depth();
        (s.film.len() == cells * nl).then(|| {
            s.film
                .chunks_exact(nl)
                .map(|c| c.iter().sum::<f64>() / nl as f64)
                .collect()
        })
    }

    /// Solves the film's temperature at an instant, collects its heat over the step `dt`
    /// that led to it (0: nothing collected), and at the end of a period updates the bodies.
    /// Returns the film's heat.
    pub fn step(
        &mut self,
        s: &mut ThermalState,
        at: &Instant,
        dt: f64,
        omega: f64,
    ) -> Result<FilmHeat, ModelError> {
        let grid = at.grid;
        let bore_wall = self.bushing.wall(&s.bushing, grid, &at.placing.bushing);
        let piston_wall = self.piston.wall(&s.piston, grid, &at.placing.piston);
        let h: Vec<f64> = at
            .film
            .h
            .values
            .iter()
            .map(|&h| h.max(at.cond.h_min))
            .collect();
        let mut op = Operator::new(grid.topology());
        let props = crate::film::assembly::CellProperties {
            mu: at.mu.to_vec(),
            rho: at.rho.to_vec(),
            drho_dp: vec![0.0; grid.len()],
        };
        op.assemble(grid, at.film, &props, at.cond, &Default::default(), None);
        let flows = op.face_flows(at.p, |k| at.void.get(k).map_or(1.0, |r| 1.0 - r));
        let flow = FilmFlow {
            grid,
            h: &h,
            mu: at.mu,
            rho: at.rho,
            p: at.p,
            cond: at.cond,
            flows: &flows,
            viscosity: Some(at.viscosity),
            dt: (dt > 0.0).then_some(dt),
        };
        let around = Surroundings {
            piston: Wall::Temperature(&piston_wall),
            bore: Wall::Temperature(&bore_wall),
            t_dc: at.t_dc,
            t_case: at.t_case,
        };
        let clock = std::time::Instant::now();
        let heat = self.film.solve(&flow, &around, &mut s.film);
        self.work.film_solves += 1;
        self.work.film_sweeps += heat.sweeps;
        self.work.film_seconds += clock.elapsed().as_secs_f64();
        if s.film.iter().any(|t| !t.is_finite()) || !heat.dissipation.is_finite() {
            return Err(ModelError::NonFinite("film temperature"));
        }
        let t = &self.settings;
        let oils = Oils {
            alpha_dc: t.alpha_dc,
            t_dc: at.t_dc,
            alpha_case: t.alpha_case,
            t_case: at.t_case,
        };
        if dt > 0.0 {
            // Each wall takes the film's heat as a coefficient and a temperature (bodies.rs):
            // the film's conductance between the walls, `lambda / h`. Where conduction across
            // the film wins over the oil it carries on, its mean temperature follows both
            // walls, and a wall warmer by one kelvin takes `lambda / h` less heat; the other
            // wall's warming is the coupling's (`Thermal::common_mode`). (Held at its mean
            // temperature, the averaged film's parabola would give `4 lambda / h`: safe, but
            // each revolution then moves the walls only by a fraction of what they lack.)
            let alpha_f: Vec<f64> = h.iter().map(|h| self.film.oil.conductivity / h).collect();
            let film_side = |wall: &[f64], q: &[f64]| -> Vec<f64> {
                wall.iter()
                    .zip(q)
                    .zip(&alpha_f)
                    .map(|((tw, q), a)| tw + q / a)
                    .collect()
            };
            let (t_bore, t_piston) = (
                film_side(&bore_wall, &heat.q_bore),
                film_side(&piston_wall, &heat.q_piston),
            );
            self.bushing.collect(
                &mut s.bushing,
                grid,
                &at.placing.bushing,
                &alpha_f,
                &t_bore,
                dt,
                &oils,
            );
            self.piston.collect(
                &mut s.piston,
                grid,
                &at.placing.piston,
                &alpha_f,
                &t_piston,
                dt,
                &oils,
            );
            s.period_time += dt;
            s.period_angle += omega * dt;
            s.t_dc_time += at.t_dc * dt;
            s.t_case_time += at.t_case * dt;
            let powers = [
                heat.dissipation,
                heat.heat_piston,
                heat.heat_bore,
                heat.enthalpy_out,
                heat.enthalpy_stored,
            ];
            for (e, p) in s.energy.iter_mut().zip(powers) {
                *e += p * dt;
            }
            if s.period_angle >= TAU * (1.0 - 1e-9) || s.period_time >= PERIOD_MAX {
                self.update(s, &oils)?;
            }
        }
        s.outputs = HeatOutputs {
            t_leak: heat.t_leak.unwrap_or(at.t_case),
            t_film_max: heat.t_max,
            t_film_mean: heat.t_mean,
            heat_piston: heat.heat_piston,
            heat_bore: heat.heat_bore,
            dissipation: heat.dissipation,
            t_piston_max: s.piston.nodes.iter().copied().fold(f64::MIN, f64::max),
            t_bore_max: s.bushing.nodes.iter().copied().fold(f64::MIN, f64::max),
        };
        Ok(heat)
    }

    /// Solves both bodies with the period's means and starts a new period.
    fn update(&mut self, s: &mut ThermalState, oils: &Oils) -> Result<(), ModelError> {
        let clock = std::time::Instant::now();
        let period = s.period_time;
        let means = Oils {
            t_dc: s.t_dc_time / period,
            t_case: s.t_case_time / period,
            ..*oils
        };
        let fail = |e: String| ModelError::Deformation(format!("thermal update: {e}"));
        let bushing = self
            .bushing
            .solve(&mut s.bushing, period, &means)
            .map_err(fail)?;
        let piston = self
            .piston
            .solve(&mut s.piston, period, &means)
            .map_err(fail)?;
        let (bushing, piston) = if self.settings.common_mode {
            self.common_mode(s, bushing, piston)
        } else {
            (bushing.nodes, piston.nodes)
        };
        // The bodies' temperatures are the coupling's unknowns: the revolution maps them to
        // new steady fields, and Anderson acceleration finds the fixed point (the film
        // conducts far better than the solids, so the plain iteration creeps).
        let x: Vec<f64> = s
            .bushing
            .nodes
            .iter()
            .chain(&s.piston.nodes)
            .copied()
            .collect();
        let r: Vec<f64> = bushing
            .iter()
            .chain(&piston)
            .zip(&x)
            .map(|(new, old)| new - old)
            .collect();
        let change = r.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
        let acceleration = s
            .acceleration
            .get_or_insert_with(|| Anderson::new(ANDERSON_DEPTH, self.settings.relaxation));
        s.rises = if s.updates > 0 && change > s.last_change {
            s.rises + 1
        } else {
            0
        };
        if s.rises >= RESTART_RISES {
            // The change grew update after update: the pairs no longer describe the
            // revolution's map (the operating point moved, or settling ran at other inputs),
            // so they are dropped and this update steps plainly.
            acceleration.restart(self.settings.relaxation);
            s.rises = 0;
        }
        s.last_change = change;
        let next = acceleration.next(&x, &r);
        let nb = s.bushing.nodes.len();
        self.bushing
            .set(&mut s.bushing, &next[..nb])
            .map_err(fail)?;
        self.piston.set(&mut s.piston, &next[nb..]).map_err(fail)?;
        s.updates += 1;
        for (m, e) in s.period_balance.iter_mut().zip(&mut s.energy) {
            *m = *e / period;
            *e = 0.0;
        }
        (s.period_time, s.period_angle, s.t_dc_time, s.t_case_time) = (0.0, 0.0, 0.0, 0.0);
        self.work.updates += 1;
        self.work.update_seconds += clock.elapsed().as_secs_f64();
        Ok(())
    }

    /// The bodies' new fields with their common warming through the film solved at once: the
    /// revolution's film saw the walls of the revolution before, and since the film conducts
    /// far better than the solids, each body's wall is held near the other's last
    /// temperature. How much each body's wall warms where it faced the film, `d_p` and `d_b`
    /// (means over the cells weighted by the film's coefficient), moves the other body by its
    /// response to the other wall all one kelvin warmer ([`bodies::Solved::response`]): `d_p
    /// = a_p + c_p d_b`, `d_b = a_b + c_b d_p`, solved together. At a fixed point both are
    /// zero, so the fixed points are the plain revolution's: only the iteration is faster.
    fn common_mode(
        &self,
        s: &ThermalState,
        bushing: bodies::Solved,
        piston: bodies::Solved,
    ) -> (Vec<f64>, Vec<f64>) {
        // The exposure-weighted mean of a surface field less `less`.
        let mean = |body: &ThermalBody, nodes: &[f64], exposure: &[f64], less: Option<&[f64]>| {
            let w: f64 = exposure.iter().sum();
            if w <= 0.0 {
                return 0.0;
            }
            let surface = body.surface_of(nodes);
            (0..surface.len())
                .map(|c| (surface[c] - less.map_or(0.0, |l| l[c])) * exposure[c])
                .sum::<f64>()
                / w
        };
        let (p, b) = (&self.piston, &self.bushing);
        let a_p = mean(p, &piston.nodes, &piston.exposure, Some(&s.piston.surface));
        let c_p = mean(p, &piston.response, &piston.exposure, None);
        let a_b = mean(
            b,
            &bushing.nodes,
            &bushing.exposure,
            Some(&s.bushing.surface),
        );
        let c_b = mean(b, &bushing.response, &bushing.exposure, None);
        // Nearly singular where neither body gives its heat to the oils: left to the
        // acceleration.
        let det = 1.0 - c_p * c_b;
        let (d_p, d_b) = if det > 1e-3 {
            let d_p = (a_p + c_p * a_b) / det;
            (d_p, a_b + c_b * d_p)
        } else {
            (0.0, 0.0)
        };
        let moved = |solved: bodies::Solved, x: f64| -> Vec<f64> {
            solved
                .nodes
                .iter()
                .zip(&solved.response)
                .map(|(t, r)| t + x * r)
                .collect()
        };
        (moved(bushing, d_p), moved(piston, d_b))
    }
}
