use super::*;
use crate::params::FluidParams;

fn contact(p_hertz: f64, cells: usize, upwind: Upwind) -> LineContact {
    LineContact {
        upwind,
        ..LineContact::steel_reference(p_hertz, cells)
    }
}

#[test]
fn the_dry_hertz_pressure_flattens_the_strip() {
    // Under p_H sqrt(1 - x²/b²) the surfaces of two cylinders conform to the flat: the
    // opening plus the gap x²/(2R) is the same all across the contact.
    let c = contact(0.5e9, 400, Upwind::Second);
    let (b, p_hertz) = c.hertz();
    let d = Discrete::new(&c);
    let p: Vec<f64> =
        d.x.iter()
            .map(|&x| p_hertz * (1.0 - (x / b).powi(2)).max(0.0).sqrt())
            .collect();
    let v = d.kernel.apply(&p);
    let gap: Vec<(f64, f64)> =
        d.x.iter()
            .zip(&v)
            .filter(|(x, _)| x.abs() < 0.9 * b)
            .map(|(&x, &v)| (x, v + x * x / (2.0 * c.radius)))
            .collect();
    let (lo, hi) = gap
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(_, g)| {
            (lo.min(g), hi.max(g))
        });
    let range = (0.9 * b).powi(2) / (2.0 * c.radius);
    assert!(
        (hi - lo) < 5e-3 * range,
        "flattened gap varies by {:.3e} of the rigid gap's range",
        (hi - lo) / range
    );
}

#[test]
fn a_rigid_cylinder_in_isoviscous_oil_carries_martins_load() {
    // Stiff bodies, constant viscosity: Martin's smallest film 4.9 mu u_m R / w.
    let mut c = contact(0.3e9, 1000, Upwind::Second);
    c.fluid = Fluid::new(FluidParams::default());
    c.half_space = HalfSpace::two_bodies(1e17, 0.3, 1e17, 0.3);
    c.load = 2e3;
    let hydrodynamic = (2.0 * c.radius * c.martin()).sqrt();
    (c.inlet, c.outlet) = (-30.0 * hydrodynamic, 1.5 * hydrodynamic);
    let film = c.solve().expect("solved");
    let error = film.h_min / c.martin() - 1.0;
    eprintln!("h_min against Martin's: {:+.2} %", 100.0 * error);
    assert!(
        error.abs() < 0.01,
        "h_min {:.4e} m, Martin {:.4e} m",
        film.h_min,
        c.martin()
    );
}

#[test]
fn the_film_matches_pan_and_hamrock_over_loads() {
    for p_hertz in [0.3e9, 0.5e9, 0.7e9] {
        let c = contact(p_hertz, 400, Upwind::Second);
        let film = c.solve().expect("solved");
        let (h_c, h_min) = c.groups().pan_hamrock();
        let (h_c, h_min) = (h_c * c.radius, h_min * c.radius);
        let (ec, em) = (film.h_central / h_c - 1.0, film.h_min / h_min - 1.0);
        eprintln!(
            "p_H {:.1} GPa: h_c {:.4} um ({:+.1} %), h_min {:.4} um ({:+.1} %), p_max {:.3} GPa, \
             {} iterations",
            p_hertz * 1e-9,
            film.h_central * 1e6,
            100.0 * ec,
            film.h_min * 1e6,
            100.0 * em,
            film.p_max * 1e-9,
            film.iterations
        );
        assert!(
            ec.abs() < 0.1 && em.abs() < 0.1,
            "p_H {p_hertz:e}: {ec:+.3}, {em:+.3}"
        );
    }
}

#[test]
fn the_film_converges_with_the_grid() {
    let films: Vec<LineFilm> = [200, 400, 800]
        .iter()
        .map(|&n| contact(0.5e9, n, Upwind::Second).solve().expect("solved"))
        .collect();
    let change = |a: &LineFilm, b: &LineFilm| {
        (
            (a.h_central / b.h_central - 1.0).abs(),
            (a.h_min / b.h_min - 1.0).abs(),
        )
    };
    let (coarse, fine) = (change(&films[0], &films[1]), change(&films[1], &films[2]));
    eprintln!("changes: coarse {coarse:?}, fine {fine:?}");
    assert!(fine.0 < 0.6 * coarse.0.max(1e-4) && fine.1 < 0.6 * coarse.1.max(1e-4));
    assert!(fine.0 < 0.01 && fine.1 < 0.01);
}

#[test]
fn bad_input_is_named() {
    let mut c = contact(0.5e9, 100, Upwind::First);
    c.speed = f64::NAN;
    assert!(c.solve().unwrap_err().contains("speed"));
    let mut c = contact(0.5e9, 100, Upwind::First);
    c.outlet = 0.0;
    assert!(c.solve().unwrap_err().contains("domain"));
}
