"""The thesis' model-variant study (§4.3, Tab. 4.1-4.4, Fig. 4.7 and 4.10-4.13): six variants of
the full model at the four measured operating points of the Tribo test rig, with the reference
pump's geometry and a worn bore.

    python run_variants.py [--fmu out/PistonGap.fmu] [--grid 35 25] [--revolutions 2]
                           [--support block_sector] [--jobs 2] [--out DIR] [--docs docs/variant-study.md]

Variants (the thesis' order): the full model (deformation of the block and the piston, EHD
squeeze, compressible oil, linear correction); without EHD squeeze; incompressible; the
piston's pressure deformation counted in h_K; the iterative correction; the velocity
correction. Operating points: 503 rpm (502 at 190 bar), inlet/outlet 19/80, 20/119, 21/150 and
23/194 bar, oil at 42 °C, ideal valve plate (20° transitions), swash angle 14° (the reference
pump's; the test rig's is not given). The bore is `example-systems/profiles/worn_bore.csv`,
scaled to 40 % of its depth at 80 bar (the thesis scales its measured profile down for the new
bushing of that point, Fig. 4.6; its figures give no scale).

Every run simulates `--revolutions` revolutions through fmpy at 1° steps and keeps the last;
its results go to `DIR/<point>-<variant>.csv`, which a rerun reuses (delete them to run again).
Writes one figure per point (friction over shaft angle, one panel per variant, as Fig. 4.7)
and `DIR/variants.md` (the table); `--docs FILE` also puts the table into FILE between the
markers `<!-- variants:table -->` and `<!-- /variants:table -->`, and the figures into the
folder `variant-study` next to it.
"""

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from pistongap_sim import INPUTS, PITCH, valve_plate_pressure  # noqa: E402

#: Tab. 4.1-4.4: name, speed (rpm), inlet and outlet pressure (bar), wear-profile scale.
POINTS = [
    ("80bar", 503.0, 19.0, 80.0, 0.4),
    ("120bar", 503.0, 20.0, 119.0, 1.0),
    ("150bar", 503.0, 21.0, 150.0, 1.0),
    ("190bar", 502.0, 23.0, 194.0, 1.0),
]
#: Enumeration values of modelDescription/variables.toml.
LINEAR, VELOCITY, ITERATIVE = 1, 2, 3
SUPPORTS = {"held_tube": 1, "block_sector": 2}
#: The variants: label, start values over the full model's.
VARIANTS = [
    ("full model (linear correction)", {}),
    ("without EHD squeeze", {"ehd_squeeze": False}),
    ("incompressible", {"compressibility": False}),
    ("piston deformation in h_K", {"piston_deformation_in_hK": True}),
    ("iterative correction", {"correction_method": ITERATIVE}),
    ("velocity correction", {"correction_method": VELOCITY}),
]
OUTPUTS = ["shaft_angle", "F_friction", "Q_leak_mean", "P_loss_mean", "F_friction_mean", "h_min_film",
           "h_min_rigid", "F_correction_ratio", "unconverged_coupling_steps", "unconverged_balance_steps",
           "penetrating_steps", "overloaded_steps"]
T_OIL = 42.0 + 273.15
SWASH_DEG = 14.0


def scaled_profile(scale: float, out: Path) -> str:
    """The worn bore with its depth scaled (a copy in `out`), or the file itself."""
    source = HERE.parent / "profiles" / "worn_bore.csv"
    if scale == 1.0:
        return str(source)
    lines = []
    for line in source.read_text().splitlines():
        parts = line.split(",")
        if line.startswith("#") or not parts[-1].strip()[:1].isdigit():
            lines.append(line)
        else:
            lines.append(",".join(parts[:-1] + [f"{float(parts[-1]) * scale:.4e}"]))
    path = out / f"worn_bore_x{scale:g}.csv"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def run(job):
    """One variant at one point: the last revolution per 1° step, written to its CSV."""
    fmu, path, grid, revolutions, support, point, variant = job
    from fmpy import simulate_fmu

    name, rpm, p_in, p_out, scale = point
    _, changes = variant
    omega = rpm * np.pi / 30.0
    h = np.radians(1.0) / omega
    t_end = revolutions * 2 * np.pi / omega
    t = np.arange(0.0, t_end + 0.5 * h, 0.25 * h)
    sig = np.zeros(len(t), dtype=INPUTS)
    sig["time"], sig["shaft_speed"] = t, omega
    for name, shift in (("p_DC", 0.0), ("p_DC_lead", PITCH), ("p_DC_trail", -PITCH)):
        sig[name] = valve_plate_pressure(omega * t + shift, p_out * 1e5, p_in * 1e5)
    sig["swash_angle"] = np.radians(SWASH_DEG)
    start = {
        "n_circ": grid[0], "n_axial": grid[1], "T_film": T_OIL, "deformation": True,
        "bushing_support": SUPPORTS[support], "bore_profile": scaled_profile(scale, Path(path).parent),
        "p_DC": float(sig["p_DC"][0]),
    }
    start.update(changes)
    t0 = time.perf_counter()
    res = simulate_fmu(fmu, stop_time=t_end, output_interval=h, input=sig, output=OUTPUTS, start_values=start)
    wall = time.perf_counter() - t0
    last = res[-360:]
    header = ",".join(OUTPUTS) + f"  # wall {wall:.1f} s"
    np.savetxt(path, np.column_stack([last[x] for x in OUTPUTS]), delimiter=",", header=header)
    return path


def summary(data: np.ndarray) -> dict:
    col = {x: data[:, k] for k, x in enumerate(OUTPUTS)}
    return {
        "leakage": col["Q_leak_mean"].mean() * 6e4,
        "loss": col["P_loss_mean"].mean(),
        "friction": np.abs(col["F_friction"]).max(),
        # Unsteadiness: the RMS of the friction's second difference over 1° (a smooth curve's
        # is small; an oscillation from one step to the next shows in it).
        "jitter": np.sqrt(np.mean(np.diff(col["F_friction"], 2) ** 2)),
        "h_min": col["h_min_film"].min() * 1e6,
        "ratio": col["F_correction_ratio"].max(),
        "unconverged": int(col["unconverged_coupling_steps"].sum() + col["unconverged_balance_steps"].sum()),
        "warnings": int(col["penetrating_steps"].sum() + col["overloaded_steps"].sum()),
    }


def table(results) -> str:
    rows = ["| point | variant | mean leakage | mean power loss | peak friction | friction's second difference per degree (RMS) | smallest film | largest correction ratio | unconverged steps | penetrating or overloaded steps |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for (point, label), s in results.items():
        rows.append(f"| {point} | {label} | {s['leakage']:.5f} l/min | {s['loss']:.2f} W | {s['friction']:.1f} N | {s['jitter']:.3f} N | "
                    f"{s['h_min']:.3f} µm | {s['ratio']:.4f} | {s['unconverged']} | {s['warnings']} |")
    return "\n".join(rows) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=str(HERE.parents[1] / "out" / "PistonGap.fmu"))
    ap.add_argument("--grid", type=int, nargs=2, default=[35, 25], metavar=("N_CIRC", "N_AXIAL"))
    ap.add_argument("--revolutions", type=int, default=2)
    ap.add_argument("--support", choices=sorted(SUPPORTS), default="block_sector")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=str(HERE / "output"))
    ap.add_argument("--docs", default=None)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    jobs, paths = [], {}
    for point in POINTS:
        for k, variant in enumerate(VARIANTS):
            path = out / f"{point[0]}-{k + 1}.csv"
            paths[(point[0], variant[0])] = path
            if not path.exists():
                jobs.append((args.fmu, str(path), args.grid, args.revolutions, args.support, point, variant))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for done, path in enumerate(pool.map(run, jobs), 1):
            print(f"[{done}/{len(jobs)}] {Path(path).name} after {time.perf_counter() - t0:.0f} s", flush=True)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = {}
    for point in POINTS:
        fig, axes = plt.subplots(3, 2, figsize=(10, 9), sharex=True, sharey=True)
        for ax, (label, _) in zip(axes.flat, VARIANTS):
            data = np.loadtxt(paths[(point[0], label)], delimiter=",")
            results[(point[0], label)] = summary(data)
            deg = np.degrees(data[:, 0]) % 360
            order = np.argsort(deg)
            ax.plot(deg[order], data[order, 1], lw=1)
            ax.set_title(label, fontsize=9)
            ax.grid(alpha=0.3)
        for ax in axes[-1]:
            ax.set_xlabel("shaft angle [deg]")
        for ax in axes[:, 0]:
            ax.set_ylabel("axial friction [N]")
        fig.suptitle(f"{point[1]:.0f} rpm, {point[2]:.0f}/{point[3]:.0f} bar, {T_OIL - 273.15:.0f} °C, "
                     f"{args.grid[0]} x {args.grid[1]} cells, {args.support}")
        fig.tight_layout()
        fig.savefig(out / f"friction-{point[0]}.png", dpi=110)
        if args.docs:
            figures = Path(args.docs).parent / "variant-study"
            figures.mkdir(exist_ok=True)
            fig.savefig(figures / f"friction-{point[0]}.png", dpi=80)
        plt.close(fig)
    text = table(results)
    (out / "variants.md").write_text(text)
    print(text)
    if args.docs:
        doc = Path(args.docs)
        s = doc.read_text()
        a, b = "<!-- variants:table -->\n", "<!-- /variants:table -->"
        i, j = s.index(a) + len(a), s.index(b)
        doc.write_text(s[:i] + text + s[j:])
        print(f"wrote the table into {doc}")


if __name__ == "__main__":
    main()
