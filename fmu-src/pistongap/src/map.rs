//! The fast map mode (`model_mode = map`): the gap's outputs over a revolution interpolated from
//! a map of settled operating points, instead of solved.
//!
//! A map holds, for every point of a full grid of shaft speeds, high pressures and swash angles,
//! the per-angle curves of one piston's outputs over a settled revolution (as
//! `example-systems/efficiency-map/run_map.py` makes them). At run time the curves are
//! interpolated multilinearly between the operating points and linearly, periodically, in shaft
//! angle. The losses are interpolated as friction-like factors: the mechanical loss divided by
//! the shaft speed and the volumetric loss divided by the high pressure at each of the map's
//! points, the result multiplied back by the instant's speed and pressure. A viscous loss grows
//! as the speed squared and a leakage loss as the pressure squared; interpolated directly, such
//! a curve is overestimated between the points (by 18 % half way from 1000 to 2500 rpm), as
//! factors it is exact. What the map cannot know — the micro-motion, the film, the temperatures — is not an
//! output in this mode. The map also lists the parameters it was made with, so that a map made
//! for another pump is refused rather than used.
//!
//! File format (CSV, `#` lines are comments):
//!
//! ```text
//! # pistongap gap map 1
//! # parameter d_K = 0.019
//! speed_rpm,p_hp_bar,swash_deg,shaft_angle_deg,F_friction_N,M_friction_Nm,Q_leak_m3_s,P_loss_W,P_loss_mech_W
//! 1500,100,14,1,...
//! ```
//!
//! One row per operating point and shaft angle; every operating point has the same angles,
//! equally spaced over one revolution.

use std::f64::consts::{PI, TAU};

/// The first line of a map file (its format's name and version).
pub const MAP_HEADER: &str = "# pistongap gap map 1";

/// The columns of a map file.
pub const MAP_COLUMNS: [&str; 9] = [
    "speed_rpm",
    "p_hp_bar",
    "swash_deg",
    "shaft_angle_deg",
    "F_friction_N",
    "M_friction_Nm",
    "Q_leak_m3_s",
    "P_loss_W",
    "P_loss_mech_W",
];

/// The outputs a map holds, in the order of its columns after the operating point and angle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MapOutputs {
    pub f_friction: f64,
    pub m_friction: f64,
    pub q_leak: f64,
    pub p_loss: f64,
    pub p_loss_mech: f64,
}

impl MapOutputs {
    fn from_array(a: [f64; 5]) -> Self {
        Self {
            f_friction: a[0],
            m_friction: a[1],
            q_leak: a[2],
            p_loss: a[3],
            p_loss_mech: a[4],
        }
    }
}

/// A map of settled operating points (see the module's text).
#[derive(Debug, Clone, PartialEq)]
pub struct GapMap {
    /// Shaft speeds (rad/s), high pressures (Pa) and swash angles (rad), each increasing.
    pub speeds: Vec<f64>,
    pub pressures: Vec<f64>,
    pub swash: Vec<f64>,
    /// Shaft angles of the curves' samples, rad, equally spaced over one revolution.
    pub angles: Vec<f64>,
    /// `values[((a * np + b) * ns + c) * na + k]`: the outputs at speed `a`, pressure `b`,
    /// swash `c` and angle `k`.
    values: Vec<[f64; 5]>,
    /// The parameters the map was made with (`# parameter NAME = VALUE` lines).
    pub parameters: Vec<(String, f64)>,
}

/// The sorted distinct values of `x`, merged within a relative 1e-9.
fn axis(mut x: Vec<f64>) -> Vec<f64> {
    x.sort_by(f64::total_cmp);
    x.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs().max(1e-300));
    x
}

/// The index of `v` on `axis` (within a relative 1e-9).
fn position(axis: &[f64], v: f64) -> Option<usize> {
    axis.iter()
        .position(|&a| (a - v).abs() <= 1e-9 * a.abs().max(1e-300))
}

/// Where `v` lies on `axis`: the two neighbours and the weight of the upper one; `None` outside
/// (an axis of one value holds only that value, within a relative 1e-9).
fn bracket(axis: &[f64], v: f64) -> Option<(usize, usize, f64)> {
    let last = axis.len() - 1;
    let slack = 1e-9 * axis[last].abs().max(axis[0].abs()).max(1e-300);
    if !(v >= axis[0] - slack && v <= axis[last] + slack) {
        return None;
    }
    if last == 0 {
        return Some((0, 0, 0.0));
    }
    let hi = axis.partition_point(|&a| a < v).clamp(1, last);
    let w = ((v - axis[hi - 1]) / (axis[hi] - axis[hi - 1])).clamp(0.0, 1.0);
    Some((hi - 1, hi, w))
}

impl GapMap {
    /// Reads a map file's text; the error says what is wrong and where.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut lines = text.lines().enumerate();
        match lines.next() {
            Some((_, l)) if l.trim() == MAP_HEADER => {}
            _ => {
                return Err(format!(
                    "not a gap map: the first line must be \"{MAP_HEADER}\""
                ));
            }
        }
        let mut parameters = Vec::new();
        let mut rows: Vec<[f64; 9]> = Vec::new();
        let mut header_seen = false;
        for (n, line) in lines {
            let line = line.trim();
            let at = |what: String| format!("line {}: {what}", n + 1);
            if let Some(comment) = line.strip_prefix('#') {
                if let Some(p) = comment.trim().strip_prefix("parameter ") {
                    let (name, value) = p.split_once('=').ok_or_else(|| {
                        at(format!("\"{line}\" is not \"# parameter NAME = VALUE\""))
                    })?;
                    let value: f64 = value.trim().parse().map_err(|_| {
                        at(format!(
                            "the value of parameter {} is not a number",
                            name.trim()
                        ))
                    })?;
                    parameters.push((name.trim().to_string(), value));
                }
                continue;
            }
            if line.is_empty() {
                continue;
            }
            if !header_seen {
                let names: Vec<&str> = line.split(',').map(str::trim).collect();
                if names != MAP_COLUMNS {
                    return Err(at(format!("the columns must be {}", MAP_COLUMNS.join(","))));
                }
                header_seen = true;
                continue;
            }
            let cells: Vec<f64> = line
                .split(',')
                .map(|c| c.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| at("a value is not a number".into()))?;
            let row: [f64; 9] = cells
                .try_into()
                .map_err(|_| at(format!("needs {} values", MAP_COLUMNS.len())))?;
            if let Some(bad) = row.iter().find(|v| !v.is_finite()) {
                return Err(at(format!("value {bad} is not finite")));
            }
            rows.push(row);
        }
        if rows.is_empty() {
            return Err("the map has no rows".into());
        }
        let rpm = PI / 30.0;
        let speeds = axis(rows.iter().map(|r| r[0] * rpm).collect());
        let pressures = axis(rows.iter().map(|r| r[1] * 1e5).collect());
        let swash = axis(rows.iter().map(|r| r[2].to_radians()).collect());
        let angles = axis(
            rows.iter()
                .map(|r| r[3].to_radians().rem_euclid(TAU))
                .collect(),
        );
        let (na, points) = (angles.len(), speeds.len() * pressures.len() * swash.len());
        if na < 4 || rows.len() != points * na {
            return Err(format!(
                "not a full grid: {} rows for {} speeds x {} pressures x {} swash angles x {na} shaft angles (at least 4)",
                rows.len(),
                speeds.len(),
                pressures.len(),
                swash.len()
            ));
        }
        let step = TAU / na as f64;
        if let Some(k) = (0..na).find(|&k| (angles[k] - angles[0] - k as f64 * step).abs() > 1e-6) {
            return Err(format!(
                "the shaft angles must be equally spaced over one revolution ({na} of {:.4} deg), but angle {k} is {:.4} deg",
                step.to_degrees(),
                angles[k].to_degrees()
            ));
        }
        if speeds[0] <= 0.0 || pressures[0] <= 0.0 {
            return Err("the map's speeds and high pressures must be above 0".into());
        }
        let mut values = vec![None; points * na];
        for r in &rows {
            let idx = (|| {
                let a = position(&speeds, r[0] * rpm)?;
                let b = position(&pressures, r[1] * 1e5)?;
                let c = position(&swash, r[2].to_radians())?;
                let k = position(&angles, r[3].to_radians().rem_euclid(TAU))?;
                Some(((a * pressures.len() + b) * swash.len() + c) * na + k)
            })()
            .expect("every value is on its axis");
            if values[idx]
                .replace([r[4], r[5], r[6], r[7], r[8]])
                .is_some()
            {
                return Err(format!(
                    "the operating point {} rpm, {} bar, {} deg has shaft angle {} deg twice",
                    r[0], r[1], r[2], r[3]
                ));
            }
        }
        let values = values
            .into_iter()
            .collect::<Option<Vec<_>>>()
            .ok_or("not a full grid: an operating point misses a shaft angle")?;
        Ok(Self {
            speeds,
            pressures,
            swash,
            angles,
            values,
            parameters,
        })
    }

    /// The outputs at shaft speed `omega` (rad/s), high pressure `p_hp` (Pa), swash angle
    /// `beta` (rad) and shaft angle `phi` (rad, any range); an operating point outside the map is
    /// an error that names the input and the map's range.
    pub fn at(&self, omega: f64, p_hp: f64, beta: f64, phi: f64) -> Result<MapOutputs, String> {
        // Six decimals: rpm and bar from rad/s and Pa without the round-off of the conversion.
        let short = |x: f64| (x * 1e6).round() / 1e6;
        let outside = |name: &str, v: f64, axis: &[f64], scale: f64, unit: &str| {
            format!(
                "{name} = {} {unit} lies outside the map's {} … {} {unit}",
                short(v * scale),
                short(axis[0] * scale),
                short(axis[axis.len() - 1] * scale)
            )
        };
        let a = bracket(&self.speeds, omega)
            .ok_or_else(|| outside("shaft_speed", omega, &self.speeds, 30.0 / PI, "rpm"))?;
        let b = bracket(&self.pressures, p_hp)
            .ok_or_else(|| outside("p_HP", p_hp, &self.pressures, 1e-5, "bar"))?;
        let c = bracket(&self.swash, beta)
            .ok_or_else(|| outside("swash_angle", beta, &self.swash, 180.0 / PI, "deg"))?;
        let na = self.angles.len();
        let x = (phi - self.angles[0]).rem_euclid(TAU) / (TAU / na as f64);
        let k0 = (x.floor() as usize).min(na - 1);
        let (k1, wk) = ((k0 + 1) % na, x - k0 as f64);
        let (np, ns) = (self.pressures.len(), self.swash.len());
        // Friction, torque, leakage; mechanical loss over speed; volumetric loss over pressure.
        let mut out = [0.0; 5];
        for (ia, wa) in [(a.0, 1.0 - a.2), (a.1, a.2)] {
            for (ib, wb) in [(b.0, 1.0 - b.2), (b.1, b.2)] {
                for (ic, wc) in [(c.0, 1.0 - c.2), (c.1, c.2)] {
                    let w = wa * wb * wc;
                    if w == 0.0 {
                        continue;
                    }
                    let base = ((ia * np + ib) * ns + ic) * na;
                    let (speed, pressure) = (self.speeds[ia], self.pressures[ib]);
                    for (ik, wi) in [(k0, 1.0 - wk), (k1, wk)] {
                        let [f, m, q, loss, mech] = self.values[base + ik];
                        let factors = [f, m, q, mech / speed, (loss - mech) / pressure];
                        for (o, x) in out.iter_mut().zip(factors) {
                            *o += w * wi * x;
                        }
                    }
                }
            }
        }
        let [f, m, q, mech, vol] = out;
        let (mech, vol) = (mech * omega, vol * p_hp);
        Ok(MapOutputs::from_array([f, m, q, mech + vol, mech]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The mechanical and the volumetric loss of the test map: a viscous loss growing as
    /// the speed squared, a leakage loss as the pressure squared, both rising with the angle
    /// index `k` (rpm, bar, k).
    fn losses(rpm: f64, bar: f64, k: f64) -> (f64, f64) {
        (
            1e-4 * rpm * rpm * (1.0 + 0.1 * k),
            1e-3 * bar * bar * (1.0 + 0.1 * k),
        )
    }

    /// A map of 2 speeds × 2 pressures × 1 swash angle × 8 angles whose outputs are known
    /// functions: `F = rpm + bar + 10 k` (`k` the angle's index), torque and leakage multiples
    /// of it, the losses of [`losses`].
    fn text() -> String {
        let mut s = format!(
            "{MAP_HEADER}\n# parameter d_K = 0.019\n{}\n",
            MAP_COLUMNS.join(",")
        );
        for rpm in [1000.0, 2000.0] {
            for bar in [100.0, 300.0] {
                for k in 0..8 {
                    let f = rpm + bar + 10.0 * k as f64;
                    let (mech, vol) = losses(rpm, bar, k as f64);
                    let angle = 45.0 * (k + 1) as f64;
                    s += &format!(
                        "{rpm},{bar},14,{angle},{f},{},{},{},{mech}\n",
                        -f,
                        1e-6 * f,
                        mech + vol
                    );
                }
            }
        }
        s
    }

    #[test]
    fn the_map_is_exact_at_its_points_and_linear_between() {
        let m = GapMap::parse(&text()).unwrap();
        assert_eq!(m.parameters, vec![("d_K".to_string(), 0.019)]);
        let rpm = PI / 30.0;
        let beta = 14f64.to_radians();
        // At a node: 45° is the first sample (k = 0), 360° (= 0°) the last (k = 7).
        let at =
            |n: f64, bar: f64, deg: f64| m.at(n * rpm, bar * 1e5, beta, deg.to_radians()).unwrap();
        assert!((at(1000.0, 100.0, 45.0).f_friction - 1100.0).abs() < 1e-9);
        assert!((at(2000.0, 300.0, 0.0).f_friction - 2370.0).abs() < 1e-9);
        // Between points and angles: multilinear, periodic in angle (360 → 405° wraps).
        let mid = at(1500.0, 200.0, 67.5);
        assert!((mid.f_friction - 1705.0).abs() < 1e-9, "{mid:?}");
        assert!((mid.m_friction + 1705.0).abs() < 1e-9 && (mid.q_leak - 1705e-6).abs() < 1e-15);
        // The losses as factors: exact for the speed-squared and pressure-squared laws.
        let (mech, vol) = losses(1500.0, 200.0, 0.5);
        assert!(
            (mid.p_loss_mech / mech - 1.0).abs() < 1e-12,
            "{} vs {mech}",
            mid.p_loss_mech
        );
        assert!(
            (mid.p_loss / (mech + vol) - 1.0).abs() < 1e-12,
            "{}",
            mid.p_loss
        );
        let wrap = at(1000.0, 100.0, 22.5 + 720.0);
        assert!(
            (wrap.f_friction - (1100.0 + 1170.0) / 2.0).abs() < 1e-9,
            "{wrap:?}"
        );
    }

    #[test]
    fn operating_points_outside_the_map_and_bad_files_are_refused_by_name() {
        let m = GapMap::parse(&text()).unwrap();
        let rpm = PI / 30.0;
        let beta = 14f64.to_radians();
        let e = m.at(2500.0 * rpm, 200e5, beta, 0.0).unwrap_err();
        assert!(
            e.contains("shaft_speed") && e.contains("1000") && e.contains("2000"),
            "{e}"
        );
        assert!(
            m.at(1500.0 * rpm, 50e5, beta, 0.0)
                .unwrap_err()
                .contains("p_HP")
        );
        assert!(
            m.at(1500.0 * rpm, 200e5, 15f64.to_radians(), 0.0)
                .unwrap_err()
                .contains("swash_angle")
        );
        let full = text();
        let cases = [
            (full.replacen(MAP_HEADER, "# some csv", 1), "not a gap map"),
            (full.replacen("F_friction_N", "F", 1), "columns"),
            (
                full.lines()
                    .filter(|l| !l.starts_with("2000,300,14,90"))
                    .collect::<Vec<_>>()
                    .join("\n"),
                "full grid",
            ),
            (
                full.replacen("1000,100,14,45,1100", "1000,100,14,45,NaN", 1),
                "not finite",
            ),
            (
                full.replacen("1000,100,14,90,1110", "1000,100,14,90,x", 1),
                "not a number",
            ),
        ];
        for (bad, says) in cases {
            let e = GapMap::parse(&bad).unwrap_err();
            assert!(e.contains(says), "{says}: {e}");
        }
    }
}
