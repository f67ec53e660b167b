//! The time-stepping model through its public interface.

use pistongap::fluid::Fluid;
use pistongap::motion::kinematics::ideal_valve_plate;
use pistongap::params::{FluidModel, PressureSolverKind, TimeStepping};
use pistongap::{Inputs, Parameters, PistonGapModel};
use std::f64::consts::PI;

/// No speed, no swash angle, 300 bar across the gap: no side load, the piston stays centred.
const STANDSTILL: Inputs = Inputs {
    shaft_speed: 0.0,
    p_dc: 301e5,
    swash_angle: 0.0,
    p_dc_lead: 1e5,
    p_dc_trail: 1e5,
    t_dc: 318.15,
    t_case: 333.15,
    p_hp: 301e5,
    p_lp: 1e5,
};

/// Piezoviscous oil in a concentric annulus (no speed, no swash angle, so no side load): the
/// mass flow is `pi d c³ / (12 L) * integral of rho/mu dp` from case to chamber pressure.
#[test]
fn piezoviscous_concentric_leakage_matches_the_pressure_integral() {
    let mut params = Parameters::default();
    params.fluid.model = FluidModel::RoelandsDowsonHigginson;
    params.numerics.n_circ = 16;
    params.numerics.n_axial = 200;
    let mut model = PistonGapModel::new(params).unwrap();
    let inputs = STANDSTILL;
    model.initialize(&inputs).unwrap();
    // The properties lag one balance behind the pressure, and with compressibility the film
    // relaxes towards each new steady state with a time constant L² 12 mu / (pi² K h²) of
    // about 0.1 ms: 40 steps of 0.1 ms reach the steady fixed point.
    for _ in 0..40 {
        model.do_step(1e-4, &inputs).unwrap();
    }
    let fluid = Fluid::new(params.fluid);
    let t = params.fluid.t_film;
    let n = 20_000;
    let dp = (inputs.p_dc - params.p_case) / n as f64;
    let integral: f64 = (0..n)
        .map(|k| {
            let s = fluid.state(params.p_case + (k as f64 + 0.5) * dp, t);
            s.rho / s.mu * dp
        })
        .sum();
    let g = params.geometry;
    let mass_flow = PI * g.d_k * g.clearance().powi(3) / (12.0 * g.l_f) * integral;
    let q_exact = mass_flow / fluid.state(params.p_case, t).rho;
    let q = model.outputs().q_leak;
    assert!((q / q_exact - 1.0).abs() < 2e-3, "Q {q} vs {q_exact}");
    // The viscosity rises with pressure, so the leakage is below the constant-viscosity one.
    let mu0 = fluid.state(params.p_case, t).mu;
    let q_const = PI * g.d_k * g.clearance().powi(3) * 300e5 / (12.0 * mu0 * g.l_f);
    assert!(q < 0.85 * q_const, "{q} vs {q_const}");
}

#[test]
fn film_pressures_beyond_the_fluid_models_range_are_reported() {
    // The rigid film with Roelands oil at the reference point: the piston's edge carries its
    // side load on film pressures above 1 GPa in the high-pressure stroke, beyond the
    // correlations' range, and every such internal step is reported; with the
    // constant-property oil (no pressure dependence to leave) none is.
    let beyond = |model: FluidModel| {
        let mut p = Parameters::default();
        (p.numerics.n_circ, p.numerics.n_axial) = (35, 25);
        p.fluid.model = model;
        let mut m = PistonGapModel::new(p).unwrap();
        m.initialize(&Inputs::reference_pump(0.0)).unwrap();
        let omega = Inputs::reference_pump(0.0).shaft_speed;
        let mut beyond = Vec::new();
        for k in 1..=120 {
            let phi = (k as f64).to_radians();
            let report = m
                .do_step(1f64.to_radians() / omega, &Inputs::reference_pump(phi))
                .unwrap();
            beyond.extend(report.beyond_fluid_range);
            assert!(m.outputs().p_max_film.is_finite());
        }
        (beyond, m.outputs().p_max_film)
    };
    let (roelands, p_max) = beyond(FluidModel::RoelandsDowsonHigginson);
    eprintln!(
        "{} internal steps above 1 GPa, largest {:.2e} Pa; at 120°: {p_max:.2e} Pa",
        roelands.len(),
        roelands.iter().map(|r| r.1).fold(0.0, f64::max)
    );
    assert!(!roelands.is_empty());
    assert!(roelands.iter().all(|&(t, p)| t > 0.0 && p > 1e9));
    let (constant, _) = beyond(FluidModel::Constant);
    assert!(constant.is_empty());
}

/// Held inputs of the internal steps' tests: 2500 rpm, 200 bar in the chamber, a 0.2 rad swash
/// plate; and the shaft speed, rad/s.
fn held_at_200_bar() -> (Inputs, f64) {
    let omega = 2500.0 * PI / 30.0;
    let inputs = Inputs {
        shaft_speed: omega,
        p_dc: 200e5,
        swash_angle: 0.2,
        ..Inputs::default()
    };
    (inputs, omega)
}

#[test]
fn communication_steps_of_any_size_land_on_the_communication_point() {
    let mut params = Parameters::default();
    params.numerics.n_circ = 24;
    params.numerics.n_axial = 12;
    // Fixed uniform 0.25° steps here (no refinement at the dead centres), to count them.
    params.numerics.time_stepping = TimeStepping::Fixed;
    params.numerics.dead_centre_zone = 0.0;
    let (inputs, omega) = held_at_200_bar();
    let mut a = PistonGapModel::new(params).unwrap();
    a.initialize(&inputs).unwrap();
    // 10° in one step of 40 internal steps (0.25°), or in steps that do not divide it.
    let h = 10f64.to_radians() / omega;
    let r = a.do_step(h, &inputs).unwrap();
    assert_eq!(r.internal_steps, 40);
    assert!((a.state().phi - 10f64.to_radians()).abs() < 1e-12);
    let mut b = PistonGapModel::new(params).unwrap();
    b.initialize(&inputs).unwrap();
    let r = b.do_step(0.3 * h, &inputs).unwrap();
    assert_eq!(r.internal_steps, 12, "3° = 12 internal steps");
    let r = b.do_step(0.7 * h, &inputs).unwrap();
    assert_eq!(r.internal_steps, 28);
    assert!((b.state().time - a.state().time).abs() < 1e-15);
    // Same internal steps, so the same state.
    let (oa, ob) = (a.outputs(), b.outputs());
    assert!(
        (oa.q_leak - ob.q_leak).abs() < 1e-9 * oa.q_leak.abs(),
        "{} vs {}",
        oa.q_leak,
        ob.q_leak
    );
    assert!((oa.v_leak - ob.v_leak).abs() < 1e-9 * oa.v_leak.abs());
    // A step that is not a multiple of the angle step ends with a shortened internal step.
    let r = b
        .do_step(
            0.1 * 0.25f64.to_radians() / omega + 2.0 * 0.25f64.to_radians() / omega,
            &inputs,
        )
        .unwrap();
    assert_eq!(r.internal_steps, 3);
}

#[test]
fn fixed_steps_are_finer_near_the_dead_centres() {
    let mut params = Parameters::default();
    params.numerics.time_stepping = TimeStepping::Fixed;
    params.numerics.n_circ = 24;
    params.numerics.n_axial = 12;
    let omega = 2500.0 * PI / 30.0;
    let inputs = Inputs {
        shaft_speed: omega,
        p_dc: 1e5,
        swash_angle: 0.2,
        ..Inputs::default()
    };
    let mut m = PistonGapModel::new(params).unwrap();
    m.initialize(&inputs).unwrap();
    // 0° .. 20°: 10° at 0.1° (100 steps), then 10° at 0.25° (40 steps).
    let r = m.do_step(20f64.to_radians() / omega, &inputs).unwrap();
    assert_eq!(r.internal_steps, 140);
    // To 90°, then 90° .. 175°: 80° at 0.25° (320 steps), and 170° .. 175° in IDC's zone at
    // 0.1° (50 steps).
    m.do_step(70f64.to_radians() / omega, &inputs).unwrap();
    let r = m.do_step(85f64.to_radians() / omega, &inputs).unwrap();
    assert_eq!(r.internal_steps, 320 + 50);
}

/// One revolution of the reference pump at 35 × 25 (direct solver), 1° communication steps:
/// mean leakage, mean power loss, largest |friction| at the communication points, internal
/// steps and pressure solves.
fn reference_revolution(params: Parameters, ramped: bool) -> [f64; 5] {
    let mut params = params;
    params.numerics.n_circ = 35;
    params.numerics.n_axial = 25;
    params.numerics.pressure_solver = PressureSolverKind::Direct;
    let (mut m, h) = on_the_reference_cycle(params, 1.0);
    let inputs = Inputs::reference_pump;
    let omega = inputs(0.0).shaft_speed;
    let (mut q, mut p, mut f) = (0.0, 0.0, 0.0f64);
    for _ in 0..360 {
        let phi = m.state().phi;
        let mut rates = Inputs::HELD;
        if ramped {
            rates.p_dc = (inputs(phi + omega * h).p_dc - inputs(phi).p_dc) / h;
        }
        m.do_step_ramped(h, &inputs(phi), &rates).unwrap();
        let o = m.outputs();
        q += o.q_leak_mean / 360.0;
        p += o.p_loss_mean / 360.0;
        f = f.max(o.f_friction.abs());
    }
    let c = m.counters;
    [q, p, f, c.steps as f64, c.pressure_solves as f64]
}

/// Adaptive steps (at the default `step_tol`, 0.5 nm) against the limit of fixed steps (Richardson, from
/// 0.1° and 0.05° everywhere) and against the fixed steps of 0.25° (0.1° near the dead
/// centres): the first revolution's mean leakage, mean loss and peak friction, with the
/// chamber pressure held over each 1° communication step and along its derivative.
#[test]
fn adaptive_steps_stay_nearer_the_limit_than_fixed_steps_in_fewer_steps() {
    let deviation = |r: &[f64; 5], from: &[f64]| [0, 1, 2].map(|k| r[k] / from[k] - 1.0);
    let largest = |d: [f64; 3]| d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for ramped in [false, true] {
        let mut fixed = Parameters::default();
        fixed.numerics.time_stepping = TimeStepping::Fixed;
        let coarse = reference_revolution(fixed, ramped);
        fixed.numerics.angle_step = 0.1f64.to_radians();
        fixed.numerics.reuse_jacobian = false;
        let fine = reference_revolution(fixed, ramped);
        // The limit: second-order steps of 0.025° everywhere (the adaptive scheme held at
        // one step length; 0.0125° and explicit Euler at 0.025° agree within 0.04 %).
        let mut second_order = Parameters::default();
        let n = &mut second_order.numerics;
        n.time_stepping = TimeStepping::Adaptive;
        let a = 0.025f64.to_radians();
        (
            n.angle_step,
            n.angle_step_dead_centre,
            n.angle_step_min,
            n.angle_step_max,
        ) = (a, a, a, a);
        let limit = reference_revolution(second_order, ramped);
        let mut params = Parameters::default();
        params.numerics.time_stepping = TimeStepping::Adaptive;
        let adaptive = reference_revolution(params, ramped);
        let (da, df) = (deviation(&adaptive, &limit), deviation(&coarse, &limit));
        eprintln!(
            "ramped {ramped}: against the limit (leakage, loss, peak friction): adaptive \
             {da:.5?} in {} steps, {} solves; fixed {df:.5?} in {} steps, {} solves; 0.1° \
             {:.5?}; adaptive against 0.1°: {:.5?}",
            adaptive[3],
            adaptive[4],
            coarse[3],
            coarse[4],
            deviation(&fine, &limit),
            deviation(&adaptive, &fine[..3]),
        );
        assert!(largest(da) < LIMITS[usize::from(ramped)], "adaptive {da:?}");
        assert!(
            largest(da) < 0.75 * largest(df),
            "adaptive {da:?}, fixed {df:?}"
        );
        assert!(adaptive[3] < 0.95 * coarse[3]);
        assert!(adaptive[4] < 1.2 * coarse[4]);
    }
}

/// How near the limit the default steps come, held inputs and with derivatives.
const LIMITS: [f64; 2] = [2e-3, 1e-3];

/// The adaptive step follows its tolerance: a tighter `step_tol` takes more steps, and every
/// step stays within the limits.
#[test]
fn adaptive_steps_follow_the_tolerance_within_the_limits() {
    let inputs = Inputs::reference_pump;
    let mut counts = Vec::new();
    for tol in [1e-8, 1e-9, 1e-10] {
        let mut params = Parameters::default();
        params.numerics.n_circ = 24;
        params.numerics.n_axial = 12;
        params.numerics.time_stepping = TimeStepping::Adaptive;
        params.numerics.step_tol = tol;
        params.numerics.angle_step_min = 0.05f64.to_radians();
        params.numerics.angle_step_max = 2f64.to_radians();
        let (mut m, h) = on_the_reference_cycle(params, 90.0);
        // 90° in one communication step: the internal steps are free to grow to the limit.
        let (mut steps, mut phi) = (0, m.state().phi);
        for _ in 0..4 {
            let r = m.do_step(h, &inputs(phi)).unwrap();
            steps += r.internal_steps;
            phi = m.state().phi;
        }
        assert!((180..=7200).contains(&steps), "{steps} steps at {tol}");
        counts.push(steps);
    }
    eprintln!("internal steps per revolution at step_tol 1e-8, 1e-9, 1e-10 m: {counts:?}");
    assert!(counts[0] < counts[1] && counts[1] < counts[2], "{counts:?}");
}

/// Solving the balance again at the same instant (a tunable parameter set to its own value)
/// keeps the film's compressible memory: the run goes on as without it (the steady equation
/// would reset the film pressure, and results would depend on the communication step).
#[test]
fn a_balance_solved_again_keeps_the_film_memory() {
    let mut params = Parameters::default();
    params.numerics.n_circ = 24;
    params.numerics.n_axial = 12;
    params.numerics.time_stepping = TimeStepping::Fixed;
    let inputs = Inputs::reference_pump(0.0);
    let run = |again: bool| {
        let (mut m, h) = on_the_reference_cycle(params, 1.0);
        for k in 0..11 {
            if again && k == 10 {
                let p_case = m.params().p_case;
                m.params_mut_tunable(|p| p.p_case = p_case).unwrap();
            }
            // The last step starts with the balance solved again.
            m.do_step(h, &inputs).unwrap();
        }
        let o = *m.outputs();
        (o.q_leak, o.p_loss, m.state().pressure.clone())
    };
    let (a, b) = (run(false), run(true));
    let largest = a.2.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    let change =
        a.2.iter()
            .zip(&b.2)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    eprintln!(
        "solved again: leakage {:.2e}, loss {:.2e}, film pressure {:.2e} (relative)",
        b.0 / a.0 - 1.0,
        b.1 / a.1 - 1.0,
        change / largest
    );
    // (The steady balance moved them by -6.5e-4, -2.5e-4 and 1.2e-4 here.)
    assert!((b.0 / a.0 - 1.0).abs() < 1e-4 && (b.1 / a.1 - 1.0).abs() < 1e-4);
    assert!(change < 5e-5 * largest);
}

#[test]
fn bad_inputs_leave_the_state_unchanged() {
    let mut params = Parameters::default();
    params.numerics.n_circ = 24;
    params.numerics.n_axial = 12;
    let mut m = PistonGapModel::new(params).unwrap();
    let good = Inputs {
        shaft_speed: 100.0,
        p_dc: 100e5,
        swash_angle: 0.1,
        ..Inputs::default()
    };
    m.initialize(&good).unwrap();
    let before = m.state().clone();
    for (bad, name) in [
        (
            Inputs {
                shaft_speed: f64::NAN,
                ..good
            },
            "shaft_speed",
        ),
        (
            Inputs {
                shaft_speed: -1.0,
                ..good
            },
            "shaft_speed",
        ),
        (
            Inputs {
                p_dc: f64::INFINITY,
                ..good
            },
            "p_DC",
        ),
        (
            Inputs {
                swash_angle: 0.5,
                ..good
            },
            "swash_angle",
        ),
    ] {
        let err = m.do_step(1e-4, &bad).unwrap_err();
        assert!(err.to_string().starts_with(name), "{err}");
        assert_eq!(m.state(), &before);
    }
    let err = m.do_step(f64::NAN, &good).unwrap_err();
    assert!(
        err.to_string().contains("communicationStepSize = NaN"),
        "{err}"
    );
    // A swash angle whose full stroke would drive the piston into the chamber bottom.
    let mut p = params;
    p.beta_max = 15f64.to_radians();
    let err = PistonGapModel::new(p).err().unwrap();
    assert!(
        err.to_string().starts_with("beta_max = ") && err.to_string().contains("chamber bottom"),
        "{err}"
    );
    let mut p = params;
    p.geometry.d_z = p.geometry.d_k;
    let err = PistonGapModel::new(p).err().unwrap();
    assert!(err.to_string().starts_with("d_Z = "), "{err}");
}

/// Runs one revolution of the valve-plate load with the inputs held over communication steps
/// of `step_deg`; returns the mean leakage and power loss and the cumulative outputs.
fn revolution_with_steps(step_deg: f64) -> (f64, f64, f64, f64) {
    let mut params = Parameters::default();
    // Fixed internal steps: the communication step alone changes (adaptive steps are bounded
    // by it, so they would change too).
    params.numerics.time_stepping = TimeStepping::Fixed;
    params.numerics.n_circ = 24;
    params.numerics.n_axial = 12;
    let omega = 2500.0 * PI / 30.0;
    let valve_plate = |phi: f64| ideal_valve_plate(phi, 1e5, 320e5, 20f64.to_radians());
    let mut m = PistonGapModel::new(params).unwrap();
    let inputs = |phi: f64| Inputs {
        shaft_speed: omega,
        p_dc: valve_plate(phi),
        swash_angle: 14f64.to_radians(),
        ..Inputs::default()
    };
    m.initialize(&inputs(0.0)).unwrap();
    let n = (360.0 / step_deg).round() as usize;
    let h = step_deg.to_radians() / omega;
    let (mut v, mut e) = (0.0, 0.0);
    for k in 0..n {
        // Zero-order hold of the input at the middle of the step, as a master with long
        // steps would sample it.
        let before = m.outputs().v_leak;
        m.do_step(h, &inputs((k as f64 + 0.5) * step_deg.to_radians()))
            .unwrap();
        let o = m.outputs();
        // The step mean is the cumulative output's change over the step.
        assert!((o.q_leak_mean * h - (o.v_leak - before)).abs() <= 1e-12 * o.v_leak.abs());
        v += o.q_leak_mean * h;
        e += o.p_loss_mean * h;
    }
    let t = n as f64 * h;
    (v / t, e / t, m.outputs().v_leak, m.outputs().e_loss)
}

#[test]
fn communication_steps_from_a_tenth_of_a_degree_to_ninety_converge() {
    let reference = revolution_with_steps(0.1);
    let mut errors = Vec::new();
    for step in [90.0, 30.0, 10.0, 1.0] {
        let (q, p, v, e) = revolution_with_steps(step);
        // Cumulative outputs are the integrals of the means, whatever the step.
        assert!((v - q * 2.0 * PI / (2500.0 * PI / 30.0)).abs() < 1e-9 * v);
        assert!((e - p * 2.0 * PI / (2500.0 * PI / 30.0)).abs() < 1e-9 * e);
        errors.push(((q / reference.0 - 1.0).abs(), (p / reference.1 - 1.0).abs()));
    }
    eprintln!("mean leakage / power loss vs 0.1° steps, at 90°, 30°, 10°, 1°: {errors:.4?}");
    // 90° and 30° steps both sample the valve plate as a square wave (the same input), finer
    // steps resolve its ramps: the error falls to the internal-step level (0.25° vs 0.1°).
    for w in errors.windows(2) {
        assert!(
            w[1].0 <= w[0].0 + 1e-3 && w[1].1 <= w[0].1 + 1e-3,
            "{errors:?}"
        );
    }
    assert!(
        errors[3].0 < 0.2 * errors[0].0 && errors[3].1 < 0.2 * errors[0].1,
        "{errors:?}"
    );
    assert!(errors[3].0 < 0.002 && errors[3].1 < 0.002, "{errors:?}");
}

/// Half a revolution from ODC on the reference cycle in communication steps of `step_deg`,
/// the chamber pressure held over each step (`ramped` false) or moved along its derivative
/// (the valve plate's slope over the step): mean leakage, mean loss and the last peak-to-
/// peak friction.
fn half_revolution_with_inputs(step_deg: f64, ramped: bool) -> [f64; 3] {
    let mut params = Parameters::default();
    params.numerics.time_stepping = TimeStepping::Fixed;
    params.numerics.angle_step_dead_centre = params.numerics.angle_step;
    params.numerics.n_circ = 24;
    params.numerics.n_axial = 12;
    let omega = 2500.0 * PI / 30.0;
    let valve_plate = |phi: f64| ideal_valve_plate(phi, 1e5, 320e5, 20f64.to_radians());
    let inputs = |phi: f64| Inputs {
        shaft_speed: omega,
        p_dc: valve_plate(phi),
        swash_angle: 14f64.to_radians(),
        ..Inputs::default()
    };
    let mut m = PistonGapModel::new(params).unwrap();
    m.initialize(&inputs(0.0)).unwrap();
    let step = step_deg.to_radians();
    let h = step / omega;
    let n = (180.0 / step_deg).round() as usize;
    let (mut q, mut p, mut f) = (0.0, 0.0, 0.0f64);
    for k in 0..n {
        let phi = k as f64 * step;
        let mut rates = Inputs::HELD;
        if ramped {
            rates.p_dc = (valve_plate(phi + step) - valve_plate(phi)) / h;
        }
        m.do_step_ramped(h, &inputs(phi), &rates).unwrap();
        let o = m.outputs();
        q += o.q_leak_mean / n as f64;
        p += o.p_loss_mean / n as f64;
        f = f.max(o.f_friction.abs());
    }
    [q, p, f]
}

/// With the chamber pressure's derivative the inputs no longer jump at the communication
/// points: the valve plate's ramps (corners at -10, 10, 170 and 190°) are followed exactly
/// by 1° and by 2° communication steps alike, and on the same internal steps (0.25°) the two
/// give the same half revolution. Held over each step, the two inputs differ, and so do
/// their results.
#[test]
fn input_derivatives_make_the_results_independent_of_the_communication_step() {
    let deviation = |a: [f64; 3], b: [f64; 3]| {
        [0, 1, 2]
            .map(|k| (a[k] / b[k] - 1.0).abs())
            .into_iter()
            .fold(0.0f64, f64::max)
    };
    let ramped = deviation(
        half_revolution_with_inputs(2.0, true),
        half_revolution_with_inputs(1.0, true),
    );
    let held = deviation(
        half_revolution_with_inputs(2.0, false),
        half_revolution_with_inputs(1.0, false),
    );
    eprintln!("2° against 1° communication steps: ramped {ramped:.3e}, held {held:.3e}");
    assert!(ramped < 1e-6, "ramped inputs: {ramped:e}");
    assert!(held > 100.0 * ramped.max(1e-7), "held inputs: {held:e}");
}

/// An input derivative that would carry an input out of its range by the end of the step is
/// refused before the step, naming the input; the state is unchanged.
#[test]
fn an_input_derivative_leaving_the_range_is_refused() {
    let (mut m, h) = reference_model();
    let before = m.state().clone();
    let mut rates = Inputs::HELD;
    rates.shaft_speed = -1e9;
    let e = m
        .do_step_ramped(h, &Inputs::reference_pump(0.0), &rates)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("shaft_speed") && e.contains("input derivative"),
        "{e}"
    );
    assert_eq!(m.state(), &before);
}

/// The multigrid pressure solver (to its default tolerance) and the direct one give the same
/// revolution of the reference pump: the solver is numerics, not physics.
#[test]
fn multigrid_and_direct_pressure_solvers_give_the_same_revolution() {
    let run = |solver: PressureSolverKind| {
        let mut params = Parameters::default();
        params.numerics.n_circ = 35;
        params.numerics.n_axial = 25;
        params.numerics.pressure_solver = solver;
        // A tight balance: with the default 1 % the two runs' Newton iterations stop at
        // different points inside the tolerance, which moves the outputs by ~1e-4 whatever
        // the pressure solver (bench `--tolerances`); this test is about the pressure solver.
        params.numerics.newton_tol = 1e-4;
        // The same internal steps for both (adaptive ones follow the balances' scatter).
        params.numerics.time_stepping = TimeStepping::Fixed;
        let mut m = PistonGapModel::new(params).unwrap();
        let inputs = Inputs::reference_pump;
        let omega = inputs(0.0).shaft_speed;
        m.initialize(&inputs(0.0)).unwrap();
        let h = 5f64.to_radians() / omega;
        let mut h_min = f64::INFINITY;
        for k in 0..72 {
            m.do_step(h, &inputs((k as f64 + 0.5) * 5f64.to_radians()))
                .unwrap();
            h_min = h_min.min(m.outputs().h_min_film);
        }
        let o = m.outputs();
        (o.v_leak, o.e_loss, h_min, m.counters)
    };
    let (v_d, e_d, h_d, _) = run(PressureSolverKind::Direct);
    let (v_m, e_m, h_m, c) = run(PressureSolverKind::Multigrid);
    eprintln!(
        "direct vs multigrid: leaked volume {v_d:.6e} / {v_m:.6e}, energy {e_d:.6e} / {e_m:.6e}, \
         smallest film {h_d:.4e} / {h_m:.4e}; {:.1} cycles per solve, {} fallbacks",
        c.cycles as f64 / c.pressure_solves as f64,
        c.fallbacks
    );
    assert!(c.cycles > 0, "the multigrid run used multigrid");
    assert!((v_m / v_d - 1.0).abs() < 1e-4, "{v_d} {v_m}");
    assert!((e_m / e_d - 1.0).abs() < 1e-4, "{e_d} {e_m}");
    assert!(
        (h_m - h_d).abs() < 1e-3 * h_d.abs().max(1e-7),
        "{h_d} {h_m}"
    );
}

/// Elastic deformation at standstill without swash angle (centred piston, no contact): the
/// pressure–deformation loop converges; the bore opens most at the chamber end where the film
/// pressure is highest, and the leakage grows with the opened gap. The hollow piston, squeezed
/// by the film and filled with chamber oil (inner bore and head at 300 bar), opens the gap
/// further at the chamber end, where its stress is hydrostatic (`u = -p (1 - 2 nu) r / E`,
/// 0.64 µm), and closes it at the case end, where only the inside and the head are loaded
/// (Lamé's inner pressure plus the Poisson expansion of the axial compression, 0.67 µm).
#[test]
fn elastic_deformation_opens_the_gap_under_pressure() {
    let run = |deformation: bool, piston: bool| {
        let mut params = Parameters::default();
        params.numerics.n_circ = 24;
        params.numerics.n_axial = 20;
        params.deformation.enabled = deformation;
        params.deformation.piston = piston;
        params.deformation.n_axial = 10;
        params.deformation.n_axial_piston = 18;
        let mut m = PistonGapModel::new(params).unwrap();
        let inputs = STANDSTILL;
        m.initialize(&inputs).unwrap();
        for _ in 0..40 {
            m.do_step(1e-4, &inputs).unwrap();
        }
        (
            m.outputs().q_leak,
            m.counters,
            m.state().deformation.clone(),
        )
    };
    let (q_rigid, _, _) = run(false, false);
    let (q_def, c, def) = run(true, false);
    let ring = |def: &[f64], j: usize| def[j * 24..(j + 1) * 24].iter().sum::<f64>() / 24.0;
    eprintln!(
        "standstill, 300 bar: bore deformation {:.3e} m at the chamber end, {:.3e} m at the case end; leakage {q_rigid:.4e} (rigid) vs {q_def:.4e} m³/s; {:.1} loop iterations per balance",
        ring(&def, 0),
        ring(&def, 19),
        c.deformation_iterations as f64 / (c.steps + 1) as f64
    );
    assert_eq!(c.unconverged_deformation, 0);
    let (r0, r10, r19) = (ring(&def, 0), ring(&def, 10), ring(&def, 19));
    assert!(r0 > r10 && r10 > r19 && r19 > 0.0);
    assert!(r0 > 1e-7 && r0 < 5e-6, "{r0}");
    // Around the circumference the centred, unloaded piston sees the same deformation.
    let spread = def[..24]
        .iter()
        .fold(0.0, |m: f64, x| m.max((x - r0).abs()));
    assert!(spread < 1e-3 * r0, "{spread}");
    assert!(q_def > 1.02 * q_rigid, "{q_def} vs {q_rigid}");
    // With the piston.
    let (q_both, c, both) = run(true, true);
    let (p0, p19) = (ring(&both, 0) - r0, ring(&both, 19) - r19);
    eprintln!(
        "with the piston: its part {p0:.3e} m at the chamber end, {p19:.3e} m at the case end; leakage {q_both:.4e} m³/s; {:.1} loop iterations per balance",
        c.deformation_iterations as f64 / (c.steps + 1) as f64
    );
    assert_eq!(c.unconverged_deformation, 0);
    let g = Parameters::default();
    let (e, nu, p) = (g.materials.e_k, g.materials.nu_k, 300e5);
    let (r_o, r_i) = (0.5 * g.geometry.d_k, 0.5 * g.deformation.d_piston_bore);
    let hydrostatic = p * (1.0 - 2.0 * nu) * r_o / e;
    let closing = 2.0 * p * r_i * r_i * r_o / (e * (r_o * r_o - r_i * r_i)) + nu * p * r_o / e;
    assert!(
        (p0 / hydrostatic - 1.0).abs() < 0.15,
        "{p0} vs {hydrostatic}"
    );
    // Near the held ball end the clamp restrains the closing.
    assert!(
        -p19 > 0.7 * closing && -p19 < 1.1 * closing,
        "{p19} vs {closing}"
    );
}

/// The bushing supported by the Gmsh-made block sector instead of the held tube, at
/// standstill (300 bar, centred piston, the chamber and the neighbouring bores loaded too):
/// the loop converges, the block deforms the gap several times more than the held tube does,
/// and no longer the same all around (it is not axisymmetric), but symmetrically about its
/// mid-plane through the bore.
#[test]
fn block_sector_bushing_deforms_the_gap_more_and_unevenly() {
    use pistongap::params::BushingSupport;
    let msh = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../example-systems/geometry/block_sector.msh"
    ))
    .unwrap();
    let run = |support: BushingSupport| {
        let mut params = Parameters::default();
        params.numerics.n_circ = 24;
        params.numerics.n_axial = 20;
        params.deformation.enabled = true;
        params.deformation.piston = false;
        params.deformation.n_axial = 10;
        params.deformation.bushing_support = support;
        let mut m = PistonGapModel::with_bushing_mesh(params, &msh).unwrap();
        let inputs = STANDSTILL;
        m.initialize(&inputs).unwrap();
        for _ in 0..20 {
            m.do_step(1e-4, &inputs).unwrap();
        }
        (m.counters, m.state().deformation.clone())
    };
    let (_, tube) = run(BushingSupport::HeldTube);
    let (c, block) = run(BushingSupport::Mesh);
    // The ring at the chamber end: cells 0 (theta 7.5°, the outer wall) and 12 (187.5°).
    let ring = &block[..24];
    let (outer, inner) = (ring[0], ring[12]);
    let largest = |d: &[f64]| d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let spread = ring.iter().fold(f64::NEG_INFINITY, |m: f64, v| m.max(*v))
        - ring.iter().fold(f64::INFINITY, |m: f64, v| m.min(*v));
    eprintln!(
        "block sector at standstill, 300 bar: at the chamber end {outer:.3e} m at the outer wall, {inner:.3e} m towards the shaft, spread {spread:.3e} m; largest {:.3e} m (held tube: {:.3e} m, the same all around); {:.1} loop iterations per balance",
        largest(&block),
        largest(&tube),
        c.deformation_iterations as f64 / (c.steps + 1) as f64
    );
    assert_eq!(c.unconverged_deformation, 0);
    assert!(largest(&block) > 2.0 * largest(&tube));
    assert!(spread > largest(&tube), "{spread}");
    // Symmetric about the block's mid-plane through the bore (theta and -theta).
    for i in 1..12 {
        let (a, b) = (ring[i], ring[23 - i]);
        assert!(
            (a - b).abs() < 0.05 * largest(&block),
            "cell {i}: {a} vs {b}"
        );
    }
    // The same block meshed by the program: the same deformed film, cell by cell, to the
    // two bodies' differences (through bores, a floor under the bores) and meshes.
    let (c_own, own) = run(BushingSupport::BlockSector);
    assert_eq!(c_own.unconverged_deformation, 0);
    let worst = own
        .iter()
        .zip(&block)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    eprintln!("own block sector vs the Gmsh one: largest difference {worst:.2e} m");
    assert!(worst < 0.05 * largest(&block), "{worst}");
}

/// The thesis' variant that counts the piston's pressure deformation in `h_K`: at standstill
/// nothing slides, so it changes nothing (to the last bit); running, the deformation slides
/// past the grid with the piston and the results change.
#[test]
fn piston_deformation_in_h_k_acts_only_when_the_piston_moves() {
    let run = |variant: bool, inputs: &dyn Fn(f64) -> Inputs, steps: usize, h: f64| {
        let mut params = Parameters::default();
        params.numerics.n_circ = 24;
        params.numerics.n_axial = 12;
        params.deformation.enabled = true;
        params.deformation.n_axial = 8;
        params.deformation.n_axial_piston = 12;
        params.deformation.piston_in_h_k = variant;
        let mut m = PistonGapModel::new(params).unwrap();
        m.initialize(&inputs(0.0)).unwrap();
        for k in 0..steps {
            m.do_step(h, &inputs(k as f64 * h)).unwrap();
        }
        (
            m.outputs().v_leak,
            m.outputs().e_loss,
            m.state().deformation.clone(),
        )
    };
    let still = |_: f64| STANDSTILL;
    assert_eq!(run(false, &still, 10, 1e-4), run(true, &still, 10, 1e-4));
    let omega = Inputs::reference_pump(0.0).shaft_speed;
    let pump = move |t: f64| Inputs::reference_pump(omega * t);
    let h = 10f64.to_radians() / omega;
    let (v0, e0, _) = run(false, &pump, 18, h);
    let (v1, e1, _) = run(true, &pump, 18, h);
    eprintln!(
        "half a revolution: leaked volume {v0:.5e} / {v1:.5e} m³, energy {e0:.4} / {e1:.4} J without / with the piston deformation in h_K"
    );
    assert!(((v1 - v0) / v0).abs() > 1e-4 || ((e1 - e0) / e0).abs() > 1e-4);
}

/// Mass-conserving cavitation through a revolution of the reference pump: at every step the
/// state satisfies the complementarity (void only where the pressure sits at `p_cav`, none
/// where it is above), the film ruptures and reforms, and every balance converges.
#[test]
fn mass_conserving_revolution_keeps_the_complementarity() {
    let mut params = Parameters::default();
    params.numerics.n_circ = 24;
    params.numerics.n_axial = 12;
    params.mass_conserving = true;
    let mut m = PistonGapModel::new(params).unwrap();
    let inputs = Inputs::reference_pump;
    let omega = inputs(0.0).shaft_speed;
    m.initialize(&inputs(0.0)).unwrap();
    let h = 5f64.to_radians() / omega;
    let (mut most, mut least) = (0, usize::MAX);
    for k in 0..72 {
        let report = m
            .do_step(h, &inputs((k as f64 + 0.5) * 5f64.to_radians()))
            .unwrap();
        assert!(report.unconverged.is_empty(), "{:?}", report.unconverged);
        let s = m.state();
        assert_eq!(s.void_fraction.len(), s.pressure.len());
        for ((&cav, &r), &p) in s.cavitated.iter().zip(&s.void_fraction).zip(&s.pressure) {
            if cav {
                assert!(
                    (0.0..=1.0).contains(&r) && p == params.p_cav,
                    "r {r}, p {p}"
                );
            } else {
                assert!(r == 0.0 && p >= params.p_cav, "r {r}, p {p}");
            }
        }
        let n = s.cavitated.iter().filter(|c| **c).count();
        (most, least) = (most.max(n), least.min(n));
    }
    assert!(most > 0 && least < most, "cavitated cells {least}..{most}");
}

/// The reference point at 24 × 12 cells, initialised at ODC and stepped 2°.
fn reference_model() -> (PistonGapModel, f64) {
    let mut params = Parameters::default();
    params.numerics.n_circ = 24;
    params.numerics.n_axial = 12;
    let mut model = PistonGapModel::new(params).unwrap();
    model.initialize(&Inputs::reference_pump(0.0)).unwrap();
    let h = 2f64.to_radians() / Inputs::reference_pump(0.0).shaft_speed;
    model.do_step(h, &Inputs::reference_pump(0.01)).unwrap();
    (model, h)
}

#[test]
fn a_step_below_the_time_resolution_is_absorbed() {
    let (mut model, h) = reference_model();
    let before = *model.outputs();
    let report = model.do_step(1e-20, &Inputs::reference_pump(0.02)).unwrap();
    assert_eq!(report.internal_steps, 0);
    assert_eq!(model.state().time, h + 1e-20);
    assert_eq!(model.outputs().q_leak, before.q_leak);
    assert_eq!(model.outputs().q_leak_mean, before.q_leak);
    // And the next real step goes on as usual.
    model.do_step(h, &Inputs::reference_pump(0.05)).unwrap();
    assert!(model.outputs().q_leak.is_finite());
}

#[test]
fn a_step_beyond_max_internal_steps_is_refused_at_once() {
    let (mut model, _) = reference_model();
    let state = model.state().clone();
    let t0 = std::time::Instant::now();
    for h in [1e300, 10.0] {
        let err = model.do_step(h, &Inputs::reference_pump(0.02)).unwrap_err();
        assert!(
            err.to_string().contains("max_internal_steps = 20000"),
            "{err}"
        );
    }
    assert!(t0.elapsed().as_secs_f64() < 1.0, "{:?}", t0.elapsed());
    assert_eq!(*model.state(), state);
}

#[test]
fn a_state_with_impossible_values_is_refused() {
    let (mut model, _) = reference_model();
    let good = model.state().clone();
    let mut bad = good.clone();
    bad.pressure[3] = f64::NAN;
    assert!(
        model
            .set_state(bad)
            .unwrap_err()
            .to_string()
            .contains("non-finite")
    );
    let mut bad = good.clone();
    bad.pressure.pop();
    assert!(
        model
            .set_state(bad)
            .unwrap_err()
            .to_string()
            .contains("287 pressures")
    );
    let mut bad = good.clone();
    bad.inputs.swash_angle = 1.0;
    assert!(
        model
            .set_state(bad)
            .unwrap_err()
            .to_string()
            .contains("swash_angle")
    );
    model.set_state(good).unwrap();
}

#[test]
fn impossible_films_are_reported_by_the_step() {
    // The rigid film at the reference point penetrates the bore on the suction stroke (the
    // correction stress is a penalty, the piston leans on it): each such internal step is
    // reported and counted.
    let (mut model, h) = reference_model();
    let omega = Inputs::reference_pump(0.0).shaft_speed;
    let mut penetrating = 0;
    for k in 1..135 {
        let phi = (k as f64 + 0.5) * h * omega;
        let report = model.do_step(h, &Inputs::reference_pump(phi)).unwrap();
        let o = model.outputs();
        assert_eq!(o.penetrating_steps, report.penetrating.len() as f64);
        assert_eq!(o.overloaded_steps, report.overloaded.len() as f64);
        assert!(report.penetrating.iter().all(|&(_, h)| h < 0.0));
        assert!(report.overloaded.iter().all(|&(_, r)| r > 1.0));
        // The step's end is its last internal step, whose smallest film is the output.
        assert_eq!(
            o.h_min_film < 0.0,
            report
                .penetrating
                .last()
                .is_some_and(|p| p.1 == o.h_min_film)
        );
        penetrating += report.penetrating.len();
    }
    assert!(penetrating > 0, "the rigid film stays in the bore here");
}

#[test]
fn impossible_geometry_is_refused_naming_the_parameter() {
    let mut p = Parameters::default();
    p.geometry.d_b = 0.5 * p.geometry.d_k;
    let err = PistonGapModel::new(p).err().unwrap().to_string();
    assert!(
        err.starts_with("d_B = ") && err.contains("bore diameter"),
        "{err}"
    );
    let mut p = Parameters::default();
    p.geometry.l_f = 1.0;
    let err = PistonGapModel::new(p).err().unwrap().to_string();
    assert!(
        err.starts_with("l_F = 1 ") && err.contains("chamber bottom"),
        "{err}"
    );
}

#[test]
fn an_oil_table_with_a_nan_is_refused_naming_the_row() {
    let csv = "p_Pa,T_K,mu_Pa_s,rho_kg_m3\n1e5,300,0.03,870\n1e5,320,NaN,860\n";
    let err = pistongap::fluid::OilTable::from_csv(csv).unwrap_err();
    assert!(
        err.contains("row 2 has a value that is not a finite number"),
        "{err}"
    );
}

/// Oil data that would make the film's operator indefinite or unsolvable are refused with the
/// physical reason: a density that falls with pressure, a viscosity out of range, Roelands
/// parameters that give such viscosities, a film temperature outside the table.
#[test]
fn oils_that_the_film_cannot_be_solved_with_are_refused_with_the_reason() {
    use pistongap::fluid::OilTable;
    use pistongap::params::FluidModel;
    let table = |rows: &[(f64, f64, f64, f64)]| {
        let mut csv = String::from("p_Pa,T_K,mu_Pa_s,rho_kg_m3\n");
        for (p, t, mu, rho) in rows {
            csv += &format!("{p},{t},{mu},{rho}\n");
        }
        OilTable::from_csv(&csv)
    };
    let grid = |mu: f64, rho_top: f64| {
        let mut rows = Vec::new();
        for (k, p) in [1e5, 100e5, 200e5].iter().enumerate() {
            for t in [300.0, 340.0] {
                let rho = if k == 2 { rho_top } else { 870.0 + k as f64 };
                rows.push((*p, t, if k == 1 { mu } else { 0.03 }, rho));
            }
        }
        table(&rows)
    };
    assert!(grid(0.03, 880.0).is_ok());
    let falling = grid(0.03, 860.0).unwrap_err();
    assert!(
        falling.contains("density must not fall with pressure"),
        "{falling}"
    );
    let huge = grid(1e308, 880.0).unwrap_err();
    assert!(huge.contains("viscosity 1e308"), "{huge}");

    // T_film outside the table's 300 … 340 K.
    let mut params = Parameters::default();
    params.fluid.model = FluidModel::Tabulated;
    params.fluid.t_film = 350.0;
    let mut m = PistonGapModel::new(params).unwrap();
    let err = m.set_oil_table(grid(0.03, 880.0).unwrap()).unwrap_err();
    assert!(err.to_string().contains("T_film"), "{err}");
    params.fluid.t_film = 320.0;
    let mut m = PistonGapModel::new(params).unwrap();
    m.set_oil_table(grid(0.03, 880.0).unwrap()).unwrap();
    let err = m
        .params_mut_tunable(|p| p.fluid.t_film = 290.0)
        .unwrap_err();
    assert!(err.to_string().contains("T_film"), "{err}");

    // Roelands: G0 = 20 is 6e15 Pa·s at ambient pressure; Z = 2 beyond 1e12 Pa·s at 1 GPa.
    for (name, change) in [("roelands_G0", (20.0, 0.6)), ("roelands_Z", (3.6, 2.0))] {
        let mut p = Parameters::default();
        p.fluid.model = FluidModel::RoelandsDowsonHigginson;
        (p.fluid.roelands_g0, p.fluid.roelands_z) = change;
        let err = p.validate().unwrap_err().to_string();
        assert!(err.contains(name), "{err}");
    }
    let mut p = Parameters::default();
    p.fluid.model = FluidModel::RoelandsDowsonHigginson;
    p.validate().unwrap();
}

/// `influence_tol`: 0 (dense) and the compressed form's range pass; below what single precision
/// honours, or above 0.1, an error that names it.
#[test]
fn influence_tolerance_is_zero_or_in_the_compressed_range() {
    for (tol, ok) in [
        (0.0, true),
        (1e-6, true),
        (1e-4, true),
        (0.1, true),
        (1e-8, false),
        (0.2, false),
        (-1e-4, false),
    ] {
        let mut p = Parameters::default();
        p.deformation.influence_tol = tol;
        match p.validate() {
            Ok(()) => assert!(ok, "{tol} accepted"),
            Err(e) => assert!(!ok && e.to_string().contains("influence_tol"), "{tol}: {e}"),
        }
    }
}

/// The sensors' sizes and positions: each bad value is named.
#[test]
fn sensor_parameters_are_checked_by_name() {
    type Change = fn(&mut Parameters);
    let cases: [(&str, Change); 4] = [
        ("R_sensor_land", |p| p.sensors.r_land = p.sensors.r_hole),
        ("V_sensor", |p| p.sensors.volume = 0.0),
        ("z_sensor_2", |p| p.sensors.z[1] = -1e-3),
        ("angle_sensor_3", |p| p.sensors.angle[2] = f64::NAN),
    ];
    for (name, change) in cases {
        let mut p = Parameters::default();
        change(&mut p);
        let err = p.validate().unwrap_err().to_string();
        assert!(err.contains(name), "{name}: {err}");
    }
    // A hole beyond a shortened bushing is allowed: it sees the case.
    let mut p = Parameters::default();
    p.geometry.l_f = 19.464e-3;
    p.validate().unwrap();
}

/// The issue's spinning piston without stroke: chamber, case and cavitation at 1 bar, a steady
/// side load; every cell starts on the cavitation floor.
fn centred_spinning_piston(solver: pistongap::params::BalanceSolver) -> PistonGapModel {
    let mut p = Parameters::default();
    p.numerics.balance_solver = solver;
    (p.p_case, p.p_cav) = (1e5, 1e5);
    p.geometry.speed_k = 1.0;
    p.fluid.mu_const = 0.02;
    p.slipper_friction = false;
    p.geometry.m_k = 0.2142;
    p.geometry.l_sk = 34.1e-3;
    p.geometry.l_f = 19.464e-3;
    PistonGapModel::new(p).unwrap()
}

#[test]
fn a_centred_fully_cavitated_piston_leaves_the_centre_and_settles() {
    use pistongap::params::BalanceSolver;
    for solver in [BalanceSolver::Newton, BalanceSolver::LineSearch] {
        let mut model = centred_spinning_piston(solver);
        let inputs = Inputs {
            shaft_speed: 2500.0 * std::f64::consts::PI / 30.0,
            p_dc: 1e5,
            swash_angle: 0.0,
            ..Inputs::default()
        };
        model.initialize(&inputs).unwrap();
        let revolution = std::f64::consts::TAU / inputs.shaft_speed;
        let mut unconverged = 0;
        let mut eccentricity = Vec::new();
        for _ in 0..3 {
            for _ in 0..36 {
                let report = model.do_step(revolution / 36.0, &inputs).unwrap();
                unconverged += report.unconverged.len();
            }
            let o = model.outputs();
            eccentricity.push(o.e_dc_x.hypot(o.e_dc_y).max(o.e_case_x.hypot(o.e_case_y)));
        }
        println!(
            "{solver:?}: eccentricity per revolution {eccentricity:?}, unconverged {unconverged}"
        );
        assert!(
            eccentricity[0] > 0.5e-6,
            "{solver:?} stayed centred: {eccentricity:?}"
        );
        let settled = (eccentricity[2] - eccentricity[1]).abs();
        assert!(
            settled < 0.01 * eccentricity[2],
            "{solver:?} not settled: {eccentricity:?}"
        );
        assert_eq!(unconverged, 0, "{solver:?}");
    }
}

/// The reference pump from ODC into the high-pressure stroke with the held tube and the piston
/// deforming, where the rigid surfaces overlap by microns: per method, for each 1° step, the
/// smallest deformed and rigid films, the correction force and whether the loop converged.
/// A model of `params` initialised at the start of the reference cycle
/// (`Inputs::reference_pump`), and the communication step of `step_deg` degrees, s.
fn on_the_reference_cycle(params: Parameters, step_deg: f64) -> (PistonGapModel, f64) {
    let mut m = PistonGapModel::new(params).unwrap();
    m.initialize(&Inputs::reference_pump(0.0)).unwrap();
    (
        m,
        step_deg.to_radians() / Inputs::reference_pump(0.0).shaft_speed,
    )
}

fn contact_run(method: pistongap::params::CorrectionMethod) -> Vec<(f64, f64, f64, bool)> {
    let mut params = Parameters::default();
    params.numerics.n_circ = 35;
    params.numerics.n_axial = 25;
    params.deformation.enabled = true;
    params.contact.method = method;
    let (h_min, tol) = (params.h_min, params.contact.tol);
    let (mut m, h) = on_the_reference_cycle(params, 1.0);
    let inputs = Inputs::reference_pump;
    (0..60)
        .map(|_| {
            let report = m.do_step(h, &inputs(m.state().phi)).unwrap();
            if method == pistongap::params::CorrectionMethod::Iterative {
                // Complementarity: stress only where the deformed film touches.
                let fields = m.fields();
                let (film, sigma) = (
                    fields.get("film_m").unwrap(),
                    fields.get("contact_stress_Pa").unwrap(),
                );
                for (h, s) in film.iter().zip(sigma) {
                    assert!(*s >= 0.0);
                    if *s > 0.0 {
                        assert!((h - h_min).abs() <= tol, "stress {s} Pa on a film of {h} m");
                    }
                }
            }
            let o = m.outputs();
            let converged = report.unconverged_coupling.is_empty();
            (o.h_min_film, o.h_min_rigid, o.f_correction, converged)
        })
        .collect()
}

#[test]
fn the_iterative_correction_keeps_the_deformed_film_off_the_bore() {
    use pistongap::params::CorrectionMethod;
    let defaults = Parameters::default();
    let (h_min, tol) = (defaults.h_min, defaults.contact.tol);
    let linear = contact_run(CorrectionMethod::Linear);
    let iterative = contact_run(CorrectionMethod::Iterative);
    let smallest =
        |run: &[(f64, f64, f64, bool)]| run.iter().fold(f64::INFINITY, |m, r| m.min(r.0));
    eprintln!(
        "smallest deformed film: linear {:.3} µm, iterative {:.3} µm; rigid {:.3} µm",
        smallest(&linear) * 1e6,
        smallest(&iterative) * 1e6,
        iterative.iter().fold(f64::INFINITY, |m, r| m.min(r.1)) * 1e6
    );
    // The penalty lets the deformed film into the bore; the iterative stress does not, at
    // every step (the contact is solved at every iterate of the loop).
    assert!(smallest(&linear) < 0.0);
    let converged = iterative.iter().filter(|r| r.3).count();
    assert!(converged >= 55, "{converged} of 60 steps converged");
    for &(h, h_rigid, f_c, _) in &iterative {
        assert!(
            h >= h_min - tol - 1e-12,
            "deformed film {h} below h_min - tol"
        );
        if f_c > 0.0 {
            assert!(
                h_rigid < h_min,
                "contact force {f_c} N without rigid overlap"
            );
        }
    }
    assert!(
        iterative.iter().any(|r| r.2 > 1.0 && r.1 < 0.0),
        "no contact met"
    );
}

#[test]
fn the_velocity_correction_displaces_the_axis_by_the_correction_force() {
    use pistongap::params::CorrectionMethod;
    let mut params = Parameters::default();
    params.numerics.n_circ = 35;
    params.numerics.n_axial = 25;
    params.contact.method = CorrectionMethod::Velocity;
    // Explicit Euler steps, whose displacement the test takes apart.
    params.numerics.time_stepping = TimeStepping::Fixed;
    let (mut m, h) = on_the_reference_cycle(params, 1.0);
    let inputs = Inputs::reference_pump;
    // Into the suction stroke, where the rigid film touches the bore.
    let mut checked = 0;
    for _ in 0..300 {
        let before = m.state().clone();
        let dt = m.internal_step(inputs(before.phi).shaft_speed);
        m.do_step(dt, &inputs(before.phi)).unwrap();
        let f_c = pistongap::Vec4::from(before.correction_force);
        if f_c.norm() == 0.0 {
            m.do_step(h - dt, &inputs(m.state().phi)).unwrap();
            continue;
        }
        // The axis ends where the step started, held in the bore (as the step moves them).
        let ends = |axis: &pistongap::film::PistonAxis, phi: f64| {
            let g = &m.params().geometry;
            let stroke = pistongap::motion::kinematics::piston_motion(
                g,
                phi,
                inputs(phi).shaft_speed,
                inputs(phi).swash_angle,
            )
            .stroke;
            let ext = pistongap::motion::kinematics::GapExtent::new(g, stroke);
            axis.at_ends(ext.zeta_dc, ext.zeta_case)
        };
        let m_k = m.params().geometry.m_k;
        let expected = f_c * (dt * dt / (2.0 * m_k));
        // The axis moved by e_dot dt plus the correction (2.6).
        let e_dot = pistongap::Vec4::from(before.e_dot);
        let by_velocity = ends(&before.axis, before.phi) + e_dot * dt;
        let correction = ends(&m.state().axis, before.phi) - by_velocity;
        assert!(
            (correction - expected).norm() <= 1e-9 * expected.norm() + 1e-18,
            "{correction:?} vs {expected:?}"
        );
        assert!(expected.norm() > 0.0);
        checked += 1;
        if checked == 5 {
            return;
        }
        m.do_step(h - dt, &inputs(m.state().phi)).unwrap();
    }
    panic!("no step with a correction force");
}

/// Leakage at standstill, centred, 300 bar, with the bore diameter widened by `2 extra` and
/// the given profile texts, after the compressible start has settled; and the gap length.
fn standstill_leakage(piston: Option<&str>, bore: Option<&str>, extra: f64) -> (f64, f64) {
    use pistongap::film::profile::SurfaceProfile;
    let mut params = Parameters::default();
    params.numerics.n_circ = 24;
    params.numerics.n_axial = 20;
    params.geometry.d_z += 2.0 * extra;
    let mut m = PistonGapModel::new(params).unwrap();
    let parse = |t: Option<&str>| t.map(|t| SurfaceProfile::parse(t).unwrap());
    m.set_profiles(parse(piston), parse(bore));
    m.initialize(&STANDSTILL).unwrap();
    for _ in 0..20 {
        m.do_step(1e-3, &STANDSTILL).unwrap();
    }
    (m.outputs().q_leak, m.outputs().l_gap)
}

#[test]
fn a_uniform_profile_equals_a_larger_clearance() {
    let extra = 2e-6;
    let (wide, length) = standstill_leakage(None, None, extra);
    let (bore, _) = standstill_leakage(None, Some("z_m,deviation_m\n0,2e-6\n1,2e-6\n"), 0.0);
    let (piston, _) = standstill_leakage(Some("z_m,deviation_m\n0,2e-6\n"), None, 0.0);
    // The concentric annulus: Q = 2 pi R_K c^3 dp / (12 mu L).
    let g = Parameters::default();
    let c = g.geometry.clearance() + extra;
    let exact =
        2.0 * PI * g.geometry.r_k() * c.powi(3) * 300e5 / (12.0 * g.fluid.mu_const * length);
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    eprintln!(
        "uniform profiles: bore {:.3e}, piston {:.3e} off the wider bore; that {:.2e} off the annulus",
        rel(bore, wide),
        rel(piston, wide),
        rel(wide, exact)
    );
    assert!(rel(bore, wide) < 1e-9 && rel(piston, wide) < 1e-9);
    assert!(rel(wide, exact) < 1e-3);
    let (narrow, _) = standstill_leakage(None, None, 0.0);
    assert!(
        narrow < 0.8 * wide,
        "the profile matters: {narrow} vs {wide}"
    );
}

#[test]
fn a_worn_bore_opens_the_gap_where_it_is_worn() {
    use pistongap::film::profile::SurfaceProfile;
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../example-systems/profiles/worn_bore.csv"
    ))
    .unwrap();
    let worn = SurfaceProfile::parse(&text).unwrap();
    let g = Parameters::default().geometry;
    // Deeper towards both ends of the bushing than in its middle.
    let (end_dc, middle, end_case) = (
        worn.deviation(0.0, 0.0),
        worn.deviation(0.5 * g.l_f, 0.0),
        worn.deviation(g.l_f, 0.0),
    );
    assert!(end_dc > middle && end_case > middle && middle >= 0.0);
    let (nominal, _) = standstill_leakage(None, None, 0.0);
    let (leak, _) = standstill_leakage(None, Some(&text), 0.0);
    assert!(leak > nominal, "{leak} vs {nominal}");
}

/// The block around the bore deforms under each neighbouring chamber's own pressure: the
/// leading bore (ahead in the direction of rotation, at +y) pressed alone closes the gap on
/// its side, and the trailing one alone gives the mirror image.
#[test]
fn each_neighbouring_chamber_deforms_the_block_on_its_own_side() {
    use pistongap::params::{BushingSupport, NeighbourPressure};
    let nc = 24;
    let run = |lead: f64, trail: f64| {
        let mut params = Parameters::default();
        params.numerics.n_circ = nc;
        params.numerics.n_axial = 20;
        params.deformation.enabled = true;
        params.deformation.piston = false;
        params.deformation.n_axial = 10;
        params.deformation.bushing_support = BushingSupport::BlockSector;
        params.deformation.neighbours = NeighbourPressure::Inputs;
        let mut m = PistonGapModel::new(params).unwrap();
        let inputs = Inputs {
            p_dc_lead: lead,
            p_dc_trail: trail,
            ..STANDSTILL
        };
        m.initialize(&inputs).unwrap();
        for _ in 0..5 {
            m.do_step(1e-4, &inputs).unwrap();
        }
        m.state().deformation.clone()
    };
    let low = run(1e5, 1e5);
    let lead = run(300e5, 1e5);
    let trail = run(1e5, 300e5);
    let diff = |d: &[f64]| -> Vec<f64> { d.iter().zip(&low).map(|(a, b)| a - b).collect() };
    let (by_lead, by_trail) = (diff(&lead), diff(&trail));
    let largest = by_lead.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let own = low.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // The chamber ring at mid-bushing; cell i at theta = (i + 0.5) 15°. The leading bore lies
    // at about 110° from the reference bore's centre.
    let ring = |d: &[f64]| d[10 * nc..11 * nc].to_vec();
    let (a, b) = (ring(&by_lead), ring(&by_trail));
    eprintln!(
        "neighbour at 300 bar: largest change {largest:.3e} m (the own chamber's deformation {own:.3e} m); at 112.5°: {:.3e} m (lead), {:.3e} m (trail)",
        a[7], b[7]
    );
    assert!(largest > 0.02 * own, "{largest} vs {own}");
    assert!(
        a[7] < 0.0,
        "the leading bore's pressure closes the gap on its side"
    );
    assert!(a[7] < a[24 - 1 - 7], "more on its side than on the other");
    for i in 0..nc {
        let (x, y) = (a[i], b[nc - 1 - i]);
        assert!(
            (x - y).abs() < 0.05 * largest,
            "cell {i}: {x} vs the mirror {y}"
        );
    }
}

/// In periodic operation the neighbours' pressures of `NeighbourPressure::History` are this
/// chamber's own pressure one pitch angle ahead and behind.
#[test]
fn the_chamber_history_gives_the_neighbours_the_shifted_pressure() {
    let mut params = Parameters::default();
    params.numerics.n_circ = 12;
    params.numerics.n_axial = 8;
    params.deformation.enabled = true;
    params.deformation.piston = false;
    let (mut m, h) = on_the_reference_cycle(params, 1.0);
    let inputs = Inputs::reference_pump;
    let pitch = 40f64.to_radians();
    let valve = |phi: f64| inputs(phi).p_dc;
    let mut worst: f64 = 0.0;
    for k in 0..720 {
        let phi = m.state().phi;
        let [lead, trail] = m.neighbour_pressures(&inputs(phi));
        if k < 360 {
            // The first revolution: the trailing angle is known after a pitch, the leading
            // one only once it comes round (until then the chamber's own pressure stands in).
            if phi > pitch + 1e-9 {
                assert!((trail - valve(phi - pitch)).abs() < 20e5, "{phi}: {trail}");
            }
            if phi + pitch < std::f64::consts::TAU - 1e-9 {
                assert_eq!(lead, inputs(phi).p_dc);
            }
        } else {
            worst = worst.max((lead - valve(phi + pitch)).abs());
            worst = worst.max((trail - valve(phi - pitch)).abs());
        }
        m.do_step(h, &inputs(phi)).unwrap();
    }
    // The history holds the inputs as the steps held them (constant over each 1° step), in
    // bins of half a degree: within 1.5° of the transitions' slope (319 bar over 20°).
    eprintln!(
        "largest difference from the shifted valve plate: {:.2} bar",
        worst / 1e5
    );
    assert!(worst <= 1.5 * 319e5 / 20.0, "{worst}");
}

/// Mass-conserving cavitation at the clearances of real pumps (5–20 µm radial): a revolution
/// of the reference cycle runs with finite outputs, and the leakage grows with the clearance
/// (Poiseuille flow as its cube; the shear flow, which the stroke drags in and out, as the
/// clearance itself). At 5 µm the shear flow dominates: the stroke drags a full film into the
/// bore under high pressure and a partly cavitated one out of it under low, and the mean
/// leakage may fall to about zero or below (the gap pumps oil from the case).
#[test]
fn mass_conserving_cavitation_runs_at_the_clearances_of_real_pumps() {
    let leakage = |c: f64| {
        let mut p = Parameters::default();
        p.numerics.n_circ = 24;
        p.numerics.n_axial = 16;
        p.mass_conserving = true;
        p.geometry.d_z = p.geometry.d_k + 2.0 * c;
        let (mut m, h) = on_the_reference_cycle(p, 2.0);
        let inputs = Inputs::reference_pump;
        let mut q = 0.0;
        for _ in 0..180 {
            m.do_step(h, &inputs(m.state().phi)).unwrap();
            assert!(m.outputs().as_array().iter().all(|v| v.is_finite()));
            q += m.outputs().q_leak_mean / 180.0;
        }
        q
    };
    let q: Vec<f64> = [5e-6, 10e-6, 20e-6].iter().map(|&c| leakage(c)).collect();
    eprintln!("mean leakage over a revolution: {q:?} m³/s at 5, 10, 20 µm");
    assert!(q[0] < q[1] && q[1] < q[2], "{q:?}");
    // The pressure flow at 20 µm is 8 times that at 10 µm; the shear flow's pumping is
    // smaller, so the ratio lies near 8.
    let ratio = q[2] / q[1];
    assert!(ratio > 3.0 && ratio < 16.0, "{q:?}: {ratio}");
    // What the tightest film pumps back is a small part of the shear flow the stroke drags:
    // at most a tenth of the Couette flow `pi d c v / 2` at the largest stroke speed.
    let g = Parameters::default().geometry;
    let v_max = 0.5 * g.d_b * Inputs::reference_pump(0.0).shaft_speed * 14f64.to_radians().tan();
    let couette = PI * g.d_k * 5e-6 * v_max / 2.0;
    assert!(q[0] > -0.1 * couette, "{q:?} against {couette:e}");
}

/// A balance solved again at the same instant (a tunable parameter set to its own value)
/// keeps the oil of a partly cavitated film: the mass-conserving film's full share is
/// unchanged (the steady balance refilled or emptied it by several per cent at once).
#[test]
fn a_balance_solved_again_keeps_the_oil_of_a_partial_film() {
    let mut p = Parameters::default();
    p.numerics.n_circ = 24;
    p.numerics.n_axial = 16;
    p.mass_conserving = true;
    p.geometry.d_z = p.geometry.d_k + 2.0 * 10e-6;
    let (mut m, h) = on_the_reference_cycle(p, 1.0);
    let inputs = Inputs::reference_pump;
    let oil = |m: &PistonGapModel| m.state().void_fraction.iter().map(|t| 1.0 - t).sum::<f64>();
    let mut worst: f64 = 0.0;
    for k in 0..120 {
        m.do_step(h, &inputs(m.state().phi)).unwrap();
        if k % 20 == 19 {
            let before = oil(&m);
            let p_case = m.params().p_case;
            m.params_mut_tunable(|p| p.p_case = p_case).unwrap();
            // A step of a thousandth of an internal step: the balance solved again, then
            // hardly any time.
            let dt = 1e-3 * m.internal_step(inputs(0.0).shaft_speed);
            m.do_step(dt, &inputs(m.state().phi)).unwrap();
            worst = worst.max((oil(&m) - before).abs() / before);
        }
    }
    eprintln!("largest change of the film's oil across a balance solved again: {worst:.2e}");
    assert!(worst < 1e-4, "{worst}");
}

/// At standstill the internal step doubles once the axis has settled: a 10 s step of a
/// concentric piston costs a few tens of internal steps and ends where short steps end. A
/// piston that keeps moving (pressed into the bore by the swash plate's side force, the
/// penalty contact chattering) cannot grow its step: the long step stops at
/// `max_internal_steps` with a message that says so, and the state is unchanged.
#[test]
fn a_long_standstill_step_grows_once_the_piston_has_settled() {
    let model = || {
        let mut p = Parameters::default();
        p.numerics.n_circ = 24;
        p.numerics.n_axial = 12;
        let mut m = PistonGapModel::new(p).unwrap();
        m.initialize(&STANDSTILL).unwrap();
        m
    };
    let mut long = model();
    let report = long.do_step(10.0, &STANDSTILL).unwrap();
    let mut short = model();
    for _ in 0..500 {
        short.do_step(1e-4, &STANDSTILL).unwrap();
    }
    eprintln!(
        "10 s at standstill in {} internal steps; leakage {:.9e} / {:.9e} m³/s after 0.05 s of short steps",
        report.internal_steps,
        long.outputs().q_leak,
        short.outputs().q_leak
    );
    assert!(report.internal_steps < 50, "{}", report.internal_steps);
    let (a, b) = (long.outputs().q_leak, short.outputs().q_leak);
    assert!((a / b - 1.0).abs() < 1e-9, "{a} vs {b}");

    let pressed = Inputs {
        swash_angle: 14f64.to_radians(),
        ..STANDSTILL
    };
    let mut m = model();
    m.do_step(1e-4, &pressed).unwrap();
    let state = m.state().clone();
    let err = m.do_step(10.0, &pressed).unwrap_err().to_string();
    assert!(err.contains("still moves by"), "{err}");
    assert_eq!(*m.state(), state);
}

/// Long thin grids run: the cavitation active set may need an iteration per cell the free
/// boundary crosses (its limit grows with the grid's longer side), and the automatic solver
/// choice keeps the direct solver where a side is too short to coarsen.
#[test]
fn long_thin_grids_run() {
    for (nc, na) in [(8, 4096), (4096, 4)] {
        let mut p = Parameters::default();
        p.numerics.n_circ = nc;
        p.numerics.n_axial = na;
        let (mut m, h) = on_the_reference_cycle(p, 1.0);
        let inputs = Inputs::reference_pump;
        for _ in 0..2 {
            m.do_step(h, &inputs(m.state().phi)).unwrap();
        }
        assert!(m.outputs().as_array().iter().all(|v| v.is_finite()));
        assert!(
            m.outputs().q_leak > 0.0,
            "{nc} x {na}: {}",
            m.outputs().q_leak
        );
    }
}

/// One reference revolution at 35 × 25 in 1° steps: sensor 2's pressure and the film's at its
/// hole at the start and after each step.
fn sensor_revolution(change: impl Fn(&mut Parameters)) -> Vec<(f64, f64)> {
    let mut params = Parameters::default();
    params.numerics.n_circ = 35;
    params.numerics.n_axial = 25;
    change(&mut params);
    let (mut m, h) = on_the_reference_cycle(params, 1.0);
    let at = |m: &PistonGapModel| (m.outputs().p_sensor[1], m.outputs().p_film_sensor[1]);
    let mut run = vec![at(&m)];
    for _ in 0..360 {
        let phi = m.state().phi;
        m.do_step(h, &Inputs::reference_pump(phi)).unwrap();
        run.push(at(&m));
    }
    run
}

/// The sensor behind its capillary (thesis 7.4) is a first-order lag of the film pressure at
/// its hole: with a stiffer oil less flow raises its pressure and it follows closely; it
/// never leaves the range the film has shown it; a larger volume smooths it.
#[test]
fn pressure_sensors_lag_the_film_as_a_first_order_system() {
    let range = |v: &[(f64, f64)], pick: fn(&(f64, f64)) -> f64| {
        let x = v.iter().map(pick);
        x.clone().fold(f64::INFINITY, f64::min)..x.fold(f64::NEG_INFINITY, f64::max)
    };
    let largest_lag = |v: &[(f64, f64)]| v.iter().map(|(s, g)| (s - g).abs()).fold(0.0, f64::max);
    let default = sensor_revolution(|_| {});
    let lag = largest_lag(&default);
    let film = range(&default, |x| x.1);
    assert!(
        lag > 1e-2 * (film.end - film.start),
        "a compressible oil lags: {lag} Pa"
    );
    let constant = |p: &mut Parameters| p.fluid.model = FluidModel::Constant;
    let soft = largest_lag(&sensor_revolution(constant));
    let stiff = largest_lag(&sensor_revolution(|p| {
        constant(p);
        p.fluid.k_const *= 1e4;
    }));
    assert!(
        stiff < 1e-3 * soft,
        "K x 1e4: lag {stiff} Pa against {soft} Pa"
    );
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut previous = default[0].1;
    for &(s, g) in &default {
        // Between the film's last value and its new one it may lie, or nearer the new one.
        (lo, hi) = (lo.min(g).min(previous), hi.max(g).max(previous));
        assert!(s >= lo - 1.0 && s <= hi + 1.0, "{s} outside {lo} … {hi}");
        previous = g;
    }

    let slow = sensor_revolution(|p| p.sensors.volume *= 1000.0);
    let (swing, slow_swing) = (range(&default, |x| x.0), range(&slow, |x| x.0));
    assert!(
        slow_swing.end - slow_swing.start < 0.9 * (swing.end - swing.start),
        "a thousand times the volume smooths: {slow_swing:?} vs {swing:?}"
    );
    eprintln!(
        "film at sensor 2: {:.1} … {:.1} bar; largest lag {:.1} bar; sensor swing {:.1} bar, with 1000 x the volume {:.1} bar",
        film.start * 1e-5,
        film.end * 1e-5,
        lag * 1e-5,
        (swing.end - swing.start) * 1e-5,
        (slow_swing.end - slow_swing.start) * 1e-5
    );
}

/// The reference point with the chamber built up between the ports (320 / 1 bar).
fn built_up(n_circ: usize, n_axial: usize) -> (Parameters, Inputs) {
    let mut params = Parameters::default();
    params.numerics.n_circ = n_circ;
    params.numerics.n_axial = n_axial;
    params.chamber.model = pistongap::params::ChamberModel::BuildUp;
    let inputs = Inputs {
        p_hp: 320e5,
        p_lp: 1e5,
        ..Inputs::default()
    };
    (params, inputs)
}

#[test]
fn a_chamber_between_equal_ports_holds_their_pressure_and_the_film_sees_it() {
    // Both ports at 100 bar: over 30..120° from ODC, with the kidney wide open, the chamber
    // stays there but for the port's throttling, and the film leaks as with p_DC = 100 bar
    // given. (In the notch before, the displacement through the notch alone raises it by
    // tens of bar.)
    let (mut params, mut inputs) = built_up(24, 12);
    params.phi0 = 30f64.to_radians();
    (inputs.p_hp, inputs.p_lp, inputs.p_dc) = (100e5, 100e5, 100e5);
    let h = 1f64.to_radians() / inputs.shaft_speed;
    let run = |params: Parameters| {
        let mut m = PistonGapModel::new(params).unwrap();
        m.initialize(&inputs).unwrap();
        let (mut leak, mut spread) = (0.0, 0.0f64);
        for _ in 0..90 {
            m.do_step(h, &inputs).unwrap();
            let o = m.outputs();
            leak += o.q_leak_mean / 90.0;
            spread = spread.max((o.p_chamber - 100e5).abs());
        }
        (leak, spread)
    };
    let (leak, spread) = run(params);
    params.chamber.model = pistongap::params::ChamberModel::Input;
    let (leak_given, spread_given) = run(params);
    assert_eq!(spread_given, 0.0);
    assert!(spread < 0.6e5, "chamber {spread} Pa away from its ports");
    assert!(
        (leak / leak_given - 1.0).abs() < 5e-3,
        "{leak} vs {leak_given}"
    );
}

#[test]
fn a_built_up_chamber_compresses_delivers_and_continues_from_its_state() {
    let (params, inputs) = built_up(24, 12);
    let mut m = PistonGapModel::new(params).unwrap();
    m.initialize(&inputs).unwrap();
    let h = 1f64.to_radians() / inputs.shaft_speed;
    let (mut v_hp, mut v_lp, mut v_leak) = (0.0, 0.0, 0.0);
    let mut at = Vec::with_capacity(720);
    let mut saved = None;
    for n in 0..720 {
        if n == 400 {
            saved = Some(m.state().clone());
        }
        m.do_step(h, &inputs).unwrap();
        let o = m.outputs();
        at.push(o.p_chamber);
        if n >= 360 {
            v_hp += o.q_hp_mean * h;
            v_lp += o.q_lp_mean * h;
            v_leak += o.q_leak_dc * h;
        }
    }
    // Over the suction stroke near p_LP, over the displacement stroke near p_HP, built up
    // through the notch in between (shaft angle n + 1 degrees).
    let bar = |deg: usize| at[360 + deg - 1] / 1e5;
    assert!((bar(90) - 320.0).abs() < 1.0, "{} bar at 90°", bar(90));
    assert!((bar(270) - 1.0).abs() < 0.5, "{} bar at 270°", bar(270));
    assert!(bar(5) > 5.0 && bar(5) < 300.0, "{} bar at 5°", bar(5));
    // Delivered: the swept volume less the compression of the chamber's oil (2.5 %) and the
    // leakage; drawn in: the swept volume.
    let g = &params.geometry;
    let swept = 0.25 * PI * g.d_k * g.d_k * 2.0 * g.r_b() * inputs.swash_angle.tan();
    assert!((0.96..0.985).contains(&(v_hp / swept)), "{}", v_hp / swept);
    assert!((-v_lp / swept - 1.0).abs() < 5e-3, "{}", -v_lp / swept);
    assert!(v_leak > 0.0 && v_leak < 0.01 * swept);
    // A restored state continues bit for bit.
    let mut again = PistonGapModel::new(params).unwrap();
    again.set_state(saved.unwrap()).unwrap();
    for (n, p) in at.iter().enumerate().skip(400) {
        again.do_step(h, &inputs).unwrap();
        assert_eq!(again.outputs().p_chamber, *p, "step {n}");
    }
}

#[test]
fn a_communication_step_a_hair_longer_than_its_internal_steps_leaves_no_sliver() {
    // libcosim's clock counts whole nanoseconds: 1° at 2500 rpm is 66 667 ns, 1.3 ns more
    // than four internal steps of 0.25°. The last internal step stretches to the point
    // instead of leaving a 1.3 ns sliver, whose storage and squeeze terms weigh 1e4 times a
    // step's (with slivers the leakage here was 0.8 % off over a quarter revolution; with
    // 0.25° communication steps a nine-piston pump's came out 30 % high).
    for stepping in [TimeStepping::Fixed, TimeStepping::Adaptive] {
        let mut params = Parameters::default();
        params.numerics.n_circ = 16;
        params.numerics.n_axial = 8;
        params.numerics.time_stepping = stepping;
        params.phi0 = 40f64.to_radians();
        let inputs = Inputs::reference_pump;
        let exact = 1f64.to_radians() / inputs(0.0).shaft_speed;
        let run = |h: f64| {
            let mut m = PistonGapModel::new(params).unwrap();
            m.initialize(&inputs(m.state().phi)).unwrap();
            let mut leak = 0.0;
            for _ in 0..90 {
                m.do_step(h, &inputs(m.state().phi)).unwrap();
                leak += m.outputs().q_leak_mean * h;
            }
            (leak, m.counters.steps)
        };
        let (a, steps_a) = run(exact);
        let (b, steps_b) = run((exact * 1e9).round() / 1e9);
        eprintln!(
            "{stepping:?}, nanosecond clock: leakage {:+.2e} relative, {steps_b} internal steps against {steps_a}",
            b / a - 1.0
        );
        // Fixed steps: the same steps. Adaptive ones stretch their last step as well (or
        // split a longer remainder into two equal steps); their lengths follow the error
        // estimate, which any change of a step moves (measured: 421 steps against 459).
        if stepping == TimeStepping::Fixed {
            assert_eq!(steps_a, steps_b, "no extra internal steps");
        } else {
            assert!(
                steps_b.abs_diff(steps_a) * 8 < steps_a,
                "{steps_b} against {steps_a}"
            );
        }
        assert!((b / a - 1.0).abs() < 1e-4, "{b} vs {a}");
    }
}

/// `hd_model = analysis`: the ch. 5 patch analysis of the state at the end of each
/// communication step, in the outputs; the standard model's motion is not changed by it.
#[test]
fn the_hd_analysis_reports_the_patches_of_the_standard_state() {
    use pistongap::hd::analysis::{analyse, surface_speed};
    use pistongap::params::HdModel;
    let run = |hd: HdModel| {
        let mut p = Parameters::default();
        p.numerics.n_circ = 35;
        p.numerics.n_axial = 25;
        p.hd.model = hd;
        p.hd.levels = 1;
        let mut m = PistonGapModel::new(p).unwrap();
        m.initialize(&Inputs::reference_pump(0.0)).unwrap();
        let h = 30f64.to_radians() / Inputs::reference_pump(0.0).shaft_speed;
        let mut seen = Vec::new();
        for _ in 0..12 {
            let phi = m.state().phi;
            m.do_step(h, &Inputs::reference_pump(phi)).unwrap();
            seen.push(*m.outputs());
        }
        (m, seen)
    };
    let (_, off) = run(HdModel::Off);
    let (mut on, analysed) = run(HdModel::Analysis);
    for (a, b) in off.iter().zip(&analysed) {
        // The standard model is the same, the analysis' outputs 0 without it.
        assert_eq!(a.p_loss, b.p_loss);
        assert_eq!((a.hd_patches, a.hd_support), (0.0, 0.0));
        assert!(b.as_array().iter().all(|v| v.is_finite()));
        assert!((0.0..=1.0).contains(&b.hd_support));
    }
    let with_patches = analysed.iter().filter(|o| o.hd_patches > 0.0).count();
    assert!(
        with_patches > 0,
        "the rigid film collapses somewhere over a revolution"
    );
    // The last step's outputs are the analysis of the state it left.
    let p = *on.params();
    let speed = surface_speed(&p.geometry, on.state().phi, &on.state().inputs);
    let fluid = Fluid::new(p.fluid);
    let reports = analyse(&on.fields(), &p, &fluid, speed, 1);
    let last = analysed.last().unwrap();
    assert_eq!(last.hd_patches, reports.len() as f64);
    let cells: usize = reports.iter().map(|r| r.refined_cells).sum();
    assert_eq!(last.hd_refined_cells, cells as f64);
    eprintln!(
        "hd analysis: patches per 30 deg step {:?}, support {:?}",
        analysed.iter().map(|o| o.hd_patches).collect::<Vec<_>>(),
        analysed
            .iter()
            .map(|o| (o.hd_support * 1000.0).round() / 1000.0)
            .collect::<Vec<_>>()
    );
}

/// `hd_model = integrated`: the standard model bit for bit until the film first thins below
/// `3 h_min`, then the refined pressure in the balance (every box settled, outputs finite);
/// a restored state continues bit for bit (the refinement is rebuilt from the state).
#[test]
fn the_integrated_hd_model_refines_the_balance_where_the_film_thins() {
    use pistongap::params::HdModel;
    let model = |hd: HdModel| {
        let mut p = Parameters::default();
        p.numerics.n_circ = 35;
        p.numerics.n_axial = 25;
        p.hd.model = hd;
        p.hd.levels = 2;
        let mut m = PistonGapModel::new(p).unwrap();
        m.initialize(&Inputs::reference_pump(0.0)).unwrap();
        m
    };
    let h = 1f64.to_radians() / Inputs::reference_pump(0.0).shaft_speed;
    let step = |m: &mut PistonGapModel| {
        let phi = m.state().phi;
        m.do_step(h, &Inputs::reference_pump(phi)).unwrap();
        *m.outputs()
    };
    let (mut off, mut on) = (model(HdModel::Off), model(HdModel::Integrated));
    let mut refined = 0;
    let mut saved = None;
    for k in 0..100 {
        let (a, b) = (step(&mut off), step(&mut on));
        assert!(b.as_array().iter().all(|v| v.is_finite()), "step {k}");
        assert_eq!(b.hd_unsettled, 0.0, "step {k}: every box settles");
        assert!((0.0..=1.0).contains(&b.hd_support), "step {k}");
        if refined == 0 && b.hd_patches == 0.0 {
            let standard =
                |o: &pistongap::Outputs| (o.p_loss, o.q_leak, o.f_friction, o.e_dc_x, o.h_min_film);
            assert_eq!(
                standard(&a),
                standard(&b),
                "step {k}: no patch, the standard model"
            );
        }
        if b.hd_patches > 0.0 {
            refined += 1;
            assert!(b.hd_refined_cells > 0.0);
        }
        if k == 60 {
            saved = Some(on.state().clone());
        }
    }
    assert!(refined > 10, "the film thins over the displacement stroke");
    assert_ne!(
        off.outputs().e_dc_x,
        on.outputs().e_dc_x,
        "the refined pressure moves the piston"
    );
    // Restored at step 60, the next steps are the same bit for bit.
    let mut again = model(HdModel::Integrated);
    let end = *on.outputs();
    again.set_state(saved.unwrap()).unwrap();
    let mut last = None;
    for _ in 61..100 {
        last = Some(step(&mut again));
    }
    assert_eq!(last.unwrap().as_array(), end.as_array());
}

/// `hd_model = integrated` at five levels on the reference grid: every balance of the
/// displacement stroke converges, down to the bottom dead centre where a box of some 500
/// leaves sits at a piston end (there two balances stall at 1-2 % of the load if a trial's
/// standard solve starts from the boxes' pressure: the solve's tolerance then makes two
/// evaluations at the same velocities differ by as much as a Jacobian column's change).
#[test]
fn the_integrated_hd_model_at_five_levels_balances_every_instant_of_the_stroke() {
    let mut p = Parameters::default();
    p.hd.model = pistongap::params::HdModel::Integrated;
    p.hd.levels = 5;
    let mut m = PistonGapModel::new(p).unwrap();
    m.initialize(&Inputs::reference_pump(0.0)).unwrap();
    let h = 1f64.to_radians() / Inputs::reference_pump(0.0).shaft_speed;
    let mut most_leaves = 0.0f64;
    for k in 0..180 {
        let phi = m.state().phi;
        let r = m.do_step(h, &Inputs::reference_pump(phi)).unwrap();
        assert!(r.unconverged.is_empty(), "step {k}: {:?}", r.unconverged);
        assert_eq!(m.outputs().hd_unsettled, 0.0, "step {k}");
        most_leaves = most_leaves.max(m.outputs().hd_refined_cells);
    }
    assert!(most_leaves > 400.0, "{most_leaves} leaves at most");
}

/// `hd_half_space`: the integrated model's leaves elastic (the whole pressure on the
/// half-space with rigid standard surfaces): finite outputs, refined boxes, and a motion that
/// differs from the rigid leaves'.
#[test]
fn the_integrated_hd_model_with_elastic_leaves_runs_through_the_displacement_stroke() {
    use pistongap::params::HdModel;
    let run = |half_space: bool| {
        let mut p = Parameters::default();
        p.numerics.n_circ = 35;
        p.numerics.n_axial = 25;
        p.hd.model = HdModel::Integrated;
        p.hd.levels = 1;
        p.hd.half_space = half_space;
        let mut m = PistonGapModel::new(p).unwrap();
        m.initialize(&Inputs::reference_pump(0.0)).unwrap();
        let h = 2f64.to_radians() / Inputs::reference_pump(0.0).shaft_speed;
        let mut refined = 0;
        for _ in 0..45 {
            let phi = m.state().phi;
            m.do_step(h, &Inputs::reference_pump(phi)).unwrap();
            let o = m.outputs();
            assert!(o.as_array().iter().all(|v| v.is_finite()));
            refined += usize::from(o.hd_patches > 0.0);
        }
        (refined, *m.outputs())
    };
    let ((refined, elastic), (_, rigid)) = (run(true), run(false));
    assert!(refined > 5, "{refined} steps with boxes");
    assert_ne!(elastic.e_dc_x, rigid.e_dc_x);
}

#[test]
fn the_integrated_hd_model_asks_for_the_cavitation_floor() {
    let mut p = Parameters::default();
    p.hd.model = pistongap::params::HdModel::Integrated;
    p.cavitation = false;
    let e = PistonGapModel::new(p).err().expect("refused").to_string();
    assert!(e.contains("hd_model") && e.contains("cavitation"), "{e}");
}

#[test]
fn hd_levels_beyond_five_and_bad_thresholds_are_refused_by_name() {
    for (levels, threshold, name) in [
        (6, 0.3, "hd_levels"),
        (0, 0.3, "hd_levels"),
        (3, 0.0, "hd_threshold"),
        (3, f64::NAN, "hd_threshold"),
    ] {
        let mut p = Parameters::default();
        p.hd.levels = levels;
        p.hd.threshold = threshold;
        let e = PistonGapModel::new(p).err().expect("refused").to_string();
        assert!(e.contains(name), "{e}");
    }
}

/// The deformed model at 35 × 25 from shaft angle `phi0_deg`, with one fixed internal step per
/// communication step of the returned length (s).
fn deformed_in_fixed_steps(phi0_deg: f64) -> (Parameters, f64) {
    let mut params = Parameters::default();
    params.numerics.n_circ = 35;
    params.numerics.n_axial = 25;
    params.deformation.enabled = true;
    params.phi0 = phi0_deg.to_radians();
    params.numerics.time_stepping = TimeStepping::Fixed;
    let h = params.numerics.angle_step / Inputs::reference_pump(0.0).shaft_speed;
    (params, h)
}

/// The pressure–deformation loop carries its secant pairs from one instant to the next in the
/// state: a loop that loses them at every step needs more iterations, and a restored state
/// continues bit for bit.
#[test]
fn the_coupling_keeps_its_secant_pairs_in_the_state() {
    // Along the displacement stroke, where the piston's edge nears the bore.
    let (params, h) = deformed_in_fixed_steps(80.0);
    let inputs = |phi: f64| Inputs::reference_pump(phi);
    let run = |forget: bool, steps: usize| {
        let mut m = PistonGapModel::new(params).unwrap();
        m.initialize(&inputs(params.phi0)).unwrap();
        let mut saved = None;
        let mut outputs = Vec::new();
        for k in 0..steps {
            if forget {
                let mut s = m.state().clone();
                s.coupling_memory = None;
                m.set_state(s).unwrap();
            }
            if k == steps / 2 {
                saved = Some(m.state().clone());
            }
            let phi = m.state().phi;
            m.do_step(h, &inputs(phi)).unwrap();
            let o = m.outputs();
            outputs.push((o.f_friction, o.q_leak, m.state().e_dot));
        }
        (m.counters, saved.unwrap(), outputs)
    };
    let steps = 100;
    let (kept, saved, outputs) = run(false, steps);
    let (lost, _, _) = run(true, steps);
    assert!(kept.steps == steps && lost.steps == steps);
    assert_eq!(kept.unconverged_deformation, 0);
    assert!(
        (kept.deformation_iterations as f64) < 0.9 * lost.deformation_iterations as f64,
        "{} iterations with the pairs kept, {} without",
        kept.deformation_iterations,
        lost.deformation_iterations
    );
    assert!(saved.coupling_memory.is_some());
    // A damaged memory is refused by name: a pair one value short, a triangle of the wrong
    // size, or a depth that would let the history grow without bound.
    let damaged = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v = serde_json::to_value(&saved).unwrap();
        edit(&mut v["coupling_memory"]);
        let state: pistongap::model::State = serde_json::from_value(v).unwrap();
        let err = PistonGapModel::new(params).unwrap().set_state(state);
        err.unwrap_err().to_string()
    };
    let short = damaged(&|m| {
        m["q"][0].as_array_mut().unwrap().pop();
    });
    let triangle = damaged(&|m| {
        m["r"].as_array_mut().unwrap().pop();
    });
    let deep = damaged(&|m| m["depth"] = 1_000_000_000u64.into());
    for refused in [short, triangle, deep] {
        assert!(refused.contains("coupling_memory"), "{refused}");
    }
    let mut again = PistonGapModel::new(params).unwrap();
    again.set_state(saved).unwrap();
    for (k, want) in outputs.iter().enumerate().skip(steps / 2) {
        let phi = again.state().phi;
        again.do_step(h, &inputs(phi)).unwrap();
        let o = again.outputs();
        assert_eq!(
            (o.f_friction, o.q_leak, again.state().e_dot),
            *want,
            "step {k}"
        );
    }
}

/// The pressure–deformation loop ends with its estimate of the fixed point (the step its
/// acceleration would take next), and the next instant's first guess starts from it: closer
/// than the last iterate, which the loop knows only to within its tolerance, so over a
/// quarter of a revolution the loops need fewer iterations than with the guess from the last
/// iterate (an eighth fewer here).
#[test]
fn the_next_coupling_starts_from_the_last_ones_estimate() {
    // The suction stroke, where a loop needs few iterations and the first one counts.
    let (params, h) = deformed_in_fixed_steps(180.0);
    let inputs = |phi: f64| Inputs::reference_pump(phi);
    let run = |forget: bool| {
        let mut m = PistonGapModel::new(params).unwrap();
        m.initialize(&inputs(params.phi0)).unwrap();
        for _ in 0..360 {
            let phi = m.state().phi;
            m.do_step(h, &inputs(phi)).unwrap();
            assert_eq!(m.state().deformation_estimate.len(), 35 * 25);
            if forget {
                let mut s = m.state().clone();
                s.deformation_estimate.clear();
                m.set_state(s).unwrap();
            }
        }
        m.counters
    };
    let (estimated, last) = (run(false), run(true));
    assert_eq!(estimated.unconverged_deformation, 0);
    let per_step =
        |c: &pistongap::model::Counters| c.deformation_iterations as f64 / c.steps as f64;
    assert!(
        per_step(&estimated) < 0.95 * per_step(&last),
        "{:.2} iterations per step from the estimate, {:.2} from the last iterate",
        per_step(&estimated),
        per_step(&last)
    );
}

/// The chamber pressure, held over each communication step, falls in jumps across the valve
/// plate's transition; the loops after a jump start from the last jump's response, learned
/// in the state: fewer iterations than without it, the same fixed points (the leaked volume
/// within the loop's tolerance), and every loop converged either way.
#[test]
fn the_loops_after_a_jump_of_the_chamber_pressure_start_from_the_last_ones_response() {
    let mut params = Parameters::default();
    params.numerics.n_circ = 35;
    params.numerics.n_axial = 25;
    params.deformation.enabled = true;
    params.phi0 = 168f64.to_radians();
    let inputs = |phi: f64| Inputs::reference_pump(phi);
    let h = 1f64.to_radians() / inputs(0.0).shaft_speed;
    let run = |forget: bool| {
        let mut m = PistonGapModel::new(params).unwrap();
        m.initialize(&inputs(params.phi0)).unwrap();
        let mut learned = 0;
        for _ in 0..24 {
            let phi = m.state().phi;
            m.do_step(h, &inputs(phi)).unwrap();
            learned = learned.max(m.state().jump_response.stages.len());
            if forget {
                let mut s = m.state().clone();
                s.jump_response = Default::default();
                m.set_state(s).unwrap();
            }
        }
        (m.counters, m.state().v_leak, learned)
    };
    let ((with, v_with, learned), (without, v_without, _)) = (run(false), run(true));
    assert_eq!(learned, pistongap::solids::coupling::JumpResponse::STAGES);
    assert_eq!(
        with.unconverged_deformation + without.unconverged_deformation,
        0
    );
    assert!(
        (v_with - v_without).abs() < 1e-4 * v_without,
        "leaked {v_with:e} against {v_without:e} m³"
    );
    assert!(
        (with.deformation_iterations as f64) < 0.9 * without.deformation_iterations as f64,
        "{} loop iterations with the response, {} without",
        with.deformation_iterations,
        without.deformation_iterations
    );
}

/// A step whose pressure–deformation loop does not converge is taken again as a half step,
/// up to `coupling_halvings` times (a loop of three iterations fails nearly everywhere, so
/// most steps use every halving): the retries are counted, the communication point is
/// reached exactly, and the leaked volume stays within the steps' accuracy of the run
/// without halving; with `coupling_halvings = 0` no step is taken again.
#[test]
fn a_step_whose_coupling_fails_is_taken_again_in_halves() {
    let mut params = Parameters::default();
    params.numerics.n_circ = 35;
    params.numerics.n_axial = 25;
    params.deformation.enabled = true;
    params.deformation.max_iter = 3;
    params.phi0 = 80f64.to_radians();
    let inputs = |phi: f64| Inputs::reference_pump(phi);
    let h = 5.0 * params.numerics.angle_step / inputs(0.0).shaft_speed;
    let communication_steps = 4;
    let run = |halvings: usize| {
        let mut p = params;
        p.deformation.coupling_halvings = halvings;
        let mut m = PistonGapModel::new(p).unwrap();
        m.initialize(&inputs(p.phi0)).unwrap();
        let mut unconverged = 0.0;
        // The steady balance of the initialisation is not an internal step.
        m.counters.unconverged_deformation = 0;
        for _ in 0..communication_steps {
            let phi = m.state().phi;
            m.do_step(h, &inputs(phi)).unwrap();
            unconverged += m.outputs().unconverged_coupling_steps;
        }
        (m.counters, unconverged, m.state().time, m.state().v_leak)
    };
    let (plain, plain_unconverged, t_plain, v_plain) = run(0);
    let (halved, halved_unconverged, t_halved, v_halved) = run(2);
    assert_eq!(plain.halved_steps, 0);
    assert!(
        plain_unconverged >= 10.0,
        "{plain_unconverged} of 20 steps unconverged"
    );
    assert_eq!(halved_unconverged as usize, halved.unconverged_deformation);
    // Every internal step that stays unconverged was tried twice more first (the balances
    // again at the communication points' new inputs have no step to halve).
    let stepped = halved
        .unconverged_deformation
        .saturating_sub(communication_steps);
    assert!(
        halved.halved_steps >= 2 * stepped && stepped > 0,
        "{} halvings, {stepped} unconverged steps",
        halved.halved_steps
    );
    let t_end = communication_steps as f64 * h;
    assert!((t_halved - t_end).abs() <= 1e-12 * t_end && (t_plain - t_end).abs() <= 1e-12 * t_end);
    assert!(
        (v_halved - v_plain).abs() <= 0.02 * v_plain.abs(),
        "leaked {v_halved:e} against {v_plain:e} m³"
    );
}

/// The hot loops compiled for AVX2 compute what the baseline build computes, to the last bit:
/// a run does not depend on the processor, and a state saved on one host continues the same
/// on another.
#[cfg(target_arch = "x86_64")]
#[test]
fn the_avx2_loops_compute_what_the_baseline_computes_to_the_last_bit() {
    use pistongap::numerics::isa;
    if !isa::has_avx2() {
        eprintln!("this processor has no AVX2: nothing to compare");
        return;
    }
    let run = |baseline: bool| {
        isa::baseline_only(baseline);
        let mut params = Parameters::default();
        params.numerics.n_circ = 35;
        params.numerics.n_axial = 25;
        params.deformation.enabled = true;
        let mut model = PistonGapModel::new(params).unwrap();
        model.initialize(&Inputs::reference_pump(0.0)).unwrap();
        let h = 1f64.to_radians() / Inputs::reference_pump(0.0).shaft_speed;
        // Through the dead centre, where the chamber pressure switches.
        for _ in 0..12 {
            let phi = model.state().phi;
            model.do_step(h, &Inputs::reference_pump(phi)).unwrap();
        }
        isa::baseline_only(false);
        let o = model.outputs();
        let mut bits: Vec<u64> = model.state().pressure.iter().map(|p| p.to_bits()).collect();
        bits.extend([o.q_leak, o.p_loss, o.f_friction, o.h_min_film].map(f64::to_bits));
        bits
    };
    assert!(run(true) == run(false), "the two builds differ");
}

/// The pressure's response to the axis velocities, kept in the state, starts the balance's
/// trial solves near their solutions: multigrid needs fewer work units over the first quarter
/// of the reference revolution than when it is forgotten before every step (16 % fewer), for
/// the same leaked volume and lost energy; a damaged response is refused by name, and a
/// restored state continues bit for bit (at 70 × 50, multigrid: the solver starts every
/// communication step afresh from the state).
#[test]
fn the_pressure_response_starts_the_trial_solves_near_their_solutions() {
    let mut params = Parameters::default();
    (params.numerics.n_circ, params.numerics.n_axial) = (70, 50);
    params.numerics.pressure_solver = PressureSolverKind::Multigrid;
    let inputs = |phi: f64| Inputs::reference_pump(phi);
    let h = 1f64.to_radians() / inputs(0.0).shaft_speed;
    let steps = 90;
    let run = |forget: bool| {
        let mut m = PistonGapModel::new(params).unwrap();
        m.initialize(&inputs(params.phi0)).unwrap();
        let mut saved = None;
        let mut outputs = Vec::new();
        for k in 0..steps {
            if forget {
                let mut s = m.state().clone();
                s.pressure_response = Default::default();
                m.set_state(s).unwrap();
            }
            if k == steps / 2 {
                saved = Some(m.state().clone());
            }
            let phi = m.state().phi;
            m.do_step(h, &inputs(phi)).unwrap();
            outputs.push(*m.outputs());
        }
        let s = m.state();
        (m.counters, [s.v_leak, s.e_loss], saved.unwrap(), outputs)
    };
    let (kept, kept_totals, saved, outputs) = run(false);
    let (lost, lost_totals, _, _) = run(true);
    assert!(
        kept.work_units < 0.9 * lost.work_units,
        "{:.0} work units with the response kept, {:.0} without",
        kept.work_units,
        lost.work_units
    );
    for (a, b) in kept_totals.iter().zip(&lost_totals) {
        assert!((a / b - 1.0).abs() < 1e-3, "{a:e} against {b:e}");
    }
    // A column one value short is refused, naming the field.
    let mut v = serde_json::to_value(&saved).unwrap();
    v["pressure_response"]["columns"]
        .as_array_mut()
        .unwrap()
        .pop();
    let damaged: pistongap::model::State = serde_json::from_value(v).unwrap();
    let refused = PistonGapModel::new(params).unwrap().set_state(damaged);
    assert!(
        refused
            .unwrap_err()
            .to_string()
            .contains("pressure_response"),
        "refused by name"
    );
    let mut again = PistonGapModel::new(params).unwrap();
    again.set_state(saved).unwrap();
    for want in outputs.iter().skip(steps / 2) {
        let phi = again.state().phi;
        again.do_step(h, &inputs(phi)).unwrap();
        assert_eq!(again.outputs(), want);
    }
}

/// The axis schemes' order with fixed steps: 30° from the start at held inputs (200 bar, no
/// contact), the axis' end position against steps twenty times finer. Adams–Bashforth's error
/// falls about fourfold when the step halves, Euler's about twofold.
#[test]
fn adams_bashforth_moves_the_axis_to_second_order() {
    use pistongap::params::AxisScheme;
    let (inputs, omega) = held_at_200_bar();
    let end = |scheme: AxisScheme, step_deg: f64| {
        let mut params = Parameters::default();
        params.numerics.n_circ = 24;
        params.numerics.n_axial = 12;
        params.numerics.axis_scheme = scheme;
        params.numerics.angle_step = step_deg.to_radians();
        params.numerics.angle_step_dead_centre = step_deg.to_radians();
        // The balances' scatter well below the steps' error.
        params.numerics.newton_tol = 1e-6;
        let mut m = PistonGapModel::new(params).unwrap();
        m.initialize(&inputs).unwrap();
        m.do_step(30f64.to_radians() / omega, &inputs).unwrap();
        m.state().axis.e
    };
    let error = |a: [f64; 4], b: [f64; 4]| (0..4).fold(0.0f64, |m, q| m.max((a[q] - b[q]).abs()));
    let limit = end(AxisScheme::AdamsBashforth, 0.025);
    let ratio = |scheme| {
        let [coarse, fine] = [1.0, 0.5].map(|step| error(end(scheme, step), limit));
        eprintln!("{scheme:?}: error {coarse:.3e} m at 1°, {fine:.3e} m at 0.5°");
        coarse / fine
    };
    let (ab, euler) = (ratio(AxisScheme::AdamsBashforth), ratio(AxisScheme::Euler));
    eprintln!("error ratio per halving: Adams-Bashforth {ab:.2}, Euler {euler:.2}");
    assert!(ab > 3.0, "Adams-Bashforth {ab}");
    assert!((1.6..2.5).contains(&euler), "Euler {euler}");
}
