//! Golden regression of the full model (validation.md, "How to hold them"): one revolution of
//! the reference pump at 35 × 25 cells with the direct pressure solver, outputs every 10°,
//! against `tests/golden/reference_35x25.json`. A result that changes on purpose is re-blessed
//! with `PISTONGAP_BLESS=1 cargo test -p pistongap --test golden` and the change is said in
//! the commit and the issue note; any other change fails here.

use pistongap::model::Outputs;
use pistongap::params::PressureSolverKind;
use pistongap::{Inputs, Parameters, PistonGapModel};

const FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/golden/reference_35x25.json"
);

fn revolution() -> Vec<Outputs> {
    let mut params = Parameters::default();
    params.numerics.n_circ = 35;
    params.numerics.n_axial = 25;
    params.numerics.pressure_solver = PressureSolverKind::Direct;
    let mut m = PistonGapModel::new(params).unwrap();
    let inputs = Inputs::reference_pump;
    let omega = inputs(0.0).shaft_speed;
    m.initialize(&inputs(0.0)).unwrap();
    let step = 10f64.to_radians();
    let mut out = vec![*m.outputs()];
    for k in 0..36 {
        m.do_step(step / omega, &inputs((k as f64 + 0.5) * step))
            .unwrap();
        out.push(*m.outputs());
    }
    out
}

#[test]
fn reference_revolution_matches_the_golden_file() {
    let now = revolution();
    if std::env::var_os("PISTONGAP_BLESS").is_some() {
        std::fs::write(FILE, serde_json::to_string_pretty(&now).unwrap()).unwrap();
        eprintln!("blessed {FILE}");
        return;
    }
    // The outputs the file holds (an output added later is not part of the regression).
    let golden: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(FILE).expect("golden file")).unwrap();
    assert_eq!(golden.len(), now.len());
    let mut worst = (0.0, String::new());
    for (k, (gv, n)) in golden.iter().zip(&now).enumerate() {
        let nv = serde_json::to_value(n).unwrap();
        for (name, a) in gv.as_object().unwrap() {
            let floor = match name.as_str() {
                "balance_residual" => continue, // within the Newton tolerance, not a result
                "e_dc_x" | "e_dc_y" | "e_case_x" | "e_case_y" | "h_min_film" => 1e-9,
                _ => 0.0,
            };
            // A number, or an array of them (the sensors).
            let numbers = |v: &serde_json::Value| -> Vec<f64> {
                match v.as_array() {
                    Some(items) => items.iter().map(|x| x.as_f64().unwrap()).collect(),
                    None => vec![v.as_f64().unwrap()],
                }
            };
            let (a, b) = (numbers(a), numbers(&nv[name]));
            assert_eq!(a.len(), b.len(), "{name}");
            for (&a, &b) in a.iter().zip(&b) {
                // Relative to the value, with a floor for quantities that pass through zero.
                let scale = a.abs().max(b.abs()).max(1e-9 * (1.0 + a.abs()));
                let err = ((a - b).abs() - floor).max(0.0) / scale;
                if err > worst.0 {
                    worst = (
                        err,
                        format!("{name} at sample {k}: golden {a:e}, now {b:e}"),
                    );
                }
            }
        }
    }
    eprintln!(
        "largest relative change against the golden file: {:.2e} ({})",
        worst.0, worst.1
    );
    assert!(worst.0 < 1e-6, "results changed: {}", worst.1);
}
