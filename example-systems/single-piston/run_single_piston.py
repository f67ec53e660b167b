"""One piston of the reference pump over several revolutions: drives PistonGap.fmu with the
ideal valve-plate pressure (reference-pump.md) and writes a CSV and a PNG plot of friction,
leakage, power loss and the smallest film over the shaft angle.

    python run_single_piston.py [--fmu out/PistonGap.fmu] [--revolutions 2] [--out DIR]
                                [--fields-every DEG]

With --fields-every the FMU also writes the gap's fields (VTK, for ParaView) into
DIR/fields/ every DEG of shaft angle, and the script plots maps of pressure, film and
contact stress at four angles of the last revolution into DIR/fields_map.png.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from pistongap_sim import OUTPUTS, REFERENCE, reference_inputs, valve_plate_pressure  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=str(HERE.parents[1] / "out" / "PistonGap.fmu"))
    ap.add_argument("--revolutions", type=float, default=2.0)
    ap.add_argument("--out", default=str(HERE / "output"))
    ap.add_argument("--step-deg", type=float, default=1.0, help="communication step, degrees of shaft angle")
    ap.add_argument("--fields-every", type=float, default=0.0, help="write the fields every DEG (0: none)")
    args = ap.parse_args()

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from fmpy import simulate_fmu

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sig, t_end = reference_inputs(args.revolutions)
    omega = REFERENCE["speed_rpm"] * np.pi / 30
    t0 = time.perf_counter()
    start = {}
    if args.fields_every > 0:
        start = {"fields_folder": str(out / "fields"), "fields_every": np.radians(args.fields_every)}
    res = simulate_fmu(args.fmu, stop_time=t_end, output_interval=np.radians(args.step_deg) / omega, input=sig,
                       output=OUTPUTS, start_values=start)
    wall = time.perf_counter() - t0

    deg = np.degrees(res["shaft_angle"])
    cols = {
        "time_s": res["time"],
        "shaft_angle_deg": deg,
        "p_DC_bar": valve_plate_pressure(res["shaft_angle"]) / 1e5,
        "F_friction_N": res["F_friction"],
        "M_friction_Nm": res["M_friction"],
        "Q_leak_l_min": res["Q_leak"] * 6e4,
        "P_loss_W": res["P_loss"],
        "P_loss_mech_W": res["P_loss_mech"],
        "P_loss_vol_W": res["P_loss_vol"],
        "h_min_film_um": res["h_min_film"] * 1e6,
        "p_max_film_bar": res["p_max_film"] / 1e5,
        "e_DC_x_um": res["e_DC_x"] * 1e6,
        "e_DC_y_um": res["e_DC_y"] * 1e6,
        "e_case_x_um": res["e_case_x"] * 1e6,
        "e_case_y_um": res["e_case_y"] * 1e6,
        "F_correction_ratio": res["F_correction_ratio"],
        "l_gap_mm": res["l_gap"] * 1e3,
    }
    csv = out / "single_piston.csv"
    np.savetxt(csv, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols), comments="", fmt="%.9g")

    last = deg >= deg[-1] - 360.0 - 1e-9
    phi = deg[last] - (deg[-1] - 360.0)
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    ax[0].plot(phi, res["F_friction"][last], label="F_friction")
    ax[0].set_ylabel("friction force [N]")
    ax[1].plot(phi, res["Q_leak"][last] * 6e4, label="Q_leak (case end)")
    ax[1].set_ylabel("leakage [l/min]")
    ax[2].plot(phi, res["P_loss"][last], label="total")
    ax[2].plot(phi, res["P_loss_mech"][last], label="mechanical")
    ax[2].plot(phi, res["P_loss_vol"][last], label="volumetric")
    ax[2].set_ylabel("power loss [W]")
    ax[2].legend()
    ax[3].plot(phi, res["h_min_film"][last] * 1e6)
    ax[3].axhline(0.1, color="grey", ls="--", lw=0.8, label="h_min (roughness)")
    ax[3].set_ylabel("smallest film [µm]")
    ax[3].set_xlabel("shaft angle [deg] (0 = ODC)")
    ax[3].legend()
    for a in ax:
        a.grid(alpha=0.3)
        a.axvline(180, color="k", lw=0.5)
    fig.suptitle(f"PistonGap, reference pump: {REFERENCE['speed_rpm']:.0f} rpm, 320/1 bar, 14°, last of {args.revolutions:g} revolutions")
    fig.tight_layout()
    png = out / "single_piston.png"
    fig.savefig(png, dpi=110)

    n = int(round(360 / args.step_deg))
    print(f"{args.revolutions:g} revolutions in {wall:.1f} s wall time ({wall / args.revolutions:.1f} s per revolution)")
    print(f"last revolution: mean leakage {np.mean(res['Q_leak'][-n:]) * 6e4:.4f} l/min, "
          f"mean power loss {np.mean(res['P_loss'][-n:]):.1f} W, friction {res['F_friction'][-n:].min():.1f} .. {res['F_friction'][-n:].max():.1f} N, "
          f"smallest film {res['h_min_film'][-n:].min() * 1e6:.3f} µm")
    print(f"wrote {csv} and {png}")
    if args.fields_every > 0:
        print(f"wrote {plot_fields(out, omega, args.revolutions)} and the fields in {out / 'fields'} (fields.pvd for ParaView)")


def plot_fields(out, omega, revolutions):
    """Maps of the unwrapped gap (angle around, axial position) at four angles of the last
    revolution, read back from the VTK files."""
    import re
    import matplotlib.pyplot as plt
    import meshio

    pvd = (out / "fields" / "fields.pvd").read_text()
    series = [(float(t), f) for t, f in re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', pvd)]
    t0 = (revolutions - 1) * 2 * np.pi / omega
    wanted = [t0 + np.radians(a) / omega for a in (0, 90, 180, 270)]
    picks = [min(series, key=lambda s: abs(s[0] - t)) for t in wanted]
    fields = [("pressure_Pa", 1e-5, "pressure [bar]"), ("film_m", 1e6, "film [µm]"),
              ("contact_stress_Pa", 1e-6, "contact stress [MPa]")]
    fig, ax = plt.subplots(len(fields), len(picks), figsize=(13, 8), squeeze=False)
    for c, (t, name) in enumerate(picks):
        m = meshio.read(out / "fields" / name)
        cells = {k: np.concatenate(v) for k, v in m.cell_data.items()}
        nq = len(cells["pressure_Pa"])
        corner = m.points[np.concatenate([b.data for b in m.cells]).astype(int)].reshape(nq, 4, 3).mean(axis=1)
        theta = np.degrees(np.arctan2(corner[:, 1], corner[:, 0])) % 360
        zeta = corner[:, 2] * 1e3
        for r, (key, scale, label) in enumerate(fields):
            sc = ax[r][c].tricontourf(theta, zeta, cells[key] * scale, levels=20)
            fig.colorbar(sc, ax=ax[r][c], label=label)
            ax[r][c].set_xlabel("angle around the piston [deg]")
            ax[r][c].set_ylabel("zeta [mm]")
        ax[0][c].set_title(f"shaft angle {np.degrees(omega * t) % 360:.0f}°")
    fig.tight_layout()
    png = out / "fields_map.png"
    fig.savefig(png, dpi=90)
    return png


if __name__ == "__main__":
    main()
