//! The gap solver against the closed forms of `validation.md`.
//!
//! Each test builds a film, solves the Reynolds equation with the library's own solver and
//! integrates the result with the library's own gap outputs, then compares with an exact or
//! classical thin-film result that nobody here wrote. Tolerances are what a converged grid
//! meets; `grid_convergence_*` shows the error shrinking at the expected order.

use pistongap::Vec4;
use pistongap::film::Film;
use pistongap::film::forces::{self, GapResult};
use pistongap::film::reynolds::{CellProperties, FlowConditions, PressureSolver, ReynoldsSolver};
use pistongap::grid::GapGrid;
use std::f64::consts::PI;

/// Prints a measured figure and, with `PISTONGAP_DOCS` set, writes it into the test's block of
/// `docs/validation.md` (between `<!-- validation:NAME -->` and `<!-- /validation:NAME -->`),
/// so that the document's figures are what the tests measure.
macro_rules! record {
    ($test:expr, $($fmt:tt)*) => {
        docs::record($test, format!($($fmt)*))
    };
}

mod docs {
    use std::collections::BTreeMap;
    use std::sync::Mutex;

    static LINES: Mutex<BTreeMap<&'static str, Vec<String>>> = Mutex::new(BTreeMap::new());

    pub fn record(test: &'static str, line: String) {
        eprintln!("{line}");
        if std::env::var_os("PISTONGAP_DOCS").is_none() {
            return;
        }
        let mut all = LINES.lock().unwrap_or_else(|e| e.into_inner());
        all.entry(test).or_default().push(line);
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/validation.md");
        let doc = std::fs::read_to_string(path).expect("docs/validation.md");
        let (begin, end) = (
            format!("<!-- validation:{test} -->"),
            format!("<!-- /validation:{test} -->"),
        );
        let block: String = all[test].iter().map(|l| format!("    {l}\n")).collect();
        let updated = match (doc.find(&begin), doc.find(&end)) {
            (Some(a), Some(b)) => format!("{}{begin}\n{block}{}", &doc[..a], &doc[b..]),
            _ => format!("{doc}\n`{test}`:\n\n{begin}\n{block}{end}\n"),
        };
        std::fs::write(path, updated).expect("docs/validation.md written");
    }
}

struct Case {
    n_circ: usize,
    n_axial: usize,
    radius: f64,
    length: f64,
    clearance: f64,
    /// Eccentricity ratio along x at both ends.
    eps: f64,
    mu: f64,
    u: f64,
    v: f64,
    p_dc: f64,
    p_case: f64,
    p_cav: Option<f64>,
    /// Radial squeeze velocity along x, uniform along the axis, m/s.
    e_dot_x: f64,
}

impl Default for Case {
    fn default() -> Self {
        Self {
            n_circ: 64,
            n_axial: 32,
            radius: 10e-3,
            length: 30e-3,
            clearance: 10e-6,
            eps: 0.0,
            mu: 0.02,
            u: 0.0,
            v: 0.0,
            p_dc: 0.0,
            p_case: 0.0,
            p_cav: None,
            e_dot_x: 0.0,
        }
    }
}

fn solve(c: &Case) -> GapResult {
    let grid = GapGrid::new(c.n_circ, c.n_axial, c.radius, c.length);
    let e = c.eps * c.clearance;
    let film = Film::rigid(&grid, c.clearance, &Vec4::new(e, 0.0, e, 0.0));
    let props = CellProperties::uniform(&grid, c.mu, 870.0);
    let cond = FlowConditions {
        u: c.u,
        v: c.v,
        p_dc: c.p_dc,
        p_case: c.p_case,
        h_min: 1e-9,
        collapse_band: 0.0,
        p_cav: c.p_cav,
    };
    let mut solver = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
    solver.prepare(&grid, &film, &props, &cond);
    let mut p = vec![0.0; grid.len()];
    let e_dot = Vec4::new(c.e_dot_x, 0.0, c.e_dot_x, 0.0);
    solver.solve(&e_dot, &mut p).unwrap();
    assert!(
        solver.relative_residual(&e_dot, &p) < 1e-10,
        "residual {}",
        solver.relative_residual(&e_dot, &p)
    );
    forces::evaluate(&grid, &film, &props, &cond, c.u / c.radius, &solver, &p)
}

/// Total radial fluid force (x, y) from the 4-vector.
fn force(r: &GapResult) -> (f64, f64) {
    (
        r.fluid_force[0] + r.fluid_force[2],
        r.fluid_force[1] + r.fluid_force[3],
    )
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn eccentric_annulus_leakage_follows_one_plus_one_and_a_half_eps_squared() {
    // validation.md: d = 20 mm, L = 30 mm, c = 10 µm, mu = 0.02, dp = 300 bar.
    for (eps, q_lpm) in [(0.0, 0.01571), (0.5, 0.0216), (0.9, 0.0)] {
        let r = solve(&Case {
            eps,
            p_dc: 300e5,
            ..Default::default()
        });
        let exact = PI * 20e-3 * 1e-15 * 300e5 / (12.0 * 0.02 * 30e-3) * (1.0 + 1.5 * eps * eps);
        record!(
            "eccentric_annulus_leakage_follows_one_plus_one_and_a_half_eps_squared",
            "annulus leakage eps {eps}: rel. error {:.2e}",
            rel(r.q_case, exact)
        );
        assert!(
            rel(r.q_case, exact) < 1e-4,
            "eps {eps}: {} vs {exact}",
            r.q_case
        );
        assert!(
            rel(r.q_dc, exact) < 1e-10,
            "storage-free: inflow equals outflow"
        );
        if q_lpm > 0.0 {
            assert!(
                (r.q_case * 6e4 - q_lpm).abs() < 1e-4,
                "{} l/min",
                r.q_case * 6e4
            );
        }
    }
}

#[test]
fn sliding_piston_adds_couette_flow_and_friction() {
    let (v, dp) = (1.5, 300e5);
    for eps in [0.0, 0.6] {
        let r = solve(&Case {
            eps,
            v,
            p_dc: dp,
            ..Default::default()
        });
        let poiseuille = PI * 20e-3 * 1e-15 * dp / (12.0 * 0.02 * 30e-3) * (1.0 + 1.5 * eps * eps);
        let couette = PI * 20e-3 * 10e-6 * v / 2.0;
        assert!(rel(r.q_case, poiseuille + couette) < 1e-4, "eps {eps}");
    }
    // Concentric: Couette drag plus the pressure-flow wall shear (validation.md).
    let r = solve(&Case {
        v,
        p_dc: dp,
        ..Default::default()
    });
    let exact = -0.02 * v * PI * 20e-3 * 30e-3 / 10e-6 + PI * 20e-3 * 10e-6 * dp / 2.0;
    record!(
        "sliding_piston_adds_couette_flow_and_friction",
        "sliding piston friction: rel. error {:.2e}",
        rel(r.friction_force, exact)
    );
    assert!(
        rel(r.friction_force, exact) < 1e-9,
        "{} vs {exact}",
        r.friction_force
    );
}

#[test]
fn petroff_torque_of_a_concentric_spinning_piston() {
    // validation.md: mu = 0.02, N = 25 rev/s, R = 25 mm, L = 50 mm, c = 25 µm: 0.61685 N·m.
    let omega = 25.0 * 2.0 * PI;
    let r = solve(&Case {
        radius: 25e-3,
        length: 50e-3,
        clearance: 25e-6,
        u: omega * 25e-3,
        ..Default::default()
    });
    record!(
        "petroff_torque_of_a_concentric_spinning_piston",
        "Petroff torque: {:.6} N·m (0.61685)",
        -r.friction_torque
    );
    assert!(
        (r.friction_torque + 0.61685).abs() < 1e-5,
        "{}",
        r.friction_torque
    );
    assert!((r.p_loss_mech - 0.61685 * omega).abs() < 1e-3 * 0.61685 * omega);
}

/// Short bearing (Ocvirk), Swift–Stieber floor at ambient: load in units `mu U L³ / c²`.
fn short_bearing(eps: f64, n_circ: usize, n_axial: usize, l_over_d: f64) -> (f64, f64) {
    let (radius, c, u) = (10e-3, 10e-6, 5.0);
    let length = l_over_d * 2.0 * radius;
    let r = solve(&Case {
        n_circ,
        n_axial,
        radius,
        length,
        clearance: c,
        eps,
        u,
        p_cav: Some(0.0),
        ..Default::default()
    });
    let (fx, fy) = force(&r);
    let unit = 0.02 * u * length.powi(3) / (c * c);
    // The film is thinnest at +x; the fluid pushes back (-x) and sideways (+y, ahead).
    assert!(fx < 0.0 && fy > 0.0, "fx {fx}, fy {fy}");
    (
        (fx * fx + fy * fy).sqrt() / unit,
        fy.atan2(-fx).to_degrees(),
    )
}

#[test]
fn short_bearing_load_and_attitude_angle() {
    for (eps, w_exact, phi_exact) in [
        (0.2, 0.172547, 75.431),
        (0.5, 0.750381, 53.680),
        (0.8, 5.731328, 30.500),
    ] {
        let (w, phi) = short_bearing(eps, 256, 32, 1.0 / 16.0);
        record!(
            "short_bearing_load_and_attitude_angle",
            "short bearing eps {eps}, L/D 1/16: W {w:.5} ({w_exact}), phi {phi:.2}° ({phi_exact}°)"
        );
        // The short-bearing theory is the L/D -> 0 limit: at L/D = 1/16 it is met within 1.5 %
        // (the rest is the finite length: at eps 0.8 the load is 4.7 % low at L/D = 1/8).
        assert!(rel(w, w_exact) < 0.015, "eps {eps}: W {w} vs {w_exact}");
        assert!(
            (phi - phi_exact).abs() < 0.5,
            "eps {eps}: phi {phi} vs {phi_exact}"
        );
    }
    // ... and the error shrinks as L/D does.
    let err = |ld: f64| rel(short_bearing(0.8, 256, 32, ld).0, 5.731328);
    let (e4, e8, e16, e32) = (err(0.25), err(0.125), err(1.0 / 16.0), err(1.0 / 32.0));
    record!(
        "short_bearing_load_and_attitude_angle",
        "short bearing eps 0.8: error {e4:.4} {e8:.4} {e16:.4} {e32:.4} at L/D 1/4 .. 1/32"
    );
    assert!(e32 < e16 && e16 < e8 && e8 < e4 && e4 < 0.2 && e32 < 0.005);
}

#[test]
fn long_bearing_approaches_full_sommerfeld() {
    // L/D = 20, floor off: W in units mu U R² L / c², attitude 90°.
    for (eps, w_exact) in [(0.2, 3.77221), (0.5, 9.67360), (0.8, 19.03996)] {
        let (radius, c, u, length) = (10e-3, 10e-6, 5.0, 0.4);
        let r = solve(&Case {
            n_circ: 128,
            n_axial: 200,
            radius,
            length,
            clearance: c,
            eps,
            u,
            ..Default::default()
        });
        let (fx, fy) = force(&r);
        let unit = 0.02 * u * radius * radius * length / (c * c);
        // End effects of a finite bearing lower the load by about D/L.
        record!(
            "long_bearing_approaches_full_sommerfeld",
            "long bearing eps {eps}, L/D 20: W {:.4} ({w_exact}), attitude {:.3}°",
            fy / unit,
            fy.atan2(-fx).to_degrees()
        );
        assert!(
            rel(fy / unit, w_exact) < 0.06,
            "eps {eps}: {} vs {w_exact}",
            fy / unit
        );
        assert!(fy / unit < w_exact);
        assert!(
            fx.abs() < 1e-3 * fy,
            "full Sommerfeld has no force along the line of centres"
        );
    }
    // The shortfall is the end effect: it halves when L/D doubles (about 1 D/L).
    let shortfall = |ld: f64| {
        let (radius, c, u) = (10e-3, 10e-6, 5.0);
        let length = ld * 2.0 * radius;
        let n_axial = (10.0 * ld) as usize;
        let r = solve(&Case {
            n_circ: 128,
            n_axial,
            radius,
            length,
            clearance: c,
            eps: 0.5,
            u,
            ..Default::default()
        });
        1.0 - force(&r).1 / (0.02 * u * radius * radius * length / (c * c)) / 9.67360
    };
    let (s10, s20, s40) = (shortfall(10.0), shortfall(20.0), shortfall(40.0));
    record!(
        "long_bearing_approaches_full_sommerfeld",
        "long bearing eps 0.5: shortfall {s10:.4} {s20:.4} {s40:.4} at L/D 10, 20, 40"
    );
    assert!(
        (1.8..2.2).contains(&(s10 / s20)) && (1.8..2.2).contains(&(s20 / s40)),
        "{s10} {s20} {s40}"
    );
}

#[test]
fn radial_squeeze_film_long_and_short() {
    let (radius, c, e_dot) = (10e-3, 10e-6, 1e-4);
    for eps in [0.0, 0.3, 0.6] {
        // Long: L/D = 20.
        let length = 0.4;
        let r = solve(&Case {
            n_circ: 128,
            n_axial: 200,
            radius,
            length,
            clearance: c,
            eps,
            e_dot_x: e_dot,
            ..Default::default()
        });
        let exact = 12.0 * PI * 0.02 * radius.powi(3) * length * e_dot
            / (c.powi(3) * (1.0 - eps * eps).powf(1.5));
        let (fx, fy) = force(&r);
        record!(
            "radial_squeeze_film_long_and_short",
            "squeeze long eps {eps}, L/D 20: rel. error {:.4}",
            rel(-fx, exact)
        );
        assert!(
            fx < 0.0 && fy.abs() < 1e-9 * fx.abs(),
            "squeeze resists the motion"
        );
        assert!(
            rel(-fx, exact) < 0.06 && -fx < exact,
            "long eps {eps}: {} vs {exact}",
            -fx
        );
        // Short: L/D = 1/8.
        let length = 2.5e-3;
        let r = solve(&Case {
            n_circ: 128,
            n_axial: 32,
            radius,
            length,
            clearance: c,
            eps,
            e_dot_x: e_dot,
            ..Default::default()
        });
        let exact = PI * 0.02 * radius * length.powi(3) * e_dot * (1.0 + 2.0 * eps * eps)
            / (c.powi(3) * (1.0 - eps * eps).powf(2.5));
        record!(
            "radial_squeeze_film_long_and_short",
            "squeeze short eps {eps}, L/D 1/8: rel. error {:.4}",
            rel(-force(&r).0, exact)
        );
        assert!(
            rel(-force(&r).0, exact) < 0.03,
            "short eps {eps}: {} vs {exact}",
            -force(&r).0
        );
    }
}

/// Load of a full-film finite bearing (floor off) on an `n`-times refined grid.
fn finite_bearing_load(n: usize) -> f64 {
    let r = solve(&Case {
        n_circ: 32 * n,
        n_axial: 16 * n,
        radius: 10e-3,
        length: 20e-3,
        eps: 0.6,
        u: 5.0,
        ..Default::default()
    });
    let (fx, fy) = force(&r);
    (fx * fx + fy * fy).sqrt()
}

#[test]
fn grid_convergence_is_second_order() {
    // Richardson on three grids refined by 2 in both directions: smooth full film, L/D = 1.
    let (w1, w2, w4) = (
        finite_bearing_load(1),
        finite_bearing_load(2),
        finite_bearing_load(4),
    );
    let order = ((w1 - w2) / (w2 - w4)).log2();
    record!(
        "grid_convergence_is_second_order",
        "full film eps 0.6, L/D 1: W = {w1:.6} {w2:.6} {w4:.6} N, observed order {order:.3}"
    );
    assert!((1.8..2.2).contains(&order), "observed order {order}");
    // With the cavitation floor the free boundary is resolved to a cell: order >= 1.
    let w = |n: usize| short_bearing(0.6, 32 * n, 8 * n, 0.25).0;
    let (c1, c2, c4) = (w(1), w(2), w(4));
    let order = ((c1 - c2) / (c2 - c4)).abs().log2();
    record!(
        "grid_convergence_is_second_order",
        "cavitating eps 0.6, L/D 1/4: W = {c1:.6} {c2:.6} {c4:.6}, observed order {order:.3}"
    );
    assert!(order > 1.0, "observed order {order}");
}

/// A spinning piston (surface speed `u`), no stroke, both ends at 1 bar, cavitation at
/// 0.2 bar absolute: oil comes in only through the ends.
fn spinning_in_a_starved_bore(u: f64) -> FlowConditions {
    FlowConditions {
        u,
        v: 0.0,
        p_dc: 1e5,
        p_case: 1e5,
        h_min: 1e-9,
        collapse_band: 0.0,
        p_cav: Some(0.2e5),
    }
}

/// Spinning eccentric piston (eps 0.6, L/D 1, ends at 1 bar, cavitation at 0.2 bar absolute):
/// the film ruptures on the diverging side and reforms on the converging one.
#[test]
fn mass_conserving_cavitation_closes_the_mass_balance() {
    use pistongap::film::mass_conserving;
    let (radius, length, c, u, rho) = (10e-3, 20e-3, 10e-6, 5.0, 870.0);
    let grid = GapGrid::new(128, 32, radius, length);
    let e = 0.6 * c;
    let film = Film::rigid(&grid, c, &Vec4::new(e, 0.0, e, 0.0));
    let props = CellProperties::uniform(&grid, 0.02, rho);
    let cond = spinning_in_a_starved_bore(u);
    let jfo = mass_conserving::solve_steady(&grid, &film, &props, &cond).unwrap();
    // Reference flow: the circumferential Couette flow through an axial section.
    let couette = rho * u * c * length / 2.0;
    let imbalance = (jfo.mass_in_dc - jfo.mass_out_case).abs() / couette;
    // The floor model on the same film: its cavitated cells drop their equations.
    let mut floor = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
    floor.prepare(&grid, &film, &props, &cond);
    let mut p = vec![0.0; grid.len()];
    floor.solve(&Vec4::zeros(), &mut p).unwrap();
    let (dc, case) = floor.end_mass_flows(&p);
    let floor_imbalance = (dc.iter().sum::<f64>() - case.iter().sum::<f64>()).abs() / couette;
    // Where the mid-plane film is cavitated (angles from the thinnest film, in the spin direction).
    let mid = grid.n_axial / 2;
    let cav: Vec<f64> = (0..grid.n_circ)
        .filter(|&i| jfo.void[grid.index(i, mid)] > 0.0)
        .map(|i| grid.theta(i).to_degrees())
        .collect();
    let load = |q: &[f64]| {
        let f = pistongap::film::forces::reduce_pressure(
            &grid,
            &q.iter().map(|x| x - 1e5).collect::<Vec<_>>(),
        );
        ((f[0] + f[2]).powi(2) + (f[1] + f[3]).powi(2)).sqrt()
    };
    let (w_jfo, w_floor) = (load(&jfo.p), load(&p));
    record!(
        "mass_conserving_cavitation_closes_the_mass_balance",
        "JFO: {} active-set iterations, mass imbalance {imbalance:.1e} of the Couette flow (floor model: {floor_imbalance:.2e}); \
         mid-plane film cavitated from {:.1}° to {:.1}° (rupture after the thinnest film at 0°, reformation before it); \
         load {w_jfo:.2} N vs {w_floor:.2} N with the floor ({:+.2} %)",
        jfo.iterations,
        cav.first().unwrap(),
        cav.last().unwrap(),
        100.0 * (w_jfo / w_floor - 1.0)
    );
    assert!(imbalance < 1e-3, "imbalance {imbalance}");
    assert!(!cav.is_empty() && jfo.void.iter().all(|&r| (0.0..1.0).contains(&r)));
    // The film is full where the floor model has positive pressure.
    assert!(cav.iter().all(|&t| t > 0.0 && t < 360.0));
    // Oil comes in only through the ends: at 1 bar the mass-conserving film is starved (it
    // reforms late, at about 311°) and carries far less than the floor model, which assumes the
    // film reforms where the gap converges. The better the supply, the closer the two.
    let ratio = |p_end: f64| {
        let cond = FlowConditions {
            p_dc: p_end,
            p_case: p_end,
            ..cond
        };
        let jfo = mass_conserving::solve_steady(&grid, &film, &props, &cond).unwrap();
        let mut floor = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
        floor.prepare(&grid, &film, &props, &cond);
        let mut p = vec![0.0; grid.len()];
        floor.solve(&Vec4::zeros(), &mut p).unwrap();
        let load = |q: &[f64]| {
            let f = pistongap::film::forces::reduce_pressure(
                &grid,
                &q.iter().map(|x| x - p_end).collect::<Vec<_>>(),
            );
            ((f[0] + f[2]).powi(2) + (f[1] + f[3]).powi(2)).sqrt()
        };
        load(&jfo.p) / load(&p)
    };
    let (r1, r5, r20) = (w_jfo / w_floor, ratio(5e5), ratio(20e5));
    record!(
        "mass_conserving_cavitation_closes_the_mass_balance",
        "JFO / floor load at end pressures 1, 5, 20 bar: {r1:.3}, {r5:.3}, {r20:.3}"
    );
    assert!(
        r1 < r5 && r5 < r20 && (r20 - 1.0).abs() < 0.05,
        "{r1} {r5} {r20}"
    );
}

/// Mass-conserving cavitation in time: a spinning piston (eps 0.4 ± 0.3) whose axis oscillates
/// radially at 50 Hz, so the film ruptures and reforms while it is squeezed. Per step (backward
/// Euler) the content `sum rho h (1 - r) dA` must change by exactly what flows in through the
/// ends: the discrete mass balance closes to round-off. The floor model on the same motion
/// creates and destroys oil.
#[test]
fn transient_mass_conserving_cavitation_closes_the_mass_balance_every_step() {
    use pistongap::film::reynolds::{ReynoldsTerms, Transient};
    let (radius, length, c, u, rho) = (10e-3, 20e-3, 10e-6, 5.0, 870.0);
    let grid = GapGrid::new(64, 16, radius, length);
    let props = CellProperties::uniform(&grid, 0.02, rho);
    let cond = spinning_in_a_starved_bore(u);
    let terms = ReynoldsTerms::default();
    let (omega, steps_per_period) = (2.0 * std::f64::consts::PI * 50.0, 60);
    let dt = 0.02 / steps_per_period as f64;
    let ecc = |n: usize| c * (0.4 + 0.3 * (omega * n as f64 * dt).sin());
    let axis = |e: f64| Vec4::new(e, 0.0, e, 0.0);
    let area = grid.cell_area();
    let content = |film: &Film, void: &[f64]| -> f64 {
        (0..grid.len())
            .map(|k| rho * film.h.values[k] * (1.0 - void[k]) * area)
            .sum()
    };
    let couette = rho * u * c * length / 2.0;
    let mut jfo = ReynoldsSolver::mass_conserving(&grid).unwrap();
    let mut floor = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
    let film = Film::rigid(&grid, c, &axis(ecc(0)));
    let (mut p, mut p_floor) = (vec![1e5; grid.len()], vec![1e5; grid.len()]);
    jfo.prepare(&grid, &film, &props, &cond);
    jfo.solve(&Vec4::zeros(), &mut p).unwrap();
    let mut void = jfo.void_fraction().unwrap().to_vec();
    let mut mass = content(&film, &void);
    let floor_mass = content(&film, &vec![0.0; grid.len()]);
    let (mut worst, mut worst_floor, mut ruptured, mut reformed) = (0.0_f64, 0.0_f64, 0, 0);
    let (mut load_jfo, mut load_floor) = (0.0, 0.0);
    let mut floor_content = floor_mass;
    for n in 1..=2 * steps_per_period {
        let film = Film::rigid(&grid, c, &axis(ecc(n)));
        let e_dot = axis((ecc(n) - ecc(n - 1)) / dt);
        let (p_prev, void_prev) = (p.clone(), void.clone());
        let transient = Transient {
            dt,
            p_prev: &p_prev,
            p_older: None,
            void_prev: &void_prev,
        };
        jfo.prepare_with(&grid, &film, &props, &cond, &terms, Some(transient));
        jfo.solve(&e_dot, &mut p).unwrap();
        void.copy_from_slice(jfo.void_fraction().unwrap());
        let (dc, case) = jfo.end_mass_flows(&p);
        let inflow = dc.iter().sum::<f64>() - case.iter().sum::<f64>();
        let new_mass = content(&film, &void);
        worst = worst.max(((new_mass - mass) / dt - inflow).abs() / couette);
        mass = new_mass;
        for k in 0..grid.len() {
            ruptured += usize::from(void_prev[k] == 0.0 && void[k] > 0.0);
            reformed += usize::from(void_prev[k] > 0.0 && void[k] == 0.0);
        }
        assert!(void.iter().all(|&r| (0.0..1.0).contains(&r)) && jfo.dry_cells() == 0);
        assert!(p.iter().all(|&x| x >= 0.2e5 - 1e-6));
        // The floor model, same motion: the film is full everywhere, the cavitated cells'
        // equations are dropped, so their mass is not conserved.
        let transient = Transient {
            dt,
            p_prev: &p_prev,
            p_older: None,
            void_prev: &[],
        };
        floor.prepare_with(&grid, &film, &props, &cond, &terms, Some(transient));
        floor.solve(&e_dot, &mut p_floor).unwrap();
        let (dc, case) = floor.end_mass_flows(&p_floor);
        let inflow = dc.iter().sum::<f64>() - case.iter().sum::<f64>();
        let new_floor = content(&film, &vec![0.0; grid.len()]);
        worst_floor = worst_floor.max(((new_floor - floor_content) / dt - inflow).abs() / couette);
        floor_content = new_floor;
        let load = |q: &[f64]| {
            let f = pistongap::film::forces::reduce_pressure(
                &grid,
                &q.iter().map(|x| x - 1e5).collect::<Vec<_>>(),
            );
            ((f[0] + f[2]).powi(2) + (f[1] + f[3]).powi(2)).sqrt()
        };
        if n > steps_per_period {
            load_jfo += load(&p) / steps_per_period as f64;
            load_floor += load(&p_floor) / steps_per_period as f64;
        }
    }
    record!(
        "transient_mass_conserving_cavitation_closes_the_mass_balance_every_step",
        "transient JFO: worst step mass imbalance {worst:.1e} of the Couette flow (floor model \
         {worst_floor:.2}); {ruptured} cell ruptures, {reformed} reformations over two periods; \
         mean load of the second period {load_jfo:.2} N vs {load_floor:.2} N with the floor"
    );
    assert!(worst < 1e-9, "mass imbalance {worst}");
    assert!(
        worst_floor > 1e-2,
        "the floor model should not conserve mass: {worst_floor}"
    );
    assert!(ruptured > 0 && reformed > 0);
}

#[test]
fn mass_conserving_and_floor_models_agree_in_a_full_film() {
    use pistongap::film::mass_conserving;
    let grid = GapGrid::new(64, 16, 10e-3, 20e-3);
    let film = Film::rigid(&grid, 10e-6, &Vec4::new(2e-6, 0.0, 1e-6, 1e-6));
    let props = CellProperties::uniform(&grid, 0.02, 870.0);
    let cond = FlowConditions {
        u: 2.0,
        v: -1.0,
        p_dc: 100e5,
        p_case: 50e5,
        h_min: 1e-9,
        collapse_band: 0.0,
        p_cav: Some(0.2e5),
    };
    let jfo = mass_conserving::solve_steady(&grid, &film, &props, &cond).unwrap();
    let mut floor = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
    floor.prepare(&grid, &film, &props, &cond);
    let mut p = vec![0.0; grid.len()];
    floor.solve(&Vec4::zeros(), &mut p).unwrap();
    assert!(jfo.void.iter().all(|&r| r == 0.0));
    for (a, b) in jfo.p.iter().zip(&p) {
        assert!((a - b).abs() < 1e-9 * 100e5, "{a} vs {b}");
    }
}

/// Compressibility: a uniform film between two plates filled at `p0`, both ends dropped to 0
/// at t = 0. With `h drho/dt = h (rho / K) dp/dt` the pressure obeys the diffusion equation
/// `dp/dt = D d²p/dy²`, `D = K h² / (12 mu)`, whose mid-plane solution is the Fourier series
/// `p / p0 = sum over odd n of 4/(n pi) sin(n pi / 2) exp(-D n² pi² t / L²)`.
#[test]
fn compressible_film_relaxes_like_the_diffusion_equation() {
    use pistongap::film::reynolds::{ReynoldsTerms, Transient};
    let (length, h, mu, rho, k) = (30e-3, 20e-6, 0.0185, 870.0, 1.6e9);
    let grid = GapGrid::new(8, 120, 10e-3, length);
    let film = Film::rigid(&grid, h, &Vec4::zeros());
    let props = CellProperties::uniform_compressible(&grid, mu, rho, k);
    let cond = FlowConditions {
        u: 0.0,
        v: 0.0,
        p_dc: 0.0,
        p_case: 0.0,
        h_min: 1e-9,
        collapse_band: 0.0,
        p_cav: None,
    };
    let d = k * h * h / (12.0 * mu);
    let tau = length * length / (d * PI * PI);
    let p0 = 100e5;
    let mut p = vec![p0; grid.len()];
    let mut solver = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
    let steps = 400;
    let dt = 0.5 * tau / steps as f64;
    let mid = |p: &[f64]| 0.5 * (p[grid.index(0, 59)] + p[grid.index(0, 60)]);
    let exact = |t: f64| -> f64 {
        (0..200)
            .map(|m| {
                let n = (2 * m + 1) as f64;
                4.0 / (n * PI) * (n * PI / 2.0).sin() * (-n * n * t / tau).exp()
            })
            .sum()
    };
    let mut errors = Vec::new();
    for step in 1..=steps {
        let prev = p.clone();
        let transient = Transient {
            dt,
            p_prev: &prev,
            p_older: None,
            void_prev: &[],
        };
        solver.prepare_with(
            &grid,
            &film,
            &props,
            &cond,
            &ReynoldsTerms::default(),
            Some(transient),
        );
        solver.solve(&Vec4::zeros(), &mut p).unwrap();
        if step % 100 == 0 {
            let t = step as f64 * dt;
            errors.push((mid(&p) / p0 - exact(t)).abs() / exact(t));
        }
    }
    record!(
        "compressible_film_relaxes_like_the_diffusion_equation",
        "compressible relaxation, mid-plane error at t/tau = 0.125 .. 0.5: {errors:?}"
    );
    assert!(errors.iter().all(|e| *e < 5e-3), "{errors:?}");
    // Switched off (the incompressible variant), the pressure drops at once.
    let prev = vec![p0; grid.len()];
    let terms = ReynoldsTerms {
        compressibility: false,
        ..ReynoldsTerms::default()
    };
    solver.prepare_with(
        &grid,
        &film,
        &props,
        &cond,
        &terms,
        Some(Transient {
            dt,
            p_prev: &prev,
            p_older: None,
            void_prev: &[],
        }),
    );
    solver.solve(&Vec4::zeros(), &mut p).unwrap();
    assert!(mid(&p).abs() < 1e-6 * p0);
}

/// A film with a three-lobe feature fixed to the piston (`Film::moving`), on a 96 × 24 grid,
/// and the flow conditions for a surface speed `u` (no stroke, 50 / 1 bar, no cavitation).
fn sliding_lobes() -> (
    GapGrid,
    Film,
    CellProperties,
    impl Fn(f64) -> FlowConditions,
) {
    let grid = GapGrid::new(96, 24, 10e-3, 20e-3);
    let (c, a) = (20e-6, 8e-6);
    let lobes = move |theta: f64, y: f64| a * (3.0 * theta).cos() * (1.0 + 0.3 * y / 20e-3);
    let mut film = Film::from_fn(&grid, |t, y| c + lobes(t, y));
    film.moving = Some(Box::new(Film::from_fn(&grid, lobes)));
    let props = CellProperties::uniform(&grid, 0.02, 870.0);
    let cond = |u: f64| FlowConditions {
        u,
        v: 0.0,
        p_dc: 50e5,
        p_case: 1e5,
        h_min: 1e-9,
        collapse_band: 0.0,
        p_cav: None,
    };
    (grid, film, props, cond)
}

/// Translational squeeze: a film shape fixed to the spinning piston (a three-lobe feature)
/// changes at every grid point as it slides past. In the piston's frame the same film is
/// steady with the bore sliding the other way, so the bore-frame solution with the
/// translational term must equal the steady solution with the surface velocity reversed.
#[test]
fn translational_squeeze_equals_the_steady_problem_in_the_piston_frame() {
    use pistongap::film::reynolds::ReynoldsTerms;
    let (grid, film, props, cond) = sliding_lobes();
    let solve = |film: &Film, u: f64, terms: &ReynoldsTerms| {
        let mut s = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
        s.prepare_with(&grid, film, &props, &cond(u), terms, None);
        let mut p = vec![0.0; grid.len()];
        s.solve(&Vec4::zeros(), &mut p).unwrap();
        p
    };
    let u = 3.0;
    let bore_frame = solve(&film, u, &ReynoldsTerms::default());
    let mut fixed = film.clone();
    fixed.moving = None;
    let piston_frame = solve(&fixed, -u, &ReynoldsTerms::default());
    let without = solve(
        &film,
        u,
        &ReynoldsTerms {
            translational_squeeze: false,
            ..ReynoldsTerms::default()
        },
    );
    let diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let scale = piston_frame.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
    record!(
        "translational_squeeze_equals_the_steady_problem_in_the_piston_frame",
        "translational squeeze: bore vs piston frame {:.2e}, without the term {:.2e} (of {scale:.3e} Pa)",
        diff(&bore_frame, &piston_frame),
        diff(&without, &piston_frame)
    );
    assert!(diff(&bore_frame, &piston_frame) < 1e-9 * scale);
    assert!(
        diff(&without, &piston_frame) > 1e-2 * scale,
        "the term matters here"
    );
}

/// The collapsed-cell form (thesis 3.3) switches the wedge and squeeze terms off below
/// `h_min`: with the sharp switch the load of a spinning eccentric piston jumps as its
/// thinnest cells cross `h_min`; with the transition band (`collapse_band`, the default 3) it is
/// continuous there, so that the pressure–deformation loop has a continuous map.
#[test]
fn the_collapse_band_makes_the_load_continuous_at_h_min() {
    let (n_circ, n_axial, radius, length, c) = (48, 8, 9.7e-3, 30e-3, 2e-6);
    let h_min = 1e-7;
    let grid = GapGrid::new(n_circ, n_axial, radius, length);
    let props = CellProperties::uniform(&grid, 0.02, 870.0);
    // The eccentricity that puts the thinnest cell centres at `h`.
    let eps_at = |h: f64| (c - h) / (c * (PI / n_circ as f64).cos());
    let load = |h_thin: f64, band: f64| {
        let e = eps_at(h_thin) * c;
        let film = Film::rigid(&grid, c, &Vec4::new(e, 0.0, e, 0.0));
        let cond = FlowConditions {
            u: 10.0,
            v: 0.0,
            p_dc: 1e5,
            p_case: 1e5,
            h_min,
            collapse_band: band,
            p_cav: Some(0.2e5),
        };
        let mut solver = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
        solver.prepare(&grid, &film, &props, &cond);
        let mut p = vec![1e5; grid.len()];
        solver.solve(&Vec4::zeros(), &mut p).unwrap();
        let (fx, fy) = force(&forces::evaluate(
            &grid,
            &film,
            &props,
            &cond,
            10.0 / radius,
            &solver,
            &p,
        ));
        fx.hypot(fy)
    };
    let jump = |band: f64| {
        let (below, above) = (
            load(h_min * (1.0 - 1e-6), band),
            load(h_min * (1.0 + 1e-6), band),
        );
        (above - below).abs() / above
    };
    let (sharp, banded) = (jump(0.0), jump(3.0));
    record!(
        "the_collapse_band_makes_the_load_continuous_at_h_min",
        "load jump across h_min: sharp switch {sharp:.2e}, band of 3 h_min {banded:.2e}"
    );
    assert!(banded < 1e-4, "{banded}");
    assert!(sharp > 100.0 * banded, "{sharp} vs {banded}");
}

/// Shang's form (thesis 6.1–6.2) takes the change of the film fixed to the piston over the
/// step by differences instead of `-U · grad h_K`: for the sliding three-lobe film of the test
/// above it approaches the steady piston-frame solution as the step shrinks, at first order (a
/// backward difference in time; the feature's value a step back is the current field a
/// distance `U dt` upstream, by Catmull–Rom interpolation).
#[test]
fn shang_form_converges_to_the_gradient_form_with_the_step() {
    use pistongap::film::reynolds::{ReynoldsTerms, Transient};
    let (grid, film, props, cond) = sliding_lobes();
    let u = 3.0;
    let zeros = vec![0.0; grid.len()];
    let solve = |film: &Film, u: f64, terms: &ReynoldsTerms, dt: f64| {
        let mut s = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
        let transient = Transient {
            dt,
            p_prev: &zeros,
            p_older: None,
            void_prev: &[],
        };
        s.prepare_with(&grid, film, &props, &cond(u), terms, Some(transient));
        let mut p = vec![0.0; grid.len()];
        s.solve(&Vec4::zeros(), &mut p).unwrap();
        p
    };
    let steady = ReynoldsTerms {
        compressibility: false,
        ..ReynoldsTerms::default()
    };
    let shang = ReynoldsTerms {
        shang_form: true,
        ..steady
    };
    let mut fixed = film.clone();
    fixed.moving = None;
    let piston_frame = solve(&fixed, -u, &steady, 1e-5);
    let scale = piston_frame.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
    let error = |p: &[f64]| {
        p.iter()
            .zip(&piston_frame)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
            / scale
    };
    // A lobe passes in 2 pi r / 3 / u = 7 ms: steps of a tenth to a hundredth of a lobe.
    let steps = [7e-4, 3.5e-4, 1.75e-4, 0.875e-4];
    let errors: Vec<f64> = steps
        .iter()
        .map(|&dt| error(&solve(&film, u, &shang, dt)))
        .collect();
    let gradient = error(&solve(&film, u, &steady, 1e-4));
    record!(
        "shang_form_converges_to_the_gradient_form_with_the_step",
        "Shang form against the piston frame: {errors:?} for steps {steps:?} s; gradient form {gradient:.1e}"
    );
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((0.8..1.3).contains(&order), "order {order}: {errors:?}");
    }
    // First order: about (U dt / 2) k of the term for the lobes' wavenumber k = 3 / r.
    let expected = u * steps[3] / 2.0 * 3.0 / 10e-3;
    assert!(errors[3] < 2.0 * expected, "{errors:?} vs {expected}");
    assert!(gradient < 1e-9);
}

/// The translational-squeeze identity above with the feature given as a piston profile file
/// (a 2D profile: traces every 1.875°, linear along the axis): sampled onto the grid, it is the
/// film's moving part, and the bore-frame solution equals the steady piston-frame one.
#[test]
fn a_piston_profile_slides_with_the_piston() {
    use pistongap::film::profile::SurfaceProfile;
    use pistongap::film::reynolds::ReynoldsTerms;
    let (grid, lobed, props, cond) = sliding_lobes();
    let (c, a, l) = (20e-6, 8e-6, 20e-3);
    let mut text = String::from("z_m,angle_deg,deviation_m\n");
    for k in 0..192 {
        let deg = k as f64 * 1.875;
        for z in [0.0, l] {
            // Material missing opens the gap: h_K = deviation.
            let dev = a * (3.0 * deg.to_radians()).cos() * (1.0 + 0.3 * z / l);
            text.push_str(&format!("{z},{deg},{dev:e}\n"));
        }
    }
    let profile = SurfaceProfile::parse(&text).unwrap();
    let part = profile.piston_film(&grid, 0.0, 0.0);
    let mut film = Film::from_fn(&grid, |_, _| c);
    film.add(&part);
    film.moving = Some(Box::new(part));
    let sampled = film
        .h
        .values
        .iter()
        .zip(&lobed.h.values)
        .fold(0.0, |m: f64, (x, y)| m.max((x - y).abs()));
    let solve = |film: &Film, u: f64| {
        let mut s = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
        s.prepare_with(
            &grid,
            film,
            &props,
            &cond(u),
            &ReynoldsTerms::default(),
            None,
        );
        let mut p = vec![0.0; grid.len()];
        s.solve(&Vec4::zeros(), &mut p).unwrap();
        p
    };
    let u = 3.0;
    let bore_frame = solve(&film, u);
    let mut fixed = film.clone();
    fixed.moving = None;
    let piston_frame = solve(&fixed, -u);
    let diff = bore_frame
        .iter()
        .zip(&piston_frame)
        .fold(0.0, |m: f64, (x, y)| m.max((x - y).abs()));
    let scale = piston_frame.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
    record!(
        "a_piston_profile_slides_with_the_piston",
        "piston profile file: bore vs piston frame {:.2e} (of {scale:.3e} Pa); sampled film off the lobes by {:.2e} m (linear between traces)",
        diff / scale,
        sampled
    );
    assert!(diff < 1e-9 * scale);
    assert!(sampled < 0.01 * a);
}
