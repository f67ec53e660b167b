//! The smooth EHL line contact (steel on steel, the reference oil by Roelands and
//! Dowson–Higginson) over a range of loads and grids, against Pan and Hamrock's fits and
//! Dowson and Higginson's smallest film: the validation of the HD model's ingredients at GPa
//! pressures (docs/hd.md).
//!
//! ```text
//! cargo run --release -p pistongap --example ehl_line_contact -- [profiles.csv]
//! ```
//!
//! Prints a markdown table; writes the pressure and film across the contact for each load at
//! the finest grid as CSV (`x/b, p/p_H, h` per load).

use pistongap::hd::line_contact::{LineContact, LineFilm, Upwind};
use std::io::Write;

fn main() {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "ehl_profiles.csv".into());
    let loads = [0.2e9, 0.3e9, 0.5e9, 0.7e9, 0.9e9];
    let grids = [300, 600, 1200];
    println!(
        "| p_H | W | U | G | M | L | cells | upwind | h_c | against Pan–Hamrock | h_min | against Pan–Hamrock | against Dowson–Higginson | p_max | Newton it. | time |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut profiles: Vec<(f64, LineContact, LineFilm)> = Vec::new();
    for &p_hertz in &loads {
        for (g, &cells) in grids.iter().enumerate() {
            for upwind in [Upwind::Second, Upwind::First] {
                if upwind == Upwind::First && g + 1 < grids.len() {
                    continue;
                }
                let c = LineContact {
                    upwind,
                    ..LineContact::steel_reference(p_hertz, cells)
                };
                let start = std::time::Instant::now();
                let film = match c.solve() {
                    Ok(film) => film,
                    Err(e) => {
                        println!("| {:.1} GPa | {cells} | {upwind:?} | {e} |", p_hertz * 1e-9);
                        continue;
                    }
                };
                let seconds = start.elapsed().as_secs_f64();
                let groups = c.groups();
                let (h_c, h_min) = groups.pan_hamrock();
                let (h_c, h_min) = (h_c * c.radius, h_min * c.radius);
                let h_dh = groups.dowson_higginson_min() * c.radius;
                let (w, u, gm) = (groups.load, groups.speed, groups.material);
                let (m, l) = groups.moes();
                let pct = |a: f64, b: f64| format!("{:+.1} %", 100.0 * (a / b - 1.0));
                println!(
                    "| {:.1} GPa | {w:.2e} | {u:.2e} | {gm:.0} | {m:.1} | {l:.1} | {cells} | {upwind:?} | {:.4} µm | {} | {:.4} µm | {} | {} | {:.3} GPa | {} | {seconds:.2} s |",
                    p_hertz * 1e-9,
                    film.h_central * 1e6,
                    pct(film.h_central, h_c),
                    film.h_min * 1e6,
                    pct(film.h_min, h_min),
                    pct(film.h_min, h_dh),
                    film.p_max * 1e-9,
                    film.iterations,
                );
                if g + 1 == grids.len() && upwind == Upwind::Second {
                    profiles.push((p_hertz, c, film));
                }
            }
        }
    }
    let mut f = std::io::BufWriter::new(std::fs::File::create(&out).expect("output file"));
    writeln!(f, "p_hertz_pa,x_over_b,p_over_p_hertz,h_m").expect("write");
    for (p_hertz, c, film) in &profiles {
        let (b, _) = c.hertz();
        for k in 0..film.x.len() {
            writeln!(
                f,
                "{p_hertz:e},{:.6},{:.6},{:.6e}",
                film.x[k] / b,
                film.p[k] / p_hertz,
                film.h[k]
            )
            .expect("write");
        }
    }
    eprintln!("profiles written to {out}");
}
