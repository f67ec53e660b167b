//! The pump's circuit (the `PistonGapCircuit` FMU): the high-pressure line between the pump's
//! chambers and its load, the relief valve that limits its pressure, the tank on the
//! low-pressure side and the case the gaps leak into,
//!
//! ```text
//! V_line / K_line dp/dt = sum_k Q_in,k - Q_load(p) - Q_relief(p),
//! Q_load   = load_cd A_load sqrt(2 / rho) dp / (dp² + dp_lam²)^(1/4),   dp = p - p_tank,
//! Q_relief = relief_gradient (p - p_relief)  where p > p_relief, else 0,
//! ```
//!
//! `Q_in,k` the flow of chamber `k` into the high-pressure port, `A_load` an input (a throttle
//! the system opens or closes). The tank and the case hold their pressures; the case drain is
//! the sum of the gaps' leakage. Backward Euler in sub-steps of at most `step_max`, each solved
//! exactly (the residual rises with the pressure).
//!
//! **Where the chambers are** ([`ChamberSite`]): in the pistons (each PistonGap instance with
//! `chamber = build_up` gives its `Q_HP_port_mean` as `Q_in,k`), or here: the circuit then
//! holds the nine displacement chambers ([`crate::motion::chamber`], 40° apart, at the inputs
//! shaft speed and swash angle), each losing its gap's leakage (the input `Q_leak_k`, held
//! over the step), and gives their pressures `p_DC_k` to PistonGap instances with
//! `chamber = input`. In sub-steps of at most `chamber_step` of shaft angle the chambers move
//! first, at the line's pressure of the sub-step before, then the line with their flows.
//!
//! Simplifications, named: one pressure in the line (no wave propagation: a line short
//! against the wavelength of the flow ripple); an effective bulk modulus `K_line` and density
//! constant (the hose's compliance goes into `K_line`); a relief valve without dynamics
//! (its flow a linear function of the pressure above cracking); up to [`CHAMBERS`] chambers
//! (unconnected inputs are 0).

use crate::error::ParamError;
use crate::fluid::Fluid;
use crate::hydraulics::{orifice, rising_root};
use crate::motion::chamber::{Chamber, ChamberParams, ChamberState, Ports};
use crate::params::{FluidModel, FluidParams, Geometry, in_range, positive};
use serde::{Deserialize, Serialize};

/// Chambers whose flows the circuit takes (a nine-piston pump).
pub const CHAMBERS: usize = 9;

/// Largest flow accepted at an input, m³/s.
pub const FLOW_MAX: f64 = 1.0;

/// Where the displacement chambers are modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ChamberSite {
    /// In the PistonGap instances (`chamber = build_up`): their port flows are the inputs.
    #[default]
    Pistons,
    /// In the circuit: the chamber pressures are outputs for the pistons' `p_DC`.
    Circuit,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CircuitParams {
    /// Where the chambers are.
    pub chambers: ChamberSite,
    /// With the chambers here: the pump's geometry (piston diameter, pitch diameter, chamber
    /// length at ODC), the chambers and ports, chamber 1's shaft angle at the start (rad, 0 =
    /// ODC; chamber `k` is `(k - 1) 40°` ahead), the chambers' pressure floor (Pa).
    pub geometry: Geometry,
    pub chamber: ChamberParams,
    pub phi0: f64,
    pub p_cav: f64,
    /// Volume of the high-pressure line, m³.
    pub v_line: f64,
    /// Effective bulk modulus of the line (oil and hose), Pa.
    pub k_line: f64,
    /// Oil density, kg/m³.
    pub rho: f64,
    /// Discharge coefficient of the load orifice.
    pub load_cd: f64,
    /// Pressure difference below which the load orifice's flow is laminar, Pa.
    pub dp_laminar: f64,
    /// Cracking pressure of the relief valve (absolute), Pa.
    pub p_relief: f64,
    /// The relief valve's flow per pressure above cracking, m³/(s Pa).
    pub relief_gradient: f64,
    /// Tank (low-pressure port) and case pressures (absolute), Pa.
    pub p_tank: f64,
    pub p_case: f64,
    /// The line's pressure at the start (absolute), Pa.
    pub p_start: f64,
    /// Longest sub-step, s.
    pub step_max: f64,
}

impl Default for CircuitParams {
    /// A one-litre line of the reference oil (rigid walls), the tank and the case at 1 bar,
    /// a relief valve cracking at 350 bar that passes the pump's full flow (140 l/min) 20 bar
    /// above, the line starting at the tank's pressure.
    fn default() -> Self {
        Self {
            chambers: ChamberSite::Pistons,
            geometry: Geometry::default(),
            chamber: ChamberParams::default(),
            phi0: 0.0,
            p_cav: 0.2e5,
            v_line: 1e-3,
            k_line: 1.586e9,
            rho: 871.0,
            load_cd: 0.7,
            dp_laminar: 1e4,
            p_relief: 350e5,
            relief_gradient: 140.0 / 6e4 / 20e5,
            p_tank: 1e5,
            p_case: 1e5,
            p_start: 1e5,
            step_max: 1e-5,
        }
    }
}

impl CircuitParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("V_line", self.v_line)?;
        in_range("K_line", self.k_line, 1e6, 1e11)?;
        in_range("rho_line", self.rho, 100.0, 3000.0)?;
        in_range("load_cd", self.load_cd, 1e-3, 1.0)?;
        positive("load_dp_laminar", self.dp_laminar)?;
        in_range("p_relief", self.p_relief, 0.0, 1e9)?;
        in_range("relief_gradient", self.relief_gradient, 0.0, 1.0)?;
        in_range("p_tank", self.p_tank, 0.0, 1e9)?;
        in_range("p_case", self.p_case, 0.0, 1e9)?;
        in_range("p_start", self.p_start, 0.0, 1e9)?;
        in_range("step_max", self.step_max, 1e-9, 1.0)?;
        if self.chambers == ChamberSite::Circuit {
            let g = &self.geometry;
            in_range("d_K", g.d_k, 1e-3, 1.0)?;
            in_range("d_B", g.d_b, g.d_k, 10.0)?;
            in_range("l_Z0", g.l_z0, 1e-3, 1.0)?;
            self.chamber.validate()?;
            in_range("phi0", self.phi0, -1e3, 1e3)?;
            in_range("p_cav", self.p_cav, 0.0, self.p_tank)?;
        }
        Ok(())
    }
}

/// What the pump and the system give the circuit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CircuitInputs {
    /// Flow of each chamber into the high-pressure port, m³/s (negative: back into it).
    pub q_in: [f64; CHAMBERS],
    /// Leakage of each piston's gap into the case, m³/s.
    pub q_leak: [f64; CHAMBERS],
    /// Open area of the load orifice, m².
    pub a_load: f64,
    /// With the chambers here: shaft speed (rad/s, >= 0) and swash angle (rad).
    pub shaft_speed: f64,
    pub swash_angle: f64,
}

impl Default for CircuitInputs {
    /// No flow; the load orifice that passes the reference pump's 140 l/min at 320 bar.
    fn default() -> Self {
        Self {
            q_in: [0.0; CHAMBERS],
            q_leak: [0.0; CHAMBERS],
            a_load: 12.3e-6,
            shaft_speed: 2500.0 * std::f64::consts::PI / 30.0,
            swash_angle: 14f64.to_radians(),
        }
    }
}

const Q_IN: [&str; CHAMBERS] = [
    "Q_in_1", "Q_in_2", "Q_in_3", "Q_in_4", "Q_in_5", "Q_in_6", "Q_in_7", "Q_in_8", "Q_in_9",
];
const Q_LEAK: [&str; CHAMBERS] = [
    "Q_leak_1", "Q_leak_2", "Q_leak_3", "Q_leak_4", "Q_leak_5", "Q_leak_6", "Q_leak_7", "Q_leak_8",
    "Q_leak_9",
];

impl CircuitInputs {
    /// Refuses NaN, infinities and values outside the contract, naming the variable.
    pub fn validate(&self) -> Result<(), ParamError> {
        for k in 0..CHAMBERS {
            in_range(Q_IN[k], self.q_in[k], -FLOW_MAX, FLOW_MAX)?;
            in_range(Q_LEAK[k], self.q_leak[k], -FLOW_MAX, FLOW_MAX)?;
        }
        in_range("A_load", self.a_load, 0.0, 1.0)?;
        in_range(
            "shaft_speed",
            self.shaft_speed,
            0.0,
            crate::model::SHAFT_SPEED_MAX,
        )?;
        in_range("swash_angle", self.swash_angle, -0.5, 0.5)
    }
}

/// What the circuit reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CircuitOutputs {
    /// The high-pressure line's pressure, the tank's and the case's, Pa.
    pub p_hp: f64,
    pub p_lp: f64,
    pub p_case: f64,
    /// Flows through the load orifice and the relief valve, m³/s: at the end of the step and
    /// averaged over it.
    pub q_load: f64,
    pub q_relief: f64,
    pub q_load_mean: f64,
    pub q_relief_mean: f64,
    /// The chambers' flow into the line and the gaps' into the case, m³/s.
    pub q_in: f64,
    pub q_drain: f64,
    /// Hydraulic power into the load, `(p_HP - p_tank) Q_load`, W.
    pub p_load: f64,
    /// With the chambers here: their pressures, Pa (0 otherwise).
    #[serde(default)]
    pub p_dc: [f64; CHAMBERS],
}

/// The circuit's state (the FMU state).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CircuitState {
    pub time: f64,
    pub p_line: f64,
    pub outputs: CircuitOutputs,
    /// With the chambers here: chamber 1's shaft angle (rad, unwrapped) and the chambers.
    #[serde(default)]
    pub phi: f64,
    #[serde(default)]
    pub chambers: [ChamberState; CHAMBERS],
}

#[derive(Debug, Clone, PartialEq)]
pub struct Circuit {
    params: CircuitParams,
    state: CircuitState,
    /// The oil of the chambers here: constant, the line's density and bulk modulus.
    fluid: Fluid,
}

/// The pitch between neighbouring chambers, rad.
const PITCH: f64 = std::f64::consts::TAU / CHAMBERS as f64;

impl Circuit {
    pub fn new(params: CircuitParams) -> Result<Self, ParamError> {
        params.validate()?;
        let fluid = Fluid::new(FluidParams {
            model: FluidModel::Constant,
            rho_const: params.rho,
            k_const: params.k_line,
            ..FluidParams::default()
        });
        let mut circuit = Self {
            params,
            state: CircuitState {
                time: 0.0,
                p_line: params.p_start,
                outputs: CircuitOutputs::default(),
                phi: params.phi0,
                chambers: [ChamberState::default(); CHAMBERS],
            },
            fluid,
        };
        circuit.set_outputs(&CircuitInputs::default(), (0.0, 0.0), 0.0);
        Ok(circuit)
    }

    pub fn params(&self) -> &CircuitParams {
        &self.params
    }

    pub fn state(&self) -> &CircuitState {
        &self.state
    }

    pub fn outputs(&self) -> &CircuitOutputs {
        &self.state.outputs
    }

    /// Takes a saved state (checked: finite, within the pressure range).
    pub fn set_state(&mut self, state: CircuitState) -> Result<(), ParamError> {
        in_range("the state's line pressure", state.p_line, 0.0, 1e9)?;
        if !state.time.is_finite() {
            return Err(ParamError::new(
                "the state's time",
                state.time,
                "must be finite",
            ));
        }
        self.state = state;
        Ok(())
    }

    /// With the chambers here, the chambers of the circuit.
    fn chambers(&self) -> Option<Chamber<'_>> {
        (self.params.chambers == ChamberSite::Circuit).then_some(Chamber {
            params: &self.params.chamber,
            geometry: &self.params.geometry,
            fluid: &self.fluid,
            t_dc: 318.15,
            p_floor: self.params.p_cav,
            p_ceiling: 1e9,
        })
    }

    fn ports(&self, p_line: f64) -> Ports {
        Ports {
            p_hp: p_line,
            p_lp: self.params.p_tank,
        }
    }

    /// The outputs at the start: the line at `p_start` (the chambers here where their ports
    /// balance the displacement).
    pub fn initialize(&mut self, inputs: &CircuitInputs) -> Result<(), ParamError> {
        inputs.validate()?;
        self.state.p_line = self.params.p_start;
        self.state.phi = self.params.phi0;
        if let Some(chamber) = self.chambers() {
            let ports = self.ports(self.state.p_line);
            let (omega, beta) = (inputs.shaft_speed, inputs.swash_angle);
            // Without the gaps' leakage: the start's outputs depend on the parameters and the
            // speed and swash angle alone, so that an importer's initialisation iterations
            // (which pass the pistons' leakage in) settle at once.
            let start: [ChamberState; CHAMBERS] = std::array::from_fn(|k| {
                let phi = self.state.phi + PITCH * k as f64;
                chamber.start(phi, omega, beta, 0.0, ports)
            });
            self.state.chambers = start;
        }
        let flows = self.flows(self.state.p_line, inputs.a_load);
        let q_in = match self.params.chambers {
            ChamberSite::Circuit => self.state.chambers.iter().map(|ch| ch.q_hp).sum(),
            ChamberSite::Pistons => inputs.q_in.iter().sum(),
        };
        self.set_outputs(inputs, flows, q_in);
        Ok(())
    }

    /// Flows through the load orifice and the relief valve at line pressure `p`, with their
    /// derivatives' sum.
    fn flows_with_slope(&self, p: f64, a_load: f64) -> (f64, f64, f64) {
        let c = &self.params;
        let (q_load, d_load) = orifice(c.load_cd, a_load, c.rho, p - c.p_tank, c.dp_laminar);
        let (q_relief, d_relief) = if p > c.p_relief {
            (c.relief_gradient * (p - c.p_relief), c.relief_gradient)
        } else {
            (0.0, 0.0)
        };
        (q_load, q_relief, d_load + d_relief)
    }

    fn flows(&self, p: f64, a_load: f64) -> (f64, f64) {
        let (q_load, q_relief, _) = self.flows_with_slope(p, a_load);
        (q_load, q_relief)
    }

    /// Advances by `h` seconds with `inputs` held; on error the state is unchanged.
    pub fn do_step(&mut self, h: f64, inputs: &CircuitInputs) -> Result<(), ParamError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(ParamError::new(
                "communicationStepSize",
                h,
                "must be finite and > 0",
            ));
        }
        inputs.validate()?;
        let here = self.params.chambers == ChamberSite::Circuit;
        let mut n = (h / self.params.step_max).ceil();
        if here {
            n = n.max((inputs.shaft_speed * h / self.params.chamber.step_angle).ceil());
        }
        let n = n.clamp(1.0, 1e7) as usize;
        let tau = h / n as f64;
        let c = self.params.v_line / (self.params.k_line * tau);
        let (mut v_load, mut v_relief, mut v_in) = (0.0, 0.0, 0.0);
        let mut p = self.state.p_line;
        let mut chambers = self.state.chambers;
        let mut phi = self.state.phi;
        for _ in 0..n {
            let q_in = match self.chambers() {
                Some(chamber) => {
                    // The chambers at the line's pressure of the sub-step before.
                    let ports = self.ports(p);
                    let (omega, beta) = (inputs.shaft_speed, inputs.swash_angle);
                    let mut q = 0.0;
                    for (k, state) in chambers.iter_mut().enumerate() {
                        let at = phi + PITCH * k as f64;
                        let flow =
                            chamber.advance(state, at, omega, beta, tau, inputs.q_leak[k], ports);
                        q += flow.v_hp / tau;
                    }
                    phi += omega * tau;
                    q
                }
                None => inputs.q_in.iter().sum(),
            };
            let p_old = p;
            let residual = |p: f64| {
                let (q_load, q_relief, slope) = self.flows_with_slope(p, inputs.a_load);
                (c * (p - p_old) + q_load + q_relief - q_in, c + slope)
            };
            p = rising_root(residual, 0.0, 1e9, p_old);
            let (q_load, q_relief) = self.flows(p, inputs.a_load);
            v_load += q_load * tau;
            v_relief += q_relief * tau;
            v_in += q_in * tau;
        }
        self.state.p_line = p;
        self.state.chambers = chambers;
        self.state.phi = phi;
        self.state.time += h;
        let flows = self.flows(p, inputs.a_load);
        self.set_outputs(inputs, flows, v_in / h);
        let o = &mut self.state.outputs;
        (o.q_load_mean, o.q_relief_mean) = (v_load / h, v_relief / h);
        Ok(())
    }

    /// The outputs at the line's current pressure, with the flows through the load and the
    /// relief valve and the chambers' flow into the line `q_in`.
    fn set_outputs(&mut self, inputs: &CircuitInputs, (q_load, q_relief): (f64, f64), q_in: f64) {
        let c = &self.params;
        let p = self.state.p_line;
        self.state.outputs = CircuitOutputs {
            p_hp: p,
            p_lp: c.p_tank,
            p_case: c.p_case,
            q_load,
            q_relief,
            q_load_mean: q_load,
            q_relief_mean: q_relief,
            q_in,
            q_drain: inputs.q_leak.iter().sum(),
            p_load: (p - c.p_tank) * q_load,
            p_dc: if c.chambers == ChamberSite::Circuit {
                self.state.chambers.map(|ch| ch.p)
            } else {
                [0.0; CHAMBERS]
            },
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn delivering(q: f64) -> CircuitInputs {
        CircuitInputs {
            q_in: [q / CHAMBERS as f64; CHAMBERS],
            ..CircuitInputs::default()
        }
    }

    #[test]
    fn the_line_settles_where_the_load_orifice_passes_the_pump_flow() {
        // 140 l/min through the reference load orifice: p - p_tank = rho/2 (Q / (cd A))².
        let q = 140.0 / 6e4;
        let mut c = Circuit::new(CircuitParams::default()).unwrap();
        let inputs = delivering(q);
        c.initialize(&inputs).unwrap();
        // 0.6 s: 35 of the line's time constants at this load.
        for _ in 0..600 {
            c.do_step(1e-3, &inputs).unwrap();
        }
        let p = CircuitParams::default();
        let dp = c.outputs().p_hp - p.p_tank;
        let turbulent = 0.5 * p.rho * (q / (p.load_cd * inputs.a_load)).powi(2);
        let blended = dp * dp / (dp * dp + p.dp_laminar * p.dp_laminar).sqrt();
        assert!(
            (blended / turbulent - 1.0).abs() < 1e-6,
            "{dp} vs {turbulent}"
        );
        assert!((c.outputs().q_load - q).abs() < 1e-9 * q);
        assert_eq!(c.outputs().q_relief, 0.0);
    }

    #[test]
    fn the_line_fills_with_its_compliance_as_time_constant() {
        // Laminar load (a laminar band far above the pressures reached): V/K dp/dt = Q - G dp,
        // so dp(t) = Q/G (1 - exp(-t G K / V)); here Q/G is 10 bar.
        let params = CircuitParams {
            dp_laminar: 1e10,
            ..CircuitParams::default()
        };
        let mut c = Circuit::new(params).unwrap();
        let a_load = CircuitInputs::default().a_load;
        let g = orifice(params.load_cd, a_load, params.rho, 0.0, params.dp_laminar).1;
        let q = 1e6 * g;
        let inputs = delivering(q);
        c.initialize(&inputs).unwrap();
        let tau = params.v_line / (params.k_line * g);
        let steps = 400;
        let h = 2.0 * tau / steps as f64;
        for _ in 0..steps {
            c.do_step(h, &inputs).unwrap();
        }
        let exact = q / g * (1.0 - (-2.0f64).exp());
        let dp = c.outputs().p_hp - params.p_tank;
        assert!((dp / exact - 1.0).abs() < 2e-3, "{dp} vs {exact}");
    }

    #[test]
    fn the_relief_valve_caps_the_pressure_of_a_closed_load() {
        // Load shut: the pump's flow goes through the relief valve, p = p_relief + Q / G.
        let q = 140.0 / 6e4;
        let mut c = Circuit::new(CircuitParams::default()).unwrap();
        let inputs = CircuitInputs {
            a_load: 0.0,
            ..delivering(q)
        };
        c.initialize(&inputs).unwrap();
        for _ in 0..400 {
            c.do_step(1e-3, &inputs).unwrap();
        }
        let p = CircuitParams::default();
        let expected = p.p_relief + q / p.relief_gradient;
        assert!((c.outputs().p_hp / expected - 1.0).abs() < 1e-9);
        assert!((c.outputs().q_relief_mean - q).abs() < 1e-6 * q);
    }

    #[test]
    fn chambers_in_the_circuit_deliver_the_swept_flow_less_compression_into_the_line() {
        let params = CircuitParams {
            chambers: ChamberSite::Circuit,
            p_start: 300e5,
            ..CircuitParams::default()
        };
        let mut c = Circuit::new(params).unwrap();
        let inputs = CircuitInputs::default();
        c.initialize(&inputs).unwrap();
        let h = 1f64.to_radians() / inputs.shaft_speed;
        let (mut q_in, mut q_load) = (0.0, 0.0);
        let mut p1 = Vec::new();
        for n in 0..1440 {
            c.do_step(h, &inputs).unwrap();
            let o = c.outputs();
            if n >= 1080 {
                q_in += o.q_in / 360.0;
                q_load += o.q_load_mean / 360.0;
                p1.push((o.p_dc[0], o.p_hp));
            }
        }
        let g = &params.geometry;
        let area = 0.25 * std::f64::consts::PI * g.d_k * g.d_k;
        let swept =
            CHAMBERS as f64 * area * 2.0 * g.r_b() * inputs.swash_angle.tan() * inputs.shaft_speed
                / std::f64::consts::TAU;
        eprintln!(
            "delivered {:.4} of the swept flow, load {:.4}",
            q_in / swept,
            q_load / swept
        );
        assert!((0.96..0.985).contains(&(q_in / swept)), "{}", q_in / swept);
        assert!((q_load / q_in - 1.0).abs() < 1e-3, "{q_load} vs {q_in}");
        // Chamber 1 (shaft angle n + 1 degrees) at the line over its displacement stroke, at
        // the tank over its suction stroke.
        let (p_dc, p_hp) = p1[89];
        assert!((p_dc - p_hp).abs() < 1e5, "{p_dc} vs {p_hp}");
        assert!((p1[269].0 - 1e5).abs() < 0.5e5, "{}", p1[269].0);
    }

    #[test]
    fn bad_inputs_are_refused_by_name_and_leave_the_state() {
        let mut c = Circuit::new(CircuitParams::default()).unwrap();
        let before = *c.state();
        let mut inputs = delivering(1e-3);
        inputs.q_in[3] = f64::NAN;
        let e = c.do_step(1e-4, &inputs).unwrap_err();
        assert!(e.to_string().contains("Q_in_4"), "{e}");
        inputs.q_in[3] = 0.0;
        inputs.a_load = -1.0;
        assert!(
            c.do_step(1e-4, &inputs)
                .unwrap_err()
                .to_string()
                .contains("A_load")
        );
        assert_eq!(*c.state(), before);
        let bad = CircuitParams {
            v_line: 0.0,
            ..CircuitParams::default()
        };
        assert!(
            Circuit::new(bad)
                .unwrap_err()
                .to_string()
                .contains("V_line")
        );
    }
}
