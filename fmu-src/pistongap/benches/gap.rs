//! Benchmarks of the gap model (a bench binary, not a timed test):
//!
//!   cargo bench -p pistongap --bench gap [-- --quick]
//!
//! 1. One pressure solve (assembly, factorisation, cavitation active set) at a reference state
//!    (eccentric, tilted piston, 320 bar, spinning and sliding, cavitating) on grids from
//!    35 x 25 to 280 x 200 cells: how the cost grows with the grid.
//! 2. One revolution of the reference pump (2500 rpm, 320/1 bar, 14°, ideal valve plate):
//!    wall time on one core, work counters, peak memory of the process.
//!
//! Single studies instead: `--tolerances` (multigrid tolerance against the outputs, 70 × 50),
//! `--cavitation` (floor against mass-conserving, 35 × 25), `--deformation`, `--influence`,
//! `--compressibility`, `--fine-revolutions`, `--contact [--grid NxM]` (correction methods,
//! supports and balance solvers), `--heat [--grid NxM] [--deformation-on]` (the film's
//! energy, the solids' update, the settled operating point; rigid or with the held tube);
//! `--shared [--grid NxM]` (nine block-sector instances in one process: memory);
//! `--chamber [--grid NxM]` (the built-up chamber against the ideal valve plate, and the
//! circuit's own cost); `--hd [--grid NxM]` (the integrated HD model against the standard one,
//! rigid surfaces, one to five levels); `--isa [--grid NxM]` (the hot loops for the baseline
//! and for AVX2, alternately in one process); `--steps [--grid NxM] [--ramped]` (fixed and
//! adaptive internal steps against the limit of fine steps, the chamber pressure held over
//! each communication step or along its derivative); `--grid-cost [--grid NxM] [--ramped]`
//! (the rigid and the deformed revolution on each grid, the chamber pressure held and also
//! ramped); `--solves-only [--grid NxM]`, `--revolutions-only`.
//!
//! `--docs docs/performance.md` also writes the run's report into that document's section of
//! the study (`<!-- bench:NAME -->` … `<!-- /bench:NAME -->`), so the tables there are what
//! the benchmark measured.

use faer::Mat;
use faer::prelude::Solve;
use faer::sparse::{SparseColMat, Triplet};
use pistongap::Vec4;
use pistongap::film::multigrid::{FivePoint, MgStats, Multigrid};
use pistongap::film::reynolds::{PressureSolver, ReynoldsSolver, SolveStats, reference_state};
use pistongap::params::PressureSolverKind;
use pistongap::{Inputs, Parameters, PistonGapModel};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

thread_local! {
    /// What the studies printed, for `--docs`.
    static REPORT: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

/// Prints a line of the report and keeps it for `--docs`.
macro_rules! out {
    ($($t:tt)*) => {{
        let line = format!($($t)*);
        println!("{line}");
        REPORT.with(|r| {
            let mut r = r.borrow_mut();
            r.push_str(&line);
            r.push('\n');
        });
    }};
}

/// The system allocator, counting the bytes it holds and their peak (an instance's memory,
/// apart from the process's).
struct Counting;

static HEAP_HELD: AtomicUsize = AtomicUsize::new(0);
static HEAP_PEAK: AtomicUsize = AtomicUsize::new(0);

impl Counting {
    fn grew(size: usize) {
        let held = HEAP_HELD.fetch_add(size, Ordering::Relaxed) + size;
        HEAP_PEAK.fetch_max(held, Ordering::Relaxed);
    }
}

// SAFETY: every call is the system allocator's; the counters do not touch the memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as `System.alloc`, with the caller's layout.
        let ptr = unsafe { System.alloc(layout) };
        if !ptr.is_null() {
            Self::grew(layout.size());
        }
        ptr
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by this allocator with `layout`.
        unsafe { System.dealloc(ptr, layout) };
        HEAP_HELD.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: `ptr` was allocated by this allocator with `layout`.
        let new = unsafe { System.realloc(ptr, layout, new_size) };
        if !new.is_null() {
            HEAP_HELD.fetch_sub(layout.size(), Ordering::Relaxed);
            Self::grew(new_size);
        }
        new
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The heap held now, and the peak since the last call (which starts the next from now).
fn heap_held_and_peak() -> (usize, usize) {
    let held = HEAP_HELD.load(Ordering::Relaxed);
    (held, HEAP_PEAK.swap(held, Ordering::Relaxed))
}

fn peak_rss_mib() -> f64 {
    status_mib("VmHWM:")
}

/// A memory figure of the process's status, MiB.
fn status_mib(field: &str) -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(field))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kib| kib / 1024.0)
}

/// Nine instances of the block-sector model in one process (a pump's pistons): the resident
/// memory after one and after nine, each initialised and one degree stepped.
fn shared_memory((nc, na): (usize, usize)) {
    use pistongap::params::BushingSupport;
    let mut p = Parameters::default();
    p.numerics.n_circ = nc;
    p.numerics.n_axial = na;
    p.deformation.enabled = true;
    p.deformation.bushing_support = BushingSupport::BlockSector;
    let before = status_mib("VmRSS:");
    let (heap_before, _) = heap_held_and_peak();
    let inputs = Inputs::reference_pump;
    let h = 1f64.to_radians() / inputs(0.0).shaft_speed;
    let mut models = Vec::new();
    let mut rows = Vec::new();
    for k in 1..=9 {
        let t = Instant::now();
        let mut m = PistonGapModel::new(p).unwrap();
        m.initialize(&inputs(0.0)).unwrap();
        m.do_step(h, &inputs(h)).unwrap();
        models.push(m);
        let heap = heap_held_and_peak().0.saturating_sub(heap_before);
        let rss = status_mib("VmRSS:") - before;
        rows.push((k, t.elapsed().as_secs_f64(), rss, heap as f64 / 1048576.0));
    }
    out!(
        "| grid | instances | build, initialise, one step | resident memory of the instances | heap they hold |"
    );
    out!("|---|---|---|---|---|");
    for (k, wall, rss, heap) in rows {
        out!("| {nc} x {na} | {k} | {wall:.2} s | {rss:.0} MiB | {heap:.1} MiB |");
    }
}

/// The map mode's cost against the full model's, side by side: a map made of the full model's
/// second revolution at 2 speeds × 2 high pressures on `grid` (the full revolutions timed),
/// then the map mode's revolution at a point between them, with 1° and 10° communication steps.
fn map_mode((nc, na): (usize, usize)) {
    use pistongap::map::{GapMap, MAP_COLUMNS, MAP_HEADER};
    use pistongap::motion::kinematics::ideal_valve_plate;
    use pistongap::params::ModelMode;
    use std::f64::consts::PI;
    let mut p = Parameters::default();
    p.numerics.n_circ = nc;
    p.numerics.n_axial = na;
    let inputs = |rpm: f64, bar: f64, phi: f64| Inputs {
        shaft_speed: rpm * PI / 30.0,
        p_dc: ideal_valve_plate(phi, 1e5, bar * 1e5, 20f64.to_radians()),
        p_hp: bar * 1e5,
        ..Inputs::default()
    };
    let mut text = format!("{MAP_HEADER}\n{}\n", MAP_COLUMNS.join(","));
    let mut full = Vec::new();
    for rpm in [1500.0, 3500.0] {
        for bar in [100.0, 320.0] {
            let mut m = PistonGapModel::new(p).unwrap();
            m.initialize(&inputs(rpm, bar, 0.0)).unwrap();
            let h = 1f64.to_radians() / (rpm * PI / 30.0);
            for revolution in 0..2 {
                let t = Instant::now();
                for _ in 0..360 {
                    let phi = m.state().phi;
                    m.do_step(h, &inputs(rpm, bar, phi)).unwrap();
                    let o = m.outputs();
                    let angle = o.shaft_angle.to_degrees().rem_euclid(360.0).round();
                    if revolution == 1 {
                        text += &format!(
                            "{rpm},{bar},14,{angle},{},{},{},{},{}\n",
                            o.f_friction, o.m_friction, o.q_leak, o.p_loss, o.p_loss_mech
                        );
                    }
                }
                if revolution == 1 {
                    full.push((rpm, bar, t.elapsed().as_secs_f64()));
                }
            }
        }
    }
    let map = GapMap::parse(&text).unwrap();
    let mut q = p;
    q.model_mode = ModelMode::Map;
    let (rpm, bar) = (2500.0, 200.0);
    let revolution = 60.0 / rpm;
    out!(
        "| model | operating point | communication step | wall time per revolution | times real time |"
    );
    out!("|---|---|---|---|---|");
    for (rpm, bar, wall) in full {
        out!(
            "| full, {nc} x {na} | {rpm} rpm, {bar} bar | 1° | {:.3} s | {:.3} |",
            wall,
            60.0 / rpm / wall
        );
    }
    for step_deg in [1.0, 10.0] {
        let mut m = PistonGapModel::new(q).unwrap();
        m.set_map(map.clone());
        m.initialize(&inputs(rpm, bar, 0.0)).unwrap();
        let h = f64::to_radians(step_deg) / (rpm * PI / 30.0);
        let steps = (360.0 / step_deg) as usize;
        let wall = time_per_call(1.0, || {
            for _ in 0..steps {
                let phi = m.state().phi;
                m.do_step(h, &inputs(rpm, bar, phi)).unwrap();
            }
        });
        out!(
            "| map | {rpm} rpm, {bar} bar | {step_deg}° | {:.1} µs | {:.0} |",
            wall * 1e6,
            revolution / wall
        );
    }
}

/// Seconds per call of `f`, over enough repetitions for about `budget` seconds.
fn time_per_call(budget: f64, mut f: impl FnMut()) -> f64 {
    let t = Instant::now();
    f();
    let once = t.elapsed().as_secs_f64().max(1e-7);
    let reps = ((budget / once) as usize).clamp(1, 1000);
    let t = Instant::now();
    for _ in 0..reps {
        f();
    }
    t.elapsed().as_secs_f64() / reps as f64
}

fn to_faer(a: &FivePoint) -> SparseColMat<usize, f64> {
    let t: Vec<_> = a
        .triplets()
        .into_iter()
        .map(|(r, c, v)| Triplet::new(r, c, v))
        .collect();
    SparseColMat::try_new_from_triplets(a.len(), a.len(), &t).unwrap()
}

/// Pressure solves at the reference state: the linear system of the final cavitated set by
/// faer's sparse LU, faer's sparse Cholesky and multigrid side by side at the same grid; and
/// the whole complementarity solve (cavitation boundary found anew) cold and warm.
fn pressure_solves(quick: bool, only: Option<(usize, usize)>) {
    out!(
        "| grid | cells | cavitated | sparse LU | Cholesky (numeric + solve) | multigrid (set-up + cycles) | MG cycles | MG work units | MG residual | LU / MG | MG ns per cell | complementarity solve: Cholesky | MG cold (active-set it., cycles, WU) | MG warm (cycles, WU) |"
    );
    out!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let grids: Vec<(usize, usize)> = match (only, quick) {
        (Some(g), _) => vec![g],
        (None, true) => vec![(35, 25), (70, 50), (140, 100)],
        (None, false) => vec![(35, 25), (70, 50), (140, 100), (280, 200), (560, 400)],
    };
    let e_dot = Vec4::zeros();
    let tol = 1e-10;
    for (nx, ny) in grids {
        let (grid, film, props, cond) = reference_state(nx, ny, 0.0);
        let n = grid.len();
        let mut direct = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
        let mut p = vec![1e5; n];
        direct.prepare(&grid, &film, &props, &cond);
        let stats = direct.solve(&e_dot, &mut p).unwrap();
        let (a, b) = direct.reduced_system(&e_dot);
        let budget = if quick { 0.3 } else { 1.5 };

        // 1. One linear system, three solvers.
        let a_faer = to_faer(&a);
        let rhs = Mat::from_fn(n, 1, |r, _| b[r]);
        let t_lu = time_per_call(budget, || {
            let lu = a_faer.sp_lu().unwrap();
            std::hint::black_box(lu.solve(&rhs));
        });
        let t_chol = time_per_call(budget, || {
            direct.prepare(&grid, &film, &props, &cond);
            direct.solve_linearized(&e_dot, &mut p).unwrap();
        });
        let mut mg_stats = MgStats::default();
        let mut x = vec![0.0; n];
        let mut mg = Multigrid::new(a.clone()).unwrap();
        let t_mg = time_per_call(budget, || {
            // The set-up for new operator values, as in a time step (storage reused).
            mg.rebuild(a.clone()).unwrap();
            x.iter_mut().for_each(|v| *v = 0.0);
            mg_stats = mg.solve(
                &b,
                &mut x,
                pistongap::film::multigrid::Stop::Residual(tol),
                100,
            );
        });

        // 2. The complementarity solve with multigrid, cold (uniform start, no cavitated
        //    cells) and warm (from the solution at a piston 0.5 % less eccentric).
        let mut mg = ReynoldsSolver::new(
            &grid,
            PressureSolver::Multigrid {
                stop: pistongap::film::multigrid::Stop::Residual(tol),
                gamma: 2,
            },
        )
        .unwrap();
        let mut cold = SolveStats::default();
        let t_cold = time_per_call(budget, || {
            let mut q = vec![1e5; n];
            mg.forget_active_set();
            mg.prepare(&grid, &film, &props, &cond);
            cold = mg.solve(&e_dot, &mut q).unwrap();
        });
        let (g2, f2, p2, c2) = reference_state(nx, ny, -0.005);
        let mut q0 = vec![1e5; n];
        mg.prepare(&g2, &f2, &p2, &c2);
        mg.solve(&e_dot, &mut q0).unwrap();
        let start = mg.active_set().to_vec();
        let mut warm = SolveStats::default();
        let t_warm = time_per_call(budget, || {
            let mut q = q0.clone();
            mg.set_active_set(&start);
            mg.prepare(&grid, &film, &props, &cond);
            warm = mg.solve(&e_dot, &mut q).unwrap();
        });
        let t_chol_full = time_per_call(budget, || {
            let mut q = vec![1e5; n];
            direct.forget_active_set();
            direct.prepare(&grid, &film, &props, &cond);
            direct.solve(&e_dot, &mut q).unwrap();
        });
        let ms = |t: f64| format!("{:.3} ms", t * 1e3);
        out!(
            "| {nx} x {ny} | {n} | {} | {} | {} | {} | {} | {:.1} | {:.1e} | {:.1} | {:.0} | {} | {} ({} PDAS it., {} cycles, {:.1} WU) | {} ({}, {:.1}) |",
            stats.cavitated,
            ms(t_lu),
            ms(t_chol),
            ms(t_mg),
            mg_stats.iterations,
            mg_stats.work_units,
            mg_stats.relative_residual,
            t_lu / t_mg,
            t_mg * 1e9 / n as f64,
            ms(t_chol_full),
            ms(t_cold),
            cold.iterations,
            cold.cycles,
            cold.work_units,
            ms(t_warm),
            warm.cycles,
            warm.work_units,
        );
    }
}

/// What one revolution of the reference pump gave.
struct Revolution {
    wall: f64,
    /// Revolution means: leakage m³/s, power loss W, |friction| N.
    q: f64,
    p: f64,
    friction: f64,
    /// Largest |friction| at the communication points, N.
    peak_friction: f64,
    /// Extremes over the communication points: smallest film, largest correction ratio,
    /// largest bore deformation.
    h_min: f64,
    ratio: f64,
    deformation: f64,
    /// Mean share of cavitated cells.
    cavitated: f64,
    /// Heap bytes the instance holds after the revolution, and its peak over its life.
    heap: (usize, usize),
    counters: pistongap::model::Counters,
}

/// One revolution in 1° communication steps at the reference point.
fn run_revolution(params: Parameters) -> Revolution {
    run_revolution_with(params, false)
}

/// [`run_revolution`], the chamber pressure held over each communication step or (`ramped`)
/// moved along its derivative over it (the valve plate's slope from the step's start to its
/// end, as an importer's input derivatives give it).
fn run_revolution_with(params: Parameters, ramped: bool) -> Revolution {
    let (heap_before, _) = heap_held_and_peak();
    let mut model = if params.deformation.enabled
        && params.deformation.bushing_support == pistongap::params::BushingSupport::Mesh
    {
        let msh = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../example-systems/geometry/block_sector.msh"
        ))
        .unwrap();
        PistonGapModel::with_bushing_mesh(params, &msh).unwrap()
    } else {
        PistonGapModel::new(params).unwrap()
    };
    let inputs = Inputs::reference_pump;
    let omega = inputs(0.0).shaft_speed;
    model.initialize(&inputs(0.0)).unwrap();
    let h = 1f64.to_radians() / omega;
    let t = Instant::now();
    let mut r = Revolution {
        wall: 0.0,
        q: 0.0,
        p: 0.0,
        friction: 0.0,
        peak_friction: 0.0,
        h_min: f64::INFINITY,
        ratio: 0.0,
        deformation: 0.0,
        cavitated: 0.0,
        heap: (0, 0),
        counters: Default::default(),
    };
    for _ in 0..360 {
        let phi = model.state().phi;
        let mut rates = Inputs::HELD;
        if ramped {
            rates.p_dc = (inputs(phi + omega * h).p_dc - inputs(phi).p_dc) / h;
        }
        model.do_step_ramped(h, &inputs(phi), &rates).unwrap();
        let o = model.outputs();
        r.q += o.q_leak_mean / 360.0;
        r.p += o.p_loss_mean / 360.0;
        r.friction += o.f_friction_mean.abs() / 360.0;
        r.peak_friction = r.peak_friction.max(o.f_friction.abs());
        r.h_min = r.h_min.min(o.h_min_film);
        r.ratio = r.ratio.max(o.f_correction_ratio);
        r.deformation = r.deformation.max(o.deformation_max);
        let cavitated = &model.state().cavitated;
        r.cavitated +=
            cavitated.iter().filter(|c| **c).count() as f64 / cavitated.len() as f64 / 360.0;
    }
    r.wall = t.elapsed().as_secs_f64();
    r.counters = model.counters;
    let (held, peak) = heap_held_and_peak();
    r.heap = (
        held.saturating_sub(heap_before),
        peak.saturating_sub(heap_before),
    );
    r
}

fn revolution(n_circ: usize, n_axial: usize, angle_step_deg: f64, solver: PressureSolverKind) {
    revolution_with(n_circ, n_axial, angle_step_deg, solver, true);
}

fn revolution_with(
    n_circ: usize,
    n_axial: usize,
    angle_step_deg: f64,
    solver: PressureSolverKind,
    compressibility: bool,
) {
    let mut params = Parameters::default();
    params.terms.compressibility = compressibility;
    params.numerics.pressure_solver = solver;
    params.numerics.n_circ = n_circ;
    params.numerics.n_axial = n_axial;
    params.numerics.angle_step = angle_step_deg.to_radians();
    let r = run_revolution(params);
    let c = r.counters;
    out!(
        "| {n_circ} x {n_axial} | {solver:?}{} | {angle_step_deg}° | {:.2} s | {} | {:.2} | {:.1} | {:.2} | {:.1} | {:.1} | {:.1} | {} | {} | {:.5} l/min | {:.2} W |",
        if compressibility {
            ""
        } else {
            ", incompressible"
        },
        r.wall,
        c.steps,
        c.newton_iterations as f64 / c.balances as f64,
        c.pressure_solves as f64 / c.balances as f64,
        c.factorizations as f64 / c.balances as f64,
        c.cycles as f64 / c.pressure_solves as f64,
        c.work_units / c.pressure_solves as f64,
        c.warm_work_units / c.balances as f64,
        c.fallbacks,
        c.unconverged_balances,
        r.q * 6e4,
        r.p
    );
}

/// The reference revolution with each time-stepping setting, against the limit of ever finer
/// steps (0.025° everywhere, second order: within 0.04 % of 0.0125° and of explicit Euler at
/// 0.025°): internal steps, solves and the outputs' deviation; and the held tube's deformed
/// revolution with the fixed and the adaptive default.
fn time_steps((n_circ, n_axial): (usize, usize), ramped: bool) {
    use pistongap::params::{AxisScheme, CorrectionMethod, TimeStepping};
    let inputs = if ramped {
        ", the chamber pressure along its derivative"
    } else {
        ""
    };
    out!(
        "\n#### {n_circ} × {n_axial}{inputs}\n\n| model | time stepping | `reuse_jacobian` | wall time | internal steps | balances | solves/balance | Jacobians built/balance | coupling it./step | mean leakage | mean power loss | peak friction | leakage, loss, peak friction against the limit |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let fixed = |angle: f64, dead_centre: f64, reuse: bool| {
        move |p: &mut Parameters| {
            p.numerics.time_stepping = TimeStepping::Fixed;
            p.numerics.angle_step = angle.to_radians();
            p.numerics.angle_step_dead_centre = dead_centre.to_radians();
            p.numerics.reuse_jacobian = reuse;
        }
    };
    // Uniform fixed steps, the axis by Adams–Bashforth.
    let fixed_second_order = |angle: f64| {
        move |p: &mut Parameters| {
            fixed(angle, angle, true)(p);
            p.numerics.dead_centre_zone = 0.0;
            p.numerics.axis_scheme = AxisScheme::AdamsBashforth;
        }
    };
    let adaptive = |tol: f64| {
        move |p: &mut Parameters| {
            p.numerics.time_stepping = TimeStepping::Adaptive;
            p.numerics.step_tol = tol;
        }
    };
    let held_tube = |p: &mut Parameters| {
        p.deformation.enabled = true;
        p.contact.method = CorrectionMethod::Linear;
    };
    // Adams–Bashforth at a fixed step: the adaptive steps held at one length.
    let second_order = |angle: f64| {
        move |p: &mut Parameters| {
            let a = angle.to_radians();
            p.numerics.time_stepping = TimeStepping::Adaptive;
            (p.numerics.angle_step, p.numerics.angle_step_dead_centre) = (a, a);
            (p.numerics.angle_step_min, p.numerics.angle_step_max) = (a, a);
        }
    };
    type Setting<'a> = (&'a str, &'a str, &'a dyn Fn(&mut Parameters));
    let runs: [Setting; 15] = [
        (
            "rigid",
            "0.025° everywhere, second order (the limit)",
            &second_order(0.025),
        ),
        ("rigid", "fixed 0.1°", &fixed(0.1, 0.1, false)),
        ("rigid", "fixed 0.25° / 0.1°", &fixed(0.25, 0.1, false)),
        (
            "rigid",
            "fixed 0.25° / 0.1° (default)",
            &fixed(0.25, 0.1, true),
        ),
        (
            "rigid",
            "fixed 0.25°, Adams–Bashforth",
            &fixed_second_order(0.25),
        ),
        (
            "rigid",
            "fixed 0.5°, Adams–Bashforth",
            &fixed_second_order(0.5),
        ),
        ("rigid", "adaptive, 3 nm", &adaptive(3e-9)),
        ("rigid", "adaptive, 1 nm", &adaptive(1e-9)),
        ("rigid", "adaptive, 0.5 nm", &adaptive(0.5e-9)),
        ("rigid", "adaptive, 0.3 nm", &adaptive(3e-10)),
        ("held tube, linear", "fixed 0.25° / 0.1°", &|p| {
            fixed(0.25, 0.1, false)(p);
            held_tube(p);
        }),
        ("held tube, linear", "fixed 0.25° / 0.1°", &|p| {
            fixed(0.25, 0.1, true)(p);
            held_tube(p);
        }),
        (
            "held tube, linear",
            "fixed 0.5°, Adams–Bashforth",
            &|p| {
                fixed_second_order(0.5)(p);
                held_tube(p);
            },
        ),
        ("held tube, linear", "adaptive, 1 nm", &|p| {
            adaptive(1e-9)(p);
            held_tube(p);
        }),
        ("held tube, linear", "adaptive, 0.5 nm", &|p| {
            adaptive(0.5e-9)(p);
            held_tube(p);
        }),
    ];
    let mut reference: Option<[f64; 3]> = None;
    for (model, stepping, set) in runs {
        let mut params = Parameters::default();
        params.numerics.n_circ = n_circ;
        params.numerics.n_axial = n_axial;
        set(&mut params);
        let r = run_revolution_with(params, ramped);
        let c = r.counters;
        let values = [r.q, r.p, r.peak_friction];
        let against = match (model, reference) {
            ("rigid", Some(reference)) => {
                let d = [0, 1, 2].map(|k| 100.0 * (values[k] / reference[k] - 1.0));
                format!("{:+.3} %, {:+.3} %, {:+.3} %", d[0], d[1], d[2])
            }
            ("rigid", None) => {
                reference = Some(values);
                "–".into()
            }
            _ => "–".into(),
        };
        out!(
            "| {model} | {stepping} | {} | {:.2} s | {} | {} | {:.2} | {:.3} | {:.2} | {:.5} l/min | {:.2} W | {:.3} N | {against} |",
            if params.numerics.reuse_jacobian {
                "on"
            } else {
                "off"
            },
            r.wall,
            c.steps,
            c.balances,
            c.pressure_solves as f64 / c.balances as f64,
            c.jacobians as f64 / c.balances as f64,
            c.deformation_iterations as f64 / c.steps as f64,
            r.q * 6e4,
            r.p,
            r.peak_friction,
        );
    }
}

/// The reference revolution at 70 × 50 with the multigrid tolerance swept, against the
/// direct solver: what the tolerance buys in the outputs, and the warm solves' work.
fn tolerances() {
    use pistongap::params::PressureStop::{Error, Residual};
    out!(
        "| pressure solver | stop | `pressure_tol` | `newton_tol` | wall time | mean leakage | mean power loss | mean friction | work units of the warm first solve | work units per solve |"
    );
    out!("|---|---|---|---|---|---|---|---|---|---|");
    let runs = [
        (PressureSolverKind::Direct, Residual, 0.0f64, 0.01),
        (PressureSolverKind::Direct, Residual, 0.0, 0.001),
        (PressureSolverKind::Multigrid, Residual, 1e-9, 0.01),
        (PressureSolverKind::Multigrid, Residual, 1e-7, 0.01),
        (PressureSolverKind::Multigrid, Residual, 1e-6, 0.01),
        (PressureSolverKind::Multigrid, Error, 1e-6, 0.01),
        (PressureSolverKind::Multigrid, Error, 1e-5, 0.01),
        (PressureSolverKind::Multigrid, Error, 1e-5, 0.001),
        (PressureSolverKind::Multigrid, Error, 1e-4, 0.01),
    ];
    for (solver, stop, tol, newton_tol) in runs {
        let mut params = Parameters::default();
        params.numerics.pressure_solver = solver;
        params.numerics.pressure_stop = stop;
        params.numerics.pressure_tol = tol.max(1e-14);
        params.numerics.newton_tol = newton_tol;
        let r = run_revolution(params);
        let c = r.counters;
        let [stop, tol, warm, per_solve] = match solver {
            PressureSolverKind::Direct => ["–".to_string(), "–".into(), "–".into(), "–".into()],
            _ => [
                format!("{stop:?}"),
                format!("{tol:.0e}"),
                format!("{:.1}", c.warm_work_units / c.balances as f64),
                format!("{:.1}", c.work_units / c.pressure_solves as f64),
            ],
        };
        out!(
            "| {solver:?} | {stop} | {tol} | {newton_tol} | {:.2} s | {:.7} l/min | {:.5} W | {:.5} N | {warm} | {per_solve} |",
            r.wall,
            r.q * 6e4,
            r.p,
            r.friction,
        );
    }
}

/// The block sector meshed by the program (three densities) and by Gmsh: influence-matrix
/// build and the response to 300 bar over the gap and in the neighbouring bores (24 × 12
/// surface cells; no cache).
fn sector_meshes() {
    use pistongap::solids::block_mesh::BlockSector;
    use pistongap::solids::fe::Material;
    use pistongap::solids::mesh_influence::{MeshInfluence, MeshModel};
    out!(
        "| mesh | cells around, layers (reference / neighbours), along the bushing, below | dofs | build | mean opening | outwards (mid-length) | towards the shaft | from 300 bar in the neighbours (mean) | from 300 bar in the chamber (mean at the gap's chamber end) | peak RSS so far |"
    );
    out!("|---|---|---|---|---|---|---|---|---|---|");
    let (nc, na, p) = (24, 12, 300e5);
    let model = MeshModel {
        axis: [42.08e-3, 0.0],
        held: &["support", "cut"],
        material: Material { e: 210e9, nu: 0.3 },
        n_circ: nc,
        n_axial: na,
        tol: 0.0,
    };
    let row = |label: &str, density: &str, inf: &MeshInfluence| {
        let mut u = vec![0.0; nc * na];
        inf.apply(&vec![p; nc * na], 0.0, [0.0; 2], 0.0, &mut u);
        let mid = (na / 2) * nc;
        let mean = u.iter().sum::<f64>() / u.len() as f64;
        let mut from_neighbours = vec![0.0; nc * na];
        inf.apply(&vec![0.0; nc * na], 0.0, [p; 2], 0.0, &mut from_neighbours);
        let neighbours = from_neighbours.iter().sum::<f64>() / (nc * na) as f64;
        let chamber = inf.chamber[..nc].iter().sum::<f64>() * p / nc as f64;
        out!(
            "| {label} | {density} | {} | {:.1} s | {:.3} µm | {:.3} µm | {:.3} µm | {:.3} µm | {:.3} µm | {:.0} MiB |",
            inf.dofs,
            inf.build_seconds,
            mean * 1e6,
            u[mid] * 1e6,
            u[mid + nc / 2] * 1e6,
            neighbours * 1e6,
            chamber * 1e6,
            peak_rss_mib()
        );
    };
    let reference = BlockSector::reference(&Parameters::default().geometry);
    for (around, layers, neighbour, gap, below) in
        [(24, 2, 1, 6, 2), (36, 3, 2, 12, 3), (48, 4, 2, 16, 4)]
    {
        let sector = BlockSector {
            cells_around: around,
            layers,
            layers_neighbour: neighbour,
            layers_gap: gap,
            layers_below: below,
            ..reference
        };
        let start = Instant::now();
        let mut inf = model.build_mesh(sector.mesh().unwrap()).unwrap();
        inf.build_seconds = start.elapsed().as_secs_f64();
        row(
            "own (block_mesh)",
            &format!("{around}, {layers} / {neighbour}, {gap}, {below}"),
            &inf,
        );
    }
    let msh = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../example-systems/geometry/block_sector.msh"
    ))
    .unwrap();
    row(
        "Gmsh (block_sector.msh)",
        "3 mm at the bore, 9 mm away",
        &model.build(&msh).unwrap(),
    );
}

/// A named change of the default parameters.
type Variant<'a> = (&'a str, &'a dyn Fn(&mut Parameters));

/// The reference revolution at 35 × 25 in model variants.
fn compare_revolutions(option: &str, variants: &[Variant]) {
    compare_revolutions_on((35, 25), option, variants);
}

/// One reference revolution on an `nc × na` grid with the parameters `set` changes.
fn revolution_on((nc, na): (usize, usize), set: &dyn Fn(&mut Parameters)) -> Revolution {
    revolution_on_with((nc, na), set, false)
}

/// [`revolution_on`] with the chamber pressure held over each communication step or ramped.
fn revolution_on_with(
    (nc, na): (usize, usize),
    set: &dyn Fn(&mut Parameters),
    ramped: bool,
) -> Revolution {
    let mut params = Parameters::default();
    params.numerics.n_circ = nc;
    params.numerics.n_axial = na;
    set(&mut params);
    run_revolution_with(params, ramped)
}

/// The cost of one reference revolution against the grid, rigid and deformed (the held tube
/// and the piston, linear correction), side by side on each grid; with `ramped`, each also
/// with the chamber pressure ramped over the communication steps (as an importer's input
/// derivatives give it), against the rigid revolution of the same inputs.
fn grid_cost(grids: &[(usize, usize)], ramped: bool) {
    out!(
        "| grid | cells | model | chamber pressure | wall time | against rigid | balances | multigrid work units | pressure solves per balance | loop iterations per instant | mean power loss | unconverged instants |"
    );
    out!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let inputs: &[bool] = if ramped { &[false, true] } else { &[false] };
    for (&(nc, na), &ramp) in grids
        .iter()
        .flat_map(|g| inputs.iter().map(move |r| (g, r)))
    {
        let mut rigid_wall = None;
        let variants: [Variant; 2] = [
            ("rigid", &|_| {}),
            ("held tube and piston", &|p| p.deformation.enabled = true),
        ];
        for (label, set) in variants {
            let r = revolution_on_with((nc, na), set, ramp);
            let c = r.counters;
            let rigid = *rigid_wall.get_or_insert(r.wall);
            out!(
                "| {nc} x {na} | {} | {label} | {} | {:.1} s | {:.1} | {} | {:.0} | {:.2} | {:.1} | {:.2} W | {} of {}{} |",
                nc * na,
                if ramp { "ramped" } else { "held" },
                r.wall,
                r.wall / rigid,
                c.balances,
                c.work_units,
                c.pressure_solves as f64 / c.balances.max(1) as f64,
                c.deformation_iterations as f64 / c.steps.max(1) as f64,
                r.p,
                c.unconverged_deformation + c.unconverged_balances,
                c.steps,
                halved(&c)
            );
        }
    }
}

/// The hot loops compiled for the baseline (SSE2) and for AVX2 (chosen at run time), the same
/// revolution alternately in this process, `reps` times each: the fastest of each and whether
/// their results agree to the last bit.
fn instruction_sets(grid: (usize, usize), reps: usize) {
    use pistongap::numerics::isa;
    // One multigrid set-up and solve (to 1e-10, from zero) at the reference state, in short
    // alternating rounds: the kernels' own ratio, its median over the rounds.
    let (g, film, props, cond) = reference_state(grid.0, grid.1, 0.0);
    let mut direct = ReynoldsSolver::new(&g, PressureSolver::Direct).unwrap();
    let mut p = vec![1e5; g.len()];
    direct.prepare(&g, &film, &props, &cond);
    direct.solve(&Vec4::zeros(), &mut p).unwrap();
    let (a, b) = direct.reduced_system(&Vec4::zeros());
    let mut mg = Multigrid::new(a.clone()).unwrap();
    let mut x = vec![0.0; g.len()];
    let mut solve = || {
        mg.rebuild(a.clone()).unwrap();
        x.iter_mut().for_each(|v| *v = 0.0);
        mg.solve(
            &b,
            &mut x,
            pistongap::film::multigrid::Stop::Residual(1e-10),
            100,
        );
        x.iter().fold(0u64, |h, v| h.rotate_left(5) ^ v.to_bits())
    };
    let (mut ratios, mut times, mut same) = (Vec::new(), [0.0f64; 2], true);
    let mut hashes = [0u64; 2];
    let rounds = 20;
    for _ in 0..rounds {
        let mut t = [0.0; 2];
        for (k, baseline) in [true, false].into_iter().enumerate() {
            isa::baseline_only(baseline);
            t[k] = time_per_call(0.1, || hashes[k] = solve());
            times[k] += t[k] / rounds as f64;
        }
        same &= hashes[0] == hashes[1];
        ratios.push(t[1] / t[0]);
    }
    isa::baseline_only(false);
    ratios.sort_by(f64::total_cmp);
    let yes = |same: bool| if same { "yes" } else { "**no**" };
    out!(
        "| grid | what | baseline (SSE2) | AVX2 | AVX2 / baseline | same results to the last bit |"
    );
    out!("|---|---|---|---|---|---|");
    out!(
        "| {} x {} | one multigrid set-up and solve to 1e-10 ({rounds} alternating rounds, median ratio) | {:.0} µs | {:.0} µs | {:.3} | {} |",
        grid.0,
        grid.1,
        times[0] * 1e6,
        times[1] * 1e6,
        ratios[rounds / 2],
        yes(same)
    );
    let variants: [Variant; 2] = [
        ("rigid", &|_| {}),
        ("held tube and piston", &|p| p.deformation.enabled = true),
    ];
    for (label, set) in variants {
        let (mut fastest, mut same) = ([f64::INFINITY; 2], true);
        // Every run's results against the first one's, on both paths.
        let mut first: Option<[u64; 3]> = None;
        for _ in 0..reps {
            for (k, baseline) in [true, false].into_iter().enumerate() {
                isa::baseline_only(baseline);
                let r = revolution_on(grid, set);
                fastest[k] = fastest[k].min(r.wall);
                let bits = [r.q, r.p, r.peak_friction].map(f64::to_bits);
                same &= *first.get_or_insert(bits) == bits;
            }
        }
        isa::baseline_only(false);
        out!(
            "| {} x {} | {label} revolution (fastest of {reps}) | {:.2} s | {:.2} s | {:.3} | {} |",
            grid.0,
            grid.1,
            fastest[0],
            fastest[1],
            fastest[1] / fastest[0],
            yes(same)
        );
    }
}

/// The internal steps taken again as two halves (their pressure–deformation loop had not
/// converged), for the count of unconverged instants.
fn halved(c: &pistongap::model::Counters) -> String {
    match c.halved_steps {
        0 => String::new(),
        1 => ", 1 step halved".to_string(),
        n => format!(", {n} steps halved"),
    }
}

/// [`compare_revolutions`] on a given grid; the revolutions, in the variants' order.
fn compare_revolutions_on(
    (nc, na): (usize, usize),
    option: &str,
    variants: &[Variant],
) -> Vec<Revolution> {
    let mut revolutions = Vec::new();
    out!(
        "| grid | {option} | wall time | mean leakage | mean power loss | mean friction | smallest film | largest correction ratio | mean cavitated share | dry cells per balance | largest deformation | loop iterations per instant | unconverged instants | their largest last change |"
    );
    out!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (label, set) in variants {
        let r = revolution_on((nc, na), *set);
        let c = r.counters;
        out!(
            "| {nc} x {na} | {label} | {:.1} s | {:.5} l/min | {:.2} W | {:.2} N | {:.3} µm | {:.3} | {:.3} | {:.3} | {:.3} µm | {:.1} | {} of {}{} | {:.1} nm |",
            r.wall,
            r.q * 6e4,
            r.p,
            r.friction,
            r.h_min * 1e6,
            r.ratio,
            r.cavitated,
            c.dry_cells as f64 / c.balances.max(1) as f64,
            r.deformation * 1e6,
            c.deformation_iterations as f64 / c.steps.max(1) as f64,
            c.unconverged_deformation + c.unconverged_balances,
            c.steps,
            halved(&c),
            c.worst_deformation_change * 1e9
        );
        revolutions.push(r);
    }
    revolutions
}

/// The displacement chamber's cost: the reference revolution with the ideal valve plate's
/// pressure as input against the chamber built up between the ports (320 / 1 bar), side by
/// side; then the circuit alone over a revolution at 1° steps, with its line fed by given
/// flows and with the nine chambers in it.
fn chamber_cost(grid: (usize, usize)) {
    use pistongap::circuit::{ChamberSite, Circuit, CircuitInputs, CircuitParams};
    use pistongap::params::ChamberModel;
    compare_revolutions_on(
        grid,
        "chamber pressure",
        &[
            ("ideal valve plate (input p_DC)", &|_| {}),
            ("built up (chamber = build_up)", &|p| {
                p.chamber.model = ChamberModel::BuildUp
            }),
        ],
    );
    out!("");
    out!("| circuit | one revolution at 1° steps |");
    out!("|---|---|");
    for (label, chambers) in [
        ("line fed by the pistons' flows", ChamberSite::Pistons),
        ("line with the nine chambers in it", ChamberSite::Circuit),
    ] {
        let params = CircuitParams {
            chambers,
            p_start: 300e5,
            ..CircuitParams::default()
        };
        let inputs = CircuitInputs {
            q_in: [15.0 / 6e4; 9],
            ..CircuitInputs::default()
        };
        let mut c = Circuit::new(params).unwrap();
        c.initialize(&inputs).unwrap();
        let h = 1f64.to_radians() / inputs.shaft_speed;
        let t = Instant::now();
        for _ in 0..360 {
            c.do_step(h, &inputs).unwrap();
        }
        out!("| {label} | {:.2} ms |", t.elapsed().as_secs_f64() * 1e3);
    }
}

/// Heat at the reference point on a grid, Roelands oil: one revolution from film and solids at
/// `T_film` in each form of the film's energy, side by side, with the cost of the film's
/// solves and of the bodies' update; then the operating point settled (revolutions until the
/// bodies change by less than 0.5 K per revolution) against the isothermal model.
fn heat((nc, na): (usize, usize), deformation: bool) {
    use pistongap::params::{FilmEnergy, FluidModel};
    let setup = |form: FilmEnergy| {
        let mut p = Parameters::default();
        p.numerics.n_circ = nc;
        p.numerics.n_axial = na;
        p.fluid.model = FluidModel::RoelandsDowsonHigginson;
        p.thermal.film_energy = form;
        p.deformation.enabled = deformation;
        p
    };
    let support = if deformation { "held tube" } else { "rigid" };
    out!(
        "| grid | film | film energy | build | first revolution | film solves: mean time, sweeps | bodies' update | mean leakage | mean power loss | T_leak at the end |"
    );
    out!("|---|---|---|---|---|---|---|---|---|---|");
    let inputs = Inputs::reference_pump;
    let omega = inputs(0.0).shaft_speed;
    let h = 1f64.to_radians() / omega;
    // One revolution: mean leakage, loss and leakage temperature.
    let revolution = |m: &mut PistonGapModel| {
        let (mut q, mut p, mut t_leak) = (0.0, 0.0, 0.0);
        for _ in 0..360 {
            let phi = m.state().phi;
            m.do_step(h, &inputs(phi)).unwrap();
            q += m.outputs().q_leak_mean / 360.0;
            p += m.outputs().p_loss_mean / 360.0;
            t_leak += m.outputs().t_leak / 360.0;
        }
        (q, p, t_leak)
    };
    for form in [FilmEnergy::Off, FilmEnergy::Averaged, FilmEnergy::Resolved] {
        let t = Instant::now();
        let mut m = PistonGapModel::new(setup(form)).unwrap();
        let build = t.elapsed().as_secs_f64();
        m.initialize(&inputs(0.0)).unwrap();
        let t = Instant::now();
        let (q, p, _) = revolution(&mut m);
        let wall = t.elapsed().as_secs_f64();
        let (film, update) = match m.thermal_work() {
            Some(w) => (
                format!(
                    "{:.2} ms, {:.1}",
                    1e3 * w.film_seconds / w.film_solves as f64,
                    w.film_sweeps as f64 / w.film_solves as f64
                ),
                format!("{:.3} s", w.update_seconds / w.updates.max(1) as f64),
            ),
            None => ("".into(), "".into()),
        };
        let t_leak = if form == FilmEnergy::Off {
            String::new()
        } else {
            format!("{:.2} °C", m.outputs().t_leak - 273.15)
        };
        out!(
            "| {nc} x {na} | {support} | {form:?} | {build:.2} s | {wall:.2} s | {film} | {update} | {:.5} l/min | {:.2} W | {t_leak} |",
            q * 6e4,
            p
        );
    }
    out!("");
    out!(
        "| grid | film | film energy | revolutions to settle | wall time | last change | mean leakage | mean power loss | T_leak mean | T_film max | T_piston max | T_bore max | Q into piston / bore / carried out / stored (W) |"
    );
    out!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for form in [FilmEnergy::Averaged, FilmEnergy::Resolved] {
        let mut m = PistonGapModel::new(setup(form)).unwrap();
        m.initialize(&inputs(0.0)).unwrap();
        let t = Instant::now();
        let mut revolutions = 0;
        let mut result = (0.0, 0.0, 0.0);
        while revolutions < 2 || m.outputs().thermal_change > 0.5 {
            if revolutions == 30 {
                break;
            }
            result = revolution(&mut m);
            revolutions += 1;
        }
        let o = *m.outputs();
        let b = m.state().thermal.period_balance;
        out!(
            "| {nc} x {na} | {support} | {form:?} | {revolutions}{} | {:.1} s | {:.2} K | {:.5} l/min | {:.2} W | {:.2} °C | {:.2} °C | {:.2} °C | {:.2} °C | {:.2} / {:.2} / {:.2} / {:.2} of {:.2} |",
            if o.thermal_change > 0.5 {
                " (not settled)"
            } else {
                ""
            },
            t.elapsed().as_secs_f64(),
            o.thermal_change,
            result.0 * 6e4,
            result.1,
            result.2 - 273.15,
            o.t_film_max - 273.15,
            o.t_piston_max - 273.15,
            o.t_bore_max - 273.15,
            b[1],
            b[2],
            b[3],
            b[4],
            b[0]
        );
    }
}

/// Influence matrices of the bushing and the piston: generation time and memory, and the cost
/// of applying them (one deformation field from one pressure field) against one pressure solve.
fn influence(grids: &[(usize, usize, usize)]) {
    use pistongap::solids::fe::Material;
    use pistongap::solids::influence::{TubeKind, TubeModel};
    out!(
        "| body | surface grid | wall layers | dofs | build (assembly, factorisation, solves) | matrices | apply once: dense | apply once: FFT | pressure solve, cold (multigrid, same grid) | peak RSS so far |"
    );
    out!("|---|---|---|---|---|---|---|---|---|---|");
    let bodies = |nc, na, nr| {
        let bushing = TubeModel {
            kind: TubeKind::Bushing,
            r_inner: 9.752e-3,
            r_outer: 16e-3,
            length: 40e-3,
            material: Material { e: 110e9, nu: 0.32 },
            n_circ: nc,
            n_axial: na,
            n_radial: nr,
        };
        // The reference piston (d_K 19.464 mm, l_K 62 mm), steel, with a 6 mm inner bore.
        let piston = TubeModel {
            kind: TubeKind::Piston,
            r_inner: 3e-3,
            r_outer: 9.732e-3,
            length: 62e-3,
            material: Material { e: 210e9, nu: 0.3 },
            ..bushing
        };
        [bushing, piston]
    };
    for model in grids.iter().flat_map(|&(nc, na, nr)| bodies(nc, na, nr)) {
        let (nc, na, nr) = (model.n_circ, model.n_axial, model.n_radial);
        let inf = model.build().unwrap();
        let dofs = model.body().map(|(b, _)| b.dofs()).unwrap_or(0);
        let p: Vec<f64> = (0..nc * na).map(|k| 1e5 * (k % 7) as f64).collect();
        let mut out = vec![0.0; nc * na];
        let t_dense = time_per_call(0.5, || inf.apply(&p, 320e5, 1e5, &mut out));
        let mut fast = inf.spectral();
        let t_apply = time_per_call(0.5, || fast.apply(&p, 320e5, 1e5, &mut out));
        let (grid, film, props, cond) = reference_state(nc, na, 0.0);
        let mut solver = ReynoldsSolver::new(
            &grid,
            PressureSolver::Multigrid {
                stop: pistongap::film::multigrid::Stop::Residual(1e-9),
                gamma: 2,
            },
        )
        .unwrap();
        let mut q = vec![1e5; grid.len()];
        solver.prepare(&grid, &film, &props, &cond);
        solver.solve(&Vec4::zeros(), &mut q).unwrap();
        // A cold complementarity solve (uniform start, no cavitated cells).
        let t_solve = time_per_call(0.5, || {
            q.iter_mut().for_each(|v| *v = 1e5);
            solver.forget_active_set();
            solver.prepare(&grid, &film, &props, &cond);
            solver.solve(&Vec4::zeros(), &mut q).unwrap();
        });
        out!(
            "| {:?} | {nc} x {na} | {nr} | {dofs} | {:.2} s | {:.1} MiB | {:.3} ms | {:.3} ms | {:.3} ms | {:.0} MiB |",
            model.kind,
            inf.build_seconds,
            inf.bytes() as f64 / 1048576.0,
            t_dense * 1e3,
            t_apply * 1e3,
            t_solve * 1e3,
            peak_rss_mib()
        );
    }
}

/// The block sector's influence matrix on surface grids `nc × na`: dense as built, and as a
/// hierarchical low-rank matrix at several tolerances: memory, the time of one product against
/// the dense one's (measured side by side), the compression's time, and the product's error
/// against the dense product for a smooth film-like pressure and for a rough one.
fn compressed(grids: &[(usize, usize)]) {
    use pistongap::solids::block_mesh::BlockSector;
    use pistongap::solids::fe::Material;
    use pistongap::solids::mesh_influence::MeshModel;
    out!(
        "| surface grid | dofs | FE build | tolerance | compression | memory | ratio to dense | largest rank | product | speed-up | error, smooth pressure (relative, largest) | error, rough pressure (relative) |"
    );
    out!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let Parameters {
        geometry: g,
        materials: m,
        ..
    } = Parameters::default();
    for &(nc, na) in grids {
        // The model's own block sector for this grid (the same cache entry it loads).
        let model = MeshModel {
            axis: [0.5 * g.d_b, 0.0],
            held: &["support", "cut"],
            material: Material {
                e: m.e_b,
                nu: m.nu_b,
            },
            n_circ: nc,
            n_axial: na,
            tol: 0.0,
        };
        let sector = BlockSector::for_grid(&g, nc, na);
        let dense = model
            .load_or_build_sector(&sector, &pistongap::solids::cache::cache_dir())
            .unwrap();
        let n = nc * na;
        // A film-like pressure: 320 bar at the chamber end falling to the case, higher on one
        // side; and a rough one (every cell its own value between 0 and 320 bar).
        let smooth: Vec<f64> = (0..n)
            .map(|k| {
                let (i, j) = (k % nc, k / nc);
                let theta = (i as f64 + 0.5) / nc as f64 * std::f64::consts::TAU;
                let z = (j as f64 + 0.5) / na as f64;
                320e5 * (1.0 - z) * (1.0 + 0.5 * theta.cos())
            })
            .collect();
        let rough: Vec<f64> = (0..n)
            .map(|k| 320e5 * ((k * 7919 + 13) % 1009) as f64 / 1008.0)
            .collect();
        let product = |inf: &pistongap::solids::mesh_influence::MeshInfluence, p: &[f64]| {
            let mut u = vec![0.0; n];
            inf.apply(p, 0.0, [0.0; 2], 0.0, &mut u);
            u
        };
        let (exact_smooth, exact_rough) = (product(&dense, &smooth), product(&dense, &rough));
        let dense_bytes = dense.cells.memory_bytes();
        let t_dense = time_per_call(1.0, || {
            std::hint::black_box(product(&dense, &smooth));
        });
        // A matrix loaded from the cache took no build here.
        let build = if dense.build_seconds > 0.0 {
            format!("{:.0} s", dense.build_seconds)
        } else {
            "cached".to_string()
        };
        out!(
            "| {nc} x {na} | {} | {build} | dense | | {:.1} MiB | 1 | | {:.3} ms | 1 | | |",
            dense.dofs,
            dense_bytes as f64 / 1048576.0,
            t_dense * 1e3
        );
        for tol in [1e-3, 1e-4, 1e-5, 1e-6] {
            let t = Instant::now();
            let h = (*dense).clone().compressed(tol);
            let t_compress = t.elapsed().as_secs_f64();
            let pistongap::solids::mesh_influence::CellMatrix::Compressed(cells) = &h.cells else {
                unreachable!("compressed() compresses a dense matrix");
            };
            let t_h = time_per_call(1.0, || {
                std::hint::black_box(product(&h, &smooth));
            });
            let error = |p: &[f64], exact: &[f64]| {
                let u = product(&h, p);
                let norm = |v: &mut dyn Iterator<Item = f64>| v.map(|x| x * x).sum::<f64>().sqrt();
                let diff = norm(&mut u.iter().zip(exact).map(|(a, b)| a - b));
                let largest = u
                    .iter()
                    .zip(exact)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                (diff / norm(&mut exact.iter().copied()), largest)
            };
            let ((smooth_rel, smooth_max), (rough_rel, _)) =
                (error(&smooth, &exact_smooth), error(&rough, &exact_rough));
            let bytes = h.cells.memory_bytes();
            out!(
                "| {nc} x {na} | | | {tol:.0e} | {t_compress:.2} s | {:.1} MiB | {:.1} | {} | {:.3} ms | {:.1} | {smooth_rel:.1e}, {:.2} nm | {rough_rel:.1e} |",
                bytes as f64 / 1048576.0,
                dense_bytes as f64 / bytes as f64,
                cells.max_rank(),
                t_h * 1e3,
                t_dense / t_h,
                smooth_max * 1e9
            );
        }
    }
    out!(
        "\npeak resident memory of the process: {:.0} MiB",
        peak_rss_mib()
    );
}

/// The grid of `--grid NxM`, if given.
fn grid_arg(args: &[String]) -> Option<(usize, usize)> {
    args.iter()
        .position(|a| a == "--grid")
        .and_then(|i| args.get(i + 1))
        .and_then(|g| g.split_once('x'))
        .and_then(|(a, b)| Some((a.parse().ok()?, b.parse().ok()?)))
}

/// Runs the studies the flags ask for; returns the name of the document section they fill.
fn studies(args: &[String]) -> &'static str {
    let has = |flag: &str| args.iter().any(|a| a == flag);
    let quick = has("--quick");
    use PressureSolverKind::{Direct, Multigrid};
    if has("--deformation") {
        compare_revolutions(
            "elastic deformation",
            &[
                ("rigid", &|_| {}),
                ("bushing", &|p| {
                    p.deformation.enabled = true;
                    p.deformation.piston = false;
                }),
                ("bushing and piston", &|p| p.deformation.enabled = true),
                ("block sector (Gmsh mesh) and piston", &|p| {
                    p.deformation.enabled = true;
                    p.deformation.bushing_support = pistongap::params::BushingSupport::Mesh;
                }),
                ("block sector (own mesh) and piston", &|p| {
                    p.deformation.enabled = true;
                    p.deformation.bushing_support = pistongap::params::BushingSupport::BlockSector;
                }),
                ("bushing and piston, piston deformation in h_K", &|p| {
                    p.deformation.enabled = true;
                    p.deformation.piston_in_h_k = true;
                }),
                ("bushing and piston, no EHD squeeze", &|p| {
                    p.deformation.enabled = true;
                    p.terms.ehd_squeeze = false;
                }),
            ],
        );
        return "deformation";
    }
    if has("--compressed") {
        compressed(&grid_arg(args).map_or(vec![(70, 50), (140, 100)], |g| vec![g]));
        return "compressed";
    }
    if has("--isa") {
        let reps = if quick { 1 } else { 3 };
        instruction_sets(grid_arg(args).unwrap_or((70, 50)), reps);
        return "isa";
    }
    if has("--steps") {
        let ramped = has("--ramped");
        for grid in grid_arg(args).map_or(vec![(35, 25), (70, 50)], |g| vec![g]) {
            time_steps(grid, ramped);
        }
        return if ramped { "steps-ramped" } else { "steps" };
    }
    if has("--contact") {
        use pistongap::params::{BalanceSolver, BushingSupport, CorrectionMethod};
        let grid = grid_arg(args).unwrap_or((35, 25));
        let with = |method, support| {
            move |p: &mut Parameters| {
                p.contact.method = method;
                if let Some(support) = support {
                    p.deformation.enabled = true;
                    p.deformation.bushing_support = support;
                }
            }
        };
        use CorrectionMethod::{Iterative, Linear, Velocity};
        let tube = Some(BushingSupport::HeldTube);
        let sector = Some(BushingSupport::BlockSector);
        compare_revolutions_on(
            grid,
            "correction method, support, balance solver",
            &[
                ("rigid, linear", &with(Linear, None)),
                ("rigid, velocity", &with(Velocity, None)),
                ("rigid, linear, line search", &|p| {
                    p.numerics.balance_solver = BalanceSolver::LineSearch
                }),
                ("held tube, linear", &with(Linear, tube)),
                ("held tube, velocity", &with(Velocity, tube)),
                ("held tube, iterative", &with(Iterative, tube)),
                ("block sector, linear", &with(Linear, sector)),
                ("block sector, velocity", &with(Velocity, sector)),
                ("block sector, iterative", &with(Iterative, sector)),
            ],
        );
        return "contact";
    }
    if has("--hd") {
        use pistongap::params::HdModel;
        let grid = grid_arg(args).unwrap_or((70, 50));
        let integrated = |levels: usize| {
            move |p: &mut Parameters| {
                p.hd.model = HdModel::Integrated;
                p.hd.levels = levels;
            }
        };
        let variants: [Variant; 4] = [
            ("standard", &|_| {}),
            ("integrated, 1 level", &integrated(1)),
            ("integrated, 3 levels", &integrated(3)),
            ("integrated, 5 levels", &integrated(5)),
        ];
        let revolutions = compare_revolutions_on(grid, "HD model (rigid surfaces)", &variants);
        out!("");
        out!("| HD model | instance's heap after the revolution | its peak |");
        out!("|---|---|---|");
        let mib = |b: usize| b as f64 / (1024.0 * 1024.0);
        for ((label, _), r) in variants.iter().zip(&revolutions) {
            out!(
                "| {label} | {:.2} MiB | {:.2} MiB |",
                mib(r.heap.0),
                mib(r.heap.1)
            );
        }
        return "hd";
    }
    if has("--grid-cost") {
        let grids = [(35, 25), (70, 50), (140, 100), (280, 200)];
        let ramped = has("--ramped");
        grid_cost(&grid_arg(args).map_or(grids.to_vec(), |g| vec![g]), ramped);
        return if ramped {
            "grid-cost-ramped"
        } else {
            "grid-cost"
        };
    }
    if has("--map") {
        map_mode(grid_arg(args).unwrap_or((35, 25)));
        return "map";
    }
    if has("--chamber") {
        chamber_cost(grid_arg(args).unwrap_or((35, 25)));
        return "chamber";
    }
    if has("--shared") {
        let grid = grid_arg(args).unwrap_or((70, 50));
        shared_memory(grid);
        return "shared";
    }
    if has("--heat") {
        let grid = grid_arg(args).unwrap_or((35, 25));
        let deformation = has("--deformation-on");
        heat(grid, deformation);
        return if deformation {
            "heat-deformation"
        } else {
            "heat"
        };
    }
    if has("--cavitation") {
        compare_revolutions(
            "cavitation",
            &[
                ("Swift–Stieber floor", &|_| {}),
                ("mass-conserving (JFO)", &|p| p.mass_conserving = true),
            ],
        );
        return "cavitation";
    }
    if has("--sector") {
        sector_meshes();
        return "sector";
    }
    if has("--tolerances") {
        tolerances();
        return "tolerances";
    }
    if has("--influence") {
        out!("## Influence matrices\n");
        if quick {
            influence(&[(35, 25, 2)]);
        } else {
            influence(&[(35, 25, 2), (70, 50, 2)]);
        }
        return "influence";
    }
    if has("--compressibility") {
        revolution_with(70, 50, 0.25, Direct, false);
        revolution_with(70, 50, 0.25, Direct, true);
        return "compressibility";
    }
    if has("--fine-revolutions") {
        revolution(140, 100, 0.25, Multigrid);
        if !quick {
            revolution(140, 100, 0.25, Direct);
        }
        return "fine-revolutions";
    }
    if !has("--solves-only") {
        out!("## One revolution of the reference pump (one core)\n");
        out!(
            "| grid | pressure solver | angle step | wall time | internal steps | Newton it./balance | solves/balance | set-ups/balance | MG cycles/solve | MG work units/solve | MG work units of the warm first solve | fallbacks | unconverged | mean leakage | mean power loss |"
        );
        out!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        revolution(35, 25, 0.25, Direct);
        revolution(35, 25, 0.25, Multigrid);
        revolution(70, 50, 0.25, Direct);
        revolution(70, 50, 0.25, Multigrid);
        let reference_peak = peak_rss_mib();
        if !quick {
            revolution(70, 50, 0.1, Multigrid);
            revolution(140, 100, 0.25, Direct);
            revolution(140, 100, 0.25, Multigrid);
        }
        out!(
            "\npeak resident memory of the process after the 70 x 50 revolutions: {reference_peak:.1} MiB"
        );
    }
    if !has("--revolutions-only") {
        out!("\n## Pressure solve at the reference state\n");
        let only = grid_arg(args);
        pressure_solves(quick, only);
    }
    out!(
        "\npeak resident memory of the process at the end: {:.1} MiB",
        peak_rss_mib()
    );
    match (has("--solves-only"), has("--revolutions-only")) {
        (true, _) => "solves",
        (_, true) => "revolutions",
        _ => "default",
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let section = studies(&args);
    let docs = args
        .iter()
        .position(|a| a == "--docs")
        .and_then(|i| args.get(i + 1));
    if let Some(path) = docs {
        let report = REPORT.with(|r| r.borrow().clone());
        write_section(path, section, &report);
        eprintln!("wrote the {section} section of {path}");
    }
}

/// Replaces the section `<!-- bench:NAME -->` … `<!-- /bench:NAME -->` of a document with
/// this run's report (appended when the document has none yet).
/// A relative path is taken from the workspace root (cargo runs benches in the package).
fn write_section(path: &str, name: &str, report: &str) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path);
    let path = path.display().to_string();
    let doc = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let (begin, end) = (
        format!("<!-- bench:{name} -->"),
        format!("<!-- /bench:{name} -->"),
    );
    let body = format!("{begin}\n{}\n", report.trim_end());
    let updated = match (doc.find(&begin), doc.find(&end)) {
        (Some(a), Some(b)) => format!("{}{body}{}", &doc[..a], &doc[b..]),
        _ => format!("{}\n\n{body}{end}\n", doc.trim_end()),
    };
    std::fs::write(&path, updated).unwrap_or_else(|e| panic!("{path}: {e}"));
}
