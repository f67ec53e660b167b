//! Heat against closed forms: the film's energy equation (adiabatic Couette heating, plane
//! Poiseuille flow between held walls, its grid convergence across the film, the averaged
//! form against the resolved one, the film's energy balance) and conduction in the solids
//! (a wall with convection on one side, the logarithmic law of a tube).

use pistongap::Vec4;
use pistongap::film::Film;
use pistongap::film::forces;
use pistongap::film::reynolds::{CellProperties, FlowConditions, PressureSolver, ReynoldsSolver};
use pistongap::grid::GapGrid;
use pistongap::solids::fe::{cylinder_sector, structured};
use pistongap::thermal::conduction::{Conduction, FaceLoad};
use pistongap::thermal::film::{
    FilmEnergy, FilmEnergySolver, FilmFlow, FilmHeat, OilHeat, Surroundings, Wall,
};

const RHO: f64 = 870.0;

thread_local! {
    /// Whether an eccentric annulus cavitates (the floor at 0.5 bar).
    static CAVITATE: std::cell::Cell<bool> = const { std::cell::Cell::new(true) };
}
const OIL: OilHeat = OilHeat {
    conductivity: 0.13,
    heat_capacity: 1880.0,
};

/// A concentric (or eccentric along x) annulus of clearance `c`, solved.
struct Annulus {
    grid: GapGrid,
    h: Vec<f64>,
    mu: Vec<f64>,
    p: Vec<f64>,
    cond: FlowConditions,
    flows: pistongap::film::reynolds::FaceFlows,
    p_loss: f64,
}

#[allow(clippy::too_many_arguments)]
fn annulus(
    nc: usize,
    na: usize,
    length: f64,
    c: f64,
    eps: f64,
    u: f64,
    v: f64,
    dp: f64,
) -> Annulus {
    let mu = 0.02;
    let grid = GapGrid::new(nc, na, 10e-3, length);
    let e = eps * c;
    let film = Film::rigid(&grid, c, &Vec4::new(e, 0.0, e, 0.0));
    let props = CellProperties::uniform(&grid, mu, RHO);
    let cond = FlowConditions {
        u,
        v,
        p_dc: 1e5 + dp,
        p_case: 1e5,
        h_min: 1e-9,
        collapse_band: 0.0,
        p_cav: (eps > 0.0 && CAVITATE.with(|c| c.get())).then_some(0.5e5),
    };
    let mut solver = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
    solver.prepare(&grid, &film, &props, &cond);
    let mut p = vec![1e5; grid.len()];
    solver.solve(&Vec4::zeros(), &mut p).unwrap();
    let gap = forces::evaluate(&grid, &film, &props, &cond, u / grid.radius, &solver, &p);
    Annulus {
        flows: solver.face_flows(&p),
        h: film.h.values.clone(),
        mu: props.mu.clone(),
        p,
        cond,
        grid,
        p_loss: gap.p_loss(),
    }
}

fn energy(form: FilmEnergy, layers: usize) -> FilmEnergySolver {
    FilmEnergySolver {
        form,
        layers,
        oil: OIL,
        tol: 1e-9,
        max_sweeps: 20_000,
    }
}

fn solve_heat(
    a: &Annulus,
    s: &FilmEnergySolver,
    walls: [Wall; 2],
    t_in: f64,
) -> (FilmHeat, Vec<f64>) {
    let rho = vec![RHO; a.grid.len()];
    let flow = FilmFlow {
        grid: &a.grid,
        h: &a.h,
        mu: &a.mu,
        rho: &rho,
        p: &a.p,
        cond: &a.cond,
        flows: &a.flows,
        viscosity: None,
        dt: None,
    };
    let around = Surroundings {
        piston: walls[0],
        bore: walls[1],
        t_dc: t_in,
        t_case: t_in,
    };
    let mut t = Vec::new();
    let heat = s.solve(&flow, &around, &mut t);
    assert!(
        heat.converged,
        "film energy: {} sweeps, change {}",
        heat.sweeps, heat.change
    );
    (heat, t)
}

#[test]
fn adiabatic_couette_heats_the_oil_by_its_dissipation() {
    // A piston sliding out of the bore drags oil from the chamber through the gap; with
    // adiabatic walls all its dissipation stays in the oil: dT = 2 mu v L / (rho c_p h²).
    let (length, c, v) = (30e-3, 20e-6, 2.0);
    let a = annulus(8, 40, length, c, 0.0, 0.0, v, 0.0);
    let exact = 2.0 * 0.02 * v * length / (RHO * OIL.heat_capacity * c * c);
    for (form, layers) in [(FilmEnergy::Averaged, 1), (FilmEnergy::Resolved, 12)] {
        let (heat, t) = solve_heat(&a, &energy(form, layers), [Wall::Adiabatic; 2], 320.0);
        let rise = heat.t_leak.unwrap() - 320.0;
        eprintln!("{form:?}: mixed-cup rise {rise:.6} K, closed form {exact:.6} K");
        assert!(
            (rise - exact).abs() < 1e-6 * exact,
            "{form:?}: {rise} against {exact}"
        );
        assert!(heat.heat_piston == 0.0 && heat.heat_bore == 0.0);
        if form == FilmEnergy::Averaged {
            // The mean rises linearly along the gap: by exact / n_axial per row.
            for j in 0..40 {
                let expected = 320.0 + exact * (j as f64 + 1.0) / 40.0;
                assert!(
                    (t[j * 8] - expected).abs() < 1e-6 * exact,
                    "row {j}: {}",
                    t[j * 8]
                );
            }
        }
    }
}

/// Plane Poiseuille flow between walls held at `t_w`, fully developed: `T - t_w =
/// G² (h⁴/16 - s⁴) / (12 mu lambda)`, `s` from mid-film.
/// The largest difference of `values` from the uniform `exact`.
fn largest_error(values: &[f64], exact: f64) -> f64 {
    values.iter().map(|u| (u - exact).abs()).fold(0.0, f64::max)
}

fn poiseuille_exact(g: f64, h: f64, s: f64) -> f64 {
    g * g * (h.powi(4) / 16.0 - s.powi(4)) / (12.0 * 0.02 * OIL.conductivity)
}

#[test]
fn poiseuille_flow_between_held_walls_reaches_the_closed_form_profile() {
    // 300 bar over 30 mm, 20 µm: fully developed after about a millimetre; the last row is
    // compared. Maximum G² h⁴ / (192 mu lambda), mean G² h⁴ / (240 mu lambda).
    let (length, c, dp) = (30e-3, 20e-6, 300e5);
    let a = annulus(8, 60, length, c, 0.0, 0.0, 0.0, dp);
    let g = dp / length;
    let t_w = 320.0;
    let walls = vec![t_w; a.grid.len()];
    let row = (a.grid.n_axial - 1) * a.grid.n_circ;
    let t_max_exact = poiseuille_exact(g, c, 0.0);
    let t_mean_exact = g * g * c.powi(4) / (240.0 * 0.02 * OIL.conductivity);
    let mut errors = Vec::new();
    let counts = [5, 9, 17, 33];
    for layers in counts {
        let s = energy(FilmEnergy::Resolved, layers);
        let (heat, t) = solve_heat(
            &a,
            &s,
            [Wall::Temperature(&walls), Wall::Temperature(&walls)],
            t_w,
        );
        let column = &t[row * layers..(row + 1) * layers];
        let err = column
            .iter()
            .enumerate()
            .map(|(l, &tl)| {
                let sl = ((l as f64 + 0.5) / layers as f64 - 0.5) * c;
                (tl - t_w - poiseuille_exact(g, c, sl)).abs()
            })
            .fold(0.0, f64::max);
        let centre = column[layers / 2] - t_w;
        let mean = column.iter().sum::<f64>() / layers as f64 - t_w;
        eprintln!(
            "{layers:2} layers: centre {centre:.6} K (exact {t_max_exact:.6}), mean {mean:.6} K (exact {t_mean_exact:.6}), largest error {err:.2e} K, {} sweeps",
            heat.sweeps
        );
        errors.push(err);
        if layers == 33 {
            assert!((centre - t_max_exact).abs() < 1e-2 * t_max_exact);
            assert!((mean - t_mean_exact).abs() < 1e-2 * t_mean_exact);
        }
    }
    for (w, n) in errors.windows(2).zip(counts.windows(2)) {
        let order = (w[0] / w[1]).ln() / (n[1] as f64 / n[0] as f64).ln();
        eprintln!("order {order:.2} from {} to {} layers", n[0], n[1]);
        assert!(order > 1.8, "order {order:.2} from {errors:?}");
    }
    // The averaged form is exact for a fully developed profile.
    let (_, t) = solve_heat(
        &a,
        &energy(FilmEnergy::Averaged, 1),
        [Wall::Temperature(&walls), Wall::Temperature(&walls)],
        t_w,
    );
    let mean = t[row] - t_w;
    eprintln!("averaged: mean {mean:.6} K (exact {t_mean_exact:.6})");
    assert!((mean - t_mean_exact).abs() < 1e-3 * t_mean_exact);
}

#[test]
fn averaged_form_matches_the_resolved_in_developed_couette_poiseuille_flow() {
    // Sliding with a pressure drop between walls at different temperatures: the averaged
    // closure (with the cross term's shift of heat between the walls) against 40 layers.
    let (length, c) = (30e-3, 20e-6);
    let a = annulus(8, 60, length, c, 0.0, 0.0, 1.5, 200e5);
    let n = a.grid.len();
    let (piston, bore) = (vec![330.0; n], vec![325.0; n]);
    let walls = [Wall::Temperature(&piston), Wall::Temperature(&bore)];
    let (avg, t_avg) = solve_heat(&a, &energy(FilmEnergy::Averaged, 1), walls, 327.0);
    let (res, t_res) = solve_heat(&a, &energy(FilmEnergy::Resolved, 40), walls, 327.0);
    let row = (a.grid.n_axial - 1) * a.grid.n_circ;
    let mean_res = t_res[row * 40..(row + 1) * 40].iter().sum::<f64>() / 40.0;
    eprintln!(
        "mean: averaged {:.5} K, resolved {mean_res:.5} K; heat into piston {:.4} / {:.4} W/m², into bore {:.4} / {:.4}",
        t_avg[row], avg.q_piston[row], res.q_piston[row], avg.q_bore[row], res.q_bore[row]
    );
    assert!((t_avg[row] - mean_res).abs() < 2e-3);
    let scale = res.q_piston[row].abs().max(res.q_bore[row].abs());
    assert!((avg.q_piston[row] - res.q_piston[row]).abs() < 2e-3 * scale);
    assert!((avg.q_bore[row] - res.q_bore[row]).abs() < 2e-3 * scale);
}

#[test]
fn film_energy_balance_closes_in_a_spinning_eccentric_cavitating_film() {
    // Dissipation = heat into both walls + enthalpy out through the ends + enthalpy stored,
    // exactly (to the sweeps' tolerance); the dissipation is the friction and pressure-flow
    // power of the gap.
    // Where the film is full, the dissipation is the gap's power loss (friction and
    // pressure flow); the cavitation floor's film does not conserve mass and breaks it.
    CAVITATE.with(|c| c.set(false));
    let full = annulus(48, 24, 30e-3, 20e-6, 0.6, 2.5, 1.0, 100e5);
    CAVITATE.with(|c| c.set(true));
    let wall = vec![330.0; full.grid.len()];
    let (h, _) = solve_heat(
        &full,
        &energy(FilmEnergy::Averaged, 1),
        [Wall::Temperature(&wall), Wall::Temperature(&wall)],
        320.0,
    );
    eprintln!(
        "full film: dissipation {:.5} W, gap loss {:.5} W",
        h.dissipation, full.p_loss
    );
    assert!((h.dissipation - full.p_loss).abs() < 1e-3 * full.p_loss);
    let a = annulus(48, 24, 30e-3, 20e-6, 0.6, 2.5, 1.0, 100e5);
    let n = a.grid.len();
    let (piston, bore) = (vec![335.0; n], vec![330.0; n]);
    for (form, layers) in [(FilmEnergy::Averaged, 1), (FilmEnergy::Resolved, 10)] {
        let (h, _) = solve_heat(
            &a,
            &energy(form, layers),
            [Wall::Temperature(&piston), Wall::Temperature(&bore)],
            320.0,
        );
        let closure =
            h.dissipation - h.heat_piston - h.heat_bore - h.enthalpy_out - h.enthalpy_stored;
        eprintln!(
            "{form:?}: dissipation {:.4} W (gap loss {:.4} W), piston {:.4} W, bore {:.4} W, out {:.4} W, stored {:.4} W, closure {closure:.2e} W, {} sweeps",
            h.dissipation,
            a.p_loss,
            h.heat_piston,
            h.heat_bore,
            h.enthalpy_out,
            h.enthalpy_stored,
            h.sweeps
        );
        assert!(closure.abs() < 1e-6 * h.dissipation, "{closure}");
    }
}

#[test]
fn wall_with_convection_on_one_side_is_linear() {
    // Flux q into x = 0, convection to t_oil at x = L: T(L) = t_oil + q / alpha,
    // T(0) = T(L) + q L / lambda; the quadratic elements hold the linear profile exactly.
    let (l, lambda, alpha, q, t_oil) = (10e-3, 50.0, 2000.0, 4e4, 330.0);
    let lin = |n: usize, hi: f64| {
        (0..=n)
            .map(|i| hi * i as f64 / n as f64)
            .collect::<Vec<_>>()
    };
    let mesh = structured(&lin(4, l), &lin(2, 3e-3), &lin(2, 3e-3), false, |x| x);
    let mut body = Conduction::new(mesh, lambda).unwrap();
    let load = |tag: u32| match tag {
        1 => Some(FaceLoad {
            q_in: q,
            ..Default::default()
        }),
        2 => Some(FaceLoad {
            alpha,
            t_oil,
            q_in: 0.0,
        }),
        _ => None,
    };
    let t = body.solve(load).unwrap();
    let mut worst: f64 = 0.0;
    for (node, x) in body.mesh.nodes.iter().enumerate() {
        let exact = t_oil + q / alpha + q * (l - x[0]) / lambda;
        worst = worst.max((t[node] - exact).abs());
    }
    eprintln!("wall: largest error {worst:.2e} K");
    assert!(worst < 1e-9);
    let (out, given) = body.balance(&t, load);
    assert!((out - given).abs() < 1e-9 * given);
}

#[test]
fn tube_with_heat_into_its_bore_follows_the_logarithmic_law() {
    // Flux q into the bore r = a, convection at r = b: T(b) = t_oil + q a / (b alpha),
    // T(r) = T(b) + q a ln(b / r) / lambda.
    let (a, b, lambda, alpha, q, t_oil) = (10e-3, 25e-3, 50.0, 2000.0, 5e4, 330.0);
    let exact = |r: f64| t_oil + q * a / (b * alpha) + q * a * (b / r).ln() / lambda;
    let mut errors = Vec::new();
    // The mesh refined in all three directions at once.
    for (nr, nt, nz) in [(1, 12, 1), (2, 24, 2), (4, 48, 4)] {
        let mesh = cylinder_sector((a, b), (0.0, std::f64::consts::TAU), 5e-3, (nr, nt, nz));
        let mut body = Conduction::new(mesh, lambda).unwrap();
        let load = |tag: u32| match tag {
            1 => Some(FaceLoad {
                q_in: q,
                ..Default::default()
            }),
            2 => Some(FaceLoad {
                alpha,
                t_oil,
                q_in: 0.0,
            }),
            _ => None,
        };
        let t = body.solve(load).unwrap();
        let worst = body
            .mesh
            .nodes
            .iter()
            .enumerate()
            .map(|(n, x)| (t[n] - exact(x[0].hypot(x[1]))).abs())
            .fold(0.0, f64::max);
        let rise = exact(a) - t_oil;
        eprintln!(
            "tube, {nr} x {nt} x {nz} elements: largest error {worst:.3e} K of a rise of {rise:.3} K"
        );
        errors.push(worst / rise);
    }
    assert!(errors[2] < 5e-4, "{errors:?}");
    for w in errors.windows(2) {
        assert!(w[0] / w[1] > 4.0, "second order at least: {errors:?}");
    }
}

// ------------------------------------------------------------------ the model with heat

use pistongap::params::{FilmEnergy as Form, FluidModel, SettleChamber};
use pistongap::{Inputs, Parameters, PistonGapModel};

/// The reference cycle at 24 × 12 cells with Roelands oil and the film's energy `form`.
fn heated(form: Form) -> Parameters {
    let mut p = Parameters::default();
    p.numerics.n_circ = 24;
    p.numerics.n_axial = 12;
    p.fluid.model = FluidModel::RoelandsDowsonHigginson;
    p.thermal.film_energy = form;
    p
}

/// One revolution in 1° communication steps from shaft angle `start` (degrees): the mean
/// leakage (m³/s) and power loss (W).
fn revolution(m: &mut PistonGapModel, start: usize) -> (f64, f64) {
    let omega = Inputs::reference_pump(0.0).shaft_speed;
    let h = 1f64.to_radians() / omega;
    let (mut q, mut p) = (0.0, 0.0);
    for k in 0..360 {
        let phi = ((start + k + 1) as f64).to_radians();
        let report = m.do_step(h, &Inputs::reference_pump(phi)).unwrap();
        assert!(report.unconverged_heat.is_empty(), "{report:?}");
        q += m.outputs().q_leak_mean / 360.0;
        p += m.outputs().p_loss_mean / 360.0;
    }
    (q, p)
}

#[test]
fn a_settled_revolution_closes_the_energy_balance_of_the_gap() {
    // The reference cycle, revolution after revolution, until the solids change by less than
    // 0.5 K per revolution; then the energy of the last revolution.
    let mut p = heated(Form::Averaged);
    (p.numerics.n_circ, p.numerics.n_axial) = (35, 25);
    let mut m = PistonGapModel::new(p).unwrap();
    m.initialize(&Inputs::reference_pump(0.0)).unwrap();
    let mut loss = 0.0;
    let mut revolutions = 0;
    while revolutions < 2 || m.outputs().thermal_change > 0.5 {
        assert!(
            revolutions < 25,
            "not settled: {}",
            m.outputs().thermal_change
        );
        loss = revolution(&mut m, 360 * revolutions).1;
        revolutions += 1;
    }
    eprintln!(
        "settled in {revolutions} revolutions (last change {:.3} K)",
        m.outputs().thermal_change
    );
    let s = &m.state().thermal;
    let [dissipation, piston, bore, out, stored] = s.period_balance;
    eprintln!(
        "revolution: dissipation {dissipation:.3} W (loss {loss:.3} W), into piston {piston:.3} W, into bore {bore:.3} W, carried out {out:.3} W, stored {stored:.3} W; T_leak {:.2} C",
        m.outputs().t_leak - 273.15
    );
    // Dissipation = heat into both bodies + enthalpy carried away, within 1 %.
    assert!((dissipation - piston - bore - out).abs() < 0.01 * dissipation);
    // The dissipation is the power the gap loses.
    assert!((dissipation - loss).abs() < 0.02 * loss);
    // The film heats both bodies above the oil around them, and the leakage above the case.
    let o = m.outputs();
    assert!(o.t_piston_max > 333.15 && o.t_bore_max > 333.15, "{o:?}");
    assert!(
        o.t_film_max > o.t_film_mean && o.t_film_mean > 318.15,
        "{o:?}"
    );
}

#[test]
fn solving_the_common_warming_at_once_settles_sooner_at_the_same_temperatures() {
    // Revolutions until the bodies change by less than 0.1 K, with the bodies' common
    // warming through the film solved in each update and with the plain revolution map.
    let settle = |common_mode: bool| {
        let mut p = heated(Form::Averaged);
        p.thermal.common_mode = common_mode;
        let mut m = PistonGapModel::new(p).unwrap();
        m.initialize(&Inputs::reference_pump(0.0)).unwrap();
        let mut changes = Vec::new();
        while changes.len() < 2 || m.outputs().thermal_change > 0.1 {
            assert!(changes.len() < 30, "not settled: {changes:.3?}");
            revolution(&mut m, 360 * changes.len());
            changes.push(m.outputs().thermal_change);
        }
        let o = *m.outputs();
        eprintln!(
            "common_mode {common_mode}: {} revolutions, changes {changes:.3?}; piston {:.3} C, bore {:.3} C, T_leak {:.3} C",
            changes.len(),
            o.t_piston_max - 273.15,
            o.t_bore_max - 273.15,
            o.t_leak - 273.15
        );
        (changes.len(), o)
    };
    let (fast, a) = settle(true);
    let (plain, b) = settle(false);
    assert!(fast < plain, "{fast} against {plain} revolutions");
    // The same fixed point: the coupling changes only how the iteration gets there.
    for (x, y) in [
        (a.t_piston_max, b.t_piston_max),
        (a.t_bore_max, b.t_bore_max),
        (a.t_leak, b.t_leak),
    ] {
        assert!((x - y).abs() < 0.3, "{x} against {y} K");
    }
}

#[test]
fn a_restored_thermal_state_continues_bit_for_bit() {
    for (form, expansion) in [
        (Form::Averaged, false),
        (Form::Resolved, false),
        (Form::Averaged, true),
    ] {
        let mut p = heated(form);
        p.thermal.deformation = expansion;
        let mut m = PistonGapModel::new(p).unwrap();
        m.initialize(&Inputs::reference_pump(0.0)).unwrap();
        // Past the first update of the bodies, into the second revolution.
        revolution(&mut m, 0);
        let omega = Inputs::reference_pump(0.0).shaft_speed;
        let h = 10f64.to_radians() / omega;
        let saved = m.state().clone();
        let run = |m: &mut PistonGapModel| -> Vec<f64> {
            (0..6)
                .flat_map(|k| {
                    let phi = (370.0 + 10.0 * k as f64).to_radians();
                    m.do_step(h, &Inputs::reference_pump(phi)).unwrap();
                    m.outputs().as_array()
                })
                .collect()
        };
        if !expansion && form == Form::Averaged {
            // A damaged acceleration (its last iterate one value short) is refused, not run
            // into.
            let mut v = serde_json::to_value(&saved).unwrap();
            v["thermal"]["acceleration"]["last"][0]
                .as_array_mut()
                .expect("the last iterate after the first update")
                .pop();
            let damaged: pistongap::model::State = serde_json::from_value(v).unwrap();
            assert!(m.set_state(damaged).is_err());
        }
        let first = run(&mut m);
        m.set_state(saved).unwrap();
        let again = run(&mut m);
        assert_eq!(first, again, "{form:?}, thermal deformation {expansion}");
        assert_eq!(m.state().thermal.bushing.expansion.is_empty(), !expansion);
        assert!(m.outputs().t_leak > 300.0);
    }
}

#[test]
fn the_averaged_and_the_resolved_film_agree_over_a_revolution() {
    // The first revolution from film and solids at T_film (50 °C), before the solids have
    // warmed, Roelands oil; the isothermal film for the record.
    let mut results = Vec::new();
    for form in [Form::Off, Form::Averaged, Form::Resolved] {
        let mut m = PistonGapModel::new(heated(form)).unwrap();
        m.initialize(&Inputs::reference_pump(0.0)).unwrap();
        let (q, loss) = revolution(&mut m, 0);
        eprintln!("{form:?}: leakage {:.5} l/min, loss {loss:.3} W", q * 6e4);
        results.push((q, loss));
    }
    let (avg, res) = (results[1], results[2]);
    assert!((avg.1 - res.1).abs() < 0.05 * res.1, "{results:?}");
    assert!((avg.0 - res.0).abs() < 0.05 * res.0, "{results:?}");
}

#[test]
fn bad_thermal_parameters_are_refused_naming_them() {
    let mut p = heated(Form::Resolved);
    p.thermal.layers = 1;
    let e = PistonGapModel::new(p).err().unwrap().to_string();
    assert!(e.contains("film_layers"), "{e}");
    let mut p = heated(Form::Averaged);
    p.thermal.alpha_dc = 0.0;
    p.thermal.alpha_case = 0.0;
    let e = PistonGapModel::new(p).err().unwrap().to_string();
    assert!(e.contains("alpha_case"), "{e}");
    let mut p = heated(Form::Averaged);
    p.thermal.lambda_oil = -1.0;
    let e = PistonGapModel::new(p).err().unwrap().to_string();
    assert!(e.contains("lambda_oil"), "{e}");
    let inputs = Inputs {
        t_dc: 1000.0,
        ..Inputs::reference_pump(0.0)
    };
    let mut m = PistonGapModel::new(heated(Form::Averaged)).unwrap();
    let e = m.initialize(&inputs).err().unwrap().to_string();
    assert!(e.contains("T_DC"), "{e}");
}

#[test]
fn thermal_settle_starts_from_warmed_solids_at_time_zero() {
    let mut p = heated(Form::Averaged);
    p.thermal.settle = true;
    p.thermal.settle_revolutions = 3;
    let mut m = PistonGapModel::new(p).unwrap();
    let report = m.initialize(&Inputs::reference_pump(0.0)).unwrap();
    let (revolutions, change) = report.settled.unwrap();
    eprintln!("{revolutions} revolutions, last change {change:.3} K");
    assert!((1..=3).contains(&revolutions));
    let s = m.state();
    assert_eq!((s.time, s.v_leak, s.e_loss), (0.0, 0.0, 0.0));
    assert!(s.thermal.updates >= 1);
    // The solids left T_film (50 °C) behind: the film heats them.
    assert!(
        m.outputs().t_piston_max > p.fluid.t_film + 1.0,
        "{:?}",
        m.outputs()
    );
}

#[test]
fn settling_through_the_ports_starts_the_run_near_its_settled_solids() {
    // The held tube and the piston deforming, settled at the start inputs of the reference
    // cycle, then the cycle itself (the ideal valve plate between the ports' 1 and 320 bar).
    // Settled with the chamber built up through the ports, the solids start near the cycle's
    // settled state; with p_DC held at its start value (160.5 bar at 0°) they start cooler and
    // the first updates change them more. From either the run settles: after the held
    // settling the acceleration's pairs mislead until the change has grown twice, and are
    // then dropped.
    let run = |chamber: SettleChamber| {
        let mut p = heated(Form::Averaged);
        p.deformation.enabled = true;
        p.thermal.settle = true;
        p.thermal.settle_chamber = chamber;
        let mut m = PistonGapModel::new(p).unwrap();
        m.initialize(&Inputs::reference_pump(0.0)).unwrap();
        (0..4)
            .map(|k| {
                revolution(&mut m, 360 * k);
                m.outputs().thermal_change
            })
            .collect::<Vec<_>>()
    };
    let ports = run(SettleChamber::Ports);
    let held = run(SettleChamber::Held);
    eprintln!("change per revolution: ports {ports:.3?}, held {held:.3?} K");
    assert!(ports[0] < 0.75 * held[0], "ports {ports:?}, held {held:?}");
    assert!(ports[2] < 0.5 && ports[3] < 0.5, "ports {ports:?}");
    assert!(held[3] < 0.5 * held[1], "held {held:?}");
}

#[test]
fn free_thermal_expansion_of_a_tube_is_alpha_dt_r() {
    // A uniform temperature rise expands each body freely: the bore by alpha dT r (opening
    // the gap), the piston by alpha dT r (closing it).
    use pistongap::solids::fe::Material;
    use pistongap::solids::influence::{TubeKind, TubeModel};
    use pistongap::thermal::bodies::ThermalBody;
    let (alpha, dt) = (1.2e-5, 60.0);
    for (kind, r_inner, r_outer, sign) in [
        (TubeKind::Bushing, 9.752e-3, 14.4e-3, 1.0),
        (TubeKind::Piston, 3e-3, 9.732e-3, -1.0),
    ] {
        let model = TubeModel {
            kind,
            r_inner,
            r_outer,
            length: 34.1e-3,
            material: Material { e: 130e9, nu: 0.32 },
            n_circ: 16,
            n_axial: 6,
            n_radial: 2,
        };
        let mut body = ThermalBody::tube(&model, 50.0, Some((alpha, 293.15))).unwrap();
        let heat = body.uniform(293.15 + dt).unwrap();
        let r = if sign > 0.0 { r_inner } else { r_outer };
        let exact = sign * alpha * dt * r;
        let worst = largest_error(&heat.expansion, exact);
        eprintln!(
            "{kind:?}: opening {:.6e} m, alpha dT r = {exact:.6e} m, largest error {worst:.1e} m",
            heat.expansion[0]
        );
        assert!(worst < 1e-9 * exact.abs(), "{kind:?}: {worst}");
    }
}

#[test]
fn the_block_sector_spreads_the_film_heat_more_than_the_held_tube() {
    // The same film in the block sector around the bore (with its neighbours' chambers and
    // gaps) and in the held tube: the block has more material and more surface in the oil, so
    // its hottest point stays cooler; both warm above the chamber oil.
    use pistongap::params::BushingSupport;
    let mut hottest = Vec::new();
    for support in [BushingSupport::HeldTube, BushingSupport::BlockSector] {
        let mut p = heated(Form::Averaged);
        p.deformation.bushing_support = support;
        let mut m = PistonGapModel::new(p).unwrap();
        m.initialize(&Inputs::reference_pump(0.0)).unwrap();
        for r in 0..5 {
            revolution(&mut m, 360 * r);
        }
        let o = *m.outputs();
        eprintln!(
            "{support:?}: T_bore_max {:.2} °C, T_piston_max {:.2} °C, T_leak {:.2} °C, last change {:.3} K",
            o.t_bore_max - 273.15,
            o.t_piston_max - 273.15,
            o.t_leak - 273.15,
            o.thermal_change
        );
        assert!(o.t_bore_max > 318.15 && o.t_leak.is_finite());
        hottest.push(o.t_bore_max);
    }
    assert!(hottest[1] < hottest[0], "{hottest:?}");
}

#[test]
fn a_film_hotter_than_the_oil_table_is_reported() {
    // A table of the reference oil from 290 to 312 K, the film starting at 305 K: the heated
    // film leaves it.
    use pistongap::fluid::{OilTable, dowson_higginson, roelands_viscosity};
    let f = pistongap::params::FluidParams::default();
    let mut csv = String::from("p_Pa,T_K,mu_Pa_s,rho_kg_m3\n");
    for t in [290.0, 300.0, 312.0] {
        for p in [1e5f64, 1e7, 5e7, 1.378e8] {
            let pg: f64 = p - 1.01325e5;
            let mu = roelands_viscosity(
                f.roelands_g0,
                f.roelands_s0,
                f.roelands_z,
                pg.max(0.0),
                t - 273.15,
            );
            let rho = f.rho0 * dowson_higginson(pg.max(0.0)).0 + f.c_rho_t * (t - f.t_ref);
            csv.push_str(&format!("{p},{t},{mu},{rho}\n"));
        }
    }
    let mut p = heated(Form::Averaged);
    p.fluid.model = FluidModel::Tabulated;
    p.fluid.t_film = 305.0;
    let mut m = PistonGapModel::new(p).unwrap();
    m.set_oil_table(OilTable::from_csv(&csv).unwrap()).unwrap();
    m.initialize(&Inputs::reference_pump(0.0)).unwrap();
    let omega = Inputs::reference_pump(0.0).shaft_speed;
    let mut outside = Vec::new();
    for k in 1..=360 {
        let phi = (k as f64).to_radians();
        let report = m
            .do_step(1f64.to_radians() / omega, &Inputs::reference_pump(phi))
            .unwrap();
        outside.extend(report.outside_table);
    }
    eprintln!(
        "T_film_max {:.2} K, {} steps outside: {:?}",
        m.outputs().t_film_max,
        outside.len(),
        &outside[..outside.len().min(3)]
    );
    assert!(!outside.is_empty());
    assert!(outside.iter().all(|&(_, t)| t > 312.0));
}

#[test]
fn the_block_sector_expands_freely_about_the_shaft() {
    // A uniform temperature rise expands the periodic block (its cut faces symmetry planes, its
    // support sliding) homogeneously about the shaft's axis: each bore by alpha dT r, and its
    // centre outward, a rigid motion the balance takes. The finite elements hold the linear
    // field exactly; what is left is the transfer to the surface grid (the gap's nodes do not
    // lie where the cells are), which shrinks with the grid.
    use pistongap::solids::block_mesh::BlockSector;
    use pistongap::solids::fe::Material;
    use pistongap::thermal::bodies::ThermalBody;
    let g = pistongap::params::Geometry::default();
    let material = Material { e: 130e9, nu: 0.32 };
    let (alpha, dt) = (1.2e-5, 60.0);
    let exact = alpha * dt * 0.5 * g.d_z;
    let mut errors = Vec::new();
    for (nc, na) in [(12, 6), (24, 12), (48, 24)] {
        let gmsh = BlockSector::for_grid(&g, nc, na).mesh().unwrap();
        let mut body = ThermalBody::mesh(
            gmsh,
            [0.5 * g.d_b, 0.0],
            60.0,
            (nc, na),
            Some((material, alpha, 293.15)),
        )
        .unwrap();
        let heat = body.uniform(293.15 + dt).unwrap();
        let worst = largest_error(&heat.expansion, exact);
        eprintln!(
            "block sector {nc} x {na}: largest error {worst:.2e} m of alpha dT r = {exact:.4e} m"
        );
        errors.push(worst / exact);
    }
    assert!(errors[2] < 5e-3, "{errors:?}");
    assert!(errors[0] > errors[1] && errors[1] > errors[2], "{errors:?}");
}

#[test]
fn heat_runs_with_mass_conserving_cavitation_and_at_standstill() {
    // JFO's partial films carry their shear flow's heat; at standstill the solids are updated
    // every second and the film settles to conduction between them.
    let mut p = heated(Form::Averaged);
    p.mass_conserving = true;
    let mut m = PistonGapModel::new(p).unwrap();
    m.initialize(&Inputs::reference_pump(0.0)).unwrap();
    revolution(&mut m, 0);
    let o = *m.outputs();
    assert!(o.as_array().iter().all(|v| v.is_finite()), "{o:?}");
    assert!(o.t_leak > 300.0 && m.state().thermal.updates >= 1);

    // No speed, no swash angle: the piston settles and the standstill step grows with heat on
    // as without it.
    let standstill = Inputs {
        shaft_speed: 0.0,
        p_dc: 200e5,
        swash_angle: 0.0,
        ..Inputs::reference_pump(0.0)
    };
    let mut m = PistonGapModel::new(heated(Form::Resolved)).unwrap();
    m.initialize(&standstill).unwrap();
    let steps = m.do_step(3.0, &standstill).unwrap().internal_steps;
    let o = *m.outputs();
    eprintln!(
        "standstill: {steps} internal steps, {} updates, T_film {:.2} … {:.2} K, T_leak {:.2} K",
        m.state().thermal.updates,
        o.t_film_mean,
        o.t_film_max,
        o.t_leak
    );
    assert!(
        m.state().thermal.updates >= 2 && steps < 100,
        "{steps} internal steps"
    );
    assert!(o.as_array().iter().all(|v| v.is_finite()));
    // Without speed only the pressure flow dissipates: the film stays near its oils.
    assert!(o.t_film_max < 340.0, "{o:?}");
}
