//! The finite-element solid model against the closed forms of validation.md.

use pistongap::solids::fe::{Body, Material, cylinder_sector};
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
        eprintln!(
            "Lamé, {} x {} x 2 cells, {dofs} dofs: u(a) = {u:.6e} m vs {exact:.6e}, error {err:.2e}",
            2 * m,
            4 * m
        );
        errors.push(err);
    }
    assert!(errors[2] < 0.01, "{errors:?}");
    assert!(
        errors[2] < errors[0],
        "the error falls with the mesh: {errors:?}"
    );
}

/// Grid coordinates from `-half` to `half`: uniform cells of `core / n_core` inside
/// `[-core/2, core/2]`, then growing geometrically by `growth` outwards.
fn graded_symmetric(core: f64, n_core: usize, half: f64, growth: f64) -> Vec<f64> {
    let h = core / n_core as f64;
    let mut right: Vec<f64> = (0..=n_core / 2).map(|i| i as f64 * h).collect();
    let mut step = h;
    while *right.last().unwrap() < half {
        step *= growth;
        let next = (right.last().unwrap() + step).min(half);
        if half - next < 0.3 * step {
            right.push(half);
            break;
        }
        right.push(next);
    }
    let mut all: Vec<f64> = right
        .iter()
        .rev()
        .filter(|x| **x > 0.0)
        .map(|x| -x)
        .collect();
    all.extend(right);
    all
}

/// A small square patch of pressure on a thick block against the half-space (Boussinesq,
/// integrated over the square, validation.md): centre displacement `1.12220 (1 - nu²) p s /
/// E`. Steel, 10 MPa on 1 mm × 1 mm: 0.04863 µm. The block is 40 × 40 × 20 mm with its
/// bottom fixed; the finite depth costs about `s / depth` of the half-space value.
#[test]
fn small_loaded_patch_matches_the_half_space() {
    let steel = Material { e: 210e9, nu: 0.3 };
    let (s, p) = (1e-3, 10e6);
    let xs = graded_symmetric(s, 4, 20e-3, 1.8);
    // Depth coordinates from the bottom (-20 mm) to the loaded top (0), fine at the top.
    let mut zs: Vec<f64> = graded_symmetric(s, 4, 20e-3, 1.8)
        .into_iter()
        .filter(|&z| z <= 0.0)
        .collect();
    zs.dedup();
    let mut mesh = pistongap::solids::fe::structured(&xs, &xs, &zs, false, |q| q);
    mesh.retag(|tag, c| (tag == 4 && c[0].abs() < s / 2.0 && c[1].abs() < s / 2.0).then_some(7));
    let mut fixed = vec![false; 3 * mesh.nodes.len()];
    for (k, x) in mesh.nodes.iter().enumerate() {
        if (x[2] + 20e-3).abs() < 1e-12 {
            fixed[3 * k..3 * k + 3].iter_mut().for_each(|f| *f = true);
        }
    }
    let mut body = Body::new(mesh, steel, fixed).unwrap();
    let mut u = vec![0.0; body.dofs()];
    body.add_pressure(7, p, &mut u);
    body.solve_in_place(&mut u);
    let centre = body
        .mesh
        .nodes
        .iter()
        .position(|x| x[0].abs() < 1e-12 && x[1].abs() < 1e-12 && x[2].abs() < 1e-12)
        .expect("a node at the patch centre");
    let w = -u[3 * centre + 2];
    let exact = 1.12220 * (1.0 - steel.nu * steel.nu) * p * s / steel.e;
    let err = (w / exact - 1.0).abs();
    eprintln!(
        "half-space patch: {} dofs, centre {w:.5e} m vs {exact:.5e} m, error {err:.2e}",
        body.dofs()
    );
    assert!((exact - 0.04863e-6).abs() < 1e-11);
    assert!(err < 0.05, "{w} vs {exact}");
}

fn bushing(n_circ: usize, n_axial: usize) -> pistongap::solids::influence::TubeModel {
    pistongap::solids::influence::TubeModel {
        kind: pistongap::solids::influence::TubeKind::Bushing,
        r_inner: 9.752e-3,
        r_outer: 16e-3,
        length: 40e-3,
        material: Material { e: 110e9, nu: 0.32 },
        n_circ,
        n_axial,
        n_radial: 2,
    }
}

/// The influence matrices (one solve per axial ring, the rest by rotation) superposed for a
/// random pressure field equal a direct FE solve of that field.
#[test]
fn superposed_influence_columns_equal_a_direct_solve() {
    superposition(bushing(24, 10));
    superposition(pistongap::solids::influence::TubeModel {
        kind: pistongap::solids::influence::TubeKind::Piston,
        r_inner: 3e-3,
        r_outer: 9.732e-3,
        ..bushing(24, 10)
    });
}

fn superposition(model: pistongap::solids::influence::TubeModel) {
    let inf = model.build().unwrap();
    let (mut body, centre) = model.body().unwrap();
    // A reproducible pseudo-random field (xorshift), 0 … 300 bar.
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut rand = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let p: Vec<f64> = (0..24 * 10).map(|_| 300e5 * rand()).collect();
    let direct = model.direct(&mut body, &centre, &p, 320e5, 1e5);
    let mut sum = vec![0.0; p.len()];
    inf.apply(&p, 320e5, 1e5, &mut sum);
    let scale = direct.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
    let err = direct
        .iter()
        .zip(&sum)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "influence superposition, {:?}: {} dofs, built in {:.2} s, largest gap opening {scale:.3e} m, difference {:.1e} relative",
        model.kind,
        body.dofs(),
        inf.build_seconds,
        err / scale
    );
    assert!(
        scale > 1e-7,
        "a 300 bar field deforms the bushing by microns: {scale}"
    );
    assert!(err <= 1e-8 * scale);
    // The same by circular convolution in Fourier space.
    let mut fast = vec![0.0; p.len()];
    inf.spectral().apply(&p, 320e5, 1e5, &mut fast);
    let err_fft = fast
        .iter()
        .zip(&sum)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err_fft <= 1e-12 * scale, "FFT form differs by {err_fft:e}");
    // Only the rings the film reads back, with the chamber pressure on the first three rings
    // and the case pressure on the last three (uniform rings: only their mode 0 is
    // multiplied).
    let nc = model.n_circ;
    let mut banded = p.clone();
    banded[..3 * nc].iter_mut().for_each(|v| *v = 320e5);
    let tail = banded.len() - 3 * nc;
    banded[tail..].iter_mut().for_each(|v| *v = 1e5);
    let mut want = vec![0.0; p.len()];
    inf.apply(&banded, 320e5, 1e5, &mut want);
    let mut part = vec![f64::NAN; p.len()];
    inf.spectral()
        .apply_rings(&banded, 320e5, 1e5, &mut part, 2..model.n_axial - 1);
    for (k, (a, b)) in part.iter().zip(&want).enumerate() {
        let ring = k / nc;
        if (2..model.n_axial - 1).contains(&ring) {
            assert!(
                (a - b).abs() <= 1e-12 * scale,
                "ring {ring}: {a:e} against {b:e}"
            );
        } else {
            assert!(a.is_nan(), "ring {ring} was not asked for");
        }
    }
    // The loaded cell opens the gap. In the bushing, held all around, it moves most; the
    // piston, held at one end only, also bends as a cantilever, so its free head moves more.
    let col = &inf.ring[5];
    let at = col
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap()
        .0;
    assert!(col[5 * 24] > 0.0);
    if model.kind == pistongap::solids::influence::TubeKind::Bushing {
        assert_eq!(at, 5 * 24, "largest response at the loaded cell");
    } else {
        assert_eq!(at % 24, 0, "largest response on the loaded side");
    }
}

#[test]
fn influence_matrices_are_cached_by_a_key_of_their_inputs() {
    let dir = std::env::temp_dir().join(format!("pistongap-cache-test-{}", std::process::id()));
    let model = bushing(12, 4);
    let _ = std::fs::remove_dir_all(&dir);
    let built = model.load_or_build(&dir).unwrap();
    assert!(model.cache_path(&dir).exists() && built.build_seconds > 0.0);
    let loaded = model.load_or_build(&dir).unwrap();
    assert_eq!(loaded.build_seconds, 0.0, "the second instantiation loads");
    assert_eq!(
        (loaded.ring.clone(), loaded.case_end.clone()),
        (built.ring.clone(), built.case_end.clone())
    );
    // Another material is another key.
    let mut other = model;
    other.material.e *= 2.0;
    assert_ne!(other.key(), model.key());
    assert!(!other.cache_path(&dir).exists());
    assert!(loaded.cache_note.is_none() && built.cache_note.is_none());
    // A damaged file is rebuilt, not trusted, and says so.
    std::fs::write(model.cache_path(&dir), b"PGIM garbage").unwrap();
    let rebuilt = model.load_or_build(&dir).unwrap();
    assert!(rebuilt.build_seconds > 0.0);
    assert!(rebuilt.cache_note.unwrap().contains("damaged or altered"));
    // So is an entry of the right size and header whose values were changed.
    let mut bytes = std::fs::read(model.cache_path(&dir)).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(model.cache_path(&dir), &bytes).unwrap();
    let rebuilt = model.load_or_build(&dir).unwrap();
    assert!(rebuilt.build_seconds > 0.0 && rebuilt.cache_note.is_some());
    assert_eq!(rebuilt.ring, built.ring);
    // The folder is its owner's only.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&dir).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o700, "{mode:o}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Instances of one tube in a process (a pump's pistons) share one set of spectra: the second
/// takes the first one's and applies it as the unshared form does; another material is
/// another set.
#[test]
fn tube_spectra_are_shared_within_a_process() {
    let dir = std::env::temp_dir().join(format!("pistongap-share-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // A grid no other test uses: the registry is the process's.
    let model = bushing(14, 5);
    let (mut first, note) = model.load_or_build_spectral(&dir).unwrap();
    assert!(note.is_none());
    let (mut second, _) = model.load_or_build_spectral(&dir).unwrap();
    assert!(first.shares_matrices_with(&second));
    let mut other = model;
    other.material.e *= 2.0;
    let (third, _) = other.load_or_build_spectral(&dir).unwrap();
    assert!(!third.shares_matrices_with(&first));
    let p: Vec<f64> = (0..14 * 5)
        .map(|k| 1e5 * (1.0 + (k * 7 % 11) as f64))
        .collect();
    let mut want = vec![0.0; p.len()];
    model
        .load_or_build(&dir)
        .unwrap()
        .spectral()
        .apply(&p, 320e5, 1e5, &mut want);
    for body in [&mut first, &mut second] {
        let mut got = vec![0.0; p.len()];
        body.apply(&p, 320e5, 1e5, &mut got);
        assert_eq!(got, want);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The Gmsh-made quarter bushing of `example-systems/geometry/` (MSH 4.1, physical groups):
/// read, supported on its symmetry planes and loaded on its "gap" group, it meets Lamé.
#[test]
fn gmsh_quarter_bushing_meets_lame() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../example-systems/geometry/quarter_bushing.msh"
    );
    let g = pistongap::solids::fe::read_msh41(&std::fs::read_to_string(path).unwrap()).unwrap();
    let (a, b) = (9.75e-3, 20e-3);
    let steel = Material { e: 210e9, nu: 0.3 };
    let p = 300e5;
    let mut fixed = vec![false; 3 * g.mesh.nodes.len()];
    for (group, component) in [("sym_x", 0), ("sym_y", 1), ("bottom", 2)] {
        for n in g.nodes_of(group).unwrap() {
            fixed[3 * n + component] = true;
        }
    }
    let gap = g.groups["gap"];
    let bore = g.nodes_of("gap").unwrap();
    let mut body = Body::new(g.mesh.clone(), steel, fixed).unwrap();
    let mut u = vec![0.0; body.dofs()];
    body.add_pressure(gap, p, &mut u);
    body.solve_in_place(&mut u);
    let ur: Vec<f64> = bore
        .iter()
        .map(|&n| {
            let x = g.mesh.nodes[n];
            (u[3 * n] * x[0] + u[3 * n + 1] * x[1]) / x[0].hypot(x[1])
        })
        .collect();
    let mean = ur.iter().sum::<f64>() / ur.len() as f64;
    let exact = p * a / steel.e * ((a * a + b * b) / (b * b - a * a) + steel.nu);
    let worst = ur
        .iter()
        .fold(0.0, |m: f64, x| m.max((x / exact - 1.0).abs()));
    eprintln!(
        "Gmsh quarter bushing: {} nodes, {} tetrahedra, {} dofs; bore displacement {mean:.5e} m vs Lamé {exact:.5e} m, worst node {worst:.2e}",
        g.mesh.nodes.len(),
        g.mesh.tets.len(),
        body.dofs()
    );
    assert!((mean / exact - 1.0).abs() < 0.01);
    assert!(worst < 0.02, "{worst}");
    assert!(pistongap::solids::fe::read_msh41("$MeshFormat\n2.2 0 8\n$EndMeshFormat").is_err());
}

/// The piston as a hollow tube under a uniform external pressure, free at the head and held
/// at the ball end: away from the held end the gap opening (inward displacement of the
/// surface) is Lamé's for open ends, `p r_o / E ((r_o² + r_i²)/(r_o² - r_i²) - nu)`.
#[test]
fn piston_under_external_pressure_follows_lame_away_from_its_support() {
    use pistongap::solids::influence::{TubeKind, TubeModel};
    let (r_i, r_o, e, nu, p) = (3e-3, 9.732e-3, 210e9, 0.3, 300e5);
    let model = TubeModel {
        kind: TubeKind::Piston,
        r_inner: r_i,
        r_outer: r_o,
        length: 80e-3,
        material: Material { e, nu },
        n_circ: 16,
        n_axial: 32,
        n_radial: 3,
    };
    let (mut body, centre) = model.body().unwrap();
    let cells = model.n_circ * model.n_axial;
    let u = model.direct(&mut body, &centre, &vec![p; cells], 0.0, 0.0);
    let lame = p * r_o / e * ((r_o * r_o + r_i * r_i) / (r_o * r_o - r_i * r_i) - nu);
    // Rings from one wall thickness behind the head to mid-length (40 mm from the held end).
    let worst = (2..16)
        .flat_map(|j| (0..model.n_circ).map(move |i| j * 16 + i))
        .map(|k| (u[k] / lame - 1.0).abs())
        .fold(0.0, f64::max);
    let at_support = u[31 * 16] / lame;
    eprintln!(
        "piston Lamé: {} dofs, opening {:.4e} m vs {lame:.4e} m, worst error {worst:.2e} over the free half; {at_support:.2} of it next to the held end",
        body.dofs(),
        u[8 * 16]
    );
    assert!(lame > 0.0 && worst < 0.01, "{worst}");
    assert!(
        at_support < 0.9,
        "the held end restrains the opening: {at_support}"
    );
}

/// A solid piston is the tube with a hair-thin bore (`d_piston_bore` down to 0.1 mm): with a
/// 0.2 mm bore the opening under 300 bar outside is the solid cylinder's (Lamé without the
/// bore, open ends: `p r (1 - nu) / E`) to 1e-3 over the free half, although the elements at
/// the bore are long and thin.
#[test]
fn a_piston_with_a_hair_thin_bore_is_the_solid_piston() {
    use pistongap::solids::influence::{TubeKind, TubeModel};
    let (r_o, e, nu, p) = (9.732e-3, 210e9, 0.3, 300e5);
    let model = TubeModel {
        kind: TubeKind::Piston,
        r_inner: 0.1e-3,
        r_outer: r_o,
        length: 80e-3,
        material: Material { e, nu },
        n_circ: 16,
        n_axial: 32,
        n_radial: 6,
    };
    let (mut body, centre) = model.body().unwrap();
    let u = model.direct(&mut body, &centre, &vec![p; 16 * 32], 0.0, 0.0);
    let solid = p * r_o * (1.0 - nu) / e;
    let worst = (2..16)
        .flat_map(|j| (0..16).map(move |i| j * 16 + i))
        .map(|k| (u[k] / solid - 1.0).abs())
        .fold(0.0, f64::max);
    eprintln!("piston with a 0.2 mm bore: worst {worst:.2e} against the solid cylinder");
    assert!(worst < 1e-3, "{worst}");
}

/// Influence matrices from the Gmsh-made block sector (the reference bore and its two
/// neighbours, bottom held). Under a uniform 300 bar over the gap the bore opens far more than
/// in the tube whose outer surface is held at half the bore pitch, and more than a hole in an
/// infinite body (plane strain `p a (1 + nu) / E`): the block's outer wall is only 4.9 mm
/// thick, and it bulges (most opening at theta = 0, radially outwards; least towards the
/// shaft). The response is symmetric about the sector's mid-plane (to the unstructured mesh's
/// accuracy). Pressure in the neighbouring bores expands the block and opens the reference
/// bore, least where the webs between the bores are squeezed (facing the neighbours, theta
/// near ±110°).
#[test]
fn block_sector_from_gmsh_gives_influence_matrices() {
    use pistongap::solids::influence::{TubeKind, TubeModel};
    use pistongap::solids::mesh_influence::MeshModel;
    let msh = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../example-systems/geometry/block_sector.msh"
    ))
    .unwrap();
    // The groups are what they say: the reference bore's walls and the neighbours' have no
    // resultant across the axis (the first version of the script put the block's outer
    // surface into "chamber": 68 cm² of it); the chamber's floor pushes down with its area.
    let gmsh = pistongap::solids::fe::read_msh41(&msh).unwrap();
    for name in ["gap", "bore_top", "chamber", "lead_gap", "trail_gap"] {
        let r = gmsh.mesh.resultant(gmsh.groups[name], 1.0);
        assert!(r[0].abs() < 1e-9 && r[1].abs() < 1e-9, "{name}: {r:?} m²");
    }
    // Each neighbour's chamber part: its floor, pushing down.
    for name in ["lead_chamber", "trail_chamber"] {
        let r = gmsh.mesh.resultant(gmsh.groups[name], 1.0);
        assert!(r[0].abs() < 1e-9 && r[1].abs() < 1e-9, "{name}: {r:?} m²");
    }
    let floor = std::f64::consts::PI * (19.504e-3f64 / 2.0).powi(2);
    let chamber = gmsh.mesh.resultant(gmsh.groups["chamber"], 1.0)[2];
    assert!(
        (chamber / -floor - 1.0).abs() < 1e-3,
        "{chamber} vs {floor}"
    );
    let (nc, na) = (24, 12);
    // Not the 210 GPa of the other block-sector test: instances in one process share matrices
    // by key, and this test counts on building its own.
    let (e, nu, p) = (206e9, 0.3, 300e5);
    let model = MeshModel {
        axis: [42.08e-3, 0.0],
        held: &["support", "cut"],
        material: Material { e, nu },
        n_circ: nc,
        n_axial: na,
        tol: 0.0,
    };
    let dir = std::env::temp_dir().join(format!("pistongap-mesh-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let inf = model.load_or_build(&msh, &dir).unwrap();
    // A second instance in this process shares the first one's matrices; once none is left,
    // the next loads what the first built; another material is another key.
    let shared = model.load_or_build(&msh, &dir).unwrap();
    assert!(std::sync::Arc::ptr_eq(&inf, &shared));
    let (cells, built_in) = (inf.cells.clone(), inf.build_seconds);
    drop((inf, shared));
    let inf = model.load_or_build(&msh, &dir).unwrap();
    assert!(inf.build_seconds == 0.0 && inf.cells == cells);
    let softer = MeshModel {
        material: Material { e: 0.5 * e, nu },
        ..model
    };
    assert_ne!(softer.cache_path(&msh, &dir), model.cache_path(&msh, &dir));
    // Compressed, the cells' matrix keeps the product within its relative Frobenius bound
    // (for a smooth and for a cell-to-cell rough pressure) in less memory, and is cached so.
    let tol = 1e-4;
    let lean = MeshModel { tol, ..model };
    let compressed = lean.load_or_build(&msh, &dir).unwrap();
    let pistongap::solids::mesh_influence::CellMatrix::Dense(columns) = &inf.cells else {
        panic!("built dense")
    };
    let a_f = columns.iter().flatten().map(|a| a * a).sum::<f64>().sqrt();
    let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
    let smooth: Vec<f64> = (0..nc * na)
        .map(|k| p * (1.0 + (k / nc) as f64 / na as f64))
        .collect();
    let rough: Vec<f64> = (0..nc * na)
        .map(|k| p * ((k * 7919) % 13) as f64 / 13.0)
        .collect();
    for load in [smooth, rough] {
        let (mut exact, mut lean_u) = (vec![0.0; nc * na], vec![0.0; nc * na]);
        inf.apply(&load, p, [p; 2], 0.0, &mut exact);
        compressed.apply(&load, p, [p; 2], 0.0, &mut lean_u);
        let err: Vec<f64> = exact.iter().zip(&lean_u).map(|(a, b)| a - b).collect();
        assert!(
            norm(&err) <= tol * a_f * norm(&load),
            "{} vs {}",
            norm(&err),
            norm(&load)
        );
        assert!(
            norm(&err) < 1e-3 * norm(&exact),
            "{} vs {}",
            norm(&err),
            norm(&exact)
        );
    }
    assert!(compressed.cells.memory_bytes() < inf.cells.memory_bytes());
    let lean_cells = compressed.cells.clone();
    drop(compressed);
    let reloaded = lean.load_or_build(&msh, &dir).unwrap();
    assert!(reloaded.build_seconds == 0.0 && reloaded.cells == lean_cells);
    let _ = std::fs::remove_dir_all(&dir);
    let mut u = vec![0.0; nc * na];
    inf.apply(&vec![p; nc * na], 0.0, [0.0; 2], 0.0, &mut u);
    let mean = u.iter().sum::<f64>() / u.len() as f64;
    let tube = TubeModel {
        kind: TubeKind::Bushing,
        r_inner: inf.radius,
        r_outer: 14.4e-3,
        length: inf.length,
        material: Material { e, nu },
        n_circ: nc,
        n_axial: na,
        n_radial: 2,
    }
    .build()
    .unwrap();
    let mut ut = vec![0.0; nc * na];
    tube.apply(&vec![p; nc * na], 0.0, 0.0, &mut ut);
    let tube_mean = ut.iter().sum::<f64>() / ut.len() as f64;
    let infinite = p * inf.radius * (1.0 + nu) / e;
    // Symmetry about y = 0: cell i at theta and cell nc - 1 - i at -theta (RMS).
    let mirror = |v: &[f64], k: usize| v[(k / nc) * nc + nc - 1 - k % nc];
    let asymmetry = ((0..nc * na)
        .map(|k| (u[k] - mirror(&u, k)).powi(2))
        .sum::<f64>()
        / (nc * na) as f64)
        .sqrt()
        / mean;
    let mid = (na / 2) * nc;
    let ring = &u[mid..mid + nc];
    // Both neighbouring chambers at 300 bar (their bores over the bushing at half of it).
    let neighbours: Vec<f64> = (0..nc)
        .map(|i| p * (inf.lead[mid + i] + inf.trail[mid + i]))
        .collect();
    let ring_mean = neighbours.iter().sum::<f64>() / nc as f64;
    eprintln!(
        "block sector: {} dofs, {} solves in {:.1} s; mean opening {mean:.3e} m under 300 bar \
         (tube held at 14.4 mm: {tube_mean:.3e}, hole in an infinite body: {infinite:.3e}); \
         mid-length {:.2e} m outwards, {:.2e} m towards the shaft; RMS asymmetry {asymmetry:.1e}; \
         300 bar in the neighbours: mean {ring_mean:.2e} m, facing them {:.2e} and {:.2e} m",
        inf.dofs,
        nc * na + 5,
        built_in,
        ring[0],
        ring[nc / 2],
        neighbours[7],
        neighbours[16]
    );
    assert!(mean > 3.0 * tube_mean, "{mean} vs {tube_mean}");
    assert!(
        mean > infinite && mean < 3.0 * infinite,
        "{mean} vs {infinite}"
    );
    assert!(
        ring[0] > 2.0 * ring[nc / 2],
        "the thin outer wall bulges: {ring:?}"
    );
    assert!(asymmetry < 0.05, "{asymmetry}");
    assert!(ring_mean > 0.0);
    assert!(neighbours[7] < 0.25 * ring_mean && neighbours[16] < 0.25 * ring_mean);
}

/// The program's own mesh of the block sector (`block_mesh`: structured O-grids around the
/// three bores) against the Gmsh-made one of the same block: the same response to 300 bar
/// over the gap and in the neighbouring bores, to the differences of the two bodies (the own
/// mesh's bores run through the block, the Gmsh one has a floor under them) and meshes.
#[test]
fn own_block_sector_mesh_agrees_with_the_gmsh_one() {
    use pistongap::solids::block_mesh::BlockSector;
    use pistongap::solids::mesh_influence::MeshModel;
    let msh = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../example-systems/geometry/block_sector.msh"
    ))
    .unwrap();
    let (nc, na) = (24, 12);
    let p = 300e5;
    let model = MeshModel {
        axis: [42.08e-3, 0.0],
        held: &["support", "cut"],
        material: Material { e: 210e9, nu: 0.3 },
        n_circ: nc,
        n_axial: na,
        tol: 0.0,
    };
    let dir = std::env::temp_dir().join(format!("pistongap-own-sector-{}", std::process::id()));
    let gmsh = model.load_or_build(&msh, &dir).unwrap();
    // The density the model takes for this surface grid: 24 cells around, 6 along the bushing.
    let sector = BlockSector::for_grid(&pistongap::params::Geometry::default(), nc, na);
    let own = model.load_or_build_sector(&sector, &dir).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert!((own.length - gmsh.length).abs() < 1e-9 && (own.radius - gmsh.radius).abs() < 1e-5);
    let response = |inf: &pistongap::solids::mesh_influence::MeshInfluence| {
        let mut u = vec![0.0; nc * na];
        inf.apply(&vec![p; nc * na], 0.0, [0.0; 2], 0.0, &mut u);
        let mid = (na / 2) * nc;
        let mean = u.iter().sum::<f64>() / u.len() as f64;
        // Both neighbouring chambers at p, as each mesh's groups load them.
        let mut from_neighbours = vec![0.0; nc * na];
        inf.apply(&vec![0.0; nc * na], 0.0, [p; 2], 0.0, &mut from_neighbours);
        let neighbours = from_neighbours.iter().sum::<f64>() / (nc * na) as f64;
        // The chamber pressure's opening at the chamber end of the gap.
        let chamber = inf.chamber[..nc].iter().sum::<f64>() * p / nc as f64;
        [mean, u[mid], u[mid + nc / 2], neighbours, chamber]
    };
    let (a, b) = (response(&own), response(&gmsh));
    eprintln!(
        "own sector: {} dofs in {:.1} s, Gmsh: {} dofs; mean opening {:.3e} / {:.3e} m, \
         outwards {:.3e} / {:.3e}, towards the shaft {:.3e} / {:.3e}, from the neighbours \
         {:.3e} / {:.3e}, from the chamber at its end of the gap {:.3e} / {:.3e}",
        own.dofs,
        own.build_seconds,
        gmsh.dofs,
        a[0],
        b[0],
        a[1],
        b[1],
        a[2],
        b[2],
        a[3],
        b[3],
        a[4],
        b[4]
    );
    for (k, what) in ["mean", "outwards", "towards the shaft"].iter().enumerate() {
        assert!(
            (a[k] / b[k] - 1.0).abs() < 0.03,
            "{what}: {} vs {}",
            a[k],
            b[k]
        );
    }
    assert!(
        (a[3] / b[3] - 1.0).abs() < 0.05,
        "neighbours: {} vs {}",
        a[3],
        b[3]
    );
    // Here the bodies differ most: the chamber pressure acts on 35 mm of bore below the gap
    // in the own mesh (through bores), on 25 mm and the floor in the Gmsh one.
    assert!(
        (a[4] / b[4] - 1.0).abs() < 0.2,
        "chamber: {} vs {}",
        a[4],
        b[4]
    );
}
