//! `pistongap`: one piston at an operating point from the command line, for N revolutions or
//! until settled, with the outputs as CSV and optionally the fields for ParaView.
//!
//! It drives the FMU's own [`Instance`] (the library inside `PistonGap.fmu`), so parameters
//! are set by their FMU names and bad values get the FMU's errors.

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use pistongap::motion::kinematics::ideal_valve_plate;
use pistongap_fmi::instance::{CallError, Instance, Status};
use pistongap_fmi::shell::Fmu as _;
use pistongap_fmi::vars::{self, Kind, VARIABLES, VarInfo};
use std::f64::consts::{PI, TAU};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// One piston of an axial piston machine in its bore at an operating point: friction, leakage
/// and power loss over the shaft angle.
#[derive(Parser, Debug)]
#[command(name = "pistongap", version, after_help = AFTER_HELP)]
struct Args {
    /// Shaft speed, rpm.
    #[arg(long, default_value_t = 2500.0)]
    speed: f64,
    /// High (displacement stroke) and low (suction stroke) chamber pressure of the ideal
    /// valve plate, bar (absolute).
    #[arg(long, default_value_t = 320.0)]
    p_high: f64,
    #[arg(long, default_value_t = 1.0)]
    p_low: f64,
    /// A constant chamber pressure instead of the valve plate, bar (absolute).
    #[arg(long)]
    p_dc: Option<f64>,
    /// Transition of the valve plate around each dead centre, degrees.
    #[arg(long, default_value_t = 20.0)]
    transition: f64,
    /// Swash angle, degrees.
    #[arg(long, default_value_t = 14.0)]
    swash: f64,
    /// Revolutions to run (with --until-settled: the most).
    #[arg(long, default_value_t = 1.0)]
    revolutions: f64,
    /// Stop when the revolution's mean power loss and mean leakage change by less than this
    /// fraction from one revolution to the next.
    #[arg(long)]
    until_settled: Option<f64>,
    /// Communication step, degrees of shaft angle.
    #[arg(long, default_value_t = 1.0)]
    step: f64,
    /// A parameter by its FMU name, in SI units as the FMU takes it (Booleans true/false,
    /// Enumerations by item name, Strings as they are); repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// The outputs at every communication step.
    #[arg(long, default_value = "pistongap.csv")]
    csv: PathBuf,
    /// Write the fields (VTK, with fields.pvd for ParaView) into this folder...
    #[arg(long)]
    fields: Option<PathBuf>,
    /// ...every this many degrees of shaft angle.
    #[arg(long, default_value_t = 10.0)]
    fields_every: f64,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

const AFTER_HELP: &str = "Example: pistongap --speed 2000 --p-high 250 --revolutions 3 \
--set n_circ=35 --set n_axial=25 --set fluid_model=roelands --csv run.csv --fields run-fields";

/// The outputs written to the CSV, with their column names and scale from SI.
const COLUMNS: &[(&str, &str, f64)] = &[
    ("shaft_angle", "shaft_angle_deg", 180.0 / PI),
    ("F_friction", "F_friction_N", 1.0),
    ("M_friction", "M_friction_Nm", 1.0),
    ("Q_leak", "Q_leak_l_min", 6e4),
    ("Q_leak_DC", "Q_leak_DC_l_min", 6e4),
    ("P_loss", "P_loss_W", 1.0),
    ("P_loss_mech", "P_loss_mech_W", 1.0),
    ("P_loss_vol", "P_loss_vol_W", 1.0),
    ("h_min_film", "h_min_film_um", 1e6),
    ("p_max_film", "p_max_film_bar", 1e-5),
    ("e_DC_x", "e_DC_x_um", 1e6),
    ("e_DC_y", "e_DC_y_um", 1e6),
    ("e_case_x", "e_case_x_um", 1e6),
    ("e_case_y", "e_case_y_um", 1e6),
    ("F_correction_ratio", "F_correction_ratio", 1.0),
    ("l_gap", "l_gap_mm", 1e3),
    ("deformation_max", "deformation_max_um", 1e6),
];

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("pistongap: {message}");
            ExitCode::FAILURE
        }
    }
}

fn variable(name: &str) -> Result<&'static VarInfo, String> {
    VARIABLES
        .iter()
        .find(|v| v.name == name)
        .ok_or_else(|| format!("no variable named {name:?} (the FMU's names, docs/variables.md)"))
}

/// An FMU call's error as the FMU words it.
fn fmu_error(what: &str, e: CallError) -> String {
    match e {
        CallError::Refused(m) | CallError::Failed(m) => format!("{what}: {m}"),
    }
}

/// Sets one `NAME=VALUE` parameter through the FMU's checks.
fn set_parameter(fmu: &mut Instance, assignment: &str) -> Result<(), String> {
    let (name, text) = assignment
        .split_once('=')
        .ok_or_else(|| format!("--set {assignment:?}: expected NAME=VALUE"))?;
    let info = variable(name.trim())?;
    let text = text.trim();
    let bad = |kind: &str| format!("--set {name}={text}: not {kind}");
    let result = match info.kind {
        Kind::String => fmu.set_string(info.vr, text),
        Kind::Real => {
            let v = text.parse::<f64>().map_err(|_| bad("a number"))?;
            fmu.set(info.vr, &[Kind::Real], v)
        }
        Kind::Integer => {
            let v = text.parse::<i64>().map_err(|_| bad("an integer"))?;
            fmu.set(info.vr, &[Kind::Integer], v as f64)
        }
        Kind::Boolean => {
            let v = match text {
                "true" | "1" => 1.0,
                "false" | "0" => 0.0,
                _ => return Err(bad("true or false")),
            };
            fmu.set(info.vr, &[Kind::Boolean], v)
        }
        Kind::Enumeration => {
            let v = vars::enumeration_value(info.var, text)
                .or_else(|| text.parse::<i32>().ok())
                .ok_or_else(|| bad("an item of the enumeration (docs/variables.md)"))?;
            fmu.set(info.vr, &[Kind::Enumeration], f64::from(v))
        }
    };
    result.map(|_| ()).map_err(|e| fmu_error("--set", e))
}

/// The FMU's inputs at a shaft angle.
struct OperatingPoint {
    omega: f64,
    swash: f64,
    p_dc: Box<dyn Fn(f64) -> f64>,
}

impl OperatingPoint {
    fn of(args: &Args) -> Result<Self, String> {
        for (name, v) in [
            ("--speed", args.speed),
            ("--swash", args.swash),
            ("--revolutions", args.revolutions),
            ("--step", args.step),
            ("--p-high", args.p_high),
            ("--p-low", args.p_low),
            ("--transition", args.transition),
            ("--fields-every", args.fields_every),
        ] {
            if !v.is_finite() {
                return Err(format!("{name} = {v} is not a finite number"));
            }
        }
        if args.speed <= 0.0 {
            return Err(format!("--speed = {} rpm must be > 0", args.speed));
        }
        if !(args.step > 0.0 && args.revolutions > 0.0) {
            return Err("--step and --revolutions must be > 0".into());
        }
        let (lp, hp, tr) = (
            args.p_low * 1e5,
            args.p_high * 1e5,
            args.transition.to_radians(),
        );
        let p_dc: Box<dyn Fn(f64) -> f64> = match args.p_dc {
            Some(p) => Box::new(move |_| p * 1e5),
            None => Box::new(move |phi| ideal_valve_plate(phi, lp, hp, tr)),
        };
        Ok(Self {
            omega: args.speed * PI / 30.0,
            swash: args.swash.to_radians(),
            p_dc,
        })
    }

    fn apply(&self, fmu: &mut Instance, phi: f64) -> Result<(), String> {
        for (name, v) in [
            ("shaft_speed", self.omega),
            ("swash_angle", self.swash),
            ("p_DC", (self.p_dc)(phi)),
        ] {
            fmu.set(variable(name)?.vr, &[Kind::Real], v)
                .map_err(|e| fmu_error("input", e))?;
        }
        Ok(())
    }
}

fn run(args: Args) -> Result<(), String> {
    let point = OperatingPoint::of(&args)?;
    let sink = std::sync::Arc::new(|status: Status, category: &str, message: &str| {
        if status >= Status::Warning {
            eprintln!("pistongap: [{category}] {message}");
        }
    });
    let mut fmu = Instance::new("pistongap", Some(sink), false);
    fmu.set_debug_logging(true, &["logStatusError".into(), "logStatusWarning".into()])
        .map_err(|e| fmu_error("logging", e))?;
    for assignment in &args.set {
        set_parameter(&mut fmu, assignment)?;
    }
    if let Some(folder) = &args.fields {
        set_parameter(&mut fmu, &format!("fields_folder={}", folder.display()))?;
        set_parameter(
            &mut fmu,
            &format!("fields_every={}", args.fields_every.to_radians()),
        )?;
    }
    let phi0 = fmu
        .get(variable("phi0")?.vr, &[Kind::Real])
        .map_err(|e| fmu_error("phi0", e))?;
    fmu.setup_experiment(0.0, None)
        .map_err(|e| fmu_error("setup", e))?;
    fmu.enter_initialization_mode()
        .map_err(|e| fmu_error("initialisation", e))?;
    point.apply(&mut fmu, phi0)?;
    fmu.exit_initialization_mode()
        .map_err(|e| fmu_error("initialisation", e))?;

    let steps_per_rev = (360.0 / args.step).round().max(1.0) as usize;
    let h = TAU / steps_per_rev as f64 / point.omega;
    let max_steps = (args.revolutions * steps_per_rev as f64).round().max(1.0) as usize;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(max_steps as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} steps, {elapsed} ({eta} left) {msg}")
            .expect("a valid template"),
    );
    let mut csv = std::io::BufWriter::new(
        std::fs::File::create(&args.csv)
            .map_err(|e| format!("--csv {}: {e}", args.csv.display()))?,
    );
    let header: Vec<&str> = std::iter::once("time_s")
        .chain(std::iter::once("p_DC_bar"))
        .chain(COLUMNS.iter().map(|c| c.1))
        .collect();
    let write_err = |e: std::io::Error| format!("--csv {}: {e}", args.csv.display());
    writeln!(csv, "{}", header.join(",")).map_err(write_err)?;
    let vrs: Vec<u32> = COLUMNS
        .iter()
        .map(|c| variable(c.0).map(|v| v.vr))
        .collect::<Result<_, _>>()?;
    let (q_vr, p_vr) = (variable("Q_leak_mean")?.vr, variable("P_loss_mean")?.vr);
    let mut revolution = (0.0, 0.0);
    let mut last_revolution: Option<(f64, f64)> = None;
    let mut settled = false;
    for n in 0..max_steps {
        let t = n as f64 * h;
        let phi = phi0 + point.omega * (t + 0.5 * h);
        point.apply(&mut fmu, phi)?;
        let status = fmu.do_step(t, h).map_err(|e| fmu_error("step", e))?;
        if status == Status::Warning {
            bar.set_message("(warnings: see above)");
        }
        let mut row = vec![(n + 1) as f64 * h, (point.p_dc)(phi) * 1e-5];
        for (vr, c) in vrs.iter().zip(COLUMNS) {
            row.push(fmu.get(*vr, &[Kind::Real]).map_err(|e| fmu_error(c.0, e))? * c.2);
        }
        let text: Vec<String> = row.iter().map(|v| format!("{v:.9e}")).collect();
        writeln!(csv, "{}", text.join(",")).map_err(write_err)?;
        revolution.0 += fmu.get(q_vr, &[Kind::Real]).unwrap_or(f64::NAN) / steps_per_rev as f64;
        revolution.1 += fmu.get(p_vr, &[Kind::Real]).unwrap_or(f64::NAN) / steps_per_rev as f64;
        bar.inc(1);
        if (n + 1) % steps_per_rev == 0 {
            let (q, p) = revolution;
            bar.println(format!(
                "revolution {}: mean leakage {:.5} l/min, mean power loss {:.3} W",
                (n + 1) / steps_per_rev,
                q * 6e4,
                p
            ));
            if let (Some(tol), Some((q0, p0))) = (args.until_settled, last_revolution) {
                let change = ((q - q0) / q0).abs().max(((p - p0) / p0).abs());
                if change < tol {
                    bar.println(format!("settled: change {change:.2e} < {tol:e}"));
                    settled = true;
                    break;
                }
            }
            last_revolution = Some(revolution);
            revolution = (0.0, 0.0);
        }
    }
    bar.finish_and_clear();
    csv.flush().map_err(write_err)?;
    fmu.terminate().map_err(|e| fmu_error("terminate", e))?;
    if args.until_settled.is_some() && !settled {
        return Err(format!(
            "not settled within {} revolutions (outputs in {})",
            args.revolutions,
            args.csv.display()
        ));
    }
    println!("wrote {}", args.csv.display());
    if let Some(folder) = &args.fields {
        println!("wrote the fields in {} (fields.pvd)", folder.display());
    }
    Ok(())
}
