"""What the pressure sensors behind capillary holes in the bore show, against the film pressure
at their holes (thesis 7.1-7.4, the EHD test rig): one revolution after a settling one, through
fmpy, at the EHD rig's operating point (1000 rpm, 25 / 175 bar) or any other.

    .venv/bin/python example-systems/measurement/sensor_pressures.py [--speed 1000] [--p-hp 175]
        [--p-lp 25] [--swash 14] [--grid 35 25] [--volume-scale 1] [--fmu out/PistonGap.fmu]
        [--out DIR]

Each sensor's oil must flow in through the thin film around its hole, so it follows the film
with the time constant `tau = 6 V mu ln(R_o/R_i) / (K pi h^3)`: where the film over the hole is
thin, the sensor lags and smooths the film's pressure. Prints per sensor the film's and the
sensor's range, the largest difference and the shaft angle by which the sensor's curve lags
(the shift of the film's curve that matches it best); draws both curves per sensor
(DIR/sensor_pressures.png).
"""

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from pistongap_sim import reference_inputs  # noqa: E402

SENSORS = 3


def run(args):
    from fmpy import simulate_fmu

    p_hp, p_lp = args.p_hp * 1e5, args.p_lp * 1e5
    sig, t_end = reference_inputs(2.0, speed_rpm=args.speed, p_hp=p_hp, p_lp=p_lp, swash_deg=args.swash)
    names = [f"p_sensor_{k}" for k in range(1, SENSORS + 1)]
    names += [f"p_film_sensor_{k}" for k in range(1, SENSORS + 1)]
    start = {"n_circ": args.grid[0], "n_axial": args.grid[1], "p_case": p_lp}
    if args.volume_scale != 1.0:
        start["V_sensor"] = 1e-8 * args.volume_scale
    res = simulate_fmu(str(args.fmu), stop_time=t_end, output_interval=t_end / 720, input=sig,
                       start_values=start, output=["shaft_angle"] + names)
    last = slice(-361, -1)
    angle = (np.degrees(np.asarray(res["shaft_angle"][last], float)) % 360.0)
    sensor = np.array([res[f"p_sensor_{k}"][last] for k in range(1, SENSORS + 1)], float)
    film = np.array([res[f"p_film_sensor_{k}"][last] for k in range(1, SENSORS + 1)], float)
    return angle, sensor, film


def lag_degrees(sensor, film):
    """The shift (whole degrees, 0..90) of the film's curve that best matches the sensor's."""
    errors = [np.sum((sensor - np.roll(film, s)) ** 2) for s in range(91)]
    return int(np.argmin(errors))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", type=Path, default=HERE.parents[1] / "out" / "PistonGap.fmu")
    ap.add_argument("--speed", type=float, default=1000.0, help="rpm")
    ap.add_argument("--p-hp", type=float, default=175.0, help="bar")
    ap.add_argument("--p-lp", type=float, default=25.0, help="bar (also the case pressure)")
    ap.add_argument("--swash", type=float, default=14.0, help="deg")
    ap.add_argument("--grid", type=int, nargs=2, default=[35, 25])
    ap.add_argument("--volume-scale", type=float, default=1.0, help="V_sensor over its default (10 mm3)")
    ap.add_argument("--out", type=Path, default=Path("sensor-pressures"))
    args = ap.parse_args(argv)
    angle, sensor, film = run(args)
    print("sensor | film at the hole (bar) | sensor (bar) | largest difference (bar) | lag (deg)")
    rows = []
    for k in range(SENSORS):
        s, f = sensor[k] * 1e-5, film[k] * 1e-5
        rows.append(dict(film_bar=(f.min(), f.max()), sensor_bar=(s.min(), s.max()),
                         difference_bar=np.abs(s - f).max(), lag_deg=lag_degrees(s, f)))
        print(f"{k + 1} | {f.min():.1f} … {f.max():.1f} | {s.min():.1f} … {s.max():.1f} | "
              f"{rows[-1]['difference_bar']:.1f} | {rows[-1]['lag_deg']}")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no figure")
        return rows
    args.out.mkdir(parents=True, exist_ok=True)
    order = np.argsort(angle)
    fig, axes = plt.subplots(SENSORS, 1, figsize=(7, 2.4 * SENSORS), sharex=True)
    for k, ax in enumerate(axes):
        ax.plot(angle[order], film[k][order] * 1e-5, label="film at the hole")
        ax.plot(angle[order], sensor[k][order] * 1e-5, "--", label="sensor")
        ax.set_ylabel(f"sensor {k + 1}, bar")
        ax.grid(alpha=0.3)
    axes[0].legend()
    axes[-1].set_xlabel("shaft angle, deg")
    fig.tight_layout()
    path = args.out / "sensor_pressures.png"
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")
    return rows


if __name__ == "__main__":
    main()
