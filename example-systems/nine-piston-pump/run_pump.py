"""The reference pump's nine pistons as nine PistonGap instances in one libcosim co-simulation
(chamber pressures 40° apart, ideal valve plate): the pump's total gap leakage, the total gap
power loss and the axial friction of each piston over the shaft angle. Each piston gets its
neighbours' chamber pressures (`p_DC_lead`, `p_DC_trail`, with `neighbour_pressure = inputs`),
which a deformed block sector (`--deformation`) feels.

    python run_pump.py [--fmu out/PistonGap.fmu] [--revolutions 1] [--grid 35 25] [--out DIR]
                       [--deformation]

The default grid is coarser than the single-piston example (35 x 25) so that nine pistons run
in about a quarter of a minute per revolution.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from pistongap_sim import REFERENCE, valve_plate_pressure  # noqa: E402

PISTONS = 9
# The chamber pressures each piston takes, by their shaft-angle offset from its own (deg).
CHAMBERS = {"p_DC": 0.0, "p_DC_lead": 360.0 / PISTONS, "p_DC_trail": -360.0 / PISTONS}
# Enumeration values of modelDescription/variables.toml.
NEIGHBOUR_INPUTS, BLOCK_SECTOR, ITERATIVE = 2, 2, 3


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=str(HERE.parents[1] / "out" / "PistonGap.fmu"))
    ap.add_argument("--revolutions", type=float, default=1.0)
    ap.add_argument("--grid", type=int, nargs=2, default=[35, 25], metavar=("N_CIRC", "N_AXIAL"))
    ap.add_argument("--step-deg", type=float, default=1.0)
    ap.add_argument("--out", default=str(HERE / "output"))
    ap.add_argument("--deformation", action="store_true",
                    help="elastic block sector and pistons, iterative correction (slower)")
    args = ap.parse_args()

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from fmpy import read_model_description
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    omega = REFERENCE["speed_rpm"] * np.pi / 30
    step_ns = int(round(np.radians(args.step_deg) / omega * 1e9))
    h = step_ns * 1e-9
    steps = int(round(args.revolutions * 2 * np.pi / omega / h))
    vr = {v.name: v.valueReference for v in read_model_description(args.fmu).modelVariables}
    outputs = ["Q_leak_mean", "P_loss_mean", "F_friction", "M_friction", "shaft_angle"]

    ex = CosimExecution.from_step_size(step_size=step_ns)
    pistons = []
    for k in range(PISTONS):
        i = ex.add_local_slave(CosimLocalSlave(fmu_path=args.fmu, instance_name=f"piston{k + 1}"))
        ex.integer_initial_value(i, vr["n_circ"], args.grid[0])
        ex.integer_initial_value(i, vr["n_axial"], args.grid[1])
        ex.real_initial_value(i, vr["phi0"], np.radians(40.0 * k))
        ex.integer_initial_value(i, vr["neighbour_pressure"], NEIGHBOUR_INPUTS)
        for name, shift in CHAMBERS.items():
            ex.real_initial_value(i, vr[name], float(valve_plate_pressure(np.radians(40.0 * k + shift))))
        if args.deformation:
            ex.boolean_initial_value(i, vr["deformation"], True)
            ex.integer_initial_value(i, vr["bushing_support"], BLOCK_SECTOR)
            ex.integer_initial_value(i, vr["correction_method"], ITERATIVE)
        pistons.append(i)
    manipulator = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    ex.add_manipulator(manipulator)
    ex.add_observer(observer)

    res = np.zeros((steps, PISTONS, len(outputs)))
    t0 = time.perf_counter()
    for n in range(steps):
        for k, i in enumerate(pistons):
            # Held over the step: the valve plate at the middle of the step.
            phi = omega * (n + 0.5) * h + np.radians(40.0 * k)
            # This piston's chamber and its neighbours': the pistons one pitch ahead and behind.
            names = list(CHAMBERS)
            values = [float(valve_plate_pressure(phi + np.radians(shift))) for shift in CHAMBERS.values()]
            manipulator.slave_real_values(i, [vr[x] for x in names], values)
        ex.step()
        for k, i in enumerate(pistons):
            res[n, k] = observer.last_real_values(i, [vr[x] for x in outputs])
    wall = time.perf_counter() - t0

    deg = np.degrees(omega * h * np.arange(1, steps + 1))
    q_total = res[:, :, 0].sum(axis=1) * 6e4
    p_total = res[:, :, 1].sum(axis=1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    header = ["shaft_angle_deg", "Q_leak_total_l_min", "P_loss_total_W"] + [f"F_friction_{k + 1}_N" for k in range(PISTONS)]
    np.savetxt(out / "pump.csv", np.column_stack([deg, q_total, p_total, res[:, :, 2]]), delimiter=",",
               header=",".join(header), comments="", fmt="%.9g")

    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    ax[0].plot(deg, q_total)
    ax[0].set_ylabel("total gap leakage [l/min]")
    ax[1].plot(deg, p_total)
    ax[1].set_ylabel("total gap power loss [W]")
    for k in range(PISTONS):
        ax[2].plot(deg, res[:, k, 2], lw=0.8)
    ax[2].set_ylabel("friction of each piston [N]")
    ax[2].set_xlabel("shaft angle of piston 1 [deg]")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"Reference pump, 9 pistons in libcosim: {REFERENCE['speed_rpm']:.0f} rpm, 320/1 bar, 14°")
    fig.tight_layout()
    fig.savefig(out / "pump.png", dpi=110)
    last = deg > deg[-1] - 360.0
    print(f"{PISTONS} pistons, {args.revolutions:g} revolution(s), {args.grid[0]} x {args.grid[1]} cells: {wall:.1f} s wall time")
    print(f"over the last revolution: mean total leakage {q_total[last].mean():.3f} l/min, mean gap loss {p_total[last].mean():.0f} W")
    print(f"wrote {out / 'pump.csv'} and {out / 'pump.png'}")


if __name__ == "__main__":
    main()
