"""The reference pump as a co-simulation: nine PistonGap instances, each building up its own
chamber pressure between the valve plate's ports (`chamber = build_up`), in a circuit of a
high-pressure source (constant, or ramped over the run), a low-pressure source (the tank) and
the case, into which the gaps leak. Each piston gets its neighbours' chamber pressures
(`p_chamber` of the pistons one pitch ahead and behind, connected to `p_DC_lead` and
`p_DC_trail`), which a deformed block sector (`--deformation`) feels.

The same system runs on libcosim (connections, an override manipulator for the source) or on
fmpy (a master loop here, the same Jacobi coupling), with equal results.

    python run_pump.py [--fmu out/PistonGap.fmu] [--master libcosim|fmpy] [--revolutions 1]
                       [--grid 35 25] [--p-hp 320] [--ramp 50 320] [--out DIR] [--deformation]
                       [--ideal-valve-plate]

Writes pump.csv (per communication step: the pump's delivered flow, leakage, losses and each
piston's chamber pressure), efficiency.csv (per revolution: pressures and efficiencies) and
pump.png (over the last revolution; with --ramp also the efficiencies over the ramp).

Efficiencies, as far as the piston gaps and the chambers decide them (the slipper and the
valve-plate gaps are not modelled): volumetric `Q_HP / (V_g n)`, the delivered flow over the
swept volume; hydro-mechanical `(p_HP - p_LP) V_g n / P_shaft`, with the shaft power the
pistons' displacement power plus the gaps' viscous loss. The gaps' own shares:
`1 - Q_leak / (V_g n)` and `P_displacement / (P_displacement + P_loss_mech)`.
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
PITCH_DEG = 360.0 / PISTONS
# Enumeration values of modelDescription/variables.toml.
NEIGHBOUR_INPUTS, BLOCK_SECTOR, ITERATIVE, BUILD_UP = 2, 2, 3, 2
OUTPUTS = ["p_chamber", "Q_HP_port_mean", "Q_LP_port_mean", "Q_leak_mean", "P_displacement_mean",
           "P_loss_mech", "P_loss_mean", "F_friction", "V_chamber"]
COL = {name: i for i, name in enumerate(OUTPUTS)}


def neighbours(k):
    """The pistons one pitch ahead (leading) and behind (trailing) piston k."""
    return (k + 1) % PISTONS, (k - 1) % PISTONS


class System:
    """The pump's set-up: start values of each piston and the source pressures over time."""

    def __init__(self, args):
        self.args = args
        self.omega = REFERENCE["speed_rpm"] * np.pi / 30
        # Whole nanoseconds: libcosim's clock.
        self.step_ns = round(np.radians(args.step_deg) / self.omega * 1e9)
        self.h = self.step_ns / 1e9
        self.steps = int(round(args.revolutions * 360.0 / args.step_deg))
        self.p_lp = REFERENCE["p_lp"]

    def time(self, n):
        """The start of step n, s, as libcosim computes it from its nanosecond clock."""
        return n * self.step_ns / 1e9

    def p_hp(self, n):
        """The high-pressure source over step n (held over the step), Pa."""
        if self.args.ramp is None:
            return self.args.p_hp * 1e5
        lo, hi = self.args.ramp
        return 1e5 * (lo + (hi - lo) * (n + 0.5) / self.steps)

    def start_values(self, k):
        """(name, kind, value) of piston k, kind one of real, integer, boolean."""
        a = self.args
        v = [("n_circ", "integer", a.grid[0]), ("n_axial", "integer", a.grid[1]),
             ("phi0", "real", np.radians(PITCH_DEG * k)),
             ("neighbour_pressure", "integer", NEIGHBOUR_INPUTS),
             ("p_HP", "real", self.p_hp(0)), ("p_LP", "real", self.p_lp)]
        if not a.ideal_valve_plate:
            v.append(("chamber", "integer", BUILD_UP))
        if a.deformation:
            v += [("deformation", "boolean", True), ("bushing_support", "integer", BLOCK_SECTOR),
                  ("correction_method", "integer", ITERATIVE)]
        return v

    def ideal_p_dc(self, k, n):
        """The ideal valve plate's chamber pressure of piston k over step n (--ideal-valve-plate)."""
        phi = self.omega * (n + 0.5) * self.h + np.radians(PITCH_DEG * k)
        return float(valve_plate_pressure(phi, self.p_hp(n), self.p_lp))


def run_libcosim(fmu, system):
    """The pump on libcosim: neighbours connected, the source by an override manipulator."""
    from fmpy import read_model_description
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    vr = {v.name: v.valueReference for v in read_model_description(fmu).modelVariables}
    ex = CosimExecution.from_step_size(step_size=system.step_ns)
    slaves = []
    for k in range(PISTONS):
        i = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name=f"piston{k + 1}"))
        for name, kind, value in system.start_values(k):
            getattr(ex, f"{kind}_initial_value")(i, vr[name], value)
        slaves.append(i)
    for k, i in enumerate(slaves):
        lead, trail = neighbours(k)
        ex.connect_real_variables(slaves[lead], vr["p_chamber"], i, vr["p_DC_lead"])
        ex.connect_real_variables(slaves[trail], vr["p_chamber"], i, vr["p_DC_trail"])
    manipulator = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    ex.add_manipulator(manipulator)
    ex.add_observer(observer)
    res = np.zeros((system.steps, PISTONS, len(OUTPUTS)))
    for n in range(system.steps):
        for k, i in enumerate(slaves):
            names, values = ["p_HP"], [system.p_hp(n)]
            if system.args.ideal_valve_plate:
                names.append("p_DC")
                values.append(system.ideal_p_dc(k, n))
            manipulator.slave_real_values(i, [vr[x] for x in names], values)
        if not ex.step():
            raise RuntimeError(f"libcosim: step {n} failed")
        for k, i in enumerate(slaves):
            res[n, k] = observer.last_real_values(i, [vr[x] for x in OUTPUTS])
    return res


def run_fmpy(fmu, system):
    """The pump on fmpy: the same Jacobi coupling as libcosim's fixed-step algorithm, by hand
    (each step's inputs from the outputs at its start)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(fmu)
    pistons = []
    try:
        for k in range(PISTONS):
            s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"piston{k + 1}")
            s.instantiate()
            s.setupExperiment(startTime=0.0)
            for name, kind, value in system.start_values(k):
                setter = {"real": s.setReal, "integer": s.setInteger, "boolean": s.setBoolean}[kind]
                setter([vr[name]], [value])
            s.enterInitializationMode()
            pistons.append(s)
        # Connected inputs take their sources' values in initialisation, as libcosim does.
        p0 = [s.getReal([vr["p_chamber"]])[0] for s in pistons]
        for k, s in enumerate(pistons):
            lead, trail = neighbours(k)
            s.setReal([vr["p_DC_lead"], vr["p_DC_trail"]], [p0[lead], p0[trail]])
        for s in pistons:
            s.exitInitializationMode()
        res = np.zeros((system.steps, PISTONS, len(OUTPUTS)))
        p_chamber = [s.getReal([vr["p_chamber"]])[0] for s in pistons]
        for n in range(system.steps):
            for k, s in enumerate(pistons):
                lead, trail = neighbours(k)
                names = ["p_HP", "p_DC_lead", "p_DC_trail"]
                values = [system.p_hp(n), p_chamber[lead], p_chamber[trail]]
                if system.args.ideal_valve_plate:
                    names.append("p_DC")
                    values.append(system.ideal_p_dc(k, n))
                s.setReal([vr[x] for x in names], values)
            # libcosim's clock: whole nanoseconds, each step the difference of its ends.
            t, t_next = system.time(n), system.time(n + 1)
            for s in pistons:
                s.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
            for k, s in enumerate(pistons):
                res[n, k] = s.getReal([vr[x] for x in OUTPUTS])
            p_chamber = list(res[n, :, COL["p_chamber"]])
        for s in pistons:
            s.terminate()
    finally:
        for s in pistons:
            s.freeInstance()
    return res


def efficiencies(res, system, rows):
    """The pump's efficiencies over the steps `rows` (whole revolutions)."""
    col = lambda name: res[rows][:, :, COL[name]]  # noqa: E731
    speed = system.omega / (2 * np.pi)
    # Swept volume per revolution: each chamber's largest less its smallest volume.
    v_g = (res[:, :, COL["V_chamber"]].max(axis=0) - res[:, :, COL["V_chamber"]].min(axis=0)).sum()
    q_th = v_g * speed
    q_hp = col("Q_HP_port_mean").sum(axis=1).mean()
    q_leak = col("Q_leak_mean").sum(axis=1).mean()
    p_disp = col("P_displacement_mean").sum(axis=1).mean()
    p_mech = col("P_loss_mech").sum(axis=1).mean()
    p_hp = np.mean([system.p_hp(n) for n in np.arange(system.steps)[rows]])
    dp = p_hp - system.p_lp
    p_shaft = p_disp + p_mech
    eta_v = q_hp / q_th
    eta_hm = dp * q_th / p_shaft
    return dict(p_hp_bar=p_hp / 1e5, Q_delivered_l_min=q_hp * 6e4, Q_theoretical_l_min=q_th * 6e4,
                Q_leak_l_min=q_leak * 6e4, P_shaft_W=p_shaft, P_loss_mech_W=p_mech,
                eta_vol=eta_v, eta_hm=eta_hm, eta_total=eta_v * eta_hm,
                eta_vol_gaps=1.0 - q_leak / q_th, eta_hm_gaps=p_disp / p_shaft)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=str(HERE.parents[1] / "out" / "PistonGap.fmu"))
    ap.add_argument("--master", choices=["libcosim", "fmpy"], default="libcosim")
    ap.add_argument("--revolutions", type=float, default=1.0)
    ap.add_argument("--grid", type=int, nargs=2, default=[35, 25], metavar=("N_CIRC", "N_AXIAL"))
    ap.add_argument("--step-deg", type=float, default=1.0)
    ap.add_argument("--p-hp", type=float, default=REFERENCE["p_hp"] / 1e5, help="high pressure, bar")
    ap.add_argument("--ramp", type=float, nargs=2, metavar=("FROM", "TO"),
                    help="ramp the high pressure linearly over the run, bar")
    ap.add_argument("--out", default=str(HERE / "output"))
    ap.add_argument("--deformation", action="store_true",
                    help="elastic block sector and pistons, iterative correction (slower)")
    ap.add_argument("--ideal-valve-plate", action="store_true",
                    help="the chamber pressures of the ideal valve plate as inputs instead of built up")
    args = ap.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    system = System(args)
    t0 = time.perf_counter()
    res = (run_libcosim if args.master == "libcosim" else run_fmpy)(args.fmu, system)
    wall = time.perf_counter() - t0

    per_rev = int(round(360.0 / args.step_deg))
    deg = args.step_deg * np.arange(1, system.steps + 1)
    revs = [np.arange(r * per_rev, (r + 1) * per_rev) for r in range(system.steps // per_rev)]
    table = [efficiencies(res, system, rows) for rows in revs]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    q_hp = res[:, :, COL["Q_HP_port_mean"]].sum(axis=1)
    q_leak = res[:, :, COL["Q_leak_mean"]].sum(axis=1)
    p_loss = res[:, :, COL["P_loss_mean"]].sum(axis=1)
    header = ["shaft_angle_deg", "p_HP_Pa", "Q_delivered_m3_s", "Q_leak_total_m3_s", "P_loss_total_W"] + \
        [f"p_chamber_{k + 1}_Pa" for k in range(PISTONS)]
    p_source = [system.p_hp(n) for n in range(system.steps)]
    np.savetxt(out / "pump.csv", np.column_stack([deg, p_source, q_hp, q_leak, p_loss, res[:, :, COL["p_chamber"]]]),
               delimiter=",", header=",".join(header), comments="", fmt="%.9g")
    if table:
        keys = list(table[0])
        np.savetxt(out / "efficiency.csv", [[r[k] for k in keys] for r in table], delimiter=",",
                   header=",".join(keys), comments="", fmt="%.9g")

    last = deg > deg[-1] - 360.0
    ramp = args.ramp is not None and len(table) > 1
    fig, ax = plt.subplots(4 if ramp else 3, 1, figsize=(9, 11 if ramp else 9))
    ax[0].plot(deg[last], res[last, 0, COL["p_chamber"]] / 1e5, label="piston 1")
    ax[0].plot(deg[last], np.array(p_source)[last] / 1e5, "k--", lw=0.8, label="high-pressure source")
    ax[0].set_ylabel("chamber pressure [bar]")
    ax[0].legend()
    ax[1].plot(deg[last], q_hp[last] * 6e4)
    ax[1].set_ylabel("delivered flow [l/min]")
    ax[2].plot(deg[last], p_loss[last])
    ax[2].set_ylabel("total gap power loss [W]")
    ax[2].set_xlabel("shaft angle of piston 1 [deg]")
    if ramp:
        p = [r["p_hp_bar"] for r in table]
        for key, label in [("eta_vol", "volumetric"), ("eta_hm", "hydro-mechanical"), ("eta_total", "total")]:
            ax[3].plot(p, [r[key] for r in table], "o-", label=label)
        ax[3].set_xlabel("high pressure (mean over each revolution) [bar]")
        ax[3].set_ylabel("efficiency (piston gaps and chambers)")
        ax[3].legend()
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"Reference pump, 9 pistons on {args.master}: {REFERENCE['speed_rpm']:.0f} rpm, 14°")
    fig.tight_layout()
    fig.savefig(out / "pump.png", dpi=110)
    print(f"{PISTONS} pistons on {args.master}, {args.revolutions:g} revolution(s), {args.grid[0]} x {args.grid[1]} cells: {wall:.1f} s wall time")
    for r, row in enumerate(table):
        print(f"revolution {r + 1}: p_HP {row['p_hp_bar']:.0f} bar, delivered {row['Q_delivered_l_min']:.2f} of "
              f"{row['Q_theoretical_l_min']:.2f} l/min, leakage {row['Q_leak_l_min']:.3f} l/min; efficiency "
              f"volumetric {row['eta_vol']:.4f} (gaps {row['eta_vol_gaps']:.4f}), hydro-mechanical "
              f"{row['eta_hm']:.4f} (gaps {row['eta_hm_gaps']:.4f}), total {row['eta_total']:.4f}")
    print(f"wrote {out / 'pump.csv'}, {out / 'efficiency.csv'} and {out / 'pump.png'}")
    return res, table


if __name__ == "__main__":
    main()
