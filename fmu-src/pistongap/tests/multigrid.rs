//! The multigrid pressure solver against the direct one (physics.md §4): the same
//! discrete solution, free boundary included, from cold and warm starts.

use pistongap::Vec4;
use pistongap::film::reynolds::{PressureSolver, ReynoldsSolver, reference_state};

#[test]
fn multigrid_and_direct_solutions_agree_with_cavitation() {
    for (nx, ny) in [(35, 25), (70, 50), (140, 100)] {
        let (grid, film, props, cond) = reference_state(nx, ny, 0.0);
        let e_dot = Vec4::new(1e-4, -2e-4, 0.5e-4, 1e-4);
        let mut direct = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
        direct.prepare(&grid, &film, &props, &cond);
        let mut p_d = vec![1e5; grid.len()];
        let sd = direct.solve(&e_dot, &mut p_d).unwrap();
        let mut mg = ReynoldsSolver::new(
            &grid,
            PressureSolver::Multigrid {
                stop: pistongap::film::multigrid::Stop::Residual(1e-10),
                gamma: 2,
            },
        )
        .unwrap();
        mg.prepare(&grid, &film, &props, &cond);
        let mut p_m = vec![1e5; grid.len()];
        let sm = mg.solve(&e_dot, &mut p_m).unwrap();
        eprintln!("{nx} x {ny}: direct {sd:?}\n          multigrid {sm:?}");
        assert_eq!(
            direct.active_set(),
            mg.active_set(),
            "{nx} x {ny}: free boundary"
        );
        assert!(sd.cavitated > 0, "the reference state cavitates");
        assert!(mg.relative_residual(&e_dot, &p_m) <= 1e-10);
        let (err, scale) = largest_difference(&p_d, &p_m);
        assert!(
            err <= 1e-7 * scale,
            "{nx} x {ny}: pressure difference {err} of {scale}"
        );
        assert_eq!(mg.totals.fallbacks, 0);
    }
}

/// A multigrid solve that cannot reach its tolerance (zero) falls back to the sparse Cholesky
/// factorisation, analysed when it is first needed, and gives the direct solver's solution.
#[test]
fn multigrid_falls_back_to_the_direct_solve() {
    let (grid, film, props, cond) = reference_state(35, 25, 0.0);
    let e_dot = Vec4::new(1e-4, -2e-4, 0.5e-4, 1e-4);
    let mut direct = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
    direct.prepare(&grid, &film, &props, &cond);
    let mut p_d = vec![1e5; grid.len()];
    direct.solve(&e_dot, &mut p_d).unwrap();
    let mut mg = ReynoldsSolver::new(
        &grid,
        PressureSolver::Multigrid {
            stop: pistongap::film::multigrid::Stop::Residual(0.0),
            gamma: 2,
        },
    )
    .unwrap();
    mg.prepare(&grid, &film, &props, &cond);
    let mut p_m = vec![1e5; grid.len()];
    mg.solve(&e_dot, &mut p_m).unwrap();
    assert!(mg.totals.fallbacks > 0, "{:?}", mg.totals);
    assert_eq!(direct.active_set(), mg.active_set());
    let (err, scale) = largest_difference(&p_d, &p_m);
    assert!(err <= 1e-12 * scale, "pressure difference {err} of {scale}");
}

/// The largest difference of two pressure fields, and the largest value of the first.
fn largest_difference(reference: &[f64], other: &[f64]) -> (f64, f64) {
    let scale = reference.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
    let err = reference
        .iter()
        .zip(other)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    (err, scale)
}
