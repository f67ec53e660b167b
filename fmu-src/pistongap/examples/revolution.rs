//! Quick run: one revolution of the reference pump, printing every 10°.
use pistongap::{Inputs, Parameters, PistonGapModel};
use std::f64::consts::PI;

fn valve_plate(phi: f64) -> f64 {
    // reference-pump.md: 1 bar suction, 320 bar displacement, 20° linear transitions.
    let d = phi.rem_euclid(2.0 * PI).to_degrees();
    let ramp = |x: f64| ((x + 10.0) / 20.0).clamp(0.0, 1.0);
    1e5 + 319e5 * (ramp(d) - ramp(d - 180.0) + ramp(d - 360.0))
}

fn main() {
    let params = Parameters::default();
    let mut m = PistonGapModel::new(params).unwrap();
    let omega = 2500.0 * PI / 30.0;
    let beta = 14f64.to_radians();
    m.initialize(&Inputs {
        shaft_speed: omega,
        p_dc: valve_plate(0.0),
        swash_angle: beta,
    })
    .unwrap();
    let dt = 1f64.to_radians() / omega;
    let t0 = std::time::Instant::now();
    for k in 0..360 {
        let phi = m.state().phi;
        let r = m
            .do_step(
                dt,
                &Inputs {
                    shaft_speed: omega,
                    p_dc: valve_plate(phi),
                    swash_angle: beta,
                },
            )
            .unwrap();
        let o = m.outputs();
        if std::env::var("DEBUG").is_ok() && k % 30 == 29 {
            let b = m.last_balance().unwrap();
            println!(
                "ext {:?}\nfluid {:?}\ncontact {:?} cells {}\ne_dot {:?}",
                b.loads.vector,
                b.gap.fluid_force,
                b.contact_force.as_slice(),
                b.contact_cells,
                b.e_dot.as_slice()
            );
        }
        if k % 10 == 9 {
            println!(
                "{:6.1}° F={:8.2} N M={:8.4} Q={:8.4} l/min P={:7.1} W hmin={:6.2} um pmax={:6.1} bar e=({:5.2},{:5.2},{:5.2},{:5.2}) um corr={:.3} res={:.1e} unconv={}",
                o.shaft_angle.to_degrees(),
                o.f_friction,
                o.m_friction,
                o.q_leak * 6e4,
                o.p_loss,
                o.h_min_film * 1e6,
                o.p_max_film * 1e-5,
                o.e_dc_x * 1e6,
                o.e_dc_y * 1e6,
                o.e_case_x * 1e6,
                o.e_case_y * 1e6,
                o.f_correction_ratio,
                o.balance_residual,
                r.unconverged.len()
            );
        }
    }
    println!("{:?} in {:.2?}", m.counters, t0.elapsed());
}
