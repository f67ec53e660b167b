"""Heat in the gap, settled (the deforming held tube and piston with the iterative correction,
or `--rigid`): the reference point (2500 rpm, 320/1 bar, 14°, chamber oil 45 °C,
case 60 °C) and the thesis' Tribo test-rig point of Tab. 4.2 (503 rpm, 119/20 bar, inlet 42 °C,
outlet 44 °C, drain 46 °C) with Roelands oil, run revolution after revolution on the ideal valve
plate until the solids change by less than `--tol` per revolution; against the isothermal model.

Writes per point a PNG of the temperatures on the gap at four shaft angles of the settled
revolution (film, bore surface, piston surface; from the FMU's fields) and the table of the
results (`--docs docs/heat.md` writes it into that document's block).

    .venv/bin/python example-systems/heat/run_heat.py [--grid 35 25] [--quick]
        [--docs docs/heat.md --figures docs/heat]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from pistongap_sim import valve_plate_pressure  # noqa: E402

C = 273.15
#: name, speed (rpm), low and high port pressure (bar), chamber oil (°C: the mean of the
#: ports'), case oil (°C).
POINTS = [
    ("reference", 2500.0, 1.0, 320.0, 44.5, 60.0),
    ("Tribo 120 bar", 503.0, 20.0, 119.0, 43.0, 46.0),
]
#: Enumeration values of modelDescription/variables.toml.
FORMS = {"off": 1, "averaged": 2, "resolved": 3}
CONSTANT, ROELANDS = 1, 2
ITERATIVE = 3
SWASH_DEG = 14.0


class Piston:
    """One FMU instance stepped in 1° communication steps on the valve plate of a point."""

    def __init__(self, fmu_dir, md, point, grid, form, oil, fields=None, rigid=False):
        from fmpy.fmi2 import FMU2Slave

        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        _, rpm, p_lp, p_hp, t_dc, t_case = point
        self.omega = rpm * np.pi / 30.0
        self.p = (p_lp * 1e5, p_hp * 1e5)
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=fmu_dir, modelIdentifier="PistonGap",
                           instanceName="heat")
        s, vr = self.s, self.vr
        s.instantiate()
        s.setInteger([vr["n_circ"], vr["n_axial"], vr["film_energy"], vr["fluid_model"]],
                     [grid[0], grid[1], FORMS[form], oil])
        if not rigid:
            # The held tube and the piston deform; the contact loads them (iterative).
            s.setBoolean([vr["deformation"]], [True])
            s.setInteger([vr["correction_method"]], [ITERATIVE])
        if fields:
            s.setString([vr["fields_folder"]], [str(fields)])
            s.setReal([vr["fields_every"]], [np.radians(90.0)])
        s.setReal([vr["shaft_speed"], vr["swash_angle"], vr["T_DC"], vr["T_case"], vr["p_DC"]],
                  [self.omega, np.radians(SWASH_DEG), t_dc + C, t_case + C,
                   float(valve_plate_pressure(0.0, p_hp * 1e5, p_lp * 1e5))])
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        self.t, self.k = 0.0, 0

    def revolution(self):
        """One revolution: mean leakage (l/min), loss (W), leakage temperature (°C), and the
        internal steps whose film penetrates the bore or whose correction force exceeds the
        load (Warnings: states that contradict physics)."""
        s, vr = self.s, self.vr
        h = np.radians(1.0) / self.omega
        names = ["Q_leak_mean", "P_loss_mean", "T_leak", "penetrating_steps", "overloaded_steps"]
        sums = np.zeros(5)
        for _ in range(360):
            self.k += 1
            s.setReal([vr["p_DC"]], [float(valve_plate_pressure(np.radians(self.k - 0.5), self.p[1], self.p[0]))])
            s.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
            self.t += h
            sums += s.getReal([vr[n] for n in names])
        q, p, t_leak = sums[:3] / 360
        self.warnings = int(sums[3] + sums[4])
        return q * 6e4, p, t_leak - C

    def get(self, *names):
        return self.s.getReal([self.vr[n] for n in names])

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


def settle(fmu_dir, md, point, grid, form, tol, max_revolutions, fields, rigid):
    """Revolutions until the solids change by less than `tol`: the last revolution's results."""
    piston = Piston(fmu_dir, md, point, grid, form, ROELANDS, fields, rigid)
    t0 = time.perf_counter()
    revolutions, change = 0, np.inf
    while revolutions < 2 or (change > tol and revolutions < max_revolutions):
        q, p, t_leak = piston.revolution()
        revolutions += 1
        (change,) = piston.get("thermal_change")
    wall = time.perf_counter() - t0
    warnings = piston.warnings
    t_film, t_piston, t_bore, q_p, q_b = piston.get("T_film_max", "T_piston_max", "T_bore_max",
                                                     "Q_heat_piston", "Q_heat_bore")
    piston.close()
    return dict(form=form, revolutions=revolutions, settled=change <= tol, change=change, wall=wall,
                leakage=q, loss=p, t_leak=t_leak, warnings=warnings, t_film=t_film - C, t_piston=t_piston - C,
                t_bore=t_bore - C)


def isothermal(fmu_dir, md, point, grid, oil, rigid):
    piston = Piston(fmu_dir, md, point, grid, "off", oil, rigid=rigid)
    piston.revolution()
    q, p, _ = piston.revolution()
    piston.close()
    return dict(leakage=q, loss=p, warnings=piston.warnings)


def figure(fields: Path, png: Path, title: str, n_per_revolution: int = 4):
    """The last revolution's fields every 90°: film, bore and piston temperatures."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import meshio

    files = sorted(fields.glob("fields_*.vtu"))[-n_per_revolution:]
    rows = [("temperature_film_K", "film (mean across)"), ("temperature_bore_K", "bore surface"),
            ("temperature_piston_K", "piston surface")]
    data = []
    for f in files:
        m = meshio.read(f)
        cells = {k: np.concatenate(v) for k, v in m.cell_data.items()}
        data.append(cells)
    lo = min(min(d[k].min() for d in data) for k, _ in rows) - C
    hi = max(max(d[k].max() for d in data) for k, _ in rows) - C
    fig, axes = plt.subplots(3, len(files), figsize=(3.2 * len(files), 7.5), sharex=True, sharey=True,
                             constrained_layout=True)
    for col, (f, d) in enumerate(zip(files, data)):
        z = meshio.read(f).points[:, 2]
        # The corner points run around first: n_circ + 1 of them per row.
        nc = int(np.argmax(z != z[0])) - 1
        na = d[rows[0][0]].size // nc
        for row, (key, label) in enumerate(rows):
            ax = axes[row, col]
            image = ax.imshow((d[key].reshape(na, nc) - C), origin="lower", aspect="auto", vmin=lo, vmax=hi,
                              extent=[0, 360, 0, 1], cmap="inferno")
            if row == 0:
                # The fields are written every 90° from the start.
                ax.set_title(f"shaft angle {90 * int(f.stem.split('_')[-1]) % 360}°")
            if col == 0:
                ax.set_ylabel(f"{label}\nDC end → case end")
            if row == 2:
                ax.set_xlabel("angle around the piston (°)")
    fig.colorbar(image, ax=axes, label="temperature (°C)", shrink=0.8)
    fig.suptitle(title)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def table(results) -> str:
    rows = ["| point | model | revolutions to settle | wall time | mean leakage | mean power loss | T_leak | T_film max | T_piston max | T_bore max | steps with Warnings |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, runs in results.items():
        for label, r in runs:
            if "revolutions" in r:
                settled = f"{r['revolutions']}" + ("" if r["settled"] else f" (not settled: {r['change']:.2f} K)")
                rows.append(f"| {name} | {label} | {settled} | {r['wall']:.0f} s | {r['leakage']:.5f} l/min | {r['loss']:.2f} W | "
                            f"{r['t_leak']:.1f} °C | {r['t_film']:.1f} °C | {r['t_piston']:.1f} °C | {r['t_bore']:.1f} °C | {r['warnings']} |")
            else:
                rows.append(f"| {name} | {label} | | | {r['leakage']:.5f} l/min | {r['loss']:.2f} W | | | | | {r['warnings']} |")
    return "\n".join(rows) + "\n"


def write_block(doc: Path, name: str, text: str):
    content = doc.read_text()
    begin, end = f"<!-- {name} -->", f"<!-- /{name} -->"
    a, b = content.index(begin), content.index(end)
    doc.write_text(content[:a] + begin + "\n" + text + content[b:])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=str(HERE.parents[1] / "out" / "PistonGap.fmu"))
    ap.add_argument("--grid", type=int, nargs=2, default=[35, 25], metavar=("N_CIRC", "N_AXIAL"))
    ap.add_argument("--tol", type=float, default=0.5, help="settled below this change per revolution, K")
    ap.add_argument("--max-revolutions", type=int, default=30)
    ap.add_argument("--quick", action="store_true", help="24 x 12 cells, at most 3 revolutions, averaged only")
    ap.add_argument("--rigid", action="store_true", help="the rigid film (default: the deforming held tube and piston, iterative correction)")
    ap.add_argument("--out", default=str(HERE / "output"))
    ap.add_argument("--docs", help="write the table into this document's block")
    ap.add_argument("--figures", help="write the figures here (default: --out)")
    args = ap.parse_args()
    from fmpy import extract, read_model_description

    grid, max_revolutions = (args.grid, args.max_revolutions) if not args.quick else ([24, 12], 3)
    forms = ["averaged"] if args.quick else ["averaged", "resolved"]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.figures:
        Path(args.figures).mkdir(parents=True, exist_ok=True)
    md = read_model_description(args.fmu)
    fmu_dir = extract(args.fmu)
    results = {}
    for point in POINTS:
        name = point[0]
        runs = [("isothermal, constant oil (18.5 mPa·s)", isothermal(fmu_dir, md, point, grid, CONSTANT, args.rigid)),
                ("isothermal, Roelands at T_film = 50 °C", isothermal(fmu_dir, md, point, grid, ROELANDS, args.rigid))]
        for form in forms:
            fields = out / f"fields-{name.replace(' ', '-')}-{form}"
            for old in fields.glob("*"):
                old.unlink()
            r = settle(fmu_dir, md, point, grid, form, args.tol, max_revolutions, fields, args.rigid)
            runs.append((f"heat, {form}", r))
            print(name, form, r, flush=True)
            png = Path(args.figures or out) / f"temperatures-{name.replace(' ', '-')}-{form}.png"
            film = "rigid film" if args.rigid else "deforming held tube and piston"
            figure(fields, png, f"{name}, {form} film energy, {film}, {grid[0]} x {grid[1]} cells: the settled revolution")
        results[name] = runs
    text = table(results)
    print(text)
    (out / "heat.md").write_text(text)
    if args.docs:
        write_block(Path(args.docs), "heat:table", text)


if __name__ == "__main__":
    main()
