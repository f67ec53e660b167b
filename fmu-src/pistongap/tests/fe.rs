//! The finite-element solid model against the closed forms of validation.md.

use pistongap::fe::{Body, Material, cylinder_sector};
use std::f64::consts::FRAC_PI_2;

/// Thick-walled cylinder (Lamé), internal pressure, open ends: `u(a) = p a / E ((a² + b²) /
/// (b² - a²) + nu)`. A quarter of the cylinder with symmetry supports (no normal displacement
/// on the two cut planes, none axially at z = 0): the supports remove the rigid-body modes
/// without constraining the Lamé solution.
fn lame_bore_displacement(n: (usize, usize, usize)) -> (f64, f64, usize) {
    let (a, b, length) = (9.75e-3, 20e-3, 10e-3);
    let steel = Material { e: 210e9, nu: 0.3 };
    let p = 300e5;
    let mesh = cylinder_sector((a, b), (0.0, FRAC_PI_2), length, n);
    let mut fixed = vec![false; 3 * mesh.nodes.len()];
    for (k, x) in mesh.nodes.iter().enumerate() {
        let tol = 1e-9;
        fixed[3 * k] |= x[0].abs() < tol;
        fixed[3 * k + 1] |= x[1].abs() < tol;
        fixed[3 * k + 2] |= x[2].abs() < tol;
    }
    let mut body = Body::new(mesh, steel, fixed).unwrap();
    let mut u = vec![0.0; body.dofs()];
    body.add_pressure(1, p, &mut u);
    body.solve_in_place(&mut u);
    // Radial displacement of the bore nodes, averaged.
    let (mut sum, mut count) = (0.0, 0);
    for (k, x) in body.mesh.nodes.iter().enumerate() {
        let r = x[0].hypot(x[1]);
        if (r - a).abs() < 1e-9 {
            sum += (u[3 * k] * x[0] + u[3 * k + 1] * x[1]) / r;
            count += 1;
        }
    }
    let exact = p * a / steel.e * ((a * a + b * b) / (b * b - a * a) + steel.nu);
    (sum / count as f64, exact, body.dofs())
}

#[test]
fn thick_walled_cylinder_matches_lame_on_a_converged_mesh() {
    let mut errors = Vec::new();
    for m in [1, 2, 4] {
        let (u, exact, dofs) = lame_bore_displacement((2 * m, 4 * m, 2));
        let err = (u / exact - 1.0).abs();
        eprintln!("Lamé, {} x {} x 2 cells, {dofs} dofs: u(a) = {u:.6e} m vs {exact:.6e}, error {err:.2e}", 2 * m, 4 * m);
        errors.push(err);
    }
    assert!(errors[2] < 0.01, "{errors:?}");
    assert!(errors[2] < errors[0], "the error falls with the mesh: {errors:?}");
}
