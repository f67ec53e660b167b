//! The FMUs that `./build-fmu` wrote, loaded and stepped by the `fmi` crate (version 0.8).
//! `./run-tests` builds them first; set `PISTONGAP_FMU_DIR` to test FMUs elsewhere.

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as Common2};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::{CoSimulation as _, Common as Common3, Fmi3Model as _, GetSet as _};
use fmi::traits::FmiImport;
use std::path::PathBuf;

/// The built FMU, or `None` (the test is skipped with a message) when it has not been built
/// and `PISTONGAP_FMU_DIR` does not ask for it: a bare `cargo test --workspace` on a clean
/// clone passes. With `PISTONGAP_FMU_DIR` set (as `./run-tests` does) a missing FMU fails.
fn fmu(name: &str) -> Option<PathBuf> {
    let asked = std::env::var("PISTONGAP_FMU_DIR").ok();
    let dir = asked
        .clone()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../out"));
    let path = dir.join(name);
    if path.exists() {
        return Some(path);
    }
    assert!(
        asked.is_none(),
        "{} not found: run ./build-fmu first",
        path.display()
    );
    eprintln!(
        "skipped: {} not found; run ./build-fmu to build the FMUs",
        path.display()
    );
    None
}

/// The value reference of the FMI 2.0 variable `name`.
fn value_reference(md: &fmi::fmi2::schema::Fmi2ModelDescription, name: &str) -> u32 {
    md.model_variables
        .variables
        .iter()
        .find(|v| v.name == name)
        .unwrap()
        .value_reference
}

#[test]
fn fmi2_fmu_loads_and_steps_in_the_fmi_crate() {
    let Some(path) = fmu("PistonGap.fmu") else {
        return;
    };
    let import: Fmi2Import = fmi::import::from_path(path).unwrap();
    let md = import.model_description();
    assert_eq!(md.fmi_version, "2.0");
    let find = |n: &str| value_reference(md, n);
    let (q, p_dc, n_circ, n_axial) = (
        find("Q_leak"),
        find("p_DC"),
        find("n_circ"),
        find("n_axial"),
    );
    let mut cs = import.instantiate_cs("fmi-crate", false, true).unwrap();
    cs.set_integer(&[n_circ, n_axial], &[24, 12]).unwrap();
    cs.set_real(&[p_dc], &[300e5]).unwrap();
    cs.setup_experiment(None, 0.0, None).unwrap();
    Common2::enter_initialization_mode(&mut cs).unwrap();
    Common2::exit_initialization_mode(&mut cs).unwrap();
    let h = 1e-4;
    let mut leak = [0.0];
    for k in 0..10 {
        cs.do_step(k as f64 * h, h, true).unwrap();
        cs.get_real(&[q], &mut leak).unwrap();
        assert!(leak[0].is_finite() && leak[0] > 0.0, "Q_leak {}", leak[0]);
    }
    // A NaN input is refused.
    assert!(cs.set_real(&[p_dc], &[f64::NAN]).is_err());
    Common2::terminate(&mut cs).unwrap();
}

/// fmi-schema 0.8 reads the base-unit exponents of kelvin and ampere as `k` and `a`, while
/// FMI 3.0 (§2.4.3, like 2.0) spells them `K` and `A`, so it refuses the correct
/// modelDescription of PistonGap (which has kelvin). This copy differs from the built FMU only
/// in that spelling, so that the rest of the import can be tested.
fn with_lowercase_kelvin(path: &std::path::Path) -> PathBuf {
    use std::io::{Read, Write};
    let mut archive = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    let stem = path.file_stem().unwrap().to_string_lossy();
    let out = std::env::temp_dir().join(format!("{stem}-{}.fmu", std::process::id()));
    let mut writer = zip::ZipWriter::new(std::fs::File::create(&out).unwrap());
    for i in 0..archive.len() {
        let mut file = archive.by_index(i).unwrap();
        let name = file.name().unwrap().to_string();
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).unwrap();
        if name == "modelDescription.xml" {
            bytes = String::from_utf8(bytes)
                .unwrap()
                .replace(" K=\"", " k=\"")
                .into_bytes();
        }
        writer
            .start_file(name, zip::write::SimpleFileOptions::default())
            .unwrap();
        writer.write_all(&bytes).unwrap();
    }
    writer.finish().unwrap();
    out
}

#[test]
fn fmi3_fmu_loads_and_steps_in_the_fmi_crate() {
    let Some(path) = fmu("PistonGap-fmi3.fmu") else {
        return;
    };
    let import: Fmi3Import = fmi::import::from_path(with_lowercase_kelvin(&path)).unwrap();
    let md = import.model_description();
    assert_eq!(md.fmi_version, "3.0");
    let mut cs = import
        .instantiate_cs("fmi-crate-3", false, true, false, false, &[])
        .unwrap();
    Common3::enter_initialization_mode(&mut cs, None, 0.0, None).unwrap();
    Common3::exit_initialization_mode(&mut cs).unwrap();
    let h = 1e-4;
    let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
    for k in 0..3 {
        cs.do_step(
            k as f64 * h,
            h,
            true,
            &mut event,
            &mut terminate,
            &mut early,
            &mut last,
        )
        .unwrap();
        assert!(!event && !terminate && !early);
        assert!((last - (k + 1) as f64 * h).abs() < 1e-15);
    }
    let mut leak = [0.0f64];
    cs.get_float64(&[102], &mut leak).unwrap();
    assert!(leak[0].is_finite() && leak[0] > 0.0);
    Common3::terminate(&mut cs).unwrap();
}

#[test]
fn the_circuit_fmus_load_and_step_in_the_fmi_crate() {
    let (Some(v2), Some(v3)) = (
        fmu("PistonGapCircuit.fmu"),
        fmu("PistonGapCircuit-fmi3.fmu"),
    ) else {
        return;
    };
    // FMI 2.0: 140 l/min into the line; its pressure rises from the start towards where
    // the load orifice passes the flow.
    let import: Fmi2Import = fmi::import::from_path(v2).unwrap();
    let find = |n: &str| value_reference(import.model_description(), n);
    let (q_in, p_hp) = (find("Q_in_1"), find("p_HP"));
    let mut cs = import.instantiate_cs("circuit", false, true).unwrap();
    cs.setup_experiment(None, 0.0, None).unwrap();
    Common2::enter_initialization_mode(&mut cs).unwrap();
    cs.set_real(&[q_in], &[140.0 / 6e4]).unwrap();
    Common2::exit_initialization_mode(&mut cs).unwrap();
    let (mut p, mut last) = ([0.0], 0.0);
    for k in 0..20 {
        cs.do_step(k as f64 * 1e-3, 1e-3, true).unwrap();
        cs.get_real(&[p_hp], &mut p).unwrap();
        assert!(p[0] > last && p[0] < 330e5, "p_HP {}", p[0]);
        last = p[0];
    }
    assert!(cs.set_real(&[q_in], &[f64::NAN]).is_err());
    Common2::terminate(&mut cs).unwrap();
    // FMI 3.0: the same library under the circuit's instantiation token.
    let import: Fmi3Import = fmi::import::from_path(with_lowercase_kelvin(&v3)).unwrap();
    let mut cs = import
        .instantiate_cs("circuit-3", false, true, false, false, &[])
        .unwrap();
    Common3::enter_initialization_mode(&mut cs, None, 0.0, None).unwrap();
    Common3::exit_initialization_mode(&mut cs).unwrap();
    let (mut event, mut terminate, mut early, mut t) = (false, false, false, 0.0);
    cs.do_step(
        0.0,
        1e-3,
        true,
        &mut event,
        &mut terminate,
        &mut early,
        &mut t,
    )
    .unwrap();
    let mut p = [0.0f64];
    cs.get_float64(&[p_hp], &mut p).unwrap();
    assert!(p[0].is_finite() && p[0] > 0.0);
    Common3::terminate(&mut cs).unwrap();
}
