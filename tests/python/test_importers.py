"""Importers that nobody here wrote: FMI 3.0 through fmpy, and a 9-piston pump in libcosim."""

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from pistongap_sim import reference_inputs, valve_plate_pressure

OMEGA = 2500 * np.pi / 30
OUT = ["Q_leak", "F_friction", "P_loss", "e_DC_x", "h_min_film", "V_leak"]


def test_fmi3_fmu_validates(fmu3):
    assert validate_fmu(fmu3) == []
    md = read_model_description(fmu3)
    assert md.fmiVersion == "3.0" and md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate


def test_fmi3_gives_the_fmi2_results_bit_for_bit(fmu, fmu3):
    sig, t_end = reference_inputs(0.25)
    kw = dict(stop_time=t_end, output_interval=t_end / 45, input=sig, output=OUT)
    r2, r3 = simulate_fmu(fmu, **kw), simulate_fmu(fmu3, **kw)
    for name in OUT:
        assert np.array_equal(r2[name], r3[name]), name


# 24 x 12 is solved by the direct solver, 70 x 50 (the default) by multigrid, whose solver
# starts every communication step afresh from the state.
@pytest.mark.parametrize("grid", [(24, 12), (70, 50)])
def test_fmi3_state_is_restored(fmu3, tmp_path, grid):
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(fmu3)
    unzipdir = extract(fmu3, str(tmp_path / "unzip3"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="PistonGap", instanceName="fmi3")
    s.instantiate()
    s.setInt32([vr["n_circ"], vr["n_axial"]], list(grid))
    s.enterInitializationMode()
    s.exitInitializationMode()
    h = np.radians(3.0) / OMEGA
    s.setFloat64([vr["p_DC"]], [300e5])
    for k in range(5):
        s.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
    state = s.getFMUState()
    blob = s.serializeFMUState(state)
    first = []
    for k in range(5, 10):
        s.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
        first.append(s.getFloat64([vr[n] for n in OUT]))
    s.setFMUState(s.deserializeFMUState(blob))
    again = []
    for k in range(5, 10):
        s.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
        again.append(s.getFloat64([vr[n] for n in OUT]))
    assert again == first
    s.terminate()
    s.freeInstance()


# A 9-piston pump: the same FMU nine times, chamber pressures shifted by 40° each.
PISTONS = 9
STEP = 133_333e-9  # 2° at 2500 rpm, whole nanoseconds (libcosim counts time in ns)
STEPS = 45         # a quarter revolution
GRID = (24, 12)


def chamber_pressure(k, t):
    return float(valve_plate_pressure(OMEGA * t + np.radians(40.0 * k)))


def pump_with_fmpy(fmu, tmp_path):
    md = read_model_description(fmu)
    unzipdir = extract(fmu, str(tmp_path / "unzip-pump"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slaves = []
    for k in range(PISTONS):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="PistonGap", instanceName=f"piston{k}")
        s.instantiate()
        s.setInteger([vr["n_circ"], vr["n_axial"]], list(GRID))
        s.setReal([vr["p_DC"], vr["phi0"]], [chamber_pressure(k, 0.0), np.radians(40.0 * k)])
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        slaves.append(s)
    out = np.zeros((STEPS, PISTONS, len(OUT)))
    for n in range(STEPS):
        t = n * STEP
        for k, s in enumerate(slaves):
            s.setReal([vr["p_DC"]], [chamber_pressure(k, t)])
            s.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
            out[n, k] = s.getReal([vr[x] for x in OUT])
    for s in slaves:
        s.terminate()
        s.freeInstance()
    return out


def pump_with_libcosim(fmu):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ex = CosimExecution.from_step_size(step_size=int(round(STEP * 1e9)))
    idx = [ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name=f"piston{k}")) for k in range(PISTONS)]
    for k, i in enumerate(idx):
        ex.integer_initial_value(i, vr["n_circ"], GRID[0])
        ex.integer_initial_value(i, vr["n_axial"], GRID[1])
        ex.real_initial_value(i, vr["p_DC"], chamber_pressure(k, 0.0))
        ex.real_initial_value(i, vr["phi0"], np.radians(40.0 * k))
    manipulator = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    ex.add_manipulator(manipulator)
    ex.add_observer(observer)
    out = np.zeros((STEPS, PISTONS, len(OUT)))
    for n in range(STEPS):
        t = n * STEP
        for k, i in enumerate(idx):
            manipulator.slave_real_values(i, [vr["p_DC"]], [chamber_pressure(k, t)])
        assert ex.step()
        for k, i in enumerate(idx):
            out[n, k] = observer.last_real_values(i, [vr[x] for x in OUT])
    return out


def test_nine_piston_pump_in_libcosim_matches_fmpy(fmu, tmp_path):
    pytest.importorskip("libcosimpy")
    a = pump_with_fmpy(fmu, tmp_path)
    b = pump_with_libcosim(fmu)
    assert np.all(np.isfinite(b))
    # The pistons see different pressures: their leakages differ.
    assert np.ptp(b[-1, :, 0]) > 0.1 * np.abs(b[-1, :, 0]).max()
    # Multigrid solves to pressure_tol = 1e-6 from the previous pressure, so two masters that
    # call the FMU in a slightly different order agree to about 1e-7, not to round-off.
    np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-18)


def test_libcosim_loads_the_fmi2_fmu_without_complaints(fmu, capfd):
    """libcosim (through libcosimpy, FMI 2.0 only) reads the modelDescription with the FMI
    Library: no error and no ignored variable in its log."""
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.INFO)
    ex = CosimExecution.from_step_size(step_size=int(round(STEP * 1e9)))
    for k in range(2):
        assert ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name=f"p{k}")) == k
    log_output_level(CosimLogLevel.WARNING)
    captured = capfd.readouterr()
    log = captured.out + captured.err
    assert "[error]" not in log and "[warning]" not in log, log
