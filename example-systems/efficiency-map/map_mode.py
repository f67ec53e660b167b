"""The FMU's fast map mode against its full model: a map of settled operating points made by
run_map.py, then operating points between the map's (held out of it) run both ways; prints the
interpolation error of the revolution means and of the per-angle curves. (The map mode's own
cost: `cargo bench -p pistongap --bench gap -- --map`; through fmpy the host's calls dominate.)

    .venv/bin/python example-systems/efficiency-map/map_mode.py [--fmu out/PistonGap.fmu]
        [--speeds 1000 2500 3500] [--pressures 100 200 320] [--held-out 1750:150 3000:260]
        [--grid 35 25] [--out DIR] [--workers 2]

The map's points and the held-out points are stored per point as run_map.py stores them, so a
rerun only repeats what is missing. Both runs of a held-out point use the same valve plate
(1 bar to its high pressure) and the same parameters; the full model's settled revolution is
the reference.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import run_map  # noqa: E402

QUANTITIES = ["Q_leak", "P_loss", "F_friction"]


def map_mode_revolution(fmu, gap_map, point, step_deg=1.0):
    """One revolution of the map mode at `point` with communication steps of `step_deg`: the
    per-degree outputs and the revolution means."""
    from fmpy import simulate_fmu

    omega = point["speed_rpm"] * run_map.RPM
    h = np.radians(step_deg) / omega
    n = int(round(360 / step_deg))
    start = {"model_mode": 2, "map_file": str(gap_map), "shaft_speed": omega, "p_HP": point["p_hp_bar"] * 1e5,
             "swash_angle": np.radians(point["swash_deg"])}
    res = simulate_fmu(str(fmu), stop_time=n * h, output_interval=h, start_values=start,
                       output=QUANTITIES + [f"{q}_mean" for q in QUANTITIES])
    curves = {q: np.asarray(res[q][1:n + 1], float) for q in QUANTITIES}
    means = {q: float(np.mean(res[f"{q}_mean"][1:n + 1])) for q in QUANTITIES}
    return curves, means


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default=str(HERE.parents[1] / "out" / "PistonGap.fmu"))
    ap.add_argument("--speeds", type=float, nargs="+", default=[1000.0, 2500.0, 3500.0])
    ap.add_argument("--pressures", type=float, nargs="+", default=[100.0, 200.0, 320.0])
    ap.add_argument("--swash", type=float, default=14.0)
    ap.add_argument("--held-out", nargs="+", default=["1750:150", "3000:260", "2500:250"],
                    help="RPM:BAR points between the map's")
    ap.add_argument("--grid", type=int, nargs=2, default=[35, 25])
    ap.add_argument("--max-revolutions", type=int, default=8)
    ap.add_argument("--tol", type=float, default=2e-3)
    ap.add_argument("--out", default=str(HERE / "output-map-mode"))
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    out = Path(args.out)
    common = ["--fmu", args.fmu, "--swash", str(args.swash), "--grid", *map(str, args.grid), "--tol", str(args.tol),
              "--max-revolutions", str(args.max_revolutions), "--workers", str(args.workers)]
    run_map.main(common + ["--speeds", *map(str, args.speeds), "--pressures", *map(str, args.pressures),
                           "--out", str(out / "map")])
    gap_map = out / "map" / "gap_map.csv"
    rows = []
    for item in args.held_out:
        rpm, bar = (float(x) for x in item.split(":"))
        [full] = run_map.main(common + ["--speeds", str(rpm), "--pressures", str(bar),
                                        "--out", str(out / "held-out" / item.replace(":", "_"))])
        point = full["point"]
        curves, means = map_mode_revolution(args.fmu, gap_map, point)
        row = {"point": f"{rpm:g} rpm, {bar:g} bar", "settled": full["settled"],
               "warnings": any(full["warnings"].values())}
        for q in QUANTITIES:
            ref_mean = full["piston"][q]
            ref_curve = np.asarray(full["per_angle"][q], float)
            row[q] = (means[q] / ref_mean - 1.0,
                      np.sqrt(np.mean((curves[q] - ref_curve) ** 2)) / np.abs(ref_curve).max())
        rows.append(row)
    print("\n| held-out point | mean leakage | mean loss | mean friction | curves (RMS / peak): leakage, loss, "
          "friction | the full model's reference |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        ref = ("settled" if r["settled"] else "NOT settled") + (", with Warnings" if r["warnings"] else "")
        print(f"| {r['point']} | {r['Q_leak'][0]:+.2%} | {r['P_loss'][0]:+.2%} | {r['F_friction'][0]:+.2%} | "
              f"{r['Q_leak'][1]:.2%}, {r['P_loss'][1]:.2%}, {r['F_friction'][1]:.2%} | {ref} |")
    return rows


if __name__ == "__main__":
    main()
