//! Tests of the multigrid solver: grid independence, hard films, local relaxation, the error
//! stop against the true error, and the projected cycles against an exact complementarity
//! solution.

use super::*;

/// Periodic-in-x operator with Dirichlet ends in y and cell conductance `cond`.
pub(super) fn operator(
    nx: usize,
    ny: usize,
    aspect: f64,
    cond: impl Fn(usize, usize) -> f64,
) -> FivePoint {
    let face = |a: f64, b: f64| 2.0 * a * b / (a + b);
    let mut a = FivePoint::empty(nx, ny, aspect);
    for k in 0..nx * ny {
        let (i, j) = (k % nx, k / nx);
        let c = cond(i, j);
        a.east[k] = face(c, cond((i + 1) % nx, j)) / aspect;
        if j + 1 < ny {
            a.north[k] = face(c, cond(i, j + 1)) * aspect;
        }
        if j == 0 || j + 1 == ny {
            a.boundary[k] = 2.0 * c * aspect;
        }
    }
    a
}

fn check(a: FivePoint) -> MgStats {
    let n = a.len();
    let x_true: Vec<f64> = (0..n)
        .map(|k| ((k % a.nx) as f64 * 0.37).sin() + (k / a.nx) as f64 * 0.01)
        .collect();
    let mut b = vec![0.0; n];
    a.apply(&x_true, &mut b);
    let mut mg = Multigrid::new(a).unwrap();
    let mut x = vec![0.0; n];
    let stats = mg.solve(&b, &mut x, Stop::Residual(1e-12), 100);
    assert!(stats.relative_residual <= 1e-12, "{stats:?}");
    let err = x
        .iter()
        .zip(&x_true)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-8, "error {err}");
    stats
}

#[test]
fn solves_poisson_in_a_nearly_grid_independent_number_of_cycles() {
    let its: Vec<usize> = [(35, 25), (70, 50), (140, 100), (280, 200)]
        .iter()
        .map(|&(nx, ny)| check(operator(nx, ny, 1.3, |_, _| 1.0)).iterations)
        .collect();
    eprintln!("Poisson: cycles {its:?}");
    assert!(its.iter().all(|&i| i <= 25), "{its:?}");
    assert!(its[3] <= its[0] + 6, "{its:?}");
}

#[test]
fn copes_with_cubic_film_jumps_both_line_directions_and_fixed_cells() {
    // Conductance h³ of an eccentric journal (eps 0.995): ratio 6e7 around the circumference.
    let (nx, ny) = (140, 100);
    let journal = |i: usize, _| {
        let th = (i as f64 + 0.5) * std::f64::consts::TAU / nx as f64;
        (1.0 + 0.995 * th.cos()).powi(3)
    };
    for aspect in [1.3, 0.3] {
        let stats = check(operator(nx, ny, aspect, journal));
        eprintln!("journal, aspect {aspect}: {stats:?}");
        assert!(stats.iterations <= 30, "aspect {aspect}: {stats:?}");
    }
    // A block of fixed cells (a cavitated zone): identity rows, faces moved to the
    // neighbours' boundary part.
    let mut a = operator(nx, ny, 1.3, journal);
    for k in 0..a.len() {
        let (i, j) = (k % nx, k / nx);
        if (60..90).contains(&i) && (20..70).contains(&j) {
            a.fixed[k] = true;
        }
    }
    for k in 0..a.len() {
        let e = a.east_of(k);
        if a.fixed[k] != a.fixed[e] {
            let free = if a.fixed[k] { e } else { k };
            a.boundary[free] += a.east[k];
        }
        if a.fixed[k] || a.fixed[e] {
            a.east[k] = 0.0;
        }
        if k + nx < a.len() {
            if a.fixed[k] != a.fixed[k + nx] {
                let free = if a.fixed[k] { k + nx } else { k };
                a.boundary[free] += a.north[k];
            }
            if a.fixed[k] || a.fixed[k + nx] {
                a.north[k] = 0.0;
            }
        }
        if a.fixed[k] {
            a.boundary[k] = 0.0;
        }
    }
    let stats = check(a);
    eprintln!("journal with a fixed block: {stats:?}");
    assert!(stats.iterations <= 30, "{stats:?}");
}

mod local_relaxation {
    use super::*;

    /// A converged field disturbed in one cell of a thin-film pocket (conductance 1e-6 of the
    /// rest, as a contact zone): the local relaxation removes the disturbance with far fewer
    /// updates than one sweep, and keeps `r = b - A x`.
    #[test]
    fn a_local_error_is_fixed_locally() {
        let (nx, ny) = (64, 40);
        let pocket = |i: usize, j: usize| (30..34).contains(&i) && (18..22).contains(&j);
        let a = super::operator(nx, ny, 1.0, |i, j| if pocket(i, j) { 1e-6 } else { 1.0 });
        let n = a.len();
        let x_true: Vec<f64> = (0..n)
            .map(|k| 1.0 + ((k % nx) as f64 * 0.2).sin())
            .collect();
        let mut b = vec![0.0; n];
        a.apply(&x_true, &mut b);
        let mg = Multigrid::new(a.clone()).unwrap();
        let mut x = x_true.clone();
        x[20 * nx + 31] += 0.5;
        let mut r = vec![0.0; n];
        mg.fine_residual(&x, &b, &mut r);
        let inv_diag: Vec<f64> = (0..n).map(|k| 1.0 / a.diagonal(k)).collect();
        let updates = mg.local_relax(&mut x, &mut r, &inv_diag, 1e-6, n);
        let scaled = |r: &[f64]| (0..n).fold(0.0f64, |m, k| m.max((r[k] * inv_diag[k]).abs()));
        assert!(scaled(&r) <= 1e-6 && updates < n / 5, "{updates} updates");
        let mut r_true = vec![0.0; n];
        mg.fine_residual(&x, &b, &mut r_true);
        let drift = (0..n).fold(0.0f64, |m, k| {
            m.max(((r[k] - r_true[k]) * inv_diag[k]).abs())
        });
        assert!(drift < 1e-14, "the updated residual drifted by {drift}");
        let err = x
            .iter()
            .zip(&x_true)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 1e-5, "error {err} of a disturbance of 0.5");
    }
}

mod error_stop {
    use super::*;

    /// The error-based stop meets its bound on the true error where the residual stop does
    /// not: a long, thin gap (16 × 200 cells, the slowest axial mode's residual is about
    /// `(pi / 200)² / 2` of its error), cold and warm-started with a smooth error, V- and
    /// W-cycles, uniform and eccentric films.
    #[test]
    fn the_error_stop_bounds_the_true_error() {
        let (nx, ny) = (16, 200);
        let journal = |i: usize, _| {
            let th = (i as f64 + 0.5) * std::f64::consts::TAU / nx as f64;
            (1.0 + 0.9 * th.cos()).powi(3)
        };
        for (film, a) in [
            ("uniform", super::operator(nx, ny, 8.0, |_, _| 1.0)),
            ("eccentric", super::operator(nx, ny, 8.0, journal)),
        ] {
            let n = a.len();
            let x_true: Vec<f64> = (0..n)
                .map(|k| 1.0 + (k / nx) as f64 / ny as f64 + 0.1 * ((k % nx) as f64).cos())
                .collect();
            let mut b = vec![0.0; n];
            a.apply(&x_true, &mut b);
            let x_max = x_true.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let mut mg = Multigrid::new(a).unwrap();
            for gamma in [1, 2] {
                mg.gamma = gamma;
                for warm in [false, true] {
                    let start = |k: usize| {
                        let y = ((k / nx) as f64 + 0.5) / ny as f64;
                        if warm {
                            x_true[k] + 1e-3 * (std::f64::consts::PI * y).sin()
                        } else {
                            0.0
                        }
                    };
                    let mut errors = Vec::new();
                    for stop in [Stop::Residual(1e-6), Stop::Error(1e-6)] {
                        let mut x: Vec<f64> = (0..n).map(start).collect();
                        let stats = mg.solve(&b, &mut x, stop, 100);
                        let err = x
                            .iter()
                            .zip(&x_true)
                            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                            / x_max;
                        assert!(stats.converged, "{film} {stop:?}: {stats:?}");
                        errors.push((err, stats.iterations));
                    }
                    eprintln!(
                        "{film}, gamma {gamma}, warm {warm}: error (cycles) with the residual \
                         stop {:.1e} ({}), with the error stop {:.1e} ({})",
                        errors[0].0, errors[0].1, errors[1].0, errors[1].1
                    );
                    assert!(
                        errors[1].0 <= 1e-6,
                        "{film} gamma {gamma} warm {warm}: {errors:?}"
                    );
                }
            }
        }
    }
}

mod projected {
    use super::*;

    /// The obstacle problem `x >= 0`, `A x - b >= 0`, complementary, solved exactly by a
    /// primal–dual active set with dense solves (small grids only).
    fn reference(a: &FivePoint, b: &[f64]) -> Vec<f64> {
        let n = a.len();
        let mut dense = DMatrix::<f64>::zeros(n, n);
        for (r, c, v) in a.triplets() {
            dense[(r, c)] = v;
        }
        let mut active = vec![false; n];
        let mut x = vec![0.0; n];
        for _ in 0..100 {
            let mut m = dense.clone();
            let mut rhs = nalgebra::DVector::from_column_slice(b);
            for k in (0..n).filter(|&k| active[k]) {
                m.row_mut(k).fill(0.0);
                m[(k, k)] = 1.0;
                rhs[k] = 0.0;
            }
            let sol = m.lu().solve(&rhs).expect("regular");
            x.copy_from_slice(sol.as_slice());
            let lambda = &dense * &sol - nalgebra::DVector::from_column_slice(b);
            let next: Vec<bool> = (0..n)
                .map(|k| {
                    if active[k] {
                        lambda[k] > 0.0
                    } else {
                        x[k] < 0.0
                    }
                })
                .collect();
            if next == active {
                return x;
            }
            active = next;
        }
        panic!("the reference active set did not settle");
    }

    /// A journal bearing's film (conductance h³ around the circumference, the wedge as the
    /// right-hand side): the pressure falls below the floor on the diverging side. The
    /// projected cycles find the free boundary: after a few cycles the cavitated set is the
    /// exact one, and the error falls by a steady factor (about 0.3 per cycle).
    #[test]
    fn projected_cycles_find_the_free_boundary() {
        let (nx, ny) = (48, 24);
        let h = |i: usize| 1.0 + 0.8 * ((i as f64 + 0.5) * std::f64::consts::TAU / nx as f64).cos();
        let a = super::operator(nx, ny, 1.3, |i, _| h(i).powi(3));
        // Wedge source (d h / d x), positive where the film converges.
        let b: Vec<f64> = (0..a.len())
            .map(|k| {
                let i = k % nx;
                h(i) - h((i + 1) % nx)
            })
            .collect();
        let exact = reference(&a, &b);
        let scale = exact.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let cavitated = exact.iter().filter(|v| **v <= 1e-12 * scale).count();
        assert!(
            cavitated > a.len() / 5,
            "a real free boundary: {cavitated} cells"
        );
        let mut mg = Multigrid::new(a.clone()).unwrap();
        let mut x = vec![0.0; a.len()];
        let mut errors = Vec::new();
        for _ in 0..12 {
            mg.projected_cycles(&b, 0.0, &mut x, 1);
            let err = x
                .iter()
                .zip(&exact)
                .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
                / scale;
            errors.push(err);
        }
        let wrong = (0..a.len())
            .filter(|&k| (x[k] <= 0.0) != (exact[k] <= 1e-12 * scale))
            .count();
        eprintln!(
            "projected cycles: errors {:?}; {wrong} of {cavitated} cavitated cells wrong",
            errors
                .iter()
                .map(|e| format!("{e:.1e}"))
                .collect::<Vec<_>>()
        );
        assert!(x.iter().all(|v| *v >= 0.0));
        assert!(errors[11] < 1e-5, "{errors:?}");
        assert_eq!(wrong, 0);
    }
}

/// An operator with a coefficient that is not finite, or negative, anywhere in its arrays
/// (including the few values past the last full lane) is refused, naming the cell; large but
/// finite coefficients pass.
#[test]
fn bad_coefficients_are_refused_by_cell() {
    let (nx, ny) = (9, 5);
    let n = nx * ny;
    for k in [0, 17, n - 1] {
        for bad in [f64::NAN, f64::INFINITY, -1e-3] {
            for array in 0..3 {
                let mut a = operator(nx, ny, 1.0, |_, _| 1.0);
                match array {
                    0 => a.east[k] = bad,
                    1 => a.north[k] = bad,
                    _ => a.boundary[k] = bad,
                }
                let err = Multigrid::new(a).expect_err("a bad coefficient is refused");
                assert!(err.contains(&format!("cell {k}")), "{err}");
            }
        }
    }
    // Their sum overflows; each is a valid coefficient.
    let mut a = operator(nx, ny, 1.0, |_, _| 1.0);
    a.east.iter_mut().for_each(|c| *c = 1e307);
    assert!(a.check().is_ok());
}

/// A newer operator with the same fixed cells is solved with the older hierarchy as the
/// preconditioner, to the same tolerance and in about as many cycles as with its own; one
/// with other fixed cells gets a finest level of its own under the older coarse levels, and
/// the ninth in a row a hierarchy of its own.
#[test]
fn a_newer_operator_is_preconditioned_by_the_older_hierarchy() {
    let (nx, ny) = (70, 50);
    let film = |shift: f64| {
        move |i: usize, j: usize| {
            let h = 1.0 + 0.9 * ((i as f64 / nx as f64) * std::f64::consts::TAU + shift).cos();
            h.powi(3) * (1.0 + 0.1 * (j as f64 / ny as f64))
        }
    };
    // Fixed cells as the floor leaves them: identity rows, their faces moved to the free
    // neighbours' diagonals.
    let with_fixed = |mut a: FivePoint, fixed: &[usize]| {
        for &k in fixed {
            a.fixed[k] = true;
        }
        for &k in fixed {
            let (west, east) = (a.west(k), a.east_of(k));
            let mut faces = vec![(east, a.east[k]), (west, a.east[west])];
            a.east[k] = 0.0;
            a.east[west] = 0.0;
            if k + nx < a.len() {
                faces.push((k + nx, a.north[k]));
                a.north[k] = 0.0;
            }
            if k >= nx {
                faces.push((k - nx, a.north[k - nx]));
                a.north[k - nx] = 0.0;
            }
            for (m, c) in faces {
                if !a.fixed[m] {
                    a.boundary[m] += c;
                }
            }
            a.boundary[k] = 0.0;
        }
        a
    };
    let solve = |mg: &mut Multigrid, a: &FivePoint| {
        let n = a.len();
        let x_true: Vec<f64> = (0..n)
            .map(|k| ((k % nx) as f64 * 0.37).sin() + 2.0)
            .collect();
        let mut b = vec![0.0; n];
        a.apply(&x_true, &mut b);
        for (k, &fixed) in a.fixed.iter().enumerate() {
            if fixed {
                b[k] = x_true[k];
            }
        }
        let mut x = vec![0.0; n];
        let stats = mg.solve(&b, &mut x, Stop::Residual(1e-11), 200);
        let err = x
            .iter()
            .zip(&x_true)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        (stats, err)
    };
    let fixed = [5, 6, 75, 76, 1000];
    let old = with_fixed(operator(nx, ny, 1.3, film(0.0)), &fixed);
    let new = with_fixed(operator(nx, ny, 1.3, film(0.05)), &fixed);
    let mut own = Multigrid::new(new.clone()).unwrap();
    let (own_stats, own_err) = solve(&mut own, &new);
    let mut lagged = Multigrid::new(old).unwrap();
    lagged.update(new.clone()).unwrap();
    assert!(lagged.current.is_some(), "the older hierarchy kept");
    let (lagged_stats, lagged_err) = solve(&mut lagged, &new);
    assert!(
        own_err < 1e-8 && lagged_err < 1e-8,
        "{own_err:e} {lagged_err:e}"
    );
    assert!(
        lagged_stats.iterations <= own_stats.iterations + 3,
        "{} cycles with the older hierarchy, {} with its own",
        lagged_stats.iterations,
        own_stats.iterations
    );
    // Other fixed cells: the finest level takes the operator, the coarser ones stay.
    let moved = with_fixed(operator(nx, ny, 1.3, film(0.05)), &[7, 8]);
    lagged.update(moved.clone()).unwrap();
    assert!(lagged.current.is_none(), "the finest level refreshed");
    assert_eq!(lagged.stale_uses, 2, "the coarse levels kept");
    let (moved_stats, moved_err) = solve(&mut lagged, &moved);
    let (moved_own, _) = solve(&mut Multigrid::new(moved.clone()).unwrap(), &moved);
    assert!(moved_err < 1e-8, "{moved_err:e}");
    assert!(
        moved_stats.iterations <= moved_own.iterations + 3,
        "{} cycles with the older coarse levels, {} with its own",
        moved_stats.iterations,
        moved_own.iterations
    );
    // At most STALE_USES newer operators in a row.
    let mut lagged = Multigrid::new(moved).unwrap();
    for step in 1..=STALE_USES + 1 {
        let next = with_fixed(
            operator(nx, ny, 1.3, film(0.05 + 0.001 * step as f64)),
            &[7, 8],
        );
        lagged.update(next.clone()).unwrap();
        assert_eq!(
            lagged.current.is_none(),
            step > STALE_USES,
            "operator {step}"
        );
        assert!(solve(&mut lagged, &next).1 < 1e-8, "operator {step}");
    }
}
