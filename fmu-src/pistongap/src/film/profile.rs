//! Surface profiles of the piston and the bore (physics.md §8): measured deviations of a
//! surface from its nominal cylinder, as one trace along the axis (1D, the same all
//! around) or as traces at several angles (2D).
//!
//! The file is CSV, what a profilometer export maps to:
//!
//! ```text
//! # comments and blank lines are skipped
//! z_m,deviation_m                  1D: axial position, radius deviation
//! z_m,angle_deg,deviation_m        2D: axial position, angle of the trace, radius deviation
//! ```
//!
//! `z_m` runs along the body from its reference end (the bore: the bushing's chamber end; the
//! piston: its flat end), strictly increasing within a trace; `angle_deg` is the angle of the
//! trace in the body's own frame, measured like the film's angle (from the `x` axis of
//! `e_DC_x` towards `y`); a 2D file lists its traces one after the other, each at one angle,
//! angles increasing, in `[0, 360)`. `deviation_m` is positive where material is missing (worn
//! away, or a piston turned smaller): on either body it opens the gap. Between points the
//! deviation is linear in `z` and, between traces, linear in the angle (periodic); beyond a
//! trace's ends it is held at the end values.

use crate::film::Film;
use crate::grid::GapGrid;
use std::f64::consts::TAU;

/// Largest number of points of one profile.
pub const MAX_POINTS: usize = 1_000_000;

/// One surface's measured deviation from its nominal radius.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceProfile {
    /// Traces sorted by angle (rad); a 1D profile has one, at angle 0.
    traces: Vec<Trace>,
}

#[derive(Debug, Clone, PartialEq)]
struct Trace {
    angle: f64,
    z: Vec<f64>,
    deviation: Vec<f64>,
}

impl Trace {
    /// The deviation at `z`, linear between points, held beyond the ends.
    fn at(&self, z: f64) -> f64 {
        let (zs, ds) = (&self.z, &self.deviation);
        if z <= zs[0] {
            return ds[0];
        }
        let last = zs.len() - 1;
        if z >= zs[last] {
            return ds[last];
        }
        let k = zs.partition_point(|&v| v <= z);
        let w = (z - zs[k - 1]) / (zs[k] - zs[k - 1]);
        ds[k - 1] + w * (ds[k] - ds[k - 1])
    }
}

impl SurfaceProfile {
    /// Reads the CSV text of a profile; an error names the line and what is wrong with it.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(k, l)| (k + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let Some((n_header, header)) = lines.next() else {
            return Err(
                "no header: expected `z_m,deviation_m` or `z_m,angle_deg,deviation_m`".into(),
            );
        };
        let columns: Vec<&str> = header.split(',').map(str::trim).collect();
        let two_d = match columns.as_slice() {
            ["z_m", "deviation_m"] => false,
            ["z_m", "angle_deg", "deviation_m"] => true,
            _ => {
                return Err(format!(
                    "line {n_header}: header `{header}`, expected `z_m,deviation_m` or `z_m,angle_deg,deviation_m`"
                ));
            }
        };
        let mut traces: Vec<Trace> = Vec::new();
        let mut points = 0;
        for (n, line) in lines {
            points += 1;
            if points > MAX_POINTS {
                return Err(format!("more than {MAX_POINTS} points"));
            }
            let values: Vec<&str> = line.split(',').map(str::trim).collect();
            if values.len() != columns.len() {
                return Err(format!(
                    "line {n}: {} values, expected {} ({header})",
                    values.len(),
                    columns.len()
                ));
            }
            let mut numbers = [0.0; 3];
            for (c, (v, name)) in values.iter().zip(&columns).enumerate() {
                numbers[c] = match v.parse::<f64>() {
                    Ok(x) if x.is_finite() => x,
                    _ => return Err(format!("line {n}: {name} = `{v}` is not a finite number")),
                };
            }
            let (z, angle, deviation) = if two_d {
                (numbers[0], numbers[1], numbers[2])
            } else {
                (numbers[0], 0.0, numbers[1])
            };
            if deviation.abs() > 1e-3 {
                return Err(format!(
                    "line {n}: deviation_m = {deviation} is more than 1 mm (metres expected)"
                ));
            }
            if !(0.0..360.0).contains(&angle) {
                return Err(format!("line {n}: angle_deg = {angle} is outside [0, 360)"));
            }
            let angle = angle.to_radians();
            match traces.last_mut() {
                Some(t) if t.angle == angle => {
                    let last = *t.z.last().expect("a trace has a point");
                    if z <= last {
                        return Err(format!(
                            "line {n}: z_m = {z} does not increase (previous {last})"
                        ));
                    }
                    t.z.push(z);
                    t.deviation.push(deviation);
                }
                Some(t) if angle < t.angle => {
                    return Err(format!(
                        "line {n}: angle_deg = {} after {}: traces must come in increasing angle",
                        angle.to_degrees(),
                        t.angle.to_degrees()
                    ));
                }
                _ => traces.push(Trace {
                    angle,
                    z: vec![z],
                    deviation: vec![deviation],
                }),
            }
        }
        if traces.is_empty() {
            return Err("no data lines".into());
        }
        Ok(Self { traces })
    }

    /// The deviation (positive: material missing) at axial position `z` (m, from the body's reference end) and
    /// angle `angle` (rad, in the body's frame), m.
    pub fn deviation(&self, z: f64, angle: f64) -> f64 {
        let t = &self.traces;
        if t.len() == 1 {
            return t[0].at(z);
        }
        let a = angle.rem_euclid(TAU);
        // The traces around `a`, periodically.
        let k = t.partition_point(|tr| tr.angle <= a);
        let (lo, hi) = if k == 0 || k == t.len() {
            (t.len() - 1, 0)
        } else {
            (k - 1, k)
        };
        let span = (t[hi].angle - t[lo].angle).rem_euclid(TAU);
        let w = if span > 0.0 {
            (a - t[lo].angle).rem_euclid(TAU) / span
        } else {
            0.0
        };
        (1.0 - w) * t[lo].at(z) + w * t[hi].at(z)
    }
}

impl SurfaceProfile {
    /// The film change of a bore profile on `grid`, whose DC end lies `offset` (m) from the
    /// bushing's chamber end: `+deviation`.
    pub fn bore_film(&self, grid: &GapGrid, offset: f64) -> Film {
        Film::from_fn(grid, |theta, y| self.deviation(offset + y, theta))
    }

    /// The film change of a piston profile on `grid`, whose DC end lies `offset` (m) from the
    /// piston's flat end, the piston spun by `spin` (rad) from its reference angle: the film
    /// angle `theta` sees the piston's `theta - spin`; `+deviation`.
    pub fn piston_film(&self, grid: &GapGrid, offset: f64, spin: f64) -> Film {
        Film::from_fn(grid, |theta, y| self.deviation(offset + y, theta - spin))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_1d_profile_is_linear_between_points_and_held_beyond() {
        let p =
            SurfaceProfile::parse("# worn\nz_m,deviation_m\n0,2e-6\n0.01,0\n0.02,1e-6\n").unwrap();
        assert_eq!(p.deviation(-1.0, 0.0), 2e-6);
        assert!((p.deviation(0.005, 3.0) - 1e-6).abs() < 1e-18);
        assert!((p.deviation(0.015, 1.0) - 0.5e-6).abs() < 1e-18);
        assert_eq!(p.deviation(1.0, 0.0), 1e-6);
    }

    #[test]
    fn a_2d_profile_interpolates_between_traces_periodically() {
        let text = "z_m,angle_deg,deviation_m\n0,0,0\n1,0,0\n0,90,4e-6\n1,90,4e-6\n0,180,0\n1,180,0\n0,270,0\n1,270,0\n";
        let p = SurfaceProfile::parse(text).unwrap();
        assert!((p.deviation(0.5, 45f64.to_radians()) - 2e-6).abs() < 1e-15);
        assert!((p.deviation(0.5, 90f64.to_radians()) - 4e-6).abs() < 1e-15);
        assert!((p.deviation(0.5, 315f64.to_radians())).abs() < 1e-15);
        assert!((p.deviation(0.5, (90f64 - 360.0).to_radians()) - 4e-6).abs() < 1e-15);
    }

    #[test]
    fn malformed_profiles_are_refused_naming_the_line() {
        for (text, says) in [
            ("", "no header"),
            ("z,dev\n0,0\n", "line 1"),
            ("z_m,deviation_m\n0\n", "line 2: 1 values"),
            ("z_m,deviation_m\n0,NaN\n", "line 2: deviation_m = `NaN`"),
            ("z_m,deviation_m\n0,0\n1,x\n", "line 3"),
            ("z_m,deviation_m\n0,0\n0,1e-6\n", "does not increase"),
            ("z_m,deviation_m\n0,0.01\n", "more than 1 mm"),
            (
                "z_m,angle_deg,deviation_m\n0,90,0\n0,0,0\n",
                "increasing angle",
            ),
            ("z_m,angle_deg,deviation_m\n0,360,0\n", "outside [0, 360)"),
            ("z_m,deviation_m\n# nothing\n", "no data"),
        ] {
            let e = SurfaceProfile::parse(text).unwrap_err();
            assert!(e.contains(says), "{text:?}: {e}");
        }
    }
}
