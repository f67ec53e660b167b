"""The reference pump as a co-simulation: nine PistonGap instances, each building up its own
chamber pressure between the valve plate's ports (`chamber = build_up`), in a circuit: either
a high-pressure source (`--circuit source`: constant, or ramped over the run) or the
PistonGapCircuit FMU (`--circuit line`, the default: the high-pressure line fed by the nine
chambers, its load orifice and relief valve), the tank on the low-pressure side, and the case
into which the gaps leak. With `--chambers circuit` the circuit FMU builds up the nine chamber
pressures itself (each losing its gap's leakage, an input) and gives them to the pistons as
`p_DC` (`chamber = input`): the same pump with the chambers on the other side of the
communication step. Each piston gets its neighbours' chamber pressures (`p_chamber` of
the pistons one pitch ahead and behind, connected to `p_DC_lead` and `p_DC_trail`), which a
deformed block sector (`--deformation`) feels.

The same system runs on libcosim (connections, an override manipulator for what the run
prescribes) or on fmpy (a master loop here with the same Jacobi coupling), with equal results.

    python run_pump.py [--fmu out/PistonGap.fmu] [--circuit-fmu out/PistonGapCircuit.fmu]
                       [--circuit line|source] [--chambers pistons|circuit]
                       [--master libcosim|fmpy] [--revolutions 1]
                       [--grid 35 25] [--p-hp 320] [--ramp 50 320] [--out DIR] [--deformation]
                       [--ideal-valve-plate]

With the line, `--p-hp` and `--ramp` set the load orifice (the area that passes the swept
flow at that pressure) and the line's start pressure; the pressure itself comes out of the
circuit. Writes pump.csv (per communication step: the line pressure, the pump's delivered
flow, leakage, losses and each piston's chamber pressure), efficiency.csv (per revolution)
and pump.png (over the last revolution; with --ramp also the efficiencies over the ramp).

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
           "P_loss_mech", "P_loss_mean", "F_friction", "V_chamber", "p_HP"]
COL = {name: i for i, name in enumerate(OUTPUTS)}
CIRCUIT_OUTPUTS = ["p_HP", "Q_load_mean", "Q_relief_mean", "Q_in_total", "Q_drain"]
# The reference oil and the line's load orifice (modelDescription/circuit.toml's defaults).
RHO, LOAD_CD = 871.0, 0.7


def neighbours(k):
    """The pistons one pitch ahead (leading) and behind (trailing) piston k."""
    return (k + 1) % PISTONS, (k - 1) % PISTONS


class System:
    """The pump as a co-simulation: instances with their FMUs and start values, the
    connections between them, and what the run prescribes at each step."""

    def __init__(self, args):
        self.args = args
        self.omega = REFERENCE["speed_rpm"] * np.pi / 30
        # Whole nanoseconds: libcosim's clock.
        self.step_ns = round(np.radians(args.step_deg) / self.omega * 1e9)
        self.h = self.step_ns / 1e9
        self.steps = int(round(args.revolutions * 360.0 / args.step_deg))
        self.p_lp = REFERENCE["p_lp"]
        self.line = args.circuit == "line"
        # The chambers in the circuit FMU (only with its line).
        self.chambers_here = self.line and args.chambers == "circuit"
        self.pistons = [f"piston{k + 1}" for k in range(PISTONS)]
        self.instances = {name: args.fmu for name in self.pistons}
        if self.line:
            self.instances["circuit"] = args.circuit_fmu

    def time(self, n):
        """The start of step n, s, as libcosim computes it from its nanosecond clock."""
        return n * self.step_ns / 1e9

    def p_target(self, n):
        """The high pressure the run asks for over step n (held over the step), Pa."""
        if self.args.ramp is None:
            return self.args.p_hp * 1e5
        lo, hi = self.args.ramp
        return 1e5 * (lo + (hi - lo) * (n + 0.5) / self.steps)

    def load_area(self, n):
        """The load orifice that passes the swept flow at the target pressure of step n, m²."""
        swept = 140.48 / 6e4  # the reference pump at 14° and 2500 rpm, m³/s
        return swept / (LOAD_CD * np.sqrt(2.0 * (self.p_target(n) - self.p_lp) / RHO))

    def start_values(self):
        """{instance: [(name, kind, value)]}, kind one of real, integer, boolean."""
        a = self.args
        values = {}
        for k, name in enumerate(self.pistons):
            v = [("n_circ", "integer", a.grid[0]), ("n_axial", "integer", a.grid[1]),
                 ("phi0", "real", np.radians(PITCH_DEG * k)),
                 ("neighbour_pressure", "integer", NEIGHBOUR_INPUTS),
                 ("p_HP", "real", self.p_target(0)), ("p_LP", "real", self.p_lp)]
            if not (a.ideal_valve_plate or self.chambers_here):
                v.append(("chamber", "integer", BUILD_UP))
            if a.deformation:
                v += [("deformation", "boolean", True), ("bushing_support", "integer", BLOCK_SECTOR),
                      ("correction_method", "integer", ITERATIVE)]
            values[name] = v
        if self.line:
            values["circuit"] = [("p_start", "real", self.p_target(0)), ("p_tank", "real", self.p_lp),
                                 ("A_load", "real", self.load_area(0))]
            if self.chambers_here:
                values["circuit"] += [("chambers", "integer", 2), ("phi0", "real", 0.0),
                                      ("shaft_speed", "real", self.omega),
                                      ("swash_angle", "real", np.radians(REFERENCE["swash_deg"]))]
        return values

    def connections(self):
        """(source instance, output, target instance, input)."""
        c = []
        for k, name in enumerate(self.pistons):
            lead, trail = neighbours(k)
            c += [(self.pistons[lead], "p_chamber", name, "p_DC_lead"),
                  (self.pistons[trail], "p_chamber", name, "p_DC_trail")]
            if self.chambers_here:
                c += [("circuit", f"p_DC_{k + 1}", name, "p_DC"),
                      (name, "Q_leak_mean", "circuit", f"Q_leak_{k + 1}")]
            elif self.line:
                c += [("circuit", "p_HP", name, "p_HP"), ("circuit", "p_LP", name, "p_LP"),
                      (name, "Q_HP_port_mean", "circuit", f"Q_in_{k + 1}"),
                      (name, "Q_leak_mean", "circuit", f"Q_leak_{k + 1}")]
        return c

    def prescribed(self, n):
        """(instance, input, value) the run sets before step n."""
        p = []
        if self.line:
            p.append(("circuit", "A_load", self.load_area(n)))
        else:
            p += [(name, "p_HP", self.p_target(n)) for name in self.pistons]
        if self.args.ideal_valve_plate:
            for k, name in enumerate(self.pistons):
                phi = self.omega * (n + 0.5) * self.h + np.radians(PITCH_DEG * k)
                p.append((name, "p_DC", float(valve_plate_pressure(phi, self.p_target(n), self.p_lp))))
        return p

    def outputs(self):
        out = {name: OUTPUTS for name in self.pistons}
        if self.line:
            out["circuit"] = CIRCUIT_OUTPUTS
        return out


def references(fmu):
    from fmpy import read_model_description
    return {v.name: v.valueReference for v in read_model_description(fmu).modelVariables}


def run_libcosim(system):
    """The system on libcosim: its connections, an override manipulator for the prescribed
    inputs. Returns {instance: array (steps, outputs)}."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(step_size=system.step_ns)
    vr = {name: references(fmu) for name, fmu in system.instances.items()}
    index = {name: ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name=name))
             for name, fmu in system.instances.items()}
    for name, values in system.start_values().items():
        for var, kind, value in values:
            getattr(ex, f"{kind}_initial_value")(index[name], vr[name][var], value)
    for src, out, dst, inp in system.connections():
        ex.connect_real_variables(index[src], vr[src][out], index[dst], vr[dst][inp])
    manipulator = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    ex.add_manipulator(manipulator)
    ex.add_observer(observer)
    outputs = system.outputs()
    res = {name: np.zeros((system.steps, len(names))) for name, names in outputs.items()}
    for n in range(system.steps):
        for name, var, value in system.prescribed(n):
            manipulator.slave_real_values(index[name], [vr[name][var]], [value])
        if not ex.step():
            raise RuntimeError(f"libcosim: step {n} failed")
        for name, names in outputs.items():
            res[name][n] = observer.last_real_values(index[name], [vr[name][x] for x in names])
    return res


def run_fmpy(system):
    """The system on fmpy: the Jacobi coupling of libcosim's fixed-step algorithm by hand
    (each step's inputs from the outputs at its start; connected inputs take their sources'
    values in initialisation)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    models = {fmu: (read_model_description(fmu), extract(fmu)) for fmu in set(system.instances.values())}
    vr = {name: references(fmu) for name, fmu in system.instances.items()}
    slaves = {}
    try:
        for name, fmu in system.instances.items():
            md, unzipped = models[fmu]
            s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            s.instantiate()
            slaves[name] = s
        for name, values in system.start_values().items():
            s = slaves[name]
            for var, kind, value in values:
                setter = {"real": s.setReal, "integer": s.setInteger, "boolean": s.setBoolean}[kind]
                setter([vr[name][var]], [value])
        for s in slaves.values():
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
        connections = system.connections()

        def transfer():
            values = [slaves[src].getReal([vr[src][out]])[0] for src, out, _, _ in connections]
            for (_, _, dst, inp), value in zip(connections, values):
                slaves[dst].setReal([vr[dst][inp]], [value])

        transfer()
        for s in slaves.values():
            s.exitInitializationMode()
        transfer()
        outputs = system.outputs()
        res = {name: np.zeros((system.steps, len(names))) for name, names in outputs.items()}
        for n in range(system.steps):
            for name, var, value in system.prescribed(n):
                slaves[name].setReal([vr[name][var]], [value])
            t, t_next = system.time(n), system.time(n + 1)
            for s in slaves.values():
                s.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
            # Read before the transfer: an input read back is the one the step used.
            for name, names in outputs.items():
                res[name][n] = slaves[name].getReal([vr[name][x] for x in names])
            transfer()
        for s in slaves.values():
            s.terminate()
    finally:
        for s in slaves.values():
            s.freeInstance()
    return res


def efficiencies(pistons, q_hp, p_hp, system, rows):
    """The pump's efficiencies over the steps `rows` (whole revolutions); `pistons` the
    outputs (steps, pistons, OUTPUTS), `q_hp` the delivered flow and `p_hp` the high
    pressure per step."""
    col = lambda name: pistons[rows][:, :, COL[name]]  # noqa: E731
    speed = system.omega / (2 * np.pi)
    # Swept volume per revolution: each chamber's largest less its smallest volume.
    v = pistons[:, :, COL["V_chamber"]]
    q_th = (v.max(axis=0) - v.min(axis=0)).sum() * speed
    q_hp = q_hp[rows].mean()
    q_leak = col("Q_leak_mean").sum(axis=1).mean()
    p_disp = col("P_displacement_mean").sum(axis=1).mean()
    p_mech = col("P_loss_mech").sum(axis=1).mean()
    p_hp = p_hp[rows].mean()
    p_shaft = p_disp + p_mech
    eta_v = q_hp / q_th
    eta_hm = (p_hp - system.p_lp) * q_th / p_shaft
    return dict(p_hp_bar=p_hp / 1e5, Q_delivered_l_min=q_hp * 6e4, Q_theoretical_l_min=q_th * 6e4,
                Q_leak_l_min=q_leak * 6e4, P_shaft_W=p_shaft, P_loss_mech_W=p_mech,
                eta_vol=eta_v, eta_hm=eta_hm, eta_total=eta_v * eta_hm,
                eta_vol_gaps=1.0 - q_leak / q_th, eta_hm_gaps=p_disp / p_shaft)


def main(argv=None):
    out_default = HERE.parents[1] / "out"
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=str(out_default / "PistonGap.fmu"))
    ap.add_argument("--circuit-fmu", default=str(out_default / "PistonGapCircuit.fmu"))
    ap.add_argument("--circuit", choices=["line", "source"], default="line")
    ap.add_argument("--chambers", choices=["pistons", "circuit"], default="pistons",
                    help="where the chamber pressures are built up (circuit: only with the line)")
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
    res = (run_libcosim if args.master == "libcosim" else run_fmpy)(system)
    wall = time.perf_counter() - t0
    pistons = np.stack([res[name] for name in system.pistons], axis=1)

    per_rev = int(round(360.0 / args.step_deg))
    deg = args.step_deg * np.arange(1, system.steps + 1)
    revs = [np.arange(r * per_rev, (r + 1) * per_rev) for r in range(system.steps // per_rev)]
    if system.chambers_here:
        c = {name: i for i, name in enumerate(CIRCUIT_OUTPUTS)}
        q_hp, p_hp = res["circuit"][:, c["Q_in_total"]], res["circuit"][:, c["p_HP"]]
    else:
        q_hp, p_hp = pistons[:, :, COL["Q_HP_port_mean"]].sum(axis=1), pistons[:, 0, COL["p_HP"]]
    table = [efficiencies(pistons, q_hp, p_hp, system, rows) for rows in revs]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    q_leak = pistons[:, :, COL["Q_leak_mean"]].sum(axis=1)
    p_loss = pistons[:, :, COL["P_loss_mean"]].sum(axis=1)
    header = ["shaft_angle_deg", "p_HP_Pa", "Q_delivered_m3_s", "Q_leak_total_m3_s", "P_loss_total_W"] + \
        [f"p_chamber_{k + 1}_Pa" for k in range(PISTONS)]
    np.savetxt(out / "pump.csv", np.column_stack([deg, p_hp, q_hp, q_leak, p_loss, pistons[:, :, COL["p_chamber"]]]),
               delimiter=",", header=",".join(header), comments="", fmt="%.9g")
    if table:
        keys = list(table[0])
        np.savetxt(out / "efficiency.csv", [[r[k] for k in keys] for r in table], delimiter=",",
                   header=",".join(keys), comments="", fmt="%.9g")

    last = deg > deg[-1] - 360.0
    ramp = args.ramp is not None and len(table) > 1
    fig, ax = plt.subplots(4 if ramp else 3, 1, figsize=(9, 11 if ramp else 9))
    ax[0].plot(deg[last], pistons[last, 0, COL["p_chamber"]] / 1e5, label="chamber of piston 1")
    ax[0].plot(deg[last], p_hp[last] / 1e5, "k--", lw=0.8, label="high-pressure line" if system.line else "high-pressure source")
    ax[0].set_ylabel("pressure [bar]")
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
    setup = f"{args.circuit}, chambers in the {'circuit' if system.chambers_here else 'pistons'}"
    fig.suptitle(f"Reference pump, 9 pistons ({setup}) on {args.master}: {REFERENCE['speed_rpm']:.0f} rpm, 14°")
    fig.tight_layout()
    fig.savefig(out / "pump.png", dpi=110)
    print(f"{PISTONS} pistons ({setup}) on {args.master}, {args.revolutions:g} revolution(s), "
          f"{args.grid[0]} x {args.grid[1]} cells: {wall:.1f} s wall time")
    for r, row in enumerate(table):
        print(f"revolution {r + 1}: p_HP {row['p_hp_bar']:.0f} bar, delivered {row['Q_delivered_l_min']:.2f} of "
              f"{row['Q_theoretical_l_min']:.2f} l/min, leakage {row['Q_leak_l_min']:.3f} l/min; efficiency "
              f"volumetric {row['eta_vol']:.4f} (gaps {row['eta_vol_gaps']:.4f}), hydro-mechanical "
              f"{row['eta_hm']:.4f} (gaps {row['eta_hm_gaps']:.4f}), total {row['eta_total']:.4f}")
    print(f"wrote {out / 'pump.csv'}, {out / 'efficiency.csv'} and {out / 'pump.png'}")
    return res, pistons, table


if __name__ == "__main__":
    main()
