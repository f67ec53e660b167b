"""Efficiency maps of the piston-cylinder gaps on Dask: a grid of operating points (speed,
high pressure, swash angle, and the oil temperatures with heat), each a settled periodic
simulation of one piston through fmpy, run on a Dask cluster.

    python run_map.py [--fmu out/PistonGap.fmu] [--speeds 1000 2500 3500] [--pressures 100 200 320]
                      [--swash 14] [--grid 35 25] [--tol 0.002] [--max-revolutions 8]
                      [--start NAME=VALUE ...] [--out DIR] [--workers 2 | --scheduler ADDRESS]

A point is settled when the revolution means of leakage and power loss change by less than
`--tol` (relative) from one revolution to the next; it stops unsettled after
`--max-revolutions` and says so. Each point's result (its revolution means and the per-angle
curves of its last revolution) goes to `DIR/points/<point>.json` as it arrives, so a rerun
computes only the points that are missing (delete a file to run it again). `--workers N` runs a
Dask `LocalCluster` of N worker processes here; `--scheduler tcp://host:8786` uses a running Dask
scheduler anywhere (the FMU and `pistongap_sim.py` are sent to its workers). Progress is printed
point by point.

The pump: nine pistons in periodic operation run the same curve one pitch angle (40 deg)
apart, so the pump's gap totals are nine times one piston's revolution means. With the
theoretical flow `Q_th = z A_K 2 R_B tan(beta) n` and the hydraulic power `dp Q_th`:
`eta_vol,gaps = 1 - Q_leak / Q_th`, `eta_hm,gaps = 1 - P_loss_mech / (dp Q_th)` and
`eta_gaps = 1 - P_loss / (dp Q_th)` (P_loss = friction loss + leakage loss). These are the
efficiencies as far as the piston gaps decide them: the slipper and valve-plate gaps, the
bearings and the churning losses are not modelled. Writes `DIR/map.csv` and, with at least two
speeds and two pressures, `DIR/map.png` (contours of gap loss, leakage and eta_gaps over speed
and pressure, one row per swash angle). `DIR/gap_map.csv` holds every point's per-angle curves
and the parameters they were made with: the FMU's map mode (`model_mode = map`, `map_file`)
interpolates it at run time.
"""

import argparse
import itertools
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SIM = HERE.parent / "pistongap_sim.py"
sys.path.insert(0, str(HERE.parent))

#: The reference pump (reference-pump.md): pistons, piston diameter, pitch diameter.
Z, D_K, D_B = 9, 19.464e-3, 84.16e-3
P_LOW = 1e5
RPM = np.pi / 30.0


def point_name(point: dict) -> str:
    """A file name for an operating point."""
    name = f"n{point['speed_rpm']:g}_p{point['p_hp_bar']:g}_b{point['swash_deg']:g}"
    if "T_oil_C" in point:
        name += f"_T{point['T_oil_C']:g}"
    return name


def theoretical_flow(point: dict) -> float:
    """The pump's theoretical flow at the point, m3/s."""
    stroke = D_B * np.tan(np.radians(point["swash_deg"]))
    return Z * np.pi * D_K**2 / 4 * stroke * point["speed_rpm"] / 60.0


def settle_point(fmu_bytes: bytes, point: dict, settings: dict) -> dict:
    """Runs one piston at `point` revolution by revolution (1 deg communication steps, the
    ideal valve plate) until its revolution means of leakage and loss settle; returns them
    with the per-angle curves of the last revolution. Runs on a Dask worker."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from pistongap_sim import PITCH, valve_plate_pressure

    started = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "PistonGap.fmu"
        path.write_bytes(fmu_bytes)
        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), str(Path(tmp) / "unzip")),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=point_name(point))
        slave.instantiate()
        try:
            result = _settle(slave, vr, point, settings, PITCH, valve_plate_pressure, started)
            result["parameters"] = parameter_values(slave, md)
            return result
        finally:
            slave.terminate()
            slave.freeInstance()


def parameter_values(slave, md) -> dict:
    """Every numeric parameter's value in the instance (what a gap map records)."""
    values = {}
    for v in md.modelVariables:
        if v.causality != "parameter":
            continue
        if v.type == "Real":
            values[v.name] = slave.getReal([v.valueReference])[0]
        elif v.type in ("Integer", "Enumeration"):
            values[v.name] = float(slave.getInteger([v.valueReference])[0])
        elif v.type == "Boolean":
            values[v.name] = float(slave.getBoolean([v.valueReference])[0])
    return values


def _settle(slave, vr, point, settings, pitch, valve_plate, started) -> dict:
    n_circ, n_axial = settings["grid"]
    slave.setInteger([vr["n_circ"], vr["n_axial"]], [n_circ, n_axial])
    for name, value in settings.get("start", {}).items():
        if isinstance(value, bool):
            slave.setBoolean([vr[name]], [value])
        elif isinstance(value, int):
            slave.setInteger([vr[name]], [value])
        else:
            slave.setReal([vr[name]], [float(value)])
    omega = point["speed_rpm"] * RPM
    p_hp = point["p_hp_bar"] * 1e5
    beta = np.radians(point["swash_deg"])
    inputs = [vr[n] for n in ["shaft_speed", "swash_angle", "p_DC", "p_DC_lead", "p_DC_trail"]]
    temperatures = [vr["T_DC"], vr["T_case"]] if "T_oil_C" in point else []

    def set_inputs(phi):
        p = [float(valve_plate(phi + s, p_hp, P_LOW)) for s in (0.0, pitch, -pitch)]
        slave.setReal(inputs, [omega, beta] + p)
        if temperatures:
            t = point["T_oil_C"] + 273.15
            slave.setReal(temperatures, [t, t + settings.get("case_rise_K", 15.0)])

    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    set_inputs(0.0)
    slave.exitInitializationMode()
    names = ["Q_leak_mean", "P_loss_mean", "F_friction_mean", "F_friction", "Q_leak", "P_loss", "P_loss_mech",
             "h_min_film", "F_correction_ratio", "penetrating_steps", "overloaded_steps", "unconverged_balance_steps",
             "T_leak", "M_friction"]
    out = [vr[n] for n in names]
    h = np.radians(1.0) / omega
    history, change, curves = [], float("inf"), None
    for revolution in range(settings["max_revolutions"]):
        rows = []
        for k in range(360):
            t = (revolution * 360 + k) * h
            set_inputs(omega * t)
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            rows.append(slave.getReal(out))
        rows = np.array(rows)
        means = {"Q_leak": rows[:, 0].mean(), "P_loss": rows[:, 1].mean(), "F_friction": rows[:, 2].mean()}
        # The mechanical loss: the instantaneous values' mean (its step mean is not an output).
        means["P_loss_mech"] = rows[:, 6].mean()
        history.append(means)
        curves = rows
        if revolution > 0:
            a, b = history[-2], history[-1]
            change = max(abs(b[n] / a[n] - 1.0) for n in ("Q_leak", "P_loss"))
            if change < settings["tol"]:
                break
    last = history[-1]
    q_th = theoretical_flow(point)
    dp = p_hp - P_LOW
    return {
        "point": point,
        "settings": settings,
        "revolutions": len(history),
        "settled": bool(change < settings["tol"]),
        "change": float(change),
        "wall_s": time.time() - started,
        "piston": {k: float(v) for k, v in last.items()},
        "h_min_film": float(curves[:, 7].min()),
        # The leakage's temperature (with film_energy on; 0 without), its mean over the
        # revolution weighted by the leakage that leaves.
        "T_leak_C": _leak_temperature(curves[:, 4], curves[:, 12]),
        "F_correction_ratio_max": float(curves[:, 8].max()),
        # Internal steps of the last revolution that contradict physics or did not converge:
        # the point's figures are then not a prediction.
        "warnings": {"penetrating_steps": int(curves[:, 9].sum()), "overloaded_steps": int(curves[:, 10].sum()),
                     "unconverged_balance_steps": int(curves[:, 11].sum())},
        "pump": {
            "Q_leak": Z * float(last["Q_leak"]),
            "P_loss": Z * float(last["P_loss"]),
            "P_loss_mech": Z * float(last["P_loss_mech"]),
            "Q_th": q_th,
            "eta_vol_gaps": 1.0 - Z * float(last["Q_leak"]) / q_th,
            "eta_hm_gaps": 1.0 - Z * float(last["P_loss_mech"]) / (dp * q_th),
            "eta_gaps": 1.0 - Z * float(last["P_loss"]) / (dp * q_th),
        },
        "per_angle": {
            "shaft_angle_deg": list(range(1, 361)),
            "F_friction": curves[:, 3].tolist(),
            "Q_leak": curves[:, 4].tolist(),
            "P_loss": curves[:, 5].tolist(),
            "M_friction": curves[:, 13].tolist(),
            "P_loss_mech": curves[:, 6].tolist(),
        },
    }


def _leak_temperature(q, t) -> float | None:
    """The mixed-cup temperature of the leakage over a revolution, deg C (`None` without heat)."""
    out = np.clip(q, 0.0, None)
    if not np.any(t > 0.0) or out.sum() <= 0.0:
        return None
    return float((out * t).sum() / out.sum() - 273.15)


def operating_points(args) -> list:
    grid = itertools.product(args.speeds, args.pressures, args.swash, args.temperatures or [None])
    points = []
    for n, p, b, t in grid:
        point = {"speed_rpm": float(n), "p_hp_bar": float(p), "swash_deg": float(b)}
        if t is not None:
            point["T_oil_C"] = float(t)
        points.append(point)
    return points


def parse_start(items) -> dict:
    """`NAME=VALUE` start values: true/false, integers, or reals."""
    start = {}
    for item in items or []:
        name, value = item.split("=", 1)
        if value.lower() in ("true", "false"):
            start[name] = value.lower() == "true"
        else:
            try:
                start[name] = int(value)
            except ValueError:
                start[name] = float(value)
    return start


def client_for(args):
    from dask.distributed import Client, LocalCluster

    if args.scheduler:
        return Client(args.scheduler), None
    cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    return Client(cluster), cluster


def run_map(args) -> list:
    """Runs the points that have no stored result; returns all results of the map."""
    from dask.distributed import as_completed

    out = Path(args.out)
    (out / "points").mkdir(parents=True, exist_ok=True)
    settings = {"grid": list(args.grid), "tol": args.tol, "max_revolutions": args.max_revolutions,
                "start": parse_start(args.start), "curves": 2}
    points = operating_points(args)
    stored = {point_name(p): out / "points" / f"{point_name(p)}.json" for p in points}

    def reusable(p):
        f = stored[point_name(p)]
        return f.exists() and json.loads(f.read_text())["settings"] == settings

    todo = [p for p in points if not reusable(p)]
    print(f"{len(points)} operating points: {len(points) - len(todo)} stored, {len(todo)} to run", flush=True)
    if todo:
        client, cluster = client_for(args)
        try:
            client.upload_file(str(SIM))
            fmu = client.scatter(Path(args.fmu).read_bytes(), broadcast=True)
            futures = [client.submit(settle_point, fmu, p, settings, pure=False) for p in todo]
            for k, future in enumerate(as_completed(futures), 1):
                r = future.result()
                stored[point_name(r["point"])].write_text(json.dumps(r))
                state = "settled" if r["settled"] else "NOT settled"
                print(f"[{k}/{len(todo)}] {point_name(r['point'])}: {state} after {r['revolutions']} revolutions "
                      f"(change {r['change']:.2e}), leakage {r['pump']['Q_leak'] * 6e4:.3f} l/min, "
                      f"gap loss {r['pump']['P_loss']:.1f} W, eta_gaps {r['pump']['eta_gaps']:.4f}, "
                      f"{r['wall_s']:.1f} s", flush=True)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    results = [json.loads(stored[point_name(p)].read_text()) for p in points]
    write_csv(results, out / "map.csv")
    write_gap_map(results, out / "gap_map.csv")
    unsettled = [point_name(r["point"]) for r in results if not r["settled"]]
    if unsettled:
        print(f"Warning: not settled within {args.max_revolutions} revolutions: {', '.join(unsettled)}")
    flagged = [point_name(r["point"]) for r in results if any(r["warnings"].values())]
    if flagged:
        print(f"Warning: the film penetrates the bore, the correction force exceeds the load or a balance did "
              f"not converge at {', '.join(flagged)} (column 'warnings' of map.csv): not predictions")
    return results


def write_csv(results, path: Path):
    cols = ["speed_rpm", "p_hp_bar", "swash_deg", "T_oil_C", "revolutions", "settled", "Q_leak_l_min",
            "P_loss_W", "P_loss_mech_W", "eta_vol_gaps", "eta_hm_gaps", "eta_gaps", "h_min_film_um",
            "F_correction_ratio_max", "T_leak_C", "warnings"]
    lines = [",".join(cols)]
    for r in results:
        p, q = r["point"], r["pump"]
        lines.append(",".join(str(v) for v in [
            p["speed_rpm"], p["p_hp_bar"], p["swash_deg"], p.get("T_oil_C", ""), r["revolutions"], r["settled"],
            f"{q['Q_leak'] * 6e4:.6g}", f"{q['P_loss']:.6g}", f"{q['P_loss_mech']:.6g}", f"{q['eta_vol_gaps']:.6g}",
            f"{q['eta_hm_gaps']:.6g}", f"{q['eta_gaps']:.6g}", f"{r['h_min_film'] * 1e6:.4g}",
            f"{r['F_correction_ratio_max']:.4g}",
            "" if r.get("T_leak_C") is None else f"{r['T_leak_C']:.4g}",
            " ".join(f"{k}={v}" for k, v in r["warnings"].items() if v) or "none"]))
    path.write_text("\n".join(lines) + "\n")


def write_gap_map(results, path: Path) -> bool:
    """The map of the FMU's map mode (`model_mode = map`, `map_file`): the per-angle curves of
    every point and the parameters they were made with. Needs a full grid of speeds, pressures
    and swash angles at one oil temperature."""
    if len({r["point"].get("T_oil_C") for r in results}) > 1:
        print("gap_map.csv: the map mode has no temperature axis; not written for several oil temperatures")
        return False
    lines = ["# pistongap gap map 1",
             "# per-angle curves of one piston over a settled revolution (run_map.py), low pressure "
             f"{P_LOW / 1e5:g} bar"]
    lines += [f"# parameter {name} = {value!r}" for name, value in sorted(results[0]["parameters"].items())]
    lines.append("speed_rpm,p_hp_bar,swash_deg,shaft_angle_deg,F_friction_N,M_friction_Nm,Q_leak_m3_s,P_loss_W,"
                 "P_loss_mech_W")
    for r in results:
        p, c = r["point"], r["per_angle"]
        for k, angle in enumerate(c["shaft_angle_deg"]):
            lines.append(",".join(repr(float(x)) for x in (
                p["speed_rpm"], p["p_hp_bar"], p["swash_deg"], angle, c["F_friction"][k], c["M_friction"][k],
                c["Q_leak"][k], c["P_loss"][k], c["P_loss_mech"][k])))
    path.write_text("\n".join(lines) + "\n")
    return True


def plot(results, path: Path) -> bool:
    """Contours over speed and pressure, one row per swash angle (the first temperature)."""
    speeds = sorted({r["point"]["speed_rpm"] for r in results})
    pressures = sorted({r["point"]["p_hp_bar"] for r in results})
    swash = sorted({r["point"]["swash_deg"] for r in results})
    if len(speeds) < 2 or len(pressures) < 2:
        print("map.png needs at least two speeds and two pressures")
        return False
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    quantities = [("gap loss, pump (W)", lambda q: q["P_loss"]), ("leakage, pump (l/min)", lambda q: q["Q_leak"] * 6e4),
                  ("eta of the piston gaps", lambda q: q["eta_gaps"])]
    fig, axes = plt.subplots(len(swash), 3, figsize=(13, 3.6 * len(swash)), squeeze=False)
    for row, beta in enumerate(swash):
        at = {(r["point"]["speed_rpm"], r["point"]["p_hp_bar"]): r["pump"] for r in results
              if r["point"]["swash_deg"] == beta}
        for col, (label, value) in enumerate(quantities):
            z = np.array([[value(at[(n, p)]) if (n, p) in at else np.nan for n in speeds] for p in pressures])
            ax = axes[row][col]
            cs = ax.contourf(speeds, pressures, z, levels=12, cmap="viridis")
            ax.contour(speeds, pressures, z, levels=cs.levels, colors="k", linewidths=0.3)
            fig.colorbar(cs, ax=ax)
            ax.set_title(f"{label}, {beta:g} deg")
            ax.set_xlabel("speed (rpm)")
            ax.set_ylabel("high pressure (bar)")
    title = "Piston-cylinder gaps of the nine-piston pump (slipper and valve-plate gaps not modelled)"
    flagged = sum(1 for r in results if any(r["warnings"].values()))
    if flagged:
        title += (f"\nWarning: {flagged} of {len(results)} points have films that penetrate the bore, correction "
                  "forces above the load or unconverged balances: not predictions")
    fig.suptitle(title, color="k" if not flagged else "darkred")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return True


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default=str(HERE.parents[1] / "out" / "PistonGap.fmu"))
    ap.add_argument("--speeds", type=float, nargs="+", default=[1000.0, 2500.0, 3500.0], help="rpm")
    ap.add_argument("--pressures", type=float, nargs="+", default=[100.0, 200.0, 320.0], help="high pressure, bar")
    ap.add_argument("--swash", type=float, nargs="+", default=[14.0], help="swash angle, deg")
    ap.add_argument("--temperatures", type=float, nargs="+",
                    help="chamber oil, deg C (the case oil 15 K above; with film_energy on)")
    ap.add_argument("--grid", type=int, nargs=2, default=[35, 25])
    ap.add_argument("--tol", type=float, default=2e-3, help="settled: relative change per revolution")
    ap.add_argument("--max-revolutions", type=int, default=8)
    ap.add_argument("--start", nargs="*", help="FMU start values NAME=VALUE (e.g. film_energy=2)")
    ap.add_argument("--out", default=str(HERE / "output"))
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the local cluster")
    ap.add_argument("--scheduler", help="address of a running Dask scheduler (instead of a local cluster)")
    args = ap.parse_args(argv)
    results = run_map(args)
    plot(results, Path(args.out) / "map.png")
    return results


if __name__ == "__main__":
    main()
