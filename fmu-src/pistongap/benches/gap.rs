//! Benchmarks of the gap model (a bench binary, not a timed test):
//!
//!   cargo bench -p pistongap --bench gap [-- --quick]
//!
//! 1. One pressure solve (assembly, factorisation, cavitation active set) at a reference state
//!    (eccentric, tilted piston, 320 bar, spinning and sliding, cavitating) on grids from
//!    35 x 25 to 280 x 200 cells: how the cost grows with the grid.
//! 2. One revolution of the reference pump (2500 rpm, 320/1 bar, 14°, ideal valve plate):
//!    wall time on one core, work counters, peak memory of the process.

use pistongap::Vec4;
use pistongap::film::Film;
use pistongap::grid::GapGrid;
use pistongap::kinematics::ideal_valve_plate;
use pistongap::reynolds::{CellProperties, FlowConditions, ReynoldsSolver};
use pistongap::{Inputs, Parameters, PistonGapModel};
use std::f64::consts::PI;
use std::time::Instant;

fn valve_plate(phi: f64) -> f64 {
    ideal_valve_plate(phi, 1e5, 320e5, 20f64.to_radians())
}

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kib| kib / 1024.0)
}

fn pressure_solves(quick: bool) {
    println!(
        "| grid | cells | nnz(L) | cavitated | solve (assembly + factorisation + active set) | per cell |"
    );
    println!("|---|---|---|---|---|---|");
    let grids: &[(usize, usize)] = if quick {
        &[(35, 25), (70, 50)]
    } else {
        &[(35, 25), (70, 50), (140, 100), (280, 200)]
    };
    for &(nx, ny) in grids {
        let grid = GapGrid::new(nx, ny, 9.732e-3, 34.1e-3);
        let film = Film::rigid(&grid, 20e-6, &Vec4::new(-6e-6, 17e-6, 4e-6, -18e-6));
        let props = CellProperties::uniform(&grid, 0.0185, 871.0);
        let cond = FlowConditions {
            u: 2.55,
            v: -2.0,
            p_dc: 321e5,
            p_case: 1e5,
            h_min: 1e-7,
            p_cav: Some(0.2e5),
        };
        let mut solver = ReynoldsSolver::new(&grid).unwrap();
        let mut p = vec![1e5; grid.len()];
        // A cold solve first (finds the active set), then timed warm ones on a new operator each.
        solver.prepare(&grid, &film, &props, &cond);
        let stats = solver.solve(&Vec4::zeros(), &mut p).unwrap();
        let reps = (200_000 / grid.len()).clamp(3, 200);
        let t = Instant::now();
        for _ in 0..reps {
            solver.prepare(&grid, &film, &props, &cond);
            solver.solve(&Vec4::zeros(), &mut p).unwrap();
        }
        let dt = t.elapsed().as_secs_f64() / reps as f64;
        println!(
            "| {nx} x {ny} | {} | {} | {} | {:.3} ms | {:.0} ns |",
            grid.len(),
            solver.nnz().1,
            stats.cavitated,
            dt * 1e3,
            dt * 1e9 / grid.len() as f64
        );
    }
}

fn revolution(n_circ: usize, n_axial: usize, angle_step_deg: f64) {
    let mut params = Parameters::default();
    params.numerics.n_circ = n_circ;
    params.numerics.n_axial = n_axial;
    params.numerics.angle_step = angle_step_deg.to_radians();
    let mut model = PistonGapModel::new(params).unwrap();
    let omega = 2500.0 * PI / 30.0;
    let beta = 14f64.to_radians();
    let inputs = |phi: f64| Inputs {
        shaft_speed: omega,
        p_dc: valve_plate(phi),
        swash_angle: beta,
    };
    model.initialize(&inputs(0.0)).unwrap();
    let h = 1f64.to_radians() / omega;
    let t = Instant::now();
    let (mut q, mut p) = (0.0, 0.0);
    for _ in 0..360 {
        let phi = model.state().phi;
        model.do_step(h, &inputs(phi)).unwrap();
        q += model.outputs().q_leak_mean / 360.0;
        p += model.outputs().p_loss_mean / 360.0;
    }
    let wall = t.elapsed().as_secs_f64();
    let c = model.counters;
    println!(
        "| {n_circ} x {n_axial} | {angle_step_deg}° | {wall:.2} s | {} | {:.2} | {:.1} | {:.2} | {} | {:.4} l/min | {:.1} W |",
        c.steps,
        c.newton_iterations as f64 / c.balances as f64,
        c.pressure_solves as f64 / c.balances as f64,
        c.factorizations as f64 / c.balances as f64,
        c.unconverged_balances,
        q * 6e4,
        p
    );
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    println!("## One revolution of the reference pump (one core)\n");
    println!(
        "| grid | angle step | wall time | internal steps | Newton it./balance | solves/balance | factorisations/balance | unconverged | mean leakage | mean power loss |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    revolution(35, 25, 0.25);
    revolution(70, 50, 0.25);
    let reference_peak = peak_rss_mib();
    if !quick {
        revolution(70, 50, 0.1);
        revolution(140, 100, 0.25);
    }
    println!(
        "\npeak resident memory of the process after the 70 x 50 revolution: {reference_peak:.1} MiB"
    );
    println!("\n## Pressure solve at the reference state\n");
    pressure_solves(quick);
    println!(
        "\npeak resident memory of the process at the end: {:.1} MiB",
        peak_rss_mib()
    );
}
