//! The thesis' ch. 5 patch analysis over a revolution of the standard model (Fig. 5.7):
//! every `every` degrees, each patch of collapsed film resolved on refined cells with the
//! half-space, its offset lowered until it carries the patch's load or collapses.
//!
//! ```text
//! cargo run --release -p pistongap --example hd_patches -- [out.csv] [n_circ n_axial] [levels] [every_deg] [deformed|rigid] [threshold]
//! ```
//!
//! `deformed`: the standard model with the held tube and piston elastic and the iterative
//! correction (the thesis' standard model for ch. 5), else the rigid one with the linear
//! correction (the FMU's default).
//!
//! Writes per patch: shaft angle, cells, cells with correction stress, the required load,
//! what the refined film carries, the share, the smallest refined film, the offset, and whether
//! the refined pressure settled (and in how many Newton iterations), and the leaves of the
//! patch's adaptive levels.
//! `example-systems/hd/plot_patches.py` draws it.

use pistongap::fluid::Fluid;
use pistongap::hd::analysis::{analyse, surface_speed};
use pistongap::{Inputs, Parameters, PistonGapModel};
use std::io::Write;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let out = a
        .first()
        .cloned()
        .unwrap_or_else(|| "hd_patches.csv".into());
    let arg = |k: usize, default: f64| a.get(k).map_or(default, |v| v.parse().expect("a number"));
    let (nc, na) = (arg(1, 35.0) as usize, arg(2, 25.0) as usize);
    let (levels, every) = (arg(3, 3.0) as usize, arg(4, 10.0));
    let mut params = Parameters::default();
    params.numerics.n_circ = nc;
    params.numerics.n_axial = na;
    params.hd.threshold = arg(6, params.hd.threshold);
    if a.get(5).is_some_and(|v| v == "deformed") {
        params.deformation.enabled = true;
        params.contact.method = pistongap::params::CorrectionMethod::Iterative;
    }
    let fluid = Fluid::new(params.fluid);
    let mut model = PistonGapModel::new(params).expect("parameters");
    let inputs = Inputs::reference_pump;
    model.initialize(&inputs(0.0)).expect("start");
    let h = 1f64.to_radians() / inputs(0.0).shaft_speed;
    let mut csv = std::fs::File::create(&out).expect("the CSV");
    writeln!(
        csv,
        "shaft_angle_deg,cells,stressed_cells,required_N,carried_N,share,smallest_film_m,offset_m,converged,sweeps,refined_cells"
    )
    .unwrap();
    let started = std::time::Instant::now();
    let (mut count, mut carried) = (0, 0);
    for step in 1..=360 {
        let phi = model.state().phi;
        model.do_step(h, &inputs(phi)).expect("a step");
        if step % (every as usize).max(1) != 0 {
            continue;
        }
        let phi = model.state().phi;
        let speed = surface_speed(&params.geometry, phi, &inputs(phi));
        let fields = model.fields();
        for r in analyse(&fields, &params, &fluid, speed, levels) {
            count += 1;
            carried += usize::from(r.share >= 1.0);
            writeln!(
                csv,
                "{:.3},{},{},{:.6e},{:.6e},{:.6},{:.6e},{:.6e},{},{},{}",
                phi.to_degrees(),
                r.cells,
                r.seeds,
                r.required,
                r.carried,
                r.share,
                r.smallest_film,
                r.offset,
                r.converged,
                r.sweeps,
                r.refined_cells
            )
            .unwrap();
        }
    }
    println!(
        "{count} patches over a revolution ({nc} x {na} cells, {levels} levels at U_h {}, every {every}°): {carried} carry their load; {:.1} s; wrote {out}",
        params.hd.threshold,
        started.elapsed().as_secs_f64()
    );
}
