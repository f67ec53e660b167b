//! The displacement chamber (`chamber = build_up`): the pressure that the piston's
//! displacement, the valve plate's two ports and the gap's leakage build up in the chamber,
//!
//! ```text
//! V / K(p) dp/dt = -dV/dt - Q_HP - Q_LP - Q_gap,      V = V_dead + A_K (l_Z0 - s_K),
//! Q_port = C_d A_port(phi) sqrt(2 / rho) dp / (dp² + dp_lam²)^(1/4),   dp = p - p_port,
//! ```
//!
//! `Q_gap` the flow into the gap at its DC end, the port flows positive out of the chamber.
//! The orifice law is the turbulent `C_d A sqrt(2 dp / rho)` above `dp_lam` and linear
//! (laminar) below it, so the flow is smooth through `dp = 0`. With a port open the chamber's
//! time constant is microseconds, far below the film's steps: the pressure is advanced by
//! backward Euler in sub-steps of at most `chamber_step` of shaft angle, each solved exactly
//! (the residual rises monotonically with `p`: bracketed Newton).
//!
//! **The valve plate** ([`ValvePlate`]): the high-pressure port serves the displacement stroke
//! (0..180° from ODC), the low-pressure port the suction stroke. Each port opens
//! `port_land_angle` after its stroke's dead centre: the high-pressure port first through a
//! silencing notch whose area grows linearly to `port_notch_area` over `port_notch_angle`
//! (the pre-compression by the port's own oil), then the kidney, whose area grows linearly to
//! `port_area` over `port_ramp_angle`; the low-pressure port by its kidney's ramp at once (a
//! notch there would throttle the suction that follows IDC until the chamber cavitates). Each
//! closes by the same ramp, reaching zero at the next dead centre; in the land between the
//! chamber is closed. The reference pump's timing (the published case gives no valve plate)
//! is [`ValvePlate::default`].
//!
//! Simplifications, named: one pressure in the chamber and its kidney canal; the oil's bulk
//! modulus at the chamber pressure and `T_DC`, without entrained air; below `p_cav` the
//! chamber pressure is held at `p_cav` (the vapour's volume is not tracked, so the oil that a
//! cavitating chamber lacks is not made up later); the port areas are a function of the shaft
//! angle (a trapezoid with a notch), not the valve plate's drawn geometry; the leakage of the
//! last balance is held over the internal step.

use crate::error::ParamError;
use crate::fluid::Fluid;
use crate::hydraulics;
use crate::motion::kinematics::piston_motion;
use crate::params::{Geometry, in_range, positive};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Where the chamber pressure comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ChamberModel {
    /// The input `p_DC` (a system model computes it).
    #[default]
    Input,
    /// Built up in the chamber from the ports' pressures `p_HP`, `p_LP` (this module).
    BuildUp,
}

/// The valve plate's ports as the chamber sees them over the shaft angle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ValvePlate {
    /// The kidney's full open area, m².
    pub port_area: f64,
    /// The high-pressure port's notch: its largest area (where the kidney starts to open), m².
    pub notch_area: f64,
    /// The high-pressure port's notch: its length ahead of the kidney, rad.
    pub notch_angle: f64,
    /// The kidney's opening and closing ramp, rad.
    pub ramp_angle: f64,
    /// The closed angle after each dead centre before the next port's notch opens, rad.
    pub land_angle: f64,
}

impl Default for ValvePlate {
    /// The reference pump's timing: a 150 mm² kidney (about half the bore's cross-section),
    /// a 12° notch of up to 3 mm², 10° ramps, 1° closed after each dead centre.
    fn default() -> Self {
        Self {
            port_area: 150e-6,
            notch_area: 3e-6,
            notch_angle: 12f64.to_radians(),
            ramp_angle: 10f64.to_radians(),
            land_angle: 1f64.to_radians(),
        }
    }
}

impl ValvePlate {
    /// The open areas of the high- and the low-pressure port at shaft angle `phi` (rad from
    /// ODC, any range), m².
    pub fn areas(&self, phi: f64) -> (f64, f64) {
        let phi = phi.rem_euclid(TAU);
        if phi < PI {
            (self.open_area(phi, true), 0.0)
        } else {
            (0.0, self.open_area(phi - PI, false))
        }
    }

    /// The area of the port of a stroke `x` rad after its dead centre (`0 <= x < pi`), with
    /// or without the notch.
    fn open_area(&self, x: f64, notched: bool) -> f64 {
        let opened = x - self.land_angle;
        let (notch_angle, notch_area) = if notched {
            (self.notch_angle, self.notch_area)
        } else {
            (0.0, 0.0)
        };
        let rising = if opened <= 0.0 {
            0.0
        } else if opened < notch_angle {
            notch_area * opened / notch_angle
        } else {
            let ramp = ((opened - notch_angle) / self.ramp_angle).min(1.0);
            notch_area + (self.port_area - notch_area) * ramp
        };
        let closing = self.port_area * ((PI - x) / self.ramp_angle).clamp(0.0, 1.0);
        rising.min(closing)
    }
}

/// The chamber's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChamberParams {
    pub model: ChamberModel,
    pub valve_plate: ValvePlate,
    /// Volume besides the bore's at IDC (kidney canal), m³.
    pub v_dead: f64,
    /// Discharge coefficient of the ports.
    pub cd: f64,
    /// Pressure difference below which a port's flow is laminar (linear), Pa.
    pub dp_laminar: f64,
    /// Longest sub-step of the pressure build-up, rad of shaft angle.
    pub step_angle: f64,
}

impl Default for ChamberParams {
    /// The reference pump: the kidney canal taken as half the bore's cross-section over
    /// `length_canal_B` (1.48 cm³), `C_d` 0.7, laminar below 0.1 bar, sub-steps of 0.05°.
    fn default() -> Self {
        let g = Geometry::default();
        Self {
            model: ChamberModel::Input,
            valve_plate: ValvePlate::default(),
            v_dead: 0.5 * area_k(&g) * g.length_canal_b,
            cd: 0.7,
            dp_laminar: 1e4,
            step_angle: 0.05f64.to_radians(),
        }
    }
}

impl ChamberParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        let v = &self.valve_plate;
        positive("V_dead", self.v_dead)?;
        positive("port_area", v.port_area)?;
        in_range("port_notch_area", v.notch_area, 0.0, v.port_area)?;
        in_range("port_cd", self.cd, 1e-3, 1.0)?;
        positive("port_dp_laminar", self.dp_laminar)?;
        in_range(
            "chamber_step",
            self.step_angle,
            1e-4f64.to_radians(),
            1f64.to_radians(),
        )?;
        in_range("port_land_angle", v.land_angle, 0.0, 0.5 * PI)?;
        in_range(
            "port_notch_angle",
            v.notch_angle,
            1e-3f64.to_radians(),
            0.5 * PI,
        )?;
        in_range(
            "port_ramp_angle",
            v.ramp_angle,
            1e-3f64.to_radians(),
            0.5 * PI,
        )?;
        let open = v.land_angle + v.notch_angle;
        if open + v.ramp_angle >= PI {
            return Err(ParamError::new(
                "port_ramp_angle",
                v.ramp_angle,
                format!(
                    "port_land_angle + port_notch_angle + port_ramp_angle must stay below 180° (the port would not open before it closes; land and notch are {:.3}°)",
                    open.to_degrees()
                ),
            ));
        }
        Ok(())
    }
}

/// The piston's cross-section `pi d_K² / 4`, m².
pub fn area_k(g: &Geometry) -> f64 {
    0.25 * PI * g.d_k * g.d_k
}

/// The pressures of the ports, Pa (absolute).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ports {
    pub p_hp: f64,
    pub p_lp: f64,
}

/// The chamber's state (part of the FMU state).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ChamberState {
    /// Pressure, Pa (absolute).
    pub p: f64,
    /// Flows out of the chamber into the high- and the low-pressure port, m³/s.
    pub q_hp: f64,
    pub q_lp: f64,
    /// Volume, m³.
    pub volume: f64,
    /// The power the piston gives the oil, `p (-dV/dt)`, W.
    pub p_displacement: f64,
}

/// What one [`Chamber::advance`] moved: volumes through the ports, m³, and the displacement
/// work, J.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChamberFlow {
    pub v_hp: f64,
    pub v_lp: f64,
    pub work: f64,
}

/// The chamber of one piston: its parameters and the oil's properties.
pub struct Chamber<'a> {
    pub params: &'a ChamberParams,
    pub geometry: &'a Geometry,
    pub fluid: &'a Fluid,
    /// The oil's temperature in the chamber, K.
    pub t_dc: f64,
    /// The floor of the chamber pressure (`p_cav`), Pa.
    pub p_floor: f64,
    /// The ceiling (the fluid models' range), Pa.
    pub p_ceiling: f64,
}

impl Chamber<'_> {
    /// The chamber's volume and its rate `dV/dt` at shaft angle `phi`, speed `omega` and swash
    /// angle `beta`, m³ and m³/s.
    pub fn volume(&self, phi: f64, omega: f64, beta: f64) -> (f64, f64) {
        let m = piston_motion(self.geometry, phi, omega, beta);
        let a = area_k(self.geometry);
        (
            self.params.v_dead + a * (self.geometry.l_z0 - m.stroke),
            -a * m.velocity,
        )
    }

    /// The chamber at a pressure `p` given from outside (the input `p_DC`): no port flows.
    pub fn held(&self, p: f64, phi: f64, omega: f64, beta: f64) -> ChamberState {
        let (volume, dv) = self.volume(phi, omega, beta);
        ChamberState {
            p,
            volume,
            p_displacement: -p * dv,
            ..ChamberState::default()
        }
    }

    /// A port's flow out of the chamber at chamber pressure `p`, with its derivative by `p`.
    fn orifice(&self, area: f64, p: f64, p_port: f64, rho: f64) -> (f64, f64) {
        let c = self.params;
        hydraulics::orifice(c.cd, area, rho, p - p_port, c.dp_laminar)
    }

    /// The state at shaft angle `phi` where the port flows balance the displacement and the
    /// gap's flow `q_gap` (the start of a run); a closed chamber takes the pressure of the
    /// port it last left.
    pub fn start(&self, phi: f64, omega: f64, beta: f64, q_gap: f64, ports: Ports) -> ChamberState {
        let (a_hp, a_lp) = self.params.valve_plate.areas(phi);
        let (volume, dv) = self.volume(phi, omega, beta);
        let p = if a_hp + a_lp > 0.0 {
            self.solve(0.0, ports.p_hp, (a_hp, a_lp), dv + q_gap, ports)
        } else if phi.rem_euclid(TAU) < PI {
            ports.p_lp.max(self.p_floor)
        } else {
            ports.p_hp.max(self.p_floor)
        };
        self.state_at(p, volume, dv, (a_hp, a_lp), ports)
    }

    /// The chamber moved on by `dt` seconds from `state` at shaft angle `phi` (the step's
    /// start), with the gap's flow `q_gap` held over it. Returns what went through the ports.
    #[allow(clippy::too_many_arguments)]
    pub fn advance(
        &self,
        state: &mut ChamberState,
        phi: f64,
        omega: f64,
        beta: f64,
        dt: f64,
        q_gap: f64,
        ports: Ports,
    ) -> ChamberFlow {
        let n = ((omega * dt / self.params.step_angle).ceil() as usize).max(1);
        let tau = dt / n as f64;
        let mut flow = ChamberFlow::default();
        let mut volume_before = self.volume(phi, omega, beta).0;
        for k in 1..=n {
            let at = phi + omega * tau * k as f64;
            let areas = self.params.valve_plate.areas(at);
            let (volume, dv) = self.volume(at, omega, beta);
            let k_bulk = self.fluid.state(state.p, self.t_dc).bulk_modulus;
            let c = volume / (k_bulk * tau);
            // The volume's change over the sub-step, not its rate at the end: what the ports
            // pass then adds up to what the piston swept, to round-off.
            let swept = (volume - volume_before) / tau;
            volume_before = volume;
            let p = self.solve(c, state.p, areas, swept + q_gap, ports);
            *state = self.state_at(p, volume, dv, areas, ports);
            flow.v_hp += state.q_hp * tau;
            flow.v_lp += state.q_lp * tau;
            flow.work += state.p_displacement * tau;
        }
        flow
    }

    fn state_at(
        &self,
        p: f64,
        volume: f64,
        dv: f64,
        (a_hp, a_lp): (f64, f64),
        ports: Ports,
    ) -> ChamberState {
        let rho = self.fluid.state(p, self.t_dc).rho;
        ChamberState {
            p,
            q_hp: self.orifice(a_hp, p, ports.p_hp, rho).0,
            q_lp: self.orifice(a_lp, p, ports.p_lp, rho).0,
            volume,
            p_displacement: -p * dv,
        }
    }

    /// The pressure `p` of `c (p - p_old) + Q_HP(p) + Q_LP(p) + q_out = 0` (`c = V / (K dt)`,
    /// 0 for the quasi-steady start), held within the floor and the ceiling. The residual
    /// rises with `p`: Newton inside a bracket that bisection keeps.
    fn solve(&self, c: f64, p_old: f64, (a_hp, a_lp): (f64, f64), q_out: f64, ports: Ports) -> f64 {
        let rho = self.fluid.state(p_old, self.t_dc).rho;
        let residual = |p: f64| {
            let (q_hp, d_hp) = self.orifice(a_hp, p, ports.p_hp, rho);
            let (q_lp, d_lp) = self.orifice(a_lp, p, ports.p_lp, rho);
            (c * (p - p_old) + q_hp + q_lp + q_out, c + d_hp + d_lp)
        };
        hydraulics::rising_root(residual, self.p_floor, self.p_ceiling, p_old)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::FluidParams;

    fn fluid() -> Fluid {
        Fluid::new(FluidParams {
            model: crate::params::FluidModel::Constant,
            ..FluidParams::default()
        })
    }

    fn chamber<'a>(params: &'a ChamberParams, g: &'a Geometry, fluid: &'a Fluid) -> Chamber<'a> {
        Chamber {
            params,
            geometry: g,
            fluid,
            t_dc: 318.15,
            p_floor: 0.2e5,
            p_ceiling: 1e9,
        }
    }

    #[test]
    fn ports_open_by_notch_and_ramp_and_close_at_the_dead_centres() {
        let v = ValvePlate::default();
        let at = |deg: f64| v.areas(deg.to_radians());
        assert_eq!(at(0.5), (0.0, 0.0));
        // Half the notch: 1° land + 6°.
        assert!((at(7.0).0 - 1.5e-6).abs() < 1e-12);
        // Half the ramp after the notch.
        assert!((at(18.0).0 - (3e-6 + 0.5 * 147e-6)).abs() < 1e-12);
        assert!((at(90.0).0 - 150e-6).abs() < 1e-15);
        assert!((at(175.0).0 - 75e-6).abs() < 1e-12);
        assert_eq!(at(180.5), (0.0, 0.0));
        assert!((at(270.0).1 - 150e-6).abs() < 1e-15 && at(270.0).0 == 0.0);
        // The low-pressure port has no notch: half its ramp 1° + 5° after IDC.
        assert!((at(186.0).1 - 75e-6).abs() < 1e-12);
        assert!((at(270.0 + 360.0).1 - 150e-6).abs() < 1e-15);
    }

    #[test]
    fn a_closed_chamber_compresses_by_its_bulk_modulus() {
        // Ports shut: V dp = -K dV, so p rises by K A_K ds / V for a small stroke ds.
        let g = Geometry::default();
        let f = fluid();
        let mut params = ChamberParams::default();
        params.valve_plate.land_angle = 30f64.to_radians();
        let c = chamber(&params, &g, &f);
        let (omega, beta) = (261.8, 14f64.to_radians());
        let (phi0, dt) = (5f64.to_radians(), 1e-5);
        let mut s = ChamberState {
            p: 1e5,
            ..c.start(
                phi0,
                omega,
                beta,
                0.0,
                Ports {
                    p_hp: 320e5,
                    p_lp: 1e5,
                },
            )
        };
        let (v0, _) = c.volume(phi0, omega, beta);
        c.advance(
            &mut s,
            phi0,
            omega,
            beta,
            dt,
            0.0,
            Ports {
                p_hp: 320e5,
                p_lp: 1e5,
            },
        );
        let (v1, _) = c.volume(phi0 + omega * dt, omega, beta);
        let k = FluidParams::default().k_const;
        let exact = 1e5 + k * (v0 / v1).ln();
        eprintln!(
            "closed chamber: {} Pa rise, exact {}",
            s.p - 1e5,
            exact - 1e5
        );
        assert!(
            (s.p - exact).abs() < 1e-4 * (exact - 1e5),
            "{} vs {exact}",
            s.p
        );
    }

    #[test]
    fn an_open_chamber_settles_where_the_port_takes_the_displacement() {
        // Mid-stroke, kidney fully open: the orifice passes -dV/dt at p - p_HP = rho/2 (Q/(C_d A))².
        let g = Geometry::default();
        let f = fluid();
        let params = ChamberParams::default();
        let c = chamber(&params, &g, &f);
        let (omega, beta, phi) = (261.8, 14f64.to_radians(), 90f64.to_radians());
        let ports = Ports {
            p_hp: 320e5,
            p_lp: 1e5,
        };
        let s = c.start(phi, omega, beta, 0.0, ports);
        let (_, dv) = c.volume(phi, omega, beta);
        let rho = FluidParams::default().rho_const;
        let q = -dv;
        let turbulent = 0.5 * rho * (q / (0.7 * 150e-6)).powi(2);
        // With the laminar blend, dp² / sqrt(dp² + dp_lam²) is the turbulent law's dp.
        let dp = s.p - 320e5;
        let blended = dp * dp / (dp * dp + 1e8).sqrt();
        assert!(
            (blended / turbulent - 1.0).abs() < 1e-6,
            "{dp} vs {turbulent}"
        );
        assert!((s.q_hp - q).abs() < 1e-9 * q);
        // The same from a transient: held there, it converges to the same pressure.
        let mut t = ChamberState { p: 300e5, ..s };
        for _ in 0..50 {
            c.advance(&mut t, phi, 0.0, beta, 1e-5, dv, ports);
        }
        assert!((t.p - s.p).abs() < 1.0, "{} vs {}", t.p, s.p);
    }

    #[test]
    fn over_a_revolution_the_ports_pass_the_displaced_mass() {
        // What the piston displaces goes out through the ports: over a periodic revolution the
        // mass through them nets to zero (volumes do not: the oil leaves compressed and comes
        // in expanded, by the loop's work over K). Density exp((p - p0)/K) at constant K.
        let g = Geometry::default();
        let f = fluid();
        let params = ChamberParams::default();
        let c = chamber(&params, &g, &f);
        let (omega, beta) = (261.8, 14f64.to_radians());
        let ports = Ports {
            p_hp: 320e5,
            p_lp: 1e5,
        };
        let k = FluidParams::default().k_const;
        let mut s = c.start(0.0, omega, beta, 0.0, ports);
        let dt = params.step_angle / omega;
        let steps = (TAU / params.step_angle).round() as usize;
        let (mut v_hp, mut mass) = (0.0, 0.0);
        for rev in 0..2 {
            (v_hp, mass) = (0.0, 0.0);
            for n in 0..steps {
                let phi = (rev * steps + n) as f64 * params.step_angle;
                let flow = c.advance(&mut s, phi, omega, beta, dt, 0.0, ports);
                v_hp += flow.v_hp;
                mass += ((s.p - 1e5) / k).exp() * (flow.v_hp + flow.v_lp);
            }
        }
        let stroke_volume = area_k(&g) * 2.0 * g.r_b() * beta.tan();
        eprintln!(
            "over a revolution: net mass {:.2e} of the stroke, delivered {:.4}",
            mass / stroke_volume,
            v_hp / stroke_volume
        );
        assert!(
            (mass / stroke_volume).abs() < 1e-4,
            "net {mass} of {stroke_volume}"
        );
        // Delivered: the stroke less what compressing the chamber's oil costs (V_max dp / K,
        // 2.5 % here), less a little of what the closed land compresses.
        let delivered = v_hp / stroke_volume;
        assert!((0.96..0.985).contains(&delivered), "{delivered}");
    }
}
