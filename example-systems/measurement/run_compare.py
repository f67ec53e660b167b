"""The measurement comparison on synthetic "measurements": one simulated revolution of the
reference point (fmpy), turned into a measured record of several revolutions with a known angle
shift, offset, sensor lag, drift and noise; the tool (friction_compare.py) then finds shift,
offset and lag again and draws the measurement's per-angle histogram with the fitted curve.

    .venv/bin/python example-systems/measurement/run_compare.py [--quick] [--out DIR]
"""

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
from friction_compare import detrend, fit, histogram, lagged  # noqa: E402
from pistongap_sim import reference_inputs  # noqa: E402

#: What the synthetic measurement adds to the simulation.
TRUTH = dict(shift_deg=7.0, offset=12.0, lag_s=0.3e-3, drift_per_revolution=0.5, noise=2.0)
REVOLUTIONS = 20


def simulated_revolution(fmu, grid):
    """The second revolution of the reference point: friction per degree (N)."""
    from fmpy import simulate_fmu

    sig, t_end = reference_inputs(2.0)
    res = simulate_fmu(fmu, stop_time=t_end, output_interval=t_end / 720, input=sig,
                       start_values={"n_circ": grid[0], "n_axial": grid[1]}, output=["F_friction"])
    # The outputs at each whole degree of the second revolution.
    return np.arange(360.0), np.asarray(res["F_friction"][-361:-1], float)


def synthetic(sim_deg, sim_f, omega, rng, samples_per_degree=4):
    """A measured record: REVOLUTIONS revolutions of the simulated curve, lagged, shifted,
    offset, drifting and noisy (TRUTH)."""
    n = 360 * samples_per_degree
    curve = np.interp(np.arange(n) / samples_per_degree, sim_deg, sim_f, period=360.0)
    curve = lagged(curve, omega, TRUTH["lag_s"], n)
    curve = np.roll(curve, int(round(TRUTH["shift_deg"] * samples_per_degree)))
    t = np.arange(REVOLUTIONS * n) / n * 2 * np.pi / omega
    drift = TRUTH["drift_per_revolution"] * omega * t / (2 * np.pi)
    f = np.tile(curve, REVOLUTIONS) + TRUTH["offset"] + drift + rng.normal(0.0, TRUTH["noise"], t.size)
    return t, f


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=str(HERE.parents[1] / "out" / "PistonGap.fmu"))
    ap.add_argument("--quick", action="store_true", help="24 x 12 cells")
    ap.add_argument("--out", default=str(HERE / "output"))
    args = ap.parse_args(argv)
    grid = (24, 12) if args.quick else (35, 25)
    omega = 2500 * np.pi / 30
    sim_deg, sim_f = simulated_revolution(args.fmu, grid)
    t, f = synthetic(sim_deg, sim_f, omega, np.random.default_rng(20261217))
    r = fit(t, f, omega, 0.0, sim_deg, sim_f)
    print(f"shift {r['shift_deg']:.2f}° (true {TRUTH['shift_deg']}°), offset {r['offset']:.2f} N "
          f"(true {TRUTH['offset']} N), lag {r['lag_s'] * 1e3:.3f} ms (true {TRUTH['lag_s'] * 1e3} ms), "
          f"residual {r['rms']:.2f} N (noise {TRUTH['noise']} N per sample)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    angles, levels, h = histogram(t, detrend(t, f, omega), omega)
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    cs = ax.contourf(angles, levels, h, levels=20, cmap="Greys")
    fig.colorbar(cs, ax=ax, label="share of the angle's most frequent level")
    ax.plot(r["angles"], r["fitted"], "r-", lw=1.2, label=f"simulated, shifted {r['shift_deg']:.1f}°, "
            f"offset {r['offset']:.1f} N, lag {r['lag_s'] * 1e3:.2f} ms")
    ax.set(xlabel="shaft angle (°)", ylabel="friction force (N)",
           title=f"Measured friction ({REVOLUTIONS} revolutions, synthetic, drift removed) against the simulation")
    ax.legend(loc="lower right", fontsize=8)
    fig.savefig(out / "friction_histogram.png", dpi=110)
    plt.close(fig)
    return r


if __name__ == "__main__":
    main()
